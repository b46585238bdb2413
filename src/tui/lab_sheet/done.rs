//! What the session has done, as the lab sheet ticks it: each procedure's result kept
//! once it came (the App's [`Results`](crate::tui::app::Results) forgets a fit when the
//! next identification starts, and keeps only the latest Ku and Tu), the steps measured
//! in modes 2 and 4 with the gains they ran with, and lab 1's speed and PWM with the
//! wheel free, held and let go. Nothing here reads a key: only samples, the lab's
//! events and the step metrics the App measured.

use crate::control::ident::{PositionFit, SpeedFit};
use crate::control::metrics::StepMetrics;
use crate::control::pid::PidGains;
use crate::datalog::Sample;
use crate::experiment::SpeedDifference;
use crate::session::lab::{LabEvent, LabMode};

/// A regulated speed below this fraction of its set-point is a loaded (held) wheel:
/// how a brick, which has no `d`, shows a wheel held by hand.
pub const LOADED_FRACTION: f64 = 0.6;

/// An applied PWM this far above the free wheel's at the same set-point is a loaded
/// wheel too, %: the firmware answering a hand that holds the wheel on a brick.
pub const LOADED_PWM_RISE_PCT: f64 = 15.0;

/// The start of each phase (free, held) left out of its means: the regulator's
/// transient, s.
pub const SETTLE_S: f64 = 0.5;

/// The least time a phase's means are taken over, s.
pub const MIN_MEAN_S: f64 = 0.3;

/// Speed set-points smaller than this are no regulation to watch, deg/s.
const MIN_SETPOINT_DPS: f64 = 20.0;

/// The steps kept, the latest last.
const STEPS_KEPT: usize = 32;

/// Lab 1's means over one phase of the wheel (free or held), after its transient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Means {
    /// The regulator's speed set-point, deg/s.
    pub setpoint_dps: f64,
    pub speed_dps: f64,
    /// The PWM the firmware applied, %.
    pub pwm_pct: f64,
    /// The largest |PWM| the firmware applied over the same time, %.
    pub max_pwm_pct: f64,
    /// The time the means are over, s.
    pub over_s: f64,
}

/// The phase the wheel is in now, and its sums.
#[derive(Debug, Clone, Copy)]
struct Phase {
    loaded: bool,
    setpoint_dps: f64,
    start_s: f64,
    n: u32,
    speed_sum: f64,
    pwm_sum: f64,
    pwm_max: f64,
    first_s: Option<f64>,
    last_s: f64,
}

/// Lab 1's phases: the latest means with the wheel free, held, and let go after a hold.
#[derive(Debug, Clone, Default)]
pub struct SpeedPhases {
    current: Option<Phase>,
    /// Whether the current phase came after a hold.
    after_hold: bool,
    pub free: Option<Means>,
    pub held: Option<Means>,
    pub released: Option<Means>,
}

impl SpeedPhases {
    /// A sample of mode 1's regulation. The simulator's samples say whether its wheel
    /// is held; a brick's do not, and a wheel held by hand is seen by what it does: the
    /// speed far below its set-point, or the firmware's PWM far above the free wheel's.
    fn push(&mut self, s: &Sample, simulated: bool) {
        let Some(sp) = s.setpoint_dps.filter(|sp| sp.abs() >= MIN_SETPOINT_DPS) else {
            self.current = None;
            return;
        };
        let loaded = self.loaded(s, sp, simulated);
        let same = self
            .current
            .is_some_and(|p| p.loaded == loaded && (p.setpoint_dps - sp).abs() < 1.0);
        if !same {
            self.start_phase(loaded, sp, s.t_s);
        }
        if let Some(m) = self.current.as_mut().and_then(|p| p.take(s)) {
            self.set_means(m);
        }
    }

    /// Whether the wheel is loaded at sample `s` of set-point `sp`.
    fn loaded(&self, s: &Sample, sp: f64, simulated: bool) -> bool {
        let pwm_up = self.free.is_some_and(|f| {
            (f.setpoint_dps - sp).abs() < 1.0
                && s.actual_pwm_pct.abs() > f.pwm_pct.abs() + LOADED_PWM_RISE_PCT
        });
        let slow = s.speed_dps.abs() < LOADED_FRACTION * sp.abs();
        s.hold || (!simulated && (pwm_up || slow))
    }

    /// A new phase from `t_s`: the wheel `loaded` or free, at set-point `sp`.
    fn start_phase(&mut self, loaded: bool, sp: f64, t_s: f64) {
        if let Some(p) = self.current {
            self.after_hold |= p.loaded && self.held.is_some();
            // A new set-point starts lab 1 afresh: no hold yet at it.
            if (p.setpoint_dps - sp).abs() >= 1.0 {
                self.after_hold = false;
            }
        }
        self.current = Some(Phase {
            loaded,
            setpoint_dps: sp,
            start_s: t_s,
            n: 0,
            speed_sum: 0.0,
            pwm_sum: 0.0,
            pwm_max: 0.0,
            first_s: None,
            last_s: t_s,
        });
    }

    /// The current phase's means `m`, as the phase is (held, let go, or free).
    fn set_means(&mut self, m: Means) {
        let loaded = self.current.is_some_and(|p| p.loaded);
        match (loaded, self.after_hold) {
            (true, _) => self.held = Some(m),
            (false, true) => self.released = Some(m),
            (false, false) => {
                self.free = Some(m);
                // A free phase at a new set-point: its hold and release are to come.
                if self
                    .held
                    .is_some_and(|h| (h.setpoint_dps - m.setpoint_dps).abs() >= 1.0)
                {
                    self.held = None;
                    self.released = None;
                }
            }
        }
    }
}

impl Phase {
    /// Count sample `s` once the transient is over; the means once they are over long
    /// enough.
    fn take(&mut self, s: &Sample) -> Option<Means> {
        if s.t_s - self.start_s + 1e-9 < SETTLE_S {
            return None;
        }
        self.n += 1;
        self.speed_sum += s.speed_dps;
        self.pwm_sum += s.actual_pwm_pct;
        self.pwm_max = self.pwm_max.max(s.actual_pwm_pct.abs());
        let first_s = *self.first_s.get_or_insert(s.t_s);
        self.last_s = s.t_s;
        let over_s = self.last_s - first_s;
        (over_s + 1e-9 >= MIN_MEAN_S).then(|| Means {
            setpoint_dps: self.setpoint_dps,
            speed_dps: self.speed_sum / f64::from(self.n),
            pwm_pct: self.pwm_sum / f64::from(self.n),
            max_pwm_pct: self.pwm_max,
            over_s,
        })
    }
}

/// A set-point step measured in mode 2 or 4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    pub mode: LabMode,
    /// When the step was made, session time, s.
    pub t0_s: f64,
    /// The gains it ran with (those in force when it was first measured).
    pub gains: PidGains,
    /// Its metrics as last measured.
    pub metrics: StepMetrics,
}

/// The relay test's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelayFound {
    pub ku_pct_per_deg: f64,
    pub tu_s: f64,
    /// The limit cycle's amplitude a (half peak-to-peak), deg.
    pub amplitude_deg: f64,
    /// The relay's amplitude d, %.
    pub relay_pct: f64,
}

/// Lab 3's fit, the numbers paper 000 §IV writes down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionFound {
    /// θ at 2 s of the 100 % step, rad.
    pub theta_2s_rad: f64,
    /// The first estimate K0 = θ/(t·V), rad/s/V.
    pub k0_rad_per_s_per_v: f64,
    pub k_rad_per_s_per_v: f64,
    pub wn_rad_per_s: f64,
    pub zeta: f64,
    pub rmse_deg: f64,
    pub battery_v: f64,
}

impl PositionFound {
    fn of(f: &PositionFit) -> PositionFound {
        PositionFound {
            theta_2s_rad: f.theta_k0_rad(),
            k0_rad_per_s_per_v: f.initial_k_rad_per_s_per_v,
            k_rad_per_s_per_v: f.model.k_rad_per_s_per_v,
            wn_rad_per_s: f.model.wn_rad_per_s,
            zeta: f.model.zeta,
            rmse_deg: f.model.rmse_deg,
            battery_v: f.battery_v,
        }
    }
}

/// Paper 001's speed model, as its §4.1 writes it down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedFound {
    pub steady_rpm: f64,
    /// K = steady rpm / 100 (paper 001's reading of the 90 % step), rpm/%.
    pub k_rpm_per_pct: f64,
    /// τ at 63.2 % of the steady speed, s (the paper's method).
    pub tau_632_s: f64,
    /// τ of the least-squares fit, s.
    pub tau_ls_s: f64,
}

/// Everything the session has done that the lab sheet ticks.
#[derive(Debug, Clone, Default)]
pub struct Done {
    pub speed: SpeedPhases,
    steps: Vec<StepRecord>,
    pub relay: Option<RelayFound>,
    /// The Z-N oscillation search's Ku (%/deg) and Tu (s).
    pub zn_search: Option<(f64, f64)>,
    pub position_fit: Option<PositionFound>,
    pub speed_fit: Option<SpeedFound>,
    /// The gains mode 4's `D` designed, %/deg.
    pub designed: Option<PidGains>,
    /// Paper 001's runs: without and with the coupling.
    pub cross: Option<(SpeedDifference, SpeedDifference)>,
}

impl Done {
    /// A sample of the screen's port in `mode`, from the simulator or a brick.
    pub fn on_sample(&mut self, mode: LabMode, s: &Sample, simulated: bool) {
        if mode == LabMode::SpeedReg {
            self.speed.push(s, simulated);
        } else {
            self.speed.current = None;
        }
    }

    /// An event of the lab (before the App's results take it).
    pub fn on_event(&mut self, e: &LabEvent) {
        match e {
            LabEvent::RelayDone(r) => {
                self.relay = Some(RelayFound {
                    ku_pct_per_deg: r.ku_pct_per_deg,
                    tu_s: r.tu_s,
                    amplitude_deg: r.amplitude_deg,
                    relay_pct: r.relay_pct,
                });
            }
            LabEvent::ZnDone {
                ku_pct_per_deg,
                tu_s,
                ..
            } => self.zn_search = Some((*ku_pct_per_deg, *tu_s)),
            LabEvent::Identified(f) => self.position_fit = Some(PositionFound::of(f)),
            LabEvent::SpeedIdentified(f) => self.speed_fit = Some(speed_found(f)),
            LabEvent::CrossCoupled { without, with, .. } => self.cross = Some((*without, *with)),
            _ => {}
        }
    }

    /// The latest step, made at `t0_s` with `gains` in force, measured as `metrics` in
    /// `mode` (each frame: the record of a step is updated as it goes on). A step keeps
    /// the mode and gains it was first seen with: one made in mode 4 and seen again from
    /// mode 2 stays mode 4's.
    pub fn on_step(&mut self, mode: LabMode, t0_s: f64, gains: PidGains, metrics: StepMetrics) {
        match self.steps.iter_mut().rev().find(|s| s.t0_s == t0_s) {
            Some(seen) => seen.metrics = metrics,
            None => {
                if self.steps.len() >= STEPS_KEPT {
                    self.steps.remove(0);
                }
                self.steps.push(StepRecord {
                    mode,
                    t0_s,
                    gains,
                    metrics,
                });
            }
        }
    }

    /// The step made at `t0_s`, if it was measured.
    pub fn step_at(&self, t0_s: f64) -> Option<&StepRecord> {
        self.steps.iter().rev().find(|s| s.t0_s == t0_s)
    }

    /// The steps measured in `mode`, oldest first.
    pub fn steps(&self, mode: LabMode) -> impl DoubleEndedIterator<Item = &StepRecord> {
        self.steps.iter().filter(move |s| s.mode == mode)
    }
}

fn speed_found(f: &SpeedFit) -> SpeedFound {
    SpeedFound {
        steady_rpm: f.point_632.steady_rpm,
        k_rpm_per_pct: f.point_632.k_rpm_per_pct,
        tau_632_s: f.point_632.tau_s,
        tau_ls_s: f.least_squares.tau_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::Port;

    fn sample(t_s: f64, speed_dps: f64, pwm_pct: f64, hold: bool) -> Sample {
        Sample {
            t_s,
            port: Port::A,
            setpoint_deg: None,
            setpoint_dps: Some(500.0),
            angle_deg: 0.0,
            speed_dps,
            pwm_pct: 50.0,
            actual_pwm_pct: pwm_pct,
            battery_v: 8.28,
            kp: None,
            ki: None,
            kd: None,
            hold,
            event: String::new(),
        }
    }

    #[test]
    fn lab_1s_means_are_taken_free_held_and_let_go_after_the_transient() {
        let mut d = Done::default();
        let mut t = 0.0;
        let mut feed = |d: &mut Done, secs: f64, speed: f64, pwm: f64, hold: bool| {
            let end = t + secs;
            while t < end - 1e-9 {
                d.on_sample(LabMode::SpeedReg, &sample(t, speed, pwm, hold), false);
                t += 0.02;
            }
        };
        // Free: 500 deg/s and 40 %, after its transient (480 and 90 %, left out).
        feed(&mut d, SETTLE_S, 480.0, 90.0, false);
        feed(&mut d, 0.7, 500.0, 40.0, false);
        let free = d.speed.free.expect("free means");
        assert!((free.speed_dps - 500.0).abs() < 1e-9, "{free:?}");
        assert!((free.pwm_pct - 40.0).abs() < 1e-9);
        assert!(d.speed.held.is_none());
        // Held by hand (a brick, no d): the speed falls below 60 % of the set-point.
        feed(&mut d, SETTLE_S, 100.0, 100.0, false);
        assert!(d.speed.held.is_none(), "still in its transient");
        feed(&mut d, 0.5, 200.0, 100.0, false);
        let held = d.speed.held.expect("held means");
        assert!((held.speed_dps - 200.0).abs() < 1e-9 && held.pwm_pct == 100.0);
        assert!(d.speed.released.is_none());
        // Let go: free again, after the hold.
        feed(&mut d, 1.0, 505.0, 45.0, false);
        let rel = d.speed.released.expect("let go");
        assert!((rel.speed_dps - 505.0).abs() < 1e-9);
        assert_eq!(
            d.speed.free,
            Some(free),
            "the free means before the hold stay"
        );
        // Another mode: no more lab 1 samples counted.
        d.on_sample(LabMode::Position, &sample(t, 0.0, 0.0, true), false);
        assert_eq!(d.speed.released, Some(rel));
    }

    #[test]
    fn a_wheel_held_by_hand_is_seen_by_the_pwm_the_firmware_raises() {
        // A brick: no hold flag; the firmware keeps the speed and raises the PWM.
        let mut d = Done::default();
        let mut t = 0.0;
        let mut feed = |d: &mut Done, secs: f64, pwm: f64| {
            let end = t + secs;
            while t < end - 1e-9 {
                d.on_sample(LabMode::SpeedReg, &sample(t, 495.0, pwm, false), false);
                t += 0.02;
            }
        };
        feed(&mut d, 1.0, 50.0);
        assert!(d.speed.held.is_none());
        // 10 points up: the regulator's own wander, not a hold.
        feed(&mut d, 1.0, 60.0);
        assert!(d.speed.held.is_none(), "{:?}", d.speed.held);
        feed(&mut d, 1.0, 80.0);
        let held = d.speed.held.expect("held by hand");
        assert!((held.pwm_pct - 80.0).abs() < 1e-9 && held.speed_dps == 495.0);
        feed(&mut d, 1.0, 52.0);
        assert!(
            d.speed
                .released
                .is_some_and(|m| (m.pwm_pct - 52.0).abs() < 1e-9)
        );
    }

    #[test]
    fn a_steps_record_keeps_its_gains_and_follows_its_metrics() {
        let mut d = Done::default();
        let m = |os: f64| StepMetrics {
            rise_time_s: Some(0.2),
            settling_time_s: None,
            overshoot_pct: os,
            peak_deg: 500.0,
            peak_time_s: 0.3,
            steady_state_error_deg: 1.0,
        };
        let g1 = PidGains {
            kp: 1.0,
            ki: 0.0,
            kd: 0.02,
        };
        let g2 = PidGains { kp: 2.0, ..g1 };
        d.on_step(LabMode::Position, 1.0, g1, m(1.0));
        d.on_step(LabMode::Position, 1.0, g2, m(2.0));
        d.on_step(LabMode::Design, 5.0, g2, m(3.0));
        // Seen again from mode 2: still mode 4's step.
        d.on_step(LabMode::Position, 5.0, g1, m(3.5));
        let pos: Vec<_> = d.steps(LabMode::Position).collect();
        assert_eq!(pos.len(), 1);
        assert_eq!(pos[0].gains, g1, "the gains it started with");
        assert_eq!(
            pos[0].metrics.overshoot_pct, 2.0,
            "the metrics as last measured"
        );
        let des: Vec<_> = d.steps(LabMode::Design).collect();
        assert_eq!(des.len(), 1);
        assert_eq!((des[0].gains, des[0].metrics.overshoot_pct), (g2, 3.5));
    }
}
