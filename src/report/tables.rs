//! Each lab's tables, as the papers print them, from a run's sidecar: the experiment's
//! own results ([`ExperimentResults`]) and the CLI's analysis ([`Analysis`]), with the
//! papers' numbers beside the measured ones where the papers give them. The printed
//! precision of every number is set here, once.

use super::find::Run;
use super::record::{Analysis, SpecLine, StepRecord};
use super::{Cell, Table};
use crate::control::ident::PAPER_MODEL;
use crate::control::lti::{self, Tf};
use crate::control::tuning::TuningRow;
use crate::experiment::{
    CrossCoupledResults, ExperimentResults, RelayResults, RunParams, SpeedRegResults, UltimateGain,
};

/// Paper 000 §IV: θ(2 s) of the 100 % step at 8.28 V, rad.
pub const PAPER_THETA_2S_RAD: f64 = 31.3;
/// Paper 000 §IV's battery, V.
pub const PAPER_BATTERY_V: f64 = 8.28;
/// Paper 000 eq. (4)–(6): the fitted K (rad/s/V), ωn (rad/s) and ζ.
pub const PAPER_K_RAD_PER_S_PER_V: f64 = 1.9356;
pub const PAPER_WN_RAD_PER_S: f64 = 45.0;
pub const PAPER_ZETA: f64 = 1.0;
/// Paper 000 eq. (7): model (6) under ZOH at 20 ms, descending powers of z.
pub const PAPER_EQ7_NUM: [f64; 3] = [0.00340065, 0.00885098, 0.00138260];
pub const PAPER_EQ7_DEN: [f64; 4] = [1.0, -1.81313932, 0.97843821, -0.16529889];
pub const PAPER_EQ7_TS_S: f64 = 0.02;
/// Model (6) in a unity loop, continuous: gain margin (absolute) at ω180 (rad/s), phase
/// margin (deg) at ωc (rad/s).
pub const PAPER_GM: (f64, f64) = (46.5, 45.0);
pub const PAPER_PM: (f64, f64) = (85.1, 1.93);
/// Paper 001 eq. (8): 90 % step for 1 s, steady 133 rpm, K = 1.33, τ = 0.084 s.
pub const PAPER_001_STEADY_RPM: f64 = 133.0;
pub const PAPER_001_K: f64 = 1.33;
pub const PAPER_001_TAU_S: f64 = 0.084;

/// The footnote on Ti and Td under paper 000's K_I and K_D headings.
pub const TI_TD_FOOTNOTE: &str = "Paper 000's tuning tables print Ti and Td in the columns \
    headed K_I and K_D: they are times (s), not gains. The loop's gains are Ki = Kp/Ti and \
    Kd = Kp·Td, as here.";

/// One step metric of a record.
type StepMetric = fn(&StepRecord) -> Option<f64>;
/// One measure of a run's speed difference.
type DiffMetric = fn(&crate::experiment::SpeedDifference) -> f64;
/// A value by the two fits (least squares, 63.2 % point).
type Fits = (Option<f64>, Option<f64>);

/// The results of the run's own experiment (nothing where they do not read).
fn results(run: &Run) -> ExperimentResults {
    ExperimentResults::from_json(run.kind, &run.sidecar.results).unwrap_or(ExperimentResults::None)
}

fn analysis(run: &Run) -> Analysis {
    Analysis::from_json(&run.sidecar.results)
}

/// Lab 1: the firmware's speed regulation, the wheel free and held.
pub fn speed_reg(run: &Run) -> Vec<Table> {
    let ExperimentResults::SpeedReg(r) = results(run) else {
        return Vec::new();
    };
    let params = RunParams::from_json(&run.sidecar.params);
    let holds = hold_text(&run.sidecar.params);
    let mut t = Table::new(
        format!(
            "Lab 1: the firmware's speed regulation, set-point {:.1} deg/s{}",
            r.setpoint_dps,
            params
                .power_pct
                .map_or(String::new(), |p| format!(" (power {p} %)"))
        ),
        &["quantity", "wheel free", "wheel held", "unit"],
    );
    let SpeedRegResults {
        free_mean_speed_dps,
        free_mean_pwm_pct,
        free_max_pwm_pct,
        held_mean_speed_dps,
        held_max_pwm_pct,
        ..
    } = r;
    t.row(vec![
        Cell::text("mean speed"),
        Cell::opt(free_mean_speed_dps, 1),
        Cell::opt(held_mean_speed_dps, 1),
        Cell::text("deg/s"),
    ]);
    t.row(vec![
        Cell::text("mean PWM"),
        Cell::opt(free_mean_pwm_pct, 1),
        Cell::Empty,
        Cell::text("%"),
    ]);
    t.row(vec![
        Cell::text("largest PWM"),
        Cell::opt(free_max_pwm_pct, 1),
        Cell::opt(held_max_pwm_pct, 1),
        Cell::text("%"),
    ]);
    t.footnotes.push(format!("The disturbance: {holds}."));
    vec![t]
}

/// The wheel's holds of a run, as text.
fn hold_text(params: &serde_json::Value) -> String {
    let holds: Vec<[f64; 2]> = params
        .get("hold_s")
        .and_then(|h| serde_json::from_value(h.clone()).ok())
        .unwrap_or_default();
    if holds.is_empty() {
        "no hold recorded (on a brick the wheel is held by hand)".to_string()
    } else {
        let spans: Vec<String> = holds
            .iter()
            .map(|[a, b]| format!("{a:.2}–{b:.2} s"))
            .collect();
        format!("the wheel held {}", spans.join(", "))
    }
}

/// The oscillation's Ku and Tu of a relay test or an oscillation search.
pub fn ultimate(run: &Run) -> Option<UltimateGain> {
    results(run).ultimate_gain().cloned()
}

/// Lab 2: Ku and Tu, and the table of tuning rules.
pub fn tuning(run: &Run) -> Vec<Table> {
    let r = results(run);
    let Some(u) = r.ultimate_gain() else {
        return vec![Table {
            footnotes: vec![
                "The run found no sustained oscillation: there is no Ku, Tu or table.".into(),
            ],
            ..Table::new("Lab 2: the ultimate gain", &["quantity", "value", "unit"])
        }];
    };
    let mut ku = Table::new(
        format!("Lab 2: the ultimate gain ({})", run.kind),
        &["quantity", "value", "unit"],
    );
    ku.row(vec![
        Cell::text("Ku"),
        Cell::num(u.ku_pct_per_deg, 3),
        Cell::text("%/deg"),
    ]);
    ku.row(vec![
        Cell::text("Tu"),
        Cell::num(u.tu_s, 4),
        Cell::text("s"),
    ]);
    if let ExperimentResults::Relay(RelayResults::Converged {
        amplitude_deg,
        relay_pct,
        ..
    }) = &r
    {
        ku.row(vec![
            Cell::text("relay amplitude d"),
            Cell::num(*relay_pct, 1),
            Cell::text("%"),
        ]);
        ku.row(vec![
            Cell::text("oscillation amplitude a (half peak-to-peak)"),
            Cell::num(*amplitude_deg, 2),
            Cell::text("deg"),
        ]);
        ku.footnotes.push("Ku = 4d/(π a) (Åström–Hägglund).".into());
    }
    let mut out = vec![ku];
    if let Some(rules) = &u.rules {
        out.push(rules_table(rules));
    }
    out
}

/// The table of rules with Ti and Td as times and Ki, Kd as gains.
fn rules_table(rules: &[TuningRow]) -> Table {
    let mut t = Table::new(
        "Lab 2: Ziegler–Nichols and Tyreus–Luyben tuning from Ku and Tu",
        &[
            "rule",
            "Kp (%/deg)",
            "Ti (s)",
            "Td (s)",
            "Ki = Kp/Ti (%/(deg·s))",
            "Kd = Kp·Td (%·s/deg)",
        ],
    );
    for r in rules {
        t.row(vec![
            Cell::text(r.rule.to_string()),
            Cell::num(r.kp, 3),
            Cell::opt(r.ti_s, 4),
            Cell::opt(r.td_s, 4),
            // No integral (derivative) action: no gain, not a gain of 0 to type in.
            if r.ti_s.is_some() {
                Cell::num(r.ki, 3)
            } else {
                Cell::Empty
            },
            if r.td_s.is_some() {
                Cell::num(r.kd, 4)
            } else {
                Cell::Empty
            },
        ]);
    }
    t.footnotes.push(TI_TD_FOOTNOTE.to_string());
    t.footnotes.push(
        "Rows marked (paper) use paper 000's rounded factors where they differ from the \
         textbook's."
            .to_string(),
    );
    t
}

/// The rule whose gains `g` are (to the printed precision), if any.
fn rule_of(g: crate::control::pid::PidGains, rules: &[TuningRow]) -> Option<String> {
    let near = |a: f64, b: f64| (a - b).abs() <= 0.005 * b.abs().max(0.01);
    rules
        .iter()
        .find(|r| near(g.kp, r.kp) && near(g.ki, r.ki) && near(g.kd, r.kd))
        .map(|r| r.rule.to_string())
}

/// Lab 2: the steps run with the rules' gains, against their spec.
pub fn steps(runs: &[&Run], rules: Option<&[TuningRow]>) -> Table {
    let mut t = Table::new(
        "Lab 2: the 500° steps with each rule's gains, against the spec",
        &[
            "log",
            "rule",
            "Kp",
            "Ki",
            "Kd",
            "rise (s)",
            "overshoot (%)",
            "settling (s)",
            "ss error (deg)",
            "spec",
        ],
    );
    for run in runs {
        let params = RunParams::from_json(&run.sidecar.params);
        let a = analysis(run);
        let step = a.step.unwrap_or_default();
        let g = params.gains;
        let rule = match (g, rules) {
            (Some(g), Some(rules)) => rule_of(g, rules).unwrap_or_else(|| "own gains".into()),
            _ => "—".to_string(),
        };
        t.row(vec![
            Cell::text(run.name()),
            Cell::text(rule),
            Cell::opt(g.map(|g| g.kp), 3),
            Cell::opt(g.map(|g| g.ki), 3),
            Cell::opt(g.map(|g| g.kd), 4),
            Cell::opt(step.rise_time_s, 2),
            Cell::opt(step.overshoot_pct, 1),
            Cell::opt(step.settling_time_s, 2),
            Cell::opt(step.steady_state_error_deg, 1),
            Cell::text(spec_verdict(a.spec.as_deref())),
        ]);
    }
    t.footnotes.push(
        "Rise time 10–90 %, settling in the run's band (2 % unless set), overshoot \
         100·(peak − set-point)/step (python-control step_info)."
            .to_string(),
    );
    t
}

/// A spec check as one phrase.
fn spec_verdict(spec: Option<&[SpecLine]>) -> String {
    let Some(lines) = spec.filter(|l| !l.is_empty()) else {
        return "no spec given".to_string();
    };
    let failed: Vec<&str> = lines
        .iter()
        .filter(|l| l.pass == Some(false))
        .map(|l| l.item.as_deref().unwrap_or("?"))
        .collect();
    if failed.is_empty() {
        "meets it".to_string()
    } else {
        format!("fails {}", failed.join(", "))
    }
}

/// Lab 3: the identified position model beside paper 000's.
pub fn identify(run: &Run) -> Vec<Table> {
    let a = analysis(run);
    let m = a.position_model().unwrap_or_default();
    let theta = a.theta_2s_rad.or(match results(run) {
        ExperimentResults::Step(s) => s.theta_2s_rad,
        _ => None,
    });
    let battery = RunParams::from_json(&run.sidecar.params).battery_v;
    let mut t = Table::new(
        "Lab 3: identification of θ/V = K ωn²/(s (s² + 2ζωn s + ωn²)) from the open-loop step",
        &["quantity", "this run", "paper 000", "unit"],
    );
    // The paper's numbers to the precision the paper prints them.
    let rows: [(&str, Option<f64>, usize, Cell, &str); 7] = [
        ("θ(2 s)", theta, 2, Cell::num(PAPER_THETA_2S_RAD, 1), "rad"),
        ("battery V", battery, 2, Cell::num(PAPER_BATTERY_V, 2), "V"),
        (
            "first estimate K = θ/(t·V) at t = 2 s",
            a.initial_k_rad_per_s_per_v,
            4,
            Cell::num(PAPER_THETA_2S_RAD / (2.0 * PAPER_BATTERY_V), 4),
            "rad/s/V",
        ),
        (
            "K (fitted)",
            m.k_rad_per_s_per_v,
            4,
            Cell::num(PAPER_K_RAD_PER_S_PER_V, 4),
            "rad/s/V",
        ),
        (
            "ωn",
            m.wn_rad_per_s,
            2,
            Cell::num(PAPER_WN_RAD_PER_S, 0),
            "rad/s",
        ),
        ("ζ", m.zeta, 3, Cell::num(PAPER_ZETA, 0), ""),
        ("fit RMSE", m.rmse_deg, 3, Cell::Empty, "deg"),
    ];
    for (q, mine, d, paper, unit) in rows {
        t.row(vec![
            Cell::text(q),
            Cell::opt(mine, d),
            paper,
            Cell::text(unit),
        ]);
    }
    t.footnotes.push(
        "The paper's first estimate is computed here from its θ(2 s) = 31.3 rad and 8.28 V; \
         ζ = 1 is the paper's assumption (fixed unless the run fitted it)."
            .to_string(),
    );
    if let Some(k) = m.k_dps_per_pct {
        t.footnotes
            .push(format!("In the NXT's units K = {k:.3} deg/s per % of PWM."));
    }
    vec![t]
}

/// The run's model and period (lab 4), or paper 000's model (6) at 20 ms.
fn design_model(params: &RunParams, run: &Run) -> (Vec<f64>, Vec<f64>, f64) {
    let ts = run
        .sidecar
        .params
        .get("model")
        .and_then(|m| m.get("ts_s"))
        .and_then(serde_json::Value::as_f64)
        .unwrap_or(run.sidecar.period_ms / 1e3);
    match &params.model {
        Some(m) => (m.num.clone(), m.den.clone(), ts),
        None => (PAPER_MODEL.0.to_vec(), PAPER_MODEL.1.to_vec(), ts),
    }
}

/// Lab 4: the ZOH model, the margins, and the design's step against the spec.
pub fn design(run: &Run) -> Result<Vec<Table>, lti::LtiError> {
    let params = RunParams::from_json(&run.sidecar.params);
    let (num, den, ts) = design_model(&params, run);
    let is_paper = num == PAPER_MODEL.0 && den == PAPER_MODEL.1 && ts == PAPER_EQ7_TS_S;
    let plant = Tf::new(num.clone(), den.clone())?;
    let plant_d = plant.c2d_zoh(ts)?;
    let mut out = vec![zoh_table(&plant_d, ts, is_paper, &num, &den)];
    out.push(margins_table(&plant, &plant_d, &params, is_paper, ts)?);
    out.push(spec_table(run, &params));
    Ok(out)
}

fn zoh_table(plant_d: &Tf, ts: f64, is_paper: bool, num: &[f64], den: &[f64]) -> Table {
    let mut t = Table::new(
        format!(
            "Lab 4: {} under a zero-order hold at Ts = {ts} s",
            crate::figure::build::tf_text(num, den)
        ),
        &["coefficient", "this run's model", "paper 000 eq. (7)"],
    );
    let coeffs = |label: &str, mine: &[f64], paper: &[f64], t: &mut Table| {
        let n = mine.len();
        for (i, c) in mine.iter().enumerate() {
            let p = n - 1 - i;
            let paper_c = (is_paper && paper.len() == n).then(|| paper[i]);
            t.row(vec![
                Cell::text(format!("{label} z^{p}")),
                Cell::num(*c, 8),
                Cell::opt(paper_c, 8),
            ]);
        }
    };
    coeffs("numerator", plant_d.num(), &PAPER_EQ7_NUM, &mut t);
    coeffs("denominator", plant_d.den(), &PAPER_EQ7_DEN, &mut t);
    if !is_paper {
        t.footnotes.push(
            "The run's model or period is not paper 000's (6) at 20 ms: eq. (7) does not apply."
                .to_string(),
        );
    }
    t
}

fn margins_table(
    plant: &Tf,
    plant_d: &Tf,
    params: &RunParams,
    is_paper: bool,
    ts: f64,
) -> Result<Table, lti::LtiError> {
    let mut t = Table::new(
        "Lab 4: gain and phase margins",
        &[
            "loop",
            "gain margin",
            "at ω180 (rad/s)",
            "phase margin (deg)",
            "at ωc (rad/s)",
        ],
    );
    let row = |label: String, m: &lti::Margins| {
        vec![
            Cell::text(label),
            Cell::opt(m.gain_margin, 2),
            Cell::opt(m.phase_crossover_rad_s, 2),
            Cell::opt(m.phase_margin_deg, 1),
            Cell::opt(m.gain_crossover_rad_s, 2),
        ]
    };
    t.row(row(
        "plant, unity loop, continuous".into(),
        &lti::margins(plant)?,
    ));
    if is_paper {
        t.row(vec![
            Cell::text("paper: model (6), unity loop, continuous"),
            Cell::num(PAPER_GM.0, 1),
            Cell::num(PAPER_GM.1, 0),
            Cell::num(PAPER_PM.0, 1),
            Cell::num(PAPER_PM.1, 2),
        ]);
    }
    t.row(row(
        format!("plant, unity loop, ZOH at {ts} s"),
        &lti::margins(plant_d)?,
    ));
    if let Some(g) = params.gains {
        let battery = params.battery_v.unwrap_or(PAPER_BATTERY_V);
        let filter = params.derivative_filter_s.unwrap_or(0.0);
        if let Ok(c) = crate::control::design::loop_pid_tf(g, battery, ts, filter) {
            t.row(row(
                "the design's PID · plant, ZOH".into(),
                &lti::margins(&c.series(plant_d)?)?,
            ));
        }
    }
    t.footnotes
        .push("Gain margin as an absolute ratio 1/|L(jω180)|.".to_string());
    Ok(t)
}

fn spec_table(run: &Run, params: &RunParams) -> Table {
    let a = analysis(run);
    let gains = params.gains.map_or("gains not recorded".to_string(), |g| {
        format!(
            "Kp {:.3} %/deg, Ki {:.3} %/(deg·s), Kd {:.4} %·s/deg",
            g.kp, g.ki, g.kd
        )
    });
    let mut t = Table::new(
        format!("Lab 4: the design ({gains}) against the spec"),
        &[
            "quantity",
            "spec",
            "model's prediction",
            "motor",
            "meets spec",
            "unit",
        ],
    );
    let spec = a.spec.unwrap_or_default();
    let (p, m) = (
        a.predicted.unwrap_or_default(),
        a.measured.unwrap_or_default(),
    );
    let items: [(&str, &str, StepMetric, usize, &str); 4] = [
        ("rise time", "rise", |s| s.rise_time_s, 2, "s"),
        ("overshoot", "overshoot", |s| s.overshoot_pct, 1, "%"),
        ("settling time", "settling", |s| s.settling_time_s, 2, "s"),
        (
            "steady-state error",
            "",
            |s| s.steady_state_error_deg,
            1,
            "deg",
        ),
    ];
    for (label, item, get, d, unit) in items {
        let line = spec.iter().find(|l| l.item.as_deref() == Some(item));
        t.row(vec![
            Cell::text(label),
            Cell::opt(line.and_then(|l| l.limit), d),
            Cell::opt(get(&p), d),
            Cell::opt(get(&m), d),
            Cell::text(match line.and_then(|l| l.pass) {
                Some(true) => "yes",
                Some(false) => "no",
                None => "—",
            }),
            Cell::text(unit),
        ]);
    }
    t.footnotes.push(
        "Paper 000 §V's target: critically damped (no overshoot), zero steady-state error, \
         rise time ≤ 0.2 s. The prediction is the model's, with the actuator's ±100 % limit."
            .to_string(),
    );
    if let Some(n) = a.note {
        t.footnotes.push(n);
    }
    t
}

/// Paper 001: the first-order speed model beside the paper's.
pub fn speed_model(run: &Run) -> Vec<Table> {
    let a = analysis(run);
    let ls = a.speed_model().unwrap_or_default();
    let p = a.point_632.unwrap_or_default();
    let mut t = Table::new(
        "Paper 001: the speed model Ω/P = K/(τs + 1) from the 90 % step",
        &[
            "quantity",
            "least squares",
            "63.2 % point",
            "paper 001",
            "unit",
        ],
    );
    let rows: [(&str, Fits, usize, Cell, &str); 4] = [
        (
            "steady speed",
            (ls.steady_rpm, p.steady_rpm),
            1,
            Cell::num(PAPER_001_STEADY_RPM, 0),
            "rpm",
        ),
        (
            "K",
            (ls.k_rpm_per_pct, p.k_rpm_per_pct),
            3,
            Cell::num(PAPER_001_K, 2),
            "rpm/%",
        ),
        (
            "τ",
            (ls.tau_s, p.tau_s),
            3,
            Cell::num(PAPER_001_TAU_S, 3),
            "s",
        ),
        ("fit RMSE", (ls.rmse_rpm, p.rmse_rpm), 2, Cell::Empty, "rpm"),
    ];
    for (q, (a1, a2), d, paper, unit) in rows {
        t.row(vec![
            Cell::text(q),
            Cell::opt(a1, d),
            Cell::opt(a2, d),
            paper,
            Cell::text(unit),
        ]);
    }
    if let Some(n) = a.note {
        t.footnotes.push(n);
    }
    vec![t]
}

/// Paper 001: the speed difference E without and with cross-coupling.
/// A TUI recording: how long, from when in the session, and what it started with.
pub fn recording(run: &Run) -> Vec<Table> {
    let p = &run.sidecar.params;
    let num = |v: &serde_json::Value| v.as_f64();
    let samples = run.sidecar.results["samples"].as_u64();
    let mut t = Table::new(
        format!("TUI recording {}", run.name()),
        &["quantity", "value", "unit"],
    );
    t.row(vec![
        Cell::text("rows"),
        Cell::opt(samples.map(|n| n as f64), 0),
        Cell::Empty,
    ]);
    t.row(vec![
        Cell::text("length (rows × period)"),
        Cell::opt(samples.map(|n| n as f64 * run.sidecar.period_ms / 1e3), 2),
        Cell::text("s"),
    ]);
    t.row(vec![
        Cell::text("started at session time"),
        Cell::opt(num(&p["session_t0_s"]), 2),
        Cell::text("s"),
    ]);
    let g = &p["gains_at_start"];
    for (i, (name, unit)) in [("Kp", "%/deg"), ("Ki", "%/(deg·s)"), ("Kd", "%·s/deg")]
        .into_iter()
        .enumerate()
    {
        t.row(vec![
            Cell::text(format!("{name} at the start")),
            Cell::opt(num(&g[i]), 4),
            Cell::text(unit),
        ]);
    }
    vec![t]
}

pub fn cross_coupled(run: &Run) -> Vec<Table> {
    let ExperimentResults::CrossCoupled(CrossCoupledResults {
        without,
        with,
        rms_ratio,
    }) = results(run)
    else {
        return Vec::new();
    };
    let cfg = RunParams::from_json(&run.sidecar.params)
        .config
        .unwrap_or_default();
    let mut t = Table::new(
        format!(
            "Paper 001: E = Ω_R − Ω_L, both motors at {:.0} %, without and with cross-coupling \
             (K_L = {}, K_R = {} %/deg)",
            cfg.power_pct, cfg.k_l_pct_per_deg, cfg.k_r_pct_per_deg
        ),
        &["quantity", "without", "with", "unit"],
    );
    let rows: [(&str, DiffMetric, usize, &str); 3] = [
        ("E, RMS", |m| m.e_rms_dps, 2, "deg/s"),
        ("|E|, largest", |m| m.e_max_dps, 1, "deg/s"),
        (
            "count_B − count_C at the end",
            |m| m.final_diff_deg,
            0,
            "deg",
        ),
    ];
    for (q, get, d, unit) in rows {
        t.row(vec![
            Cell::text(q),
            Cell::opt(without.as_ref().map(get), d),
            Cell::opt(with.as_ref().map(get), d),
            Cell::text(unit),
        ]);
    }
    t.row(vec![
        Cell::text("RMS of E with / without"),
        Cell::Empty,
        Cell::opt(rms_ratio, 3),
        Cell::text(""),
    ]);
    vec![t]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::pid::PidGains;

    fn line(item: &str, pass: bool) -> SpecLine {
        SpecLine {
            item: Some(item.to_string()),
            limit: Some(1.0),
            value: Some(0.5),
            pass: Some(pass),
            unit: None,
        }
    }

    #[test]
    fn a_spec_verdict_names_what_fails() {
        assert_eq!(spec_verdict(None), "no spec given");
        assert_eq!(spec_verdict(Some(&[])), "no spec given");
        assert_eq!(spec_verdict(Some(&[line("rise", true)])), "meets it");
        assert_eq!(
            spec_verdict(Some(&[
                line("overshoot", false),
                line("rise", true),
                line("settling", false)
            ])),
            "fails overshoot, settling"
        );
    }

    #[test]
    fn gains_typed_as_printed_find_their_rule_and_others_do_not() {
        let rules = crate::control::tuning::rules(5.093, 0.2).unwrap();
        let want: crate::control::tuning::TuningRule = "Z-N PID (paper)".parse().unwrap();
        let zn = rules.iter().find(|r| r.rule == want).unwrap();
        // The table's printed precision: Kp and Ki to 3 decimals, Kd to 4.
        let typed = PidGains {
            kp: (zn.kp * 1e3).round() / 1e3,
            ki: (zn.ki * 1e3).round() / 1e3,
            kd: (zn.kd * 1e4).round() / 1e4,
        };
        assert_eq!(rule_of(typed, &rules).as_deref(), Some("Z-N PID (paper)"));
        let own = PidGains {
            kp: 1.0,
            ki: 0.0,
            kd: 0.0,
        };
        assert_eq!(rule_of(own, &rules), None);
        // 2 % off in Kp is another controller, not the rule's.
        let off = PidGains {
            kp: zn.kp * 1.02,
            ..typed
        };
        assert_ne!(rule_of(off, &rules).as_deref(), Some("Z-N PID (paper)"));
    }
}
