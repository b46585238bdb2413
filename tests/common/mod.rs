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
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<nxtscope::backend::nxt::emulate::Emulator>>,
}

impl Brick {
    pub fn start(config: nxtscope::backend::nxt::emulate::EmulatorConfig) -> Brick {
        let mut emu = nxtscope::backend::nxt::emulate::Emulator::open(config).unwrap();
        let path = emu.path().to_path_buf();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let s = std::sync::Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            emu.serve(&s).unwrap();
            emu
        });
        Brick {
            path,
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
