//! A TUI session's running parts: the simulated brick, the [`Lab`] experiment, the engine
//! that ticks them, the channels to the UI, and the datalog recorder that `w` starts and
//! stops. Live, the engine runs on its own thread against the wall clock; in tests it is
//! stepped in virtual time ([`Session::advance`]) so that screens are deterministic.

use std::fs::File;
use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, Sender};

use super::lab::{Lab, LabCommand, LabEvent};
use crate::backend::{Backend, BackendInfo, Port};
use crate::control::pid::PidGains;
use crate::datalog::{self, DatalogError, DatalogWriter, Sample, Sidecar};
use crate::engine::{
    self, ChannelSink, Clock, Control, EngineConfig, EngineError, EngineHandle, SampleSink, Step,
    Stepper, ThreadedSink,
};
use crate::experiment::ExperimentError;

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

/// A sink whose datalog is started and stopped live. Rows go to a [`ThreadedSink`], so
/// the disk never delays the loop; closing a log happens on a thread of its own too.
pub struct Recorder {
    cmds: Receiver<RecorderCmd>,
    events: Sender<RecorderEvent>,
    active: Option<(PathBuf, ThreadedSink<DatalogWriter<File>>)>,
    period_ms: f64,
    backend: String,
}

impl Recorder {
    fn close(&mut self) {
        if let Some((path, sink)) = self.active.take() {
            let events = self.events.clone();
            let (backend, period_ms) = (self.backend.clone(), self.period_ms);
            // Joining the writer thread waits for the disk: not on the loop's thread.
            std::thread::spawn(move || {
                let _ = events.send(close_log(path, sink, backend, period_ms));
            });
        }
    }
}

/// Finish a log (every row written) and write its sidecar.
fn close_log(
    path: PathBuf,
    sink: ThreadedSink<DatalogWriter<File>>,
    backend: String,
    period_ms: f64,
) -> RecorderEvent {
    let (writer, result) = sink.finish();
    let rows = writer.as_ref().map_or(0, DatalogWriter::rows);
    let mut side = Sidecar::new("tui", backend, period_ms, true);
    side.results = serde_json::json!({ "samples": rows });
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
        while let Ok(c) = self.cmds.try_recv() {
            match c {
                RecorderCmd::Start(path, writer) => {
                    self.close();
                    match ThreadedSink::spawn(*writer) {
                        Ok(sink) => {
                            let _ = self.events.send(RecorderEvent::Started(path.clone()));
                            self.active = Some((path, sink));
                        }
                        Err(e) => {
                            let _ = self.events.send(RecorderEvent::Failed {
                                path,
                                why: e.to_string(),
                            });
                        }
                    }
                }
                RecorderCmd::Stop => self.close(),
            }
        }
        if let Some((path, sink)) = &mut self.active
            && let Err(e) = sink.push(sample)
        {
            // A failing disk stops the recording, never the motor loop.
            let _ = self.events.send(RecorderEvent::Failed {
                path: path.clone(),
                why: e.to_string(),
            });
            self.active = None;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), DatalogError> {
        // The end of the run: close any open log here and now, so that nothing is lost
        // when the program exits right after.
        if let Some((path, sink)) = self.active.take() {
            let e = close_log(path, sink, self.backend.clone(), self.period_ms);
            let _ = self.events.send(e);
        }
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
        let recorder = Recorder {
            cmds: rec_rx,
            events: recev_tx,
            active: None,
            period_ms: cfg.period_s * 1e3,
            backend: info.name.clone(),
        };
        let channel = ChannelSink::new(s_tx);
        let (controls, driver) = match cfg.clock {
            Clock::Real => {
                let config = EngineConfig::new(cfg.period_s, engine::MAX_DURATION_S, Clock::Real);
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
                let stepper = Stepper::new(backend.as_mut(), &lab, cfg.period_s, Clock::Virtual)?;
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
            driver,
        })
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
                    == Step::Stopped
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
                source: std::io::Error::other("the engine has stopped: reconnect (R) first"),
            });
        }
        let (path, writer) = datalog::create_timestamped(&self.logs_dir, "tui")?;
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
