//! Model-based PID design (lab 4): from a discrete plant model `G(z)` and a step-response
//! specification to the parallel gains of the host's [`Pid`](crate::control::pid::Pid)
//! and the discrete controller `C(z)` exactly as that loop runs it.
//!
//! - [`pid_tf`]: the transfer function of the host PID's recurrences;
//! - [`design_pid`] / [`design_pid_with`]: loop shaping at a gain crossover, refined by
//!   simulating the discrete closed loop (see [`design_pid_with`] for the method);
//! - [`closed_loop_step`]: the unity-feedback unit step of `C·G`;
//! - [`pct_per_deg_to_v_per_rad`] and the gain conversions between the loop's %/deg and
//!   a rad/V model's V/rad.
//!
//! Step metrics are python-control `step_info` definitions
//! ([`crate::control::metrics::step_info`]); margins are python-control
//! `stability_margins` ([`crate::control::lti::margins`]).

use serde::{Deserialize, Serialize};

use crate::control::lti::{LtiError, Margins, Tf, margins, poly_add, poly_mul};
use crate::control::metrics::{StepInfo, StepInfoOptions, step_info};
use crate::control::pid::{DerivativeOn, PidConfig, PidGains};

/// Why a design or a conversion was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// The plant was continuous; the design works on the sampled loop.
    #[error(
        "the plant must be a discrete-time model G(z) (discretise it with c2d_zoh at the \
         loop's sample time first); got a continuous one"
    )]
    ContinuousPlant,
    /// The plant is identically zero.
    #[error("the plant model is zero: no controller can move its output")]
    ZeroPlant,
    /// A field of the [`DesignTarget`] or [`DesignOptions`] was out of range.
    #[error("design {field} must be {requirement}, got {value}")]
    BadTarget {
        /// The field, with its unit.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// What it must be.
        requirement: &'static str,
    },
    /// The rise time asked for is shorter than the sampled loop can produce.
    #[error(
        "rise time {max_rise_time_s} s is below what the {ts_s} s loop can do: a sampled \
         10-90 % rise needs at least two sample periods ({min_s} s)"
    )]
    RiseBelowSampling {
        /// The requested maximum rise time, s.
        max_rise_time_s: f64,
        /// The plant's sample time, s.
        ts_s: f64,
        /// Two sample periods, s.
        min_s: f64,
    },
    /// No candidate met the whole specification.
    #[error("no design met {spec}: best was {best}")]
    SpecNotMet {
        /// The specification, e.g. "overshoot ≤ 0 % with rise ≤ 0.05 s".
        spec: String,
        /// The closest candidate, e.g. "rise 0.06 s, overshoot 2.1 % (PD, ωc = …)".
        best: String,
    },
    /// No rise up to the one tried holds at the motor for the step.
    #[error(
        "no design holds {spec} at the motor, with the PWM within ±100 %, for any rise up to \
         {tried_up_to_s} s"
    )]
    NoFeasibleDesign {
        /// The spec without its rise, and the step.
        spec: String,
        /// The slowest rise tried, s.
        tried_up_to_s: f64,
    },
    /// The step is beyond the angle full power holds on a plant with a finite DC gain.
    #[error(
        "a {setpoint_deg}° step is beyond what 100 % PWM holds on this model ({reach_deg:.1}° \
         at the battery's voltage)"
    )]
    StepBeyondFullPower {
        /// The step asked for, deg.
        setpoint_deg: f64,
        /// `|K|·battery`, deg.
        reach_deg: f64,
    },
    /// A battery voltage for a unit conversion was not finite and positive.
    #[error("battery voltage must be finite and > 0 V, got {0} V")]
    BadBattery(f64),
    /// A converted gain was not finite.
    #[error("converted gain {name} is {value}, not finite")]
    NonFiniteGain {
        /// "kp", "ki" or "kd".
        name: &'static str,
        /// The value.
        value: f64,
    },
    /// An LTI routine refused its input.
    #[error(transparent)]
    Lti(#[from] LtiError),
    /// The controller refused its configuration or input.
    #[error(transparent)]
    Pid(#[from] crate::control::pid::PidError),
    /// A step's metrics could not be taken.
    #[error(transparent)]
    Metrics(#[from] crate::control::metrics::MetricsError),
}

/// The step-response specification of the unity-feedback closed loop (unit step).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DesignTarget {
    /// Largest acceptable 10–90 % rise time, s (python-control `step_info` `RiseTime`).
    pub max_rise_time_s: f64,
    /// Largest acceptable overshoot, % of the final value (0 = no overshoot).
    pub max_overshoot_pct: f64,
    /// Largest acceptable 2 % settling time, s, if any.
    pub max_settling_time_s: Option<f64>,
}

/// Choices of [`design_pid_with`] beyond the specification.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DesignOptions {
    /// The derivative filter time constant `Tf` the loop will run with, s (the host PID's
    /// `derivative_filter_s`; default 0, unfiltered). Must be finite and ≥ 0.
    pub derivative_filter_s: f64,
    /// Insist on integral action even when the plant has an integrator (default false:
    /// a PD, `ki = 0`, may then be chosen, since the plant's integrator already gives zero
    /// steady-state error for a step and an extra integrator forces overshoot).
    pub require_integral: bool,
    /// Which signal the loop's D term differentiates (default
    /// [`DerivativeOn::Measurement`]: no derivative kick on a set-point step, the
    /// kick-free structure of [`reference_tf`]). The TUI's loop, which differentiates the
    /// error, designs with [`DerivativeOn::Error`].
    pub derivative_on: DerivativeOn,
    /// Whether a controller with integral action may weigh the set-point (`b` < 1 of
    /// [`SETPOINT_WEIGHTS`], default true). A loop that always runs `b = 1`, as the TUI's
    /// does, designs with false, so that what it runs is what was checked.
    pub setpoint_weighting: bool,
}

impl Default for DesignOptions {
    fn default() -> Self {
        DesignOptions {
            derivative_filter_s: 0.0,
            require_integral: false,
            derivative_on: DerivativeOn::Measurement,
            setpoint_weighting: true,
        }
    }
}

/// The result of [`design_pid`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Design {
    /// Parallel gains in the plant model's units: for a rad/V model, kp in V/rad, ki in
    /// V/(rad·s), kd in V·s/rad. Convert with [`Design::gains_pct_per_deg`].
    pub gains_model_units: PidGains,
    /// The derivative filter time constant the design assumes, s.
    pub derivative_filter_s: f64,
    /// `C(z)` in model units, exactly the host PID's recurrences ([`pid_tf`]): the
    /// feedback path, `u = Cr·r − C·y`.
    pub controller: Tf,
    /// What the D term differentiates in the loop the design is for.
    pub derivative_on: DerivativeOn,
    /// The set-point weight `b` of the P term, `P = kp·(b·r − y)` (1 without integral).
    pub setpoint_weight: f64,
    /// `Cr(z)`, the set-point path ([`reference_tf`]); `C(z)` when the D term is on the
    /// error and `b = 1`.
    pub reference: Tf,
    /// Metrics of the simulated closed-loop unit step from the set-point,
    /// `Cr·G/(1 + C·G)` (python-control `step_info`, final value = its DC gain).
    pub predicted: StepInfo,
    /// The largest fall of that step below a value it had reached, % of its final value
    /// (0: the response never dips).
    pub predicted_dip_pct: f64,
    /// Margins of the loop `C·G` (python-control `stability_margins`).
    pub margins: Margins,
    /// The design crossover frequency ωc, rad/s (where |L| = 1 was imposed).
    pub crossover_rad_s: f64,
    /// The phase margin imposed at ωc, degrees.
    pub target_phase_margin_deg: f64,
    /// A one-line description of the method and the chosen parameters.
    pub method: String,
}

impl Design {
    /// The gains converted to the loop's %/deg units for a model in rad/V, at battery
    /// voltage `battery_v` (see [`pct_per_deg_to_v_per_rad`]).
    ///
    /// Errors: [`DesignError::BadBattery`].
    pub fn gains_pct_per_deg(&self, battery_v: f64) -> Result<PidGains, DesignError> {
        gains_v_per_rad_to_pct_per_deg(self.gains_model_units, battery_v)
    }

    /// The loop's PID as designed, in %/deg at `battery_v`: the gains, the derivative's
    /// signal and filter, the set-point weight, limits ±100 %.
    ///
    /// Errors: [`DesignError::BadBattery`], [`DesignError::NonFiniteGain`].
    pub fn pid_config(&self, battery_v: f64) -> Result<PidConfig, DesignError> {
        Ok(PidConfig {
            derivative_on: self.derivative_on,
            derivative_filter_s: self.derivative_filter_s,
            setpoint_weight: self.setpoint_weight,
            ..PidConfig::new(self.gains_pct_per_deg(battery_v)?)
        })
    }
}

/// The factor from the loop's %/deg to a rad/V model's V/rad:
/// `1 %/deg = (battery_v/100 V/%)·(180/π deg/rad) V/rad`, so
/// `C_model(z) = C_%/deg(z) · battery_v/100 · 180/π`. For 8.28 V: 4.744 V/rad per %/deg.
/// The caller must pass a finite positive voltage (the checked conversions
/// [`gains_pct_per_deg_to_v_per_rad`] and [`gains_v_per_rad_to_pct_per_deg`] do that).
pub fn pct_per_deg_to_v_per_rad(battery_v: f64) -> f64 {
    battery_v / 100.0 * 180.0 / std::f64::consts::PI
}

fn scale_gains(g: PidGains, k: f64) -> Result<PidGains, DesignError> {
    let out = PidGains {
        kp: g.kp * k,
        ki: g.ki * k,
        kd: g.kd * k,
    };
    for (name, value) in [("kp", out.kp), ("ki", out.ki), ("kd", out.kd)] {
        if !value.is_finite() {
            return Err(DesignError::NonFiniteGain { name, value });
        }
    }
    Ok(out)
}

fn check_battery(battery_v: f64) -> Result<(), DesignError> {
    if battery_v.is_finite() && battery_v > 0.0 {
        Ok(())
    } else {
        Err(DesignError::BadBattery(battery_v))
    }
}

/// Gains in %/deg (what the loop runs) to V/rad (a rad/V model's units): multiply each by
/// [`pct_per_deg_to_v_per_rad`]`(battery_v)`.
///
/// Errors: [`DesignError::BadBattery`], [`DesignError::NonFiniteGain`].
pub fn gains_pct_per_deg_to_v_per_rad(
    gains: PidGains,
    battery_v: f64,
) -> Result<PidGains, DesignError> {
    check_battery(battery_v)?;
    scale_gains(gains, pct_per_deg_to_v_per_rad(battery_v))
}

/// Gains in V/rad to the loop's %/deg: divide each by
/// [`pct_per_deg_to_v_per_rad`]`(battery_v)`.
///
/// Errors: [`DesignError::BadBattery`], [`DesignError::NonFiniteGain`].
pub fn gains_v_per_rad_to_pct_per_deg(
    gains: PidGains,
    battery_v: f64,
) -> Result<PidGains, DesignError> {
    check_battery(battery_v)?;
    scale_gains(gains, 1.0 / pct_per_deg_to_v_per_rad(battery_v))
}

/// The loop's PID with gains in %/deg, as C(z) in a rad/V model's units: [`pid_tf`] of
/// the gains converted by [`gains_pct_per_deg_to_v_per_rad`]. What a prediction, a margin
/// and a Bode plot of the loop on the model all start from.
pub fn loop_pid_tf(
    gains_pct_per_deg: PidGains,
    battery_v: f64,
    ts_s: f64,
    tf_s: f64,
) -> Result<Tf, DesignError> {
    let g = gains_pct_per_deg_to_v_per_rad(gains_pct_per_deg, battery_v)?;
    Ok(pid_tf(g, ts_s, tf_s)?)
}

/// The transfer function from error to output of the host PID
/// ([`crate::control::pid::Pid`]) run every `ts_s` with derivative filter `tf_s`:
/// `P = kp·e`, `I ← I + ki·e·Ts` (backward rectangle), `D ← (Tf·D + kd·(e − e_prev))/(Tf + Ts)`,
/// `u = P + I + D`, i.e.
///
/// `C(z) = kp + ki·Ts·z/(z − 1) + kd·(z − 1)/((Tf + Ts)·z − Tf)`
///
/// as one [`Tf`] in `z` (descending, `den[0] = 1`). With `p = Tf/(Tf + Ts)` the
/// denominator is `(z − 1)(z − p)`; absent terms are left out rather than cancelled
/// numerically, so a PI has denominator `z − 1`, a PD `z − p`, a P `1`.
///
/// It describes the recurrences from zero state. The host PID's first update after
/// `new`/`reset` has no previous error and sets `D = 0`; that equals this model whenever
/// the first error is 0 (e.g. the loop runs before the set-point step); a set-point step
/// on the very first update skips the derivative kick `kd·e₀/(Tf + Ts)` the model has.
/// Output limits and anti-windup are not modelled.
///
/// Errors: [`LtiError::BadSampleTime`]; [`LtiError::BadArgument`] for a non-finite
/// gain or `tf_s` not finite and ≥ 0.
pub fn pid_tf(gains: PidGains, ts_s: f64, tf_s: f64) -> Result<Tf, LtiError> {
    if !(ts_s.is_finite() && ts_s > 0.0) {
        return Err(LtiError::BadSampleTime { value: ts_s });
    }
    if !(tf_s.is_finite() && tf_s >= 0.0) {
        return Err(LtiError::BadArgument {
            name: "derivative filter time constant tf_s (s)",
            value: tf_s,
            requirement: "finite and >= 0",
        });
    }
    for (name, value) in [("kp", gains.kp), ("ki", gains.ki), ("kd", gains.kd)] {
        if !value.is_finite() {
            return Err(LtiError::BadArgument {
                name,
                value,
                requirement: "finite",
            });
        }
    }
    let PidGains { kp, ki, kd } = gains;
    let a = tf_s + ts_s;
    let p = tf_s / a;
    let kit = ki * ts_s;
    let kda = kd / a;
    let (num, den) = match (ki != 0.0, kd != 0.0) {
        (false, false) => (vec![kp], vec![1.0]),
        (true, false) => (vec![kp + kit, -kp], vec![1.0, -1.0]),
        (false, true) => (vec![kp + kda, -kp * p - kda], vec![1.0, -p]),
        (true, true) => (
            vec![
                kp + kit + kda,
                -kp * (1.0 + p) - kit * p - 2.0 * kda,
                kp * p + kda,
            ],
            vec![1.0, -(1.0 + p), p],
        ),
    };
    Tf::new_discrete(num, den, ts_s)
}

/// The set-point path `Cr(z)` of the host PID ([`crate::control::pid::Pid`]) with
/// set-point weight `b` and its D term on `derivative_on`: with `u = Cr·r − C·y`
/// (`C` = [`pid_tf`], the same recurrences),
///
/// `Cr(z) = kp·b + ki·Ts·z/(z − 1) [+ kd·(z − 1)/((Tf + Ts)·z − Tf) on the error]`
///
/// over the same denominator as `C(z)`, so that `Cr = C` for `b = 1` on the error. On
/// the measurement the D term leaves the set-point path, so a set-point step gives no
/// derivative kick; `b < 1` takes part of the proportional step out too (Åström &
/// Hägglund, *Advanced PID Control*, §3.4, two-degree-of-freedom PID).
///
/// Errors: those of [`pid_tf`]; [`LtiError::BadArgument`] for `b` outside 0 … 1.
pub fn reference_tf(
    gains: PidGains,
    ts_s: f64,
    tf_s: f64,
    derivative_on: DerivativeOn,
    setpoint_weight: f64,
) -> Result<Tf, LtiError> {
    let c = pid_tf(gains, ts_s, tf_s)?;
    if !(0.0..=1.0).contains(&setpoint_weight) {
        return Err(LtiError::BadArgument {
            name: "set-point weight b",
            value: setpoint_weight,
            requirement: "within 0 … 1",
        });
    }
    let a = tf_s + ts_s;
    let integ = if gains.ki != 0.0 {
        vec![1.0, -1.0]
    } else {
        vec![1.0]
    };
    let deriv = if gains.kd != 0.0 {
        vec![1.0, -tf_s / a]
    } else {
        vec![1.0]
    };
    let mut num: Vec<f64> = poly_mul(&integ, &deriv)
        .into_iter()
        .map(|x| x * gains.kp * setpoint_weight)
        .collect();
    if gains.ki != 0.0 {
        num = poly_add(&num, &poly_mul(&[gains.ki * ts_s, 0.0], &deriv));
    }
    if gains.kd != 0.0 && derivative_on == DerivativeOn::Error {
        let kda = gains.kd / a;
        num = poly_add(&num, &poly_mul(&[kda, -kda], &integ));
    }
    Tf::new_discrete(num, c.den(), ts_s)
}

/// The set-point's closed loop of `u = Cr·r − C·y` on the plant `G`:
/// `Y/R = Cr·G/(1 + C·G)` (python-control `feedback(G, C) * Cr`), formed as
/// `Nr·Ng / (Dc·Dg + Nc·Ng)` with `Cr`'s denominator `Dc`, so that `C`'s poles are not
/// cancelled numerically. With `Cr = C` this is [`Tf::feedback_unity`] of `C·G`.
///
/// Errors: [`LtiError::SampleTimeMismatch`]; [`LtiError::BadArgument`] when `Cr` and `C`
/// do not share their denominator; [`LtiError::IllPosedFeedback`].
pub fn reference_closed_loop(plant: &Tf, controller: &Tf, reference: &Tf) -> Result<Tf, LtiError> {
    let l = controller.series(plant)?;
    if reference.ts_s() != controller.ts_s() {
        return Err(LtiError::SampleTimeMismatch {
            left: reference.ts_s(),
            right: controller.ts_s(),
        });
    }
    if reference.den() != controller.den() {
        return Err(LtiError::BadArgument {
            name: "reference path Cr(z) (its denominator)",
            value: reference.den().len() as f64,
            requirement: "the controller C(z)'s denominator",
        });
    }
    // Checks that Dc·Dg + Nc·Ng keeps its leading coefficient (a well-posed loop).
    l.feedback_unity()?;
    let den = poly_add(l.den(), l.num());
    Tf::with_ts(poly_mul(reference.num(), plant.num()), den, l.ts_s())
}

/// The largest fall of `y` below a value it had reached, as % of `|final_value|`: 0 for
/// a response that never dips (monotonic rise).
pub fn dip_pct(y: &[f64], final_value: f64) -> f64 {
    let mut high = f64::NEG_INFINITY;
    let mut dip: f64 = 0.0;
    for &v in y {
        // A negative step is measured upside down.
        let v = if final_value < 0.0 { -v } else { v };
        high = high.max(v);
        dip = dip.max(high - v);
    }
    if final_value == 0.0 {
        dip
    } else {
        100.0 * dip / final_value.abs()
    }
}

/// Unit-step response of the unity negative feedback loop `T = C·G/(1 + C·G)` from rest,
/// `(t, y)`. Discrete systems (the normal case) are simulated at their sample time up to
/// `t_final_s`; continuous ones exactly (ZOH of the step) on 1000 intervals.
///
/// Errors: [`LtiError::SampleTimeMismatch`] unless plant and controller share their time
/// base, [`LtiError::IllPosedFeedback`], and those of [`Tf::step_response`].
pub fn closed_loop_step(
    plant: &Tf,
    controller: &Tf,
    t_final_s: f64,
) -> Result<(Vec<f64>, Vec<f64>), LtiError> {
    let t = controller.series(plant)?.feedback_unity()?;
    t.step_response(t_final_s, t_final_s / 1000.0)
}

/// A time trace: (t s, value).
pub type Trace = (Vec<f64>, Vec<f64>);

/// The closed-loop position step the linear model predicts for the loop as it runs:
/// the continuous plant `plant` (rad/V) under ZOH at `ts_s`, the PID `pid` (gains in
/// %/deg at `battery_v`, its derivative's signal and filter, its set-point weight)
/// exactly as the loop runs it (`Cr·G/(1 + C·G)`, [`reference_closed_loop`] of
/// [`loop_pid_tf`] and [`reference_tf`]), a step of `setpoint_deg` from rest, simulated
/// to `t_final_s`, as (t s, angle deg). The output limits are not modelled. `None` when
/// the linear closed loop is unstable (the motor is then bounded only by its ±100 % PWM).
pub fn predicted_position_step(
    plant: &Tf,
    pid: PidConfig,
    battery_v: f64,
    ts_s: f64,
    setpoint_deg: f64,
    t_final_s: f64,
) -> Result<Option<Trace>, DesignError> {
    let plant = plant.c2d_zoh(ts_s)?;
    let tf_s = pid.derivative_filter_s;
    let g = gains_pct_per_deg_to_v_per_rad(pid.gains, battery_v)?;
    let controller = pid_tf(g, ts_s, tf_s)?;
    if !controller.series(&plant)?.feedback_unity()?.is_stable()? {
        return Ok(None);
    }
    let reference = reference_tf(g, ts_s, tf_s, pid.derivative_on, pid.setpoint_weight)?;
    let cl = reference_closed_loop(&plant, &controller, &reference)?;
    // A discrete loop steps at its own period.
    let (t, y) = cl.step_response(t_final_s, ts_s)?;
    Ok(Some((t, y.into_iter().map(|y| y * setpoint_deg).collect())))
}

/// The position loop's step as the motor runs it, not as the linear model does: the
/// plant `plant` (continuous, rad/V) under ZOH at `ts_s`, driven by the same PID as the
/// lab's loop ([`crate::control::pid::Pid`] with `pid`'s gains in %/deg, its output
/// limits ±100 %, its derivative on error or on the measurement, its filter), the PWM
/// sent as whole percent (rounded, as `OutputCommand::pwm`), volts = PWM/100 × `battery_v`,
/// and the angle read as the encoder gives it (whole degrees, floor), which is also the
/// angle returned, so that it compares with a measured step. From rest at 0°, the
/// set-point `setpoint_deg` from t = 0; samples at `t_k = k·ts_s` up to `t_final_s`, the
/// angle of each sample read before its output is applied (as the engine's tick does).
///
/// This is the discrete-time simulation `x[k+1] = A x[k] + B v[k]`, `θ[k] = C x[k]`
/// (python-control `forced_response` on the ZOH model, with the nonlinearity in the loop);
/// a loop that the linear model calls unstable stays bounded here by the ±100 % limit.
pub fn actuated_position_step(
    plant: &Tf,
    pid: crate::control::pid::PidConfig,
    battery_v: f64,
    ts_s: f64,
    setpoint_deg: f64,
    t_final_s: f64,
) -> Result<Trace, DesignError> {
    if !(battery_v.is_finite() && battery_v > 0.0) {
        return Err(DesignError::BadBattery(battery_v));
    }
    let ss = plant.c2d_zoh(ts_s)?.to_ss();
    if ss.d() != 0.0 {
        // The angle would depend on the output computed from it.
        return Err(DesignError::BadTarget {
            field: "plant (its direct feedthrough D)",
            value: ss.d(),
            requirement: "0: a strictly proper model, as a motor's is",
        });
    }
    let mut ctl = crate::control::pid::Pid::new(pid)?;
    let n = (t_final_s / ts_s).round().max(1.0) as usize;
    let mut x = nalgebra::DVector::<f64>::zeros(ss.order());
    let (mut t, mut y) = (Vec::with_capacity(n + 1), Vec::with_capacity(n + 1));
    for k in 0..=n {
        let theta_deg = ss.c().dot(&x.transpose()).to_degrees();
        let read_deg = theta_deg.floor();
        let pwm_pct = ctl.update(setpoint_deg, read_deg, ts_s)?.round();
        let volts = pwm_pct / 100.0 * battery_v;
        t.push(k as f64 * ts_s);
        y.push(read_deg);
        x = ss.a() * &x + ss.b() * volts;
    }
    Ok((t, y))
}

/// The fastest 10–90 % rise a step of `step_deg` can have on the motor: the plant
/// `plant` (continuous, rad/V) driven at full voltage `battery_v` (100 % PWM) from rest,
/// from 10 % to 90 % of the step, in s (1 ms resolution). No controller that keeps the
/// PWM within ±100 % rises faster. `None` when full power never takes the angle to 90 %
/// of the step within 60 s (a plant with a finite DC gain too small for it).
pub fn full_power_rise_s(
    plant: &Tf,
    battery_v: f64,
    step_deg: f64,
) -> Result<Option<f64>, DesignError> {
    if !(battery_v.is_finite() && battery_v > 0.0) {
        return Err(DesignError::BadBattery(battery_v));
    }
    let size_rad = step_deg.abs().to_radians();
    // Short horizons first (most steps rise within a second), up to the 60 s promised.
    for horizon_s in [1.0, 4.0, 16.0, FULL_POWER_HORIZON_S] {
        let (t, y) = plant.step_response(horizon_s, 1e-3)?;
        let at = |frac: f64| {
            t.iter()
                .zip(&y)
                .find(|&(_, &y)| y * battery_v >= frac * size_rad)
                .map(|(&t, _)| t)
        };
        if let (Some(t10), Some(t90)) = (at(0.1), at(0.9)) {
            return Ok(Some(t90 - t10));
        }
    }
    Ok(None)
}

/// How long [`full_power_rise_s`] waits for full power to reach 90 % of a step, s.
const FULL_POWER_HORIZON_S: f64 = 60.0;

/// One evaluated design candidate.
#[derive(Debug, Clone)]
struct Candidate {
    gains: PidGains,
    controller: Tf,
    /// The set-point weight `b` and the set-point path `Cr(z)` with it.
    weight: f64,
    reference: Tf,
    info: Option<StepInfo>,
    /// [`dip_pct`] of the step (0 when not simulated).
    dip_pct: f64,
    stable: bool,
    wc: f64,
    pm: f64,
    alpha: f64,
    /// How many closed-loop steps its evaluation simulated.
    simulated: usize,
}

impl Candidate {
    fn kind(&self) -> &'static str {
        match (self.gains.ki != 0.0, self.gains.kd != 0.0) {
            (true, true) => "PID",
            (true, false) => "PI",
            (false, true) => "PD",
            (false, false) => "P",
        }
    }

    fn describe(&self) -> String {
        let head = match self.info {
            Some(i) => {
                let settle = match i.settling_time_s {
                    Some(s) => format!("{s:.3} s"),
                    None => "not settled".into(),
                };
                let dip = if self.dip_pct > DIP_TOLERANCE_PCT {
                    format!(", a dip of {:.2} %", self.dip_pct)
                } else {
                    String::new()
                };
                format!(
                    "rise {:.3} s, overshoot {:.2} %, settling {settle}{dip}",
                    i.rise_time_s, i.overshoot_pct
                )
            }
            None if self.stable => "a response that never reached 90 %".into(),
            None => "an unstable closed loop".into(),
        };
        format!(
            "{head} ({}, ωc = {:.3} rad/s, φm = {:.1}°)",
            self.kind(),
            self.wc,
            self.pm
        )
    }
}

/// How far a designed step may fall below a value it reached (% of its final value) and
/// still count as monotonic: floating-point noise, nothing a motor could show.
const DIP_TOLERANCE_PCT: f64 = 1e-6;

/// The set-point weights tried for a controller with integral action, largest (fastest)
/// first: a lower `b` takes overshoot out of the integral's zero.
const SETPOINT_WEIGHTS: [f64; 5] = [1.0, 0.8, 0.6, 0.4, 0.2];

/// What the search is held to.
struct Spec {
    target: DesignTarget,
    ts_s: f64,
    tf_s: f64,
    t_sim_s: f64,
    derivative_on: DerivativeOn,
    setpoint_weighting: bool,
}

impl Spec {
    /// A stable candidate whose step meets the target, and never dips when the target
    /// asks for no overshoot.
    fn accepts(&self, c: &Candidate) -> bool {
        c.stable
            && c.info.as_ref().is_some_and(|i| self.meets(i))
            && (self.target.max_overshoot_pct > 0.0 || c.dip_pct <= DIP_TOLERANCE_PCT)
    }

    fn meets(&self, info: &StepInfo) -> bool {
        let t = &self.target;
        info.rise_time_s <= t.max_rise_time_s * (1.0 + 1e-9)
            && info.overshoot_pct <= t.max_overshoot_pct + 1e-9
            && match t.max_settling_time_s {
                None => true,
                Some(max) => info
                    .settling_time_s
                    .is_some_and(|s| s <= max * (1.0 + 1e-9)),
            }
    }

    /// How far a candidate is from the spec (0 when it meets it), for "best was …".
    fn violation(&self, c: &Candidate) -> f64 {
        let Some(info) = c.info.filter(|_| c.stable) else {
            return f64::INFINITY;
        };
        let t = &self.target;
        let rise = (info.rise_time_s / t.max_rise_time_s - 1.0).max(0.0);
        let os =
            ((info.overshoot_pct - t.max_overshoot_pct) / t.max_overshoot_pct.max(1.0)).max(0.0);
        let settle = match (t.max_settling_time_s, info.settling_time_s) {
            (None, _) => 0.0,
            (Some(_), None) => 10.0,
            (Some(m), Some(s)) => (s / m - 1.0).max(0.0),
        };
        let dip = if t.max_overshoot_pct > 0.0 {
            0.0
        } else {
            c.dip_pct
        };
        rise + os + settle + dip
    }

    fn describe(&self) -> String {
        let t = &self.target;
        let mut s = format!(
            "overshoot ≤ {} % with rise ≤ {} s",
            t.max_overshoot_pct, t.max_rise_time_s
        );
        if let Some(m) = t.max_settling_time_s {
            s.push_str(&format!(" and settling ≤ {m} s"));
        }
        if t.max_overshoot_pct == 0.0 {
            s.push_str(", never dipping");
        }
        s
    }
}

/// Gains putting `|L| = 1` and `∠L = −180° + φm` at `ωc` with `Ti = α/ωc` (`α = ∞`: no
/// integral) in the standard form `C = kp·(1 + I(z)/Ti + Td·D(z))`, `I(z) = Ts·z/(z−1)`,
/// `D(z) = (z − 1)/((Tf + Ts)z − Tf)`: the phase condition is linear in `Td`, so
/// `Td = −Im(r·w)/Im(r·D)` with `w = 1 + I/Ti`, `r = e^{−jφ_C}`, `φ_C = −180° + φm − ∠G`;
/// then `kp = 1/|G·(w + Td·D)|`. `None` if no `Td ≥ 0` reaches that phase.
fn shape_gains(plant: &Tf, spec: &Spec, wc: f64, pm_deg: f64, alpha: f64) -> Option<PidGains> {
    let (ts, tf) = (spec.ts_s, spec.tf_s);
    let z = nalgebra::Complex::from_polar(1.0, wc * ts);
    let g = plant.freq_response(wc);
    if !(g.re.is_finite() && g.im.is_finite()) || g.norm() == 0.0 {
        return None;
    }
    let integ = z * ts / (z - 1.0);
    let deriv = (z - 1.0) / (z * (tf + ts) - tf);
    let w = if alpha.is_finite() {
        integ * (wc / alpha) + 1.0
    } else {
        nalgebra::Complex::new(1.0, 0.0)
    };
    // r = e^{−jφ_C} with φ_C = −180° + φm − ∠G, that is −e^{j(∠G − φm)} (the −180° as
    // a sign: written as an angle, +180° and −180° would be the same rotation).
    let r = -nalgebra::Complex::from_polar(1.0, g.arg() - pm_deg.to_radians());
    let denom = (r * deriv).im;
    if denom.abs() < 1e-300 {
        return None;
    }
    let td = -(r * w).im / denom;
    if !(td.is_finite() && td >= 0.0) {
        return None;
    }
    let c0 = w + deriv * td;
    if (r * c0).re <= 0.0 {
        return None;
    }
    let kp = 1.0 / (g.norm() * c0.norm());
    let gains = PidGains {
        kp,
        ki: if alpha.is_finite() {
            kp * wc / alpha
        } else {
            0.0
        },
        kd: kp * td,
    };
    (gains.kp.is_finite() && gains.ki.is_finite() && gains.kd.is_finite() && kp > 0.0)
        .then_some(gains)
}

/// The candidate shaped at `(ωc, φm, α)`: its loop's stability, and its set-point step
/// with the largest set-point weight of [`SETPOINT_WEIGHTS`] that the spec accepts (only
/// `b = 1` without integral, which would otherwise settle at `b·r`; a lower one only
/// while the step overshoots or dips); when none does, the one closest to the spec.
fn evaluate(plant: &Tf, spec: &Spec, wc: f64, pm: f64, alpha: f64) -> Option<Candidate> {
    let gains = shape_gains(plant, spec, wc, pm, alpha)?;
    let controller = pid_tf(gains, spec.ts_s, spec.tf_s).ok()?;
    let stable = controller
        .series(plant)
        .ok()?
        .feedback_unity()
        .ok()?
        .is_stable()
        .ok()?;
    let weights: &[f64] = if gains.ki != 0.0 && spec.setpoint_weighting {
        &SETPOINT_WEIGHTS
    } else {
        &SETPOINT_WEIGHTS[..1]
    };
    let mut best: Option<(f64, Candidate)> = None;
    let mut simulated = 0;
    for &weight in weights {
        let reference =
            reference_tf(gains, spec.ts_s, spec.tf_s, spec.derivative_on, weight).ok()?;
        let mut c = Candidate {
            gains,
            controller: controller.clone(),
            weight,
            reference,
            info: None,
            dip_pct: 0.0,
            stable,
            wc,
            pm,
            alpha,
            simulated: 0,
        };
        if stable {
            let cl = reference_closed_loop(plant, &c.controller, &c.reference).ok()?;
            let fv = cl.dc_gain();
            if fv.is_finite() && (fv - 1.0).abs() <= 1e-3 {
                let (t, y) = cl.step_response(spec.t_sim_s, spec.ts_s).ok()?;
                simulated += 1;
                let opts = StepInfoOptions {
                    final_value: Some(fv),
                    ..StepInfoOptions::default()
                };
                c.info = step_info(&t, &y, &opts).ok();
                c.dip_pct = dip_pct(&y, fv);
            }
        }
        if spec.accepts(&c) {
            c.simulated = simulated;
            return Some(c);
        }
        // A lower weight only slows the rise: worth trying for too much overshoot (or a
        // dip), not for a rise too slow or a step that is not simulated.
        let overshoots = c.info.is_some_and(|i| {
            i.overshoot_pct > spec.target.max_overshoot_pct + 1e-9
                || (spec.target.max_overshoot_pct == 0.0 && c.dip_pct > DIP_TOLERANCE_PCT)
        });
        let v = spec.violation(&c);
        if best.as_ref().is_none_or(|(bv, _)| v < *bv) {
            best = Some((v, c));
        }
        if !overshoots {
            break;
        }
    }
    best.map(|(_, mut c)| {
        c.simulated = simulated;
        c
    })
}

/// [`design_pid_with`] with the default [`DesignOptions`] (no derivative filter; PD
/// allowed for an integrating plant).
pub fn design_pid(plant: &Tf, target: &DesignTarget) -> Result<Design, DesignError> {
    design_pid_with(plant, target, &DesignOptions::default())
}

/// PID design for a discrete plant `G(z)` (in its own units, e.g. rad/V from
/// [`Tf::c2d_zoh`] of a rad/V model at the loop's sample time) by loop shaping at a gain
/// crossover, checked and refined by simulating the sampled closed loop.
///
/// Method:
///
/// 1. **Shaping.** For a crossover `ωc` and a phase margin `φm`, the controller is the
///    host's PID in standard form `C = kp·(1 + I(z)/Ti + Td·D(z))` with `I(z) = Ts·z/(z−1)`
///    and `D(z) = (z−1)/((Tf+Ts)z − Tf)` (exactly [`pid_tf`]), the integral zero placed
///    at `Ti = α/ωc`, and `Td`, `kp` solved in closed form from the two conditions
///    `∠L(e^{jωcTs}) = −180° + φm` and `|L(e^{jωcTs})| = 1` (the phase is linear in `Td`).
///    `α = ∞` (a PD, `ki = 0`) is allowed when the plant has an integrator (a pole at
///    `z = 1`) unless [`DesignOptions::require_integral`]; otherwise α ∈ {40, 20, 10, 5}
///    (plus 3 and 2 for a plant without integrator, which needs the I term for zero
///    steady-state error).
/// 2. **Search.** `ωc` over 30 log-spaced values in `[0.5, 15]/max_rise` (capped at
///    `0.6·π/Ts`, i.e. below the Nyquist frequency) × `φm` ∈ {30°, 35°, …, 90°} × α.
///    Each candidate's closed loop `CG/(1+CG)` must be stable (all poles `|z| < 1`) and
///    have final value (its DC gain) 1 within 1e-3; its unit step is simulated for
///    `max(5 s, 10·max_rise, 2·max_settling)` and measured with python-control
///    `step_info` (final value = DC gain). A candidate is feasible when rise,
///    overshoot (and settling, if given) meet the target. Among feasible ones the largest
///    imposed `φm` wins, then the least overshoot, then the lowest `ωc` (the gentlest
///    controller); PD beats PID only through those criteria.
/// 3. **Refinement.** `φm` is bisected (6 steps) between the winner's and the next grid
///    value, at the winner's `ωc` and α, keeping the largest feasible one.
/// 4. **Check.** The loop's margins (python-control `stability_margins`) must be positive
///    (GM > 1 or infinite, PM > 0); otherwise the next-ranked candidate is taken.
///
/// The model is linear: output limits (±100 %) and anti-windup are not simulated, so a
/// large step in the real loop can saturate; the first-update rule of the host PID is
/// discussed at [`pid_tf`].
///
/// Errors: [`DesignError::ContinuousPlant`], [`DesignError::ZeroPlant`],
/// [`DesignError::BadTarget`] (rise not finite and > 0, overshoot not finite and ≥ 0,
/// settling not finite and > 0, filter not finite and ≥ 0),
/// [`DesignError::RiseBelowSampling`] (rise below two sample periods),
/// [`DesignError::SpecNotMet`] naming the spec and the closest candidate.
pub fn design_pid_with(
    plant: &Tf,
    target: &DesignTarget,
    options: &DesignOptions,
) -> Result<Design, DesignError> {
    let spec = Spec::checked(plant, target, options)?;
    let mut search = Search::run(plant, &spec, options);
    for rank in 0..search.feasible.len() {
        let mut chosen = search.feasible[rank].clone();
        if rank == 0 {
            chosen = refine(plant, &spec, chosen, &mut search.simulated);
        }
        if let Some(design) = accept(plant, &spec, &chosen, search.simulated)? {
            return Ok(design);
        }
    }
    let best = match search.best_bad {
        Some((_, c)) => c.describe(),
        None if search.feasible.is_empty() => "nothing: no candidate could be shaped".into(),
        None => "candidates meeting the step spec, but none with positive margins".into(),
    };
    Err(DesignError::SpecNotMet {
        spec: spec.describe(),
        best,
    })
}

impl Spec {
    /// The design's spec, once the plant (discrete, not zero) and the target and options
    /// (see [`design_pid_with`]'s errors) are checked; the step is simulated for
    /// `max(5 s, 10·max_rise, 2·max_settling)`.
    fn checked(
        plant: &Tf,
        target: &DesignTarget,
        options: &DesignOptions,
    ) -> Result<Spec, DesignError> {
        let ts = plant.ts_s().ok_or(DesignError::ContinuousPlant)?;
        if plant.num().iter().all(|&c| c == 0.0) {
            return Err(DesignError::ZeroPlant);
        }
        let bad = |field, value, requirement| {
            Err(DesignError::BadTarget {
                field,
                value,
                requirement,
            })
        };
        let tr = target.max_rise_time_s;
        if !(tr.is_finite() && tr > 0.0) {
            return bad("rise time (--rise, s)", tr, "finite and > 0");
        }
        let os = target.max_overshoot_pct;
        if !(os.is_finite() && os >= 0.0) {
            return bad("overshoot (--overshoot, %)", os, "finite and >= 0");
        }
        if let Some(st) = target.max_settling_time_s
            && !(st.is_finite() && st > 0.0)
        {
            return bad("settling time (--settling, s)", st, "finite and > 0");
        }
        let tf = options.derivative_filter_s;
        if !(tf.is_finite() && tf >= 0.0) {
            return bad("derivative_filter_s (s)", tf, "finite and >= 0");
        }
        if let Some(st) = target.max_settling_time_s
            && st <= tr
        {
            // Settling (within 2 % from the step) comes after the 90 % point, so after
            // t90 − t10, the rise.
            return bad(
                "settling time (--settling, s)",
                st,
                "above the rise time: the step settles only after it has risen",
            );
        }
        if tr < 2.0 * ts {
            return Err(DesignError::RiseBelowSampling {
                max_rise_time_s: tr,
                ts_s: ts,
                min_s: 2.0 * ts,
            });
        }
        let t_sim_s = 5f64
            .max(10.0 * tr)
            .max(2.0 * target.max_settling_time_s.unwrap_or(0.0));
        Ok(Spec {
            target: *target,
            ts_s: ts,
            tf_s: tf,
            t_sim_s,
            derivative_on: options.derivative_on,
            setpoint_weighting: options.setpoint_weighting,
        })
    }
}

/// The grid search of [`design_pid_with`] (step 2): the feasible candidates, best first,
/// the closest infeasible one, and how many closed loops were simulated.
struct Search {
    feasible: Vec<Candidate>,
    best_bad: Option<(f64, Candidate)>,
    simulated: usize,
}

impl Search {
    fn run(plant: &Tf, spec: &Spec, options: &DesignOptions) -> Search {
        let (tr, ts) = (spec.target.max_rise_time_s, spec.ts_s);
        let integrating = plant.dc_gain().is_infinite();
        let mut alphas = Vec::new();
        if integrating && !options.require_integral {
            alphas.push(f64::INFINITY);
        }
        alphas.extend([40.0, 20.0, 10.0, 5.0]);
        if !integrating {
            alphas.extend([3.0, 2.0]);
        }
        let w_hi = (15.0 / tr).min(0.6 * std::f64::consts::PI / ts);
        let w_lo = (0.5 / tr).min(w_hi / 10.0);
        let n_w = 30;
        let wcs: Vec<f64> = (0..n_w)
            .map(|i| w_lo * (w_hi / w_lo).powf(i as f64 / (n_w - 1) as f64))
            .collect();
        let pms: Vec<f64> = (0..13).map(|i| 30.0 + 5.0 * i as f64).collect();

        let mut s = Search {
            feasible: Vec::new(),
            best_bad: None,
            simulated: 0,
        };
        for &alpha in &alphas {
            for &pm in &pms {
                for &wc in &wcs {
                    let Some(c) = evaluate(plant, spec, wc, pm, alpha) else {
                        continue;
                    };
                    s.simulated += c.simulated;
                    if spec.accepts(&c) {
                        s.feasible.push(c);
                    } else {
                        let v = spec.violation(&c);
                        if s.best_bad.as_ref().is_none_or(|(bv, _)| v < *bv) {
                            s.best_bad = Some((v, c));
                        }
                    }
                }
            }
        }
        // The largest imposed φm first, then the least overshoot, then the lowest ωc.
        let key = |c: &Candidate| {
            let os = c.info.map_or(f64::INFINITY, |i| i.overshoot_pct);
            (-(c.pm * 100.0).round(), (os * 100.0).round(), c.wc)
        };
        s.feasible.sort_by(|a, b| {
            let (ka, kb) = (key(a), key(b));
            ka.0.total_cmp(&kb.0)
                .then(ka.1.total_cmp(&kb.1))
                .then(ka.2.total_cmp(&kb.2))
        });
        s
    }
}

/// Step 3 of [`design_pid_with`]: the largest feasible φm below the next grid value, by
/// bisection at the candidate's ωc and α (6 steps, each one simulation more).
fn refine(plant: &Tf, spec: &Spec, mut chosen: Candidate, simulated: &mut usize) -> Candidate {
    if chosen.pm >= 90.0 {
        return chosen;
    }
    let (mut lo, mut hi) = (chosen.pm, chosen.pm + 5.0);
    for _ in 0..6 {
        let mid = 0.5 * (lo + hi);
        let c = evaluate(plant, spec, chosen.wc, mid, chosen.alpha);
        *simulated += c.as_ref().map_or(0, |c| c.simulated);
        match c {
            Some(c) if spec.accepts(&c) => {
                lo = mid;
                chosen = c;
            }
            _ => hi = mid,
        }
    }
    chosen
}

/// Step 4 of [`design_pid_with`]: the design of `chosen` if its loop's margins are
/// positive (GM > 1 or infinite, PM > 0), with the method said in words.
fn accept(
    plant: &Tf,
    spec: &Spec,
    chosen: &Candidate,
    simulated: usize,
) -> Result<Option<Design>, DesignError> {
    let loop_tf = chosen.controller.series(plant)?;
    let m = margins(&loop_tf)?;
    let gm_ok = m.gain_margin.is_none_or(|g| g > 1.0);
    let pm_ok = m.phase_margin_deg.is_some_and(|p| p > 0.0);
    let Some(info) = chosen.info else {
        return Ok(None);
    };
    if !(gm_ok && pm_ok) {
        return Ok(None);
    }
    let ti = if chosen.alpha.is_finite() {
        format!("Ti = {}/ωc", chosen.alpha)
    } else {
        "no integral (the plant integrates)".to_string()
    };
    let structure = match spec.derivative_on {
        DerivativeOn::Measurement => "derivative on the measurement (no kick)",
        DerivativeOn::Error => "derivative on the error",
    };
    let method = format!(
        "loop shaping at the gain crossover (|L| = 1, ∠L = −180° + φm at ωc), standard-form \
         {} with {ti}, Td and kp solved from the phase and magnitude conditions, \
         {structure}, set-point weight b = {}; \
         ωc = {:.3} rad/s, φm = {:.2}°, Tf = {} s; chosen by simulating {simulated} \
         closed-loop set-point steps over {} s at Ts = {} s",
        chosen.kind(),
        chosen.weight,
        chosen.wc,
        chosen.pm,
        spec.tf_s,
        spec.t_sim_s,
        spec.ts_s
    );
    Ok(Some(Design {
        gains_model_units: chosen.gains,
        derivative_filter_s: spec.tf_s,
        controller: chosen.controller.clone(),
        derivative_on: spec.derivative_on,
        setpoint_weight: chosen.weight,
        reference: chosen.reference.clone(),
        predicted: info,
        predicted_dip_pct: chosen.dip_pct,
        margins: m,
        crossover_rad_s: chosen.wc,
        target_phase_margin_deg: chosen.pm,
        method,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::pid::{Pid, PidConfig};

    const TS: f64 = 0.02;

    /// Paper 000 eq. (7): model (6) under ZOH at 20 ms, rad/V.
    fn plant() -> Tf {
        model_6().c2d_zoh(TS).unwrap()
    }

    /// Run the host PID on an error sequence (setpoint = e, measurement = 0).
    fn simulate_pid(gains: PidGains, tf_s: f64, e: &[f64]) -> Vec<f64> {
        let mut cfg = PidConfig::new(gains);
        cfg.derivative_filter_s = tf_s;
        let mut pid = Pid::new(cfg).unwrap();
        e.iter()
            .map(|&ek| {
                let u = pid.update(ek, 0.0, TS).unwrap();
                assert!(!pid.terms().saturated, "test signal saturates");
                u
            })
            .collect()
    }

    /// The design for a loop whose D term differentiates the error (the TUI's).
    fn design_on_error(g: &Tf, target: &DesignTarget) -> Design {
        let options = DesignOptions {
            derivative_on: DerivativeOn::Error,
            ..DesignOptions::default()
        };
        design_pid_with(g, target, &options).unwrap()
    }

    /// Parallel PID gains `(kp, ki, kd)`.
    fn gains(kp: f64, ki: f64, kd: f64) -> PidGains {
        PidGains { kp, ki, kd }
    }

    #[test]
    fn pid_tf_matches_the_host_recurrences() {
        // e starts at 0, so the host's "no D on the first update" agrees with zero state.
        let e: Vec<f64> = (0..200)
            .map(|k| {
                let t = k as f64 * TS;
                if k == 0 {
                    0.0
                } else {
                    1.0 + 0.5 * (3.0 * t).sin() - 0.3 * (11.0 * t).cos()
                }
            })
            .collect();
        let cases = [
            (gains(1.2, 0.8, 0.05), 0.0),
            (gains(1.2, 0.8, 0.05), 0.01),
            (gains(0.7, 0.0, 0.03), 0.0),
            (gains(0.7, 0.0, 0.03), 0.05),
            (gains(0.7, 2.0, 0.0), 0.0),
            (gains(0.7, 0.0, 0.0), 0.0),
            (gains(0.0, 1.5, 0.0), 0.0),
        ];
        for (g, tf_s) in cases {
            let c = pid_tf(g, TS, tf_s).unwrap();
            assert_eq!(c.ts_s(), Some(TS));
            assert_eq!(c.den()[0], 1.0);
            let u_tf = c.forced_response(&e).unwrap();
            let u_pid = simulate_pid(g, tf_s, &e);
            for (k, (a, b)) in u_tf.iter().zip(&u_pid).enumerate() {
                assert!((a - b).abs() < 1e-11, "{g:?} Tf={tf_s} k={k}: {a} vs {b}");
            }
        }
        // Structure: PI has den z − 1, PD z − p, P 1, PID (z − 1)(z − p).
        let g = gains(1.0, 1.0, 0.0);
        assert_eq!(pid_tf(g, TS, 0.0).unwrap().den(), &[1.0, -1.0]);
        let g = gains(1.0, 0.0, 1.0);
        assert_eq!(pid_tf(g, TS, 0.0).unwrap().den(), &[1.0, 0.0]);
        let g = gains(2.0, 0.0, 0.0);
        assert_eq!(pid_tf(g, TS, 0.0).unwrap().den(), &[1.0]);
        let g = gains(1.0, 1.0, 1.0);
        assert_eq!(pid_tf(g, TS, 0.0).unwrap().den(), &[1.0, -1.0, 0.0]);
        // Errors.
        assert_eq!(
            pid_tf(g, 0.0, 0.0).unwrap_err(),
            LtiError::BadSampleTime { value: 0.0 }
        );
        assert!(matches!(
            pid_tf(g, TS, -1.0),
            Err(LtiError::BadArgument { .. })
        ));
        let nan = gains(f64::NAN, 0.0, 0.0);
        assert!(matches!(
            pid_tf(nan, TS, 0.0),
            Err(LtiError::BadArgument { name: "kp", .. })
        ));
    }

    #[test]
    fn unit_conversion() {
        // 8.28 V: 1 %/deg = 0.0828 V/% · 57.2958 deg/rad = 4.74409 V/rad.
        let k = pct_per_deg_to_v_per_rad(8.28);
        assert!((k - 0.0828 * 180.0 / std::f64::consts::PI).abs() < 1e-12);
        assert!((k - 4.744_09).abs() < 1e-5);
        let g = PidGains {
            kp: 1.0,
            ki: 0.5,
            kd: 0.02,
        };
        let v = gains_pct_per_deg_to_v_per_rad(g, 8.28).unwrap();
        assert!((v.kp - k).abs() < 1e-12 && (v.ki - 0.5 * k).abs() < 1e-12);
        assert!((v.kd - 0.02 * k).abs() < 1e-12, "{v:?}");
        let back = gains_v_per_rad_to_pct_per_deg(v, 8.28).unwrap();
        assert!((back.kd - 0.02).abs() < 1e-15);
        assert_eq!(
            gains_v_per_rad_to_pct_per_deg(g, 0.0).unwrap_err(),
            DesignError::BadBattery(0.0)
        );
        assert!(gains_pct_per_deg_to_v_per_rad(g, f64::NAN).is_err());
    }

    /// Lab 4: paper 000's model at 20 ms, rise ≤ 0.2 s, overshoot ≤ 1 %. Re-simulated here
    /// independently from the returned gains (pid_tf · G, unity feedback).
    ///
    /// We get a PD (the plant integrates, so no I is needed and none is added):
    /// kp = 5.124 V/rad, ki = 0, kd = 0.4039 V·s/rad (1.080 %/deg and 0.0851 %·s/deg at
    /// 8.28 V), at ωc = 14.52 rad/s with φm = 90°; predicted rise 0.20 s (10 samples, on
    /// the limit: the grid's next lower ωc gives 0.22 s), overshoot 0 %, settling 0.50 s;
    /// margins GM = 3.29 at 57.5 rad/s, PM = 90.0° at 14.52 rad/s.
    #[test]
    fn lab4_design_meets_the_spec() {
        let g = plant();
        let target = DesignTarget {
            max_rise_time_s: 0.2,
            max_overshoot_pct: 1.0,
            max_settling_time_s: None,
        };
        let d = design_on_error(&g, &target);
        let pct = d.gains_pct_per_deg(8.28).unwrap();
        assert!((pct.kp - d.gains_model_units.kp / pct_per_deg_to_v_per_rad(8.28)).abs() < 1e-12);

        let c = pid_tf(d.gains_model_units, TS, d.derivative_filter_s).unwrap();
        assert_eq!(c, d.controller);
        let (t, y) = closed_loop_step(&g, &c, 5.0).unwrap();
        assert_eq!(t.len(), 251);
        let cl = c.series(&g).unwrap().feedback_unity().unwrap();
        // Stable: all closed-loop poles inside the unit circle.
        let rmax = cl
            .poles()
            .unwrap()
            .iter()
            .map(|p| p.norm())
            .fold(0.0, f64::max);
        assert!(rmax < 1.0, "closed-loop pole radius {rmax}");
        // Zero steady-state error.
        assert!((cl.dc_gain() - 1.0).abs() < 1e-9);
        assert!((y[y.len() - 1] - 1.0).abs() < 1e-3, "{}", y[y.len() - 1]);
        let info = step_info(
            &t,
            &y,
            &StepInfoOptions {
                final_value: Some(1.0),
                ..StepInfoOptions::default()
            },
        )
        .unwrap();
        assert!(info.rise_time_s <= 0.2 + 1e-9, "{info:?}");
        assert!(info.overshoot_pct <= 1.0, "{info:?}");
        assert!(info.steady_state_error.abs() < 1e-3);
        // The prediction is this response.
        assert!((d.predicted.rise_time_s - info.rise_time_s).abs() < 1e-12);
        assert!((d.predicted.overshoot_pct - info.overshoot_pct).abs() < 1e-9);
        // Positive margins.
        let m = margins(&c.series(&g).unwrap()).unwrap();
        assert_eq!(m, d.margins);
        assert!(m.gain_margin.is_none_or(|gm| gm > 1.0), "{m:?}");
        assert!(m.phase_margin_deg.unwrap() > 0.0, "{m:?}");
        // The values, from python-control 0.10.2 on this loop (not from our code):
        //   G = ct.c2d(ct.tf([3920], [1, 90, 2025, 0]), 0.02, 'zoh')
        //   C = ct.tf([kp + kd/Ts, -kd/Ts], [1, 0], 0.02)  # kp 5.124264, kd 0.403931 V/rad
        //   ct.margin(C*G) → GM 3.2932975 at 57.531453 rad/s, PM 90.000000° at 14.520054
        // Both margins are found by root-finding, so they agree to far better than the
        // tolerances here, which only allow for the last digits printed.
        assert!((d.gains_model_units.kp - 5.124264).abs() < 1e-6, "{d:?}");
        assert!((d.gains_model_units.kd - 0.403931).abs() < 1e-6, "{d:?}");
        assert_eq!(d.gains_model_units.ki, 0.0);
        let gm = m.gain_margin.unwrap();
        let w180 = m.phase_crossover_rad_s.unwrap();
        let pm = m.phase_margin_deg.unwrap();
        let wc = m.gain_crossover_rad_s.unwrap();
        assert!((gm - 3.293_297_5).abs() < 1e-6, "GM {gm}");
        assert!((w180 - 57.531_453).abs() < 1e-5, "ω180 {w180}");
        assert!((pm - 90.0).abs() < 1e-6, "PM {pm}");
        assert!((wc - 14.520_054).abs() < 1e-5, "ωc {wc}");
        // Independently again, by hand: L(z) = C(z)·G(z) at z = e^{jωTs} with paper 000's
        // eq. (7) coefficients to 8 digits (control.md) and C = kp + kd·(z − 1)/(Ts·z):
        // |L| = 1/GM and ∠L = −180° at ω180; |L| = 1 and ∠L = −90° at ωc.
        let hand = |w: f64| {
            let z = nalgebra::Complex::from_polar(1.0, w * TS);
            let g = (z * z * 0.003_400_65 + z * 0.008_850_98 + 0.001_382_60)
                / (z * z * z - z * z * 1.813_139_32 + z * 0.978_438_21 - 0.165_298_89);
            let c = (z - 1.0) / (z * TS) * 0.403_931 + 5.124_264;
            c * g
        };
        let l180 = hand(57.531_453);
        assert!((l180.norm() - 1.0 / 3.293_297_5).abs() < 1e-5, "{l180}");
        assert!(l180.im.abs() < 1e-5 && l180.re < 0.0, "{l180}");
        let lc = hand(14.520_054);
        assert!((lc.norm() - 1.0).abs() < 1e-5, "{lc}");
        assert!((lc.arg().to_degrees() + 90.0).abs() < 1e-3, "{lc}");
        // The imposed crossover holds.
        let l = c.series(&g).unwrap().freq_response(d.crossover_rad_s);
        assert!((l.norm() - 1.0).abs() < 1e-9);
        let pm = l.arg().to_degrees().rem_euclid(360.0) - 180.0;
        assert!((pm - d.target_phase_margin_deg).abs() < 1e-6);
        // Serialisable for the CLI.
        let json = serde_json::to_string(&d).unwrap();
        assert!(json.contains("gains_model_units"));
    }

    #[test]
    fn design_with_integral_and_settling() {
        let g = plant();
        let target = DesignTarget {
            max_rise_time_s: 0.3,
            max_overshoot_pct: 5.0,
            max_settling_time_s: Some(1.5),
        };
        let opts = DesignOptions {
            derivative_filter_s: 0.01,
            require_integral: true,
            derivative_on: DerivativeOn::Error,
            setpoint_weighting: true,
        };
        let d = design_pid_with(&g, &target, &opts).unwrap();
        assert!(d.gains_model_units.ki > 0.0);
        // The set-point path, with the weight chosen.
        let cl = reference_closed_loop(&g, &d.controller, &d.reference).unwrap();
        let (t, y) = cl.step_response(10.0, TS).unwrap();
        let info = step_info(
            &t,
            &y,
            &StepInfoOptions {
                final_value: Some(1.0),
                ..StepInfoOptions::default()
            },
        )
        .unwrap();
        assert!(info.rise_time_s <= 0.3 + 1e-9, "{info:?}");
        assert!(info.overshoot_pct <= 5.0, "{info:?}");
        assert!(info.settling_time_s.unwrap() <= 1.5, "{info:?}");
    }

    #[test]
    fn impossible_and_bad_specs_are_errors() {
        let g = plant();
        let t = |tr, os| DesignTarget {
            max_rise_time_s: tr,
            max_overshoot_pct: os,
            max_settling_time_s: None,
        };
        let e = design_pid(&g, &t(0.01, 1.0)).unwrap_err();
        assert!(matches!(e, DesignError::RiseBelowSampling { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("rise time 0.01 s") && msg.contains("0.02 s loop"),
            "{msg}"
        );

        // Rise ≤ 0.04 s (two samples) with settling ≤ 0.05 s and no overshoot: no design.
        let e = design_pid(
            &g,
            &DesignTarget {
                max_settling_time_s: Some(0.05),
                ..t(0.04, 0.0)
            },
        )
        .unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, DesignError::SpecNotMet { .. }), "{msg}");
        assert!(
            msg.starts_with(
                "no design met overshoot ≤ 0 % with rise ≤ 0.04 s and settling ≤ 0.05 s, \
                 never dipping: best was rise"
            ),
            "{msg}"
        );
        // A settling limit at or below the rise is refused as such: a step settles after
        // its 90 % point.
        let e = design_pid(
            &g,
            &DesignTarget {
                max_settling_time_s: Some(0.2),
                ..t(0.2, 0.0)
            },
        )
        .unwrap_err();
        assert!(matches!(e, DesignError::BadTarget { .. }), "{e}");
        assert!(e.to_string().contains("above the rise time"), "{e}");

        let cont = Tf::new([3920.0], [1.0, 90.0, 2025.0, 0.0]).unwrap();
        assert_eq!(
            design_pid(&cont, &t(0.2, 1.0)).unwrap_err(),
            DesignError::ContinuousPlant
        );
        for (tr, os) in [
            (0.0, 1.0),
            (f64::NAN, 1.0),
            (0.2, -1.0),
            (0.2, f64::INFINITY),
        ] {
            assert!(
                matches!(
                    design_pid(&g, &t(tr, os)),
                    Err(DesignError::BadTarget { .. })
                ),
                "{tr} {os}"
            );
        }
        let e = design_pid(
            &g,
            &DesignTarget {
                max_settling_time_s: Some(-1.0),
                ..t(0.2, 1.0)
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("settling time"), "{e}");
        let e = design_pid_with(
            &g,
            &t(0.2, 1.0),
            &DesignOptions {
                derivative_filter_s: -0.1,
                ..DesignOptions::default()
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("derivative_filter_s"), "{e}");
        let zero = Tf::new_discrete([0.0], [1.0, -1.0], TS).unwrap();
        assert_eq!(
            design_pid(&zero, &t(0.2, 1.0)).unwrap_err(),
            DesignError::ZeroPlant
        );
    }

    /// A plant without integrator, G(z) = 0.1/(z − 0.9) (a 20 ms sampled first-order lag
    /// with DC gain 1): the design must add integral action for zero steady-state error.
    #[test]
    fn non_integrating_plant_gets_integral_action() {
        let g = Tf::new_discrete([0.1], [1.0, -0.9], TS).unwrap();
        let target = DesignTarget {
            max_rise_time_s: 0.1,
            max_overshoot_pct: 2.0,
            max_settling_time_s: None,
        };
        let d = design_pid(&g, &target).unwrap();
        assert!(d.gains_model_units.ki > 0.0, "{d:?}");
        let (t, y) = closed_loop_step(&g, &d.controller, 5.0).unwrap();
        let info = step_info(
            &t,
            &y,
            &StepInfoOptions {
                final_value: Some(1.0),
                ..StepInfoOptions::default()
            },
        )
        .unwrap();
        assert!(
            info.rise_time_s <= 0.1 + 1e-9 && info.overshoot_pct <= 2.0,
            "{info:?}"
        );
        assert!((y[y.len() - 1] - 1.0).abs() < 1e-3);
    }

    #[test]
    fn closed_loop_step_errors() {
        let c = pid_tf(
            PidGains {
                kp: 1.0,
                ki: 0.0,
                kd: 0.0,
            },
            0.01,
            0.0,
        )
        .unwrap();
        assert!(matches!(
            closed_loop_step(&plant(), &c, 1.0),
            Err(LtiError::SampleTimeMismatch { .. })
        ));
        let c = pid_tf(
            PidGains {
                kp: 1.0,
                ki: 0.0,
                kd: 0.0,
            },
            TS,
            0.0,
        )
        .unwrap();
        assert!(matches!(
            closed_loop_step(&plant(), &c, -1.0),
            Err(LtiError::BadArgument { .. })
        ));
        // P control with kp = 1 on the paper's discrete model: the paper's fig. 6 loop
        // (sampled), no overshoot, rise ≈ 1.0 s.
        let (t, y) = closed_loop_step(&plant(), &c, 10.0).unwrap();
        let info = step_info(&t, &y, &StepInfoOptions::default()).unwrap();
        assert!(
            info.overshoot_pct == 0.0 && (info.rise_time_s - 1.03).abs() < 0.05,
            "{info:?}"
        );
    }

    /// The host PID in closed loop with a discrete plant (state space), from rest, the
    /// set-point `r` from the first update, no limits that act: the angle each tick.
    fn simulate_loop(plant: &Tf, cfg: PidConfig, r: f64, n: usize) -> Vec<f64> {
        let ss = plant.to_ss();
        let mut cfg = cfg;
        (cfg.out_min_pct, cfg.out_max_pct) = (-1e12, 1e12);
        let mut pid = Pid::new(cfg).unwrap();
        let mut x = nalgebra::DVector::<f64>::zeros(ss.order());
        (0..n)
            .map(|_| {
                let y = ss.c().dot(&x.transpose());
                let u = pid.update(r, y, TS).unwrap();
                x = ss.a() * &x + ss.b() * u;
                y
            })
            .collect()
    }

    #[test]
    fn reference_tf_is_the_host_recurrences_set_point_path() {
        // u = Cr·r − C·y for any r and y sequences from 0, against the Pid itself.
        let r: Vec<f64> = (0..150)
            .map(|k| {
                if k == 0 {
                    0.0
                } else {
                    2.0 + (0.7 * k as f64).sin()
                }
            })
            .collect();
        let y: Vec<f64> = (0..150)
            .map(|k| 0.3 * (0.2 * k as f64).cos() - 0.3)
            .collect();
        for (g, tf_s, on, b) in [
            (gains(1.2, 0.8, 0.05), 0.0, DerivativeOn::Measurement, 1.0),
            (gains(1.2, 0.8, 0.05), 0.01, DerivativeOn::Measurement, 0.4),
            (gains(1.2, 0.8, 0.05), 0.01, DerivativeOn::Error, 0.6),
            (gains(0.7, 0.0, 0.03), 0.05, DerivativeOn::Measurement, 1.0),
            (gains(0.7, 2.0, 0.0), 0.0, DerivativeOn::Error, 0.5),
        ] {
            let c = pid_tf(g, TS, tf_s).unwrap();
            let cr = reference_tf(g, TS, tf_s, on, b).unwrap();
            assert_eq!(cr.den(), c.den());
            let ur = cr.forced_response(&r).unwrap();
            let uy = c.forced_response(&y).unwrap();
            let mut pid = Pid::new(PidConfig {
                derivative_on: on,
                derivative_filter_s: tf_s,
                setpoint_weight: b,
                out_min_pct: -1e9,
                out_max_pct: 1e9,
                ..PidConfig::new(g)
            })
            .unwrap();
            for k in 0..r.len() {
                let u = pid.update(r[k], y[k], TS).unwrap();
                let want = ur[k] - uy[k];
                assert!(
                    (u - want).abs() < 1e-10,
                    "{g:?} {on:?} b={b} k={k}: {u} vs {want}"
                );
            }
        }
        // On the error with b = 1 the set-point path is C itself.
        let g = gains(1.0, 0.5, 0.1);
        assert_eq!(
            reference_tf(g, TS, 0.0, DerivativeOn::Error, 1.0).unwrap(),
            pid_tf(g, TS, 0.0).unwrap()
        );
        assert!(matches!(
            reference_tf(g, TS, 0.0, DerivativeOn::Error, 1.5),
            Err(LtiError::BadArgument { .. })
        ));
    }

    #[test]
    fn reference_closed_loop_is_the_loop_as_it_runs() {
        let g = plant();
        for (gn, b) in [(gains(5.4, 0.0, 0.24), 1.0), (gains(5.0, 8.0, 0.3), 0.6)] {
            let cfg = PidConfig::kick_free(gn, 0.0, b);
            let c = pid_tf(gn, TS, 0.0).unwrap();
            let cr = reference_tf(gn, TS, 0.0, DerivativeOn::Measurement, b).unwrap();
            let cl = reference_closed_loop(&g, &c, &cr).unwrap();
            let (_, y_tf) = cl.step_response(2.0, TS).unwrap();
            let y_pid = simulate_loop(&g, cfg, 1.0, y_tf.len());
            for (k, (a, b)) in y_tf.iter().zip(&y_pid).enumerate() {
                assert!((a - b).abs() < 1e-9, "{gn:?} k={k}: {a} vs {b}");
            }
        }
        // With Cr = C it is the unity feedback loop.
        let c = pid_tf(gains(5.0, 1.0, 0.3), TS, 0.0).unwrap();
        let fb = c.series(&g).unwrap().feedback_unity().unwrap();
        let cl = reference_closed_loop(&g, &c, &c).unwrap();
        assert_eq!(cl.den(), fb.den());
        assert_eq!(cl.num(), fb.num());
        let other = pid_tf(gains(5.0, 0.0, 0.3), TS, 0.0).unwrap();
        assert!(reference_closed_loop(&g, &c, &other).is_err());
    }

    #[test]
    fn dip_is_the_largest_fall_below_a_value_reached() {
        assert_eq!(dip_pct(&[0.0, 5.0, 10.0, 9.0, 10.0], 10.0), 10.0);
        assert_eq!(dip_pct(&[0.0, 4.0, 8.0, 10.0], 10.0), 0.0);
        // A negative step falls: its dip is a rise back.
        assert_eq!(dip_pct(&[0.0, -6.0, -4.0, -8.0], -8.0), 25.0);
        // A final value of 0 is measured the right way up, in the response's own units:
        // 3 → 2 is a fall of 1 (upside down, 0 → −3 would be a fall of 3).
        assert_eq!(dip_pct(&[0.0, 3.0, 2.0], 0.0), 1.0);
    }

    /// A continuous loop is simulated exactly on 1000 intervals of the horizon: the
    /// unity loop of 1/(s + 1) is 1/(s + 2), whose step is 0.5·(1 − e^{−2t}).
    #[test]
    fn a_continuous_closed_loop_step_is_exact_on_1000_intervals() {
        let g = Tf::new([1.0], [1.0, 1.0]).unwrap();
        let c = Tf::gain(1.0, None).unwrap();
        let (t, y) = closed_loop_step(&g, &c, 5.0).unwrap();
        assert_eq!(t.len(), 1001);
        assert!((t[1] - 0.005).abs() < 1e-15, "{}", t[1]);
        for k in [1, 200, 1000] {
            let exact = 0.5 * (1.0 - (-2.0 * t[k]).exp());
            assert!(
                (y[k] - exact).abs() < 1e-12,
                "t {} y {} exact {exact}",
                t[k],
                y[k]
            );
        }
    }

    #[test]
    fn the_default_design_is_kick_free_and_never_dips_without_overshoot() {
        // Lab 4's spec: a PD on the measurement; its set-point step, simulated with the
        // Pid itself, is the design's prediction and rises monotonically.
        let g = plant();
        let t = |tr, os| DesignTarget {
            max_rise_time_s: tr,
            max_overshoot_pct: os,
            max_settling_time_s: None,
        };
        let d = design_pid(&g, &t(0.2, 1.0)).unwrap();
        assert_eq!(d.derivative_on, DerivativeOn::Measurement);
        assert_eq!((d.gains_model_units.ki, d.setpoint_weight), (0.0, 1.0));
        // Without the derivative in the set-point path, Cr = Kp.
        assert_eq!(d.reference.num(), &[d.gains_model_units.kp, 0.0][..]);
        let cfg = PidConfig::kick_free(d.gains_model_units, 0.0, 1.0);
        let y = simulate_loop(&g, cfg, 1.0, 250);
        let t_s: Vec<f64> = (0..y.len()).map(|k| k as f64 * TS).collect();
        let opts = StepInfoOptions {
            final_value: Some(1.0),
            ..StepInfoOptions::default()
        };
        let info = step_info(&t_s, &y, &opts).unwrap();
        assert!((info.rise_time_s - d.predicted.rise_time_s).abs() < 1e-9);
        assert!(
            info.rise_time_s <= 0.2 + 1e-9 && info.overshoot_pct <= 1.0,
            "{info:?}"
        );
        // The first output is Kp·r: no kick (on the error it would add kd/Ts·r).
        let mut pid = Pid::new(cfg).unwrap();
        let u0 = pid.update(1.0, 0.0, TS).unwrap();
        assert_eq!(u0, d.gains_model_units.kp);

        // No overshoot asked: every design returned never dips, on the loop as it runs.
        let mut designed = 0;
        for (tr, on) in [
            (0.1, DerivativeOn::Measurement),
            (0.3, DerivativeOn::Measurement),
            (0.1, DerivativeOn::Error),
        ] {
            let options = DesignOptions {
                derivative_on: on,
                ..DesignOptions::default()
            };
            let Ok(d) = design_pid_with(&g, &t(tr, 0.0), &options) else {
                continue;
            };
            let mut cfg = PidConfig::kick_free(d.gains_model_units, 0.0, d.setpoint_weight);
            cfg.derivative_on = on;
            let y = simulate_loop(&g, cfg, 1.0, 250);
            assert!(
                dip_pct(&y, 1.0) <= 1e-6,
                "{tr} s {on:?}: dips {}",
                dip_pct(&y, 1.0)
            );
            designed += 1;
        }
        assert!(designed >= 2, "only {designed} of the three specs designed");
        // And the 0.05 s rise of issue 15, met before with a dip from 9° to 8° on 20°:
        // no design on the measurement meets it now without dipping.
        assert!(matches!(
            design_pid(&g, &t(0.05, 0.0)),
            Err(DesignError::SpecNotMet { .. })
        ));
    }

    #[test]
    fn set_point_weighting_takes_overshoot_out_of_a_pid() {
        // With integral action forced on the integrating plant, b = 1 overshoots the
        // 1 % limit at the candidate chosen; the design lowers b, and the step with the
        // chosen b (simulated with the Pid) meets it where b = 1 does not.
        let g = plant();
        let target = DesignTarget {
            max_rise_time_s: 0.3,
            max_overshoot_pct: 1.0,
            max_settling_time_s: None,
        };
        let options = DesignOptions {
            require_integral: true,
            ..DesignOptions::default()
        };
        let d = design_pid_with(&g, &target, &options).unwrap();
        assert!(d.gains_model_units.ki > 0.0);
        let overshoot = |b: f64| {
            let cfg = PidConfig::kick_free(d.gains_model_units, 0.0, b);
            let y = simulate_loop(&g, cfg, 1.0, 500);
            100.0 * (y.iter().copied().fold(f64::MIN, f64::max) - 1.0).max(0.0)
        };
        assert!(d.setpoint_weight < 1.0, "{d:?}");
        assert!(overshoot(d.setpoint_weight) <= 1.0 + 1e-9);
        assert!(overshoot(1.0) > 1.0, "b = 1 overshoots {}", overshoot(1.0));
        // A loop that runs b = 1 (the TUI's) is never given a weighted design: with b = 1
        // a PID on this integrating plant overshoots, so the spec is not met.
        let unweighted = DesignOptions {
            setpoint_weighting: false,
            ..options
        };
        assert!(
            matches!(
                design_pid_with(&g, &target, &unweighted),
                Err(DesignError::SpecNotMet { .. })
            ),
            "{:?}",
            design_pid_with(&g, &target, &unweighted)
        );
    }

    /// Paper 000's continuous model (6), rad/V.
    fn model_6() -> Tf {
        let (num, den) = crate::control::ident::PAPER_MODEL;
        Tf::new(num, den).unwrap()
    }

    /// Full power's fastest rise, against the closed form for 1/(s+1) rad/V at 8.28 V:
    /// θ(t) = 8.28·(1 − e^−t) rad, so the 10 % and 90 % of a step S are reached at
    /// t = −ln(1 − f·S/8.28), on a 1 ms grid. A step beyond 8.28 rad is never reached.
    #[test]
    fn full_power_rise_is_the_open_loop_step_at_full_voltage() {
        let lag = Tf::new([1.0], [1.0, 1.0]).unwrap();
        let s_rad = 100f64.to_radians();
        let at = |f: f64| -(1.0 - f * s_rad / 8.28).ln();
        let want = at(0.9) - at(0.1);
        for sp in [100.0, -100.0] {
            let got = full_power_rise_s(&lag, 8.28, sp).unwrap().expect("reached");
            assert!((got - want).abs() <= 2e-3, "{got} vs {want}");
        }
        // A slow lag, 1/(10s + 1): 90 % of 500° is reached only at 29.7 s, past the
        // 16 s a horizon ×4 from 1 s stopped at; within the 60 s promised.
        let slow = Tf::new([1.0], [10.0, 1.0]).unwrap();
        let s_rad = 500f64.to_radians();
        let at = |f: f64| -10.0 * (1.0 - f * s_rad / 8.28).ln();
        let got = full_power_rise_s(&slow, 8.28, 500.0)
            .unwrap()
            .expect("within 60 s");
        assert!((got - (at(0.9) - at(0.1))).abs() <= 2e-3, "{got}");
        assert!(at(0.9) > 16.0 && at(0.9) < 60.0);
        // 90 % of 530° is 477°, beyond the 474.4° full power holds.
        assert_eq!(full_power_rise_s(&lag, 8.28, 530.0).unwrap(), None);
        assert!(full_power_rise_s(&lag, 8.28, 520.0).unwrap().is_some());
        // Model (6): 0.437 s for 500°, 0.1 s for 100°, 0.034 s for 20° (our own output,
        // pinned; the README and `design` quote them).
        for (sp, rise) in [(500.0, 0.437), (100.0, 0.1), (20.0, 0.034)] {
            let got = full_power_rise_s(&model_6(), 8.28, sp)
                .unwrap()
                .expect("reached");
            assert!((got - rise).abs() < 1e-9, "{sp}°: {got}");
        }
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                full_power_rise_s(&lag, v, 100.0),
                Err(DesignError::BadBattery(_))
            ));
        }
    }

    /// The actuated step: saturated, its first samples are the open-loop full-power step
    /// read as the encoder reads it (whole degrees, floor), one sample per period.
    #[test]
    fn the_actuated_step_saturated_is_the_full_power_step_read_by_the_encoder() {
        let g = model_6();
        let pid = PidConfig::new(gains(100.0, 0.0, 0.0));
        let (t, y) = actuated_position_step(&g, pid, 8.28, TS, 500.0, 5.0).unwrap();
        assert_eq!(t.len(), 251);
        assert!((t[250] - 5.0).abs() < 1e-12);
        let (ts, ys) = g.step_response(0.2, TS).unwrap();
        for k in 0..=10 {
            assert!((ts[k] - t[k]).abs() < 1e-12);
            let want = (ys[k] * 8.28).to_degrees().floor();
            assert_eq!(y[k], want, "sample {k}");
        }
        assert!(y[10] > 50.0 && y[10] < 490.0, "still rising: {}", y[10]);
        for v in [0.0, -8.28, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                actuated_position_step(&g, pid, v, TS, 500.0, 5.0),
                Err(DesignError::BadBattery(_))
            ));
        }
    }

    /// The linear prediction: the set-point step scaled to the degrees asked, at the
    /// loop's samples; none for a loop the linear model calls unstable.
    #[test]
    fn the_predicted_step_is_scaled_to_the_set_point_or_none_when_unstable() {
        let g = model_6();
        let pid = PidConfig::new(gains(1.0, 0.0, 0.02));
        let (t, y) = predicted_position_step(&g, pid, 8.28, TS, 100.0, 5.0)
            .unwrap()
            .expect("stable");
        assert_eq!(t.len(), 251);
        assert!((t[250] - 5.0).abs() < 1e-9);
        assert!((y[250] - 100.0).abs() < 1e-6, "{}", y[250]);
        assert_eq!(y[0], 0.0);
        // Kp = 20 %/deg is far past the ultimate gain (about 5 %/deg).
        let wild = PidConfig::new(gains(20.0, 0.0, 0.0));
        assert!(
            predicted_position_step(&g, wild, 8.28, TS, 100.0, 5.0)
                .unwrap()
                .is_none()
        );
    }

    /// The loop's PID carries the design's derivative filter, signal and weight.
    #[test]
    fn the_designs_pid_carries_its_structure() {
        let target = DesignTarget {
            max_rise_time_s: 0.3,
            max_overshoot_pct: 5.0,
            max_settling_time_s: Some(1.5),
        };
        let opts = DesignOptions {
            derivative_filter_s: 0.01,
            require_integral: true,
            derivative_on: DerivativeOn::Measurement,
            setpoint_weighting: true,
        };
        let d = design_pid_with(&plant(), &target, &opts).unwrap();
        let cfg = d.pid_config(8.28).unwrap();
        assert_eq!(cfg.derivative_filter_s, 0.01);
        // Not PidConfig::new's default (the error).
        assert_eq!(cfg.derivative_on, DerivativeOn::Measurement);
        assert_eq!(cfg.setpoint_weight, d.setpoint_weight);
        assert_eq!(cfg.gains, d.gains_pct_per_deg(8.28).unwrap());
        assert_eq!((cfg.out_min_pct, cfg.out_max_pct), (-100.0, 100.0));
    }

    fn info(rise_s: f64, overshoot_pct: f64, settling_s: Option<f64>) -> StepInfo {
        StepInfo {
            rise_time_s: rise_s,
            settling_time_s: settling_s,
            overshoot_pct,
            undershoot_pct: 0.0,
            peak: 1.0,
            peak_time_s: 0.5,
            final_value: 1.0,
            steady_state_error: 0.0,
            settling_min: 1.0,
            settling_max: 1.0,
        }
    }

    fn candidate(g: PidGains, info: Option<StepInfo>, dip_pct: f64, stable: bool) -> Candidate {
        Candidate {
            gains: g,
            controller: plant(),
            weight: 1.0,
            reference: plant(),
            info,
            dip_pct,
            stable,
            wc: 10.0,
            pm: 60.0,
            alpha: 0.1,
            simulated: 1,
        }
    }

    /// "Best was …" in a refusal names the candidate's structure, its step and why.
    #[test]
    fn a_candidate_describes_its_structure_and_step() {
        let i = Some(info(0.2, 1.0, Some(0.4)));
        let c = candidate(gains(1.0, 0.0, 0.02), i, 0.5, true);
        assert_eq!(
            c.describe(),
            "rise 0.200 s, overshoot 1.00 %, settling 0.400 s, a dip of 0.50 % \
             (PD, ωc = 10.000 rad/s, φm = 60.0°)"
        );
        let c = candidate(
            gains(1.0, 0.5, 0.0),
            Some(info(0.2, 0.0, None)),
            DIP_TOLERANCE_PCT,
            true,
        );
        assert_eq!(
            c.describe(),
            "rise 0.200 s, overshoot 0.00 %, settling not settled (PI, ωc = 10.000 rad/s, φm = 60.0°)"
        );
        let c = candidate(gains(1.0, 0.5, 0.1), None, 0.0, true);
        assert!(
            c.describe()
                .starts_with("a response that never reached 90 % (PID,")
        );
        let c = candidate(gains(1.0, 0.0, 0.0), None, 0.0, false);
        assert!(c.describe().starts_with("an unstable closed loop (P,"));
    }

    /// A step meets the target within its limits, each taken as inclusive.
    #[test]
    fn a_step_meets_the_target_at_its_limits() {
        let spec = spec_of;
        let s = spec(5.0, Some(0.5));
        assert!(s.meets(&info(0.2, 5.0, Some(0.5))));
        assert!(!s.meets(&info(0.201, 1.0, Some(0.4))));
        assert!(!s.meets(&info(0.1, 5.01, Some(0.4))));
        assert!(!s.meets(&info(0.1, 1.0, Some(0.501))));
        assert!(!s.meets(&info(0.1, 1.0, None)));
        assert!(spec(5.0, None).meets(&info(0.1, 1.0, None)));
        // No overshoot asked: none allowed beyond rounding, and no dip.
        let s = spec(0.0, None);
        assert!(s.meets(&info(0.1, 0.0, None)));
        assert!(!s.meets(&info(0.1, 0.01, None)));
        let c = candidate(
            gains(1.0, 0.0, 0.02),
            Some(info(0.1, 0.0, None)),
            0.01,
            true,
        );
        assert!(!s.accepts(&c));
        let c = candidate(gains(1.0, 0.0, 0.02), Some(info(0.1, 0.0, None)), 0.0, true);
        assert!(s.accepts(&c));
        let c = candidate(
            gains(1.0, 0.0, 0.02),
            Some(info(0.1, 0.0, None)),
            0.0,
            false,
        );
        assert!(!s.accepts(&c));
    }

    fn spec_of(os: f64, settling: Option<f64>) -> Spec {
        Spec {
            target: DesignTarget {
                max_rise_time_s: 0.2,
                max_overshoot_pct: os,
                max_settling_time_s: settling,
            },
            ts_s: TS,
            tf_s: 0.0,
            t_sim_s: 5.0,
            derivative_on: DerivativeOn::Error,
            setpoint_weighting: true,
        }
    }

    /// The distance from the spec that ranks refused candidates: each limit's excess as
    /// a fraction of it (overshoot over at least 1 %), 10 for a step that never settles,
    /// the dip when no overshoot is asked, infinite when unstable.
    #[test]
    fn a_candidates_violation_adds_each_limits_excess() {
        let g = gains(1.0, 0.0, 0.02);
        let s = spec_of(5.0, Some(0.5));
        let c = candidate(g, Some(info(0.3, 7.0, Some(0.75))), 0.2, true);
        assert!(
            (s.violation(&c) - (0.5 + 0.4 + 0.5)).abs() < 1e-12,
            "{}",
            s.violation(&c)
        );
        let c = candidate(g, Some(info(0.3, 7.0, None)), 0.2, true);
        assert!((s.violation(&c) - (0.5 + 0.4 + 10.0)).abs() < 1e-12);
        let c = candidate(g, Some(info(0.1, 1.0, Some(0.4))), 0.2, true);
        assert_eq!(s.violation(&c), 0.0);
        let c = candidate(g, Some(info(0.1, 1.0, Some(0.4))), 0.2, false);
        assert_eq!(s.violation(&c), f64::INFINITY);
        assert_eq!(s.violation(&candidate(g, None, 0.0, true)), f64::INFINITY);
        // No overshoot asked: 0.5 % of overshoot counts over 1 %, and the dip counts.
        let s = spec_of(0.0, None);
        let c = candidate(g, Some(info(0.2, 0.5, None)), 0.3, true);
        assert!(
            (s.violation(&c) - (0.5 + 0.3)).abs() < 1e-12,
            "{}",
            s.violation(&c)
        );
    }

    /// The shaped gains put the loop's crossover where asked: |L| = 1 and
    /// ∠L = −180° + φm at ωc, with Ti = α/ωc (a PD for α = ∞).
    #[test]
    fn shaped_gains_cross_over_at_the_frequency_and_margin_asked() {
        let g = plant();
        for (wc, pm, alpha, tf_s) in [
            (20.0, 60.0, f64::INFINITY, 0.0),
            (15.0, 50.0, 4.0, 0.0),
            (15.0, 50.0, 4.0, 0.01),
        ] {
            let spec = Spec {
                tf_s,
                ..spec_of(5.0, None)
            };
            let k = shape_gains(&g, &spec, wc, pm, alpha).expect("shaped");
            let c = pid_tf(k, TS, tf_s).unwrap();
            let l = c.freq_response(wc) * g.freq_response(wc);
            assert!((l.norm() - 1.0).abs() < 1e-9, "{wc}: |L| = {}", l.norm());
            assert!(
                (l.arg().to_degrees() - (-180.0 + pm)).abs() < 1e-6,
                "{wc}: {}",
                l.arg().to_degrees()
            );
            if alpha.is_finite() {
                assert!((k.ki - k.kp * wc / alpha).abs() < 1e-12);
            } else {
                assert_eq!(k.ki, 0.0);
            }
            assert!(k.kd > 0.0);
        }
        // A zero plant has no crossover.
        let zero = Tf::new_discrete([0.0], [1.0, -1.0], TS).unwrap();
        assert!(shape_gains(&zero, &spec_of(5.0, None), 20.0, 60.0, f64::INFINITY).is_none());
    }

    /// The spec's checks at their boundaries, and the horizon it simulates: 5 s, ten
    /// rises, or two settling limits, the longest.
    #[test]
    fn the_spec_is_checked_at_its_boundaries() {
        let g = plant();
        let opts = DesignOptions::default();
        let t = |rise_s: f64, os: f64, settling_s: Option<f64>| DesignTarget {
            max_rise_time_s: rise_s,
            max_overshoot_pct: os,
            max_settling_time_s: settling_s,
        };
        let bad = |r: Result<Spec, DesignError>| matches!(r, Err(DesignError::BadTarget { .. }));
        for st in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(
                bad(Spec::checked(&g, &t(0.2, 1.0, Some(st)), &opts)),
                "{st}"
            );
        }
        assert!(bad(Spec::checked(&g, &t(0.2, 1.0, Some(0.2)), &opts)));
        assert!(Spec::checked(&g, &t(0.2, 1.0, Some(0.2001)), &opts).is_ok());
        for os in [-0.1, f64::NAN] {
            assert!(bad(Spec::checked(&g, &t(0.2, os, None), &opts)), "{os}");
        }
        assert!(Spec::checked(&g, &t(0.2, 0.0, None), &opts).is_ok());
        // Two samples of 20 ms are the fastest rise a sampled loop has.
        assert!(Spec::checked(&g, &t(0.04, 1.0, None), &opts).is_ok());
        assert!(matches!(
            Spec::checked(&g, &t(0.039, 1.0, None), &opts),
            Err(DesignError::RiseBelowSampling { min_s, .. }) if min_s == 0.04
        ));
        let horizon =
            |target: DesignTarget| Spec::checked(&g, &target, &opts).map(|s| s.t_sim_s).ok();
        assert_eq!(horizon(t(0.2, 1.0, None)), Some(5.0));
        assert_eq!(horizon(t(0.8, 1.0, None)), Some(8.0));
        assert_eq!(horizon(t(0.8, 1.0, Some(6.0))), Some(12.0));
        assert!(matches!(
            Spec::checked(&model_6(), &t(0.2, 1.0, None), &opts),
            Err(DesignError::ContinuousPlant)
        ));
    }

    /// The search's result for four more specs, gains in V/rad: our own output, pinned
    /// to catch change in the search (its grids, refinement and ranking), which the
    /// specs alone would not notice. Each meets its spec (checked by `design_pid_with`).
    #[test]
    fn the_search_finds_the_same_designs() {
        let g = plant();
        let cases = [
            (
                0.1,
                0.0,
                None,
                false,
                [7.694500169, 0.0, 0.215327012],
                1.0,
                65.390625,
            ),
            (
                0.5,
                5.0,
                None,
                false,
                [2.297165199, 0.0, 0.129058372],
                1.0,
                90.0,
            ),
            (
                0.3,
                5.0,
                Some(1.5),
                true,
                [5.244248485, 7.217152685, 0.398988266],
                0.8,
                87.03125,
            ),
            (
                0.15,
                10.0,
                None,
                false,
                [6.035710438, 0.0, 0.164628175],
                1.0,
                70.859375,
            ),
        ];
        let mut counts = Vec::new();
        for (rise, os, st, integral, [kp, ki, kd], b, pm) in cases {
            let target = DesignTarget {
                max_rise_time_s: rise,
                max_overshoot_pct: os,
                max_settling_time_s: st,
            };
            let opts = DesignOptions {
                require_integral: integral,
                ..DesignOptions::default()
            };
            let d = design_pid_with(&g, &target, &opts).unwrap();
            let k = d.gains_model_units;
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-8 * b.abs().max(1.0);
            assert!(
                close(k.kp, kp) && close(k.ki, ki) && close(k.kd, kd),
                "{rise} s: {k:?}"
            );
            assert_eq!(d.setpoint_weight, b, "{rise} s");
            assert!(
                (d.target_phase_margin_deg - pm).abs() < 1e-9,
                "{rise} s: {}",
                d.target_phase_margin_deg
            );
            counts.push(simulated_steps(&d));
        }
        // How many closed-loop steps the search simulated, as its method says: the grid
        // and the refinement's own path (our own output, pinned to catch change: a
        // mutant of the search that lands on the same design takes another path).
        assert_eq!(counts, [2928, 1894, 1914, 1704]);
    }

    /// A refusal says what the search found: nothing at all for a differentiating plant
    /// ((z − 1)/(z − 0.5): no crossover the PID can shape), the closest unstable loop
    /// for a plant of the wrong sign.
    #[test]
    fn a_refusal_says_whether_anything_was_shaped() {
        let t = DesignTarget {
            max_rise_time_s: 0.2,
            max_overshoot_pct: 1.0,
            max_settling_time_s: None,
        };
        let best = |g: Tf| match design_pid_with(&g, &t, &DesignOptions::default()) {
            Err(DesignError::SpecNotMet { best, .. }) => best,
            other => panic!("{g}: {:?}", other.map(|d| d.gains_model_units)),
        };
        assert_eq!(
            best(Tf::new_discrete([1.0, -1.0], [1.0, -0.5], TS).unwrap()),
            "nothing: no candidate could be shaped"
        );
        assert_eq!(
            best(Tf::new_discrete([-0.05], [1.0, -0.9], TS).unwrap()),
            "an unstable closed loop (PID, ωc = 2.500 rad/s, φm = 30.0°)"
        );
    }

    /// A rise near the two-sample limit: the crossover grid then starts at a tenth of
    /// the highest crossover (0.6·π/Ts = 94.2 rad/s), not at 0.5/tr. Refused, and the
    /// refusal names the closest candidate (our own output, pinned to catch change).
    #[test]
    fn a_rise_near_two_samples_is_refused_with_the_closest_candidate() {
        let t = DesignTarget {
            max_rise_time_s: 0.045,
            max_overshoot_pct: 5.0,
            max_settling_time_s: None,
        };
        let e = design_pid_with(&plant(), &t, &DesignOptions::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "no design met overshoot ≤ 5 % with rise ≤ 0.045 s: best was rise 0.040 s, \
             overshoot 5.01 %, settling 0.340 s, a dip of 16.01 % (PD, ωc = 33.573 rad/s, \
             φm = 35.0°)"
        );
    }

    /// A candidate is accepted only with both margins: a loop whose |L| never reaches 1
    /// (no phase margin, an infinite gain margin) is refused, as is one below a gain
    /// margin of 1 with a phase margin.
    #[test]
    fn a_design_needs_both_margins() {
        // G = 0.5·0.1/(z − 0.9) (DC gain 0.5) under C = 1: |L| ≤ 0.5, no gain crossover;
        // a gain margin of 1.9/0.05 = 38 at the Nyquist frequency (L(−1) < 0).
        let g = Tf::new_discrete([0.05], [1.0, -0.9], TS).unwrap();
        let mut c = candidate(gains(1.0, 0.0, 0.0), Some(info(0.1, 0.0, None)), 0.0, true);
        c.controller = Tf::gain(1.0, Some(TS)).unwrap();
        let m = margins(&c.controller.series(&g).unwrap()).unwrap();
        assert!(
            m.gain_margin.is_some_and(|gm| (gm - 38.0).abs() < 1e-9),
            "{m:?}"
        );
        assert_eq!(m.phase_margin_deg, None);
        assert!(accept(&g, &spec_of(5.0, None), &c, 0).unwrap().is_none());
        // C = 4 on the same plant: |L(1)| = 2, a gain crossover with a phase margin, and
        // no phase crossover: accepted, its count in the method.
        c.controller = Tf::gain(4.0, Some(TS)).unwrap();
        let d = accept(&g, &spec_of(5.0, None), &c, 7)
            .unwrap()
            .expect("accepted");
        assert!(
            d.margins.phase_margin_deg.is_some_and(|p| p > 0.0),
            "{:?}",
            d.margins
        );
        assert_eq!(simulated_steps(&d), 7);
    }

    /// The N of "chosen by simulating N closed-loop set-point steps" in a design's method.
    fn simulated_steps(d: &Design) -> usize {
        let (_, rest) = d
            .method
            .split_once("chosen by simulating ")
            .expect("the count");
        rest.split(' ')
            .next()
            .and_then(|n| n.parse().ok())
            .expect("a number")
    }
}
