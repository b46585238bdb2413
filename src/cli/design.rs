//! `nxtscope design`: lab 4's model-based PID design to a spec, checked at the motor for
//! the step it must make ([`motor_design::design_for_motor`]), with the command that
//! validates it.

use std::io::Write;

use serde_json::json;

use super::offline::{check_battery, emit};
use super::{CliError, DesignSpecArgs, ModelArgs};
use crate::control::design::DesignTarget;
use crate::control::lti::Tf;
use crate::control::motor_design::{self, MotorDesign, MotorProblem, OutOfReach};
use crate::control::pid::{DerivativeOn, PidConfig};
use crate::experiment::fmt_opt;

/// `nxtscope design --num … --den … --ts … --rise … --overshoot … --setpoint …`.
pub(super) fn design(
    model: &ModelArgs,
    spec: &DesignSpecArgs,
    battery_v: f64,
    json: bool,
    out: &mut dyn Write,
) -> Result<(), CliError> {
    check_battery(battery_v)?;
    let plant = Tf::new(model.num.clone(), model.den.clone())?;
    let target = DesignTarget {
        max_rise_time_s: spec.rise,
        max_overshoot_pct: spec.overshoot,
        max_settling_time_s: spec.settling,
    };
    let problem = MotorProblem {
        plant: &plant,
        ts_s: model.ts,
        battery_v,
        setpoint_deg: spec.setpoint,
    };
    let options = crate::control::design::DesignOptions::default();
    let md = motor_design::design_for_motor(&problem, &target, &options)?;
    if json {
        return emit(out, &design_json(model, &plant, battery_v, &md)?);
    }
    write_design(out, model, battery_v, &md)
}

/// `run validate` with the designed loop and the spec it was designed for, as typed.
pub fn validate_command(md: &MotorDesign) -> String {
    let p = &md.pid;
    let mut cmd = format!(
        "nxtscope run validate --kp {} --ki {} --kd {}",
        p.gains.kp, p.gains.ki, p.gains.kd
    );
    if p.derivative_on == DerivativeOn::Measurement {
        cmd.push_str(" --d-on-measurement");
    }
    if p.derivative_filter_s != 0.0 {
        cmd.push_str(&format!(" --d-filter {}", p.derivative_filter_s));
    }
    if p.setpoint_weight != 1.0 {
        cmd.push_str(&format!(" --sp-weight {}", p.setpoint_weight));
    }
    let t = &md.designed_for;
    cmd.push_str(&format!(
        " --setpoint {} --max-rise {} --max-overshoot {}",
        md.at_the_motor.setpoint_deg, t.max_rise_time_s, t.max_overshoot_pct
    ));
    if let Some(s) = t.max_settling_time_s {
        cmd.push_str(&format!(" --max-settling {s}"));
    }
    // `run validate` runs 10 s unless told; the step was checked over this long.
    if md.at_the_motor.duration_s > 10.0 {
        cmd.push_str(&format!(" --duration {}", md.at_the_motor.duration_s));
    }
    cmd
}

fn design_json(
    model: &ModelArgs,
    plant: &Tf,
    battery_v: f64,
    md: &MotorDesign,
) -> Result<serde_json::Value, CliError> {
    let d = &md.design;
    let discrete = plant.c2d_zoh(model.ts)?;
    let g = md.pid.gains;
    Ok(json!({
        "asked": md.asked,
        "designed_for": md.designed_for,
        "linear_target": md.linear_target,
        "out_of_reach": md.out_of_reach,
        "at_the_motor": {
            "setpoint_deg": md.at_the_motor.setpoint_deg,
            "duration_s": md.at_the_motor.duration_s,
            "full_power_rise_s": md.full_power_rise_s,
            "predicted": md.at_the_motor.step,
            "dip_deg": md.at_the_motor.dip_deg,
            "meets": md.at_the_motor.meets,
        },
        "kp": g.kp,
        "ki": g.ki,
        "kd": g.kd,
        "units": "kp %/deg, ki %/(deg s), kd % s/deg",
        "structure": {
            "derivative_on": md.pid.derivative_on,
            "derivative_filter_s": md.pid.derivative_filter_s,
            "setpoint_weight": md.pid.setpoint_weight,
        },
        "gains_model_units": d.gains_model_units,
        "battery_v": battery_v,
        "controller": { "num": d.controller.num(), "den": d.controller.den(), "ts_s": model.ts },
        "reference": { "num": d.reference.num(), "den": d.reference.den(), "ts_s": model.ts },
        "plant": { "num": discrete.num(), "den": discrete.den(), "ts_s": model.ts },
        "predicted": d.predicted,
        "predicted_dip_pct": d.predicted_dip_pct,
        "margins": d.margins,
        "crossover_rad_s": d.crossover_rad_s,
        "target_phase_margin_deg": d.target_phase_margin_deg,
        "method": d.method,
        "validate": validate_command(md),
    }))
}

/// A spec in words: "rise <= 0.2 s, overshoot <= 1 %[, settling <= … s]".
fn spec_text(t: &DesignTarget) -> String {
    let mut s = format!(
        "rise <= {} s, overshoot <= {} %",
        t.max_rise_time_s, t.max_overshoot_pct
    );
    if let Some(st) = t.max_settling_time_s {
        s.push_str(&format!(", settling <= {st} s"));
    }
    s
}

/// Whether the spec holds at the step, and if not why and what was designed instead.
fn verdict_text(md: &MotorDesign, battery_v: f64) -> String {
    let sp = md.at_the_motor.setpoint_deg;
    let full = md.full_power_rise_s.map_or_else(
        || format!("100 % PWM at {battery_v} V never takes a {sp}° step to 90 %"),
        |r| format!("100 % PWM at {battery_v} V rises a {sp}° step in {r:.3} s at best"),
    );
    let asked = spec_text(&md.asked);
    let why = match md.out_of_reach {
        None => return format!("  the spec holds at a {sp}° step ({full})"),
        Some(OutOfReach::FullPower) => {
            format!("{full}, so no controller within ±100 % meets it")
        }
        Some(OutOfReach::NoLinearDesign) => {
            "no PID of the search meets it even on the linear model".to_string()
        }
        Some(OutOfReach::Actuator) => format!(
            "with the PWM within ±100 % in whole percent and the 1° encoder its design \
             rises in {} s, and none slower meets it ({full})",
            fmt_opt(md.asked_at_the_motor.and_then(|a| a.step.rise_time_s), 3)
        ),
    };
    format!(
        "  {asked} is out of reach at a {sp}° step: {why}; designed instead for {} (the \
         fastest rise, to the ms, that a design holds there)",
        spec_text(&md.designed_for)
    )
}

/// The loop's structure in one line, with its discrete-time form.
fn structure_text(p: &PidConfig) -> String {
    let d = match p.derivative_on {
        DerivativeOn::Measurement => "− Kd·dθ/dt (derivative on the angle: no kick)",
        DerivativeOn::Error => "+ Kd·de/dt (derivative on the error)",
    };
    format!(
        "  structure: u = Kp·(b·r − θ) + Ki·∫(r − θ)dt {d}, b = {}, Tf = {} s, u within ±100 %",
        p.setpoint_weight, p.derivative_filter_s
    )
}

/// `design`'s table: the verdict at the motor, the gains in the loop's and the model's
/// units, the structure, the predicted steps, the margins, and the command that
/// validates the design.
fn write_design(
    out: &mut dyn Write,
    model: &ModelArgs,
    battery_v: f64,
    md: &MotorDesign,
) -> Result<(), CliError> {
    let (d, g) = (&md.design, md.pid.gains);
    let gm = d.gains_model_units;
    writeln!(
        out,
        "PID for the ZOH model at Ts = {} s, spec {}, for a {}° step",
        model.ts,
        spec_text(&md.asked),
        md.at_the_motor.setpoint_deg
    )?;
    writeln!(out, "{}", verdict_text(md, battery_v))?;
    writeln!(
        out,
        "  Kp = {} %/deg, Ki = {} %/(deg s), Kd = {} % s/deg   (at {battery_v} V)",
        g.kp, g.ki, g.kd
    )?;
    writeln!(
        out,
        "     = {:.4} V/rad, {:.4} V/(rad s), {:.5} V s/rad",
        gm.kp, gm.ki, gm.kd
    )?;
    writeln!(out, "{}", structure_text(&md.pid))?;
    let (p, m) = (&d.predicted, &d.margins);
    // What the JSON would say: a value that is not finite is null there, "-" here.
    let f = |x: Option<f64>, p: usize| fmt_opt(x.filter(|x| x.is_finite()), p);
    let dips = |dip: f64, unit: &str| {
        if dip > 0.0 {
            format!("dips by {dip:.2} {unit}")
        } else {
            "never dips".to_string()
        }
    };
    writeln!(
        out,
        "  linear model, unit step: rise {} s, overshoot {} %, settling {} s, {}",
        f(Some(p.rise_time_s), 3),
        f(Some(p.overshoot_pct), 2),
        f(p.settling_time_s, 3),
        dips(
            if d.predicted_dip_pct > 1e-6 {
                d.predicted_dip_pct
            } else {
                0.0
            },
            "%"
        )
    )?;
    let a = &md.at_the_motor;
    writeln!(
        out,
        "  at the motor ({}° step, PWM within ±100 % in whole percent, 1° encoder): rise {} \
         s, overshoot {} %, settling {} s, {}; {} {}",
        a.setpoint_deg,
        f(a.step.rise_time_s, 3),
        f(Some(a.step.overshoot_pct), 2),
        f(a.step.settling_time_s, 3),
        dips(a.dip_deg, "deg"),
        if a.meets { "meets" } else { "misses" },
        spec_text(&md.designed_for)
    )?;
    writeln!(
        out,
        "  margins: GM {} ({} dB) at {} rad/s, PM {} deg at {} rad/s, delay margin {} ms",
        f(m.gain_margin, 3),
        f(m.gain_margin.map(|g| 20.0 * g.log10()), 2),
        f(m.phase_crossover_rad_s, 3),
        f(m.phase_margin_deg, 2),
        f(m.gain_crossover_rad_s, 3),
        f(m.delay_margin_s.map(|d| d * 1e3), 1)
    )?;
    writeln!(out, "  method: {}", d.method)?;
    writeln!(out, "  validate on the motor: {}", validate_command(md))?;
    Ok(())
}
