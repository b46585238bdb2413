//! What the plots show: the main port's traces and the time window they are drawn in.

use std::collections::VecDeque;

use crate::datalog::Sample;
use crate::tui::plot::{self, TraceBuf};

/// Seconds of history kept per trace (the longest time base).
const HISTORY_S: f64 = 60.0;

/// The time bases offered, in seconds.
pub const TIME_BASES_S: [f64; 7] = [2.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0];

/// Set-point steps remembered (the trigger draws the last two).
const STEPS_KEPT: usize = 16;

/// How the traces cross a chart: rolling (the newest sample at the right edge, the
/// trace scrolling left under it), or sweeping (written left to right over the time
/// base and wrapping, as a bench oscilloscope or a patient monitor draws it: a frame
/// changes only the columns the new samples reach).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Display {
    #[default]
    Roll,
    Sweep,
}

impl Display {
    /// Its name, as the header and `--display` spell it.
    pub fn name(self) -> &'static str {
        match self {
            Display::Roll => "roll",
            Display::Sweep => "sweep",
        }
    }
}

/// Where a sweep stands: the time its pass over the chart began and the write
/// position, seconds from there (in `[0, timebase)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepAt {
    pub start_s: f64,
    pub write_s: f64,
}

/// The sweep at time `t_s` over a time base of `timebase_s`: passes start at whole
/// multiples of the time base.
pub fn sweep_at(t_s: f64, timebase_s: f64) -> SweepAt {
    let pass = (t_s / timebase_s).floor();
    let start_s = pass * timebase_s;
    SweepAt {
        start_s,
        write_s: (t_s - start_s).clamp(0.0, timebase_s),
    }
}

/// The least part of its y range a chart's traces fill for autoscale to keep the range.
pub const FILL_KEPT: f64 = 0.3;

/// The traces of the main port.
#[derive(Debug, Clone, Default)]
pub struct Traces {
    pub angle: TraceBuf,
    pub setpoint: TraceBuf,
    pub speed: TraceBuf,
    pub speed_setpoint: TraceBuf,
    pub pwm: TraceBuf,
    pub actual_pwm: TraceBuf,
}

impl Traces {
    fn new(capacity: usize) -> Traces {
        Traces {
            angle: TraceBuf::with_capacity(capacity),
            setpoint: TraceBuf::with_capacity(capacity),
            speed: TraceBuf::with_capacity(capacity),
            speed_setpoint: TraceBuf::with_capacity(capacity),
            pwm: TraceBuf::with_capacity(capacity),
            actual_pwm: TraceBuf::with_capacity(capacity),
        }
    }

    fn clear(&mut self) {
        for b in [
            &mut self.angle,
            &mut self.setpoint,
            &mut self.speed,
            &mut self.speed_setpoint,
            &mut self.pwm,
            &mut self.actual_pwm,
        ] {
            b.clear();
        }
    }
}

/// What the plots show: the main port's traces of the last minute and its samples (for
/// the figures), the time of the newest sample, the time base, whether the display is
/// frozen, autoscaled or triggered, and the set-point steps seen. It owns the samples'
/// way into the traces; the keys change only how they are shown.
#[derive(Debug, Clone)]
pub struct Scope {
    /// The main port's traces, a minute of each.
    traces: Traces,
    /// Time of the newest sample, in seconds.
    now_s: f64,
    /// The time base: seconds across a chart (one of [`TIME_BASES_S`]).
    timebase_s: f64,
    /// Display frozen at this time (acquisition goes on).
    frozen_at_s: Option<f64>,
    /// Autoscale on; when off, the y bounds are frozen at `frozen_bounds`.
    autoscale: bool,
    /// The y bounds (angle, speed, PWM) kept while autoscale is off.
    frozen_bounds: Option<[[f64; 2]; 3]>,
    /// Trigger mode: each set-point step at t = 0, the previous one dim beside it.
    trigger: bool,
    /// Rolling or sweeping traces.
    display: Display,
    /// The y bounds each chart (angle, speed, PWM) was last drawn with: autoscale keeps
    /// them while the traces fit them well enough ([`Scope::steady_bounds`]). Set by the
    /// view as it draws.
    shown_bounds: std::cell::Cell<[Option<[f64; 2]>; 3]>,
    /// Times of the set-point steps seen (the last [`STEPS_KEPT`]).
    steps_s: Vec<f64>,
    /// The newest sample's set-point, to tell a step from a held set-point.
    last_setpoint: Option<f64>,
    /// The main port's samples of the last minute, for the figures (`p`).
    history: VecDeque<Sample>,
    /// How many samples `history` keeps: a minute's worth.
    history_cap: usize,
}

impl Scope {
    /// Empty traces for a loop of period `period_s`, a 10 s time base, autoscaled.
    pub fn new(period_s: f64) -> Scope {
        let capacity = (HISTORY_S / period_s).ceil() as usize + 1;
        Scope {
            traces: Traces::new(capacity),
            now_s: 0.0,
            timebase_s: 10.0,
            frozen_at_s: None,
            autoscale: true,
            frozen_bounds: None,
            trigger: false,
            display: Display::Roll,
            shown_bounds: std::cell::Cell::new([None; 3]),
            steps_s: Vec::new(),
            last_setpoint: None,
            history: VecDeque::with_capacity(capacity),
            history_cap: capacity,
        }
    }

    /// The main port's traces.
    pub fn traces(&self) -> &Traces {
        &self.traces
    }

    /// Time of the newest sample, in seconds.
    pub fn now_s(&self) -> f64 {
        self.now_s
    }

    /// The time base, seconds across a chart.
    pub fn timebase_s(&self) -> f64 {
        self.timebase_s
    }

    /// The time the display is frozen at, if it is.
    pub fn frozen_at_s(&self) -> Option<f64> {
        self.frozen_at_s
    }

    /// Whether the y scales follow the traces.
    pub fn autoscale(&self) -> bool {
        self.autoscale
    }

    /// The y bounds kept while autoscale is off (angle, speed, PWM).
    pub fn frozen_bounds(&self) -> Option<[[f64; 2]; 3]> {
        self.frozen_bounds
    }

    /// Whether each step is drawn from its start (trigger mode).
    pub fn trigger(&self) -> bool {
        self.trigger
    }

    /// Rolling or sweeping traces.
    pub fn display(&self) -> Display {
        self.display
    }

    /// Roll or sweep.
    pub fn set_display(&mut self, display: Display) {
        self.display = display;
    }

    /// Roll after sweep, sweep after roll; the display now.
    pub fn toggle_display(&mut self) -> Display {
        self.display = match self.display {
            Display::Roll => Display::Sweep,
            Display::Sweep => Display::Roll,
        };
        self.display
    }

    /// Where the sweep stands at the time shown (the freeze's, else the newest
    /// sample's).
    pub fn sweep(&self) -> SweepAt {
        sweep_at(self.frozen_at_s.unwrap_or(self.now_s), self.timebase_s)
    }

    /// The y bounds chart `index` (0 angle, 1 speed, 2 PWM) is drawn with for traces
    /// spanning `data` (already padded): the bounds it was drawn with last time while
    /// the traces stay inside them and fill at least [`FILL_KEPT`] of them, else
    /// `data` rounded out to a nice step. So autoscale moves in steps, and a wiggle
    /// does not rescale (and redraw) a whole chart.
    pub fn steady_bounds(&self, index: usize, data: [f64; 2]) -> [f64; 2] {
        let mut shown = self.shown_bounds.get();
        let slot = index.min(2);
        let kept = shown[slot].filter(|&[lo, hi]| {
            let span = hi - lo;
            data[0] >= lo && data[1] <= hi && data[1] - data[0] >= FILL_KEPT * span
        });
        let bounds = kept.unwrap_or_else(|| plot::nice_bounds(data, 6).0);
        shown[slot] = Some(bounds);
        self.shown_bounds.set(shown);
        bounds
    }

    /// Times of the set-point steps seen, oldest first.
    pub fn steps_s(&self) -> &[f64] {
        &self.steps_s
    }

    /// The main port's samples of the last minute, oldest first.
    pub fn history(&self) -> &VecDeque<Sample> {
        &self.history
    }

    /// Take a sample of the main port; whether it is a new set-point step.
    pub fn push(&mut self, s: &Sample) -> bool {
        let t = s.t_s;
        self.now_s = t;
        if self.history.len() >= self.history_cap {
            self.history.pop_front();
        }
        self.history.push_back(s.clone());
        let tr = &mut self.traces;
        tr.angle.push(t, s.angle_deg);
        if let Some(sp) = s.setpoint_deg {
            tr.setpoint.push(t, sp);
        }
        tr.speed.push(t, s.speed_dps);
        if let Some(sp) = s.setpoint_dps {
            tr.speed_setpoint.push(t, sp);
        }
        tr.pwm.push(t, s.pwm_pct);
        tr.actual_pwm.push(t, s.actual_pwm_pct);
        // A step is a change of the set-point (a loop starting to hold where it is is not).
        let changed = s.setpoint_deg.is_some() && s.setpoint_deg != self.last_setpoint;
        self.last_setpoint = s.setpoint_deg;
        // Nor is one that re-bases after a procedure: its set-point is where the motor is.
        let step = changed && s.is_setpoint_step();
        if step {
            self.steps_s.push(t);
            if self.steps_s.len() > STEPS_KEPT {
                self.steps_s.remove(0);
            }
        }
        step
    }

    /// Forget the steps seen (a procedure moves the motor: the last step ends there).
    pub fn clear_steps(&mut self) {
        self.steps_s.clear();
    }

    /// Forget the traces and the samples (a new session starts its clock at 0 again).
    pub fn clear(&mut self) {
        self.traces.clear();
        self.steps_s.clear();
        self.history.clear();
        self.last_setpoint = None;
        self.now_s = 0.0;
    }

    /// The latest set-point step: (its time s, the set-point deg, the angle before it
    /// deg), the angle read up to 1.5 periods (`period_s`) before the step.
    pub fn latest_step(&self, period_s: f64) -> Option<(f64, f64, f64)> {
        let t0 = *self.steps_s.last()?;
        let sp = self.traces.setpoint.window(t0, self.now_s).first()?.1;
        let y0 = self.traces.angle.window(t0 - period_s * 1.5, t0).first()?.1;
        Some((t0, sp, y0))
    }

    /// The measured angle since the latest step, (t from the step s, angle deg).
    pub fn measured_step(&self) -> Vec<(f64, f64)> {
        match self.steps_s.last() {
            Some(&t0) => self
                .traces
                .angle
                .window(t0, t0 + 5.0)
                .iter()
                .map(|&(t, a)| (t - t0, a))
                .collect(),
            None => Vec::new(),
        }
    }

    /// The y bounds the charts have now (angle with set-point, speed, PWM).
    pub fn current_bounds(&self) -> [[f64; 2]; 3] {
        let t1 = self.frozen_at_s.unwrap_or(self.now_s);
        let t0 = t1 - self.timebase_s;
        let tr = &self.traces;
        [
            plot::auto_bounds(&[tr.angle.window(t0, t1), tr.setpoint.window(t0, t1)], 10.0),
            plot::auto_bounds(&[tr.speed.window(t0, t1)], 20.0),
            [-100.0, 100.0],
        ]
    }

    /// Freeze the display at the newest sample, or let it go on.
    pub fn toggle_freeze(&mut self) {
        self.frozen_at_s = match self.frozen_at_s {
            Some(_) => None,
            None => Some(self.now_s),
        };
    }

    /// Let the display go on (a replay's seek shows its time).
    pub fn unfreeze(&mut self) {
        self.frozen_at_s = None;
    }

    /// The next time base up (`up`) or down, within [`TIME_BASES_S`].
    pub fn change_timebase(&mut self, up: bool) {
        let i = TIME_BASES_S
            .iter()
            .position(|t| *t >= self.timebase_s)
            .unwrap_or(0);
        let i = if up {
            (i + 1).min(TIME_BASES_S.len() - 1)
        } else {
            i.saturating_sub(1)
        };
        self.timebase_s = TIME_BASES_S[i];
    }

    /// Autoscale on or off (off keeps the scale the screen has now); whether it is on.
    pub fn toggle_autoscale(&mut self) -> bool {
        self.autoscale = !self.autoscale;
        self.frozen_bounds = (!self.autoscale).then(|| self.current_bounds());
        self.autoscale
    }

    /// Trigger mode on or off; whether it is on.
    pub fn toggle_trigger(&mut self) -> bool {
        self.trigger = !self.trigger;
        self.trigger
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sweep_wraps_at_each_whole_time_base() {
        assert_eq!(
            sweep_at(6.0, 10.0),
            SweepAt {
                start_s: 0.0,
                write_s: 6.0
            }
        );
        let at = sweep_at(13.25, 10.0);
        assert_eq!(at.start_s, 10.0);
        assert!((at.write_s - 3.25).abs() < 1e-12);
        assert_eq!(sweep_at(20.0, 5.0).start_s, 20.0);
        assert_eq!(sweep_at(20.0, 5.0).write_s, 0.0);
    }

    #[test]
    fn autoscale_keeps_its_bounds_for_a_wiggle_and_steps_for_a_change() {
        let s = Scope::new(0.02);
        // First: the data rounded out to a nice step.
        assert_eq!(s.steady_bounds(0, [-25.0, 525.0]), [-100.0, 600.0]);
        // A wiggle inside: kept.
        assert_eq!(s.steady_bounds(0, [-20.0, 530.0]), [-100.0, 600.0]);
        assert_eq!(s.steady_bounds(0, [300.0, 600.0]), [-100.0, 600.0]);
        // Out of the bounds: a new scale.
        assert_eq!(s.steady_bounds(0, [-25.0, 1025.0]), [-200.0, 1200.0]);
        // Filling less than FILL_KEPT of them: a new, tighter scale.
        assert_eq!(s.steady_bounds(0, [495.0, 505.0]), [494.0, 506.0]);
        // Each chart keeps its own.
        assert_eq!(s.steady_bounds(1, [-5.0, 5.0]), [-6.0, 6.0]);
        assert_eq!(s.steady_bounds(0, [496.0, 504.0]), [494.0, 506.0]);
    }
}
