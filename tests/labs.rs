//! The foundation's must-shows, end to end through the CLI, the engine, the simulated
//! brick and the datalog: paper 000's step against model (6), lab 1's firmware
//! regulation with the wheel held, lab 2's PID reaching 500°, and determinism by seed.

mod common;

use clap::Parser;
use common::{arg, run_err, run_json};
use nxtscope::backend::Port;
use nxtscope::datalog::{self, Sample};

/// Paper 000's model (6), θ/V = K ωn²/(s (s + ωn)²) with K ωn² = 3920, ωn = 45 rad/s, for a
/// voltage step of `v` volts from rest: θ(t) = K v (t − 2/ωn + (t + 2/ωn) e^{−ωn t}), rad.
fn model6_rad(t_s: f64, v: f64) -> f64 {
    let wn = 45.0;
    let k = 3920.0 / (wn * wn);
    k * v * (t_s - 2.0 / wn + (t_s + 2.0 / wn) * (-wn * t_s).exp())
}

fn read(path: &str) -> Vec<Sample> {
    datalog::read_log(std::path::Path::new(path)).expect("the run's datalog reads back")
}

#[test]
fn step_100_pct_matches_paper_000_model_6() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "step.csv");
    let v = run_json(&["run", "step", "--power", "100", "--out", &out]);
    assert_eq!(v["samples"], 501);

    // θ(2 s) = 31.3 rad = 1793° in the paper; the simulated encoder within 3 %.
    let theta_2s_rad = v["theta_2s_rad"].as_f64().unwrap();
    assert!(
        (theta_2s_rad - 31.3).abs() <= 0.03 * 31.3,
        "θ(2 s) = {theta_2s_rad} rad"
    );
    let theta_2s_deg = v["theta_2s_deg"].as_f64().unwrap();
    assert!(
        (theta_2s_deg - 1793.0).abs() <= 0.03 * 1793.0,
        "{theta_2s_deg}°"
    );

    // The whole 10 s trace against model (6) at 8.28 V: within 3 % of the model, and in
    // fact within the encoder's one count, since the simulator's core is exact.
    let rows = read(&out);
    assert_eq!(rows.len(), 501);
    let mut worst_count_err = 0.0f64;
    for r in &rows {
        let want_deg = model6_rad(r.t_s, 8.28).to_degrees();
        let err = (r.angle_deg - want_deg).abs();
        assert!(
            err <= 0.03 * want_deg + 1.0,
            "t = {}: {} vs {want_deg}",
            r.t_s,
            r.angle_deg
        );
        worst_count_err = worst_count_err.max(err);
        assert_eq!(r.pwm_pct, 100.0);
        assert_eq!(r.battery_v, 8.28);
    }
    assert!(worst_count_err < 1.0, "worst {worst_count_err}°");
    let last = rows.last().unwrap();
    assert_eq!(last.t_s, 10.0);
    // θ(10 s) = 16.03 V·rad/s/V · (10 − 2/45) s = 159.6 rad = 9143.2°; the encoder reads 9142.
    assert!((last.angle_deg - 9143.2).abs() <= 1.5, "{}", last.angle_deg);
}

#[test]
fn paper_001_profile_90_pct_settles_at_133_rpm_with_tau_84_ms() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "speed.csv");
    // 1 ms period so that the 63.2 % point can be read to within a millisecond.
    run_json(&[
        "run",
        "step",
        "--power",
        "90",
        "--profile",
        "paper001",
        "--duration",
        "1",
        "--period-ms",
        "1",
        "--out",
        &out,
    ]);
    let rows = read(&out);
    // Steady speed: mean of the encoder's speed over 0.6..1.0 s (7 τ and more).
    let tail: Vec<f64> = rows
        .iter()
        .filter(|r| r.t_s >= 0.6)
        .map(|r| r.speed_dps)
        .collect();
    let steady_dps = tail.iter().sum::<f64>() / tail.len() as f64;
    let steady_rpm = steady_dps / 6.0;
    assert!(
        (steady_rpm - 133.0).abs() <= 0.01 * 133.0,
        "{steady_rpm} rpm"
    );
    // τ: the first time the angle passes the first-order response's value at τ...
    // Read it from the angle, which is not quantised in time: θ(τ) = ω∞ (τ − τ(1 − e^{−1}))
    // = ω∞ τ e^{−1} for K/(τs + 1).
    let w_inf = 133.0 * 6.0;
    let tau = 0.084;
    let theta_tau = w_inf * tau * (-1.0f64).exp();
    let t_cross = rows
        .iter()
        .find(|r| r.angle_deg >= theta_tau.floor() + 1.0)
        .unwrap()
        .t_s;
    // The encoder's count is whole degrees: θ(τ) = 24.66°, reached at τ within 10 %.
    assert!((t_cross - tau).abs() <= 0.1 * tau, "crossed at {t_cross} s");
}

#[test]
fn lab_1_firmware_regulation_holds_speed_and_raises_pwm_when_held() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "lab1.csv");
    let v = run_json(&[
        "run",
        "speed-reg",
        "--speed",
        "50",
        "--hold",
        "3..3.5",
        "--duration",
        "6",
        "--out",
        &out,
    ]);
    // Set-point 50 counts per 101 ms regulation period = 495.05 deg/s.
    let sp = v["setpoint_dps"].as_f64().unwrap();
    assert!((sp - 495.05).abs() < 0.01, "{sp}");
    let rows = read(&out);
    let window = |a: f64, b: f64| -> Vec<&Sample> {
        rows.iter().filter(|r| r.t_s >= a && r.t_s < b).collect()
    };
    let mean = |xs: &[&Sample], f: fn(&Sample) -> f64| {
        xs.iter().map(|r| f(r)).sum::<f64>() / xs.len() as f64
    };

    // Free running before the hold: the firmware holds the set speed within 2 %.
    let before = window(1.5, 3.0);
    let speed_before = mean(&before, |r| r.speed_dps);
    assert!(
        (speed_before - 495.05).abs() <= 0.02 * 495.05,
        "{speed_before} deg/s"
    );
    let pwm_before = mean(&before, |r| r.actual_pwm_pct);
    // At 8.28 V the motor does 9.18 deg/s per %: 495 deg/s needs about 54 %.
    assert!((50.0..60.0).contains(&pwm_before), "{pwm_before} %");
    assert!(before.iter().all(|r| !r.hold && r.setpoint_dps == Some(sp)));

    // Held: the speed sags and the regulator raises the applied PWM well above it.
    let held = window(3.0, 3.5);
    assert!(held.iter().all(|r| r.hold));
    let pwm_held_max = held
        .iter()
        .map(|r| r.actual_pwm_pct)
        .fold(f64::MIN, f64::max);
    assert!(
        pwm_held_max >= pwm_before + 20.0,
        "{pwm_held_max} vs {pwm_before}"
    );
    let speed_held = mean(&held, |r| r.speed_dps);
    assert!(speed_held < speed_before, "{speed_held}");
    // The host only asked for speed 50 all along: the rise is the firmware's doing.
    assert!(rows.iter().all(|r| r.pwm_pct == 50.0));

    // Let go: the regulator brings the PWM back down to the free-running level.
    let after = window(5.0, 6.0);
    let pwm_after = mean(&after, |r| r.actual_pwm_pct);
    assert!(
        (pwm_after - pwm_before).abs() <= 3.0,
        "{pwm_after} vs {pwm_before}"
    );
}

#[test]
fn lab_2_pid_reaches_500_deg_with_no_steady_state_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "lab2.csv");
    let v = run_json(&[
        "run",
        "position",
        "--kp",
        "1.0",
        "--ki",
        "0.2",
        "--kd",
        "0.02",
        "--setpoint",
        "500",
        "--out",
        &out,
    ]);
    assert_eq!(v["final_deg"], 500.0);
    assert_eq!(v["samples"], 501);
    assert_eq!(v["loop"]["period_ms_p50"], 20.0);
    let rows = read(&out);
    assert_eq!(rows[0].event, "step");
    assert!(
        rows.iter()
            .all(|r| r.setpoint_deg == Some(500.0) && r.kp == Some(1.0))
    );
    // Every sample of the last 3 s sits on the set-point: no steady-state error.
    for r in rows.iter().filter(|r| r.t_s >= 7.0) {
        assert_eq!(r.angle_deg, 500.0, "t = {}", r.t_s);
    }
    // PWM is whole percent and clipped to ±100.
    assert!(
        rows.iter()
            .all(|r| r.pwm_pct.fract() == 0.0 && r.pwm_pct.abs() <= 100.0)
    );
    assert_eq!(
        rows[0].pwm_pct, 100.0,
        "a 500° error saturates the output at first"
    );
}

#[test]
fn pid_with_friction_still_has_no_steady_state_error() {
    // Coulomb friction leaves a P-only loop short of the set-point; the integral removes it.
    let dir = tempfile::tempdir().unwrap();
    let p_only = run_json(&[
        "run",
        "position",
        "--kp",
        "0.5",
        "--friction",
        "--out",
        &arg(dir.path(), "p.csv"),
    ]);
    let pi = run_json(&[
        "run",
        "position",
        "--kp",
        "0.5",
        "--ki",
        "0.5",
        "--friction",
        "--out",
        &arg(dir.path(), "pi.csv"),
    ]);
    let e_p = (500.0 - p_only["final_deg"].as_f64().unwrap()).abs();
    let e_pi = (500.0 - pi["final_deg"].as_f64().unwrap()).abs();
    assert!(e_p >= 2.0, "P-only stops short by {e_p}°");
    assert!(e_pi <= 1.0, "PI ends {e_pi}° off");
}

#[test]
fn same_seed_gives_identical_csv_files_and_another_seed_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let run = |seed: &str, name: &str| {
        let out = arg(dir.path(), name);
        run_json(&[
            "run",
            "position",
            "--kp",
            "1",
            "--ki",
            "0.1",
            "--kd",
            "0.02",
            "--noise-deg",
            "0.8",
            "--friction",
            "--seed",
            seed,
            "--out",
            &out,
        ]);
        std::fs::read(out).unwrap()
    };
    let a = run("7", "a.csv");
    let b = run("7", "b.csv");
    let c = run("8", "c.csv");
    assert!(a.len() > 10_000);
    assert_eq!(a, b, "same seed, same bytes");
    assert_ne!(a, c, "the noise depends on the seed");
}

#[test]
fn run_writes_a_sidecar_and_never_overwrites() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "x.csv");
    let v = run_json(&[
        "run",
        "step",
        "--duration",
        "1",
        "--out",
        &out,
        "--seed",
        "3",
    ]);
    let side = datalog::read_sidecar(std::path::Path::new(v["sidecar"].as_str().unwrap())).unwrap();
    assert_eq!(side.experiment, "step");
    assert_eq!(side.backend, "sim");
    assert_eq!(side.profile.as_deref(), Some("paper000"));
    assert_eq!(side.seed, Some(3));
    assert_eq!(side.period_ms, 20.0);
    assert_eq!(side.ports, vec![Port::A]);
    assert_eq!(side.params["power_pct"], 100);
    assert_eq!(side.results["samples"], 51);

    let before = std::fs::read(&out).unwrap();
    let msg = run_err(&["run", "step", "--duration", "1", "--out", &out]);
    assert!(msg.contains("already exists"), "{msg}");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the existing log is untouched"
    );
}

#[test]
fn a_taken_sidecar_name_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("other.json"), "{}").unwrap();
    let out = arg(dir.path(), "other.csv");
    let msg = run_err(&["run", "step", "--out", &out]);
    assert!(
        msg.contains("other.json") && msg.contains("already exists"),
        "{msg}"
    );
    assert!(
        !std::path::Path::new(&out).exists(),
        "no CSV without its sidecar"
    );
}

#[test]
fn timestamped_logs_land_in_the_logs_folder() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let logs_s = logs.display().to_string();
    let a = run_json(&["run", "step", "--duration", "0.5", "--logs", &logs_s]);
    let b = run_json(&["run", "step", "--duration", "0.5", "--logs", &logs_s]);
    let (pa, pb) = (a["out"].as_str().unwrap(), b["out"].as_str().unwrap());
    assert_ne!(pa, pb, "two runs in the same second get two files");
    for p in [pa, pb] {
        assert!(
            p.starts_with(&logs_s) && p.contains("_step") && p.ends_with(".csv"),
            "{p}"
        );
        assert_eq!(read(p).len(), 26);
    }
}

#[test]
fn bad_arguments_are_errors_that_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "never.csv");
    let msg = run_err(&["run", "step", "--power", "120", "--out", &out]);
    assert!(msg.contains("120") && msg.contains("-100..100"), "{msg}");
    let msg = run_err(&["run", "step", "--period-ms", "0", "--out", &out]);
    assert!(msg.contains("period"), "{msg}");
    let msg = run_err(&["run", "step", "--battery", "0", "--out", &out]);
    assert!(msg.contains("battery"), "{msg}");
    assert!(
        !std::path::Path::new(&out).exists(),
        "no log is created for a run that cannot start"
    );
    // A bad --hold is refused by the parser with the reason.
    let e =
        nxtscope::cli::Cli::try_parse_from(["nxtscope", "run", "speed-reg", "--hold", "3.5..3"])
            .unwrap_err()
            .to_string();
    assert!(e.contains("END must be later than START"), "{e}");
}
