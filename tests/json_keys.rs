//! The keys of a run's JSON summary, each checked against an independent computation from
//! the CSV the same run wrote (the rows as `datalog::read_log` gives them), and where the
//! simulator's model gives one, against the closed form: paper 000's model (6),
//! K = 3920/2025 rad/s/V, two lags at 45 rad/s, volts = PWM/100 × battery.

mod common;

use common::{K_DPS_PER_V, port_rows, run_rows, words};
use nxtscope::backend::Port;
use nxtscope::datalog::Sample;

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    assert!(n > 0, "a mean of nothing");
    s / n as f64
}

#[test]
fn step_theta_2s_and_final_speed_from_the_csv_and_the_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let (v, r) = run_rows(&dir, "step", &["step", "--power", "100", "--duration", "3"]);
    // final_speed_dps: the last row's speed, Δangle/Δt over the last tick.
    let n = r.len();
    let last = (r[n - 1].angle_deg - r[n - 2].angle_deg) / (r[n - 1].t_s - r[n - 2].t_s);
    assert!((f(&v, "final_speed_dps") - last).abs() < 1e-9, "{v}");
    // ... and the model's steady speed K·V within the encoder's 1° a tick (50 deg/s).
    let steady = K_DPS_PER_V * 8.28;
    assert!((last - steady).abs() <= 50.0, "{last} vs {steady}");
    // final_deg: the last row's angle.
    assert_eq!(f(&v, "final_deg"), r[n - 1].angle_deg);
    // theta_2s: the row at 2 s (a tick falls on it), and model (6)'s closed form
    // θ = K·V·(t − 2/ωn + (t + 2/ωn)e^{−ωn t}) (control.md), floored by the encoder.
    let at2 = r.iter().find(|s| (s.t_s - 2.0).abs() < 1e-9).unwrap();
    assert_eq!(f(&v, "theta_2s_deg"), at2.angle_deg);
    let w = 45.0_f64;
    let closed = K_DPS_PER_V * 8.28 * (2.0 - 2.0 / w + (2.0 + 2.0 / w) * (-w * 2.0).exp());
    assert!(
        (f(&v, "theta_2s_deg") - closed).abs() <= 1.0,
        "{} vs {closed}",
        f(&v, "theta_2s_deg")
    );
    assert!((f(&v, "theta_2s_rad") - f(&v, "theta_2s_deg").to_radians()).abs() < 1e-12);
    // Paper 000 §IV: θ(2 s) = 31.3 rad.
    assert!((f(&v, "theta_2s_rad") - 31.3).abs() < 0.05);
}

#[test]
fn theta_2s_between_two_ticks_is_interpolated_linearly() {
    // At 30 ms no tick falls on 2 s: the rows at 1.98 s and 2.01 s bracket it, and
    // θ(2 s) is the straight line between them at 2 s (paper 000 reads θ at 2 s).
    let dir = tempfile::tempdir().unwrap();
    let (v, r) = run_rows(
        &dir,
        "step30",
        &[
            "step",
            "--power",
            "100",
            "--duration",
            "3",
            "--period-ms",
            "30",
        ],
    );
    let i = r.iter().position(|s| s.t_s > 2.0).unwrap();
    let (a, b) = (&r[i - 1], &r[i]);
    assert!(
        a.t_s < 2.0 - 1e-6 && b.t_s > 2.0 + 1e-6,
        "{} {}",
        a.t_s,
        b.t_s
    );
    let want = a.angle_deg + (b.angle_deg - a.angle_deg) * (2.0 - a.t_s) / (b.t_s - a.t_s);
    assert!((f(&v, "theta_2s_deg") - want).abs() < 1e-9, "{v} vs {want}");
    // Neither bracketing sample: the interpolation moved it (the motor turns ~18° a tick).
    assert!((want - a.angle_deg).abs() > 1.0 && (want - b.angle_deg).abs() > 1.0);
}

/// Lab 1's results from the rows after the first second, held and free apart.
fn lab1_from_csv(r: &[Sample]) -> (f64, f64, f64, f64) {
    let free = || r.iter().filter(|s| s.t_s >= 1.0 - 1e-9 && !s.hold);
    let held = || r.iter().filter(|s| s.t_s >= 1.0 - 1e-9 && s.hold);
    (
        mean(free().map(|s| s.speed_dps)),
        mean(free().map(|s| s.actual_pwm_pct)),
        mean(held().map(|s| s.speed_dps)),
        held().map(|s| s.actual_pwm_pct).fold(f64::MIN, f64::max),
    )
}

#[test]
fn speed_reg_free_and_held_means_from_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let (v, r) = run_rows(
        &dir,
        "lab1",
        &words("speed-reg --speed 50 --hold 3..4 --duration 6"),
    );
    let (free_v, free_u, held_v, held_max) = lab1_from_csv(&r);
    assert!(
        (f(&v, "free_mean_speed_dps") - free_v).abs() < 1e-9,
        "free_mean_speed_dps {} vs the CSV's {free_v}",
        f(&v, "free_mean_speed_dps")
    );
    assert!(
        (f(&v, "free_mean_pwm_pct") - free_u).abs() < 1e-9,
        "free_mean_pwm_pct {} vs the CSV's {free_u}",
        f(&v, "free_mean_pwm_pct")
    );
    assert!(
        (f(&v, "held_mean_speed_dps") - held_v).abs() < 1e-9,
        "held_mean_speed_dps {} vs the CSV's {held_v}",
        f(&v, "held_mean_speed_dps")
    );
    assert_eq!(f(&v, "held_max_pwm_pct"), held_max);
    // The set-point: 50 counts per 101 ms.
    let sp = 50.0 / 0.101;
    assert!((f(&v, "setpoint_dps") - sp).abs() < 1e-9);
    // Before the hold (1 to 3 s) the firmware regulates the free wheel to its set-point
    // (within 2 %), and the PWM that takes is what model (6) needs for it: V = ω/K,
    // PWM = 100·V/8.28 (within 2 %). (After the hold it makes up the counts it lost.)
    let before = common::mean_speed(&r, 1.0, 3.0);
    assert!(
        (before - sp).abs() <= 0.02 * sp,
        "free speed before the hold {before} vs set-point {sp}"
    );
    let u_before = mean(
        r.iter()
            .filter(|s| s.t_s >= 1.0 && s.t_s < 3.0)
            .map(|s| s.actual_pwm_pct),
    );
    let pwm_model = 100.0 * sp / K_DPS_PER_V / 8.28;
    assert!(
        (u_before - pwm_model).abs() <= 0.02 * pwm_model,
        "free PWM before the hold {u_before} vs {pwm_model}"
    );
    // The free mean speed is a speed, near the set-point (the catch-up after the hold
    // raises it a little): within 5 %.
    assert!((free_v - sp).abs() <= 0.05 * sp, "{free_v} vs {sp}");
    // Held: the drag brings the speed down before the regulator catches up, and the PWM
    // goes above the free PWM.
    assert!(held_v < 0.95 * free_v, "{held_v} vs {free_v}");
    assert!(held_max > free_u + 10.0, "{held_max} vs {free_u}");
}

/// E = Ω_R − Ω_L of one run from the rows of B and C, each run's counts from its own
/// start (its first row), speeds over a 0.1 s window: (t from the start, E deg/s).
fn e_trace(b: &[Sample], c: &[Sample], from: usize, to: usize) -> Vec<(f64, f64)> {
    let (t0, b0, c0) = (b[from].t_s, b[from].angle_deg, c[from].angle_deg);
    let pts: Vec<(f64, f64, f64)> = (from..=to)
        .map(|i| (b[i].t_s - t0, b[i].angle_deg - b0, c[i].angle_deg - c0))
        .collect();
    let mut e = Vec::new();
    for (k, &(t, bb, cc)) in pts.iter().enumerate().skip(1) {
        let j = (0..k)
            .rev()
            .find(|&j| t - pts[j].0 >= 0.1 - 1e-9)
            .unwrap_or(0);
        let dt = t - pts[j].0;
        e.push((t, ((cc - pts[j].2) - (bb - pts[j].1)) / dt));
    }
    e
}

struct Cross {
    b: Vec<Sample>,
    c: Vec<Sample>,
    /// The first row of the coupled run.
    with_from: usize,
    /// The first row of the rest (the independent run's last).
    rest_at: usize,
}

fn cross(r: &[Sample]) -> Cross {
    let b = port_rows(r, Port::B);
    let c = port_rows(r, Port::C);
    assert_eq!(b.len(), c.len());
    let rest_at = b.iter().position(|s| s.event == "rest").unwrap();
    let with_from = b.iter().position(|s| s.event == "cross-coupled").unwrap();
    Cross {
        b,
        c,
        with_from,
        rest_at,
    }
}

fn rms(e: &[(f64, f64)]) -> f64 {
    (e.iter().map(|x| x.1 * x.1).sum::<f64>() / e.len() as f64).sqrt()
}

fn max_abs(e: &[(f64, f64)]) -> f64 {
    e.iter().fold(0.0, |m: f64, x| m.max(x.1.abs()))
}

#[test]
fn cross_coupled_e_rms_max_final_difference_and_rms_ratio_from_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let (v, r) = run_rows(&dir, "cc", &["cross-coupled"]);
    let x = cross(&r);
    let last = x.b.len() - 1;
    let without = e_trace(&x.b, &x.c, 0, x.rest_at);
    let with = e_trace(&x.b, &x.c, x.with_from, last);
    for (key, e, from, to) in [
        ("without", &without, 0, x.rest_at),
        ("with", &with, x.with_from, last),
    ] {
        let m = &v[key];
        assert!(
            (f(m, "e_rms_dps") - rms(e)).abs() < 1e-9,
            "{key}: e_rms_dps {} vs the CSV's {}",
            f(m, "e_rms_dps"),
            rms(e)
        );
        assert!(
            (f(m, "e_max_dps") - max_abs(e)).abs() < 1e-9,
            "{key}: e_max_dps {} vs the CSV's {}",
            f(m, "e_max_dps"),
            max_abs(e)
        );
        let diff =
            (x.b[to].angle_deg - x.b[from].angle_deg) - (x.c[to].angle_deg - x.c[from].angle_deg);
        assert_eq!(f(m, "final_diff_deg"), diff, "{key}");
    }
    assert!(
        (f(&v, "rms_ratio") - rms(&with) / rms(&without)).abs() < 1e-12,
        "rms_ratio {}",
        f(&v, "rms_ratio")
    );
    // The model: C's gain is 0.96 of B's, so without coupling E settles at
    // −0.04·K·0.9·8.28 = −33.1 deg/s; over the last 0.5 s of the run, within 10 %.
    let e_model = -0.04 * K_DPS_PER_V * 0.9 * 8.28;
    let late = mean(without.iter().filter(|p| p.0 >= 1.0).map(|p| p.1));
    assert!(
        (late - e_model).abs() <= 0.1 * e_model.abs(),
        "{late} vs {e_model}"
    );
    // ... and B runs ahead by 0.04·K·V·(t − 2/ωn) = 48.1° at 1.5 s (floored counts: ±2).
    let ahead = 0.04 * K_DPS_PER_V * 0.9 * 8.28 * (1.5 - 2.0 / 45.0);
    assert!((f(&v["without"], "final_diff_deg") - ahead).abs() <= 2.0);
    // Coupling at 1 %/deg holds the count difference within a few degrees.
    assert!(f(&v["with"], "final_diff_deg").abs() <= 3.0, "{v}");
    assert!(f(&v, "rms_ratio") < 0.5, "{v}");
}

/// The open-loop step's sidecar `params` say the port and the power it ran (kills
/// experiment/step.rs `params` → `Default::default()`, docs/mutants-6.md).
#[test]
fn a_step_runs_sidecar_names_its_port_and_power() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = common::arg(dir.path(), "s.csv");
    let summary = common::run_json(&[
        "run",
        "step",
        "--power",
        "60",
        "--port",
        "B",
        "--duration",
        "0.5",
        "--out",
        &out,
    ]);
    let path = summary["sidecar"].as_str().expect("a sidecar");
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("readable")).expect("JSON");
    // The experiment's own keys, beside the run's (battery, duration, ...).
    assert_eq!(side["params"]["port"], "B", "{side}");
    assert_eq!(side["params"]["power_pct"], 60, "{side}");
}
