//! The guided lab sheet (`L`): the current mode's lab steps from the papers as a
//! checklist, each ticked once the session has done it (decided from what it measured,
//! [`Done`], and the App's results, never from the keys pressed), with the numbers to
//! write down beside it and the paper's value where the paper gives one. The sheet is
//! data ([`Sheet`], built by [`sheet`]); the view draws it.
//!
//! The paper's values are always labelled as the paper's: on a brick they are the
//! paper's motor's, not the one on the bench; on the simulator they agree by
//! construction (its motor is the papers' model).

mod done;
mod labs;

pub use done::{
    Done, LOADED_FRACTION, LOADED_PWM_RISE_PCT, MIN_MEAN_S, Means, PositionFound, RelayFound,
    SETTLE_S, SpeedFound, SpeedPhases, StepRecord,
};

use super::app::App;
use crate::session::lab::LabMode;

/// A number to write down: what it is, as measured (none yet), and the paper's.
#[derive(Debug, Clone, PartialEq)]
pub struct Value {
    pub name: &'static str,
    /// The measured value with its unit, once the step is done.
    pub measured: Option<String>,
    /// The paper's value, where it gives one.
    pub paper: Option<String>,
}

impl Value {
    pub fn new(name: &'static str, measured: Option<String>, paper: Option<&str>) -> Value {
        Value {
            name,
            measured,
            paper: paper.map(str::to_string),
        }
    }
}

/// One step of a lab.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// What to do, with its keys.
    pub text: String,
    /// The session has done it.
    pub done: bool,
    pub values: Vec<Value>,
}

impl Step {
    /// `[x]` done, `[ ]` to do: readable without colour.
    pub fn mark(&self) -> &'static str {
        if self.done { "[x]" } else { "[ ]" }
    }
}

/// The lab sheet of a mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Sheet {
    pub title: &'static str,
    /// What the numbers were measured on, and what the paper's values are then.
    pub conditions: String,
    pub steps: Vec<Step>,
    /// What `W` writes (or why there is nothing to write yet).
    pub report: String,
}

impl Sheet {
    /// How many steps are done.
    pub fn ticked(&self) -> usize {
        self.steps.iter().filter(|s| s.done).count()
    }
}

/// The lab sheet of the App's mode, as the session stands.
pub fn sheet(app: &App) -> Sheet {
    let on_brick = !app.status.simulated;
    let (title, steps) = match app.mode {
        LabMode::SpeedReg => (
            "Lab 1 (paper 000 §II): the firmware's speed regulation",
            labs::speed_reg(app, on_brick),
        ),
        LabMode::Position => (
            "Lab 2 (paper 000 §III): PID tuning, Z-N and T-L",
            labs::position(app),
        ),
        LabMode::Identify => (
            "Lab 3 (paper 000 §IV, 001 §4.1): identification",
            labs::identify(app),
        ),
        LabMode::Design => (
            "Lab 4 (paper 000 §V): PID design on the model",
            labs::design(app, on_brick),
        ),
        LabMode::CrossCoupled => ("Paper 001 §4.2: cross-coupled control", labs::cross(app)),
    };
    Sheet {
        title,
        conditions: conditions(app),
        steps,
        report: report_line(app),
    }
}

/// What the numbers are measured on.
fn conditions(app: &App) -> String {
    if app.status.simulated {
        "on the simulator (a model of the papers' motors, --profile): its numbers are \
         the model's, not a motor's"
            .to_string()
    } else {
        format!(
            "on the brick {}: the numbers are this motor's; the paper's are its own \
             motor's, to compare with",
            app.backend_name
        )
    }
}

/// What `W` will write.
fn report_line(app: &App) -> String {
    let closed = app
        .recorded
        .iter()
        .filter(|p| app.status.recording.as_deref() != Some(p.as_path()))
        .count();
    match closed {
        0 if app.status.recording.is_some() => {
            "W: the report, once w has stopped the recording".to_string()
        }
        0 => "W: the report; nothing recorded yet (w records)".to_string(),
        1 => "W: the report of the 1 recording (w records more)".to_string(),
        n => format!("W: the report of the {n} recordings (w records more)"),
    }
}
