//! Tests that kill the mutants `cargo mutants` found surviving in the experiments of
//! docs/mutants-4.md (speed regulation, the position loop, the relay test). Each test says
//! which mutant(s) it kills and where its expected values come from: the experiment's
//! documented behaviour, the firmware's units, or the run's own CSV read independently.

mod common;

use common::{arg, run_json, run_text};

/// The column `name` of a datalog, as text, row by row.
fn column(csv: &str, name: &str) -> Vec<String> {
    let mut r = csv::Reader::from_path(csv).expect("the datalog");
    let col = r
        .headers()
        .expect("a header")
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    r.records()
        .map(|rec| rec.expect("a row")[col].to_string())
        .collect()
}

/// The sidecar's `params` of a run's JSON summary.
fn params(summary: &serde_json::Value) -> serde_json::Value {
    let path = summary["sidecar"].as_str().expect("a sidecar");
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("readable")).expect("JSON");
    side["params"].clone()
}

/// Kills speed_reg.rs `Mean::get` `>` → `>=`: with the wheel never held, the held mean
/// has no samples and is "-" (none), not the NaN of 0/0.
#[test]
fn speed_reg_without_a_hold_has_no_held_mean() {
    let dir = tempfile::tempdir().unwrap();
    let t = run_text(&[
        "run",
        "speed-reg",
        "--duration",
        "1",
        "--out",
        &arg(dir.path(), "s.csv"),
    ]);
    assert!(
        t.contains("wheel held: mean speed - deg/s, PWM up to - %"),
        "{t}"
    );
    assert!(!t.contains("NaN"), "{t}");
}

/// Kills speed_reg.rs and relay.rs `tick`'s `delete !` (`if !self.started`): the first
/// row, and only it, carries the start event ("start", "relay"); the command is sent from
/// the first tick.
#[test]
fn the_start_event_is_on_the_first_row_only() {
    let dir = tempfile::tempdir().unwrap();
    for (lab, event, extra) in [
        ("speed-reg", "start", vec!["--duration", "1"]),
        ("relay", "relay", vec![]),
    ] {
        let out = arg(dir.path(), &format!("{lab}.csv"));
        let mut a = vec!["run", lab, "--out", &out];
        a.extend(extra);
        run_json(&a);
        let events = column(&out, "event");
        assert_eq!(events[0], event, "{lab}");
        let n = events.iter().filter(|e| *e == event).count();
        assert_eq!(n, 1, "{lab}: {event} on {n} rows");
    }
}

/// Kills the `params -> Default::default()` mutants of speed_reg.rs, position.rs and
/// relay.rs: the sidecar says what the run ran with. Speed regulation's set-point is
/// the firmware's: 50 counts per 101 ms regulation period = 495.05 deg/s.
#[test]
fn the_sidecar_params_say_what_the_run_ran() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_json(&[
        "run",
        "speed-reg",
        "--speed",
        "50",
        "--duration",
        "1",
        "--out",
        &arg(dir.path(), "s.csv"),
    ]);
    let p = params(&v);
    assert_eq!(p["speed_pct"], 50, "{p}");
    assert_eq!(p["port"], "A", "{p}");
    let dps = p["setpoint_dps"].as_f64().unwrap();
    assert!((dps - 50.0 / 0.101).abs() < 1e-9, "{dps}");

    let v = run_json(&[
        "run",
        "position",
        "--kp",
        "0.7",
        "--kd",
        "0.03",
        "--d-on-measurement",
        "--d-filter",
        "0.01",
        "--setpoint",
        "90",
        "--duration",
        "1",
        "--out",
        &arg(dir.path(), "p.csv"),
    ]);
    let p = params(&v);
    assert_eq!(p["setpoint_deg"], 90.0, "{p}");
    assert_eq!(p["gains"]["kp"], 0.7, "{p}");
    assert_eq!(p["gains"]["kd"], 0.03, "{p}");
    assert_eq!(p["derivative_on"], "measurement", "{p}");
    assert_eq!(p["derivative_filter_s"], 0.01, "{p}");
    assert_eq!(
        p["output_limits_pct"],
        serde_json::json!([-100.0, 100.0]),
        "{p}"
    );

    let v = run_json(&[
        "run",
        "relay",
        "--hysteresis",
        "2",
        "--out",
        &arg(dir.path(), "r.csv"),
    ]);
    let p = params(&v);
    assert_eq!(p["port"], "A", "{p}");
    assert_eq!(p["relay"]["hysteresis_deg"], 2.0, "{p}");
    assert_eq!(p["relay"]["amplitude_pct"], 40.0, "{p}");
}

/// Kills position.rs `results`' `setpoint − angle` → `+`, `/`: a loop stopped before it
/// reached its set-point reports the error left, set-point minus the CSV's last angle.
#[test]
fn position_final_error_is_the_set_point_minus_the_last_angle() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "p.csv");
    let v = run_json(&[
        "run",
        "position",
        "--kp",
        "0.2",
        "--duration",
        "0.3",
        "--out",
        &out,
    ]);
    let angles = column(&out, "angle_deg");
    let last: f64 = angles.last().unwrap().parse().unwrap();
    assert!(last > 10.0 && last < 400.0, "the step is under way: {last}");
    assert_eq!(v["final_deg"].as_f64().unwrap(), last);
    assert_eq!(v["final_error_deg"].as_f64().unwrap(), 500.0 - last);
}

/// Kills cross_coupled.rs `summary_without`/`summary_with` → `None` and `RunTrace::push`'s
/// `t − t0` → `t + t0`: after both runs each has its E summary, the same as the run's
/// JSON results; and each run's E trace is timed from that run's own start (the first E
/// at its second sample, 0.02 s), the coupled run's too, which starts at run + rest =
/// 2.5 s into the experiment.
#[test]
fn cross_coupled_summaries_and_traces_are_each_runs_own() {
    use nxtscope::backend::sim::{SimBrick, SimConfig};
    use nxtscope::engine::{self, Clock, EngineConfig, MemorySink, SampleSink};
    use nxtscope::experiment::{CrossCoupledConfig, CrossCoupledExperiment};

    let mut exp = CrossCoupledExperiment::new(CrossCoupledConfig::default())
        .expect("valid")
        .keeping_traces();
    let total = exp.total_s();
    let mut brick = SimBrick::new(SimConfig::default()).expect("sim");
    let config = EngineConfig::new(0.02, total, Clock::Virtual);
    let mut mem = MemorySink::default();
    let report = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).expect("runs")
    };
    let (without, with) = (
        exp.summary_without().expect("independent run summarised"),
        exp.summary_with().expect("coupled run summarised"),
    );
    let r = &report.results;
    assert_eq!(r["without"]["e_rms_dps"].as_f64(), Some(without.e_rms_dps));
    assert_eq!(r["with"]["e_rms_dps"].as_f64(), Some(with.e_rms_dps));
    assert!(with.e_rms_dps < without.e_rms_dps);
    for (name, trace) in [("without", exp.e_without()), ("with", exp.e_with())] {
        let (t_first, _) = trace[0];
        let (t_last, _) = *trace.last().expect("E samples");
        assert!(
            (t_first - 0.02).abs() < 1e-9,
            "{name}: first E at {t_first}"
        );
        assert!(
            t_last <= 1.5 + 1e-9,
            "{name}: last E at {t_last} s into its run"
        );
    }
}

/// Kills cross_coupled.rs `results`' guard `without E rms > 0` → `true` and `params` →
/// `Default::default()`: at 0 % neither motor moves, E is 0 in both runs, and the ratio
/// of their RMS is undefined (none, not the NaN of 0/0); the sidecar holds the config.
#[test]
fn cross_coupled_at_rest_has_no_rms_ratio() {
    use nxtscope::backend::sim::{SimBrick, SimConfig};
    use nxtscope::engine::{self, Clock, EngineConfig, MemorySink, SampleSink};
    use nxtscope::experiment::{
        CrossCoupledConfig, CrossCoupledExperiment, Experiment, ExperimentResults,
    };

    let config = CrossCoupledConfig {
        power_pct: 0.0,
        ..CrossCoupledConfig::default()
    };
    let mut exp = CrossCoupledExperiment::new(config).expect("valid");
    let mut brick = SimBrick::new(SimConfig::default()).expect("sim");
    let run = EngineConfig::new(0.02, exp.total_s(), Clock::Virtual);
    let mut mem = MemorySink::default();
    {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut brick, &mut exp, &run, &mut sinks).expect("runs");
    }
    let ExperimentResults::CrossCoupled(r) = exp.results() else {
        panic!("cross-coupled results");
    };
    assert_eq!(r.without.expect("summarised").e_rms_dps, 0.0);
    assert_eq!(r.rms_ratio, None);
    let p = exp.params();
    assert_eq!(p["config"]["power_pct"], 0.0, "{p}");
    assert_eq!(p["config"]["k_l_pct_per_deg"], 1.0, "{p}");
    assert_eq!(p["ports"]["left"], "B", "{p}");
}

/// Kills cross_coupled.rs `record`'s `total − eps` → `+`, `/`: the experiment ends at its
/// total (1.5 s + 1 s + 1.5 s = 4 s), both motors coasting with the event "end" on its
/// last rows, and the phases start where the config puts them (1.5 s, 2.5 s).
#[test]
fn cross_coupled_phases_start_and_end_on_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "cc.csv");
    run_json(&["run", "cross-coupled", "--out", &out]);
    let (t, ev) = (column(&out, "t_s"), column(&out, "event"));
    let at = |event: &str| -> Vec<&str> {
        t.iter()
            .zip(&ev)
            .filter(|(_, e)| *e == event)
            .map(|(t, _)| t.as_str())
            .collect()
    };
    assert_eq!(at("end"), ["4", "4"]);
    assert_eq!(at("rest"), ["1.5", "1.5"]);
    assert_eq!(at("cross-coupled"), ["2.5", "2.5"]);
    assert_eq!(t.last().map(String::as_str), Some("4"));
}
