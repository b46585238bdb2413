//! Lab 2's automatic tuning: the Åström–Hägglund relay test on the position loop. The
//! relay drives the motor around the set-point until the limit cycle is steady; the
//! result is Ku, Tu and the table of tuning rules.
//!
//! Time: the relay switches on the measured angle and times its peaks with each
//! sample's measured time (`Tick::t_s`, the wall clock on a brick), so Tu is the period
//! the motor really oscillated with, whatever the link's jitter; a relay has no
//! sampling interval to use.

use serde_json::json;

use super::{Actuation, Experiment, ExperimentError, ExperimentKind, Flow, Tick};
use super::{ExperimentResults, RelayResults};
use crate::backend::{OutputCommand, Port};
use crate::control::relay::{RelayConfig, RelayResult, RelayStatus, RelayTuner};

/// The relay test as an experiment.
#[derive(Debug, Clone)]
pub struct RelayExperiment {
    port: Port,
    setpoint_deg: f64,
    tuner: RelayTuner,
    started: bool,
    result: Option<RelayResult>,
}

impl RelayExperiment {
    /// A relay test on `port` around `setpoint_deg` (degrees from where the motor is).
    pub fn new(
        port: Port,
        setpoint_deg: f64,
        config: RelayConfig,
    ) -> Result<RelayExperiment, ExperimentError> {
        let tuner =
            RelayTuner::new(config, setpoint_deg).map_err(|e| ExperimentError::BadParameter {
                name: "relay",
                why: e.to_string(),
            })?;
        Ok(RelayExperiment {
            port,
            setpoint_deg,
            tuner,
            started: false,
            result: None,
        })
    }

    /// The result, once converged.
    pub fn result(&self) -> Option<&RelayResult> {
        self.result.as_ref()
    }

    /// The tuner, for progress displays (peaks so far).
    pub fn tuner(&self) -> &RelayTuner {
        &self.tuner
    }
}

impl Experiment for RelayExperiment {
    fn name(&self) -> ExperimentKind {
        ExperimentKind::Relay
    }

    fn ports(&self) -> &[Port] {
        std::slice::from_ref(&self.port)
    }

    fn tick(&mut self, tick: &Tick<'_>, out: &mut Vec<Actuation>) -> Result<Flow, ExperimentError> {
        let r = tick.require(self.port)?;
        let (u, status) = self.tuner.update(tick.t_s, r.angle_deg);
        let mut a = Actuation::new(self.port, OutputCommand::pwm(u.round() as i32));
        a.setpoint_deg = Some(self.setpoint_deg);
        if !self.started {
            self.started = true;
            a.event = ExperimentKind::Relay.as_str();
        }
        let flow = match status {
            RelayStatus::Running => Flow::Continue,
            RelayStatus::Converged(res) => {
                a.command = OutputCommand::COAST;
                a.event = "converged";
                self.result = Some(res);
                Flow::Done
            }
            RelayStatus::Failed(f) => return Err(ExperimentError::Relay(f)),
        };
        out.push(a);
        Ok(flow)
    }

    fn params(&self) -> serde_json::Value {
        json!({
            "port": self.port,
            "setpoint_deg": self.setpoint_deg,
            "relay": self.tuner.config(),
        })
    }

    fn results(&self) -> ExperimentResults {
        ExperimentResults::Relay(match &self.result {
            Some(res) => RelayResults::converged(res),
            None => RelayResults::Running {
                peaks: self.tuner.peaks().len(),
            },
        })
    }
}
