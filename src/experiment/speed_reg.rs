//! Lab 1 (paper 000 §II): the firmware's own speed regulation at a set speed, watched while
//! the wheel is held. The host only sets the output once; the brick regulates.

use serde_json::json;

use super::{Actuation, Experiment, ExperimentError, ExperimentKind, Flow, Tick};
use super::{ExperimentResults, SpeedRegResults};
use crate::backend::{OutputCommand, Port, REGULATION_PERIOD_S};

/// Settling time ignored at the start before averaging, in seconds.
const SETTLE_S: f64 = 1.0;

/// Paper 000's lab 1 program (ROBOTC) sets `nMaxRegulatedSpeedNxt = 500`: a speed of P %
/// is then P % of 500 deg/s (`motor[] = 50` is 250 deg/s), where the stock firmware's P
/// % is P encoder counts per regulation period (50 % is 495 deg/s).
pub const PAPER_MAX_REGULATED_DPS: f64 = 500.0;

/// ROBOTC's speed `pct` (% of `max_dps`) as the firmware's set-point (counts per
/// regulation period), rounded to the whole count the firmware takes, within ±100.
pub fn robotc_to_firmware_pct(pct: i32, max_dps: f64) -> i32 {
    let dps = f64::from(pct) / 100.0 * max_dps;
    (dps * REGULATION_PERIOD_S).round().clamp(-100.0, 100.0) as i32
}

/// Running mean.
#[derive(Debug, Clone, Copy, Default)]
struct Mean {
    sum: f64,
    n: u64,
}

impl Mean {
    fn add(&mut self, x: f64) {
        self.sum += x;
        self.n += 1;
    }
    fn get(&self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }
}

/// Firmware speed regulation at `speed_pct`.
#[derive(Debug, Clone)]
pub struct SpeedRegExperiment {
    port: Port,
    speed_pct: i8,
    started: bool,
    free_speed: Mean,
    free_pwm: Mean,
    held_speed: Mean,
    max_pwm_held: Option<f64>,
    max_pwm_free: Option<f64>,
}

impl SpeedRegExperiment {
    /// Regulate `port` at `speed_pct` (−100..=100): the firmware's target is that many
    /// encoder counts per 101 ms regulation period.
    pub fn new(port: Port, speed_pct: i32) -> Result<SpeedRegExperiment, ExperimentError> {
        if !(-100..=100).contains(&speed_pct) {
            return Err(ExperimentError::BadParameter {
                name: "speed",
                why: format!("{speed_pct} % is outside -100..100"),
            });
        }
        Ok(SpeedRegExperiment {
            port,
            speed_pct: speed_pct as i8,
            started: false,
            free_speed: Mean::default(),
            free_pwm: Mean::default(),
            held_speed: Mean::default(),
            max_pwm_held: None,
            max_pwm_free: None,
        })
    }

    /// The speed the firmware aims at, in deg/s: `speed_pct` counts per 101 ms.
    pub fn setpoint_dps(&self) -> f64 {
        f64::from(self.speed_pct) / REGULATION_PERIOD_S
    }
}

fn max_opt(m: Option<f64>, x: f64) -> Option<f64> {
    Some(m.map_or(x, |m| m.max(x)))
}

impl Experiment for SpeedRegExperiment {
    fn name(&self) -> ExperimentKind {
        ExperimentKind::SpeedReg
    }

    fn ports(&self) -> &[Port] {
        std::slice::from_ref(&self.port)
    }

    fn tick(&mut self, tick: &Tick<'_>, out: &mut Vec<Actuation>) -> Result<Flow, ExperimentError> {
        let r = tick.require(self.port)?;
        if tick.t_s >= SETTLE_S {
            if r.held {
                self.held_speed.add(r.speed_dps);
                self.max_pwm_held = max_opt(self.max_pwm_held, r.actual_pwm_pct);
            } else {
                self.free_speed.add(r.speed_dps);
                self.free_pwm.add(r.actual_pwm_pct);
                self.max_pwm_free = max_opt(self.max_pwm_free, r.actual_pwm_pct);
            }
        }
        let mut a = Actuation::new(
            self.port,
            OutputCommand::speed_regulated(i32::from(self.speed_pct)),
        );
        a.setpoint_dps = Some(self.setpoint_dps());
        if !self.started {
            self.started = true;
            a.event = "start";
            out.push(a);
        } else {
            // Nothing to send: the firmware regulates. The annotation keeps the log's
            // set-point column filled.
            a.event = "";
            out.push(a);
        }
        Ok(Flow::Continue)
    }

    fn params(&self) -> serde_json::Value {
        json!({
            "port": self.port,
            "speed_pct": self.speed_pct,
            "setpoint_dps": self.setpoint_dps(),
            "regulation": "firmware MOTOR_SPEED, 101 ms period, RegP/RegI/RegD 96/32/32",
        })
    }

    fn results(&self) -> ExperimentResults {
        ExperimentResults::SpeedReg(SpeedRegResults {
            setpoint_dps: self.setpoint_dps(),
            free_mean_speed_dps: self.free_speed.get(),
            free_mean_pwm_pct: self.free_pwm.get(),
            free_max_pwm_pct: self.max_pwm_free,
            held_mean_speed_dps: self.held_speed.get(),
            held_max_pwm_pct: self.max_pwm_held,
        })
    }
}
