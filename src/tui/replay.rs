//! `--backend replay:FILE`: a saved datalog played through the scope. No brick is opened
//! and nothing is driven or written: the recorded samples are handed to the [`App`] as a
//! live session would hand them, at the playback clock (wall time × speed), with pause,
//! speeds ×0.25 … ×8 and seeking.
//!
//! [`Player`] is the clock-free core: [`Player::advance`] takes the wall time that
//! passed and says which samples are now due, so it runs in virtual time in tests. A seek
//! backwards asks for a rebuild: the traces are cleared and every sample up to the new
//! position is fed again from the start of the log, so the screen is exactly what a
//! straight play (or the live run) showed at that time. At the end of the log the player
//! pauses there.
//!
//! [`Replay`] joins a player to the [`App`]: it feeds the samples, follows the log's
//! gains and speed set-point, keeps the header's [`ReplayStatus`], and when the replay
//! reaches the end of the log (or the user asks with the mode's key) it works out what
//! the lab procedure reported live, with the same code: the relay test and the
//! oscillation search re-run on the recorded readings, lab 3's fit
//! ([`ident::fit_position_step`]; paper 001's speed fit too for a `speed-identify` log),
//! and the cross-coupled E ([`CrossCoupledExperiment::from_log`]). Step metrics need
//! nothing extra: the [`App`] computes them from the traces as it does live.

use std::ops::Range;
use std::path::{Path, PathBuf};

use super::app::{Action, App, Message};
use crate::backend::Port;
use crate::control::ident::{self, IdentError, PositionFit, Zeta};
use crate::control::pid::PidGains;
use crate::control::relay::RelayConfig;
use crate::datalog::{self, DatalogError, Sample, Sidecar};
use crate::experiment::{
    CrossCoupledConfig, CrossCoupledExperiment, Experiment, ExperimentError, ExperimentKind, Flow,
    Reading, RecordedStep, RecordedStepError, RelayExperiment, RunParams, Tick, UnknownExperiment,
    ZnSearchConfig, ZnSearchExperiment, recorded_step,
};
use crate::session::lab::{LabEvent, LabMode};

/// The datalog event that starts a relay test.
const RELAY_EVENT: &str = ExperimentKind::Relay.as_str();
/// The datalog event that starts an oscillation search recorded in the TUI.
const ZN_EVENT: &str = ExperimentKind::ZnSearch.as_str();

/// The playback speeds offered, slowest first.
pub const SPEEDS: [f64; 6] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0];

/// How far `[` and `]` seek, in seconds of log time.
pub const SEEK_STEP_S: f64 = 5.0;

/// The index of ×1 in [`SPEEDS`].
const NORMAL_SPEED: usize = 2;

/// Time tolerance when comparing log times (they are read back from decimal text).
const EPS_S: f64 = 1e-9;

/// Why a log cannot be replayed, or an analysis of it could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The log could not be read (the message names the file, line and column).
    #[error(transparent)]
    Datalog(#[from] DatalogError),
    /// The log has a header but no rows.
    #[error("{}: the log has no rows to replay", .0.display())]
    Empty(PathBuf),
    /// The replayed samples hold no open-loop step to fit.
    #[error("fit: {0}")]
    Step(#[from] RecordedStepError),
    /// Lab 3's fit could not be made on the replayed step.
    #[error("fit: {0}")]
    Ident(#[from] IdentError),
    /// A procedure re-run on the recorded readings failed (e.g. a relay test that had
    /// not converged).
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// What was asked for is not in the replayed samples.
    #[error("{0}")]
    NotInLog(String),
    /// The sidecar names an experiment nxtscope does not know.
    #[error("sidecar: {0}")]
    UnknownExperiment(#[from] UnknownExperiment),
}

/// What the user asks the player to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplayCmd {
    /// Pause, or play on; at the end of the log, play again from the start.
    TogglePause,
    /// The next speed up (up to ×8).
    Faster,
    /// The next speed down (down to ×0.25).
    Slower,
    /// Seek by this many seconds of log time (negative: back).
    SeekBy(f64),
    /// Back to the start of the log.
    ToStart,
    /// To the end of the log (where it pauses).
    ToEnd,
    /// Work out a procedure's result from the samples replayed so far.
    Analyse(Analysis),
}

/// The results a replay can work out from the recorded samples, as the lab procedure
/// reported them live.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Analysis {
    /// Ku, Tu and the rules of a relay test.
    Relay,
    /// Ku, Tu and the levels of an oscillation search.
    ZnSearch,
    /// Lab 3's position fit of an open-loop step (and paper 001's speed fit).
    Fit,
    /// Paper 001's E = Ω_R − Ω_L of both runs, ports B and C.
    CrossCoupled,
}

/// Where the replay stands, for the header.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayStatus {
    /// The log's file name.
    pub file: String,
    /// Position from the start of the log, in s.
    pub position_s: f64,
    /// Length of the log, in s.
    pub length_s: f64,
    /// Playback speed (1 = real time).
    pub speed: f64,
    pub paused: bool,
    /// At the end of the log (and paused there).
    pub at_end: bool,
    /// The brick the log was recorded on, from its sidecar ("sim (paper000)").
    pub recorded_on: Option<String>,
}

/// What the display must do after [`Player::advance`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Feed {
    /// Clear the traces first (a seek backwards): `samples` then starts at 0.
    pub rebuild: bool,
    /// The samples now due, as indices into [`Player::samples`].
    pub samples: Range<usize>,
    /// The end of the log was reached with this feed (once per pass).
    pub reached_end: bool,
}

/// The clock-free playback core: the samples sorted by time, a position in log time, a
/// speed and a pause state. Samples at or before the position have been (or are now)
/// fed.
#[derive(Debug, Clone)]
pub struct Player {
    samples: Vec<Sample>,
    start_s: f64,
    end_s: f64,
    pos_s: f64,
    /// `samples[..fed]` have been handed out.
    fed: usize,
    speed_i: usize,
    paused: bool,
    rebuild: bool,
    end_reported: bool,
}

impl Player {
    /// A player at the start of `samples`, playing at ×1. The samples are put in time
    /// order (rows of one instant keep their order). `None` for no samples.
    pub fn new(mut samples: Vec<Sample>) -> Option<Player> {
        samples.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let start_s = samples.first()?.t_s;
        let end_s = samples.last()?.t_s;
        Some(Player {
            samples,
            start_s,
            end_s,
            pos_s: start_s,
            fed: 0,
            speed_i: NORMAL_SPEED,
            paused: false,
            rebuild: false,
            end_reported: false,
        })
    }

    /// Let `wall_dt_s` seconds of wall time pass (nothing moves while paused) and say
    /// what is due: playing moves the position by `wall_dt_s × speed`; at the end of the
    /// log the player pauses there.
    pub fn advance(&mut self, wall_dt_s: f64) -> Feed {
        if !self.paused && wall_dt_s.is_finite() && wall_dt_s > 0.0 {
            self.pos_s = (self.pos_s + wall_dt_s * self.speed()).min(self.end_s);
        }
        if self.pos_s >= self.end_s - EPS_S {
            self.pos_s = self.end_s;
            self.paused = true;
        }
        let pos = self.pos_s;
        let due = self.samples.partition_point(|s| s.t_s <= pos + EPS_S);
        let rebuild = std::mem::take(&mut self.rebuild);
        let from = if rebuild { 0 } else { self.fed.min(due) };
        self.fed = due;
        let reached_end = self.at_end() && !self.end_reported;
        if reached_end {
            self.end_reported = true;
        }
        Feed {
            rebuild,
            samples: from..due,
            reached_end,
        }
    }

    /// Move to `t_s` of log time (clamped to the log). Backwards, the next
    /// [`advance`](Self::advance) asks for a rebuild; the pause state is kept.
    pub fn seek_to(&mut self, t_s: f64) {
        let t = if t_s.is_nan() {
            self.pos_s
        } else {
            t_s.clamp(self.start_s, self.end_s)
        };
        if t < self.pos_s - EPS_S {
            self.rebuild = true;
            self.fed = 0;
            self.end_reported = false;
        }
        self.pos_s = t;
    }

    /// Seek by `dt_s` seconds of log time.
    pub fn seek_by(&mut self, dt_s: f64) {
        self.seek_to(self.pos_s + dt_s);
    }

    /// Pause or play on; at the end of the log, play again from the start.
    pub fn toggle_pause(&mut self) {
        if self.at_end() {
            self.seek_to(self.start_s);
            self.paused = false;
        } else {
            self.paused = !self.paused;
        }
    }

    /// Pause (`true`) or play.
    pub fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
    }

    /// The next speed up, up to ×8.
    pub fn faster(&mut self) {
        self.speed_i = (self.speed_i + 1).min(SPEEDS.len() - 1);
    }

    /// The next speed down, down to ×0.25.
    pub fn slower(&mut self) {
        self.speed_i = self.speed_i.saturating_sub(1);
    }

    /// The playback speed (1 = real time).
    pub fn speed(&self) -> f64 {
        SPEEDS[self.speed_i]
    }

    /// Whether playback is paused.
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Whether the position is at the end of the log.
    pub fn at_end(&self) -> bool {
        self.pos_s >= self.end_s - EPS_S
    }

    /// The position, in s of log time (the log's own `t_s`).
    pub fn position_s(&self) -> f64 {
        self.pos_s
    }

    /// The log's first and last sample time, in s.
    pub fn span_s(&self) -> (f64, f64) {
        (self.start_s, self.end_s)
    }

    /// Every sample of the log, in time order.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The samples handed out so far (those up to the position).
    pub fn fed(&self) -> &[Sample] {
        &self.samples[..self.fed]
    }
}

/// A replay of one log in the [`App`]: the player, the log's sidecar, the port shown,
/// and what the display follows from the log (gains, speed set-point).
#[derive(Debug, Clone)]
pub struct Replay {
    player: Player,
    file: String,
    sidecar: Option<Sidecar>,
    /// The experiment the sidecar names.
    kind: Option<ExperimentKind>,
    port: Port,
    /// Things to tell the user when the replay opens (a sidecar that could not be read,
    /// a port the log does not have).
    notes: Vec<String>,
    last_gains: Option<PidGains>,
    last_speed_dps: Option<f64>,
}

impl Replay {
    /// Read the nxtscope datalog at `path` and its sidecar (`x.csv` → `x.json`) if there
    /// is one. A sidecar that cannot be read is reported in the notes and left out.
    pub fn open(path: &Path) -> Result<Replay, ReplayError> {
        let read = datalog::read_log_checked(path)?;
        let samples = read.samples;
        let side_path = datalog::sidecar_path(path);
        // A cut last row (a crash) was left out: said with the replay's notes.
        let mut notes: Vec<String> = read.warnings.iter().map(ToString::to_string).collect();
        let sidecar = if side_path.exists() {
            match datalog::read_sidecar(&side_path) {
                Ok(s) => match s.experiment.parse::<ExperimentKind>() {
                    Ok(_) => Some(s),
                    Err(e) => {
                        notes.push(format!("sidecar left out: {e}"));
                        None
                    }
                },
                Err(e) => {
                    notes.push(format!("sidecar left out: {e}"));
                    None
                }
            }
        } else {
            None
        };
        let mut r = Replay::new(path, samples, sidecar)?;
        r.notes.splice(0..0, notes);
        Ok(r)
    }

    /// A replay of `samples` (read from `path`, which names it) with their sidecar, which
    /// must name an experiment nxtscope knows.
    pub fn new(
        path: &Path,
        samples: Vec<Sample>,
        sidecar: Option<Sidecar>,
    ) -> Result<Replay, ReplayError> {
        let kind = sidecar
            .as_ref()
            .map(|s| s.experiment.parse::<ExperimentKind>())
            .transpose()?;
        let player = Player::new(samples).ok_or_else(|| ReplayError::Empty(path.into()))?;
        let port = player.samples()[0].port;
        let file = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        Ok(Replay {
            player,
            file,
            sidecar,
            kind,
            port,
            notes: Vec::new(),
            last_gains: None,
            last_speed_dps: None,
        })
    }

    /// The player.
    pub fn player(&self) -> &Player {
        &self.player
    }

    /// The log's sidecar, if it had one.
    pub fn sidecar(&self) -> Option<&Sidecar> {
        self.sidecar.as_ref()
    }

    /// The ports the log has rows for, in order.
    pub fn ports(&self) -> Vec<Port> {
        let mut ports: Vec<Port> = self.player.samples().iter().map(|s| s.port).collect();
        ports.sort();
        ports.dedup();
        ports
    }

    /// Show `wanted` (the `--port`) if the log has it, else the first port it has (with
    /// a note saying so). Returns the port shown.
    pub fn choose_port(&mut self, wanted: Port) -> Port {
        let ports = self.ports();
        self.port = if ports.contains(&wanted) {
            wanted
        } else {
            let first = ports.first().copied().unwrap_or(wanted);
            let have: Vec<String> = ports.iter().map(Port::to_string).collect();
            self.notes.push(format!(
                "the log has no rows for port {wanted}: showing port {first} (it has {})",
                have.join(", ")
            ));
            first
        };
        self.port
    }

    /// The port shown.
    pub fn port(&self) -> Port {
        self.port
    }

    /// The log's control period, in s: the sidecar's, else the median step between the
    /// shown port's samples.
    pub fn period_s(&self) -> Option<f64> {
        if let Some(p) = self.sidecar.as_ref().map(|s| s.period_ms / 1e3)
            && p.is_finite()
            && p > 0.0
        {
            return Some(p);
        }
        let t: Vec<f64> = self.port_rows().iter().map(|s| s.t_s).collect();
        let mut dt: Vec<f64> = t
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .collect();
        dt.sort_by(f64::total_cmp);
        // Times read back from decimal text: the median step to the microsecond.
        dt.get(dt.len() / 2).map(|d| (d * 1e6).round() / 1e6)
    }

    /// The experiment that wrote the log (the sidecar's), if known.
    pub fn experiment(&self) -> Option<ExperimentKind> {
        self.kind
    }

    /// What the end of the log works out: by the sidecar's experiment, or for a log
    /// recorded in the TUI (or without a sidecar) by the last procedure its events show.
    pub fn end_analysis(&self) -> Option<Analysis> {
        use ExperimentKind as K;
        match self.experiment() {
            Some(K::Relay) => Some(Analysis::Relay),
            Some(K::ZnSearch) => Some(Analysis::ZnSearch),
            Some(K::Identify | K::Step | K::SpeedIdentify) => Some(Analysis::Fit),
            Some(K::CrossCoupled) => Some(Analysis::CrossCoupled),
            Some(K::Position | K::Validate | K::SpeedReg) => None,
            Some(K::Tui) | None => {
                self.player
                    .samples()
                    .iter()
                    .rev()
                    .find_map(|s| match s.event.as_str() {
                        RELAY_EVENT if s.port == self.port => Some(Analysis::Relay),
                        "level" | ZN_EVENT if s.port == self.port => Some(Analysis::ZnSearch),
                        "independent" => Some(Analysis::CrossCoupled),
                        "step" if s.port == self.port && s.setpoint_deg.is_none() => {
                            Some(Analysis::Fit)
                        }
                        _ => None,
                    })
            }
        }
    }

    /// The screen the replay opens on: the experiment's lab (speed-reg 1; position,
    /// relay, zn-search 2; identify, step, speed-identify 3; validate 4; cross-coupled
    /// 5), else by what the log holds.
    pub fn start_mode(&self) -> LabMode {
        use ExperimentKind as K;
        match self.experiment() {
            Some(K::SpeedReg) => return LabMode::SpeedReg,
            Some(K::Position | K::Relay | K::ZnSearch) => return LabMode::Position,
            Some(K::Identify | K::Step | K::SpeedIdentify) => return LabMode::Identify,
            Some(K::Validate) => return LabMode::Design,
            Some(K::CrossCoupled) => return LabMode::CrossCoupled,
            Some(K::Tui) | None => {}
        }
        match self.end_analysis() {
            Some(Analysis::Fit) => LabMode::Identify,
            Some(Analysis::CrossCoupled) => LabMode::CrossCoupled,
            Some(_) => LabMode::Position,
            None if self.port_rows().iter().any(|s| s.setpoint_dps.is_some()) => LabMode::SpeedReg,
            None => LabMode::Position,
        }
    }

    /// Set the app up for this replay: the screen, the header's status, and a status
    /// line saying what plays (with the notes).
    pub fn attach(&mut self, app: &mut App) {
        app.mode = self.start_mode();
        app.replay = Some(self.status());
        let (t0, t1) = self.player.span_s();
        let what = self
            .experiment()
            .map_or("no sidecar", ExperimentKind::as_str);
        let mut text = format!(
            "replaying {} ({what}, {:.1} s, port {}): k pauses, < > speed, [ ] seek",
            self.file,
            t1 - t0,
            self.port
        );
        for n in &self.notes {
            text = format!("{n}; {text}");
        }
        app.message = Some(Message {
            text,
            error: !self.notes.is_empty(),
        });
    }

    /// Where the replay stands, for the header.
    pub fn status(&self) -> ReplayStatus {
        let (t0, t1) = self.player.span_s();
        ReplayStatus {
            file: self.file.clone(),
            position_s: self.player.position_s() - t0,
            length_s: t1 - t0,
            speed: self.player.speed(),
            paused: self.player.paused(),
            at_end: self.player.at_end(),
            recorded_on: self.sidecar.as_ref().map(|s| match &s.profile {
                Some(p) => format!("{} ({p})", s.backend),
                None => s.backend.clone(),
            }),
        }
    }

    /// Let `wall_dt_s` seconds of wall time pass: feed the samples now due to the app
    /// (after clearing it for a seek backwards) and, at the end of the log, work out
    /// what the procedure reported.
    pub fn step(&mut self, app: &mut App, wall_dt_s: f64) {
        let feed = self.player.advance(wall_dt_s);
        if feed.rebuild {
            self.reset(app);
        }
        for s in &self.player.samples()[feed.samples] {
            follow(&mut self.last_gains, &mut self.last_speed_dps, app, s);
        }
        if feed.reached_end
            && let Some(a) = self.end_analysis()
        {
            self.analyse(app, a);
        }
        app.replay = Some(self.status());
    }

    /// Carry out a replay command (its effect on the traces shows at the next
    /// [`step`](Self::step)).
    pub fn command(&mut self, app: &mut App, cmd: ReplayCmd) {
        match cmd {
            ReplayCmd::TogglePause => self.player.toggle_pause(),
            ReplayCmd::Faster => self.player.faster(),
            ReplayCmd::Slower => self.player.slower(),
            ReplayCmd::SeekBy(dt) => self.player.seek_by(dt),
            ReplayCmd::ToStart => self.player.seek_to(f64::NEG_INFINITY),
            ReplayCmd::ToEnd => self.player.seek_to(f64::INFINITY),
            ReplayCmd::Analyse(a) => self.analyse(app, a),
        }
        // A seek shows its time: the display is not kept frozen elsewhere.
        if matches!(
            cmd,
            ReplayCmd::SeekBy(_) | ReplayCmd::ToStart | ReplayCmd::ToEnd
        ) {
            app.scope.unfreeze();
        }
        app.replay = Some(self.status());
    }

    /// Carry out what keys asked for: replay commands, quitting; a brick's commands
    /// have nothing to act on.
    pub fn apply(&mut self, app: &mut App, actions: Vec<Action>) {
        for a in actions {
            match a {
                Action::Replay(c) => self.command(app, c),
                Action::Quit => app.quit = true,
                Action::StartRecording | Action::StopRecording => app.say(
                    format!(
                        "replay: {} is already a recording; nothing is written",
                        self.file
                    ),
                    false,
                ),
                // The UI loop writes the figure (it knows the logs folder).
                Action::Lab(_)
                | Action::Engine(_)
                | Action::Figure
                | Action::WriteReport
                | Action::Reconnect => {}
            }
        }
    }

    /// Work out `what` from the samples replayed so far and hand it to the app as the
    /// live lab would have; a failure goes to the status line.
    pub fn analyse(&mut self, app: &mut App, what: Analysis) {
        let side = self.sidecar.as_ref();
        match analyse(what, self.player.fed(), self.port, side, self.kind) {
            Ok(result) => {
                for e in result.events {
                    app.on_event(e);
                }
                if let Some(m) = result.message {
                    app.say(m, false);
                }
            }
            Err(e) => app.say(format!("replay: {e}"), true),
        }
    }

    /// Clear what the replayed samples built, before feeding them again from the start.
    fn reset(&mut self, app: &mut App) {
        app.clear_traces();
        app.results.forget_analyses();
        app.panel.leave_rules();
        self.last_gains = None;
        self.last_speed_dps = None;
    }

    fn port_rows(&self) -> Vec<&Sample> {
        rows_of(self.player.samples(), self.port)
    }
}

/// Hand one sample to the app, and follow the log's gains and speed set-point on the
/// shown port when they change (so that the panels show what was in force, and a value
/// the user typed stays until the log changes it).
fn follow(
    last_gains: &mut Option<PidGains>,
    last_speed_dps: &mut Option<f64>,
    app: &mut App,
    s: &Sample,
) {
    app.on_sample(s);
    if s.port != app.port {
        return;
    }
    if let (Some(kp), Some(ki), Some(kd)) = (s.kp, s.ki, s.kd) {
        let g = PidGains { kp, ki, kd };
        if *last_gains != Some(g) {
            *last_gains = Some(g);
            app.panel.gains = g;
        }
    }
    if let Some(sp) = s.setpoint_dps
        && *last_speed_dps != Some(sp)
    {
        *last_speed_dps = Some(sp);
        app.speed_pct = (sp * crate::backend::REGULATION_PERIOD_S)
            .round()
            .clamp(-100.0, 100.0) as i32;
    }
}

/// The rows of one port, in order.
fn rows_of(samples: &[Sample], port: Port) -> Vec<&Sample> {
    samples.iter().filter(|s| s.port == port).collect()
}

/// What an analysis found: the lab's events, and a status line to say after them.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalysisResult {
    pub events: Vec<LabEvent>,
    pub message: Option<String>,
}

impl AnalysisResult {
    fn event(e: LabEvent) -> AnalysisResult {
        AnalysisResult {
            events: vec![e],
            message: None,
        }
    }
}

/// Work out `what` from recorded `samples` (port `port`; cross-coupled: B and C) as the
/// lab procedure reported it live. The sidecar's parameters (relay and search settings,
/// cross-coupled gains) are used where it has them, else the defaults the TUI runs.
pub fn analyse(
    what: Analysis,
    samples: &[Sample],
    port: Port,
    sidecar: Option<&Sidecar>,
    kind: Option<ExperimentKind>,
) -> Result<AnalysisResult, ReplayError> {
    let params = sidecar.map_or_else(RunParams::default, |s| RunParams::from_json(&s.params));
    let rows = rows_of(samples, port);
    match what {
        Analysis::Relay => relay_again(&rows, port, &params),
        Analysis::ZnSearch => zn_search_again(&rows, port, &params),
        Analysis::Fit => fit_again(&rows, kind),
        Analysis::CrossCoupled => cross_coupled_again(samples, &params),
    }
}

/// The latest relay test in the rows, run again: its Ku and Tu.
fn relay_again(
    rows: &[&Sample],
    port: Port,
    params: &RunParams,
) -> Result<AnalysisResult, ReplayError> {
    // The latest relay test in the log (one recorded in the TUI may hold more).
    let start = rows
        .iter()
        .rposition(|s| s.event == RELAY_EVENT)
        .ok_or_else(|| {
            none(format!(
                "no relay test on port {port} in the samples so far"
            ))
        })?;
    let rows = &rows[start..];
    let first = rows[0];
    let a0 = first.angle_deg;
    let sp = first.setpoint_deg.map_or(0.0, |sp| sp - a0);
    let cfg: RelayConfig = params.relay.unwrap_or_default();
    let mut exp = RelayExperiment::new(port, sp, cfg)?;
    if !rerun(&mut exp, rows, (first.t_s, a0))? {
        return Err(none(format!(
            "the relay test has not converged in the samples so far ({} peaks)",
            exp.tuner().peaks().len()
        )));
    }
    let r = exp
        .result()
        .cloned()
        .ok_or_else(|| none("the relay test gave no result".to_string()))?;
    Ok(AnalysisResult::event(LabEvent::RelayDone(r)))
}

/// The latest oscillation search in the rows, run again: its Ku, Tu and levels.
fn zn_search_again(
    rows: &[&Sample],
    port: Port,
    params: &RunParams,
) -> Result<AnalysisResult, ReplayError> {
    if !rows
        .iter()
        .any(|s| s.event == "level" || s.event == ZN_EVENT)
    {
        return Err(none(format!(
            "no oscillation search on port {port} in the samples so far"
        )));
    }
    // The latest search recorded in the TUI starts at its "zn-search" event; a
    // headless run's starts with the log.
    let start = rows.iter().rposition(|s| s.event == ZN_EVENT).unwrap_or(0);
    let rows = &rows[start..];
    let first = rows[0];
    let cfg: ZnSearchConfig = params.search.unwrap_or_default();
    let mut exp = ZnSearchExperiment::new(port, cfg)?;
    let origin = (first.t_s, first.angle_deg);
    if !rerun(&mut exp, rows, origin)? {
        return Err(none(format!(
            "the oscillation search has not found Ku in the samples so far ({} levels)",
            exp.levels().len()
        )));
    }
    let (ku, tu) = exp
        .result()
        .ok_or_else(|| none("the oscillation search gave no result".to_string()))?;
    Ok(AnalysisResult::event(LabEvent::ZnDone {
        ku_pct_per_deg: ku,
        tu_s: tu,
        levels: exp.levels().to_vec(),
    }))
}

/// Lab 3's fit of the step in the rows (and paper 001's speed model for its run).
fn fit_again(
    rows: &[&Sample],
    kind: Option<ExperimentKind>,
) -> Result<AnalysisResult, ReplayError> {
    let step = position_step(rows)?;
    let fit: Option<PositionFit>;
    let mut message = None;
    let mut speed = None;
    if kind == Some(ExperimentKind::SpeedIdentify) {
        // Paper 001's speed model is what this run is for; the position fit is
        // drawn if it can be made on so short a step.
        let sf = ident::fit_speed_step(&step.t_s, &step.angle_deg, step.power_pct)?;
        let (ls, p) = (sf.least_squares, sf.point_632);
        message = Some(format!(
            "speed model: K {:.3} rpm/%, τ {:.3} s (least squares); 63.2 % point: K {:.3} rpm/%, τ {:.3} s",
            ls.k_rpm_per_pct, ls.tau_s, p.k_rpm_per_pct, p.tau_s
        ));
        speed = Some(LabEvent::SpeedIdentified(Box::new(sf)));
        fit = ident::fit_position_step(
            &step.t_s,
            &step.angle_deg,
            step.power_pct,
            step.mean_battery_v,
            Zeta::Fixed1,
        )
        .ok();
    } else {
        fit = Some(ident::fit_position_step(
            &step.t_s,
            &step.angle_deg,
            step.power_pct,
            step.mean_battery_v,
            Zeta::Fixed1,
        )?);
    }
    Ok(AnalysisResult {
        events: fit
            .map(|f| LabEvent::Identified(Box::new(f)))
            .into_iter()
            .chain(speed)
            .collect(),
        message,
    })
}

/// Paper 001's two runs on B and C, worked out again: E without and with coupling.
fn cross_coupled_again(
    samples: &[Sample],
    params: &RunParams,
) -> Result<AnalysisResult, ReplayError> {
    let cfg: CrossCoupledConfig = params.config.unwrap_or_default();
    let rows = cross_rows(samples);
    if rows.is_empty() {
        return Err(none(
            "no rows for both ports B and C: not a cross-coupled run".to_string(),
        ));
    }
    let exp = CrossCoupledExperiment::from_log(cfg, &rows)?;
    match (exp.summary_without(), exp.summary_with()) {
        (Some(without), Some(with)) => Ok(AnalysisResult::event(LabEvent::CrossCoupled {
            without,
            with,
            e_without: exp.e_without().to_vec(),
            e_with: exp.e_with().to_vec(),
        })),
        _ => Err(none(
            "the cross-coupled run has not reached its coupled half in the samples so far"
                .to_string(),
        )),
    }
}

fn none(why: String) -> ReplayError {
    ReplayError::NotInLog(why)
}

/// Feed recorded rows to a procedure as the engine fed it live, time and angle from
/// `origin`. Returns whether the procedure said it was done.
fn rerun(
    exp: &mut dyn Experiment,
    rows: &[&Sample],
    origin: (f64, f64),
) -> Result<bool, ExperimentError> {
    let mut out = Vec::new();
    let mut prev_t: Option<f64> = None;
    for s in rows {
        let t = s.t_s - origin.0;
        let reading = Reading {
            port: s.port,
            angle_deg: s.angle_deg - origin.1,
            speed_dps: s.speed_dps,
            actual_pwm_pct: s.actual_pwm_pct,
            battery_v: s.battery_v,
            held: s.hold,
        };
        let dt = prev_t.map_or(0.0, |p| t - p);
        prev_t = Some(t);
        out.clear();
        let tick = Tick {
            t_s: t,
            dt_s: dt,
            // A recording's rows are its ticks: their spacing is the loop's period.
            sample_period_s: dt,
            readings: &[reading],
            link_rtt_ms: None,
        };
        if exp.tick(&tick, &mut out)? == Flow::Done {
            return Ok(true);
        }
    }
    Ok(false)
}

/// The open-loop step as `nxtscope identify FILE` takes it ([`recorded_step`]), from the
/// latest open-loop `step` event on (a log recorded in the TUI may hold other things
/// before it).
fn position_step(rows: &[&Sample]) -> Result<RecordedStep, ReplayError> {
    let from = rows
        .iter()
        .rposition(|s| s.event == "step" && s.setpoint_deg.is_none() && s.pwm_pct != 0.0)
        .unwrap_or(0);
    Ok(recorded_step(&rows[from..], None)?)
}

/// (t, angle of B, angle of C) from the start of the latest cross-coupled run, one row
/// per instant that has both ports.
fn cross_rows(samples: &[Sample]) -> Vec<(f64, f64, f64)> {
    let start = samples
        .iter()
        .rposition(|s| s.port == Port::B && s.event == "independent")
        .unwrap_or(0);
    let mut rows = Vec::new();
    let mut b: Option<&Sample> = None;
    for s in &samples[start..] {
        match s.port {
            Port::B => b = Some(s),
            Port::C => {
                if let Some(bs) = b.take()
                    && (bs.t_s - s.t_s).abs() <= EPS_S
                {
                    rows.push((s.t_s, bs.angle_deg, s.angle_deg));
                }
            }
            Port::A => {}
        }
    }
    if let Some(&(t0, b0, c0)) = rows.first() {
        for r in &mut rows {
            *r = (r.0 - t0, r.1 - b0, r.2 - c0);
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tui::START_GAINS;
    use crate::tui::theme::ThemeSet;
    use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

    /// A position run as the engine logs it: one row per 20 ms on `port`, a 500° step at
    /// 1 s that the angle follows with a 0.2 s lag.
    fn log(seconds: f64, port: Port) -> Vec<Sample> {
        let n = (seconds / 0.02).round() as usize;
        (0..=n)
            .map(|i| {
                let t = i as f64 * 0.02;
                let stepped = t >= 1.0 - 1e-9;
                let sp = if stepped { 500.0 } else { 0.0 };
                let angle = if stepped {
                    (500.0 * (1.0 - (-(t - 1.0) / 0.2).exp())).round()
                } else {
                    0.0
                };
                Sample {
                    t_s: t,
                    port,
                    setpoint_deg: Some(sp),
                    setpoint_dps: None,
                    angle_deg: angle,
                    speed_dps: 0.0,
                    pwm_pct: (sp - angle).clamp(-100.0, 100.0),
                    actual_pwm_pct: 0.0,
                    battery_v: 8.28,
                    kp: Some(1.0),
                    ki: Some(0.0),
                    kd: Some(0.02),
                    hold: false,
                    event: if (t - 1.0).abs() < 1e-9 {
                        "step".to_string()
                    } else {
                        String::new()
                    },
                }
            })
            .collect()
    }

    fn app() -> App {
        let themes = ThemeSet::load(None);
        let theme = themes.default_theme().clone();
        App::new(Port::A, "replay", 0.02, START_GAINS, themes, theme)
    }

    fn replay(seconds: f64) -> Replay {
        Replay::new(Path::new("logs/x.csv"), log(seconds, Port::A), None).unwrap()
    }

    /// Everything a frame draws from the traces.
    fn traces(app: &App) -> Vec<Vec<(f64, f64)>> {
        let t = app.scope.traces();
        [
            &t.angle,
            &t.setpoint,
            &t.speed,
            &t.speed_setpoint,
            &t.pwm,
            &t.actual_pwm,
        ]
        .iter()
        .map(|b| b.as_slice().to_vec())
        .collect()
    }

    #[test]
    fn speed_x2_plays_two_seconds_of_log_per_second_of_wall_time() {
        let mut p = Player::new(log(10.0, Port::A)).unwrap();
        // The first instant is due at once.
        assert_eq!(p.advance(0.0).samples, 0..1);
        p.faster();
        assert_eq!(p.speed(), 2.0);
        let f = p.advance(1.0);
        assert!((p.position_s() - 2.0).abs() < 1e-12);
        // Rows at 0.02 … 2.00 s: 100 more.
        assert_eq!(f.samples, 1..101);
        assert!(!f.rebuild && !f.reached_end);
        let f = p.advance(0.25);
        assert!((p.position_s() - 2.5).abs() < 1e-12);
        assert_eq!(f.samples, 101..126);
        assert_eq!(p.fed().last().map(|s| s.t_s), Some(2.5));
    }

    #[test]
    fn speeds_go_from_a_quarter_to_eight_times() {
        let mut p = Player::new(log(1.0, Port::A)).unwrap();
        assert_eq!(p.speed(), 1.0);
        for _ in 0..10 {
            p.slower();
        }
        assert_eq!(p.speed(), 0.25);
        p.advance(2.0);
        assert!((p.position_s() - 0.5).abs() < 1e-12);
        for _ in 0..10 {
            p.faster();
        }
        assert_eq!(p.speed(), 8.0);
    }

    #[test]
    fn pause_holds_the_position() {
        let mut p = Player::new(log(10.0, Port::A)).unwrap();
        p.advance(1.5);
        p.toggle_pause();
        assert!(p.paused());
        let f = p.advance(5.0);
        assert!((p.position_s() - 1.5).abs() < 1e-12);
        assert!(f.samples.is_empty());
        p.toggle_pause();
        p.advance(0.5);
        assert!((p.position_s() - 2.0).abs() < 1e-12);
        // A seek while paused stays paused.
        p.set_paused(true);
        p.seek_by(3.0);
        let f = p.advance(1.0);
        assert!(p.paused());
        assert!((p.position_s() - 5.0).abs() < 1e-12);
        assert_eq!(f.samples, 101..251);
    }

    #[test]
    fn the_end_pauses_there_once_and_play_starts_again() {
        let mut p = Player::new(log(3.0, Port::A)).unwrap();
        p.faster();
        let f = p.advance(10.0);
        assert_eq!(p.position_s(), 3.0);
        assert!(p.paused() && p.at_end());
        assert!(f.reached_end);
        assert_eq!(f.samples, 0..151);
        // Nothing more, and the end is reported once.
        let f = p.advance(10.0);
        assert!(f.samples.is_empty() && !f.reached_end);
        // Play at the end: from the start again, the traces rebuilt.
        p.toggle_pause();
        assert!(!p.paused());
        let f = p.advance(0.5);
        assert!(f.rebuild);
        assert_eq!(f.samples, 0..51);
        assert!((p.position_s() - 1.0).abs() < 1e-12);
        // Seeking to the end reports it again.
        p.seek_to(f64::INFINITY);
        assert!(p.advance(0.0).reached_end);
    }

    #[test]
    fn a_seek_back_rebuilds_exactly_what_a_straight_play_shows() {
        // 150 s: longer than the traces' 60 s history, so the buffers have compacted.
        let mut seeking = replay(150.0);
        let mut a = app();
        for _ in 0..3 {
            seeking.command(&mut a, ReplayCmd::Faster);
        }
        // ×8 in 1 s frames: 152 s, past the end.
        for _ in 0..19 {
            seeking.step(&mut a, 1.0);
        }
        assert!(seeking.player().at_end());
        seeking.command(&mut a, ReplayCmd::SeekBy(-SEEK_STEP_S));
        seeking.command(&mut a, ReplayCmd::SeekBy(-SEEK_STEP_S));
        seeking.step(&mut a, 0.0);
        assert!(
            (a.scope.now_s() - 140.0).abs() < 1e-9,
            "{}",
            a.scope.now_s()
        );

        let mut straight = replay(150.0);
        let mut b = app();
        for _ in 0..1400 {
            straight.step(&mut b, 0.1);
        }
        assert!(
            (b.scope.now_s() - 140.0).abs() < 1e-9,
            "{}",
            b.scope.now_s()
        );
        assert_eq!(traces(&a), traces(&b));
        assert_eq!(a.scope.steps_s(), b.scope.steps_s());
        assert_eq!(a.panel.gains, b.panel.gains);

        // Back before the step: its metrics are gone, as they were then.
        // (Paused at the end, and a seek keeps that: k plays.)
        seeking.command(&mut a, ReplayCmd::ToStart);
        seeking.step(&mut a, 0.5);
        assert_eq!(a.scope.traces().angle.len(), 1);
        seeking.command(&mut a, ReplayCmd::TogglePause);
        for _ in 0..3 {
            seeking.command(&mut a, ReplayCmd::Slower);
        }
        seeking.step(&mut a, 0.5);
        a.refresh();
        assert!(a.results.metrics().is_none());
        assert_eq!(a.scope.traces().angle.len(), 26);
        assert!(a.scope.steps_s().is_empty());
    }

    #[test]
    fn step_metrics_come_from_the_replayed_traces() {
        let mut r = replay(5.0);
        let mut a = app();
        r.attach(&mut a);
        r.step(&mut a, 0.9);
        a.refresh();
        assert!(a.results.metrics().is_none(), "no step before 1 s");
        r.step(&mut a, 4.1);
        a.refresh();
        let m = a.results.metrics().expect("the step's metrics");
        assert_eq!(m.steady_state_error_deg, 0.0);
        assert_eq!(m.overshoot_pct, 0.0);
        // The lag is 0.2 s: 10 % to 90 % takes 0.2 ln 9 = 0.44 s (at 20 ms samples).
        assert!((m.rise_time_s.unwrap() - 0.44).abs() <= 0.021);
        assert_eq!(a.replay.as_ref().map(|s| s.at_end), Some(true));
    }

    #[test]
    fn the_port_follows_the_log() {
        let mut samples = log(1.0, Port::B);
        samples.extend(log(1.0, Port::C));
        let mut r = Replay::new(Path::new("cc.csv"), samples, None).unwrap();
        assert_eq!(r.ports(), [Port::B, Port::C]);
        assert_eq!(r.choose_port(Port::C), Port::C);
        assert!(r.notes.is_empty());
        assert_eq!(r.choose_port(Port::A), Port::B);
        assert_eq!(
            r.notes,
            ["the log has no rows for port A: showing port B (it has B, C)"]
        );
        // Sorted by time, the ports of one instant in their order.
        let p = r.player();
        assert!(p.samples().windows(2).all(|w| w[0].t_s <= w[1].t_s));
        assert_eq!(
            (p.samples()[0].port, p.samples()[1].port),
            (Port::B, Port::C)
        );
        assert_eq!(r.period_s(), Some(0.02));
    }

    #[test]
    fn an_empty_log_is_refused() {
        let e = Replay::new(Path::new("logs/empty.csv"), Vec::new(), None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "logs/empty.csv: the log has no rows to replay"
        );
    }

    #[test]
    fn keys_in_a_replay() {
        let mut r = replay(20.0);
        let mut a = app();
        r.attach(&mut a);
        let key = |a: &mut App, c: KeyCode| a.on_key(KeyEvent::new(c, KeyModifiers::NONE));
        assert_eq!(
            key(&mut a, KeyCode::Char('k')),
            [Action::Replay(ReplayCmd::TogglePause)]
        );
        for (c, cmd) in [
            (KeyCode::Char('>'), ReplayCmd::Faster),
            (KeyCode::Char('<'), ReplayCmd::Slower),
            (KeyCode::Char('['), ReplayCmd::SeekBy(-5.0)),
            (KeyCode::Char(']'), ReplayCmd::SeekBy(5.0)),
            (KeyCode::Home, ReplayCmd::ToStart),
            (KeyCode::Char('0'), ReplayCmd::ToStart),
            (KeyCode::End, ReplayCmd::ToEnd),
            (KeyCode::Char('r'), ReplayCmd::Analyse(Analysis::Relay)),
        ] {
            assert_eq!(key(&mut a, c), [Action::Replay(cmd)], "{c:?}");
        }
        // Recording is refused: the file is a recording already.
        assert!(key(&mut a, KeyCode::Char('w')).is_empty());
        let m = a.message.clone().unwrap();
        assert_eq!(
            m.text,
            "replay: x.csv is already a recording; nothing is written"
        );
        // No motor to step or hold.
        assert!(key(&mut a, KeyCode::Char('s')).is_empty());
        assert!(a.message.as_ref().unwrap().error);
        assert!(key(&mut a, KeyCode::Char('d')).is_empty());
        // The mode's key asks for its analysis: mode 3 fits, mode 5 works out E.
        key(&mut a, KeyCode::Char('3'));
        assert_eq!(
            key(&mut a, KeyCode::Char('s')),
            [Action::Replay(ReplayCmd::Analyse(Analysis::Fit))]
        );
        // Keys carried out: k pauses, > doubles, End goes to the end.
        r.apply(&mut a, vec![Action::Replay(ReplayCmd::TogglePause)]);
        r.apply(&mut a, vec![Action::Replay(ReplayCmd::Faster)]);
        let s = a.replay.clone().unwrap();
        assert!(s.paused && s.speed == 2.0 && s.position_s == 0.0);
        r.apply(&mut a, vec![Action::Replay(ReplayCmd::ToEnd)]);
        r.step(&mut a, 0.0);
        let s = a.replay.clone().unwrap();
        assert!(s.at_end && s.position_s == 20.0 && s.length_s == 20.0);
        // An analysis that the log cannot give says why.
        r.apply(
            &mut a,
            vec![Action::Replay(ReplayCmd::Analyse(Analysis::Relay))],
        );
        let m = a.message.clone().unwrap();
        assert!(
            m.error && m.text.contains("no relay test on port A"),
            "{m:?}"
        );
        r.apply(&mut a, vec![Action::Quit]);
        assert!(a.quit);
    }
}
