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

/// The nxtscope binary's TUI in a pseudo-terminal of 120×40, its screen drained on a
/// thread so that it never blocks on a full terminal.
pub struct TuiInPty {
    pub child: std::process::Child,
    master: std::fs::File,
    drain: std::thread::JoinHandle<Vec<u8>>,
}

impl TuiInPty {
    /// Start `nxtscope ARGS…`; with `panic_after_s`, the TUI panics on purpose then.
    pub fn start(args: &[String], panic_after_s: Option<f64>) -> TuiInPty {
        use std::io::Read;
        let winsize = nix::pty::Winsize {
            ws_row: 40,
            ws_col: 120,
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
        let drain = std::thread::spawn(move || {
            let mut buf = [0u8; 65536];
            let mut all = Vec::new();
            while let Ok(n) = reader.read(&mut buf) {
                if n == 0 {
                    break;
                }
                all.extend_from_slice(&buf[..n]);
            }
            all
        });
        TuiInPty {
            child,
            master,
            drain,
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

    /// Wait up to 10 s for the exit; the exit status and everything written to the
    /// terminal.
    pub fn finish(mut self) -> (std::process::ExitStatus, String) {
        let status = wait_exit(&mut self.child, std::time::Duration::from_secs(10));
        drop(self.master);
        let screen = self.drain.join().unwrap();
        (status, String::from_utf8_lossy(&screen).into_owned())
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
