//! What the procedures and the latest step found, and what mode 4 works out from them.

use crate::control::design::{self, Design, DesignTarget};
use crate::control::ident::{PositionFit, SpeedFit};
use crate::control::lti::{self, Tf};
use crate::control::metrics::{self, StepMetrics};
use crate::control::motor_design::{self, MotorDesign, MotorProblem, OutOfReach};
use crate::control::pid::PidGains;
use crate::control::tuning::{self, TuningRow, TuningRule};
use crate::experiment::{Level, SpeedDifference};
use crate::session::lab::{LabEvent, Procedure};

use super::scope::Scope;

/// A procedure's progress, for the panels.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Progress {
    #[default]
    None,
    Relay {
        peaks: usize,
    },
    Zn {
        levels: Vec<Level>,
    },
    Identify {
        since_s: f64,
    },
    Cross {
        since_s: f64,
    },
}

/// Paper 001's two runs: their speed differences and E traces (t s, deg/s).
#[derive(Debug, Clone, PartialEq)]
pub struct CrossResult {
    pub without: SpeedDifference,
    pub with: SpeedDifference,
    pub e_without: Vec<(f64, f64)>,
    pub e_with: Vec<(f64, f64)>,
}

/// Bode data of mode 4: (ω rad/s, |G| dB, ∠G deg) of the ZOH plant and of the loop.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BodeData {
    pub plant: Vec<(f64, f64, f64)>,
    pub loop_: Vec<(f64, f64, f64)>,
    pub plant_margins: Option<lti::Margins>,
    pub loop_margins: Option<lti::Margins>,
}

/// What the status line says of an event: its text, and whether it is an error.
pub type Said = (String, bool);

/// What mode 4's Bode data is worked out for: the gains and the model's numerator and
/// denominator, bit for bit. The battery's voltage (which scales the loop's gain) is not in
/// it: as the prediction, the data stays as it was worked out until the gains or the
/// model change.
type BodeKey = ([u64; 3], Vec<u64>, Vec<u64>);

/// The gains, bit for bit (a cache's key).
fn gain_bits(g: PidGains) -> [u64; 3] {
    [g.kp.to_bits(), g.ki.to_bits(), g.kd.to_bits()]
}

/// The PID in force as the loop runs it, C(z) in the model's units (V/rad).
fn controller(gains: PidGains, battery_v: f64, period_s: f64) -> Result<Tf, design::DesignError> {
    design::loop_pid_tf(gains, battery_v.max(1.0), period_s, 0.0)
}

/// What the procedures and the latest step found: the step's metrics (and the verdict
/// kept when the loop left the step), the running procedure's progress, Ku and Tu with
/// the tuning rules, the fitted model, mode 4's design, Bode data and predicted step (each
/// worked out once for what it depends on), and paper 001's two runs. It takes the lab's
/// events and says what they found; the panels read it.
#[derive(Debug, Clone, Default)]
pub struct Results {
    /// The latest step's metrics against the spec, worked out each frame ([`Self::measure`]).
    metrics: Option<StepMetrics>,
    /// When the latest step's data ended (the loop left for another mode), and its
    /// metrics as they were then: a verdict stays about the step it names, whatever
    /// the motor did since.
    step_closed: Option<(f64, Option<StepMetrics>)>,
    /// The angle the latest step started from, deg: its peak is shown from there.
    step_y0_deg: Option<f64>,
    /// The running procedure's progress.
    progress: Progress,
    /// Ku (%/deg), Tu (s), and what found them (the relay test or the Z-N search).
    pub ku_tu: Option<(f64, f64, &'static str)>,
    /// The relay test's relay amplitude d (%) and limit-cycle amplitude a (deg), when
    /// Ku came from it.
    relay_d_a: Option<(f64, f64)>,
    /// The tuning rules' gains from Ku and Tu.
    rules: Vec<TuningRow>,
    /// The position model identified (lab 3).
    fit: Option<PositionFit>,
    /// Paper 001's speed model of the latest step (mode 3's `m`).
    speed_fit: Option<SpeedFit>,
    /// Mode 4's PID design on the model, checked at the motor for the panel's step.
    motor: Option<MotorDesign>,
    /// Bode data of the model and the loop with the gains in force.
    bode: BodeData,
    /// The gains and model `bode` is for.
    bode_for: Option<BodeKey>,
    /// The linear model's closed-loop step for the latest step (t from the step s,
    /// angle deg) with the gains in force, next to the measured one.
    predicted: Vec<(f64, f64)>,
    /// The step (t0, set-point, angle before it) and gains `predicted` is for.
    predicted_for: Option<(f64, f64, f64, [u64; 3])>,
    /// Paper 001's two runs.
    cross: Option<CrossResult>,
}

impl Results {
    /// The latest step's metrics, as of the last frame.
    pub fn metrics(&self) -> Option<StepMetrics> {
        self.metrics
    }

    /// When the latest step ended and its metrics then, if the loop left it.
    pub fn step_closed(&self) -> Option<(f64, Option<StepMetrics>)> {
        self.step_closed
    }

    /// The angle the latest step started from, deg.
    pub fn step_y0_deg(&self) -> Option<f64> {
        self.step_y0_deg
    }

    /// The running procedure's progress.
    pub fn progress(&self) -> &Progress {
        &self.progress
    }

    /// The relay test's d (%) and a (deg), when Ku came from it.
    pub fn relay_d_a(&self) -> Option<(f64, f64)> {
        self.relay_d_a
    }

    /// The tuning rules' gains from Ku and Tu.
    pub fn rules(&self) -> &[TuningRow] {
        &self.rules
    }

    /// The position model identified.
    pub fn fit(&self) -> Option<&PositionFit> {
        self.fit.as_ref()
    }

    /// Mode 4's PID design.
    pub fn design(&self) -> Option<&Design> {
        self.motor.as_ref().map(|m| &m.design)
    }

    /// Mode 4's design as checked at the motor: what it designed for, why, and its step
    /// with the actuator as it is.
    pub fn motor_design(&self) -> Option<&MotorDesign> {
        self.motor.as_ref()
    }

    /// Mode 4's predicted step: the design's loop at the motor (the PWM within ±100 % in
    /// whole percent, the 1° encoder), for the panel's step.
    pub fn design_predicted(&self) -> Option<StepMetrics> {
        self.motor.as_ref().map(|m| m.at_the_motor.step)
    }

    /// Mode 4's Bode data.
    pub fn bode(&self) -> &BodeData {
        &self.bode
    }

    /// The model's step for the latest step, (t from the step s, angle deg).
    pub fn predicted(&self) -> &Vec<(f64, f64)> {
        &self.predicted
    }

    /// Paper 001's two runs.
    pub fn cross(&self) -> Option<&CrossResult> {
        self.cross.as_ref()
    }

    /// The tuning rule to apply when none is selected: Z-N PID, the papers' first choice
    /// (the first rule if it is not there).
    pub fn zn_rule(&self) -> usize {
        self.rules
            .iter()
            .position(|r| r.rule == TuningRule::ZnPid)
            .unwrap_or(0)
    }

    /// The model of mode 4: the identified one, or paper 000's model (6).
    pub fn model(&self) -> (Vec<f64>, Vec<f64>, &'static str) {
        match &self.fit {
            Some(f) => {
                let (n, d) = f.model.num_den_rad_per_v();
                (n, d, "identified")
            }
            None => {
                let (num, den) = crate::control::ident::PAPER_MODEL;
                (num.to_vec(), den.to_vec(), "paper 000 (6)")
            }
        }
    }

    /// Take what a lab event reports; what the status line says of it, if anything. The
    /// lab's figures (`Stats`) are not results: nothing.
    pub fn on_event(&mut self, e: LabEvent) -> Option<Said> {
        match e {
            LabEvent::Started { name, t_s } => {
                self.progress = match name {
                    Procedure::Relay => Progress::Relay { peaks: 0 },
                    Procedure::ZnSearch => Progress::Zn { levels: Vec::new() },
                    Procedure::Identify => Progress::Identify { since_s: t_s },
                    Procedure::CrossCoupled => Progress::Cross { since_s: t_s },
                };
                Some((format!("{name} running: Esc aborts"), false))
            }
            LabEvent::RelayProgress { peaks } => {
                self.progress = Progress::Relay { peaks };
                None
            }
            LabEvent::RelayDone(r) => {
                self.progress = Progress::None;
                self.set_ku_tu(r.ku_pct_per_deg, r.tu_s, "relay");
                self.relay_d_a = Some((r.relay_pct, r.amplitude_deg));
                let text = format!(
                    "relay: Ku {:.3} %/deg, Tu {:.3} s (a = {:.1}°): pick a rule, a applies",
                    r.ku_pct_per_deg, r.tu_s, r.amplitude_deg
                );
                Some((text, false))
            }
            LabEvent::ZnProgress { levels } => {
                self.progress = Progress::Zn { levels };
                None
            }
            LabEvent::ZnDone {
                ku_pct_per_deg,
                tu_s,
                ..
            } => {
                self.progress = Progress::None;
                self.set_ku_tu(ku_pct_per_deg, tu_s, "Z-N search");
                self.relay_d_a = None;
                let text = format!("Z-N search: Ku {ku_pct_per_deg:.3} %/deg, Tu {tu_s:.3} s");
                Some((text, false))
            }
            e => self.on_end(e),
        }
    }

    /// The events that end a procedure without Ku and Tu: a fit, paper 001's runs, an end
    /// or a refusal.
    fn on_end(&mut self, e: LabEvent) -> Option<Said> {
        let said = match e {
            LabEvent::Identified(fit) => {
                let text = format!(
                    "fit: K {:.4} rad/s/V, ωn {:.2} rad/s, RMSE {:.2}°",
                    fit.model.k_rad_per_s_per_v, fit.model.wn_rad_per_s, fit.model.rmse_deg
                );
                self.fit = Some(*fit);
                self.motor = None;
                (text, false)
            }
            LabEvent::SpeedIdentified(fit) => {
                let (m, p) = (&fit.least_squares, &fit.point_632);
                let text = format!(
                    "speed model (paper 001): K {:.3} rpm/%, τ {:.4} s (least squares); \
                     63.2 % point: τ {:.4} s, steady {:.1} rpm",
                    m.k_rpm_per_pct, m.tau_s, p.tau_s, p.steady_rpm
                );
                self.speed_fit = Some(*fit);
                (text, false)
            }
            LabEvent::CrossCoupled {
                without,
                with,
                e_without,
                e_with,
            } => {
                let text = format!(
                    "cross-coupled: E rms {:.1} → {:.1} deg/s",
                    without.e_rms_dps, with.e_rms_dps
                );
                self.cross = Some(CrossResult {
                    without,
                    with,
                    e_without,
                    e_with,
                });
                (text, false)
            }
            LabEvent::Ended { name, why } => (format!("{name}: {why}"), true),
            LabEvent::Refused { why } => (format!("command: {why}"), true),
            // The lab's figures are the header's; the others are `on_event`'s.
            LabEvent::Stats { .. }
            | LabEvent::Started { .. }
            | LabEvent::RelayProgress { .. }
            | LabEvent::RelayDone(_)
            | LabEvent::ZnProgress { .. }
            | LabEvent::ZnDone { .. } => return None,
        };
        self.progress = Progress::None;
        Some(said)
    }

    fn set_ku_tu(&mut self, ku: f64, tu: f64, how: &'static str) {
        self.ku_tu = Some((ku, tu, how));
        self.rules = tuning::rules(ku, tu).unwrap_or_default();
    }

    /// No procedure runs any more (aborted, or the brick is gone).
    pub fn end_procedure(&mut self) {
        self.progress = Progress::None;
    }

    /// Forget the fits (a new identification starts).
    pub fn forget_fit(&mut self) {
        self.fit = None;
        self.speed_fit = None;
    }

    /// Paper 001's first-order speed model of the latest mode 3 step, when `m` asked for it.
    pub fn speed_fit(&self) -> Option<&SpeedFit> {
        self.speed_fit.as_ref()
    }

    /// Forget paper 001's runs (new ones start).
    pub fn forget_cross(&mut self) {
        self.cross = None;
    }

    /// Forget what the analyses of a log found: the fit, paper 001's runs, Ku and Tu with
    /// their rules (a replay plays its log again from the start).
    pub fn forget_analyses(&mut self) {
        self.fit = None;
        self.speed_fit = None;
        self.cross = None;
        self.ku_tu = None;
        self.rules.clear();
    }

    /// The traces are gone: no step was left, no procedure runs.
    pub fn forget_run(&mut self) {
        self.step_closed = None;
        self.progress = Progress::None;
    }

    /// A new set-point step: its metrics are measured afresh.
    pub fn new_step(&mut self) {
        self.step_closed = None;
    }

    /// The loop left the latest step at `now_s`: its verdict is kept as it is now (if
    /// it was not left already).
    pub fn close_step(&mut self, now_s: f64) {
        if self.step_closed.is_none() {
            self.step_closed = Some((now_s, self.metrics));
        }
    }

    /// The metrics of the latest step in `scope` (a loop of period `period_s`), in a
    /// settling band `band`: over its own data only, and as they were when the loop left
    /// it for another mode.
    pub fn measure(&mut self, scope: &Scope, period_s: f64, band: f64) {
        self.metrics = None;
        if let Some((_, kept)) = self.step_closed
            && !scope.steps_s().is_empty()
        {
            self.metrics = kept;
        } else if let Some((t0, sp, y0)) = scope.latest_step(period_s) {
            self.step_y0_deg = Some(y0);
            let win = scope.traces().angle.window(t0, scope.now_s());
            if win.len() > 10 && sp != y0 {
                let (t, y): (Vec<f64>, Vec<f64>) = win.iter().copied().unzip();
                self.metrics = metrics::step_metrics(&t, &y, t0, y0, sp, band).ok();
            }
        }
    }

    /// Design a PID to `target` on the model for the TUI's loop (derivative on the
    /// error) of period `period_s` on a battery of `battery_v`, checked at the motor for
    /// a step of `step_deg` ([`motor_design::design_for_motor`]: a spec out of reach
    /// there is designed for the fastest rise that holds): its gains in %/deg and the
    /// model's name, or why not.
    pub fn run_design(
        &mut self,
        target: &DesignTarget,
        battery_v: f64,
        period_s: f64,
        step_deg: f64,
    ) -> Result<(PidGains, &'static str), String> {
        let (n, d, what) = self.model();
        let plant = Tf::new(n, d).map_err(|e| format!("design: {e}"))?;
        let problem = MotorProblem {
            plant: &plant,
            ts_s: period_s,
            battery_v: battery_v.max(1.0),
            setpoint_deg: step_deg,
        };
        let options = design::DesignOptions {
            derivative_on: crate::control::pid::DerivativeOn::Error,
            // The TUI's loop runs b = 1.
            setpoint_weighting: false,
            ..design::DesignOptions::default()
        };
        let md = motor_design::design_for_motor(&problem, target, &options)
            .map_err(|e| format!("design: {e}"))?;
        let g = md.pid.gains;
        self.motor = Some(md);
        Ok((g, what))
    }

    /// The model's closed-loop step with `gains` for the latest `step` (t0 s, set-point
    /// deg, angle before deg), worked out once for each step and gains.
    pub fn predict(
        &mut self,
        step: Option<(f64, f64, f64)>,
        gains: PidGains,
        battery_v: f64,
        period_s: f64,
    ) {
        let Some((t0, sp, y0)) = step else {
            self.predicted.clear();
            return;
        };
        let key = (t0, sp, y0, gain_bits(gains));
        if self.predicted_for == Some(key) {
            return;
        }
        self.predicted_for = Some(key);
        self.predicted.clear();
        // The loop as it runs at the motor: its PID, the PWM within ±100 % in whole
        // percent, the 1° encoder, for this step's size.
        let (n, d, _) = self.model();
        let pid = crate::control::pid::PidConfig::new(gains);
        let step = Tf::new(n, d).ok().and_then(|p| {
            design::actuated_position_step(&p, pid, battery_v.max(1.0), period_s, sp - y0, 5.0).ok()
        });
        if let Some((t, y)) = step {
            self.predicted = t
                .into_iter()
                .zip(y)
                .filter(|(_, y)| y.is_finite() && y.abs() < 1e6)
                .map(|(t, y)| (t, y0 + y))
                .collect();
        }
    }

    /// The Bode data of the model and of the loop with `gains`, worked out once for each
    /// gains and model (see `BodeKey`).
    pub fn update_bode(&mut self, gains: PidGains, battery_v: f64, period_s: f64) {
        let (n, d, _) = self.model();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        let key = (gain_bits(gains), bits(&n), bits(&d));
        if self.bode_for.as_ref() == Some(&key) {
            return;
        }
        self.bode_for = Some(key);
        self.bode = BodeData::default();
        let Ok(plant) = Tf::new(n, d).and_then(|g| g.c2d_zoh(period_s)) else {
            return;
        };
        let w_max = std::f64::consts::PI / period_s * 0.999;
        let Ok(w) = lti::logspace(0.1, w_max, 200) else {
            return;
        };
        let c = controller(gains, battery_v, period_s);
        self.bode.plant = lti::bode(&plant, &w).unwrap_or_default();
        self.bode.plant_margins = lti::margins(&plant).ok();
        if let Some(Ok(l)) = c.ok().map(|c| c.series(&plant)) {
            self.bode.loop_ = lti::bode(&l, &w).unwrap_or_default();
            self.bode.loop_margins = lti::margins(&l).ok();
        }
    }
}

/// Whether mode 4's spec holds at the motor for its step, and if not what was designed
/// for instead: "rise ≤ 0.2 s out of reach at 500°: designed for 0.487 s (100 % PWM
/// rises it in 0.437 s)".
pub fn design_verdict(md: &MotorDesign) -> String {
    let sp = md.at_the_motor.setpoint_deg;
    let asked = md.asked.max_rise_time_s;
    let full = md.full_power_rise_s.map_or_else(
        || "100 % PWM never takes it to 90 %".to_string(),
        |r| format!("100 % PWM rises it in {r:.3} s"),
    );
    let why = match md.out_of_reach {
        None => return format!("rise ≤ {asked} s holds at {sp}° at the motor ({full})"),
        Some(OutOfReach::FullPower) => full,
        Some(OutOfReach::NoLinearDesign) => "no PID of the search meets it".to_string(),
        Some(OutOfReach::Actuator) => format!(
            "within ±100 % its design rises in {} s",
            md.asked_at_the_motor
                .and_then(|a| a.step.rise_time_s)
                .map_or("—".to_string(), |r| format!("{r:.3}"))
        ),
    };
    format!(
        "rise ≤ {asked} s out of reach at {sp}°: designed for {} s ({why})",
        md.designed_for.max_rise_time_s
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tui::START_GAINS;

    #[test]
    fn the_bode_data_is_worked_out_again_for_new_gains_only() {
        let mut r = Results::default();
        r.update_bode(START_GAINS, 8.0, 0.02);
        let first = r.bode().clone();
        assert!(!first.plant.is_empty() && !first.loop_.is_empty());
        // The battery alone does not change it (see BodeKey).
        r.update_bode(START_GAINS, 7.0, 0.02);
        assert_eq!(r.bode(), &first);
        // New gains: the loop's curve follows, the plant's stays.
        let g = PidGains {
            kp: START_GAINS.kp * 2.0,
            ..START_GAINS
        };
        r.update_bode(g, 8.0, 0.02);
        assert_eq!(r.bode().plant, first.plant);
        assert_ne!(r.bode().loop_, first.loop_);
        // And back: as it was.
        r.update_bode(START_GAINS, 8.0, 0.02);
        assert_eq!(r.bode(), &first);
    }
}
