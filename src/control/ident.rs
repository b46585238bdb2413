//! System identification from an open-loop step, as the two lab papers do it, plus a
//! least-squares refinement of each.
//!
//! - **Position model** (paper 000 §IV, lab 3): volts in, radians out,
//!   `θ(s)/V(s) = K ωn² / (s (s² + 2ζωn s + ωn²))`, fitted to the encoder angle of a
//!   constant-PWM step ([`fit_position_step`]). The paper reads a first gain off the ramp,
//!   `K0 = θ(t)/(t·V)` at t = 2 s, assumes ζ = 1 and tunes K and ωn by eye; here
//!   Levenberg–Marquardt tunes them (and ζ, if asked) to minimise the angle residual in
//!   degrees.
//! - **Speed model** (paper 001 §2, §4.1): % power in, rpm out, `Ω(s)/P(s) = K/(τs + 1)`,
//!   from a constant-power step ([`fit_speed_step`]), two ways: the paper's 63.2 % point on
//!   the differentiated angle, and a least-squares fit of the integrated first-order
//!   response to the angle itself.
//!
//! # Conventions shared by both fits
//! - Time `t = 0` is the step; the caller passes the samples from the step on (and only
//!   while the step lasts), times in seconds, strictly increasing, none negative.
//! - Angles are in degrees **measured from the angle at the step**: if the first sample is
//!   at exactly `t = 0`, its angle is the reference and is subtracted from every sample;
//!   if the log starts after `t = 0`, the angle at the step is taken to be 0 (a tacho reset
//!   at the step, as the simulator and the engine's step experiment give it).
//! - Volts are `V = PWM/100 × battery` (paper 000); 1 rpm = 6 deg/s, so
//!   `1 count/ms = 1000 deg/s = 166.67 rpm` (paper 001, eq. 6).
//! - Polynomials are in descending powers of s (python-control / MATLAB `tf` order).
//!
//! Nothing here sees a clock or a file; every error says what was wrong with the log.

use std::cell::Cell;
use std::f64::consts::PI;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn};
use serde::Serialize;

/// Fewest samples either fit accepts.
pub const MIN_SAMPLES: usize = 10;

/// A position fit whose RMSE exceeds this fraction of the travel (and 2°) is rejected.
pub const POOR_FIT_FRACTION: f64 = 0.01;
/// Plausible natural frequencies of a motor's lag, in rad/s.
pub const MIN_WN: f64 = 0.5;
pub const MAX_WN: f64 = 2000.0;
/// Plausible damping ratios (ζ free).
pub const MIN_ZETA: f64 = 0.05;
pub const MAX_ZETA: f64 = 20.0;

/// Below this travel (largest |angle| from the step, in degrees) the motor "never moved":
/// a few counts of encoder noise or a stalled motor carry no model.
pub const MIN_TRAVEL_DEG: f64 = 3.0;

/// Paper 000's position model (6), `3920 / (s (s² + 90 s + 2025))` rad/V, as continuous
/// (num, den) in descending powers of s: a [`PositionModel`] of K = 3920/2025 rad/s/V,
/// ωn = 45 rad/s, ζ = 1, and the model a figure or the TUI uses where no model was
/// identified or given.
pub const PAPER_MODEL: ([f64; 1], [f64; 4]) = ([3920.0], [1.0, 90.0, 2025.0, 0.0]);

/// The time at which paper 000 reads its first gain estimate `K0 = θ(t)/(t·V)`, in s.
pub const PAPER_K0_TIME_S: f64 = 2.0;

/// The position log must last at least this many ramp lags `2ζ/ωn` (about eight
/// time constants `1/ωn` at ζ = 1), so that the ramp is established and K is separable
/// from ωn.
pub const MIN_POSITION_LAGS: f64 = 4.0;

/// The speed log must last at least this many time constants τ, so that its last half
/// (where the steady speed is averaged) starts at 3τ or later (95 % settled).
pub const MIN_SPEED_TAUS: f64 = 6.0;

/// Fraction of the final value a first-order step reaches after one time constant:
/// `1 − e^{−1} = 0.63212…` (the "63.2 %" of paper 001).
pub const FIRST_ORDER_TAU_FRACTION: f64 = 1.0 - 0.367_879_441_171_442_3;

/// Degrees per second in one rpm (360°/60 s).
pub const DPS_PER_RPM: f64 = 6.0;

/// Paper 001's gain slip, shown next to the speed model so that students see it.
pub const PAPER_001_NOTE: &str = "paper 001 computes K = 133/100 = 1.33 although its step was 90 %: per % of power the gain is 133/90 = 1.48 rpm/%";

const DEG_PER_RAD: f64 = 180.0 / PI;

/// What was wrong with a log, or why a fit failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentError {
    #[error("length mismatch: {times} time samples but {angles} angle samples")]
    LengthMismatch { times: usize, angles: usize },
    #[error("log too short to fit: {got} samples, at least {need} are needed")]
    TooFewSamples { got: usize, need: usize },
    #[error(
        "log too short to fit: it lasts {duration_s:.3} s but {need_s:.3} s are needed ({why})"
    )]
    LogTooShort {
        duration_s: f64,
        need_s: f64,
        why: &'static str,
    },
    #[error("non-finite value in the log: {what}[{index}] = {value}")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    #[error(
        "times must start at the step (t >= 0) and strictly increase: t[{index}] = {value} s after {prev} s"
    )]
    BadTimes { index: usize, prev: f64, value: f64 },
    #[error("bad {what} {value}: {why}")]
    BadInput {
        what: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error(
        "the motor never moved: it travelled at most {travel_deg}° from the step (at least {min_deg}° are needed); is it connected, and was the command sent?"
    )]
    NeverMoved { travel_deg: f64, min_deg: f64 },
    #[error(
        "the motor turned the wrong way: it ended {end_deg}° from the step under a command of {command_pct} % (motor wired or mounted reversed?)"
    )]
    WrongDirection { end_deg: f64, command_pct: f64 },
    #[error(
        "the motor was not turning steadily in the last half of the log: its mean speed there is {steady_dps} deg/s under a command of {command_pct} % (stalled, held, or the step ended early?)"
    )]
    NotSteady { steady_dps: f64, command_pct: f64 },
    #[error("fit did not converge: {why} (after {evaluations} model evaluations)")]
    NoConvergence { why: String, evaluations: usize },
    /// The best fit does not describe the log: not an open-loop step of a free motor.
    #[error(
        "the log does not look like an open-loop step of a free motor: the best \
         integrator + second-order fit (ωn = {wn_rad_per_s:.3e} rad/s, ζ = {zeta:.3}) misses \
         it by {rmse_deg:.1}° RMS over {travel_deg:.0}° of travel. Was the wheel held or \
         loaded, the step late in the log, the power or the time unit wrong?"
    )]
    NotAStep {
        rmse_deg: f64,
        travel_deg: f64,
        wn_rad_per_s: f64,
        zeta: f64,
    },
}

// ---------------------------------------------------------------------------------------
// Position model
// ---------------------------------------------------------------------------------------

/// Whether the damping ratio is held at 1 (paper 000's assumption: the step response of
/// its motor is critically damped) or fitted along with K and ωn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Zeta {
    /// ζ = 1, as paper 000.
    #[default]
    Fixed1,
    /// ζ fitted (kept positive).
    Free,
}

/// Paper 000's position model (eq. 4): `θ(s)/V(s) = K ωn² / (s (s² + 2ζωn s + ωn²))`,
/// volts in, radians out; an integrator (the ramp's slope is `K·V` rad/s) times a
/// second-order lag with unit DC gain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PositionModel {
    /// `"integrator+second-order"`.
    pub kind: &'static str,
    /// K, the steady speed per volt, in rad/s/V (the paper's form).
    pub k_rad_per_s_per_v: f64,
    /// The same gain in NXT-native units, deg/s per % PWM:
    /// `K · battery_v/100 · 180/π` at the battery voltage of the log.
    pub k_dps_per_pct: f64,
    /// ωn, in rad/s.
    pub wn_rad_per_s: f64,
    /// ζ (1 when held, as the paper).
    pub zeta: f64,
    /// Root-mean-square of the angle residual over all samples of the fit, in degrees
    /// (0 for a model not fitted to data).
    pub rmse_deg: f64,
}

impl PositionModel {
    /// The kind tag of this model family.
    pub const KIND: &'static str = "integrator+second-order";

    /// The transfer function θ/V in rad/V as (numerator, denominator) coefficients in
    /// descending powers of s (python-control / MATLAB `tf` order):
    /// `[K ωn²]` and `[1, 2ζωn, ωn², 0]`. For paper 000's model this is
    /// `3920 / (s³ + 90 s² + 2025 s)`.
    pub fn num_den_rad_per_v(&self) -> (Vec<f64>, Vec<f64>) {
        let (k, wn, z) = (self.k_rad_per_s_per_v, self.wn_rad_per_s, self.zeta);
        (vec![k * wn * wn], vec![1.0, 2.0 * z * wn, wn * wn, 0.0])
    }

    /// The model's angle, in degrees, `t_s` seconds after a step of `pwm_pct` % at
    /// `battery_v` volts from rest (θ = θ' = θ'' = 0 at t = 0; 0 for t ≤ 0):
    ///
    /// `θ(t) = K V (t − 2ζ/ωn + h(t))` rad with `V = pwm/100 · battery` and the transient
    /// `h(t) = e^{−ζωn t} [ (2ζ/ωn) cos(ωd t) + (2ζ² − 1) sin(ωd t)/ωd ]`,
    /// `ωd = ωn √(1 − ζ²)`. For ζ > 1, cos and sin/ωd become cosh and sinh/β with
    /// `β = ωn √(ζ² − 1)`; at ζ = 1 both tend to `h = (t + 2/ωn) e^{−ωn t}`, i.e. the
    /// reference's `y = K V (t − 2/ωn + (t + 2/ωn) e^{−ωn t})`. Near ζ = 1 a power series
    /// in `ωn²(1 − ζ²) t²` is used, so the value is smooth through ζ = 1.
    pub fn step_deg(&self, t_s: f64, pwm_pct: f64, battery_v: f64) -> f64 {
        if t_s <= 0.0 {
            return 0.0;
        }
        let volts = pwm_pct / 100.0 * battery_v;
        let u = unit_ramp(t_s, self.wn_rad_per_s, self.zeta);
        DEG_PER_RAD * self.k_rad_per_s_per_v * volts * u.y
    }
}

/// A position fit: the model, the paper's first estimate, and the traces to plot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PositionFit {
    /// The fitted model (`rmse_deg` over all samples).
    pub model: PositionModel,
    /// Paper 000's first estimate `K0 = θ(t)/(t·V)` in rad/s/V, read at the sample
    /// nearest [`PAPER_K0_TIME_S`] (2 s) or at the last sample of a shorter log.
    pub initial_k_rad_per_s_per_v: f64,
    /// Measured − model angle per sample, in degrees.
    pub residual_deg: Vec<f64>,
    /// The sample times, in s from the step.
    pub t_s: Vec<f64>,
    /// The model's angle at each sample time, in degrees.
    pub model_deg: Vec<f64>,
    /// Levenberg–Marquardt iterations (Jacobian evaluations).
    pub iterations: usize,
    /// The battery voltage of the log, in volts.
    pub battery_v: f64,
    /// The step's PWM, in %.
    pub pwm_pct: f64,
}

impl PositionFit {
    /// θ at the time the first estimate K0 was read (2 s, or the last sample of a
    /// shorter log), rad: K0·t·V, the number paper 000 §IV writes down.
    pub fn theta_k0_rad(&self) -> f64 {
        let t_s = self
            .t_s
            .last()
            .copied()
            .unwrap_or(PAPER_K0_TIME_S)
            .min(PAPER_K0_TIME_S);
        self.initial_k_rad_per_s_per_v * t_s * self.battery_v
    }
}

/// The unit-input ramp response of the position model (`θ / (K V)`, in rad per rad/s),
/// with its derivatives.
#[derive(Debug, Clone, Copy)]
struct UnitRamp {
    /// `y = t − 2ζ/ωn + h(t)`.
    y: f64,
    /// `∂y/∂ωn`.
    dy_dwn: f64,
    /// `∂y/∂ζ`.
    dy_dzeta: f64,
}

/// `e^{−ζωn t}·(C, S, U)` where `C = cos(ωd t)`, `S = sin(ωd t)/ωd`, `U = ∂S/∂q` with
/// `q = ωd² = ωn²(1 − ζ²)` (continued to cosh/sinh for q < 0 and by power series near
/// q t² = 0, where all three are smooth).
fn damped_cs(t: f64, wn: f64, zeta: f64) -> (f64, f64, f64) {
    let sigma = zeta * wn;
    let q = wn * wn * (1.0 - zeta * zeta);
    let x = q * t * t;
    if x.abs() < 1.0 {
        // C = Σ (−x)^k/(2k)!, S = t Σ (−x)^k/(2k+1)!, U = −t³ Σ (j+1)(−x)^j/(2j+3)!;
        // twelve terms leave an error below 1/25! for |x| < 1.
        let e = (-sigma * t).exp();
        let (mut c, mut s, mut u) = (0.0, 0.0, 0.0);
        let (mut tc, mut ts, mut tu) = (1.0, 1.0, 1.0 / 6.0);
        for k in 0..12 {
            c += tc;
            s += ts;
            u += (k as f64 + 1.0) * tu;
            let k2 = 2.0 * (k as f64 + 1.0);
            tc *= -x / ((k2 - 1.0) * k2);
            ts *= -x / (k2 * (k2 + 1.0));
            tu *= -x / ((k2 + 2.0) * (k2 + 3.0));
        }
        (e * c, e * t * s, -e * t * t * t * u)
    } else if q > 0.0 {
        let w = q.sqrt();
        let e = (-sigma * t).exp();
        let c = (w * t).cos();
        let s = (w * t).sin() / w;
        (e * c, e * s, e * (t * c - s) / (2.0 * q))
    } else {
        // ζ > 1: e^{−σt} cosh(βt) = (e^{−(σ−β)t} + e^{−(σ+β)t})/2 without overflow;
        // σ − β = ωn/(ζ + √(ζ² − 1)) avoids cancellation.
        let root = (zeta * zeta - 1.0).sqrt();
        let beta = wn * root;
        let slow = (-wn / (zeta + root) * t).exp();
        let fast = (-(sigma + beta) * t).exp();
        let ec = 0.5 * (slow + fast);
        let es = 0.5 * (slow - fast) / beta;
        (ec, es, (t * ec - es) / (2.0 * q))
    }
}

/// The unit ramp response `y = t − 2ζ/ωn + h(t)` (see [`PositionModel::step_deg`]) and
/// its derivatives. Because `y(t; ωn) = G(ωn t)/ωn`, `∂y/∂ωn = (t ẏ − y)/ωn` with the
/// speed `ẏ = 1 − e^{−σt}(C + σS)`; `∂y/∂ζ` differentiates C, S and σ = ζωn directly
/// (`∂C/∂q = −tS/2`, `∂S/∂q = U`, `∂q/∂ζ = −2ωn²ζ`).
fn unit_ramp(t: f64, wn: f64, zeta: f64) -> UnitRamp {
    let (ec, es, eu) = damped_cs(t, wn, zeta);
    let sigma = zeta * wn;
    let h = 2.0 * zeta / wn * ec + (2.0 * zeta * zeta - 1.0) * es;
    let y = t - 2.0 * zeta / wn + h;
    let ydot = 1.0 - (ec + sigma * es);
    let dy_dwn = (t * ydot - y) / wn;
    let dh_dzeta = -wn * t * h + 2.0 / wn * ec + 2.0 * zeta * zeta * wn * t * es + 4.0 * zeta * es
        - 2.0 * zeta * (2.0 * zeta * zeta - 1.0) * wn * wn * eu;
    UnitRamp {
        y,
        dy_dwn,
        dy_dzeta: -2.0 / wn + dh_dzeta,
    }
}

/// Least-squares problem of the position fit. Parameters `[K, ln ωn]` or
/// `[K, ln ωn, ln ζ]` (logs keep ωn and ζ positive); residual `model − measured` in
/// degrees.
struct PositionProblem<'a> {
    t: &'a [f64],
    y_deg: &'a [f64],
    volts: f64,
    free_zeta: bool,
    p: DVector<f64>,
    jacobians: Cell<usize>,
}

impl PositionProblem<'_> {
    fn unpack(&self) -> (f64, f64, f64) {
        let zeta = if self.free_zeta { self.p[2].exp() } else { 1.0 };
        (self.p[0], self.p[1].exp(), zeta)
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for PositionProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.p.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let (k, wn, zeta) = self.unpack();
        let scale = DEG_PER_RAD * k * self.volts;
        let r = DVector::from_iterator(
            self.t.len(),
            self.t
                .iter()
                .zip(self.y_deg)
                .map(|(&t, &y)| scale * unit_ramp(t, wn, zeta).y - y),
        );
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.jacobians.set(self.jacobians.get() + 1);
        let (k, wn, zeta) = self.unpack();
        let c = DEG_PER_RAD * self.volts;
        let n = if self.free_zeta { 3 } else { 2 };
        let mut j = DMatrix::zeros(self.t.len(), n);
        for (i, &t) in self.t.iter().enumerate() {
            let u = unit_ramp(t, wn, zeta);
            j[(i, 0)] = c * u.y;
            j[(i, 1)] = c * k * wn * u.dy_dwn;
            if self.free_zeta {
                j[(i, 2)] = c * k * zeta * u.dy_dzeta;
            }
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Fit paper 000's position model (eq. 4) to the encoder angle of an open-loop step.
///
/// `t_s` are seconds from the step, `angle_deg` the encoder angle (see the module's
/// conventions for its zero), `pwm_pct` the step's PWM (−100..=100, not 0) and
/// `battery_v` the battery voltage, so that `V = pwm_pct/100 · battery_v`.
///
/// Procedure, as paper 000 §IV and then by least squares:
/// 1. the paper's estimate `K0 = θ(t)/(t·V)` (rad) at the sample nearest 2 s (or the last
///    sample of a shorter log) — reported as `initial_k_rad_per_s_per_v`; it reads low by
///    the lag, `K0 = K (1 − 2ζ/(ωn t))` on the ramp (1.89 against 1.9356 in the paper);
/// 2. ωn0 from the lag: a straight line fitted to the last half of the log crosses the
///    time axis at `2ζ/ωn` (ζ = 1 assumed), so `ωn0 = 2/intercept`;
/// 3. Levenberg–Marquardt from `(K0, ωn0, ζ = 1)` minimising the sum of squared angle
///    residuals in degrees, with an analytic Jacobian; ζ is held at 1 for
///    [`Zeta::Fixed1`] and fitted for [`Zeta::Free`].
///
/// `k_dps_per_pct = K · battery_v/100 · 180/π`; `rmse_deg` is over all samples.
///
/// Errors: mismatched lengths, fewer than [`MIN_SAMPLES`] samples, non-finite values,
/// times negative or not increasing, zero or out-of-range PWM or battery, a motor that
/// never moved or turned against the command, a log shorter than
/// [`MIN_POSITION_LAGS`] ramp lags, or a fit that did not converge.
pub fn fit_position_step(
    t_s: &[f64],
    angle_deg: &[f64],
    pwm_pct: f64,
    battery_v: f64,
    zeta: Zeta,
) -> Result<PositionFit, IdentError> {
    check_command(pwm_pct)?;
    if !(battery_v.is_finite() && battery_v > 0.0 && battery_v <= 15.0) {
        return Err(IdentError::BadInput {
            what: "battery voltage (V)",
            value: battery_v,
            why: "must be finite and in 0 < V <= 15",
        });
    }
    let y = relative_log(t_s, angle_deg, pwm_pct)?;
    let t = t_s;
    let volts = pwm_pct / 100.0 * battery_v;
    let start = PositionStart::from_log(t, &y, volts);
    let ((k, wn, z), iterations) = position_least_squares(t, &y, volts, zeta, &start)?;

    let mut model = PositionModel {
        kind: PositionModel::KIND,
        k_rad_per_s_per_v: k,
        k_dps_per_pct: k * battery_v / 100.0 * DEG_PER_RAD,
        wn_rad_per_s: wn,
        zeta: z,
        rmse_deg: 0.0,
    };
    let model_deg: Vec<f64> = t
        .iter()
        .map(|&ti| model.step_deg(ti, pwm_pct, battery_v))
        .collect();
    let residual_deg: Vec<f64> = y.iter().zip(&model_deg).map(|(a, b)| a - b).collect();
    model.rmse_deg = rms(&residual_deg);
    // A fit that explains the log badly, or lands on an absurd model, is no model of the
    // motor: say so instead of printing it.
    let travel = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let poor = model.rmse_deg > POOR_FIT_FRACTION * travel && model.rmse_deg > 2.0;
    if poor || !(MIN_WN..=MAX_WN).contains(&wn) || !(MIN_ZETA..=MAX_ZETA).contains(&z) {
        return Err(IdentError::NotAStep {
            rmse_deg: model.rmse_deg,
            travel_deg: travel,
            wn_rad_per_s: wn,
            zeta: z,
        });
    }
    Ok(PositionFit {
        model,
        initial_k_rad_per_s_per_v: start.k_paper,
        residual_deg,
        t_s: t.to_vec(),
        model_deg,
        iterations,
        battery_v,
        pwm_pct,
    })
}

/// Steps 1 and 2 of [`fit_position_step`]: the paper's K0 and the start of the least
/// squares.
struct PositionStart {
    /// The paper's `K0 = θ(t)/(t·V)` at the sample nearest 2 s (t > 0), rad/s/V.
    k_paper: f64,
    /// The K the least squares starts from: `k_paper`, or the ramp's slope if that is
    /// not positive.
    k0: f64,
    /// ωn from the ramp's time-axis intercept 2ζ/ωn (ζ = 1), over the last half.
    wn0: f64,
}

impl PositionStart {
    fn from_log(t: &[f64], y: &[f64], volts: f64) -> PositionStart {
        let n = t.len();
        let t_end = t[n - 1];
        // 1. The paper's K0 = θ(t)/(t·V) at the sample nearest 2 s (t > 0).
        let i0 = t
            .iter()
            .enumerate()
            .filter(|(_, ti)| **ti > 0.0)
            .min_by(|a, b| {
                let da = (a.1 - PAPER_K0_TIME_S).abs();
                let db = (b.1 - PAPER_K0_TIME_S).abs();
                da.total_cmp(&db)
            })
            .map_or(n - 1, |(i, _)| i);
        let k_paper = y[i0] / DEG_PER_RAD / (t[i0] * volts);

        // 2. ωn0 from the ramp's time-axis intercept 2ζ/ωn (ζ = 1), over the last half.
        // A flat last half (a wheel that stopped) has slope 0, and its lag is ±∞ or NaN:
        // the start is then the shortest step's.
        let (slope, intercept) = line_fit(t, y, t_end / 2.0);
        let lag = -intercept / slope;
        let min_dt = t.windows(2).map(|w| w[1] - w[0]).fold(t_end, f64::min);
        let lag = if lag.is_finite() {
            lag.clamp(min_dt / 4.0, t_end / MIN_POSITION_LAGS)
        } else {
            min_dt
        };
        let k0 = if k_paper.is_finite() && k_paper > 0.0 {
            k_paper
        } else {
            (slope / DEG_PER_RAD / volts).abs()
        };
        PositionStart {
            k_paper,
            k0,
            wn0: 2.0 / lag,
        }
    }
}

/// Step 3 of [`fit_position_step`]: Levenberg–Marquardt from `start` (ζ = 1, held there
/// for [`Zeta::Fixed1`]); `(K, ωn, ζ)` and the Jacobians evaluated, once the model is
/// physical and the log lasts [`MIN_POSITION_LAGS`] of its ramp lags.
fn position_least_squares(
    t: &[f64],
    y: &[f64],
    volts: f64,
    zeta: Zeta,
    start: &PositionStart,
) -> Result<((f64, f64, f64), usize), IdentError> {
    let free = zeta == Zeta::Free;
    let mut p0 = vec![start.k0, start.wn0.ln()];
    if free {
        p0.push(0.0);
    }
    let problem = PositionProblem {
        t,
        y_deg: y,
        volts,
        free_zeta: free,
        p: DVector::from_vec(p0),
        jacobians: Cell::new(0),
    };
    let (problem, report) = lm().minimize(problem);
    check_report(&report.termination, report.number_of_evaluations)?;
    let (k, wn, z) = problem.unpack();
    let evaluations = report.number_of_evaluations;
    if !(k.is_finite() && k > 0.0 && wn.is_finite() && z.is_finite()) {
        return Err(IdentError::NoConvergence {
            why: format!("it ended at a non-physical model K = {k}, ωn = {wn}, ζ = {z}"),
            evaluations,
        });
    }
    let t_end = t[t.len() - 1];
    let model_lag = 2.0 * z / wn;
    if t_end < MIN_POSITION_LAGS * model_lag {
        return Err(IdentError::LogTooShort {
            duration_s: t_end,
            need_s: MIN_POSITION_LAGS * model_lag,
            why: "at least 4 ramp lags 2ζ/ωn, so that the ramp is established",
        });
    }
    Ok(((k, wn, z), problem.jacobians.get()))
}

// ---------------------------------------------------------------------------------------
// Speed model
// ---------------------------------------------------------------------------------------

/// Paper 001's speed model (eq. 1 with power for voltage): `Ω(s)/P(s) = K/(τs + 1)`,
/// % power in, rpm out; for a step of P from rest `ω(t) = K P (1 − e^{−t/τ})`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedModel {
    /// `"first-order"`.
    pub kind: &'static str,
    /// `"63.2% point"` or `"least squares"`.
    pub method: &'static str,
    /// K = steady rpm / step power, in rpm per % (see [`PAPER_001_NOTE`]).
    pub k_rpm_per_pct: f64,
    /// The steady speed of the step, in rpm (K·P).
    pub steady_rpm: f64,
    /// τ, in s.
    pub tau_s: f64,
    /// Root-mean-square of (measured − model) speed over the speed trace, in rpm; the
    /// model is evaluated at each speed sample's midpoint time.
    pub rmse_rpm: f64,
}

impl SpeedModel {
    /// The kind tag of this model family.
    pub const KIND: &'static str = "first-order";
    /// The method tag of the paper's 63.2 % point.
    pub const METHOD_632: &'static str = "63.2% point";
    /// The method tag of the least-squares angle fit.
    pub const METHOD_LS: &'static str = "least squares";

    /// The model's speed `steady_rpm (1 − e^{−t/τ})` in rpm, `t_s` after the step of the
    /// fit (0 for t ≤ 0).
    pub fn speed_rpm(&self, t_s: f64) -> f64 {
        if t_s <= 0.0 {
            return 0.0;
        }
        -self.steady_rpm * (-t_s / self.tau_s).exp_m1()
    }

    /// The model's angle, the integral of its speed: `ω∞ (t − τ (1 − e^{−t/τ}))` in
    /// degrees with `ω∞ = 6·steady_rpm` deg/s (0 for t ≤ 0).
    pub fn angle_deg(&self, t_s: f64) -> f64 {
        if t_s <= 0.0 {
            return 0.0;
        }
        let tau = self.tau_s;
        DPS_PER_RPM * self.steady_rpm * (t_s + tau * (-t_s / tau).exp_m1())
    }

    /// The transfer function Ω/P in rpm/% as (numerator, denominator) in descending powers
    /// of s: `[K]` and `[τ, 1]`.
    pub fn num_den_rpm_per_pct(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![self.k_rpm_per_pct], vec![self.tau_s, 1.0])
    }
}

/// A speed fit: both methods' models and the traces to plot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpeedFit {
    /// Paper 001's method: steady speed from the last half, τ at 63.2 % of it.
    pub point_632: SpeedModel,
    /// Least squares on the angle.
    pub least_squares: SpeedModel,
    /// The speed samples' times: the midpoint of each sample interval, in s.
    pub t_s: Vec<f64>,
    /// The measured speed `Δθ/Δt` over each interval, in rpm.
    pub speed_rpm: Vec<f64>,
    /// The least-squares model's speed at each midpoint, in rpm.
    pub model_rpm: Vec<f64>,
}

/// Least-squares problem of the speed fit: parameters `[ω∞ (deg/s), ln τ]`, residual
/// `ω∞ (t − τ(1 − e^{−t/τ})) − θ` in degrees.
struct SpeedProblem<'a> {
    t: &'a [f64],
    y_deg: &'a [f64],
    p: DVector<f64>,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for SpeedProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.p.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let (w, tau) = (self.p[0], self.p[1].exp());
        let r = DVector::from_iterator(
            self.t.len(),
            self.t
                .iter()
                .zip(self.y_deg)
                .map(|(&t, &y)| w * (t + tau * (-t / tau).exp_m1()) - y),
        );
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let (w, tau) = (self.p[0], self.p[1].exp());
        let mut j = DMatrix::zeros(self.t.len(), 2);
        for (i, &t) in self.t.iter().enumerate() {
            let e = (-t / tau).exp();
            // ∂θ/∂ω∞ = t − τ(1 − e); ∂θ/∂ln τ = τ·ω∞ (e (1 + t/τ) − 1).
            j[(i, 0)] = t + tau * (-t / tau).exp_m1();
            j[(i, 1)] = tau * w * (e * (1.0 + t / tau) - 1.0);
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Identify paper 001's speed model `K/(τs + 1)` (% power in, rpm out) from the encoder
/// angle of an open-loop step of `power_pct` (−100..=100, not 0), two ways.
///
/// The speed trace is `ω_k = (θ_k − θ_{k−1})/(t_k − t_{k−1})` (paper 001, eq. 4), the
/// first interval starting at the step (t = 0, θ = 0). A difference over `[t−Δt, t]` is
/// the mean speed over the interval, which for a smoothly varying speed is the speed at
/// the interval's **midpoint** `t − Δt/2` (exactly so for a linear speed; for the concave
/// rise of a first-order step the true instant is slightly earlier, by about Δt²/(24τ),
/// 0.2 ms here). Both the trace's times and the 63.2 % crossing use these midpoints;
/// stamping the speed at the interval's end instead would make τ read Δt/2 = 10 ms late.
///
/// (a) the paper's method (`point_632`): steady speed = mean speed over the last half of
///     the log (`(θ_end − θ_j)/(t_end − t_j)` from the first sample at or after
///     `t_end/2`: the time-weighted mean of the speed samples there); τ = the first time
///     the speed reaches 63.2 % (`1 − e^{−1}`) of it, interpolated linearly between the
///     two midpoints either side (the motor is at rest, speed 0, at t = 0).
/// (b) least squares (`least_squares`): the angle
///     `θ(t) = ω∞ (t − τ (1 − e^{−t/τ}))` (deg, the integrated first-order step
///     response) fitted to the encoder angle by Levenberg–Marquardt from (a)'s values,
///     with an analytic Jacobian. Fitting the angle uses every count of the encoder
///     without differencing it, so it is far less sensitive to the ±1° quantisation (±50
///     deg/s at 20 ms) than anything read off the speed trace.
///
/// For both, `steady_rpm = ω∞/6`, `k_rpm_per_pct = steady_rpm/power_pct` (per % of the
/// step actually applied: see [`PAPER_001_NOTE`]), and `rmse_rpm` is against the speed
/// trace at the midpoints.
///
/// Errors: as [`fit_position_step`] for the log, and a log shorter than
/// [`MIN_SPEED_TAUS`] time constants (the speed never settled), or one on which the speed
/// never reaches 63.2 % of its final value before the last half.
pub fn fit_speed_step(
    t_s: &[f64],
    angle_deg: &[f64],
    power_pct: f64,
) -> Result<SpeedFit, IdentError> {
    check_command(power_pct)?;
    let y = relative_log(t_s, angle_deg, power_pct)?;
    let t = t_s;
    let trace = SpeedTrace::of(t, &y);
    let (steady_dps, tau_632) = trace.point_632(power_pct)?;
    let (w_ls, tau_ls) = speed_least_squares(t, &y, power_pct, steady_dps, tau_632, &trace)?;

    let speed_rpm: Vec<f64> = trace.speed_dps.iter().map(|v| v / DPS_PER_RPM).collect();
    let make = |method: &'static str, steady_dps: f64, tau_s: f64| {
        let mut m = SpeedModel {
            kind: SpeedModel::KIND,
            method,
            k_rpm_per_pct: steady_dps / DPS_PER_RPM / power_pct,
            steady_rpm: steady_dps / DPS_PER_RPM,
            tau_s,
            rmse_rpm: 0.0,
        };
        let model: Vec<f64> = trace.mid.iter().map(|&tm| m.speed_rpm(tm)).collect();
        let res: Vec<f64> = speed_rpm.iter().zip(&model).map(|(a, b)| a - b).collect();
        m.rmse_rpm = rms(&res);
        (m, model)
    };
    let (point_632, _) = make(SpeedModel::METHOD_632, steady_dps, tau_632);
    let (least_squares, model_rpm) = make(SpeedModel::METHOD_LS, w_ls, tau_ls);
    Ok(SpeedFit {
        point_632,
        least_squares,
        t_s: trace.mid,
        speed_rpm,
        model_rpm,
    })
}

/// The papers' two open-loop models of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StepModelKind {
    /// Paper 000's position model: an integrator and a double lag, θ/V.
    Position,
    /// Paper 001's first-order speed model, K/(τs + 1).
    Speed,
}

/// Which model a step is identified with, and why.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelChoice {
    pub kind: StepModelKind,
    /// The reason, as a sentence fragment ("the first-order model fits the angle with
    /// RMSE 0.31° against 1.85° for the position model").
    pub why: String,
    /// The angle RMSE of each model's fit, in degrees (`None`: the fit failed).
    pub position_rmse_deg: Option<f64>,
    pub speed_rmse_deg: Option<f64>,
}

/// How much better (smaller angle RMSE) the first-order fit must be to be picked over
/// the position model, paper 000's, which is the richer one: 1.5×.
pub const SPEED_MODEL_MARGIN: f64 = 1.5;

/// Pick paper 000's position model or paper 001's first-order speed model for a step
/// from the data: fit both to the angle (relative to the step, as [`fit_position_step`]
/// and [`fit_speed_step`] take it) and compare their angle RMSE. The position model is
/// kept unless the first-order one fits better by [`SPEED_MODEL_MARGIN`]; a model whose
/// fit fails is not picked; when both fail, the position fit's error is returned.
pub fn choose_model(
    t_s: &[f64],
    angle_deg: &[f64],
    power_pct: f64,
    battery_v: f64,
) -> Result<ModelChoice, IdentError> {
    let position = fit_position_step(t_s, angle_deg, power_pct, battery_v, Zeta::Fixed1);
    let speed = fit_speed_step(t_s, angle_deg, power_pct).and_then(|f| {
        let y = relative_log(t_s, angle_deg, power_pct)?;
        Ok(speed_angle_rmse_deg(&f.least_squares, t_s, &y))
    });
    let p_rmse = position.as_ref().ok().map(|f| f.model.rmse_deg);
    let s_rmse = speed.as_ref().ok().copied();
    let (kind, why) = match (position, s_rmse) {
        (Ok(f), Some(s)) if speed_fits_better(s, f.model.rmse_deg) => (
            StepModelKind::Speed,
            format!(
                "the first-order model fits the angle with RMSE {s:.2}° against {:.2}° for \
                 the position model",
                f.model.rmse_deg
            ),
        ),
        (Ok(f), Some(s)) => (
            StepModelKind::Position,
            format!(
                "the position model fits the angle with RMSE {:.2}° (the first-order one \
                 {s:.2}°, not {SPEED_MODEL_MARGIN}× better)",
                f.model.rmse_deg
            ),
        ),
        (Ok(f), None) => (
            StepModelKind::Position,
            format!(
                "the position model fits the angle with RMSE {:.2}°; the first-order fit failed",
                f.model.rmse_deg
            ),
        ),
        (Err(_), Some(s)) => (
            StepModelKind::Speed,
            format!(
                "the first-order model fits the angle with RMSE {s:.2}°; the position fit failed"
            ),
        ),
        (Err(e), None) => return Err(e),
    };
    Ok(ModelChoice {
        kind,
        why,
        position_rmse_deg: p_rmse,
        speed_rmse_deg: s_rmse,
    })
}

/// Whether the first-order model's angle RMSE `speed_deg` beats the position model's
/// `position_deg` by [`SPEED_MODEL_MARGIN`] (strictly: a tie keeps the position model).
fn speed_fits_better(speed_deg: f64, position_deg: f64) -> bool {
    speed_deg * SPEED_MODEL_MARGIN < position_deg
}

/// The RMSE of the first-order model's angle ω∞(t − τ(1 − e^{−t/τ})) against `y_deg`.
fn speed_angle_rmse_deg(m: &SpeedModel, t_s: &[f64], y_deg: &[f64]) -> f64 {
    let w = m.steady_rpm * DPS_PER_RPM;
    let res: Vec<f64> = t_s
        .iter()
        .zip(y_deg)
        .map(|(&t, &y)| w * (t - m.tau_s * (1.0 - (-t / m.tau_s).exp())) - y)
        .collect();
    rms(&res)
}

/// The speed trace of [`fit_speed_step`]: over intervals starting at the step (t = 0,
/// θ = 0) unless the log itself starts there.
struct SpeedTrace {
    /// The times and angles the intervals run between (the step's prepended).
    pt: Vec<f64>,
    py: Vec<f64>,
    /// Each interval's midpoint, s.
    mid: Vec<f64>,
    /// The mean speed over each interval, deg/s.
    speed_dps: Vec<f64>,
}

impl SpeedTrace {
    fn of(t: &[f64], y: &[f64]) -> SpeedTrace {
        let (pt, py): (Vec<f64>, Vec<f64>) = if t[0] > 0.0 {
            (
                std::iter::once(0.0).chain(t.iter().copied()).collect(),
                std::iter::once(0.0).chain(y.iter().copied()).collect(),
            )
        } else {
            (t.to_vec(), y.to_vec())
        };
        let mid: Vec<f64> = pt.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
        let speed_dps: Vec<f64> = pt
            .windows(2)
            .zip(py.windows(2))
            .map(|(tw, yw)| (yw[1] - yw[0]) / (tw[1] - tw[0]))
            .collect();
        SpeedTrace {
            pt,
            py,
            mid,
            speed_dps,
        }
    }

    fn t_end(&self) -> f64 {
        self.pt[self.pt.len() - 1]
    }

    /// (a) of [`fit_speed_step`], the paper's method: the steady speed over the last half
    /// (deg/s), and τ where the speed first reaches 63.2 % of it (s).
    fn point_632(&self, power_pct: f64) -> Result<(f64, f64), IdentError> {
        let (pt, py, mid, speed_dps) = (&self.pt, &self.py, &self.mid, &self.speed_dps);
        let t_end = self.t_end();
        let j = pt.iter().position(|&ti| ti >= t_end / 2.0).unwrap_or(0);
        let j = j.min(pt.len().saturating_sub(4));
        let steady_dps = (py[py.len() - 1] - py[j]) / (t_end - pt[j]);
        if steady_dps.is_nan() || steady_dps * power_pct <= 0.0 {
            return Err(IdentError::NotSteady {
                steady_dps,
                command_pct: power_pct,
            });
        }
        let target = FIRST_ORDER_TAU_FRACTION * steady_dps;
        let crossing = speed_dps
            .iter()
            .position(|&v| v / steady_dps >= FIRST_ORDER_TAU_FRACTION);
        match crossing {
            Some(k) if mid[k] < pt[j] => {
                let (t_a, v_a) = if k == 0 {
                    (0.0, 0.0)
                } else {
                    (mid[k - 1], speed_dps[k - 1])
                };
                let (t_b, v_b) = (mid[k], speed_dps[k]);
                Ok((steady_dps, t_a + (target - v_a) / (v_b - v_a) * (t_b - t_a)))
            }
            _ => Err(IdentError::LogTooShort {
                duration_s: t_end,
                need_s: 2.0 * t_end,
                why: "the speed does not reach 63.2 % of its final value before the last half of the log, where the steady speed is averaged",
            }),
        }
    }
}

/// (b) of [`fit_speed_step`]: least squares on the angle from (a)'s steady speed and τ;
/// `(ω∞ deg/s, τ s)`, once the model is physical and the log lasts [`MIN_SPEED_TAUS`] of
/// its time constants.
fn speed_least_squares(
    t: &[f64],
    y: &[f64],
    power_pct: f64,
    steady_dps: f64,
    tau_632: f64,
    trace: &SpeedTrace,
) -> Result<(f64, f64), IdentError> {
    let t_end = t[t.len() - 1];
    let tau0 = if tau_632.is_finite() && tau_632 > 0.0 {
        tau_632
    } else {
        trace.mid[0]
    };
    let problem = SpeedProblem {
        t,
        y_deg: y,
        p: DVector::from_vec(vec![steady_dps, tau0.ln()]),
    };
    let (problem, report) = lm().minimize(problem);
    check_report(&report.termination, report.number_of_evaluations)?;
    let (w_ls, tau_ls) = (problem.p[0], problem.p[1].exp());
    if !(w_ls.is_finite() && tau_ls.is_finite() && w_ls * power_pct > 0.0) {
        return Err(IdentError::NoConvergence {
            why: format!(
                "it ended at a non-physical model: steady speed {w_ls} deg/s, τ = {tau_ls} s"
            ),
            evaluations: report.number_of_evaluations,
        });
    }
    if t_end < MIN_SPEED_TAUS * tau_ls {
        return Err(IdentError::LogTooShort {
            duration_s: t_end,
            need_s: MIN_SPEED_TAUS * tau_ls,
            why: "at least 6 time constants, so that the speed settles in the log's last half",
        });
    }
    Ok((w_ls, tau_ls))
}

// ---------------------------------------------------------------------------------------
// Shared helpers
// ---------------------------------------------------------------------------------------

/// The optimiser both fits use: MINPACK-style Levenberg–Marquardt with scaled variables.
fn lm() -> LevenbergMarquardt<f64> {
    LevenbergMarquardt::new()
        .with_ftol(1e-12)
        .with_xtol(1e-12)
        .with_gtol(1e-12)
        .with_patience(200)
}

/// A step command must be finite, non-zero and within the NXT's ±100 %.
/// A step command to identify from: finite, within ±100 %, and not 0 (a step of 0 %
/// excites nothing).
pub fn check_command(pct: f64) -> Result<(), IdentError> {
    if !pct.is_finite() || pct.abs() > 100.0 {
        return Err(IdentError::BadInput {
            what: "step command (%)",
            value: pct,
            why: "must be finite and within -100..=100",
        });
    }
    if pct == 0.0 {
        return Err(IdentError::BadInput {
            what: "step command (%)",
            value: pct,
            why: "a step of 0 % excites nothing: there is no model to identify",
        });
    }
    Ok(())
}

/// Validate a step log and return its angles relative to the step (see the module's
/// conventions); checks lengths, sample count, finiteness, times, travel and direction.
fn relative_log(t: &[f64], angle: &[f64], command_pct: f64) -> Result<Vec<f64>, IdentError> {
    if t.len() != angle.len() {
        return Err(IdentError::LengthMismatch {
            times: t.len(),
            angles: angle.len(),
        });
    }
    if t.len() < MIN_SAMPLES {
        return Err(IdentError::TooFewSamples {
            got: t.len(),
            need: MIN_SAMPLES,
        });
    }
    for (what, v) in [("t_s", t), ("angle_deg", angle)] {
        if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(IdentError::NonFinite { what, index, value });
        }
    }
    if t[0] < 0.0 {
        return Err(IdentError::BadTimes {
            index: 0,
            prev: 0.0,
            value: t[0],
        });
    }
    if let Some(i) = t.windows(2).position(|w| w[1] <= w[0]) {
        return Err(IdentError::BadTimes {
            index: i + 1,
            prev: t[i],
            value: t[i + 1],
        });
    }
    let zero = if t[0] == 0.0 { angle[0] } else { 0.0 };
    let y: Vec<f64> = angle.iter().map(|a| a - zero).collect();
    let travel = y.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if travel < MIN_TRAVEL_DEG {
        return Err(IdentError::NeverMoved {
            travel_deg: travel,
            min_deg: MIN_TRAVEL_DEG,
        });
    }
    let end = y[y.len() - 1];
    if end * command_pct <= 0.0 {
        return Err(IdentError::WrongDirection {
            end_deg: end,
            command_pct,
        });
    }
    Ok(y)
}

/// Least-squares line `y = a t + b` through the samples with `t ≥ from`; returns (a, b).
/// Uses at least the last three samples.
fn line_fit(t: &[f64], y: &[f64], from: f64) -> (f64, f64) {
    let n = t.len();
    let start = t.iter().position(|&ti| ti >= from).unwrap_or(0).min(n - 3);
    let (ts, ys) = (&t[start..], &y[start..]);
    let m = ts.len() as f64;
    let tm = ts.iter().sum::<f64>() / m;
    let ym = ys.iter().sum::<f64>() / m;
    let (mut stt, mut sty) = (0.0, 0.0);
    for (ti, yi) in ts.iter().zip(ys) {
        stt += (ti - tm) * (ti - tm);
        sty += (ti - tm) * (yi - ym);
    }
    let a = if stt > 0.0 { sty / stt } else { 0.0 };
    (a, ym - a * tm)
}

/// Root mean square (0 for an empty slice).
fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Turn an unsuccessful termination into an error that says why.
fn check_report(reason: &TerminationReason, evaluations: usize) -> Result<(), IdentError> {
    if reason.was_successful() {
        return Ok(());
    }
    let why = match reason {
        TerminationReason::LostPatience => {
            "the optimiser hit its evaluation limit without settling (the log may not determine the model: too short, too noisy, or not a step)".to_string()
        }
        TerminationReason::User(_) | TerminationReason::Numerical(_) => {
            "the model produced non-finite values along the way (parameters ran away)".to_string()
        }
        TerminationReason::NoImprovementPossible(what) => {
            format!("no further improvement possible at the tolerance on {what}")
        }
        other => format!("the optimiser stopped: {other:?}"),
    };
    Err(IdentError::NoConvergence { why, evaluations })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> PositionModel {
        PositionModel {
            kind: PositionModel::KIND,
            k_rad_per_s_per_v: 3920.0 / 2025.0,
            k_dps_per_pct: 0.0,
            wn_rad_per_s: 45.0,
            zeta: 1.0,
            rmse_deg: 0.0,
        }
    }

    fn with_zeta(zeta: f64) -> PositionModel {
        PositionModel { zeta, ..paper() }
    }

    /// θ''' + 2ζωn θ'' + ωn² θ' = K ωn² V by classic RK4 with a fine step, in degrees.
    fn rk4_deg(m: &PositionModel, volts: f64, t_end: f64) -> f64 {
        let (k, wn, z) = (m.k_rad_per_s_per_v, m.wn_rad_per_s, m.zeta);
        let f = |x: [f64; 3]| {
            [
                x[1],
                x[2],
                k * wn * wn * volts - 2.0 * z * wn * x[2] - wn * wn * x[1],
            ]
        };
        let steps = (t_end / 1e-5).round() as usize;
        let h = t_end / steps as f64;
        let mut x = [0.0; 3];
        for _ in 0..steps {
            let add = |a: [f64; 3], b: [f64; 3], s: f64| {
                [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
            };
            let k1 = f(x);
            let k2 = f(add(x, k1, h / 2.0));
            let k3 = f(add(x, k2, h / 2.0));
            let k4 = f(add(x, k3, h));
            for i in 0..3 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        x[0] * DEG_PER_RAD
    }

    #[test]
    fn zeta_one_matches_the_reference_closed_form() {
        let m = paper();
        let volts = 8.28;
        for &t in &[0.001, 0.01, 0.02, 0.05, 0.1, 0.5, 2.0, 10.0] {
            let (k, wn) = (m.k_rad_per_s_per_v, m.wn_rad_per_s);
            let want = k * volts * (t - 2.0 / wn + (t + 2.0 / wn) * (-wn * t).exp()) * DEG_PER_RAD;
            let got = m.step_deg(t, 100.0, volts);
            assert!(
                (got - want).abs() <= 1e-9 * want.abs().max(1e-6),
                "t {t}: {got} vs {want}"
            );
        }
        assert_eq!(m.step_deg(0.0, 100.0, volts), 0.0);
        assert_eq!(m.step_deg(-1.0, 100.0, volts), 0.0);
    }

    #[test]
    fn closed_forms_agree_with_numerical_integration() {
        for &z in &[0.2, 0.5, 0.9, 0.999, 1.0, 1.001, 1.2, 2.0, 5.0] {
            let m = with_zeta(z);
            for &t in &[0.01, 0.03, 0.08, 0.3, 1.0] {
                let want = rk4_deg(&m, 8.28, t);
                let got = m.step_deg(t, 100.0, 8.28);
                assert!(
                    (got - want).abs() < 1e-7 * want.abs().max(1e-3),
                    "ζ {z}, t {t}: {got} vs RK4 {want}"
                );
            }
        }
    }

    #[test]
    fn branches_are_continuous_through_zeta_one() {
        // The trig, series and hyperbolic branches meet smoothly: for ζ = 1 ± δ the
        // response differs from ζ = 1 by about δ·∂y/∂ζ, at any t.
        for &t in &[0.005, 0.02, 0.0222, 0.03, 0.1, 1.0, 10.0] {
            let y1 = unit_ramp(t, 45.0, 1.0);
            for &d in &[1e-9, 1e-6, 1e-4, 1e-2] {
                for s in [-1.0, 1.0] {
                    let y = unit_ramp(t, 45.0, 1.0 + s * d).y;
                    let lin = y1.y + s * d * y1.dy_dzeta;
                    assert!(
                        (y - lin).abs() < 10.0 * d * d + 1e-14 * y.abs().max(1.0),
                        "t {t} δ {}: {y} vs {lin}",
                        s * d
                    );
                }
            }
        }
        // And exactly at the branch switch |q t²| = 1.
        for &z in &[0.5, 1.5] {
            let q: f64 = 45.0 * 45.0 * (1.0 - z * z);
            let t_switch = 1.0 / q.abs().sqrt();
            let a = unit_ramp(t_switch * (1.0 - 1e-12), 45.0, z).y;
            let b = unit_ramp(t_switch * (1.0 + 1e-12), 45.0, z).y;
            assert!((a - b).abs() < 1e-12, "ζ {z}: {a} vs {b}");
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        for &z in &[0.3, 0.8, 0.9999, 1.0, 1.0001, 1.3, 3.0] {
            for &wn in &[5.0, 45.0, 300.0] {
                for &t in &[0.002, 0.02, 0.1, 1.0, 5.0] {
                    let u = unit_ramp(t, wn, z);
                    let hw = 1e-6 * wn;
                    let fw = (unit_ramp(t, wn + hw, z).y - unit_ramp(t, wn - hw, z).y) / (2.0 * hw);
                    let hz = 1e-6 * z;
                    let fz = (unit_ramp(t, wn, z + hz).y - unit_ramp(t, wn, z - hz).y) / (2.0 * hz);
                    let scale = t.max(1.0 / wn);
                    assert!(
                        (u.dy_dwn - fw).abs() < 1e-6 * scale / wn,
                        "∂ωn ζ {z} ωn {wn} t {t}: {} vs {fw}",
                        u.dy_dwn
                    );
                    assert!(
                        (u.dy_dzeta - fz).abs() < 1e-6 * scale,
                        "∂ζ ζ {z} ωn {wn} t {t}: {} vs {fz}",
                        u.dy_dzeta
                    );
                }
            }
        }
    }

    #[test]
    fn overdamped_far_out_does_not_overflow() {
        let y = unit_ramp(10.0, 2000.0, 50.0);
        assert!(y.y.is_finite() && y.dy_dwn.is_finite() && y.dy_dzeta.is_finite());
        // ζ ≫ 1: a slow pole at ωn/(2ζ) and a fast one; lag 2ζ/ωn.
        assert!((y.y - (10.0 - 2.0 * 50.0 / 2000.0)).abs() < 1e-3);
    }

    #[test]
    fn jacobian_matches_levenberg_marquardt_numerical_check() {
        let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.02).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&ti| with_zeta(1.3).step_deg(ti, 80.0, 8.0))
            .collect();
        let mut p = PositionProblem {
            t: &t,
            y_deg: &y,
            volts: 6.4,
            free_zeta: true,
            p: DVector::from_vec(vec![1.7, 40.0_f64.ln(), 1.1_f64.ln()]),
            jacobians: Cell::new(0),
        };
        let num = levenberg_marquardt::differentiate_numerically(&mut p).expect("finite");
        let ana = p.jacobian().expect("finite");
        assert!((num - ana).abs().max() < 1e-5, "position Jacobian");

        let mut s = SpeedProblem {
            t: &t,
            y_deg: &y,
            p: DVector::from_vec(vec![700.0, 0.09_f64.ln()]),
        };
        let num = levenberg_marquardt::differentiate_numerically(&mut s).expect("finite");
        let ana = s.jacobian().expect("finite");
        assert!((num - ana).abs().max() < 1e-5, "speed Jacobian");
    }

    #[test]
    fn num_den_is_paper_eq_6() {
        let (num, den) = paper().num_den_rad_per_v();
        assert!((num[0] - 3920.0).abs() < 1e-9);
        assert_eq!(den, vec![1.0, 90.0, 2025.0, 0.0]);
    }

    #[test]
    fn exact_model_data_is_recovered() {
        let t: Vec<f64> = (1..=500).map(|k| k as f64 * 0.02).collect();
        let truth = with_zeta(1.0);
        let y: Vec<f64> = t
            .iter()
            .map(|&ti| truth.step_deg(ti, 100.0, 8.28))
            .collect();
        let fit = fit_position_step(&t, &y, 100.0, 8.28, Zeta::Fixed1).expect("fit");
        assert!((fit.model.k_rad_per_s_per_v - truth.k_rad_per_s_per_v).abs() < 1e-8);
        assert!((fit.model.wn_rad_per_s - 45.0).abs() < 1e-6);
        assert!(fit.model.rmse_deg < 1e-6);
        // The paper's K0 = θ(2)/(2V) = K(1 − 2/(2ωn)) = 1.893 (the paper's 1.89).
        assert!((fit.initial_k_rad_per_s_per_v - 1.8926).abs() < 1e-3);

        let truth = with_zeta(0.7);
        let y: Vec<f64> = t.iter().map(|&ti| truth.step_deg(ti, -60.0, 7.9)).collect();
        let fit = fit_position_step(&t, &y, -60.0, 7.9, Zeta::Free).expect("fit");
        assert!((fit.model.zeta - 0.7).abs() < 1e-6, "ζ {}", fit.model.zeta);
        assert!((fit.model.wn_rad_per_s - 45.0).abs() < 1e-4);
        assert!((fit.model.k_rad_per_s_per_v - truth.k_rad_per_s_per_v).abs() < 1e-8);
    }

    #[test]
    fn exact_speed_data_is_recovered() {
        let m = SpeedModel {
            kind: SpeedModel::KIND,
            method: SpeedModel::METHOD_LS,
            k_rpm_per_pct: 133.0 / 90.0,
            steady_rpm: 133.0,
            tau_s: 0.084,
            rmse_rpm: 0.0,
        };
        let t: Vec<f64> = (0..=50).map(|k| k as f64 * 0.02).collect();
        let y: Vec<f64> = t.iter().map(|&ti| m.angle_deg(ti)).collect();
        let fit = fit_speed_step(&t, &y, 90.0).expect("fit");
        let ls = fit.least_squares;
        assert!((ls.steady_rpm - 133.0).abs() < 1e-6 && (ls.tau_s - 0.084).abs() < 1e-9);
        assert!((ls.k_rpm_per_pct - 133.0 / 90.0).abs() < 1e-8);
        // Without quantisation the midpoint convention puts the 63.2 % point within a
        // fraction of a millisecond of τ (linear interpolation of a convex-down curve).
        let p = fit.point_632;
        assert!((p.tau_s - 0.084).abs() < 1.5e-3, "τ632 {}", p.tau_s);
        assert!(
            (p.steady_rpm - 133.0).abs() < 0.1,
            "steady {}",
            p.steady_rpm
        );
        assert_eq!(fit.t_s[0], 0.01);
        assert_eq!(fit.t_s.len(), 50);
    }
}

/// The helpers and the models' closed forms at their edges, each against a value worked
/// out by hand (issue 12, docs/mutants-6.md).
#[cfg(test)]
mod helper_tests {
    use super::*;

    fn speed_model(steady_rpm: f64, tau_s: f64) -> SpeedModel {
        SpeedModel {
            kind: SpeedModel::KIND,
            method: SpeedModel::METHOD_632,
            k_rpm_per_pct: steady_rpm / 90.0,
            steady_rpm,
            tau_s,
            rmse_rpm: 0.0,
        }
    }

    #[test]
    fn a_step_command_is_finite_non_zero_and_within_100_pct() {
        for ok in [100.0, -100.0, 0.5, -1.0] {
            assert_eq!(check_command(ok), Ok(()), "{ok}");
        }
        for bad in [100.000_001, -100.5, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(check_command(bad), Err(IdentError::BadInput { why, .. }) if why.contains("within")),
                "{bad}"
            );
        }
        assert!(matches!(
            check_command(0.0),
            Err(IdentError::BadInput { why, .. }) if why.contains("excites nothing")
        ));
    }

    #[test]
    fn a_log_is_checked_in_order_and_made_relative_to_its_first_angle() {
        let t: Vec<f64> = (0..10).map(|k| k as f64 * 0.1).collect();
        let y: Vec<f64> = (0..10).map(|k| 100.0 + 2.0 * k as f64).collect();
        // From t = 0 the first angle is the zero: 0, 2, …, 18.
        let r = relative_log(&t, &y, 50.0).unwrap();
        assert_eq!(r[0], 0.0);
        assert_eq!(r[9], 18.0);
        // A log that starts after the step keeps its angles (the zero was before it).
        let late: Vec<f64> = t.iter().map(|x| x + 0.05).collect();
        assert_eq!(relative_log(&late, &y, 50.0).unwrap()[0], 100.0);
        assert_eq!(
            relative_log(&t[..9], &y, 50.0),
            Err(IdentError::LengthMismatch {
                times: 9,
                angles: 10
            })
        );
        assert_eq!(
            relative_log(&t[..9], &y[..9], 50.0),
            Err(IdentError::TooFewSamples { got: 9, need: 10 })
        );
        let mut bad = y.clone();
        bad[4] = f64::NAN;
        assert!(matches!(
            relative_log(&t, &bad, 50.0),
            Err(IdentError::NonFinite {
                what: "angle_deg",
                index: 4,
                ..
            })
        ));
        let mut bt = t.clone();
        bt[0] = -0.1;
        assert_eq!(
            relative_log(&bt, &y, 50.0),
            Err(IdentError::BadTimes {
                index: 0,
                prev: 0.0,
                value: -0.1
            })
        );
        let mut bt = t.clone();
        bt[5] = bt[4];
        assert_eq!(
            relative_log(&bt, &y, 50.0),
            Err(IdentError::BadTimes {
                index: 5,
                prev: 0.4,
                value: 0.4
            })
        );
        // A time that goes back: the error names it, not the one before.
        bt[5] = 0.35;
        assert_eq!(
            relative_log(&bt, &y, 50.0),
            Err(IdentError::BadTimes {
                index: 5,
                prev: t[4],
                value: 0.35
            })
        );
        // 2.9° of travel is too little; 3° is enough.
        let small: Vec<f64> = (0..10).map(|k| k as f64 * 2.9 / 9.0).collect();
        assert!(matches!(
            relative_log(&t, &small, 50.0),
            Err(IdentError::NeverMoved { min_deg, .. }) if min_deg == MIN_TRAVEL_DEG
        ));
        let enough: Vec<f64> = (0..10).map(|k| k as f64 / 3.0).collect();
        assert!(relative_log(&t, &enough, 50.0).is_ok());
        // The travel counts either way: 100 → 82 under −50 % is fine, under +50 % wrong.
        let down: Vec<f64> = (0..10).map(|k| 100.0 - 2.0 * k as f64).collect();
        assert!(relative_log(&t, &down, -50.0).is_ok());
        assert_eq!(
            relative_log(&t, &down, 50.0),
            Err(IdentError::WrongDirection {
                end_deg: -18.0,
                command_pct: 50.0
            })
        );
    }

    #[test]
    fn the_line_is_least_squares_over_the_samples_from_a_time() {
        // y = 3t + 1 from t = 2 on, junk before: the line is exact.
        let t: Vec<f64> = (0..10).map(|k| k as f64 * 0.5).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&x| if x >= 2.0 { 3.0 * x + 1.0 } else { 50.0 })
            .collect();
        let (a, b) = line_fit(&t, &y, 2.0);
        assert!(
            (a - 3.0).abs() < 1e-12 && (b - 1.0).abs() < 1e-12,
            "{a} {b}"
        );
        // (0, 0), (1, 1), (2, 3): slope 1.5, intercept −1/6 (by the normal equations).
        let (a, b) = line_fit(&[0.0, 1.0, 2.0], &[0.0, 1.0, 3.0], 0.0);
        assert!(
            (a - 1.5).abs() < 1e-15 && (b + 1.0 / 6.0).abs() < 1e-15,
            "{a} {b}"
        );
        // At least the last three samples: from 4.5 s (one sample) the last three,
        // 3.5–4.5 s (one sample alone would be slope 0).
        let (a, b) = line_fit(&t, &y, 4.5);
        assert!(
            (a - 3.0).abs() < 1e-12 && (b - 1.0).abs() < 1e-12,
            "{a} {b}"
        );
        // From past the end: every sample; a constant is slope 0, intercept 5.
        let (a, b) = line_fit(&t, &[5.0; 10], 100.0);
        assert_eq!((a, b), (0.0, 5.0));
    }

    #[test]
    fn rms_is_the_root_of_the_mean_square() {
        assert_eq!(rms(&[3.0, -4.0]), 12.5f64.sqrt());
        assert_eq!(rms(&[2.0]), 2.0);
        assert_eq!(rms(&[]), 0.0);
    }

    #[test]
    fn an_unfinished_fit_says_why() {
        assert_eq!(
            check_report(
                &TerminationReason::Converged {
                    ftol: true,
                    xtol: false
                },
                3
            ),
            Ok(())
        );
        let e = check_report(&TerminationReason::LostPatience, 42).unwrap_err();
        assert!(
            matches!(&e, IdentError::NoConvergence { why, evaluations: 42 } if why.contains("evaluation limit")),
            "{e}"
        );
        let e = check_report(&TerminationReason::Numerical("jacobian"), 7).unwrap_err();
        assert!(
            matches!(&e, IdentError::NoConvergence { why, evaluations: 7 } if why.contains("non-finite")),
            "{e}"
        );
    }

    /// θ(t) = K·V·(t − 2/ωn + (t + 2/ωn)e^{−ωn t}) at ζ = 1 (the reference's form), with
    /// V = pwm/100·battery, in degrees; 0 before the step.
    #[test]
    fn the_position_step_scales_with_the_volts() {
        let m = PositionModel {
            kind: PositionModel::KIND,
            k_rad_per_s_per_v: 2.0,
            k_dps_per_pct: 0.0,
            wn_rad_per_s: 10.0,
            zeta: 1.0,
            rmse_deg: 0.0,
        };
        let (t, w): (f64, f64) = (0.3, 10.0);
        let volts = 0.5 * 8.0;
        let rad = 2.0 * volts * (t - 2.0 / w + (t + 2.0 / w) * (-w * t).exp());
        assert!((m.step_deg(t, 50.0, 8.0) - rad.to_degrees()).abs() < 1e-9);
        assert_eq!(m.step_deg(0.0, 50.0, 8.0), 0.0);
        assert_eq!(m.step_deg(-1.0, 50.0, 8.0), 0.0);
        assert_eq!(
            m.num_den_rad_per_v(),
            (vec![200.0], vec![1.0, 20.0, 100.0, 0.0])
        );
    }

    #[test]
    fn k0_is_read_at_two_seconds_or_the_end_of_a_shorter_log() {
        let m = PositionModel {
            kind: PositionModel::KIND,
            k_rad_per_s_per_v: 2.0,
            k_dps_per_pct: 0.0,
            wn_rad_per_s: 45.0,
            zeta: 1.0,
            rmse_deg: 0.0,
        };
        let fit = |t_end: f64| PositionFit {
            model: m,
            initial_k_rad_per_s_per_v: 1.9,
            residual_deg: vec![],
            t_s: vec![0.0, t_end],
            model_deg: vec![],
            iterations: 0,
            battery_v: 8.0,
            pwm_pct: 100.0,
        };
        // θ(2 s) = K0·2·V = 1.9·2·8 = 30.4 rad; a 1.5 s log reads it at 1.5 s.
        assert!((fit(3.0).theta_k0_rad() - 30.4).abs() < 1e-12);
        assert!((fit(1.5).theta_k0_rad() - 1.9 * 1.5 * 8.0).abs() < 1e-12);
    }

    /// `e` is a log too short, of `duration_s`, that needed `need_s` (to `tol`).
    fn assert_too_short(e: &IdentError, duration_s: f64, need_s: f64, tol: f64) {
        assert!(
            matches!(e, IdentError::LogTooShort { duration_s: d, need_s: n, .. }
                if *d == duration_s && (n - need_s).abs() <= tol),
            "{e:?}"
        );
    }

    /// Add +`a`, −`a`, +`a`, … to every sample after the first (a noise that no smooth
    /// model follows: its RMSE against the noiseless model is `a`).
    fn alternate(y: &mut [f64], a: f64) {
        for (i, v) in y.iter_mut().enumerate().skip(1) {
            *v += if i % 2 == 0 { a } else { -a };
        }
    }

    /// The ζ = 1 model's angle in degrees for K rad/s/V at `volts`, sampled every 20 ms
    /// for `t_end_s`.
    fn position_log(k: f64, wn: f64, volts: f64, t_end_s: f64) -> (Vec<f64>, Vec<f64>) {
        let n = (t_end_s / 0.02).round() as usize;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 * 0.02).collect();
        let y = t
            .iter()
            .map(|&x| (k * volts * (x - 2.0 / wn + (x + 2.0 / wn) * (-wn * x).exp())).to_degrees())
            .collect();
        (t, y)
    }

    #[test]
    fn the_fit_starts_from_the_ramps_lag_bounded_by_a_quarter_sample_and_a_quarter_log() {
        // ωn = 150: the ramp's lag 2/ωn = 13.3 ms is shorter than a sample (20 ms) and
        // longer than a quarter of one: the start is ωn0 = 150 itself.
        let (t, y) = position_log(1.9, 150.0, 8.0, 2.0);
        let s = PositionStart::from_log(&t, &y, 8.0);
        assert!((s.wn0 - 150.0).abs() < 1e-6, "{}", s.wn0);
        // K0 = θ(2 s)/(2 s · V): the ramp's K less its lag, 1.9·(2 − 2/150)/2.
        assert!((s.k_paper - 1.9 * (2.0 - 2.0 / 150.0) / 2.0).abs() < 1e-9);
        assert_eq!(s.k0, s.k_paper);
        // The same log begun at 0.5 s: the shortest sample is still 20 ms (the times'
        // differences, not their sums), and the start the same.
        let late: Vec<f64> = t.iter().map(|x| x + 0.5).collect();
        let y_late: Vec<f64> = late
            .iter()
            .map(|&x| {
                (1.9 * 8.0 * (x - 2.0 / 150.0 + (x + 2.0 / 150.0) * (-150.0 * x).exp()))
                    .to_degrees()
            })
            .collect();
        let s = PositionStart::from_log(&late, &y_late, 8.0);
        assert!((s.wn0 - 150.0).abs() < 1e-6, "{}", s.wn0);
        // ωn = 1: a lag of 2 s, past a quarter of the 2 s log: 0.5 s, ωn0 = 4.
        let (t, y) = position_log(1.9, 1.0, 8.0, 2.0);
        assert_eq!(PositionStart::from_log(&t, &y, 8.0).wn0, 4.0);
        // A log with a gap, from 0 to 4.1 s: K0 is read at 4.1 s, the nearest time to
        // 2 s after the step, not at the step itself (θ/t there is 0/0).
        let gap: Vec<f64> = std::iter::once(0.0)
            .chain((0..100).map(|i| 4.1 + i as f64 * 0.02))
            .collect();
        let ramp: Vec<f64> = gap.iter().map(|&x| 100.0 * x).collect();
        let s = PositionStart::from_log(&gap, &ramp, 8.0);
        assert!(
            (s.k_paper - 100.0 / DEG_PER_RAD / 8.0).abs() < 1e-12,
            "{}",
            s.k_paper
        );
        // A wheel that stopped: the last half is flat, and the start is one sample's.
        let y: Vec<f64> = t.iter().map(|&x| 100.0 * x.min(0.8)).collect();
        let wn0 = PositionStart::from_log(&t, &y, 8.0).wn0;
        assert!((wn0 - 2.0 / 0.02).abs() < 1e-9, "{wn0}");
    }

    #[test]
    fn a_fit_off_by_a_few_degrees_on_a_long_travel_is_no_poor_fit() {
        // ±5° on every other sample of a ~1800° step: the RMSE, 5°, is over 2° but
        // under 1 % of the travel, so the fit stands.
        let (t, mut y) = position_log(1.9356, 45.0, 8.28, 2.0);
        alternate(&mut y, 5.0);
        let fit = fit_position_step(&t, &y, 100.0, 8.28, Zeta::Fixed1).unwrap();
        assert!(
            (4.5..5.5).contains(&fit.model.rmse_deg),
            "{}",
            fit.model.rmse_deg
        );
        assert!((fit.model.k_rad_per_s_per_v - 1.9356).abs() < 0.01);
    }

    #[test]
    fn the_fit_is_the_least_squares_minimum_not_merely_near_it() {
        // On the ±5° log: at the fitted (K, ωn) the sum of squares is stationary. Its
        // relative slope along each parameter, SSE'·p/SSE by central differences, is
        // at the differences' own rounding (2e-9 here).
        let (t, mut y) = position_log(1.9356, 45.0, 8.28, 2.0);
        alternate(&mut y, 5.0);
        let fit = fit_position_step(&t, &y, 100.0, 8.28, Zeta::Fixed1).unwrap();
        let sse = |k: f64, wn: f64| {
            let m = PositionModel {
                k_rad_per_s_per_v: k,
                wn_rad_per_s: wn,
                ..fit.model
            };
            t.iter()
                .zip(&y)
                .map(|(&ti, &yi)| (m.step_deg(ti, 100.0, 8.28) - yi).powi(2))
                .sum::<f64>()
        };
        let (k, wn) = (fit.model.k_rad_per_s_per_v, fit.model.wn_rad_per_s);
        let s0 = sse(k, wn);
        let h = 1e-6;
        let dk = (sse(k * (1.0 + h), wn) - sse(k * (1.0 - h), wn)) / (2.0 * h) / s0;
        let dw = (sse(k, wn * (1.0 + h)) - sse(k, wn * (1.0 - h))) / (2.0 * h) / s0;
        assert!(dk.abs() < 1e-6 && dw.abs() < 1e-6, "{dk:e} {dw:e}");
    }

    #[test]
    fn the_speed_models_angle_rmse_is_against_its_closed_form() {
        // ω∞ = 60 rpm = 360°/s, τ = 0.1 s: θ(τ) = ω∞τ/e, θ(2τ) = ω∞τ(1 + e⁻²).
        let m = speed_model(60.0, 0.1);
        let t = [0.1, 0.2];
        let e1 = (-1.0f64).exp();
        let e2 = (-2.0f64).exp();
        let exact = [36.0 * e1, 36.0 * (1.0 + e2)];
        assert!(speed_angle_rmse_deg(&m, &t, &exact) < 1e-12);
        let want = ((exact[0].powi(2) + exact[1].powi(2)) / 2.0).sqrt();
        assert!((speed_angle_rmse_deg(&m, &t, &[0.0, 0.0]) - want).abs() < 1e-12);
    }

    /// The first-order model's angle in degrees, 6·rpm·(t − τ(1 − e^{−t/τ})), every 20 ms
    /// for `t_end_s`.
    fn speed_log(steady_rpm: f64, tau_s: f64, t_end_s: f64) -> (Vec<f64>, Vec<f64>) {
        let n = (t_end_s / 0.02).round() as usize;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 * 0.02).collect();
        let y = t
            .iter()
            .map(|&x| 6.0 * steady_rpm * (x - tau_s * (1.0 - (-x / tau_s).exp())))
            .collect();
        (t, y)
    }

    #[test]
    fn the_model_that_fits_the_angle_better_by_half_is_chosen() {
        // An exact first-order angle: its own model's RMSE is ~0, the position model's
        // is not, and the speed model is picked.
        let (t, y) = speed_log(120.0, 0.15, 3.0);
        let c = choose_model(&t, &y, 80.0, 8.0).unwrap();
        let (p, s) = (c.position_rmse_deg.unwrap(), c.speed_rmse_deg.unwrap());
        assert!(s < 1e-6 && p > 1.0, "{p} {s}");
        assert_eq!(c.kind, StepModelKind::Speed, "{}", c.why);
        // An exact position-model angle: the position model is kept.
        let (t, y) = position_log(1.9356, 45.0, 8.0, 2.0);
        let c = choose_model(&t, &y, 100.0, 8.0).unwrap();
        assert!(
            c.position_rmse_deg.unwrap() < 1e-6,
            "{:?}",
            c.position_rmse_deg
        );
        assert_eq!(c.kind, StepModelKind::Position, "{}", c.why);
    }

    #[test]
    fn a_speed_fit_of_its_own_model_is_exact_either_way_round() {
        // 120 rpm, τ = 0.15 s, over 3 s: the least squares finds it, and its RMSE
        // against the speed trace is only the midpoint's stamping error (0.014 rpm: the
        // residuals are measured − model, not their sum or ratio, which are ~1 rpm).
        let (t, y) = speed_log(120.0, 0.15, 3.0);
        let f = fit_speed_step(&t, &y, 80.0).unwrap();
        // The paper's method reads the same model: the last 1.5 s's mean speed (the
        // speed is within e⁻¹⁰ of 120 rpm there), and 63.2 % of it between two samples'
        // midpoints, a linear interpolation within 1.5 ms of τ.
        let p = &f.point_632;
        assert!((p.steady_rpm - 120.0).abs() < 0.01, "{}", p.steady_rpm);
        assert!((p.tau_s - 0.15).abs() < 0.0015, "{}", p.tau_s);
        let ls = f.least_squares;
        assert!((ls.steady_rpm - 120.0).abs() < 1e-6 && (ls.tau_s - 0.15).abs() < 1e-6);
        assert!(ls.rmse_rpm < 0.05, "{}", ls.rmse_rpm);
        assert!((ls.k_rpm_per_pct - 1.5).abs() < 1e-6);
        // The same step at −80 %, turning the other way: −120 rpm, the same τ.
        let neg: Vec<f64> = y.iter().map(|v| -v).collect();
        let ls = fit_speed_step(&t, &neg, -80.0).unwrap().least_squares;
        assert!((ls.steady_rpm + 120.0).abs() < 1e-6 && (ls.tau_s - 0.15).abs() < 1e-6);
        assert!((ls.k_rpm_per_pct - 1.5).abs() < 1e-6);
    }

    #[test]
    fn a_log_still_at_rest_at_two_seconds_starts_the_fit_from_its_ramps_slope() {
        // At rest until 2 s, then 100°/s to 4 s: the paper's K0 = θ(2 s)/(2 s·V) is 0,
        // and the start is the ramp's own K, 100°/s over 8 V in rad/s/V.
        let t: Vec<f64> = (0..=200).map(|i| i as f64 * 0.02).collect();
        let y: Vec<f64> = t.iter().map(|&x| 100.0 * (x - 2.0).max(0.0)).collect();
        let s = PositionStart::from_log(&t, &y, 8.0);
        assert_eq!(s.k_paper, 0.0);
        assert!((s.k0 - 100.0 / DEG_PER_RAD / 8.0).abs() < 1e-9, "{}", s.k0);
    }

    #[test]
    fn a_speed_that_never_reaches_63_pct_before_the_last_half_asks_for_twice_the_log() {
        // θ = 100t⁴ over 2 s: the speed 400t³ averages 1500°/s over the last half,
        // and reaches 63.2 % of that only at 1.33 s, inside the last half.
        let t: Vec<f64> = (0..=100).map(|i| i as f64 * 0.02).collect();
        let y: Vec<f64> = t.iter().map(|&x| 100.0 * x.powi(4)).collect();
        let e = fit_speed_step(&t, &y, 80.0).unwrap_err();
        assert_too_short(&e, 2.0, 4.0, 0.0);
    }

    #[test]
    fn a_position_log_shorter_than_four_ramp_lags_says_how_long_it_must_be() {
        // ωn = 2.5, ζ = 1: the ramp's lag 2ζ/ωn is 0.8 s, and 4 of them, 3.2 s, are
        // needed; the log lasts 2 s.
        let (t, y) = position_log(1.9, 2.5, 8.0, 2.0);
        let e = fit_position_step(&t, &y, 100.0, 8.0, Zeta::Fixed1).unwrap_err();
        assert_too_short(&e, 2.0, 3.2, 1e-6);
    }

    #[test]
    fn a_fit_that_lands_outside_the_motors_range_of_wn_is_no_model() {
        // ωn = 0.4 rad/s, under MIN_WN = 0.5, fitted exactly from 24 s (over 4 lags of
        // 5 s) with ζ = 1 in its range: still no model of an NXT motor.
        let n = 1200;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 * 0.02).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&x| (1.9 * 8.0 * (x - 5.0 + (x + 5.0) * (-0.4 * x).exp())).to_degrees())
            .collect();
        let e = fit_position_step(&t, &y, 100.0, 8.0, Zeta::Fixed1).unwrap_err();
        assert!(
            matches!(e, IdentError::NotAStep { wn_rad_per_s, zeta, rmse_deg, .. }
                if (wn_rad_per_s - 0.4).abs() < 1e-6 && zeta == 1.0 && rmse_deg < 1e-6),
            "{e:?}"
        );
    }

    #[test]
    fn an_overdamped_logs_ramp_lag_is_two_zeta_over_wn() {
        // ωn = 8, ζ = 2 (free): the lag 2ζ/ωn is 0.5 s, 4 lags are 2 s, and the log
        // lasts 1.5 s.
        let m = PositionModel {
            kind: PositionModel::KIND,
            k_rad_per_s_per_v: 1.9,
            k_dps_per_pct: 0.0,
            wn_rad_per_s: 8.0,
            zeta: 2.0,
            rmse_deg: 0.0,
        };
        let t: Vec<f64> = (0..=75).map(|i| i as f64 * 0.02).collect();
        let y: Vec<f64> = t.iter().map(|&x| m.step_deg(x, 100.0, 8.0)).collect();
        let e = fit_position_step(&t, &y, 100.0, 8.0, Zeta::Free).unwrap_err();
        assert_too_short(&e, 1.5, 2.0, 1e-6);
    }

    #[test]
    fn a_position_fit_counts_its_jacobians_as_iterations() {
        // Our own count, pinned to catch change: from the ramp's start (ωn0 = 45, K0 a
        // little under K) the exact model is found in two Jacobians.
        let (t, y) = position_log(1.9356, 45.0, 8.28, 2.0);
        let fit = fit_position_step(&t, &y, 100.0, 8.28, Zeta::Fixed1).unwrap();
        assert_eq!(fit.iterations, 2);
        assert!((fit.model.wn_rad_per_s - 45.0).abs() < 1e-6);
    }

    #[test]
    fn the_first_order_model_must_fit_one_and_a_half_times_better() {
        // 1.5 × 10° = 15°: a position RMSE over 15° loses, 15° itself or under keeps it.
        assert!(speed_fits_better(10.0, 16.0));
        assert!(!speed_fits_better(10.0, 15.0));
        assert!(!speed_fits_better(10.0, 12.0));
        assert!(speed_fits_better(1.0, 2.0));
        assert!(!speed_fits_better(2.0, 1.0));
    }

    #[test]
    fn a_fit_poor_for_its_travel_is_no_model_and_a_close_one_on_a_short_travel_stands() {
        // ±50° on a ~1800° step: RMSE 50°, over 1 % of the travel and over 2°.
        let (t, y) = position_log(1.9356, 45.0, 8.28, 2.0);
        let mut big = y;
        alternate(&mut big, 50.0);
        let e = fit_position_step(&t, &big, 100.0, 8.28, Zeta::Fixed1).unwrap_err();
        assert!(
            matches!(e, IdentError::NotAStep { rmse_deg, wn_rad_per_s, .. }
                if (45.0..55.0).contains(&rmse_deg) && (MIN_WN..=MAX_WN).contains(&wn_rad_per_s)),
            "{e:?}"
        );
        // ±1.5° on a ~100° step (5.6 % PWM): RMSE 1.5°, over 1 % of the travel but
        // under 2°, the encoder's own few counts: the fit stands.
        let (t, mut small) = position_log(1.9356, 45.0, 0.45, 2.0);
        alternate(&mut small, 1.5);
        let fit = fit_position_step(&t, &small, 5.625, 8.0, Zeta::Fixed1).unwrap();
        assert!(
            (1.3..1.7).contains(&fit.model.rmse_deg),
            "{}",
            fit.model.rmse_deg
        );
    }

    #[test]
    fn a_speed_log_shorter_than_six_time_constants_says_how_long_it_must_be() {
        // τ = 0.5 s over 2 s: 4τ, and 6τ = 3 s are needed.
        let (t, y) = speed_log(120.0, 0.5, 2.0);
        let e = fit_speed_step(&t, &y, 80.0).unwrap_err();
        assert_too_short(&e, 2.0, 3.0, 1e-3);
    }

    /// ω(t) = ω∞(1 − e^{−t/τ}) rpm, θ(t) = 6ω∞(t − τ(1 − e^{−t/τ})) deg.
    #[test]
    fn the_speed_model_is_a_first_order_lag() {
        let m = speed_model(133.0, 0.084);
        let e: f64 = (-1.0f64).exp();
        assert!((m.speed_rpm(0.084) - 133.0 * (1.0 - e)).abs() < 1e-12);
        assert!((m.speed_rpm(1.0) - 133.0 * (1.0 - (-1.0f64 / 0.084).exp())).abs() < 1e-12);
        assert_eq!(m.speed_rpm(0.0), 0.0);
        assert_eq!(m.speed_rpm(-0.5), 0.0);
        let want: f64 = 6.0 * 133.0 * (0.5 - 0.084 * (1.0 - (-0.5f64 / 0.084).exp()));
        assert!(
            (m.angle_deg(0.5) - want).abs() < 1e-12,
            "{}",
            m.angle_deg(0.5)
        );
        assert_eq!(m.angle_deg(0.0), 0.0);
        assert_eq!(m.angle_deg(-0.5), 0.0);
        assert_eq!(
            m.num_den_rpm_per_pct(),
            (vec![133.0 / 90.0], vec![0.084, 1.0])
        );
    }
}
