//! The commands that need no brick: tuning rules from Ku and Tu, ZOH discretisation,
//! margins, and identification of a saved step log (nxtscope's own or
//! another tool's, through a column mapping).

use std::io::Write;

use serde_json::json;

use super::{CliError, IdentifyFileArgs, ModelArgs, StepModelArg, ZetaArg};
use crate::backend::sim::PAPER_BATTERY_V;
use crate::control::design;
use crate::control::ident::{self, Zeta};
use crate::control::lti::{self, Tf};
use crate::control::pid::PidGains;
use crate::control::tuning;
use crate::experiment::ExperimentKind;
use crate::import;

pub(super) fn emit(out: &mut dyn Write, v: &serde_json::Value) -> Result<(), CliError> {
    serde_json::to_writer(&mut *out, v)?;
    writeln!(out)?;
    Ok(())
}

/// `nxtscope tune --ku X --tu Y`.
pub(super) fn tune(ku: f64, tu: f64, json: bool, out: &mut dyn Write) -> Result<(), CliError> {
    let rows = tuning::rules(ku, tu)?;
    if json {
        return emit(
            out,
            &json!({ "ku_pct_per_deg": ku, "tu_s": tu, "rules": rows }),
        );
    }
    writeln!(
        out,
        "Ku = {ku} %/deg, Tu = {tu} s (gains in %/deg, %/(deg s), % s/deg)"
    )?;
    writeln!(
        out,
        "  {:<18} {:>8} {:>9} {:>8} {:>8} {:>8}",
        "rule", "Kp", "Ki", "Kd", "Ti [s]", "Td [s]"
    )?;
    let o = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    for r in &rows {
        writeln!(
            out,
            "  {:<18} {:>8.4} {:>9.4} {:>8.5} {:>8} {:>8}",
            r.rule,
            r.kp,
            r.ki,
            r.kd,
            o(r.ti_s),
            o(r.td_s)
        )?;
    }
    writeln!(
        out,
        "  (paper 000's tables print Ti and Td under K_I and K_D: they are times; Ki = Kp/Ti, Kd = Kp*Td)"
    )?;
    Ok(())
}

fn discrete(model: &ModelArgs) -> Result<Tf, CliError> {
    Ok(Tf::new(model.num.clone(), model.den.clone())?.c2d_zoh(model.ts)?)
}

/// `nxtscope c2d --num … --den … --ts …`.
pub(super) fn c2d(model: &ModelArgs, json: bool, out: &mut dyn Write) -> Result<(), CliError> {
    let d = discrete(model)?;
    if json {
        return emit(
            out,
            &json!({ "num": d.num(), "den": d.den(), "ts_s": model.ts }),
        );
    }
    let poly = |c: &[f64]| -> String {
        let n = c.len();
        c.iter()
            .enumerate()
            .map(|(i, x)| match n - 1 - i {
                0 => format!("{x:+.8}"),
                1 => format!("{x:+.8} z"),
                p => format!("{x:+.8} z^{p}"),
            })
            .collect::<Vec<_>>()
            .join(" ")
    };
    writeln!(out, "ZOH at Ts = {} s:", model.ts)?;
    writeln!(out, "  num: {}", poly(d.num()))?;
    writeln!(out, "  den: {}", poly(d.den()))?;
    Ok(())
}

/// `nxtscope emulate`: serve until SIGINT, SIGTERM or SIGHUP.
pub(super) fn emulate(
    link: Option<&std::path::Path>,
    config: crate::backend::nxt::emulate::EmulatorConfig,
    out: &mut dyn Write,
) -> Result<(), CliError> {
    let mut emu = crate::backend::nxt::emulate::Emulator::open(config)?;
    let path = emu.path().to_path_buf();
    // Before the path is said: a Ctrl-C as soon as a script has read it ends the serving
    // (and takes the link away) rather than killing the process with the link left.
    let stop = crate::engine::stop_on_signals().map_err(CliError::Signal)?;
    if let Some(link) = link {
        if std::fs::symlink_metadata(link).is_ok_and(|m| m.file_type().is_symlink()) {
            std::fs::remove_file(link).map_err(CliError::Stdout)?;
        }
        std::os::unix::fs::symlink(&path, link).map_err(|e| {
            CliError::BadInput(format!("cannot make the link {}: {e}", link.display()))
        })?;
    }
    writeln!(out, "{}", path.display())?;
    out.flush()?;
    let served = emu.serve(&stop);
    if let Some(link) = link {
        let _ = std::fs::remove_file(link);
    }
    Ok(served?)
}

/// `nxtscope probe`: every brick found, and what went wrong where none answered.
pub(super) fn probe(
    serial: &[std::path::PathBuf],
    json: bool,
    out: &mut dyn Write,
) -> Result<(), CliError> {
    use crate::backend::nxt::probe;
    let paths = if serial.is_empty() {
        probe::rfcomm_paths()
    } else {
        serial.to_vec()
    };
    let report = probe::probe(&paths);
    if json {
        emit(out, &json!(report))?;
    } else {
        for b in &report.bricks {
            writeln!(
                out,
                "{}: \"{}\" firmware {} (protocol {}), battery {:.2} V, Bluetooth {}",
                b.link, b.name, b.firmware, b.protocol, b.battery_v, b.bt_address
            )?;
        }
        for p in &report.problems {
            writeln!(out, "  {p}")?;
        }
    }
    if report.bricks.is_empty() {
        return Err(CliError::BadInput(
            "no NXT brick found (the reasons are listed above)".to_string(),
        ));
    }
    Ok(())
}

/// `nxtscope margins …`.
pub(super) fn margins(
    model: &ModelArgs,
    gains: Option<PidGains>,
    battery_v: f64,
    json: bool,
    out: &mut dyn Write,
) -> Result<(), CliError> {
    check_battery(battery_v)?;
    let plant = Tf::new(model.num.clone(), model.den.clone())?;
    let plant_d = plant.c2d_zoh(model.ts)?;
    let (continuous, discrete, what) = match gains {
        None => (
            Some(lti::margins(&plant)?),
            lti::margins(&plant_d)?,
            "the plant in a unity loop".to_string(),
        ),
        Some(g) => {
            let c = design::loop_pid_tf(g, battery_v, model.ts, 0.0)?;
            (
                None,
                lti::margins(&c.series(&plant_d)?)?,
                format!("the loop with Kp {} %/deg, Ki {}, Kd {}", g.kp, g.ki, g.kd),
            )
        }
    };
    if json {
        return emit(
            out,
            &json!({ "continuous": continuous, "discrete": discrete, "ts_s": model.ts }),
        );
    }
    let f = |x: Option<f64>, p: usize| x.map_or("none".to_string(), |x| format!("{x:.p$}"));
    writeln!(out, "margins of {what}:")?;
    let mut line = |label: &str, m: &lti::Margins| {
        writeln!(
            out,
            "  {label:<22} GM {}{} at {} rad/s, PM {} deg at {} rad/s, delay margin {} ms",
            f(m.gain_margin, 3),
            m.gain_margin
                .map_or(String::new(), |g| format!(" ({:.2} dB)", 20.0 * g.log10())),
            f(m.phase_crossover_rad_s, 3),
            f(m.phase_margin_deg, 2),
            f(m.gain_crossover_rad_s, 3),
            f(m.delay_margin_s.map(|d| d * 1e3), 1)
        )
    };
    if let Some(m) = &continuous {
        line("continuous", m)?;
    }
    line(&format!("ZOH at {} s", model.ts), &discrete)?;
    Ok(())
}

/// `nxtscope identify FILE`.
pub(super) fn identify_file(a: &IdentifyFileArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let (samples, mut source, experiment) = read_identify_input(a)?;
    let port = samples.first().map_or(crate::backend::Port::A, |s| s.port);
    let rows: Vec<_> = samples.iter().filter(|s| s.port == port).collect();
    let step =
        crate::experiment::recorded_step_at(&rows, a.power, a.step_at).map_err(|e| match e {
            crate::experiment::RecordedStepError::Contradicts { .. } => CliError::BadArg {
                name: "power",
                why: format!("{e} ({})", a.file.display()),
            },
            e => CliError::BadInput(format!("{}: {e}", a.file.display())),
        })?;
    super::run::merge(
        &mut source,
        &json!({
            "port": port, "rows": step.t_s.len(), "step_at_s": step.at_s, "step_found": step.found,
        }),
    );
    let power_pct = step.power_pct;
    let battery_v = a.battery.unwrap_or(step.mean_battery_v);
    let (t, angle) = (step.t_s, step.angle_deg);
    let step = IdentifiedStep {
        t_s: &t,
        angle_deg: &angle,
        power_pct,
        battery_v,
        at_s: step.at_s,
        found: step.found,
    };
    let choice = pick_model(a.model, experiment, &step)?;
    super::run::merge(&mut source, &json!({ "model_choice": &choice }));
    match choice.kind {
        ident::StepModelKind::Position => identify_position(a, &step, &source, &choice, out),
        ident::StepModelKind::Speed => identify_speed(a, &step, &source, &choice, out),
    }
}

/// The samples of `identify FILE`, its source for the JSON (file, format, mapping),
/// and the experiment of an nxtscope log's sidecar.
fn read_identify_input(
    a: &IdentifyFileArgs,
) -> Result<
    (
        Vec<crate::datalog::Sample>,
        serde_json::Value,
        Option<ExperimentKind>,
    ),
    CliError,
> {
    Ok(match a.import.map()? {
        Some(map) => {
            let battery_v = a.battery.unwrap_or(PAPER_BATTERY_V);
            let samples = import::read_mapped(&a.file, &map, crate::backend::Port::A, battery_v)?;
            let source = json!({
                "file": a.file.display().to_string(),
                "format": "foreign",
                "time_col": map.time_col, "angle_col": map.angle_col, "pwm_col": map.pwm_col,
                "time_unit": map.time_unit, "angle_unit": map.angle_unit,
                "battery_assumed": a.battery.is_none(),
            });
            (samples, source, None)
        }
        None => {
            let samples = super::read_nxtscope_log(&a.file)?;
            let mut source = json!({ "file": a.file.display().to_string(), "format": "nxtscope" });
            let experiment = logged_experiment(&a.file);
            if let Some(kind) = experiment {
                super::run::merge(&mut source, &json!({ "experiment": kind }));
            }
            (samples, source, experiment)
        }
    })
}

/// The step `identify FILE` found: times from the step (s), angles (deg), its PWM (%)
/// and battery (V).
struct IdentifiedStep<'a> {
    t_s: &'a [f64],
    angle_deg: &'a [f64],
    power_pct: f64,
    battery_v: f64,
    /// When the step came in the log's time (s), and how that was found.
    at_s: f64,
    found: crate::experiment::StepFound,
}

impl IdentifiedStep<'_> {
    /// Where the step is, and how it was found, for the summary.
    fn where_text(&self) -> String {
        use crate::experiment::StepFound;
        let how = match self.found {
            StepFound::Pwm => "its PWM's first non-zero row".to_string(),
            StepFound::Given => "--step-at".to_string(),
            StepFound::Motion { moving_at_s } => format!(
                "found in the motion: the last row at rest before it moves for certain at \
                 {moving_at_s} s (--step-at overrides)"
            ),
        };
        format!("  the step at {} s: {how}", self.at_s)
    }
}

/// The experiment of an nxtscope log, from its sidecar (none if it has none).
fn logged_experiment(csv: &std::path::Path) -> Option<ExperimentKind> {
    let sidecar = crate::datalog::read_sidecar(&crate::datalog::sidecar_path(csv)).ok()?;
    sidecar.experiment.parse().ok()
}

/// `--model`, with auto decided by the log's experiment (an identification run) or by
/// the data ([`ident::choose_model`]).
fn pick_model(
    arg: StepModelArg,
    experiment: Option<ExperimentKind>,
    step: &IdentifiedStep<'_>,
) -> Result<ident::ModelChoice, CliError> {
    let given = |kind, why: &str| ident::ModelChoice {
        kind,
        why: why.to_string(),
        position_rmse_deg: None,
        speed_rmse_deg: None,
    };
    Ok(match (arg, experiment) {
        (StepModelArg::Position, _) => given(ident::StepModelKind::Position, "--model position"),
        (StepModelArg::Speed, _) => given(ident::StepModelKind::Speed, "--model speed"),
        (StepModelArg::Auto, Some(ExperimentKind::SpeedIdentify)) => given(
            ident::StepModelKind::Speed,
            "the log is a speed-identify run (its sidecar)",
        ),
        (StepModelArg::Auto, Some(ExperimentKind::Identify)) => given(
            ident::StepModelKind::Position,
            "the log is an identify run (its sidecar)",
        ),
        (StepModelArg::Auto, _) => {
            ident::choose_model(step.t_s, step.angle_deg, step.power_pct, step.battery_v)?
        }
    })
}

/// Paper 000's position model of the step.
fn identify_position(
    a: &IdentifyFileArgs,
    step: &IdentifiedStep<'_>,
    source: &serde_json::Value,
    choice: &ident::ModelChoice,
    out: &mut dyn Write,
) -> Result<(), CliError> {
    let zeta = match a.zeta {
        ZetaArg::Fixed => Zeta::Fixed1,
        ZetaArg::Free => Zeta::Free,
    };
    let (t, angle) = (step.t_s, step.angle_deg);
    let (power_pct, battery_v) = (step.power_pct, step.battery_v);
    let fit = ident::fit_position_step(t, angle, power_pct, battery_v, zeta)?;
    let v = json!({
        "model_kind": ident::StepModelKind::Position,
        "model": fit.model,
        "initial_k_rad_per_s_per_v": fit.initial_k_rad_per_s_per_v,
        "iterations": fit.iterations,
        "power_pct": power_pct,
        "battery_v": battery_v,
        "source": source,
        "residual_deg": fit.residual_deg,
    });
    if a.json {
        return emit(out, &v);
    }
    let m = &fit.model;
    writeln!(
        out,
        "{}: {} samples of a {power_pct} % step at {battery_v:.2} V",
        a.file.display(),
        t.len()
    )?;
    writeln!(out, "{}", step.where_text())?;
    writeln!(out, "  position model (paper 000): {}", choice.why)?;
    writeln!(
        out,
        "  model: theta/V = K wn^2/(s(s^2 + 2 zeta wn s + wn^2)), K = {:.4} rad/s/V = {:.3} deg/s/%, wn = {:.2} rad/s, zeta = {:.3}",
        m.k_rad_per_s_per_v, m.k_dps_per_pct, m.wn_rad_per_s, m.zeta
    )?;
    let (num, den) = m.num_den_rad_per_v();
    writeln!(
        out,
        "  = {:.1} / (s^3 + {:.2} s^2 + {:.1} s)",
        num[0], den[1], den[2]
    )?;
    let worst = fit.residual_deg.iter().fold(0.0f64, |w, r| w.max(r.abs()));
    writeln!(
        out,
        "  fit RMSE {:.3} deg, worst residual {worst:.2} deg; the paper's first estimate K = theta/(t V) = {:.4}",
        m.rmse_deg, fit.initial_k_rad_per_s_per_v
    )?;
    Ok(())
}

/// Paper 001's first-order speed model of the step: K and τ by least squares on the
/// angle and by the 63.2 % point, K per % of the step and in the paper's ÷100 convention.
fn identify_speed(
    a: &IdentifyFileArgs,
    step: &IdentifiedStep<'_>,
    source: &serde_json::Value,
    choice: &ident::ModelChoice,
    out: &mut dyn Write,
) -> Result<(), CliError> {
    let fit = ident::fit_speed_step(step.t_s, step.angle_deg, step.power_pct)?;
    let paper_k = |m: &ident::SpeedModel| m.steady_rpm / 100.0;
    let v = json!({
        "model_kind": ident::StepModelKind::Speed,
        "least_squares": fit.least_squares,
        "point_632": fit.point_632,
        "paper_k_rpm_per_100": paper_k(&fit.least_squares),
        "note": ident::PAPER_001_NOTE,
        "power_pct": step.power_pct,
        "battery_v": step.battery_v,
        "source": source,
    });
    if a.json {
        return emit(out, &v);
    }
    writeln!(
        out,
        "{}: {} samples of a {} % step at {:.2} V",
        a.file.display(),
        step.t_s.len(),
        step.power_pct,
        step.battery_v
    )?;
    writeln!(out, "{}", step.where_text())?;
    writeln!(out, "  first-order speed model (paper 001): {}", choice.why)?;
    for (label, m) in [
        ("least squares", &fit.least_squares),
        ("63.2 % point", &fit.point_632),
    ] {
        writeln!(
            out,
            "  {label}: speed/PWM = K/(tau s + 1), K = {:.3} rpm/% (the paper's /100: {:.3}), \
             tau = {:.4} s, steady {:.1} rpm, RMSE {:.2} rpm",
            m.k_rpm_per_pct,
            paper_k(m),
            m.tau_s,
            m.steady_rpm,
            m.rmse_rpm
        )?;
    }
    writeln!(out, "  note: {}", ident::PAPER_001_NOTE)?;
    Ok(())
}

/// `--battery`: a positive voltage, in volts.
pub(super) fn check_battery(battery_v: f64) -> Result<(), CliError> {
    if battery_v.is_finite() && battery_v > 0.0 {
        Ok(())
    } else {
        Err(CliError::BadArg {
            name: "battery",
            why: format!("{battery_v} V must be a positive voltage"),
        })
    }
}
