//! System identification against the simulator: paper 000's position model (lab 3) and
//! paper 001's speed model, fitted to simulated open-loop steps read through the
//! whole-degree encoder at 20 ms, and every way a log can be unfit to identify.

use nxtscope::backend::sim::{MotorProfile, SimBrick, SimConfig};
use nxtscope::backend::{Backend, OutputCommand, Port};
use nxtscope::control::ident::{
    IdentError, PAPER_001_NOTE, PositionModel, SpeedModel, Zeta, fit_position_step, fit_speed_step,
};
use nxtscope::engine::{self, Clock, EngineConfig, MemorySink, SampleSink};
use nxtscope::experiment::StepExperiment;

/// Paper 000's fitted gain, rad/s/V, and the simulator's exact one (3920/2025).
const PAPER_K: f64 = 1.9356;
const SIM_K: f64 = 3920.0 / 2025.0;
const PAPER_WN: f64 = 45.0;
const BATTERY_V: f64 = 8.28;

/// An open-loop step of `pwm` % on `port` from rest at t = 0, sampled every 20 ms from
/// t = 20 ms to `duration_s`; returns (t, whole-degree encoder angle).
fn step_log(config: SimConfig, port: Port, pwm: i32, duration_s: f64) -> (Vec<f64>, Vec<f64>) {
    let mut sim = SimBrick::new(config).expect("valid simulator config");
    sim.set_output(port, &OutputCommand::pwm(pwm))
        .expect("set output");
    let n = (duration_s / 0.02).round() as usize;
    let mut t = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for k in 1..=n {
        let tk = k as f64 * 0.02;
        sim.advance_to(tk).expect("advance");
        t.push(tk);
        y.push(f64::from(sim.read_port(port).expect("read").tacho_deg));
    }
    (t, y)
}

fn paper000_log() -> (Vec<f64>, Vec<f64>) {
    step_log(SimConfig::default(), Port::A, 100, 10.0)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn position_fit_zeta_one_meets_the_papers_model() {
    let (t, y) = paper000_log();
    let fit = fit_position_step(&t, &y, 100.0, BATTERY_V, Zeta::Fixed1).expect("fit");
    let m = fit.model;
    println!(
        "ζ=1: K {:.5} rad/s/V ({:.4} deg/s/%), ωn {:.3} rad/s, RMSE {:.3}°, K0 {:.4}, {} iterations",
        m.k_rad_per_s_per_v,
        m.k_dps_per_pct,
        m.wn_rad_per_s,
        m.rmse_deg,
        fit.initial_k_rad_per_s_per_v,
        fit.iterations
    );
    assert_eq!(m.kind, "integrator+second-order");
    // ζ is held at 1, so `m.zeta == 1` cannot fail; what can is that the model really is
    // the critically damped one: its trace is the closed-form step response of
    // K ωn²/(s(s + ωn)²) (control.md), θ = K·V·(t − 2/ωn + (t + 2/ωn)·e^{−ωn t}) rad, with
    // V = 100 % of 8.28 V, computed here from the fitted K and ωn alone.
    let v = BATTERY_V;
    for (&tk, &mk) in t.iter().zip(&fit.model_deg) {
        let (k, wn) = (m.k_rad_per_s_per_v, m.wn_rad_per_s);
        let theta = k * v * (tk - 2.0 / wn + (tk + 2.0 / wn) * (-wn * tk).exp());
        assert!(
            (theta.to_degrees() - mk).abs() < 1e-6,
            "t {tk}: closed form {} vs the model's {mk}",
            theta.to_degrees()
        );
    }
    // And its transfer function is 2ζωn = 2ωn, ωn², K ωn² (the form python-control takes).
    let (num, den) = m.num_den_rad_per_v();
    let wn = m.wn_rad_per_s;
    assert!((den[1] - 2.0 * wn).abs() < 1e-12 && (den[2] - wn * wn).abs() < 1e-9);
    assert!((num[0] - m.k_rad_per_s_per_v * wn * wn).abs() < 1e-9);
    assert!(
        rel(m.k_rad_per_s_per_v, PAPER_K) < 0.03,
        "K {}",
        m.k_rad_per_s_per_v
    );
    // Against the simulator's exact gain the fit is much closer than 3 %.
    assert!(
        rel(m.k_rad_per_s_per_v, SIM_K) < 0.002,
        "K {}",
        m.k_rad_per_s_per_v
    );
    assert!(
        rel(m.wn_rad_per_s, PAPER_WN) < 0.05,
        "ωn {}",
        m.wn_rad_per_s
    );
    assert!(m.rmse_deg < 1.0, "RMSE {}", m.rmse_deg);
    // K in NXT units: K · 8.28/100 · 180/π.
    assert!(
        (m.k_dps_per_pct - m.k_rad_per_s_per_v * 0.0828 * 180.0 / std::f64::consts::PI).abs()
            < 1e-9
    );
    // The paper's first estimate θ(2 s)/(2 s · 8.28 V) = 31.3/16.56 = 1.89.
    assert!(
        (fit.initial_k_rad_per_s_per_v - 1.89).abs() < 0.01,
        "K0 {}",
        fit.initial_k_rad_per_s_per_v
    );
    // The traces: one entry per sample, residual = measured − model.
    assert_eq!(fit.t_s, t);
    assert_eq!(fit.model_deg.len(), t.len());
    for ((r, yi), mi) in fit.residual_deg.iter().zip(&y).zip(&fit.model_deg) {
        assert!((r - (yi - mi)).abs() < 1e-9);
    }
    assert_eq!(fit.pwm_pct, 100.0);
    assert_eq!(fit.battery_v, BATTERY_V);
    // The model's own evaluation agrees with the trace.
    assert!((m.step_deg(t[100], 100.0, BATTERY_V) - fit.model_deg[100]).abs() < 1e-9);
    let (num, den) = m.num_den_rad_per_v();
    assert_eq!(num.len(), 1);
    assert_eq!(den.len(), 4);
    assert!(rel(num[0], 3920.0) < 0.1 && den[0] == 1.0 && den[3] == 0.0);
}

#[test]
fn position_fit_zeta_free_finds_critical_damping() {
    let (t, y) = paper000_log();
    let fit = fit_position_step(&t, &y, 100.0, BATTERY_V, Zeta::Free).expect("fit");
    let m = fit.model;
    println!(
        "ζ free: K {:.5}, ωn {:.3}, ζ {:.4}, RMSE {:.3}°, {} iterations",
        m.k_rad_per_s_per_v, m.wn_rad_per_s, m.zeta, m.rmse_deg, fit.iterations
    );
    assert!((m.zeta - 1.0).abs() < 0.2, "ζ {}", m.zeta);
    assert!(
        rel(m.k_rad_per_s_per_v, PAPER_K) < 0.03,
        "K {}",
        m.k_rad_per_s_per_v
    );
    assert!(rel(m.wn_rad_per_s, PAPER_WN) < 0.1, "ωn {}", m.wn_rad_per_s);
    assert!(m.rmse_deg < 1.0, "RMSE {}", m.rmse_deg);
}

#[test]
fn position_fit_with_noise_and_friction() {
    // Coulomb friction on port A is a deceleration of 25 rad/s² against the motion; on
    // the ramp it takes fc/ωn = 0.56 rad/s off the steady speed, which a linear model
    // (one step, one amplitude) cannot tell from a lower gain: the apparent gain is
    // K − fc/(ωn V) = 1.8687 rad/s/V, 3.5 % below the motor's own 1.9358.
    let config = SimConfig {
        noise_deg: 0.5,
        seed: 3,
        friction: true,
        ..SimConfig::default()
    };
    let (t, y) = step_log(config.clone(), Port::A, 100, 10.0);
    for zeta in [Zeta::Fixed1, Zeta::Free] {
        let fit = fit_position_step(&t, &y, 100.0, BATTERY_V, zeta).expect("fit");
        let m = fit.model;
        let k_apparent = SIM_K - 25.0 / (PAPER_WN * BATTERY_V);
        println!(
            "port A noise+friction {zeta:?}: K {:.5} ({:+.2} % vs 1.9356, {:+.2} % vs apparent {:.4}), ωn {:.3}, ζ {:.3}, RMSE {:.3}°",
            m.k_rad_per_s_per_v,
            100.0 * (m.k_rad_per_s_per_v / PAPER_K - 1.0),
            100.0 * (m.k_rad_per_s_per_v / k_apparent - 1.0),
            k_apparent,
            m.wn_rad_per_s,
            m.zeta,
            m.rmse_deg
        );
        assert!(
            rel(m.k_rad_per_s_per_v, k_apparent) < 0.03,
            "K {}",
            m.k_rad_per_s_per_v
        );
        assert!(
            rel(m.k_rad_per_s_per_v, PAPER_K) < 0.04,
            "K {}",
            m.k_rad_per_s_per_v
        );
        assert!(m.rmse_deg < 1.5, "RMSE {}", m.rmse_deg);
    }
    // Port B's friction is 20 rad/s² (apparent gain 2.8 % low): within 3 % of the paper.
    let (t, y) = step_log(config, Port::B, 100, 10.0);
    let fit = fit_position_step(&t, &y, 100.0, BATTERY_V, Zeta::Fixed1).expect("fit");
    let m = fit.model;
    println!(
        "port B noise+friction: K {:.5} ({:+.2} % vs 1.9356), ωn {:.3}, RMSE {:.3}°",
        m.k_rad_per_s_per_v,
        100.0 * (m.k_rad_per_s_per_v / PAPER_K - 1.0),
        m.wn_rad_per_s,
        m.rmse_deg
    );
    assert!(
        rel(m.k_rad_per_s_per_v, PAPER_K) < 0.03,
        "K {}",
        m.k_rad_per_s_per_v
    );
}

#[test]
fn position_fit_reverse_and_partial_power() {
    // −60 % at the paper's battery: the same motor, so the same K and ωn.
    let (t, y) = step_log(SimConfig::default(), Port::A, -60, 5.0);
    let fit = fit_position_step(&t, &y, -60.0, BATTERY_V, Zeta::Fixed1).expect("fit");
    assert!(
        rel(fit.model.k_rad_per_s_per_v, SIM_K) < 0.01,
        "K {}",
        fit.model.k_rad_per_s_per_v
    );
    assert!(
        rel(fit.model.wn_rad_per_s, PAPER_WN) < 0.05,
        "ωn {}",
        fit.model.wn_rad_per_s
    );
    assert!(fit.model.k_dps_per_pct > 0.0);
}

#[test]
fn position_fit_accepts_a_sample_at_the_step_as_the_zero() {
    // A log whose first sample is at t = 0 with a non-zero tacho: that angle is the zero.
    let (t, y) = paper000_log();
    let mut t0 = vec![0.0];
    t0.extend(&t);
    let mut y0 = vec![1234.0];
    y0.extend(y.iter().map(|v| v + 1234.0));
    let a = fit_position_step(&t, &y, 100.0, BATTERY_V, Zeta::Fixed1).expect("fit");
    let b = fit_position_step(&t0, &y0, 100.0, BATTERY_V, Zeta::Fixed1).expect("fit");
    assert!(rel(a.model.k_rad_per_s_per_v, b.model.k_rad_per_s_per_v) < 1e-6);
    assert!(rel(a.model.wn_rad_per_s, b.model.wn_rad_per_s) < 1e-4);
    assert_eq!(b.residual_deg[0], 0.0);
}

#[test]
fn position_model_serializes_with_both_unit_forms() {
    let (t, y) = paper000_log();
    let fit = fit_position_step(&t, &y, 100.0, BATTERY_V, Zeta::Fixed1).expect("fit");
    let m: PositionModel = fit.model;
    let v = serde_json::to_value(m).expect("json");
    // Exactly these keys, each the model's own number (not just present).
    let obj = v.as_object().expect("an object");
    assert_eq!(obj.len(), 6, "{v}");
    assert_eq!(v["kind"], "integrator+second-order");
    let num = |key: &str| {
        v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing or not a number in {v}"))
    };
    assert_eq!(num("k_rad_per_s_per_v"), m.k_rad_per_s_per_v);
    assert_eq!(num("wn_rad_per_s"), m.wn_rad_per_s);
    assert_eq!(num("zeta"), 1.0);
    assert_eq!(num("rmse_deg"), m.rmse_deg);
    // Both unit forms, related by the log's battery: deg/s per % = rad/s/V · 8.28/100 ·
    // 180/π, recomputed here; and both near paper 000's K (1.9356 rad/s/V, 9.18 deg/s/%).
    let k = num("k_rad_per_s_per_v");
    assert!(
        (num("k_dps_per_pct") - k * BATTERY_V / 100.0 * 180.0 / std::f64::consts::PI).abs() < 1e-9,
        "{v}"
    );
    assert!(rel(k, PAPER_K) < 0.03, "{v}");
    assert!(rel(num("k_dps_per_pct"), 9.183) < 0.03, "{v}");
    // The RMSE is the residual's, recomputed from the trace.
    let n = fit.residual_deg.len() as f64;
    let rmse = (fit.residual_deg.iter().map(|r| r * r).sum::<f64>() / n).sqrt();
    assert!((num("rmse_deg") - rmse).abs() < 1e-9, "{rmse} vs {v}");
}

#[test]
fn position_fit_of_an_engine_step_run() {
    // The engine's lab 3 run: 100 % from t = 0 for 10 s at 20 ms, a sample at t = 0 with
    // the tacho at 0; the datalog's own PWM and battery columns feed the fit.
    let mut brick = SimBrick::new(SimConfig::default()).expect("sim");
    let mut exp = StepExperiment::new(Port::A, 100).expect("experiment");
    let config = EngineConfig::new(0.02, 10.0, Clock::Virtual);
    let mut mem = MemorySink::default();
    {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).expect("run");
    }
    let rows = &mem.0;
    assert!(rows.len() > 400);
    let t: Vec<f64> = rows.iter().map(|r| r.t_s).collect();
    let y: Vec<f64> = rows.iter().map(|r| r.angle_deg).collect();
    let last = &rows[rows.len() - 1];
    let fit = fit_position_step(&t, &y, last.pwm_pct, last.battery_v, Zeta::Fixed1).expect("fit");
    let m = fit.model;
    println!(
        "engine run: K {:.5}, ωn {:.3}, RMSE {:.3}°",
        m.k_rad_per_s_per_v, m.wn_rad_per_s, m.rmse_deg
    );
    assert!(
        rel(m.k_rad_per_s_per_v, PAPER_K) < 0.03,
        "K {}",
        m.k_rad_per_s_per_v
    );
    assert!(
        rel(m.wn_rad_per_s, PAPER_WN) < 0.05,
        "ωn {}",
        m.wn_rad_per_s
    );
    assert!(m.rmse_deg < 1.0, "RMSE {}", m.rmse_deg);
}

fn paper001_log(config: SimConfig) -> (Vec<f64>, Vec<f64>) {
    step_log(config, Port::A, 90, 1.0)
}

fn paper001_config() -> SimConfig {
    SimConfig {
        profile: MotorProfile::paper001(),
        ..SimConfig::default()
    }
}

#[test]
fn speed_fit_meets_paper_001() {
    let (t, y) = paper001_log(paper001_config());
    let fit = fit_speed_step(&t, &y, 90.0).expect("fit");
    let (ls, p) = (fit.least_squares, fit.point_632);
    println!(
        "least squares: steady {:.2} rpm, τ {:.4} s, K {:.4} rpm/%, RMSE {:.2} rpm",
        ls.steady_rpm, ls.tau_s, ls.k_rpm_per_pct, ls.rmse_rpm
    );
    println!(
        "63.2% point:   steady {:.2} rpm, τ {:.4} s, K {:.4} rpm/%, RMSE {:.2} rpm",
        p.steady_rpm, p.tau_s, p.k_rpm_per_pct, p.rmse_rpm
    );
    assert_eq!(ls.kind, "first-order");
    assert_eq!(ls.method, "least squares");
    assert_eq!(p.method, "63.2% point");
    assert!(rel(ls.steady_rpm, 133.0) < 0.03, "steady {}", ls.steady_rpm);
    assert!(rel(ls.tau_s, 0.084) < 0.10, "τ {}", ls.tau_s);
    assert!((ls.k_rpm_per_pct - ls.steady_rpm / 90.0).abs() < 1e-12);
    // Per % of the 90 % step actually applied: 133/90 = 1.48, not the paper's 1.33.
    assert!((ls.k_rpm_per_pct - 1.478).abs() < 0.05);
    assert!(PAPER_001_NOTE.contains("1.48"));
    // The paper's method: the steady speed is a mean over half a second of samples and
    // comes out as close as the least-squares one (within 1 %). τ is read where one
    // quantised speed sample (±1° per 20 ms = ±8.3 rpm on 133) crosses 84 rpm; the
    // speed rises at ~580 rpm/s there, so one count moves τ by up to ~14 ms (±17 %).
    // On this noise-free run it gives 0.0806 s (4 % short) and 132.7 rpm; with noise
    // (seed 3) 0.0824 s. It is the least-squares τ (0.0851 s here, +1.3 %, the encoder's
    // floor lag of ~0.5°/800 deg/s included) that is reliable to a few per cent.
    assert!(rel(p.steady_rpm, 133.0) < 0.01, "steady {}", p.steady_rpm);
    assert!(rel(p.tau_s, 0.084) < 0.10, "τ632 {}", p.tau_s);
    // The traces: speed samples at the interval midpoints, Δθ/Δt in rpm.
    assert_eq!(fit.t_s.len(), t.len());
    assert!((fit.t_s[0] - 0.01).abs() < 1e-12 && (fit.t_s[1] - 0.03).abs() < 1e-12);
    assert!((fit.speed_rpm[1] - (y[1] - y[0]) / 0.02 / 6.0).abs() < 1e-9);
    assert_eq!(fit.model_rpm.len(), fit.speed_rpm.len());
    assert!((fit.model_rpm[10] - ls.speed_rpm(fit.t_s[10])).abs() < 1e-9);
    // Least squares on the angle tracks the speed trace at least as well.
    assert!(
        ls.rmse_rpm <= p.rmse_rpm + 0.5,
        "{} vs {}",
        ls.rmse_rpm,
        p.rmse_rpm
    );
    let (num, den) = ls.num_den_rpm_per_pct();
    assert_eq!((num, den), (vec![ls.k_rpm_per_pct], vec![ls.tau_s, 1.0]));
}

#[test]
fn speed_fit_with_noise_and_friction() {
    // Friction (25 rad/s² on port A, τ = 0.084 s) takes fc·τ = 2.1 rad/s = 20 rpm off the
    // steady speed: the model is then the motor-with-friction at this power, 113 rpm.
    let config = SimConfig {
        noise_deg: 0.5,
        seed: 3,
        friction: true,
        ..paper001_config()
    };
    let (t, y) = paper001_log(config);
    let fit = fit_speed_step(&t, &y, 90.0).expect("fit");
    let (ls, p) = (fit.least_squares, fit.point_632);
    println!(
        "noise+friction: least squares {:.2} rpm τ {:.4} s; 63.2% {:.2} rpm τ {:.4} s",
        ls.steady_rpm, ls.tau_s, p.steady_rpm, p.tau_s
    );
    let steady_fric = 133.0 - 25.0 * 0.084 * 60.0 / (2.0 * std::f64::consts::PI);
    assert!(
        rel(ls.steady_rpm, steady_fric) < 0.03,
        "steady {}",
        ls.steady_rpm
    );
    assert!(rel(ls.tau_s, 0.084) < 0.15, "τ {}", ls.tau_s);
}

#[test]
fn speed_fit_of_a_noise_free_log_starting_at_the_step() {
    // A sample at t = 0 is the zero; the fit is the same as without it.
    let (t, y) = paper001_log(paper001_config());
    let mut t0 = vec![0.0];
    t0.extend(&t);
    let mut y0 = vec![-40.0];
    y0.extend(y.iter().map(|v| v - 40.0));
    let a = fit_speed_step(&t, &y, 90.0).expect("fit");
    let b = fit_speed_step(&t0, &y0, 90.0).expect("fit");
    assert!(rel(a.least_squares.tau_s, b.least_squares.tau_s) < 1e-6);
    assert_eq!(a.point_632, b.point_632);
    let _: SpeedModel = b.point_632;
}

// ---------------------------------------------------------------------------------------
// Logs that cannot be fitted
// ---------------------------------------------------------------------------------------

fn position_err(t: &[f64], y: &[f64], pwm: f64) -> IdentError {
    match fit_position_step(t, y, pwm, BATTERY_V, Zeta::Fixed1) {
        Ok(f) => panic!("expected an error, got {:?}", f.model),
        Err(e) => e,
    }
}

fn speed_err(t: &[f64], y: &[f64], pwm: f64) -> IdentError {
    match fit_speed_step(t, y, pwm) {
        Ok(f) => panic!("expected an error, got {:?}", f.least_squares),
        Err(e) => e,
    }
}

#[test]
fn too_short_logs_are_refused() {
    let (t, y) = paper000_log();
    let e = position_err(&t[..5], &y[..5], 100.0);
    assert!(
        matches!(e, IdentError::TooFewSamples { got: 5, need: 10 }),
        "{e}"
    );
    assert!(e.to_string().contains("too short"), "{e}");
    // Ten samples at 10 ms: 0.1 s, less than the 4 ramp lags (4·2/45 = 0.18 s) needed to
    // see the ramp established (the motor turns 52° in that time).
    let t1: Vec<f64> = (1..=10).map(|k| k as f64 * 0.01).collect();
    let m = PositionModel {
        kind: PositionModel::KIND,
        k_rad_per_s_per_v: SIM_K,
        k_dps_per_pct: 0.0,
        wn_rad_per_s: 45.0,
        zeta: 1.0,
        rmse_deg: 0.0,
    };
    let y1: Vec<f64> = t1
        .iter()
        .map(|&ti| m.step_deg(ti, 100.0, BATTERY_V))
        .collect();
    let e = position_err(&t1, &y1, 100.0);
    assert!(matches!(e, IdentError::LogTooShort { .. }), "{e}");
    assert!(e.to_string().contains("too short"), "{e}");
    println!("{e}");

    let (t, y) = paper001_log(paper001_config());
    let e = speed_err(&t[..4], &y[..4], 90.0);
    assert!(e.to_string().contains("too short"), "{e}");
    // 0.2 s of a τ = 0.084 s motor: still rising, not 6τ long.
    let e = speed_err(&t[..10], &y[..10], 90.0);
    assert!(e.to_string().contains("too short"), "{e}");
    println!("{e}");
}

#[test]
fn a_motor_that_never_moved_is_reported() {
    let t: Vec<f64> = (1..=500).map(|k| k as f64 * 0.02).collect();
    let zeros = vec![0.0; t.len()];
    let e = position_err(&t, &zeros, 100.0);
    assert!(matches!(e, IdentError::NeverMoved { .. }), "{e}");
    assert!(e.to_string().contains("never moved"), "{e}");
    let e = speed_err(&t, &zeros, 90.0);
    assert!(matches!(e, IdentError::NeverMoved { .. }), "{e}");
    // A motor that turned against the command.
    let (t, y) = paper000_log();
    let neg: Vec<f64> = y.iter().map(|v| -v).collect();
    let e = position_err(&t, &neg, 100.0);
    assert!(matches!(e, IdentError::WrongDirection { .. }), "{e}");
    // A motor that moved and then stalled for the whole last half.
    let (t, y) = paper001_log(paper001_config());
    let stalled: Vec<f64> = y.iter().map(|v| v.min(60.0)).collect();
    let e = speed_err(&t, &stalled, 90.0);
    assert!(matches!(e, IdentError::NotSteady { .. }), "{e}");
}

#[test]
fn zero_or_bad_commands_are_refused() {
    let (t, y) = paper000_log();
    for pwm in [0.0, 150.0, f64::NAN] {
        let e = position_err(&t, &y, pwm);
        assert!(matches!(e, IdentError::BadInput { .. }), "{pwm}: {e}");
        let e = speed_err(&t, &y, pwm);
        assert!(matches!(e, IdentError::BadInput { .. }), "{pwm}: {e}");
    }
    assert!(position_err(&t, &y, 0.0).to_string().contains("0 %"));
    for battery in [0.0, -8.0, f64::INFINITY] {
        let e = fit_position_step(&t, &y, 100.0, battery, Zeta::Fixed1).err();
        assert!(
            matches!(e, Some(IdentError::BadInput { .. })),
            "{battery}: {e:?}"
        );
    }
}

#[test]
fn non_finite_values_and_bad_times_are_refused() {
    let (t, mut y) = paper000_log();
    y[42] = f64::NAN;
    let e = position_err(&t, &y, 100.0);
    assert!(
        matches!(
            e,
            IdentError::NonFinite {
                what: "angle_deg",
                index: 42,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("angle_deg[42]"), "{e}");
    let e = speed_err(&t, &y, 100.0);
    assert!(matches!(e, IdentError::NonFinite { index: 42, .. }), "{e}");
    let (mut t, y) = paper000_log();
    t[7] = f64::INFINITY;
    assert!(matches!(
        position_err(&t, &y, 100.0),
        IdentError::NonFinite {
            what: "t_s",
            index: 7,
            ..
        }
    ));

    let (mut t, y) = paper000_log();
    t[9] = t[8];
    let e = position_err(&t, &y, 100.0);
    assert!(matches!(e, IdentError::BadTimes { index: 9, .. }), "{e}");
    let (mut t, y) = paper000_log();
    t[0] = -0.02;
    assert!(matches!(
        position_err(&t, &y, 100.0),
        IdentError::BadTimes { index: 0, .. }
    ));

    let (t, y) = paper000_log();
    let e = position_err(&t, &y[..400], 100.0);
    assert!(
        matches!(
            e,
            IdentError::LengthMismatch {
                times: 500,
                angles: 400
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("length mismatch"), "{e}");
    let e = speed_err(&t[..10], &y, 90.0);
    assert!(matches!(e, IdentError::LengthMismatch { .. }), "{e}");
}
