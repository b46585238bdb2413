//! The TUI's state and what keys do to it, with no terminal and no clock: [`App`] takes
//! samples and lab events as they come, turns key presses into [`Action`]s for the
//! session (lab commands, engine controls, recording), and prepares what the view draws
//! (traces, step metrics against the spec, tuning rows, fits, Bode data). Its state is in
//! parts, one concern each: [`Scope`], [`Panel`], [`Results`] and [`Status`].

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

use super::keys::{self, Command, KeyState};
use super::lab_sheet::Done;
use super::replay::{ReplayCmd, ReplayStatus};
use super::theme::{Theme, ThemeSet};

use crate::backend::Port;
use crate::control::ident::StepModelKind;
use crate::control::pid::PidGains;
use crate::control::relay::RelayConfig;
use crate::datalog::Sample;
use crate::engine::Control;
use crate::experiment::{CrossCoupledConfig, ZnSearchConfig};
use crate::experiment::{PAPER_MAX_REGULATED_DPS, robotc_to_firmware_pct};
use crate::session::lab::{LabCommand, LabEvent, LabMode};

mod notes;
mod panel;
mod results;
mod scope;
mod status;
pub use notes::Notes;
pub use panel::{DESIGN_ROW_RANGES, EDIT_ROWS, GAIN_ROWS, Panel, ROW_RANGES, check_row};
pub use results::{BodeData, CrossResult, Progress, Results, Said, design_verdict};
pub use scope::{Display, FILL_KEPT, Scope, SweepAt, TIME_BASES_S, Traces, sweep_at};
pub use status::Status;

/// What the session must do for a key.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Lab(LabCommand),
    Engine(Control),
    StartRecording,
    StopRecording,
    /// Write the screen's figure to the logs folder (`p`).
    Figure,
    /// A replay's playback (only a replay produces these).
    Replay(ReplayCmd),
    /// After a brick error: open a new session on the brick (`R`).
    Reconnect,
    /// Write the report of the session's recordings to the logs folder (`W`).
    WriteReport,
    Quit,
}

/// What `d` says on a brick: only the simulator can hold a wheel.
pub const HOLD_BY_HAND: &str = "the simulator alone can hold the wheel: hold it by hand";

/// What the keys that drive or record say once the session's brick is gone.
pub const NO_BRICK: &str = "no brick: R reconnects first";

/// A status line message.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub text: String,
    pub error: bool,
}

/// The whole UI state, in parts that each own one concern: [`Scope`] what the plots show,
/// [`Panel`] the gains panel and its edit state, [`Results`] what the procedures and the
/// latest step found, [`Status`] the header's live figures. App itself holds the session's
/// mode, port, brick and period, the speed set-point and the hold, the status line, the
/// help, the theme, and a replay's place; it routes samples, events and keys to the parts.
pub struct App {
    /// The lab mode shown, and run by the session.
    pub mode: LabMode,
    /// The port whose motor the screen shows.
    pub port: Port,
    /// The backend, as the header names it.
    pub backend_name: String,
    /// The control period, s.
    pub period_s: f64,
    /// What the plots show.
    pub scope: Scope,
    /// The gains panel and its edit state.
    pub panel: Panel,
    /// Mode 1's speed set-point, % of full speed.
    pub speed_pct: i32,
    /// Mode 1 in paper 000's convention (`c`): the set-point as ROBOTC's % of
    /// `nMaxRegulatedSpeedNxt` = 500 deg/s; `speed_pct` is then its firmware value.
    pub robotc_pct: Option<i32>,
    /// The model mode 3's `s` identifies (`m` toggles): paper 000's position model or
    /// paper 001's first-order speed model.
    pub identify_model: StepModelKind,
    /// Whether the wheel is held (`d`), as the newest sample says.
    pub held: bool,
    /// What the procedures and the latest step found.
    pub results: Results,
    /// The session's live figures, for the header.
    pub status: Status,
    /// The status line.
    pub message: Option<Message>,
    /// `? help` is open.
    pub help: bool,
    /// The first help line shown (↑ ↓ scroll the help).
    pub help_scroll: usize,
    /// The largest useful `help_scroll` at the size last drawn (the view sets it).
    pub help_max_scroll: std::cell::Cell<usize>,
    /// The colour themes `t` steps through.
    pub themes: ThemeSet,
    /// The theme drawn with.
    pub theme: Theme,
    /// The UI is to end.
    pub quit: bool,
    /// Playing a saved log (`--backend replay:FILE`): where it stands. No brick is
    /// driven then: the keys that would drive one say so instead.
    pub replay: Option<ReplayStatus>,
    /// The lab sheet is open (`L`).
    pub sheet: bool,
    /// What the session has done, for the lab sheet's ticks.
    pub done: Done,
    /// The datalogs this session recorded (`w`), oldest first: what `W` reports.
    pub recorded: Vec<std::path::PathBuf>,
    /// What was found while recording, for the recording's sidecar.
    pub notes: Notes,
}

impl App {
    /// The state of a new screen on `port`: mode 2 with `gains`, nothing measured yet.
    pub fn new(
        port: Port,
        backend_name: &str,
        period_s: f64,
        gains: PidGains,
        themes: ThemeSet,
        theme: Theme,
    ) -> App {
        App {
            mode: LabMode::Position,
            port,
            backend_name: backend_name.to_string(),
            period_s,
            scope: Scope::new(period_s),
            panel: Panel::new(gains),
            speed_pct: 50,
            robotc_pct: None,
            identify_model: StepModelKind::Position,
            held: false,
            results: Results::default(),
            status: Status::new(),
            message: None,
            help: false,
            help_scroll: 0,
            help_max_scroll: std::cell::Cell::new(0),
            themes,
            theme,
            quit: false,
            replay: None,
            sheet: false,
            done: Done::default(),
            recorded: Vec::new(),
            notes: Notes::default(),
        }
    }

    /// Put `text` in the status line (`error`: in the error colour).
    pub fn say(&mut self, text: impl Into<String>, error: bool) {
        self.message = Some(Message {
            text: text.into(),
            error,
        });
    }

    /// The session's engine ended (a brick error, a link that dropped): nothing records
    /// or is driven any more. `saved` is the log the recorder closed on the way out.
    pub fn brick_lost(&mut self, why: &str, saved: Option<(&std::path::Path, u64)>) {
        self.status.recording = None;
        self.results.end_procedure();
        self.status.lost = Some(why.to_string());
        let saved = saved.map_or(String::new(), |(path, rows)| {
            format!(
                " The recording is saved: {rows} rows in {}.",
                path.display()
            )
        });
        self.say(format!("{why}.{saved} R reconnects, q quits"), true);
    }

    /// The recorder closed `path` (after `w`, or at the end of the session).
    pub fn log_saved(&mut self, path: &std::path::Path, rows: u64) {
        if self.status.recording.as_deref() == Some(path) {
            self.status.recording = None;
        }
        let text = format!("saved {rows} rows to {}", path.display());
        match &self.status.lost {
            // The brick's error stays in view.
            Some(why) => {
                let why = why.clone();
                self.say(format!("{why}. {text}. R reconnects, q quits"), true);
            }
            None => self.say(text, false),
        }
    }

    /// A sample from the engine.
    pub fn on_sample(&mut self, s: &Sample) {
        if s.port != self.port {
            return;
        }
        self.status.battery_v = s.battery_v;
        self.held = s.hold;
        self.done.on_sample(self.mode, s, self.status.simulated);
        self.notes
            .on_speed(self.mode == LabMode::SpeedReg, &self.done.speed, s.t_s);
        if self.scope.push(s) {
            self.results.new_step();
        }
    }

    /// An event from the lab.
    pub fn on_event(&mut self, e: LabEvent) {
        match e {
            LabEvent::Stats {
                rate_hz,
                jitter_p99_ms,
                rtt_ms,
            } => self.status.set_stats(rate_hz, jitter_p99_ms, rtt_ms),
            e => {
                // A procedure moves the motor: the last step's metrics end here.
                if matches!(e, LabEvent::Started { .. }) {
                    self.scope.clear_steps();
                }
                self.done.on_event(&e);
                self.notes.on_event(&e, self.scope.now_s());
                let ku_tu = matches!(e, LabEvent::RelayDone(_) | LabEvent::ZnDone { .. });
                let said = self.results.on_event(e);
                if ku_tu {
                    // Select the Z-N PID row: the papers' first choice.
                    self.panel.select(EDIT_ROWS + self.results.zn_rule());
                }
                if let Some((text, error)) = said {
                    self.say(text, error);
                }
            }
        }
    }

    /// Work out what the view needs (once per frame, before drawing).
    pub fn refresh(&mut self) {
        let p = self.period_s;
        self.results.measure(&self.scope, p, self.panel.band());
        self.note_step();
        if self.mode == LabMode::Design {
            let (g, v) = (self.panel.gains, self.status.battery_v);
            self.results.update_bode(g, v, p);
            self.results.predict(self.scope.latest_step(p), g, v, p);
        }
    }

    /// The lab sheet's record of the latest step of modes 2 and 4, with the gains in
    /// force when it was first measured.
    fn note_step(&mut self) {
        let stepping = matches!(self.mode, LabMode::Position | LabMode::Design);
        let step = self.scope.latest_step(self.period_s);
        if let (true, Some((t0, sp, y0)), Some(m)) = (stepping, step, self.results.metrics()) {
            self.done.on_step(self.mode, t0, self.panel.gains, m);
            self.note_step_found(t0, sp, y0);
        }
    }

    /// The latest step, made at `t0` from `y0` to `sp`, for the recording's sidecar.
    fn note_step_found(&mut self, t0: f64, sp: f64, y0: f64) {
        let Some(rec) = self.done.step_at(t0).copied() else {
            return;
        };
        let design = rec.mode == LabMode::Design;
        let band = self.panel.band();
        let predicted = design
            .then(|| {
                let (t, y): (Vec<f64>, Vec<f64>) = self.results.predicted().iter().copied().unzip();
                crate::control::metrics::step_metrics(&t, &y, 0.0, y0, sp, band).ok()
            })
            .flatten();
        let model = design.then(|| {
            let (n, d, _) = self.results.model();
            (n, d)
        });
        // Mode 4's step is checked against the design's spec (paper 000 §V's), and says
        // what the design held at the motor when it ran with the designed gains.
        let spec = if design {
            let t = self.panel.design_target();
            crate::control::metrics::DesignSpec {
                max_overshoot_pct: Some(t.max_overshoot_pct),
                max_settling_time_s: t.max_settling_time_s,
                max_rise_time_s: Some(t.max_rise_time_s),
            }
        } else {
            self.panel.spec()
        };
        let note = self
            .results
            .motor_design()
            .filter(|md| design && md.pid.gains == rec.gains)
            .map(results::design_verdict);
        self.notes.on_step(crate::session::findings::StepFound {
            mode: rec.mode,
            t0_s: t0,
            setpoint_deg: sp,
            gains: rec.gains,
            metrics: rec.metrics,
            spec,
            band,
            battery_v: self.status.battery_v,
            predicted,
            model,
            ts_s: self.period_s,
            note,
        });
    }

    fn run_design(&mut self) {
        let target = self.panel.design_target();
        match self.results.run_design(
            &target,
            self.status.battery_v,
            self.period_s,
            self.panel.step_deg(),
        ) {
            Ok((g, what)) => {
                self.panel.gains = g;
                self.done.designed = Some(g);
                self.say(
                    format!(
                        "designed on the {what} model: Kp {:.3} Ki {:.3} Kd {:.4}; s runs it",
                        g.kp, g.ki, g.kd
                    ),
                    false,
                );
            }
            Err(why) => self.say(why, true),
        }
    }

    /// Forget the traces (a new session starts its clock at 0 again).
    pub fn clear_traces(&mut self) {
        self.scope.clear();
        self.results.forget_run();
    }

    fn rows(&self) -> usize {
        EDIT_ROWS + self.results.rules().len()
    }

    fn set_row(&mut self, row: usize, v: f64) -> Vec<Action> {
        match self.panel.set_row(self.mode, row, v) {
            Err(why) => {
                self.say(why, true);
                Vec::new()
            }
            Ok(Some(gains)) => vec![Action::Lab(LabCommand::Gains(gains))],
            Ok(None) => Vec::new(),
        }
    }

    fn apply_rule(&mut self, i: usize) -> Vec<Action> {
        let Some(r) = self.results.rules().get(i) else {
            return Vec::new();
        };
        self.panel.gains = r.gains();
        self.say(
            format!(
                "{} applied: Kp {:.3} Ki {:.3} Kd {:.4}; s steps with it",
                r.rule, self.panel.gains.kp, self.panel.gains.ki, self.panel.gains.kd
            ),
            false,
        );
        vec![Action::Lab(LabCommand::Gains(self.panel.gains))]
    }

    fn step(&mut self) -> Vec<Action> {
        let last = self.scope.traces().setpoint.last().map(|p| p.1);
        let target = self.panel.next_step(last);
        vec![Action::Lab(LabCommand::Setpoint(target))]
    }

    /// Mode 1's `c`: the set-point in the firmware's counts per 101 ms, or in paper 000's
    /// ROBOTC convention (% of 500 deg/s), which starts at the paper's motor[] = 50.
    fn toggle_speed_convention(&mut self) -> Vec<Action> {
        let max = PAPER_MAX_REGULATED_DPS;
        match self.robotc_pct {
            Some(_) => {
                self.robotc_pct = None;
                self.say(
                    "speed in the firmware's % (counts per 101 ms; c for paper 000's % of 500 deg/s)",
                    false,
                );
            }
            None => {
                // The paper's own set-point, motor[] = 50: 250 deg/s.
                self.robotc_pct = Some(50);
                self.speed_pct = robotc_to_firmware_pct(50, max);
                self.say(
                    "speed in paper 000's % of nMaxRegulatedSpeedNxt = 500 deg/s, from its \
                     motor[] = 50 (c for the firmware's)",
                    false,
                );
            }
        }
        vec![Action::Lab(LabCommand::Speed(self.speed_pct))]
    }

    /// What mode 3's `s` will identify, for the status line.
    pub fn identify_model_text(&self) -> &'static str {
        match self.identify_model {
            StepModelKind::Position => {
                "identify: paper 000's position model, a 100 % step for 10 s (m for paper 001's)"
            }
            StepModelKind::Speed => {
                "identify: paper 001's first-order speed model, a 90 % step for 1 s (m for paper 000's)"
            }
        }
    }

    /// The state of the session that decides what a key does.
    pub fn key_state(&self) -> KeyState {
        KeyState {
            mode: self.mode,
            lost: self.status.lost.is_some(),
            simulated: self.status.simulated,
            sheet: self.sheet,
        }
    }

    /// A key press; returns what the session must do. What each key does is
    /// [`keys`]'s table; this carries it out.
    pub fn on_key(&mut self, key: KeyEvent) -> Vec<Action> {
        let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
        if ctrl && matches!(key.code, KeyCode::Char('c')) {
            self.quit = true;
            return vec![Action::Quit];
        }
        if self.help {
            self.help_key(key.code);
            return Vec::new();
        }
        if self.panel.editing().is_some() {
            return self.edit_key(key.code);
        }
        let table = keys::rows(self.replay.is_some());
        let Some(command) = keys::command(table, &self.key_state(), key.code) else {
            return Vec::new();
        };
        let shift = key.modifiers.contains(KeyModifiers::SHIFT);
        match self.display_command(command) {
            Some(actions) => actions,
            None => self.lab_command(command, key.code, shift),
        }
    }

    /// `? help` open: the help scrolls; any other key closes it.
    fn help_key(&mut self, code: KeyCode) {
        let max = self.help_max_scroll.get();
        let page = 10;
        match code {
            KeyCode::Up => self.help_scroll = self.help_scroll.saturating_sub(1),
            KeyCode::Down => self.help_scroll = (self.help_scroll + 1).min(max),
            KeyCode::PageUp => self.help_scroll = self.help_scroll.saturating_sub(page),
            KeyCode::PageDown | KeyCode::Char(' ') => {
                self.help_scroll = (self.help_scroll + page).min(max)
            }
            KeyCode::Home => self.help_scroll = 0,
            KeyCode::End => self.help_scroll = max,
            _ => self.help = false,
        }
    }

    /// Typing a value for the selected row.
    fn edit_key(&mut self, code: KeyCode) -> Vec<Action> {
        let Some(buf) = self.panel.editing_mut() else {
            return Vec::new();
        };
        match code {
            KeyCode::Char(c) if c.is_ascii_digit() || c == '.' || c == '-' || c == 'e' => {
                buf.push(c);
            }
            KeyCode::Char(c) => {
                self.say(
                    format!("'{c}' is not part of a number: digits, '.', '-' and 'e' are"),
                    true,
                );
            }
            KeyCode::Backspace => {
                buf.pop();
            }
            KeyCode::Esc => {
                self.panel.stop_editing();
                self.message = None;
            }
            KeyCode::Enter => {
                let text = buf.trim().to_string();
                let checked = text
                    .parse::<f64>()
                    .map_err(|_| format!("'{text}' is not a number"))
                    .and_then(|v| check_row(self.mode, self.panel.selected(), v).map(|()| v));
                return match checked {
                    Ok(v) => {
                        // The field is left: its message goes with it.
                        self.panel.stop_editing();
                        self.message = None;
                        self.set_row(self.panel.selected(), v)
                    }
                    // The field stays open, its text kept, for a correction.
                    Err(why) => {
                        self.say(format!("{why} (Esc leaves the field)"), true);
                        Vec::new()
                    }
                };
            }
            _ => {}
        }
        Vec::new()
    }

    /// The commands that change only what the screen shows; `None` for the others.
    fn display_command(&mut self, command: Command) -> Option<Vec<Action>> {
        match command {
            Command::Quit => {
                self.quit = true;
                return Some(vec![Action::Quit]);
            }
            Command::Help => {
                self.help = true;
                self.help_scroll = 0;
            }
            Command::Theme => self.next_theme(),
            Command::Freeze => self.scope.toggle_freeze(),
            Command::TimeBaseUp => self.scope.change_timebase(true),
            Command::TimeBaseDown => self.scope.change_timebase(false),
            Command::Autoscale => self.toggle_autoscale(),
            Command::Trigger => {
                let on = self.scope.toggle_trigger();
                self.say(
                    if on {
                        "trigger on: each step drawn from its start, the previous one dim"
                    } else {
                        "trigger off: the traces scroll"
                    },
                    false,
                );
            }
            Command::Display => {
                let d = self.scope.toggle_display();
                self.say(
                    match d {
                        Display::Sweep => {
                            "sweep: the traces are written left to right and wrap (v to roll)"
                        }
                        Display::Roll => {
                            "roll: the traces scroll under the newest sample (v to sweep)"
                        }
                    },
                    false,
                );
            }
            Command::LabSheet => {
                self.sheet = !self.sheet;
                self.say(
                    if self.sheet {
                        "lab sheet open: L closes it, W writes the report"
                    } else {
                        "lab sheet closed (L opens it)"
                    },
                    false,
                );
            }
            Command::Fine => {
                let fine = self.panel.toggle_fine();
                self.say(
                    if fine {
                        "fine steps: ← → change a value by 1 % (f for 10 %)"
                    } else {
                        "coarse steps: ← → change a value by 10 % (f for 1 %)"
                    },
                    false,
                );
            }
            _ => return None,
        }
        Some(Vec::new())
    }

    fn next_theme(&mut self) {
        if self.theme.no_color {
            self.say("NO_COLOR is set: no theme applies", false);
        } else {
            self.theme = self.themes.next_after(&self.theme.name).clone();
            self.say(
                format!("theme: {} (t for the next)", self.theme.name),
                false,
            );
        }
    }

    fn toggle_autoscale(&mut self) {
        // Off keeps the scale the screen has now.
        let on = self.scope.toggle_autoscale();
        self.say(
            if on {
                "autoscale on: the y-scales follow the traces"
            } else {
                "autoscale off: the y-scales stay as they are (A turns it on)"
            },
            false,
        );
    }

    /// The commands that drive the session, the lab's procedures and the replay.
    fn lab_command(&mut self, command: Command, code: KeyCode, shift: bool) -> Vec<Action> {
        match command {
            Command::Reconnect => vec![Action::Reconnect],
            Command::Abort => {
                self.results.end_procedure();
                vec![Action::Lab(LabCommand::Abort)]
            }
            Command::Mode => match code {
                KeyCode::Char(c) => {
                    LabMode::from_digit(c).map_or_else(Vec::new, |m| self.enter_mode(m))
                }
                _ => Vec::new(),
            },
            Command::Figure => vec![Action::Figure],
            Command::WriteReport => vec![Action::WriteReport],
            Command::Record if self.status.recording.is_some() => vec![Action::StopRecording],
            Command::Record => vec![Action::StartRecording],
            Command::SpeedUp | Command::SpeedDown => {
                let by = if command == Command::SpeedUp { 5 } else { -5 };
                match &mut self.robotc_pct {
                    // Paper 000's convention: % of 500 deg/s, sent as the firmware's counts.
                    Some(p) => {
                        *p = (*p + by).clamp(-100, 100);
                        self.speed_pct = robotc_to_firmware_pct(*p, PAPER_MAX_REGULATED_DPS);
                    }
                    None => self.speed_pct = (self.speed_pct + by).clamp(-100, 100),
                }
                vec![Action::Lab(LabCommand::Speed(self.speed_pct))]
            }
            Command::SpeedConvention => self.toggle_speed_convention(),
            Command::Hold => vec![Action::Engine(Control::Hold {
                port: self.port,
                held: !self.held,
            })],
            Command::Replay(cmd) => vec![Action::Replay(cmd)],
            _ => self.tuning_command(command, shift),
        }
    }

    /// Leave for mode `m`.
    fn enter_mode(&mut self, m: LabMode) -> Vec<Action> {
        let stepping = |m: LabMode| matches!(m, LabMode::Position | LabMode::Design);
        // Leaving the position loop ends the latest step: its verdict is kept.
        if stepping(self.mode) && !stepping(m) {
            self.results.close_step(self.scope.now_s());
        }
        self.mode = m;
        self.message = None;
        vec![Action::Lab(LabCommand::Mode(m))]
    }

    /// The gains panel, the procedures, and what a key says where it cannot act.
    fn tuning_command(&mut self, command: Command, shift: bool) -> Vec<Action> {
        match command {
            Command::SelectUp => self.panel.select_next(true, self.rows()),
            Command::SelectDown => self.panel.select_next(false, self.rows()),
            Command::AdjustDown | Command::AdjustUp if self.panel.selected() < EDIT_ROWS => {
                let up = command == Command::AdjustUp;
                let v = self.panel.adjusted(self.mode, up, shift);
                return self.set_row(self.panel.selected(), v);
            }
            Command::EnterRow if self.panel.selected() < EDIT_ROWS => self.panel.start_editing(),
            Command::EnterRow => return self.apply_rule(self.panel.selected() - EDIT_ROWS),
            Command::ApplyRule => {
                let i = self
                    .panel
                    .selected_rule()
                    .unwrap_or_else(|| self.results.zn_rule());
                return self.apply_rule(i);
            }
            Command::Step => return self.step(),
            Command::Relay => {
                return vec![Action::Lab(LabCommand::StartRelay(RelayConfig::default()))];
            }
            Command::ZnSearch => {
                return vec![Action::Lab(LabCommand::StartZnSearch(
                    ZnSearchConfig::default(),
                ))];
            }
            Command::RunIdentify => {
                self.results.forget_fit();
                // Paper 000's step (100 % for 10 s) or paper 001's (90 % for 1 s).
                let (power_pct, duration_s) = match self.identify_model {
                    StepModelKind::Position => (100, 10.0),
                    StepModelKind::Speed => (90, 1.0),
                };
                return vec![Action::Lab(LabCommand::StartIdentify {
                    power_pct,
                    duration_s,
                    model: self.identify_model,
                })];
            }
            Command::IdentifyModel => {
                self.identify_model = match self.identify_model {
                    StepModelKind::Position => StepModelKind::Speed,
                    StepModelKind::Speed => StepModelKind::Position,
                };
                self.say(self.identify_model_text(), false);
            }
            Command::RunCrossCoupled => {
                self.results.forget_cross();
                return vec![Action::Lab(LabCommand::StartCrossCoupled(
                    CrossCoupledConfig::default(),
                ))];
            }
            Command::Design => {
                self.run_design();
                return vec![Action::Lab(LabCommand::Gains(self.panel.gains))];
            }
            _ => self.say_why_not(command),
        }
        Vec::new()
    }

    /// What a key that cannot act here says.
    fn say_why_not(&mut self, command: Command) {
        match command {
            Command::NoBrick => self.say(NO_BRICK, true),
            Command::HoldByHand => self.say(HOLD_BY_HAND, true),
            Command::NothingToRecord => {
                let file = self.replay.as_ref().map_or("", |r| r.file.as_str());
                let text = format!("replay: {file} is already a recording; nothing is written");
                self.say(text, false);
            }
            Command::NoMotor => self.say(
                "replay: no motor is driven; the log's own steps play (k, [ ], Home, End)",
                true,
            ),
            Command::SetpointIsTheLogs => {
                self.say("replay: the speed set-point is the log's", true)
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn app() -> App {
        let themes = ThemeSet::load(None);
        let theme = themes.default_theme().clone();
        App::new(
            Port::A,
            "serial:/dev/rfcomm0",
            0.02,
            crate::tui::START_GAINS,
            themes,
            theme,
        )
    }

    fn key(app: &mut App, c: char) -> Vec<Action> {
        app.on_key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE))
    }

    #[test]
    fn d_on_a_brick_sends_nothing_and_says_to_hold_the_wheel_by_hand() {
        let mut a = app();
        a.status.simulated = false;
        for mode in ['1', '2', '3', '4', '5'] {
            key(&mut a, mode);
            assert_eq!(key(&mut a, 'd'), Vec::<Action>::new(), "mode {mode}");
            let m = a.message.clone().expect("a message");
            assert_eq!(m.text, HOLD_BY_HAND);
            assert!(m.error);
            assert!(!a.held);
        }
        // The session goes on: the next keys still act.
        key(&mut a, '2');
        assert_eq!(
            key(&mut a, 's'),
            vec![Action::Lab(LabCommand::Setpoint(500.0))]
        );
    }

    #[test]
    fn d_on_the_simulator_toggles_the_hold() {
        let mut a = app();
        key(&mut a, '1');
        assert_eq!(
            key(&mut a, 'd'),
            vec![Action::Engine(Control::Hold {
                port: Port::A,
                held: true
            })]
        );
        assert!(a.message.is_none());
    }

    #[test]
    fn once_the_brick_is_lost_w_and_the_driving_keys_say_reconnect_first() {
        let mut a = app();
        a.status.recording = Some(PathBuf::from("logs/x.csv"));
        a.brick_lost(
            "brick error at t = 3.000 s: link to the brick failed",
            Some((std::path::Path::new("logs/x.csv"), 150)),
        );
        assert_eq!(a.status.recording, None, "the recorder closed the log");
        let m = a.message.clone().unwrap();
        assert_eq!(
            m.text,
            "brick error at t = 3.000 s: link to the brick failed. The recording is saved: \
             150 rows in logs/x.csv. R reconnects, q quits"
        );
        for c in ['w', 's', 'd', 'r', 'z'] {
            assert_eq!(key(&mut a, c), Vec::<Action>::new(), "{c}");
            assert_eq!(a.message.as_ref().unwrap().text, NO_BRICK, "{c}");
        }
        assert_eq!(a.status.recording, None);
        // A mode can still be chosen (the next session starts in it).
        assert_eq!(
            key(&mut a, '1'),
            vec![Action::Lab(LabCommand::Mode(LabMode::SpeedReg))]
        );
        // After a reconnect (lost cleared), w records, and w again stops.
        a.status.lost = None;
        assert_eq!(key(&mut a, 'w'), vec![Action::StartRecording]);
        a.status.recording = Some(PathBuf::from("logs/y.csv"));
        assert_eq!(key(&mut a, 'w'), vec![Action::StopRecording]);
    }

    #[test]
    fn a_log_saved_later_keeps_the_brick_error_in_view() {
        let mut a = app();
        a.brick_lost("brick error at t = 1.000 s: x", None);
        a.log_saved(std::path::Path::new("logs/z.csv"), 7);
        let m = a.message.clone().unwrap();
        assert!(m.error);
        assert_eq!(
            m.text,
            "brick error at t = 1.000 s: x. saved 7 rows to logs/z.csv. R reconnects, q quits"
        );
        // A log saved while the brick is there: only that, and the indicator off.
        let mut b = app();
        b.status.recording = Some(PathBuf::from("logs/z.csv"));
        b.log_saved(std::path::Path::new("logs/z.csv"), 7);
        assert_eq!(b.status.recording, None);
        assert_eq!(b.message.unwrap().text, "saved 7 rows to logs/z.csv");
        // Not the log that records now: the indicator stays.
        let mut c = app();
        c.status.recording = Some(PathBuf::from("logs/new.csv"));
        c.log_saved(std::path::Path::new("logs/old.csv"), 3);
        assert_eq!(c.status.recording, Some(PathBuf::from("logs/new.csv")));
    }
}
