//! The recorder: the session's datalog, started and stopped live (`w`), on the engine's
//! thread as one of its sinks. Rows go to a [`ThreadedSink`], so the disk never delays
//! the loop; a log and its sidecar are closed on a thread of their own.

use std::fs::File;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender};

use crate::datalog::{self, DatalogError, DatalogWriter, Sample, Sidecar};
use crate::engine::{Clock, LoopHealth, SampleSink, ThreadedSink};
use crate::experiment::ExperimentKind;
use crate::experiment::ProcedureRecord;
use crate::session::findings::{self, Found};

/// Start or stop recording.
pub enum RecorderCmd {
    Start(PathBuf, Box<DatalogWriter<File>>),
    /// What the screen found: the recording's sidecar keeps it.
    Found(Box<Found>),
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
    /// The session time of the first row: the log's `t_s` counts from it.
    t0_s: Option<f64>,
    /// The ports its rows are of, in order.
    ports: Vec<crate::backend::Port>,
    /// The first row: the battery and the gains when the recording started.
    first: Option<Sample>,
    /// The session time of the latest row.
    last_s: f64,
    /// What the screen found while it recorded, each procedure's latest.
    found: Vec<Found>,
    /// When the wheel was held, session time (from, to), s; the last may still be on.
    holds_s: Vec<(f64, f64)>,
    held: bool,
}

impl ActiveLog {
    /// Keep a finding; a later one of the same step or regulation replaces it.
    fn keep(&mut self, f: Found) {
        self.found
            .retain(|old| !(f.same_step(old) || f.same_regulation(old)));
        self.found.push(f);
    }

    /// Follow the wheel's hold in sample `s`.
    fn track_hold(&mut self, s: &Sample) {
        match (s.hold, self.held) {
            (true, false) => self.holds_s.push((s.t_s, s.t_s)),
            (true, true) => {
                if let Some(h) = self.holds_s.last_mut() {
                    h.1 = s.t_s;
                }
            }
            _ => {}
        }
        self.held = s.hold;
    }
}

/// What a log's sidecar says about the session it came from.
#[derive(Clone)]
struct LogContext {
    backend: crate::backend::BackendInfo,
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
    /// A recorder taking its commands from `cmds` and saying what it did on `events`,
    /// for a session on `backend` at `period_ms` on `clock`, whose loop's health is
    /// `health` (a log's sidecar counts the overruns of its recording).
    pub fn new(
        cmds: Receiver<RecorderCmd>,
        events: Sender<RecorderEvent>,
        backend: crate::backend::BackendInfo,
        period_ms: f64,
        clock: Clock,
        health: Arc<LoopHealth>,
    ) -> Recorder {
        Recorder {
            cmds,
            events,
            active: None,
            context: LogContext {
                backend,
                period_ms,
                clock,
                health,
            },
        }
    }

    fn close(&mut self) {
        if let Some(log) = self.active.take() {
            let events = self.events.clone();
            let context = self.context.clone();
            // Joining the writer thread waits for the disk: not on the loop's thread.
            std::thread::spawn(move || {
                crate::loop_core::keep_off();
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
                    t0_s: None,
                    ports: Vec::new(),
                    first: None,
                    last_s: 0.0,
                    found: Vec::new(),
                    holds_s: Vec::new(),
                    held: false,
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

    fn keep(&mut self, f: Found) {
        if let Some(log) = &mut self.active {
            log.keep(f);
        }
    }

    fn take_commands(&mut self) {
        while let Ok(c) = self.cmds.try_recv() {
            match c {
                RecorderCmd::Start(path, writer) => self.open(path, *writer),
                RecorderCmd::Found(f) => self.keep(*f),
                RecorderCmd::Stop => self.close(),
            }
        }
    }
}

/// A TUI recording's parameters in its sidecar: what a headless run's say of the same
/// things.
#[derive(serde::Serialize)]
struct RecordingParams {
    /// The session time of the log's first row, s: the log's `t_s` counts from it.
    session_t0_s: f64,
    /// The battery when the recording started, V (each row has its own).
    battery_v: Option<f64>,
    /// The gains when the recording started; each row's kp, ki, kd columns have the
    /// gains in force at that tick.
    gains_at_start: Option<[Option<f64>; 3]>,
}

/// A TUI recording's results in its sidecar.
#[derive(serde::Serialize)]
struct RecordingResults {
    samples: u64,
    /// The procedures it spans, with what each found (the report places them in their
    /// labs); none when the screen found nothing while it recorded.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    procedures: Vec<ProcedureRecord>,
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
        t0_s,
        ports,
        first,
        last_s,
        found,
        holds_s,
        held: _,
    } = log;
    let (writer, result) = sink.finish();
    let rows = writer.as_ref().map_or(0, DatalogWriter::rows);
    let realtime = context.clock == Clock::Real;
    let mut side = Sidecar::new(
        ExperimentKind::Tui.as_str(),
        context.backend.name.clone(),
        context.period_ms,
        realtime,
    );
    side.profile = context.backend.profile.clone();
    side.firmware = context.backend.firmware.clone();
    // The TUI's simulator runs with the default seed.
    side.seed = context
        .backend
        .simulated
        .then(|| crate::backend::sim::SimConfig::default().seed);
    side.ports = ports;
    side.params = serde_json::json!(RecordingParams {
        session_t0_s: t0_s.unwrap_or(0.0),
        battery_v: first.as_ref().map(|s| s.battery_v),
        gains_at_start: first.as_ref().map(|s| [s.kp, s.ki, s.kd]),
    });
    let h = &context.health;
    let log_t0_s = t0_s.unwrap_or(0.0);
    side.results = serde_json::json!(RecordingResults {
        samples: rows,
        procedures: findings::records(&found, log_t0_s, last_s, &holds_s),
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
        let Some(log) = &mut self.active else {
            return Ok(());
        };
        // The log's time counts from its first row (the sidecar keeps the offset).
        let t0 = *log.t0_s.get_or_insert(sample.t_s);
        if !log.ports.contains(&sample.port) {
            log.ports.push(sample.port);
        }
        if log.first.is_none() {
            log.first = Some(sample.clone());
        }
        log.last_s = sample.t_s;
        if log.ports.first() == Some(&sample.port) {
            log.track_hold(sample);
        }
        let row = Sample {
            t_s: ((sample.t_s - t0) * 1e9).round() / 1e9,
            ..sample.clone()
        };
        if let Err(e) = log.sink.push(&row) {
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
            match c {
                RecorderCmd::Found(f) => self.keep(*f),
                RecorderCmd::Start(path, writer) => {
                    self.close_now();
                    self.open(path, *writer);
                }
                RecorderCmd::Stop => self.close_now(),
            }
        }
        self.close_now();
        Ok(())
    }
}
