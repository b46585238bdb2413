//! A TUI session's running parts, beside the engine and below any UI: the brick, the
//! [`Lab`] experiment ([`lab`]), the engine that ticks them, the channels to the UI, and
//! the datalog [`recorder`] that `w` starts and stops. Nothing here sees a terminal.
//! Live, the engine runs on its own thread against the wall clock; in tests it is
//! stepped in virtual time ([`Session::advance`]) so that screens are deterministic.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, Sender};

pub mod findings;
pub mod lab;
pub mod recorder;

use crate::backend::{Backend, BackendInfo, Port};
use crate::control::pid::PidGains;
use crate::datalog::{self, DatalogError, Sample};
use crate::engine::{
    self, ChannelSink, Clock, Control, EngineConfig, EngineError, EngineHandle, LoopHealth,
    SampleSink, Stepper, TickOutcome,
};
use crate::experiment::{ExperimentError, ExperimentKind};
use lab::{Lab, LabCommand, LabEvent};
pub use recorder::{Recorder, RecorderCmd, RecorderEvent};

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
        let recorder = Recorder::new(
            rec_rx,
            recev_tx,
            info.clone(),
            cfg.period_s * 1e3,
            cfg.clock,
            Arc::clone(&health),
        );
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
                firmware: None,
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

    /// What the screen found while it records: kept for the recording's sidecar (nothing
    /// when nothing records).
    pub fn note(&self, found: findings::Found) {
        let _ = self.recorder.send(RecorderCmd::Found(Box::new(found)));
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
