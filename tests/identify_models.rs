//! Issue 15, "both models from any log": `identify FILE --model position|speed|auto`
//! fits paper 000's position model or paper 001's first-order speed model; auto takes
//! the run's own experiment from its sidecar, else the model that fits the angle better,
//! and says which and why; `plot --kind model-fit` picks the same.

mod common;

use common::{arg, run_json};

/// A run's datalog in `dir`, and a copy of it without its sidecar (as another tool's
/// export would come, with nxtscope's columns).
fn run_and_copy(dir: &std::path::Path, args: &[&str], name: &str) -> (String, String) {
    let csv = arg(dir, &format!("{name}.csv"));
    let mut a = vec!["run"];
    a.extend_from_slice(args);
    a.extend_from_slice(&["--out", &csv]);
    run_json(&a);
    let bare = arg(dir, &format!("{name}_bare.csv"));
    std::fs::copy(&csv, &bare).unwrap();
    (csv, bare)
}

fn f(v: &serde_json::Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[p];
    }
    x.as_f64().unwrap_or_else(|| panic!("{path:?} in {v}"))
}

#[test]
fn a_speed_identify_log_gives_paper_001s_133_rpm_and_84_ms() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, bare) = run_and_copy(
        dir.path(),
        &["speed-identify", "--profile", "paper001", "--power", "90"],
        "speed",
    );
    for file in [&csv, &bare] {
        let v = run_json(&["identify", file]);
        assert_eq!(v["model_kind"], "speed", "{file}: {v}");
        // Paper 001: a 90 % step settles at 133 rpm with τ = 0.084 s.
        let rpm = f(&v, &["least_squares", "steady_rpm"]);
        let tau = f(&v, &["least_squares", "tau_s"]);
        assert!((rpm - 133.0).abs() <= 0.01 * 133.0, "{rpm} rpm");
        assert!((tau - 0.084).abs() <= 0.1 * 0.084, "{tau} s");
        // K per % of the step (133/90) and the paper's ÷100 (133/100) side by side.
        assert!((f(&v, &["least_squares", "k_rpm_per_pct"]) - rpm / 90.0).abs() < 1e-9);
        assert!((f(&v, &["paper_k_rpm_per_100"]) - rpm / 100.0).abs() < 1e-9);
        let tau632 = f(&v, &["point_632", "tau_s"]);
        assert!((tau632 - 0.084).abs() <= 0.1 * 0.084, "{tau632} s");
    }
    // With the sidecar: the run's experiment decides; without: the fit, by its RMSE.
    let v = run_json(&["identify", &csv]);
    assert!(
        v["source"]["model_choice"]["why"]
            .as_str()
            .unwrap()
            .contains("speed-identify run")
    );
    let v = run_json(&["identify", &bare]);
    let choice = &v["source"]["model_choice"];
    let (p, s) = (
        f(choice, &["position_rmse_deg"]),
        f(choice, &["speed_rmse_deg"]),
    );
    assert!(
        s * nxtscope::control::ident::SPEED_MODEL_MARGIN < p,
        "{choice}"
    );
    // The position model asked for is fitted, and fits worse (issue 15: 1.85° RMSE).
    let v = run_json(&["identify", &bare, "--model", "position"]);
    assert_eq!(v["model_kind"], "position");
    assert!((f(&v, &["model", "rmse_deg"]) - p).abs() < 1e-9);
    // plot draws the same model from the same file.
    let out = arg(dir.path(), "fit.svg");
    let fig = run_json(&["plot", &bare, "--kind", "model-fit", "-o", &out]);
    assert!(
        fig["title"]
            .as_str()
            .unwrap()
            .starts_with("First-order speed model"),
        "{fig}"
    );
}

#[test]
fn an_identify_log_stays_paper_000s_position_model() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, bare) = run_and_copy(dir.path(), &["identify"], "pos");
    for file in [&csv, &bare] {
        let v = run_json(&["identify", file]);
        assert_eq!(v["model_kind"], "position", "{file}: {v}");
        // Paper 000's model (6): K = 3920/2025 = 1.9358 rad/s/V, ωn = 45 rad/s; the
        // 1° encoder and the 20 ms samples give ωn 44.45 (tests/ident.rs).
        let k = f(&v, &["model", "k_rad_per_s_per_v"]);
        assert!((k - 3920.0 / 2025.0).abs() < 0.01 * 1.9358, "{k}");
        assert!((f(&v, &["model", "wn_rad_per_s"]) - 45.0).abs() < 1.0);
    }
    let v = run_json(&["identify", &bare]);
    let why = v["source"]["model_choice"]["why"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(why.contains("position model fits the angle"), "{why}");
    let out = arg(dir.path(), "fit.svg");
    let fig = run_json(&["plot", &bare, "--kind", "model-fit", "-o", &out]);
    assert!(
        fig["title"].as_str().unwrap().starts_with("Position model"),
        "{fig}"
    );
    // --model speed on it is fitted as asked (a 10 s log is long enough for τ).
    let v = run_json(&["identify", &csv, "--model", "speed"]);
    assert_eq!(v["model_kind"], "speed");
}

/// Another tool's CSV of a step (`ms,deg`, no PWM column): `idle` rows at rest before
/// it, 20 ms apart, then the rows of `samples` (time from the step, angle), each angle
/// plus `offset(t)` (a drift), the whole log's clock starting at 5 s.
fn foreign_csv(
    dir: &std::path::Path,
    name: &str,
    samples: &[(f64, f64)],
    idle: usize,
    offset: impl Fn(f64) -> f64,
) -> String {
    let mut text = String::from("Tick,Angle\n");
    let t0 = 5.0 + idle as f64 * 0.02;
    for k in 0..idle {
        let t = 5.0 + k as f64 * 0.02;
        text.push_str(&format!(
            "{},{}\n",
            (t * 1000.0).round(),
            offset(t - t0).round()
        ));
    }
    for &(t, a) in samples {
        let tt = t0 + t;
        text.push_str(&format!(
            "{},{}\n",
            (tt * 1000.0).round(),
            (a + offset(t)).round()
        ));
    }
    let path = arg(dir, name);
    std::fs::write(&path, text).unwrap();
    path
}

/// The rows of an nxtscope run's datalog as (t s, angle deg).
fn angles_of(csv: &str) -> Vec<(f64, f64)> {
    nxtscope::datalog::read_log(std::path::Path::new(csv))
        .unwrap()
        .iter()
        .map(|s| (s.t_s, s.angle_deg))
        .collect()
}

/// `identify` of a foreign CSV written by [`foreign_csv`], at 100 % unless `extra` says.
fn foreign_args<'a>(path: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "identify",
        path,
        "--time-col",
        "Tick",
        "--angle-col",
        "Angle",
        "--time-unit",
        "ms",
    ];
    if !extra.contains(&"--power") {
        a.extend_from_slice(&["--power", "100"]);
    }
    a.extend_from_slice(extra);
    a
}

fn identify_foreign(path: &str, extra: &[&str]) -> serde_json::Value {
    run_json(&foreign_args(path, extra))
}
#[test]
fn idle_rows_before_the_step_do_not_move_the_model() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "id.csv");
    run_json(&["run", "identify", "--out", &csv]);
    let samples = angles_of(&csv);
    let mut fits = Vec::new();
    for idle in [0, 1, 25] {
        let path = foreign_csv(
            dir.path(),
            &format!("idle{idle}.csv"),
            &samples,
            idle,
            |_| 0.0,
        );
        let v = identify_foreign(&path, &["--model", "position"]);
        // The step found where the rows stop resting: 5 s + the idle rows.
        let at = f(&v, &["source", "step_at_s"]);
        assert!(
            (at - idle as f64 * 0.02).abs() < 1e-9,
            "{idle} idle rows: step at {at}"
        );
        assert!(v["source"]["step_found"]["motion"].is_object(), "{v}");
        fits.push((
            f(&v, &["model", "k_rad_per_s_per_v"]),
            f(&v, &["model", "wn_rad_per_s"]),
        ));
    }
    // The nxtscope log's own fit (the PWM column gives its step) is the reference.
    let own = run_json(&["identify", &csv]);
    let (k0, w0) = (
        f(&own, &["model", "k_rad_per_s_per_v"]),
        f(&own, &["model", "wn_rad_per_s"]),
    );
    for (k, w) in fits {
        assert!(
            (k - k0).abs() <= 0.01 * k0 && (w - w0).abs() <= 0.01 * w0,
            "{k} {w} vs {k0} {w0}"
        );
    }
}

#[test]
fn noise_a_drift_and_a_slow_start_do_not_fool_the_step_finder() {
    let dir = tempfile::tempdir().unwrap();
    // A slow start: a 30 % step (the first sample after it still reads 0°).
    let csv = arg(dir.path(), "slow.csv");
    run_json(&[
        "run",
        "identify",
        "--power",
        "30",
        "--noise-deg",
        "0.7",
        "--seed",
        "3",
        "--out",
        &csv,
    ]);
    let samples = angles_of(&csv);
    // 40 idle rows, and an offset drifting 1° a second all along.
    let path = foreign_csv(dir.path(), "drift.csv", &samples, 40, |t| 5.0 + 1.0 * t);
    let mut a = foreign_args(&path, &["--power", "30", "--model", "position"]);
    let v = run_json(&a);
    let at = f(&v, &["source", "step_at_s"]);
    // Within two samples of the true step (0.8 s after the log's start).
    assert!((at - 0.8).abs() <= 0.04 + 1e-9, "step at {at}");
    let k = f(&v, &["model", "k_rad_per_s_per_v"]);
    assert!((k - 3920.0 / 2025.0).abs() <= 0.03 * 1.9358, "K {k}");
    // --step-at overrides it, and says so.
    a.extend_from_slice(&["--step-at", "0.8"]);
    let v = run_json(&a);
    assert_eq!(v["source"]["step_found"], "given", "{v}");
    assert!((f(&v, &["source", "step_at_s"]) - 0.8).abs() < 1e-9);
}

#[test]
fn a_log_without_a_step_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    // At rest with ±1° of noise and a 2° drift: no step.
    let rest: Vec<(f64, f64)> = (0..200)
        .map(|k| (k as f64 * 0.02, if k % 7 == 3 { 1.0 } else { 0.0 }))
        .collect();
    let path = foreign_csv(dir.path(), "rest.csv", &rest, 0, |t| 0.5 * t);
    let e = common::run_err(&foreign_args(&path, &[]));
    assert!(
        e.contains("no step in the log") && e.contains("--step-at"),
        "{e}"
    );
    let e = common::run_err(&foreign_args(&path, &["--step-at", "99"]));
    assert!(e.contains("--step-at 99 s: the log ends at"), "{e}");
}

/// `experiment::motion_start` on hand-made angle lists (whole degrees), each case worked
/// out by the rule its doc gives: in the direction of the travel, motion is certain at
/// the first row that rose ≥ 3° over the last three rows and rises ≥ 3° over the next
/// three (or is within three rows of the end); the step starts at the last row, back
/// from there, that is not above the row before it.
#[test]
fn motion_start_by_hand() {
    use nxtscope::experiment::{RecordedStepError, motion_start};
    // Downward, from 100°: y = 100 − θ = 0,0,0,0,10,20,30,40 → certain at row 4 (10 − 0,
    // then 40 − 10), at rest up to row 3.
    let down = [100.0, 100.0, 100.0, 100.0, 90.0, 80.0, 70.0, 60.0];
    assert_eq!(motion_start(&down), Ok((3, 4)));
    // 4° in all, from 100°: no step, and the error says 4° (the travel from the first row).
    let small = [100.0, 100.0, 101.0, 102.0, 103.0, 104.0, 104.0];
    match motion_start(&small) {
        Err(RecordedStepError::NoMotion { travel_deg }) => assert_eq!(travel_deg, 4.0),
        other => panic!("{other:?}"),
    }
    // Exactly the least travel, 5°, rising at the end: certain at row 5 (5 − 1 ≥ 3, and
    // within three rows of the end), at rest at row 3.
    let least = [0.0, 0.0, 0.0, 0.0, 1.0, 3.0, 5.0];
    assert_eq!(motion_start(&least), Ok((3, 5)));
    // A rest that crept up 2° before the step: certain at row 8 (6 − 2), at rest from
    // row 6 (2, not above row 5's 2).
    let crept = [0.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 3.0, 6.0, 10.0, 15.0];
    assert_eq!(motion_start(&crept), Ok((6, 8)));
    // A bump of 4° at row 8 (past a third of the log) that stays flat is no step: the
    // next three rows must rise 3° again. The step is certain at row 16 (a rise of 4
    // over rows 13–16 and of 22 over the next three), from row 14, the last at rest.
    let bump = [
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 5.0, 8.0, 14.0,
        22.0, 30.0, 38.0, 46.0,
    ];
    assert_eq!(motion_start(&bump), Ok((14, 16)));
}

#[test]
fn step_at_inside_a_recorded_step_is_refused() {
    // A log with a PWM column: its step is at 0 s; 0.5 s is half a second into it, with
    // the motor already at speed, which a fit from rest would misread.
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "s.csv");
    run_json(&[
        "run",
        "speed-identify",
        "--profile",
        "paper001",
        "--out",
        &csv,
    ]);
    let e = common::run_err(&["identify", &csv, "--step-at", "0.5"]);
    assert!(e.contains("--step-at 0.5 s is inside the step"), "{e}");
    assert!(e.contains("starts at 0 s"), "{e}");
    // At the step itself it is taken.
    let v = run_json(&["identify", &csv, "--step-at", "0"]);
    assert_eq!(v["source"]["step_found"], "given");
}

/// Rows of port A, 0.1 s apart, with the given PWM and angle columns.
fn rows(pwm: &[f64], angle: &[f64]) -> Vec<nxtscope::datalog::Sample> {
    pwm.iter()
        .zip(angle)
        .enumerate()
        .map(|(k, (&pwm_pct, &angle_deg))| {
            common::sample_a(k as f64 * 0.1, angle_deg, pwm_pct, 8.0)
        })
        .collect()
}

/// The step finder reads a PWM column as it is: a NaN cell (a row a tool left empty) is
/// no step, and the step is the first finite non-zero PWM for as long as it holds
/// (kills experiment/step.rs `recorded_step_at` mutants, docs/mutants-6.md).
#[test]
fn a_recorded_step_starts_at_the_first_finite_pwm() {
    use nxtscope::experiment::{RecordedStepError, recorded_step_at};
    let log = rows(
        &[0.0, f64::NAN, 50.0, 50.0, 50.0, 0.0],
        &[100.0, 100.0, 100.0, 105.0, 112.0, 120.0],
    );
    let refs: Vec<&nxtscope::datalog::Sample> = log.iter().collect();
    let step = recorded_step_at(&refs, None, None).expect("a step");
    assert_eq!(step.found, nxtscope::experiment::StepFound::Pwm);
    assert!((step.at_s - 0.2).abs() < 1e-12, "{}", step.at_s);
    assert_eq!(step.power_pct, 50.0);
    // Angle and time from the step's own row (100°, 0.2 s).
    assert_eq!(step.angle_deg, vec![0.0, 5.0, 12.0]);
    for (t, want) in step.t_s.iter().zip([0.0, 0.1, 0.2]) {
        assert!((t - want).abs() < 1e-12, "{:?}", step.t_s);
    }
    // A time given where the PWM is 0, or NaN, is refused, naming the real step's time.
    for at_s in [0.0, 0.1] {
        match recorded_step_at(&refs, None, Some(at_s)) {
            Err(RecordedStepError::StepAtNoPwm { at_s: a, step_s }) => {
                assert_eq!(a, at_s);
                assert!((step_s - 0.2).abs() < 1e-12, "{step_s}");
            }
            other => panic!("--step-at {at_s}: {other:?}"),
        }
    }
    // At the step's own time it is taken.
    let step = recorded_step_at(&refs, None, Some(0.2)).expect("a step");
    assert_eq!(step.angle_deg.len(), 3);
    // Inside it (0.3 s, the PWM at 50 % since 0.2 s) it is refused, naming 0.2 s.
    match recorded_step_at(&refs, None, Some(0.3)) {
        Err(RecordedStepError::StepAtMidStep { at_s, step_s }) => {
            assert_eq!(at_s, 0.3);
            assert!((step_s - 0.2).abs() < 1e-12, "{step_s}");
        }
        other => panic!("--step-at 0.3: {other:?}"),
    }
    // A power given must be the recorded one.
    assert!(recorded_step_at(&refs, Some(50.0), None).is_ok());
    match recorded_step_at(&refs, Some(40.0), None) {
        Err(RecordedStepError::Contradicts { given, recorded }) => {
            assert_eq!((given, recorded), (40.0, 50.0));
        }
        other => panic!("--power 40: {other:?}"),
    }
}
