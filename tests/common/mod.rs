//! Helpers shared by the integration tests: run the CLI in-process and read its JSON.

#![allow(dead_code)]

use std::path::Path;

use clap::Parser;
use nxtscope::cli::{self, Cli};

/// Run `nxtscope ARGS... --json` in-process and return the parsed JSON summary.
pub fn run_json(args: &[&str]) -> serde_json::Value {
    let mut argv = vec!["nxtscope"];
    argv.extend_from_slice(args);
    argv.push("--json");
    let parsed = Cli::try_parse_from(&argv).unwrap_or_else(|e| panic!("{argv:?}: {e}"));
    let mut out = Vec::new();
    cli::run(parsed, &mut out).unwrap_or_else(|e| panic!("{argv:?}: {e}"));
    serde_json::from_slice(&out).expect("one JSON object on stdout")
}

/// Run the CLI in-process and return the error's message.
pub fn run_err(args: &[&str]) -> String {
    let mut argv = vec!["nxtscope"];
    argv.extend_from_slice(args);
    let parsed = Cli::try_parse_from(&argv).unwrap_or_else(|e| panic!("{argv:?}: {e}"));
    let mut out = Vec::new();
    match cli::run(parsed, &mut out) {
        Ok(()) => panic!("{argv:?} succeeded, expected an error"),
        Err(e) => e.to_string(),
    }
}

/// A path inside `dir` as a `&str` argument.
pub fn arg(dir: &Path, name: &str) -> String {
    dir.join(name).display().to_string()
}

/// A virtual brick serving on a pseudo-terminal from a thread of the test.
pub struct Brick {
    pub path: std::path::PathBuf,
    /// The extra delay before each reply, in µs, changeable while it serves.
    pub latency_us: std::sync::Arc<std::sync::atomic::AtomicU64>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<nxtscope::backend::nxt::emulate::Emulator>>,
}

impl Brick {
    pub fn start(config: nxtscope::backend::nxt::emulate::EmulatorConfig) -> Brick {
        let mut emu = nxtscope::backend::nxt::emulate::Emulator::open(config).unwrap();
        let path = emu.path().to_path_buf();
        let latency_us = emu.latency_handle();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let s = std::sync::Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            emu.serve(&s).unwrap();
            emu
        });
        Brick {
            path,
            latency_us,
            stop,
            thread: Some(thread),
        }
    }

    pub fn connect(&self) -> nxtscope::backend::nxt::brick::NxtBackend {
        let t = nxtscope::backend::nxt::serial::SerialTransport::open(&self.path).unwrap();
        nxtscope::backend::nxt::brick::NxtBackend::connect(Box::new(t)).unwrap()
    }

    /// Stop serving and hand back the virtual brick, to look at its motors.
    pub fn finish(mut self) -> nxtscope::backend::nxt::emulate::Emulator {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap()
    }
}

impl Drop for Brick {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The nxtscope binary's TUI in a pseudo-terminal (120×40 unless sized), everything it
/// writes drained on a thread so that it never blocks on a full terminal, and kept: the
/// screen can be read at any time (a vt100 terminal parses it).
pub struct TuiInPty {
    pub child: std::process::Child,
    master: std::fs::File,
    out: std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
    drain: Option<std::thread::JoinHandle<()>>,
    parser: vt100::Parser,
    fed: usize,
}

impl TuiInPty {
    /// Start `nxtscope ARGS…` at 120×40; with `panic_after_s`, the TUI panics on purpose
    /// then.
    pub fn start(args: &[String], panic_after_s: Option<f64>) -> TuiInPty {
        TuiInPty::start_sized(args, panic_after_s, 120, 40)
    }

    /// Start `nxtscope ARGS…` in a terminal of `cols`×`rows`.
    pub fn start_sized(
        args: &[String],
        panic_after_s: Option<f64>,
        cols: u16,
        rows: u16,
    ) -> TuiInPty {
        use std::io::Read;
        let winsize = nix::pty::Winsize {
            ws_row: rows,
            ws_col: cols,
            ws_xpixel: 0,
            ws_ypixel: 0,
        };
        let pty = nix::pty::openpty(&winsize, None).unwrap();
        let slave = std::fs::File::from(pty.slave);
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_nxtscope"));
        if let Some(p) = panic_after_s {
            cmd.env("NXTSCOPE_TEST_PANIC_AFTER_S", p.to_string());
        }
        let child = cmd
            .args(args)
            .stdin(slave.try_clone().unwrap())
            .stdout(slave.try_clone().unwrap())
            .stderr(slave)
            .spawn()
            .unwrap();
        // The builder holds the terminal's slave side: drop it, so that the drain sees
        // the end of the output when the TUI exits.
        drop(cmd);
        let master = std::fs::File::from(pty.master);
        let mut reader = master.try_clone().unwrap();
        let out = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = std::sync::Arc::clone(&out);
        let drain = std::thread::spawn(move || {
            let mut buf = [0u8; 65536];
            while let Ok(n) = reader.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock().unwrap().extend_from_slice(&buf[..n]);
            }
        });
        TuiInPty {
            child,
            master,
            out,
            drain: Some(drain),
            parser: vt100::Parser::new(
                std::num::NonZeroU16::new(rows.max(1)).unwrap(),
                std::num::NonZeroU16::new(cols.max(1)).unwrap(),
                0,
            ),
            fed: 0,
        }
    }

    /// Type `keys`.
    pub fn keys(&mut self, keys: &[u8]) {
        use std::io::Write;
        self.master.write_all(keys).unwrap();
    }

    /// Send the process `sig`.
    pub fn signal(&self, sig: nix::sys::signal::Signal) {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        nix::sys::signal::kill(pid, sig).unwrap();
    }

    /// Bytes the TUI has written so far.
    pub fn written(&self) -> usize {
        self.out.lock().unwrap().len()
    }

    /// Frames drawn since `written` was `from` (each a synchronized update).
    pub fn frames_since(&self, from: usize) -> usize {
        const BEGIN: &[u8] = b"\x1b[?2026h";
        let out = self.out.lock().unwrap();
        out.get(from..)
            .unwrap_or(&[])
            .windows(BEGIN.len())
            .filter(|w| *w == BEGIN)
            .count()
    }

    /// The screen now, one string a row.
    pub fn screen(&mut self) -> Vec<String> {
        let out = self.out.lock().unwrap();
        self.parser.process(&out[self.fed..]);
        self.fed = out.len();
        drop(out);
        let (rows, cols) = self.parser.screen().size();
        self.parser
            .screen()
            .rows(0, cols.get())
            .take(usize::from(rows.get()))
            .collect()
    }

    /// The foreground and background colours of the cell at `row`, `col` now.
    pub fn colours(&mut self, row: u16, col: u16) -> (vt100::Color, vt100::Color) {
        self.screen();
        let c = self.parser.screen().cell(row, col).expect("a cell there");
        (c.fgcolor(), c.bgcolor())
    }

    /// Wait up to `limit` for the screen to satisfy `ok`; fail with the screen it had.
    pub fn wait_for(
        &mut self,
        what: &str,
        limit: std::time::Duration,
        ok: impl Fn(&[String]) -> bool,
    ) {
        let start = std::time::Instant::now();
        loop {
            let s = self.screen();
            if ok(&s) {
                return;
            }
            if start.elapsed() > limit {
                panic!(
                    "{what}: not on the screen after {limit:?}:\n{}",
                    s.join("\n")
                );
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }

    /// Wait up to 15 s for the exit; the exit status and everything written to the
    /// terminal.
    pub fn finish(mut self) -> (std::process::ExitStatus, String) {
        let status = wait_exit(&mut self.child, std::time::Duration::from_secs(15));
        if let Some(d) = self.drain.take() {
            // The drain ends when the terminal's last writer is gone.
            let _ = d.join();
        }
        let out = self.out.lock().unwrap();
        (status, String::from_utf8_lossy(&out).into_owned())
    }
}

impl Drop for TuiInPty {
    fn drop(&mut self) {
        // A test that failed must not leave the TUI running.
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Wait for `child` to exit, killing it and failing after `limit`.
pub fn wait_exit(
    child: &mut std::process::Child,
    limit: std::time::Duration,
) -> std::process::ExitStatus {
    let start = std::time::Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("nxtscope did not exit within {limit:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// The motors are stopped, in the firmware's own view: the set-point power the host left
/// in the IO map is 0 and the run state is idle; and, the idle ramp (ActualSpeed steps to
/// 0 by 1 per ms, `dOutputMotorIdleControl`) given its 100 ms, the output stage drives no
/// motor: ActualSpeed, the PWM applied, is 0. A second later the wheels stand still.
pub fn assert_stopped(emu: &mut nxtscope::backend::nxt::emulate::Emulator, how: &str) {
    use nxtscope::backend::{Port, RunState};
    emu.brick_mut().advance_ms(150);
    for port in Port::ALL {
        let b = emu.brick().output(port);
        assert_eq!(b.speed, 0, "{how}: port {port} power");
        assert_eq!(
            RunState::from_code(b.run_state),
            RunState::Idle,
            "{how}: port {port} run state"
        );
        assert_eq!(b.actual_speed, 0, "{how}: port {port} PWM applied");
    }
    emu.brick_mut().advance_ms(1000);
    for port in Port::ALL {
        let v = emu.sim().true_speed_dps(port);
        assert!(v.abs() < 1.0, "{how}: port {port} still turns at {v} deg/s");
    }
}

/// Lab 2 as the brick tests run it: a 500° step on port A, Kp 1, Ki 0, Kd 0.02, 20 ms,
/// for `seconds` on `backend` with `clock`; every sample.
pub fn lab2_run(
    backend: &mut dyn nxtscope::backend::Backend,
    clock: nxtscope::engine::Clock,
    seconds: f64,
) -> Vec<nxtscope::datalog::Sample> {
    use nxtscope::engine::{self, EngineConfig, MemorySink, SampleSink};
    let gains = nxtscope::control::pid::PidGains {
        kp: 1.0,
        ki: 0.0,
        kd: 0.02,
    };
    let mut exp = nxtscope::experiment::PositionExperiment::new(
        nxtscope::backend::Port::A,
        500.0,
        nxtscope::control::pid::PidConfig::new(gains),
    )
    .unwrap();
    let config = EngineConfig::new(0.02, seconds, clock);
    let mut mem = MemorySink::default();
    {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(backend, &mut exp, &config, &mut sinks).unwrap();
    }
    mem.0
}

/// The step metrics (2 % band) of a lab 2 run's 500° step.
pub fn lab2_step(samples: &[nxtscope::datalog::Sample]) -> nxtscope::control::metrics::StepMetrics {
    let t: Vec<f64> = samples.iter().map(|s| s.t_s).collect();
    let a: Vec<f64> = samples.iter().map(|s| s.angle_deg).collect();
    nxtscope::control::metrics::step_metrics(&t, &a, 0.0, 0.0, 500.0, 0.02).unwrap()
}

/// Held by each test of a binary that runs a loop on the wall clock and judges its
/// timing or its step: one at a time, so that the loops of parallel tests do not starve
/// each other on a 2-core machine (a poisoned lock, from a failed test, still locks).
pub fn realtime_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The TUI's arguments for the brick at `link`, recording into `logs`.
pub fn tui_args(link: &Path, logs: &Path) -> Vec<String> {
    vec![
        "--backend".to_string(),
        format!("serial:{}", link.display()),
        "--logs".to_string(),
        logs.display().to_string(),
    ]
}

/// Run port B under the firmware's speed regulation at 50 for `ticks` ticks of 20 ms,
/// each ending with the dead-man re-armed, as the engine's do; its state after them.
pub fn regulate_b(
    nxt: &mut nxtscope::backend::nxt::brick::NxtBackend,
    ticks: usize,
) -> nxtscope::backend::PortState {
    use nxtscope::backend::{Backend, OutputCommand, Port};
    nxt.set_output(Port::B, &OutputCommand::speed_regulated(50))
        .unwrap();
    for _ in 0..ticks {
        std::thread::sleep(std::time::Duration::from_millis(20));
        nxt.read_port(Port::B).unwrap();
        nxt.end_tick().unwrap();
    }
    nxt.read_port(Port::B).unwrap()
}

/// Run `nxtscope ARGS...` in-process (no `--json`) and return what it printed.
pub fn run_text(args: &[&str]) -> String {
    let mut argv = vec!["nxtscope"];
    argv.extend_from_slice(args);
    let parsed = Cli::try_parse_from(&argv).unwrap_or_else(|e| panic!("{argv:?}: {e}"));
    let mut out = Vec::new();
    cli::run(parsed, &mut out).unwrap_or_else(|e| panic!("{argv:?}: {e}"));
    String::from_utf8(out).expect("UTF-8 on stdout")
}

/// The rows of a datalog the run wrote, as the reader gives them.
pub fn rows(csv: &Path) -> Vec<nxtscope::datalog::Sample> {
    nxtscope::datalog::read_log(csv).unwrap_or_else(|e| panic!("{}: {e}", csv.display()))
}

/// The rows of one port.
pub fn port_rows(
    rows: &[nxtscope::datalog::Sample],
    port: nxtscope::backend::Port,
) -> Vec<nxtscope::datalog::Sample> {
    rows.iter().filter(|s| s.port == port).cloned().collect()
}

/// The angle at time `t` (the first row at or after it), in degrees.
pub fn angle_at(rows: &[nxtscope::datalog::Sample], t: f64) -> f64 {
    rows.iter()
        .find(|s| s.t_s >= t - 1e-9)
        .unwrap_or_else(|| panic!("no row at {t} s"))
        .angle_deg
}

/// The mean speed between `t1` and `t2` from the angles of the rows, in deg/s.
pub fn mean_speed(rows: &[nxtscope::datalog::Sample], t1: f64, t2: f64) -> f64 {
    (angle_at(rows, t2) - angle_at(rows, t1)) / (t2 - t1)
}

/// Paper 000's model (6) as the simulator runs it: K = 3920/2025 rad/s/V, in deg/s per V.
pub const K_DPS_PER_V: f64 = 3920.0 / 2025.0 * 180.0 / std::f64::consts::PI;

/// A temporary folder and the path of a datalog in it.
pub fn out_in(dir: &tempfile::TempDir, name: &str) -> String {
    arg(dir.path(), name)
}

/// Wait until process `pid` is stopped (job control's "T" in /proc/PID/stat).
pub fn wait_suspended(pid: u32, how: &str) {
    let start = std::time::Instant::now();
    loop {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        // "PID (comm) STATE …": the state follows the last ')'.
        let state = stat
            .rsplit(')')
            .next()
            .and_then(|r| r.split_whitespace().next());
        if state == Some("T") {
            return;
        }
        assert!(
            start.elapsed() < std::time::Duration::from_secs(10),
            "{how}: not suspended: {stat}"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// `ARGS` split at white space, for a command line written as one string (no argument
/// of it may hold a space: give paths on their own).
pub fn words(args: &str) -> Vec<&str> {
    args.split_whitespace().collect()
}

/// `run ARGS --out DIR/NAME.csv` with `--json`: the summary and the rows it wrote.
pub fn run_rows(
    dir: &tempfile::TempDir,
    name: &str,
    args: &[&str],
) -> (serde_json::Value, Vec<nxtscope::datalog::Sample>) {
    let csv = out_in(dir, &format!("{name}.csv"));
    let mut a = vec!["run"];
    a.extend_from_slice(args);
    a.extend_from_slice(&["--out", &csv]);
    let v = run_json(&a);
    (v, rows(csv.as_ref()))
}

/// The TUI's app and session on the simulated brick in virtual time (port A, 20 ms, the
/// start gains, the default theme), recording into a temporary folder of its own.
pub struct TuiRig {
    pub app: nxtscope::tui::app::App,
    pub session: nxtscope::session::Session,
    pub _logs: tempfile::TempDir,
}

impl TuiRig {
    pub fn new() -> TuiRig {
        use nxtscope::backend::Port;
        use nxtscope::backend::sim::{SimBrick, SimConfig};
        use nxtscope::session::{Session, SessionConfig};
        use nxtscope::tui::START_GAINS;
        let logs = tempfile::tempdir().unwrap();
        let session = Session::start(
            Box::new(SimBrick::new(SimConfig::default()).unwrap()),
            SessionConfig {
                port: Port::A,
                period_s: 0.02,
                gains: START_GAINS,
                logs_dir: logs.path().to_path_buf(),
                clock: nxtscope::engine::Clock::Virtual,
            },
        )
        .unwrap();
        let themes = nxtscope::tui::theme::ThemeSet::load(None);
        let theme = themes.default_theme().clone();
        let app = nxtscope::tui::app::App::new(Port::A, "sim", 0.02, START_GAINS, themes, theme);
        TuiRig {
            app,
            session,
            _logs: logs,
        }
    }

    /// Run the loop `seconds` on, in 0.1 s steps as a UI would see it, so that keys land
    /// between ticks.
    pub fn run(&mut self, seconds: f64) -> &mut TuiRig {
        let mut left = seconds;
        while left > 1e-9 {
            let dt = left.min(0.1);
            self.session.advance(dt).unwrap();
            nxtscope::tui::pump(&mut self.app, &self.session);
            left -= dt;
        }
        self
    }

    /// The screen drawn now on a `w`×`h` test terminal.
    pub fn screen(&mut self, w: u16, h: u16) -> ratatui::Terminal<ratatui::backend::TestBackend> {
        self.app.refresh();
        let mut term = ratatui::Terminal::new(ratatui::backend::TestBackend::new(w, h)).unwrap();
        term.draw(|f| nxtscope::tui::view::draw(&self.app, f))
            .unwrap();
        term
    }
}

/// `run ARGS --out DIR/NAME.csv`, which must fail: the error's message.
pub fn run_err_out(dir: &tempfile::TempDir, name: &str, args: &[&str]) -> String {
    let csv = out_in(dir, &format!("{name}.csv"));
    let mut a = vec!["run"];
    a.extend_from_slice(args);
    a.extend_from_slice(&["--out", &csv]);
    run_err(&a)
}

/// A datalog row of port A at `t_s`: the angle, the PWM (commanded and applied alike) and
/// the battery given, everything else empty or 0.
pub fn sample_a(
    t_s: f64,
    angle_deg: f64,
    pwm_pct: f64,
    battery_v: f64,
) -> nxtscope::datalog::Sample {
    nxtscope::datalog::Sample::measured(
        t_s,
        nxtscope::backend::Port::A,
        angle_deg,
        0.0,
        pwm_pct,
        battery_v,
    )
}
