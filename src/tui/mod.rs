//! The terminal user interface: [`app`] holds the state and turns keys into actions
//! (pure), [`view`] draws it (draw only); the session it shows (the engine, the lab
//! experiment, the recorder) is [`crate::session`]'s, below it; [`replay`] plays a saved
//! log instead of a session
//! (`--backend replay:FILE`), [`plot`] prepares the traces, [`theme`] the colours,
//! `event_loop` is the UI's loop on tokio (keys, frames, signals, and the brick opened
//! and figures written off the screen's thread). [`run`] opens the terminal, and on
//! every way out stops the motors and restores it.

pub mod app;
mod event_loop;
pub mod figure;
pub mod keys;
pub mod lab_sheet;
pub mod plot;
pub mod replay;
pub mod session_report;
pub mod theme;
pub mod view;

use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use crate::backend::Port;
use crate::backend::link::PeriodChoice;
use crate::backend::sim::{SimConfig, SimError};
use crate::control::pid::PidGains;
use crate::engine::{Clock, Control, EngineError};
use crate::session::lab::{LabCommand, LabEvent};
use crate::session::{RecorderEvent, Session, SessionConfig, SessionError};
use app::{Action, App, Message};
use event_loop::{LoopEnd, Opening, Source, ui_loop};
use theme::{Theme, ThemeSet};

/// How to open the TUI.
#[derive(Debug, Clone)]
pub struct TuiOptions {
    pub backend: crate::backend::BackendSpec,
    /// The simulated motor's model (the simulator only).
    pub profile: crate::backend::sim::MotorProfile,
    pub port: Port,
    pub theme: Option<String>,
    pub logs: PathBuf,
    pub fps: f64,
    /// Rolling or sweeping traces at the start (`v` toggles).
    pub display: app::Display,
    /// The control period: milliseconds, or `auto`, the shortest the link holds (20 ms
    /// when it can). On a brick the link is timed first and a period it cannot hold is
    /// refused before the terminal is taken.
    pub period: PeriodChoice,
}

/// Why the TUI could not run.
#[derive(Debug, thiserror::Error)]
pub enum TuiError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Session(#[from] SessionError),
    #[error(transparent)]
    Open(#[from] crate::backend::OpenError),
    #[error(transparent)]
    Replay(#[from] replay::ReplayError),
    #[error("terminal: {0}")]
    Terminal(#[from] std::io::Error),
    #[error("--fps {0}: give 1 to 120 frames per second")]
    BadFps(f64),
    #[error("a panic on {0}: the TUI ended, the motors stopped")]
    PanicElsewhere(String),
    #[error("the TUI's background work stopped: {0}")]
    Blocking(String),
    #[error(
        "nxtscope needs a terminal, and its {0} is not one: run it in one (over SSH: \
         `ssh -t host nxtscope`); headless runs are `nxtscope run …`"
    )]
    NoTerminal(&'static str),
    #[error("--theme {name}: no such theme (themes: {known})")]
    UnknownTheme { name: String, known: String },
}

/// The gains the position loop starts with, in %/deg, %/(deg s), % s/deg.
pub const START_GAINS: PidGains = PidGains {
    kp: 1.0,
    ki: 0.0,
    kd: 0.02,
};

/// Pick the theme: `NO_COLOR` wins, then `--theme`, then the default; bad user theme
/// files are reported in the status line.
pub fn pick_theme(themes: &ThemeSet, name: Option<&str>) -> Result<Theme, TuiError> {
    if theme::no_color_requested() {
        return Ok(Theme::no_color());
    }
    match name {
        None => Ok(themes.default_theme().clone()),
        Some(n) => themes
            .get(n)
            .cloned()
            .ok_or_else(|| TuiError::UnknownTheme {
                name: n.to_string(),
                known: themes.names().join(", "),
            }),
    }
}

/// Carry out what a key asked for. Once the engine has ended nothing is sent to it (the
/// screen says so: R reconnects), and a brick is never asked to hold a wheel (it would
/// refuse, and the engine end on the refusal).
pub fn apply(app: &mut App, session: &Session, actions: Vec<Action>) {
    let ended = session.engine_ended();
    for a in actions {
        match a {
            // A new session gets the app's mode and gains when R brings it; nothing runs
            // that Esc could abort.
            Action::Lab(LabCommand::Mode(_) | LabCommand::Gains(_) | LabCommand::Abort)
                if ended => {}
            Action::Lab(_) | Action::Engine(_) | Action::StartRecording if ended => {
                app.say(app::NO_BRICK, true);
            }
            Action::Engine(Control::Hold { .. }) if !session.info.simulated => {
                app.say(app::HOLD_BY_HAND, true);
            }
            Action::Lab(c) => {
                let _ = session.lab.send(c);
            }
            Action::Engine(c) => {
                let _ = session.controls.send(c);
            }
            Action::StartRecording => match session.start_recording() {
                Ok(path) => {
                    app.recorded.push(path.clone());
                    app.status.recording = Some(path);
                    app.notes.recording = true;
                }
                Err(e) => {
                    app.message = Some(Message {
                        text: format!("cannot record: {e}"),
                        error: true,
                    })
                }
            },
            Action::StopRecording => {
                hand_notes(app, session);
                session.stop_recording();
                app.status.recording = None;
                app.notes.recording = false;
            }
            Action::Figure => figure::write_and_say(app, &session.logs_dir),
            Action::WriteReport => session_report::write_and_say(app, &session.logs_dir),
            // Only a replay has a player.
            Action::Replay(_) | Action::Reconnect => {}
            Action::Quit => app.quit = true,
        }
    }
}

/// Hand what the screen found while recording to the recorder.
pub fn hand_notes(app: &mut App, session: &Session) {
    for f in app.notes.take() {
        session.note(f);
    }
}

/// Hand everything that arrived from the engine to the app: samples, the lab's events,
/// the recorder's word, the loop's overruns (once a second, with the lab's figures), and
/// the end of the engine (a brick error), with the log the recorder saved on its way out.
/// Whether anything but samples came (what the screen shows may have changed without
/// the traces moving on).
pub fn pump(app: &mut App, session: &Session) -> bool {
    // Seen before the channels are read: what the engine sent before it ended (the
    // recorder closes its log first) is then all in them.
    let ended = session.engine_ended();
    app.notes.recording = app.status.recording.is_some();
    for s in session.samples.try_iter() {
        app.on_sample(&s);
    }
    let mut stats = false;
    let mut news = false;
    for e in session.events.try_iter() {
        stats |= matches!(e, LabEvent::Stats { .. });
        news = true;
        app.on_event(e);
    }
    hand_notes(app, session);
    let ending = ended && app.status.lost.is_none();
    let mut saved: Option<(std::path::PathBuf, u64)> = None;
    for e in session.recorder_events.try_iter() {
        news = true;
        match e {
            RecorderEvent::Started(_) => {}
            RecorderEvent::Stopped { path, rows } if ending => {
                // The log that was recording is the one to name.
                if saved.is_none() || app.status.recording.as_deref() == Some(path.as_path()) {
                    saved = Some((path, rows));
                }
            }
            RecorderEvent::Stopped { path, rows } => app.log_saved(&path, rows),
            RecorderEvent::Failed { path, why } => {
                if app.status.recording.as_deref() == Some(path.as_path()) {
                    app.status.recording = None;
                }
                app.message = Some(Message {
                    text: format!("recording to {} stopped: {why}", path.display()),
                    error: true,
                });
            }
        }
    }
    if stats || ending {
        let h = session.health();
        app.status.overruns = h.overruns();
        app.status.worst_late_ms = h.worst_late_ms();
    }
    if ending {
        let why = session
            .failure()
            .unwrap_or_else(|| "the engine stopped".to_string());
        app.brick_lost(&why, saved.as_ref().map(|(p, r)| (p.as_path(), *r)));
    }
    news || ending
}

/// What the status line says about the period `auto` picked, and why.
fn period_note(choice: PeriodChoice, opened: &crate::backend::Opened) -> Option<String> {
    if choice != PeriodChoice::Auto {
        return None;
    }
    let ms = opened.period_s * 1e3;
    Some(match &opened.link {
        None => format!("period auto: {ms} ms, the labs' period (the simulator has no link)"),
        Some(c) if ms <= crate::engine::DEFAULT_PERIOD_S * 1e3 + 1e-9 => format!(
            "period auto: {ms} ms, the labs' period: the {} round trip ({:.1} ms) holds down to {} ms",
            c.kind, c.rtt_ms_p90, c.min_period_ms
        ),
        Some(c) => format!(
            "period auto: {ms} ms, the shortest this {} link holds (round trip {:.0} ms); 20 ms cannot run here",
            c.kind, c.rtt_ms_p90
        ),
    })
}

/// Open the brick of `opts` for the TUI's loop at `period` (on a brick: its link timed,
/// a period it cannot hold refused) and start a session on it. Also what the status
/// line should say about the period, and the link's figures.
fn open_session(
    opts: &TuiOptions,
    period: PeriodChoice,
    gains: PidGains,
) -> Result<
    (
        Session,
        Option<String>,
        Option<crate::backend::link::LinkCheck>,
    ),
    TuiError,
> {
    // Modes 1 to 4 read the TUI's port each tick; mode 5 reads B and C, which a brick
    // reads together in one round trip: the TUI's port tells what the link holds.
    let sim = SimConfig {
        profile: opts.profile.clone(),
        ..SimConfig::default()
    };
    let opened = crate::backend::open_for_loop(&opts.backend, sim, period, &[opts.port])?;
    let note = period_note(period, &opened);
    let link = opened.link;
    let session = Session::start(
        opened.backend,
        SessionConfig {
            port: opts.port,
            period_s: opened.period_s,
            gains,
            logs_dir: opts.logs.clone(),
            clock: Clock::Real,
        },
    )?;
    Ok((session, note, link))
}

/// Open the TUI on the simulated brick and run it until the user quits. The motors are
/// stopped and the terminal restored on every way out: `q`, Ctrl-C, SIGTERM, SIGHUP, a
/// panic, or an engine error.
pub fn run(opts: &TuiOptions) -> Result<(), TuiError> {
    if !(opts.fps.is_finite() && (1.0..=120.0).contains(&opts.fps)) {
        return Err(TuiError::BadFps(opts.fps));
    }
    let themes = ThemeSet::load_default();
    let theme = pick_theme(&themes, opts.theme.as_deref())?;
    let warning = theme_warning(&themes);
    if let crate::backend::BackendSpec::Replay(path) = &opts.backend {
        return run_replay(opts, path, themes, theme, warning);
    }
    // Before the terminal is taken: a period the link cannot hold is refused here, in
    // words, on the plain terminal.
    let (mut session, note, link) = open_session(opts, opts.period, START_GAINS)?;
    let mut app = App::new(
        opts.port,
        &session.info.name,
        session.period_s,
        START_GAINS,
        themes,
        theme,
    );
    app.scope.set_display(opts.display);
    app.status.new_session(session.info.simulated, link);
    if let Some(n) = note {
        app.say(n, false);
    }
    let (signal, mut terminal) = match open_terminal(&mut app, warning) {
        Ok(t) => t,
        Err(e) => {
            let _ = session.shutdown();
            return Err(e);
        }
    };
    // A session given up for a reconnect whose stop did not reach the brick: its
    // warning (the motors may still run) is kept to the end and said on the way out.
    let mut unconfirmed: Option<SessionError> = None;
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let mut opening = None;
        loop {
            let source = Source::Live {
                session: &mut session,
                opts,
                unconfirmed: &mut unconfirmed,
            };
            match ui_loop(
                &mut terminal,
                &mut app,
                source,
                opts.fps,
                &signal,
                opening.take(),
            )? {
                LoopEnd::Quit => return Ok::<(), TuiError>(()),
                LoopEnd::Suspend => {
                    opening = Some(suspend(
                        opts,
                        &mut app,
                        &mut session,
                        &mut unconfirmed,
                        &mut terminal,
                    )?);
                }
            }
        }
    }));
    // Every way out: the engine stops the motors, then the terminal comes back.
    let stopped = session.shutdown();
    ratatui::restore();
    match outcome {
        Ok(r) => say_the_way_out(r, stopped, unconfirmed),
        Err(panic) => resume_unwind(panic),
    }
}

/// What the TUI's way out says, the motors' state first: that they may still run (a
/// stop that did not reach the brick, now or for a session given up on), else the
/// loop's error, else the session's loop statistics.
fn say_the_way_out(
    r: Result<(), TuiError>,
    stopped: Result<Option<crate::engine::LoopStats>, SessionError>,
    unconfirmed: Option<SessionError>,
) -> Result<(), TuiError> {
    let stats = match (r, stopped) {
        (_, Err(s)) if may_still_run(&s) => return Err(s.into()),
        (Err(e), _) => return Err(e),
        (Ok(()), stopped) => stopped?,
    };
    // The brick of a session given up on: its stop was never confirmed.
    if let Some(e) = unconfirmed {
        return Err(e.into());
    }
    if let Some(l) = stats {
        eprintln!(
            "nxtscope: motors stopped; session loop: period p50 {:.3} ms, |error| p99 {:.3} ms, max {:.3} ms{}{}",
            l.period_ms_p50,
            l.period_err_ms_p99,
            l.period_err_ms_max,
            if l.realtime_priority {
                ", real-time priority"
            } else {
                ", normal priority (no permission for real-time)"
            },
            crate::loop_core::note(l.pinned_cpu)
        );
    }
    Ok(())
}

/// Take the terminal again after a suspension (`ratatui::restore` gave it back): raw
/// mode, the alternate screen cleared, and a whole redraw at the next frame. (ratatui's
/// `clear` and a new `Terminal` ask the terminal for the cursor's position, an answer
/// that the key thread's pending read would swallow.)
fn retake(terminal: &mut ratatui::DefaultTerminal) -> std::io::Result<()> {
    crossterm::terminal::enable_raw_mode()?;
    crossterm::execute!(
        terminal.backend_mut(),
        crossterm::terminal::EnterAlternateScreen,
        crossterm::terminal::Clear(crossterm::terminal::ClearType::All),
        crossterm::cursor::Hide
    )?;
    // Both of ratatui's buffers blank, as the screen now is: the next frame is drawn
    // whole.
    terminal.swap_buffers();
    Ok(())
}

/// Whether a session's end left the motors perhaps running: its final stop did not reach
/// the brick, or the engine's thread died.
fn may_still_run(e: &SessionError) -> bool {
    matches!(
        e,
        SessionError::Engine(EngineError::StopFailed { .. } | EngineError::StopUnconfirmed { .. })
            | SessionError::EnginePanicked
    )
}

/// Ctrl-Z: stop the motors (the session ends, a recording is saved), give the terminal
/// back and suspend; on `fg`, take the terminal again. The UI loop then opens a new
/// session, with the motors stopped, while it draws.
fn suspend(
    opts: &TuiOptions,
    app: &mut App,
    session: &mut Session,
    unconfirmed: &mut Option<SessionError>,
    terminal: &mut ratatui::DefaultTerminal,
) -> Result<Opening, TuiError> {
    let old = std::mem::replace(session, Session::detached(app.period_s, opts.logs.clone()));
    let stopped = match old.shutdown() {
        Ok(_) => "the motors are stopped".to_string(),
        Err(e) if may_still_run(&e) => {
            let said = e.to_string();
            *unconfirmed = Some(e);
            said
        }
        Err(e) => format!("{e}; the motors are stopped"),
    };
    let saved = app
        .status
        .recording
        .take()
        .map(|p| format!(", the log {} saved", p.display()))
        .unwrap_or_default();
    ratatui::restore();
    eprintln!("nxtscope: suspended (Ctrl-Z): {stopped}{saved}; `fg` resumes");
    crate::engine::suspend_self()?;
    retake(terminal)?;
    Ok(Opening::Resume { saved })
}

/// Every theme file that was skipped, in one status message: "2 theme files skipped: …;
/// …". `None` when all are usable.
fn theme_warning(themes: &ThemeSet) -> Option<String> {
    match themes.warnings() {
        [] => None,
        [one] => Some(format!("theme file skipped: {one}")),
        all => Some(format!(
            "{} theme files skipped: {} (nxtscope themes --check lists them)",
            all.len(),
            all.iter()
                .map(|w| w.to_string())
                .collect::<Vec<_>>()
                .join("; ")
        )),
    }
}

/// Say a theme file's `warning` in the status line, stop on signals and take the
/// terminal.
fn open_terminal(
    app: &mut App,
    warning: Option<String>,
) -> Result<(std::sync::Arc<AtomicBool>, ratatui::DefaultTerminal), TuiError> {
    if let Some(w) = warning {
        app.message = Some(Message {
            text: format!("{w}; using the built-in theme"),
            error: true,
        });
    }
    // `nxtscope </dev/null | cat`, `ssh host nxtscope`: said, not a panic.
    check_terminal()?;
    let signal = crate::engine::stop_on_signals()?;
    Ok((signal, ratatui::try_init()?))
}

/// The TUI reads keys from stdin and draws on stdout: both must be a terminal.
fn check_terminal() -> Result<(), TuiError> {
    use std::io::IsTerminal;
    if !std::io::stdin().is_terminal() {
        return Err(TuiError::NoTerminal("input"));
    }
    if !std::io::stdout().is_terminal() {
        return Err(TuiError::NoTerminal("output"));
    }
    Ok(())
}

/// Play the saved log at `path` in the TUI (`--backend replay:FILE`): no brick is
/// opened and nothing is written. The terminal is restored on every way out: `q`,
/// Ctrl-C, SIGTERM, SIGHUP, a panic.
fn run_replay(
    opts: &TuiOptions,
    path: &std::path::Path,
    themes: ThemeSet,
    theme: Theme,
    warning: Option<String>,
) -> Result<(), TuiError> {
    let mut player = replay::Replay::open(path)?;
    let port = player.choose_port(opts.port);
    let period_s = player.period_s().unwrap_or(match opts.period {
        PeriodChoice::Ms(ms) => ms / 1e3,
        PeriodChoice::Auto => crate::engine::DEFAULT_PERIOD_S,
    });
    let mut app = App::new(port, "replay", period_s, START_GAINS, themes, theme);
    app.scope.set_display(opts.display);
    player.attach(&mut app);
    let (signal, mut terminal) = open_terminal(&mut app, warning)?;
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        loop {
            let source = Source::Replay {
                player: &mut player,
                logs: &opts.logs,
            };
            match ui_loop(&mut terminal, &mut app, source, opts.fps, &signal, None)? {
                // A replay drives no motor: suspend and resume where it was.
                LoopEnd::Suspend => {
                    ratatui::restore();
                    eprintln!("nxtscope: suspended (Ctrl-Z); `fg` resumes the replay");
                    crate::engine::suspend_self()?;
                    retake(&mut terminal)?;
                    app.say("resumed after Ctrl-Z", false);
                }
                LoopEnd::Quit => return Ok::<(), TuiError>(()),
            }
        }
    }));
    ratatui::restore();
    match outcome {
        Ok(r) => r,
        Err(panic) => resume_unwind(panic),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::link::{LinkKind, check_from};
    use crate::backend::{Opened, sim::SimBrick};

    fn opened(period_s: f64, link: Option<crate::backend::link::LinkCheck>) -> Opened {
        Opened {
            backend: Box::new(SimBrick::new(SimConfig::default()).unwrap()),
            period_s,
            period_ms: period_s * 1e3,
            link,
        }
    }

    #[test]
    fn every_skipped_theme_file_is_in_the_status_message() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.toml"), "angle = \"nope\"\n").unwrap();
        std::fs::write(dir.path().join("b.toml"), "x = [\n").unwrap();
        let set = ThemeSet::load(Some(dir.path()));
        let w = theme_warning(&set).unwrap();
        assert!(w.starts_with("2 theme files skipped: "), "{w}");
        assert!(
            w.contains("a.toml: line 1, key 'angle'") && w.contains("b.toml"),
            "{w}"
        );
        assert!(w.ends_with("(nxtscope themes --check lists them)"), "{w}");
        assert_eq!(theme_warning(&ThemeSet::load(None)), None);
    }

    #[test]
    fn auto_says_which_period_it_picked_and_why() {
        let mut bt = vec![31.0; 12];
        let bt = check_from(LinkKind::Bluetooth, &mut bt, 1);
        assert_eq!(
            period_note(PeriodChoice::Auto, &opened(0.040, Some(bt))).unwrap(),
            "period auto: 40 ms, the shortest this Bluetooth link holds (round trip 31 ms); \
             20 ms cannot run here"
        );
        let mut usb = vec![1.2; 12];
        let usb = check_from(LinkKind::Usb, &mut usb, 1);
        assert_eq!(
            period_note(PeriodChoice::Auto, &opened(0.020, Some(usb))).unwrap(),
            "period auto: 20 ms, the labs' period: the USB round trip (1.2 ms) holds down to 5 ms"
        );
        assert_eq!(
            period_note(PeriodChoice::Auto, &opened(0.020, None)).unwrap(),
            "period auto: 20 ms, the labs' period (the simulator has no link)"
        );
        // A period asked for in ms needs no word.
        assert_eq!(
            period_note(PeriodChoice::Ms(20.0), &opened(0.020, Some(usb))),
            None
        );
    }
}
