//! The TUI on the virtual brick, end to end: the nxtscope binary in a pseudo-terminal,
//! talking the real protocol to `nxtscope emulate`'s brick served from a thread of the
//! test, its screen read back as a person would see it (the terminal's output replayed
//! into a grid of cells). `d` on a brick, and a link that drops while recording.

mod common;

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::Brick;
use nxtscope::backend::nxt::emulate::{Emulator, EmulatorConfig};
use nxtscope::backend::{Backend, Port, RunState};

const W: usize = 120;
const H: usize = 40;

/// Enough of a terminal to see what the TUI drew: cursor moves, clears and text (SGR
/// colours and modes are ignored).
struct Vt {
    grid: Vec<Vec<char>>,
    row: usize,
    col: usize,
    state: VtState,
    params: String,
    utf8: Vec<u8>,
}

#[derive(Clone, Copy, PartialEq)]
enum VtState {
    Ground,
    Esc,
    Csi,
    Osc,
    OscEsc,
}

impl Vt {
    fn new() -> Vt {
        Vt {
            grid: vec![vec![' '; W]; H],
            row: 0,
            col: 0,
            state: VtState::Ground,
            params: String::new(),
            utf8: Vec::new(),
        }
    }

    fn put(&mut self, c: char) {
        if self.row < H && self.col < W {
            self.grid[self.row][self.col] = c;
        }
        self.col += 1;
    }

    fn csi(&mut self, end: u8) {
        let nums: Vec<usize> = self
            .params
            .trim_start_matches('?')
            .split(';')
            .map(|p| p.parse().unwrap_or(0))
            .collect();
        let n = |i: usize| nums.get(i).copied().unwrap_or(0);
        match end {
            b'H' | b'f' => {
                self.row = n(0).max(1) - 1;
                self.col = n(1).max(1) - 1;
            }
            b'G' => self.col = n(0).max(1) - 1,
            b'C' => self.col += n(0).max(1),
            b'J' if self.params.is_empty() || n(0) >= 2 => {
                self.grid = vec![vec![' '; W]; H];
            }
            b'K' if self.row < H => {
                for c in self.col.min(W)..W {
                    self.grid[self.row][c] = ' ';
                }
            }
            _ => {}
        }
    }

    fn feed(&mut self, bytes: &[u8]) {
        for &b in bytes {
            match self.state {
                VtState::Ground if !self.utf8.is_empty() || b >= 0x80 => {
                    self.utf8.push(b);
                    match std::str::from_utf8(&self.utf8) {
                        Ok(s) => {
                            let c = s.chars().next().unwrap_or(' ');
                            self.utf8.clear();
                            self.put(c);
                        }
                        Err(e) if e.error_len().is_some() => self.utf8.clear(),
                        Err(_) => {}
                    }
                }
                VtState::Ground => match b {
                    0x1b => self.state = VtState::Esc,
                    b'\r' => self.col = 0,
                    b'\n' => self.row = (self.row + 1).min(H - 1),
                    0x08 => self.col = self.col.saturating_sub(1),
                    0x20..=0x7e => self.put(char::from(b)),
                    _ => {}
                },
                VtState::Esc => {
                    self.state = match b {
                        b'[' => {
                            self.params.clear();
                            VtState::Csi
                        }
                        b']' => VtState::Osc,
                        _ => VtState::Ground,
                    }
                }
                VtState::Csi => {
                    if (0x40..=0x7e).contains(&b) {
                        self.csi(b);
                        self.state = VtState::Ground;
                    } else {
                        self.params.push(char::from(b));
                    }
                }
                VtState::Osc => match b {
                    0x07 => self.state = VtState::Ground,
                    0x1b => self.state = VtState::OscEsc,
                    _ => {}
                },
                VtState::OscEsc => self.state = VtState::Ground,
            }
        }
    }

    fn lines(&self) -> Vec<String> {
        self.grid.iter().map(|r| r.iter().collect()).collect()
    }
}

/// The nxtscope TUI in a 120×40 pseudo-terminal whose screen can be read while it runs.
struct Tui {
    child: std::process::Child,
    master: std::fs::File,
    out: Arc<Mutex<Vec<u8>>>,
    drain: Option<std::thread::JoinHandle<()>>,
    vt: Vt,
    fed: usize,
}

impl Tui {
    fn start(args: &[String]) -> Tui {
        let winsize = nix::pty::Winsize {
            ws_row: H as u16,
            ws_col: W as u16,
            ws_xpixel: 0,
            ws_ypixel: 0,
        };
        let pty = nix::pty::openpty(&winsize, None).unwrap();
        let slave = std::fs::File::from(pty.slave);
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_nxtscope"));
        let child = cmd
            .args(args)
            .stdin(slave.try_clone().unwrap())
            .stdout(slave.try_clone().unwrap())
            .stderr(slave)
            .spawn()
            .unwrap();
        // The builder holds the slave side: dropped, so that the drain sees the end.
        drop(cmd);
        let master = std::fs::File::from(pty.master);
        let mut reader = master.try_clone().unwrap();
        let out = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&out);
        let drain = std::thread::spawn(move || {
            let mut buf = [0u8; 65536];
            while let Ok(n) = reader.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock().unwrap().extend_from_slice(&buf[..n]);
            }
        });
        Tui {
            child,
            master,
            out,
            drain: Some(drain),
            vt: Vt::new(),
            fed: 0,
        }
    }

    fn keys(&mut self, keys: &[u8]) {
        self.master.write_all(keys).unwrap();
    }

    /// The screen now, one string a row.
    fn screen(&mut self) -> Vec<String> {
        let out = self.out.lock().unwrap();
        self.vt.feed(&out[self.fed..]);
        self.fed = out.len();
        drop(out);
        self.vt.lines()
    }

    /// Bytes the TUI has written so far.
    fn written(&self) -> usize {
        self.out.lock().unwrap().len()
    }

    /// Wait up to `limit` for the screen to satisfy `ok`; the screen it had.
    fn wait_for(&mut self, what: &str, limit: Duration, ok: impl Fn(&[String]) -> bool) {
        let start = Instant::now();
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
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Wait for the exit; its status and everything written after the screen.
    fn finish(mut self) -> (std::process::ExitStatus, String) {
        let status = common::wait_exit(&mut self.child, Duration::from_secs(15));
        if let Some(d) = self.drain.take() {
            // The drain ends when the terminal's last writer is gone.
            let _ = d.join();
        }
        let out = self.out.lock().unwrap();
        (status, String::from_utf8_lossy(&out).into_owned())
    }
}

impl Drop for Tui {
    fn drop(&mut self) {
        // A test that failed must not leave the TUI running.
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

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

/// Every motor is stopped: coast commanded (power 0, idle), and a second later the
/// wheels stand still.
fn assert_stopped(emu: &mut Emulator, how: &str) {
    for port in Port::ALL {
        let st = emu.sim_mut().read_port(port).unwrap();
        assert_eq!(st.command.power_pct, 0, "{how}: port {port} power");
        assert_eq!(st.command.run_state, RunState::Idle, "{how}: port {port}");
    }
    let t = emu.sim().now_s() + 1.0;
    emu.sim_mut().advance_to(t).unwrap();
    for port in Port::ALL {
        let v = emu.sim().true_speed_dps(port);
        assert!(v.abs() < 1.0, "{how}: port {port} still turns at {v} deg/s");
    }
}

fn args(link: &Path, logs: &Path) -> Vec<String> {
    vec![
        "--backend".to_string(),
        format!("serial:{}", link.display()),
        "--logs".to_string(),
        logs.display().to_string(),
    ]
}

#[test]
fn d_on_the_virtual_brick_says_hold_it_by_hand_and_the_session_goes_on() {
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let mut tui = Tui::start(&args(&brick.path, dir.path()));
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
    let mut tui = Tui::start(&args(&link, &logs));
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
    let tui = Tui::start(&args(&brick.path, dir.path()));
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
