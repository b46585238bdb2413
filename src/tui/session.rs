//! A TUI session's running parts: the simulated brick, the [`Lab`] experiment, the engine
//! that ticks them, the channels to the UI, and the datalog recorder that `w` starts and
//! stops. Live, the engine runs on its own thread against the wall clock; in tests it is
//! stepped in virtual time ([`Session::advance`]) so that screens are deterministic.

use std::fs::File;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, Sender};

use super::lab::{Lab, LabCommand, LabEvent};
use crate::backend::{Backend, BackendInfo, Port};
use crate::control::pid::PidGains;
use crate::datalog::{self, DatalogError, DatalogWriter, Sample, Sidecar};
use crate::engine::{
    self, ChannelSink, Clock, Control, EngineConfig, EngineError, EngineHandle, LoopHealth,
    SampleSink, Stepper, ThreadedSink, TickOutcome,
};
use crate::experiment::{ExperimentError, ExperimentKind};

/// Start or stop recording.
pub enum RecorderCmd {
    Start(PathBuf, Box<DatalogWriter<File>>),
    Stop,
}

/// What the recorder did.
#[derive(Debug, Clone, PartialEq)]
pub enum RecorderEvent {
    Started(PathBuf),
    Stopped { path: PathBuf, rows: u64 },
    Failed { path: PathBuf, why: String },
}

/// A log being written: where, its writer thread, and the loop's overrun count when it
/// started (its sidecar counts those of the recording).
struct ActiveLog {
    path: PathBuf,
    sink: ThreadedSink<DatalogWriter<File>>,
    overruns_at_start: u64,
}

/// What a log's sidecar says about the session it came from.
#[derive(Clone)]
struct LogContext {
    backend: String,
    period_ms: f64,
    clock: Clock,
    health: Arc<LoopHealth>,
}

/// A sink whose datalog is started and stopped live. Rows go to a [`ThreadedSink`], so
/// the disk never delays the loop; closing a log happens on a thread of its own too.
/// When the engine ends (`q`, or a brick error) its [`flush`](SampleSink::flush) closes
/// the log at once, with its sidecar, and says so ([`RecorderEvent::Stopped`]).
pub struct Recorder {
    cmds: Receiver<RecorderCmd>,
    events: Sender<RecorderEvent>,
    active: Option<ActiveLog>,
    context: LogContext,
}

impl Recorder {
    fn close(&mut self) {
        if let Some(log) = self.active.take() {
            let events = self.events.clone();
            let context = self.context.clone();
            // Joining the writer thread waits for the disk: not on the loop's thread.
            std::thread::spawn(move || {
                let _ = events.send(close_log(log, &context));
            });
        }
    }

    /// Close the log here and now, waiting for the disk (the end of a run only).
    fn close_now(&mut self) {
        if let Some(log) = self.active.take() {
            let _ = self.events.send(close_log(log, &self.context));
        }
    }

    fn open(&mut self, path: PathBuf, writer: DatalogWriter<File>) {
        self.close();
        match ThreadedSink::spawn(writer) {
            Ok(sink) => {
                let _ = self.events.send(RecorderEvent::Started(path.clone()));
                self.active = Some(ActiveLog {
                    path,
                    sink,
                    overruns_at_start: self.context.health.overruns(),
                });
            }
            Err(e) => {
                let _ = self.events.send(RecorderEvent::Failed {
                    path,
                    why: e.to_string(),
                });
            }
        }
    }

    fn take_commands(&mut self) {
        while let Ok(c) = self.cmds.try_recv() {
            match c {
                RecorderCmd::Start(path, writer) => self.open(path, *writer),
                RecorderCmd::Stop => self.close(),
            }
        }
    }
}

/// A TUI recording's results in its sidecar.
#[derive(serde::Serialize)]
struct RecordingResults {
    samples: u64,
    /// On the wall clock only.
    #[serde(rename = "loop", skip_serializing_if = "Option::is_none")]
    loop_stats: Option<RecordingLoop>,
}

/// The loop's lateness while a TUI recording ran.
#[derive(serde::Serialize)]
struct RecordingLoop {
    /// Ticks that started more than half a period late while this log recorded.
    overruns: u64,
    /// The whole session's, up to the end of this log.
    session_overruns: u64,
    session_worst_late_ms: f64,
}

/// Finish a log (every row written) and write its sidecar: the rows, and on the wall
/// clock the loop's overruns while it recorded and the session's worst lateness so far.
fn close_log(log: ActiveLog, context: &LogContext) -> RecorderEvent {
    let ActiveLog {
        path,
        sink,
        overruns_at_start,
    } = log;
    let (writer, result) = sink.finish();
    let rows = writer.as_ref().map_or(0, DatalogWriter::rows);
    let realtime = context.clock == Clock::Real;
    let mut side = Sidecar::new(
        ExperimentKind::Tui.as_str(),
        context.backend.clone(),
        context.period_ms,
        realtime,
    );
    let h = &context.health;
    side.results = serde_json::json!(RecordingResults {
        samples: rows,
        loop_stats: realtime.then(|| RecordingLoop {
            overruns: h.overruns().saturating_sub(overruns_at_start),
            session_overruns: h.overruns(),
            session_worst_late_ms: h.worst_late_ms(),
        }),
    });
    let side_result = datalog::write_sidecar(&datalog::sidecar_path(&path), &side);
    match result.and(side_result) {
        Ok(()) => RecorderEvent::Stopped { path, rows },
        Err(e) => RecorderEvent::Failed {
            path,
            why: e.to_string(),
        },
    }
}

impl SampleSink for Recorder {
    fn push(&mut self, sample: &Sample) -> Result<(), DatalogError> {
        self.take_commands();
        if let Some(log) = &mut self.active
            && let Err(e) = log.sink.push(sample)
        {
            // A failing disk stops the recording, never the motor loop.
            let _ = self.events.send(RecorderEvent::Failed {
                path: log.path.clone(),
                why: e.to_string(),
            });
            self.active = None;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), DatalogError> {
        // The end of the run (q, or a brick error): close any open log here and now, so
        // that nothing is lost when the program exits right after. A recording asked
        // for after the last tick is closed too (no rows), so that every log started
        // is also reported stopped.
        while let Ok(c) = self.cmds.try_recv() {
            self.close_now();
            if let RecorderCmd::Start(path, writer) = c {
                self.open(path, *writer);
            }
        }
        self.close_now();
        Ok(())
    }
}

/// How to start a session.
pub struct SessionConfig {
    pub port: Port,
    pub period_s: f64,
    pub gains: PidGains,
    pub logs_dir: PathBuf,
    pub clock: Clock,
}

struct VirtualDriver {
    backend: Box<dyn Backend>,
    lab: Box<Lab>,
    stepper: Stepper,
    channel: ChannelSink,
    recorder: Recorder,
    controls: Receiver<Control>,
}

enum Driver {
    Live(Option<EngineHandle>),
    Virtual(Box<VirtualDriver>),
}

/// Why a session could not start or ended badly.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    Datalog(#[from] DatalogError),
    #[error("cannot start the engine thread: {0}")]
    Thread(std::io::Error),
    #[error("the engine thread panicked; the motors may still run: switch the brick off")]
    EnginePanicked,
}

/// The running parts of a TUI session, seen from the UI.
pub struct Session {
    pub lab: Sender<LabCommand>,
    pub events: Receiver<LabEvent>,
    pub samples: Receiver<Sample>,
    pub controls: Sender<Control>,
    recorder: Sender<RecorderCmd>,
    pub recorder_events: Receiver<RecorderEvent>,
    pub info: BackendInfo,
    pub logs_dir: PathBuf,
    pub period_s: f64,
    /// The engine's live overruns and lateness (the `EngineConfig`'s).
    health: Arc<LoopHealth>,
    driver: Driver,
}

impl Session {
    /// Start a session on `backend`.
    pub fn start(backend: Box<dyn Backend>, cfg: SessionConfig) -> Result<Session, SessionError> {
        let (lab_tx, lab_rx) = mpsc::channel();
        let (ev_tx, ev_rx) = mpsc::channel();
        let (s_tx, s_rx) = mpsc::sync_channel(8192);
        let (rec_tx, rec_rx) = mpsc::channel();
        let (recev_tx, recev_rx) = mpsc::channel();
        let info = backend.info();
        let lab = Lab::new(cfg.port, cfg.period_s, cfg.gains, lab_rx, ev_tx)?;
        let health = Arc::new(LoopHealth::default());
        let recorder = Recorder {
            cmds: rec_rx,
            events: recev_tx,
            active: None,
            context: LogContext {
                backend: info.name.clone(),
                period_ms: cfg.period_s * 1e3,
                clock: cfg.clock,
                health: Arc::clone(&health),
            },
        };
        let channel = ChannelSink::new(s_tx);
        let (controls, driver) = match cfg.clock {
            Clock::Real => {
                let mut config =
                    EngineConfig::new(cfg.period_s, engine::MAX_DURATION_S, Clock::Real);
                config.health = Arc::clone(&health);
                let handle = engine::spawn(
                    backend,
                    Box::new(lab),
                    config,
                    vec![Box::new(channel), Box::new(recorder)],
                )
                .map_err(SessionError::Thread)?;
                (handle.controls.clone(), Driver::Live(Some(handle)))
            }
            Clock::Virtual => {
                let mut backend = backend;
                // Virtual time is never late: the health stays at zero.
                let stepper = Stepper::new(backend.as_mut(), &lab, cfg.period_s, Clock::Virtual)?
                    .with_health(Arc::clone(&health));
                let (c_tx, c_rx) = mpsc::channel();
                (
                    c_tx,
                    Driver::Virtual(Box::new(VirtualDriver {
                        backend,
                        lab: Box::new(lab),
                        stepper,
                        channel,
                        recorder,
                        controls: c_rx,
                    })),
                )
            }
        };
        Ok(Session {
            lab: lab_tx,
            events: ev_rx,
            samples: s_rx,
            controls,
            recorder: rec_tx,
            recorder_events: recev_rx,
            info,
            logs_dir: cfg.logs_dir,
            period_s: cfg.period_s,
            health,
            driver,
        })
    }

    /// A session with no brick and no engine behind it (between a brick error and a
    /// reconnect, or after a reconnect failed): [`engine_ended`](Session::engine_ended)
    /// is true, nothing records, nothing is driven.
    pub fn detached(period_s: f64, logs_dir: PathBuf) -> Session {
        let (lab, _) = mpsc::channel();
        let (_, events) = mpsc::channel();
        let (_, samples) = mpsc::sync_channel(1);
        let (controls, _) = mpsc::channel();
        let (recorder, _) = mpsc::channel();
        let (_, recorder_events) = mpsc::channel();
        Session {
            lab,
            events,
            samples,
            controls,
            recorder,
            recorder_events,
            info: BackendInfo {
                name: "no brick".to_string(),
                profile: None,
                simulated: false,
            },
            logs_dir,
            period_s,
            health: Arc::new(LoopHealth::default()),
            driver: Driver::Live(None),
        }
    }

    /// The loop's overruns and worst lateness, live (zero in virtual time).
    pub fn health(&self) -> &LoopHealth {
        &self.health
    }

    /// Virtual time: run the engine for `seconds` more. Live: time passes by itself.
    pub fn advance(&mut self, seconds: f64) -> Result<(), SessionError> {
        if let Driver::Virtual(v) = &mut self.driver {
            let VirtualDriver {
                backend,
                lab,
                stepper,
                channel,
                recorder,
                controls,
            } = v.as_mut();
            let until = stepper.next_t_s() + seconds - 1e-9;
            while stepper.next_t_s() <= until {
                let mut sinks: [&mut dyn SampleSink; 2] = [channel, recorder];
                if stepper.tick(backend.as_mut(), lab.as_mut(), &mut sinks, controls)?
                    == TickOutcome::Stopped
                {
                    break;
                }
            }
        }
        Ok(())
    }

    /// Whether the engine has stopped (live: its thread ended, e.g. on a brick error).
    pub fn engine_ended(&self) -> bool {
        match &self.driver {
            Driver::Live(h) => h.as_ref().is_none_or(EngineHandle::is_finished),
            Driver::Virtual(_) => false,
        }
    }

    /// The error the engine ended on (live sessions), e.g. a link that dropped.
    pub fn failure(&self) -> Option<String> {
        match &self.driver {
            Driver::Live(Some(h)) => h.error(),
            _ => None,
        }
    }

    /// Start recording to a new timestamped datalog in the logs folder.
    pub fn start_recording(&self) -> Result<PathBuf, DatalogError> {
        if self.engine_ended() {
            return Err(DatalogError::Io {
                path: self.logs_dir.clone(),
                source: std::io::Error::other("no brick: R reconnects first"),
            });
        }
        let (path, mut writer) =
            datalog::create_timestamped(&self.logs_dir, ExperimentKind::Tui.as_str())?;
        // On a brick every row is handed to the OS as it is made (a SIGKILL loses at
        // most the tick in progress).
        writer.set_flush_every_row(!self.info.simulated);
        let _ = self
            .recorder
            .send(RecorderCmd::Start(path.clone(), Box::new(writer)));
        Ok(path)
    }

    /// Stop recording (the log is closed and its sidecar written).
    pub fn stop_recording(&self) {
        let _ = self.recorder.send(RecorderCmd::Stop);
    }

    /// End the session: the engine stops the motors and closes the logs. Returns the
    /// whole session's loop statistics (live sessions).
    pub fn shutdown(mut self) -> Result<Option<engine::LoopStats>, SessionError> {
        let _ = self.controls.send(Control::Stop);
        match &mut self.driver {
            Driver::Live(h) => {
                if let Some(h) = h.take() {
                    h.stop.store(true, std::sync::atomic::Ordering::Relaxed);
                    let run = h.join().ok_or(SessionError::EnginePanicked)?;
                    // A run that ended on a brick error already stopped the motors.
                    return Ok(Some(run.result?.loop_stats));
                }
            }
            Driver::Virtual(v) => {
                v.recorder.flush()?;
                v.backend
                    .stop_all()
                    .map_err(|source| EngineError::Backend { t_s: 0.0, source })?;
            }
        }
        Ok(None)
    }
}
