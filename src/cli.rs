//! The command line: clap's definitions of every command and option, and the code that
//! turns them into runs (backend + experiment + engine + datalog) and prints the result,
//! as one JSON object (`--json`) or a short readable summary. Errors come back typed as
//! [`CliError`]; only `main` turns them into a message and an exit code.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use clap::{Args, Parser, Subcommand, ValueEnum};
use serde_json::json;

use crate::backend::sim::{
    HoldInterval, MotorProfile, PAPER_BATTERY_V, SimBrick, SimConfig, SimError,
};
use crate::backend::{Backend, Port};
use crate::control::pid::{DerivativeOn, PidConfig, PidError, PidGains};
use crate::datalog::{self, DatalogError, DatalogWriter, Sidecar};
use crate::engine::{self, Clock, EngineConfig, EngineError, RunReport, SampleSink, ThreadedSink};
use crate::experiment::{
    Experiment, ExperimentError, PositionExperiment, SpeedRegExperiment, StepExperiment,
};

/// nxtscope: a terminal oscilloscope and PID tuner for LEGO Mindstorms NXT motors.
///
/// Runs the labs of the two NXT control papers on a simulated motor (the default) and
/// writes every run as a CSV datalog with a JSON sidecar in `logs/`.
#[derive(Debug, Parser)]
#[command(name = "nxtscope", version, arg_required_else_help = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a lab experiment headless and write its datalog.
    #[command(subcommand)]
    Run(RunCommand),
}

#[derive(Debug, Subcommand)]
pub enum RunCommand {
    /// Open-loop step (paper 000 §IV): constant PWM, e.g. `--power 100` for 10 s.
    Step {
        /// PWM of the step, in % (-100..100).
        #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
        power: i32,
        #[command(flatten)]
        common: CommonRunArgs,
    },
    /// Lab 1: the firmware's speed regulation, e.g. `--speed 50 --hold 3..3.5`.
    SpeedReg {
        /// Speed set-point, in % (counts per 101 ms regulation period, -100..100).
        #[arg(long, default_value_t = 50, allow_negative_numbers = true)]
        speed: i32,
        #[command(flatten)]
        common: CommonRunArgs,
    },
    /// Lab 2: the host-side position PID at 20 ms with a set-point step.
    Position {
        /// Proportional gain, in % per degree.
        #[arg(long, default_value_t = 1.0)]
        kp: f64,
        /// Integral gain, in % per (degree·second).
        #[arg(long, default_value_t = 0.0)]
        ki: f64,
        /// Derivative gain, in %·s per degree.
        #[arg(long, default_value_t = 0.0)]
        kd: f64,
        /// Set-point of the step at t = 0, in degrees.
        #[arg(long, default_value_t = 500.0, allow_negative_numbers = true)]
        setpoint: f64,
        /// Take the derivative of the measurement instead of the error (no kick on a
        /// set-point step).
        #[arg(long)]
        d_on_measurement: bool,
        /// Time constant of the derivative's first-order filter, in seconds (0 = none).
        #[arg(long, default_value_t = 0.0)]
        d_filter: f64,
        #[command(flatten)]
        common: CommonRunArgs,
    },
}

/// The motor profiles of the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProfileName {
    /// Paper 000's position model (6), 3920/(s(s²+90s+2025)) rad/V.
    Paper000,
    /// Paper 001's speed model (8): 90 % → 133 rpm, τ = 0.084 s.
    Paper001,
}

impl ProfileName {
    fn profile(self) -> MotorProfile {
        match self {
            ProfileName::Paper000 => MotorProfile::paper000(),
            ProfileName::Paper001 => MotorProfile::paper001(),
        }
    }
}

/// Options every `run` command takes.
#[derive(Debug, Clone, Args)]
pub struct CommonRunArgs {
    /// Length of the run, in seconds.
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// The datalog to write (never overwritten); default: a timestamped file in --logs.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Folder for timestamped datalogs.
    #[arg(long, default_value = "logs")]
    pub logs: PathBuf,
    /// Print one JSON object on stdout instead of a readable summary.
    #[arg(long)]
    pub json: bool,
    /// Seed of the simulator's noise: the same seed gives the same datalog.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Motor profile of the simulator.
    #[arg(long, value_enum, default_value_t = ProfileName::Paper000)]
    pub profile: ProfileName,
    /// Control period, in milliseconds.
    #[arg(long, default_value_t = 20.0)]
    pub period_ms: f64,
    /// Pace the loop by the wall clock instead of running in virtual time.
    #[arg(long)]
    pub realtime: bool,
    /// Output port of the motor.
    #[arg(long, default_value = "A")]
    pub port: Port,
    /// Battery voltage of the simulated brick, in volts.
    #[arg(long, default_value_t = PAPER_BATTERY_V)]
    pub battery: f64,
    /// Simulate the motors' Coulomb friction.
    #[arg(long)]
    pub friction: bool,
    /// Standard deviation of the encoder noise, in degrees.
    #[arg(long, default_value_t = 0.0)]
    pub noise_deg: f64,
    /// Hold the wheel during START..END seconds (repeatable), e.g. `--hold 3..3.5`.
    #[arg(long, value_parser = parse_hold)]
    pub hold: Vec<HoldInterval>,
}

fn parse_hold(s: &str) -> Result<HoldInterval, String> {
    s.parse::<HoldInterval>().map_err(|e| e.to_string())
}

/// Everything that can go wrong in a command.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error(transparent)]
    Datalog(#[from] DatalogError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    Pid(#[from] PidError),
    #[error("cannot write to stdout: {0}")]
    Stdout(#[from] std::io::Error),
    #[error("cannot encode JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("--{name}: {why}")]
    BadArg { name: &'static str, why: String },
    #[error("cannot start the datalog thread: {0}")]
    Thread(std::io::Error),
    #[error("cannot install the signal handler: {0}")]
    Signal(std::io::Error),
}

/// Run the parsed command line, writing the report to `stdout`.
pub fn run(cli: Cli, stdout: &mut dyn Write) -> Result<(), CliError> {
    match cli.command {
        Command::Run(cmd) => run_experiment(cmd, stdout),
    }
}

fn run_experiment(cmd: RunCommand, stdout: &mut dyn Write) -> Result<(), CliError> {
    let (mut experiment, common): (Box<dyn Experiment>, CommonRunArgs) = match cmd {
        RunCommand::Step { power, common } => {
            (Box::new(StepExperiment::new(common.port, power)?), common)
        }
        RunCommand::SpeedReg { speed, common } => (
            Box::new(SpeedRegExperiment::new(common.port, speed)?),
            common,
        ),
        RunCommand::Position {
            kp,
            ki,
            kd,
            setpoint,
            d_on_measurement,
            d_filter,
            common,
        } => {
            let mut config = PidConfig::new(PidGains { kp, ki, kd });
            config.derivative_on = if d_on_measurement {
                DerivativeOn::Measurement
            } else {
                DerivativeOn::Error
            };
            config.derivative_filter_s = d_filter;
            (
                Box::new(PositionExperiment::new(common.port, setpoint, config)?),
                common,
            )
        }
    };
    let c = &common;
    if !(c.period_ms.is_finite() && c.period_ms >= 1.0) {
        return Err(CliError::BadArg {
            name: "period-ms",
            why: format!("{} ms: the period must be at least 1 ms", c.period_ms),
        });
    }
    if !(c.duration.is_finite() && c.duration > 0.0) {
        return Err(CliError::BadArg {
            name: "duration",
            why: format!("{} s: the duration must be positive", c.duration),
        });
    }
    let sim_config = SimConfig {
        profile: c.profile.profile(),
        battery_v: c.battery,
        friction: c.friction,
        noise_deg: c.noise_deg,
        seed: c.seed,
        holds: c.hold.iter().map(|h| (c.port, *h)).collect(),
    };
    let mut brick = SimBrick::new(sim_config)?;

    let (csv_path, writer) = match &c.out {
        Some(path) => (path.clone(), DatalogWriter::create(path)?),
        None => datalog::create_timestamped(&c.logs, experiment.name())?,
    };
    // The datalog is written on a thread of its own, so a slow disk never delays a tick.
    let mut log = ThreadedSink::spawn(writer).map_err(CliError::Thread)?;

    let stop = Arc::new(AtomicBool::new(false));
    // Ctrl-C, SIGTERM and SIGHUP (a dropped SSH session) end the run at the next tick;
    // the engine then stops the motors and flushes the datalog.
    for sig in [
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGHUP,
    ] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).map_err(CliError::Signal)?;
    }
    let engine_config = EngineConfig {
        period_s: c.period_ms / 1000.0,
        duration_s: c.duration,
        clock: if c.realtime {
            Clock::Real
        } else {
            Clock::Virtual
        },
        stop,
    };
    let outcome = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut log];
        engine::run(&mut brick, experiment.as_mut(), &engine_config, &mut sinks)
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

    // The sidecar is written whatever happened, so a failed run keeps its metadata.
    let info = brick.info();
    let mut sidecar = Sidecar::new(
        experiment.name(),
        info.name.clone(),
        c.period_ms,
        c.realtime,
    );
    sidecar.profile = info.profile.clone();
    sidecar.seed = Some(c.seed);
    sidecar.ports = experiment.ports();
    sidecar.params = experiment.params();
    sidecar.params["duration_s"] = json!(c.duration);
    sidecar.params["battery_v"] = json!(c.battery);
    sidecar.params["friction"] = json!(c.friction);
    sidecar.params["noise_deg"] = json!(c.noise_deg);
    sidecar.params["hold_s"] = json!(
        c.hold
            .iter()
            .map(|h| [h.start_s, h.end_s])
            .collect::<Vec<_>>()
    );
    let sidecar_path = datalog::sidecar_path(&csv_path);
    match &outcome {
        Ok(report) => {
            sidecar.results = report.results.clone();
            sidecar.results["loop"] = json!(report.loop_stats);
            sidecar.results["samples"] = json!(report.samples);
            sidecar.results["stopped_early"] = json!(report.stopped);
        }
        Err(e) => {
            sidecar.results = json!({ "error": e.to_string(), "samples": rows });
        }
    }
    datalog::write_sidecar(&sidecar_path, &sidecar)?;
    let report = outcome?;

    let summary = summary_json(experiment.name(), &csv_path, &sidecar_path, &report, c);
    if c.json {
        serde_json::to_writer(&mut *stdout, &summary)?;
        writeln!(stdout)?;
    } else {
        write_readable(stdout, experiment.name(), &summary, &report, c)?;
    }
    Ok(())
}

/// The run's JSON summary: `out`, `samples`, `loop`, and the experiment's results at the
/// top level (`final_deg`, ...).
fn summary_json(
    name: &str,
    csv: &Path,
    sidecar: &Path,
    report: &RunReport,
    c: &CommonRunArgs,
) -> serde_json::Value {
    let mut v = json!({
        "experiment": name,
        "out": csv.display().to_string(),
        "sidecar": sidecar.display().to_string(),
        "samples": report.samples,
        "loop": report.loop_stats,
        "backend": "sim",
        "profile": c.profile.profile().name,
        "seed": c.seed,
        "port": c.port,
        "period_ms": c.period_ms,
        "duration_s": report.end_s,
        "realtime": c.realtime,
        "stopped_early": report.stopped,
    });
    if let (Some(obj), Some(results)) = (v.as_object_mut(), report.results.as_object()) {
        for (k, val) in results {
            obj.insert(k.clone(), val.clone());
        }
    }
    v
}

fn num(v: &serde_json::Value, key: &str) -> Option<f64> {
    v.get(key).and_then(serde_json::Value::as_f64)
}

fn write_readable(
    out: &mut dyn Write,
    name: &str,
    summary: &serde_json::Value,
    report: &RunReport,
    c: &CommonRunArgs,
) -> Result<(), CliError> {
    let clock = if c.realtime {
        "wall clock"
    } else {
        "virtual time"
    };
    writeln!(
        out,
        "{name} on sim ({}), port {}, {} ms loop, {:.3} s of {clock}{}",
        c.profile.profile().name,
        c.port,
        c.period_ms,
        report.end_s,
        if report.stopped {
            " (stopped early)"
        } else {
            ""
        }
    )?;
    writeln!(
        out,
        "  {} samples -> {}",
        report.samples,
        summary["out"].as_str().unwrap_or_default()
    )?;
    let l = report.loop_stats;
    writeln!(
        out,
        "  loop: period p50 {:.3} ms, |error| p99 {:.3} ms, max {:.3} ms",
        l.period_ms_p50, l.period_err_ms_p99, l.period_err_ms_max
    )?;
    match name {
        "step" => {
            if let (Some(d), Some(r)) = (num(summary, "theta_2s_deg"), num(summary, "theta_2s_rad"))
            {
                writeln!(out, "  angle at 2 s: {d} deg = {r:.2} rad")?;
            }
            if let (Some(a), Some(w)) = (num(summary, "final_deg"), num(summary, "final_speed_dps"))
            {
                writeln!(out, "  final angle {a} deg, speed {w:.0} deg/s")?;
            }
        }
        "speed-reg" => {
            let f = |k| num(summary, k).map_or("-".to_string(), |x| format!("{x:.1}"));
            writeln!(out, "  set-point {} deg/s", f("setpoint_dps"))?;
            writeln!(
                out,
                "  wheel free: mean speed {} deg/s at mean PWM {} %",
                f("free_mean_speed_dps"),
                f("free_mean_pwm_pct")
            )?;
            writeln!(
                out,
                "  wheel held: mean speed {} deg/s, PWM up to {} %",
                f("held_mean_speed_dps"),
                f("held_max_pwm_pct")
            )?;
        }
        _ => {
            if let (Some(a), Some(sp)) = (num(summary, "final_deg"), num(summary, "setpoint_deg")) {
                writeln!(
                    out,
                    "  final angle {a} deg (set-point {sp} deg, error {} deg)",
                    sp - a
                )?;
            }
        }
    }
    Ok(())
}
