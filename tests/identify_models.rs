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
