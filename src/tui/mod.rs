//! The terminal user interface: [`app`] holds the state and turns keys into actions
//! (pure), [`view`] draws it (draw only), [`lab`] is the experiment the session keeps
//! running, [`session`] runs the engine on its own thread (or in virtual time for tests)
//! with the recorder, [`replay`] plays a saved log instead of a session
//! (`--backend replay:FILE`), [`plot`] prepares the traces, [`theme`] the colours.
//! [`run`] opens the terminal, and on every way out stops the motors and restores it.

pub mod app;
pub mod figure;
pub mod lab;
pub mod plot;
pub mod replay;
pub mod session;
pub mod theme;
pub mod view;

use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crossterm::event::{self, Event, KeyEventKind};
use crossterm::terminal::{BeginSynchronizedUpdate, EndSynchronizedUpdate};

use crate::backend::Port;
use crate::backend::sim::{SimConfig, SimError};
use crate::control::pid::PidGains;
use crate::engine::Clock;
use app::{Action, App, Message};
use session::{RecorderEvent, Session, SessionConfig, SessionError};
use theme::{Theme, ThemeSet};

/// How to open the TUI.
#[derive(Debug, Clone)]
pub struct TuiOptions {
    pub backend: crate::backend::BackendSpec,
    pub port: Port,
    pub theme: Option<String>,
    pub logs: PathBuf,
    pub fps: f64,
    pub period_s: f64,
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

/// Carry out what a key asked for.
pub fn apply(app: &mut App, session: &Session, actions: Vec<Action>) {
    for a in actions {
        match a {
            Action::Lab(c) => {
                let _ = session.lab.send(c);
            }
            Action::Engine(c) => {
                let _ = session.controls.send(c);
            }
            Action::StartRecording => match session.start_recording() {
                Ok(path) => app.recording = Some(path),
                Err(e) => {
                    app.message = Some(Message {
                        text: format!("cannot record: {e}"),
                        error: true,
                    })
                }
            },
            Action::StopRecording => {
                session.stop_recording();
                app.recording = None;
            }
            Action::Figure => figure::write_and_say(app, &session.logs_dir),
            // Only a replay has a player.
            Action::Replay(_) => {}
            Action::Quit => app.quit = true,
        }
    }
}

/// Hand everything that arrived from the engine to the app.
pub fn pump(app: &mut App, session: &Session) {
    for s in session.samples.try_iter() {
        app.on_sample(&s);
    }
    for e in session.events.try_iter() {
        app.on_event(e);
    }
    for e in session.recorder_events.try_iter() {
        match e {
            RecorderEvent::Started(_) => {}
            RecorderEvent::Stopped { path, rows } => {
                app.message = Some(Message {
                    text: format!("saved {rows} rows to {}", path.display()),
                    error: false,
                });
            }
            RecorderEvent::Failed { path, why } => {
                app.recording = None;
                app.message = Some(Message {
                    text: format!("recording to {} stopped: {why}", path.display()),
                    error: true,
                });
            }
        }
    }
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
    let warning = themes.warnings().first().map(|w| w.to_string());
    if let crate::backend::BackendSpec::Replay(path) = &opts.backend {
        return run_replay(opts, path, themes, theme, warning);
    }
    let brick = crate::backend::open(&opts.backend, SimConfig::default())?;
    let mut session = Session::start(
        brick,
        SessionConfig {
            port: opts.port,
            period_s: opts.period_s,
            gains: START_GAINS,
            logs_dir: opts.logs.clone(),
            clock: Clock::Real,
        },
    )?;
    let mut app = App::new(
        opts.port,
        &session.info.name,
        opts.period_s,
        START_GAINS,
        themes,
        theme,
    );
    let (signal, mut terminal, keys) = match open_terminal(&mut app, warning) {
        Ok(t) => t,
        Err(e) => {
            let _ = session.shutdown();
            return Err(e);
        }
    };
    // No brick behind the session (a reconnect failed): R may try again.
    let mut dead = false;
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        loop {
            let source = Source::Live {
                session: &session,
                dead,
            };
            match ui_loop(
                &mut terminal,
                &mut app,
                source,
                &keys,
                opts.fps,
                &signal,
                &opts.logs,
            )? {
                LoopEnd::Quit => return Ok::<(), TuiError>(()),
                LoopEnd::Reconnect => {
                    // The old session ended on its error; let go of its brick (a USB
                    // interface cannot be claimed twice) before opening it again.
                    let placeholder = Session::start(
                        Box::new(crate::backend::sim::SimBrick::new(SimConfig::default())?),
                        SessionConfig {
                            port: opts.port,
                            period_s: opts.period_s,
                            gains: app.gains,
                            logs_dir: opts.logs.clone(),
                            clock: Clock::Virtual,
                        },
                    )?;
                    let _ = std::mem::replace(&mut session, placeholder).shutdown();
                    let fresh = crate::backend::open(&opts.backend, SimConfig::default())
                        .map_err(TuiError::from)
                        .and_then(|b| {
                            Session::start(
                                b,
                                SessionConfig {
                                    port: opts.port,
                                    period_s: opts.period_s,
                                    gains: app.gains,
                                    logs_dir: opts.logs.clone(),
                                    clock: Clock::Real,
                                },
                            )
                            .map_err(TuiError::from)
                        });
                    match fresh {
                        Ok(s) => {
                            dead = false;
                            session = s;
                            // A new session's clock starts at 0, in the app's mode.
                            app.clear_traces();
                            app.recording = None;
                            let _ = session.lab.send(lab::LabCommand::Mode(app.mode));
                            app.message = Some(Message {
                                text: format!("reconnected to {}", session.info.name),
                                error: false,
                            });
                        }
                        Err(e) => {
                            dead = true;
                            app.message = Some(Message {
                                text: format!("reconnect failed: {e}; R tries again, q quits"),
                                error: true,
                            });
                        }
                    }
                }
            }
        }
    }));
    // Every way out: the engine stops the motors, then the terminal comes back.
    let stopped = session.shutdown();
    ratatui::restore();
    match outcome {
        Ok(r) => {
            r?;
            if let Some(l) = stopped? {
                eprintln!(
                    "nxtscope: motors stopped; session loop: period p50 {:.3} ms, |error| p99 {:.3} ms, max {:.3} ms{}",
                    l.period_ms_p50,
                    l.period_err_ms_p99,
                    l.period_err_ms_max,
                    if l.realtime_priority {
                        ", real-time priority"
                    } else {
                        ", normal priority (no permission for real-time)"
                    }
                );
            }
            Ok(())
        }
        Err(panic) => resume_unwind(panic),
    }
}

/// Keys are read on a thread of their own: crossterm's poll can spin without returning
/// when the terminal hangs up, and the UI loop must still see SIGHUP and leave.
type Keys = mpsc::Receiver<std::io::Result<Event>>;

/// Say a theme file's `warning` in the status line, stop on signals, take the terminal
/// and start reading keys; the terminal is given back if the last fails.
fn open_terminal(
    app: &mut App,
    warning: Option<String>,
) -> Result<(std::sync::Arc<AtomicBool>, ratatui::DefaultTerminal, Keys), TuiError> {
    if let Some(w) = warning {
        app.message = Some(Message {
            text: format!("{w}; using the built-in theme"),
            error: true,
        });
    }
    let signal = crate::engine::stop_on_signals()?;
    let terminal = ratatui::init();
    match spawn_keys() {
        Ok(keys) => Ok((signal, terminal, keys)),
        Err(e) => {
            ratatui::restore();
            Err(e.into())
        }
    }
}

fn spawn_keys() -> std::io::Result<mpsc::Receiver<std::io::Result<Event>>> {
    let (key_tx, keys) = mpsc::channel();
    std::thread::Builder::new()
        .name("nxtscope-keys".to_string())
        .spawn(move || {
            loop {
                let e = event::read();
                let failed = e.is_err();
                if key_tx.send(e).is_err() || failed {
                    return;
                }
            }
        })?;
    Ok(keys)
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
    let period_s = player.period_s().unwrap_or(opts.period_s);
    let mut app = App::new(port, "replay", period_s, START_GAINS, themes, theme);
    player.attach(&mut app);
    let (signal, mut terminal, keys) = open_terminal(&mut app, warning)?;
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let source = Source::Replay(&mut player);
        ui_loop(
            &mut terminal,
            &mut app,
            source,
            &keys,
            opts.fps,
            &signal,
            &opts.logs,
        )
    }));
    ratatui::restore();
    match outcome {
        Ok(r) => r.map(|_| ()),
        Err(panic) => resume_unwind(panic),
    }
}

/// What the UI loop shows: a live session, or a saved log played back.
enum Source<'a> {
    Live {
        session: &'a Session,
        /// No brick behind the session (a reconnect failed).
        dead: bool,
    },
    Replay(&'a mut replay::Replay),
}

/// How the UI loop ended.
enum LoopEnd {
    Quit,
    /// The engine ended on an error and the user asked to reconnect (R).
    Reconnect,
}

fn ui_loop(
    terminal: &mut ratatui::DefaultTerminal,
    app: &mut App,
    mut source: Source<'_>,
    keys: &mpsc::Receiver<std::io::Result<Event>>,
    fps: f64,
    signal: &AtomicBool,
    logs: &std::path::Path,
) -> Result<LoopEnd, TuiError> {
    let frame = Duration::from_secs_f64(1.0 / fps);
    // A test hook: panic after this many seconds, to check that a panic still stops the
    // motors and restores the terminal (tests/failsafe.rs).
    let panic_after = std::env::var("NXTSCOPE_TEST_PANIC_AFTER_S")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .map(Duration::from_secs_f64);
    let opened = Instant::now();
    let mut frames = 0u32;

    let mut fps_since = Instant::now();
    // The replay's clock: the wall time between frames.
    let mut last_frame = Instant::now();
    loop {
        let started = Instant::now();
        if panic_after.is_some_and(|p| opened.elapsed() >= p) {
            panic!("NXTSCOPE_TEST_PANIC_AFTER_S: a panic on purpose");
        }
        let ended = match &mut source {
            Source::Live { session, dead } => {
                pump(app, session);
                let ended = *dead || session.engine_ended();
                if ended && app.message.as_ref().is_none_or(|m| !m.text.contains("R ")) {
                    let why = session
                        .failure()
                        .unwrap_or_else(|| "the engine stopped".to_string());
                    app.message = Some(Message {
                        text: format!("{why}. R reconnects, q quits"),
                        error: true,
                    });
                }
                ended
            }
            Source::Replay(r) => {
                let now = Instant::now();
                r.step(app, now.duration_since(last_frame).as_secs_f64());
                last_frame = now;
                false
            }
        };
        app.refresh();
        crossterm::execute!(terminal.backend_mut(), BeginSynchronizedUpdate)?;
        terminal.draw(|f| view::draw(app, f))?;
        crossterm::execute!(terminal.backend_mut(), EndSynchronizedUpdate)?;
        frames += 1;
        if fps_since.elapsed() >= Duration::from_secs(1) {
            app.fps = f64::from(frames) / fps_since.elapsed().as_secs_f64();
            frames = 0;
            fps_since = Instant::now();
        }
        // Keys until the next frame is due.
        while let Some(left) = frame.checked_sub(started.elapsed()) {
            if signal.load(Ordering::Relaxed) {
                return Ok(LoopEnd::Quit);
            }
            match keys.recv_timeout(left) {
                Ok(Ok(Event::Key(k))) if k.kind == KeyEventKind::Press => {
                    if ended && k.code == crossterm::event::KeyCode::Char('R') {
                        return Ok(LoopEnd::Reconnect);
                    }
                    let mut actions = app.on_key(k);
                    match &mut source {
                        Source::Live { session, .. } => apply(app, session, actions),
                        Source::Replay(r) => {
                            // A replay's figure goes to the logs folder too.
                            if actions.contains(&Action::Figure) {
                                actions.retain(|a| *a != Action::Figure);
                                figure::write_and_say(app, logs);
                            }
                            r.apply(app, actions)
                        }
                    }
                }
                Ok(Ok(_)) => {}
                // The terminal is gone (an SSH session that dropped): leave, which stops
                // the motors.
                Ok(Err(e)) => return Err(TuiError::Terminal(e)),
                Err(mpsc::RecvTimeoutError::Timeout) => break,
                Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(LoopEnd::Quit),
            }
            if app.quit {
                return Ok(LoopEnd::Quit);
            }
        }
        if app.quit || signal.load(Ordering::Relaxed) {
            return Ok(LoopEnd::Quit);
        }
    }
}
