//! The TUI's event loop, on a current-thread tokio runtime: one `tokio::select!` over
//! the terminal's events (crossterm's `EventStream`), a frame interval (missed frames
//! skipped, not made up; `--fps` is its cap), the signals that end or suspend the TUI, and the work that
//! must not freeze the screen, which runs on tokio's blocking pool: opening a brick (a
//! reconnect, a resume, whose link check takes round trips) and writing a figure (`p`).
//!
//! A frame is sent to the terminal only when a cell of it changed (a new column of
//! trace, a number, a key): the screen is drawn off-screen each tick and compared with
//! the one last sent ([`Ui::present`]), so an idle screen writes nothing at all, and a
//! key's answer is drawn at once.
//!
//! Only this module sees tokio. The 20 ms control loop runs on the engine's own thread
//! (with its real-time priority where allowed); the session's channels are read here
//! without waiting, once a frame.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crossterm::event::{Event, EventStream, KeyCode, KeyEventKind, KeyModifiers};
use crossterm::terminal::{BeginSynchronizedUpdate, EndSynchronizedUpdate};
use ratatui::buffer::Buffer;
use tokio::signal::unix::{Signal, SignalKind, signal};
use tokio::task::JoinHandle;
use tokio::time::MissedTickBehavior;

use super::app::{Action, App};
use super::{TuiError, TuiOptions, figure, open_session, pump, replay, session_report, view};
use crate::backend::link::{LinkCheck, PeriodChoice};
use crate::session::lab::LabCommand;
use crate::session::{Session, SessionError};

/// What the UI loop shows: a live session (with what it takes to open it again), or a
/// saved log played back.
pub(super) enum Source<'a> {
    Live {
        session: &'a mut Session,
        opts: &'a TuiOptions,
        /// A session given up whose stop did not reach the brick: its warning is kept to
        /// the end (the motors may still run), until a new session answers.
        unconfirmed: &'a mut Option<SessionError>,
    },
    Replay {
        player: &'a mut replay::Replay,
        /// Where `p` writes its figures.
        logs: &'a std::path::Path,
    },
}

/// How the UI loop ended.
pub(super) enum LoopEnd {
    Quit,
    /// Ctrl-Z (the key, or SIGTSTP): stop the motors, suspend, resume with them stopped.
    Suspend,
}

/// Why a session is being opened while the screen goes on.
#[derive(Debug, Clone)]
pub(super) enum Opening {
    /// `R` after the brick was lost.
    Reconnect,
    /// `fg` after Ctrl-Z; `saved` names the recording closed before the suspension.
    Resume { saved: String },
}

type Opened = Result<(Session, Option<String>, Option<LinkCheck>), TuiError>;

/// The signals that end the TUI (or suspend it), as streams the loop wakes on; the
/// engine's flag (`stop_on_signals`) records which came.
struct Signals([Signal; 5]);

impl Signals {
    fn new() -> std::io::Result<Signals> {
        Ok(Signals([
            signal(SignalKind::interrupt())?,
            signal(SignalKind::terminate())?,
            signal(SignalKind::hangup())?,
            signal(SignalKind::quit())?,
            signal(SignalKind::from_raw(nix::libc::SIGTSTP))?,
        ]))
    }

    /// Wait for any of them.
    async fn any(&mut self) {
        let [a, b, c, d, e] = &mut self.0;
        tokio::select! {
            _ = a.recv() => {}
            _ = b.recv() => {}
            _ = c.recv() => {}
            _ = d.recv() => {}
            _ = e.recv() => {}
        }
    }
}

/// The next terminal event; `None` once the terminal is gone.
async fn next_event(events: &mut EventStream) -> Option<std::io::Result<Event>> {
    std::future::poll_fn(|cx| futures_core::Stream::poll_next(std::pin::Pin::new(&mut *events), cx))
        .await
}

/// Run the UI until it quits or is suspended, on a runtime of its own for this call.
/// With `opening`, a session is opened first while the screen draws.
pub(super) fn ui_loop(
    terminal: &mut ratatui::DefaultTerminal,
    app: &mut App,
    source: Source<'_>,
    fps: f64,
    stop: &AtomicBool,
    opening: Option<Opening>,
) -> Result<LoopEnd, TuiError> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let mut ui = Ui {
        terminal,
        app,
        source,
        fps,
        stop,
        opening: None,
        figure: None,
        report: None,
        sent: None,
        drawn_at: None,
        force: true,
    };
    rt.block_on(async move {
        if let Some(why) = opening {
            ui.start_open(why);
        }
        ui.run().await
    })
}

/// The loop's state: what it draws, and the work under way on the blocking pool.
struct Ui<'t, 'a> {
    terminal: &'t mut ratatui::DefaultTerminal,
    app: &'t mut App,
    source: Source<'a>,
    fps: f64,
    stop: &'t AtomicBool,
    opening: Option<(Opening, JoinHandle<Opened>)>,
    figure: Option<JoinHandle<Result<Vec<std::path::PathBuf>, figure::ScreenFigureError>>>,
    /// The report `W` is writing.
    report: Option<JoinHandle<ReportWritten>>,
    /// The screen as last sent to the terminal (none yet: the first frame is sent whole).
    sent: Option<Buffer>,
    /// Where the traces stood when the screen was last drawn ([`display_step`]).
    drawn_at: Option<i64>,
    /// Draw at the next tick whatever the traces do (a resize, a brick opened, a
    /// figure written).
    force: bool,
}

/// Steps of the display's time across a time base: the traces move on the screen (a
/// roll scrolls, a sweep writes) only when the time shown enters the next step.
const DISPLAY_STEPS: f64 = 110.0;

/// The step the time shown (the freeze's, else the newest sample's) is in.
fn display_step(app: &App) -> i64 {
    let t = app.scope.frozen_at_s().unwrap_or(app.scope.now_s());
    (t / (app.scope.timebase_s() / DISPLAY_STEPS)).floor() as i64
}

impl Ui<'_, '_> {
    async fn run(&mut self) -> Result<LoopEnd, TuiError> {
        let mut events = EventStream::new();
        let mut signals = Signals::new()?;
        let mut frames = tokio::time::interval(Duration::from_secs_f64(1.0 / self.fps));
        frames.set_missed_tick_behavior(MissedTickBehavior::Skip);
        let mut clock = FrameClock::new();
        loop {
            tokio::select! {
                _ = frames.tick() => self.frame(&mut clock)?,
                ev = next_event(&mut events) => match ev {
                    Some(Ok(Event::Key(k))) if k.kind == KeyEventKind::Press => {
                        if let Some(end) = self.key(k) {
                            return self.end(end).await;
                        }
                        // The key's answer at once, not at the next tick.
                        self.app.refresh();
                        self.present()?;
                    }
                    Some(Ok(Event::Resize(..))) => self.force = true,
                    Some(Ok(_)) => {}
                    // The terminal is gone (an SSH session that dropped): leave, which
                    // stops the motors.
                    Some(Err(e)) => return Err(TuiError::Terminal(e)),
                    None => return self.end(LoopEnd::Quit).await,
                },
                () = signals.any() => {}
                opened = wait(&mut self.opening), if self.opening.is_some() => {
                    self.install(opened);
                    self.force = true;
                }
                written = wait_figure(&mut self.figure), if self.figure.is_some() => {
                    figure::say_written(self.app, written);
                    self.force = true;
                }
                wrote = wait_report(&mut self.report), if self.report.is_some() => {
                    session_report::say_written(self.app, wrote);
                    self.force = true;
                }
            }
            if crate::engine::take_suspend_request(self.stop) {
                return self.end(LoopEnd::Suspend).await;
            }
            if self.app.quit || self.stop.load(Ordering::Relaxed) {
                return self.end(LoopEnd::Quit).await;
            }
        }
    }

    /// One frame: what arrived from the engine (or the replay's clock), then the screen.
    fn frame(&mut self, clock: &mut FrameClock) -> Result<(), TuiError> {
        if clock.panic_due() {
            panic!("NXTSCOPE_TEST_PANIC_AFTER_S: a panic on purpose");
        }
        // A panic on another thread (the recorder's, tokio's): leave, which stops the
        // motors, and say why.
        if let Some(what) = crate::engine::panic_elsewhere() {
            return Err(TuiError::PanicElsewhere(what));
        }
        let dt_s = clock.tick();
        let news = match &mut self.source {
            // While a brick is being opened the session is a placeholder with nothing
            // to say (its "engine" never ran).
            Source::Live { .. } if self.opening.is_some() => false,
            // The end of the engine (a brick error) is the app's to show: see pump.
            Source::Live { session, .. } => pump(self.app, session),
            // A replay's header moves with its clock.
            Source::Replay { player, .. } => {
                player.step(self.app, dt_s);
                true
            }
        };
        // Samples that keep the traces in the same step change nothing drawn: no need
        // to draw the screen to find that out.
        let step = display_step(self.app);
        if !news && !self.force && self.drawn_at == Some(step) {
            return Ok(());
        }
        self.drawn_at = Some(step);
        self.force = false;
        self.app.refresh();
        self.present()?;
        Ok(())
    }

    /// Draw the screen off-screen and send what changed since the last frame sent, in
    /// one synchronized update; nothing at all when no cell changed. Whether it sent.
    fn present(&mut self) -> Result<bool, TuiError> {
        let t = &mut *self.terminal;
        // A resized terminal is cleared, and its next frame sent whole.
        t.autoresize()?;
        t.current_buffer_mut().reset();
        view::draw(self.app, &mut t.get_frame());
        if self.sent.as_ref() == Some(t.current_buffer_mut()) {
            return Ok(false);
        }
        let first = self.sent.is_none();
        // Into the last copy's cells, without a new allocation each frame (a whole
        // buffer's clone was the UI thread's largest cost in `perf`).
        let now = t.current_buffer_mut();
        match &mut self.sent {
            Some(sent) => {
                sent.area = now.area;
                sent.content.clone_from(&now.content);
            }
            None => self.sent = Some(now.clone()),
        }
        crossterm::queue!(t.backend_mut(), BeginSynchronizedUpdate)?;
        t.flush()?;
        if first {
            t.hide_cursor()?;
        }
        crossterm::queue!(t.backend_mut(), EndSynchronizedUpdate)?;
        t.swap_buffers();
        std::io::Write::flush(t.backend_mut())?;
        Ok(true)
    }

    /// A key: to the app, and what it asks for carried out; `Some` ends the loop.
    fn key(&mut self, k: crossterm::event::KeyEvent) -> Option<LoopEnd> {
        // Raw mode reads Ctrl-Z as a key, not as SIGTSTP.
        if k.code == KeyCode::Char('z') && k.modifiers.contains(KeyModifiers::CONTROL) {
            return Some(LoopEnd::Suspend);
        }
        let mut actions = self.app.on_key(k);
        // `R` after a brick error: the brick is opened off the UI's thread.
        if actions.contains(&Action::Reconnect) {
            actions.retain(|a| *a != Action::Reconnect);
            if matches!(self.source, Source::Live { .. }) && self.opening.is_none() {
                self.start_open(Opening::Reconnect);
            }
        }
        // `p` writes its figure off the UI's thread.
        if actions.contains(&Action::Figure) {
            actions.retain(|a| *a != Action::Figure);
            self.start_figure();
        }
        // `W` writes its report off the UI's thread.
        if actions.contains(&Action::WriteReport) {
            actions.retain(|a| *a != Action::WriteReport);
            self.start_report();
        }
        match &mut self.source {
            Source::Live { session, .. } => super::apply(self.app, session, actions),
            Source::Replay { player, .. } => player.apply(self.app, actions),
        }
        self.app.quit.then_some(LoopEnd::Quit)
    }

    /// The figure of the screen, drawn and written on the blocking pool.
    fn start_figure(&mut self) {
        if self.figure.is_some() {
            self.app.say("a figure is being written", false);
            return;
        }
        let dir = match &self.source {
            Source::Live { session, .. } => session.logs_dir.clone(),
            Source::Replay { logs, .. } => logs.to_path_buf(),
        };
        match figure::prepare(self.app, &dir) {
            Ok(job) => {
                self.app.say("writing the figure…", false);
                self.figure = Some(tokio::task::spawn_blocking(move || job.write()));
            }
            Err(e) => figure::say_written(self.app, Err(e)),
        }
    }

    /// The report of the session's recordings, built and written on the blocking pool.
    fn start_report(&mut self) {
        if self.report.is_some() {
            self.app.say("a report is being written", false);
            return;
        }
        let Source::Live { session, .. } = &self.source else {
            return;
        };
        match session_report::prepare(self.app, &session.logs_dir) {
            Ok(job) => {
                self.app.say("writing the report…", false);
                self.report = Some(tokio::task::spawn_blocking(move || job.write()));
            }
            Err(e) => session_report::say_written(self.app, Err(e)),
        }
    }

    /// Give up the session that ended (or was stopped for a suspension) and open the
    /// brick again on the blocking pool, while the screen goes on.
    fn start_open(&mut self, why: Opening) {
        let Source::Live {
            session,
            opts,
            unconfirmed,
        } = &mut self.source
        else {
            return;
        };
        // Let go of the old session's brick (a USB interface cannot be claimed twice)
        // before opening it again. An error whose stop reached the brick needs no more
        // words: the session said it when it ended.
        let old = std::mem::replace(
            *session,
            Session::detached(self.app.period_s, opts.logs.clone()),
        );
        if let Err(e) = old.shutdown()
            && super::may_still_run(&e)
        {
            self.app.say(e.to_string(), true);
            **unconfirmed = Some(e);
        }
        let opts = (*opts).clone();
        // The same period as before: the app's traces and designs are in it.
        let period = PeriodChoice::Ms(self.app.period_s * 1e3);
        let gains = self.app.panel.gains;
        self.app.say(format!("opening {} …", opts.backend), false);
        let task = tokio::task::spawn_blocking(move || open_session(&opts, period, gains));
        self.opening = Some((why, task));
    }

    /// A session opened on the blocking pool takes over, or the app stays without a
    /// brick and R may try again.
    fn install(&mut self, (why, opened): (Opening, Opened)) {
        let Source::Live {
            session,
            unconfirmed,
            ..
        } = &mut self.source
        else {
            return;
        };
        match opened {
            Ok((s, _, link)) => {
                **session = s;
                // The brick answers again: its motors are this session's to stop now
                // (and it stops them on its way out).
                **unconfirmed = None;
                let app = &mut *self.app;
                // A new session's clock starts at 0, in the app's mode; it records only
                // when w asks.
                app.clear_traces();
                app.status.new_session(session.info.simulated, link);
                let _ = session.lab.send(LabCommand::Mode(app.mode));
                let _ = session.lab.send(LabCommand::Speed(app.speed_pct));
                let text = match why {
                    Opening::Reconnect => format!("reconnected to {}", session.info.name),
                    Opening::Resume { saved } => format!(
                        "resumed after Ctrl-Z: the motors were stopped before the \
                         suspension{saved}; {} afresh",
                        session.info.name
                    ),
                };
                app.say(text, false);
            }
            Err(e) => {
                if self.app.status.lost.is_none() {
                    self.app.brick_lost(&format!("no brick: {e}"), None);
                }
                self.app.say(
                    format!("reconnect failed: {e}; R tries again, q quits"),
                    true,
                );
            }
        }
    }

    /// Leave with `end`, once the work under way is done: a session being opened is
    /// taken over (so that the way out stops its motors), a figure being written is
    /// finished.
    async fn end(&mut self, end: LoopEnd) -> Result<LoopEnd, TuiError> {
        if self.opening.is_some() {
            let opened = wait(&mut self.opening).await;
            self.install(opened);
        }
        if self.figure.is_some() {
            let written = wait_figure(&mut self.figure).await;
            figure::say_written(self.app, written);
        }
        if self.report.is_some() {
            let wrote = wait_report(&mut self.report).await;
            session_report::say_written(self.app, wrote);
        }
        Ok(end)
    }
}

/// The result of the session being opened (the slot is emptied).
async fn wait(slot: &mut Option<(Opening, JoinHandle<Opened>)>) -> (Opening, Opened) {
    let Some((why, task)) = slot.as_mut() else {
        return (
            Opening::Reconnect,
            Err(TuiError::Blocking("nothing was being opened".to_string())),
        );
    };
    let opened = match task.await {
        Ok(o) => o,
        Err(e) => Err(TuiError::Blocking(e.to_string())),
    };
    let why = why.clone();
    *slot = None;
    (why, opened)
}

/// The result of the figure being written (the slot is emptied).
async fn wait_figure(
    slot: &mut Option<JoinHandle<Result<Vec<std::path::PathBuf>, figure::ScreenFigureError>>>,
) -> Result<Vec<std::path::PathBuf>, figure::ScreenFigureError> {
    let Some(task) = slot.as_mut() else {
        return Ok(Vec::new());
    };
    let written = match task.await {
        Ok(w) => w,
        Err(e) => Err(figure::ScreenFigureError::Writer(e.to_string())),
    };
    *slot = None;
    written
}

/// What writing the session's report gave.
type ReportWritten = Result<session_report::Wrote, session_report::SessionReportError>;

/// The result of the report being written (the slot is emptied).
async fn wait_report(slot: &mut Option<JoinHandle<ReportWritten>>) -> ReportWritten {
    let Some(task) = slot.as_mut() else {
        return Err(session_report::SessionReportError::Writer(
            "no report was being written".to_string(),
        ));
    };
    let wrote = match task.await {
        Ok(w) => w,
        Err(e) => Err(session_report::SessionReportError::Writer(e.to_string())),
    };
    *slot = None;
    wrote
}

/// The frames' own clock: the replay's time step, and the test hook that panics on
/// purpose.
struct FrameClock {
    opened: Instant,
    last: Instant,
    /// `NXTSCOPE_TEST_PANIC_AFTER_S`: panic after this long, to check that a panic still
    /// stops the motors and restores the terminal (tests/failsafe.rs).
    panic_after: Option<Duration>,
}

impl FrameClock {
    fn new() -> FrameClock {
        let now = Instant::now();
        FrameClock {
            opened: now,
            last: now,
            panic_after: std::env::var("NXTSCOPE_TEST_PANIC_AFTER_S")
                .ok()
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|s| s.is_finite() && *s >= 0.0)
                .map(Duration::from_secs_f64),
        }
    }

    fn panic_due(&self) -> bool {
        self.panic_after.is_some_and(|p| self.opened.elapsed() >= p)
    }

    /// The seconds since the last frame.
    fn tick(&mut self) -> f64 {
        let now = Instant::now();
        let dt_s = now.duration_since(self.last).as_secs_f64();
        self.last = now;
        dt_s
    }
}
