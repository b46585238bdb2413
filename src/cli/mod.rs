//! The command line: clap's definitions of every command and option ([`Cli`]), and the
//! code that turns them into runs (backend + experiment + engine + datalog, in
//! `run`) or offline computations (tuning rules, discretisation, design,
//! identification of a saved log, in `offline`), printing the result as one JSON
//! object (`--json`) or a short readable summary. Errors come back typed as
//! [`CliError`]; only `main` turns them into a message and an exit code.

mod design;
mod offline;
mod plot;
mod report;
mod run;
pub mod themes;

use std::io::Write;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::backend::link::PeriodChoice;
use crate::backend::sim::{HoldInterval, MotorProfile, PAPER_BATTERY_V, SimError};
use crate::backend::{BackendSpec, Port};
use crate::control::pid::PidError;
use crate::datalog::DatalogError;
use crate::engine::EngineError;
use crate::experiment::ExperimentError;
use crate::import::{AngleUnit, ImportError, TimeUnit};

/// nxtscope: a terminal oscilloscope and PID tuner for LEGO Mindstorms NXT motors.
///
/// Without a command it opens the live scope and tuner on the simulated motor (press ?
/// for the keys; p writes the screen's figure). The commands run the labs of the two NXT
/// control papers headless and write every run as a CSV datalog with a JSON sidecar in
/// `logs/`; `plot` draws a run's lab-report figure.
#[derive(Debug, Parser)]
#[command(name = "nxtscope", version)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub tui: TuiArgs,
}

/// Options of the TUI (no command).
#[derive(Debug, Clone, Args)]
pub struct TuiArgs {
    /// The brick: sim, usb, serial:PATH (a Bluetooth serial port such as /dev/rfcomm0,
    /// or the pseudo-terminal of `nxtscope emulate`), or replay:FILE to play a saved
    /// datalog through the scope (k pause, < > speed, [ ] seek).
    #[arg(long, default_value = "sim")]
    pub backend: BackendSpec,
    /// Output port of the motor.
    #[arg(long, default_value = "A")]
    pub port: Port,
    /// Colour theme: dark, light, high-contrast, monochrome, or one of yours.
    #[arg(long)]
    pub theme: Option<String>,
    /// Folder for the datalogs that w records.
    #[arg(long, default_value = "logs")]
    pub logs: PathBuf,
    /// Frame rate cap, in frames per second.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub fps: f64,
    /// The traces: roll (scrolling under the newest sample) or sweep (written left to
    /// right and wrapping, the old trace erased just ahead: the least a slow SSH link is
    /// sent). `v` toggles.
    #[arg(long, value_enum, default_value = "roll")]
    pub display: crate::tui::app::Display,
    /// Control period, in milliseconds (5 to 1000), or `auto`: on a brick the smallest
    /// period its link holds (measured at the start), on the simulator 20 ms.
    #[arg(long, default_value = "20")]
    pub period_ms: PeriodChoice,
    /// The simulated motor (simulator only): paper 000's position model (default) or
    /// paper 001's speed model (mode 3's `m` then gives its 133 rpm and τ = 0.084 s).
    #[arg(long, value_enum)]
    pub profile: Option<ProfileName>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a lab experiment headless and write its datalog.
    #[command(subcommand)]
    Run(RunCommand),
    /// Ziegler–Nichols / Tyreus–Luyben tuning rules from Ku and Tu.
    Tune {
        /// Ultimate gain, in % per degree.
        #[arg(long, allow_negative_numbers = true)]
        ku: f64,
        /// Ultimate period, in seconds.
        #[arg(long, allow_negative_numbers = true)]
        tu: f64,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Discretise a continuous transfer function with a zero-order hold (MATLAB c2d).
    C2d {
        #[command(flatten)]
        model: ModelArgs,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Design a PID for a model to a step-response spec (lab 4).
    Design {
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        spec: DesignSpecArgs,
        /// Battery voltage, in volts, to convert the model's V/rad into the loop's %/deg.
        #[arg(long, default_value_t = PAPER_BATTERY_V, allow_negative_numbers = true)]
        battery: f64,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Gain and phase margins of the loop: the plant alone (unity feedback), continuous and
    /// under ZOH at --ts, or with PID gains the discrete loop C(z)·G(z).
    Margins {
        #[command(flatten)]
        model: ModelArgs,
        /// Proportional gain, in % per degree (with --ki, --kd: the loop with this PID).
        #[arg(long, allow_negative_numbers = true)]
        kp: Option<f64>,
        /// Integral gain, in % per (degree·second).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        ki: f64,
        /// Derivative gain, in %·s per degree.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        kd: f64,
        /// Battery voltage, in volts, to convert %/deg gains into the model's V/rad.
        #[arg(long, default_value_t = PAPER_BATTERY_V, allow_negative_numbers = true)]
        battery: f64,
        /// Print one JSON object instead of a summary.
        #[arg(long)]
        json: bool,
    },
    /// List the TUI's colour themes (built-in and the user's folder); with --check, fail
    /// naming every theme file that cannot be used.
    Themes {
        /// Exit non-zero if any theme file is skipped.
        #[arg(long)]
        check: bool,
    },
    /// List the NXT bricks on USB and Bluetooth serial, with name, firmware and battery.
    Probe {
        /// Serial ports to try (default: every /dev/rfcomm* there is).
        #[arg(long)]
        serial: Vec<PathBuf>,
        /// Print one JSON object instead of a list.
        #[arg(long)]
        json: bool,
    },
    /// A virtual brick: the simulated motors behind the real NXT protocol on a
    /// pseudo-terminal (Bluetooth framing). Connect with --backend serial:PATH.
    Emulate {
        /// Also make a symbolic link to the pseudo-terminal here (replaced if it is one).
        #[arg(long)]
        link: Option<PathBuf>,
        /// The link to behave like: ideal (the pseudo-terminal as it is), usb (3 ms a
        /// reply) or bluetooth (30 ms a reply: the brick's cost of turning from
        /// listening to answering; a no-reply telegram pays nothing).
        #[arg(long, default_value = "ideal")]
        link_profile: crate::backend::nxt::emulate::LinkProfile,
        /// Extra delay before each reply, in ms, on top of the link profile's.
        #[arg(long, default_value_t = 0)]
        latency_ms: u64,
        /// Fault: stop answering after this many telegrams (the link drops).
        #[arg(long)]
        drop_after: Option<u64>,
        /// Fault: answer garbage after this many telegrams.
        #[arg(long)]
        garbage_after: Option<u64>,
        /// Fault: cut replies short after this many telegrams.
        #[arg(long)]
        truncate_after: Option<u64>,
        /// Motor profile of the simulated motors.
        #[arg(long, value_enum, default_value_t = ProfileName::Paper000)]
        profile: ProfileName,
        /// Seed of the simulator's noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Identify the motor model from a saved step log (nxtscope's or another tool's CSV).
    Identify(IdentifyFileArgs),
    /// Draw a lab-report figure of a datalog (PNG or SVG), e.g.
    /// `nxtscope plot logs/position-….csv -o step.png`. The figure is picked from the
    /// run's experiment: speed-reg → speed-pwm, relay/zn-search → oscillation, position
    /// → step, identify/speed-identify → model-fit, validate → closed-loop,
    /// cross-coupled → cross-coupled, anything else → trace.
    Plot(PlotArgs),
    /// The lab report of a session: each lab's tables (with the papers' numbers beside
    /// the runs') and figures, from the logs' sidecars, e.g.
    /// `nxtscope report -o report.md` (figures in report_files/) or `-o report.html`
    /// (one self-contained file).
    Report(ReportArgs),
}

/// Options of `report`.
#[derive(Debug, Clone, Args)]
pub struct ReportArgs {
    /// Folders of datalogs (each `.csv` with its `.json` sidecar) or the logs themselves
    /// [default: logs].
    pub logs: Vec<PathBuf>,
    /// The report: .md (figures as PNG in <name>_files/ beside it) or .html (one file,
    /// figures inline as SVG).
    #[arg(short, long)]
    pub out: PathBuf,
    /// Every run of each lab, not only the latest.
    #[arg(long)]
    pub all: bool,
    /// Also write the tables as a LaTeX fragment, <name>.tex.
    #[arg(long)]
    pub tex: bool,
    /// Replace the report (and its figures) if they exist.
    #[arg(long)]
    pub force: bool,
    /// Print one JSON object instead of a line.
    #[arg(long)]
    pub json: bool,
}

/// Options of `plot`.
#[derive(Debug, Clone, Args)]
pub struct PlotArgs {
    /// The CSV: an nxtscope datalog (its sidecar says what run it was), or another tool's
    /// with --time-col and --angle-col. Not needed for --kind bode.
    pub file: Option<PathBuf>,
    /// The figure to write: .png (print quality) or .svg (text kept as text).
    #[arg(short, long)]
    pub out: PathBuf,
    /// Replace the figure if the file exists (otherwise it is refused).
    #[arg(long)]
    pub force: bool,
    /// The figure (default: the one the run's experiment calls for).
    #[arg(long, value_enum)]
    pub kind: Option<crate::figure::FigureKind>,
    /// Size in pixels, WIDTHxHEIGHT.
    #[arg(long, value_parser = plot::parse_size, default_value = "1600x1000")]
    pub size: (u32, u32),
    /// The motor to plot (default: the run's first).
    #[arg(long)]
    pub port: Option<Port>,
    #[command(flatten)]
    pub import: ImportArgs,
    /// PWM of the step, in % (a log without a PWM column).
    #[arg(long, allow_negative_numbers = true)]
    pub power: Option<f64>,
    /// Battery voltage, in volts (default: the log's; 8.28 for another tool's).
    #[arg(long, allow_negative_numbers = true)]
    pub battery: Option<f64>,
    /// Set-point of the step, in degrees (a log without one).
    #[arg(long, allow_negative_numbers = true)]
    pub setpoint: Option<f64>,
    /// Overshoot limit of the spec, in % (default: the run's).
    #[arg(long, allow_negative_numbers = true)]
    pub max_overshoot: Option<f64>,
    /// Settling-time limit of the spec, in s (default: the run's).
    #[arg(long, allow_negative_numbers = true)]
    pub max_settling: Option<f64>,
    /// Rise-time limit of the spec, in s (default: the run's).
    #[arg(long, allow_negative_numbers = true)]
    pub max_rise: Option<f64>,
    /// Settling band, as a fraction of the step (default: the run's, else 0.02).
    #[arg(long, allow_negative_numbers = true)]
    pub band: Option<f64>,
    /// Proportional gain for closed-loop and bode, in % per degree (default: the run's).
    #[arg(long, allow_negative_numbers = true)]
    pub kp: Option<f64>,
    /// Integral gain, in % per (degree·second); goes with --kp.
    #[arg(long, allow_negative_numbers = true)]
    pub ki: Option<f64>,
    /// Derivative gain, in %·s per degree; goes with --kp.
    #[arg(long, allow_negative_numbers = true)]
    pub kd: Option<f64>,
    /// Model numerator, rad/V, descending powers of s (default: the run's, else paper 000's (6)).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub num: Option<Vec<f64>>,
    /// Model denominator, descending powers of s.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub den: Option<Vec<f64>>,
    /// Sample period of the loop, in s (default: the run's, else 0.02).
    #[arg(long, allow_negative_numbers = true)]
    pub ts: Option<f64>,
    /// Draw up to this time (s), or frequency (rad/s) for bode, e.g. 0.5 for the
    /// transient of a 10 s identification step.
    #[arg(long, allow_negative_numbers = true)]
    pub x_max: Option<f64>,
    /// A title instead of the figure's own.
    #[arg(long)]
    pub title: Option<String>,
    /// Ultimate gain Ku to mark, in %/deg (default: the run's).
    #[arg(long, allow_negative_numbers = true)]
    pub ku: Option<f64>,
    /// Damping ratio of the position model fit (default: the run's).
    #[arg(long, value_enum)]
    pub zeta: Option<ZetaArg>,
    /// Print one JSON object instead of a line.
    #[arg(long)]
    pub json: bool,
}

/// A continuous transfer function and a sample period.
#[derive(Debug, Clone, Args)]
pub struct ModelArgs {
    /// Numerator coefficients, descending powers of s, comma-separated (rad/V models).
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        default_value = "3920"
    )]
    pub num: Vec<f64>,
    /// Denominator coefficients, descending powers of s, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        default_value = "1,90,2025,0"
    )]
    pub den: Vec<f64>,
    /// Sample period, in seconds.
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    pub ts: f64,
}

/// A closed-loop step-response spec.
#[derive(Debug, Clone, Args)]
pub struct DesignSpecArgs {
    /// Largest rise time (10–90 %), in seconds.
    #[arg(long, default_value_t = 0.2, allow_negative_numbers = true)]
    pub rise: f64,
    /// Largest overshoot, in %.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub overshoot: f64,
    /// Largest settling time (2 % band), in seconds.
    #[arg(long, allow_negative_numbers = true)]
    pub settling: Option<f64>,
    /// The step the motor must make, in degrees (the lab's 500°): what the design does
    /// there with the PWM limited to ±100 %, and the fastest rise full power allows.
    #[arg(long, default_value_t = 500.0, allow_negative_numbers = true)]
    pub setpoint: f64,
}

/// The fit's damping ratio.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ZetaArg {
    /// ζ = 1, as paper 000 assumes.
    Fixed,
    /// ζ fitted too.
    Free,
}

/// Which model `identify FILE` fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StepModelArg {
    /// From the log: its sidecar's experiment if it is an identification run, else the
    /// model that fits the angle better (the first-order one only if 1.5× better).
    Auto,
    /// Paper 000's position model, an integrator and a double lag (lab 3).
    Position,
    /// Paper 001's first-order speed model K/(τs + 1).
    Speed,
}

/// How another tool's CSV maps onto nxtscope's samples (`plot`, `identify FILE`).
#[derive(Debug, Clone, Args)]
pub struct ImportArgs {
    /// Time column of another tool's CSV.
    #[arg(long)]
    pub time_col: Option<String>,
    /// Angle (encoder) column of another tool's CSV.
    #[arg(long)]
    pub angle_col: Option<String>,
    /// PWM (power, %) column of another tool's CSV; the step is found in it as in
    /// nxtscope's logs.
    #[arg(long)]
    pub pwm_col: Option<String>,
    /// Unit of the time column.
    #[arg(long, value_enum, default_value_t = TimeUnit::S)]
    pub time_unit: TimeUnit,
    /// Unit of the angle column.
    #[arg(long, value_enum, default_value_t = AngleUnit::Deg)]
    pub angle_unit: AngleUnit,
}

impl ImportArgs {
    /// The column mapping, if one was given (`None`: the file is nxtscope's datalog).
    pub fn map(&self) -> Result<Option<crate::import::ColumnMap>, CliError> {
        if self.time_col.is_none() && self.angle_col.is_none() && self.pwm_col.is_none() {
            return Ok(None);
        }
        let (Some(tc), Some(ac)) = (&self.time_col, &self.angle_col) else {
            return Err(CliError::BadInput(
                "another tool's CSV needs both --time-col and --angle-col (and --pwm-col if \
                 it has the PWM)"
                    .to_string(),
            ));
        };
        Ok(Some(crate::import::ColumnMap {
            time_col: tc.clone(),
            angle_col: ac.clone(),
            pwm_col: self.pwm_col.clone(),
            time_unit: self.time_unit,
            angle_unit: self.angle_unit,
        }))
    }
}

/// Read `file` as nxtscope's datalog; a file with other columns is told how to map them.
fn read_nxtscope_log(file: &std::path::Path) -> Result<Vec<crate::datalog::Sample>, CliError> {
    let read = crate::datalog::read_log_checked(file).map_err(|e| match e {
        DatalogError::MissingColumns { .. } => CliError::BadInput(format!(
            "{e}\n  (for another tool's CSV, name its columns with --time-col and --angle-col)"
        )),
        e => CliError::Datalog(e),
    })?;
    // A cut last row (a run that was killed) is left out, and said.
    for w in &read.warnings {
        eprintln!("nxtscope: warning: {w}");
    }
    Ok(read.samples)
}

#[derive(Debug, Clone, Args)]
pub struct IdentifyFileArgs {
    /// The CSV file: an nxtscope datalog, or another tool's with --time-col and --angle-col.
    pub file: PathBuf,
    /// The model to fit (auto: said which and why).
    #[arg(long, value_enum, default_value_t = StepModelArg::Auto)]
    pub model: StepModelArg,
    /// Damping ratio of the position model.
    #[arg(long, value_enum, default_value_t = ZetaArg::Fixed)]
    pub zeta: ZetaArg,
    #[command(flatten)]
    pub import: ImportArgs,
    /// PWM of the step, in % (foreign CSV; nxtscope logs record it).
    #[arg(long, allow_negative_numbers = true)]
    pub power: Option<f64>,
    /// Battery voltage during the step, in volts (foreign CSV).
    #[arg(long, allow_negative_numbers = true)]
    pub battery: Option<f64>,
    /// When the step came, in the log's seconds (the first row at or after it); without
    /// it the step is the PWM's first non-zero row, or found in the motion.
    #[arg(long, allow_negative_numbers = true)]
    pub step_at: Option<f64>,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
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
        /// The firmware regulator's RegP,RegI,RegD (each divided by 32 by the firmware).
        #[arg(long, value_delimiter = ',', default_value = "96,32,32")]
        reg_pid: Vec<u8>,
        #[command(flatten)]
        common: CommonRunArgs,
    },
    /// Lab 2: the host-side position PID at 20 ms with a set-point step.
    ///
    /// Step metrics (python-control step_info): rise time from 10 % to 90 % of the step;
    /// settling time after which the angle stays within the band (2 %) of the set-point;
    /// overshoot 100·(peak − set-point)/step; steady-state error = set-point − last angle.
    Position {
        #[command(flatten)]
        pid: PidArgs,
        /// Set-point of the step at t = 0, in degrees.
        #[arg(long, default_value_t = 500.0, allow_negative_numbers = true)]
        setpoint: f64,
        #[command(flatten)]
        spec: SpecArgs,
        #[command(flatten)]
        common: CommonRunArgs,
    },
    /// Lab 2: relay test (Åström–Hägglund) for Ku and Tu, with the tuning rules.
    Relay {
        /// Relay amplitude d, in % (1..100).
        #[arg(long, default_value_t = 40.0, allow_negative_numbers = true)]
        amplitude: f64,
        /// Relay hysteresis ε, in degrees.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        hysteresis: f64,
        /// Set-point the relay works around, in degrees from the start.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        setpoint: f64,
        /// Give up when the angle leaves the set-point by more, in degrees.
        #[arg(long, default_value_t = 90.0, allow_negative_numbers = true)]
        excursion: f64,
        #[command(flatten)]
        common: CommonRunArgs,
    },
    /// Lab 2: the Z-N oscillation search (raise Kp until sustained oscillation).
    ZnSearch {
        /// First gain tried, in % per degree.
        #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
        kp_start: f64,
        /// Factor between levels.
        #[arg(long, default_value_t = 1.3, allow_negative_numbers = true)]
        factor: f64,
        /// Set-point step that excites each level, in degrees.
        #[arg(long, default_value_t = 15.0, allow_negative_numbers = true)]
        step: f64,
        /// Time each level is watched, in seconds.
        #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
        level: f64,
        #[command(flatten)]
        common: CommonRunArgs,
    },
    /// Lab 3: open-loop step and fit of the integrator + second-order position model.
    Identify {
        /// PWM of the step, in %.
        #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
        power: i32,
        /// Damping ratio of the model.
        #[arg(long, value_enum, default_value_t = ZetaArg::Fixed)]
        zeta: ZetaArg,
        #[command(flatten)]
        common: CommonRunArgs,
    },
    /// Paper 001: 90 % step for 1 s and fit of the first-order speed model.
    SpeedIdentify {
        /// Power of the step, in %.
        #[arg(long, default_value_t = 90, allow_negative_numbers = true)]
        power: i32,
        #[command(flatten)]
        common: CommonRunArgs,
    },
    /// Lab 4: run PID gains on the motor and compare with the model's prediction.
    Validate {
        #[command(flatten)]
        pid: PidArgs,
        /// Set-point of the step, in degrees.
        #[arg(long, default_value_t = 500.0, allow_negative_numbers = true)]
        setpoint: f64,
        #[command(flatten)]
        spec: SpecArgs,
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        common: CommonRunArgs,
    },
    /// Paper 001: motors B and C at the same power, independent then cross-coupled.
    CrossCoupled {
        /// Power of both motors, in %.
        #[arg(long, default_value_t = 90.0, allow_negative_numbers = true)]
        power: f64,
        /// Cross-coupling gain of the left motor (B), in % per degree.
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        kl: f64,
        /// Cross-coupling gain of the right motor (C), in % per degree.
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        kr: f64,
        /// Rest between the two runs, in seconds.
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        rest: f64,
        #[command(flatten)]
        common: CommonRunArgs,
    },
}

/// PID gains and options.
#[derive(Debug, Clone, Args)]
pub struct PidArgs {
    /// Proportional gain, in % per degree.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub kp: f64,
    /// Integral gain, in % per (degree·second).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub ki: f64,
    /// Derivative gain, in %·s per degree.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub kd: f64,
    /// Take the derivative of the measurement instead of the error (no kick on a
    /// set-point step).
    #[arg(long)]
    pub d_on_measurement: bool,
    /// Time constant of the derivative's first-order filter, in seconds (0 = none).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub d_filter: f64,
    /// Set-point weight b of the proportional term, Kp·(b·r − θ), within 0 … 1 (1 = the
    /// error; lower takes overshoot out of a PID's set-point step).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub sp_weight: f64,
}

/// A design spec to check a position step against.
#[derive(Debug, Clone, Args)]
pub struct SpecArgs {
    /// Largest overshoot, in %.
    #[arg(long, allow_negative_numbers = true)]
    pub max_overshoot: Option<f64>,
    /// Largest settling time, in seconds.
    #[arg(long, allow_negative_numbers = true)]
    pub max_settling: Option<f64>,
    /// Largest rise time, in seconds.
    #[arg(long, allow_negative_numbers = true)]
    pub max_rise: Option<f64>,
    /// Settling band, as a fraction of the step around the set-point (0.02 = 2 %).
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    pub band: f64,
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
    pub fn profile(self) -> MotorProfile {
        match self {
            ProfileName::Paper000 => MotorProfile::paper000(),
            ProfileName::Paper001 => MotorProfile::paper001(),
        }
    }
}

/// Options every `run` command takes.
#[derive(Debug, Clone, Args)]
pub struct CommonRunArgs {
    /// The brick: sim, usb, or serial:PATH (Bluetooth serial, or `nxtscope emulate`'s pty).
    #[arg(long, default_value = "sim")]
    pub backend: BackendSpec,
    /// Length of the run, in seconds (default: the lab's; for cross-coupled, each run's).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// The datalog to write (never overwritten); default: a timestamped file in --logs.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Folder for timestamped datalogs.
    #[arg(long, default_value = "logs")]
    pub logs: PathBuf,
    /// Also draw the run's lab-report figure here (.png or .svg), as `nxtscope plot`
    /// would from the datalog.
    #[arg(long)]
    pub figure: Option<PathBuf>,
    /// Replace an existing --figure file (a datalog is never overwritten).
    #[arg(long)]
    pub force: bool,
    /// Print one JSON object on stdout instead of a readable summary.
    #[arg(long)]
    pub json: bool,
    /// Seed of the simulator's noise: the same seed gives the same datalog [default: 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Motor profile of the simulator [default: paper000].
    #[arg(long, value_enum)]
    pub profile: Option<ProfileName>,
    /// Control period, in milliseconds, or `auto`: on a brick, the smallest period its
    /// link can hold (measured before the run), on the simulator 20 ms.
    #[arg(long, default_value = "20", allow_negative_numbers = true)]
    pub period_ms: PeriodChoice,
    /// Pace the loop by the wall clock instead of running in virtual time (the
    /// simulator; a brick always runs on the wall clock).
    #[arg(long)]
    pub realtime: bool,
    /// Output port of the motor.
    #[arg(long, default_value = "A")]
    pub port: Port,
    /// Battery voltage of the simulated brick, in volts [default: 8.28, paper 000's].
    #[arg(long, allow_negative_numbers = true)]
    pub battery: Option<f64>,
    /// Simulate the motors' Coulomb friction.
    #[arg(long)]
    pub friction: bool,
    /// Standard deviation of the simulated encoder noise, in degrees [default: 0].
    #[arg(long, allow_negative_numbers = true)]
    pub noise_deg: Option<f64>,
    /// Hold the simulated wheel during START..END seconds (repeatable), e.g.
    /// `--hold 3..3.5`. On a brick, hold it by hand.
    #[arg(long, value_parser = parse_hold, allow_hyphen_values = true)]
    pub hold: Vec<HoldInterval>,
    /// Delay every command to the simulated motor by this many ms, as a link to a
    /// brick does (Bluetooth: about 30), to see what it does to the loop [default: 0].
    #[arg(long)]
    pub link_delay_ms: Option<u32>,
}

impl CommonRunArgs {
    /// The simulator's motor profile.
    pub fn profile(&self) -> ProfileName {
        self.profile.unwrap_or(ProfileName::Paper000)
    }

    /// The simulator's seed.
    pub fn seed(&self) -> u64 {
        self.seed.unwrap_or(0)
    }

    /// The simulated battery, in volts.
    pub fn battery_v(&self) -> f64 {
        self.battery.unwrap_or(PAPER_BATTERY_V)
    }

    /// The simulated encoder noise, in degrees.
    pub fn noise_deg(&self) -> f64 {
        self.noise_deg.unwrap_or(0.0)
    }

    /// The options given that only the simulator has, by their flags, each with what
    /// to do on a brick instead.
    pub fn sim_only_given(&self) -> Vec<(&'static str, &'static str)> {
        let mut given = Vec::new();
        if !self.hold.is_empty() {
            given.push(("--hold", "hold the wheel by hand"));
        }
        if self.friction {
            given.push(("--friction", "a real motor has its own"));
        }
        if self.noise_deg.is_some() {
            given.push(("--noise-deg", "a real encoder has its own"));
        }
        if self.battery.is_some() {
            given.push(("--battery", "the brick's battery is measured"));
        }
        if self.profile.is_some() {
            given.push(("--profile", "the motor is the one on the brick"));
        }
        if self.seed.is_some() {
            given.push(("--seed", "a brick has no simulated noise to seed"));
        }
        if self.link_delay_ms.is_some() {
            given.push(("--link-delay-ms", "a brick's link has its own delay"));
        }
        given
    }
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
    Import(#[from] ImportError),
    #[error(transparent)]
    Figure(#[from] crate::figure::FigureError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    Pid(#[from] PidError),
    #[error(transparent)]
    Tuning(#[from] crate::control::tuning::TuningError),
    #[error(transparent)]
    Lti(#[from] crate::control::lti::LtiError),
    #[error(transparent)]
    Design(#[from] crate::control::design::DesignError),
    #[error(transparent)]
    Ident(#[from] crate::control::ident::IdentError),
    #[error(transparent)]
    Metrics(#[from] crate::control::metrics::MetricsError),
    #[error(transparent)]
    Tui(#[from] crate::tui::TuiError),
    #[error(transparent)]
    Backend(#[from] crate::backend::BackendError),
    #[error(transparent)]
    Open(#[from] crate::backend::OpenError),
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
    #[error(transparent)]
    Emulate(#[from] crate::backend::nxt::emulate::EmulateError),
    #[error("cannot write to stdout: {0}")]
    Stdout(#[from] std::io::Error),
    #[error("cannot encode JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("--{name}: {why}")]
    BadArg { name: &'static str, why: String },
    /// Options that only the simulator has, given for a brick.
    #[error(
        "{} only for the simulator, not for --backend {backend}: {}",
        if .options.len() == 1 { format!("{} is", .options[0].0) } else { format!("{} are", .options.iter().map(|o| o.0).collect::<Vec<_>>().join(", ")) },
        if .options.len() == 1 { .options[0].1.to_string() } else { .options.iter().map(|o| format!("{} ({})", o.0, o.1)).collect::<Vec<_>>().join("; ") }
    )]
    SimOnly {
        backend: BackendSpec,
        options: Vec<(&'static str, &'static str)>,
    },
    #[error("{0}")]
    BadInput(String),
    #[error("{source}\n  (the datalog {} and its sidecar keep every sample up to the failure)", .out.display())]
    RunFailed {
        out: PathBuf,
        #[source]
        source: Box<CliError>,
    },
    #[error(
        "stopped early by {}: the motors were stopped, and the datalog {} keeps every sample up to the stop",
        .signal.map_or("a signal".to_string(), crate::engine::signal_name),
        .out.display()
    )]
    Interrupted { out: PathBuf, signal: Option<i32> },
    #[error("cannot start the datalog thread: {0}")]
    Thread(std::io::Error),
    #[error("cannot install the signal handler: {0}")]
    Signal(std::io::Error),
}

/// Run the parsed command line, writing the report to `stdout`.
pub fn run(cli: Cli, stdout: &mut dyn Write) -> Result<(), CliError> {
    let Some(command) = cli.command else {
        let t = &cli.tui;
        if let PeriodChoice::Ms(ms) = t.period_ms
            && !(ms.is_finite() && (5.0..=1000.0).contains(&ms))
        {
            return Err(CliError::BadArg {
                name: "period-ms",
                why: format!("{ms} ms: the TUI runs the loop at 5 to 1000 ms"),
            });
        }
        if t.profile.is_some() && t.backend != BackendSpec::Sim {
            return Err(CliError::SimOnly {
                backend: t.backend.clone(),
                options: vec![("--profile", "the motor is the one on the brick")],
            });
        }
        return Ok(crate::tui::run(&crate::tui::TuiOptions {
            profile: t.profile.unwrap_or(ProfileName::Paper000).profile(),
            backend: t.backend.clone(),
            port: t.port,
            theme: t.theme.clone(),
            logs: t.logs.clone(),
            fps: t.fps,
            display: t.display,
            period: t.period_ms,
        })?);
    };
    match command {
        Command::Run(cmd) => run::run_experiment(cmd, stdout),
        Command::Tune { ku, tu, json } => offline::tune(ku, tu, json, stdout),
        Command::C2d { model, json } => offline::c2d(&model, json, stdout),
        Command::Design {
            model,
            spec,
            battery,
            json,
        } => design::design(&model, &spec, battery, json, stdout),
        Command::Identify(args) => offline::identify_file(&args, stdout),
        Command::Plot(args) => plot::plot(&args, stdout),
        Command::Report(args) => report::report(&args, stdout),
        Command::Probe { serial, json } => offline::probe(&serial, json, stdout),
        Command::Themes { check } => themes::themes_default(check, stdout),
        Command::Emulate {
            link,
            link_profile,
            latency_ms,
            drop_after,
            garbage_after,
            truncate_after,
            profile,
            seed,
        } => offline::emulate(
            link.as_deref(),
            crate::backend::nxt::emulate::EmulatorConfig {
                sim: crate::backend::sim::SimConfig {
                    profile: profile.profile(),
                    seed,
                    ..crate::backend::sim::SimConfig::default()
                },
                link_profile,
                latency: std::time::Duration::from_millis(latency_ms),
                drop_after,
                garbage_after,
                truncate_after,
            },
            stdout,
        ),
        Command::Margins {
            model,
            kp,
            ki,
            kd,
            battery,
            json,
        } => {
            let gains = kp.map(|kp| crate::control::pid::PidGains { kp, ki, kd });
            offline::margins(&model, gains, battery, json, stdout)
        }
    }
}

/// `--force` as what to do with an existing figure file.
fn existing(force: bool) -> crate::figure::Existing {
    if force {
        crate::figure::Existing::Replace
    } else {
        crate::figure::Existing::Refuse
    }
}
