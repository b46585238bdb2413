//! Lab 4's design for the motor as it is: a spec asked of a step of so many degrees is
//! checked where it must hold, on the loop with the PWM clipped to ±100 % in whole
//! percent, the battery's voltage and the 1° encoder
//! ([`design::actuated_position_step`]), not only on the linear model the gains are
//! shaped on ([`design::design_pid_with`]): [`design_for_motor`] scans linear designs
//! from the rise asked upwards and keeps the one fastest at the motor. When none meets
//! the spec there (full power is too slow, or the loop saturates), it says why and what
//! it designed instead: the fastest rise that holds, named.
//!
//! Step metrics are those of `run validate` ([`metrics::step_metrics`], python-control
//! `step_info` definitions), so the spec checked here is the one the validation checks.

use serde::Serialize;

use crate::control::design::{self, Design, DesignError, DesignOptions, DesignTarget};
use crate::control::lti::Tf;
use crate::control::metrics::{self, DesignSpec, StepMetrics};
use crate::control::pid::PidConfig;

/// Why the spec asked for is out of reach at the motor for the step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OutOfReach {
    /// Even 100 % PWM from rest rises the step more slowly than the spec: no controller
    /// whose output stays within ±100 % can meet it.
    FullPower,
    /// No PID of the search meets the spec on the linear model.
    NoLinearDesign,
    /// The linear design meets it, but with the actuator as it is (the PWM limited to
    /// ±100 % in whole percent, the 1° encoder) no design of the scan does.
    Actuator,
}

/// The settling band of the checks, as `run validate` measures (2 % of the step).
const BAND: f64 = 0.02;

/// Gains are rounded to this many significant digits before they are checked at the
/// motor, so that the command printed for `run validate` runs exactly the loop checked.
const GAIN_DIGITS: i32 = 6;

/// How long the actuated step is simulated: the linear design's horizon.
fn horizon_s(target: &DesignTarget) -> f64 {
    5f64.max(10.0 * target.max_rise_time_s)
        .max(2.0 * target.max_settling_time_s.unwrap_or(0.0))
}

/// The designed loop's step at the motor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AtTheMotor {
    /// The step, deg (from rest at 0°).
    pub setpoint_deg: f64,
    /// How long it was simulated, s (a validation must run as long to measure it so).
    pub duration_s: f64,
    /// Its metrics with the actuator as it is (`run validate`'s "predicted").
    pub step: StepMetrics,
    /// The largest fall below an angle the step had reached, deg (0: it never dips).
    pub dip_deg: f64,
    /// Whether it meets the spec designed for (and never dips when that asks for no
    /// overshoot).
    pub meets: bool,
}

/// The result of [`design_for_motor`].
#[derive(Debug, Clone)]
pub struct MotorDesign {
    /// The spec asked for.
    pub asked: DesignTarget,
    /// The spec the design meets at the motor: the one asked, or when that is out of
    /// reach, the same with the fastest rise (whole ms) that holds there (a settling
    /// limit scaled with it).
    pub designed_for: DesignTarget,
    /// The spec the linear design was shaped to (its rise may differ from the one it
    /// makes at the motor).
    pub linear_target: DesignTarget,
    /// Why the spec asked for is out of reach (`None`: it holds).
    pub out_of_reach: Option<OutOfReach>,
    /// The fastest 10–90 % rise 100 % PWM allows for the step, s
    /// ([`design::full_power_rise_s`]); `None` when full power never reaches 90 % of it.
    pub full_power_rise_s: Option<f64>,
    /// The linear design for `designed_for`.
    pub design: Design,
    /// The loop's PID as checked (gains in %/deg, rounded to 6 significant digits).
    pub pid: PidConfig,
    /// What it does at the motor (`meets`: the spec designed for).
    pub at_the_motor: AtTheMotor,
    /// What the linear design for the spec asked does at the motor, when it is out of
    /// reach there and a linear design met it.
    pub asked_at_the_motor: Option<AtTheMotor>,
}

/// The problem a [`design_for_motor`] works on.
#[derive(Debug, Clone, Copy)]
pub struct MotorProblem<'a> {
    /// The continuous plant, rad/V (paper 000's model (6), or an identified one).
    pub plant: &'a Tf,
    /// The loop period, s.
    pub ts_s: f64,
    /// The battery, V.
    pub battery_v: f64,
    /// The step the spec must hold for, deg.
    pub setpoint_deg: f64,
}

/// `x` to `digits` significant digits.
fn round_sig(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

/// A linear design, the loop's PID as checked, and its step at the motor.
type Attempt = (Design, PidConfig, AtTheMotor);

/// `target` with its rise set to `rise_s` and its settling limit scaled as much.
fn with_rise(target: &DesignTarget, rise_s: f64) -> DesignTarget {
    let k = rise_s / target.max_rise_time_s;
    DesignTarget {
        max_rise_time_s: rise_s,
        max_settling_time_s: target.max_settling_time_s.map(|s| s * k),
        ..*target
    }
}

/// The design for `target` on the linear model, and what it does at the motor; `None`
/// when no linear design meets `target` (other errors are the caller's).
fn attempt(
    problem: &MotorProblem<'_>,
    target: &DesignTarget,
    options: &DesignOptions,
) -> Result<Option<Attempt>, DesignError> {
    let discrete = problem.plant.c2d_zoh(problem.ts_s)?;
    let design = match design::design_pid_with(&discrete, target, options) {
        Ok(d) => d,
        Err(DesignError::SpecNotMet { .. }) => return Ok(None),
        Err(e) => return Err(e),
    };
    let mut pid = design.pid_config(problem.battery_v)?;
    pid.gains.kp = round_sig(pid.gains.kp, GAIN_DIGITS);
    pid.gains.ki = round_sig(pid.gains.ki, GAIN_DIGITS);
    pid.gains.kd = round_sig(pid.gains.kd, GAIN_DIGITS);
    let at = at_the_motor(problem, pid, target)?;
    Ok(Some((design, pid, at)))
}

/// The loop `pid` at the motor for `problem`'s step, checked against `target`.
///
/// Errors: those of [`design::actuated_position_step`] and of the step's metrics.
pub fn at_the_motor(
    problem: &MotorProblem<'_>,
    pid: PidConfig,
    target: &DesignTarget,
) -> Result<AtTheMotor, DesignError> {
    let sp = problem.setpoint_deg;
    let duration_s = horizon_s(target);
    let (t, y) = design::actuated_position_step(
        problem.plant,
        pid,
        problem.battery_v,
        problem.ts_s,
        sp,
        duration_s,
    )?;
    let step = metrics::step_metrics(&t, &y, 0.0, 0.0, sp, BAND)?;
    let dip_deg = design::dip_pct(&y, sp) * sp.abs() / 100.0;
    Ok(AtTheMotor {
        setpoint_deg: sp,
        duration_s,
        step,
        dip_deg,
        meets: holds(&step, dip_deg, target, time_margin_s(problem.ts_s)),
    })
}

/// The step must be at least the encoder's 1° and, on a plant with a finite DC gain,
/// within the angle 100 % PWM holds (`|K|·battery`).
fn check_step(problem: &MotorProblem<'_>) -> Result<(), DesignError> {
    let sp = problem.setpoint_deg;
    if !(sp.is_finite() && sp.abs() >= 1.0) {
        return Err(DesignError::BadTarget {
            field: "step (--setpoint, deg)",
            value: sp,
            requirement: "finite and at least the encoder's 1° in size",
        });
    }
    let dc = problem.plant.dc_gain();
    if !(problem.battery_v.is_finite() && problem.battery_v > 0.0) {
        return Err(DesignError::BadBattery(problem.battery_v));
    }
    let reach_deg = (dc * problem.battery_v).abs().to_degrees();
    if dc.is_finite() && reach_deg < sp.abs() {
        return Err(DesignError::StepBeyondFullPower {
            setpoint_deg: sp,
            reach_deg,
        });
    }
    Ok(())
}

/// The margin a step at the motor keeps below each time limit: half a sample period. A
/// brick's samples are timed by the clock, a few ms off the schedule, so a rise that
/// meets its limit only on the sample grid (10 samples for 0.2 s) would fail `run
/// validate` on a brick by microseconds.
pub fn time_margin_s(ts_s: f64) -> f64 {
    ts_s / 2.0
}

/// Whether a step at the motor (`step`, falling `dip_deg` below an angle it reached)
/// meets `target`: rise and settling (a 2 % band) within their limits less `margin_s`
/// ([`time_margin_s`]), overshoot within its limit, no dip of a whole degree when it
/// asks for no overshoot, and settled in the band by the end of the step whether or not
/// a settling limit is asked: a gentle loop whose whole-percent PWM stalls the motor
/// short of the set-point (18° of a 20° step at 2 s, 0 %) holds no spec.
pub fn holds(step: &StepMetrics, dip_deg: f64, target: &DesignTarget, margin_s: f64) -> bool {
    let spec = DesignSpec {
        max_overshoot_pct: Some(target.max_overshoot_pct),
        max_settling_time_s: target.max_settling_time_s.map(|s| s - margin_s),
        max_rise_time_s: Some(target.max_rise_time_s - margin_s),
    };
    spec.passes(step)
        && step.settling_time_s.is_some()
        && (target.max_overshoot_pct > 0.0 || dip_deg < 0.5)
}

/// The fastest design at the motor so far: its rise and settling there (ms, the
/// ranking), the spec it meets there, the linear target it was shaped to, and the
/// attempt.
type Best = ((u64, u64), DesignTarget, DesignTarget, Attempt);

/// `x` s in whole ms, rounded up (a sampled time is a difference of sample times:
/// 0.46 may be 0.46000000000000002).
fn ceil_ms(x_s: f64) -> u64 {
    ((x_s * 1000.0) - 1e-6).ceil().max(1.0) as u64
}

/// The spec a step at the motor meets, from `target`: each of its rise and settling
/// limits, or when the step is slower, its own time plus `margin_s` rounded up to the
/// ms; `None` when a settling limit is asked and the step never settles.
fn spec_held(step: &StepMetrics, target: &DesignTarget, margin_s: f64) -> Option<DesignTarget> {
    let relax = |limit_s: f64, got_s: f64| {
        if got_s + margin_s <= limit_s + 1e-9 {
            limit_s
        } else {
            ceil_ms(got_s + margin_s) as f64 / 1000.0
        }
    };
    let settling = match target.max_settling_time_s {
        None => None,
        Some(s) => Some(relax(s, step.settling_time_s?)),
    };
    Some(DesignTarget {
        max_rise_time_s: relax(target.max_rise_time_s, step.rise_time_s?),
        max_settling_time_s: settling,
        ..*target
    })
}

/// Keep `a` (designed to `linear`) in `best` if it meets at the motor the spec it holds
/// ([`spec_held`]: overshoot and dip as asked, rise and settling as asked or as slow as
/// it is), and that spec is faster than the best's (rise first, then settling).
fn consider(
    best: &mut Option<Best>,
    (target, margin_s): (&DesignTarget, f64),
    linear: DesignTarget,
    a: Option<Attempt>,
) {
    let Some(a) = a else { return };
    let Some(held) = spec_held(&a.2.step, target, margin_s) else {
        return;
    };
    let rank = (
        ceil_ms(held.max_rise_time_s),
        held.max_settling_time_s.map_or(0, ceil_ms),
    );
    if holds(&a.2.step, a.2.dip_deg, &held, margin_s) && best.as_ref().is_none_or(|b| rank < b.0) {
        *best = Some((rank, held, linear, a));
    }
}

/// Why a spec whose rise is `asked_rise_s` is out of reach: full power rises the step more
/// slowly (or never), no linear design met it, or else the actuator.
fn why_out_of_reach(
    full_power_rise_s: Option<f64>,
    asked_rise_s: f64,
    linear_met: bool,
) -> OutOfReach {
    match full_power_rise_s {
        Some(f) if f <= asked_rise_s => {
            if linear_met {
                OutOfReach::Actuator
            } else {
                OutOfReach::NoLinearDesign
            }
        }
        _ => OutOfReach::FullPower,
    }
}

/// The scan of [`design_for_motor`]: each linear rise target is this much above the last.
const SCAN_FACTOR: f64 = 1.05;

/// Design a PID to `target` for the motor as it is. Linear designs
/// ([`design::design_pid_with`] on the ZOH model at `ts_s`) are made for the rise asked
/// and for rises `×1.05` above it (a settling limit scaled with each), each checked on
/// the step of `setpoint_deg` with the actuator as it is. Each holds at the motor the
/// spec of [`spec_held`]: the overshoot asked (and no dip when that is 0), with the rise
/// and settling asked or, where it is slower, its own rounded up to the ms. The design
/// holding the fastest such spec is kept (rise first, then settling). The scan stops once
/// the linear target passes the best rise found, or at 60 s. When the spec kept is not
/// the one asked, the spec is out of reach for that step ([`OutOfReach`] says why) and
/// the design names what it holds instead.
///
/// When the spec is one full power can meet but the design for it is too gentle for the
/// actuator (a slow rise asked: the whole-percent PWM stalls it), faster linear targets
/// (×0.8) are tried first, down to two samples.
///
/// Errors: those of [`design::design_pid_with`] for the spec asked (a bad target, a rise
/// below two samples), [`DesignError::BadBattery`], [`DesignError::BadTarget`] for a step
/// under 1°, [`DesignError::StepBeyondFullPower`], and
/// [`DesignError::NoFeasibleDesign`] when no design up to 60 s meets it at the motor.
pub fn design_for_motor(
    problem: &MotorProblem<'_>,
    target: &DesignTarget,
    options: &DesignOptions,
) -> Result<MotorDesign, DesignError> {
    check_step(problem)?;
    let full_power_rise_s =
        design::full_power_rise_s(problem.plant, problem.battery_v, problem.setpoint_deg)?;
    if full_power_rise_s.is_none() {
        return Err(DesignError::NoFeasibleDesign {
            spec: format!("a {}° step", problem.setpoint_deg),
            tried_up_to_s: 60.0,
        });
    }
    let margin_s = time_margin_s(problem.ts_s);
    let first = attempt(problem, target, options)?;
    let linear_met = first.is_some();
    let asked_at_the_motor = first.as_ref().map(|(.., at)| *at);
    let mut best: Option<Best> = None;
    consider(&mut best, (target, margin_s), *target, first);
    // A spec full power can meet, missed by its gentlest design (a slow rise asked: gains
    // so small that whole-percent PWM stalls the motor short of the set-point): faster
    // linear targets, ×0.8, down to two samples, until one holds it.
    let reachable = full_power_rise_s.is_some_and(|f| f <= target.max_rise_time_s);
    let mut faster_s = target.max_rise_time_s;
    while best.is_none() && reachable {
        faster_s *= 0.8;
        if faster_s < 2.0 * problem.ts_s {
            break;
        }
        let linear = with_rise(target, faster_s);
        consider(
            &mut best,
            (target, margin_s),
            linear,
            attempt(problem, &linear, options)?,
        );
    }
    let mut rise_s = target.max_rise_time_s;
    loop {
        rise_s *= SCAN_FACTOR;
        let past_best = best.as_ref().is_some_and(|b| rise_s > b.1.max_rise_time_s);
        if past_best || rise_s > 60.0 {
            break;
        }
        let linear = with_rise(target, rise_s);
        consider(
            &mut best,
            (target, margin_s),
            linear,
            attempt(problem, &linear, options)?,
        );
    }
    let Some((_, designed_for, linear_target, (design, pid, mut at))) = best else {
        let settling = target.max_settling_time_s.map_or(String::new(), |s| {
            format!(" and settling ≤ {s} s (scaled with the rise)")
        });
        return Err(DesignError::NoFeasibleDesign {
            spec: format!(
                "overshoot ≤ {} %{settling} at a {}° step",
                target.max_overshoot_pct, problem.setpoint_deg
            ),
            tried_up_to_s: (rise_s * 1000.0).round() / 1000.0,
        });
    };
    at.meets = true;
    let out_of_reach = (designed_for != *target)
        .then(|| why_out_of_reach(full_power_rise_s, target.max_rise_time_s, linear_met));
    Ok(MotorDesign {
        asked: *target,
        designed_for,
        linear_target,
        out_of_reach,
        full_power_rise_s,
        design,
        pid,
        at_the_motor: at,
        asked_at_the_motor: out_of_reach.and(asked_at_the_motor),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::sim::PAPER_BATTERY_V;

    /// Paper 000's model (6), rad/V.
    fn model_6() -> Tf {
        let (num, den) = crate::control::ident::PAPER_MODEL;
        Tf::new(num, den).expect("model (6)")
    }

    fn problem(plant: &Tf, setpoint_deg: f64) -> MotorProblem<'_> {
        MotorProblem {
            plant,
            ts_s: 0.02,
            battery_v: PAPER_BATTERY_V,
            setpoint_deg,
        }
    }

    fn target(rise_s: f64, overshoot_pct: f64) -> DesignTarget {
        DesignTarget {
            max_rise_time_s: rise_s,
            max_overshoot_pct: overshoot_pct,
            max_settling_time_s: None,
        }
    }

    fn metrics(rise_s: Option<f64>, settling_s: Option<f64>, overshoot_pct: f64) -> StepMetrics {
        StepMetrics {
            rise_time_s: rise_s,
            settling_time_s: settling_s,
            overshoot_pct,
            peak_deg: 100.0,
            peak_time_s: 0.5,
            steady_state_error_deg: 0.0,
        }
    }

    /// 100°, rise 0.2 s and 1 %: held as asked. The design for 0.2 s rises in exactly
    /// 0.2 s at the motor, short of the half-sample margin, so the faster linear target
    /// 0.16 s (×0.8) is the one kept. Gains and times: our own output, pinned to catch
    /// change (the README's lab 4 example; `run validate` measures the same 0.160 s).
    #[test]
    fn at_100_deg_the_spec_asked_holds() {
        let g = model_6();
        let md = design_for_motor(
            &problem(&g, 100.0),
            &target(0.2, 1.0),
            &DesignOptions::default(),
        )
        .expect("a design");
        assert_eq!(md.out_of_reach, None);
        assert_eq!(md.designed_for, target(0.2, 1.0));
        assert_eq!(md.asked, target(0.2, 1.0));
        assert!((md.linear_target.max_rise_time_s - 0.16).abs() < 1e-12);
        assert_eq!(
            (md.pid.gains.kp, md.pid.gains.ki, md.pid.gains.kd),
            (1.08264, 0.0, 0.0310422)
        );
        let at = md.at_the_motor;
        assert!(at.meets);
        assert_eq!(
            (at.setpoint_deg, at.duration_s, at.dip_deg),
            (100.0, 5.0, 0.0)
        );
        assert!((at.step.rise_time_s.expect("rises") - 0.16).abs() < 1e-9);
        assert!((at.step.settling_time_s.expect("settles") - 0.36).abs() < 1e-9);
        assert_eq!(at.step.overshoot_pct, 0.0);
        assert!((md.full_power_rise_s.expect("full power rises it") - 0.1).abs() < 1e-9);
        assert!(md.asked_at_the_motor.is_none());
    }

    /// 20°, rise 0.1 s and 0 %: the linear design meets it, but at the motor its rise is
    /// 0.1 s exactly, within no margin, and none faster holds without a dip or an
    /// overshoot: the actuator puts it out of reach, and 0.11 s is held instead.
    #[test]
    fn at_20_deg_a_tenth_of_a_second_is_beyond_the_actuator() {
        let g = model_6();
        let md = design_for_motor(
            &problem(&g, 20.0),
            &target(0.1, 0.0),
            &DesignOptions::default(),
        )
        .expect("a design");
        assert_eq!(md.out_of_reach, Some(OutOfReach::Actuator));
        assert_eq!(md.designed_for, target(0.11, 0.0));
        assert_eq!(md.linear_target, target(0.1, 0.0));
        assert_eq!((md.pid.gains.kp, md.pid.gains.kd), (1.62191, 0.0453885));
        let asked = md
            .asked_at_the_motor
            .expect("the asked design at the motor");
        assert!(!asked.meets);
        assert!(md.at_the_motor.meets);
        assert!((md.at_the_motor.step.rise_time_s.expect("rises") - 0.1).abs() < 1e-9);
        assert!((md.full_power_rise_s.expect("full power") - 0.034).abs() < 1e-9);
    }

    /// 20°, rise 0.05 s and 0 %: full power could (0.034 s), but no linear design meets
    /// it, nor any faster target down to two samples (0.04 s; the scan stops before a
    /// rise the sampled loop cannot have); the scan upwards holds 0.11 s.
    #[test]
    fn at_20_deg_no_linear_design_meets_a_twentieth_of_a_second() {
        let g = model_6();
        let md = design_for_motor(
            &problem(&g, 20.0),
            &target(0.05, 0.0),
            &DesignOptions::default(),
        )
        .expect("a design");
        assert_eq!(md.out_of_reach, Some(OutOfReach::NoLinearDesign));
        assert_eq!(md.designed_for, target(0.11, 0.0));
        assert!(md.asked_at_the_motor.is_none());
    }

    /// 20°, rise 2 s and 0 %: the gentlest design stalls 2° short of the set-point on
    /// whole-percent PWM (Kp·2° < 0.5 %): it holds nothing, so faster linear targets
    /// (×0.8) are tried until one settles on 20°.
    #[test]
    fn a_slow_spec_is_held_by_a_design_that_reaches_the_set_point() {
        let g = model_6();
        let md = design_for_motor(
            &problem(&g, 20.0),
            &target(2.0, 0.0),
            &DesignOptions::default(),
        )
        .expect("a design");
        assert_eq!(md.out_of_reach, None);
        assert!((md.linear_target.max_rise_time_s - 2.0 * 0.8f64.powi(6)).abs() < 1e-12);
        let at = md.at_the_motor;
        assert_eq!(at.step.steady_state_error_deg, 0.0);
        assert_eq!(at.step.peak_deg, 20.0);
        assert!(at.step.settling_time_s.is_some());
        assert!((at.duration_s - 10.0 * md.linear_target.max_rise_time_s).abs() < 1e-9);
        // The gentlest one, checked the same way, does not hold.
        let first = at_the_motor(
            &problem(&g, 20.0),
            {
                let d = design::design_pid_with(
                    &g.c2d_zoh(0.02).expect("zoh"),
                    &target(2.0, 0.0),
                    &DesignOptions::default(),
                )
                .expect("linear design");
                d.pid_config(PAPER_BATTERY_V).expect("gains")
            },
            &target(2.0, 0.0),
        )
        .expect("simulated");
        assert!(!first.meets);
        assert!(first.step.steady_state_error_deg >= 1.0, "{:?}", first.step);
    }

    /// Out of reach: beyond full power first (slower than asked, or never), then no
    /// linear design, then the actuator. Full power exactly at the limit can meet it.
    #[test]
    fn why_a_spec_is_out_of_reach() {
        assert_eq!(
            why_out_of_reach(Some(0.437), 0.2, true),
            OutOfReach::FullPower
        );
        assert_eq!(
            why_out_of_reach(Some(0.437), 0.2, false),
            OutOfReach::FullPower
        );
        assert_eq!(why_out_of_reach(None, 0.2, true), OutOfReach::FullPower);
        assert_eq!(why_out_of_reach(Some(0.2), 0.2, true), OutOfReach::Actuator);
        assert_eq!(
            why_out_of_reach(Some(0.034), 0.1, true),
            OutOfReach::Actuator
        );
        assert_eq!(
            why_out_of_reach(Some(0.034), 0.05, false),
            OutOfReach::NoLinearDesign
        );
    }

    /// 500°, rise 0.2 s and 1 %: 100 % PWM needs 0.437 s, so the scan (×1.05 from 0.2 s)
    /// keeps the fastest design that holds at the motor: rise 0.48 s, held as ≤ 0.49 s.
    /// Our own output, pinned to catch change (`run validate` measures 0.480 s).
    #[test]
    fn at_500_deg_full_power_is_too_slow_and_the_scan_finds_0_49_s() {
        let g = model_6();
        let md = design_for_motor(
            &problem(&g, 500.0),
            &target(0.2, 1.0),
            &DesignOptions::default(),
        )
        .expect("a design");
        assert_eq!(md.out_of_reach, Some(OutOfReach::FullPower));
        assert!((md.full_power_rise_s.expect("full power") - 0.437).abs() < 1e-9);
        assert_eq!(md.designed_for, target(0.49, 1.0));
        assert!((md.linear_target.max_rise_time_s - 0.2 * 1.05f64.powi(6)).abs() < 1e-9);
        assert_eq!((md.pid.gains.kp, md.pid.gains.kd), (0.951166, 0.0485181));
        assert!((md.at_the_motor.step.rise_time_s.expect("rises") - 0.48).abs() < 1e-9);
        let asked = md
            .asked_at_the_motor
            .expect("the asked design at the motor");
        assert!(!asked.meets);
    }

    /// The fastest spec held is kept: by rise, then settling, in whole ms; a tie keeps
    /// the first.
    #[test]
    fn the_fastest_design_at_the_motor_is_kept() {
        let g = model_6();
        let p = problem(&g, 100.0);
        let t = target(0.2, 1.0);
        let (design, pid, at) = attempt(&p, &target(0.3, 1.0), &DesignOptions::default())
            .expect("ok")
            .expect("met");
        let with = |rise_s: f64| {
            let mut at = at;
            at.step = metrics(Some(rise_s), Some(rise_s + 0.1), 0.0);
            Some((design.clone(), pid, at))
        };
        let mut best = None;
        consider(&mut best, (&t, 0.01), target(0.3, 1.0), with(0.3));
        let rank = |b: &Option<Best>| b.as_ref().map(|b| (b.0, b.1.max_rise_time_s));
        assert_eq!(rank(&best), Some(((310, 0), 0.31)));
        consider(&mut best, (&t, 0.01), target(0.25, 1.0), with(0.25));
        assert_eq!(rank(&best), Some(((260, 0), 0.26)));
        consider(&mut best, (&t, 0.01), target(0.4, 1.0), with(0.4));
        assert_eq!(rank(&best), Some(((260, 0), 0.26)));
        // The same rise again: the first is kept (its linear target).
        consider(&mut best, (&t, 0.01), target(0.27, 1.0), with(0.25));
        assert_eq!(best.as_ref().map(|b| b.2), Some(target(0.25, 1.0)));
        // One that does not settle holds nothing.
        let mut none = None;
        let mut at2 = at;
        at2.step = metrics(Some(0.1), None, 0.0);
        consider(&mut none, (&t, 0.01), t, Some((design.clone(), pid, at2)));
        assert!(none.is_none());
    }

    /// An overshooting loop falls back from its peak: the dip is that fall in degrees,
    /// worked out here from the same simulated step.
    #[test]
    fn the_dip_at_the_motor_is_the_fall_from_the_peak_in_degrees() {
        let g = model_6();
        let pid = PidConfig::new(crate::control::pid::PidGains {
            kp: 4.0,
            ki: 0.0,
            kd: 0.01,
        });
        let at = at_the_motor(&problem(&g, 100.0), pid, &target(0.2, 50.0)).expect("simulated");
        let (_, y) = design::actuated_position_step(&g, pid, PAPER_BATTERY_V, 0.02, 100.0, 5.0)
            .expect("step");
        let mut high = f64::NEG_INFINITY;
        let mut fall: f64 = 0.0;
        for &v in &y {
            high = high.max(v);
            fall = fall.max(high - v);
        }
        assert!(fall > 5.0, "an overshooting loop: {fall}");
        assert!((at.dip_deg - fall).abs() < 1e-9, "{} vs {fall}", at.dip_deg);
        assert!(at.step.overshoot_pct > 5.0);
    }

    /// A step under the encoder's 1°, a battery that is none, a step beyond what full
    /// power holds on a plant with a DC gain (1 rad/V · 8.28 V = 474.4°), either sign.
    #[test]
    fn steps_no_motor_can_make_are_refused() {
        let g = model_6();
        for sp in [0.5, -0.99, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(
                    check_step(&problem(&g, sp)),
                    Err(DesignError::BadTarget { .. })
                ),
                "{sp}"
            );
        }
        assert_eq!(check_step(&problem(&g, 1.0)).ok(), Some(()));
        assert_eq!(check_step(&problem(&g, -1.0)).ok(), Some(()));
        let flat = MotorProblem {
            battery_v: 0.0,
            ..problem(&g, 100.0)
        };
        assert!(matches!(check_step(&flat), Err(DesignError::BadBattery(v)) if v == 0.0));
        let lag = Tf::new([1.0], [1.0, 1.0]).expect("1/(s+1)");
        assert_eq!(check_step(&problem(&lag, 474.0)).ok(), Some(()));
        // Exactly the reach is within it.
        let reach = (1.0f64 * PAPER_BATTERY_V).to_degrees();
        assert_eq!(check_step(&problem(&lag, reach)).ok(), Some(()));
        assert_eq!(check_step(&problem(&lag, -474.0)).ok(), Some(()));
        for sp in [475.0, -475.0] {
            let Err(DesignError::StepBeyondFullPower {
                setpoint_deg,
                reach_deg,
            }) = check_step(&problem(&lag, sp))
            else {
                panic!("{sp}° was let through")
            };
            assert_eq!(setpoint_deg, sp);
            assert!(
                (reach_deg - 8.28f64.to_degrees()).abs() < 1e-9,
                "{reach_deg}"
            );
        }
        // An integrator reaches any angle.
        assert_eq!(check_step(&problem(&g, 1e5)).ok(), Some(()));
    }

    /// The step is simulated for 5 s, ten rises, or two settling limits, the longest.
    #[test]
    fn the_horizon_is_the_longest_of_three() {
        assert_eq!(horizon_s(&target(0.2, 1.0)), 5.0);
        assert_eq!(horizon_s(&target(0.8, 1.0)), 8.0);
        let t = DesignTarget {
            max_settling_time_s: Some(6.0),
            ..target(0.8, 1.0)
        };
        assert_eq!(horizon_s(&t), 12.0);
    }

    /// Whole ms rounded up, a float's last bit forgiven, never 0.
    #[test]
    fn times_are_ranked_in_whole_ms_up() {
        assert_eq!(ceil_ms(f64::from_bits(0.46f64.to_bits() + 1)), 460);
        assert_eq!(ceil_ms(0.4601), 461);
        assert_eq!(ceil_ms(0.46), 460);
        assert_eq!(ceil_ms(0.0), 1);
    }

    /// What holds: within each limit less the margin, settled by the end, and no dip of
    /// half a degree or more when no overshoot is asked.
    #[test]
    fn holds_needs_every_limit_a_settled_step_and_no_dip() {
        let m = 0.01;
        let t = target(0.2, 0.0);
        assert!(holds(&metrics(Some(0.18), Some(0.3), 0.0), 0.0, &t, m));
        assert!(holds(&metrics(Some(0.19), Some(0.3), 0.0), 0.49, &t, m));
        assert!(!holds(&metrics(Some(0.18), Some(0.3), 0.0), 0.5, &t, m));
        assert!(!holds(&metrics(Some(0.18), None, 0.0), 0.0, &t, m));
        assert!(!holds(&metrics(None, Some(0.3), 0.0), 0.0, &t, m));
        assert!(!holds(&metrics(Some(0.18), Some(0.3), 0.1), 0.0, &t, m));
        // With overshoot allowed, a dip is the overshoot's own business.
        let t = target(0.2, 5.0);
        assert!(holds(&metrics(Some(0.18), Some(0.3), 4.0), 3.0, &t, m));
        assert!(!holds(&metrics(Some(0.18), Some(0.3), 5.5), 0.0, &t, m));
        // A settling limit, less the margin.
        let t = DesignTarget {
            max_settling_time_s: Some(0.4),
            ..target(0.2, 5.0)
        };
        assert!(holds(&metrics(Some(0.18), Some(0.38), 0.0), 0.0, &t, m));
        assert!(!holds(&metrics(Some(0.18), Some(0.395), 0.0), 0.0, &t, m));
    }

    /// The spec a step holds: the limits it meets with the margin, its own times plus the
    /// margin to the ms up where it is slower; none when a settling limit is asked of a
    /// step that never settles.
    #[test]
    fn the_spec_held_relaxes_each_limit_the_step_misses() {
        let m = 0.01;
        let t = DesignTarget {
            max_settling_time_s: Some(0.5),
            ..target(0.2, 1.0)
        };
        assert_eq!(
            spec_held(&metrics(Some(0.19), Some(0.49), 0.0), &t, m),
            Some(t)
        );
        let held = spec_held(&metrics(Some(0.3), Some(0.7), 0.0), &t, m).expect("settles");
        assert_eq!(held.max_rise_time_s, 0.31);
        assert_eq!(held.max_settling_time_s, Some(0.71));
        assert_eq!(held.max_overshoot_pct, 1.0);
        assert_eq!(spec_held(&metrics(Some(0.3), None, 0.0), &t, m), None);
        assert_eq!(spec_held(&metrics(None, Some(0.4), 0.0), &t, m), None);
        // No settling limit asked: none held, whether or not it settles.
        let held = spec_held(&metrics(Some(0.3), None, 0.0), &target(0.2, 1.0), m).expect("a rise");
        assert_eq!(held.max_settling_time_s, None);
    }

    #[test]
    fn round_sig_keeps_six_digits() {
        assert_eq!(round_sig(1.140_172_9, 6), 1.140_17);
        assert_eq!(round_sig(0.050_253_77, 6), 0.050_253_8);
        assert_eq!(round_sig(123_456.78, 6), 123_457.0);
        assert_eq!(round_sig(0.0, 6), 0.0);
        assert_eq!(round_sig(-2.5e-7, 2), -2.5e-7);
    }

    #[test]
    fn with_rise_scales_the_settling_limit() {
        let t = DesignTarget {
            max_rise_time_s: 0.2,
            max_overshoot_pct: 1.0,
            max_settling_time_s: Some(0.5),
        };
        let r = with_rise(&t, 0.4);
        assert_eq!(r.max_rise_time_s, 0.4);
        assert_eq!(r.max_overshoot_pct, 1.0);
        assert!((r.max_settling_time_s.expect("kept") - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_time_limit_is_held_with_half_a_sample_to_spare() {
        let step = |rise_s: f64| StepMetrics {
            rise_time_s: Some(rise_s),
            settling_time_s: Some(0.4),
            overshoot_pct: 0.0,
            peak_deg: 100.0,
            peak_time_s: 0.5,
            steady_state_error_deg: 0.0,
        };
        let t = DesignTarget {
            max_rise_time_s: 0.2,
            max_overshoot_pct: 1.0,
            max_settling_time_s: None,
        };
        let m = time_margin_s(0.02);
        assert_eq!(m, 0.01);
        // On the sample grid exactly at the limit: a brick's clock can take it over.
        assert!(!holds(&step(0.2), 0.0, &t, m));
        assert!(holds(&step(0.18), 0.0, &t, m));
        // The spec such a step holds is its rise plus the margin, to the ms up.
        let held = spec_held(&step(0.48), &t, m).expect("settles");
        assert_eq!(held.max_rise_time_s, 0.49);
        assert!(holds(&step(0.48), 0.0, &held, m));
        assert_eq!(spec_held(&step(0.18), &t, m).expect("settles"), t);
    }
}
