//! Lab 2 (paper 000 §III): the host-side position PID. At t = 0 the set-point steps to
//! `setpoint_deg`; every tick the PID turns the encoder angle into a whole-percent PWM.

use serde_json::json;

use super::{
    Actuation, Experiment, ExperimentControl, ExperimentError, ExperimentKind, Flow, Tick,
};
use super::{ExperimentResults, PositionResults};
use crate::backend::{OutputCommand, Port};
use crate::control::pid::{Pid, PidConfig, PidGains};

/// Position control of one motor by the host's PID.
#[derive(Debug)]
pub struct PositionExperiment {
    name: ExperimentKind,
    port: Port,
    setpoint_deg: f64,
    pid: Pid,
    started: bool,
    pending_event: &'static str,
    last_angle_deg: Option<f64>,
}

/// The largest set-point a position loop takes, in degrees.
pub const MAX_SETPOINT_DEG: f64 = 1e7;

impl PositionExperiment {
    /// A step to `setpoint_deg` on `port`, under the PID `config`.
    pub fn new(
        port: Port,
        setpoint_deg: f64,
        config: PidConfig,
    ) -> Result<PositionExperiment, ExperimentError> {
        if !setpoint_deg.is_finite() {
            return Err(ExperimentError::BadParameter {
                name: "setpoint",
                why: format!("{setpoint_deg} is not a finite angle in degrees"),
            });
        }
        // 10⁷° is a day at full speed: more than any run can turn, and far inside what the
        // brick's 32-bit counters and a figure's axis can hold.
        if setpoint_deg.abs() > MAX_SETPOINT_DEG {
            return Err(ExperimentError::BadParameter {
                name: "setpoint",
                why: format!(
                    "{setpoint_deg:e}° is beyond ±{MAX_SETPOINT_DEG}° (a day at the motor's full speed)"
                ),
            });
        }
        Ok(PositionExperiment {
            name: ExperimentKind::Position,
            port,
            setpoint_deg,
            pid: Pid::new(config)?,
            started: false,
            pending_event: "",
            last_angle_deg: None,
        })
    }

    /// The same loop as another kind of run (for log file names): validate, ...
    pub fn with_name(mut self, name: ExperimentKind) -> PositionExperiment {
        self.name = name;
        self
    }

    /// The gains in force.
    pub fn gains(&self) -> PidGains {
        self.pid.gains()
    }

    /// Change the gains mid-run, without a bump in the output.
    pub fn set_gains(&mut self, gains: PidGains) -> Result<(), ExperimentError> {
        Ok(self.pid.set_gains(gains)?)
    }
}

impl Experiment for PositionExperiment {
    fn name(&self) -> ExperimentKind {
        self.name
    }

    fn ports(&self) -> &[Port] {
        std::slice::from_ref(&self.port)
    }

    fn tick(&mut self, tick: &Tick<'_>, out: &mut Vec<Actuation>) -> Result<Flow, ExperimentError> {
        let r = tick.require(self.port)?;
        self.last_angle_deg = Some(r.angle_deg);
        // The sampled controller runs on its schedule's period, not the jittery measured
        // one (see `Tick::sample_period_s`).
        let u_pct = self
            .pid
            .update(self.setpoint_deg, r.angle_deg, tick.sample_period_s)?;
        // The brick takes whole percent: round to nearest.
        let mut a = Actuation::new(self.port, OutputCommand::pwm(u_pct.round() as i32));
        a.setpoint_deg = Some(self.setpoint_deg);
        a.gains = Some(self.pid.gains());
        if !self.started {
            self.started = true;
            a.event = "step";
        } else {
            a.event = std::mem::take(&mut self.pending_event);
        }
        out.push(a);
        Ok(Flow::Continue)
    }

    fn params(&self) -> serde_json::Value {
        let c = self.pid.config();
        json!({
            "port": self.port,
            "setpoint_deg": self.setpoint_deg,
            "gains": c.gains,
            "derivative_on": format!("{:?}", c.derivative_on).to_lowercase(),
            "derivative_filter_s": c.derivative_filter_s,
            "setpoint_weight": c.setpoint_weight,
            "output_limits_pct": [c.out_min_pct, c.out_max_pct],
        })
    }

    fn control(&mut self, control: &ExperimentControl) -> Result<bool, ExperimentError> {
        match *control {
            ExperimentControl::Gains(g) => {
                self.set_gains(g)?;
                self.pending_event = "gains";
            }
            ExperimentControl::Setpoint(sp) => {
                if !sp.is_finite() {
                    return Err(ExperimentError::BadParameter {
                        name: "setpoint",
                        why: format!("{sp} is not a finite angle in degrees"),
                    });
                }
                self.setpoint_deg = sp;
                self.pending_event = "step";
            }
        }
        Ok(true)
    }

    fn results(&self) -> ExperimentResults {
        ExperimentResults::Position(PositionResults {
            setpoint_deg: self.setpoint_deg,
            final_deg: self.last_angle_deg,
            final_error_deg: self.last_angle_deg.map(|a| self.setpoint_deg - a),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::pid::{Pid, PidConfig, PidGains};
    use crate::experiment::{Reading, Tick};

    fn reading(angle_deg: f64) -> Reading {
        Reading {
            port: Port::A,
            angle_deg,
            speed_dps: 0.0,
            actual_pwm_pct: 0.0,
            battery_v: 8.28,
            held: false,
        }
    }

    #[test]
    fn the_pid_samples_at_its_schedule_not_at_the_jittery_measured_time() {
        let gains = PidGains {
            kp: 0.5,
            ki: 2.0,
            kd: 0.05,
        };
        let mut exp = PositionExperiment::new(Port::A, 500.0, PidConfig::new(gains)).unwrap();
        let mut reference = Pid::new(PidConfig::new(gains)).unwrap();
        let mut on_measured = Pid::new(PidConfig::new(gains)).unwrap();
        let mut differ = 0;
        let mut out = Vec::new();
        // A jittery link: the ticks start 20 ± 6 ms apart; the schedule says 20 ms, and
        // once (a skipped tick) 40 ms.
        let measured = [0.020, 0.014, 0.026, 0.017, 0.023, 0.041, 0.019];
        let scheduled = [0.020, 0.020, 0.020, 0.020, 0.020, 0.040, 0.020];
        let mut t = 0.0;
        for (k, (&dt, &ts)) in measured.iter().zip(&scheduled).enumerate() {
            t += dt;
            // Near the set-point, so that nothing saturates.
            let angle = 480.0 + 3.0 * k as f64;
            out.clear();
            exp.tick(
                &Tick {
                    t_s: t,
                    dt_s: dt,
                    sample_period_s: ts,
                    readings: &[reading(angle)],
                    link_rtt_ms: Some(5.0),
                },
                &mut out,
            )
            .unwrap();
            let want = reference.update(500.0, angle, ts).unwrap().round() as i8;
            assert_eq!(out[0].command.power_pct, want, "tick {k}");
            let jittery = on_measured.update(500.0, angle, dt).unwrap().round() as i8;
            differ += usize::from(jittery != want);
        }
        // The measured time would have given other outputs (the derivative over 14 ms
        // instead of 20): the choice is seen.
        assert!(differ >= 3, "only {differ} outputs differ");
    }

    #[test]
    fn a_set_point_beyond_what_a_day_can_turn_is_refused() {
        let c = PidConfig::new(PidGains {
            kp: 1.0,
            ki: 0.0,
            kd: 0.0,
        });
        let e = PositionExperiment::new(Port::A, 1e308, c).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bad parameter setpoint: 1e308° is beyond ±10000000° (a day at the motor's full speed)"
        );
        assert!(PositionExperiment::new(Port::A, -1e7, c).is_ok());
        assert!(PositionExperiment::new(Port::A, f64::NAN, c).is_err());
    }
}
