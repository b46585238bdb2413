//! Each lab's steps, from the papers (`/seeds`), ticked from the App's state.

use super::{Step, StepRecord, Value};
use crate::control::ident::StepModelKind;
use crate::control::metrics::StepMetrics;
use crate::control::pid::PidGains;
use crate::control::tuning::TuningRule;
use crate::experiment::CrossCoupledConfig;
use crate::session::lab::LabMode;
use crate::tui::app::App;

fn step(text: impl Into<String>, done: bool, values: Vec<Value>) -> Step {
    Step {
        text: text.into(),
        done,
        values,
    }
}

fn gains_text(g: PidGains) -> String {
    format!("Kp {:.3} Ki {:.3} Kd {:.4}", g.kp, g.ki, g.kd)
}

/// A step's overshoot, rise and settling, as measured.
fn response_text(m: &StepMetrics) -> String {
    let t = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.2} s"));
    format!(
        "OS {:.1} %, rise {}, ts {}",
        m.overshoot_pct,
        t(m.rise_time_s),
        t(m.settling_time_s)
    )
}

/// Whether two sets of gains are the same (to rounding).
fn same_gains(a: PidGains, b: PidGains) -> bool {
    let eq = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1.0);
    eq(a.kp, b.kp) && eq(a.ki, b.ki) && eq(a.kd, b.kd)
}

/// Lab 1: run the regulation, hold the wheel, let go (paper 000 §II, fig. 1).
pub fn speed_reg(app: &App, on_brick: bool) -> Vec<Step> {
    let sp = &app.done.speed;
    let pair = |m: Option<super::Means>| {
        m.map(|m| format!("{:.0} deg/s, PWM {:.0} %", m.speed_dps, m.pwm_pct))
    };
    let hold = if on_brick {
        "hold the wheel by hand: the PWM rises"
    } else {
        "hold the wheel (d): the PWM rises"
    };
    let rise = sp.free.zip(sp.held).map(|(f, h)| {
        format!(
            "PWM {:+.0} %, speed {:+.0} deg/s",
            h.pwm_pct - f.pwm_pct,
            h.speed_dps - f.speed_dps
        )
    });
    let let_go = if on_brick {
        "let go: the speed jumps, the PWM falls back"
    } else {
        "let go (d): the speed jumps, the PWM falls back"
    };
    vec![
        step(
            "regulate at a speed (↑↓; c: the paper's motor[] = 50)",
            sp.free.is_some(),
            vec![
                Value::new(
                    "set-point",
                    sp.free.map(|m| format!("{:.0} deg/s", m.setpoint_dps)),
                    Some("250 deg/s"),
                ),
                Value::new("free", pair(sp.free), None),
            ],
        ),
        step(
            hold,
            sp.held.is_some(),
            vec![
                Value::new("held", pair(sp.held), None),
                Value::new("held−free", rise, Some("PWM rises, fig. 1")),
            ],
        ),
        step(
            let_go,
            sp.released.is_some(),
            vec![Value::new("let go", pair(sp.released), None)],
        ),
    ]
}

/// The paper's row of its tables for a rule (paper 000, tables I and II), if it has one.
fn paper_rule(rule: TuningRule) -> Option<&'static str> {
    use TuningRule as R;
    Some(match rule {
        R::ZnP => "0.5 Ku",
        R::ZnPi | R::ZnPiPaper => "0.455 Ku, Ti 0.833 Tu",
        R::ZnPid | R::ZnPidPaper => "0.588 Ku, Ti 0.5 Tu, Td 0.125 Tu",
        R::TlPi | R::TlPiPaper => "0.312 Ku, Ti 2.2 Tu",
        R::TlPid | R::TlPidPaper => "0.454 Ku, Ti 2.2 Tu, Td 0.159 Tu",
        R::PessenIntegral | R::SomeOvershoot | R::NoOvershoot => return None,
    })
}

/// The spec's verdicts on a step, as words.
fn spec_text(app: &App, m: &StepMetrics) -> Option<String> {
    let checks = app.panel.spec().check(m);
    (!checks.is_empty()).then(|| {
        checks
            .iter()
            .map(|c| {
                format!(
                    "{} ≤ {} {} {}",
                    c.item,
                    c.limit,
                    c.unit,
                    if c.pass { "pass" } else { "FAIL" }
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    })
}

/// Lab 2: a step, Ku and Tu by the relay and by the search, a rule applied and stepped.
pub fn position(app: &App) -> Vec<Step> {
    let d = &app.done;
    let first = d.steps(LabMode::Position).next();
    let ruled = d.steps(LabMode::Position).rev().find_map(|s| {
        app.results
            .rules()
            .iter()
            .find(|r| same_gains(r.gains(), s.gains))
            .map(|r| (r.rule, s))
    });
    let kp = first.map_or(app.panel.gains.kp, |s| s.gains.kp);
    let ku_tu = |ku: f64, tu: f64| format!("Ku {ku:.3} %/deg, Tu {tu:.3} s");
    vec![
        step(
            format!("step to 500° at Kp = {kp} (s)"),
            first.is_some(),
            vec![
                Value::new("gains", first.map(|s| gains_text(s.gains)), None),
                Value::new("response", first.map(|s| response_text(&s.metrics)), None),
            ],
        ),
        step(
            "relay test (r): Ku and Tu",
            d.relay.is_some(),
            vec![
                Value::new(
                    "Ku, Tu",
                    d.relay.map(|r| ku_tu(r.ku_pct_per_deg, r.tu_s)),
                    None,
                ),
                Value::new(
                    "d, a",
                    d.relay
                        .map(|r| format!("d {} %, a {:.1}°", r.relay_pct, r.amplitude_deg)),
                    None,
                ),
            ],
        ),
        step(
            "Z-N search: Kp up to a lasting oscillation (z)",
            d.zn_search.is_some(),
            vec![Value::new(
                "Ku, Tu",
                d.zn_search.map(|(ku, tu)| ku_tu(ku, tu)),
                None,
            )],
        ),
        rule_step(app, ruled),
    ]
}

/// Lab 2's last step: a rule of the tables applied and stepped, against the spec.
fn rule_step(app: &App, ruled: Option<(TuningRule, &StepRecord)>) -> Step {
    step(
        "apply a rule (a, or ↑↓ ⏎) and step it (s)",
        ruled.is_some(),
        vec![
            Value::new(
                "rule",
                ruled.map(|(r, s)| format!("{r}: {}", gains_text(s.gains))),
                ruled.and_then(|(r, _)| paper_rule(r)),
            ),
            Value::new(
                "response",
                ruled.map(|(_, s)| response_text(&s.metrics)),
                None,
            ),
            Value::new(
                "spec",
                ruled.and_then(|(_, s)| spec_text(app, &s.metrics)),
                None,
            ),
        ],
    )
}

/// A measured number, `decimals` after the point, then `unit` (with its space).
fn num(
    name: &'static str,
    v: Option<f64>,
    decimals: usize,
    unit: &str,
    paper: Option<&str>,
) -> Value {
    Value::new(name, v.map(|v| format!("{v:.decimals$}{unit}")), paper)
}

/// Lab 3: paper 000's position model from a 100 % step; paper 001's speed model.
pub fn identify(app: &App) -> Vec<Step> {
    // `m` chooses the model `s` identifies: the keys to each step from where it stands.
    let position_now = app.identify_model == StepModelKind::Position;
    let keys = |now: bool| if now { "s" } else { "m, then s" };
    vec![
        position_model(app.done.position_fit, keys(position_now)),
        speed_model(app.done.speed_fit, keys(!position_now)),
    ]
}

/// Paper 000 §IV: θ(2 s), the first estimate and the fit of eq. (5).
fn position_model(p: Option<super::PositionFound>, keys: &str) -> Step {
    step(
        format!("100 % step for 10 s, fit eq. (5) ({keys})"),
        p.is_some(),
        vec![
            num(
                "θ(2 s)",
                p.map(|p| p.theta_2s_rad),
                1,
                " rad",
                Some("31.3 rad"),
            ),
            num(
                "θ/(tV)",
                p.map(|p| p.k0_rad_per_s_per_v),
                3,
                " rad/s/V",
                Some("1.89"),
            ),
            num(
                "K",
                p.map(|p| p.k_rad_per_s_per_v),
                4,
                " rad/s/V",
                Some("1.9356"),
            ),
            num("ωn", p.map(|p| p.wn_rad_per_s), 1, " rad/s", Some("45")),
            num("ζ", p.map(|p| p.zeta), 2, ", fixed", Some("1, assumed")),
            num("battery", p.map(|p| p.battery_v), 2, " V", Some("8.28 V")),
        ],
    )
}

/// Paper 001 §4.1: the steady speed, K and τ of eq. (8).
fn speed_model(s: Option<super::SpeedFound>, keys: &str) -> Step {
    step(
        format!("90 % step for 1 s, fit eq. (8) ({keys})"),
        s.is_some(),
        vec![
            num(
                "steady",
                s.map(|s| s.steady_rpm),
                1,
                " rpm",
                Some("133 rpm"),
            ),
            num("K", s.map(|s| s.k_rpm_per_pct), 3, " rpm/%", Some("1.33")),
            num("τ 63.2 %", s.map(|s| s.tau_632_s), 4, " s", Some("0.084 s")),
            num("τ fit", s.map(|s| s.tau_ls_s), 4, " s", None),
        ],
    )
}

/// Lab 4: the model, the design to the spec, its validation on the motor.
pub fn design(app: &App, on_brick: bool) -> Vec<Step> {
    let designed = app.done.designed.filter(|_| app.results.design().is_some());
    let des = app.results.design().filter(|_| designed.is_some());
    let checked = designed.and_then(|g| {
        app.done
            .steps(LabMode::Design)
            .rev()
            .find(|s| same_gains(s.gains, g) && s.metrics.rise_time_s.is_some())
    });
    let predicted = des
        .and_then(|_| app.results.design_predicted())
        .and_then(|p| p.rise_time_s.map(|r| rise_text(r, p.overshoot_pct)));
    let measured = checked.and_then(|s| {
        s.metrics
            .rise_time_s
            .map(|r| rise_text(r, s.metrics.overshoot_pct))
    });
    vec![
        model_step(app, on_brick),
        step(
            "design to the spec (D)",
            des.is_some(),
            vec![
                Value::new("gains", designed.map(gains_text), None),
                Value::new("predicted", predicted, Some(PAPER_DESIGN_SPEC)),
            ],
        ),
        step(
            "validate: step it on the motor (s)",
            checked.is_some(),
            vec![Value::new("measured", measured, Some(PAPER_DESIGN_SPEC))],
        ),
    ]
}

/// Paper 000 §V's spec for the design.
const PAPER_DESIGN_SPEC: &str = "rise ≤ 0.2 s, OS 0";

fn rise_text(rise_s: f64, overshoot_pct: f64) -> String {
    format!("rise {rise_s:.3} s, OS {overshoot_pct:.1} %")
}

/// Lab 4's model: lab 3's, else paper 000's (6), which on a brick is not this motor's.
fn model_step(app: &App, on_brick: bool) -> Step {
    let fit = app.results.fit();
    let model = fit.map(|f| {
        format!(
            "K {:.4}, ωn {:.1} (lab 3)",
            f.model.k_rad_per_s_per_v, f.model.wn_rad_per_s
        )
    });
    let paper_model = if on_brick && fit.is_none() {
        "K 1.9356, ωn 45: not this motor"
    } else {
        "K 1.9356, ωn 45, eq. (6)"
    };
    step(
        "the model: lab 3's (3, s), else paper 000's",
        fit.is_some(),
        vec![
            Value::new("model", model, Some(paper_model)),
            Value::new(
                "ZOH at",
                Some(format!("{:.0} ms", app.period_s * 1e3)),
                Some("20 ms"),
            ),
        ],
    )
}

/// Paper 001 §4.2: the speed difference E without and with the coupling.
pub fn cross(app: &App) -> Vec<Step> {
    let c = CrossCoupledConfig::default();
    let runs = app.done.cross;
    let e = |d: Option<crate::experiment::SpeedDifference>| {
        d.map(|d| format!("{:.1} deg/s (max {:.0})", d.e_rms_dps, d.e_max_dps))
    };
    let less = runs.and_then(|(without, with)| {
        (without.e_rms_dps > 0.0).then(|| {
            format!(
                "{:.0} %",
                100.0 * (1.0 - with.e_rms_dps / without.e_rms_dps)
            )
        })
    });
    vec![
        step(
            format!(
                "B and C at {} % for {} s, independent (s)",
                c.power_pct, c.run_s
            ),
            runs.is_some(),
            vec![
                Value::new("E rms", e(runs.map(|r| r.0)), None),
                Value::new(
                    "B − C",
                    runs.map(|r| format!("{:.0}° at the end", r.0.final_diff_deg)),
                    None,
                ),
            ],
        ),
        step(
            "the same, cross-coupled (the same s)",
            runs.is_some(),
            vec![
                Value::new(
                    "K_L = K_R",
                    Some(format!("{} %/deg", c.k_l_pct_per_deg)),
                    Some("0.000205"),
                ),
                Value::new("E rms", e(runs.map(|r| r.1)), None),
                Value::new("E smaller", less, Some("smaller, fig. 7")),
            ],
        ),
    ]
}
