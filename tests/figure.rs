//! Figures for lab reports: every kind drawn from a simulated run through the CLI, as PNG
//! (the size, and data pixels in the plot area) and SVG (text kept as text, with the
//! run's own numbers in the title and legend); and the import of another tool's CSV.

mod common;

use std::path::Path;

use common::{arg, run_err, run_json};

/// The PNG at `path`: (width, height, RGB pixels).
fn png(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    let (w, h) = img.dimensions();
    (w, h, img.pixels().map(|p| p.0).collect())
}

/// Pixels of exactly `rgb` inside the plot region (below the title, inside the margins).
fn count(pixels: &[[u8; 3]], w: u32, h: u32, pred: impl Fn([u8; 3]) -> bool) -> usize {
    let (w, h) = (w as usize, h as usize);
    let mut n = 0;
    for y in (h * 12 / 100)..(h * 92 / 100) {
        for x in (w * 10 / 100)..(w * 97 / 100) {
            if pred(pixels[y * w + x]) {
                n += 1;
            }
        }
    }
    n
}

/// The texts of an SVG's `<text>` elements, trimmed.
fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = &t[t.find('>')? + 1..];
            Some(body[..body.find("</text>")?].trim().to_string())
        })
        .collect()
}

const BLUE: [u8; 3] = [0, 114, 178];
const VERMILLION: [u8; 3] = [213, 94, 0];

/// Plot `csv` to PNG and SVG in `dir` and check both; returns the SVG text.
fn plot_both(
    dir: &Path,
    csv: &str,
    extra: &[&str],
    kind: &str,
    line_colours: &[[u8; 3]],
) -> String {
    let png_path = arg(dir, &format!("{kind}.png"));
    let svg_path = arg(dir, &format!("{kind}.svg"));
    let mut args = vec!["plot"];
    if !csv.is_empty() {
        args.push(csv);
    }
    args.extend_from_slice(extra);
    let mut a = args.clone();
    a.extend_from_slice(&["-o", &png_path]);
    let v = run_json(&a);
    assert_eq!(v["kind"], kind, "{v}");
    assert_eq!(v["size_px"], serde_json::json!([1600, 1000]));
    let (w, h, px) = png(Path::new(&png_path));
    assert_eq!((w, h), (1600, 1000), "print quality by default");
    // The plot area is not empty: a good share of it is drawn, and the data lines'
    // own colours are there.
    let drawn = count(&px, w, h, |p| p != [255, 255, 255]);
    let area = (w as usize * 87 / 100) * (h as usize * 80 / 100);
    assert!(
        drawn > area / 20,
        "{kind}: only {drawn} of {area} pixels drawn"
    );
    for c in line_colours {
        let n = count(&px, w, h, |p| p == *c);
        assert!(n > 400, "{kind}: {n} pixels of the line colour {c:?}");
    }
    let mut a = args;
    a.extend_from_slice(&["-o", &svg_path]);
    run_json(&a);
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..100]);
    assert!(svg.contains("width=\"1600\"") && svg.contains("height=\"1000\""));
    // Text stays text, and lines are paths.
    assert!(texts(&svg).len() >= 12, "{kind}: text as <text>");
    assert!(
        svg.contains("<polyline") || svg.contains("<path"),
        "{kind}: no lines"
    );
    svg
}

#[test]
fn speed_pwm_figure_shades_the_hold_and_names_the_pwm() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "speed.csv");
    let r = run_json(&["run", "speed-reg", "--hold", "3..3.5", "--out", &csv]);
    let svg = plot_both(dir.path(), &csv, &[], "speed-pwm", &[BLUE, VERMILLION]);
    assert!(svg.contains("Speed regulation: speed and applied PWM"));
    assert!(svg.contains("wheel held (3.00–3.50 s)"));
    assert!(svg.contains("time (s)") && svg.contains("speed (deg/s)") && svg.contains("PWM (%)"));
    let held = r["held_max_pwm_pct"].as_f64().unwrap();
    assert!(
        svg.contains(&format!("up to {held:.0} % while held")),
        "the held PWM {held} %"
    );
    assert!(svg.contains(&format!(
        "set speed ({:.0} deg/s)",
        r["setpoint_dps"].as_f64().unwrap()
    )));
}

#[test]
fn oscillation_figures_mark_ku_and_tu_of_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "relay.csv");
    let r = run_json(&["run", "relay", "--out", &csv]);
    let svg = plot_both(dir.path(), &csv, &[], "oscillation", &[BLUE, VERMILLION]);
    let (ku, tu) = (
        r["ku_pct_per_deg"].as_f64().unwrap(),
        r["tu_s"].as_f64().unwrap(),
    );
    // Independently, from the CSV the run wrote, by a plain reference of the relay
    // method (Åström–Hägglund, control.md): d = half the relay's peak-to-peak PWM; the
    // last two maxima and minima of the angle (local extrema of the samples) give
    // a = half the mean peak-to-peak and Tu = the mean spacing of successive maxima and
    // of successive minima; Ku = 4d/(πa). Sample peaks are not interpolated, so a may be
    // off by the encoder's 1° at most (here it is not), Tu by one 20 ms sample at most.
    let rows = nxtscope::datalog::read_log(Path::new(&csv)).unwrap();
    let pwm_max = rows.iter().map(|s| s.pwm_pct).fold(f64::MIN, f64::max);
    let pwm_min = rows.iter().map(|s| s.pwm_pct).fold(f64::MAX, f64::min);
    let d = (pwm_max - pwm_min) / 2.0;
    assert_eq!(d, 40.0, "the default relay amplitude");
    let (mut maxima, mut minima) = (Vec::new(), Vec::new());
    for w in rows.windows(3) {
        let (p, c, n) = (w[0].angle_deg, w[1].angle_deg, w[2].angle_deg);
        if c > p && c >= n {
            maxima.push((w[1].t_s, c));
        } else if c < p && c <= n {
            minima.push((w[1].t_s, c));
        }
    }
    assert!(
        maxima.len() >= 3 && minima.len() >= 3,
        "{maxima:?} {minima:?}"
    );
    let last2 = |v: &[(f64, f64)]| (v[v.len() - 2], v[v.len() - 1]);
    let ((tmax1, ymax1), (tmax2, ymax2)) = last2(&maxima);
    let ((tmin1, ymin1), (tmin2, ymin2)) = last2(&minima);
    let a_ref = ((ymax1 + ymax2) / 2.0 - (ymin1 + ymin2) / 2.0) / 2.0;
    let tu_ref = ((tmax2 - tmax1) + (tmin2 - tmin1)) / 2.0;
    let ku_ref = 4.0 * d / (std::f64::consts::PI * a_ref);
    let a_run = r["amplitude_deg"].as_f64().unwrap();
    assert!((a_run - a_ref).abs() <= 1.0, "a {a_run} vs {a_ref}");
    assert!((tu - tu_ref).abs() <= 0.02 + 1e-9, "Tu {tu} vs {tu_ref}");
    assert!((ku - ku_ref).abs() <= 0.1 * ku_ref, "Ku {ku} vs {ku_ref}");
    // Our own output (Ku 5.093 %/deg, Tu 0.200 s, the README's numbers), pinned to catch
    // change.
    assert!(
        (ku - 5.09).abs() < 0.05 && (tu - 0.2).abs() < 0.01,
        "{ku} {tu}"
    );
    assert!(svg.contains(&format!("Ku = {ku:.3} %/deg, Tu = {tu:.3} s")));
    assert!(
        texts(&svg).contains(&format!("Tu = {tu:.3} s")),
        "the Tu span's label"
    );
    let a = r["amplitude_deg"].as_f64().unwrap();
    assert!(svg.contains(&format!(
        "relay test: Ku = 4d/(πa) with d = 40 %, a = {a:.1}°"
    )));
    // Ku = 4d/(πa), as the figure says.
    assert!((ku - 4.0 * 40.0 / (std::f64::consts::PI * a)).abs() < 1e-9);

    // The oscillation search: only the last level (Kp = Ku) is drawn.
    let csv = arg(dir.path(), "zn.csv");
    let r = run_json(&["run", "zn-search", "--out", &csv]);
    let png_path = arg(dir.path(), "zn.svg");
    run_json(&["plot", &csv, "-o", &png_path]);
    let svg = std::fs::read_to_string(&png_path).unwrap();
    let ku = r["ku_pct_per_deg"].as_f64().unwrap();
    assert!(svg.contains(&format!("Ku = {ku:.3} %/deg")), "{ku}");
    assert!(svg.contains("(sustained)"), "the last level is sustained");
}

#[test]
fn step_figure_draws_the_spec_and_says_pass_or_fail() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "pos.csv");
    let r = run_json(&[
        "run",
        "position",
        "--kp",
        "1",
        "--ki",
        "0.2",
        "--kd",
        "0.02",
        "--max-overshoot",
        "5",
        "--max-settling",
        "1",
        "--out",
        &csv,
    ]);
    let step = &r["step"];
    let os = step["overshoot_pct"].as_f64().unwrap();
    let ts = step["settling_time_s"].as_f64().unwrap();
    assert_eq!(r["spec_pass"], true);
    let svg = plot_both(dir.path(), &csv, &[], "step", &[BLUE, VERMILLION]);
    assert!(svg.contains("Position step 0° → 500°: meets the design spec"));
    assert!(svg.contains(&format!("overshoot limit 5 % (measured {os:.2} %: pass)")));
    assert!(svg.contains(&format!("settling limit 1 s (measured {ts:.2} s: pass)")));
    assert!(svg.contains("settling band ±2 %"));
    assert!(svg.contains("time since the step (s)") && svg.contains("angle θ (deg)"));

    // A spec the run does not meet: the same log against 0.1 % overshoot.
    let out = arg(dir.path(), "fail.svg");
    run_json(&["plot", &csv, "-o", &out, "--max-overshoot", "0.1"]);
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.contains("does NOT meet the design spec"));
    assert!(svg.contains(&format!("overshoot limit 0.1 % (measured {os:.2} %: FAIL)")));
}

#[test]
fn model_fit_figures_show_the_fitted_models_of_both_papers() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "ident.csv");
    let r = run_json(&["run", "identify", "--out", &csv]);
    let k = r["model"]["k_rad_per_s_per_v"].as_f64().unwrap();
    let wn = r["model"]["wn_rad_per_s"].as_f64().unwrap();
    assert!(
        (k - 1.9356).abs() < 0.01 && (wn - 45.0).abs() < 1.0,
        "{k} {wn}"
    );
    let svg = plot_both(dir.path(), &csv, &[], "model-fit", &[VERMILLION]);
    assert!(svg.contains(&format!(
        "K = {k:.4} rad/s/V, ωn = {wn:.2} rad/s, ζ = 1.000"
    )));
    assert!(svg.contains("error (deg)"));

    let csv = arg(dir.path(), "speed.csv");
    let r = run_json(&[
        "run",
        "speed-identify",
        "--profile",
        "paper001",
        "--out",
        &csv,
    ]);
    let m = &r["model"];
    let out = arg(dir.path(), "speed.svg");
    let v = run_json(&["plot", &csv, "-o", &out]);
    assert_eq!(v["kind"], "model-fit");
    let svg = std::fs::read_to_string(&out).unwrap();
    let (k, tau) = (
        m["k_rpm_per_pct"].as_f64().unwrap(),
        m["tau_s"].as_f64().unwrap(),
    );
    assert!((tau - 0.084).abs() < 0.005, "paper 001's τ: {tau}");
    assert!(svg.contains(&format!("K = {k:.3} rpm/%, τ = {tau:.4} s")));
    assert!(svg.contains("speed (rpm)") && svg.contains("error (rpm)"));
}

#[test]
fn closed_loop_figure_draws_the_runs_prediction() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "val.csv");
    let r = run_json(&[
        "run", "validate", "--kp", "1", "--ki", "0.2", "--kd", "0.02", "--out", &csv,
    ]);
    let p = &r["predicted"];
    let m = &r["measured"];
    let svg = plot_both(dir.path(), &csv, &[], "closed-loop", &[VERMILLION, BLUE]);
    assert!(svg.contains(&format!(
        "predicted by the model 3920/(s³ + 90s² + 2025s): rise {:.2} s, overshoot {:.1} %",
        p["rise_time_s"].as_f64().unwrap(),
        p["overshoot_pct"].as_f64().unwrap()
    )));
    assert!(svg.contains(&format!(
        "measured: rise {:.2} s, overshoot {:.1} %, settling {:.2} s",
        m["rise_time_s"].as_f64().unwrap(),
        m["overshoot_pct"].as_f64().unwrap(),
        m["settling_time_s"].as_f64().unwrap()
    )));
    assert!(svg.contains(&format!(
        "controller output (saturated {:.2} s)",
        r["saturated_s"].as_f64().unwrap()
    )));
}

#[test]
fn bode_figure_marks_the_margins_that_margins_reports() {
    let dir = tempfile::tempdir().unwrap();
    let m = run_json(&["margins", "--kp", "1", "--ki", "0.2", "--kd", "0.02"]);
    let d = &m["discrete"];
    let gm = d["gain_margin"].as_f64().unwrap();
    let gm_db = 20.0 * gm.log10();
    let pm = d["phase_margin_deg"].as_f64().unwrap();
    let svg = plot_both(
        dir.path(),
        "",
        &["--kind", "bode", "--kp", "1", "--ki", "0.2", "--kd", "0.02"],
        "bode",
        &[BLUE],
    );
    assert!(svg.contains(&format!(
        "gain margin {gm:.3} ({gm_db:.2} dB) at ω = {:.2} rad/s",
        d["phase_crossover_rad_s"].as_f64().unwrap()
    )));
    assert!(svg.contains(&format!(
        "phase margin {pm:.2}° at ω = {:.2} rad/s",
        d["gain_crossover_rad_s"].as_f64().unwrap()
    )));
    assert!(svg.contains("magnitude (dB)") && svg.contains("phase (deg)"));
    assert!(svg.contains("frequency ω (rad/s)"));
    // Decade ticks on the log axis.
    let t = texts(&svg);
    for tick in ["0.1", "1", "10", "100"] {
        assert!(t.iter().any(|x| x == tick), "tick {tick}");
    }
}

#[test]
fn cross_coupled_figure_shows_e_of_both_runs() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "cc.csv");
    let r = run_json(&[
        "run",
        "cross-coupled",
        "--profile",
        "paper001",
        "--out",
        &csv,
    ]);
    let without = r["without"]["e_rms_dps"].as_f64().unwrap();
    let with = r["with"]["e_rms_dps"].as_f64().unwrap();
    assert!(with < 0.5 * without, "{with} vs {without}");
    let svg = plot_both(dir.path(), &csv, &[], "cross-coupled", &[BLUE, VERMILLION]);
    // The figure's E is the run's, to the digit: the same accounting of the log.
    assert!(svg.contains(&format!("without cross-coupling: E rms {without:.1} deg/s")));
    assert!(svg.contains(&format!("with cross-coupling (cc): E rms {with:.1} deg/s")));
    assert!(svg.contains(&format!(
        "cross-coupling leaves {:.0} % of its RMS",
        100.0 * with / without
    )));
    assert!(svg.contains("E = Ω_R − Ω_L (deg/s)"));
}

#[test]
fn trace_figure_of_a_plain_step() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "step.csv");
    run_json(&["run", "step", "--duration", "2", "--out", &csv]);
    let svg = plot_both(dir.path(), &csv, &[], "trace", &[BLUE]);
    assert!(svg.contains("Motor A: angle, speed and PWM"));
    assert!(svg.contains("101 samples"));
}

#[test]
fn figure_errors_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "pos.csv");
    run_json(&["run", "position", "--duration", "2", "--out", &csv]);
    let e = run_err(&["plot", &csv, "-o", &arg(dir.path(), "x.jpg")]);
    assert!(
        e.contains("x.jpg: the figure's file name must end in .png or .svg"),
        "{e}"
    );
    let e = run_err(&["plot", &csv, "-o", &arg(dir.path(), "none/x.png")]);
    assert!(
        e.contains(&format!(
            "none/x.png: cannot write the figure: the folder {} does not exist",
            arg(dir.path(), "none")
        )),
        "{e}"
    );
    // A run is refused before it starts, not after.
    let e = run_err(&[
        "run",
        "position",
        "--out",
        &arg(dir.path(), "never2.csv"),
        "--figure",
        &arg(dir.path(), "none/x.png"),
    ]);
    assert!(e.contains("does not exist"), "{e}");
    assert!(!dir.path().join("never2.csv").exists());
    let e = run_err(&["plot", &csv, "-o", &arg(dir.path(), "x.png"), "--port", "C"]);
    assert!(e.contains("no rows for port C (the log has port A)"), "{e}");
    let e = run_err(&["plot", "-o", &arg(dir.path(), "x.png")]);
    assert!(
        e.contains("only --kind bode draws a model without one"),
        "{e}"
    );
    let e = run_err(&[
        "plot",
        &csv,
        "-o",
        &arg(dir.path(), "x.png"),
        "--size",
        "100x100",
    ]);
    assert!(e.contains("figure size 100×100"), "{e}");
    let e = run_err(&[
        "plot",
        &csv,
        "-o",
        &arg(dir.path(), "x.png"),
        "--max-overshoot",
        "-1",
    ]);
    assert!(e.contains("overshoot"), "{e}");
}

/// A hand-made NXC-style datalog: `CurrentTick()` milliseconds from the brick's start,
/// the tacho count, and the power, semicolon-separated; the motor is model (6) of paper
/// 000 at 8.28 V with a 100 % step at the third row.
fn nxc_log() -> String {
    let model = nxtscope::control::ident::PositionModel {
        kind: nxtscope::control::ident::PositionModel::KIND,
        k_rad_per_s_per_v: 3920.0 / 2025.0,
        k_dps_per_pct: 0.0,
        wn_rad_per_s: 45.0,
        zeta: 1.0,
        rmse_deg: 0.0,
    };
    let mut s = String::from("Tick;MotorB.TachoCount;Power\n");
    let start_ms = 73_215;
    for i in 0..=300 {
        // 20 ms rows; the step starts at row 2.
        let t_ms = start_ms + 20 * i;
        let (power, angle) = if i < 2 {
            (0, 0.0)
        } else {
            let t = f64::from(20 * (i - 2)) / 1000.0;
            (100, model.step_deg(t, 100.0, 8.28).floor())
        };
        s.push_str(&format!("{t_ms};{angle};{power}\n"));
    }
    s
}

#[test]
fn import_of_a_foreign_csv_with_millisecond_times() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nxc.csv");
    std::fs::write(&path, nxc_log()).unwrap();
    let p = path.display().to_string();
    let map = [
        "--time-col",
        "Tick",
        "--angle-col",
        "MotorB.TachoCount",
        "--pwm-col",
        "Power",
        "--time-unit",
        "ms",
    ];
    // identify finds the step in the PWM column and fits model (6) back.
    let mut a = vec!["identify", p.as_str()];
    a.extend_from_slice(&map);
    let v = run_json(&a);
    let m = &v["model"];
    assert_eq!(v["power_pct"], 100.0);
    assert_eq!(v["source"]["rows"], 299, "the step's rows");
    assert!((v["source"]["step_at_s"].as_f64().unwrap() - 0.04).abs() < 1e-9);
    let k = m["k_rad_per_s_per_v"].as_f64().unwrap();
    let wn = m["wn_rad_per_s"].as_f64().unwrap();
    assert!((k - 3920.0 / 2025.0).abs() < 0.005, "K {k}");
    assert!((wn - 45.0).abs() < 1.5, "ωn {wn}");

    // plot draws the same fit and the trace.
    let out = arg(dir.path(), "fit.svg");
    let mut a = vec!["plot", p.as_str(), "-o", &out, "--kind", "model-fit"];
    a.extend_from_slice(&map);
    run_json(&a);
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(
        svg.contains(&format!("K = {k:.4} rad/s/V")),
        "the fit of identify"
    );
    assert!(svg.contains(
        "100 % step at 8.28 V (assumed: the log has no battery; give --battery), 299 samples"
    ));
    let png_out = arg(dir.path(), "trace.png");
    let mut a = vec!["plot", p.as_str(), "-o", &png_out];
    a.extend_from_slice(&map);
    let v = run_json(&a);
    assert_eq!(v["kind"], "trace", "no sidecar: the trace");
    let (w, h, px) = png(Path::new(&png_out));
    assert_eq!((w, h), (1600, 1000));
    assert!(count(&px, w, h, |p| p == BLUE) > 400);
    // Without a PWM column, --power gives the step's PWM and the motion its start: the
    // same start as the PWM column gave (issue 15: idle rows do not fool it).
    let v = run_json(&[
        "identify",
        &p,
        "--time-col",
        "Tick",
        "--angle-col",
        "MotorB.TachoCount",
        "--time-unit",
        "ms",
        "--power",
        "100",
    ]);
    assert_eq!(
        v["source"]["rows"], 299,
        "from the step found in the motion"
    );
    assert!(
        (v["source"]["step_at_s"].as_f64().unwrap() - 0.04).abs() < 1e-9,
        "{v}"
    );
}

#[test]
fn import_errors_name_the_column_and_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.csv");
    let out = arg(dir.path(), "x.png");
    let p = path.display().to_string();
    let plot = |extra: &[&str]| {
        let mut a = vec![
            "plot",
            p.as_str(),
            "-o",
            out.as_str(),
            "--time-col",
            "Tick",
            "--angle-col",
            "Deg",
            "--time-unit",
            "ms",
        ];
        a.extend_from_slice(extra);
        run_err(&a)
    };
    std::fs::write(&path, "Tick,Deg,Power\n0,0,100\n20,1,100\n40,x2,100\n").unwrap();
    let e = plot(&[]);
    assert!(
        e.contains("bad.csv: line 4, column 'Deg': 'x2' is not a finite number"),
        "{e}"
    );
    let e = plot(&["--pwm-col", "PWM"]);
    assert!(
        e.contains("bad.csv: line 1: no column 'PWM' (the header has: Tick, Deg, Power)"),
        "{e}"
    );
    std::fs::write(&path, "Tick,Deg\n0,0\n20,1\n20,2\n").unwrap();
    let e = plot(&[]);
    assert!(
        e.contains("bad.csv: line 4, column 'Tick': time 20 is not after the previous row's 20"),
        "{e}"
    );
    // An nxtscope log is the default: a foreign CSV without the mapping says so.
    let e = run_err(&["plot", &p, "-o", &out]);
    assert!(e.contains("--time-col and --angle-col"), "{e}");
}

#[test]
fn a_run_draws_its_own_figure_with_figure() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "pos.csv");
    let fig = arg(dir.path(), "pos.svg");
    let r = run_json(&[
        "run",
        "position",
        "--kp",
        "1",
        "--ki",
        "0.2",
        "--kd",
        "0.02",
        "--max-overshoot",
        "5",
        "--out",
        &csv,
        "--figure",
        &fig,
    ]);
    assert_eq!(r["figure"], fig.as_str());
    let svg = std::fs::read_to_string(&fig).unwrap();
    let os = r["step"]["overshoot_pct"].as_f64().unwrap();
    assert!(svg.contains(&format!("overshoot limit 5 % (measured {os:.2} %: pass)")));
    // The same figure as plot draws from the saved log.
    let again = arg(dir.path(), "again.svg");
    run_json(&["plot", &csv, "-o", &again]);
    assert_eq!(std::fs::read_to_string(&again).unwrap(), svg);
    // A figure name that cannot be drawn is refused before the run: no log is made.
    let e = run_err(&[
        "run",
        "position",
        "--out",
        &arg(dir.path(), "never.csv"),
        "--figure",
        &arg(dir.path(), "x.pdf"),
    ]);
    assert!(
        e.contains("x.pdf: the figure's file name must end in .png or .svg"),
        "{e}"
    );
    assert!(!dir.path().join("never.csv").exists());
}

#[test]
fn plot_options_choose_the_range_the_title_and_the_gains() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "val.csv");
    let r = run_json(&[
        "run", "validate", "--kp", "1", "--ki", "0.2", "--kd", "0.02", "--out", &csv,
    ]);
    let out = arg(dir.path(), "a.svg");
    // The log's gains, to four significant digits.
    run_json(&["plot", &csv, "-o", &out]);
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.contains("Kp 1 %/deg, Ki 0.2 %/(deg·s), Kd 0.02 %·s/deg"));
    // A figure is never drawn over an existing file.
    let e = run_err(&["plot", &csv, "-o", &out]);
    assert!(e.ends_with("a.svg: already exists: a figure never overwrites a file (give another name, or --force to replace it)"), "{e}");
    // --force replaces it, whole: the trace figure instead of the closed-loop one, and
    // no partial file left beside it.
    run_json(&["plot", &csv, "-o", &out, "--kind", "trace", "--force"]);
    let replaced = std::fs::read_to_string(&out).unwrap();
    assert_ne!(replaced, svg);
    assert!(replaced.starts_with("<svg") && replaced.trim_end().ends_with("</svg>"));
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.iter().any(|n| n.contains("partial")), "{names:?}");
    // --force on a new name just writes it.
    run_json(&["plot", &csv, "-o", &arg(dir.path(), "new.svg"), "--force"]);
    assert!(dir.path().join("new.svg").is_file());
    // A folder is not a figure, --force or not.
    std::fs::create_dir(dir.path().join("f.svg")).unwrap();
    let e = run_err(&["plot", &csv, "-o", &arg(dir.path(), "f.svg"), "--force"]);
    assert!(e.contains("f.svg") && e.contains("it is a folder"), "{e}");
    // A run's --figure: refused before the run unless --force, which replaces it.
    let fig = arg(dir.path(), "run.svg");
    std::fs::write(&fig, "old").unwrap();
    let e = run_err(&[
        "run",
        "position",
        "--duration",
        "1",
        "--figure",
        &fig,
        "--out",
        &arg(dir.path(), "p1.csv"),
    ]);
    assert!(e.contains("--force to replace it"), "{e}");
    assert!(
        !dir.path().join("p1.csv").exists(),
        "refused before the run"
    );
    run_json(&[
        "run",
        "position",
        "--duration",
        "1",
        "--figure",
        &fig,
        "--force",
        "--out",
        &arg(dir.path(), "p2.csv"),
    ]);
    assert!(std::fs::read_to_string(&fig).unwrap().starts_with("<svg"));
    // Gains given on purpose: the prediction for them, against the same measurement.
    let out = arg(dir.path(), "b.svg");
    run_json(&[
        "plot", &csv, "-o", &out, "--kp", "1.0728", "--kd", "0.085983",
    ]);
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.contains("Kp 1.073 %/deg, Ki 0 %/(deg·s), Kd 0.08598 %·s/deg"));
    let measured = r["measured"]["rise_time_s"].as_f64().unwrap();
    assert!(svg.contains(&format!("measured: rise {measured:.2} s")));
    // A title and the first 0.5 s only.
    let out = arg(dir.path(), "c.svg");
    run_json(&[
        "plot",
        &csv,
        "-o",
        &out,
        "--title",
        "Lab 4, group 3",
        "--x-max",
        "0.5",
    ]);
    let svg = std::fs::read_to_string(&out).unwrap();
    let t = texts(&svg);
    assert!(t.iter().any(|x| x == "Lab 4, group 3"));
    assert!(
        t.iter().any(|x| x == "0.5") && !t.iter().any(|x| x == "1.5"),
        "ticks up to 0.5 s"
    );
    let e = run_err(&[
        "plot",
        &csv,
        "-o",
        &arg(dir.path(), "d.svg"),
        "--x-max",
        "0",
    ]);
    assert!(e.contains("--x-max: 0 must be a positive time"), "{e}");
}

#[test]
fn a_step_figures_legend_keeps_clear_of_where_the_step_settles() {
    use nxtscope::figure::build::{self, Context};
    use nxtscope::figure::{FigureKind, LegendAt};
    let dir = tempfile::tempdir().unwrap();
    for (sp, want) in [
        ("500", LegendAt::LowerRight),
        ("-500", LegendAt::UpperRight),
    ] {
        let csv = dir.path().join(format!("v{sp}.csv"));
        run_json(&[
            "run",
            "validate",
            "--setpoint",
            sp,
            "--duration",
            "2",
            "--out",
            &csv.display().to_string(),
        ]);
        let samples = nxtscope::datalog::read_log(&csv).unwrap();
        let side = nxtscope::datalog::read_sidecar(&nxtscope::datalog::sidecar_path(&csv)).unwrap();
        let ctx = Context::from_sidecar(Some(&side), &csv).unwrap();
        for kind in [FigureKind::Step, FigureKind::ClosedLoop] {
            let f = build::figure(kind, &samples, nxtscope::backend::Port::A, &ctx).unwrap();
            assert_eq!(f.panels[0].legend, want, "{kind:?} of a step to {sp}°");
        }
    }
}

/// Run `f` on a thread of its own and fail if it takes longer than `secs` (a figure that
/// loops for ever fails the test instead of hanging it).
fn within<T: Send + 'static>(secs: u64, what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(secs))
        .unwrap_or_else(|_| panic!("{what} did not finish within {secs} s"))
}

fn huge_samples(amplitude: f64) -> Vec<nxtscope::datalog::Sample> {
    (0..200)
        .map(|i| {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            nxtscope::datalog::Sample {
                t_s: f64::from(i) * 0.01,
                port: nxtscope::backend::Port::A,
                setpoint_deg: Some(sign * amplitude),
                setpoint_dps: Some(-sign * amplitude),
                angle_deg: sign * amplitude,
                speed_dps: -sign * amplitude,
                pwm_pct: sign * amplitude,
                actual_pwm_pct: sign * amplitude,
                battery_v: amplitude,
                kp: Some(amplitude),
                ki: Some(amplitude),
                kd: Some(amplitude),
                hold: i % 3 == 0,
                event: if i == 10 {
                    "step".into()
                } else {
                    String::new()
                },
            }
        })
        .collect()
}

#[test]
fn figures_of_huge_but_finite_values_finish_quickly() {
    use nxtscope::figure::{self, FigureKind, build};
    for amplitude in [1e12, 1e300, f64::MAX] {
        within(60, &format!("figures of ±{amplitude:e}"), move || {
            let samples = huge_samples(amplitude);
            let ctx = build::Context::bare("huge.csv");
            for kind in [
                FigureKind::SpeedPwm,
                FigureKind::Oscillation,
                FigureKind::Step,
                FigureKind::ModelFit,
                FigureKind::ClosedLoop,
                FigureKind::Trace,
            ] {
                // A builder may refuse such data; it must not hang, nor may drawing.
                if let Ok(f) = build::figure(kind, &samples, nxtscope::backend::Port::A, &ctx) {
                    let _ = figure::render_svg(&f, (800, 500));
                    let _ = figure::render_rgb(&f, (800, 500));
                }
            }
        });
    }
}

#[test]
fn a_figure_with_impossible_ranges_is_drawn_with_finite_axes() {
    use nxtscope::figure::{self, Figure, FigureKind, Line, Panel, Rgb, Stroke};
    within(60, "a figure of ±1e308", || {
        let mut p = Panel::new("time (s)", "angle (deg)");
        p.lines.push(Line::new(
            "angle",
            vec![(0.0, 1e308), (1.0, -1e308), (2.0, f64::NAN), (1e308, 5.0)],
            Rgb::BLUE,
        ));
        p.lines.push(
            Line::new(
                "set-point",
                vec![(0.0, 1e308), (1.0, 1e308)],
                Rgb::VERMILLION,
            )
            .stroked(Stroke::Dashed),
        );
        // A fixed range that is not one, and a flat one far from zero.
        p.y_range = Some((f64::NEG_INFINITY, f64::INFINITY));
        let mut q = Panel::new("time (s)", "flat");
        q.lines.push(Line::new(
            "flat",
            vec![(0.0, 1e14), (1.0, 1e14 + 1e-3)],
            Rgb::BLUE,
        ));
        let fig = Figure {
            kind: FigureKind::Trace,
            title: "impossible".into(),
            subtitle: String::new(),
            panels: vec![p, q],
            log_x: false,
            x_max: Some(1.0 + 1e-300),
        };
        let svg = figure::render_svg(&fig, (800, 500)).expect("drawn");
        assert!(svg.contains("impossible"));
        figure::render_rgb(&fig, (800, 500)).expect("drawn");
    });
}
