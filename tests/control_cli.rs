//! The control core through the command line, with the JSON keys the TUI and the lab
//! reports rely on, and the papers' numbers (reference/control.md).

mod common;

use common::{arg, run_err, run_json};

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn within(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
}

#[test]
fn tune_prints_every_rule_with_parallel_gains() {
    let v = run_json(&["tune", "--ku", "5.44", "--tu", "0.194"]);
    let rules = v["rules"].as_array().unwrap();
    assert_eq!(rules.len(), 12);
    let zn = rules.iter().find(|r| r["rule"] == "Z-N PID").unwrap();
    // Kp = 0.6·5.44 = 3.264; Ti = 0.097 s → Ki = 33.649; Td = 0.02425 s → Kd = 0.079152.
    assert!(within(f(&zn["kp"]), 3.264, 1e-9));
    assert!(within(f(&zn["ki"]), 33.649485, 1e-6));
    assert!(within(f(&zn["kd"]), 0.079152, 1e-6));
    assert!(within(f(&zn["ti_s"]), 0.097, 1e-9));
    assert!(within(f(&zn["td_s"]), 0.02425, 1e-9));
    let msg = run_err(&["tune", "--ku", "0", "--tu", "0.194"]);
    assert!(msg.to_lowercase().contains("ku"), "{msg}");
}

#[test]
fn c2d_pins_paper_000_eq_7() {
    let v = run_json(&[
        "c2d",
        "--num",
        "3920",
        "--den",
        "1,90,2025,0",
        "--ts",
        "0.02",
    ]);
    let num: Vec<f64> = v["num"].as_array().unwrap().iter().map(f).collect();
    let den: Vec<f64> = v["den"].as_array().unwrap().iter().map(f).collect();
    let want_num = [0.00340065, 0.00885098, 0.00138260];
    let want_den = [1.0, -1.81313932, 0.97843821, -0.16529889];
    let num = &num[num.len() - 3..];
    for (g, w) in num.iter().zip(want_num) {
        assert!((g - w).abs() <= 5e-9, "num {num:?}");
    }
    assert_eq!(den.len(), 4);
    for (g, w) in den.iter().zip(want_den) {
        assert!((g - w).abs() <= 5e-9, "den {den:?}");
    }
    assert_eq!(v["ts_s"], 0.02);
    let msg = run_err(&["c2d", "--ts", "0"]);
    assert!(
        msg.to_lowercase().contains("ts") || msg.contains("sample"),
        "{msg}"
    );
    let msg = run_err(&["c2d", "--num", "1,0,0", "--den", "1,1"]);
    assert!(msg.contains("proper"), "{msg}");
}

#[test]
fn position_run_reports_step_metrics_and_the_spec() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_json(&[
        "run",
        "position",
        "--kp",
        "1",
        "--ki",
        "0",
        "--kd",
        "0.02",
        "--max-overshoot",
        "5",
        "--max-settling",
        "1",
        "--out",
        &arg(dir.path(), "p.csv"),
    ]);
    let step = &v["step"];
    for key in [
        "rise_time_s",
        "settling_time_s",
        "overshoot_pct",
        "peak_deg",
        "peak_time_s",
        "steady_state_error_deg",
    ] {
        assert!(step.get(key).is_some(), "missing {key}: {step}");
    }
    assert_eq!(f(&step["steady_state_error_deg"]), 0.0);
    // A 500° step at up to 100 % (918 deg/s): the rise 50 → 450° takes at least 0.44 s.
    assert!(
        f(&step["rise_time_s"]) > 0.4 && f(&step["rise_time_s"]) < 1.0,
        "{step}"
    );
    let spec = v["spec"].as_array().unwrap();
    assert_eq!(spec.len(), 2);
    assert_eq!(spec[0]["item"], "overshoot");
    let settling = f(&step["settling_time_s"]);
    assert_eq!(spec[1]["pass"], settling <= 1.0);
    assert!(within(f(&spec[1]["margin"]), 1.0 - settling, 1e-9));
}

#[test]
fn relay_and_zn_search_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_json(&["run", "relay", "--out", &arg(dir.path(), "r.csv")]);
    assert!(within(f(&v["ku_pct_per_deg"]), 5.44, 0.12), "{v}");
    assert!(within(f(&v["tu_s"]), 0.194, 0.10), "{v}");
    assert!(f(&v["amplitude_deg"]) > 5.0);
    assert_eq!(v["rules"].as_array().unwrap().len(), 12);
    let v = run_json(&["run", "zn-search", "--out", &arg(dir.path(), "z.csv")]);
    assert!(within(f(&v["ku_pct_per_deg"]), 5.44, 0.08), "{v}");
    assert!(within(f(&v["tu_s"]), 0.194, 0.08), "{v}");
    assert!(v["levels"].as_array().unwrap().len() >= 5);
}

#[test]
fn a_relay_that_never_oscillates_is_a_clear_error_and_keeps_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "stuck.csv");
    // 2 % cannot break the motor's friction loose (25 rad/s² needs about 3.5 %).
    let msg = run_err(&[
        "run",
        "relay",
        "--amplitude",
        "2",
        "--friction",
        "--out",
        &out,
    ]);
    assert!(msg.contains("does not oscillate"), "{msg}");
    let rows = nxtscope::datalog::read_log(std::path::Path::new(&out)).unwrap();
    assert!(
        rows.len() > 200,
        "the samples up to the failure are kept: {}",
        rows.len()
    );
    let side = nxtscope::datalog::read_sidecar(&nxtscope::datalog::sidecar_path(
        std::path::Path::new(&out),
    ))
    .unwrap();
    assert!(
        side.results["error"]
            .as_str()
            .unwrap()
            .contains("does not oscillate")
    );
}

#[test]
fn identify_run_fits_model_6() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "id.csv");
    let v = run_json(&["run", "identify", "--out", &out]);
    let m = &v["model"];
    assert!(within(f(&m["k_rad_per_s_per_v"]), 1.9356, 0.03), "{m}");
    assert!(within(f(&m["wn_rad_per_s"]), 45.0, 0.05), "{m}");
    // ζ is held at 1, so its value cannot fail; what can is the model the residuals were
    // taken against. From the CSV the run wrote: residual = angle − the closed-form step
    // of K ωn²/(s(s + ωn)²) (control.md), θ = K·V·(t − 2/ωn + (t + 2/ωn)·e^{−ωn t}) rad
    // with V = PWM/100 × battery, from the JSON's K and ωn alone; and the RMSE is theirs.
    let rows = nxtscope::datalog::read_log(std::path::Path::new(&out)).unwrap();
    let res = v["residual_deg"].as_array().unwrap();
    assert_eq!(rows.len(), res.len());
    let (k, wn) = (f(&m["k_rad_per_s_per_v"]), f(&m["wn_rad_per_s"]));
    let mut sq = 0.0;
    for (row, r) in rows.iter().zip(res) {
        let (t, volts) = (row.t_s, row.pwm_pct / 100.0 * row.battery_v);
        let theta = k * volts * (t - 2.0 / wn + (t + 2.0 / wn) * (-wn * t).exp());
        let want = row.angle_deg - theta.to_degrees();
        assert!((f(r) - want).abs() < 1e-6, "t {t}: residual {r} vs {want}");
        sq += want * want;
    }
    let rmse = (sq / rows.len() as f64).sqrt();
    assert!((f(&m["rmse_deg"]) - rmse).abs() < 1e-6, "{rmse} vs {m}");
    assert!(f(&m["rmse_deg"]) < 1.0);
    // K in deg/s per %: 1.9358 rad/s/V · 0.0828 V/% · 57.2958 = 9.18 deg/s/%.
    assert!(within(f(&m["k_dps_per_pct"]), 9.183, 0.03), "{m}");
    assert_eq!(v["residual_deg"].as_array().unwrap().len(), 501);

    // The same log identified offline gives the same model.
    let w = run_json(&["identify", &out]);
    assert!(within(
        f(&w["model"]["k_rad_per_s_per_v"]),
        f(&m["k_rad_per_s_per_v"]),
        1e-9
    ));
    let free = run_json(&["identify", &out, "--zeta", "free"]);
    assert!(
        (f(&free["model"]["zeta"]) - 1.0).abs() < 0.1,
        "{}",
        free["model"]
    );
}

#[test]
fn identify_reads_another_tools_csv_with_millisecond_times() {
    let dir = tempfile::tempdir().unwrap();
    // A ROBOTC-style datalog: time in ms, encoder degrees, semicolons; model (6) at 8.28 V.
    let mut csv = String::from("time_ms;motorC_deg;power\n");
    for k in 0..=200 {
        let t = k as f64 * 0.05;
        let wn: f64 = 45.0;
        let theta = 3920.0 / (wn * wn) * 8.28 * (t - 2.0 / wn + (t + 2.0 / wn) * (-wn * t).exp());
        csv.push_str(&format!("{};{};100\n", k * 50, theta.to_degrees().floor()));
    }
    let path = dir.path().join("robotc.csv");
    std::fs::write(&path, csv).unwrap();
    let p = path.display().to_string();
    let v = run_json(&[
        "identify",
        &p,
        "--time-col",
        "time_ms",
        "--angle-col",
        "motorC_deg",
        "--time-unit",
        "ms",
        "--power",
        "100",
        "--battery",
        "8.28",
    ]);
    assert!(
        within(f(&v["model"]["k_rad_per_s_per_v"]), 1.9358, 0.01),
        "{v}"
    );
    assert!(within(f(&v["model"]["wn_rad_per_s"]), 45.0, 0.05), "{v}");
    // A missing column is named, with what the header has.
    let msg = run_err(&[
        "identify",
        &p,
        "--time-col",
        "t",
        "--angle-col",
        "motorC_deg",
        "--power",
        "100",
    ]);
    assert!(
        msg.contains("no column 't'") && msg.contains("time_ms"),
        "{msg}"
    );
    // Without --power the fit cannot know the input.
    let msg = run_err(&[
        "identify",
        &p,
        "--time-col",
        "time_ms",
        "--angle-col",
        "motorC_deg",
    ]);
    assert!(msg.contains("--power"), "{msg}");
}

#[test]
fn identify_refuses_a_log_too_short_to_fit() {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), "short.csv");
    let msg = run_err(&["run", "identify", "--duration", "0.06", "--out", &out]);
    assert!(
        msg.to_lowercase().contains("short") || msg.contains("samples"),
        "{msg}"
    );
}

#[test]
fn speed_identify_on_paper_001() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_json(&[
        "run",
        "speed-identify",
        "--profile",
        "paper001",
        "--out",
        &arg(dir.path(), "s.csv"),
    ]);
    let m = &v["model"];
    assert_eq!(m["kind"], "first-order");
    assert!(within(f(&m["steady_rpm"]), 133.0, 0.03), "{m}");
    assert!(within(f(&m["tau_s"]), 0.084, 0.10), "{m}");
    // Per % of power: 133/90 = 1.478 rpm/%, not the paper's 133/100.
    assert!(within(f(&m["k_rpm_per_pct"]), 133.0 / 90.0, 0.03), "{m}");
    assert!(v["note"].as_str().unwrap().contains("133/100"));
    let p = &v["point_632"];
    assert!(within(f(&p["steady_rpm"]), 133.0, 0.03), "{p}");
}

/// The `validate` command a design printed, as arguments, with `--out` in `dir`.
fn validate_args(design: &serde_json::Value, dir: &std::path::Path, name: &str) -> Vec<String> {
    let cmd = design["validate"]
        .as_str()
        .expect("the design names its validation");
    let mut a: Vec<String> = cmd.split_whitespace().skip(1).map(str::to_string).collect();
    a.extend(["--out".to_string(), arg(dir, name)]);
    a
}

fn run_strings(a: &[String]) -> serde_json::Value {
    run_json(&a.iter().map(String::as_str).collect::<Vec<_>>())
}

#[test]
fn design_meets_the_lab_4_spec_and_validate_compares_with_the_motor() {
    // At a 100° step the lab 4 spec holds at the motor: full power rises it in 0.100 s.
    let v = run_json(&[
        "design",
        "--num",
        "3920",
        "--den",
        "1,90,2025,0",
        "--ts",
        "0.02",
        "--rise",
        "0.2",
        "--overshoot",
        "1",
        "--setpoint",
        "100",
    ]);
    assert_eq!(v["out_of_reach"], serde_json::Value::Null, "{v}");
    assert_eq!(v["designed_for"], v["asked"]);
    let p = &v["predicted"];
    assert!(f(&p["rise_time_s"]) <= 0.2 + 1e-9, "{p}");
    assert!(f(&p["overshoot_pct"]) <= 1.0, "{p}");
    assert!(v["controller"]["num"].as_array().is_some());
    assert!(f(&v["margins"]["phase_margin_deg"]) > 0.0);
    for key in [
        "gain_margin",
        "phase_margin_deg",
        "phase_crossover_rad_s",
        "gain_crossover_rad_s",
        "delay_margin_s",
    ] {
        assert!(v["margins"].get(key).is_some(), "{key}");
    }
    // The kick-free structure: derivative on the measurement, so the set-point path
    // Cr(z) = Kp (a PD with b = 1) differs from C(z).
    assert_eq!(v["structure"]["derivative_on"], "measurement");
    assert_eq!(f(&v["structure"]["setpoint_weight"]), 1.0);
    assert_ne!(v["reference"]["num"], v["controller"]["num"]);
    let cmd = v["validate"].as_str().unwrap();
    assert!(
        cmd.contains("--d-on-measurement --setpoint 100 --max-rise 0.2"),
        "{cmd}"
    );

    let dir = tempfile::tempdir().unwrap();
    let w = run_strings(&validate_args(&v, dir.path(), "v.csv"));
    let (pred, meas) = (&w["predicted"], &w["measured"]);
    assert_eq!(w["spec_pass"], true, "{w}");
    assert!(f(&meas["rise_time_s"]) <= 0.2 + 1e-9, "{meas}");
    assert!(f(&meas["overshoot_pct"]) <= 1.0, "{meas}");
    // What design said the motor does is what the run measured (the simulator is the
    // model, with the same actuator), and what validate predicted.
    let at = &v["at_the_motor"]["predicted"];
    assert_eq!(at["rise_time_s"], meas["rise_time_s"], "{at} vs {meas}");
    assert!((f(&at["overshoot_pct"]) - f(&meas["overshoot_pct"])).abs() < 1e-9);
    assert!((f(&pred["rise_time_s"]) - f(&meas["rise_time_s"])).abs() <= 0.02 + 1e-9);

    let msg = run_err(&["design", "--rise", "0.001", "--overshoot", "1"]);
    assert!(msg.contains("rise"), "{msg}");
}

#[test]
fn validate_predicts_the_motor_at_any_set_point() {
    // Issue 15: predicted (with the actuator as it is) and measured agree on the
    // simulator for any set-point: rise within one sample, overshoot within one point;
    // also with Coulomb friction, which the model does not have, within a few samples.
    let dir = tempfile::tempdir().unwrap();
    for (sp, friction) in [
        ("20", false),
        ("100", false),
        ("500", false),
        ("-90", false),
        ("500", true),
    ] {
        let out = arg(dir.path(), &format!("v{sp}{friction}.csv"));
        let mut a = vec![
            "run",
            "validate",
            "--kp",
            "1.0801",
            "--kd",
            "0.08514",
            "--setpoint",
            sp,
            "--out",
            &out,
        ];
        if friction {
            a.push("--friction");
        }
        let w = run_json(&a);
        let (p, m) = (&w["predicted"], &w["measured"]);
        let tol = if friction { 0.1 } else { 0.02 + 1e-9 };
        let dr = (f(&p["rise_time_s"]) - f(&m["rise_time_s"])).abs();
        assert!(dr <= tol, "{sp}° friction {friction}: {p} vs {m}");
        let dos = (f(&p["overshoot_pct"]) - f(&m["overshoot_pct"])).abs();
        assert!(dos <= 1.0, "{sp}° friction {friction}: {p} vs {m}");
    }
}

#[test]
fn design_says_what_the_spec_asks_of_the_motor() {
    // Model (6) at full voltage from rest, θ(t) = K·V·(t − 2/ωn + (t + 2/ωn)·e^{−ωn t})
    // (K = 3920/2025 rad/s/V, ωn = 45 rad/s, V = 8.28): the 10 % and 90 % points of a
    // 500° step by bisection. No controller within ±100 % rises faster.
    let theta = |t: f64| {
        let (k, w) = (3920.0 / 2025.0, 45.0);
        k * 8.28 * (t - 2.0 / w + (t + 2.0 / w) * (-w * t).exp())
    };
    let reach = |deg: f64| {
        let (mut lo, mut hi) = (0.0, 5.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if theta(mid) >= deg.to_radians() {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    };
    let best = reach(450.0) - reach(50.0);
    let v = run_json(&["design", "--rise", "0.2", "--overshoot", "1"]);
    let m = &v["at_the_motor"];
    assert_eq!(f(&m["setpoint_deg"]), 500.0);
    assert!(
        (f(&m["full_power_rise_s"]) - best).abs() <= 1e-3 + 1e-9,
        "{m} vs {best}"
    );
    assert!(best > 0.2, "0.2 s is out of reach for 500°: {best}");
    // Out of reach for any controller; designed instead for a rise it holds there, no
    // faster than full power allows, the overshoot as asked.
    assert_eq!(v["out_of_reach"], "full_power");
    let designed = f(&v["designed_for"]["max_rise_time_s"]);
    assert!(designed >= best && designed < 1.0, "{}", v["designed_for"]);
    assert_eq!(f(&v["designed_for"]["max_overshoot_pct"]), 1.0);
    assert_eq!(m["meets"], true);
    // Run as printed, the validation meets what was designed for, and measures what the
    // design said of the motor.
    let dir = tempfile::tempdir().unwrap();
    let w = run_strings(&validate_args(&v, dir.path(), "v500.csv"));
    assert_eq!(w["spec_pass"], true, "{w}");
    let got = f(&w["measured"]["rise_time_s"]);
    assert!(got <= designed + 1e-9, "{got} vs {designed}");
    assert_eq!(m["predicted"]["rise_time_s"], w["measured"]["rise_time_s"]);
}

#[test]
fn cross_coupled_halves_the_rms_speed_difference() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_json(&["run", "cross-coupled", "--out", &arg(dir.path(), "cc.csv")]);
    let without = f(&v["without"]["e_rms_dps"]);
    let with = f(&v["with"]["e_rms_dps"]);
    // Motor C has 4 % less gain: at 90 % it runs 0.04 · 826 = 33 deg/s slower.
    assert!(within(without, 33.0, 0.15), "{without}");
    assert!(with <= 0.5 * without, "{with} vs {without}");
    for run in ["without", "with"] {
        for key in ["e_rms_dps", "e_max_dps", "final_diff_deg"] {
            assert!(v[run].get(key).is_some(), "{run}.{key}");
        }
    }
    assert!(f(&v["without"]["final_diff_deg"]) > 40.0);
    assert!(f(&v["with"]["final_diff_deg"]).abs() <= 3.0);
    let rows =
        nxtscope::datalog::read_log(std::path::Path::new(v["out"].as_str().unwrap())).unwrap();
    assert!(rows.iter().any(|r| r.event == "cross-coupled"));
}

#[test]
fn margins_of_model_6_continuous_and_under_zoh() {
    let v = run_json(&["margins"]);
    let c = &v["continuous"];
    // GM = 45·4050/3920 at ω180 = 45 rad/s; PM 85.1° at 1.93 rad/s (reference/control.md).
    assert!(within(f(&c["gain_margin"]), 46.4923469, 1e-6), "{c}");
    assert!(within(f(&c["phase_crossover_rad_s"]), 45.0, 1e-9));
    assert!(within(f(&c["phase_margin_deg"]), 85.1, 1e-3), "{c}");
    assert!(within(f(&c["gain_crossover_rad_s"]), 1.93, 2e-3), "{c}");
    // Under ZOH at 20 ms: Ku = 25.8 V/rad at 32.35 rad/s, the relay test's target.
    let d = &v["discrete"];
    assert!(within(f(&d["gain_margin"]), 25.8, 2e-3), "{d}");
    assert!(within(f(&d["phase_crossover_rad_s"]), 32.35, 1e-3), "{d}");
    // With the lab 4 design's gains the loop keeps a positive margin.
    let w = run_json(&["margins", "--kp", "1.0801", "--kd", "0.08514"]);
    assert!(w["continuous"].is_null());
    assert!(f(&w["discrete"]["phase_margin_deg"]) > 60.0, "{w}");
}

#[test]
fn the_delay_margin_is_the_phase_margin_over_the_crossover() {
    // Model (6) in a unity loop, by hand: |L(jω)| = 1 at ω(ω² + 2025) = 3920 (Newton),
    // PM = 90° − 2·atan(ω/45), delay margin PM(rad)/ω (MATLAB allmargin): 0.7686 s.
    let mut w = 2.0f64;
    for _ in 0..50 {
        w -= (w * w * w + 2025.0 * w - 3920.0) / (3.0 * w * w + 2025.0);
    }
    let pm_deg = 90.0 - 2.0 * (w / 45.0).atan().to_degrees();
    let dm_s = pm_deg.to_radians() / w;
    assert!((dm_s - 0.7686).abs() < 5e-4, "{dm_s}");
    let v = run_json(&["margins"]);
    let c = &v["continuous"];
    assert!(within(f(&c["delay_margin_s"]), dm_s, 1e-6), "{c}");
    // The designed loop: its own PM over its own ωc, said in ms in the table.
    let d = run_json(&["design", "--rise", "0.2", "--overshoot", "1"]);
    let m = &d["margins"];
    let want = f(&m["phase_margin_deg"]).to_radians() / f(&m["gain_crossover_rad_s"]);
    assert!(within(f(&m["delay_margin_s"]), want, 1e-12), "{m}");
    assert!(f(&m["delay_margin_s"]) > 0.05, "{m}");
}

#[test]
fn the_readmes_lab_4_commands_pass_their_own_spec() {
    // The README's lab 4 lines, run as written: design to rise ≤ 0.2 s, overshoot ≤ 1 %
    // for its step, then the validation it prints, which the README shows as `design`
    // prints it and which must meet that spec on the motor.
    let readme = include_str!("../README.md");
    let line = |cmd: &str| -> Vec<String> {
        let l = readme
            .lines()
            .find(|l| l.starts_with(&format!("cargo run --release -- {cmd}")))
            .unwrap_or_else(|| panic!("README has no `{cmd}` line"));
        let args = l.split("-- ").nth(1).unwrap().split('#').next().unwrap();
        args.split_whitespace().map(str::to_string).collect()
    };
    let design = line("design");
    let d: Vec<&str> = design.iter().map(String::as_str).collect();
    let v = run_json(&d);
    let value = |flag: &str| {
        d[d.iter().position(|a| *a == flag).unwrap() + 1]
            .parse::<f64>()
            .unwrap()
    };
    let (rise, os) = (value("--rise"), value("--overshoot"));
    assert_eq!(v["out_of_reach"], serde_json::Value::Null, "{v}");
    let printed = v["validate"].as_str().unwrap().replacen("nxtscope ", "", 1);
    assert_eq!(line("run validate").join(" "), printed);
    let dir = tempfile::tempdir().unwrap();
    let mut val = line("run validate");
    val.extend(["--out".to_string(), arg(dir.path(), "readme.csv")]);
    let w = run_strings(&val);
    let m = &w["measured"];
    assert_eq!(w["spec_pass"], true, "{w}");
    assert!(f(&m["rise_time_s"]) <= rise + 1e-9, "{m}");
    assert!(f(&m["overshoot_pct"]) <= os, "{m}");
}

#[test]
fn designed_gains_meet_the_spec_at_20_100_and_500_deg_or_say_what_instead() {
    // Issue 15: for each step and spec, `design` either holds the spec asked or says it is
    // out of reach and designs for a slower rise; `run validate` as printed meets what
    // was designed for. With no overshoot asked, the measured angle never falls below
    // an angle it had reached.
    let dir = tempfile::tempdir().unwrap();
    for (sp, rise, os) in [
        ("20", "0.2", "1"),
        ("100", "0.2", "1"),
        ("500", "0.2", "1"),
        ("20", "0.1", "0"),
        ("500", "0.3", "0"),
    ] {
        let v = run_json(&[
            "design",
            "--rise",
            rise,
            "--overshoot",
            os,
            "--setpoint",
            sp,
        ]);
        let asked: f64 = rise.parse().unwrap();
        let designed = f(&v["designed_for"]["max_rise_time_s"]);
        match v["out_of_reach"].as_str() {
            None => assert_eq!(designed, asked, "{sp}°: {v}"),
            Some(why) => {
                assert!(designed > asked, "{sp}°, {why}: {}", v["designed_for"]);
                // 500° at 0.2 s is beyond full power (0.437 s); 20° and 100° are not.
                assert_eq!(why == "full_power", sp == "500", "{sp}°: {why}");
            }
        }
        let name = format!("v{sp}_{os}.csv");
        let w = run_strings(&validate_args(&v, dir.path(), &name));
        assert_eq!(w["spec_pass"], true, "{sp}° {rise} s {os} %: {w}");
        let measured = f(&w["measured"]["rise_time_s"]);
        assert!(
            measured <= designed + 1e-9,
            "{sp}°: {measured} vs {designed}"
        );
        if os == "0" {
            let mut r = csv::Reader::from_path(dir.path().join(&name)).unwrap();
            let col = r
                .headers()
                .unwrap()
                .iter()
                .position(|h| h == "angle_deg")
                .unwrap();
            let mut high = f64::NEG_INFINITY;
            for (i, rec) in r.records().enumerate() {
                let a: f64 = rec.unwrap()[col].parse().unwrap();
                assert!(
                    a >= high,
                    "{sp}°: row {i} fell to {a}° after reaching {high}°"
                );
                high = a;
            }
            assert_eq!(
                high,
                sp.parse::<f64>().unwrap(),
                "{sp}°: it reached the set-point"
            );
        }
    }
}

#[test]
fn design_refuses_what_no_motor_can_do_and_names_what_it_holds() {
    // A step under the encoder's degree, a settling before the rise, a step beyond what
    // full power holds on a plant with a DC gain (1 rad/V · 8.28 V = 474.4°).
    let e = run_err(&["design", "--setpoint", "0.5"]);
    assert!(e.contains("--setpoint") && e.contains("1°"), "{e}");
    let e = run_err(&["design", "--rise", "0.2", "--settling", "0.1"]);
    assert!(
        e.contains("--settling") && e.contains("above the rise"),
        "{e}"
    );
    let e = run_err(&["design", "--num", "1", "--den", "1,1"]);
    assert!(
        e.contains("500° step is beyond") && e.contains("474.4°"),
        "{e}"
    );
    // Rise and settling both out of reach at 500°: the design names the spec it holds
    // there (both relaxed), and its validation meets that.
    let v = run_json(&["design", "--rise", "0.2", "--settling", "0.3"]);
    assert_eq!(v["out_of_reach"], "full_power");
    let held = &v["designed_for"];
    let at = &v["at_the_motor"]["predicted"];
    assert!(
        f(&held["max_settling_time_s"]) >= f(&at["settling_time_s"]),
        "{held} {at}"
    );
    assert!(f(&held["max_settling_time_s"]) > 0.3, "{held}");
    let dir = tempfile::tempdir().unwrap();
    let w = run_strings(&validate_args(&v, dir.path(), "s.csv"));
    assert_eq!(w["spec_pass"], true, "{w}");
    // A slow rise asked (30 s): its gentlest design stalls on whole-percent PWM (Kp·e
    // under half a percent short of the set-point); a faster one holds the spec asked,
    // and its validation runs as long as the design checked it (--duration).
    let v = run_json(&["design", "--rise", "30", "--overshoot", "1"]);
    assert_eq!(v["out_of_reach"], serde_json::Value::Null, "{v}");
    assert!(f(&v["linear_target"]["max_rise_time_s"]) < 30.0);
    assert!(
        v["validate"].as_str().unwrap().contains("--duration"),
        "{v}"
    );
    let w = run_strings(&validate_args(&v, dir.path(), "slow.csv"));
    assert_eq!(w["spec_pass"], true, "{w}");
}
