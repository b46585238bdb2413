//! The lab procedures as state machines. An experiment never sees a clock, a terminal or
//! a brick: at each tick the engine hands it the time and the measurement of its ports
//! ([`Tick`]), and it answers with the outputs to set ([`Actuation`]) and whether it is
//! done. It also says what its parameters were and what it found ([`Experiment::params`],
//! [`Experiment::results`]), which go into the run's JSON sidecar and the CLI's summary.
//! The same experiment therefore runs headless, in the TUI, in virtual time and on a
//! real brick.

mod cross_coupled;
mod kind;
mod position;
mod relay;
mod results;
mod speed_reg;
mod step;
mod zn_search;

pub use cross_coupled::{CrossCoupledConfig, CrossCoupledExperiment, SpeedDifference};
pub use kind::{ExperimentKind, UnknownExperiment};
pub use position::PositionExperiment;
pub use relay::RelayExperiment;
pub use results::{
    CrossCoupledResults, ExperimentResults, ModelParams, PositionResults, ProcedureRecord,
    RelayResults, RunParams, SpeedRegResults, StepResults, UltimateGain, ZnSearchResults,
};
pub(crate) use results::{fmt_opt, lenient};
pub use speed_reg::{PAPER_MAX_REGULATED_DPS, SpeedRegExperiment, robotc_to_firmware_pct};
pub use step::{
    MIN_STEP_TRAVEL_DEG, ONSET_RISE_DEG, RecordedStep, RecordedStepError, StepExperiment,
    StepFound, motion_start, recorded_step, recorded_step_at,
};
pub use zn_search::{Level, Verdict, ZnSearchConfig, ZnSearchExperiment};

use crate::backend::{OutputCommand, Port};
use crate::control::pid::{PidError, PidGains};

/// One port's measurement at a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    pub port: Port,
    /// Encoder angle since the run started, in degrees.
    pub angle_deg: f64,
    /// Speed over the last tick, Δθ/Δt, in deg/s (0 at the first tick).
    pub speed_dps: f64,
    /// The PWM the firmware applies now (ActualSpeed), in %.
    pub actual_pwm_pct: f64,
    /// Battery voltage, in volts.
    pub battery_v: f64,
    /// Whether the wheel is held (known only on the simulator).
    pub held: bool,
}

/// What the engine hands an experiment at each tick.
#[derive(Debug, Clone, Copy)]
pub struct Tick<'a> {
    /// Time since the run started, in seconds.
    pub t_s: f64,
    /// Time since the previous tick, in seconds (the nominal period at the first tick):
    /// measured on the wall clock. What measurements use (speed, peak times).
    pub dt_s: f64,
    /// The controller's sampling interval, in seconds: the scheduled time since the
    /// previous tick, i.e. the nominal period (a multiple of it after the engine skipped
    /// ticks it was too late for). What a sampled controller uses: the PID is the
    /// discrete `C(z)` at this Ts, as lab 4 designs it, so a link's jitter (a tick that
    /// starts a few ms late, a reply that comes late) does not turn into noise on the
    /// derivative (one encoder degree over 15 ms or 25 ms instead of 20) or the integral.
    /// In virtual time it equals `dt_s`.
    pub sample_period_s: f64,
    /// One reading per port of [`Experiment::ports`], in that order.
    pub readings: &'a [Reading],
    /// The latest round trip to the brick, in ms (real bricks only).
    pub link_rtt_ms: Option<f64>,
}

impl Tick<'_> {
    /// The reading of `port`, if the experiment drives it.
    pub fn reading(&self, port: Port) -> Option<&Reading> {
        self.readings.iter().find(|r| r.port == port)
    }

    /// The reading of `port`, or the error that the engine did not provide it.
    pub fn require(&self, port: Port) -> Result<Reading, ExperimentError> {
        self.reading(port)
            .copied()
            .ok_or(ExperimentError::MissingReading(port))
    }
}

/// An output to set, with what the datalog should record about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuation {
    pub port: Port,
    pub command: OutputCommand,
    /// Position set-point in force, in degrees.
    pub setpoint_deg: Option<f64>,
    /// Speed set-point in force, in deg/s.
    pub setpoint_dps: Option<f64>,
    /// PID gains in force.
    pub gains: Option<PidGains>,
    /// A marker for the datalog's `event` column ("" for none).
    pub event: &'static str,
}

impl Actuation {
    /// An actuation with nothing to annotate.
    pub fn new(port: Port, command: OutputCommand) -> Actuation {
        Actuation {
            port,
            command,
            setpoint_deg: None,
            setpoint_dps: None,
            gains: None,
            event: "",
        }
    }
}

/// Whether the experiment wants more ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Done,
}

/// Errors an experiment can hit while it runs.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error("the engine gave no reading for port {0}")]
    MissingReading(Port),
    #[error("PID: {0}")]
    Pid(#[from] PidError),
    #[error("relay test failed: {0}")]
    Relay(#[from] crate::control::relay::RelayFailure),
    #[error("oscillation search failed: {0}")]
    Search(String),
    #[error("bad parameter {name}: {why}")]
    BadParameter { name: &'static str, why: String },
}

/// A live change to a running experiment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExperimentControl {
    /// New PID gains, applied without a bump.
    Gains(PidGains),
    /// A new set-point: a step, in degrees (speed in % for speed regulation).
    Setpoint(f64),
}

/// A lab procedure.
pub trait Experiment: Send {
    /// Which procedure it is; its name goes into log file names and the sidecar.
    fn name(&self) -> ExperimentKind;
    /// The ports it reads and drives (a slice, so that the loop asks for them each tick
    /// without allocating).
    fn ports(&self) -> &[Port];
    /// One tick: push the outputs to set into `out`.
    fn tick(&mut self, tick: &Tick<'_>, out: &mut Vec<Actuation>) -> Result<Flow, ExperimentError>;
    /// The parameters it was started with, for the sidecar.
    fn params(&self) -> serde_json::Value;
    /// What it found so far, for the sidecar and the summary.
    fn results(&self) -> ExperimentResults;
    /// A live change. Returns whether the experiment took it (the default takes none).
    fn control(&mut self, _control: &ExperimentControl) -> Result<bool, ExperimentError> {
        Ok(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An experiment without live changes of its own (the open-loop step) takes none:
    /// the trait's default says so, and the TUI then leaves its gains as they were.
    #[test]
    fn an_experiment_takes_no_live_change_by_default() {
        let mut step = StepExperiment::new(Port::A, 60).expect("a step");
        let gains = PidGains {
            kp: 1.0,
            ki: 0.0,
            kd: 0.0,
        };
        assert!(matches!(
            step.control(&ExperimentControl::Gains(gains)),
            Ok(false)
        ));
        assert!(matches!(
            step.control(&ExperimentControl::Setpoint(90.0)),
            Ok(false)
        ));
    }
}
