//! The experiment the TUI keeps running: one [`Lab`] for the whole session, which the
//! user steers through commands ([`LabCommand`]) and which reports through events
//! ([`LabEvent`]), both over channels so that neither side ever waits for the other. In
//! each mode it runs the lab's procedure (firmware speed regulation, the position PID,
//! the relay test, the oscillation search, the identification step, the cross-coupled
//! comparison), with time and angle measured from the procedure's start, and it measures
//! the loop's rate and jitter as it goes.

use std::sync::mpsc::{Receiver, Sender};

use serde_json::json;

use crate::backend::{OutputCommand, Port};
use crate::control::ident::{self, PositionFit, SpeedFit, StepModelKind, Zeta};
use crate::control::pid::{PidConfig, PidGains};
use crate::control::relay::{RelayConfig, RelayResult};
use crate::experiment::{
    Actuation, CrossCoupledConfig, CrossCoupledExperiment, Experiment, ExperimentError,
    ExperimentKind, ExperimentResults, Flow, Level, PositionExperiment, Reading, RelayExperiment,
    SpeedDifference, SpeedRegExperiment, StepExperiment, Tick, ZnSearchConfig, ZnSearchExperiment,
};

/// The five lab screens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabMode {
    SpeedReg = 1,
    Position = 2,
    Identify = 3,
    Design = 4,
    CrossCoupled = 5,
}

impl LabMode {
    pub const ALL: [LabMode; 5] = [
        LabMode::SpeedReg,
        LabMode::Position,
        LabMode::Identify,
        LabMode::Design,
        LabMode::CrossCoupled,
    ];

    /// The screen's title.
    pub fn title(self) -> &'static str {
        match self {
            LabMode::SpeedReg => "Speed regulation",
            LabMode::Position => "Position PID",
            LabMode::Identify => "Identify",
            LabMode::Design => "Model design",
            LabMode::CrossCoupled => "Cross-coupled",
        }
    }

    /// The mode for a number key.
    pub fn from_digit(d: char) -> Option<LabMode> {
        LabMode::ALL
            .into_iter()
            .find(|m| char::from(b'0' + *m as u8) == d)
    }
}

/// The procedures the lab runs on request (the rest of the time it holds or regulates).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Procedure {
    Relay,
    ZnSearch,
    Identify,
    CrossCoupled,
}

impl Procedure {
    /// The experiment it is.
    pub fn kind(self) -> ExperimentKind {
        match self {
            Procedure::Relay => ExperimentKind::Relay,
            Procedure::ZnSearch => ExperimentKind::ZnSearch,
            Procedure::Identify => ExperimentKind::Identify,
            Procedure::CrossCoupled => ExperimentKind::CrossCoupled,
        }
    }
}

impl std::fmt::Display for Procedure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.kind().fmt(f)
    }
}

/// What the user asks the lab to do.
#[derive(Debug, Clone, PartialEq)]
pub enum LabCommand {
    /// Switch screens: the motor holds where it is (position modes) or coasts.
    Mode(LabMode),
    /// New PID gains, applied without a bump.
    Gains(PidGains),
    /// A new position set-point, in degrees (a step).
    Setpoint(f64),
    /// A new speed set-point, in % (mode 1).
    Speed(i32),
    StartRelay(RelayConfig),
    StartZnSearch(ZnSearchConfig),
    /// The open-loop step of lab 3 (power %, seconds), fitted with paper 000's position
    /// model or paper 001's first-order speed model.
    StartIdentify {
        power_pct: i32,
        duration_s: f64,
        model: StepModelKind,
    },
    StartCrossCoupled(CrossCoupledConfig),
    /// Esc: end the running procedure and leave the motor stopped.
    Abort,
}

/// What the lab reports.
#[derive(Debug, Clone, PartialEq)]
pub enum LabEvent {
    /// A procedure started (its name) at session time `t_s`.
    Started {
        name: Procedure,
        t_s: f64,
    },
    /// The relay test's peaks so far.
    RelayProgress {
        peaks: usize,
    },
    RelayDone(RelayResult),
    /// The oscillation search's levels so far.
    ZnProgress {
        levels: Vec<Level>,
    },
    ZnDone {
        ku_pct_per_deg: f64,
        tu_s: f64,
        levels: Vec<Level>,
    },
    /// Lab 3's fit, with the measured trace it was made from.
    Identified(Box<PositionFit>),
    /// Paper 001's first-order speed model of the step (mode 3 with `m`).
    SpeedIdentified(Box<SpeedFit>),
    /// Paper 001's comparison: E = Ω_R − Ω_L of each run.
    CrossCoupled {
        without: SpeedDifference,
        with: SpeedDifference,
        e_without: Vec<(f64, f64)>,
        e_with: Vec<(f64, f64)>,
    },
    /// A procedure ended without a result (aborted, or failed with the reason).
    Ended {
        name: Procedure,
        why: String,
    },
    /// A command that could not be carried out, and why.
    Refused {
        why: String,
    },
    /// The loop's rate and jitter over the last second, and the link's round trips
    /// (p50, p99 in ms) on a real brick.
    Stats {
        rate_hz: f64,
        jitter_p99_ms: f64,
        rtt_ms: Option<(f64, f64)>,
    },
}

enum Proc {
    /// Motor coasting.
    Idle,
    Position(Box<PositionExperiment>),
    Speed(SpeedRegExperiment),
    Relay(Box<RelayExperiment>),
    Zn(Box<ZnSearchExperiment>),
    Identify {
        step: StepExperiment,
        model: StepModelKind,
        power_pct: f64,
        duration_s: f64,
        t: Vec<f64>,
        angle: Vec<f64>,
        battery_v: f64,
    },
    Cross(Box<CrossCoupledExperiment>),
}

/// The session's experiment.
pub struct Lab {
    port: Port,
    period_s: f64,
    mode: LabMode,
    gains: PidGains,
    speed_pct: i32,
    proc: Proc,
    /// Session time and the port's angle when the procedure started.
    origin: (f64, f64),
    /// Ask the procedure to re-base on the next tick (a new one was started).
    rebase: bool,
    /// The procedure started has not ticked yet (its first row is marked in the log).
    first_tick: bool,
    pending_setpoint: Option<f64>,
    commands: Receiver<LabCommand>,
    events: Sender<LabEvent>,
    last_angle_deg: f64,
    jitter: Vec<f64>,
    rtts: Vec<f64>,
    /// A copy of a window for its percentiles, kept so that the loop's thread allocates
    /// nothing once the windows are full.
    scratch: Vec<f64>,
    ticks_since_stats: u32,
    stats_at_s: f64,
    shifted: Vec<Reading>,
}

impl Lab {
    /// A lab on `port` at `period_s`, in position mode holding where the motor is.
    pub fn new(
        port: Port,
        period_s: f64,
        gains: PidGains,
        commands: Receiver<LabCommand>,
        events: Sender<LabEvent>,
    ) -> Result<Lab, ExperimentError> {
        let mut lab = Lab {
            port,
            period_s,
            mode: LabMode::Position,
            gains,
            speed_pct: 50,
            proc: Proc::Idle,
            origin: (0.0, 0.0),
            rebase: true,
            first_tick: false,
            pending_setpoint: None,
            commands,
            events,
            last_angle_deg: 0.0,
            jitter: Vec::new(),
            rtts: Vec::new(),
            scratch: Vec::with_capacity(2 * STATS_WINDOW),
            ticks_since_stats: 0,
            stats_at_s: 0.0,
            shifted: Vec::new(),
        };
        lab.enter_mode(LabMode::Position)?;
        Ok(lab)
    }

    fn position(&self, setpoint_deg: f64) -> Result<Proc, ExperimentError> {
        let exp = PositionExperiment::new(self.port, setpoint_deg, PidConfig::new(self.gains))?;
        Ok(Proc::Position(Box::new(exp)))
    }

    fn enter_mode(&mut self, mode: LabMode) -> Result<(), ExperimentError> {
        self.mode = mode;
        self.proc = match mode {
            LabMode::Position | LabMode::Design => self.position(self.last_angle_deg)?,
            LabMode::SpeedReg => Proc::Speed(SpeedRegExperiment::new(self.port, self.speed_pct)?),
            LabMode::Identify | LabMode::CrossCoupled => Proc::Idle,
        };
        self.rebase = true;
        Ok(())
    }

    /// The running procedure's name, if one is running (not a resting loop).
    fn running(&self) -> Option<Procedure> {
        match self.proc {
            Proc::Relay(_) => Some(Procedure::Relay),
            Proc::Zn(_) => Some(Procedure::ZnSearch),
            Proc::Identify { .. } => Some(Procedure::Identify),
            Proc::Cross(_) => Some(Procedure::CrossCoupled),
            Proc::Idle | Proc::Speed(_) | Proc::Position(_) => None,
        }
    }

    /// A procedure replaced by another command ends: tell the UI.
    fn interrupt(&self, why: &str) {
        if let Some(name) = self.running() {
            self.send(LabEvent::Ended {
                name,
                why: why.to_string(),
            });
        }
    }

    fn send(&self, e: LabEvent) {
        // The UI may have gone (quitting): nothing to tell then.
        let _ = self.events.send(e);
    }

    fn start(&mut self, name: Procedure, proc: Proc, t_s: f64) {
        self.proc = proc;
        self.rebase = true;
        self.first_tick = true;
        self.send(LabEvent::Started { name, t_s });
    }

    /// Back to the mode's resting procedure after a procedure ends.
    fn finish(&mut self) -> Result<(), ExperimentError> {
        self.enter_mode(self.mode)
    }

    fn command(&mut self, c: LabCommand, t_s: f64) -> Result<(), ExperimentError> {
        match c {
            LabCommand::Mode(m) => {
                self.interrupt("stopped: another mode was chosen");
                self.enter_mode(m)?
            }
            LabCommand::Gains(g) => {
                self.gains = g;
                if let Proc::Position(p) = &mut self.proc {
                    p.set_gains(g)?;
                }
            }
            LabCommand::Setpoint(sp) => {
                self.interrupt("stopped by a set-point step");
                if !matches!(self.proc, Proc::Position(_)) {
                    self.proc = self.position(self.last_angle_deg)?;
                }
                self.pending_setpoint = Some(sp);
            }
            LabCommand::Speed(s) => {
                self.speed_pct = s.clamp(-100, 100);
                if self.mode == LabMode::SpeedReg {
                    self.proc = Proc::Speed(SpeedRegExperiment::new(self.port, self.speed_pct)?);
                }
            }
            LabCommand::StartRelay(cfg) => {
                let e = RelayExperiment::new(self.port, 0.0, cfg)?;
                self.start(Procedure::Relay, Proc::Relay(Box::new(e)), t_s);
            }
            LabCommand::StartZnSearch(cfg) => {
                let e = ZnSearchExperiment::new(self.port, cfg)?;
                self.start(Procedure::ZnSearch, Proc::Zn(Box::new(e)), t_s);
            }
            LabCommand::StartIdentify {
                power_pct,
                duration_s,
                model,
            } => {
                let kind = match model {
                    StepModelKind::Position => ExperimentKind::Identify,
                    StepModelKind::Speed => ExperimentKind::SpeedIdentify,
                };
                let step = StepExperiment::new(self.port, power_pct)?.with_name(kind);
                let proc = Proc::Identify {
                    step,
                    model,
                    power_pct: f64::from(power_pct),
                    duration_s,
                    t: Vec::new(),
                    angle: Vec::new(),
                    battery_v: 0.0,
                };
                self.start(Procedure::Identify, proc, t_s);
            }
            LabCommand::StartCrossCoupled(cfg) => {
                let e = CrossCoupledExperiment::new(cfg)?.keeping_traces();
                self.start(Procedure::CrossCoupled, Proc::Cross(Box::new(e)), t_s);
            }
            LabCommand::Abort => {
                let name = self.running();
                // Esc leaves the motor stopped, whatever ran.
                self.proc = Proc::Idle;
                if let Some(name) = name {
                    self.send(LabEvent::Ended {
                        name,
                        why: "aborted (Esc)".to_string(),
                    });
                }
            }
        }
        Ok(())
    }

    fn stats(&mut self, tick: &Tick<'_>) {
        // Rolling windows of the last 10 to 20 s of ticks: a p99 over one second's 50
        // ticks would only be its maximum.
        push_window(&mut self.jitter, (tick.dt_s - self.period_s).abs());
        if let Some(r) = tick.link_rtt_ms {
            push_window(&mut self.rtts, r);
        }
        self.ticks_since_stats += 1;
        if tick.t_s - self.stats_at_s >= 1.0 {
            let span = tick.t_s - self.stats_at_s;
            let (_, jitter_p99_s) = percentiles(&mut self.scratch, &self.jitter);
            let rtt_ms =
                (!self.rtts.is_empty()).then(|| percentiles(&mut self.scratch, &self.rtts));
            self.send(LabEvent::Stats {
                rate_hz: f64::from(self.ticks_since_stats) / span,
                jitter_p99_ms: jitter_p99_s * 1e3,
                rtt_ms,
            });
            self.stats_at_s = tick.t_s;
            self.ticks_since_stats = 0;
        }
    }
}

/// Ticks the header's live figures are taken over (10 s at 50 Hz).
const STATS_WINDOW: usize = 500;

/// The p50 and p99 of `window`, sorted in `scratch` (the window keeps its order).
fn percentiles(scratch: &mut Vec<f64>, window: &[f64]) -> (f64, f64) {
    scratch.clear();
    scratch.extend_from_slice(window);
    crate::stats::p50_p99(scratch)
}

/// Append to a rolling window that keeps the last [`STATS_WINDOW`] to twice that values.
fn push_window(v: &mut Vec<f64>, x: f64) {
    if v.len() >= 2 * STATS_WINDOW {
        v.drain(..STATS_WINDOW);
    }
    v.push(x);
}

impl Lab {
    /// The commands sent since the last tick, the statistics, and the origin a
    /// procedure measures from, moved where the motor is if asked.
    fn take_commands(&mut self, tick: &Tick<'_>) -> Result<(), ExperimentError> {
        while let Ok(c) = self.commands.try_recv() {
            // A command that cannot be carried out (a gain that overflows, say) is
            // reported; it does not end the session.
            if let Err(e) = self.command(c, tick.t_s) {
                self.send(LabEvent::Refused { why: e.to_string() });
            }
        }
        self.stats(tick);
        if let Some(r) = tick.reading(self.port) {
            self.last_angle_deg = r.angle_deg;
        }
        if std::mem::take(&mut self.rebase) {
            self.origin = (tick.t_s, self.last_angle_deg);
            if let Proc::Position(_) = self.proc
                && self.pending_setpoint.is_none()
            {
                // A position loop starts by holding where the motor is.
                self.proc = self.position(self.last_angle_deg)?;
            }
        }
        if let (Some(sp), Proc::Position(p)) = (self.pending_setpoint.take(), &mut self.proc) {
            p.control(&crate::experiment::ExperimentControl::Setpoint(sp))?;
        }
        Ok(())
    }

    /// This tick's actuations as the log and the scope want them.
    fn annotate(&mut self, this_tick: &mut [Actuation], a0: f64) {
        // The oscillation search's first tick carries no event of its own: mark it, so
        // that a replay of the log knows where the search started.
        if std::mem::take(&mut self.first_tick)
            && matches!(self.proc, Proc::Zn(_))
            && let Some(a) = this_tick.iter_mut().find(|a| a.port == self.port)
            && a.event.is_empty()
        {
            a.event = ExperimentKind::ZnSearch.as_str();
        }
        // Procedures that measure from their start annotate relative set-points: the log
        // and the scope show absolute angles.
        if matches!(self.proc, Proc::Relay(_) | Proc::Zn(_)) {
            for a in this_tick.iter_mut().filter(|a| a.port == self.port) {
                if let Some(sp) = a.setpoint_deg.as_mut() {
                    *sp += a0;
                }
            }
        }
    }
}

/// One tick of the running procedure: `tick` in the session's time and angle, `rel`
/// from the procedure's start; its progress and result go out as events.
fn tick_procedure(
    proc: &mut Proc,
    port: Port,
    events: &Sender<LabEvent>,
    tick: &Tick<'_>,
    rel: &Tick<'_>,
    out: &mut Vec<Actuation>,
) -> Result<Flow, ExperimentError> {
    let send = |e: LabEvent| {
        let _ = events.send(e);
    };
    let ended = |name: Procedure, e: ExperimentError| {
        send(LabEvent::Ended {
            name,
            why: e.to_string(),
        });
        Flow::Done
    };
    Ok(match proc {
        Proc::Idle => {
            out.push(Actuation::new(port, OutputCommand::COAST));
            Flow::Continue
        }
        Proc::Position(p) => p.tick(tick, out)?,
        Proc::Speed(s) => s.tick(tick, out)?,
        Proc::Relay(r) => {
            let peaks = r.tuner().peaks().len();
            let res = r.tick(rel, out);
            if r.tuner().peaks().len() != peaks {
                send(LabEvent::RelayProgress {
                    peaks: r.tuner().peaks().len(),
                });
            }
            match res {
                Ok(Flow::Done) => {
                    if let Some(res) = r.result().cloned() {
                        send(LabEvent::RelayDone(res));
                    }
                    Flow::Done
                }
                Ok(f) => f,
                Err(e) => ended(Procedure::Relay, e),
            }
        }
        Proc::Zn(z) => {
            let levels = z.levels().len();
            let res = z.tick(rel, out);
            if z.levels().len() != levels {
                send(LabEvent::ZnProgress {
                    levels: z.levels().to_vec(),
                });
            }
            match res {
                Ok(Flow::Done) => {
                    if let Some((ku, tu)) = z.result() {
                        send(LabEvent::ZnDone {
                            ku_pct_per_deg: ku,
                            tu_s: tu,
                            levels: z.levels().to_vec(),
                        });
                    }
                    Flow::Done
                }
                Ok(f) => f,
                Err(e) => ended(Procedure::ZnSearch, e),
            }
        }
        Proc::Identify { .. } => tick_identify(proc, port, rel, out, &send)?,
        Proc::Cross(c) => {
            let f = c.tick(rel, out)?;
            if f == Flow::Done
                && let (Some(without), Some(with)) = (c.summary_without(), c.summary_with())
            {
                send(LabEvent::CrossCoupled {
                    without,
                    with,
                    e_without: c.e_without().to_vec(),
                    e_with: c.e_with().to_vec(),
                });
            }
            f
        }
    })
}

/// Lab 3's open-loop step: the angle kept, the fit at its end.
fn tick_identify(
    proc: &mut Proc,
    port: Port,
    rel: &Tick<'_>,
    out: &mut Vec<Actuation>,
    send: &dyn Fn(LabEvent),
) -> Result<Flow, ExperimentError> {
    let Proc::Identify {
        step,
        model,
        power_pct,
        duration_s,
        t,
        angle,
        battery_v,
    } = proc
    else {
        return Ok(Flow::Continue);
    };
    if let Some(r) = rel.reading(port) {
        t.push(rel.t_s);
        angle.push(r.angle_deg);
        *battery_v = r.battery_v;
    }
    step.tick(rel, out)?;
    if rel.t_s + 1e-9 < *duration_s {
        return Ok(Flow::Continue);
    }
    let fitted = match model {
        StepModelKind::Position => {
            ident::fit_position_step(t, angle, *power_pct, *battery_v, Zeta::Fixed1)
                .map(|f| LabEvent::Identified(Box::new(f)))
        }
        StepModelKind::Speed => ident::fit_speed_step(t, angle, *power_pct)
            .map(|f| LabEvent::SpeedIdentified(Box::new(f))),
    };
    send(fitted.unwrap_or_else(|e| LabEvent::Ended {
        name: Procedure::Identify,
        why: e.to_string(),
    }));
    Ok(Flow::Done)
}

impl Experiment for Lab {
    fn name(&self) -> ExperimentKind {
        ExperimentKind::Tui
    }

    fn ports(&self) -> &[Port] {
        match self.proc {
            Proc::Cross(_) => &[Port::B, Port::C],
            _ => std::slice::from_ref(&self.port),
        }
    }

    fn tick(&mut self, tick: &Tick<'_>, out: &mut Vec<Actuation>) -> Result<Flow, ExperimentError> {
        self.take_commands(tick)?;
        // A procedure that drives other ports starts at the next tick, when the engine
        // reads them; until then the motors it has coast.
        if !self.ports().iter().all(|p| tick.reading(*p).is_some()) {
            for r in tick.readings {
                out.push(Actuation::new(r.port, OutputCommand::COAST));
            }
            self.rebase = true;
            return Ok(Flow::Continue);
        }
        // Relative time and angle for the procedures that measure from their start.
        let (t0, a0) = self.origin;
        self.shifted.clear();
        for r in tick.readings {
            let mut r = *r;
            if r.port == self.port {
                r.angle_deg -= a0;
            }
            self.shifted.push(r);
        }
        let rel = Tick {
            t_s: tick.t_s - t0,
            dt_s: tick.dt_s,
            sample_period_s: tick.sample_period_s,
            readings: &self.shifted,
            link_rtt_ms: tick.link_rtt_ms,
        };
        let before = out.len();
        let flow = tick_procedure(&mut self.proc, self.port, &self.events, tick, &rel, out)?;
        self.annotate(&mut out[before..], a0);
        // A procedure that says it is done hands back to the mode's resting procedure; the
        // session itself never ends on its own.
        if flow == Flow::Done {
            out.truncate(before);
            // Stop the motors this tick drove; the resting procedure takes over next tick.
            let driven: Vec<Port> = tick.readings.iter().map(|r| r.port).collect();
            self.finish()?;
            for p in driven {
                out.push(Actuation::new(p, OutputCommand::COAST));
            }
        }
        Ok(Flow::Continue)
    }

    fn params(&self) -> serde_json::Value {
        json!({ "port": self.port, "mode": self.mode as u8, "gains": self.gains })
    }

    fn results(&self) -> ExperimentResults {
        ExperimentResults::None
    }
}
