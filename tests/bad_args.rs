//! Issue 15, "bad arguments write nothing": every check that can be made before a run is
//! made before the brick moves or a file is made, with a message that names the option
//! and its range; negative numbers are read as values (`--ku -5`), then refused by range.

mod common;

use common::{arg, run_err};

/// `run ARGS… --out DIR/x.csv` fails with a message holding every piece of `says`, and
/// leaves the folder empty (no datalog, no sidecar).
fn refused_before_anything(args: &[&str], says: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "x.csv");
    let mut argv = vec!["run"];
    argv.extend_from_slice(args);
    argv.extend_from_slice(&["--out", &out]);
    let msg = run_err(&argv);
    for s in says {
        assert!(msg.contains(s), "{args:?}: {msg:?} should say {s:?}");
    }
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "{args:?} wrote {left:?}: {msg}");
}

#[test]
fn a_run_too_long_or_not_positive_writes_no_file() {
    // 24 h is the longest run nxtscope records (engine::MAX_DURATION_S).
    refused_before_anything(
        &["position", "--duration", "1e12"],
        &["--duration", "86400 s (24 h)"],
    );
    refused_before_anything(
        &["position", "--duration", "-1"],
        &["--duration", "positive"],
    );
    refused_before_anything(&["step", "--duration", "0"], &["--duration", "positive"]);
}

#[test]
fn gains_outside_the_labs_ranges_write_no_file() {
    // pid::LAB_GAIN_RANGES: Kp 0 … 100 %/deg, Ki 0 … 1000 %/(deg·s), Kd 0 … 10 %·s/deg.
    refused_before_anything(
        &["position", "--kp", "-1"],
        &["--kp", "0 … 100 %/deg", "away from the set-point"],
    );
    refused_before_anything(&["validate", "--kp", "1e9"], &["--kp", "0 … 100"]);
    refused_before_anything(&["position", "--ki", "2000"], &["--ki", "0 … 1000"]);
    refused_before_anything(&["validate", "--kd", "NaN"], &["--kd", "0 … 10"]);
    // The edges are gains like any other.
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "edge.csv");
    let v = common::run_json(&[
        "run",
        "position",
        "--kp",
        "100",
        "--ki",
        "0",
        "--kd",
        "10",
        "--duration",
        "0.1",
        "--out",
        &out,
    ]);
    assert_eq!(v["samples"], 6, "{v}");
}

#[test]
fn a_bad_spec_band_or_step_writes_no_file() {
    refused_before_anything(
        &["position", "--max-overshoot", "-5"],
        &["overshoot limit", "-5"],
    );
    refused_before_anything(&["position", "--band", "2"], &["settling band", "got 2"]);
    refused_before_anything(&["identify", "--power", "0"], &["0 % excites nothing"]);
    refused_before_anything(
        &["speed-identify", "--power", "0"],
        &["0 % excites nothing"],
    );
}

#[test]
fn negative_numbers_are_values() {
    // Read as the value of --ku, then refused for its range (not "unexpected argument").
    let msg = run_err(&["tune", "--ku", "-5", "--tu", "0.2"]);
    assert!(msg.contains("Ku must be a finite number > 0"), "{msg}");
    // A negative set-point and coefficient are what they say.
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "down.csv");
    let v = common::run_json(&["run", "position", "--setpoint", "-90", "--out", &out]);
    assert_eq!(v["final_deg"], -90.0, "{v}");
    let v = common::run_json(&["c2d", "--num", "-1", "--den", "1,2", "--ts", "0.02"]);
    // ZOH of −1/(s + 2) at 0.02 s: num −(1 − e^{−0.04})/2 = −0.0196053.
    let b0 = v["num"][0].as_f64().unwrap();
    assert!((b0 + (1.0 - (-0.04f64).exp()) / 2.0).abs() < 1e-9, "{v}");
}

#[test]
fn the_tuis_profile_is_the_simulators_alone() {
    use clap::Parser;
    let cli = nxtscope::cli::Cli::try_parse_from(["nxtscope", "--profile", "paper001"]).unwrap();
    assert_eq!(cli.tui.profile, Some(nxtscope::cli::ProfileName::Paper001));
    // On a brick it is refused before the terminal is taken, with the reason.
    let cli = nxtscope::cli::Cli::try_parse_from([
        "nxtscope",
        "--profile",
        "paper001",
        "--backend",
        "serial:/dev/null",
    ])
    .unwrap();
    let e = nxtscope::cli::run(cli, &mut Vec::new())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--profile is only for the simulator"), "{e}");
    assert!(e.contains("the motor is the one on the brick"), "{e}");
}
