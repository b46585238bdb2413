//! The fixed-rate loop. The engine owns time: at each tick it brings the backend to the
//! tick's time, reads the experiment's ports, runs the experiment, sets the outputs it
//! asks for, and hands one [`Sample`] per port to every sink (the datalog writer, a
//! channel to a UI). With the [`Clock::Virtual`] clock a run goes as fast as the CPU
//! allows and is deterministic; with [`Clock::Real`] the loop holds its period against
//! the wall clock in the thread that runs it (nothing else runs there, so drawing can
//! never delay it). It keeps timing statistics of the real periods, and stops every motor
//! on every way out of a run: the end, a stop request, and any error.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::backend::{Backend, BackendError, OutputCommand, Port};
use crate::datalog::{DatalogError, DatalogWriter, Sample};
use crate::experiment::{Actuation, Experiment, ExperimentError, Flow, Reading, Tick};
use crate::stats::StreamPercentiles;

/// The default control period of both labs, in seconds (20 ms); defined with the link,
/// which picks it for `--period-ms auto`.
pub use crate::backend::link::DEFAULT_PERIOD_S;

/// The longest run, in seconds (24 h).
pub const MAX_DURATION_S: f64 = 86_400.0;

/// How often a real brick's battery is read, in seconds.
const BATTERY_EVERY_S: f64 = 1.0;

/// Which clock paces the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// Simulated time: tick k is at k·period, as fast as the CPU allows.
    Virtual,
    /// The wall clock: tick k starts at start + k·period.
    Real,
}

/// The signals that end a run (or the TUI) at its next tick, the motors stopped and the
/// datalog flushed: Ctrl-C (SIGINT), SIGTERM, SIGHUP (an SSH session that drops), Ctrl-\
/// (SIGQUIT, whose default would dump core with the motors running) and Ctrl-Z
/// (SIGTSTP, whose default would suspend the process with the motors running: nxtscope
/// stops the motors first, a run ending there with its log saved, then suspends itself,
/// [`suspend_self`]; the TUI resumes with the motors stopped, [`take_suspend_request`]).
pub const STOP_SIGNALS: [i32; 5] = [
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
    signal_hook::consts::SIGQUIT,
    signal_hook::consts::SIGTSTP,
];

/// The last of [`STOP_SIGNALS`] that arrived (0: none), for the exit code and the message.
fn last_stop_signal() -> &'static Arc<std::sync::atomic::AtomicUsize> {
    static LAST: std::sync::OnceLock<Arc<std::sync::atomic::AtomicUsize>> =
        std::sync::OnceLock::new();
    LAST.get_or_init(|| Arc::new(std::sync::atomic::AtomicUsize::new(0)))
}

/// The stop signal that arrived, if one did (its number).
pub fn stop_signal() -> Option<i32> {
    match last_stop_signal().load(Ordering::Relaxed) {
        0 => None,
        n => i32::try_from(n).ok(),
    }
}

/// A signal's name, for messages: "SIGTERM".
pub fn signal_name(sig: i32) -> String {
    match sig {
        signal_hook::consts::SIGINT => "SIGINT (Ctrl-C)".to_string(),
        signal_hook::consts::SIGTERM => "SIGTERM".to_string(),
        signal_hook::consts::SIGHUP => "SIGHUP (the terminal hung up)".to_string(),
        signal_hook::consts::SIGQUIT => "SIGQUIT (Ctrl-\\)".to_string(),
        signal_hook::consts::SIGTSTP => "SIGTSTP (Ctrl-Z)".to_string(),
        n => format!("signal {n}"),
    }
}

/// A flag that every one of [`STOP_SIGNALS`] sets (and records, [`stop_signal`]): a run
/// given it as its [`EngineConfig::stop`] ends at the next tick, and the engine then stops
/// the motors and flushes the datalog.
pub fn stop_on_signals() -> std::io::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in STOP_SIGNALS {
        signal_hook::flag::register(sig, Arc::clone(&flag))?;
        signal_hook::flag::register_usize(
            sig,
            Arc::clone(last_stop_signal()),
            usize::try_from(sig).unwrap_or(0),
        )?;
    }
    Ok(flag)
}

/// Whether any thread of the process has panicked (set by [`note_panic`]).
static PANICKED: AtomicBool = AtomicBool::new(false);

/// The first panic of the process: "thread 'NAME': MESSAGE".
fn first_panic() -> &'static Mutex<Option<String>> {
    static FIRST: std::sync::OnceLock<Mutex<Option<String>>> = std::sync::OnceLock::new();
    FIRST.get_or_init(|| Mutex::new(None))
}

/// Record a panic on thread `thread` (the binary's panic hook calls this): every run, on
/// whatever thread, ends at its next tick with the motors stopped
/// ([`EngineError::Panicked`]), and the TUI leaves and says why. The first is kept.
pub fn note_panic(thread: &str, message: &str) {
    let mut first = first_panic().lock().unwrap_or_else(PoisonError::into_inner);
    if first.is_none() {
        *first = Some(format!("thread '{thread}': {message}"));
    }
    PANICKED.store(true, Ordering::Relaxed);
}

/// The first panic of the process, if one was recorded ([`note_panic`]).
pub fn panic_elsewhere() -> Option<String> {
    if !PANICKED.load(Ordering::Relaxed) {
        return None;
    }
    first_panic()
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .clone()
}

/// Whether the stop signal that set `flag` was SIGTSTP (Ctrl-Z, or `kill -TSTP`), which
/// asks to stop the motors and then suspend rather than to quit. Clears the flag and the
/// signal when it was, so that the next stop signal is seen afresh.
pub fn take_suspend_request(flag: &AtomicBool) -> bool {
    if flag.load(Ordering::Relaxed) && stop_signal() == Some(signal_hook::consts::SIGTSTP) {
        last_stop_signal().store(0, Ordering::Relaxed);
        flag.store(false, Ordering::Relaxed);
        return true;
    }
    false
}

/// Suspend the process as SIGTSTP's default action would (with SIGSTOP, so that the
/// shell's job control sees the job stopped), once the motors are stopped; returns when
/// the process is continued (`fg`, `bg`, SIGCONT).
pub fn suspend_self() -> std::io::Result<()> {
    nix::sys::signal::raise(nix::sys::signal::Signal::SIGSTOP).map_err(std::io::Error::from)
}

/// Keep the signals that would kill the process in the middle of a write from doing so:
/// SIGXFSZ (a file-size limit reached: the write then fails with EFBIG, and the run ends
/// through its datalog error, its motors stopped) and SIGPIPE (a closed pipe: the write
/// fails with EPIPE). The binary calls this first thing.
pub fn survive_write_signals() -> std::io::Result<()> {
    for sig in [signal_hook::consts::SIGXFSZ, signal_hook::consts::SIGPIPE] {
        // A handler that does nothing replaces the default action (terminate).
        signal_hook::flag::register(sig, Arc::new(AtomicBool::new(false)))?;
    }
    Ok(())
}

/// The loop's health while it runs, shared with whoever watches it (the TUI's header):
/// how many ticks were late and by how much at worst. Written by the loop's thread only.
#[derive(Debug, Default)]
pub struct LoopHealth {
    overruns: AtomicU64,
    worst_late_us: AtomicU64,
}

impl LoopHealth {
    /// Ticks that started more than half a period after their scheduled time.
    pub fn overruns(&self) -> u64 {
        self.overruns.load(Ordering::Relaxed)
    }

    /// The latest start of any tick after its scheduled time, in ms.
    pub fn worst_late_ms(&self) -> f64 {
        self.worst_late_us.load(Ordering::Relaxed) as f64 / 1e3
    }

    fn record(&self, late_s: f64, period_s: f64) {
        if late_s > period_s / 2.0 {
            self.overruns.fetch_add(1, Ordering::Relaxed);
        }
        self.worst_late_us
            .fetch_max((late_s.max(0.0) * 1e6) as u64, Ordering::Relaxed);
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct EngineConfig {
    /// The control period, in seconds.
    pub period_s: f64,
    /// How long to run, in seconds; the last tick is at `duration_s`.
    pub duration_s: f64,
    pub clock: Clock,
    /// Set from anywhere (a signal handler, a UI) to end the run at the next tick.
    pub stop: Arc<AtomicBool>,
    /// Overruns and lateness, readable while the run goes (real clock only).
    pub health: Arc<LoopHealth>,
}

impl EngineConfig {
    /// A virtual-time run at `period_s` for `duration_s`.
    pub fn new(period_s: f64, duration_s: f64, clock: Clock) -> EngineConfig {
        EngineConfig {
            period_s,
            duration_s,
            clock,
            stop: Arc::new(AtomicBool::new(false)),
            health: Arc::new(LoopHealth::default()),
        }
    }
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error("the control period must be a positive number of seconds, not {0}")]
    BadPeriod(f64),
    #[error("the duration must be a positive number of seconds, not {0}")]
    BadDuration(f64),
    #[error("a run of {0} s is longer than the {MAX_DURATION_S} s (24 h) nxtscope records")]
    TooLong(f64),
    #[error("the control period {period_s} s is longer than the run ({duration_s} s)")]
    PeriodLongerThanRun { period_s: f64, duration_s: f64 },
    #[error("brick error at t = {t_s:.3} s: {source}")]
    Backend {
        t_s: f64,
        #[source]
        source: BackendError,
    },
    #[error("experiment error at t = {t_s:.3} s: {source}")]
    Experiment {
        t_s: f64,
        #[source]
        source: ExperimentError,
    },
    #[error("datalog error at t = {t_s:.3} s: {source}")]
    Datalog {
        t_s: f64,
        #[source]
        source: DatalogError,
    },
    #[error(
        "the run ended at t = {t_s:.3} s, but stopping the motors failed ({source}): they may still run"
    )]
    StopUnconfirmed {
        t_s: f64,
        #[source]
        source: BackendError,
    },
    #[error("{first}; stopping the motors failed too ({stop}): they may still run")]
    StopFailed {
        first: Box<EngineError>,
        stop: BackendError,
    },
    #[error("the experiment drives port {0}, which it did not declare")]
    UndeclaredPort(Port),
    #[error("a panic on {what}: the run ended at t = {t_s:.3} s")]
    Panicked { t_s: f64, what: String },
}

/// Where samples go. Sinks must not block the loop.
pub trait SampleSink {
    fn push(&mut self, sample: &Sample) -> Result<(), DatalogError>;
    fn flush(&mut self) -> Result<(), DatalogError> {
        Ok(())
    }
}

impl<W: std::io::Write> SampleSink for DatalogWriter<W> {
    fn push(&mut self, sample: &Sample) -> Result<(), DatalogError> {
        self.write(sample)
    }
    fn flush(&mut self) -> Result<(), DatalogError> {
        DatalogWriter::flush(self)
    }
}

/// Keeps every sample in memory (tests and benchmarks; a run keeps a
/// [`DecimatingSink`]).
#[derive(Debug, Default, Clone)]
pub struct MemorySink(pub Vec<Sample>);

impl SampleSink for MemorySink {
    fn push(&mut self, sample: &Sample) -> Result<(), DatalogError> {
        self.0.push(sample.clone());
        Ok(())
    }
}

/// Keeps at most `max_rows` samples of a run of any length, for a figure: every tick's
/// rows while they fit, then every second tick's, then every fourth's, and so on (the
/// stride doubles and the rows kept are thinned to it each time the limit is reached),
/// so that the samples kept always cover the whole run evenly, all ports of a tick kept
/// or none.
#[derive(Debug, Clone)]
pub struct DecimatingSink {
    max_rows: usize,
    /// Keep the ticks whose index is a multiple of this.
    stride: u64,
    /// The index of the tick of the latest sample, and its time.
    tick: Option<(u64, f64)>,
    rows: Vec<(u64, Sample)>,
}

impl DecimatingSink {
    /// Keep at most `max_rows` rows (at least one tick's).
    pub fn new(max_rows: usize) -> DecimatingSink {
        DecimatingSink {
            max_rows: max_rows.max(2),
            stride: 1,
            tick: None,
            rows: Vec::new(),
        }
    }

    /// The stride the samples were kept at: 1 = every tick.
    pub fn stride(&self) -> u64 {
        self.stride
    }

    /// The samples kept, in order.
    pub fn samples(&self) -> Vec<Sample> {
        self.rows.iter().map(|(_, s)| s.clone()).collect()
    }
}

impl SampleSink for DecimatingSink {
    fn push(&mut self, sample: &Sample) -> Result<(), DatalogError> {
        // The rows of one tick share its time.
        let k = match self.tick {
            Some((k, t)) if t == sample.t_s => k,
            Some((k, _)) => k + 1,
            None => 0,
        };
        self.tick = Some((k, sample.t_s));
        if k % self.stride != 0 {
            return Ok(());
        }
        if self.rows.len() >= self.max_rows && self.rows.last().is_some_and(|(last, _)| *last != k)
        {
            self.stride *= 2;
            let stride = self.stride;
            self.rows.retain(|(k, _)| k % stride == 0);
            if k % stride != 0 {
                return Ok(());
            }
        }
        self.rows.push((k, sample.clone()));
        Ok(())
    }
}

/// Sends samples to a UI over a bounded channel; when the UI lags, samples are dropped
/// (and counted) rather than the loop waiting.
#[derive(Debug)]
pub struct ChannelSink {
    tx: SyncSender<Sample>,
    /// Samples dropped because the channel was full.
    pub dropped: u64,
}

impl ChannelSink {
    pub fn new(tx: SyncSender<Sample>) -> ChannelSink {
        ChannelSink { tx, dropped: 0 }
    }
}

impl SampleSink for ChannelSink {
    fn push(&mut self, sample: &Sample) -> Result<(), DatalogError> {
        match self.tx.try_send(sample.clone()) {
            Ok(()) | Err(TrySendError::Disconnected(_)) => {}
            Err(TrySendError::Full(_)) => self.dropped += 1,
        }
        Ok(())
    }
}

/// Runs another sink (typically the datalog writer) on a thread of its own, fed by an
/// unbounded channel, so that a slow disk never delays the loop: on this kind of machine
/// a flush of the CSV buffer has been seen to take 2.7 ms, most of a tick's slack. An
/// error of the inner sink is reported at the next [`push`](SampleSink::push) or
/// [`flush`](SampleSink::flush), and by [`finish`](ThreadedSink::finish).
pub struct ThreadedSink<S: SampleSink + Send + 'static> {
    tx: Option<SyncSender<SinkMsg>>,
    /// Boxes the worker has written out, sent back to be filled again: the loop's thread
    /// allocates no box per sample once a few have gone round.
    spare: Receiver<Box<Sample>>,
    worker: Option<JoinHandle<S>>,
    error: std::sync::Arc<Mutex<Option<DatalogError>>>,
}

/// The written boxes a [`ThreadedSink`]'s worker keeps for the loop at most (more than
/// the worker is ever behind in a steady run; the rest are freed).
const SPARE_BOXES: usize = 64;

enum SinkMsg {
    Sample(Box<Sample>),
    Flush,
}

/// The samples a [`ThreadedSink`] queues for its worker at most (about 10 MB): the
/// loop waits for the disk only past this, and a run's memory is bounded by it.
pub const SINK_QUEUE_SAMPLES: usize = 1 << 16;

/// The error of a sink whose worker thread is gone (it panicked).
fn worker_gone() -> DatalogError {
    DatalogError::Io {
        path: std::path::PathBuf::from("<datalog thread>"),
        source: std::io::Error::other("the datalog thread stopped (it panicked)"),
    }
}

impl<S: SampleSink + Send + 'static> ThreadedSink<S> {
    /// Start the worker thread that owns `inner`.
    pub fn spawn(mut inner: S) -> std::io::Result<ThreadedSink<S>> {
        let (tx, rx) = mpsc::sync_channel::<SinkMsg>(SINK_QUEUE_SAMPLES);
        let (spare_tx, spare) = mpsc::sync_channel::<Box<Sample>>(SPARE_BOXES);
        let error = Arc::new(Mutex::new(None));
        let worker_error = Arc::clone(&error);
        let worker = std::thread::Builder::new()
            .name("nxtscope-log".to_string())
            .spawn(move || {
                // Started from the loop's thread, it would inherit the loop's core.
                crate::loop_core::keep_off();
                let mut failed = false;
                for msg in rx {
                    if failed {
                        continue;
                    }
                    let r = match msg {
                        SinkMsg::Sample(s) => {
                            let r = inner.push(&s);
                            // Full (the loop has spares enough): this one is freed here.
                            let _ = spare_tx.try_send(s);
                            r
                        }
                        SinkMsg::Flush => inner.flush(),
                    };
                    if let Err(e) = r {
                        failed = true;
                        *worker_error.lock().unwrap_or_else(PoisonError::into_inner) = Some(e);
                    }
                }
                // The engine is done: whatever was received is written out.
                if !failed && let Err(e) = inner.flush() {
                    *worker_error.lock().unwrap_or_else(PoisonError::into_inner) = Some(e);
                }
                inner
            })?;
        Ok(ThreadedSink {
            tx: Some(tx),
            spare,
            worker: Some(worker),
            error,
        })
    }

    fn take_error(&self) -> Result<(), DatalogError> {
        match self
            .error
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
        {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Wait until every sample sent so far is handled, and give back the inner sink with
    /// the first error it hit, if any.
    pub fn finish(mut self) -> (Option<S>, Result<(), DatalogError>) {
        drop(self.tx.take());
        let inner = self.worker.take().and_then(|w| w.join().ok());
        let result = if inner.is_none() {
            Err(DatalogError::Io {
                path: std::path::PathBuf::from("<datalog thread>"),
                source: std::io::Error::other("the datalog thread panicked"),
            })
        } else {
            self.take_error()
        };
        (inner, result)
    }
}

impl<S: SampleSink + Send + 'static> SampleSink for ThreadedSink<S> {
    fn push(&mut self, sample: &Sample) -> Result<(), DatalogError> {
        self.take_error()?;
        if let Some(tx) = &self.tx {
            // Waits only when the worker is a whole queue behind (a disk stalled for
            // minutes, or a virtual-time run outpacing it): memory stays bounded.
            let boxed = match self.spare.try_recv() {
                Ok(mut b) => {
                    b.as_mut().clone_from(sample);
                    b
                }
                Err(_) => Box::new(sample.clone()),
            };
            tx.send(SinkMsg::Sample(boxed)).map_err(|_| worker_gone())?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), DatalogError> {
        self.take_error()?;
        if let Some(tx) = &self.tx {
            tx.send(SinkMsg::Flush).map_err(|_| worker_gone())?;
        }
        Ok(())
    }
}

impl<S: SampleSink + Send + 'static> Drop for ThreadedSink<S> {
    fn drop(&mut self) {
        drop(self.tx.take());
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

/// Loop timing: the period median and the spread of |period − nominal|.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopStats {
    pub period_ms_p50: f64,
    pub period_err_ms_p99: f64,
    pub period_err_ms_max: f64,
    /// Whether the loop's thread ran at a real-time priority (real clock only).
    pub realtime_priority: bool,
    /// The CPU core the loop's thread was pinned to, every other thread of the process
    /// kept off it (real clock only; `None` unless `NXTSCOPE_PIN_LOOP=1`, on one core, or
    /// off Linux). See [`crate::loop_core`].
    pub pinned_cpu: Option<usize>,
    /// Ticks that started more than half a period late (real clock only). A tick more
    /// than a whole period late is not made up: the ticks it missed are skipped, so that
    /// the run keeps its duration and every later tick its schedule.
    pub overruns: u64,
    /// The latest start of a tick after its scheduled time, in ms (real clock only).
    pub worst_late_ms: f64,
}

/// Timing statistics of the periods between tick starts, in seconds.
pub fn loop_stats(periods_s: &[f64], nominal_s: f64) -> LoopStats {
    let mut timing = LoopTiming::default();
    for &p in periods_s {
        timing.record(p, nominal_s);
    }
    timing.stats(nominal_s)
}

/// The periods between tick starts as they come, in bounded memory for a run of any
/// length ([`StreamPercentiles`]: nearest rank, to 0.01 %).
#[derive(Debug, Clone, Default)]
pub struct LoopTiming {
    periods: StreamPercentiles,
    errors: StreamPercentiles,
}

impl LoopTiming {
    /// One period, s, of a loop whose nominal period is `nominal_s`.
    pub fn record(&mut self, period_s: f64, nominal_s: f64) {
        self.periods.record_s(period_s);
        self.errors.record_s((period_s - nominal_s).abs());
    }

    /// The median period and the spread of |period − nominal| so far.
    pub fn stats(&self, nominal_s: f64) -> LoopStats {
        LoopStats {
            period_ms_p50: if self.periods.is_empty() {
                nominal_s * 1e3
            } else {
                self.periods.percentile_s(0.5) * 1e3
            },
            period_err_ms_p99: self.errors.percentile_s(0.99) * 1e3,
            period_err_ms_max: self.errors.max_s() * 1e3,
            realtime_priority: false,
            pinned_cpu: None,
            overruns: 0,
            worst_late_ms: 0.0,
        }
    }
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Rows handed to the sinks (one per port per tick).
    pub samples: u64,
    pub ticks: u64,
    pub loop_stats: LoopStats,
    /// The time of the last tick, in seconds.
    pub end_s: f64,
    /// Whether the run ended early on a stop request.
    pub stopped: bool,
    /// The experiment's results.
    pub results: serde_json::Value,
    /// The last reading of each port.
    pub last: Vec<Reading>,
}

/// Per-port bookkeeping between ticks.
#[derive(Debug, Clone)]
struct PortTrack {
    port: Port,
    prev_tacho: Option<i32>,
    sent: Option<OutputCommand>,
    last: Option<Actuation>,
}

/// Ask the OS to run the calling thread (the loop's) at a real-time priority
/// (`SCHED_FIFO`, priority 10), so that the drawing thread and the rest of the machine do
/// not delay its ticks. Allowed for root, with `CAP_SYS_NICE`, or with an `rtprio` limit
/// in `/etc/security/limits.conf`; otherwise the loop runs at normal priority. Returns
/// whether it was granted.
pub fn try_realtime_priority() -> bool {
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param { sched_priority: 10 };
        // SAFETY: pthread_self() is the calling thread's valid handle and `param` is a
        // valid sched_param that outlives the call; the call has no other preconditions.
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) == 0 }
    }
    #[cfg(not(target_os = "linux"))]
    {
        false
    }
}

/// Make the calling thread (the loop's) wake on time: a timer slack of 1 ns (the
/// default 50 µs lets the kernel wake it up to that late, to batch wake-ups); and
/// without a real-time priority (`realtime` false) a short slice of the fair scheduler
/// ([`short_slice`], which needs no permission) and a negative nice value where the OS
/// allows it (root, `CAP_SYS_NICE` or an `RLIMIT_NICE`). Returns whether the nice value
/// was raised.
pub fn steady_thread(realtime: bool) -> bool {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: prctl(PR_SET_TIMERSLACK) takes a plain integer and changes only the
        // calling thread's timer slack.
        unsafe {
            libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
        }
        if realtime {
            return false;
        }
        short_slice();
        // SAFETY: gettid has no preconditions; setpriority on our own thread id
        // changes only its nice value, and fails harmlessly without permission.
        unsafe {
            let tid = libc::gettid();
            libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, LOOP_NICE) == 0
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = realtime;
        false
    }
}

/// Ask the fair scheduler (EEVDF, Linux 6.12 and later) for a short time slice for the
/// calling thread: a thread that runs briefly and asks for a short slice gets an early
/// deadline, so that on waking it preempts what runs instead of waiting for its slice
/// to end. Needs no permission; an older kernel refuses it, harmlessly.
#[cfg(target_os = "linux")]
fn short_slice() {
    /// The kernel's `struct sched_attr` (sched_setattr(2)).
    #[repr(C)]
    struct SchedAttr {
        size: u32,
        sched_policy: u32,
        sched_flags: u64,
        sched_nice: i32,
        sched_priority: u32,
        sched_runtime: u64,
        sched_deadline: u64,
        sched_period: u64,
    }
    // SAFETY: gettid has no preconditions; getpriority reads this thread's nice value
    // (-1 is a value as well as the error: either keeps the nice value near as it was).
    let nice = unsafe { libc::getpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t) };
    // The slice is one of the "params" (SCHED_FLAG_KEEP_PARAMS would skip it): the
    // nice value goes with it, as it was.
    let attr = SchedAttr {
        size: std::mem::size_of::<SchedAttr>() as u32,
        sched_policy: libc::SCHED_OTHER as u32,
        sched_flags: 0,
        sched_nice: nice,
        sched_priority: 0,
        sched_runtime: LOOP_SLICE_NS,
        sched_deadline: 0,
        sched_period: 0,
    };
    // SAFETY: `attr` is a valid sched_attr of the size it says, for the calling thread
    // (pid 0); the call reads it and changes only this thread's scheduling.
    unsafe {
        libc::syscall(libc::SYS_sched_setattr, 0, &attr as *const SchedAttr, 0);
    }
}

/// The fair scheduler's slice the loop's thread asks for, ns: a tick (its spin and its
/// work) in one slice, shorter than the default (1.4 ms on a 2-core machine).
#[cfg(target_os = "linux")]
const LOOP_SLICE_NS: u64 = 300_000;

/// The nice value the loop's thread asks for when it has no real-time priority.
#[cfg(target_os = "linux")]
const LOOP_NICE: libc::c_int = -10;

/// Sleep until `deadline`. On Linux: one `clock_nanosleep` to [`SPIN`] before it, as an
/// absolute time on the monotonic clock `Instant` reads (no drift from the time it
/// takes to compute a relative sleep), then a spin to the deadline that never yields
/// (a thread without a real-time priority that yields loses the CPU to whatever else
/// is runnable).
fn sleep_until(deadline: Instant) {
    #[cfg(target_os = "linux")]
    {
        let now = Instant::now();
        if deadline <= now + SPIN {
            spin_until(deadline);
            return;
        }
        let left = deadline - now - SPIN;
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid timespec to write; CLOCK_MONOTONIC always exists.
        if unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) } != 0 {
            std::thread::sleep(left);
            return;
        }
        let nanos = ts.tv_nsec as u128 + left.subsec_nanos() as u128;
        let target = libc::timespec {
            tv_sec: ts.tv_sec
                + left.as_secs() as libc::time_t
                + (nanos / 1_000_000_000) as libc::time_t,
            tv_nsec: (nanos % 1_000_000_000) as libc::c_long,
        };
        loop {
            // SAFETY: `target` is a valid, normalised timespec; no remainder is asked
            // for (TIMER_ABSTIME).
            let r = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &target,
                    std::ptr::null_mut(),
                )
            };
            if r != libc::EINTR {
                break;
            }
        }
        spin_until(deadline);
    }
    #[cfg(not(target_os = "linux"))]
    {
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
    }
}

/// How much earlier than its deadline the loop's sleep ends, to be spun away: the
/// wake-up's own latency, which a sleep to the deadline itself would add to the tick.
const SPIN: Duration = Duration::from_micros(100);

/// Spin until `deadline` (a few dozen µs at most), never yielding the CPU: a thread
/// without a real-time priority that yields loses it to whatever else is runnable.
fn spin_until(deadline: Instant) {
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// Run `experiment` on `backend` until the duration ends, the experiment is done, or a
/// stop is requested. Every way out, error or not, stops all motors first and flushes
/// the sinks, so a datalog keeps every sample up to the end or the fault.
pub fn run(
    backend: &mut dyn Backend,
    experiment: &mut dyn Experiment,
    config: &EngineConfig,
    sinks: &mut [&mut dyn SampleSink],
) -> Result<RunReport, EngineError> {
    let (_, none) = mpsc::channel();
    run_controlled(backend, experiment, config, sinks, &none)
}

/// [`run`], taking the engine's live [`Control`]s (holding the wheel, stop) from
/// `controls` at the start of each tick without ever waiting on it; what the experiment
/// does (gains, set-points) is its own mailbox's.
pub fn run_controlled(
    backend: &mut dyn Backend,
    experiment: &mut dyn Experiment,
    config: &EngineConfig,
    sinks: &mut [&mut dyn SampleSink],
    controls: &Receiver<Control>,
) -> Result<RunReport, EngineError> {
    // A panic anywhere in the loop (an experiment, a sink, the numerics) must still stop
    // the motors: catch it, stop, then let it go on.
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_inner(backend, experiment, config, sinks, controls)
    }));
    // Motors stop on every way out.
    let stopped = backend.stop_all();
    let result = match result {
        Ok(r) => r,
        Err(panic) => std::panic::resume_unwind(panic),
    };
    let mut flushed = Ok(());
    for s in sinks.iter_mut() {
        if let Err(e) = s.flush() {
            flushed = Err(e);
        }
    }
    let report = match (result, stopped) {
        (Ok(r), Ok(())) => r,
        // The run went well but its final stop did not reach the brick: the motors may
        // still run, and the message must say so.
        (Ok(r), Err(source)) => {
            return Err(EngineError::StopUnconfirmed {
                t_s: r.end_s,
                source,
            });
        }
        // The run failed and so did the stop: say so, the motors may still run.
        (Err(first), Err(stop)) => {
            return Err(EngineError::StopFailed {
                first: Box::new(first),
                stop,
            });
        }
        (Err(first), Ok(())) => return Err(first),
    };
    flushed.map_err(|source| EngineError::Datalog {
        t_s: report.end_s,
        source,
    })?;
    Ok(report)
}

/// What a UI (or a test) asks of the engine while a run goes. What the experiment should
/// do (gains, set-points, procedures) is the experiment's own mailbox: the TUI's is
/// `session::lab::LabCommand`, so that a gain has one way in.
#[derive(Debug, Clone, PartialEq)]
pub enum Control {
    /// Hold the wheel of a port, or let it go (simulator only).
    Hold { port: Port, held: bool },
    /// End the run at this tick (the motors stop).
    Stop,
}

/// A run on its own thread: the loop keeps its period whatever the caller does.
pub struct EngineHandle {
    /// Send live changes; the engine takes them at the start of each tick.
    pub controls: mpsc::Sender<Control>,
    /// Set to end the run at the next tick (also what `Control::Stop` does).
    pub stop: Arc<AtomicBool>,
    join: JoinHandle<EngineRun>,
    error: Arc<Mutex<Option<String>>>,
}

/// What a finished engine thread gives back.
pub struct EngineRun {
    pub backend: Box<dyn Backend>,
    pub experiment: Box<dyn Experiment>,
    pub sinks: Vec<Box<dyn SampleSink + Send>>,
    pub result: Result<RunReport, EngineError>,
}

impl EngineHandle {
    /// Whether the run has ended.
    pub fn is_finished(&self) -> bool {
        self.join.is_finished()
    }

    /// The error the run ended on, if it ended on one (without waiting for it).
    pub fn error(&self) -> Option<String> {
        self.error
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Wait for the run to end. `None` if the engine thread panicked (the backend it
    /// owned is then gone; its drop stops nothing, so callers of real bricks stop them).
    pub fn join(self) -> Option<EngineRun> {
        self.join.join().ok()
    }
}

/// Start a run on a dedicated thread ("nxtscope-engine").
pub fn spawn(
    mut backend: Box<dyn Backend>,
    mut experiment: Box<dyn Experiment>,
    config: EngineConfig,
    mut sinks: Vec<Box<dyn SampleSink + Send>>,
) -> std::io::Result<EngineHandle> {
    let (tx, rx) = mpsc::channel();
    let stop = Arc::clone(&config.stop);
    let error = Arc::new(Mutex::new(None));
    let error_slot = Arc::clone(&error);
    if config.clock == Clock::Real {
        // The loop's thread takes a core of its own (`Stepper::new`); the caller (the
        // screen's thread) and the threads it starts keep off it.
        crate::loop_core::keep_off();
    }
    let join = std::thread::Builder::new()
        .name("nxtscope-engine".to_string())
        .spawn(move || {
            let result = {
                let mut refs: Vec<&mut dyn SampleSink> = sinks
                    .iter_mut()
                    .map(|s| s.as_mut() as &mut dyn SampleSink)
                    .collect();
                run_controlled(
                    backend.as_mut(),
                    experiment.as_mut(),
                    &config,
                    &mut refs,
                    &rx,
                )
            };
            if let Err(e) = &result {
                *error_slot.lock().unwrap_or_else(PoisonError::into_inner) = Some(e.to_string());
            }
            EngineRun {
                backend,
                experiment,
                sinks,
                result,
            }
        })?;
    Ok(EngineHandle {
        controls: tx,
        stop,
        join,
        error,
    })
}

/// A run's length: positive, finite and at most [`MAX_DURATION_S`]. The CLI checks it
/// before it opens the brick or makes a file; the engine checks it again.
pub fn check_duration(duration_s: f64) -> Result<(), EngineError> {
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(EngineError::BadDuration(duration_s));
    }
    if duration_s > MAX_DURATION_S {
        return Err(EngineError::TooLong(duration_s));
    }
    Ok(())
}

fn run_inner(
    backend: &mut dyn Backend,
    experiment: &mut dyn Experiment,
    config: &EngineConfig,
    sinks: &mut [&mut dyn SampleSink],
    controls: &Receiver<Control>,
) -> Result<RunReport, EngineError> {
    let period_s = config.period_s;
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(EngineError::BadPeriod(period_s));
    }
    check_duration(config.duration_s)?;
    if period_s > config.duration_s {
        return Err(EngineError::PeriodLongerThanRun {
            period_s,
            duration_s: config.duration_s,
        });
    }
    let n_ticks = (config.duration_s / period_s).round() as u64;
    let mut stepper = Stepper::new(backend, experiment, period_s, config.clock)?
        .with_health(Arc::clone(&config.health));
    let mut stopped = false;
    while !stepper.past(n_ticks) {
        if config.stop.load(Ordering::Relaxed) {
            stopped = true;
            break;
        }
        // A panic on another thread (the datalog's, the keys'): end here, and the
        // motors stop on the way out.
        if let Some(what) = panic_elsewhere() {
            return Err(EngineError::Panicked {
                t_s: stepper.end_s,
                what,
            });
        }
        match stepper.tick(backend, experiment, sinks, controls)? {
            TickOutcome::Continue => {}
            TickOutcome::Done => break,
            TickOutcome::Stopped => {
                stopped = true;
                break;
            }
        }
    }
    Ok(stepper.report(experiment, stopped))
}

/// When a tick runs: its time, the time since the previous tick (measured on the wall
/// clock), and the controller's sampling interval (the scheduled one), all in seconds.
#[derive(Debug, Clone, Copy)]
struct TickTime {
    t_s: f64,
    dt_s: f64,
    sample_period_s: f64,
}

/// What one tick ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickOutcome {
    /// The experiment wants more ticks.
    Continue,
    /// The experiment is done.
    Done,
    /// A [`Control::Stop`] arrived; no tick was run.
    Stopped,
}

/// The loop's state between ticks: what a run needs to go one tick further. [`run`]
/// drives it to the end of the run; the TUI's tests drive it a tick at a time in
/// virtual time, with key presses in between.
pub struct Stepper {
    period_s: f64,
    clock: Clock,
    tracks: Vec<PortTrack>,
    readings: Vec<Reading>,
    /// The ports read each tick and what they said (kept to read without allocating).
    ports: Vec<Port>,
    states: Vec<crate::backend::PortState>,
    actuations: Vec<Actuation>,
    timing: LoopTiming,
    battery_v: f64,
    battery_at_s: f64,
    samples: u64,
    ticks: u64,
    k: u64,
    end_s: f64,
    start: Instant,
    prev_tick: Option<(Instant, f64)>,
    /// The schedule index of the previous tick.
    prev_k: Option<u64>,
    realtime_priority: bool,
    pinned_cpu: Option<usize>,
    health: Arc<LoopHealth>,
}

impl Stepper {
    /// Whether the loop's thread got a real-time priority (see [`try_realtime_priority`]).
    pub fn realtime_priority(&self) -> bool {
        self.realtime_priority
    }

    /// Ready a run: the experiment's ports get their tacho count reset and the battery is
    /// read. The first tick is at t = 0.
    pub fn new(
        backend: &mut dyn Backend,
        experiment: &dyn Experiment,
        period_s: f64,
        clock: Clock,
    ) -> Result<Stepper, EngineError> {
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(EngineError::BadPeriod(period_s));
        }
        let battery_v = backend
            .battery_v()
            .map_err(|source| EngineError::Backend { t_s: 0.0, source })?;
        let mut stepper = Stepper {
            period_s,
            clock,
            tracks: Vec::new(),
            readings: Vec::new(),
            ports: Vec::new(),
            states: Vec::new(),
            actuations: Vec::new(),
            timing: LoopTiming::default(),
            battery_v,
            battery_at_s: 0.0,
            samples: 0,
            ticks: 0,
            k: 0,
            end_s: 0.0,
            start: Instant::now(),
            prev_tick: None,
            prev_k: None,
            realtime_priority: false,
            pinned_cpu: None,
            health: Arc::new(LoopHealth::default()),
        };
        backend.set_command_period(period_s);
        stepper.sync_ports(backend, experiment, 0.0)?;
        if clock == Clock::Real {
            stepper.realtime_priority = try_realtime_priority();
            steady_thread(stepper.realtime_priority);
            stepper.pinned_cpu = crate::loop_core::pin_loop();
        }
        // The schedule starts once the brick is ready: the set-up's round trips (the
        // battery, the tacho resets) must not make the first tick late.
        stepper.start = Instant::now();
        Ok(stepper)
    }

    /// Report overruns and lateness into `health` (shared with a watcher).
    pub fn with_health(mut self, health: Arc<LoopHealth>) -> Stepper {
        self.health = health;
        self
    }

    /// The loop's health so far.
    pub fn health(&self) -> &LoopHealth {
        &self.health
    }

    /// Whether the run's ticks are all done: tick `n_ticks` (the last) has run.
    fn past(&self, n_ticks: u64) -> bool {
        self.k > n_ticks
    }

    /// The time of the next tick, in seconds from the start.
    pub fn next_t_s(&self) -> f64 {
        (self.k as f64 * self.period_s * 1e9).round() / 1e9
    }

    /// The control period, in seconds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Follow the experiment's ports: a port it starts to drive gets a track and its tacho
    /// count reset; one it no longer drives is dropped.
    fn sync_ports(
        &mut self,
        backend: &mut dyn Backend,
        experiment: &dyn Experiment,
        t_s: f64,
    ) -> Result<(), EngineError> {
        let ports = experiment.ports();
        if self.tracks.len() == ports.len()
            && self.tracks.iter().zip(ports).all(|(t, p)| t.port == *p)
        {
            return Ok(());
        }
        let mut tracks = Vec::with_capacity(ports.len());
        for &port in ports {
            match self.tracks.iter().position(|t| t.port == port) {
                Some(i) => tracks.push(self.tracks.swap_remove(i)),
                None => {
                    backend
                        .reset_tacho(port)
                        .map_err(|source| EngineError::Backend { t_s, source })?;
                    tracks.push(PortTrack {
                        port,
                        prev_tacho: None,
                        sent: None,
                        last: None,
                    });
                }
            }
        }
        // A port the experiment no longer drives is left stopped, not running.
        for dropped in std::mem::replace(&mut self.tracks, tracks) {
            if dropped.sent.is_some_and(|c| c != OutputCommand::COAST) {
                backend
                    .set_output(dropped.port, &OutputCommand::COAST)
                    .map_err(|source| EngineError::Backend { t_s, source })?;
            }
        }
        Ok(())
    }

    /// One tick: take the live controls, wait for the tick's time (real clock), read,
    /// run the experiment, actuate, record.
    pub fn tick(
        &mut self,
        backend: &mut dyn Backend,
        experiment: &mut dyn Experiment,
        sinks: &mut [&mut dyn SampleSink],
        controls: &Receiver<Control>,
    ) -> Result<TickOutcome, EngineError> {
        let first = self.k == 0;
        if self.take_controls(backend, controls)? {
            return Ok(TickOutcome::Stopped);
        }
        let when = self.schedule();
        let t_s = when.t_s;
        self.read(backend, experiment, &when, first)?;
        self.actuations.clear();
        let flow = experiment
            .tick(
                &Tick {
                    t_s,
                    dt_s: when.dt_s,
                    sample_period_s: when.sample_period_s,
                    readings: &self.readings,
                    link_rtt_ms: backend.last_rtt_ms(),
                },
                &mut self.actuations,
            )
            .map_err(|source| EngineError::Experiment { t_s, source })?;
        self.actuate(backend, t_s)?;
        self.record(sinks, t_s)?;
        if self.clock == Clock::Real && t_s - self.battery_at_s >= BATTERY_EVERY_S {
            self.read_battery_if_slack(backend, t_s)?;
        }
        Ok(match flow {
            Flow::Continue => TickOutcome::Continue,
            Flow::Done => TickOutcome::Done,
        })
    }

    /// The live controls that arrived, never waited for; `true` for a stop.
    fn take_controls(
        &mut self,
        backend: &mut dyn Backend,
        controls: &Receiver<Control>,
    ) -> Result<bool, EngineError> {
        let t_s = self.next_t_s();
        while let Ok(c) = controls.try_recv() {
            match c {
                Control::Stop => return Ok(true),
                // A brick cannot hold its wheel: that is no fault of the link, and the
                // run goes on (a UI says so before it asks).
                Control::Hold { port, held } => match backend.set_hold(port, held) {
                    Ok(()) | Err(BackendError::Unsupported(_)) => {}
                    Err(source) => return Err(EngineError::Backend { t_s, source }),
                },
            }
        }
        Ok(false)
    }

    /// When this tick is, and how long since the last one: on the wall clock, after
    /// waiting for its time (a tick too late takes the place of those it missed).
    fn schedule(&mut self) -> TickTime {
        let period_s = self.period_s;
        let nominal_t_s = self.next_t_s();
        // (k·period is rounded to the nanosecond, so that the log says 0.7, not
        // 0.7000000000000001.)
        let (t_s, now) = match self.clock {
            Clock::Virtual => (nominal_t_s, None),
            Clock::Real => {
                sleep_until(self.start + Duration::from_secs_f64(nominal_t_s));
                let now = Instant::now();
                let t_s = (now - self.start).as_secs_f64();
                let late_s = t_s - nominal_t_s;
                self.health.record(late_s, period_s);
                if late_s > period_s {
                    // Too late to make the missed ticks up: this tick takes the place of
                    // the latest one due, so that the next is on its schedule again (and
                    // the run keeps its duration).
                    self.k += (late_s / period_s).floor() as u64;
                }
                (t_s, Some(now))
            }
        };
        // The controller's sampling interval: the scheduled time from the previous tick
        // to this one (the nominal period, or a multiple of it after skipped ticks).
        let sample_period_s = match self.prev_k {
            Some(prev) => (self.k - prev) as f64 * period_s,
            None => period_s,
        };
        self.prev_k = Some(self.k);
        let dt_s = match self.prev_tick {
            Some((prev_instant, prev_t)) => match now {
                Some(now) => (now - prev_instant).as_secs_f64(),
                None => t_s - prev_t,
            },
            None => period_s,
        };
        if self.prev_tick.is_some() && self.clock == Clock::Real {
            // Streamed into bounded statistics: a run can last a day.
            self.timing.record(dt_s, self.period_s);
        }
        self.prev_tick = Some((now.unwrap_or(self.start), t_s));
        self.end_s = t_s;
        self.k += 1;
        TickTime {
            t_s,
            dt_s,
            sample_period_s,
        }
    }

    /// Bring the backend to the tick's time and read every port the experiment drives
    /// (their speeds from the tacho since the last tick, none on the `first`).
    fn read(
        &mut self,
        backend: &mut dyn Backend,
        experiment: &mut dyn Experiment,
        when: &TickTime,
        first: bool,
    ) -> Result<(), EngineError> {
        let t_s = when.t_s;
        let backend_err = |source| EngineError::Backend { t_s, source };
        backend.advance_to(t_s).map_err(backend_err)?;
        self.ticks += 1;
        if self.clock == Clock::Virtual && t_s - self.battery_at_s >= BATTERY_EVERY_S {
            self.battery_v = backend.battery_v().map_err(backend_err)?;
            self.battery_at_s = t_s;
        }
        self.sync_ports(backend, experiment, t_s)?;
        self.readings.clear();
        self.ports.clear();
        self.ports.extend(self.tracks.iter().map(|t| t.port));
        backend
            .read_ports(&self.ports, &mut self.states)
            .map_err(backend_err)?;
        if self.states.len() != self.ports.len() {
            return Err(backend_err(BackendError::Link(format!(
                "asked for {} ports, the brick answered for {}",
                self.ports.len(),
                self.states.len()
            ))));
        }
        for (track, st) in self.tracks.iter_mut().zip(&self.states) {
            let speed_dps = match track.prev_tacho {
                // Rounded to 1e-6 deg/s: 17 counts in 20 ms is 850, not 849.9999999999999.
                Some(prev) if !first => {
                    (f64::from(st.tacho_deg - prev) / when.dt_s * 1e6).round() / 1e6
                }
                _ => 0.0,
            };
            track.prev_tacho = Some(st.tacho_deg);
            self.readings.push(Reading {
                port: track.port,
                angle_deg: f64::from(st.tacho_deg),
                speed_dps,
                actual_pwm_pct: f64::from(st.actual_pwm_pct),
                battery_v: self.battery_v,
                held: backend.is_held(track.port),
            });
        }
        Ok(())
    }

    /// Send the experiment's commands, only those that changed (on a real brick every
    /// telegram costs link time), and end the tick's link traffic.
    fn actuate(&mut self, backend: &mut dyn Backend, t_s: f64) -> Result<(), EngineError> {
        let backend_err = |source| EngineError::Backend { t_s, source };
        for a in self.actuations.drain(..) {
            let track = self
                .tracks
                .iter_mut()
                .find(|t| t.port == a.port)
                .ok_or(EngineError::UndeclaredPort(a.port))?;
            if track.sent != Some(a.command) {
                backend
                    .set_output(a.port, &a.command)
                    .map_err(backend_err)?;
                track.sent = Some(a.command);
            }
            track.last = Some(a);
        }
        backend.end_tick().map_err(backend_err)
    }

    /// One sample a port to every sink: what was read, what was sent, and the tick's
    /// event (which belongs to this tick only).
    fn record(&mut self, sinks: &mut [&mut dyn SampleSink], t_s: f64) -> Result<(), EngineError> {
        for (track, r) in self.tracks.iter_mut().zip(&self.readings) {
            let last = track.last.as_ref();
            let gains = last.and_then(|a| a.gains);
            let sample = Sample {
                t_s,
                port: track.port,
                setpoint_deg: last.and_then(|a| a.setpoint_deg),
                setpoint_dps: last.and_then(|a| a.setpoint_dps),
                angle_deg: r.angle_deg,
                speed_dps: r.speed_dps,
                pwm_pct: track.sent.map_or(0.0, |c| f64::from(c.power_pct)),
                actual_pwm_pct: r.actual_pwm_pct,
                battery_v: r.battery_v,
                kp: gains.map(|g| g.kp),
                ki: gains.map(|g| g.ki),
                kd: gains.map(|g| g.kd),
                hold: r.held,
                event: last.map_or("", |a| a.event).to_string(),
            };
            if let Some(a) = track.last.as_mut() {
                a.event = "";
            }
            for sink in sinks.iter_mut() {
                sink.push(&sample)
                    .map_err(|source| EngineError::Datalog { t_s, source })?;
            }
            self.samples += 1;
        }
        Ok(())
    }

    /// On the wall clock the battery costs a round trip: read it at the end of a tick
    /// only when the time left before the next tick holds two of the link's latest round
    /// trips, so that reading it never makes a tick late. (A brick whose link never
    /// leaves that slack keeps the battery read at the start.)
    fn read_battery_if_slack(
        &mut self,
        backend: &mut dyn Backend,
        t_s: f64,
    ) -> Result<(), EngineError> {
        let next = self.start + Duration::from_secs_f64(self.next_t_s());
        let left_ms = next.saturating_duration_since(Instant::now()).as_secs_f64() * 1e3;
        let rtt_ms = backend.last_rtt_ms().unwrap_or(0.0);
        if left_ms > 2.0 * rtt_ms {
            self.battery_v = backend
                .battery_v()
                .map_err(|source| EngineError::Backend { t_s, source })?;
            self.battery_at_s = t_s;
        }
        Ok(())
    }

    /// Timing statistics so far.
    pub fn loop_stats(&self) -> LoopStats {
        match self.clock {
            // Virtual time keeps the nominal period exactly.
            Clock::Virtual => LoopStats {
                period_ms_p50: self.period_s * 1e3,
                period_err_ms_p99: 0.0,
                period_err_ms_max: 0.0,
                realtime_priority: false,
                pinned_cpu: None,
                overruns: 0,
                worst_late_ms: 0.0,
            },
            Clock::Real => LoopStats {
                realtime_priority: self.realtime_priority,
                pinned_cpu: self.pinned_cpu,
                overruns: self.health.overruns(),
                worst_late_ms: self.health.worst_late_ms(),
                ..self.timing.stats(self.period_s)
            },
        }
    }

    /// The run's report.
    pub fn report(&self, experiment: &dyn Experiment, stopped: bool) -> RunReport {
        RunReport {
            samples: self.samples,
            ticks: self.ticks,
            loop_stats: self.loop_stats(),
            end_s: self.end_s,
            stopped,
            results: serde_json::to_value(experiment.results()).unwrap_or_default(),
            last: self.readings.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64) -> Sample {
        Sample {
            t_s,
            port: Port::A,
            setpoint_deg: None,
            setpoint_dps: None,
            angle_deg: t_s * 10.0,
            speed_dps: 0.0,
            pwm_pct: 0.0,
            actual_pwm_pct: 0.0,
            battery_v: 8.28,
            kp: None,
            ki: None,
            kd: None,
            hold: false,
            event: String::new(),
        }
    }

    #[test]
    fn threaded_sink_delivers_every_sample_in_order() {
        let mut sink = ThreadedSink::spawn(MemorySink::default()).unwrap();
        for k in 0..1000 {
            sink.push(&sample(f64::from(k))).unwrap();
        }
        sink.flush().unwrap();
        let (inner, result) = sink.finish();
        result.unwrap();
        let got = inner.unwrap().0;
        assert_eq!(got.len(), 1000);
        assert!(got.iter().enumerate().all(|(k, s)| s.t_s == k as f64));
    }

    #[test]
    fn threaded_sink_reports_the_inner_error() {
        // NaN is refused by the datalog writer; the error comes back on a later call.
        let w = DatalogWriter::new(Vec::new(), "x.csv").unwrap();
        let mut sink = ThreadedSink::spawn(w).unwrap();
        sink.push(&sample(0.0)).unwrap();
        sink.push(&sample(f64::NAN)).unwrap();
        let (inner, result) = sink.finish();
        let e = result.unwrap_err().to_string();
        assert!(e.contains("x.csv") && e.contains("t_s"), "{e}");
        // The row before the fault is kept.
        let bytes = inner.unwrap().finish().unwrap();
        assert_eq!(String::from_utf8(bytes).unwrap().lines().count(), 2);
    }

    #[test]
    fn channel_sink_never_blocks_and_counts_drops() {
        let (tx, rx) = std::sync::mpsc::sync_channel(3);
        let mut sink = ChannelSink::new(tx);
        for k in 0..5 {
            sink.push(&sample(f64::from(k))).unwrap();
        }
        assert_eq!(sink.dropped, 2);
        let got: Vec<f64> = rx.try_iter().map(|s| s.t_s).collect();
        assert_eq!(got, vec![0.0, 1.0, 2.0]);
    }

    use crate::stats::percentile_sorted;

    #[test]
    fn decimating_sink_covers_the_run_in_bounded_rows() {
        let row = |t_s: f64, port: Port| Sample {
            port,
            ..sample(t_s)
        };
        let mut sink = DecimatingSink::new(100);
        // 1000 ticks of two ports: 2000 rows into at most 100.
        for k in 0..1000u32 {
            let t = f64::from(k) * 0.02;
            sink.push(&row(t, Port::B)).unwrap();
            sink.push(&row(t, Port::C)).unwrap();
        }
        let kept = sink.samples();
        assert!(kept.len() <= 100, "{}", kept.len());
        // 2000 rows / 100 → every 32nd tick (the first power of two keeping ≤ 50 ticks
        // of 1000): ticks 0, 32, …, 992, both ports of each.
        assert_eq!(sink.stride(), 32);
        assert_eq!(kept.len(), 2 * 32);
        assert_eq!(kept[0].t_s, 0.0);
        assert_eq!((kept[0].port, kept[1].port), (Port::B, Port::C));
        assert_eq!(kept[1].t_s, 0.0);
        assert!((kept[2].t_s - 32.0 * 0.02).abs() < 1e-12);
        assert!((kept[kept.len() - 1].t_s - 992.0 * 0.02).abs() < 1e-12);
        // A short run is kept whole.
        let mut short = DecimatingSink::new(100);
        for k in 0..50u32 {
            short.push(&row(f64::from(k), Port::A)).unwrap();
        }
        assert_eq!((short.samples().len(), short.stride()), (50, 1));
    }

    #[test]
    fn percentiles_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile_sorted(&v, 0.5), 50.0);
        assert_eq!(percentile_sorted(&v, 0.99), 99.0);
        assert_eq!(percentile_sorted(&v, 1.0), 100.0);
        let s = loop_stats(&[0.020, 0.021, 0.019, 0.0205], 0.020);
        // Streamed: the median to 0.01 % (2 µs of 20 ms), the maximum exactly.
        assert!((s.period_ms_p50 - 20.0).abs() < 20.0 * 1e-4, "{s:?}");
        assert!((s.period_err_ms_max - 1.0).abs() < 1e-9);
    }
}
