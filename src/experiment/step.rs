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

    fn ports(&self) -> &[Port] {
        std::slice::from_ref(&self.port)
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
    /// How its start was found.
    pub found: StepFound,
}

/// How the start of a recorded step was found.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StepFound {
    /// The first row of non-zero PWM.
    Pwm,
    /// From the motion (a log without PWM): the last row at rest before the angle leaves
    /// it ([`motion_start`]); `moving_at_s` is where the motion was first certain.
    Motion { moving_at_s: f64 },
    /// `--step-at`: the first row at or after the time given.
    Given,
}

/// The least travel, in degrees, that counts as a step (five encoder counts).
pub const MIN_STEP_TRAVEL_DEG: f64 = 5.0;

/// The rise over three samples, in degrees, that the motion must show twice running
/// (three encoder counts: more than the ±1 count of quantisation and small noise, less
/// than any step's first 60 ms).
pub const ONSET_RISE_DEG: f64 = 3.0;

/// The start of a step in a log without PWM, from the angle alone: in the direction of
/// the whole travel `y = ±(θ − θ₀)`, the motion is certain at the first row `d` where
/// `y` rose by at least [`ONSET_RISE_DEG`] over the last three rows and rises that much
/// again over the next three (so a noise spike or a slow drift of the offset is not a
/// step); from `d` back, the step starts at the last row that is not above the row
/// before it (the last row at rest). Returns (start, d). A travel under
/// [`MIN_STEP_TRAVEL_DEG`], or no such rise, is no step.
pub fn motion_start(angle_deg: &[f64]) -> Result<(usize, usize), RecordedStepError> {
    let (Some(&first), Some(&last)) = (angle_deg.first(), angle_deg.last()) else {
        return Err(RecordedStepError::NoRows);
    };
    let sign = if last >= first { 1.0 } else { -1.0 };
    let y: Vec<f64> = angle_deg.iter().map(|a| sign * (a - first)).collect();
    let travel_deg = y.iter().copied().fold(0.0, f64::max);
    if travel_deg < MIN_STEP_TRAVEL_DEG {
        return Err(RecordedStepError::NoMotion { travel_deg });
    }
    let n = y.len();
    // Called with `to < n` only (the look-ahead is skipped within three rows of the end).
    let rise = |from: usize, to: usize| y[to] - y[from];
    let d = (1..n)
        .find(|&i| {
            rise(i.saturating_sub(3), i) >= ONSET_RISE_DEG
                && (i + 3 >= n || rise(i, i + 3) >= ONSET_RISE_DEG)
        })
        .ok_or(RecordedStepError::NoMotion { travel_deg })?;
    let mut start = d;
    while start > 0 && y[start] > y[start - 1] {
        start -= 1;
    }
    Ok((start, d))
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
    #[error(
        "no step in the log: the angle moves {travel_deg:.0}° in all, and never rises \
         steadily (give the step's time with --step-at)"
    )]
    NoMotion { travel_deg: f64 },
    #[error("--step-at {at_s} s: the log ends at {end_s} s")]
    StepAtAfterEnd { at_s: f64, end_s: f64 },
    #[error("--step-at {at_s} s: the PWM there is 0 (the log's step is at {step_s} s)")]
    StepAtNoPwm { at_s: f64, step_s: f64 },
    #[error(
        "--step-at {at_s} s is inside the step that the log's PWM column starts at {step_s} s: \
         the motor is already moving there (give {step_s}, or leave --step-at out)"
    )]
    StepAtMidStep { at_s: f64, step_s: f64 },
}

/// The open-loop step in the rows of one port: from the first non-zero PWM for as long
/// as the PWM stays the same. A log without PWM (another tool's without a PWM column:
/// NaN) is one step of `power_pct` from its start found in the motion
/// ([`motion_start`]); a given `power_pct` must agree with a recorded one.
pub fn recorded_step(
    rows: &[&Sample],
    power_pct: Option<f64>,
) -> Result<RecordedStep, RecordedStepError> {
    recorded_step_at(rows, power_pct, None)
}

/// [`recorded_step`], or with `step_at_s` (`--step-at`) from the first row at or after
/// that time.
pub fn recorded_step_at(
    rows: &[&Sample],
    power_pct: Option<f64>,
    step_at_s: Option<f64>,
) -> Result<RecordedStep, RecordedStepError> {
    if rows.is_empty() {
        return Err(RecordedStepError::NoRows);
    }
    let has_pwm = rows.iter().any(|s| s.pwm_pct.is_finite());
    let (start, found) = match step_at_s {
        Some(at_s) => {
            let end_s = rows[rows.len() - 1].t_s;
            let i = rows
                .iter()
                .position(|s| s.t_s >= at_s - 1e-9)
                .ok_or(RecordedStepError::StepAtAfterEnd { at_s, end_s })?;
            (i, StepFound::Given)
        }
        None if has_pwm => {
            let i = rows
                .iter()
                .position(|s| s.pwm_pct != 0.0 && s.pwm_pct.is_finite())
                .ok_or(RecordedStepError::NoStep)?;
            (i, StepFound::Pwm)
        }
        None => {
            let angles: Vec<f64> = rows.iter().map(|s| s.angle_deg).collect();
            let (i, d) = motion_start(&angles)?;
            let moving_at_s = rows[d].t_s;
            (i, StepFound::Motion { moving_at_s })
        }
    };
    let (step, power): (Vec<&Sample>, f64) = if has_pwm {
        let recorded = rows[start].pwm_pct;
        if recorded == 0.0 || !recorded.is_finite() {
            let step_s = rows
                .iter()
                .find(|s| s.pwm_pct != 0.0 && s.pwm_pct.is_finite())
                .map_or(f64::NAN, |s| s.t_s);
            let at_s = step_at_s.unwrap_or(rows[start].t_s);
            return Err(RecordedStepError::StepAtNoPwm { at_s, step_s });
        }
        // A time given inside a step the PWM column records would fit a motor already
        // moving as if it started at rest.
        if step_at_s.is_some() && start > 0 && rows[start - 1].pwm_pct == recorded {
            let step_s = rows[..start]
                .iter()
                .rposition(|s| s.pwm_pct != recorded)
                .map_or(rows[0].t_s, |i| rows[i + 1].t_s);
            let at_s = step_at_s.unwrap_or(rows[start].t_s);
            return Err(RecordedStepError::StepAtMidStep { at_s, step_s });
        }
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
        (
            rows[start..].to_vec(),
            power_pct.ok_or(RecordedStepError::NoPower)?,
        )
    };
    let (t0, y0) = (step[0].t_s, step[0].angle_deg);
    Ok(RecordedStep {
        t_s: step.iter().map(|s| s.t_s - t0).collect(),
        angle_deg: step.iter().map(|s| s.angle_deg - y0).collect(),
        power_pct: power,
        at_s: t0,
        mean_battery_v: step.iter().map(|s| s.battery_v).sum::<f64>() / step.len() as f64,
        found,
    })
}
