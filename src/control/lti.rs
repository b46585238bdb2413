//! Linear time-invariant SISO models: transfer functions ([`Tf`]) and state space
//! ([`Ss`]), continuous or discrete, with zero-order-hold discretisation, frequency
//! response, Bode data, gain and phase margins, and step / forced time responses.
//!
//! Conventions (python-control and MATLAB agree on all of them):
//!
//! - polynomial coefficients are in **descending** powers of `s` (continuous) or `z`
//!   (discrete): `[1, 90, 2025, 0]` is `s³ + 90 s² + 2025 s`;
//! - a system is discrete when it has a sample time `ts_s = Some(Ts)`, `Ts > 0` s;
//! - frequencies are in rad/s; a discrete system is evaluated at `z = e^{jωTs}`;
//! - ZOH discretisation is `expm(Ts·[[A, B], [0, 0]])` (MATLAB `c2d(sys, Ts, 'zoh')`,
//!   scipy `cont2discrete(method='zoh')`);
//! - margins follow python-control `stability_margins` / `margin` on the loop transfer
//!   function `L` under unity **negative** feedback.
//!
//! Every constructor validates its input, and every routine that can be handed something
//! unusable returns an [`LtiError`] saying what was wrong, never a panic or a NaN.

use std::fmt;

use nalgebra::{Complex, DMatrix, DVector, RowDVector};
use serde::{Deserialize, Serialize};

/// The most samples a time response will allocate (10 million, i.e. 55 h at 20 ms).
pub const MAX_SAMPLES: usize = 10_000_000;

/// Relative tolerance below which a polynomial value counts as a root when looking for
/// integrators (poles at `s = 0` or `z = 1`) and pole–zero cancellations there.
const ROOT_TOL: f64 = 1e-9;

/// Grid density of the margin search, points per decade of frequency.
const MARGIN_POINTS_PER_DECADE: f64 = 100.0;

/// What was wrong with a model or with the arguments of an LTI routine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LtiError {
    /// A coefficient list was empty.
    #[error("the transfer function {which} has no coefficients")]
    EmptyPolynomial {
        /// `"numerator"` or `"denominator"`.
        which: &'static str,
    },
    /// A coefficient was NaN or infinite.
    #[error("{which} coefficient [{index}] is {value}, not a finite number")]
    NonFiniteCoefficient {
        /// `"numerator"`, `"denominator"`, `"A"`, `"B"`, `"C"` or `"D"`.
        which: &'static str,
        /// Position of the coefficient (row-major for matrices).
        index: usize,
        /// The rejected value.
        value: f64,
    },
    /// The denominator was all zeros.
    #[error("the transfer function denominator is zero")]
    ZeroDenominator,
    /// Numerator degree above denominator degree (after stripping leading zeros).
    #[error(
        "the transfer function is not proper: numerator degree {num_degree} > denominator \
         degree {den_degree}"
    )]
    NotProper {
        /// Degree of the numerator.
        num_degree: usize,
        /// Degree of the denominator.
        den_degree: usize,
    },
    /// A sample time was zero, negative, NaN or infinite.
    #[error("the sample time must be finite and > 0 s, got {value} s")]
    BadSampleTime {
        /// The rejected sample time, s.
        value: f64,
    },
    /// A scalar argument was out of range.
    #[error("{name} must be {requirement}, got {value}")]
    BadArgument {
        /// The argument's name, with its unit.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// What it must be, e.g. "finite and > 0 s".
        requirement: &'static str,
    },
    /// An input signal sample was NaN or infinite.
    #[error("input sample u[{index}] is {value}, not a finite number")]
    NonFiniteInput {
        /// Index of the bad sample.
        index: usize,
        /// The bad value.
        value: f64,
    },
    /// The routine needs a discrete-time system.
    #[error("{operation} needs a discrete-time system (with a sample time), got a continuous one")]
    NotDiscrete {
        /// What was attempted.
        operation: &'static str,
    },
    /// The routine needs a continuous-time system.
    #[error("{operation} needs a continuous-time system, got a discrete one with Ts = {ts_s} s")]
    NotContinuous {
        /// What was attempted.
        operation: &'static str,
        /// The system's sample time, s.
        ts_s: f64,
    },
    /// Two systems with different time bases were combined.
    #[error(
        "cannot combine systems with different time bases: {} and {}",
        describe_ts(*.left),
        describe_ts(*.right)
    )]
    SampleTimeMismatch {
        /// Sample time of the left operand (`None`: continuous).
        left: Option<f64>,
        /// Sample time of the right operand (`None`: continuous).
        right: Option<f64>,
    },
    /// State-space matrices of inconsistent sizes.
    #[error("state-space dimensions do not match: {0}")]
    DimensionMismatch(String),
    /// `1 + L` loses its leading coefficient (`L(∞) = −1`), so `L/(1 + L)` is improper.
    #[error(
        "unity feedback is ill-posed: 1 + L has a zero leading coefficient (L at infinite \
         frequency is -1)"
    )]
    IllPosedFeedback,
    /// A time response would need more than [`MAX_SAMPLES`] samples.
    #[error(
        "a response over {t_final_s} s at {dt_s} s steps needs {samples} samples, more than \
         the limit of {max}"
    )]
    TooManySamples {
        /// Requested duration, s.
        t_final_s: f64,
        /// Requested step, s.
        dt_s: f64,
        /// Samples it would need.
        samples: f64,
        /// [`MAX_SAMPLES`].
        max: usize,
    },
    /// The frequency response is infinite at a requested frequency (a pole on the
    /// imaginary axis, or on the unit circle for a discrete system).
    #[error("the system has a pole on the frequency axis at {w_rad_s} rad/s")]
    PoleOnAxis {
        /// The frequency, rad/s.
        w_rad_s: f64,
    },
    /// A computation overflowed or did not converge; the message says which.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// The first non-finite coefficient of `v`, as an error naming `which` and the index.
fn check_finite_coefficients(which: &'static str, v: &[f64]) -> Result<(), LtiError> {
    match v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        Some((index, &value)) => Err(LtiError::NonFiniteCoefficient {
            which,
            index,
            value,
        }),
        None => Ok(()),
    }
}

fn describe_ts(ts: Option<f64>) -> String {
    match ts {
        None => "continuous".to_string(),
        Some(t) => format!("discrete with Ts = {t} s"),
    }
}

fn check_ts(ts_s: Option<f64>) -> Result<(), LtiError> {
    match ts_s {
        Some(t) if !(t.is_finite() && t > 0.0) => Err(LtiError::BadSampleTime { value: t }),
        _ => Ok(()),
    }
}

fn same_ts(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(x), Some(y)) => (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
        _ => false,
    }
}

fn check_positive(name: &'static str, value: f64) -> Result<(), LtiError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(LtiError::BadArgument {
            name,
            value,
            requirement: "finite and > 0",
        })
    }
}

// ---------------------------------------------------------------------------------------
// Polynomial helpers (descending coefficients).

fn poly_eval(p: &[f64], x: Complex<f64>) -> Complex<f64> {
    p.iter().fold(Complex::new(0.0, 0.0), |acc, &c| acc * x + c)
}

fn poly_eval_real(p: &[f64], x: f64) -> f64 {
    p.iter().fold(0.0, |acc, &c| acc * x + c)
}

pub(crate) fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// `a + b`, aligned at the constant term.
pub(crate) fn poly_add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    let mut out = vec![0.0; n];
    for (k, &x) in a.iter().rev().enumerate() {
        out[n - 1 - k] += x;
    }
    for (k, &x) in b.iter().rev().enumerate() {
        out[n - 1 - k] += x;
    }
    out
}

/// `p` padded with leading zeros to length `n` (`n ≥ p.len()`).
fn pad_front(p: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n - p.len()];
    out.extend_from_slice(p);
    out
}

/// Drop exact leading zeros, keeping at least one coefficient.
fn strip_leading_zeros(p: &[f64]) -> Vec<f64> {
    match p.iter().position(|&c| c != 0.0) {
        Some(i) => p[i..].to_vec(),
        None => vec![0.0],
    }
}

/// Quotient of `p / (x − r)` by synthetic division (the remainder is dropped).
fn deflate(p: &[f64], r: f64) -> Vec<f64> {
    let mut q = Vec::with_capacity(p.len().saturating_sub(1));
    let mut acc = 0.0;
    for &c in &p[..p.len() - 1] {
        acc = acc * r + c;
        q.push(acc);
    }
    if q.is_empty() {
        q.push(0.0);
    }
    q
}

fn abs_sum(p: &[f64]) -> f64 {
    p.iter().map(|c| c.abs()).sum()
}

/// Whether `p(r) ≈ 0` relative to the size of its coefficients (`r` is 0 or 1 here).
fn vanishes_at(p: &[f64], r: f64) -> bool {
    let scale = abs_sum(p);
    scale == 0.0 || poly_eval_real(p, r).abs() <= ROOT_TOL * scale
}

/// Roots of a polynomial (descending coefficients, leading one non-zero), as the
/// eigenvalues of its companion matrix (MATLAB / numpy `roots`). Zero roots from trailing
/// zero coefficients are returned exactly.
fn poly_roots(p: &[f64]) -> Result<Vec<Complex<f64>>, LtiError> {
    let p = strip_leading_zeros(p);
    let trailing = p.iter().rev().take_while(|&&c| c == 0.0).count();
    let mut roots = vec![Complex::new(0.0, 0.0); trailing.min(p.len() - 1)];
    let core = &p[..p.len() - trailing.min(p.len() - 1)];
    let n = core.len() - 1;
    if n == 0 {
        return Ok(roots);
    }
    if n == 1 {
        roots.push(Complex::new(-core[1] / core[0], 0.0));
        return Ok(roots);
    }
    let mut m = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        m[(0, j)] = -core[j + 1] / core[0];
    }
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(LtiError::Numerical(
            "polynomial coefficients overflow the companion matrix".into(),
        ));
    }
    let schur = nalgebra::linalg::Schur::try_new(m, f64::EPSILON, 10_000).ok_or_else(|| {
        LtiError::Numerical("the eigenvalue (root) iteration did not converge".into())
    })?;
    roots.extend(schur.complex_eigenvalues().iter().copied());
    Ok(roots)
}

/// Characteristic polynomial `det(zI − A)` by the Faddeev–LeVerrier recursion
/// `M₁ = I, c_k = −tr(A·M_k)/k, M_{k+1} = A·M_k + c_k·I` (exact in exact arithmetic; well
/// conditioned for the low orders of lab models, n ≲ 10).
fn char_poly(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut c = Vec::with_capacity(n + 1);
    c.push(1.0);
    let mut m = DMatrix::<f64>::identity(n, n);
    for k in 1..=n {
        let am = a * &m;
        let ck = -am.trace() / k as f64;
        c.push(ck);
        // After the last, M_{n+1} = 0 (Cayley–Hamilton), and unused.
        m = am + DMatrix::<f64>::identity(n, n) * ck;
    }
    c
}

/// Brent's method on a bracket `[a, b]` with `f(a)·f(b) < 0`, to an absolute tolerance
/// `tol` on the abscissa (Numerical Recipes `zbrent`, as scipy `brentq`).
fn brent(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> f64 {
    let mut fa = f(a);
    let mut fb = f(b);
    let (mut c, mut fc) = (b, fb);
    // Set at the first iteration: c = b has fb's sign, so the bracket is re-formed
    // from a (or fb is 0 and b is returned).
    let (mut d, mut e) = (0.0, 0.0);
    for _ in 0..200 {
        if (fb > 0.0 && fc > 0.0) || (fb < 0.0 && fc < 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol1 = 2.0 * f64::EPSILON * b.abs() + 0.5 * tol;
        let xm = 0.5 * (c - b);
        if xm.abs() <= tol1 || fb == 0.0 {
            return b;
        }
        if e.abs() >= tol1 && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * xm * s;
                q = 1.0 - s;
            } else {
                let qq = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * xm * qq * (qq - r) - (b - a) * (r - 1.0));
                q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            }
            p = p.abs();
            let min1 = 3.0 * xm * q - (tol1 * q).abs();
            let min2 = (e * q).abs();
            if 2.0 * p < min1.min(min2) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b;
        fa = fb;
        if d.abs() > tol1 {
            b += d;
        } else {
            b += tol1.copysign(xm);
        }
        fb = f(b);
    }
    b
}

fn format_poly(p: &[f64], var: char) -> String {
    let n = p.len() - 1;
    let mut out = String::new();
    for (i, &c) in p.iter().enumerate() {
        let pow = n - i;
        if c == 0.0 && p.len() > 1 {
            continue;
        }
        let sign = if c < 0.0 { "-" } else { "+" };
        if out.is_empty() {
            if c < 0.0 {
                out.push('-');
            }
        } else {
            out.push_str(&format!(" {sign} "));
        }
        let mag = c.abs();
        let coeff = if mag == 1.0 && pow > 0 {
            String::new()
        } else {
            format!("{mag}")
        };
        let term = match pow {
            0 => coeff,
            1 if coeff.is_empty() => format!("{var}"),
            1 => format!("{coeff} {var}"),
            _ if coeff.is_empty() => format!("{var}^{pow}"),
            _ => format!("{coeff} {var}^{pow}"),
        };
        out.push_str(&term);
    }
    if out.is_empty() {
        out.push('0');
    }
    out
}

// ---------------------------------------------------------------------------------------
// Transfer functions.

/// A SISO transfer function `num(x)/den(x)` in `x = s` (continuous, `ts_s = None`) or
/// `x = z` (discrete, `ts_s = Some(Ts)`), coefficients in descending powers (python-control
/// / MATLAB `tf(num, den)` convention).
///
/// Invariants established by the constructors (the fields are private so they hold):
/// both lists are non-empty and finite, exact leading zeros are stripped (an all-zero
/// numerator becomes `[0]`), the denominator's leading coefficient is normalised to 1,
/// the model is proper (`deg num ≤ deg den`), and `Ts > 0` when given. Deserialising goes
/// through the same validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TfData")]
pub struct Tf {
    num: Vec<f64>,
    den: Vec<f64>,
    ts_s: Option<f64>,
}

/// Unvalidated serde form of [`Tf`].
#[derive(Deserialize)]
struct TfData {
    num: Vec<f64>,
    den: Vec<f64>,
    #[serde(default)]
    ts_s: Option<f64>,
}

impl TryFrom<TfData> for Tf {
    type Error = LtiError;
    fn try_from(d: TfData) -> Result<Tf, LtiError> {
        Tf::with_ts(d.num, d.den, d.ts_s)
    }
}

impl fmt::Display for Tf {
    /// `num / den` in `s` or `z`, with the sample time for a discrete system.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let var = if self.ts_s.is_some() { 'z' } else { 's' };
        write!(
            f,
            "({}) / ({})",
            format_poly(&self.num, var),
            format_poly(&self.den, var)
        )?;
        if let Some(ts) = self.ts_s {
            write!(f, ", Ts = {ts} s")?;
        }
        Ok(())
    }
}

/// The low-frequency asymptote of a transfer function: `G ≈ gain / x^integrators` with
/// `x = s` (continuous) or `x = z − 1` (discrete), after cancelling common factors at the
/// origin (resp. `z = 1`). `integrators` is negative for differentiators.
#[derive(Debug, Clone, Copy)]
struct LowFreq {
    gain: f64,
    integrators: i32,
}

impl Tf {
    /// A continuous-time transfer function `num(s)/den(s)`.
    ///
    /// Errors: [`LtiError::EmptyPolynomial`], [`LtiError::NonFiniteCoefficient`],
    /// [`LtiError::ZeroDenominator`], [`LtiError::NotProper`].
    pub fn new(num: impl AsRef<[f64]>, den: impl AsRef<[f64]>) -> Result<Tf, LtiError> {
        Tf::with_ts(num, den, None)
    }

    /// A discrete-time transfer function `num(z)/den(z)` with sample time `ts_s`.
    ///
    /// Errors: as [`new`](Tf::new), plus [`LtiError::BadSampleTime`] for `Ts ≤ 0` or
    /// non-finite.
    pub fn new_discrete(
        num: impl AsRef<[f64]>,
        den: impl AsRef<[f64]>,
        ts_s: f64,
    ) -> Result<Tf, LtiError> {
        Tf::with_ts(num, den, Some(ts_s))
    }

    /// A transfer function, continuous for `ts_s = None`, discrete otherwise. See
    /// [`new`](Tf::new) and [`new_discrete`](Tf::new_discrete) for the validation.
    pub fn with_ts(
        num: impl AsRef<[f64]>,
        den: impl AsRef<[f64]>,
        ts_s: Option<f64>,
    ) -> Result<Tf, LtiError> {
        let (num, den) = (num.as_ref(), den.as_ref());
        for (which, p) in [("numerator", num), ("denominator", den)] {
            if p.is_empty() {
                return Err(LtiError::EmptyPolynomial { which });
            }
            check_finite_coefficients(which, p)?;
        }
        check_ts(ts_s)?;
        let den = strip_leading_zeros(den);
        if den[0] == 0.0 {
            return Err(LtiError::ZeroDenominator);
        }
        let num = strip_leading_zeros(num);
        if num.len() > den.len() {
            return Err(LtiError::NotProper {
                num_degree: num.len() - 1,
                den_degree: den.len() - 1,
            });
        }
        let lead = den[0];
        let num: Vec<f64> = num.iter().map(|c| c / lead).collect();
        let den: Vec<f64> = den.iter().map(|c| c / lead).collect();
        if num.iter().chain(&den).any(|v| !v.is_finite()) {
            return Err(LtiError::Numerical(
                "normalising by the leading denominator coefficient overflowed".into(),
            ));
        }
        Ok(Tf { num, den, ts_s })
    }

    /// A static gain `k` (numerator `[k]`, denominator `[1]`).
    pub fn gain(k: f64, ts_s: Option<f64>) -> Result<Tf, LtiError> {
        Tf::with_ts([k], [1.0], ts_s)
    }

    /// Numerator coefficients, descending powers, leading zeros stripped.
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// Denominator coefficients, descending powers, `den[0] = 1`.
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// Sample time, s; `None` for a continuous system.
    pub fn ts_s(&self) -> Option<f64> {
        self.ts_s
    }

    /// Whether the system is discrete (has a sample time).
    pub fn is_discrete(&self) -> bool {
        self.ts_s.is_some()
    }

    /// The order (denominator degree).
    pub fn order(&self) -> usize {
        self.den.len() - 1
    }

    /// `G(x) = num(x)/den(x)` at a complex point `x` (`s` or `z`). Non-finite at a pole.
    pub fn eval(&self, x: Complex<f64>) -> Complex<f64> {
        poly_eval(&self.num, x) / poly_eval(&self.den, x)
    }

    /// The point of the `s` or `z` plane that corresponds to the frequency `w_rad_s`:
    /// `jω` (continuous) or `e^{jωTs}` (discrete).
    fn point(&self, w_rad_s: f64) -> Complex<f64> {
        match self.ts_s {
            None => Complex::new(0.0, w_rad_s),
            Some(ts) => Complex::from_polar(1.0, w_rad_s * ts),
        }
    }

    /// Frequency response `G(jω)` (continuous) or `G(e^{jωTs})` (discrete), as
    /// python-control `frequency_response` / MATLAB `freqresp`. Non-finite at a pole on the
    /// imaginary axis (unit circle).
    pub fn freq_response(&self, w_rad_s: f64) -> Complex<f64> {
        self.eval(self.point(w_rad_s))
    }

    /// Low-frequency asymptote: strip common factors `x` (continuous, exact zero
    /// constant terms) or `z − 1` (discrete, values below `ROOT_TOL` relative), then count
    /// the remaining ones in the denominator minus the numerator.
    fn low_freq(&self) -> Option<LowFreq> {
        if self.num.iter().all(|&c| c == 0.0) {
            return None;
        }
        let (mut n, mut d) = (self.num.clone(), self.den.clone());
        let mut integrators = 0;
        match self.ts_s {
            None => {
                while n.len() > 1 && *n.last()? == 0.0 {
                    n.pop();
                    integrators -= 1;
                }
                while d.len() > 1 && *d.last()? == 0.0 {
                    d.pop();
                    integrators += 1;
                }
                Some(LowFreq {
                    gain: n.last()? / d.last()?,
                    integrators,
                })
            }
            Some(_) => {
                while n.len() > 1 && vanishes_at(&n, 1.0) {
                    n = deflate(&n, 1.0);
                    integrators -= 1;
                }
                while d.len() > 1 && vanishes_at(&d, 1.0) {
                    d = deflate(&d, 1.0);
                    integrators += 1;
                }
                Some(LowFreq {
                    gain: poly_eval_real(&n, 1.0) / poly_eval_real(&d, 1.0),
                    integrators,
                })
            }
        }
    }

    /// DC gain `G(0)` (continuous) or `G(1)` (discrete), as python-control `dcgain` /
    /// MATLAB `dcgain`, after cancelling common factors at `s = 0` (`z = 1`). With a pole
    /// there (an integrator) the result is `±f64::INFINITY`, signed like the low-frequency
    /// asymptote `k/sⁿ` (`+∞` for a positive integrator). A discrete pole counts as being
    /// at `z = 1` when `|den(1)| ≤ 1e-9·Σ|den_i|` (ZOH rounding leaves ~1e-17). A zero
    /// transfer function gives 0.
    pub fn dc_gain(&self) -> f64 {
        match self.low_freq() {
            None => 0.0,
            Some(lf) if lf.integrators > 0 => f64::INFINITY.copysign(lf.gain),
            Some(lf) if lf.integrators < 0 => 0.0,
            Some(lf) => lf.gain,
        }
    }

    /// Series connection `self·other` (python-control `series`, MATLAB `series` / `*`).
    /// No pole–zero cancellation is attempted.
    ///
    /// Errors: [`LtiError::SampleTimeMismatch`] unless both are continuous or both
    /// discrete with the same `Ts`.
    pub fn series(&self, other: &Tf) -> Result<Tf, LtiError> {
        if !same_ts(self.ts_s, other.ts_s) {
            return Err(LtiError::SampleTimeMismatch {
                left: self.ts_s,
                right: other.ts_s,
            });
        }
        Tf::with_ts(
            poly_mul(&self.num, &other.num),
            poly_mul(&self.den, &other.den),
            self.ts_s,
        )
    }

    /// `k·G`.
    ///
    /// Errors: [`LtiError::BadArgument`] for a non-finite `k`.
    pub fn scaled(&self, k: f64) -> Result<Tf, LtiError> {
        if !k.is_finite() {
            return Err(LtiError::BadArgument {
                name: "gain factor",
                value: k,
                requirement: "finite",
            });
        }
        let num: Vec<f64> = self.num.iter().map(|c| c * k).collect();
        Tf::with_ts(num, &self.den, self.ts_s)
    }

    /// Closed loop of `L = self` under unity negative feedback, `L/(1 + L)` =
    /// `num/(den + num)` (python-control `feedback(L, 1)`, MATLAB `feedback(L, 1)`).
    ///
    /// Errors: [`LtiError::IllPosedFeedback`] when `den + num` loses its leading
    /// coefficient (a biproper `L` with `L(∞) = −1`).
    pub fn feedback_unity(&self) -> Result<Tf, LtiError> {
        let den = poly_add(&self.den, &self.num);
        if den[0].abs() <= 1e-12 * abs_sum(&den) {
            return Err(LtiError::IllPosedFeedback);
        }
        Tf::with_ts(&self.num, den, self.ts_s)
    }

    /// Poles: the roots of the denominator (companion-matrix eigenvalues, like
    /// MATLAB / numpy `roots`), in no particular order.
    ///
    /// Errors: [`LtiError::Numerical`] if the eigenvalue iteration fails.
    pub fn poles(&self) -> Result<Vec<Complex<f64>>, LtiError> {
        poly_roots(&self.den)
    }

    /// Zeros: the roots of the numerator (none for a constant numerator).
    ///
    /// Errors: [`LtiError::Numerical`] if the eigenvalue iteration fails.
    pub fn zeros(&self) -> Result<Vec<Complex<f64>>, LtiError> {
        if self.num.iter().all(|&c| c == 0.0) {
            return Ok(Vec::new());
        }
        poly_roots(&self.num)
    }

    /// Asymptotic stability: every pole has `Re p < 0` (continuous) or `|p| < 1`
    /// (discrete). A pole on the boundary (an integrator) is not stable.
    ///
    /// Errors: as [`poles`](Tf::poles).
    pub fn is_stable(&self) -> Result<bool, LtiError> {
        let poles = self.poles()?;
        Ok(match self.ts_s {
            None => poles.iter().all(|p| p.re < 0.0),
            Some(_) => poles.iter().all(|p| p.norm() < 1.0),
        })
    }

    /// State-space realisation in controllable canonical form, as MATLAB `tf2ss` and scipy
    /// `signal.tf2ss`: with `den = [1, a₁, …, aₙ]` and the numerator padded to
    /// `[b₀, b₁, …, bₙ]`,
    /// `A = [[−a₁ … −aₙ], [I_{n−1} 0]]`, `B = e₁`, `C = [b₁ − a₁b₀, …, bₙ − aₙb₀]`,
    /// `D = b₀`. A static gain gives a 0-state system with `D = k`.
    pub fn to_ss(&self) -> Ss {
        let n = self.order();
        let b = pad_front(&self.num, n + 1);
        let mut a = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            a[(0, j)] = -self.den[j + 1];
        }
        for i in 1..n {
            a[(i, i - 1)] = 1.0;
        }
        let mut bv = DVector::<f64>::zeros(n);
        if n > 0 {
            bv[0] = 1.0;
        }
        let c =
            RowDVector::<f64>::from_iterator(n, (0..n).map(|i| b[i + 1] - self.den[i + 1] * b[0]));
        Ss {
            a,
            b: bv,
            c,
            d: b[0],
            ts_s: self.ts_s,
        }
    }

    /// Zero-order-hold discretisation at `ts_s` (MATLAB `c2d(G, Ts, 'zoh')`, scipy
    /// `cont2discrete(..., method='zoh')`): realise in controllable canonical form
    /// ([`to_ss`](Tf::to_ss)), discretise with [`Ss::c2d_zoh`] (matrix exponential),
    /// convert back with [`Ss::to_tf`]. For a strictly proper `G` the numerator's exact
    /// leading zero is stripped, so `num` has `n` coefficients.
    ///
    /// Errors: [`LtiError::NotContinuous`], [`LtiError::BadSampleTime`],
    /// [`LtiError::Numerical`].
    pub fn c2d_zoh(&self, ts_s: f64) -> Result<Tf, LtiError> {
        // The realisation keeps the sample time: `Ss::c2d_zoh` checks both.
        self.to_ss().c2d_zoh(ts_s)?.to_tf()
    }

    /// Unit-step response from rest, `(t, y)` with `t_k = k·Δ` for `k = 0..=⌊t_final/Δ⌋`.
    ///
    /// Continuous: `Δ = dt_s`, computed exactly at the samples by ZOH discretisation at
    /// `dt_s` (a step is piecewise constant, so the ZOH model is exact for it). Discrete:
    /// `Δ = Ts`, by the difference equation ([`forced_response`](Tf::forced_response)),
    /// `dt_s` ignored. `y_0 = D` (the direct feedthrough), as MATLAB `step` and
    /// python-control `step_response`.
    ///
    /// Errors: [`LtiError::BadArgument`] for `t_final_s` not finite and > 0 or (continuous)
    /// `dt_s` not finite and > 0; [`LtiError::TooManySamples`];
    /// [`LtiError::Numerical`] if the response overflows (an unstable system over a long
    /// horizon).
    pub fn step_response(
        &self,
        t_final_s: f64,
        dt_s: f64,
    ) -> Result<(Vec<f64>, Vec<f64>), LtiError> {
        match self.ts_s {
            // Its realisation, discretised at `dt_s`.
            None => self.to_ss().step_response(t_final_s, dt_s),
            // The difference equation.
            Some(ts) => {
                check_positive("t_final_s (s)", t_final_s)?;
                sampled_step(t_final_s, ts, |u| self.forced_response(u))
            }
        }
    }

    /// Response of a discrete system from rest to the input sequence `u` (one value per
    /// sample), by the difference equation
    /// `y_k = Σ_{i=0}^{n} b_i u_{k−i} − Σ_{i=1}^{n} a_i y_{k−i}` with `den = [1, a₁, …, aₙ]`
    /// and the numerator padded to `[b₀, …, bₙ]` (MATLAB `filter(num, den, u)`, scipy
    /// `lfilter`, python-control `forced_response` with zero initial state).
    ///
    /// Errors: [`LtiError::NotDiscrete`], [`LtiError::NonFiniteInput`],
    /// [`LtiError::Numerical`] if the output overflows.
    pub fn forced_response(&self, u: &[f64]) -> Result<Vec<f64>, LtiError> {
        if self.ts_s.is_none() {
            return Err(LtiError::NotDiscrete {
                operation: "forced_response",
            });
        }
        check_input(u)?;
        let n = self.order();
        let b = pad_front(&self.num, n + 1);
        let a = &self.den;
        let mut y = vec![0.0; u.len()];
        for k in 0..u.len() {
            // Summed in this order (b₀u_k, then b_i·u_{k−i} − a_i·y_{k−i} term by term):
            // the rounding of every pinned response depends on it.
            let mut acc = b[0] * u[k];
            for i in 1..=n.min(k) {
                acc += b[i] * u[k - i];
                acc -= a[i] * y[k - i];
            }
            y[k] = acc;
        }
        check_output(&y)?;
        Ok(y)
    }
}

/// The body of both `step_response`s: `(t, y)` of a unit step from rest at
/// `t_k = k·dt_s`, `k = 0..=⌊t_final/dt_s⌋`, `y` from a discrete `forced_response`
/// (called only once the sample count is known to be within [`MAX_SAMPLES`]).
fn sampled_step(
    t_final_s: f64,
    dt_s: f64,
    forced_response: impl FnOnce(&[f64]) -> Result<Vec<f64>, LtiError>,
) -> Result<(Vec<f64>, Vec<f64>), LtiError> {
    let n = sample_count(t_final_s, dt_s)?;
    let y = forced_response(&vec![1.0; n])?;
    Ok((time_vector(n, dt_s), y))
}

fn sample_count(t_final_s: f64, dt_s: f64) -> Result<usize, LtiError> {
    let samples = (t_final_s / dt_s * (1.0 + 1e-12)).floor() + 1.0;
    // Also catches NaN (never the case for validated arguments).
    if samples.is_nan() || samples > MAX_SAMPLES as f64 {
        return Err(LtiError::TooManySamples {
            t_final_s,
            dt_s,
            samples,
            max: MAX_SAMPLES,
        });
    }
    Ok(samples as usize)
}

fn time_vector(n: usize, dt_s: f64) -> Vec<f64> {
    (0..n).map(|k| k as f64 * dt_s).collect()
}

fn check_input(u: &[f64]) -> Result<(), LtiError> {
    match u.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(LtiError::NonFiniteInput { index, value }),
        None => Ok(()),
    }
}

fn check_output(y: &[f64]) -> Result<(), LtiError> {
    match y.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(LtiError::Numerical(format!(
            "the response overflowed at sample {k} (unstable system over a long horizon?)"
        ))),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------------------------------
// State space.

/// A SISO state-space model `x' = A x + B u, y = C x + D u` (continuous, `ts_s = None`)
/// or `x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k` (discrete, `ts_s = Some(Ts)`).
/// Fields are private; [`Ss::new`] checks that `A` is `n×n`, `B` has `n` rows, `C` has `n`
/// columns, everything is finite and `Ts > 0` when given. `n = 0` (a static gain) is
/// allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct Ss {
    a: DMatrix<f64>,
    b: DVector<f64>,
    c: RowDVector<f64>,
    d: f64,
    ts_s: Option<f64>,
}

impl Ss {
    /// A validated state-space model.
    ///
    /// Errors: [`LtiError::DimensionMismatch`], [`LtiError::NonFiniteCoefficient`],
    /// [`LtiError::BadSampleTime`].
    pub fn new(
        a: DMatrix<f64>,
        b: DVector<f64>,
        c: RowDVector<f64>,
        d: f64,
        ts_s: Option<f64>,
    ) -> Result<Ss, LtiError> {
        let n = a.nrows();
        if a.ncols() != n || b.len() != n || c.len() != n {
            return Err(LtiError::DimensionMismatch(format!(
                "A is {}x{}, B has {} rows, C has {} columns; need A n×n, B n×1, C 1×n",
                a.nrows(),
                a.ncols(),
                b.len(),
                c.len()
            )));
        }
        // nalgebra stores column-major; report row-major indices.
        for i in 0..n {
            for j in 0..n {
                let value = a[(i, j)];
                if !value.is_finite() {
                    return Err(LtiError::NonFiniteCoefficient {
                        which: "A",
                        index: i * n + j,
                        value,
                    });
                }
            }
        }
        for (which, v) in [("B", b.as_slice()), ("C", c.as_slice()), ("D", &[d][..])] {
            check_finite_coefficients(which, v)?;
        }
        check_ts(ts_s)?;
        Ok(Ss { a, b, c, d, ts_s })
    }

    /// The state matrix `A` (n×n).
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }
    /// The input vector `B` (n×1).
    pub fn b(&self) -> &DVector<f64> {
        &self.b
    }
    /// The output row `C` (1×n).
    pub fn c(&self) -> &RowDVector<f64> {
        &self.c
    }
    /// The feedthrough `D`.
    pub fn d(&self) -> f64 {
        self.d
    }
    /// Sample time, s; `None` for a continuous system.
    pub fn ts_s(&self) -> Option<f64> {
        self.ts_s
    }
    /// Number of states.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Transfer function `C (xI − A)⁻¹ B + D`. The denominator is `det(xI − A)`; the
    /// numerator uses the matrix-determinant-lemma identity
    /// `C·adj(xI − A)·B = det(xI − A + B C) − det(xI − A)`, so
    /// `num = det(xI − (A − BC)) − det(xI − A) + D·det(xI − A)`; both characteristic
    /// polynomials come from the Faddeev–LeVerrier recursion (fine for low orders). No
    /// minimal realisation is attempted: uncontrollable or unobservable modes remain as
    /// common factors.
    ///
    /// Errors: [`LtiError::Numerical`] on overflow.
    pub fn to_tf(&self) -> Result<Tf, LtiError> {
        let den = char_poly(&self.a);
        let bc = &self.b * &self.c;
        let closed = char_poly(&(&self.a - bc));
        let num: Vec<f64> = closed
            .iter()
            .zip(&den)
            .map(|(p, q)| p - q + self.d * q)
            .collect();
        if num.iter().chain(&den).any(|v| !v.is_finite()) {
            return Err(LtiError::Numerical(
                "characteristic polynomial overflowed".into(),
            ));
        }
        Tf::with_ts(num, den, self.ts_s)
    }

    /// Zero-order-hold discretisation: `[[A_d, B_d], [0, 1]] = expm(Ts·[[A, B], [0, 0]])`,
    /// `C_d = C`, `D_d = D` (MATLAB `c2d(sys, Ts, 'zoh')`, scipy `cont2discrete`), using
    /// nalgebra's Padé scaling-and-squaring `Matrix::exp`.
    ///
    /// Errors: [`LtiError::NotContinuous`], [`LtiError::BadSampleTime`],
    /// [`LtiError::Numerical`] if `Ts·A` or the exponential overflows.
    pub fn c2d_zoh(&self, ts_s: f64) -> Result<Ss, LtiError> {
        if let Some(ts) = self.ts_s {
            return Err(LtiError::NotContinuous {
                operation: "ZOH discretisation",
                ts_s: ts,
            });
        }
        check_ts(Some(ts_s))?;
        let n = self.order();
        if n == 0 {
            return Ok(Ss {
                ts_s: Some(ts_s),
                ..self.clone()
            });
        }
        let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
        m.view_mut((0, 0), (n, n)).copy_from(&(&self.a * ts_s));
        m.view_mut((0, n), (n, 1)).copy_from(&(&self.b * ts_s));
        if m.iter().any(|v| !v.is_finite()) {
            return Err(LtiError::Numerical("Ts·A overflowed".into()));
        }
        let e = m.exp();
        if e.iter().any(|v| !v.is_finite()) {
            return Err(LtiError::Numerical(
                "the matrix exponential overflowed (Ts too long for these dynamics)".into(),
            ));
        }
        Ok(Ss {
            a: e.view((0, 0), (n, n)).into_owned(),
            b: e.view((0, n), (n, 1)).column(0).into_owned(),
            c: self.c.clone(),
            d: self.d,
            ts_s: Some(ts_s),
        })
    }

    /// Response of a discrete system from rest (`x₀ = 0`) to `u` (one value per sample):
    /// `y_k = C x_k + D u_k`, `x_{k+1} = A x_k + B u_k` (python-control `forced_response`,
    /// MATLAB `lsim`).
    ///
    /// Errors: [`LtiError::NotDiscrete`], [`LtiError::NonFiniteInput`],
    /// [`LtiError::Numerical`] if the output overflows.
    pub fn forced_response(&self, u: &[f64]) -> Result<Vec<f64>, LtiError> {
        if self.ts_s.is_none() {
            return Err(LtiError::NotDiscrete {
                operation: "forced_response",
            });
        }
        check_input(u)?;
        let mut x = DVector::<f64>::zeros(self.order());
        let mut y = Vec::with_capacity(u.len());
        for &uk in u {
            y.push(self.c.dot(&x.transpose()) + self.d * uk);
            x = &self.a * &x + &self.b * uk;
        }
        check_output(&y)?;
        Ok(y)
    }

    /// Unit-step response from rest, as [`Tf::step_response`]: continuous systems exactly
    /// at `t_k = k·dt_s` by ZOH at `dt_s`; discrete at `t_k = k·Ts` (`dt_s` ignored).
    ///
    /// Errors: as [`Tf::step_response`].
    pub fn step_response(
        &self,
        t_final_s: f64,
        dt_s: f64,
    ) -> Result<(Vec<f64>, Vec<f64>), LtiError> {
        check_positive("t_final_s (s)", t_final_s)?;
        match self.ts_s {
            Some(ts) => sampled_step(t_final_s, ts, |u| self.forced_response(u)),
            None => {
                check_positive("dt_s (s)", dt_s)?;
                sampled_step(t_final_s, dt_s, |u| self.c2d_zoh(dt_s)?.forced_response(u))
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Frequency domain.

/// Gain and phase margins of a loop transfer function `L` under unity negative feedback,
/// python-control `stability_margins` / `margin` convention. `None` means "no crossing":
/// an infinite gain margin (the phase never reaches −180°) or an undefined phase margin
/// (|L| never crosses 1). See [`margins`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Margins {
    /// `1/|L(jω₁₈₀)|` (absolute, not dB) at the selected phase crossover.
    pub gain_margin: Option<f64>,
    /// `∠L(jω_c) + 180°`, wrapped to [−180°, 180°), at the selected gain crossover.
    pub phase_margin_deg: Option<f64>,
    /// ω₁₈₀, rad/s: where `∠L = −180° (mod 360°)`, i.e. `Im L = 0` and `Re L < 0`.
    pub phase_crossover_rad_s: Option<f64>,
    /// ω_c, rad/s: where `|L| = 1`.
    pub gain_crossover_rad_s: Option<f64>,
    /// The delay margin, s: the pure delay that, added to the loop, takes the phase
    /// margin to 0 at ω_c, `PM(rad)/ω_c` (MATLAB `allmargin`'s `DelayMargin`, which a
    /// discrete loop reports in samples: here seconds for both). `None` without a
    /// positive phase margin.
    pub delay_margin_s: Option<f64>,
}

/// Frequencies the margin grid must cover: magnitudes of the poles and zeros (discrete
/// ones mapped by `s = ln(z)/Ts`, skipping those at `z = 0` and `z = 1`), and the
/// crossovers of the low- and high-frequency asymptotes.
fn characteristic_frequencies(l: &Tf) -> Result<Vec<f64>, LtiError> {
    let mut f = Vec::new();
    let mut roots = l.poles()?;
    roots.extend(l.zeros()?);
    for r in roots {
        let w = match l.ts_s {
            None => r.norm(),
            Some(ts) => {
                if r.norm() < 1e-12 || (r - 1.0).norm() < 1e-8 {
                    continue;
                }
                r.ln().norm() / ts
            }
        };
        if w.is_finite() && w > 0.0 {
            f.push(w);
        }
    }
    if let Some(lf) = l.low_freq()
        && lf.integrators != 0
        && lf.gain != 0.0
    {
        let w = lf.gain.abs().powf(1.0 / lf.integrators as f64) / l.ts_s.unwrap_or(1.0);
        if w.is_finite() && w > 0.0 {
            f.push(w);
        }
    }
    if l.ts_s.is_none() {
        let r = l.den.len() - l.num.len();
        if r > 0 && l.num[0] != 0.0 {
            let w = l.num[0].abs().powf(1.0 / r as f64);
            if w.is_finite() && w > 0.0 {
                f.push(w);
            }
        }
    }
    Ok(f)
}

/// Gain and phase margins of the loop `L = loop_tf` under unity negative feedback,
/// following python-control's `stability_margins` (and `margin`):
///
/// - phase crossovers ω₁₈₀: `Im L(jω) = 0` with `Re L < 0`, i.e. `∠L = −180° mod 360°`;
///   the gain margin there is `1/|L|`. Among several, the one with the smallest
///   `|log GM|` (the one closest to instability, whether above or below 1) is reported;
/// - gain crossovers ω_c: `|L(jω)| = 1`; the phase margin there is
///   `(∠L mod 360°) − 180°`. Among several, the one with the smallest `|PM|` is reported;
/// - ties go to the lowest frequency; `None` when there is no crossing (an infinite GM,
///   resp. no defined PM).
///
/// Continuous systems are searched over the jω axis; discrete ones over `z = e^{jωTs}`,
/// `ω ∈ (0, π/Ts]`, the Nyquist frequency itself counting as a phase crossover when
/// `L(−1) < 0`. The search evaluates the polynomials `Im(N·conj D)` and `|N|² − |D|²`
/// (no poles, so no false sign changes) on a log-spaced grid of 100 points per decade
/// spanning three decades beyond the characteristic frequencies (pole / zero magnitudes
/// and asymptote crossovers), then refines every sign change by Brent's method to a
/// relative 1e-13 in ω. Crossings closer together than the grid spacing (2.3 %) or
/// tangential touches can be missed. A static gain has no crossings.
///
/// Errors: [`LtiError::Numerical`] if a root computation fails.
pub fn margins(loop_tf: &Tf) -> Result<Margins, LtiError> {
    let l = loop_tf;
    let none = Margins {
        gain_margin: None,
        phase_margin_deg: None,
        phase_crossover_rad_s: None,
        gain_crossover_rad_s: None,
        delay_margin_s: None,
    };
    if l.num.iter().all(|&c| c == 0.0) {
        return Ok(none);
    }
    let Some(grid) = MarginGrid::of(l)? else {
        return Ok(none);
    };
    let (phase_x, gain_x) = grid.crossings(l);
    let best_gm = best_gain_margin(l, &phase_x);
    let best_pm = best_phase_margin(l, &gain_x);
    Ok(Margins {
        gain_margin: best_gm.map(|g| g.0),
        phase_margin_deg: best_pm.map(|p| p.0),
        phase_crossover_rad_s: best_gm.map(|g| g.1),
        gain_crossover_rad_s: best_pm.map(|p| p.1),
        delay_margin_s: best_pm
            .filter(|&(pm, wc)| pm > 0.0 && wc > 0.0)
            .map(|(pm, wc)| pm.to_radians() / wc),
    })
}

/// `(N(x), D(x))` of `l` at the point of frequency `w` (`s = jω` or `z = e^{jωTs}`).
fn num_den_at(l: &Tf, w: f64) -> (Complex<f64>, Complex<f64>) {
    let x = l.point(w);
    (poly_eval(&l.num, x), poly_eval(&l.den, x))
}

/// `Im(N·D̄)`: zero where `L` is real (a phase crossover candidate).
fn im_part(l: &Tf, w: f64) -> f64 {
    let (nv, dv) = num_den_at(l, w);
    (nv * dv.conj()).im
}

/// `|N|² − |D|²`: zero where `|L| = 1` (a gain crossover).
fn mag_diff(l: &Tf, w: f64) -> f64 {
    let (nv, dv) = num_den_at(l, w);
    nv.norm_sqr() - dv.norm_sqr()
}

/// The log-spaced grid [`margins`] scans: three decades beyond the characteristic
/// frequencies (to the Nyquist frequency for a discrete loop).
struct MarginGrid {
    w_lo: f64,
    w_hi: f64,
    n: usize,
    ratio: f64,
    /// `π/Ts` for a discrete loop.
    nyquist: Option<f64>,
}

impl MarginGrid {
    /// `None`: a continuous loop without characteristic frequencies (no crossings).
    fn of(l: &Tf) -> Result<Option<MarginGrid>, LtiError> {
        let freqs = characteristic_frequencies(l)?;
        let nyquist = l.ts_s.map(|ts| std::f64::consts::PI / ts);
        let (w_lo, w_hi) = match nyquist {
            None => {
                if freqs.is_empty() {
                    return Ok(None);
                }
                let lo = freqs.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = freqs.iter().copied().fold(0.0, f64::max);
                (lo * 1e-3, hi * 1e3)
            }
            Some(wn) => {
                let lo = freqs.iter().copied().fold(wn, f64::min);
                ((lo * 1e-3).min(wn * 1e-6), wn)
            }
        };
        let decades = (w_hi / w_lo).log10();
        let n = ((decades * MARGIN_POINTS_PER_DECADE).ceil() as usize).clamp(10, 100_000) + 1;
        let ratio = (w_hi / w_lo).powf(1.0 / (n - 1) as f64);
        Ok(Some(MarginGrid {
            w_lo,
            w_hi,
            n,
            ratio,
            nyquist,
        }))
    }

    /// The phase crossovers (`Im L = 0`, the Nyquist frequency last for a discrete loop)
    /// and the gain crossovers (`|L| = 1`): every sign change on the grid, refined by
    /// Brent's method.
    fn crossings(&self, l: &Tf) -> (Vec<f64>, Vec<f64>) {
        let (n, nyquist) = (self.n, self.nyquist);
        let mut phase_x = Vec::new();
        let mut gain_x = Vec::new();
        let mut prev: Option<(f64, f64, f64)> = None;
        for i in 0..n {
            let w = if i == n - 1 {
                self.w_hi
            } else {
                self.w_lo * self.ratio.powi(i as i32)
            };
            let (p, q) = (im_part(l, w), mag_diff(l, w));
            // At the discrete Nyquist point Im L is zero up to rounding: handled separately.
            let last_discrete = nyquist.is_some() && i == n - 1;
            if let Some((w0, p0, q0)) = prev {
                if !last_discrete {
                    if p == 0.0 {
                        phase_x.push(w);
                    } else if p0 * p < 0.0 {
                        phase_x.push(brent(|w| im_part(l, w), w0, w, 1e-13 * w));
                    }
                }
                if q == 0.0 {
                    gain_x.push(w);
                } else if q0 * q < 0.0 {
                    gain_x.push(brent(|w| mag_diff(l, w), w0, w, 1e-13 * w));
                }
            } else {
                if p == 0.0 && !last_discrete {
                    phase_x.push(w);
                }
                if q == 0.0 {
                    gain_x.push(w);
                }
            }
            prev = Some((w, p, q));
        }
        if let Some(wn) = nyquist {
            phase_x.push(wn);
        }
        (phase_x, gain_x)
    }
}

/// `(GM, ω)` of the phase crossover on the negative real axis (away from poles and
/// zeros) whose gain margin is nearest 1 on a log scale.
fn best_gain_margin(l: &Tf, phase_x: &[f64]) -> Option<(f64, f64)> {
    let mut best_gm: Option<(f64, f64)> = None;
    for &w in phase_x {
        let (nv, dv) = num_den_at(l, w);
        let re = (nv * dv.conj()).re;
        if re >= -1e-12 * (nv.norm_sqr() + dv.norm_sqr()) || re.is_nan() {
            continue;
        }
        let gm = dv.norm() / nv.norm();
        if !gm.is_finite() || gm <= 0.0 {
            continue;
        }
        if best_gm.is_none_or(|(g, _)| gm.ln().abs() < g.ln().abs()) {
            best_gm = Some((gm, w));
        }
    }
    best_gm
}

/// `(PM °, ω)` of the gain crossover with the smallest |phase margin|.
fn best_phase_margin(l: &Tf, gain_x: &[f64]) -> Option<(f64, f64)> {
    let mut best_pm: Option<(f64, f64)> = None;
    for &w in gain_x {
        let lv = l.freq_response(w);
        if !(lv.re.is_finite() && lv.im.is_finite()) {
            continue;
        }
        let pm = lv.arg().to_degrees().rem_euclid(360.0) - 180.0;
        if best_pm.is_none_or(|(p, _)| pm.abs() < p.abs()) {
            best_pm = Some((pm, w));
        }
    }
    best_pm
}

/// `n` log-spaced frequencies from `w_min` to `w_max` inclusive (numpy / MATLAB
/// `logspace(log10(w_min), log10(w_max), n)`; the end points are exact).
///
/// Errors: [`LtiError::BadArgument`] unless `0 < w_min < w_max` are finite and `n ≥ 2`.
pub fn logspace(w_min: f64, w_max: f64, n: usize) -> Result<Vec<f64>, LtiError> {
    check_positive("w_min (rad/s)", w_min)?;
    check_positive("w_max (rad/s)", w_max)?;
    if w_max <= w_min {
        return Err(LtiError::BadArgument {
            name: "w_max (rad/s)",
            value: w_max,
            requirement: "above w_min",
        });
    }
    if n < 2 {
        return Err(LtiError::BadArgument {
            name: "number of points",
            value: n as f64,
            requirement: "at least 2",
        });
    }
    let (a, b) = (w_min.log10(), w_max.log10());
    let mut out: Vec<f64> = (0..n)
        .map(|i| 10f64.powf(a + (b - a) * i as f64 / (n - 1) as f64))
        .collect();
    out[0] = w_min;
    out[n - 1] = w_max;
    Ok(out)
}

/// Bode data `(ω rad/s, |G| dB, ∠G deg)` at each frequency of `w` (python-control
/// `bode_plot(..., plot=False)` / MATLAB `bode` values; continuous at `jω`, discrete at
/// `e^{jωTs}`). Magnitude is `20·log10|G|` (−∞ dB at a zero on the axis). The phase is
/// unwrapped independently of the grid: each point takes the branch of `arg G` nearest to
/// the continuous phase `arg k + Σ arg(x − zᵢ) − Σ arg(x − pᵢ)` built from the zeros and
/// poles, so it starts from the low-frequency asymptote (−90° per integrator) as MATLAB
/// shows it, and is continuous in ω wherever `G` has no pole or zero on the axis.
///
/// Errors: [`LtiError::BadArgument`] for a frequency that is not finite and > 0,
/// [`LtiError::PoleOnAxis`] where `G` is infinite, [`LtiError::Numerical`] if the root
/// computation fails.
pub fn bode(sys: &Tf, w: &[f64]) -> Result<Vec<(f64, f64, f64)>, LtiError> {
    for &wi in w {
        check_positive("frequency (rad/s)", wi)?;
    }
    let zeros = sys.zeros()?;
    let poles = sys.poles()?;
    let lead = sys.num.iter().find(|&&c| c != 0.0).copied().unwrap_or(0.0);
    let base = if lead < 0.0 { -180.0 } else { 0.0 };
    let mut out = Vec::with_capacity(w.len());
    for &wi in w {
        let x = sys.point(wi);
        let g = sys.eval(x);
        let mag = g.norm();
        if !mag.is_finite() || mag.is_nan() {
            return Err(LtiError::PoleOnAxis { w_rad_s: wi });
        }
        let track: f64 = base
            + zeros
                .iter()
                .map(|z| (x - z).arg().to_degrees())
                .sum::<f64>()
            - poles
                .iter()
                .map(|p| (x - p).arg().to_degrees())
                .sum::<f64>();
        let principal = g.arg().to_degrees();
        let phase = principal + 360.0 * ((track - principal) / 360.0).round();
        out.push((wi, 20.0 * mag.log10(), phase));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Paper 000, eq. (6): θ/V = 3920/(s(s² + 90 s + 2025)) rad/V.
    fn model6() -> Tf {
        Tf::new([3920.0], [1.0, 90.0, 2025.0, 0.0]).unwrap()
    }

    fn rel_close(a: f64, b: f64, rtol: f64) -> bool {
        (a - b).abs() <= rtol * b.abs()
    }

    /// The real root of ω³ + 2025 ω − 3920 = 0 (Cardano), the gain crossover of model (6).
    fn model6_gain_crossover() -> f64 {
        let (p, q): (f64, f64) = (2025.0, -3920.0);
        let disc = (q * q / 4.0 + p * p * p / 27.0).sqrt();
        (-q / 2.0 + disc).cbrt() + (-q / 2.0 - disc).cbrt()
    }

    #[test]
    fn constructor_normalises_and_strips() {
        let g = Tf::new([0.0, 0.0, 2.0, 4.0], [0.0, 2.0, 6.0, 4.0]).unwrap();
        assert_eq!(g.num(), &[1.0, 2.0]);
        assert_eq!(g.den(), &[1.0, 3.0, 2.0]);
        assert_eq!(g.ts_s(), None);
        assert_eq!(g.order(), 2);
        let z = Tf::new([0.0, 0.0], [1.0, 1.0]).unwrap();
        assert_eq!(z.num(), &[0.0]);
        assert_eq!(z.dc_gain(), 0.0);
        assert_eq!(format!("{}", model6()), "(3920) / (s^3 + 90 s^2 + 2025 s)");
    }

    #[test]
    fn constructor_errors() {
        assert_eq!(
            Tf::new([1.0, 0.0, 0.0], [1.0, 1.0]).unwrap_err(),
            LtiError::NotProper {
                num_degree: 2,
                den_degree: 1
            }
        );
        let msg = Tf::new([1.0, 0.0, 0.0], [1.0, 1.0])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("not proper"), "{msg}");
        assert_eq!(
            Tf::new_discrete([1.0], [1.0, -0.5], 0.0).unwrap_err(),
            LtiError::BadSampleTime { value: 0.0 }
        );
        assert_eq!(
            Tf::new_discrete([1.0], [1.0, -0.5], -0.02).unwrap_err(),
            LtiError::BadSampleTime { value: -0.02 }
        );
        assert!(matches!(
            Tf::new_discrete([1.0], [1.0, -0.5], f64::NAN),
            Err(LtiError::BadSampleTime { .. })
        ));
        assert_eq!(
            Tf::new([] as [f64; 0], [1.0]).unwrap_err(),
            LtiError::EmptyPolynomial { which: "numerator" }
        );
        assert_eq!(
            Tf::new([1.0], [] as [f64; 0]).unwrap_err(),
            LtiError::EmptyPolynomial {
                which: "denominator"
            }
        );
        assert!(matches!(
            Tf::new([1.0, f64::NAN], [1.0, 2.0]),
            Err(LtiError::NonFiniteCoefficient {
                which: "numerator",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            Tf::new([1.0], [f64::INFINITY, 2.0]),
            Err(LtiError::NonFiniteCoefficient {
                which: "denominator",
                index: 0,
                ..
            })
        ));
        assert_eq!(
            Tf::new([1.0], [0.0, 0.0]).unwrap_err(),
            LtiError::ZeroDenominator
        );
        // Serde goes through the same validation.
        let bad: Result<Tf, _> = serde_json::from_str(r#"{"num":[1,2,3],"den":[1,1]}"#);
        assert!(bad.unwrap_err().to_string().contains("not proper"));
        let good: Tf = serde_json::from_str(r#"{"num":[2],"den":[2,1],"ts_s":0.02}"#).unwrap();
        assert_eq!(good, Tf::new_discrete([1.0], [1.0, 0.5], 0.02).unwrap());
        let round: Tf = serde_json::from_str(&serde_json::to_string(&good).unwrap()).unwrap();
        assert_eq!(round, good);
    }

    #[test]
    fn eval_dc_gain_series_feedback() {
        let g = Tf::new([2.0], [1.0, 3.0, 2.0]).unwrap(); // 2/((s+1)(s+2))
        let v = g.freq_response(1.0); // 2/(1 + 3j)
        assert!((v - Complex::new(0.2, -0.6)).norm() < 1e-15);
        assert_eq!(g.dc_gain(), 1.0);
        assert_eq!(model6().dc_gain(), f64::INFINITY);
        let neg = Tf::new([-1.0], [1.0, 0.0]).unwrap();
        assert_eq!(neg.dc_gain(), f64::NEG_INFINITY);
        // s/(s(s+1)): the common s cancels, DC gain 1.
        let canc = Tf::new([1.0, 0.0], [1.0, 1.0, 0.0]).unwrap();
        assert_eq!(canc.dc_gain(), 1.0);
        // Differentiator: 0.
        assert_eq!(Tf::new([1.0, 0.0], [1.0, 1.0]).unwrap().dc_gain(), 0.0);
        // Discrete integrator from ZOH: den(1) is ~1e-17, still counted as a pole at 1.
        let gd = model6().c2d_zoh(0.02).unwrap();
        assert_eq!(gd.dc_gain(), f64::INFINITY);
        let cl = gd.feedback_unity().unwrap();
        assert!((cl.dc_gain() - 1.0).abs() < 1e-12);

        let s = g.series(&model6()).unwrap();
        assert_eq!(s.num(), &[7840.0]);
        assert_eq!(s.den().len(), 6);
        assert!(matches!(
            g.series(&gd),
            Err(LtiError::SampleTimeMismatch {
                left: None,
                right: Some(_)
            })
        ));
        let t = model6().feedback_unity().unwrap();
        assert_eq!(t.num(), &[3920.0]);
        assert_eq!(t.den(), &[1.0, 90.0, 2025.0, 3920.0]);
        assert_eq!(
            Tf::new([-1.0, 0.0], [1.0, 1.0]).unwrap().feedback_unity(),
            Err(LtiError::IllPosedFeedback)
        );
        let mut poles = Tf::new([1.0], [1.0, 3.0, 2.0]).unwrap().poles().unwrap();
        poles.sort_by(|a, b| a.re.total_cmp(&b.re));
        assert!((poles[0] - Complex::new(-2.0, 0.0)).norm() < 1e-12);
        assert!((poles[1] - Complex::new(-1.0, 0.0)).norm() < 1e-12);
        assert!(!model6().is_stable().unwrap());
        assert!(t.is_stable().unwrap());
    }

    /// Pin 1: paper 000 eq. (7), ZOH of model (6) at 20 ms. The reference's 8-digit values
    /// (MATLAB `c2d(tf(3920,[1 90 2025 0]),0.02)`): we get them to < 5e-9.
    #[test]
    fn zoh_of_model6_matches_paper_eq7() {
        let gd = model6().c2d_zoh(0.02).unwrap();
        assert_eq!(gd.ts_s(), Some(0.02));
        let num_ref = [0.00340065, 0.00885098, 0.00138260];
        let den_ref = [1.0, -1.81313932, 0.97843821, -0.16529889];
        assert_eq!(gd.num().len(), 3, "{:?}", gd.num());
        for (x, r) in gd.num().iter().zip(num_ref) {
            assert!((x - r).abs() <= 5e-9, "num {x} vs {r}");
        }
        assert_eq!(gd.den().len(), 4);
        for (x, r) in gd.den().iter().zip(den_ref) {
            assert!((x - r).abs() <= 5e-9, "den {x} vs {r}");
        }
        // Exact denominator: (z − 1)(z − e^{−0.9})².
        let p = (-0.9f64).exp();
        let exact = [1.0, -(1.0 + 2.0 * p), 2.0 * p + p * p, -p * p];
        for (x, r) in gd.den().iter().zip(exact) {
            assert!((x - r).abs() <= 1e-14, "den {x} vs exact {r}");
        }
        assert!(matches!(
            gd.c2d_zoh(0.02),
            Err(LtiError::NotContinuous { .. })
        ));
        assert!(matches!(
            model6().c2d_zoh(-1.0),
            Err(LtiError::BadSampleTime { .. })
        ));
    }

    /// Pin 2: continuous margins of model (6) as the loop. Exact: ω₁₈₀ = 45 rad/s
    /// (−90° − 2·atan(ω/45) = −180°), GM = 45·4050/3920 = 46.49234693877551; ω_c is the
    /// real root of ω³ + 2025ω − 3920 = 0, 1.9322399 rad/s, PM = 90° − 2·atan(ω_c/45)
    /// = 85.082612°. Paper: GM 46.5 at 45 rad/s, PM 85.1° at 1.93 rad/s.
    #[test]
    fn continuous_margins_of_model6() {
        let m = margins(&model6()).unwrap();
        let gm = 45.0 * 4050.0 / 3920.0;
        let wc = model6_gain_crossover();
        let pm = 90.0 - 2.0 * (wc / 45.0).atan().to_degrees();
        assert!(rel_close(m.gain_margin.unwrap(), gm, 1e-6), "{m:?}");
        assert!(
            rel_close(m.phase_crossover_rad_s.unwrap(), 45.0, 1e-6),
            "{m:?}"
        );
        assert!(
            rel_close(m.gain_crossover_rad_s.unwrap(), wc, 1e-6),
            "{m:?}"
        );
        assert!(rel_close(m.phase_margin_deg.unwrap(), pm, 1e-6), "{m:?}");
        assert!((gm - 46.5).abs() < 0.01 && (pm - 85.1).abs() < 0.05 && (wc - 1.93).abs() < 0.01);
        // The refinement reaches ~1e-12.
        assert!(
            rel_close(m.phase_crossover_rad_s.unwrap(), 45.0, 1e-11),
            "{m:?}"
        );
        assert!(
            rel_close(m.gain_crossover_rad_s.unwrap(), wc, 1e-11),
            "{m:?}"
        );
    }

    /// Pin 3: python-control's published discrete case (its margin test suite):
    /// 2/(s(s+1)(s+2)) under ZOH at 0.01 s has GM 2.955761 at 1.403725 rad/s and
    /// PM 32.398492° at 0.749367 rad/s.
    #[test]
    fn python_control_discrete_margins() {
        let g = Tf::new([2.0], [1.0, 3.0, 2.0, 0.0]).unwrap();
        let gd = g.c2d_zoh(0.01).unwrap();
        let m = margins(&gd).unwrap();
        assert!(rel_close(m.gain_margin.unwrap(), 2.955761, 1e-5), "{m:?}");
        assert!(
            rel_close(m.phase_crossover_rad_s.unwrap(), 1.403725, 1e-5),
            "{m:?}"
        );
        assert!(
            rel_close(m.phase_margin_deg.unwrap(), 32.398492, 1e-5),
            "{m:?}"
        );
        assert!(
            rel_close(m.gain_crossover_rad_s.unwrap(), 0.749367, 1e-5),
            "{m:?}"
        );
        // The continuous one for comparison: GM exactly 3 at √2 rad/s.
        let mc = margins(&g).unwrap();
        assert!(rel_close(mc.gain_margin.unwrap(), 3.0, 1e-9), "{mc:?}");
        assert!(rel_close(
            mc.phase_crossover_rad_s.unwrap(),
            2f64.sqrt(),
            1e-9
        ));
    }

    /// Pin 4: the ultimate point of model (6) under ZOH at 20 ms. The discrete loop's
    /// phase crossover is at 32.35 rad/s, where |G| = 1/25.8: Ku = 25.8 V/rad. We get
    /// ω₁₈₀ = 32.351161 rad/s, Ku = 25.805591 V/rad (and PM 83.976° at 1.932117 rad/s).
    #[test]
    fn ultimate_point_of_discrete_model6() {
        let gd = model6().c2d_zoh(0.02).unwrap();
        let m = margins(&gd).unwrap();
        let ku = m.gain_margin.unwrap();
        let w180 = m.phase_crossover_rad_s.unwrap();
        assert!(rel_close(ku, 25.8, 0.005), "Ku = {ku}");
        assert!((w180 - 32.35).abs() < 0.01, "w180 = {w180}");
        // At that frequency the discrete phase is −180° and |L|·Ku = 1.
        let l = gd.freq_response(w180);
        assert!(l.im.abs() < 1e-12 * l.norm() && l.re < 0.0);
        assert!((l.norm() * ku - 1.0).abs() < 1e-12);
        // P control at Ku puts closed-loop poles on the unit circle.
        let cl = gd.scaled(ku).unwrap().feedback_unity().unwrap();
        let rmax = cl
            .poles()
            .unwrap()
            .iter()
            .map(|p| p.norm())
            .fold(0.0, f64::max);
        assert!((rmax - 1.0).abs() < 1e-9, "{rmax}");
    }

    /// Pin 5: closed loop of model (6) with unity feedback, continuous: critically damped
    /// looking, no overshoot, 10–90 % rise time ≈ 1.03 s (paper fig. 6). We get 1.033 s
    /// (1 ms grid, python-control step_info definition; 2 % settling 1.883 s).
    #[test]
    fn closed_loop_rise_time_of_model6() {
        let t = model6().feedback_unity().unwrap();
        let (ts, y) = t.step_response(10.0, 1e-3).unwrap();
        assert_eq!(ts.len(), 10_001);
        let info = crate::control::metrics::step_info(
            &ts,
            &y,
            &crate::control::metrics::StepInfoOptions {
                final_value: Some(t.dc_gain()),
                ..Default::default()
            },
        )
        .unwrap();
        assert!(rel_close(info.rise_time_s, 1.03, 0.03), "{info:?}");
        assert_eq!(info.overshoot_pct, 0.0, "{info:?}");
        assert!((y[y.len() - 1] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn tf_ss_tf_round_trip() {
        let g = Tf::new([2.0, 3.0, 5.0], [1.0, 4.0, 6.0, 4.0]).unwrap();
        let ss = g.to_ss();
        assert_eq!(ss.order(), 3);
        assert_eq!(ss.a()[(0, 0)], -4.0);
        assert_eq!(ss.a()[(1, 0)], 1.0);
        assert_eq!(ss.c()[0], 2.0);
        let back = ss.to_tf().unwrap();
        assert_eq!(back.den().len(), 4);
        assert_eq!(back.num().len(), 3);
        for (x, r) in back.num().iter().zip(g.num()) {
            assert!((x - r).abs() < 1e-12, "{:?}", back.num());
        }
        for (x, r) in back.den().iter().zip(g.den()) {
            assert!((x - r).abs() < 1e-12, "{:?}", back.den());
        }
        // Biproper with feedthrough.
        let g = Tf::new_discrete([2.0, -1.0], [1.0, -0.5], 0.1).unwrap();
        let ss = g.to_ss();
        assert_eq!(ss.d(), 2.0);
        let back = ss.to_tf().unwrap();
        assert!((back.num()[0] - 2.0).abs() < 1e-15 && (back.num()[1] + 1.0).abs() < 1e-15);
        assert_eq!(back.ts_s(), Some(0.1));
        // Static gain.
        let k = Tf::gain(3.0, None).unwrap();
        assert_eq!(k.to_ss().order(), 0);
        assert_eq!(k.to_ss().to_tf().unwrap(), k);
        assert_eq!(k.c2d_zoh(0.1).unwrap().ts_s(), Some(0.1));
        // A non-canonical realisation: diagonal A = diag(−1, −2), B = [1, 1], C = [1, −1]
        // gives 1/(s+1) − 1/(s+2) = 1/(s² + 3s + 2).
        let ss = Ss::new(
            DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -2.0]),
            DVector::from_vec(vec![1.0, 1.0]),
            RowDVector::from_vec(vec![1.0, -1.0]),
            0.0,
            None,
        )
        .unwrap();
        let tf = ss.to_tf().unwrap();
        assert_eq!(tf.num(), &[1.0]);
        assert_eq!(tf.den(), &[1.0, 3.0, 2.0]);
        assert!(matches!(
            Ss::new(
                DMatrix::zeros(2, 2),
                DVector::zeros(3),
                RowDVector::zeros(2),
                0.0,
                None
            ),
            Err(LtiError::DimensionMismatch(_))
        ));
        assert!(matches!(
            Ss::new(
                DMatrix::from_element(1, 1, f64::NAN),
                DVector::zeros(1),
                RowDVector::zeros(1),
                0.0,
                None
            ),
            Err(LtiError::NonFiniteCoefficient { which: "A", .. })
        ));
    }

    /// A first-order discrete system by hand: y_k = 0.5 y_{k−1} + 0.5 u_{k−1}, i.e.
    /// G(z) = 0.5/(z − 0.5): unit step gives 0, 0.5, 0.75, 0.875, 0.9375.
    #[test]
    fn first_order_discrete_step_by_hand() {
        let g = Tf::new_discrete([0.5], [1.0, -0.5], 0.1).unwrap();
        let (t, y) = g.step_response(0.4, 123.0).unwrap();
        assert_eq!(t.len(), 5);
        assert!((t[4] - 0.4).abs() < 1e-15);
        let expected = [0.0, 0.5, 0.75, 0.875, 0.9375];
        for (a, b) in y.iter().zip(expected) {
            assert!((a - b).abs() < 1e-15, "{y:?}");
        }
        // The state-space form agrees.
        let (_, y2) = g.to_ss().step_response(0.4, 0.0).unwrap();
        for (a, b) in y2.iter().zip(expected) {
            assert!((a - b).abs() < 1e-15, "{y2:?}");
        }
        // Forced response to an impulse: 0, 0.5, 0.25, 0.125.
        let y = g.forced_response(&[1.0, 0.0, 0.0, 0.0]).unwrap();
        assert_eq!(y, vec![0.0, 0.5, 0.25, 0.125]);
        assert!(matches!(
            g.forced_response(&[1.0, f64::NAN]),
            Err(LtiError::NonFiniteInput { index: 1, .. })
        ));
        assert!(matches!(
            model6().forced_response(&[1.0]),
            Err(LtiError::NotDiscrete { .. })
        ));
        assert!(matches!(
            g.step_response(0.0, 0.1),
            Err(LtiError::BadArgument { .. })
        ));
        assert!(matches!(
            model6().step_response(1.0, 0.0),
            Err(LtiError::BadArgument { .. })
        ));
        assert!(matches!(
            model6().step_response(1e6, 1e-6),
            Err(LtiError::TooManySamples { .. })
        ));
        // Continuous first order 1/(s+1): exact 1 − e^{−t} at the samples.
        let (t, y) = Tf::new([1.0], [1.0, 1.0])
            .unwrap()
            .step_response(2.0, 0.5)
            .unwrap();
        for (ti, yi) in t.iter().zip(&y) {
            assert!((yi - (1.0 - (-ti).exp())).abs() < 1e-14);
        }
        // Model (6) step from the reference's closed form: K ωn² = 3920, ωn = 45,
        // y = (3920/2025)(t − 2/45 + (t + 2/45) e^{−45 t}).
        let (t, y) = model6().step_response(1.0, 0.02).unwrap();
        for (ti, yi) in t.iter().zip(&y) {
            let w = 45.0;
            let exact = 3920.0 / 2025.0 * (ti - 2.0 / w + (ti + 2.0 / w) * (-w * ti).exp());
            assert!((yi - exact).abs() < 1e-12, "{ti}: {yi} vs {exact}");
        }
    }

    #[test]
    fn bode_and_logspace() {
        let w = logspace(0.1, 1000.0, 5).unwrap();
        assert_eq!(w.len(), 5);
        assert_eq!(w[0], 0.1);
        assert_eq!(w[4], 1000.0);
        assert!((w[1] - 1.0).abs() < 1e-12);
        assert!(logspace(0.0, 1.0, 5).is_err());
        assert!(logspace(1.0, 1.0, 5).is_err());
        assert!(logspace(1.0, 10.0, 1).is_err());

        // Model (6): −90° at low frequency, −180° at 45 rad/s, → −270°.
        let b = bode(&model6(), &[1e-3, 45.0, 1e4]).unwrap();
        assert!((b[0].2 + 90.0).abs() < 0.01, "{b:?}");
        assert!((b[1].2 + 180.0).abs() < 1e-9, "{b:?}");
        assert!((b[2].2 + 270.0).abs() < 1.0, "{b:?}");
        // |G(j45)| = 3920/182250 → dB.
        assert!((b[1].1 - 20.0 * (3920.0f64 / 182250.0).log10()).abs() < 1e-12);
        // 1/s³: −270° (not +90°) everywhere.
        let i3 = Tf::new([1.0], [1.0, 0.0, 0.0, 0.0]).unwrap();
        for (_, _, ph) in bode(&i3, &[0.1, 1.0, 10.0]).unwrap() {
            assert!((ph + 270.0).abs() < 1e-9, "{ph}");
        }
        // Discrete model: phase continues past −180° without wrapping.
        let gd = model6().c2d_zoh(0.02).unwrap();
        let b = bode(&gd, &logspace(0.01, 150.0, 4000).unwrap()).unwrap();
        for pair in b.windows(2) {
            assert!((pair[1].2 - pair[0].2).abs() < 5.0, "{pair:?}");
        }
        assert!(b[3999].2 < -250.0, "{:?}", b[3999]);
        // A pole on the axis is an error, not NaN.
        assert!(matches!(
            bode(&Tf::new([1.0], [1.0, 0.0, 1.0]).unwrap(), &[1.0]),
            Err(LtiError::PoleOnAxis { .. })
        ));
        assert!(bode(&model6(), &[-1.0]).is_err());
    }

    #[test]
    fn margins_edge_cases() {
        // Static gain: no crossings.
        let k = Tf::gain(2.0, None).unwrap();
        let m = margins(&k).unwrap();
        assert_eq!(m.gain_margin, None);
        assert_eq!(m.phase_margin_deg, None);
        // First order 10/(s+1): gain crossover only, PM = 180 − atan(√99) ≈ 95.7°.
        let g = Tf::new([10.0], [1.0, 1.0]).unwrap();
        let m = margins(&g).unwrap();
        assert_eq!(m.gain_margin, None);
        assert_eq!(m.phase_crossover_rad_s, None);
        let wc = 99f64.sqrt();
        assert!(rel_close(m.gain_crossover_rad_s.unwrap(), wc, 1e-10));
        assert!(rel_close(
            m.phase_margin_deg.unwrap(),
            180.0 - wc.atan().to_degrees(),
            1e-10
        ));
        // Unstable by gain: 100× model (6) (GM 46.5) gives GM < 1 and a negative PM.
        let hot = model6().scaled(100.0).unwrap();
        let m = margins(&hot).unwrap();
        assert!(m.gain_margin.unwrap() < 1.0);
        assert!(m.phase_margin_deg.unwrap() < 0.0);
        // Discrete k/z: phase reaches −180° exactly at Nyquist; GM = 1/k there.
        let d = Tf::new_discrete([0.5], [1.0, 0.0], 0.1).unwrap();
        let m = margins(&d).unwrap();
        assert!(rel_close(m.gain_margin.unwrap(), 2.0, 1e-12), "{m:?}");
        assert!(rel_close(
            m.phase_crossover_rad_s.unwrap(),
            std::f64::consts::PI / 0.1,
            1e-12
        ));
        assert_eq!(m.phase_margin_deg, None);
    }
}

/// The private helpers at their edges, each against a value worked out by hand (issue
/// 12: mutants of these survived the public tests, where a sign flip cancels in
/// `num/den` or a helper's remainder is never read).
#[cfg(test)]
mod helper_tests {
    use super::*;

    /// Paper 000, eq. (6): θ/V = 3920/(s(s² + 90 s + 2025)) rad/V.
    fn model6() -> Tf {
        Tf::new([3920.0], [1.0, 90.0, 2025.0, 0.0]).unwrap()
    }

    #[test]
    fn the_time_bases_are_named_in_a_mismatch() {
        let msg = LtiError::SampleTimeMismatch {
            left: None,
            right: Some(0.02),
        }
        .to_string();
        assert_eq!(
            msg,
            "cannot combine systems with different time bases: continuous and discrete \
             with Ts = 0.02 s"
        );
    }

    #[test]
    fn sample_times_are_the_same_within_1e_12_relative() {
        assert!(same_ts(None, None));
        assert!(same_ts(Some(0.02), Some(0.02)));
        // 1e-12 relative: 0.02·(1 + 5e-13) is the same period, 0.02·(1 + 2e-12) is not.
        assert!(same_ts(Some(0.02), Some(0.02 * (1.0 + 5e-13))));
        assert!(!same_ts(Some(0.02), Some(0.02 * (1.0 + 2e-12))));
        assert!(!same_ts(Some(0.02), Some(0.021)));
        assert!(!same_ts(Some(0.021), Some(0.02)));
        assert!(!same_ts(Some(0.02), None));
        assert!(!same_ts(None, Some(0.02)));
        // Through `series`: two discrete systems at one period combine.
        let a = Tf::new_discrete([1.0], [1.0, -0.5], 0.02).unwrap();
        let b = Tf::new_discrete([2.0], [1.0, -0.25], 0.02).unwrap();
        let ab = a.series(&b).unwrap();
        assert_eq!(ab.num(), &[2.0]);
        assert_eq!(ab.den(), &[1.0, -0.75, 0.125]);
        assert_eq!(ab.ts_s(), Some(0.02));
        let c = Tf::new_discrete([1.0], [1.0, -0.5], 0.04).unwrap();
        assert_eq!(
            a.series(&c),
            Err(LtiError::SampleTimeMismatch {
                left: Some(0.02),
                right: Some(0.04)
            })
        );
    }

    #[test]
    fn polynomials_evaluate_by_horner() {
        // p(x) = 2x² − 3x + 5 at x = 1 + 2j: 2(−3 + 4j) − 3(1 + 2j) + 5 = −4 + 2j.
        let p = [2.0, -3.0, 5.0];
        let v = poly_eval(&p, Complex::new(1.0, 2.0));
        assert_eq!(v, Complex::new(-4.0, 2.0));
        // At x = 3: 18 − 9 + 5 = 14; at x = 0.5: 0.5 − 1.5 + 5 = 4.
        assert_eq!(poly_eval_real(&p, 3.0), 14.0);
        assert_eq!(poly_eval_real(&p, 0.5), 4.0);
        assert_eq!(poly_eval_real(&[7.0], 3.0), 7.0);
        // Through `eval`: (s + 2)/(s² + 3s + 5) at s = 1 + 2j is (3 + 2j)/(5 + 10j)
        // = (3 + 2j)(5 − 10j)/125 = (35 − 20j)/125.
        let g = Tf::new([1.0, 2.0], [1.0, 3.0, 5.0]).unwrap();
        let e = g.eval(Complex::new(1.0, 2.0));
        assert!((e - Complex::new(0.28, -0.16)).norm() < 1e-15, "{e}");
    }

    #[test]
    fn polynomials_multiply_and_add_term_by_term() {
        // (x + 1)(x + 2) = x² + 3x + 2; (2x − 1)(x² + x + 3) = 2x³ + x² + 5x − 3.
        assert_eq!(poly_mul(&[1.0, 1.0], &[1.0, 2.0]), vec![1.0, 3.0, 2.0]);
        assert_eq!(
            poly_mul(&[2.0, -1.0], &[1.0, 1.0, 3.0]),
            vec![2.0, 1.0, 5.0, -3.0]
        );
        assert_eq!(poly_mul(&[3.0], &[1.0, -2.0]), vec![3.0, -6.0]);
        // Aligned at the constant term: (x² + 2x + 3) + (4x + 5) = x² + 6x + 8.
        assert_eq!(poly_add(&[1.0, 2.0, 3.0], &[4.0, 5.0]), vec![1.0, 6.0, 8.0]);
        assert_eq!(poly_add(&[4.0, 5.0], &[1.0, 2.0, 3.0]), vec![1.0, 6.0, 8.0]);
        assert_eq!(pad_front(&[1.0, 2.0], 4), vec![0.0, 0.0, 1.0, 2.0]);
        assert_eq!(strip_leading_zeros(&[0.0, 0.0, 3.0, 0.0]), vec![3.0, 0.0]);
        assert_eq!(strip_leading_zeros(&[0.0, 0.0]), vec![0.0]);
    }

    #[test]
    fn deflation_divides_out_a_root() {
        // (x − 1)(x² + 2x + 3) = x³ + x² + x − 3: the quotient by x − 1 is x² + 2x + 3.
        assert_eq!(deflate(&[1.0, 1.0, 1.0, -3.0], 1.0), vec![1.0, 2.0, 3.0]);
        // (2x + 4)(x − 0.5) = 2x² + 3x − 2, by x − 0.5: 2x + 4.
        assert_eq!(deflate(&[2.0, 3.0, -2.0], 0.5), vec![2.0, 4.0]);
        // A constant has no root to divide out: the quotient is 0.
        assert_eq!(deflate(&[5.0], 1.0), vec![0.0]);
        // The remainder is dropped: (x² + 1) / (x − 1) = x + 1, remainder 2.
        assert_eq!(deflate(&[1.0, 0.0, 1.0], 1.0), vec![1.0, 1.0]);
    }

    #[test]
    fn a_root_is_a_value_small_against_the_coefficients() {
        assert_eq!(abs_sum(&[1.0, -2.0, 3.0]), 6.0);
        assert_eq!(abs_sum(&[]), 0.0);
        // x² − 1 vanishes at 1; x² − 1 + 1e-8 does not (1e-8 > 1e-9 · 2).
        assert!(vanishes_at(&[1.0, 0.0, -1.0], 1.0));
        assert!(vanishes_at(&[1.0, 0.0, -1.0 + 1e-10], 1.0));
        assert!(!vanishes_at(&[1.0, 0.0, -1.0 + 1e-8], 1.0));
        assert!(!vanishes_at(&[1.0, 0.0, 1.0], 1.0));
        // The all-zero polynomial vanishes everywhere.
        assert!(vanishes_at(&[0.0, 0.0], 1.0));
        // Relative: 1e6·(x − 1) + 1e-4 vanishes at 1 (1e-4 ≤ 1e-9 · 2e6 = 2e-3).
        assert!(vanishes_at(&[1e6, -1e6 + 1e-4], 1.0));
        // At 0 (the continuous case's root): x + 1 does not vanish, x does.
        assert!(!vanishes_at(&[1.0, 1.0], 0.0));
        assert!(vanishes_at(&[1.0, 0.0], 0.0));
    }

    #[test]
    fn trailing_zero_coefficients_are_exact_zero_roots() {
        // 2x² has the root 0 twice, exactly; x³ − 3x² + 2x = x(x − 1)(x − 2).
        assert_eq!(
            poly_roots(&[2.0, 0.0, 0.0]).unwrap(),
            vec![Complex::new(0.0, 0.0); 2]
        );
        let mut r = poly_roots(&[1.0, -3.0, 2.0, 0.0]).unwrap();
        assert_eq!(r[0], Complex::new(0.0, 0.0));
        r.sort_by(|a, b| a.re.total_cmp(&b.re));
        assert!((r[1] - Complex::new(1.0, 0.0)).norm() < 1e-12, "{r:?}");
        assert!((r[2] - Complex::new(2.0, 0.0)).norm() < 1e-12, "{r:?}");
        // Not monic: 2x² − 6x + 4 = 2(x − 1)(x − 2), by its companion matrix.
        let mut r = poly_roots(&[2.0, -6.0, 4.0]).unwrap();
        r.sort_by(|a, b| a.re.total_cmp(&b.re));
        assert!((r[0] - Complex::new(1.0, 0.0)).norm() < 1e-12, "{r:?}");
        assert!((r[1] - Complex::new(2.0, 0.0)).norm() < 1e-12, "{r:?}");
        // 2x − 8: one root by division; the zero polynomial and a constant have none.
        assert_eq!(
            poly_roots(&[2.0, -8.0]).unwrap(),
            vec![Complex::new(4.0, 0.0)]
        );
        assert_eq!(poly_roots(&[0.0, 0.0]).unwrap(), vec![]);
        assert_eq!(poly_roots(&[0.0, 3.0]).unwrap(), vec![]);
    }

    #[test]
    fn the_characteristic_polynomial_is_det_zi_minus_a() {
        // [[1, 2], [3, 4]]: z² − 5z − 2.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(char_poly(&a), vec![1.0, -5.0, -2.0]);
        // [[2, 1, 0], [0, 3, 1], [1, 0, 4]]: (z − 2)(z − 3)(z − 4) − 1 = z³ − 9z² + 26z − 25,
        // by cofactors along the first row.
        let a = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, 0.0, 0.0, 3.0, 1.0, 1.0, 0.0, 4.0]);
        let c = char_poly(&a);
        for (got, want) in c.iter().zip([1.0, -9.0, 26.0, -25.0]) {
            assert!((got - want).abs() < 1e-12, "{c:?}");
        }
        assert_eq!(c.len(), 4);
        // A 1×1 matrix [7]: z − 7.
        assert_eq!(
            char_poly(&DMatrix::from_element(1, 1, 7.0)),
            vec![1.0, -7.0]
        );
    }

    /// Brent's method to its tolerance, and in the number of evaluations it takes (our
    /// own output, pinned to catch change: its interpolation steps are what make it
    /// converge superlinearly, 9 evaluations where bisection would take 47, and a
    /// slower variant still finds the root).
    #[test]
    fn brent_finds_the_root_in_its_bracket() {
        use std::cell::Cell;
        let calls = Cell::new(0);
        let f = |x: f64| {
            calls.set(calls.get() + 1);
            x * x * x - 2.0
        };
        let r = brent(f, 0.0, 2.0, 1e-14);
        assert!((r - 2f64.cbrt()).abs() < 2e-14, "{r}");
        assert_eq!(calls.get(), 9);
        // The bracket given either way round.
        calls.set(0);
        let r = brent(f, 2.0, 0.0, 1e-14);
        assert!((r - 2f64.cbrt()).abs() < 2e-14, "{r}");
        assert_eq!(calls.get(), 9);
        // x² − 2: no float is its root exactly, so only the tolerance ends the search
        // (x³ − 2 above happens to reach an exact zero).
        calls.set(0);
        let g = |x: f64| {
            calls.set(calls.get() + 1);
            x * x - 2.0
        };
        let r = brent(g, 0.0, 2.0, 1e-12);
        assert!((r - 2f64.sqrt()).abs() < 1e-12, "{r}");
        assert_eq!(calls.get(), 9);
        // Two more, whose counts the interpolation's mutants change (to 58 each):
        // e^x − 5 on [0, 5] in 13, cos x − x on [0, 1] in 8 (the Dottie number).
        for (f, a, b, root, n) in [
            (
                (|x: f64| x.exp() - 5.0) as fn(f64) -> f64,
                0.0,
                5.0,
                5f64.ln(),
                13,
            ),
            (|x: f64| x.cos() - x, 0.0, 1.0, 0.739_085_133_215_160_6, 8),
        ] {
            calls.set(0);
            let r = brent(
                |x| {
                    calls.set(calls.get() + 1);
                    f(x)
                },
                a,
                b,
                1e-12,
            );
            assert!((r - root).abs() < 1e-12, "{r} vs {root}");
            assert_eq!(calls.get(), n, "{root}");
        }
        // A straight line: the secant step lands on the root at once.
        let r = brent(|x| 3.0 * x - 1.0, 0.0, 1.0, 1e-15);
        assert!((r - 1.0 / 3.0).abs() < 1e-15, "{r}");
        // A root at an end of the bracket is that end.
        assert_eq!(brent(|x| x - 1.0, 0.0, 1.0, 1e-12), 1.0);
        // cos on [1, 2]: π/2 to a coarse tolerance is within it.
        let r = brent(f64::cos, 1.0, 2.0, 1e-6);
        assert!((r - std::f64::consts::FRAC_PI_2).abs() < 1e-6, "{r}");
    }

    #[test]
    fn polynomials_are_written_as_python_control_prints_them() {
        assert_eq!(
            format_poly(&[1.0, -2.0, 0.0, 3.5], 's'),
            "s^3 - 2 s^2 + 3.5"
        );
        assert_eq!(format_poly(&[-1.0, 1.0], 'z'), "-z + 1");
        assert_eq!(format_poly(&[-3.0, 0.0, 0.0], 's'), "-3 s^2");
        assert_eq!(format_poly(&[2.5, -1.0], 's'), "2.5 s - 1");
        assert_eq!(format_poly(&[1.0, 0.0], 'z'), "z");
        assert_eq!(format_poly(&[1.0, -1.0, 0.0], 'z'), "z^2 - z");
        assert_eq!(format_poly(&[2.0], 's'), "2");
        assert_eq!(format_poly(&[-1.0], 's'), "-1");
        assert_eq!(format_poly(&[0.0], 's'), "0");
        let g = Tf::new_discrete([0.5, 0.0], [1.0, -1.5, 0.5], 0.02).unwrap();
        assert_eq!(g.to_string(), "(0.5 z) / (z^2 - 1.5 z + 0.5), Ts = 0.02 s");
    }

    #[test]
    fn zeros_are_the_numerators_roots() {
        // (2s + 4)/(s² + 3s + 2): the zero −2; a constant numerator has none, nor a zero
        // transfer function.
        let g = Tf::new([2.0, 4.0], [1.0, 3.0, 2.0]).unwrap();
        assert_eq!(g.zeros().unwrap(), vec![Complex::new(-2.0, 0.0)]);
        assert_eq!(Tf::new([3.0], [1.0, 1.0]).unwrap().zeros().unwrap(), vec![]);
        assert_eq!(Tf::new([0.0], [1.0, 1.0]).unwrap().zeros().unwrap(), vec![]);
    }

    #[test]
    fn stability_needs_every_pole_strictly_inside() {
        let d = |den: &[f64]| {
            Tf::new_discrete([1.0], den, 0.02)
                .unwrap()
                .is_stable()
                .unwrap()
        };
        assert!(d(&[1.0, -0.5]));
        assert!(d(&[1.0, 0.99]));
        // On the unit circle (an integrator, z = −1) or outside: not stable.
        assert!(!d(&[1.0, -1.0]));
        assert!(!d(&[1.0, 1.0]));
        assert!(!d(&[1.0, 1.5]));
        let c = |den: &[f64]| Tf::new([1.0], den).unwrap().is_stable().unwrap();
        assert!(c(&[1.0, 3.0, 2.0]));
        // On the imaginary axis (s = 0, s = ±j) or right of it: not stable.
        assert!(!c(&[1.0, 0.0]));
        assert!(!c(&[1.0, 0.0, 1.0]));
        assert!(!c(&[1.0, -1.0]));
    }

    #[test]
    fn a_run_may_have_ten_million_samples_and_no_more() {
        assert_eq!(sample_count(9_999_999.0, 1.0), Ok(10_000_000));
        assert!(matches!(
            sample_count(10_000_000.0, 1.0),
            Err(LtiError::TooManySamples {
                max: MAX_SAMPLES,
                ..
            })
        ));
        // t_final a whole number of steps, up to rounding: 0.3/0.1 is 2.9999999999999996.
        assert_eq!(sample_count(0.3, 0.1), Ok(4));
    }

    #[test]
    fn an_overflowing_response_is_an_error_that_says_where() {
        // 1/(z − 1e10): y_k = Σ 1e10^i, past f64::MAX (1.8e308) at k = 32.
        let g = Tf::new_discrete([1.0], [1.0, -1e10], 1.0).unwrap();
        let e = g.step_response(100.0, 1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "numerical failure: the response overflowed at sample 32 (unstable system over a \
             long horizon?)"
        );
        let ss = g.to_ss();
        assert_eq!(
            Tf::new_discrete([0.5], [1.0, -0.5], 0.1)
                .unwrap()
                .to_ss()
                .ts_s(),
            Some(0.1)
        );
        assert!(matches!(
            ss.step_response(100.0, 1.0),
            Err(LtiError::Numerical(_))
        ));
    }

    /// The frequencies the margin grid is built around, worked out by hand.
    #[test]
    fn characteristic_frequencies_are_the_roots_and_the_asymptotes() {
        let sorted = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v
        };
        let close = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9 * y)
        };
        // Model (6): the pole at 0 has no frequency; the double pole at −45 gives 45
        // twice; the low-frequency asymptote 1.9358/s crosses 1 at 3920/2025 rad/s; the
        // high-frequency one 3920/s³ at 3920^(1/3).
        let f = sorted(characteristic_frequencies(&model6()).unwrap());
        let want = [3920.0 / 2025.0, 3920f64.cbrt(), 45.0, 45.0];
        assert!(close(&f, &want), "{f:?}");
        // 0.5(z + 1)/((z − 1)(z − 0.5)) at Ts = 0.1: the pole at 1 is skipped; 0.5 gives
        // |ln 0.5|/0.1, the zero at −1 gives |jπ|/0.1; the integrator's gain
        // n(1)/((z − 0.5) at 1) = 1/0.5 = 2 gives 2/0.1.
        let g = Tf::new_discrete([0.5, 0.5], [1.0, -1.5, 0.5], 0.1).unwrap();
        let f = sorted(characteristic_frequencies(&g).unwrap());
        let want = [2f64.ln() / 0.1, 20.0, std::f64::consts::PI / 0.1];
        assert!(close(&f, &want), "{f:?}");
        // A pole at z = 0 (a delay) has no frequency; no integrator, no asymptote.
        let g = Tf::new_discrete([1.0], [1.0, -0.5, 0.0], 0.1).unwrap();
        let f = characteristic_frequencies(&g).unwrap();
        assert!(close(&f, &[2f64.ln() / 0.1]), "{f:?}");
        // A continuous differentiator s/(s + 2): the pole 2, the zero at 0 skipped, the
        // low-frequency asymptote s/2 crosses 1 at 2 (a negative count of integrators).
        let g = Tf::new([1.0, 0.0], [1.0, 2.0]).unwrap();
        let f = sorted(characteristic_frequencies(&g).unwrap());
        assert!(close(&f, &[2.0, 2.0]), "{f:?}");
        // 8/(s + 2)²: poles 2, 2, and the high-frequency 8/s² at √8; no integrator.
        let g = Tf::new([8.0], [1.0, 4.0, 4.0]).unwrap();
        let f = sorted(characteristic_frequencies(&g).unwrap());
        assert!(close(&f, &[2.0, 2.0, 8f64.sqrt()]), "{f:?}");
        // 4/s²: two integrators, the low-frequency asymptote 4/s² crosses 1 at 4^(1/2),
        // and so does the high-frequency one (the same).
        let g = Tf::new([4.0], [1.0, 0.0, 0.0]).unwrap();
        let f = characteristic_frequencies(&g).unwrap();
        assert!(close(&f, &[2.0, 2.0]), "{f:?}");
        // A static gain has none.
        assert!(
            characteristic_frequencies(&Tf::gain(2.0, None).unwrap())
                .unwrap()
                .is_empty()
        );
    }

    /// The grid the margins are searched on: three decades beyond the characteristic
    /// frequencies, 100 points a decade; a discrete one from a millionth of the Nyquist
    /// frequency (or three decades below the lowest) up to it.
    #[test]
    fn the_margin_grid_spans_three_decades_beyond() {
        let g = MarginGrid::of(&model6()).unwrap().expect("a grid");
        let (lo, hi) = (3920.0 / 2025.0 * 1e-3, 45.0e3);
        assert!((g.w_lo - lo).abs() <= 1e-15 * lo && (g.w_hi - hi).abs() <= 1e-12 * hi);
        // log10(hi/lo) = 7.366 decades: 737 intervals, 738 points.
        assert_eq!(g.n, 738);
        assert!((g.ratio.powi(737) * g.w_lo - hi).abs() <= 1e-9 * hi);
        assert_eq!(g.nyquist, None);
        // Discrete, Ts = 0.1 (Nyquist π/0.1 = 31.4 rad/s), lowest frequency |ln 0.5|/0.1 =
        // 6.93: from min(6.93e-3, 31.4e-6) = 31.4e-6, six decades.
        let d = Tf::new_discrete([0.5, 0.5], [1.0, -1.5, 0.5], 0.1).unwrap();
        let g = MarginGrid::of(&d).unwrap().expect("a grid");
        let wn = std::f64::consts::PI / 0.1;
        assert_eq!(g.nyquist, Some(wn));
        assert_eq!(g.w_hi, wn);
        assert!((g.w_lo - wn * 1e-6).abs() <= 1e-15 * wn);
        assert!((600..=602).contains(&g.n), "{}", g.n);
        assert!((g.ratio.powi(g.n as i32 - 1) * g.w_lo - wn).abs() <= 1e-9 * wn);
        // A slow discrete pole, 0.99999 at Ts = 0.1 (1.00001e-4 rad/s): three decades
        // below it, under a millionth of the Nyquist frequency.
        let slow = Tf::new_discrete([1.0], [1.0, -0.99999], 0.1).unwrap();
        let g = MarginGrid::of(&slow).unwrap().expect("a grid");
        let lo = -(0.99999f64.ln()) / 0.1 * 1e-3;
        assert!((g.w_lo - lo).abs() <= 1e-12 * lo, "{} vs {lo}", g.w_lo);
        // A continuous static gain has no grid (no crossings).
        assert!(
            MarginGrid::of(&Tf::gain(2.0, None).unwrap())
                .unwrap()
                .is_none()
        );
    }

    /// The crossings found on the grid, refined: model (6)'s phase crossover is where
    /// Im(N·D̄) = −3920·ω(2025 − ω²) vanishes, ω = 45; its gain crossover where
    /// |D|² = 8100ω⁴ + ω²(2025 − ω²)² = ω²(ω² + 2025)² equals 3920², the real root of
    /// ω³ + 2025ω − 3920 = 0. A discrete loop's list of phase crossovers ends with the
    /// Nyquist frequency.
    #[test]
    fn the_crossings_are_refined_to_the_roots() {
        let l = model6();
        let g = MarginGrid::of(&l).unwrap().expect("a grid");
        let (phase_x, gain_x) = g.crossings(&l);
        assert_eq!(phase_x.len(), 1, "{phase_x:?}");
        assert!((phase_x[0] - 45.0).abs() < 1e-11, "{phase_x:?}");
        assert_eq!(gain_x.len(), 1, "{gain_x:?}");
        assert!(
            (l.freq_response(gain_x[0]).norm() - 1.0).abs() < 1e-12,
            "{gain_x:?}"
        );
        // Refined to 1e-13 relative: the grid's own points are 2.3 % apart.
        let wc = gain_x[0];
        assert!(((l.freq_response(wc * (1.0 + 1e-9)).norm() - 1.0).abs()) > 1e-10);
        let d = l.c2d_zoh(0.02).unwrap();
        let g = MarginGrid::of(&d).unwrap().expect("a grid");
        let (phase_x, gain_x) = g.crossings(&d);
        assert_eq!(
            phase_x.last(),
            Some(&(std::f64::consts::PI / 0.02)),
            "{phase_x:?}"
        );
        assert_eq!(gain_x.len(), 1, "{gain_x:?}");
        assert!((d.freq_response(gain_x[0]).norm() - 1.0).abs() < 1e-12);
        for &w in &phase_x[..phase_x.len() - 1] {
            assert!(
                d.freq_response(w).im.abs() < 1e-9 * d.freq_response(w).norm(),
                "{w}"
            );
        }
    }

    /// Of the phase crossovers given, the gain margin is the one nearest 1 on a log
    /// scale, and only where L is on the negative real axis. L = 4/(s + 1)³ at
    /// ω = 1, √3, 3: L(j) = 4/(−2 + 2j), GM = √8/4 = 0.707; L(j√3) = 4/(−8), GM 2;
    /// L(3j) = 4/(−26 − 18j), GM = √1000/4 = 7.91; all with Re L < 0 (these are not all
    /// true crossovers: the rule is what is tested).
    #[test]
    fn the_gain_margin_nearest_one_is_reported() {
        let l = Tf::new([4.0], [1.0, 3.0, 3.0, 1.0]).unwrap();
        let r3 = 3f64.sqrt();
        let (gm, w) = best_gain_margin(&l, &[r3, 3.0, 1.0]).expect("a margin");
        assert_eq!(w, 1.0);
        assert!((gm - 8f64.sqrt() / 4.0).abs() < 1e-15, "{gm}");
        let (gm, w) = best_gain_margin(&l, &[3.0, r3]).expect("a margin");
        assert_eq!(w, r3);
        assert!((gm - 2.0).abs() < 1e-14, "{gm}");
        // 0.5/z³ (Ts = 1): at π/3, L = 0.5/e^{jπ} = −0.5, GM 2 (|N|² + |D|² = 1.25, far
        // above the 1e-12 relative threshold); at π/2, L = 0.5/(−j) = 0.5j is on the
        // imaginary axis (Re L is rounding), no crossover.
        let d = Tf::new_discrete([0.5], [1.0, 0.0, 0.0, 0.0], 1.0).unwrap();
        let pi = std::f64::consts::PI;
        let (gm, w) = best_gain_margin(&d, &[pi / 3.0]).expect("a margin");
        assert_eq!(w, pi / 3.0);
        assert!((gm - 2.0).abs() < 1e-14, "{gm}");
        assert_eq!(best_gain_margin(&d, &[pi / 2.0]), None);
        // At 2π/3, L = 0.5/e^{j2π} = +0.5: the positive real axis, not a crossover.
        assert_eq!(best_gain_margin(&d, &[2.0 * pi / 3.0]), None);
    }

    /// Of the gain crossovers given, the phase margin is the one of smallest |PM|, as
    /// (∠L mod 360°) − 180°. L = 4/(s + 1)³ has ∠L = −3·atan ω: at ω = 1, −135°, PM 45°;
    /// at 1.5, −168.93°, PM 11.07°; at 0.5, −79.70°, PM 100.30°.
    #[test]
    fn the_phase_margin_smallest_in_size_is_reported() {
        let l = Tf::new([4.0], [1.0, 3.0, 3.0, 1.0]).unwrap();
        let (pm, w) = best_phase_margin(&l, &[1.0, 1.5, 0.5]).expect("a margin");
        assert_eq!(w, 1.5);
        let want = 180.0 - 3.0 * 1.5f64.atan().to_degrees();
        assert!((pm - want).abs() < 1e-12, "{pm} vs {want}");
        let (pm, w) = best_phase_margin(&l, &[0.5, 1.0]).expect("a margin");
        assert_eq!(w, 1.0);
        assert!((pm - 45.0).abs() < 1e-12, "{pm}");
        assert_eq!(best_phase_margin(&l, &[]), None);
    }

    #[test]
    fn logspace_takes_two_points_or_more() {
        assert_eq!(logspace(1.0, 100.0, 2).unwrap(), vec![1.0, 100.0]);
        assert!(matches!(
            logspace(1.0, 100.0, 1),
            Err(LtiError::BadArgument {
                name: "number of points",
                ..
            })
        ));
    }

    /// The Bode phase is unwrapped from the low-frequency asymptote, as MATLAB draws it:
    /// a negative gain starts at −180°, each zero adds its angle, each pole takes its own.
    #[test]
    fn the_bode_phase_follows_the_zeros_and_poles() {
        let phase = |g: &Tf, w: f64| bode(g, &[w]).unwrap()[0].2;
        // −s/(s + 1) at ω = 1: −180° + 90° − 45° = −135° (G(j) = (−1 − j)/2).
        let g = Tf::new([-1.0, 0.0], [1.0, 1.0]).unwrap();
        assert!((phase(&g, 1.0) + 135.0).abs() < 1e-12, "{}", phase(&g, 1.0));
        // −1/(s + 1) at ω = 0.5: −180° − atan 0.5 = −206.57°.
        let g = Tf::new([-1.0], [1.0, 1.0]).unwrap();
        let want = -180.0 - 0.5f64.atan().to_degrees();
        assert!((phase(&g, 0.5) - want).abs() < 1e-12, "{}", phase(&g, 0.5));
        // (s + 1)³/(s + 100)³ at ω = 30: 3·atan 30 − 3·atan 0.3 = 214.2°, past +180°.
        let g = Tf::new([1.0, 3.0, 3.0, 1.0], [1.0, 300.0, 30_000.0, 1_000_000.0]).unwrap();
        let want = 3.0 * (30f64.atan() - 0.3f64.atan()).to_degrees();
        assert!((phase(&g, 30.0) - want).abs() < 1e-9, "{}", phase(&g, 30.0));
        assert!(want > 214.0 && want < 215.0);
        // (s + 1)²/(s + 2)² at ω = 0.1: 2·(atan 0.1 − atan 0.05) = 5.70°, each zero's
        // angle measured from the zero (jω + 1, not jω − 1, which would add ~2·174°).
        let g2 = Tf::new([1.0, 2.0, 1.0], [1.0, 4.0, 4.0]).unwrap();
        let want = 2.0 * (0.1f64.atan() - 0.05f64.atan()).to_degrees();
        assert!(
            (phase(&g2, 0.1) - want).abs() < 1e-12,
            "{}",
            phase(&g2, 0.1)
        );
        // Its magnitude: 20·log10(|1 + 30j|³/|100 + 30j|³).
        let mag = bode(&g, &[30.0]).unwrap()[0].1;
        let want = 60.0 * (901f64.sqrt() / 10_900f64.sqrt()).log10();
        assert!((mag - want).abs() < 1e-9, "{mag} vs {want}");
    }

    /// The delay margin exists only with a positive phase margin.
    #[test]
    fn an_unstable_loop_has_no_delay_margin() {
        // 200·model (6): its gain crossover is past the phase crossover.
        let l = model6().scaled(200.0).unwrap();
        let m = margins(&l).unwrap();
        assert!(m.phase_margin_deg.is_some_and(|p| p < 0.0), "{m:?}");
        assert_eq!(m.delay_margin_s, None);
        // Model (6) itself: PM/ωc.
        let m = margins(&model6()).unwrap();
        let (pm, wc) = (m.phase_margin_deg.unwrap(), m.gain_crossover_rad_s.unwrap());
        assert_eq!(m.delay_margin_s, Some(pm.to_radians() / wc));
    }

    /// A discrete state-space response with a feedthrough, to an input that is not a unit
    /// step (a unit input hides a `B·u` written `B/u`).
    #[test]
    fn a_state_space_response_scales_with_its_input() {
        // (2z + 1)/(z − 0.5) = 2 + 2/(z − 0.5): y_k = 2u_k + 2·Σ 0.5^(k−1−i) u_i.
        let g = Tf::new_discrete([2.0, 1.0], [1.0, -0.5], 0.1).unwrap();
        let ss = g.to_ss();
        let y = ss.forced_response(&[3.0, 0.0, 0.0]).unwrap();
        // y0 = 6, y1 = 2·3 = 6, y2 = 2·0.5·3 = 3.
        assert_eq!(y, vec![6.0, 6.0, 3.0]);
        assert_eq!(g.forced_response(&[3.0, 0.0, 0.0]).unwrap(), y);
    }

    #[test]
    fn a_system_knows_its_time_base() {
        assert!(!Tf::new([1.0], [1.0, 1.0]).unwrap().is_discrete());
        assert!(
            Tf::new_discrete([1.0], [1.0, -0.5], 0.02)
                .unwrap()
                .is_discrete()
        );
    }

    #[test]
    fn a_continuous_dc_gain_is_the_ratio_of_the_constant_terms() {
        // (s + 1)/((s + 2)(s + 3)) = (s + 1)/(s² + 5s + 6): 1/6.
        let g = Tf::new([1.0, 1.0], [1.0, 5.0, 6.0]).unwrap();
        assert!((g.dc_gain() - 1.0 / 6.0).abs() < 1e-15);
        // (s + 1)/(s²(s + 2)): a double integrator, +∞; −(s + 1)/(s²(s + 2)): −∞.
        assert_eq!(
            Tf::new([1.0, 1.0], [1.0, 2.0, 0.0, 0.0]).unwrap().dc_gain(),
            f64::INFINITY
        );
        assert_eq!(
            Tf::new([-1.0, -1.0], [1.0, 2.0, 0.0, 0.0])
                .unwrap()
                .dc_gain(),
            f64::NEG_INFINITY
        );
    }

    /// Ill-posed unity feedback is judged relative to the size of `den + num`: a
    /// leading coefficient of 1e-10 against a constant term of 1e6 is zero.
    #[test]
    fn ill_posed_feedback_is_relative() {
        // L = −(1 − 1e-10)s/(s + 1e6): den + num = 1e-10 s + 1e6.
        let l = Tf::new([-(1.0 - 1e-10), 0.0], [1.0, 1e6]).unwrap();
        assert_eq!(l.feedback_unity(), Err(LtiError::IllPosedFeedback));
        // L = −0.5 s/(s + 1): den + num = 0.5 s + 1, well-posed: 2·(−0.5 s)/(s + 2).
        let l = Tf::new([-0.5, 0.0], [1.0, 1.0]).unwrap();
        let t = l.feedback_unity().unwrap();
        assert_eq!(t.num(), &[-1.0, 0.0]);
        assert_eq!(t.den(), &[1.0, 2.0]);
    }

    #[test]
    fn a_discrete_integrator_is_divided_out_for_the_dc_gain() {
        // 0.5 (z + 1) / ((z − 1)(z − 0.5)): an integrator, +∞ at DC.
        let g = Tf::new_discrete([0.5, 0.5], [1.0, -1.5, 0.5], 0.02).unwrap();
        assert_eq!(g.dc_gain(), f64::INFINITY);
        // den(1) = 1e-12, not exactly 0: within 1e-9 of Σ|den| = 3, still a pole at 1
        // (dividing by den(1) would give a finite 1e12).
        let g = Tf::new_discrete([0.5, 0.5], [1.0, -1.5, 0.5 + 1e-12], 0.02).unwrap();
        assert_eq!(g.dc_gain(), f64::INFINITY);
        // (z − 1)·0.25 / ((z − 1)(z − 0.5)): the common z − 1 cancels, 0.25/0.5 = 0.5.
        let c = Tf::new_discrete([0.25, -0.25], [1.0, -1.5, 0.5], 0.02).unwrap();
        assert_eq!(c.dc_gain(), 0.5);
        // (z − 1)/(z − 0.5): a differentiator, 0 at DC.
        let d = Tf::new_discrete([1.0, -1.0], [1.0, -0.5], 0.02).unwrap();
        assert_eq!(d.dc_gain(), 0.0);
        // 3/(z − 0.4): 3/0.6 = 5.
        let k = Tf::new_discrete([3.0], [1.0, -0.4], 0.02).unwrap();
        assert!((k.dc_gain() - 5.0).abs() < 1e-15);
    }
}
