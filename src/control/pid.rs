//! The discrete PID controller of the host-side position loop (lab 2): [`Pid`] turns a
//! set-point and a tacho measurement, both in degrees, into a motor command in % PWM, one
//! fixed-rate step at a time. It is the parallel (non-interacting) form
//! `u = kp·e + ki·∫e dt + kd·de/dt`, with gains in % per degree (and per second, or times
//! seconds), a first-order filter on the derivative, derivative on error or on measurement,
//! set-point weighting of the proportional term (`kp·(b·r − y)`, the two-degree-of-freedom
//! form of Åström & Hägglund §3.4), output limits with anti-windup by conditional
//! integration, and bumpless gain changes.
//! The discretisation follows the implementation sections of Åström & Hägglund, *Advanced
//! PID Control* (ISA, 2006), and Åström & Murray, *Feedback Systems*, ch. 10 "PID Control"
//! (1st ed.): backward rectangle for the integral, backward difference for the filtered
//! derivative, and an integral state that holds the I *term* rather than a sum of errors.
//! The module owns no clock: the caller passes the time step to every
//! [`update`](Pid::update).

use serde::{Deserialize, Serialize};

/// Parallel-form gains. Units: kp in %/deg, ki in %/(deg*s), kd in %*s/deg.
///
/// The controller is `u = kp·e + ki·∫e dt + kd·de/dt` with `e` in degrees and `u` in %
/// PWM. Negative gains are accepted (a reverse-acting loop); non-finite ones are not.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidGains {
    /// Proportional gain, %/deg.
    pub kp: f64,
    /// Integral gain, %/(deg·s).
    pub ki: f64,
    /// Derivative gain, %·s/deg.
    pub kd: f64,
}

/// Which signal the derivative term differentiates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DerivativeOn {
    /// `d/dt (setpoint − measurement)`: the textbook form; a set-point step gives a
    /// derivative kick `kd·Δe/dt` (filtered by `Tf` if set).
    #[default]
    Error,
    /// `d/dt (−measurement)`: identical to [`Error`](DerivativeOn::Error) for a constant
    /// set-point, but a set-point step gives no derivative kick.
    Measurement,
}

/// Everything that defines a [`Pid`] apart from its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidConfig {
    /// The parallel-form gains.
    pub gains: PidGains,
    /// Lower output limit, % PWM (default −100). Must be finite and below `out_max_pct`.
    pub out_min_pct: f64,
    /// Upper output limit, % PWM (default +100). Must be finite and above `out_min_pct`.
    pub out_max_pct: f64,
    /// Which signal the D term differentiates (default [`DerivativeOn::Error`]).
    pub derivative_on: DerivativeOn,
    /// Time constant `Tf` of the first-order filter on the D term, in seconds; 0 means
    /// unfiltered (default 0). Must be finite and ≥ 0.
    pub derivative_filter_s: f64,
    /// Set-point weight `b` of the proportional term, `P = kp·(b·r − y)` (default 1: the
    /// error). Below 1 a set-point step moves the output less at once, and the integral
    /// brings the angle the rest of the way; the loop's response to a disturbance is not
    /// changed. Must be finite, within 0 … 1.
    pub setpoint_weight: f64,
}

impl PidConfig {
    /// A configuration with the given gains and the defaults: output limits ±100 %,
    /// derivative on error, no derivative filter.
    pub fn new(gains: PidGains) -> Self {
        PidConfig {
            gains,
            out_min_pct: -100.0,
            out_max_pct: 100.0,
            derivative_on: DerivativeOn::Error,
            derivative_filter_s: 0.0,
            setpoint_weight: 1.0,
        }
    }

    /// The lab's kick-free structure for `gains`: derivative on the measurement, filtered
    /// by `derivative_filter_s`, set-point weight `setpoint_weight`, limits ±100 %.
    pub fn kick_free(gains: PidGains, derivative_filter_s: f64, setpoint_weight: f64) -> Self {
        PidConfig {
            derivative_on: DerivativeOn::Measurement,
            derivative_filter_s,
            setpoint_weight,
            ..PidConfig::new(gains)
        }
    }
}

/// The terms of one controller step, in % PWM, for display and logging.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PidTerms {
    /// Proportional term `kp·e`.
    pub p: f64,
    /// Integral term (the integrator state after this step).
    pub i: f64,
    /// Derivative term (the filter state after this step).
    pub d: f64,
    /// The output actually returned: `p + i + d` clamped to the limits.
    pub output: f64,
    /// Whether `p + i + d` was outside the limits, so that `output` was clamped.
    pub saturated: bool,
}

/// Why a [`Pid`] refused a configuration, a gain change or a step. The controller's state
/// is left untouched whenever one of these is returned.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum PidError {
    /// A gain was NaN or infinite.
    #[error("PID gain {name} must be finite, got {value}")]
    NonFiniteGain {
        /// `"kp"`, `"ki"` or `"kd"`.
        name: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// The output limits were not finite with `min < max`.
    #[error("PID output limits must be finite with min < max, got [{min}, {max}] %")]
    BadLimits {
        /// The rejected lower limit, %.
        min: f64,
        /// The rejected upper limit, %.
        max: f64,
    },
    /// The derivative filter time constant was negative, NaN or infinite.
    #[error("PID derivative filter time constant must be finite and >= 0 s, got {value} s")]
    BadFilter {
        /// The rejected time constant, s.
        value: f64,
    },
    /// The set-point weight was outside 0 … 1 or not finite.
    #[error("PID set-point weight must be within 0 … 1, got {value}")]
    BadSetpointWeight {
        /// The rejected weight.
        value: f64,
    },
    /// The time step was zero, negative, NaN or infinite.
    #[error("PID time step must be finite and > 0 s, got {value} s")]
    BadDt {
        /// The rejected time step, s.
        value: f64,
    },
    /// The set-point or the measurement was NaN or infinite.
    #[error("PID input {name} must be finite, got {value} deg")]
    NonFiniteInput {
        /// `"setpoint"` or `"measurement"`.
        name: &'static str,
        /// The rejected value, deg.
        value: f64,
    },
    /// A gain outside what a lab position loop takes ([`LAB_GAIN_RANGES`]).
    #[error("{name} {value} is outside {lo} … {hi} {unit}{}", if *value < 0.0 {         ": a negative gain drives the motor away from the set-point" } else { "" })]
    OutOfLabRange {
        /// `"Kp"`, `"Ki"` or `"Kd"`.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// The range, inclusive.
        lo: f64,
        hi: f64,
        /// The gain's unit.
        unit: &'static str,
    },
    /// Finite inputs and gains still produced a non-finite term (floating-point overflow,
    /// e.g. a gain near `f64::MAX`).
    #[error("PID {term} term overflowed to {value}")]
    Overflow {
        /// `"p"`, `"i"` or `"d"`.
        term: &'static str,
        /// The non-finite value.
        value: f64,
    },
}

/// The signals of the previous step that the next one (or a gain change) needs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LastStep {
    /// Error of the proportional term `b·setpoint − measurement`, deg.
    p_error: f64,
    /// The differentiated signal `x` (`e` or `−measurement`), deg.
    x: f64,
}

/// A discrete parallel-form PID controller with output limits, conditional-integration
/// anti-windup, a filtered derivative and bumpless gain changes.
///
/// Each [`update`](Pid::update) with time step `dt` computes, following Åström &
/// Hägglund, *Advanced PID Control*, and Åström & Murray, *Feedback Systems* ch. 10
/// (implementation section):
///
/// - error `e = setpoint − measurement` (deg);
/// - `P = kp·(b·setpoint − measurement)` with the set-point weight `b`
///   ([`PidConfig::setpoint_weight`], 1 by default, when `P = kp·e`);
/// - `I ← I + ki·e·dt`: backward rectangle (uses the current error, so the step's own
///   error already counts in its output). The state is the I *term* in %, not the sum of
///   errors, so changing `ki` mid-run changes only future increments and causes no bump;
/// - `D ← (Tf·D_prev + kd·(x − x_prev)) / (Tf + dt)`: backward difference of the
///   first-order-filtered derivative `kd·s/(1 + s·Tf)`, with `x = e`
///   ([`DerivativeOn::Error`]) or `x = −measurement` ([`DerivativeOn::Measurement`]).
///   With `Tf = 0` this is the plain difference `kd·Δx/dt`. The controller starts from
///   zero state, as its transfer function `C(z)` does (`control::design::pid_tf`): on the
///   first update after [`new`](Pid::new) or [`reset`](Pid::reset) the previous error is
///   taken as 0 (so a set-point step kicks the derivative on error, exactly as `C(z)`
///   predicts), and on measurement the previous measurement as the current one (no kick);
/// - `output = clamp(P + I + D, out_min, out_max)`.
///
/// Anti-windup is by conditional integration (clamping): the integral is not advanced in
/// a step where the trial output `P + I + ki·e·dt + D` lies beyond a limit and `ki·e`
/// pushes further beyond it; integration resumes as soon as the error turns back. In
/// addition the integral state itself is always clamped to `[out_min, out_max]`.
#[derive(Debug, Clone)]
pub struct Pid {
    config: PidConfig,
    /// The I term, %.
    integral: f64,
    /// The filtered D term, %.
    derivative: f64,
    /// `None` until the first update after `new` or `reset`.
    last: Option<LastStep>,
    terms: PidTerms,
}

/// The gains a lab position loop takes, in the order Kp, Ki, Kd: name, range
/// (inclusive) and unit. Above 100 %/deg (1000 %/(deg·s), 10 %·s/deg) a gain saturates
/// the PWM at a degree of error (a degree·second, 0.1°/s); a negative gain drives the
/// motor away from the set-point. The TUI's gain rows and the CLI's `--kp/--ki/--kd`
/// accept these.
pub const LAB_GAIN_RANGES: [(&str, f64, f64, &str); 3] = [
    ("Kp", 0.0, 100.0, "%/deg"),
    ("Ki", 0.0, 1000.0, "%/(deg·s)"),
    ("Kd", 0.0, 10.0, "%·s/deg"),
];

/// Whether `gains` are within [`LAB_GAIN_RANGES`]; if not, which gain and its range.
pub fn check_lab_gains(gains: PidGains) -> Result<(), PidError> {
    let values = [gains.kp, gains.ki, gains.kd];
    for ((name, lo, hi, unit), value) in LAB_GAIN_RANGES.into_iter().zip(values) {
        if !(lo..=hi).contains(&value) {
            return Err(PidError::OutOfLabRange {
                name,
                value,
                lo,
                hi,
                unit,
            });
        }
    }
    Ok(())
}

fn check_gains(gains: &PidGains) -> Result<(), PidError> {
    for (name, value) in [("kp", gains.kp), ("ki", gains.ki), ("kd", gains.kd)] {
        if !value.is_finite() {
            return Err(PidError::NonFiniteGain { name, value });
        }
    }
    Ok(())
}

fn check_config(config: &PidConfig) -> Result<(), PidError> {
    check_gains(&config.gains)?;
    let (min, max) = (config.out_min_pct, config.out_max_pct);
    // Written so that NaN limits fail too.
    if !(min.is_finite() && max.is_finite() && min < max) {
        return Err(PidError::BadLimits { min, max });
    }
    let tf = config.derivative_filter_s;
    if !(tf.is_finite() && tf >= 0.0) {
        return Err(PidError::BadFilter { value: tf });
    }
    let b = config.setpoint_weight;
    if !(0.0..=1.0).contains(&b) {
        return Err(PidError::BadSetpointWeight { value: b });
    }
    Ok(())
}

fn check_finite(term: &'static str, value: f64) -> Result<f64, PidError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PidError::Overflow { term, value })
    }
}

impl Pid {
    /// A controller with the given configuration and zero state (the error before the
    /// first update is taken as 0, as in `C(z)`).
    ///
    /// Errors: [`PidError::NonFiniteGain`], [`PidError::BadLimits`] (non-finite limits or
    /// `out_min >= out_max`), [`PidError::BadFilter`] (`Tf` negative or non-finite),
    /// [`PidError::BadSetpointWeight`] (`b` outside 0 … 1).
    pub fn new(config: PidConfig) -> Result<Pid, PidError> {
        check_config(&config)?;
        Ok(Pid {
            config,
            integral: 0.0,
            derivative: 0.0,
            last: None,
            terms: PidTerms::default(),
        })
    }

    /// One controller step: setpoint and measurement in degrees, dt_s > 0 the time since
    /// the previous call. Returns the output in %, clamped to [out_min, out_max].
    ///
    /// See the [type documentation](Pid) for the equations and the anti-windup rule. The
    /// individual terms are available from [`terms`](Pid::terms) afterwards.
    ///
    /// Errors, with the state left unchanged: [`PidError::BadDt`] if `dt_s` is not finite
    /// and positive, [`PidError::NonFiniteInput`] for a NaN or infinite set-point or
    /// measurement, [`PidError::Overflow`] if a term overflows to infinity.
    pub fn update(
        &mut self,
        setpoint_deg: f64,
        measurement_deg: f64,
        dt_s: f64,
    ) -> Result<f64, PidError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(PidError::BadDt { value: dt_s });
        }
        for (name, value) in [("setpoint", setpoint_deg), ("measurement", measurement_deg)] {
            if !value.is_finite() {
                return Err(PidError::NonFiniteInput { name, value });
            }
        }
        let PidConfig {
            gains,
            out_min_pct: min,
            out_max_pct: max,
            derivative_on,
            derivative_filter_s: tf,
            setpoint_weight: b,
        } = self.config;

        let error = setpoint_deg - measurement_deg;
        let x = match derivative_on {
            DerivativeOn::Error => error,
            DerivativeOn::Measurement => -measurement_deg,
        };

        let p_error = b * setpoint_deg - measurement_deg;
        let p = check_finite("p", gains.kp * p_error)?;

        // From zero state, as the transfer function C(z) assumes: before the first update
        // the error was 0 (the loop at rest at its set-point before the step), so a step
        // of the set-point kicks the derivative on error; on measurement there is no
        // previous measurement to differ from, and no kick.
        let x_prev = match (self.last, derivative_on) {
            (Some(last), _) => last.x,
            (None, DerivativeOn::Error) => 0.0,
            (None, DerivativeOn::Measurement) => x,
        };
        let d = (tf * self.derivative + gains.kd * (x - x_prev)) / (tf + dt_s);
        let d = check_finite("d", d)?;

        // Conditional integration: skip the increment if it would drive the output
        // further beyond a limit it is already (with the increment) beyond.
        let push = gains.ki * error;
        let increment = check_finite("i", push * dt_s)?;
        let trial = p + self.integral + increment + d;
        let winding_up = (trial > max && push > 0.0) || (trial < min && push < 0.0);
        let mut integral = self.integral;
        if !winding_up {
            integral += increment;
        }
        let integral = integral.clamp(min, max);

        let unclamped = p + integral + d;
        if unclamped.is_nan() {
            // Only reachable as +inf + -inf, which check_finite rules out; kept so that a
            // NaN can never leave this function.
            return Err(PidError::Overflow {
                term: "d",
                value: unclamped,
            });
        }
        let output = unclamped.clamp(min, max);

        self.integral = integral;
        self.derivative = d;
        self.last = Some(LastStep { p_error, x });
        self.terms = PidTerms {
            p,
            i: integral,
            d,
            output,
            saturated: !(min..=max).contains(&unclamped),
        };
        Ok(output)
    }

    /// Change the gains without a bump in the output (Åström & Hägglund's bumpless
    /// parameter change).
    ///
    /// The integral is adjusted so that the output the new gains would give for the last
    /// inputs equals the output the old gains gave:
    /// `I += (kp_old − kp_new)·e_last + (D_old − D_new)`, with `e_last` the last
    /// proportional error `b·setpoint − measurement`, where `D_new` is the filtered
    /// derivative state rescaled to the new gain, `D_old·kd_new/kd_old` (0 if
    /// `kd_old = 0`, whose state is always 0). The rescaled state replaces the old one.
    /// Then `I` is clamped to the output limits (so the output can still move if the
    /// adjustment would need more than the limits allow). Because `I` is stored as a term,
    /// a change of `ki` needs no adjustment at all. Before the first update (or after a
    /// [`reset`](Pid::reset)) there is nothing to preserve and the gains are just stored.
    ///
    /// The next update is still a new step: it adds `ki_new·e·dt` and moves the filtered
    /// derivative, so its output differs from the last one by those increments only, not
    /// by the change of `kp` or `kd`.
    ///
    /// Errors, with gains and state unchanged: [`PidError::NonFiniteGain`], or
    /// [`PidError::Overflow`] if the adjustment overflows.
    pub fn set_gains(&mut self, gains: PidGains) -> Result<(), PidError> {
        check_gains(&gains)?;
        if let Some(last) = self.last {
            let old = self.config.gains;
            let d_new = if old.kd == 0.0 || self.derivative == 0.0 {
                0.0
            } else {
                self.derivative * (gains.kd / old.kd)
            };
            let d_new = check_finite("d", d_new)?;
            let integral =
                self.integral + (old.kp - gains.kp) * last.p_error + (self.derivative - d_new);
            if integral.is_nan() {
                return Err(PidError::Overflow {
                    term: "i",
                    value: integral,
                });
            }
            self.integral = integral.clamp(self.config.out_min_pct, self.config.out_max_pct);
            self.derivative = d_new;
        }
        self.config.gains = gains;
        Ok(())
    }

    /// The current gains.
    pub fn gains(&self) -> PidGains {
        self.config.gains
    }

    /// The configuration, with the current gains.
    pub fn config(&self) -> &PidConfig {
        &self.config
    }

    /// The terms of the last update (all zero before the first one and after a reset).
    /// A gain change does not rewrite them: they stay as computed with the old gains
    /// until the next update.
    pub fn terms(&self) -> PidTerms {
        self.terms
    }

    /// Forget the past: zero integral and derivative state, previous error 0, zero terms.
    /// The configuration is kept.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.derivative = 0.0;
        self.last = None;
        self.terms = PidTerms::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.02; // 50 Hz, the lab's loop rate

    fn gains(kp: f64, ki: f64, kd: f64) -> PidGains {
        PidGains { kp, ki, kd }
    }

    fn pid(kp: f64, ki: f64, kd: f64) -> Pid {
        Pid::new(PidConfig::new(gains(kp, ki, kd))).unwrap()
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn config_defaults() {
        let c = PidConfig::new(gains(1.0, 2.0, 3.0));
        assert_eq!(c.out_min_pct, -100.0);
        assert_eq!(c.out_max_pct, 100.0);
        assert_eq!(c.derivative_on, DerivativeOn::Error);
        assert_eq!(c.derivative_filter_s, 0.0);
        assert_eq!(DerivativeOn::default(), DerivativeOn::Error);
    }

    #[test]
    fn p_only_output_is_kp_times_error_and_clamps() {
        let mut c = pid(2.0, 0.0, 0.0);
        // e = 30 − 10 = 20 deg, P = 2 %/deg · 20 deg = 40 %.
        assert_eq!(c.update(30.0, 10.0, DT).unwrap(), 40.0);
        assert_eq!(c.terms().p, 40.0);
        assert!(!c.terms().saturated);
        // e = 100 deg, P = 200 % → clamped to +100 %.
        assert_eq!(c.update(100.0, 0.0, DT).unwrap(), 100.0);
        let t = c.terms();
        assert_eq!((t.p, t.i, t.d, t.output), (200.0, 0.0, 0.0, 100.0));
        assert!(t.saturated);
        // e = 0 − 80 = −80 deg, P = −160 % → clamped to −100 %.
        assert_eq!(c.update(0.0, 80.0, DT).unwrap(), -100.0);
        assert!(c.terms().saturated);
        // e = −50 deg, P = −100 %: exactly on the limit, not saturated.
        assert_eq!(c.update(0.0, 50.0, DT).unwrap(), -100.0);
        assert!(!c.terms().saturated);
    }

    #[test]
    fn integral_accumulates_ki_e_dt() {
        // ki = 0.5 %/(deg·s), e = 10 deg, dt = 0.02 s: 0.5·10·0.02 = 0.1 % per step.
        // Backward rectangle: step k already includes its own increment, I_k = 0.1·k.
        let mut c = pid(0.0, 0.5, 0.0);
        for k in 1..=5 {
            let u = c.update(10.0, 0.0, DT).unwrap();
            assert!(close(u, 0.1 * k as f64, 1e-12), "step {k}: {u}");
            assert_eq!(c.terms().i, u);
        }
        // After 5 steps: 0.5 %.
        assert!(close(c.terms().i, 0.5, 1e-12));
    }

    #[test]
    fn anti_windup_bounds_integral_and_recovers_fast() {
        // kp = 1 %/deg, ki = 5 %/(deg·s), dt = 0.02 s, constant e = 50 deg for 200 steps.
        // P = 50 %, I grows 5·50·0.02 = 5 % per step: after 10 steps I = 50 %, output
        // 100 %. An 11th increment would make the trial output 105 % > 100 % while ki·e > 0,
        // so the integral freezes at 50 %, half the limit.
        let (kp, ki) = (1.0, 5.0);
        let mut c = pid(kp, ki, 0.0);
        for k in 1..=200 {
            let u = c.update(50.0, 0.0, DT).unwrap();
            assert!(c.terms().i <= 100.0, "integral beyond the limit");
            if k >= 10 {
                assert!(close(u, 100.0, 1e-9), "step {k}: {u}");
            }
        }
        let i = c.terms().i;
        assert!(close(i, 50.0, 1e-9), "I = {i}");

        // Error reverses to e = 50 − 60 = −10 deg: P = −10 %, I ← 50 − 1 = 49 %,
        // output 39 %: out of saturation on the very first step.
        let mut steps_aw = 0;
        loop {
            steps_aw += 1;
            c.update(50.0, 60.0, DT).unwrap();
            if !c.terms().saturated {
                break;
            }
            assert!(steps_aw < 100);
        }
        assert_eq!(steps_aw, 1);

        // A plain (unprotected) integrator with the same gains: 200 steps · 5 % = 1000 %.
        // Reversed, it loses 5·10·0.02 = 1 % per step, and the output −10 + I stays above
        // 100 % until I ≤ 110 %: (1000 − 110)/1 = 890 steps, i.e. 17.8 s at 50 Hz, against
        // 1 step (0.02 s) with conditional integration.
        let mut plain_i = 0.0;
        for _ in 0..200 {
            plain_i += ki * 50.0 * DT;
        }
        assert!(close(plain_i, 1000.0, 1e-9));
        let mut steps_plain = 0;
        loop {
            steps_plain += 1;
            plain_i += ki * -10.0 * DT;
            if kp * -10.0 + plain_i <= 100.0 {
                break;
            }
        }
        assert_eq!(steps_plain, 890);
        assert!(steps_plain > 800 * steps_aw);
    }

    #[test]
    fn pure_integrator_stops_at_the_limit() {
        // kp = 0, ki = 5, e = 50: 5 % per step; I reaches 100 % after 20 steps and then
        // every further increment is refused (trial 105 % > 100 %).
        let mut c = pid(0.0, 5.0, 0.0);
        for _ in 0..200 {
            c.update(50.0, 0.0, DT).unwrap();
            assert!(c.terms().i <= 100.0);
        }
        assert!(c.terms().i >= 95.0 - 1e-9);
        // Negative side, symmetric.
        c.reset();
        for _ in 0..200 {
            c.update(-50.0, 0.0, DT).unwrap();
            assert!(c.terms().i >= -100.0);
        }
        assert!(c.terms().i <= -95.0 + 1e-9);
    }

    #[test]
    fn derivative_on_measurement_has_no_setpoint_kick() {
        // kd = 0.01 %·s/deg, Tf = 0.
        let mut cfg = PidConfig::new(gains(0.0, 0.0, 0.01));
        cfg.derivative_on = DerivativeOn::Measurement;
        let mut c = Pid::new(cfg).unwrap();
        assert_eq!(c.update(0.0, 0.0, DT).unwrap(), 0.0);
        // Set-point step 0 → 10 deg, measurement still 0: D = 0.
        assert_eq!(c.update(10.0, 0.0, DT).unwrap(), 0.0);
        assert_eq!(c.terms().d, 0.0);
        // Measurement moves 0 → 1 deg: D = 0.01·(−1 − 0)/0.02 = −0.5 %.
        c.update(10.0, 1.0, DT).unwrap();
        assert!(close(c.terms().d, -0.5, 1e-12));
    }

    #[test]
    fn derivative_on_error_kicks_on_setpoint_step() {
        let mut c = pid(0.0, 0.0, 0.01);
        // First update from zero state (previous error 0): D = 0.01·10/0.02 = 5 %, as C(z).
        assert!(close(c.update(10.0, 0.0, DT).unwrap(), 5.0, 1e-12));
        c.reset();
        c.update(0.0, 0.0, DT).unwrap();
        // Set-point step 0 → 10 deg: D = kd·Δe/dt = 0.01·10/0.02 = 5 %.
        let u = c.update(10.0, 0.0, DT).unwrap();
        assert!(close(u, 5.0, 1e-12), "{u}");
        assert!(close(c.terms().d, 5.0, 1e-12));
        // Set-point held: Δe = 0, D back to 0 (unfiltered).
        assert_eq!(c.update(10.0, 0.0, DT).unwrap(), 0.0);
    }

    #[test]
    fn filter_with_tf_equal_dt_halves_first_derivative() {
        // kd = 2 %·s/deg, set-point ramp of 1 deg/s (Δe = 0.02 deg per step), y = 0.
        // Unfiltered: D = 2·0.02/0.02 = 2 % from the second step on.
        // Tf = dt = 0.02: D_1 = (0.02·0 + 2·0.02)/0.04 = 1 % (half), then
        // D_2 = (0.02·1 + 0.04)/0.04 = 1.5 %, D_3 = (0.02·1.5 + 0.04)/0.04 = 1.75 % → 2 %.
        let mut raw = pid(0.0, 0.0, 2.0);
        let mut cfg = PidConfig::new(gains(0.0, 0.0, 2.0));
        cfg.derivative_filter_s = DT;
        let mut filt = Pid::new(cfg).unwrap();
        let sp = |k: i32| k as f64 * DT;
        assert_eq!(raw.update(sp(0), 0.0, DT).unwrap(), 0.0);
        assert_eq!(filt.update(sp(0), 0.0, DT).unwrap(), 0.0);
        let d_raw = raw.update(sp(1), 0.0, DT).unwrap();
        let d_filt = filt.update(sp(1), 0.0, DT).unwrap();
        assert!(close(d_raw, 2.0, 1e-12), "{d_raw}");
        assert!(close(d_filt, 1.0, 1e-12), "{d_filt}");
        assert!(close(d_filt, d_raw / 2.0, 1e-12));
        assert!(close(filt.update(sp(2), 0.0, DT).unwrap(), 1.5, 1e-12));
        assert!(close(filt.update(sp(3), 0.0, DT).unwrap(), 1.75, 1e-12));
    }

    #[test]
    fn bumpless_gain_change() {
        // A PID with filtered D, driving toward 90 deg along y(t) = 90·(1 − e^(−t/0.3)).
        let old = gains(0.8, 2.0, 0.05);
        let new = gains(1.5, 3.0, 0.1);
        let tf = 0.01;
        let mut cfg = PidConfig::new(old);
        cfg.derivative_filter_s = tf;
        let mut c = Pid::new(cfg).unwrap();
        let y = |k: usize| 90.0 * (1.0 - (-(k as f64) * DT / 0.3).exp());
        let sp = 90.0;
        let mut u_before = 0.0;
        for k in 0..50 {
            u_before = c.update(sp, y(k), DT).unwrap();
        }
        let before = c.terms();
        assert!(!before.saturated);
        assert!(before.d.abs() > 0.1 && before.p.abs() > 0.1, "{before:?}");
        let unchanged = c.clone();
        let e_last = sp - y(49);

        c.set_gains(new).unwrap();
        assert_eq!(c.gains(), new);
        assert_eq!(c.config().gains, new);
        // Filter state rescaled by kd_new/kd_old = 2.
        assert!(close(c.derivative, before.d * 2.0, 1e-12));
        // The new gains reproduce the old output for the last inputs:
        // kp_new·e_last + I_adjusted + D_new = u_before.
        let recombined = new.kp * e_last + c.integral + c.derivative;
        assert!(
            close(recombined, u_before, 1e-12),
            "{recombined} vs {u_before}"
        );

        // The next update with identical inputs: no bump from kp or kd. The only change
        // is what any step adds: the increment ki_new·e·dt and the filter's decay toward
        // Δx = 0, D ← Tf·D_new/(Tf + dt).
        let mut naive = unchanged.clone();
        naive.config.gains = new; // a gain swap without the adjustment
        let u_next = c.update(sp, y(49), DT).unwrap();
        let d_new = before.d * 2.0;
        let expected = u_before + new.ki * e_last * DT + (tf * d_new / (tf + DT) - d_new);
        assert!(close(u_next, expected, 1e-12), "{u_next} vs {expected}");
        // Without the step's own increments the output is the old one to 1e-12:
        let t = c.terms();
        let step_increments = new.ki * e_last * DT + (t.d - d_new);
        assert!(close(u_next - step_increments, u_before, 1e-12));
        // A naive swap would have jumped by (kp_new − kp_old)·e_last = 0.7·e_last on top.
        // Numbers: e_last ≈ 3.432 deg, u_before ≈ 55.96 %, D_old ≈ −0.613 %,
        // D_new ≈ −1.225 %; u_next ≈ 56.98 % (+0.21 from ki_new·e·dt, +0.82 as the
        // filter decays to −0.408 %). The naive swap keeps I and the old D state and
        // gives ≈ 58.98 %: on top of that, (kp_new − kp_old)·e_last ≈ +2.40 %, less
        // dt/(Tf + dt)·(D_old − D_new) ≈ 0.41 % of unrescaled derivative.
        let u_naive = naive.update(sp, y(49), DT).unwrap();
        let naive_excess = (new.kp - old.kp) * e_last - DT / (tf + DT) * (before.d - d_new);
        assert!(close(u_naive - u_next, naive_excess, 1e-9));
        assert!(u_naive - u_before > 2.0 * (u_next - u_before));

        // Afterwards the new gains are in effect: a different error gives a different
        // output than the unchanged controller would.
        let mut unchanged = unchanged;
        unchanged.update(sp, y(49), DT).unwrap();
        let u_new = c.update(sp, y(49) - 5.0, DT).unwrap();
        let u_old = unchanged.update(sp, y(49) - 5.0, DT).unwrap();
        assert!((u_new - u_old).abs() > 1.0, "{u_new} vs {u_old}");
    }

    #[test]
    fn gain_change_before_first_update_just_stores() {
        let mut c = pid(1.0, 1.0, 1.0);
        c.set_gains(gains(2.0, 0.0, 0.0)).unwrap();
        assert_eq!(c.gains(), gains(2.0, 0.0, 0.0));
        assert_eq!(c.integral, 0.0);
        // e = 10 deg, P = 20 %, no history so D = 0.
        assert_eq!(c.update(10.0, 0.0, DT).unwrap(), 20.0);
    }

    #[test]
    fn gain_change_clamps_the_integral() {
        // kp 5 → 0 at e = 40 deg (output 100 %, P = 200 %) would need I = 200 %: clamped
        // to 100 %.
        let mut c = pid(5.0, 0.0, 0.0);
        c.update(40.0, 0.0, DT).unwrap();
        c.set_gains(gains(0.0, 0.0, 0.0)).unwrap();
        assert_eq!(c.integral, 100.0);
        assert_eq!(c.update(40.0, 0.0, DT).unwrap(), 100.0);
    }

    #[test]
    fn reset_forgets_state() {
        let mut c = pid(1.0, 1.0, 0.01);
        for k in 0..10 {
            c.update(10.0, k as f64, DT).unwrap();
        }
        c.reset();
        assert_eq!(c.terms(), PidTerms::default());
        // e = 10 from zero state: P = 10, I = 1·10·0.02 = 0.2, D = 0.01·10/0.02 = 5.
        let u = c.update(10.0, 0.0, DT).unwrap();
        assert!(close(u, 15.2, 1e-12), "{u}");
        assert!(close(c.terms().d, 5.0, 1e-12));
    }

    #[test]
    fn rejects_bad_configuration() {
        let e = Pid::new(PidConfig::new(gains(f64::NAN, 0.0, 0.0))).unwrap_err();
        assert!(matches!(e, PidError::NonFiniteGain { name: "kp", value } if value.is_nan()));
        let e = Pid::new(PidConfig::new(gains(0.0, 0.0, f64::INFINITY))).unwrap_err();
        assert_eq!(
            e,
            PidError::NonFiniteGain {
                name: "kd",
                value: f64::INFINITY
            }
        );

        let mut cfg = PidConfig::new(gains(1.0, 0.0, 0.0));
        cfg.out_min_pct = 100.0;
        cfg.out_max_pct = -100.0;
        assert_eq!(
            Pid::new(cfg).unwrap_err(),
            PidError::BadLimits {
                min: 100.0,
                max: -100.0
            }
        );
        cfg.out_min_pct = 50.0;
        cfg.out_max_pct = 50.0;
        assert!(matches!(Pid::new(cfg), Err(PidError::BadLimits { .. })));
        cfg.out_min_pct = f64::NAN;
        assert!(matches!(Pid::new(cfg), Err(PidError::BadLimits { .. })));

        let mut cfg = PidConfig::new(gains(1.0, 0.0, 0.0));
        cfg.derivative_filter_s = -0.01;
        assert_eq!(
            Pid::new(cfg).unwrap_err(),
            PidError::BadFilter { value: -0.01 }
        );
        cfg.derivative_filter_s = f64::NAN;
        assert!(matches!(Pid::new(cfg), Err(PidError::BadFilter { .. })));
    }

    #[test]
    fn rejects_bad_steps_and_gains_without_changing_state() {
        let mut c = pid(1.0, 1.0, 0.1);
        c.update(10.0, 0.0, DT).unwrap();
        let terms = c.terms();

        assert_eq!(
            c.update(10.0, 0.0, 0.0),
            Err(PidError::BadDt { value: 0.0 })
        );
        assert_eq!(
            c.update(10.0, 0.0, -0.02),
            Err(PidError::BadDt { value: -0.02 })
        );
        assert!(matches!(
            c.update(10.0, 0.0, f64::NAN),
            Err(PidError::BadDt { .. })
        ));
        assert!(matches!(
            c.update(10.0, f64::NAN, DT),
            Err(PidError::NonFiniteInput {
                name: "measurement",
                ..
            })
        ));
        assert!(matches!(
            c.update(f64::INFINITY, 0.0, DT),
            Err(PidError::NonFiniteInput {
                name: "setpoint",
                ..
            })
        ));
        assert!(matches!(
            c.set_gains(gains(1.0, f64::NAN, 0.0)),
            Err(PidError::NonFiniteGain { name: "ki", .. })
        ));
        assert_eq!(c.gains(), gains(1.0, 1.0, 0.1));
        assert_eq!(c.terms(), terms);

        // Overflowing terms are an error, never a NaN output.
        let mut huge = pid(f64::MAX, 0.0, 0.0);
        assert!(matches!(
            huge.update(1e10, -1e10, DT),
            Err(PidError::Overflow { term: "p", .. })
        ));

        // The error messages carry units.
        let msg = PidError::BadDt { value: 0.0 }.to_string();
        assert!(msg.contains("time step") && msg.contains('s'), "{msg}");
    }

    #[test]
    fn setpoint_weight_scales_only_the_set_point_in_p() {
        // kp = 2, b = 0.5: P = 2·(0.5·10 − 4) = 2, where the error form gives 2·6 = 12.
        let mut cfg = PidConfig::new(gains(2.0, 1.0, 0.0));
        cfg.setpoint_weight = 0.5;
        let mut c = Pid::new(cfg).expect("valid");
        let u = c.update(10.0, 4.0, DT).expect("finite");
        let t = c.terms();
        assert!((t.p - 2.0).abs() < 1e-12, "{t:?}");
        // The integral still acts on the whole error, 1·6·0.02 = 0.12.
        assert!((t.i - 0.12).abs() < 1e-12, "{t:?}");
        assert!((u - 2.12).abs() < 1e-12);
        // At rest on the set-point the P term is kp·(b − 1)·r, held by the integral.
        let mut at_rest = Pid::new(cfg).expect("valid");
        at_rest.update(10.0, 10.0, DT).expect("finite");
        assert!((at_rest.terms().p + 10.0).abs() < 1e-12);
    }

    #[test]
    fn setpoint_weight_gain_change_is_bumpless_and_limits_are_checked() {
        let mut cfg = PidConfig::kick_free(gains(2.0, 1.0, 0.1), 0.01, 0.6);
        assert_eq!(cfg.derivative_on, DerivativeOn::Measurement);
        let mut c = Pid::new(cfg).expect("valid");
        let mut u = 0.0;
        for k in 0..20 {
            u = c.update(30.0, k as f64, DT).expect("finite");
        }
        c.set_gains(gains(3.0, 1.0, 0.2)).expect("finite");
        let t = c.terms();
        // What the new gains give for the last inputs: kp_new·(b·r − y) + I + D_new.
        let recombined = 3.0 * (0.6 * 30.0 - 19.0) + c.integral + c.derivative;
        assert!((recombined - u).abs() < 1e-9, "{recombined} vs {u} ({t:?})");
        for bad in [-0.1, 1.5, f64::NAN] {
            cfg.setpoint_weight = bad;
            assert!(matches!(
                Pid::new(cfg),
                Err(PidError::BadSetpointWeight { .. })
            ));
        }
    }
}
