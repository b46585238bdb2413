//! Paper 000 §IV (lab 3's data): an open-loop step of constant PWM, the motor free.

use serde_json::json;

use super::{Actuation, Experiment, ExperimentError, Flow, Tick};
use crate::backend::{OutputCommand, Port};

/// The time at which paper 000 reads the angle of its step, in seconds.
const THETA_AT_S: f64 = 2.0;

/// Open-loop step: `power_pct` from t = 0 for as long as the run lasts.
#[derive(Debug, Clone)]
pub struct StepExperiment {
    name: &'static str,
    port: Port,
    power_pct: i8,
    started: bool,
    /// Angle at t = 2 s, interpolated between the ticks around it (paper 000 reads θ(2 s));
    /// `None` while the run has not reached 2 s.
    at_2s: Option<f64>,
    last: Option<(f64, f64, f64)>,
}

impl StepExperiment {
    /// A step of `power_pct` (−100..=100) on `port`.
    pub fn new(port: Port, power_pct: i32) -> Result<StepExperiment, ExperimentError> {
        if !(-100..=100).contains(&power_pct) {
            return Err(ExperimentError::BadParameter {
                name: "power",
                why: format!("{power_pct} % is outside -100..100"),
            });
        }
        Ok(StepExperiment {
            name: "step",
            port,
            power_pct: power_pct as i8,
            started: false,
            at_2s: None,
            last: None,
        })
    }
}

impl StepExperiment {
    /// The same step under another name (for log file names): "identify", ...
    pub fn with_name(mut self, name: &'static str) -> StepExperiment {
        self.name = name;
        self
    }
}

impl Experiment for StepExperiment {
    fn name(&self) -> &'static str {
        self.name
    }

    fn ports(&self) -> Vec<Port> {
        vec![self.port]
    }

    fn tick(&mut self, tick: &Tick<'_>, out: &mut Vec<Actuation>) -> Result<Flow, ExperimentError> {
        let r = tick.require(self.port)?;
        if self.at_2s.is_none() && tick.t_s >= THETA_AT_S - 1e-9 {
            self.at_2s = Some(match self.last {
                Some((t0, a0, _)) if tick.t_s > THETA_AT_S && t0 < THETA_AT_S => {
                    a0 + (r.angle_deg - a0) * (THETA_AT_S - t0) / (tick.t_s - t0)
                }
                _ => r.angle_deg,
            });
        }
        self.last = Some((tick.t_s, r.angle_deg, r.speed_dps));
        if !self.started {
            self.started = true;
            let mut a = Actuation::new(self.port, OutputCommand::pwm(i32::from(self.power_pct)));
            a.event = "step";
            out.push(a);
        }
        Ok(Flow::Continue)
    }

    fn params(&self) -> serde_json::Value {
        json!({ "port": self.port, "power_pct": self.power_pct })
    }

    fn results(&self) -> serde_json::Value {
        let mut v = json!({});
        if let Some(a) = self.at_2s {
            v["theta_2s_deg"] = json!(a);
            v["theta_2s_rad"] = json!(a.to_radians());
        }
        if let Some((_, a, w)) = self.last {
            v["final_deg"] = json!(a);
            v["final_speed_dps"] = json!(w);
        }
        v
    }
}
