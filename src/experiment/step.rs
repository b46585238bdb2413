//! Paper 000 §IV (lab 3's data): an open-loop step of constant PWM, the motor free.
//!
//! Time: the datalog's samples carry their measured time (`Tick::t_s`, the wall clock on
//! a brick), and the identification fits the model at those times (`control::ident`),
//! so a jittery link moves the samples, not the model.

use serde_json::json;

use super::{Actuation, Experiment, ExperimentError, ExperimentKind, Flow, Tick};
use super::{ExperimentResults, StepResults};
use crate::backend::{OutputCommand, Port};
use crate::datalog::Sample;

/// The time at which paper 000 reads the angle of its step, in seconds.
const THETA_AT_S: f64 = 2.0;

/// Open-loop step: `power_pct` from t = 0 for as long as the run lasts.
#[derive(Debug, Clone)]
pub struct StepExperiment {
    name: ExperimentKind,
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
            name: ExperimentKind::Step,
            port,
            power_pct: power_pct as i8,
            started: false,
            at_2s: None,
            last: None,
        })
    }
}

impl StepExperiment {
    /// The same step as another kind of run (for log file names): identify, ...
    pub fn with_name(mut self, name: ExperimentKind) -> StepExperiment {
        self.name = name;
        self
    }
}

impl Experiment for StepExperiment {
    fn name(&self) -> ExperimentKind {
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

    fn results(&self) -> ExperimentResults {
        ExperimentResults::Step(StepResults {
            theta_2s_deg: self.at_2s,
            theta_2s_rad: self.at_2s.map(f64::to_radians),
            final_deg: self.last.map(|(_, a, _)| a),
            final_speed_dps: self.last.map(|(_, _, w)| w),
        })
    }
}

/// An open-loop step found in a recorded log (lab 3's input to the fits).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedStep {
    /// Times from the step, in s.
    pub t_s: Vec<f64>,
    /// Angles from the angle at the step, in degrees.
    pub angle_deg: Vec<f64>,
    /// The step's PWM, in %.
    pub power_pct: f64,
    /// When the step came, in the log's time (s).
    pub at_s: f64,
    /// The battery's mean voltage over the step, in V.
    pub mean_battery_v: f64,
}

/// Why a log holds no usable step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordedStepError {
    #[error("the log has no rows")]
    NoRows,
    #[error("no step in the log: the PWM is 0 throughout")]
    NoStep,
    #[error("{given} % contradicts the {recorded} % step that the log records")]
    Contradicts { given: f64, recorded: f64 },
    #[error(
        "the log has no PWM: give the step's with --power (or name its PWM column with --pwm-col)"
    )]
    NoPower,
}

/// The open-loop step in the rows of one port: from the first non-zero PWM for as long
/// as the PWM stays the same. A log without PWM (another tool's without a PWM column:
/// NaN) is taken as one step of `power_pct` from its first row; a given `power_pct` must
/// agree with a recorded one.
pub fn recorded_step(
    rows: &[&Sample],
    power_pct: Option<f64>,
) -> Result<RecordedStep, RecordedStepError> {
    if rows.is_empty() {
        return Err(RecordedStepError::NoRows);
    }
    let (step, power): (Vec<&Sample>, f64) = if rows.iter().any(|s| s.pwm_pct.is_finite()) {
        let start = rows
            .iter()
            .position(|s| s.pwm_pct != 0.0 && s.pwm_pct.is_finite())
            .ok_or(RecordedStepError::NoStep)?;
        let recorded = rows[start].pwm_pct;
        if let Some(given) = power_pct
            && given != recorded
        {
            return Err(RecordedStepError::Contradicts { given, recorded });
        }
        (
            rows[start..]
                .iter()
                .take_while(|s| s.pwm_pct == recorded)
                .copied()
                .collect(),
            recorded,
        )
    } else {
        (rows.to_vec(), power_pct.ok_or(RecordedStepError::NoPower)?)
    };
    let (t0, y0) = (step[0].t_s, step[0].angle_deg);
    Ok(RecordedStep {
        t_s: step.iter().map(|s| s.t_s - t0).collect(),
        angle_deg: step.iter().map(|s| s.angle_deg - y0).collect(),
        power_pct: power,
        at_s: t0,
        mean_battery_v: step.iter().map(|s| s.battery_v).sum::<f64>() / step.len() as f64,
    })
}
