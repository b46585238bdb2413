//! The figures of a run: from its samples (a datalog, a replay, the TUI's history) and a
//! [`Context`] of what the run was (its sidecar, or the TUI's state). Every analysis is
//! the one the run itself used (step metrics, the fits, the closed-loop prediction, the
//! cross-coupled accounting), so a figure shows the same numbers as the run's report.

use std::path::Path;

use serde::Deserialize;

use super::{
    Band, Figure, FigureError, FigureKind, LegendAt, Line, Marker, Panel, Rgb, Rule, Span, Stroke,
};
use crate::backend::Port;
use crate::control::design;
use crate::control::ident::{self, PAPER_MODEL, Zeta};
use crate::control::lti::{self, Tf};
use crate::control::metrics::{self, DesignSpec};
use crate::control::pid::PidGains;
use crate::control::relay;
use crate::datalog::{Sample, Sidecar};
use crate::experiment::{
    CrossCoupledConfig, CrossCoupledExperiment, ExperimentKind, ExperimentResults, RelayResults,
    RunParams, SpeedDifference, lenient,
};

/// What the samples of a figure are of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunOf {
    /// A run of an experiment (its sidecar's, or what the TUI's screen shows).
    Experiment(ExperimentKind),
    /// The TUI's model-design screen: its predicted and measured step.
    Design,
    /// An nxtscope datalog without a sidecar.
    Log,
    /// Another tool's CSV datalog.
    Foreign,
}

impl std::fmt::Display for RunOf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunOf::Experiment(k) => k.fmt(f),
            RunOf::Design => f.pad("design"),
            RunOf::Log => f.pad("log"),
            RunOf::Foreign => f.pad("foreign"),
        }
    }
}

/// What a run was, beyond its samples: the experiment, its settings and its results.
#[derive(Debug, Clone, PartialEq)]
pub struct Context {
    /// The experiment (`position`, `speed-reg`, ..., `tui`), or another source.
    pub experiment: RunOf,
    /// Where the samples come from (a file name, "live session").
    pub source: String,
    /// The backend the run was made on.
    pub backend: String,
    /// The loop period, in s.
    pub period_s: f64,
    /// The design spec the step is checked against.
    pub spec: DesignSpec,
    /// Settling band, as a fraction of the step.
    pub band: f64,
    /// The loop's PID gains (%/deg): the run's as a default, where the log's rows do
    /// not record the gains in force.
    pub gains: Option<PidGains>,
    /// The gains were given on purpose (`plot --kp`): they win over the log's rows.
    pub gains_given: bool,
    /// Time constant of the derivative's filter, in s.
    pub d_filter_s: f64,
    /// The PID's derivative acts on the measurement (`--d-on-measurement`), not the error.
    pub d_on_measurement: bool,
    /// The PID's set-point weight b (`--sp-weight`, 1 = on the error).
    pub setpoint_weight: f64,
    /// Battery voltage of the run, in V (default: the samples').
    pub battery_v: Option<f64>,
    /// The battery voltage is a guess (another tool's log without `--battery`).
    pub battery_assumed: bool,
    /// What the angle is of, for titles (another tool's column name).
    pub angle_label: Option<String>,
    /// The plant model as continuous (num, den) in rad/V, descending powers of s.
    pub model: Option<(Vec<f64>, Vec<f64>)>,
    /// Ku (%/deg) and Tu (s), as the run found them.
    pub ku_pct_per_deg: Option<f64>,
    pub tu_s: Option<f64>,
    /// The relay test's relay amplitude d (%) and the oscillation's amplitude a (deg).
    pub relay_d_a: Option<(f64, f64)>,
    /// The step's PWM, in % (a foreign log without a PWM column).
    pub power_pct: Option<f64>,
    /// A step set-point, in deg (a foreign log without a set-point).
    pub setpoint_deg: Option<f64>,
    pub zeta: Zeta,
    pub cross: CrossCoupledConfig,
    /// Ports of the run, main first.
    pub ports: Vec<Port>,
    /// Draw time (or frequency) only up to here; `None`: the figure's own choice.
    pub x_max: Option<f64>,
    /// A title instead of the figure's own.
    pub title: Option<String>,
}

impl Context {
    /// The context of a run with nothing known but its source.
    pub fn bare(source: impl Into<String>) -> Context {
        Context {
            experiment: RunOf::Foreign,
            source: source.into(),
            backend: String::new(),
            period_s: 0.02,
            spec: DesignSpec {
                max_overshoot_pct: None,
                max_settling_time_s: None,
                max_rise_time_s: None,
            },
            band: 0.02,
            gains: None,
            gains_given: false,
            d_filter_s: 0.0,
            d_on_measurement: false,
            setpoint_weight: 1.0,
            battery_v: None,
            battery_assumed: false,
            angle_label: None,
            model: None,
            ku_pct_per_deg: None,
            tu_s: None,
            relay_d_a: None,
            power_pct: None,
            setpoint_deg: None,
            zeta: Zeta::Fixed1,
            cross: CrossCoupledConfig::default(),
            ports: Vec::new(),
            x_max: None,
            title: None,
        }
    }

    /// The context a datalog's sidecar gives (`None`: a log without one). A sidecar that
    /// names an experiment nxtscope does not know is an error naming it.
    pub fn from_sidecar(sidecar: Option<&Sidecar>, csv: &Path) -> Result<Context, FigureError> {
        let name = csv
            .file_name()
            .map_or_else(|| csv.display().to_string(), |n| n.to_string_lossy().into());
        let mut c = Context::bare(name);
        let Some(s) = sidecar else {
            c.experiment = RunOf::Log;
            return Ok(c);
        };
        let kind = s
            .experiment
            .parse::<ExperimentKind>()
            .map_err(|e| data_err(c.source.clone(), format!("its sidecar names an {e}")))?;
        c.experiment = RunOf::Experiment(kind);
        c.backend = match &s.profile {
            Some(p) => format!("{} ({p})", s.backend),
            None => s.backend.clone(),
        };
        c.period_s = s.period_ms / 1e3;
        c.ports = s.ports.clone();
        let p = RunParams::from_json(&s.params);
        c.gains = p.gains;
        c.d_filter_s = p.derivative_filter_s.unwrap_or(0.0);
        c.d_on_measurement = p.derivative_on.as_deref() == Some("measurement");
        c.setpoint_weight = p.setpoint_weight.unwrap_or(1.0);
        c.battery_v = p.battery_v;
        c.band = p.band.unwrap_or(0.02);
        c.setpoint_deg = p.setpoint_deg;
        c.power_pct = p.power_pct;
        c.model = p.model.map(|m| (m.num, m.den));
        if let Some(cfg) = p.config {
            c.cross = cfg;
        }
        // The results of a run that failed early may be partial: whatever reads is used.
        let results =
            ExperimentResults::from_json(kind, &s.results).unwrap_or(ExperimentResults::None);
        if let Some(u) = results.ultimate_gain() {
            c.ku_pct_per_deg = Some(u.ku_pct_per_deg);
            c.tu_s = Some(u.tu_s);
        }
        if let ExperimentResults::Relay(RelayResults::Converged {
            relay_pct,
            amplitude_deg,
            ..
        }) = results
        {
            c.relay_d_a = Some((relay_pct, amplitude_deg));
        }
        let checked = Checked::from_json(&s.results);
        if let Some(z) = checked.model.map(|m| m.zeta)
            && z != 1.0
        {
            c.zeta = Zeta::Free;
        }
        // The spec the run was checked against.
        for it in checked.spec.unwrap_or_default() {
            match it.item {
                Some(SpecItem::Overshoot) => c.spec.max_overshoot_pct = it.limit,
                Some(SpecItem::Settling) => c.spec.max_settling_time_s = it.limit,
                Some(SpecItem::Rise) => c.spec.max_rise_time_s = it.limit,
                Some(SpecItem::Other) | None => {}
            }
        }
        Ok(c)
    }

    /// The plant model, with a description for legends.
    pub fn model_or_paper(&self) -> ((Vec<f64>, Vec<f64>), String) {
        match &self.model {
            Some((n, d)) => ((n.clone(), d.clone()), format!("model {}", tf_text(n, d))),
            None => (
                (PAPER_MODEL.0.to_vec(), PAPER_MODEL.1.to_vec()),
                "model (6) of paper 000".to_string(),
            ),
        }
    }
}

/// What a figure reads of the CLI's analysis in a sidecar's `results`: the fitted
/// model's ζ and the spec's limits, each read on its own.
#[derive(Debug, Default, Deserialize)]
struct Checked {
    #[serde(default, deserialize_with = "lenient")]
    model: Option<FittedZeta>,
    #[serde(default, deserialize_with = "lenient")]
    spec: Option<Vec<SpecLimit>>,
}

impl Checked {
    fn from_json(v: &serde_json::Value) -> Checked {
        serde_json::from_value(v.clone()).unwrap_or_default()
    }
}

#[derive(Debug, Deserialize)]
struct FittedZeta {
    zeta: f64,
}

/// One line of a spec check, as far as a figure needs it.
#[derive(Debug, Deserialize)]
struct SpecLimit {
    #[serde(default, deserialize_with = "lenient")]
    item: Option<SpecItem>,
    #[serde(default, deserialize_with = "lenient")]
    limit: Option<f64>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
enum SpecItem {
    Overshoot,
    Settling,
    Rise,
    #[serde(other)]
    Other,
}

/// The figure a run's experiment calls for.
pub fn auto_kind(experiment: RunOf) -> FigureKind {
    use ExperimentKind as K;
    match experiment {
        RunOf::Experiment(k) => match k {
            K::SpeedReg => FigureKind::SpeedPwm,
            K::Relay | K::ZnSearch => FigureKind::Oscillation,
            K::Position => FigureKind::Step,
            K::Identify | K::SpeedIdentify => FigureKind::ModelFit,
            K::Validate => FigureKind::ClosedLoop,
            K::CrossCoupled => FigureKind::CrossCoupled,
            K::Step | K::Tui => FigureKind::Trace,
        },
        RunOf::Design | RunOf::Log | RunOf::Foreign => FigureKind::Trace,
    }
}

fn data_err(what: impl Into<String>, why: impl Into<String>) -> FigureError {
    FigureError::Data {
        what: what.into(),
        why: why.into(),
    }
}

/// A polynomial ratio as text, e.g. `3920/(s³ + 90s² + 2025s)`.
pub fn tf_text(num: &[f64], den: &[f64]) -> String {
    fn poly(c: &[f64]) -> String {
        let n = c.len();
        let terms: Vec<String> = c
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(i, v)| {
                let p = n - 1 - i;
                let k = if (*v == 1.0) && p > 0 {
                    String::new()
                } else {
                    significant(*v, 4)
                };
                match p {
                    0 => k,
                    1 => format!("{k}s"),
                    _ => format!("{k}s{}", superscript(p)),
                }
            })
            .collect();
        if terms.is_empty() {
            "0".to_string()
        } else {
            terms.join(" + ")
        }
    }
    let d = poly(den);
    format!("{}/({d})", poly(num))
}

/// `p` in superscript digits: 3 → "³".
fn superscript(p: usize) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    p.to_string()
        .chars()
        .filter_map(|c| c.to_digit(10).map(|d| DIGITS[d as usize]))
        .collect()
}

/// `v` to `digits` significant digits, without trailing zeros: 3825.3 → "3825",
/// 88.906 → "88.91", 0.020 → "0.02".
pub fn significant(v: f64, digits: i32) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    let decimals = (digits - 1 - mag).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn fmt_opt(v: Option<f64>, unit: &str, digits: usize) -> String {
    v.map_or("—".to_string(), |v| format!("{v:.digits$} {unit}"))
}

/// The samples of `port`, or a clear error naming the ports there are.
fn port_rows<'a>(
    samples: &'a [Sample],
    port: Port,
    ctx: &Context,
) -> Result<Vec<&'a Sample>, FigureError> {
    let rows: Vec<&Sample> = samples.iter().filter(|s| s.port == port).collect();
    if rows.is_empty() {
        let mut ports: Vec<String> = samples.iter().map(|s| s.port.to_string()).collect();
        ports.dedup();
        ports.sort();
        ports.dedup();
        return Err(data_err(
            ctx.source.clone(),
            if ports.is_empty() {
                "the log has no rows".to_string()
            } else {
                format!(
                    "no rows for port {port} (the log has port {})",
                    ports.join(", ")
                )
            },
        ));
    }
    Ok(rows)
}

/// The intervals in which the wheel was held, (start s, end s).
fn hold_intervals(rows: &[&Sample]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = None;
    for s in rows {
        match (s.hold, start) {
            (true, None) => start = Some(s.t_s),
            (false, Some(a)) => {
                out.push((a, s.t_s));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(a), Some(last)) = (start, rows.last()) {
        out.push((a, last.t_s));
    }
    out
}

fn hold_bands(rows: &[&Sample], labelled: bool) -> Vec<Band> {
    hold_intervals(rows)
        .into_iter()
        .enumerate()
        .map(|(i, (a, b))| Band {
            label: if labelled && i == 0 {
                format!("wheel held ({a:.2}–{b:.2} s)")
            } else {
                String::new()
            },
            from: a,
            to: b,
            color: Rgb::ORANGE,
        })
        .collect()
}

fn subtitle(ctx: &Context, extra: &str) -> String {
    let mut parts = Vec::new();
    if !ctx.source.is_empty() {
        parts.push(ctx.source.clone());
    }
    if !ctx.backend.is_empty() {
        parts.push(format!("{} on {}", ctx.experiment, ctx.backend));
    }
    if !extra.is_empty() {
        parts.push(extra.to_string());
    }
    parts.join("  ·  ")
}

fn gains_text(g: PidGains) -> String {
    format!(
        "Kp {} %/deg, Ki {} %/(deg·s), Kd {} %·s/deg",
        significant(g.kp, 4),
        significant(g.ki, 4),
        significant(g.kd, 4)
    )
}

/// The figure of `kind` for the samples of `port`.
pub fn figure(
    kind: FigureKind,
    samples: &[Sample],
    port: Port,
    ctx: &Context,
) -> Result<Figure, FigureError> {
    let mut f = figure_of(kind, samples, port, ctx)?;
    if let Some(x) = ctx.x_max {
        f.x_max = Some(x);
    }
    if let Some(t) = &ctx.title {
        f.title = t.clone();
    }
    Ok(f)
}

fn figure_of(
    kind: FigureKind,
    samples: &[Sample],
    port: Port,
    ctx: &Context,
) -> Result<Figure, FigureError> {
    match kind {
        FigureKind::SpeedPwm => speed_pwm(&port_rows(samples, port, ctx)?, ctx),
        FigureKind::Oscillation => oscillation(&port_rows(samples, port, ctx)?, ctx),
        FigureKind::Step => step(&port_rows(samples, port, ctx)?, ctx),
        FigureKind::ModelFit => model_fit(&port_rows(samples, port, ctx)?, ctx),
        FigureKind::ClosedLoop => closed_loop(&port_rows(samples, port, ctx)?, ctx),
        FigureKind::Bode => bode(ctx),
        FigureKind::CrossCoupled => cross_coupled(samples, ctx),
        FigureKind::Trace => trace(&port_rows(samples, port, ctx)?, ctx),
    }
}

/// The gains that ran from `row` on: the row's own (a datalog records them), unless
/// the gains were given on purpose; else the context's.
fn gains_at(row: &Sample, ctx: &Context) -> Option<PidGains> {
    let recorded = || {
        Some(PidGains {
            kp: row.kp?,
            ki: row.ki?,
            kd: row.kd?,
        })
    };
    if ctx.gains_given {
        ctx.gains.or_else(recorded)
    } else {
        recorded().or(ctx.gains)
    }
}

fn pts(rows: &[&Sample], f: impl Fn(&Sample) -> Option<f64>) -> Vec<(f64, f64)> {
    rows.iter()
        .filter_map(|s| f(s).map(|y| (s.t_s, y)))
        .collect()
}

/// Paper 000 fig. 1: speed and applied PWM, the wheel's hold shaded.
fn speed_pwm(rows: &[&Sample], ctx: &Context) -> Result<Figure, FigureError> {
    let mut top = Panel::new("time (s)", "speed (deg/s)");
    top.weight = 3;
    top.x_bands = hold_bands(rows, true);
    top.lines.push(Line::new(
        "measured speed",
        pts(rows, |s| Some(s.speed_dps)),
        Rgb::BLUE,
    ));
    let sp = pts(rows, |s| s.setpoint_dps);
    if let Some(v) = sp.first().map(|p| p.1) {
        top.lines.push(
            Line::new(format!("set speed ({v:.0} deg/s)"), sp, Rgb::BLACK).stroked(Stroke::Dashed),
        );
    }
    top.legend = LegendAt::LowerRight;
    let mut bottom = Panel::new("time (s)", "PWM (%)");
    bottom.weight = 2;
    bottom.x_bands = hold_bands(rows, false);
    bottom.lines.push(Line::new(
        "applied PWM (ActualSpeed)",
        pts(rows, |s| Some(s.actual_pwm_pct)),
        Rgb::VERMILLION,
    ));
    bottom.legend = LegendAt::LowerRight;
    let holds = hold_intervals(rows);
    let extra = if holds.is_empty() {
        "no hold".to_string()
    } else {
        // Free running: from 1 s (past the start) to the first hold.
        let first = holds[0].0;
        let free: Vec<f64> = rows
            .iter()
            .filter(|s| s.t_s >= 1.0 && s.t_s < first)
            .map(|s| s.actual_pwm_pct)
            .collect();
        let held = rows
            .iter()
            .filter(|s| s.hold)
            .map(|s| s.actual_pwm_pct)
            .fold(f64::NAN, f64::max);
        if free.is_empty() {
            format!("applied PWM up to {held:.0} % while held")
        } else {
            format!(
                "applied PWM {:.0} % running free, up to {held:.0} % while held",
                free.iter().sum::<f64>() / free.len() as f64
            )
        }
    };
    Ok(Figure {
        kind: FigureKind::SpeedPwm,
        title: "Speed regulation: speed and applied PWM".to_string(),
        subtitle: subtitle(ctx, &extra),
        panels: vec![top, bottom],
        log_x: false,
        x_max: None,
    })
}

/// Paper 000 fig. 3: the sustained oscillation with Ku and Tu.
fn oscillation(rows: &[&Sample], ctx: &Context) -> Result<Figure, FigureError> {
    // The oscillation search: only its last level (the one at Ku).
    let from = if ctx.experiment == RunOf::Experiment(ExperimentKind::ZnSearch) {
        rows.iter().rposition(|s| s.event == "level").unwrap_or(0)
    } else {
        0
    };
    let to = rows[from..]
        .iter()
        .position(|s| s.event == "found")
        .map_or(rows.len(), |i| from + i + 1);
    let rows = &rows[from..to];
    let t: Vec<f64> = rows.iter().map(|s| s.t_s).collect();
    let e: Vec<f64> = rows
        .iter()
        .map(|s| s.setpoint_deg.unwrap_or(0.0) - s.angle_deg)
        .collect();
    let osc = relay::analyse_oscillation(&t, &e, 1.0);
    let mut top = Panel::new("time (s)", "angle θ (deg)");
    top.weight = 3;
    top.lines.push(Line::new(
        "measured θ",
        pts(rows, |s| Some(s.angle_deg)),
        Rgb::BLUE,
    ));
    let sp = pts(rows, |s| s.setpoint_deg);
    if !sp.is_empty() {
        top.lines
            .push(Line::new("set-point", sp, Rgb::BLACK).stroked(Stroke::Dashed));
    }
    let tu_s = ctx.tu_s.or(osc.as_ref().map(|o| o.period_s));
    if let Some(o) = &osc {
        mark_peaks(&mut top, o, rows, tu_s);
    }
    let mut bottom = Panel::new("time (s)", "PWM (%)");
    bottom.weight = 2;
    bottom.lines.push(Line::new(
        if ctx.experiment == RunOf::Experiment(ExperimentKind::Relay) {
            "relay output"
        } else {
            "controller output"
        },
        pts(rows, |s| Some(s.pwm_pct)),
        Rgb::VERMILLION,
    ));
    let ku = ctx.ku_pct_per_deg;
    let title = match (ku, tu_s) {
        (Some(ku), Some(tu)) => {
            format!("Sustained oscillation: Ku = {ku:.3} %/deg, Tu = {tu:.3} s")
        }
        (None, Some(tu)) => format!("Oscillation: Tu = {tu:.3} s"),
        _ => "Oscillation".to_string(),
    };
    let extra = match &osc {
        Some(o) => oscillation_note(ctx, o),
        None => "no oscillation with three or more peaks in the trace".to_string(),
    };
    Ok(Figure {
        kind: FigureKind::Oscillation,
        title,
        subtitle: subtitle(ctx, &extra),
        panels: vec![top, bottom],
        log_x: false,
        x_max: None,
    })
}

/// The oscillation's peaks on the angle, and Tu as a span from the first peak above
/// the trace.
fn mark_peaks(top: &mut Panel, o: &relay::Oscillation, rows: &[&Sample], tu_s: Option<f64>) {
    let angle_at = |tp: f64| {
        rows.iter()
            .find(|s| (s.t_s - tp).abs() < 1e-9)
            .map_or(0.0, |s| s.angle_deg)
    };
    for (i, &(tp, _)) in o.peaks.iter().enumerate() {
        top.markers.push(Marker {
            label: if i == 0 {
                "peaks".to_string()
            } else {
                String::new()
            },
            note: String::new(),
            x: tp,
            y: angle_at(tp),
            color: Rgb::VERMILLION,
        });
    }
    if let (Some(tu), Some(&(tp, _))) = (tu_s, o.peaks.first()) {
        let angles = || rows.iter().map(|s| s.angle_deg);
        let top_y = angles().fold(f64::NEG_INFINITY, f64::max);
        let low_y = angles().fold(f64::INFINITY, f64::min);
        top.spans.push(Span {
            label: format!("Tu = {tu:.3} s"),
            x0: tp,
            x1: tp + tu,
            y: top_y + 0.15 * (top_y - low_y).max(1.0),
            color: Rgb::GREEN,
        });
    }
}

/// How Ku was found, and whether the oscillation lasts (peak ratio within 5 % of 1).
fn oscillation_note(ctx: &Context, o: &relay::Oscillation) -> String {
    let how = match (ctx.experiment, ctx.relay_d_a) {
        (RunOf::Experiment(ExperimentKind::Relay), Some((d, a))) => {
            format!("relay test: Ku = 4d/(πa) with d = {d} %, a = {a:.1}°")
        }
        (RunOf::Experiment(ExperimentKind::Relay), None) => "relay test: Ku = 4d/(πa)".to_string(),
        _ => "Kp raised until the oscillation lasts: Ku is that Kp".to_string(),
    };
    let lasts = if (o.ratio - 1.0).abs() <= 0.05 {
        "sustained"
    } else if o.ratio < 1.0 {
        "damped"
    } else {
        "growing"
    };
    format!("{how}; peak ratio {:.3} ({lasts})", o.ratio)
}

/// Where a step response's legend goes: clear of where it settles (below an upward
/// step's set-point, above a downward one's).
fn legend_clear_of(step_deg: f64) -> LegendAt {
    if step_deg >= 0.0 {
        LegendAt::LowerRight
    } else {
        LegendAt::UpperRight
    }
}

/// The step of a position run: its time, start angle and set-point.
fn find_step(rows: &[&Sample], ctx: &Context) -> Result<(usize, f64, f64), FigureError> {
    let i = rows
        .iter()
        .rposition(|s| s.is_setpoint_step())
        .or_else(|| {
            // The first change of the set-point, else the start.
            rows.windows(2)
                .position(|w| w[1].setpoint_deg != w[0].setpoint_deg && w[1].setpoint_deg.is_some())
                .map(|i| i + 1)
        })
        .unwrap_or(0);
    let sp = rows[i].setpoint_deg.or(ctx.setpoint_deg).ok_or_else(|| {
        data_err(
            ctx.source.clone(),
            "no set-point: the log has none, give the step's with --setpoint",
        )
    })?;
    // The angle just before the step (the loop starts from there).
    let y0 = if i > 0 {
        rows[i - 1].angle_deg
    } else {
        rows[0].angle_deg
    };
    Ok((i, y0, sp))
}

/// Paper 000 fig. 4: a step response against the design spec.
fn step(rows: &[&Sample], ctx: &Context) -> Result<Figure, FigureError> {
    let (i, y0, sp) = find_step(rows, ctx)?;
    let t0 = rows[i].t_s;
    let rows = &rows[i..];
    let t: Vec<f64> = rows.iter().map(|s| s.t_s).collect();
    let y: Vec<f64> = rows.iter().map(|s| s.angle_deg).collect();
    let m = metrics::step_metrics(&t, &y, t0, y0, sp, ctx.band)?;
    let checks = ctx.spec.check(&m);
    let step = sp - y0;
    let mut top = Panel::new("time since the step (s)", "angle θ (deg)");
    top.weight = 5;
    top.legend = legend_clear_of(step);
    let band = ctx.band * step.abs();
    top.y_bands.push(Band {
        label: format!("settling band ±{:.0} %", ctx.band * 100.0),
        from: sp - band,
        to: sp + band,
        color: Rgb::GREEN,
    });
    let shifted = |f: &dyn Fn(&Sample) -> Option<f64>| -> Vec<(f64, f64)> {
        rows.iter()
            .filter_map(|s| f(s).map(|v| (s.t_s - t0, v)))
            .collect()
    };
    top.lines.push(Line::new(
        format!(
            "measured θ: rise {}, overshoot {:.1} %",
            fmt_opt(m.rise_time_s, "s", 2),
            m.overshoot_pct
        ),
        shifted(&|s| Some(s.angle_deg)),
        Rgb::BLUE,
    ));
    top.lines.push(
        Line::new(
            format!("set-point {sp:.0}°"),
            shifted(&|s| s.setpoint_deg),
            Rgb::BLACK,
        )
        .stroked(Stroke::Dashed),
    );
    spec_rules(&mut top, &checks, sp, step);
    step_markers(&mut top, &m, rows, t0, y0, sp);
    let mut bottom = Panel::new("time since the step (s)", "PWM (%)");
    bottom.weight = 2;
    bottom.lines.push(Line::new(
        "controller output",
        shifted(&|s| Some(s.pwm_pct)),
        Rgb::VERMILLION,
    ));
    let verdict = match (checks.is_empty(), checks.iter().all(|c| c.pass)) {
        (true, _) => "",
        (false, true) => ": meets the design spec",
        (false, false) => ": does NOT meet the design spec",
    };
    let extra = gains_at(rows[0], ctx).map(gains_text).unwrap_or_default();
    // The part that the spec is about: a few settling times, not the whole log.
    let window = [
        ctx.spec.max_settling_time_s.map(|v| 2.0 * v),
        m.settling_time_s.map(|v| 2.5 * v),
        Some(3.0 * m.peak_time_s),
        Some(1.0),
    ]
    .into_iter()
    .flatten()
    .fold(0.0, f64::max);
    Ok(Figure {
        kind: FigureKind::Step,
        title: format!("Position step {y0:.0}° → {sp:.0}°{verdict}"),
        subtitle: subtitle(ctx, &extra),
        panels: vec![top, bottom],
        log_x: false,
        x_max: Some(window),
    })
}

/// Each limit of the spec as a dashed line (overshoot across, rise and settling times
/// up), with the measured value and the verdict in the legend.
fn spec_rules(top: &mut Panel, checks: &[metrics::SpecCheck], sp: f64, step: f64) {
    for c in checks {
        let measured = c
            .value
            .map_or("never".to_string(), |v| format!("{v:.2} {}", c.unit));
        let label = format!(
            "{} limit {} {} (measured {measured}: {})",
            c.item,
            c.limit,
            c.unit,
            if c.pass { "pass" } else { "FAIL" }
        );
        match c.item {
            "overshoot" => top.y_rules.push(Rule {
                label,
                at: sp + step * c.limit / 100.0,
                color: Rgb::VERMILLION,
                stroke: Stroke::Dashed,
            }),
            item => top.x_rules.push(Rule {
                label,
                at: c.limit,
                color: if item == "settling" {
                    Rgb::PURPLE
                } else {
                    Rgb::SKY
                },
                stroke: Stroke::Dashed,
            }),
        }
    }
}

/// The peak (from the start of the step, as the metrics define it) and the settling
/// point, marked on the measured curve; `rows` start at the step, at `t0`.
fn step_markers(
    top: &mut Panel,
    m: &metrics::StepMetrics,
    rows: &[&Sample],
    t0: f64,
    y0: f64,
    sp: f64,
) {
    if m.overshoot_pct > 0.0 {
        top.markers.push(Marker {
            label: String::new(),
            note: format!(
                "peak {:+.0}° from the start at {:.2} s",
                m.peak_deg - y0,
                m.peak_time_s
            ),
            x: m.peak_time_s,
            y: m.peak_deg,
            color: Rgb::BLUE,
        });
    }
    if let Some(ts) = m.settling_time_s {
        let y_at = rows
            .iter()
            .find(|s| s.t_s - t0 >= ts - 1e-9)
            .map_or(sp, |s| s.angle_deg);
        top.markers.push(Marker {
            label: String::new(),
            note: format!("settled {ts:.2} s"),
            x: ts,
            y: y_at,
            color: Rgb::PURPLE,
        });
    }
}

/// The open-loop step of a log, as (t s, angle deg) from the step, with its PWM and
/// battery.
fn open_loop_step(
    rows: &[&Sample],
    ctx: &Context,
) -> Result<(Vec<f64>, Vec<f64>, f64, f64), FigureError> {
    let s = crate::experiment::recorded_step(
        rows,
        ctx.power_pct.filter(|_| {
            // A recorded PWM wins over the sidecar's power (they agree on nxtscope's logs).
            !rows.iter().any(|s| s.pwm_pct.is_finite())
        }),
    )
    .map_err(|e| data_err(ctx.source.clone(), e.to_string()))?;
    let battery = ctx.battery_v.unwrap_or(s.mean_battery_v);
    Ok((s.t_s, s.angle_deg, s.power_pct, battery))
}

/// The two panels of a fit: measured and model over time (`unit` on the y axis), and
/// measured − model below.
struct FitPanels<'a> {
    quantity: &'a str,
    unit: &'a str,
    t_s: &'a [f64],
    measured: &'a [f64],
    model: &'a [f64],
    measured_label: &'a str,
    model_label: String,
    model_stroke: Stroke,
    error_label: String,
}

impl FitPanels<'_> {
    fn panels(self) -> (Panel, Panel) {
        let x = "time since the step (s)";
        let series = |v: &[f64]| -> Vec<(f64, f64)> {
            self.t_s.iter().copied().zip(v.iter().copied()).collect()
        };
        let mut top = Panel::new(x, format!("{} ({})", self.quantity, self.unit));
        top.weight = 3;
        top.lines.push(Line::new(
            self.measured_label,
            series(self.measured),
            Rgb::VERMILLION,
        ));
        top.lines.push(
            Line::new(self.model_label, series(self.model), Rgb::BLUE).stroked(self.model_stroke),
        );
        let mut bottom = Panel::new(x, format!("error ({})", self.unit));
        bottom.weight = 2;
        let error: Vec<f64> = self
            .measured
            .iter()
            .zip(self.model)
            .map(|(a, b)| a - b)
            .collect();
        bottom.lines.push(Line {
            width: 2,
            ..Line::new(self.error_label, series(&error), Rgb::BLACK)
        });
        bottom.y_rules.push(Rule {
            label: String::new(),
            at: 0.0,
            color: Rgb::GREY,
            stroke: Stroke::Dotted,
        });
        (top, bottom)
    }
}

/// Paper 000 fig. 5 / paper 001 fig. 5: measured against the identified model.
fn model_fit(rows: &[&Sample], ctx: &Context) -> Result<Figure, FigureError> {
    let (t, y, power, battery) = open_loop_step(rows, ctx)?;
    // The model `identify FILE --model auto` picks: the run's own, else the data's.
    let speed = match ctx.experiment {
        RunOf::Experiment(ExperimentKind::SpeedIdentify) => true,
        RunOf::Experiment(ExperimentKind::Identify) => false,
        _ => ident::choose_model(&t, &y, power, battery)?.kind == ident::StepModelKind::Speed,
    };
    if speed {
        let fit = ident::fit_speed_step(&t, &y, power)?;
        let m = fit.least_squares;
        let p = fit.point_632;
        let (mut top, bottom) = FitPanels {
            quantity: "speed",
            unit: "rpm",
            t_s: &fit.t_s,
            measured: &fit.speed_rpm,
            model: &fit.model_rpm,
            measured_label: "measured speed Δθ/Δt",
            model_label: format!(
                "model {:.3}/({:.4}s + 1) rpm/% (least squares, RMSE {:.2} rpm)",
                m.k_rpm_per_pct, m.tau_s, m.rmse_rpm
            ),
            model_stroke: Stroke::Dotted,
            error_label: "measured − model".to_string(),
        }
        .panels();
        top.legend = LegendAt::LowerRight;
        top.lines.push(
            Line::new(
                format!(
                    "63.2 % point: τ = {:.4} s, {:.1} rpm",
                    p.tau_s, p.steady_rpm
                ),
                fit.t_s.iter().map(|&t| (t, p.speed_rpm(t))).collect(),
                Rgb::GREY,
            )
            .stroked(Stroke::Dashed),
        );
        // Paper 001's reading: τ where the speed reaches 63.2 % of its steady value.
        top.markers.push(Marker {
            label: String::new(),
            note: format!("63.2 % at τ = {:.4} s", p.tau_s),
            x: p.tau_s,
            y: ident::FIRST_ORDER_TAU_FRACTION * p.steady_rpm,
            color: Rgb::GREY,
        });
        // From standstill: the axis starts at 0 rpm.
        let top_rpm = fit
            .speed_rpm
            .iter()
            .chain(&fit.model_rpm)
            .fold(p.steady_rpm, |a, &b| a.max(b));
        top.y_range = Some((-0.03 * top_rpm, 1.08 * top_rpm));
        return Ok(Figure {
            kind: FigureKind::ModelFit,
            title: format!(
                "First-order speed model: K = {:.3} rpm/%, τ = {:.4} s",
                m.k_rpm_per_pct, m.tau_s
            ),
            subtitle: subtitle(ctx, &format!("{power} % step, {} samples", t.len())),
            panels: vec![top, bottom],
            log_x: false,
            x_max: None,
        });
    }
    let fit = ident::fit_position_step(&t, &y, power, battery, ctx.zeta)?;
    Ok(position_fit(&fit, ctx))
}

/// Paper 000 fig. 5 of a position fit already made (the TUI's lab 3).
pub fn position_fit(fit: &ident::PositionFit, ctx: &Context) -> Figure {
    let (power, battery) = (fit.pwm_pct, fit.battery_v);
    let m = fit.model;
    let measured: Vec<f64> = fit
        .model_deg
        .iter()
        .zip(&fit.residual_deg)
        .map(|(m, r)| m + r)
        .collect();
    let (mut top, bottom) = FitPanels {
        quantity: "angle θ",
        unit: "deg",
        t_s: &fit.t_s,
        measured: &measured,
        model: &fit.model_deg,
        measured_label: "measured θ",
        model_label: format!(
            "model: K = {:.4} rad/s/V, ωn = {:.2} rad/s, ζ = {:.3}",
            m.k_rad_per_s_per_v, m.wn_rad_per_s, m.zeta
        ),
        model_stroke: Stroke::Dashed,
        error_label: format!("measured − model (RMSE {:.2}°)", m.rmse_deg),
    }
    .panels();
    top.legend = LegendAt::UpperLeft;
    let (n, d) = m.num_den_rad_per_v();
    Figure {
        kind: FigureKind::ModelFit,
        title: format!("Position model θ/V = {} rad/V", tf_text(&n, &d)),
        subtitle: subtitle(
            ctx,
            &format!(
                "{power} % step at {battery:.2} V{}, {} samples",
                if ctx.battery_assumed {
                    " (assumed: the log has no battery; give --battery)"
                } else {
                    ""
                },
                fit.t_s.len()
            ),
        ),
        panels: vec![top, bottom],
        log_x: false,
        x_max: None,
    }
}

/// Paper 000 fig. 6 and 7: the closed-loop step, predicted and measured.
fn closed_loop(rows: &[&Sample], ctx: &Context) -> Result<Figure, FigureError> {
    let (i, y0, sp) = find_step(rows, ctx)?;
    let t0 = rows[i].t_s;
    let rows = &rows[i..];
    let gains = gains_at(rows[0], ctx)
        .ok_or_else(|| data_err(ctx.source.clone(), "no PID gains: give --kp, --ki, --kd"))?;
    let battery = ctx.battery_v.unwrap_or(rows[0].battery_v);
    let ((num, den), model_text) = ctx.model_or_paper();
    let plant = Tf::new(num, den)?;
    let t_end = rows.last().map_or(0.0, |s| s.t_s) - t0;
    let step = (sp - y0, t_end.max(ctx.period_s * 2.0));
    let (predicted, note) = prediction_lines(ctx, &plant, gains, battery, step, &model_text)?;
    let t: Vec<f64> = rows.iter().map(|s| s.t_s).collect();
    let y: Vec<f64> = rows.iter().map(|s| s.angle_deg).collect();
    let measured = metrics::step_metrics(&t, &y, t0, y0, sp, ctx.band)?;
    let mut top = Panel::new("time since the step (s)", "angle θ (deg)");
    top.weight = 5;
    top.legend = legend_clear_of(sp - y0);
    top.lines.push(Line::new(
        format!("measured: {}", metrics_text(&measured)),
        rows.iter().map(|s| (s.t_s - t0, s.angle_deg)).collect(),
        Rgb::VERMILLION,
    ));
    let mut window = [
        measured.settling_time_s.map(|v| 2.5 * v),
        Some(3.0 * measured.peak_time_s),
        Some(1.0),
    ]
    .into_iter()
    .flatten()
    .fold(0.0, f64::max);
    for (line, settling_s) in predicted {
        let shifted: Vec<(f64, f64)> = line.points.iter().map(|&(t, v)| (t, v + y0)).collect();
        top.lines.push(Line {
            points: shifted,
            ..line
        });
        window = window.max(settling_s.map_or(0.0, |v| 2.5 * v));
    }
    top.lines.push(
        Line::new(
            format!("set-point {sp:.0}°"),
            rows.iter()
                .filter_map(|s| s.setpoint_deg.map(|v| (s.t_s - t0, v)))
                .collect(),
            Rgb::BLACK,
        )
        .stroked(Stroke::Dotted),
    );
    let bottom = output_panel(rows, t0, ctx.period_s);
    let extra = if note.is_empty() {
        gains_text(gains)
    } else {
        format!("{}; {note}", gains_text(gains))
    };
    Ok(Figure {
        kind: FigureKind::ClosedLoop,
        title: format!("Closed-loop step {y0:.0}° → {sp:.0}°: predicted and measured"),
        subtitle: subtitle(ctx, &extra),
        panels: vec![top, bottom],
        log_x: false,
        x_max: Some(window),
    })
}

/// A figure's prediction lines, each with its settling time (s), and a note.
type PredictedLines = (Vec<(Line, Option<f64>)>, String);

/// The model's predictions of a closed-loop step of `step = (size deg, length s)` from
/// 0: with the actuator as it is (`design::actuated_position_step`, the run's PID with
/// its derivative and filter, ±100 % in whole percent, the battery, the 1° encoder), blue
/// dashed; and the linear loop's, grey dotted, where it is stable. Each with its settling
/// time; and a note when the linear loop is unstable.
fn prediction_lines(
    ctx: &Context,
    plant: &Tf,
    gains: PidGains,
    battery_v: f64,
    (size_deg, length_s): (f64, f64),
    model_text: &str,
) -> Result<PredictedLines, FigureError> {
    let mut pid = crate::control::pid::PidConfig::new(gains);
    pid.derivative_filter_s = ctx.d_filter_s;
    pid.setpoint_weight = ctx.setpoint_weight;
    if ctx.d_on_measurement {
        pid.derivative_on = crate::control::pid::DerivativeOn::Measurement;
    }
    let ts = ctx.period_s;
    let actuated = design::actuated_position_step(plant, pid, battery_v, ts, size_deg, length_s)?;
    let linear = design::predicted_position_step(plant, pid, battery_v, ts, size_deg, length_s)?;
    let mut lines = Vec::new();
    let mut add = |(t, y): &design::Trace, label: String, color, stroke| {
        let m = metrics::step_metrics(t, y, 0.0, 0.0, size_deg, ctx.band)?;
        let points = t.iter().copied().zip(y.iter().copied()).collect();
        let line = Line::new(format!("{label}: {}", metrics_text(&m)), points, color);
        lines.push((line.stroked(stroke), m.settling_time_s));
        Ok::<(), FigureError>(())
    };
    add(
        &actuated,
        format!("predicted by the {model_text}"),
        Rgb::BLUE,
        Stroke::Dashed,
    )?;
    let note = match &linear {
        Some(l) => {
            add(
                l,
                "linear model (no saturation)".to_string(),
                Rgb::GREY,
                Stroke::Dotted,
            )?;
            String::new()
        }
        None => format!("the linear {model_text} predicts an unstable loop with these gains"),
    };
    Ok((lines, note))
}

/// A step's metrics in a legend.
fn metrics_text(m: &metrics::StepMetrics) -> String {
    format!(
        "rise {}, overshoot {:.1} %, settling {}",
        fmt_opt(m.rise_time_s, "s", 2),
        m.overshoot_pct,
        fmt_opt(m.settling_time_s, "s", 2)
    )
}

/// The controller's output from the step on (`rows` start at `t0`), with how long it
/// was saturated, at `period_s` a row.
fn output_panel(rows: &[&Sample], t0: f64, period_s: f64) -> Panel {
    let mut bottom = Panel::new("time since the step (s)", "PWM (%)");
    bottom.weight = 2;
    let saturated_s = rows.iter().filter(|s| s.pwm_pct.abs() >= 100.0).count() as f64 * period_s;
    bottom.lines.push(Line::new(
        if saturated_s > 0.0 {
            format!("controller output (saturated {saturated_s:.2} s)")
        } else {
            "controller output".to_string()
        },
        rows.iter().map(|s| (s.t_s - t0, s.pwm_pct)).collect(),
        Rgb::VERMILLION,
    ));
    bottom
}

/// Bode magnitude and phase of the ZOH plant at the loop period, and of the loop C·G
/// with the context's gains, the margins (python-control `margin` convention) marked.
pub fn bode(ctx: &Context) -> Result<Figure, FigureError> {
    let ((num, den), model_text) = ctx.model_or_paper();
    let ts = ctx.period_s;
    let plant = Tf::new(num, den)?.c2d_zoh(ts)?;
    let battery = ctx
        .battery_v
        .unwrap_or(crate::backend::sim::PAPER_BATTERY_V);
    let w_max = std::f64::consts::PI / ts * 0.999;
    let w = lti::logspace(0.1, w_max, 400)?;
    let plant_b = lti::bode(&plant, &w)?;
    let (what, l) = match ctx.gains {
        Some(g) => (
            "loop C(z)G(z)",
            Some(design::loop_pid_tf(g, battery, ts, ctx.d_filter_s)?.series(&plant)?),
        ),
        None => ("plant G(z) in a unity loop", None),
    };
    let loop_b = match (&l, ctx.gains) {
        (Some(l), Some(g)) => Some((lti::bode(l, &w)?, g)),
        _ => None,
    };
    let margins = lti::margins(l.as_ref().unwrap_or(&plant))?;
    let plant_name = format!("plant G(z): {model_text}, ZOH at {ts} s");
    let (mut mag, mut ph) = bode_curves(&plant_b, plant_name, loop_b.as_ref());
    let shown = loop_b.as_ref().map_or(&plant_b, |(lb, _)| lb);
    let (gm_text, pm_text) = mark_margins(&mut mag, &mut ph, shown, &margins);
    Ok(Figure {
        kind: FigureKind::Bode,
        title: format!("Bode plot of the {what}: {gm_text}, {pm_text}"),
        subtitle: subtitle(
            ctx,
            &format!(
                "margins as python-control's margin; ω up to the Nyquist frequency {:.0} rad/s",
                std::f64::consts::PI / ts
            ),
        ),
        panels: vec![mag, ph],
        log_x: true,
        x_max: None,
    })
}

/// A Bode response: (ω rad/s, magnitude dB, phase deg) per frequency.
type BodePoints = Vec<(f64, f64, f64)>;

/// The magnitude and phase panels: the plant (grey behind a loop), the loop with its
/// gains if there is one, 0 dB and −180° dotted (in the branch the phase is drawn in).
fn bode_curves(
    plant: &BodePoints,
    plant_name: String,
    loop_: Option<&(BodePoints, PidGains)>,
) -> (Panel, Panel) {
    let mut mag = Panel::new("frequency ω (rad/s)", "magnitude (dB)");
    let mut ph = Panel::new("frequency ω (rad/s)", "phase (deg)");
    let plant_color = if loop_.is_some() {
        Rgb::GREY
    } else {
        Rgb::BLUE
    };
    let mag_of = |b: &BodePoints| b.iter().map(|p| (p.0, p.1)).collect();
    let phase_of = |b: &BodePoints| b.iter().map(|p| (p.0, p.2)).collect();
    mag.lines
        .push(Line::new(plant_name, mag_of(plant), plant_color));
    ph.lines.push(Line::new("", phase_of(plant), plant_color));
    if let Some((lb, g)) = loop_ {
        let name = format!("loop C(z)G(z): {}", gains_text(*g));
        mag.lines.push(Line::new(name, mag_of(lb), Rgb::BLUE));
        ph.lines.push(Line::new("", phase_of(lb), Rgb::BLUE));
    }
    let shown = loop_.map_or(plant, |(lb, _)| lb);
    let dotted = |at: f64| Rule {
        label: String::new(),
        at,
        color: Rgb::BLACK,
        stroke: Stroke::Dotted,
    };
    mag.y_rules.push(dotted(0.0));
    let ph_mid = shown.iter().map(|p| p.2).sum::<f64>() / shown.len().max(1) as f64;
    ph.y_rules
        .push(dotted(-180.0 + 360.0 * ((ph_mid + 180.0) / 360.0).round()));
    mag.legend = LegendAt::LowerLeft;
    ph.legend = LegendAt::LowerLeft;
    (mag, ph)
}

/// The margins marked where they are read: a dot on the curve with its value, and a
/// dashed line at its frequency in the other panel. Returns the title's GM and PM texts.
fn mark_margins(
    mag: &mut Panel,
    ph: &mut Panel,
    shown: &BodePoints,
    margins: &lti::Margins,
) -> (String, String) {
    // The curve at w0, interpolated in log ω: magnitude (k = 1) or phase (k = 2).
    let interp = |w0: f64, k: usize| -> Option<f64> {
        let i = shown.iter().position(|p| p.0 >= w0)?;
        if i == 0 {
            return Some(if k == 1 { shown[0].1 } else { shown[0].2 });
        }
        let (a, b) = (shown[i - 1], shown[i]);
        let (ya, yb) = if k == 1 { (a.1, b.1) } else { (a.2, b.2) };
        let f = (w0.ln() - a.0.ln()) / (b.0.ln() - a.0.ln());
        Some(ya + f * (yb - ya))
    };
    let mark = |on: &mut Panel, other: &mut Panel, w: f64, y: Option<f64>, label, note, color| {
        if let Some(y) = y {
            on.markers.push(Marker {
                label,
                note,
                x: w,
                y,
                color,
            });
        }
        other.x_rules.push(Rule {
            label: String::new(),
            at: w,
            color,
            stroke: Stroke::Dashed,
        });
    };
    let gm_text = match (margins.gain_margin, margins.phase_crossover_rad_s) {
        (Some(gm), Some(w180)) => {
            let gm_db = 20.0 * gm.log10();
            let label = format!("gain margin {gm:.3} ({gm_db:.2} dB) at ω = {w180:.2} rad/s");
            let note = format!("GM {gm_db:.1} dB");
            mark(mag, ph, w180, interp(w180, 1), label, note, Rgb::VERMILLION);
            format!("GM {gm:.3} = {gm_db:.2} dB")
        }
        _ => "GM ∞ (the phase never reaches −180°)".to_string(),
    };
    let pm_text = match (margins.phase_margin_deg, margins.gain_crossover_rad_s) {
        (Some(pm), Some(wc)) => {
            let label = format!("phase margin {pm:.2}° at ω = {wc:.2} rad/s");
            let note = format!("PM {pm:.1}°");
            mark(ph, mag, wc, interp(wc, 2), label, note, Rgb::GREEN);
            format!("PM {pm:.2}°")
        }
        _ => "PM undefined (|L| never crosses 1)".to_string(),
    };
    (gm_text, pm_text)
}

/// Paper 001 fig. 7: E = Ω_R − Ω_L with and without cross-coupling.
fn cross_coupled(samples: &[Sample], ctx: &Context) -> Result<Figure, FigureError> {
    let b = port_rows(samples, Port::B, ctx)?;
    let c = port_rows(samples, Port::C, ctx)?;
    let rows: Vec<(f64, f64, f64)> = b
        .iter()
        .zip(&c)
        .filter(|(b, c)| (b.t_s - c.t_s).abs() < 1e-9)
        .map(|(b, c)| (b.t_s, b.angle_deg, c.angle_deg))
        .collect();
    let t_start = rows.first().map_or(0.0, |r| r.0);
    let rows: Vec<(f64, f64, f64)> = rows.iter().map(|r| (r.0 - t_start, r.1, r.2)).collect();
    let e = CrossCoupledExperiment::from_log(ctx.cross, &rows)?;
    let (Some(without), Some(with)) = (e.summary_without(), e.summary_with()) else {
        return Err(data_err(
            ctx.source.clone(),
            "the log does not hold both runs (independent, then cross-coupled)",
        ));
    };
    Ok(cross_coupled_runs(
        (without, e.e_without()),
        (with, e.e_with()),
        ctx,
    ))
}

/// Paper 001 fig. 7 of the two runs' summaries and E traces (t s, deg/s) already worked
/// out (the TUI's mode 5).
pub fn cross_coupled_runs(
    (without, e_without): (SpeedDifference, &[(f64, f64)]),
    (with, e_with): (SpeedDifference, &[(f64, f64)]),
    ctx: &Context,
) -> Figure {
    let mut p = Panel::new("time since the run's start (s)", "E = Ω_R − Ω_L (deg/s)");
    p.lines.push(Line::new(
        format!(
            "without cross-coupling: E rms {:.1} deg/s, final count difference {:.0}°",
            without.e_rms_dps, without.final_diff_deg
        ),
        e_without.to_vec(),
        Rgb::BLUE,
    ));
    p.lines.push(Line::new(
        format!(
            "with cross-coupling (cc): E rms {:.1} deg/s, final count difference {:.0}°",
            with.e_rms_dps, with.final_diff_deg
        ),
        e_with.to_vec(),
        Rgb::VERMILLION,
    ));
    p.y_rules.push(Rule {
        label: String::new(),
        at: 0.0,
        color: Rgb::BLACK,
        stroke: Stroke::Dotted,
    });
    // Room above the traces for the legend.
    let (lo, hi) = e_without
        .iter()
        .chain(e_with)
        .fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    let span = (hi - lo).max(1.0);
    p.y_range = Some((lo - 0.05 * span, hi + 0.35 * span));
    let cfg = ctx.cross;
    Figure {
        kind: FigureKind::CrossCoupled,
        title: format!(
            "Speed difference E: cross-coupling leaves {:.0} % of its RMS",
            100.0 * with.e_rms_dps / without.e_rms_dps
        ),
        subtitle: subtitle(
            ctx,
            &format!(
                "B (left) and C (right) at {} %, K_L = {}, K_R = {} %/deg, Ω over {} s",
                cfg.power_pct, cfg.k_l_pct_per_deg, cfg.k_r_pct_per_deg, cfg.speed_window_s
            ),
        ),
        panels: vec![p],
        log_x: false,
        x_max: None,
    }
}

/// Any log: angle, speed and PWM against time.
fn trace(rows: &[&Sample], ctx: &Context) -> Result<Figure, FigureError> {
    let mut a = Panel::new("time (s)", "angle θ (deg)");
    a.weight = 2;
    a.x_bands = hold_bands(rows, true);
    a.lines.push(Line::new(
        "measured θ",
        pts(rows, |s| Some(s.angle_deg)),
        Rgb::BLUE,
    ));
    let sp = pts(rows, |s| s.setpoint_deg);
    if !sp.is_empty() {
        a.lines
            .push(Line::new("set-point", sp, Rgb::BLACK).stroked(Stroke::Dashed));
    }
    a.legend = LegendAt::UpperLeft;
    let mut v = Panel::new("time (s)", "speed (deg/s)");
    v.x_bands = hold_bands(rows, false);
    v.lines.push(Line::new(
        "speed Δθ/Δt",
        pts(rows, |s| Some(s.speed_dps)),
        Rgb::GREEN,
    ));
    let mut u = Panel::new("time (s)", "PWM (%)");
    u.x_bands = hold_bands(rows, false);
    let has_pwm = rows.iter().any(|s| s.pwm_pct.is_finite());
    if has_pwm {
        u.lines.push(Line::new(
            "PWM command",
            pts(rows, |s| Some(s.pwm_pct)),
            Rgb::VERMILLION,
        ));
    }
    let mut panels = vec![a, v];
    if has_pwm {
        panels.push(u);
    }
    let port = rows.first().map_or(Port::A, |s| s.port);
    Ok(Figure {
        kind: FigureKind::Trace,
        title: match &ctx.angle_label {
            Some(a) => format!("{a}: angle, speed and PWM"),
            None => format!("Motor {port}: angle, speed and PWM"),
        },
        subtitle: subtitle(ctx, &format!("{} samples", rows.len())),
        panels,
        log_x: false,
        x_max: None,
    })
}
