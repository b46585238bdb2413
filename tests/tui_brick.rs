//! The TUI on the virtual brick, end to end: the nxtscope binary in a pseudo-terminal,
//! talking the real protocol to `nxtscope emulate`'s brick served from a thread of the
//! test, its screen read back as a person would see it (a vt100 terminal parses the
//! output). `d` on a brick, a link that drops while recording, and a brick opened
//! slowly while the screen goes on.

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::{Brick, assert_stopped};
use nxtscope::backend::nxt::emulate::EmulatorConfig;

/// The terminal's height (`TuiInPty` is 120×40).
const H: usize = 40;

fn has(s: &[String], text: &str) -> bool {
    s.iter().any(|l| l.contains(text))
}

/// The status and key lines and what is above them, as one string (a wrapped status
/// line read whole).
fn bottom(s: &[String]) -> String {
    s[H - 6..]
        .iter()
        .map(|l| l.trim())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The loop rate the header shows, in Hz.
fn header_rate_hz(s: &[String]) -> Option<f64> {
    let head = &s[0];
    let end = head.find(" Hz")?;
    head[..end].split_whitespace().last()?.parse().ok()
}

#[test]
fn d_on_the_virtual_brick_says_hold_it_by_hand_and_the_session_goes_on() {
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let mut tui = common::TuiInPty::start(&common::tui_args(&brick.path, dir.path()), None);
    // Mode 1: the firmware regulates the motor at 50 %.
    tui.wait_for("the loop's rate", Duration::from_secs(15), |s| {
        header_rate_hz(s).is_some_and(|r| r > 30.0)
    });
    tui.keys(b"1");
    tui.wait_for("mode 1 on a brick", Duration::from_secs(10), |s| {
        has(s, "Speed regulation") && has(s, "wheel free: hold it by hand")
    });
    std::thread::sleep(Duration::from_millis(1500));
    tui.keys(b"d");
    tui.wait_for("the simulator-only word", Duration::from_secs(5), |s| {
        bottom(s).contains("the simulator alone can hold the wheel: hold it by hand")
    });
    // No key offers what the brick cannot do.
    let keys_line = tui.screen()[H - 1].clone();
    assert!(
        keys_line.contains("↑↓ speed") && !keys_line.contains("d hold"),
        "{keys_line}"
    );
    let after_d = tui.written();
    // Two seconds on: the screen still updates, the loop still runs at its rate, the
    // motor still turns (the last second's speed in the panel), and no error came.
    std::thread::sleep(Duration::from_millis(2000));
    let s = tui.screen();
    assert!(tui.written() > after_d + 1000, "the screen goes on drawing");
    let rate = header_rate_hz(&s).expect("a rate in the header");
    assert!(rate > 30.0, "the loop runs: {rate} Hz\n{}", s.join("\n"));
    assert!(
        !has(&s, "brick error") && !has(&s, "no brick"),
        "{}",
        s.join("\n")
    );
    let speed_line = s
        .iter()
        .find(|l| l.contains("last second: speed"))
        .expect("the panel's speed");
    let speed: f64 = speed_line
        .split("last second: speed ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .expect(speed_line);
    assert!(speed > 300.0, "the regulated motor turns: {speed_line}");
    tui.keys(b"q");
    let (status, text) = tui.finish();
    assert!(status.success(), "{status}");
    assert!(text.contains("motors stopped"), "it says so on the way out");
    let mut emu = brick.finish();
    assert_stopped(&mut emu, "q after d");
}

/// Point `link` at `target` (atomically: a new link renamed over the old one).
fn point(link: &Path, target: &Path) {
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp).unwrap();
    std::fs::rename(&tmp, link).unwrap();
}

/// The datalogs (CSV) in `logs`, oldest name first.
fn csvs(logs: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(logs)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "csv"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn a_link_that_drops_while_recording_saves_the_log_and_r_starts_afresh() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let link = dir.path().join("nxt.link");
    // About 50 telegrams a second: the link drops some 5 s into the session.
    let first = Brick::start(EmulatorConfig {
        drop_after: Some(260),
        ..EmulatorConfig::default()
    });
    point(&link, &first.path);
    let mut tui = common::TuiInPty::start(&common::tui_args(&link, &logs), None);
    tui.wait_for("the loop's rate", Duration::from_secs(15), |s| {
        header_rate_hz(s).is_some_and(|r| r > 30.0)
    });
    tui.keys(b"w");
    tui.wait_for("recording", Duration::from_secs(5), |s| {
        s[0].contains("● REC")
    });
    // The drop: a read times out (1 s), the stop too (1 s), the engine ends.
    tui.wait_for("the brick error", Duration::from_secs(30), |s| {
        s[0].contains("no brick") && bottom(s).contains("R reconnects")
    });
    let s = tui.screen();
    assert!(s[0].contains("○ not recording"), "{}", s[0]);
    assert!(!s[0].contains("REC"), "{}", s[0]);
    let status = bottom(&s);
    assert!(status.contains("brick error"), "{status}");
    let saved = csvs(&logs);
    assert_eq!(saved.len(), 1, "{saved:?}");
    let name = saved[0].file_name().unwrap().to_string_lossy().to_string();
    assert!(
        status.contains("The recording is saved") && status.contains(&name),
        "the status line names the file: {status}"
    );
    // Whole rows, every one of them read back, and its sidecar says how many.
    let rows = nxtscope::datalog::read_log(&saved[0]).unwrap();
    assert!(rows.len() > 50, "{} rows", rows.len());
    assert!(status.contains(&format!("{} rows", rows.len())), "{status}");
    let side: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(nxtscope::datalog::sidecar_path(&saved[0])).unwrap(),
    )
    .unwrap();
    assert_eq!(side["results"]["samples"], rows.len() as u64);
    assert!(side["results"]["loop"]["overruns"].is_u64(), "{side}");
    // w does not pretend to record.
    tui.keys(b"w");
    tui.wait_for("w refused", Duration::from_secs(5), |s| {
        bottom(s).contains("no brick: R reconnects first")
    });
    assert!(!tui.screen()[0].contains("REC"));
    assert_eq!(csvs(&logs).len(), 1);

    // R while the brick is still silent: the reconnect fails, in words, and nothing
    // pretends to run or record.
    tui.keys(b"R");
    tui.wait_for("the failed reconnect", Duration::from_secs(15), |s| {
        bottom(s).contains("reconnect failed") && bottom(s).contains("R tries again")
    });
    let s = tui.screen();
    assert!(bottom(&s).contains("no reply"), "{}", bottom(&s));
    assert!(s[0].contains("no brick") && s[0].contains("○ not recording"));
    tui.keys(b"w");
    tui.wait_for("w refused again", Duration::from_secs(5), |s| {
        bottom(s).contains("no brick: R reconnects first")
    });
    assert_eq!(csvs(&logs).len(), 1);

    // The brick answers again (a fresh one on the same link); R reconnects, and the new
    // session records only when w asks.
    let second = Brick::start(EmulatorConfig::default());
    point(&link, &second.path);
    tui.keys(b"R");
    tui.wait_for("reconnected", Duration::from_secs(15), |s| {
        bottom(s).contains("reconnected to") && header_rate_hz(s).is_some_and(|r| r > 30.0)
    });
    let s = tui.screen();
    assert!(s[0].contains("○ not recording"), "{}", s[0]);
    assert_eq!(csvs(&logs).len(), 1, "nothing records before w");
    tui.keys(b"w");
    tui.wait_for("recording again", Duration::from_secs(5), |s| {
        s[0].contains("● REC")
    });
    std::thread::sleep(Duration::from_millis(1500));
    tui.keys(b"w");
    tui.wait_for("stopped", Duration::from_secs(5), |s| {
        s[0].contains("○ not recording") && bottom(s).contains("saved ")
    });
    let all = csvs(&logs);
    assert_eq!(all.len(), 2, "{all:?}");
    let fresh = all.iter().find(|p| **p != saved[0]).unwrap();
    let rows = nxtscope::datalog::read_log(fresh).unwrap();
    // 1.5 s at 50 Hz, give or take the keys' timing.
    assert!((40..=130).contains(&rows.len()), "{} rows", rows.len());
    assert!(nxtscope::datalog::sidecar_path(fresh).exists());
    let s = tui.screen();
    let fresh_name = fresh.file_name().unwrap().to_string_lossy().to_string();
    assert!(bottom(&s).contains(&fresh_name), "{}", bottom(&s));
    tui.keys(b"q");
    let (status, text) = tui.finish();
    assert!(status.success(), "{status}");
    assert!(text.contains("motors stopped"));
    let mut emu = second.finish();
    assert_stopped(&mut emu, "q after the reconnect");
    drop(first);
}

#[test]
fn a_period_the_link_cannot_hold_is_refused_before_the_terminal_is_taken() {
    // A Bluetooth-like link: 30 ms a round trip.
    let brick = Brick::start(EmulatorConfig {
        latency: Duration::from_millis(30),
        ..EmulatorConfig::default()
    });
    let dir = tempfile::tempdir().unwrap();
    let tui = common::TuiInPty::start(&common::tui_args(&brick.path, dir.path()), None);
    let (status, text) = tui.finish();
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(
        !text.contains("\x1b[?1049h"),
        "the terminal was not taken: {text:?}"
    );
    let e = text.trim();
    assert!(
        e.starts_with("nxtscope: error: Bluetooth round trip 3")
            && e.contains(" ms: a 20 ms loop cannot run here; use --period-ms ")
            && e.ends_with(", or USB"),
        "{e}"
    );
    // The period it names holds: 30 ms × 1.25, in whole 5 ms.
    let named: f64 = e
        .split("--period-ms ")
        .nth(1)
        .and_then(|t| t.split(',').next())
        .and_then(|v| v.parse().ok())
        .expect(e);
    assert!((40.0..=50.0).contains(&named), "{e}");
    // Nothing was driven.
    let mut emu = brick.finish();
    assert_stopped(&mut emu, "refused");
}

#[test]
fn the_screen_answers_keys_while_a_slow_brick_is_being_opened() {
    // Ctrl-Z, then `fg`: the TUI opens a new session on the brick, whose replies now
    // take 0.7 s each. The screen must go on meanwhile: `?` opens the help before the
    // brick has answered enough to be opened.
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let args = common::tui_args(&brick.path, dir.path());
    let mut tui = common::TuiInPty::start(&args, None);
    tui.wait_for("the TUI", Duration::from_secs(10), |s| {
        has(s, "Position PID")
    });
    tui.signal(nix::sys::signal::Signal::SIGTSTP);
    common::wait_suspended(tui.child.id(), "Ctrl-Z");
    brick
        .latency_us
        .store(700_000, std::sync::atomic::Ordering::Relaxed);
    tui.signal(nix::sys::signal::Signal::SIGCONT);
    tui.wait_for("opening", Duration::from_secs(5), |s| {
        bottom(s).contains(&format!("opening serial:{}", brick.path.display()))
    });
    let asked = std::time::Instant::now();
    tui.keys(b"?");
    tui.wait_for("the help while opening", Duration::from_secs(2), |s| {
        s.iter().take(3).any(|l| l.contains("help 1–"))
    });
    // A reply takes 0.7 s and opening takes a dozen: the help came first.
    assert!(
        asked.elapsed() < Duration::from_millis(1500),
        "{:?}",
        asked.elapsed()
    );
    assert!(!bottom(&tui.screen()).contains("resumed after Ctrl-Z"));
    // The brick answers at once again: the open completes, the help closes on a key.
    brick
        .latency_us
        .store(0, std::sync::atomic::Ordering::Relaxed);
    tui.keys(b"x");
    tui.wait_for("the resumed session", Duration::from_secs(15), |s| {
        bottom(s).contains("resumed after Ctrl-Z: the motors were stopped")
    });
    tui.keys(b"q");
    let (status, _) = tui.finish();
    assert!(status.success(), "{status}");
    let mut emu = brick.finish();
    assert_stopped(&mut emu, "after the slow open");
}

#[test]
fn without_a_terminal_the_tui_says_so_and_leaves_the_brick_stopped() {
    // `ssh host nxtscope` without -t, or `nxtscope </dev/null | cat`: no panic (exit 101
    // once), but the reason and what to do (exit 2), the brick it had opened left stopped.
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_nxtscope"))
        .args(common::tui_args(&brick.path, dir.path()))
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    // A usage error, as a bad argument is.
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("nxtscope needs a terminal, and its input is not one")
            && err.contains("ssh -t host nxtscope"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "nothing drawn on a pipe");
    // `nxtscope | cat` in a terminal: the keys come from a pty, the output goes to a pipe.
    let pty = nix::pty::openpty(None, None).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_nxtscope"))
        .args(common::tui_args(&brick.path, dir.path()))
        .stdin(std::fs::File::from(pty.slave))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("its output is not one"), "{err}");
    assert!(out.stdout.is_empty(), "nothing drawn on a pipe");
    drop(pty.master);
    let mut emu = brick.finish();
    assert_stopped(&mut emu, "no terminal");
}
