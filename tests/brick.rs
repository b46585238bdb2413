//! Runs on a brick, honestly: `nxtscope run` against the virtual brick over a
//! pseudo-terminal goes on the wall clock whatever the flags say, measures the link and
//! refuses a period it cannot hold, counts overruns, and refuses what only the
//! simulator can do, naming the option.

mod common;

use std::time::{Duration, Instant};

use common::{Brick, run_err, run_json};
use nxtscope::backend::nxt::emulate::{EmulatorConfig, LinkProfile};

fn serial(brick: &Brick) -> String {
    format!("serial:{}", brick.path.display())
}

/// Lab 2 (`run position --kp 1 --kd 0.02`, 500°) for 3 s into `dir/name`, with `extra`
/// options (the backend, the period, …): its JSON summary.
fn lab2(dir: &std::path::Path, name: &str, extra: &[&str]) -> serde_json::Value {
    let out = common::arg(dir, name);
    let mut argv = vec![
        "run",
        "position",
        "--kp",
        "1",
        "--kd",
        "0.02",
        "--duration",
        "3",
        "--out",
        &out,
    ];
    argv.extend_from_slice(extra);
    run_json(&argv)
}

/// The same lab 2 run in virtual time on the simulator at `period_ms`, its commands
/// delayed by `delay_ms` as a link delays them.
fn on_sim(dir: &std::path::Path, name: &str, period_ms: &str, delay_ms: u32) -> serde_json::Value {
    lab2(
        dir,
        name,
        &[
            "--period-ms",
            period_ms,
            "--link-delay-ms",
            &delay_ms.to_string(),
        ],
    )
}

#[test]
fn a_run_on_a_brick_goes_on_the_wall_clock_without_being_asked() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let start = Instant::now();
    let v = lab2(dir.path(), "brick.csv", &["--backend", &serial(&brick)]);
    let wall_s = start.elapsed().as_secs_f64();
    // 3 s of run take 3 s: the brick lives in real time, so the run does too.
    assert!(wall_s >= 3.0, "a 3 s run took {wall_s:.3} s of wall time");
    assert_eq!(v["realtime"], true, "{v}");
    let final_deg = v["final_deg"].as_f64().unwrap();
    assert!((final_deg - 500.0).abs() <= 2.0, "final angle {final_deg}");
    // 151 ticks of 20 ms (t = 0 … 3 s), give or take a skipped late one.
    let samples = v["samples"].as_u64().unwrap();
    assert!((145..=151).contains(&samples), "{samples} samples");
    // The link was measured before the run, and the summary and sidecar say so.
    assert_eq!(v["link_check"]["kind"], "bluetooth", "{v}");
    assert!(v["link_check"]["min_period_ms"].as_f64().unwrap() <= 20.0);
    assert!(v["loop"]["overruns"].is_u64(), "{v}");
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("brick.json")).unwrap())
            .unwrap();
    assert_eq!(side["realtime"], true);
    assert!(side["seed"].is_null(), "a brick has no seed: {side}");
    assert!(side["results"]["loop"]["worst_late_ms"].is_f64(), "{side}");

    // The same step on the simulator, in virtual time.
    let sim = on_sim(dir.path(), "sim.csv", "20", 0);
    for key in ["rise_time_s", "settling_time_s"] {
        let (b, s) = (
            v["step"][key].as_f64().unwrap(),
            sim["step"][key].as_f64().unwrap(),
        );
        assert!((b - s).abs() <= 0.1 * s, "{key}: brick {b} vs sim {s}");
    }
}

#[test]
fn the_readable_summary_says_wall_clock_brick() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let argv = [
        "nxtscope",
        "run",
        "step",
        "--power",
        "50",
        "--backend",
        &serial(&brick),
        "--duration",
        "0.5",
        "--out",
        &common::arg(dir.path(), "s.csv"),
    ];
    use clap::Parser;
    let parsed = nxtscope::cli::Cli::try_parse_from(argv).unwrap();
    let mut out = Vec::new();
    nxtscope::cli::run(parsed, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert!(text.contains("s of wall clock (brick)"), "{text}");
    assert!(text.contains("overruns: "), "{text}");
    assert!(text.contains("link check: Bluetooth round trip"), "{text}");
}

#[test]
fn a_slow_link_refuses_a_20_ms_loop_naming_the_period_it_holds() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig {
        link_profile: LinkProfile::Bluetooth,
        ..EmulatorConfig::default()
    });
    let dir = tempfile::tempdir().unwrap();
    let out = common::arg(dir.path(), "refused.csv");
    let e = run_err(&[
        "run",
        "position",
        "--backend",
        &serial(&brick),
        "--duration",
        "2",
        "--out",
        &out,
    ]);
    // The Bluetooth profile's 30 ms a reply and the pty's fraction of a ms (more on a
    // loaded machine):
    // 40 ms holds, 20 ms does not.
    let (rtt, rest) = e
        .strip_prefix("Bluetooth round trip ")
        .and_then(|r| r.split_once(" ms: a 20 ms loop cannot run here; use --period-ms "))
        .unwrap_or_else(|| panic!("{e}"));
    let rtt: f64 = rtt.parse().unwrap();
    // At least the profile's 30 ms; a loaded machine (a CI neighbour, a build) adds to
    // the pty's share, so the upper bound is loose: it only catches a wrong unit.
    assert!((30.0..=60.0).contains(&rtt), "{e}");
    let (period, tail) = rest.split_once(", or USB").unwrap_or_else(|| panic!("{e}"));
    let period: f64 = period.parse().unwrap();
    // The period named is p90 × 1.25 rounded up to 5 ms: above the round trip, whole
    // 5 ms, and on an idle machine 40 or 45 ms.
    assert!(
        period > rtt && period % 5.0 == 0.0 && period <= 2.0 * rtt + 10.0,
        "{e}"
    );
    assert_eq!(tail, "");
    // Refused before anything was written.
    assert!(!std::path::Path::new(&out).exists());
}

#[test]
fn auto_picks_the_period_the_link_holds_and_the_step_agrees_with_the_simulator() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig {
        link_profile: LinkProfile::Bluetooth,
        ..EmulatorConfig::default()
    });
    let dir = tempfile::tempdir().unwrap();
    let v = lab2(
        dir.path(),
        "auto.csv",
        &["--backend", &serial(&brick), "--period-ms", "auto"],
    );
    // The smallest period over 30 ms round trips: the check's p90 × 1.25 rounded up to
    // 5 ms, which is 40 ms (up to 60 on a loaded machine, whose round trips stretch).
    let period = v["period_ms"].as_f64().unwrap();
    assert_eq!(
        Some(period),
        v["link_check"]["min_period_ms"].as_f64(),
        "{v}"
    );
    assert!(
        (40.0..=60.0).contains(&period) && period % 5.0 == 0.0,
        "{v}"
    );
    assert_eq!(v["period_auto"], true);
    // A reading's reply comes 30 ms after the brick sampled it, and so does the output
    // computed from it: the simulator at the same period, with the link's delay, is the
    // loop that ran. (Without the delay it settles in 0.64 s with no overshoot; with
    // it, 0.80 s and 3.4 %: what a Bluetooth link costs a 40 ms loop.)
    let delay_ms = v["link"]["rtt_ms_p50"].as_f64().unwrap().round() as u32;
    assert!((30..=34).contains(&delay_ms), "{v}");
    let sim = on_sim(dir.path(), "sim40.csv", &period.to_string(), delay_ms);
    for key in ["rise_time_s", "settling_time_s"] {
        let (b, s) = (
            v["step"][key].as_f64().unwrap(),
            sim["step"][key].as_f64().unwrap(),
        );
        assert!(
            (b - s).abs() <= 0.1 * s,
            "{key}: brick {b} vs sim {s} at {period} ms"
        );
    }
    let (ob, os) = (
        v["step"]["overshoot_pct"].as_f64().unwrap(),
        sim["step"]["overshoot_pct"].as_f64().unwrap(),
    );
    // Overshoot in percentage points (it is near 0 on both).
    assert!(
        (ob - os).abs() <= 1.0,
        "overshoot brick {ob} % vs sim {os} %"
    );
    // The period the link holds: (almost) no tick late — a loaded test machine may
    // starve a few.
    let overruns = v["loop"]["overruns"].as_u64().unwrap();
    let ticks = v["samples"].as_u64().unwrap();
    assert!(
        overruns * 20 <= ticks,
        "{overruns} overruns in {ticks} ticks: {v}"
    );
}

#[test]
fn what_only_the_simulator_has_is_refused_on_a_brick_by_name() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig::default());
    let b = serial(&brick);
    let e = run_err(&["run", "speed-reg", "--backend", &b, "--hold", "3..3.5"]);
    assert_eq!(
        e,
        format!("--hold is only for the simulator, not for --backend {b}: hold the wheel by hand")
    );
    let e = run_err(&[
        "run",
        "position",
        "--backend",
        &b,
        "--battery",
        "7.2",
        "--seed",
        "3",
        "--friction",
    ]);
    assert_eq!(
        e,
        format!(
            "--friction, --battery, --seed are only for the simulator, not for --backend {b}: \
             --friction (a real motor has its own); --battery (the brick's battery is measured); \
             --seed (a brick has no simulated noise to seed)"
        )
    );
    for (flag, value) in [("--noise-deg", "0.5"), ("--profile", "paper001")] {
        let e = run_err(&["run", "step", "--backend", &b, flag, value]);
        assert!(
            e.starts_with(&format!("{flag} is only for the simulator")),
            "{e}"
        );
    }
}

#[test]
fn overruns_are_counted_when_the_link_slows_down_mid_run() {
    let _one_at_a_time = common::realtime_lock();
    use std::sync::atomic::Ordering;
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let latency = std::sync::Arc::clone(&brick.latency_us);
    // 1 s into the 3 s run, every reply starts to take 35 ms: more than the 20 ms tick.
    let slow = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(1000));
        latency.store(35_000, Ordering::Relaxed);
    });
    let v = lab2(dir.path(), "slow.csv", &["--backend", &serial(&brick)]);
    slow.join().unwrap();
    // Measured fast before the run: 20 ms was allowed.
    assert_eq!(v["period_ms"], 20.0);
    // From 1 s on, each tick takes a 35 ms round trip: about 2 s / 35 ms ≈ 57 late ticks,
    // each more than half a period late, the worst by at least the extra 15 ms.
    let overruns = v["loop"]["overruns"].as_u64().unwrap();
    assert!((40..=70).contains(&overruns), "{overruns} overruns: {v}");
    let worst = v["loop"]["worst_late_ms"].as_f64().unwrap();
    assert!(worst >= 15.0, "worst {worst} ms late");
    // The run kept its length: late ticks are not made up, they are skipped.
    let end = v["duration_s"].as_f64().unwrap();
    assert!((3.0..3.1).contains(&end), "ended at {end} s");
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("slow.json")).unwrap())
            .unwrap();
    assert_eq!(side["results"]["loop"]["overruns"], overruns);
}

#[test]
fn cross_coupled_and_lab_1_on_a_brick_match_the_simulator() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let run = |backend: &str, exp: &[&str], name: &str| {
        let out = common::arg(dir.path(), name);
        let mut argv = vec!["run"];
        argv.extend_from_slice(exp);
        argv.extend_from_slice(&["--backend", backend, "--out", &out]);
        run_json(&argv)
    };
    let b = serial(&brick);
    // Paper 001's two motors, B and C, read together in one round trip each tick (at one
    // instant, as the simulator reads them), and each re-armed by its dead-man.
    let on_brick = run(&b, &["cross-coupled"], "cc-brick.csv");
    let on_sim = run("sim", &["cross-coupled"], "cc-sim.csv");
    let e = |v: &serde_json::Value, key: &str| v[key]["e_rms_dps"].as_f64().unwrap();
    // Without coupling E is the two motors' difference in gain: the same on both.
    let (wb, ws) = (e(&on_brick, "without"), e(&on_sim, "without"));
    assert!(
        (wb - ws).abs() <= 0.15 * ws,
        "without: E rms {wb} on the brick, {ws} on the sim"
    );
    // With it, E is what is left of that (0.30 of it on the simulator); on the wall clock
    // the ticks' jitter adds to the 50 deg/s steps of a 1° encoder over 20 ms, run to
    // run (8 to 12 deg/s measured on a loaded machine).
    let (cb, cs) = (e(&on_brick, "with"), e(&on_sim, "with"));
    assert!(
        cb <= 0.45 * wb,
        "with: E rms {cb} on the brick against {wb} without"
    );
    assert!(
        (cb - cs).abs() <= 0.4 * cs,
        "with: E rms {cb} on the brick, {cs} on the sim"
    );
    // The runs start from a RotationCount the firmware has really reset: both motors
    // read 0 at the first tick (a read sooner than the firmware's next ms would not).
    let rows = nxtscope::datalog::read_log(&dir.path().join("cc-brick.csv")).unwrap();
    assert!(
        rows[..2].iter().all(|r| r.angle_deg == 0.0),
        "{:?}",
        &rows[..2]
    );
    assert_eq!(on_brick["link_check"]["ports"], 2);

    // Lab 1: the firmware's regulation at 50 is the simulator's, dead-man or not.
    let sb = run(
        &b,
        &["speed-reg", "--speed", "50", "--duration", "3"],
        "sr-brick.csv",
    );
    let ss = run(
        "sim",
        &["speed-reg", "--speed", "50", "--duration", "3"],
        "sr-sim.csv",
    );
    let (vb, vs) = (
        sb["free_mean_speed_dps"].as_f64().unwrap(),
        ss["free_mean_speed_dps"].as_f64().unwrap(),
    );
    assert!(
        (vb - vs).abs() <= 0.01 * vs,
        "lab 1: {vb} deg/s on the brick, {vs} on the sim"
    );
}

#[test]
fn b_and_c_cost_one_round_trip_on_bluetooth() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig {
        link_profile: LinkProfile::Bluetooth,
        ..EmulatorConfig::default()
    });
    let dir = tempfile::tempdir().unwrap();
    let e = run_err(&[
        "run",
        "cross-coupled",
        "--backend",
        &serial(&brick),
        "--out",
        &common::arg(dir.path(), "cc.csv"),
    ]);
    // Two ports, one READ IO MAP: the period is the one-port one (40 ms, 45 on a loaded
    // machine), not twice it.
    assert!(
        e.contains("a 20 ms loop cannot run here; use --period-ms 40, or USB")
            || e.contains("a 20 ms loop cannot run here; use --period-ms 45, or USB"),
        "{e}"
    );
}

#[test]
fn a_run_after_a_run_starts_from_zero_on_the_same_brick() {
    let _one_at_a_time = common::realtime_lock();
    // The brick keeps its motors' counts between clients; each run resets RotationCount
    // and must not read the old count in its first tick (the reset is the firmware's
    // next millisecond's work).
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let first = lab2(dir.path(), "first.csv", &["--backend", &serial(&brick)]);
    let second = lab2(dir.path(), "second.csv", &["--backend", &serial(&brick)]);
    let rows = nxtscope::datalog::read_log(&dir.path().join("second.csv")).unwrap();
    assert_eq!(
        rows[0].angle_deg, 0.0,
        "the second run started at {}°",
        rows[0].angle_deg
    );
    assert!(
        rows.iter().all(|r| r.speed_dps.abs() < 1500.0),
        "an impossible speed"
    );
    for key in ["rise_time_s", "settling_time_s"] {
        let (a, b) = (
            first["step"][key].as_f64().unwrap(),
            second["step"][key].as_f64().unwrap(),
        );
        assert!((a - b).abs() <= 0.1 * a, "{key}: {a} then {b}");
    }
}

/// The sidecar of `csv`, once it is there (a TUI recording's is written on a thread).
fn sidecar_of(csv: &std::path::Path) -> serde_json::Value {
    let side = nxtscope::datalog::sidecar_path(csv);
    let start = Instant::now();
    while !side.exists() {
        assert!(start.elapsed() < Duration::from_secs(10), "no sidecar");
        std::thread::sleep(Duration::from_millis(20));
    }
    serde_json::from_str(&std::fs::read_to_string(&side).unwrap()).unwrap()
}

#[test]
fn a_brick_says_its_firmware_in_every_sidecar_and_the_report_names_it() {
    use nxtscope::session::{Session, SessionConfig};
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    // The stock firmware 1.29 (FIRMWAREVERSION 0x011D), protocol 1.124, as it answers.
    let said = serde_json::json!({ "firmware": "1.29", "protocol": "1.124" });
    // A CLI run: lab 2's step and lab 3's open-loop step.
    lab2(dir.path(), "step.csv", &["--backend", &serial(&brick)]);
    let ident = common::arg(dir.path(), "ident.csv");
    let id = run_json(&[
        "run",
        "identify",
        "--duration",
        "2.5",
        "--backend",
        &serial(&brick),
        "--out",
        &ident,
    ]);
    for csv in ["step.csv", "ident.csv"] {
        let side = sidecar_of(&dir.path().join(csv));
        assert_eq!(side["firmware"], said, "{csv}: {side}");
    }
    // A TUI recording on the same brick.
    let session = Session::start(
        Box::new(brick.connect()),
        SessionConfig {
            port: nxtscope::backend::Port::A,
            period_s: 0.02,
            gains: nxtscope::tui::START_GAINS,
            logs_dir: dir.path().to_path_buf(),
            clock: nxtscope::engine::Clock::Real,
        },
    )
    .unwrap();
    assert_eq!(
        session.info.firmware.as_ref().map(|f| f.firmware.as_str()),
        Some("1.29")
    );
    let log = session.start_recording().unwrap();
    std::thread::sleep(Duration::from_millis(600));
    session.stop_recording();
    let side = sidecar_of(&log);
    session.shutdown().unwrap();
    assert_eq!(side["firmware"], said, "{side}");
    // The report's conditions name the brick and its firmware; nothing of the brick's
    // is called simulated, and the paper's numbers stand in the paper's column only.
    let md_path = common::arg(dir.path(), "r.md");
    run_json(&["report", dir.path().to_str().unwrap(), "-o", &md_path]);
    let md = std::fs::read_to_string(&md_path).unwrap();
    let backend = format!(
        "- backend: brick {}, firmware 1.29, protocol 1.124",
        serial(&brick)
    );
    assert_eq!(md.matches(&backend).count(), 3, "{md}");
    assert!(!md.contains("simulat"), "{md}");
    let k = md
        .lines()
        .find(|l| l.starts_with("| K (fitted) |"))
        .expect("lab 3's K");
    let k_run = format!("{:.4}", id["model"]["k_rad_per_s_per_v"].as_f64().unwrap());
    assert_eq!(k, format!("| K (fitted) | {k_run} | 1.9356 | rad/s/V |"));
}
