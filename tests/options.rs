//! Every command-line option that no other test exercised, each with the effect its
//! `--help` gives, in numbers. The expected numbers come from the simulator's model as
//! README and docs/…/control.md give it (paper 000's model (6): K = 3920/2025 rad/s/V, two
//! lags at 45 rad/s, volts = PWM/100 × battery; port C's gain 0.96 of A's, Coulomb
//! friction 25/20/30 rad/s² on A/B/C; the firmware regulator's integer P/I/D), or from
//! the rows of the CSV the same run wrote: never from the program's own summary.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{
    K_DPS_PER_V, mean_speed, out_in, port_rows, rows, run_err, run_err_out, run_json, run_rows,
    words,
};
use nxtscope::backend::Port;
use nxtscope::datalog::Sample;

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// The open-loop speed of a 100 % step from 1 s to 3 s, from the angles the CSV holds.
fn open_loop_speed(dir: &tempfile::TempDir, name: &str, extra: &[&str]) -> (f64, Vec<Sample>) {
    let mut a = vec!["step", "--power", "100", "--duration", "3"];
    a.extend_from_slice(extra);
    let (_, r) = run_rows(dir, name, &a);
    (mean_speed(&r, 1.0, 3.0), r)
}

// ---------------------------------------------------------------- the simulated brick

#[test]
fn battery_scales_the_open_loop_speed_by_the_voltage() {
    let dir = tempfile::tempdir().unwrap();
    let (v828, _) = open_loop_speed(&dir, "a", &[]);
    let (v72, r) = open_loop_speed(&dir, "b", &["--battery", "7.2"]);
    // Model (6) at steady state: ω = K·V, V = 100 % × battery. The angles are whole
    // degrees: 1° over the 2 s window is 0.5 deg/s.
    let expect = |battery: f64| K_DPS_PER_V * battery;
    assert!(
        (v828 - expect(8.28)).abs() <= 1.0,
        "8.28 V: {v828} deg/s, model {}",
        expect(8.28)
    );
    assert!(
        (v72 - expect(7.2)).abs() <= 1.0,
        "--battery 7.2: {v72} deg/s, model {} (8.28 V gives {v828})",
        expect(7.2)
    );
    assert!(
        (v72 / v828 - 7.2 / 8.28).abs() < 0.002,
        "ratio {}",
        v72 / v828
    );
    // The rows record the battery given.
    assert!(r.iter().all(|s| s.battery_v == 7.2));
    // Out of range is refused by value.
    let e = run_err_out(&dir, "c", &["step", "--battery", "13"]);
    assert!(e.contains("13 V is outside 0 V < battery <= 12 V"), "{e}");
}

#[test]
fn port_b_and_c_drive_their_own_motor_with_their_gain_and_friction() {
    let dir = tempfile::tempdir().unwrap();
    let (va, _) = open_loop_speed(&dir, "a", &[]);
    let (vb, rb) = open_loop_speed(&dir, "b", &["--port", "B"]);
    let (vc, rc) = open_loop_speed(&dir, "c", &["--port", "C"]);
    assert!(rb.iter().all(|s| s.port == Port::B), "rows on port B");
    assert!(rc.iter().all(|s| s.port == Port::C), "rows on port C");
    // B is the nominal motor without friction; C has 0.96 of its gain.
    assert!((vb - va).abs() <= 1.0, "B {vb} vs A {va}");
    let c_model = 0.96 * K_DPS_PER_V * 8.28;
    assert!((vc - c_model).abs() <= 1.0, "C {vc} vs {c_model}");
    // With friction, the steady speed loses fc/p (the deceleration over the lag's pole,
    // 45 rad/s): A 25 rad/s², B 20 rad/s².
    let (fa, _) = open_loop_speed(&dir, "fa", &["--friction"]);
    let (fb, _) = open_loop_speed(&dir, "fb", &["--friction", "--port", "B"]);
    let free = K_DPS_PER_V * 8.28;
    let loss = |fc: f64| (fc / 45.0_f64).to_degrees();
    assert!(
        (fa - (free - loss(25.0))).abs() <= 1.0,
        "A with friction {fa}, model {}",
        free - loss(25.0)
    );
    assert!(
        (fb - (free - loss(20.0))).abs() <= 1.0,
        "B with friction {fb}, model {}",
        free - loss(20.0)
    );
}

// ---------------------------------------------------------------- lab 1

/// The firmware's first regulation period (at 101 ms) from rest, as its integer
/// arithmetic gives it (`dOutputCalculateMotorPosition`): err = 50 counts, P = RegP/32 …,
/// pv = clamp(err·P, ±100), dv = err·D, acc = err/4, iv = acc·I, PWM = (pv + iv + dv)/2.
fn first_regulated_pwm(p: i32, i: i32, d: i32) -> f64 {
    let err = 50;
    let pv = (err * (p / 32)).clamp(-100, 100);
    let dv = err * (d / 32);
    let iv = (err / 4) * (i / 32);
    f64::from(((pv + iv + dv) / 2).clamp(-100, 100))
}

#[test]
fn reg_pid_sets_the_firmware_regulators_gains() {
    let dir = tempfile::tempdir().unwrap();
    for (pid, (p, i, d)) in [
        ("96,32,32", (96, 32, 32)),
        ("32,0,0", (32, 0, 0)),
        ("64,32,0", (64, 32, 0)),
        ("0,0,0", (0, 0, 0)),
    ] {
        let name = pid.replace(',', "_");
        let (v, r) = run_rows(
            &dir,
            &name,
            &["speed-reg", "--reg-pid", pid, "--duration", "1"],
        );
        // Rows 0.12 … 0.20 s read the PWM the first period set.
        let at = r.iter().find(|s| (s.t_s - 0.12).abs() < 1e-9).unwrap();
        let expect = first_regulated_pwm(p, i, d);
        assert_eq!(
            at.actual_pwm_pct, expect,
            "--reg-pid {pid}: the first regulated PWM {} vs {expect}",
            at.actual_pwm_pct
        );
        if pid != "96,32,32" {
            assert_eq!(v["reg_pid"], serde_json::json!([p, i, d]), "{v}");
        }
    }
    // All zero: the firmware applies nothing and the wheel stays.
    let (_, r) = run_rows(
        &dir,
        "zero",
        &["speed-reg", "--reg-pid", "0,0,0", "--duration", "1"],
    );
    assert!(
        r.iter()
            .all(|s| s.actual_pwm_pct == 0.0 && s.angle_deg == 0.0)
    );
    let e = run_err_out(&dir, "x", &["speed-reg", "--reg-pid", "1,2"]);
    assert!(e.contains("--reg-pid: give three values P,I,D"), "{e}");
}

// ---------------------------------------------------------------- lab 2

#[test]
fn d_on_measurement_and_d_filter_change_the_first_outputs_as_the_pid_equations_say() {
    let dir = tempfile::tempdir().unwrap();
    // A 20° step with Kp 0.5, Kd 0.1 at 20 ms: the motor has not moved at the first two
    // ticks (the first tick's PWM acts from it on), so e = 20 at both.
    let base = words("position --setpoint 20 --kp 0.5 --kd 0.1 --duration 1");
    let first = |name: &str, extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        let (_, r) = run_rows(&dir, name, &a);
        (r[0].pwm_pct, r[1].pwm_pct, r)
    };
    // On error: P 10 + D kd·Δe/dt = 0.1·20/0.02 = 100: 110, clamped to 100.
    let (u0, _, _) = first("err", &[]);
    assert_eq!(u0, 100.0);
    // On measurement: no kick, P alone, 10 %, as long as the angle has not moved.
    let (u0, u1, r) = first("meas", &["--d-on-measurement"]);
    assert_eq!((u0, u1), (10.0, 10.0));
    assert_eq!(r[1].angle_deg, 0.0);
    // Filtered, Tf = 0.06 s: D = (Tf·D_prev + kd·Δe)/(Tf + dt): D0 = 2/0.08 = 25, then
    // D1 = 0.06·25/0.08 = 18.75: PWM 35 and 28.75 → 29 (whole percent).
    let (u0, u1, r) = first("filt", &["--d-filter", "0.06"]);
    assert_eq!(r[1].angle_deg, 0.0);
    assert_eq!((u0, u1), (35.0, 29.0));
}

#[test]
fn sp_weight_scales_the_set_point_in_the_p_term_as_the_pid_equations_say() {
    let dir = tempfile::tempdir().unwrap();
    // A 20° step with Kp 2, Ki 10 at 20 ms: the first PWM is Kp·(b·20 − 0) + Ki·20·0.02.
    let base = words("position --setpoint 20 --kp 2 --ki 10 --duration 1");
    let first = |name: &str, extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        let (v, r) = run_rows(&dir, name, &a);
        (r[0].pwm_pct, v, r)
    };
    let (u0, _, _) = first("b1", &[]);
    assert_eq!(u0, 44.0);
    let (u0, v, r) = first("b05", &["--sp-weight", "0.5"]);
    assert_eq!(u0, 24.0);
    // The integral takes it the rest of the way: the step ends at its set-point.
    let last = r.last().unwrap().angle_deg;
    assert!((last - 20.0).abs() <= 1.0, "{last}");
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(v["sidecar"].as_str().unwrap()).unwrap())
            .unwrap();
    assert_eq!(side["params"]["setpoint_weight"], 0.5, "{side}");
    let e = run_err_out(&dir, "x", &["position", "--sp-weight", "1.5"]);
    assert!(e.contains("--sp-weight") && e.contains("0 … 1"), "{e}");
}

/// The first time after which every angle stays within `band` of the 500° step.
fn settling(r: &[Sample], band: f64) -> f64 {
    let out = r
        .iter()
        .rposition(|s| (s.angle_deg - 500.0).abs() > band * 500.0)
        .unwrap();
    r[out + 1].t_s
}

/// 10 %–90 % rise time, from the first samples at or past each level.
fn rise(r: &[Sample]) -> f64 {
    let at = |lvl: f64| r.iter().find(|s| s.angle_deg >= lvl).unwrap().t_s;
    at(450.0) - at(50.0)
}

#[test]
fn band_and_max_rise_judge_the_step_of_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["position", "--kp", "1", "--kd", "0.02", "--max-rise", "0.3"];
    let (v2, r) = run_rows(&dir, "two", &args);
    let mut a5 = args.to_vec();
    a5.extend_from_slice(&["--band", "0.05"]);
    let (v5, _) = run_rows(&dir, "five", &a5);
    let ts2 = f(&v2["step"], "settling_time_s");
    let ts5 = f(&v5["step"], "settling_time_s");
    // Within one sample of the CSV's own last exit from the band (the metric
    // interpolates the crossing).
    assert!((ts2 - settling(&r, 0.02)).abs() <= 0.02, "{ts2}");
    assert!((ts5 - settling(&r, 0.05)).abs() <= 0.02, "{ts5}");
    assert!(ts5 < ts2, "a wider band settles sooner: {ts5} vs {ts2}");
    // --max-rise: a spec item "rise", judged on the rise time of the CSV.
    let tr = f(&v2["step"], "rise_time_s");
    assert!((tr - rise(&r)).abs() <= 0.02, "{tr} vs {}", rise(&r));
    let spec = v2["spec"].as_array().unwrap();
    let item = spec
        .iter()
        .find(|c| c["item"] == "rise")
        .expect("a rise item");
    assert_eq!(f(item, "limit"), 0.3);
    assert_eq!(item["pass"], tr <= 0.3);
    assert!((f(item, "margin") - (0.3 - tr)).abs() < 1e-12);
    assert_eq!(v2["spec_pass"], false, "rise {tr} > 0.3");
    // A limit above the rise passes.
    let (v, _) = run_rows(
        &dir,
        "ok",
        &["position", "--kp", "1", "--kd", "0.02", "--max-rise", "0.6"],
    );
    assert_eq!(v["spec_pass"], true, "{v}");
}

/// The half peak-to-peak of the angle around the set-point over the last `secs` of rows.
fn half_p2p(r: &[Sample], secs: f64) -> f64 {
    let t_end = r.last().unwrap().t_s;
    let w = r.iter().filter(|s| s.t_s >= t_end - secs);
    let (lo, hi) = w.fold((f64::MAX, f64::MIN), |(lo, hi), s| {
        (lo.min(s.angle_deg), hi.max(s.angle_deg))
    });
    (hi - lo) / 2.0
}

#[test]
fn relay_hysteresis_lengthens_the_cycle_and_excursion_bounds_the_angle() {
    let dir = tempfile::tempdir().unwrap();
    let (v0, r0) = run_rows(&dir, "h0", &["relay"]);
    let (v2, r2) = run_rows(&dir, "h2", &["relay", "--hysteresis", "2"]);
    // Ku = 4d/(πa), a the amplitude of the angle in the CSV (whole degrees, ±1°).
    for (v, r) in [(&v0, &r0), (&v2, &r2)] {
        let a = half_p2p(r, 0.4);
        let ku = 4.0 * 40.0 / (std::f64::consts::PI * a);
        assert!(
            (f(v, "ku_pct_per_deg") - ku).abs() <= 0.12 * ku,
            "Ku {} vs 4d/(πa) {ku} with a = {a}",
            f(v, "ku_pct_per_deg")
        );
    }
    // With hysteresis ε the cycle sits where the loop's phase is −180° + asin(ε/a)
    // (control.md): model (6) with the ZOH's half sample, −90° − 2·atan(ω/45) − ω·Ts/2,
    // gives ω = 28.5 rad/s for ε = 2, a = 12.7°: Tu 0.220 s, longer than without
    // (0.194 s). The relay's cycle locks to whole samples: within 10 %.
    let a2 = f(&v2, "amplitude_deg");
    let target = (-180.0 + (2.0 / a2).asin().to_degrees()).to_radians();
    let phase = |w: f64| -std::f64::consts::FRAC_PI_2 - 2.0 * (w / 45.0).atan() - w * 0.01;
    let (mut lo, mut hi) = (1.0, 45.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if phase(mid) > target {
            lo = mid
        } else {
            hi = mid
        }
    }
    let tu_model = 2.0 * std::f64::consts::PI / lo;
    let tu2 = f(&v2, "tu_s");
    assert!(
        (tu2 - tu_model).abs() <= 0.1 * tu_model,
        "Tu with --hysteresis 2: {tu2} vs {tu_model}"
    );
    assert!(tu2 > f(&v0, "tu_s") + 0.02, "{tu2} vs {}", f(&v0, "tu_s"));
    assert!(a2 > f(&v0, "amplitude_deg"));
    // --excursion 5: the first relay half-cycle leaves the set-point by more; the run
    // ends at once, naming the limit; 90 (the default) lets the cycle form.
    let e = run_err_out(&dir, "x", &["relay", "--excursion", "5"]);
    assert!(
        e.contains("(limit 5°)") && e.contains("left the set-point"),
        "{e}"
    );
    assert!(half_p2p(&r0, 0.4) < 90.0);
}

/// The gains of each level, in order, from the CSV's kp column.
fn levels_kp(r: &[Sample]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for s in r {
        if let Some(kp) = s.kp
            && out.last().is_none_or(|l| l.1 != kp)
        {
            out.push((s.t_s, kp));
        }
    }
    out
}

#[test]
fn zn_search_kp_start_factor_level_and_step_set_its_levels() {
    let dir = tempfile::tempdir().unwrap();
    // --kp-start 2 --factor 1.5: the levels run Kp 2, 3, 4.5, 6.75 … in the CSV, each
    // watched for --level 1 s, excited by a --step 20 set-point step.
    let zn = |name: &str, level: &str| {
        let a = format!("zn-search --kp-start 2 --factor 1.5 --level {level} --step 20");
        run_rows(&dir, name, &words(&a))
    };
    let (v, r) = zn("zn", "1");
    let lv = levels_kp(&r);
    assert!(lv.len() >= 3, "{lv:?}");
    for (i, (_, kp)) in lv.iter().take(3).enumerate() {
        let expect = 2.0 * 1.5_f64.powi(i as i32);
        assert!((kp - expect).abs() < 1e-9, "level {i}: Kp {kp} vs {expect}");
    }
    // Each level lasts the same time, --level plus the search's own settling between
    // levels; one second more per level with --level 2.
    let gaps: Vec<f64> = lv.windows(2).take(2).map(|w| w[1].0 - w[0].0).collect();
    let (_, r2) = zn("zn2", "2");
    let lv2 = levels_kp(&r2);
    let gaps2: Vec<f64> = lv2.windows(2).take(2).map(|w| w[1].0 - w[0].0).collect();
    assert!(gaps[0] >= 1.0 - 1e-9, "{gaps:?}");
    for (g, g2) in gaps.iter().zip(&gaps2) {
        assert!((g2 - g - 1.0).abs() < 0.05, "{gaps:?} vs {gaps2:?}");
    }
    // The set-point moves by --step at each level's start.
    let sps: Vec<f64> = r.iter().filter_map(|s| s.setpoint_deg).collect();
    let moves: Vec<f64> = sps
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .filter(|d| *d > 1e-9)
        .collect();
    assert!(!moves.is_empty());
    assert!(
        moves.iter().all(|d| (d - 20.0).abs() < 1e-9),
        "set-point moves {moves:?}"
    );
    // Ku is the gain of the level judged sustained, a gain the CSV's rows ran with.
    let ku = f(&v, "ku_pct_per_deg");
    let sustained = v["levels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["verdict"] == "sustained")
        .expect("a sustained level");
    assert_eq!(f(sustained, "kp"), ku);
    assert!(
        lv.iter().any(|l| l.1 == ku),
        "Ku {ku} in the CSV's kp column"
    );
}

// ---------------------------------------------------------------- paper 001

#[test]
fn kl_and_kr_feed_the_count_difference_to_each_motor() {
    let dir = tempfile::tempdir().unwrap();
    for (kl, kr) in [(1.0, 0.0), (0.0, 2.0), (0.5, 0.5)] {
        let (kls, krs) = (kl.to_string(), kr.to_string());
        let (_, r) = run_rows(
            &dir,
            &format!("cc_{kls}_{krs}"),
            &["cross-coupled", "--kl", &kls, "--kr", &krs],
        );
        let b = port_rows(&r, Port::B);
        let c = port_rows(&r, Port::C);
        let from = b.iter().position(|s| s.event == "cross-coupled").unwrap();
        let (b0, c0) = (b[from].angle_deg, c[from].angle_deg);
        // Paper 001: pow_B = 90 − K_L·err, pow_C = 90 + K_R·err, err = count_B − count_C
        // from the run's start; each tick's power from that tick's counts (whole %).
        let mut checked = 0;
        for k in from..b.len() - 1 {
            let err = (b[k].angle_deg - b0) - (c[k].angle_deg - c0);
            let pb = (90.0 - kl * err).round().clamp(-100.0, 100.0);
            let pc = (90.0 + kr * err).round().clamp(-100.0, 100.0);
            assert_eq!(
                (b[k].pwm_pct, c[k].pwm_pct),
                (pb, pc),
                "--kl {kl} --kr {kr} at {} s, err {err}",
                b[k].t_s
            );
            checked += 1;
        }
        assert!(checked > 50);
    }
}

#[test]
fn rest_is_the_pause_between_the_two_runs() {
    let dir = tempfile::tempdir().unwrap();
    let (v, r) = run_rows(
        &dir,
        "rest",
        &["cross-coupled", "--rest", "0.5", "--duration", "1"],
    );
    let b = port_rows(&r, Port::B);
    let t = |ev: &str| b.iter().find(|s| s.event == ev).unwrap().t_s;
    assert_eq!(t("rest"), 1.0);
    assert_eq!(t("cross-coupled"), 1.5);
    assert_eq!(f(&v, "duration_s"), 2.5);
}

// ---------------------------------------------------------------- another tool's CSV

/// Model (6)'s response to a 100 % step at 0.1 s, at 8.28 V, as another tool would log
/// it: `Tick` in ms, `Angle` in radians, `Power` in %; written to `DIR/nxc.csv`, its path.
fn foreign_csv_rad(dir: &tempfile::TempDir) -> String {
    let path = dir.path().join("nxc.csv");
    let k = 3920.0 / 2025.0 * 8.28;
    let w = 45.0_f64;
    let mut s = String::from("Tick,Angle,Power\n");
    for i in 0..=500 {
        let t = f64::from(i) * 0.02;
        let ts = t - 0.1;
        let th = if ts <= 0.0 {
            0.0
        } else {
            k * (ts - 2.0 / w + (ts + 2.0 / w) * (-w * ts).exp())
        };
        let p = if ts < 0.0 { 0 } else { 100 };
        s.push_str(&format!("{:.0},{th:.9},{p}\n", t * 1000.0));
    }
    std::fs::write(&path, s).unwrap();
    path.display().to_string()
}

/// `identify CSV` of another tool's log as `foreign_csv_rad` writes it (its time in ms in
/// column Tick, its angle in column Angle), with `extra` options.
fn identify_nxc(csv: &str, extra: &[&str]) -> serde_json::Value {
    let mut a = vec!["identify", csv];
    a.extend(words("--time-col Tick --angle-col Angle --time-unit ms"));
    a.extend_from_slice(extra);
    run_json(&a)
}

#[test]
fn angle_unit_rad_imports_radians_as_radians() {
    let dir = tempfile::tempdir().unwrap();
    let csv = foreign_csv_rad(&dir);
    let v = identify_nxc(&csv, &["--pwm-col", "Power", "--angle-unit", "rad"]);
    // The data are model (6): K = 3920/2025 = 1.9358 rad/s/V, ωn = 45 rad/s.
    let k = f(&v["model"], "k_rad_per_s_per_v");
    assert!(
        (k - 3920.0 / 2025.0).abs() < 1e-3,
        "--angle-unit rad: K {k} rad/s/V, the data are model (6)'s 1.9358"
    );
    assert!((f(&v["model"], "wn_rad_per_s") - 45.0).abs() < 0.05, "{v}");
    // The same numbers read as degrees are 180/π times smaller.
    let kd = f(
        &identify_nxc(&csv, &["--pwm-col", "Power", "--angle-unit", "deg"])["model"],
        "k_rad_per_s_per_v",
    );
    assert!(
        (k / kd - 180.0 / std::f64::consts::PI).abs() < 0.01,
        "rad {k} vs deg {kd}"
    );
}

// ---------------------------------------------------------------- plot's overrides

fn svg_of(dir: &tempfile::TempDir, name: &str, args: &[&str]) -> (serde_json::Value, String) {
    let out = out_in(dir, name);
    let mut a = vec!["plot"];
    a.extend_from_slice(args);
    a.extend_from_slice(&["-o", &out]);
    let v = run_json(&a);
    (v, std::fs::read_to_string(&out).unwrap())
}

#[test]
fn plot_overrides_change_the_figure_as_help_says() {
    let dir = tempfile::tempdir().unwrap();
    let csv = out_in(&dir, "pos.csv");
    let spec = words("position --kp 1 --kd 0.02 --max-overshoot 5 --max-settling 1");
    let (run, r) = run_rows(&dir, "pos", &spec);
    let ts = f(&run["step"], "settling_time_s");
    // The sidecar's spec and 2 % band, as the run judged.
    let (_, svg) = svg_of(&dir, "a.svg", &[&csv]);
    assert!(svg.contains("settling band ±2 %"));
    assert!(svg.contains(&format!("settling limit 1 s (measured {ts:.2} s: pass)")));
    // --max-settling 0.5: the same run fails against it.
    let (_, svg) = svg_of(&dir, "b.svg", &[&csv, "--max-settling", "0.5"]);
    assert!(svg.contains(&format!("settling limit 0.5 s (measured {ts:.2} s: FAIL)")));
    assert!(svg.contains("does NOT meet the design spec"));
    // --max-rise 0.3: a rise limit appears, judged on the CSV's rise time.
    let tr = rise(&r);
    let (_, svg) = svg_of(&dir, "c.svg", &[&csv, "--max-rise", "0.3"]);
    let label = format!(
        "rise limit 0.3 s (measured {:.2} s: FAIL)",
        f(&run["step"], "rise_time_s")
    );
    assert!(svg.contains(&label), "{label} (CSV rise {tr})");
    // --band 0.05: the band and the settling time with it (as the CSV gives it).
    let (_, svg) = svg_of(&dir, "d.svg", &[&csv, "--band", "0.05"]);
    assert!(svg.contains("settling band ±5 %"));
    let t5 = settling(&r, 0.05);
    assert!(t5 < ts);
    assert!(
        !svg.contains(&format!("(measured {ts:.2} s")),
        "the settling time is the 5 % band's"
    );
    // --title and --size.
    let (v, svg) = svg_of(
        &dir,
        "e.svg",
        &[&csv, "--title", "Lab 2, group 3", "--size", "800x500"],
    );
    assert_eq!(v["title"], "Lab 2, group 3");
    assert_eq!(v["size_px"], serde_json::json!([800, 500]));
    assert!(svg.contains("width=\"800\"") && svg.contains("height=\"500\""));
    assert!(svg.contains("Lab 2, group 3"));
    // --kind trace on a position log: the trace figure, with the CSV's row count.
    let (v, svg) = svg_of(&dir, "f.svg", &[&csv, "--kind", "trace"]);
    assert_eq!(v["kind"], "trace");
    assert!(svg.contains(&format!("{} samples", r.len())));
}

#[test]
fn plot_ku_and_bode_gains_are_what_is_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let csv = out_in(&dir, "relay.csv");
    run_json(&["run", "relay", "--out", &csv]);
    let (_, svg) = svg_of(&dir, "osc.svg", &[&csv, "--ku", "6"]);
    assert!(svg.contains("Ku = 6.000 %/deg"), "--ku 6 is marked");
    // --kind bode with gains: the loop's margins are the `margins` command's for them.
    let m = run_json(&["margins", "--kp", "1", "--ki", "0.2", "--kd", "0.02"]);
    let d = &m["discrete"];
    let (v, _) = svg_of(
        &dir,
        "bode.svg",
        &["--kind", "bode", "--kp", "1", "--ki", "0.2", "--kd", "0.02"],
    );
    let title = v["title"].as_str().unwrap();
    assert!(
        title.contains(&format!("PM {:.2}°", f(d, "phase_margin_deg")))
            || title.contains(&format!("PM {:.1}°", f(d, "phase_margin_deg"))),
        "{title} vs {m}"
    );
    // Without gains: the plant alone, model (6)'s GM of the ZOH plant.
    let (v0, _) = svg_of(&dir, "bode0.svg", &["--kind", "bode"]);
    assert_ne!(v0["title"], v["title"]);
}

// ---------------------------------------------------------------- no brick there

#[test]
fn a_missing_serial_port_or_no_usb_brick_fails_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let logs_s = logs.display().to_string();
    for backend in ["serial:/missing/nxt", "usb"] {
        let mut a = words("run step --duration 1 --backend");
        a.extend_from_slice(&[backend, "--logs", &logs_s]);
        let e = run_err(&a);
        assert!(
            e.starts_with("link to the brick failed: "),
            "{backend}: {e}"
        );
        if backend.starts_with("serial") {
            assert!(e.contains("/missing/nxt: cannot open"), "{e}");
        }
        assert!(!logs.exists(), "{backend}: nothing written");
        // The TUI: the same error, before the terminal is taken (exit 1).
        let out = Command::new(env!("CARGO_BIN_EXE_nxtscope"))
            .args(["--backend", backend, "--logs", &logs_s])
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{backend}: {err}");
        assert!(
            err.starts_with("nxtscope: error: link to the brick failed: "),
            "{backend}: {err}"
        );
        assert!(!logs.exists());
    }
    // A simulator-only option on a brick is refused by name before it is opened.
    let e = run_err(&words(
        "run step --backend serial:/missing/nxt --battery 7.2",
    ));
    assert!(e.contains("--battery is only for the simulator"), "{e}");
}

#[test]
fn tui_options_out_of_range_are_refused_before_the_terminal_is_taken() {
    for (args, msg) in [
        (
            &["--fps", "0"][..],
            "--fps 0: give 1 to 120 frames per second",
        ),
        (
            &["--fps", "121"][..],
            "--fps 121: give 1 to 120 frames per second",
        ),
        (
            &["--period-ms", "2"][..],
            "--period-ms: 2 ms: the TUI runs the loop at 5 to 1000 ms",
        ),
        (
            &["--theme", "nosuch"][..],
            "--theme nosuch: no such theme (themes: dark, light, high-contrast, monochrome)",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_nxtscope"))
            .args(args)
            .env("HOME", "/nonexistent")
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert_eq!(err.trim(), format!("nxtscope: error: {msg}"), "{args:?}");
    }
}

// ---------------------------------------------------------------- probe and emulate

/// `run step --backend BACKEND ARGS… --out CSV`.
fn step_on<'a>(backend: &'a str, args: &[&'a str], csv: &'a str) -> Vec<&'a str> {
    let mut a = vec!["run", "step", "--backend", backend];
    a.extend_from_slice(args);
    a.extend_from_slice(&["--out", csv]);
    a
}

/// `nxtscope emulate ARGS --link DIR/NAME`, its first line (the pseudo-terminal) read.
struct Emulate {
    child: std::process::Child,
    pty: String,
    link: std::path::PathBuf,
}

impl Emulate {
    fn start(dir: &tempfile::TempDir, name: &str, args: &[&str]) -> Emulate {
        let link = dir.path().join(name);
        let mut child = Command::new(env!("CARGO_BIN_EXE_nxtscope"))
            .arg("emulate")
            .args(args)
            .arg("--link")
            .arg(&link)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        Emulate {
            child,
            pty: line.trim().to_string(),
            link,
        }
    }

    /// The `--backend` of the brick it serves, by its link.
    fn backend(&self) -> String {
        format!("serial:{}", self.link.display())
    }

    /// Ctrl-C: the exit status and what it said.
    fn stop(mut self) -> (std::process::ExitStatus, String) {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).unwrap();
        let st = common::wait_exit(&mut self.child, Duration::from_secs(10));
        let mut err = String::new();
        std::io::Read::read_to_string(self.child.stderr.as_mut().unwrap(), &mut err).unwrap();
        (st, err)
    }
}

impl Drop for Emulate {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn emulate_serves_a_brick_that_probe_finds_and_a_run_drives() {
    // Wall-clock measurements: one at a time in this binary.
    let _rt = common::realtime_lock();
    let dir = tempfile::tempdir().unwrap();
    let emu = Emulate::start(&dir, "nxt", &["--link-profile", "bluetooth"]);
    assert!(emu.pty.starts_with("/dev/pts/"), "{}", emu.pty);
    // --link: a symbolic link to the pseudo-terminal it printed.
    assert_eq!(
        std::fs::read_link(&emu.link).unwrap().display().to_string(),
        emu.pty
    );
    let l = emu.link.display().to_string();
    // probe --serial: the virtual brick with the simulator's battery (8.28 V).
    let p = run_json(&["probe", "--serial", &l]);
    let b = &p["bricks"][0];
    assert_eq!(b["link"], format!("serial:{l}"));
    assert_eq!(b["firmware"], "1.29");
    assert_eq!(f(b, "battery_v"), 8.28);
    // The bluetooth profile: 30 ms a reply; the round trips and the period auto picks
    // show it (p90 × 1.25 in whole 5 ms: 40 or 45 ms).
    let backend = format!("serial:{l}");
    let bt = out_in(&dir, "bt.csv");
    let v = run_json(&step_on(
        &backend,
        &["--period-ms", "auto", "--duration", "0.5"],
        &bt,
    ));
    let rtt = f(&v["link"], "rtt_ms_p50");
    // 30 ms a reply, plus what a busy machine adds.
    assert!((30.0..45.0).contains(&rtt), "round trip {rtt} ms");
    assert!((40.0..=50.0).contains(&f(&v, "period_ms")), "{v}");
    let (st, err) = emu.stop();
    assert_eq!(st.code(), Some(130), "{err}");
    assert!(err.contains("SIGINT"), "{err}");
    // probe where there is nothing: the reason, per place tried, and exit non-zero.
    let e = run_err(&["probe", "--serial", &l]);
    assert!(e.contains("no NXT brick found"), "{e}");
}

#[test]
fn emulate_latency_and_faults_do_what_they_say() {
    // Wall-clock measurements: one at a time in this binary.
    let _rt = common::realtime_lock();
    let dir = tempfile::tempdir().unwrap();
    // --latency-ms 15 on the ideal link: every round trip at least 15 ms.
    let emu = Emulate::start(&dir, "lat", &["--latency-ms", "15"]);
    let lat = out_in(&dir, "lat.csv");
    let v = run_json(&step_on(
        &emu.backend(),
        &["--period-ms", "40", "--duration", "0.4"],
        &lat,
    ));
    let rtt = f(&v["link"], "rtt_ms_p50");
    assert!(
        (15.0..21.0).contains(&rtt),
        "--latency-ms 15: round trip {rtt} ms"
    );
    drop(emu);
    // --drop-after, --garbage-after, --truncate-after: the run ends with the link's
    // error, after the link check's telegrams and some ticks.
    for (flag, what) in [
        ("--drop-after", "no reply"),
        ("--garbage-after", ""),
        ("--truncate-after", ""),
    ] {
        let emu = Emulate::start(&dir, flag.trim_start_matches('-'), &[flag, "60"]);
        let csv = out_in(&dir, &format!("{}.csv", flag.trim_start_matches('-')));
        let e = run_err(&step_on(&emu.backend(), &["--duration", "3"], &csv));
        assert!(
            e.contains("keep every sample up to the failure"),
            "{flag}: {e}"
        );
        assert!(e.contains(what), "{flag}: {e}");
        let n = rows(csv.as_ref()).len();
        assert!(n > 0 && n < 150, "{flag}: {n} rows before the fault");
    }
}

/// The steady speed (deg/s) of a 90 % step on a virtual brick `emulate ARGS…` serves,
/// over the last 2 s of 3 s (τ = 0.084 s is long past; a long window, so that a late
/// read on a busy machine weighs little).
fn emulated_speed_at_90(dir: &tempfile::TempDir, name: &str, args: &[&str]) -> f64 {
    let emu = Emulate::start(dir, name, args);
    let csv = out_in(dir, &format!("{name}.csv"));
    run_json(&step_on(
        &emu.backend(),
        &["--power", "90", "--duration", "3"],
        &csv,
    ));
    let r = rows(csv.as_ref());
    let t_end = r.last().unwrap().t_s;
    mean_speed(&r, t_end - 2.0, t_end)
}

#[test]
fn emulate_profile_paper001_is_the_speed_model_behind_the_link() {
    // Wall-clock measurements: one at a time in this binary.
    let _rt = common::realtime_lock();
    let dir = tempfile::tempdir().unwrap();
    // Paper 001's model (8): 90 % → 133 rpm = 798 deg/s at steady state; paper 000's
    // gives 0.9·K·8.28 = 826.6 deg/s (K = 1.9356 rad/s/V = 110.9 deg/s/V).
    let v001 = emulated_speed_at_90(&dir, "p1", &["--profile", "paper001"]);
    let v000 = emulated_speed_at_90(&dir, "p0", &[]);
    let (m001, m000) = (133.0 * 6.0, 0.9 * 1.9356f64.to_degrees() * 8.28);
    // A busy machine delays the virtual brick's wall clock alike in both runs: the
    // ratio is the model's to 1.5 % (the models are 3.4 % apart), each speed its
    // model's to 5 %.
    let ratio = v001 / v000;
    assert!(
        (ratio - m001 / m000).abs() <= 0.015 * (m001 / m000),
        "paper001 / paper000: {v001:.1} / {v000:.1} = {ratio:.4}, the models' {:.4}",
        m001 / m000
    );
    assert!(
        (v001 - m001).abs() <= 0.06 * m001,
        "{v001} vs paper 001's {m001}"
    );
    assert!(
        (v000 - m000).abs() <= 0.06 * m000,
        "{v000} vs paper 000's {m000}"
    );
}

/// The 256-colour index a theme file gives `key` (`key = "ansi:N"`), read from the file.
fn theme_ansi(theme: &str, key: &str) -> u8 {
    let text = std::fs::read_to_string(format!("themes/{theme}.toml")).unwrap();
    text.lines()
        .find_map(|l| {
            let (k, v) = l.split_once('=')?;
            (k.trim() == key).then(|| {
                let v = v.split('#').next().unwrap().trim().trim_matches('"');
                v.strip_prefix("ansi:").unwrap().parse().unwrap()
            })
        })
        .unwrap_or_else(|| panic!("{key} in {theme}.toml"))
}

/// The header's number before `unit` (e.g. "25.0 Hz").
fn header_number(header: &str, unit: &str) -> Option<f64> {
    let i = header.find(unit)?;
    header[..i].split_whitespace().last()?.parse().ok()
}

#[test]
fn tui_port_period_fps_and_theme_options_take_effect() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let args: Vec<String> = words("--port B --period-ms 40 --fps 10 --theme light --logs")
        .iter()
        .map(|s| s.to_string())
        .chain([logs.display().to_string()])
        .collect();
    let mut tui = common::TuiInPty::start(&args, None);
    // The header: port B, the loop at 1/40 ms = 25 Hz; the frames capped at 10 a second.
    tui.wait_for("the header's rate", Duration::from_secs(15), |s| {
        header_number(&s[0], " Hz").is_some_and(|hz| hz > 0.0)
    });
    let from = tui.written();
    let t0 = std::time::Instant::now();
    // A step there and back: the charts move for the whole second and a half.
    tui.keys(b"s");
    std::thread::sleep(Duration::from_millis(750));
    tui.keys(b"s");
    std::thread::sleep(Duration::from_millis(750));
    let frames = tui.frames_since(from);
    let cap = t0.elapsed().as_secs_f64() * 10.0 + 2.0;
    assert!(
        frames > 0 && frames as f64 <= cap,
        "--fps 10: {frames} frames in {:?}",
        t0.elapsed()
    );
    let s = tui.screen();
    assert!(s[0].contains("sim B "), "{}", s[0]);
    let hz = header_number(&s[0], " Hz").unwrap();
    assert!((hz - 25.0).abs() <= 0.5, "--period-ms 40: {}", s[0]);
    // --theme light: the title in light.toml's title colour on its background.
    let (fg, bg) = tui.colours(0, 1);
    assert_eq!(
        (fg, bg),
        (
            vt100::Color::Idx(theme_ansi("light", "title")),
            vt100::Color::Idx(theme_ansi("light", "background"))
        )
    );
    // A recording of a step: every row on port B, 40 ms apart, and motor B went there.
    tui.keys(b"w");
    tui.wait_for("recording", Duration::from_secs(5), |s| {
        s[0].contains("REC")
    });
    tui.keys(b"s");
    std::thread::sleep(Duration::from_millis(2000));
    tui.keys(b"w");
    tui.wait_for("saved", Duration::from_secs(5), |s| {
        s[0].contains("not recording")
    });
    tui.keys(b"q");
    let (status, _) = tui.finish();
    assert!(status.success());
    let csv = std::fs::read_dir(&logs)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "csv"))
        .expect("the recording");
    let r = rows(&csv);
    assert!(r.len() > 20, "{} rows", r.len());
    assert!(r.iter().all(|s| s.port == Port::B));
    // The median spacing (a busy machine may delay a tick now and then).
    let mut gaps: Vec<f64> = r.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
    gaps.sort_by(f64::total_cmp);
    let median = gaps[gaps.len() / 2];
    assert!(
        (median - 0.04).abs() < 0.002,
        "--period-ms 40: rows {median} s apart"
    );
    let last = r.last().unwrap();
    assert!(
        (last.angle_deg - 500.0).abs() <= 5.0,
        "motor B at {}",
        last.angle_deg
    );
}

#[test]
fn a_broken_log_or_sidecar_given_to_plot_or_identify_is_named_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = out_in(&dir, "good.csv");
    run_json(&["run", "position", "--duration", "2", "--out", &good]);
    let text = std::fs::read_to_string(&good).unwrap();
    let sidecar = std::fs::read_to_string(dir.path().join("good.json")).unwrap();
    let svg = out_in(&dir, "x.svg");
    // A cell that is not a number: line 5 (the header is line 1), its column named.
    let bad = dir.path().join("cell.csv");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut cells: Vec<String> = lines[4].split(',').map(str::to_string).collect();
    cells[4] = format!("x{}", cells[4]);
    lines[4] = cells.join(",");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    std::fs::write(dir.path().join("cell.json"), &sidecar).unwrap();
    let b = bad.display().to_string();
    let want = format!(
        "{b}: line 5, column 'angle_deg': '{}' is not a finite number",
        cells[4]
    );
    assert_eq!(run_err(&["identify", &b]), want);
    assert_eq!(run_err(&["plot", &b, "-o", &svg]), want);
    // A header without the columns: named, with what to do for another tool's CSV.
    let cut = dir.path().join("cut.csv");
    let three: Vec<String> = text
        .lines()
        .map(|l| l.split(',').take(3).collect::<Vec<_>>().join(","))
        .collect();
    std::fs::write(&cut, three.join("\n") + "\n").unwrap();
    let c = cut.display().to_string();
    for e in [
        run_err(&["identify", &c]),
        run_err(&["plot", &c, "-o", &svg]),
    ] {
        assert!(
            e.starts_with(&format!(
                "{c}: line 1: header is missing required column(s) 'setpoint_dps'"
            )),
            "{e}"
        );
        assert!(
            e.ends_with("name its columns with --time-col and --angle-col)"),
            "{e}"
        );
    }
    // A sidecar cut short, and one of a newer format: plot reads it and says which.
    for (name, json, msg) in [
        (
            "short",
            "{\"format\": \"nxtscope-datalog/1\", ".to_string(),
            "invalid sidecar JSON: EOF while parsing a value",
        ),
        (
            "newer",
            sidecar.replace("nxtscope-datalog/1", "nxtscope-datalog/9"),
            "written by a newer nxtscope (format 9); this one reads format 1",
        ),
    ] {
        let csv = dir.path().join(format!("{name}.csv"));
        std::fs::write(&csv, &text).unwrap();
        let side = dir.path().join(format!("{name}.json"));
        std::fs::write(&side, json).unwrap();
        let e = run_err(&["plot", &csv.display().to_string(), "-o", &svg]);
        assert!(
            e.starts_with(&format!("{}: {msg}", side.display())),
            "{name}: {e}"
        );
    }
    assert!(
        !std::path::Path::new(&svg).exists(),
        "no figure from a broken log"
    );
}

/// The numbers an SVG writes as text (tick labels and the like), in order.
fn svg_numbers(svg: &str) -> Vec<f64> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let inner = t.split_once('>')?.1.split('<').next()?;
            inner.trim().parse().ok()
        })
        .collect()
}

/// The numerator of a title's model "θ/V = N/(s³ + …)".
fn title_num(v: &serde_json::Value) -> f64 {
    let t = v["title"].as_str().unwrap();
    t.split("θ/V = ")
        .nth(1)
        .and_then(|x| x.split('/').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("{t}"))
}

#[test]
fn plot_battery_zeta_model_gains_x_max_and_port_overrides() {
    let dir = tempfile::tempdir().unwrap();
    let ident = out_in(&dir, "ident.csv");
    let fit = run_json(&["run", "identify", "--out", &ident]);
    // --battery: the fit's K is rad/s per volt, volts = PWM × battery: the model's
    // numerator K·ωn² scales by 8.28/7.2.
    let (v0, _) = svg_of(&dir, "fit.svg", &[&ident, "--kind", "model-fit"]);
    let (v1, _) = svg_of(
        &dir,
        "fit72.svg",
        &[&ident, "--kind", "model-fit", "--battery", "7.2"],
    );
    let (n0, n1) = (title_num(&v0), title_num(&v1));
    let k = f(&fit["model"], "k_rad_per_s_per_v");
    let wn = f(&fit["model"], "wn_rad_per_s");
    assert!(
        (n0 - k * wn * wn).abs() <= 0.5,
        "{n0} vs K ωn² {}",
        k * wn * wn
    );
    assert!(
        (n1 - n0 * 8.28 / 7.2).abs() <= 1.0,
        "--battery 7.2: {n1} vs {}",
        n0 * 8.28 / 7.2
    );
    // --zeta free: the fit `identify --zeta free` makes, 2ζωn in the title.
    let free = run_json(&["identify", &ident, "--zeta", "free"]);
    let (vz, _) = svg_of(
        &dir,
        "fitz.svg",
        &[&ident, "--kind", "model-fit", "--zeta", "free"],
    );
    let two_zeta_wn = 2.0 * f(&free["model"], "zeta") * f(&free["model"], "wn_rad_per_s");
    assert!(
        vz["title"]
            .as_str()
            .unwrap()
            .contains(&format!("{two_zeta_wn:.2}s²")),
        "{} vs 2ζωn {two_zeta_wn}",
        vz["title"]
    );
    // --x-max 0.5: the time axis ends at 0.5 s, the angle axis no higher than what
    // the CSV reaches by 0.6 s.
    let (_, svg) = svg_of(
        &dir,
        "fitx.svg",
        &[&ident, "--kind", "model-fit", "--x-max", "0.5"],
    );
    let nums = svg_numbers(&svg);
    assert!(nums.contains(&0.5) && !nums.contains(&10.0), "{nums:?}");
    let r = rows(ident.as_ref());
    let top = nums.iter().copied().fold(f64::MIN, f64::max);
    assert!(top < common::angle_at(&r, 0.6), "{top}");
    // --num/--den and --kp/--kd on a validate log: the loop gain is the product of the
    // plant's gain and Kp, Kd: half the numerator predicts what half the gains do, for
    // the linear model (with the actuator, ±100 % of half a plant is half the speed).
    let val = out_in(&dir, "val.csv");
    run_json(&[
        "run", "validate", "--kp", "1.0801", "--kd", "0.08514", "--out", &val,
    ]);
    let predicted = |svg: &str| -> String {
        svg.split("linear model (no saturation): ")
            .nth(1)
            .and_then(|s| s.split('<').next())
            .expect("the linear prediction's legend")
            .to_string()
    };
    let (_, half_plant) = svg_of(
        &dir,
        "v1.svg",
        &[&val, "--num", "1960", "--den", "1,90,2025,0"],
    );
    let (_, half_gains) = svg_of(
        &dir,
        "v2.svg",
        &[&val, "--kp", "0.54005", "--kd", "0.04257"],
    );
    let (_, as_run) = svg_of(&dir, "v3.svg", &[&val]);
    assert!(half_plant.contains("predicted by the model 1960/(s³ + 90s² + 2025s)"));
    assert_eq!(predicted(&half_plant), predicted(&half_gains));
    assert_ne!(predicted(&half_plant), predicted(&as_run));
    // --port C on a cross-coupled log: C's trace.
    let cc = out_in(&dir, "cc.csv");
    run_json(&["run", "cross-coupled", "--out", &cc]);
    let (v, svg) = svg_of(&dir, "c.svg", &[&cc, "--kind", "trace", "--port", "C"]);
    assert_eq!(v["title"], "Motor C: angle, speed and PWM");
    let n_c = port_rows(&rows(cc.as_ref()), Port::C).len();
    assert!(svg.contains(&format!("{n_c} samples")));
}

#[test]
fn identify_power_and_battery_of_another_tools_csv_scale_k() {
    let dir = tempfile::tempdir().unwrap();
    let csv = foreign_csv_rad(&dir);
    let k = |extra: &[&str]| {
        let a = [&["--angle-unit", "rad"][..], extra].concat();
        f(&identify_nxc(&csv, &a)["model"], "k_rad_per_s_per_v")
    };
    // The data are model (6) at 100 % and 8.28 V. Told it was 50 % (no PWM column), K
    // is twice as large (volts = PWM × battery); told 9 V, 8.28/9 of it.
    let k100 = k(&["--pwm-col", "Power"]);
    let k50 = k(&["--power", "50"]);
    let k9 = k(&["--pwm-col", "Power", "--battery", "9"]);
    assert!((k100 - 3920.0 / 2025.0).abs() < 1e-3, "{k100}");
    assert!(
        (k50 / k100 - 2.0).abs() < 1e-3,
        "--power 50: {k50} vs {k100}"
    );
    assert!(
        (k9 / k100 - 8.28 / 9.0).abs() < 1e-3,
        "--battery 9: {k9} vs {k100}"
    );
}
