//! `nxtscope run …`: build the simulated brick and the experiment, run the engine with
//! the datalog on its own thread, analyse the run (step metrics, fits, prediction), write
//! the sidecar whatever happened, and print the summary.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::json;

use super::{CliError, CommonRunArgs, ModelArgs, PidArgs, RunCommand, SpecArgs, ZetaArg};
use crate::backend::link::PeriodChoice;
use crate::backend::sim::SimConfig;
use crate::backend::{BackendSpec, Port};
use crate::control::design;
use crate::control::ident::{self, PositionModel, SpeedModel, Zeta};
use crate::control::lti::Tf;
use crate::control::metrics::{self, DesignSpec, SpecCheck, StepMetrics};
use crate::control::pid::{DerivativeOn, PidConfig, PidError, PidGains};
use crate::control::relay::RelayConfig;
use crate::control::step_stream::StepMetricsStream;
use crate::datalog::{self, DatalogError, DatalogWriter, Sample, Sidecar};
use crate::engine::{
    self, Clock, DecimatingSink, EngineConfig, EngineError, RunReport, SampleSink, ThreadedSink,
};
use crate::experiment::fmt_opt;
use crate::experiment::{
    CrossCoupledConfig, CrossCoupledExperiment, Experiment, ExperimentKind, ExperimentResults,
    PositionExperiment, RelayExperiment, SpeedRegExperiment, StepExperiment, ZnSearchConfig,
    ZnSearchExperiment,
};
use crate::figure::build::RunOf;

/// A time trace: (t s, value).
type Trace = (Vec<f64>, Vec<f64>);

/// What to compute from the samples once the run is over.
enum Analysis {
    None,
    /// Speed regulation with the firmware regulator's gains set first.
    RegPid([u8; 3]),
    /// Relay and oscillation search must have found Ku.
    NeedsKu,
    Position {
        setpoint_deg: f64,
        spec: SpecArgs,
    },
    Identify {
        power_pct: f64,
        zeta: Zeta,
    },
    SpeedIdentify {
        power_pct: f64,
    },
    Validate {
        setpoint_deg: f64,
        /// The loop's PID as the run runs it (gains, derivative, filter).
        pid: PidConfig,
        model: ModelArgs,
        spec: SpecArgs,
    },
}

/// Lab 4's prediction of a validation run, (t s, angle deg) from the step: as the motor
/// runs it (the actuator as it is), and as the linear model has it (`None`: unstable).
struct Prediction {
    actuated: Trace,
    linear: Option<Trace>,
}

/// The longest identification run: the fit keeps its step's trace in memory (24 bytes a
/// tick), which for a step of the paper's seconds is nothing and for a day would not be.
const IDENTIFY_MAX_S: f64 = 600.0;

/// The most rows kept for `--figure` (about 8 MB): a longer run's figure is drawn from
/// every second, fourth, … tick ([`DecimatingSink`]).
const FIGURE_MAX_ROWS: usize = 50_000;

/// What a run keeps of its samples for the analysis and the figure: in memory bounded
/// whatever the run's length, but for identification's own step (a run of at most
/// [`IDENTIFY_MAX_S`]).
struct Kept {
    port: Port,
    /// Position and validation: the step metrics, streamed.
    step: Option<StepMetricsStream>,
    /// Validation: the samples at ±100 % PWM, and the first two times (the period).
    saturated: u64,
    first_t: (Option<f64>, Option<f64>),
    /// The first sample's battery (identification's voltage).
    battery_v: Option<f64>,
    /// Identification: (t s, angle deg) of the port.
    trace: Option<(Vec<f64>, Vec<f64>)>,
    /// `--figure`: the samples of every port, thinned to a bound.
    figure: Option<DecimatingSink>,
}

impl Kept {
    fn for_run(analysis: &Analysis, port: Port, figure: bool) -> Kept {
        let step = match analysis {
            Analysis::Position { setpoint_deg, spec } => {
                Some(StepMetricsStream::new(0.0, 0.0, *setpoint_deg, spec.band))
            }
            Analysis::Validate {
                setpoint_deg, spec, ..
            } => Some(StepMetricsStream::new(0.0, 0.0, *setpoint_deg, spec.band)),
            _ => None,
        };
        let trace = matches!(
            analysis,
            Analysis::Identify { .. } | Analysis::SpeedIdentify { .. }
        )
        .then(|| (Vec::new(), Vec::new()));
        Kept {
            port,
            step,
            saturated: 0,
            first_t: (None, None),
            battery_v: None,
            trace,
            figure: figure.then(|| DecimatingSink::new(FIGURE_MAX_ROWS)),
        }
    }

    /// The time between the port's first two samples, s (0 with fewer).
    fn period_s(&self) -> f64 {
        match self.first_t {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}

impl SampleSink for Kept {
    fn push(&mut self, sample: &Sample) -> Result<(), DatalogError> {
        if let Some(f) = &mut self.figure {
            f.push(sample)?;
        }
        if sample.port != self.port {
            return Ok(());
        }
        self.battery_v.get_or_insert(sample.battery_v);
        match self.first_t {
            (None, _) => self.first_t.0 = Some(sample.t_s),
            (Some(_), None) => self.first_t.1 = Some(sample.t_s),
            _ => {}
        }
        if sample.pwm_pct.abs() >= 100.0 {
            self.saturated += 1;
        }
        if let Some(step) = &mut self.step {
            step.push(sample.t_s, sample.angle_deg);
        }
        if let Some((t, a)) = &mut self.trace {
            t.push(sample.t_s);
            a.push(sample.angle_deg);
        }
        Ok(())
    }
}

/// The PID of `--kp/--ki/--kd` (checked against the lab's ranges before anything runs),
/// `--d-on-measurement` and `--d-filter`.
fn pid_config(p: &PidArgs) -> Result<PidConfig, CliError> {
    let gains = PidGains {
        kp: p.kp,
        ki: p.ki,
        kd: p.kd,
    };
    crate::control::pid::check_lab_gains(gains).map_err(|e| {
        let name = match &e {
            PidError::OutOfLabRange { name: "Ki", .. } => "ki",
            PidError::OutOfLabRange { name: "Kd", .. } => "kd",
            _ => "kp",
        };
        CliError::BadArg {
            name,
            why: e.to_string(),
        }
    })?;
    let mut config = PidConfig::new(gains);
    config.derivative_on = if p.d_on_measurement {
        DerivativeOn::Measurement
    } else {
        DerivativeOn::Error
    };
    config.derivative_filter_s = p.d_filter;
    config.setpoint_weight = p.sp_weight;
    crate::control::pid::Pid::new(config).map_err(|e| {
        let name = match e {
            PidError::BadFilter { .. } => "d-filter",
            PidError::BadSetpointWeight { .. } => "sp-weight",
            _ => "kp",
        };
        CliError::BadArg {
            name,
            why: e.to_string(),
        }
    })?;
    Ok(config)
}

/// `--max-overshoot/--max-settling/--max-rise` and `--band`, checked before the run.
fn check_spec(spec: &SpecArgs) -> Result<(), CliError> {
    design_spec(spec).validate()?;
    metrics::check_band(spec.band)?;
    Ok(())
}

/// The spec's limits as the metrics check them.
fn design_spec(spec: &SpecArgs) -> DesignSpec {
    DesignSpec {
        max_overshoot_pct: spec.max_overshoot,
        max_settling_time_s: spec.max_settling,
        max_rise_time_s: spec.max_rise,
    }
}

type Plan = (Box<dyn Experiment>, CommonRunArgs, f64, Analysis);

/// An identification run's duration: `default_s` unless given, at most [`IDENTIFY_MAX_S`].
fn identify_duration(given_s: Option<f64>, default_s: f64) -> Result<f64, CliError> {
    let d = given_s.unwrap_or(default_s);
    if d > IDENTIFY_MAX_S {
        return Err(CliError::BadArg {
            name: "duration",
            why: format!(
                "{d} s: identification fits one step of a few seconds, and keeps it in \
                 memory to do so; give at most {IDENTIFY_MAX_S} s"
            ),
        });
    }
    Ok(d)
}

fn plan(cmd: RunCommand) -> Result<Plan, CliError> {
    use ExperimentKind as K;
    Ok(match cmd {
        RunCommand::Step { power, common } => {
            let e = StepExperiment::new(common.port, power)?;
            plan_of(e, common, 10.0, Analysis::None)
        }
        RunCommand::SpeedReg {
            speed,
            reg_pid,
            common,
        } => {
            let e = SpeedRegExperiment::new(common.port, speed)?;
            plan_of(e, common, 10.0, Analysis::RegPid(reg_pid_triple(&reg_pid)?))
        }
        RunCommand::Position {
            pid,
            setpoint,
            spec,
            common,
        } => {
            check_spec(&spec)?;
            let e = PositionExperiment::new(common.port, setpoint, pid_config(&pid)?)?;
            let setpoint_deg = setpoint;
            plan_of(e, common, 10.0, Analysis::Position { setpoint_deg, spec })
        }
        RunCommand::Relay {
            amplitude,
            hysteresis,
            setpoint,
            excursion,
            common,
        } => {
            let config = relay_config(amplitude, hysteresis, excursion);
            let e = RelayExperiment::new(common.port, setpoint, config)?;
            plan_of(e, common, 30.0, Analysis::NeedsKu)
        }
        RunCommand::ZnSearch {
            kp_start,
            factor,
            step,
            level,
            common,
        } => {
            let config = zn_config(kp_start, factor, step, level);
            let e = ZnSearchExperiment::new(common.port, config)?;
            plan_of(e, common, 300.0, Analysis::NeedsKu)
        }
        RunCommand::Identify {
            power,
            zeta,
            common,
        } => plan_identify(power, K::Identify, common, Some(zeta))?,
        RunCommand::SpeedIdentify { power, common } => {
            plan_identify(power, K::SpeedIdentify, common, None)?
        }
        RunCommand::Validate {
            pid,
            setpoint,
            spec,
            model,
            common,
        } => plan_validate(&pid, setpoint, spec, model, common)?,
        RunCommand::CrossCoupled {
            power,
            kl,
            kr,
            rest,
            common,
        } => {
            let run_s = common.duration.unwrap_or(1.5);
            let e = CrossCoupledExperiment::new(cross_config(power, run_s, rest, kl, kr))?;
            let d = e.total_s();
            (Box::new(e), common, d, Analysis::None)
        }
    })
}

/// A plan of `e` for `--duration`, else `default_s`.
fn plan_of(
    e: impl Experiment + 'static,
    common: CommonRunArgs,
    default_s: f64,
    analysis: Analysis,
) -> Plan {
    let d = common.duration.unwrap_or(default_s);
    (Box::new(e), common, d, analysis)
}

/// Lab 3's step (`zeta`: the position model's, `Some`) or paper 001's (`None`): a step
/// of `power` for at most [`IDENTIFY_MAX_S`], named `kind`.
fn plan_identify(
    power: i32,
    kind: ExperimentKind,
    common: CommonRunArgs,
    zeta: Option<ZetaArg>,
) -> Result<Plan, CliError> {
    let default_s = if zeta.is_some() { 10.0 } else { 1.0 };
    let d = identify_duration(common.duration, default_s)?;
    ident::check_command(f64::from(power))?;
    let e = StepExperiment::new(common.port, power)?.with_name(kind);
    let power_pct = f64::from(power);
    let a = match zeta {
        Some(ZetaArg::Fixed) => Analysis::Identify {
            power_pct,
            zeta: Zeta::Fixed1,
        },
        Some(ZetaArg::Free) => Analysis::Identify {
            power_pct,
            zeta: Zeta::Free,
        },
        None => Analysis::SpeedIdentify { power_pct },
    };
    Ok((Box::new(e), common, d, a))
}

/// Lab 4's validation: the position loop with the designed gains, and what the model
/// predicts for them.
fn plan_validate(
    pid: &PidArgs,
    setpoint: f64,
    spec: SpecArgs,
    model: ModelArgs,
    common: CommonRunArgs,
) -> Result<Plan, CliError> {
    let config = pid_config(pid)?;
    check_spec(&spec)?;
    let e =
        PositionExperiment::new(common.port, setpoint, config)?.with_name(ExperimentKind::Validate);
    let a = Analysis::Validate {
        setpoint_deg: setpoint,
        pid: config,
        model,
        spec,
    };
    Ok(plan_of(e, common, 10.0, a))
}

/// The relay test's options.
fn relay_config(amplitude_pct: f64, hysteresis_deg: f64, excursion_limit_deg: f64) -> RelayConfig {
    RelayConfig {
        amplitude_pct,
        hysteresis_deg,
        excursion_limit_deg,
        ..RelayConfig::default()
    }
}

/// `--reg-pid P,I,D` as the three IO-map bytes.
fn reg_pid_triple(reg_pid: &[u8]) -> Result<[u8; 3], CliError> {
    reg_pid.try_into().map_err(|_| CliError::BadArg {
        name: "reg-pid",
        why: format!("give three values P,I,D (0..255), not {reg_pid:?}"),
    })
}

/// The oscillation search's options; its excursion limit is 4 steps (at least one
/// step and a degree).
fn zn_config(kp_start: f64, factor: f64, step_deg: f64, level_s: f64) -> ZnSearchConfig {
    ZnSearchConfig {
        kp_start,
        factor,
        step_deg,
        level_s,
        excursion_deg: (4.0 * step_deg).max(step_deg + 1.0),
        ..ZnSearchConfig::default()
    }
}

/// Paper 001's two runs: each `run_s` at `power_pct`, `rest_s` apart, with the
/// coupling gains.
fn cross_config(power_pct: f64, run_s: f64, rest_s: f64, kl: f64, kr: f64) -> CrossCoupledConfig {
    CrossCoupledConfig {
        power_pct,
        run_s,
        rest_s,
        k_l_pct_per_deg: kl,
        k_r_pct_per_deg: kr,
        ..CrossCoupledConfig::default()
    }
}

pub(super) fn run_experiment(cmd: RunCommand, stdout: &mut dyn Write) -> Result<(), CliError> {
    let (mut experiment, common, duration_s, analysis) = plan(cmd)?;
    let c = &common;
    check_run_args(c, duration_s)?;
    let (mut brick, pace) = open_brick(c, experiment.as_ref(), &analysis)?;
    // Check what the analysis needs before anything runs or any file is made.
    let prediction = prediction_for(&analysis, &pace, duration_s)?;
    let run = record(
        brick.as_mut(),
        experiment.as_mut(),
        c,
        &pace,
        duration_s,
        &analysis,
    )?;
    let info = brick.info();
    let mut sidecar = run_sidecar(c, experiment.as_ref(), &info, &pace, duration_s, &analysis);
    let sidecar_path = datalog::sidecar_path(&run.csv_path);
    let links = || Links {
        link: brick.link_stats(),
        link_check: pace.link,
    };
    // Analyse; a failure here is reported like a failed run, after the sidecar.
    let analysed = run.outcome.map_err(CliError::from).and_then(|report| {
        let results = experiment.results();
        let extra = analyse(&analysis, &run.kept, &report, &results, prediction.as_ref())?;
        Ok((report, extra))
    });
    fill_sidecar(
        &mut sidecar,
        &analysed,
        &experiment.results(),
        run.rows,
        links(),
    );
    let side = datalog::write_sidecar(&sidecar_path, &sidecar);
    let (report, extra) = settle(analysed, side, &run.csv_path)?;

    if let Some(path) = &c.figure {
        let name = experiment.name();
        let to = (path.as_path(), super::existing(c.force));
        write_figure(to, &run.kept, &sidecar, &run.csv_path, name, c.port)?;
    }
    let results = experiment.results();
    let readable = Readable {
        name: experiment.name(),
        backend: &info.name,
        profile: info.profile.as_deref(),
        csv: &run.csv_path,
        figure: c.figure.as_deref(),
        link: brick.link_stats(),
        period_auto: c.period_ms == PeriodChoice::Auto,
        results: &results,
        analysed: &extra,
    };
    say_done(
        stdout,
        c,
        &readable,
        (&report, &pace),
        (&sidecar_path, links()),
    )?;
    if report.stopped {
        return Err(CliError::Interrupted {
            out: run.csv_path,
            signal: engine::stop_signal(),
        });
    }
    Ok(())
}

/// A finished run's summary on stdout: one JSON object (`--json`) or the readable one.
fn say_done(
    stdout: &mut dyn Write,
    c: &CommonRunArgs,
    r: &Readable<'_>,
    (report, pace): (&RunReport, &Pace),
    (sidecar_path, links): (&Path, Links),
) -> Result<(), CliError> {
    if !c.json {
        return write_readable(stdout, r, report, pace);
    }
    let mut summary = summary_json(r.name, r.csv, sidecar_path, report, c, pace);
    let about = SummaryRecord {
        figure: c.figure.as_ref().map(|p| p.display().to_string()),
        backend: r.backend,
        profile: r.profile,
        links,
    };
    merge(&mut summary, &json!(about));
    merge(&mut summary, &json!(r.analysed));
    serde_json::to_writer(&mut *stdout, &summary)?;
    writeln!(stdout)?;
    Ok(())
}

/// Lab 4's prediction for a validation run (`None` for the other runs), worked out
/// before the run so that a model that cannot predict is said before anything moves.
fn prediction_for(
    analysis: &Analysis,
    pace: &Pace,
    duration_s: f64,
) -> Result<Option<Prediction>, CliError> {
    let Analysis::Validate {
        setpoint_deg,
        pid,
        model,
        ..
    } = analysis
    else {
        return Ok(None);
    };
    predict(model, *pid, pace, *setpoint_deg, duration_s).map(Some)
}

/// A run as the engine ended it: its datalog (written, or as far as it got), the rows
/// in it, what the analysis keeps, and the engine's outcome.
struct Recorded {
    csv_path: PathBuf,
    rows: u64,
    kept: Kept,
    outcome: Result<RunReport, EngineError>,
}

/// Run the experiment on the brick for `duration_s`, every sample to the datalog (on a
/// thread of its own, so a slow disk never delays a tick) and to what the analysis keeps.
fn record(
    brick: &mut dyn crate::backend::Backend,
    experiment: &mut dyn Experiment,
    c: &CommonRunArgs,
    pace: &Pace,
    duration_s: f64,
    analysis: &Analysis,
) -> Result<Recorded, CliError> {
    let (csv_path, writer) = open_log(c, experiment.name(), pace)?;
    let mut log = ThreadedSink::spawn(writer).map_err(CliError::Thread)?;
    let mut kept = Kept::for_run(analysis, c.port, c.figure.is_some());
    let stop = engine::stop_on_signals().map_err(CliError::Signal)?;
    let engine_config = EngineConfig {
        period_s: pace.period_ms / 1000.0,
        duration_s,
        clock: if pace.realtime {
            Clock::Real
        } else {
            Clock::Virtual
        },
        stop,
        health: Default::default(),
    };
    let outcome = {
        let mut sinks: [&mut dyn SampleSink; 2] = [&mut log, &mut kept];
        engine::run(brick, experiment, &engine_config, &mut sinks)
    };
    let (writer, log_result) = log.finish();
    let rows = writer.as_ref().map_or(0, DatalogWriter::rows);
    // A datalog failure that the engine did not see yet (the last rows) fails the run.
    let outcome = match (outcome, log_result) {
        (Ok(report), Err(source)) => Err(EngineError::Datalog {
            t_s: report.end_s,
            source,
        }),
        (outcome, _) => outcome,
    };
    Ok(Recorded {
        csv_path,
        rows,
        kept,
        outcome,
    })
}

/// The sidecar's results: the report and the analysis, or the failure with as much as
/// the experiment found and the link as it was, for whoever reads why the run failed.
fn fill_sidecar(
    sidecar: &mut Sidecar,
    analysed: &Result<(RunReport, Analysed), CliError>,
    results: &ExperimentResults,
    rows: u64,
    links: Links,
) {
    match analysed {
        Ok((report, extra)) => {
            sidecar.results = report.results.clone();
            merge(&mut sidecar.results, &json!(extra));
            let done = RunRecord {
                loop_stats: report.loop_stats,
                links,
                samples: report.samples,
                stopped_early: report.stopped,
            };
            merge(&mut sidecar.results, &json!(done));
        }
        Err(e) => {
            sidecar.results = json!(FailedRecord {
                error: e.to_string(),
                samples: rows,
            });
            merge(&mut sidecar.results, &json!(results));
            merge(&mut sidecar.results, &json!(links));
        }
    }
}

/// The run's own failure (a full disk's datalog error, say) is the first thing said; a
/// sidecar that could not be written either comes after it.
fn settle(
    analysed: Result<(RunReport, Analysed), CliError>,
    side: Result<(), datalog::DatalogError>,
    csv_path: &Path,
) -> Result<(RunReport, Analysed), CliError> {
    match (analysed, side) {
        (Ok(done), Ok(())) => Ok(done),
        (Ok(_), Err(side)) => Err(side.into()),
        (Err(e), Ok(())) => Err(CliError::RunFailed {
            out: csv_path.to_path_buf(),
            source: Box::new(e),
        }),
        (Err(e), Err(side)) => Err(CliError::RunFailed {
            out: csv_path.to_path_buf(),
            source: Box::new(CliError::BadInput(format!(
                "{e}; the sidecar could not be written either: {side}"
            ))),
        }),
    }
}

/// What can be said wrong about a run's arguments before the brick is opened and any
/// file is made: the figure's name, the period, simulator-only options on a brick, the
/// duration and the holds.
fn check_run_args(c: &CommonRunArgs, duration_s: f64) -> Result<(), CliError> {
    engine::check_duration(duration_s).map_err(|e| CliError::BadArg {
        name: "duration",
        why: e.to_string(),
    })?;
    if let Some(f) = &c.figure {
        // A figure name that cannot be written is said before the motor moves.
        crate::figure::check_out(f, super::existing(c.force))?;
    }
    if let PeriodChoice::Ms(ms) = c.period_ms {
        if !(ms.is_finite() && (1.0..=1000.0).contains(&ms)) {
            return Err(CliError::BadArg {
                name: "period-ms",
                why: format!("{ms} ms: a run's loop runs at 1 to 1000 ms"),
            });
        }
        // Said before the brick is opened and anything is written.
        if ms / 1000.0 > duration_s {
            return Err(CliError::BadArg {
                name: "period-ms",
                why: format!("{ms} ms is longer than the run ({duration_s} s)"),
            });
        }
    }
    // A brick is the brick it is: what only the simulator can change is refused, named.
    let given = c.sim_only_given();
    if c.backend != BackendSpec::Sim && !given.is_empty() {
        return Err(CliError::SimOnly {
            backend: c.backend.clone(),
            options: given,
        });
    }
    for h in &c.hold {
        if h.start_s >= duration_s {
            return Err(CliError::BadArg {
                name: "hold",
                why: format!(
                    "{}..{} starts after the run ends at {duration_s} s",
                    h.start_s, h.end_s
                ),
            });
        }
    }
    Ok(())
}

/// Open the run's brick for its loop (a brick's link timed, a period it cannot hold
/// refused) and settle the run's pace: its period, clock and battery; the firmware's
/// regulator gains set first for lab 1.
fn open_brick(
    c: &CommonRunArgs,
    experiment: &dyn Experiment,
    analysis: &Analysis,
) -> Result<(Box<dyn crate::backend::Backend>, Pace), CliError> {
    let sim_config = SimConfig {
        profile: c.profile().profile(),
        battery_v: c.battery_v(),
        friction: c.friction,
        noise_deg: c.noise_deg(),
        seed: c.seed(),
        holds: c.hold.iter().map(|h| (c.port, *h)).collect(),
        actuation_delay_ms: c.link_delay_ms.unwrap_or(0),
    };
    let opened =
        crate::backend::open_for_loop(&c.backend, sim_config, c.period_ms, experiment.ports())?;
    let mut brick = opened.backend;
    let pace = Pace {
        period_ms: opened.period_ms,
        // Any brick lives in real time: only the simulator can run in virtual time.
        realtime: c.realtime || !brick.info().simulated,
        simulated: brick.info().simulated,
        link: opened.link,
        // The battery the prediction and the sidecar use: on a brick, the one measured.
        battery_v: if brick.info().simulated {
            c.battery_v()
        } else {
            brick.battery_v()?
        },
    };
    if let Analysis::RegPid(pid) = *analysis
        && pid != [96, 32, 32]
    {
        brick.set_regulator_pid(c.port, pid)?;
    }
    Ok((brick, pace))
}

/// The run's datalog: `--out` (never over a file, its sidecar's name free too) or a new
/// timestamped file in the logs folder; flushed every row on a brick.
fn open_log(
    c: &CommonRunArgs,
    name: crate::experiment::ExperimentKind,
    pace: &Pace,
) -> Result<(std::path::PathBuf, DatalogWriter<std::fs::File>), CliError> {
    let (csv_path, writer) = match &c.out {
        Some(path) => {
            if path.is_dir() {
                return Err(CliError::BadArg {
                    name: "out",
                    why: format!("{} is a folder: give a file name", path.display()),
                });
            }
            // The sidecar must be free too, before anything runs.
            // (`check_free` refuses a dangling symbolic link too, which `exists` misses.)
            datalog::check_free(&datalog::sidecar_path(path))?;
            (path.clone(), DatalogWriter::create(path)?)
        }
        None => datalog::create_timestamped(&c.logs, name.as_str())?,
    };
    let mut writer = writer;
    // On a brick every row is handed to the OS as it is made: a SIGKILL then loses at
    // most the tick in progress (about 0.8 µs a row more).
    writer.set_flush_every_row(!pace.simulated);
    let mut writer = writer;
    // On a brick every row is handed to the OS as it is made: a SIGKILL then loses at
    // most the tick in progress (about 0.8 µs a row more).
    writer.set_flush_every_row(!pace.simulated);
    Ok((csv_path, writer))
}

/// The run's sidecar before its results: what ran, on what, at what pace, with the
/// experiment's parameters and the run's own (duration, battery, the simulator's
/// settings, holds, the settling band and the validation's model, for `plot`).
fn run_sidecar(
    c: &CommonRunArgs,
    experiment: &dyn Experiment,
    info: &crate::backend::BackendInfo,
    pace: &Pace,
    duration_s: f64,
    analysis: &Analysis,
) -> Sidecar {
    let mut sidecar = Sidecar::new(
        experiment.name().as_str(),
        info.name.clone(),
        pace.period_ms,
        pace.realtime,
    );
    sidecar.profile = info.profile.clone();
    sidecar.firmware = info.firmware.clone();
    sidecar.seed = pace.simulated.then(|| c.seed());
    sidecar.ports = experiment.ports().to_vec();
    sidecar.params = experiment.params();
    let simulated = pace.simulated.then(|| SimParams {
        friction: c.friction,
        noise_deg: c.noise_deg(),
        link_delay_ms: c.link_delay_ms.unwrap_or(0),
    });
    let run_params = RunParamsRecord {
        duration_s,
        // On a brick, the battery it measured; the rest is the simulator's alone.
        battery_v: pace.battery_v,
        simulated,
        hold_s: c.hold.iter().map(|h| [h.start_s, h.end_s]).collect(),
        // The settling band the metrics use, so that `plot` draws the same band.
        band: match analysis {
            Analysis::Position { spec, .. } => Some(spec.band),
            _ => None,
        },
        // The model the prediction came from, so that `plot` can draw it again.
        model: match analysis {
            Analysis::Validate { model, .. } => Some(ModelRecord {
                num: &model.num,
                den: &model.den,
                ts_s: model.ts,
                units: "rad/V",
            }),
            _ => None,
        },
    };
    merge(&mut sidecar.params, &json!(run_params));
    sidecar
}

/// `--figure`: the run's figure, drawn from the samples kept for it, written to `path`.
fn write_figure(
    (path, existing): (&Path, crate::figure::Existing),
    kept: &Kept,
    sidecar: &Sidecar,
    csv_path: &Path,
    name: crate::experiment::ExperimentKind,
    port: Port,
) -> Result<(), CliError> {
    let kind = crate::figure::build::auto_kind(RunOf::Experiment(name));
    let samples = kept
        .figure
        .as_ref()
        .map(DecimatingSink::samples)
        .unwrap_or_default();
    crate::figure::build::Context::from_sidecar(Some(sidecar), csv_path)
        .and_then(|ctx| crate::figure::build::figure(kind, &samples, port, &ctx))
        .and_then(|f| crate::figure::save(&f, path, crate::figure::DEFAULT_SIZE_PX, existing))
        .map_err(|e| CliError::RunFailed {
            out: csv_path.to_path_buf(),
            source: Box::new(e.into()),
        })?;
    Ok(())
}

/// What a run adds to its experiment's parameters in the sidecar.
#[derive(Serialize)]
struct RunParamsRecord<'a> {
    duration_s: f64,
    battery_v: f64,
    #[serde(flatten)]
    simulated: Option<SimParams>,
    hold_s: Vec<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    band: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    model: Option<ModelRecord<'a>>,
}

/// The simulator's settings of a run (the simulator alone has them).
#[derive(Serialize)]
struct SimParams {
    friction: bool,
    noise_deg: f64,
    link_delay_ms: u32,
}

/// A validation's model, as `plot` reads it back.
#[derive(Serialize)]
struct ModelRecord<'a> {
    num: &'a [f64],
    den: &'a [f64],
    ts_s: f64,
    units: &'static str,
}

/// The link on a brick: its round trips during the run, and the check before it.
#[derive(Serialize)]
struct Links {
    #[serde(skip_serializing_if = "Option::is_none")]
    link: Option<crate::backend::nxt::brick::RttStats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    link_check: Option<crate::backend::link::LinkCheck>,
}

/// What a finished run adds to its results in the sidecar.
#[derive(Serialize)]
struct RunRecord {
    #[serde(rename = "loop")]
    loop_stats: engine::LoopStats,
    #[serde(flatten)]
    links: Links,
    samples: u64,
    stopped_early: bool,
}

/// A failed run's results in the sidecar, before what the experiment found so far.
#[derive(Serialize)]
struct FailedRecord {
    error: String,
    samples: u64,
}

/// What the JSON summary says of the run beside its results.
#[derive(Serialize)]
struct SummaryRecord<'a> {
    #[serde(skip_serializing_if = "Option::is_none")]
    figure: Option<String>,
    backend: &'a str,
    profile: Option<&'a str>,
    #[serde(flatten)]
    links: Links,
}

/// How the run goes once its brick is open: the period it runs at (asked for, or picked
/// by `auto`), its clock, and the battery its analysis uses.
struct Pace {
    period_ms: f64,
    realtime: bool,
    simulated: bool,
    link: Option<crate::backend::link::LinkCheck>,
    battery_v: f64,
}

/// Copy the keys of `from` (an object) into `into` (an object).
pub(super) fn merge(into: &mut serde_json::Value, from: &serde_json::Value) {
    if let (Some(obj), Some(src)) = (into.as_object_mut(), from.as_object()) {
        for (k, v) in src {
            obj.insert(k.clone(), v.clone());
        }
    }
}

/// The prediction of a validation run: the ZOH model at the loop period with the PID
/// exactly as the loop runs it, for a step of `setpoint_deg`: with the actuator as it is
/// (`design::actuated_position_step`) and linear (`design::predicted_position_step`,
/// the same PID without its limits; `None` when that closed loop is unstable).
fn predict(
    model: &ModelArgs,
    pid: PidConfig,
    pace: &Pace,
    setpoint_deg: f64,
    duration_s: f64,
) -> Result<Prediction, CliError> {
    let ts_s = pace.period_ms / 1000.0;
    if (model.ts - ts_s).abs() > 1e-12 {
        return Err(CliError::BadArg {
            name: "ts",
            why: format!(
                "{} s differs from the loop period {} ms (--period-ms): the prediction must \
                 use the period the loop runs at",
                model.ts, pace.period_ms
            ),
        });
    }
    let plant = Tf::new(model.num.clone(), model.den.clone())?;
    let actuated = design::actuated_position_step(
        &plant,
        pid,
        pace.battery_v,
        ts_s,
        setpoint_deg,
        duration_s,
    )?;
    let linear = design::predicted_position_step(
        &plant,
        pid,
        pace.battery_v,
        ts_s,
        setpoint_deg,
        duration_s,
    )?;
    Ok(Prediction { actuated, linear })
}

/// What the CLI works out from a run's samples, beside the experiment's own results:
/// its keys go into the JSON summary and the sidecar at the top level.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
enum Analysed {
    /// Nothing to add.
    Nothing,
    /// The firmware regulator's gains the speed regulation ran with.
    RegPid {
        reg_pid: [u8; 3],
    },
    Position(PositionAnalysis),
    Identify(IdentifyAnalysis),
    SpeedIdentify(SpeedIdentifyAnalysis),
    Validate(ValidateAnalysis),
}

/// Lab 2: the step's metrics, checked against the spec if one was given.
#[derive(Debug, Clone, Serialize)]
struct PositionAnalysis {
    step: StepMetrics,
    #[serde(skip_serializing_if = "Option::is_none")]
    spec: Option<Vec<SpecCheck>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    spec_pass: Option<bool>,
}

/// Lab 3: the position model fitted to the step.
#[derive(Debug, Clone, Serialize)]
struct IdentifyAnalysis {
    model: PositionModel,
    initial_k_rad_per_s_per_v: f64,
    iterations: usize,
    residual_deg: Vec<f64>,
}

/// Paper 001's speed model, by least squares and by the 63.2 % point.
#[derive(Debug, Clone, Serialize)]
struct SpeedIdentifyAnalysis {
    model: SpeedModel,
    point_632: SpeedModel,
    note: &'static str,
}

/// Lab 4: the measured step against the linear model's prediction.
#[derive(Debug, Clone, Serialize)]
struct ValidateAnalysis {
    /// The step as the motor runs it: the model with the actuator as it is (PWM clipped
    /// to ±100 % in whole percent, the battery's voltage, the encoder's whole degrees;
    /// `design::actuated_position_step`).
    predicted: StepMetrics,
    /// The linear model's step (what a linear design assumes); `None` (null) when the
    /// linear closed loop is unstable.
    predicted_linear: Option<StepMetrics>,
    #[serde(skip_serializing_if = "Option::is_none")]
    predicted_unstable: Option<bool>,
    measured: StepMetrics,
    /// The measured step against `--max-rise/--max-overshoot/--max-settling`, if given.
    #[serde(skip_serializing_if = "Option::is_none")]
    spec: Option<Vec<SpecCheck>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    spec_pass: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    saturated_s: Option<f64>,
    note: String,
}

fn analyse(
    analysis: &Analysis,
    kept: &Kept,
    report: &RunReport,
    results: &ExperimentResults,
    prediction: Option<&Prediction>,
) -> Result<Analysed, CliError> {
    let no_trace = || CliError::BadInput("the run kept no trace to identify".to_string());
    let step = || {
        kept.step
            .as_ref()
            .ok_or_else(|| CliError::BadInput("the run kept no step metrics".to_string()))?
            .finish()
            .map_err(CliError::from)
    };
    let battery_v = kept.battery_v.unwrap_or(0.0);
    Ok(match analysis {
        Analysis::None => Analysed::Nothing,
        Analysis::RegPid(pid) => Analysed::RegPid { reg_pid: *pid },
        Analysis::NeedsKu => {
            if results.ultimate_gain().is_none() {
                return Err(CliError::BadInput(format!(
                    "no Ku was found within {:.1} s: give it more time with --duration",
                    report.end_s
                )));
            }
            Analysed::Nothing
        }
        Analysis::Position { spec, .. } => Analysed::Position(position_analysis(step()?, spec)?),
        Analysis::Identify { power_pct, zeta } => {
            let (t, angle) = kept.trace.as_ref().ok_or_else(no_trace)?;
            let fit = ident::fit_position_step(t, angle, *power_pct, battery_v, *zeta)?;
            Analysed::Identify(IdentifyAnalysis {
                model: fit.model,
                initial_k_rad_per_s_per_v: fit.initial_k_rad_per_s_per_v,
                iterations: fit.iterations,
                residual_deg: fit.residual_deg,
            })
        }
        Analysis::SpeedIdentify { power_pct } => {
            let (t, angle) = kept.trace.as_ref().ok_or_else(no_trace)?;
            let fit = ident::fit_speed_step(t, angle, *power_pct)?;
            Analysed::SpeedIdentify(SpeedIdentifyAnalysis {
                model: fit.least_squares,
                point_632: fit.point_632,
                note: ident::PAPER_001_NOTE,
            })
        }
        Analysis::Validate {
            setpoint_deg, spec, ..
        } => {
            let prediction = prediction
                .ok_or_else(|| CliError::BadInput("validation without a prediction".to_string()))?;
            let saturated_s = kept.saturated as f64 * kept.period_s();
            let measured = position_analysis(step()?, spec)?;
            Analysed::Validate(validation(
                measured,
                prediction,
                (*setpoint_deg, spec.band),
                saturated_s,
            )?)
        }
    })
}

/// A position step's metrics, and the spec's verdict if any limit was given.
fn position_analysis(m: StepMetrics, spec: &SpecArgs) -> Result<PositionAnalysis, CliError> {
    let ds = design_spec(spec);
    let checked = if ds.max_overshoot_pct.is_some()
        || ds.max_settling_time_s.is_some()
        || ds.max_rise_time_s.is_some()
    {
        ds.validate()?;
        Some((ds.check(&m), ds.passes(&m)))
    } else {
        None
    };
    Ok(PositionAnalysis {
        step: m,
        spec_pass: checked.as_ref().map(|c| c.1),
        spec: checked.map(|c| c.0),
    })
}

/// Lab 4's validation: the measured step against the model's prediction with the
/// actuator as it is, the linear one beside it, and why they may differ.
fn validation(
    measured: PositionAnalysis,
    prediction: &Prediction,
    (setpoint_deg, band): (f64, f64),
    saturated_s: f64,
) -> Result<ValidateAnalysis, CliError> {
    let metrics_of = |(t, y): &Trace| metrics::step_metrics(t, y, 0.0, 0.0, setpoint_deg, band);
    let predicted = metrics_of(&prediction.actuated)?;
    let predicted_linear = prediction.linear.as_ref().map(metrics_of).transpose()?;
    let note = match (&predicted_linear, saturated_s > 0.0) {
        (None, _) => "the linear model predicts an unstable closed loop with these gains: \
                      the motor's response is bounded only by the ±100 % PWM, as the \
                      prediction with the actuator shows"
            .to_string(),
        (Some(_), true) => format!(
            "the PWM was saturated at ±100 % for {saturated_s:.2} s: the linear model does \
             not saturate, so its step is faster than the motor's; the prediction with the \
             actuator saturates as the motor does"
        ),
        (Some(_), false) => "the PWM never saturated: the linear model applies, up to the \
                             whole-percent PWM and the 1° encoder"
            .to_string(),
    };
    Ok(ValidateAnalysis {
        predicted,
        predicted_unstable: predicted_linear.is_none().then_some(true),
        predicted_linear,
        measured: measured.step,
        spec: measured.spec,
        spec_pass: measured.spec_pass,
        saturated_s: Some(saturated_s),
        note,
    })
}

/// A step's metrics on one line, after `label`.
fn write_step(f: &mut fmt::Formatter<'_>, label: &str, m: &StepMetrics) -> fmt::Result {
    writeln!(
        f,
        "  {label}rise {} s, settling {} s, overshoot {} %, peak {} deg at {} s, error {} deg",
        fmt_opt(m.rise_time_s, 3),
        fmt_opt(m.settling_time_s, 3),
        fmt_opt(Some(m.overshoot_pct), 2),
        fmt_opt(Some(m.peak_deg), 1),
        fmt_opt(Some(m.peak_time_s), 3),
        fmt_opt(Some(m.steady_state_error_deg), 1),
    )
}

impl fmt::Display for PositionAnalysis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_step(f, "", &self.step)?;
        write_checks(f, self.spec.as_deref())
    }
}

/// A spec's verdict, a ✓ or ✗ line per limit.
fn write_checks(f: &mut fmt::Formatter<'_>, checks: Option<&[SpecCheck]>) -> fmt::Result {
    {
        for ch in checks.into_iter().flatten() {
            writeln!(
                f,
                "  {} {:<9} {} {} (limit {}, margin {})",
                if ch.pass { "✓" } else { "✗" },
                ch.item,
                fmt_opt(ch.value, 3),
                ch.unit,
                fmt_opt(Some(ch.limit), 3),
                fmt_opt(ch.margin, 3),
            )?;
        }
        Ok(())
    }
}

impl fmt::Display for IdentifyAnalysis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.model;
        writeln!(
            f,
            "  model: K = {} rad/s/V = {} deg/s/%, wn = {} rad/s, zeta = {}; fit RMSE {} deg",
            fmt_opt(Some(m.k_rad_per_s_per_v), 4),
            fmt_opt(Some(m.k_dps_per_pct), 3),
            fmt_opt(Some(m.wn_rad_per_s), 2),
            fmt_opt(Some(m.zeta), 3),
            fmt_opt(Some(m.rmse_deg), 3),
        )?;
        writeln!(
            f,
            "  paper's first estimate K = theta/(t V) = {} rad/s/V",
            fmt_opt(Some(self.initial_k_rad_per_s_per_v), 4)
        )
    }
}

impl fmt::Display for SpeedIdentifyAnalysis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (label, m) in [
            ("least squares", &self.model),
            ("63.2 % point", &self.point_632),
        ] {
            writeln!(
                f,
                "  {label}: steady {} rpm, K = {} rpm/%, tau = {} s",
                fmt_opt(Some(m.steady_rpm), 1),
                fmt_opt(Some(m.k_rpm_per_pct), 3),
                fmt_opt(Some(m.tau_s), 4),
            )?;
        }
        writeln!(f, "  note: {}", self.note)
    }
}

impl fmt::Display for ValidateAnalysis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_step(f, "predicted: ", &self.predicted)?;
        match &self.predicted_linear {
            None => writeln!(f, "  linear:    unstable (the linear closed loop diverges)")?,
            Some(p) => write_step(f, "linear:    ", p)?,
        }
        write_step(f, "measured:  ", &self.measured)?;
        write_checks(f, self.spec.as_deref())?;
        writeln!(f, "  note: {}", self.note)
    }
}

/// The run's JSON summary: `out`, `samples`, `loop`, and the experiment's results at the
/// top level (`final_deg`, ...).
fn summary_json(
    name: ExperimentKind,
    csv: &Path,
    sidecar: &Path,
    report: &RunReport,
    c: &CommonRunArgs,
    pace: &Pace,
) -> serde_json::Value {
    let mut v = json!({
        "experiment": name,
        "out": csv.display().to_string(),
        "sidecar": sidecar.display().to_string(),
        "samples": report.samples,
        "loop": report.loop_stats,
        "profile": c.profile().profile().name,
        "seed": pace.simulated.then(|| c.seed()),
        "ports": report.last.iter().map(|r| r.port).collect::<Vec<_>>(),
        "period_ms": pace.period_ms,
        "period_auto": c.period_ms == PeriodChoice::Auto,
        "duration_s": report.end_s,
        "realtime": pace.realtime,
        "stopped_early": report.stopped,
    });
    merge(&mut v, &report.results);
    v
}

/// What the readable summary of a run says, beside its report and pace.
struct Readable<'a> {
    name: ExperimentKind,
    backend: &'a str,
    profile: Option<&'a str>,
    csv: &'a Path,
    figure: Option<&'a Path>,
    link: Option<crate::backend::nxt::brick::RttStats>,
    period_auto: bool,
    results: &'a ExperimentResults,
    analysed: &'a Analysed,
}

/// The loop's timing lines of a run's summary: period and error, overruns on a wall
/// clock, and the link check on a brick.
fn write_loop(
    out: &mut dyn Write,
    r: &Readable<'_>,
    report: &RunReport,
    pace: &Pace,
) -> Result<(), CliError> {
    let l = report.loop_stats;
    writeln!(
        out,
        "  loop: period p50 {:.3} ms, |error| p99 {:.3} ms, max {:.3} ms{}{}",
        l.period_ms_p50,
        l.period_err_ms_p99,
        l.period_err_ms_max,
        match (pace.realtime, l.realtime_priority) {
            (true, true) => ", real-time priority",
            (true, false) => ", normal priority",
            _ => "",
        },
        crate::loop_core::note(l.pinned_cpu)
    )?;
    if pace.realtime {
        writeln!(
            out,
            "  overruns: {} tick{} more than half a period late (worst start {:+.1} ms late){}",
            l.overruns,
            if l.overruns == 1 { "" } else { "s" },
            l.worst_late_ms,
            if l.overruns > 0 {
                ": the loop did not keep its period; use a longer --period-ms, or USB"
            } else {
                ""
            }
        )?;
    }
    if let Some(check) = &pace.link {
        writeln!(
            out,
            "  link check: {} round trip p50 {:.1} ms, p90 {:.1} ms over {} trips: this link holds {} ms and longer{}",
            check.kind,
            check.rtt_ms_p50,
            check.rtt_ms_p90,
            check.round_trips,
            check.min_period_ms,
            if r.period_auto {
                format!("; --period-ms auto picked {} ms", pace.period_ms)
            } else {
                String::new()
            }
        )?;
    }
    Ok(())
}

fn write_readable(
    out: &mut dyn Write,
    r: &Readable<'_>,
    report: &RunReport,
    pace: &Pace,
) -> Result<(), CliError> {
    let clock = match (pace.simulated, pace.realtime) {
        (false, _) => "wall clock (brick)",
        (true, true) => "wall clock",
        (true, false) => "virtual time",
    };
    let backend = if pace.simulated {
        format!(
            "sim ({})",
            r.profile
                .unwrap_or(crate::backend::sim::MotorProfile::paper000().name)
        )
    } else {
        r.backend.to_string()
    };
    writeln!(
        out,
        "{} on {backend}, {} ms loop, {:.3} s of {clock}{}",
        r.name,
        pace.period_ms,
        report.end_s,
        if report.stopped {
            " (stopped early)"
        } else {
            ""
        }
    )?;
    writeln!(out, "  {} samples -> {}", report.samples, r.csv.display())?;
    if let Some(f) = r.figure {
        writeln!(out, "  figure -> {}", f.display())?;
    }
    if let Some(l) = r.link
        && l.rtt_ms_p50.is_finite()
        && l.rtt_ms_p99.is_finite()
    {
        writeln!(
            out,
            "  link: round trip p50 {:.3} ms, p99 {:.3} ms",
            l.rtt_ms_p50, l.rtt_ms_p99
        )?;
    }
    write_loop(out, r, report, pace)?;
    match (r.results, r.analysed) {
        (_, Analysed::Identify(a)) => write!(out, "{a}")?,
        (_, Analysed::SpeedIdentify(a)) => write!(out, "{a}")?,
        (_, Analysed::Validate(a)) => write!(out, "{a}")?,
        (results, Analysed::Position(a)) => write!(out, "{results}{a}")?,
        (results, Analysed::Nothing | Analysed::RegPid { .. }) => write!(out, "{results}")?,
    }
    Ok(())
}
