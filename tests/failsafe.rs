//! Motors stop on every way out, end to end: the nxtscope binary runs against the virtual
//! brick over a pseudo-terminal, is ended one way (a signal, `q` or Ctrl-C in the TUI, a
//! link fault), and then the brick's outputs are read: power 0, run state idle.

mod common;

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{Brick, assert_stopped};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use nxtscope::backend::nxt::emulate::EmulatorConfig;

const EXE: &str = env!("CARGO_BIN_EXE_nxtscope");

/// Start a long headless position run on the brick; wait until the motor moves.
fn headless(brick: &Brick, out: &std::path::Path) -> Child {
    let child = Command::new(EXE)
        .args([
            "run",
            "position",
            "--realtime",
            "--duration",
            "60",
            "--backend",
        ])
        .arg(format!("serial:{}", brick.path.display()))
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The datalog fills as the run goes; wait for half a second of it.
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(10) {
        let rows = std::fs::read_to_string(out).map_or(0, |s| s.lines().count());
        if rows > 25 {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child
}

fn signal_stops_the_motors(sig: Signal) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.csv");
    let brick = Brick::start(EmulatorConfig::default());
    let mut child = headless(&brick, &out);
    let log = std::fs::read_to_string(&out).unwrap();
    assert!(
        log.lines().skip(1).any(|l| l.contains(",100,")),
        "the motor was driven"
    );
    kill(Pid::from_raw(child.id() as i32), sig).unwrap();
    let status = common::wait_exit(&mut child, Duration::from_secs(10));
    // The conventional 128 + the signal's number.
    assert_eq!(status.code(), Some(128 + sig as i32), "{sig}: exit status");
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(
        err.contains(&format!("stopped early by {sig}")) && err.contains("the motors were stopped"),
        "{err}"
    );
    // Every sample up to the stop is in the log, and it reads back.
    let rows = nxtscope::datalog::read_log(&out).unwrap();
    assert!(rows.len() > 25);
    let mut emu = brick.finish();
    assert_stopped(&mut emu, sig.as_ref());
}

#[test]
fn sigterm_stops_the_motors() {
    signal_stops_the_motors(Signal::SIGTERM);
}

#[test]
fn sighup_stops_the_motors() {
    signal_stops_the_motors(Signal::SIGHUP);
}

#[test]
fn ctrl_c_stops_the_motors() {
    signal_stops_the_motors(Signal::SIGINT);
}

#[test]
fn ctrl_backslash_stops_the_motors() {
    // SIGQUIT's default would dump core with the motor at full power.
    signal_stops_the_motors(Signal::SIGQUIT);
}

#[test]
fn ctrl_z_stops_the_motors_then_suspends_and_says_so_on_resuming() {
    // SIGTSTP's default would suspend the process with the motor at full power: the run
    // ends instead (motors stopped, log saved), and only then does it suspend.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.csv");
    let brick = Brick::start(EmulatorConfig::default());
    let mut child = headless(&brick, &out);
    let log = std::fs::read_to_string(&out).unwrap();
    assert!(
        log.lines().skip(1).any(|l| l.contains(",100,")),
        "the motor was driven"
    );
    kill(Pid::from_raw(child.id() as i32), Signal::SIGTSTP).unwrap();
    common::wait_suspended(child.id(), "Ctrl-Z");
    // While it is suspended: the motors are stopped, the log and its sidecar are whole.
    let mut emu = brick.finish();
    assert_stopped(&mut emu, "Ctrl-Z, suspended");
    let rows = nxtscope::datalog::read_log(&out).unwrap();
    assert!(rows.len() > 25);
    assert!(
        out.with_extension("json").is_file(),
        "the sidecar is written"
    );
    // `fg`: it says that the run is over and exits as SIGTSTP ended it.
    kill(Pid::from_raw(child.id() as i32), Signal::SIGCONT).unwrap();
    let status = common::wait_exit(&mut child, Duration::from_secs(10));
    assert_eq!(status.code(), Some(128 + Signal::SIGTSTP as i32));
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(
        err.contains("stopped early by SIGTSTP")
            && err.contains("suspended")
            && err
                .contains("resumed: the run ended when it was suspended, with its motors stopped"),
        "{err}"
    );
}

#[test]
fn a_file_size_limit_fails_the_run_through_its_datalog_with_the_motors_stopped() {
    use std::os::unix::process::CommandExt;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("limited.csv");
    let brick = Brick::start(EmulatorConfig::default());
    let mut cmd = Command::new(EXE);
    cmd.args([
        "run",
        "position",
        "--setpoint",
        "20000",
        "--duration",
        "10",
        "--backend",
    ])
    .arg(format!("serial:{}", brick.path.display()))
    .arg("--out")
    .arg(&out)
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    // SAFETY: setrlimit is async-signal-safe, and the closure touches nothing but the
    // child's own limit (a local struct).
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: 8192,
                rlim_max: 8192,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) == 0 {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        });
    }
    let mut child = cmd.spawn().unwrap();
    let status = common::wait_exit(&mut child, Duration::from_secs(20));
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    // Not killed by SIGXFSZ (exit 153): the write failed, and the run said so.
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("limited.csv"), "{err}");
    assert!(std::fs::metadata(&out).unwrap().len() <= 8192);
    let mut emu = brick.finish();
    assert_stopped(&mut emu, "file-size limit");
}

#[test]
fn a_link_fault_stops_the_motors_and_exits_non_zero() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fault.csv");
    // Garbage from the 80th telegram on: the commands still reach the motors, the replies
    // are unreadable, so the client sees the fault, and the engine's stop still lands.
    let brick = Brick::start(EmulatorConfig {
        garbage_after: Some(80),
        ..EmulatorConfig::default()
    });
    let mut child = Command::new(EXE)
        .args([
            "run",
            "position",
            "--realtime",
            "--duration",
            "30",
            "--backend",
        ])
        .arg(format!("serial:{}", brick.path.display()))
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = common::wait_exit(&mut child, Duration::from_secs(20));
    assert_eq!(status.code(), Some(1));
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(err.contains("READ IO MAP") && err.contains("0x55"), "{err}");
    // The stop's reply is garbage too: it was sent, but not confirmed, and the message
    // says what that means.
    assert!(err.contains("may still run"), "{err}");
    assert!(err.contains("keep every sample up to the failure"), "{err}");
    let rows = nxtscope::datalog::read_log(&out).unwrap();
    assert!(rows.len() >= 30, "{} rows kept", rows.len());
    let mut emu = brick.finish();
    assert_stopped(&mut emu, "link fault");
}

/// The rows of the datalog the TUI records in `logs` (the one CSV there), as
/// (event, pwm_pct, actual_pwm_pct, angle_deg); a row still being written is left out.
fn recorded(logs: &std::path::Path) -> Vec<(String, f64, f64, f64)> {
    let Some(csv) = std::fs::read_dir(logs).ok().and_then(|d| {
        d.filter_map(Result::ok)
            .map(|e| e.path())
            .find(|p| p.extension().is_some_and(|x| x == "csv"))
    }) else {
        return Vec::new();
    };
    let text = std::fs::read_to_string(csv).unwrap_or_default();
    let mut lines = text.lines();
    let Some(header) = lines.next() else {
        return Vec::new();
    };
    let cols: Vec<&str> = header.split(',').collect();
    let col = |name: &str| cols.iter().position(|c| *c == name).unwrap();
    let (ev, pwm, actual, angle) = (
        col("event"),
        col("pwm_pct"),
        col("actual_pwm_pct"),
        col("angle_deg"),
    );
    let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
    lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f.len() == cols.len())
        .map(|f| {
            (
                f[ev].to_string(),
                num(f[pwm]),
                num(f[actual]),
                num(f[angle]),
            )
        })
        .collect()
}

/// Whether the recorded rows show the step driving the motor: after the `step` row, the
/// host commanded power, the firmware applied it (ActualSpeed, read back from the
/// brick), and the wheel turned more than 20°.
fn driven(rows: &[(String, f64, f64, f64)]) -> bool {
    let Some(i) = rows.iter().position(|r| r.0 == "step") else {
        return false;
    };
    let a0 = rows[i].3;
    rows[i..]
        .iter()
        .any(|r| r.1 > 50.0 && r.2 > 50.0 && r.3 - a0 > 20.0)
}

/// Record (`w`) and step (`s`) in the TUI, then wait until its datalog shows the step
/// driving the motor, so that the way out tested next has a running motor to stop.
fn record_and_step(tui: &mut common::TuiInPty, logs: &std::path::Path, how: &str) {
    tui.keys(b"w");
    let start = Instant::now();
    while std::fs::read_dir(logs).map_or(0, |d| d.count()) == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{how}: no recording"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    tui.keys(b"s");
    while !driven(&recorded(logs)) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{how}: the step never drove the motor: {:?}",
            recorded(logs).last()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Run the TUI on the brick in a pseudo-terminal, step the motor, then send `keys`
/// (with `panic_after_s`, the TUI panics on purpose instead).
fn tui_quit_stops_the_motors(keys: &[u8], how: &str) {
    tui_ends_with_the_motors_stopped(keys, how, None);
}

fn tui_ends_with_the_motors_stopped(keys: &[u8], how: &str, panic_after_s: Option<f64>) {
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let args = common::tui_args(&brick.path, dir.path());
    let mut tui = common::TuiInPty::start(&args, panic_after_s);
    std::thread::sleep(Duration::from_millis(1500));
    record_and_step(&mut tui, dir.path(), how);
    tui.keys(keys);
    let (status, text) = tui.finish();
    assert!(text.contains("Position PID"), "{how}: the TUI drew");
    // The terminal is restored: the alternate screen is left.
    assert!(text.contains("\x1b[?1049l"), "{how}: terminal restored");
    if panic_after_s.is_some() {
        assert_eq!(status.code(), Some(101), "{how}: a panic exits 101");
        assert!(
            text.contains("a panic on purpose"),
            "{how}: the panic is reported"
        );
    } else {
        assert!(status.success(), "{how}: {status}");
        assert!(
            text.contains("motors stopped"),
            "{how}: it says so on the way out"
        );
    }
    let mut emu = brick.finish();
    assert_stopped(&mut emu, how);
}

#[test]
fn q_in_the_tui_stops_the_motors() {
    tui_quit_stops_the_motors(b"q", "q");
}

#[test]
fn ctrl_c_in_the_tui_stops_the_motors() {
    // In raw mode Ctrl-C arrives as the byte 0x03, a key event.
    tui_quit_stops_the_motors(&[0x03], "Ctrl-C");
}

#[test]
fn a_panic_in_the_tui_stops_the_motors_and_restores_the_terminal() {
    // Keys are not needed: the TUI panics 4 s in, after the step at 1.5 s has been seen
    // driving the motor.
    tui_ends_with_the_motors_stopped(b"", "panic", Some(4.0));
}

/// The TUI on the brick, a step under way, ended by `sig`: the motors stopped, the
/// terminal restored, the signal said and in the exit code.
fn tui_signal_stops_the_motors(sig: Signal) {
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let args = common::tui_args(&brick.path, dir.path());
    let mut tui = common::TuiInPty::start(&args, None);
    std::thread::sleep(Duration::from_millis(1500));
    record_and_step(&mut tui, dir.path(), sig.as_ref());
    tui.signal(sig);
    let (status, text) = tui.finish();
    assert!(text.contains("\x1b[?1049l"), "{sig}: terminal restored");
    assert!(text.contains("motors stopped"), "{sig}: {text}");
    assert!(text.contains(&format!("ended by {sig}")), "{sig}");
    assert_eq!(status.code(), Some(128 + sig as i32), "{sig}: {status}");
    let mut emu = brick.finish();
    assert_stopped(&mut emu, sig.as_ref());
}

#[test]
fn sigterm_to_the_tui_stops_the_motors() {
    tui_signal_stops_the_motors(Signal::SIGTERM);
}

#[test]
fn sighup_to_the_tui_stops_the_motors() {
    // An SSH session that drops.
    tui_signal_stops_the_motors(Signal::SIGHUP);
}

#[test]
fn sigint_to_the_tui_stops_the_motors() {
    // `kill -INT`: in raw mode Ctrl-C is a key, but the signal can still come.
    tui_signal_stops_the_motors(Signal::SIGINT);
}

#[test]
fn ctrl_backslash_to_the_tui_stops_the_motors() {
    tui_signal_stops_the_motors(Signal::SIGQUIT);
}

/// The TUI on the brick, a step recorded, suspended by `suspend` (the Ctrl-Z key, or
/// SIGTSTP): the motors stopped and the log saved before it suspends; on SIGCONT it takes
/// the screen again on a new session, says the motors were stopped, and quits normally.
fn tui_suspends_with_the_motors_stopped(how: &str, suspend: impl Fn(&mut common::TuiInPty)) {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let args = common::tui_args(&brick.path, dir.path());
    let mut tui = common::TuiInPty::start(&args, None);
    std::thread::sleep(Duration::from_millis(1500));
    record_and_step(&mut tui, dir.path(), how);
    suspend(&mut tui);
    common::wait_suspended(tui.child.id(), how);
    let mut emu = brick.finish();
    assert_stopped(&mut emu, how);
    // The recording was closed whole before the suspension.
    let log = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "csv"))
        .unwrap();
    let rows = nxtscope::datalog::read_log(&log).unwrap();
    assert!(rows.iter().any(|r| r.pwm_pct != 0.0), "{how}: {rows:?}");
    assert!(log.with_extension("json").is_file(), "{how}: sidecar");
    // The brick serves again, and the TUI is continued.
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let server = std::thread::spawn(move || {
        emu.serve(&s).unwrap();
        emu
    });
    // `assert_stopped` ran the brick's clock 1.15 s ahead of the wall clock it serves
    // by: let the wall catch up, or its firmware would stand still.
    std::thread::sleep(Duration::from_millis(1300));
    tui.signal(Signal::SIGCONT);
    tui.wait_for(how, Duration::from_secs(10), |s| {
        s.join(" ")
            .contains("resumed after Ctrl-Z: the motors were stopped")
    });
    tui.keys(b"q");
    let (status, text) = tui.finish();
    assert!(
        status.success(),
        "{how}: {status}: {}",
        &text[text.len().saturating_sub(400)..]
    );
    assert!(
        text.contains("suspended (Ctrl-Z): the motors are stopped"),
        "{how}: {}",
        &text[text.len().saturating_sub(600)..]
    );
    stop.store(true, Ordering::Relaxed);
    let mut emu = server.join().unwrap();
    assert_stopped(&mut emu, how);
}

#[test]
fn ctrl_z_in_the_tui_stops_the_motors_then_suspends() {
    // In raw mode Ctrl-Z arrives as the byte 0x1a, a key event.
    tui_suspends_with_the_motors_stopped("Ctrl-Z", |t| t.keys(&[0x1a]));
}

#[test]
fn sigtstp_to_the_tui_stops_the_motors_then_suspends() {
    tui_suspends_with_the_motors_stopped("SIGTSTP", |t| t.signal(Signal::SIGTSTP));
}

#[test]
fn a_failed_reconnect_keeps_the_warning_that_the_motors_may_still_run() {
    // The link drops mid-step: the stop cannot reach the brick. R finds no brick, q quits:
    // the way out must still say that the motor may run, and not exit 0.
    let brick = Brick::start(EmulatorConfig {
        drop_after: Some(110),
        ..EmulatorConfig::default()
    });
    let dir = tempfile::tempdir().unwrap();
    let args = common::tui_args(&brick.path, dir.path());
    let mut tui = common::TuiInPty::start(&args, None);
    std::thread::sleep(Duration::from_millis(1000));
    tui.keys(b"2s");
    tui.wait_for("the brick error", Duration::from_secs(15), |s| {
        s.iter().any(|l| l.contains("no brick"))
    });
    tui.keys(b"R");
    tui.wait_for("the failed reconnect", Duration::from_secs(15), |s| {
        s.iter().any(|l| l.contains("reconnect failed"))
    });
    tui.keys(b"q");
    let (status, text) = tui.finish();
    assert_eq!(status.code(), Some(1), "{status}");
    let tail = &text[text.rfind("\x1b[?1049l").unwrap_or(0)..];
    assert!(tail.contains("may still run"), "{tail}");
}

#[test]
fn a_panic_on_another_thread_ends_a_run_with_the_motors_stopped() {
    // The binary's panic hook: a thread of its own panics 1 s into a 60 s run at 100 %.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.csv");
    let brick = Brick::start(EmulatorConfig::default());
    let mut child = Command::new(EXE)
        .args([
            "run",
            "step",
            "--power",
            "100",
            "--duration",
            "60",
            "--backend",
        ])
        .arg(format!("serial:{}", brick.path.display()))
        .arg("--out")
        .arg(&out)
        .env("NXTSCOPE_TEST_PANIC_THREAD_AFTER_S", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = common::wait_exit(&mut child, Duration::from_secs(15));
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("a panic on thread 'nxtscope-test-panic'")
            && err.contains("a panic on purpose"),
        "{err}"
    );
    // The motor ran until the panic, and every row up to it is in the log.
    let rows = nxtscope::datalog::read_log(&out).unwrap();
    assert!(
        rows.iter().any(|r| r.pwm_pct == 100.0),
        "the motor was driven"
    );
    let last = rows.last().map_or(0.0, |r| r.t_s);
    assert!(
        (0.9..5.0).contains(&last),
        "the run ended at the panic: {last} s"
    );
    let mut emu = brick.finish();
    assert_stopped(&mut emu, "a panic on another thread");
}

#[test]
fn a_panic_on_another_thread_ends_the_tui_with_the_motors_stopped() {
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let args = common::tui_args(&brick.path, dir.path());
    // SAFETY of the environment: the variable is read by the child only.
    let mut tui = {
        // SAFETY: set before the child is spawned, removed right after; the tests of
        // this binary that read it run the child, never this process.
        unsafe { std::env::set_var("NXTSCOPE_TEST_PANIC_THREAD_AFTER_S", "4") };
        let t = common::TuiInPty::start(&args, None);
        unsafe { std::env::remove_var("NXTSCOPE_TEST_PANIC_THREAD_AFTER_S") };
        t
    };
    std::thread::sleep(Duration::from_millis(1500));
    record_and_step(&mut tui, dir.path(), "a panic on another thread");
    let (status, text) = tui.finish();
    assert!(text.contains("\x1b[?1049l"), "terminal restored");
    assert_eq!(
        status.code(),
        Some(1),
        "{}",
        &text[text.len().saturating_sub(400)..]
    );
    assert!(
        text.contains("a panic on thread 'nxtscope-test-panic'")
            && text.contains("the TUI ended, the motors stopped"),
        "{}",
        &text[text.len().saturating_sub(400)..]
    );
    let mut emu = brick.finish();
    assert_stopped(&mut emu, "a panic on another thread, TUI");
}
