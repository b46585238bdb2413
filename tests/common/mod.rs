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
