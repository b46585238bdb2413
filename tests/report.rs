//! Issue 17's must-shows for `nxtscope report`: every lab run headless on the simulator
//! into one folder, the report built from it as Markdown and as HTML; every table there
//! with the runs' own numbers (from their JSON) to the printed precision, every figure
//! a valid PNG (Markdown) or inline SVG (HTML), a lab left out listed as missing, the
//! HTML well-formed and free of network references, a broken sidecar skipped by name.
//!
//! The HTML is checked with `roxmltree`, an XML parser: no HTML parser crate was in the
//! offline registry cache, and the report's HTML is XHTML-clean on purpose, so that the
//! stricter XML parse is the check.

mod common;

use std::path::Path;

use common::{arg, run_json};
use serde_json::Value;

/// `v` to `d` decimals, as the report prints it.
fn p(v: &Value, d: usize) -> String {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{v} is not a number in the run's JSON"));
    format!("{x:.d$}")
}

/// The cells of the first Markdown table row whose first cell is `label`.
fn row(md: &str, label: &str) -> Vec<String> {
    md.lines()
        .filter(|l| l.starts_with("| "))
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        .find(|cells| cells.first().map(String::as_str) == Some(label))
        .unwrap_or_else(|| panic!("no table row '{label}' in the report"))
}

/// The labs of a session, each run into `dir`; their JSON summaries by name.
fn session(dir: &Path, with_cross_coupled: bool) -> Vec<(&'static str, Value)> {
    let mut runs = vec![
        (
            "speedreg",
            run_json(&[
                "run",
                "speed-reg",
                "--hold",
                "3..3.5",
                "--out",
                &arg(dir, "speedreg.csv"),
            ]),
        ),
        (
            "relay",
            run_json(&["run", "relay", "--out", &arg(dir, "relay.csv")]),
        ),
    ];
    // Lab 2's step with the relay's Z-N PID (paper) gains, typed as printed.
    let rules = runs[1].1["rules"].as_array().expect("the relay's rules");
    let zn = rules
        .iter()
        .find(|r| r["rule"] == "Z-N PID (paper)")
        .expect("a Z-N PID (paper) row");
    let (kp, ki, kd) = (p(&zn["kp"], 3), p(&zn["ki"], 3), p(&zn["kd"], 4));
    runs.push((
        "position",
        run_json(&[
            "run",
            "position",
            "--kp",
            &kp,
            "--ki",
            &ki,
            "--kd",
            &kd,
            "--max-overshoot",
            "30",
            "--out",
            &arg(dir, "position.csv"),
        ]),
    ));
    runs.push((
        "identify",
        run_json(&["run", "identify", "--out", &arg(dir, "identify.csv")]),
    ));
    runs.push((
        "validate",
        run_json(&[
            "run",
            "validate",
            "--kp",
            "3",
            "--kd",
            "0.05",
            "--max-overshoot",
            "5",
            "--max-rise",
            "0.3",
            "--out",
            &arg(dir, "validate.csv"),
        ]),
    ));
    runs.push((
        "speed-identify",
        run_json(&[
            "run",
            "speed-identify",
            "--profile",
            "paper001",
            "--out",
            &arg(dir, "speedid.csv"),
        ]),
    ));
    if with_cross_coupled {
        runs.push((
            "cross-coupled",
            run_json(&[
                "run",
                "cross-coupled",
                "--profile",
                "paper001",
                "--out",
                &arg(dir, "cc.csv"),
            ]),
        ));
    }
    runs
}

fn get<'a>(runs: &'a [(&str, Value)], name: &str) -> &'a Value {
    &runs.iter().find(|(n, _)| *n == name).expect(name).1
}

/// Labs 1 and 2's tables, against the runs' JSON.
fn check_numbers_1_2(md: &str, runs: &[(&str, Value)]) {
    let s = get(runs, "speedreg");
    let r = row(md, "mean speed");
    assert_eq!(r[1], p(&s["free_mean_speed_dps"], 1));
    assert_eq!(r[2], p(&s["held_mean_speed_dps"], 1));
    assert_eq!(row(md, "largest PWM")[2], p(&s["held_max_pwm_pct"], 1));
    assert!(md.contains("the wheel held 3.00–3.50 s"));

    let relay = get(runs, "relay");
    assert_eq!(row(md, "Ku")[1], p(&relay["ku_pct_per_deg"], 3));
    assert_eq!(row(md, "Tu")[1], p(&relay["tu_s"], 4));
    for rule in relay["rules"].as_array().unwrap() {
        let name = rule["rule"].as_str().unwrap();
        let r = row(md, name);
        assert_eq!(r[1], p(&rule["kp"], 3), "{name} Kp");
        // Ti and Td are times, printed as such; Ki, Kd the gains.
        let ti = if rule["ti_s"].is_null() {
            "—".to_string()
        } else {
            p(&rule["ti_s"], 4)
        };
        let td = if rule["td_s"].is_null() {
            "—".to_string()
        } else {
            p(&rule["td_s"], 4)
        };
        assert_eq!(
            (r[2].as_str(), r[3].as_str()),
            (ti.as_str(), td.as_str()),
            "{name}"
        );
        if !rule["ti_s"].is_null() {
            assert_eq!(r[4], p(&rule["ki"], 3), "{name} Ki");
        }
    }
    assert!(md.contains("Ti (s)") && md.contains("Td (s)"));
    assert!(md.contains("print Ti and Td in the columns headed K_I and K_D"));

    let pos = get(runs, "position");
    let r = row(md, "position.csv");
    assert_eq!(r[1], "Z-N PID (paper)", "the step's gains are the rule's");
    assert_eq!(r[5], p(&pos["step"]["rise_time_s"], 2));
    assert_eq!(r[6], p(&pos["step"]["overshoot_pct"], 1));
    assert_eq!(r[7], p(&pos["step"]["settling_time_s"], 2));
    let pass = pos["spec_pass"].as_bool().unwrap();
    assert_eq!(r[9], if pass { "meets it" } else { "fails overshoot" });
}

/// Labs 3 and 4 and paper 001's speed model, against the runs' JSON.
fn check_numbers_3_4(md: &str, runs: &[(&str, Value)]) {
    let id = get(runs, "identify");
    let r = row(md, "θ(2 s)");
    assert_eq!(
        (r[1].as_str(), r[2].as_str()),
        (p(&id["theta_2s_rad"], 2).as_str(), "31.3")
    );
    let r = row(md, "K (fitted)");
    assert_eq!(r[1], p(&id["model"]["k_rad_per_s_per_v"], 4));
    assert_eq!(r[2], "1.9356");
    let r = row(md, "ωn");
    assert_eq!(
        (r[1].as_str(), r[2].as_str()),
        (p(&id["model"]["wn_rad_per_s"], 2).as_str(), "45")
    );
    let k0 = row(md, "first estimate K = θ/(t·V) at t = 2 s");
    assert_eq!(k0[1], p(&id["initial_k_rad_per_s_per_v"], 4));

    let v = get(runs, "validate");
    // Eq. (7): the run's model is (6) at 20 ms, so both columns are the paper's numbers.
    assert_eq!(row(md, "numerator z^2")[1..], ["0.00340065", "0.00340065"]);
    assert_eq!(
        row(md, "denominator z^0")[1..],
        ["-0.16529889", "-0.16529889"]
    );
    let r = row(md, "rise time");
    assert_eq!(r[1], "0.30");
    assert_eq!(r[2], p(&v["predicted"]["rise_time_s"], 2));
    assert_eq!(r[3], p(&v["measured"]["rise_time_s"], 2));
    let rise_pass = v["spec"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["item"] == "rise")
        .unwrap()["pass"]
        .as_bool()
        .unwrap();
    assert_eq!(r[4], if rise_pass { "yes" } else { "no" });
    let r = row(md, "plant, unity loop, continuous");
    assert_eq!(
        (r[1].as_str(), r[3].as_str()),
        ("46.49", "85.1"),
        "model (6)'s margins"
    );

    let sid = get(runs, "speed-identify");
    let r = row(md, "steady speed");
    assert_eq!(r[1], p(&sid["model"]["steady_rpm"], 1));
    assert_eq!(r[2], p(&sid["point_632"]["steady_rpm"], 1));
    assert_eq!(r[3], "133");
    let r = row(md, "τ");
    assert_eq!(
        (r[1].as_str(), r[3].as_str()),
        (p(&sid["model"]["tau_s"], 3).as_str(), "0.084")
    );
}

fn check_cross_coupled(md: &str, cc: &Value) {
    let r = row(md, "E, RMS");
    assert_eq!(r[1], p(&cc["without"]["e_rms_dps"], 2));
    assert_eq!(r[2], p(&cc["with"]["e_rms_dps"], 2));
    assert_eq!(
        row(md, "RMS of E with / without")[2],
        p(&cc["rms_ratio"], 3)
    );
}

/// The figures a Markdown report links, each an existing, valid PNG.
fn check_png_figures(md_path: &Path, md: &str) -> usize {
    let links: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("!["))
        .filter_map(|l| l.rsplit_once("](").map(|(_, r)| r.trim_end_matches(')')))
        .collect();
    for l in &links {
        assert!(l.starts_with("report_files/"), "{l}");
        let bytes = std::fs::read(md_path.with_file_name(l)).unwrap_or_else(|e| panic!("{l}: {e}"));
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{l} is not a PNG");
        let img = image::load_from_memory(&bytes).unwrap_or_else(|e| panic!("{l}: {e}"));
        assert_eq!(
            (img.width(), img.height()),
            nxtscope::report::FIGURE_SIZE_PX
        );
    }
    links.len()
}

/// The HTML parsed; its tables, inline SVG figures, and no network reference.
fn check_html(html: &str) -> (usize, usize) {
    let doc = roxmltree::Document::parse_with_options(
        html,
        roxmltree::ParsingOptions {
            allow_dtd: true,
            ..roxmltree::ParsingOptions::default()
        },
    )
    .expect("the HTML is well-formed (XHTML)");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "html");
    let mut tables = 0;
    let mut figures = 0;
    for n in doc.descendants().filter(|n| n.is_element()) {
        for a in n.attributes() {
            if matches!(a.name(), "src" | "href") {
                let v = a.value().to_ascii_lowercase();
                assert!(
                    !v.starts_with("http:") && !v.starts_with("https:") && !v.starts_with("//"),
                    "{v}"
                );
            }
        }
        match n.tag_name().name() {
            "table" => tables += 1,
            "figure" => {
                figures += 1;
                assert!(
                    n.descendants().any(|c| c.tag_name().name() == "svg"),
                    "a figure without its SVG"
                );
            }
            "script" | "link" | "img" | "iframe" => {
                panic!("<{}> in a self-contained report", n.tag_name().name())
            }
            _ => {}
        }
    }
    assert!(!html.contains("src=\"http") && !html.contains("href=\"http"));
    (tables, figures)
}

#[test]
fn report_of_a_session_has_every_lab_and_lists_the_missing_one() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    std::fs::create_dir(&logs).unwrap();
    let runs = session(&logs, false);
    // A broken sidecar beside them: skipped by name, the rest reported.
    std::fs::write(logs.join("broken.csv"), "t_s\n").unwrap();
    std::fs::write(logs.join("broken.json"), "{ not json").unwrap();

    let md_path = dir.path().join("report.md");
    let v = run_json(&[
        "report",
        logs.to_str().unwrap(),
        "-o",
        md_path.to_str().unwrap(),
        "--tex",
    ]);
    let missing: Vec<&str> = v["missing"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    assert_eq!(missing, ["Paper 001 — cross-coupled control of two motors"]);
    let md = std::fs::read_to_string(&md_path).unwrap();
    check_numbers_1_2(&md, &runs);
    check_numbers_3_4(&md, &runs);
    assert!(md.contains("**Missing labs:**\n\n- Paper 001 — cross-coupled control of two motors"));
    assert!(md.contains("Make it with `nxtscope run cross-coupled --profile paper001`"));
    assert!(
        md.contains("broken.json`: invalid sidecar JSON"),
        "the broken sidecar is named, with why"
    );
    // Conditions of each run: the simulator, its battery, the period and its jitter.
    assert!(md.contains("- backend: simulator (profile paper000, seed 0)"));
    assert!(md.contains("- backend: simulator (profile paper001, seed 0)"));
    assert!(md.contains("- battery: 8.28 V (simulated)"));
    assert!(md.contains("- control period: 20 ms (virtual clock; measured median 20.00 ms"));
    // Six labs' figures: speed, oscillation, step, fit, closed loop + Bode, speed fit.
    assert_eq!(check_png_figures(&md_path, &md), 7);
    assert_eq!(v["figures"].as_array().unwrap().len(), 7);
    let tex = std::fs::read_to_string(dir.path().join("report.tex")).unwrap();
    let md_tables = md.matches("**Table ").count();
    assert_eq!(tex.matches("\\begin{tabular}").count(), md_tables);
    assert!(tex.contains("Ki = Kp/Ti"));

    let html_path = dir.path().join("report.html");
    run_json(&[
        "report",
        logs.to_str().unwrap(),
        "-o",
        html_path.to_str().unwrap(),
    ]);
    let html = std::fs::read_to_string(&html_path).unwrap();
    let (tables, figures) = check_html(&html);
    assert_eq!((tables, figures), (md_tables, 7));
    assert!(html.contains("Missing: no run of this part in the logs"));
}

#[test]
fn report_of_the_files_named_has_paper_001_cross_coupled_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let cc = run_json(&[
        "run",
        "cross-coupled",
        "--profile",
        "paper001",
        "--out",
        &arg(dir.path(), "cc.csv"),
    ]);
    let sid = run_json(&[
        "run",
        "speed-identify",
        "--profile",
        "paper001",
        "--out",
        &arg(dir.path(), "sid.csv"),
    ]);
    let html_path = arg(dir.path(), "r.html");
    // The files named (a .csv and a .json): only paper 001's labs are there.
    let v = run_json(&[
        "report",
        &arg(dir.path(), "cc.csv"),
        &arg(dir.path(), "sid.json"),
        "-o",
        &html_path,
    ]);
    assert_eq!(v["missing"].as_array().unwrap().len(), 4, "{v}");
    let html = std::fs::read_to_string(&html_path).unwrap();
    assert_eq!(check_html(&html).1, 2);
    let md_path = arg(dir.path(), "r.md");
    run_json(&["report", dir.path().to_str().unwrap(), "-o", &md_path]);
    let md = std::fs::read_to_string(&md_path).unwrap();
    check_cross_coupled(&md, &cc);
    assert_eq!(row(&md, "K")[1], p(&sid["model"]["k_rpm_per_pct"], 3));
    let err = common::run_err(&["report", dir.path().to_str().unwrap(), "-o", &md_path]);
    assert!(err.contains("already exists"), "{err}");
    run_json(&[
        "report",
        dir.path().to_str().unwrap(),
        "-o",
        &md_path,
        "--force",
    ]);
}

#[test]
fn a_brick_run_says_brick_and_its_measured_battery() {
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "sim.csv");
    let id = run_json(&["run", "identify", "--out", &csv]);
    // The same run as a brick's sidecar would record it: the backend's name, no
    // profile or seed, the battery the brick measured, the wall clock.
    let brick = dir.path().join("brick");
    std::fs::create_dir(&brick).unwrap();
    std::fs::copy(&csv, brick.join("ident.csv")).unwrap();
    let side = std::fs::read_to_string(dir.path().join("sim.json")).unwrap();
    let mut side: Value = serde_json::from_str(&side).unwrap();
    side["backend"] = "usb (NXT 'lab3')".into();
    side["profile"] = Value::Null;
    side["seed"] = Value::Null;
    side["realtime"] = true.into();
    side["params"]["battery_v"] = 7.91.into();
    std::fs::write(brick.join("ident.json"), side.to_string()).unwrap();

    let md_path = arg(dir.path(), "r.md");
    run_json(&["report", brick.to_str().unwrap(), "-o", &md_path]);
    let md = std::fs::read_to_string(&md_path).unwrap();
    assert!(
        md.contains("- backend: brick usb (NXT 'lab3'), firmware unknown (the brick did not say)")
    );
    assert!(md.contains("- battery: 7.91 V (measured on the brick)"));
    assert!(md.contains("(wall clock;"));
    assert!(
        !md.contains("simulat"),
        "nothing of the brick's is called simulated"
    );
    // The run's numbers as measured, the paper's beside them as the paper's.
    let r = row(&md, "K (fitted)");
    assert_eq!(r[1], p(&id["model"]["k_rad_per_s_per_v"], 4));
    assert_eq!(r[2], "1.9356");
    assert_eq!(row(&md, "battery V")[1..3], ["7.91", "8.28"]);
}

#[test]
fn the_latest_run_of_a_lab_by_default_every_run_with_all() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    std::fs::create_dir(&logs).unwrap();
    let first = run_json(&[
        "run",
        "speed-reg",
        "--speed",
        "30",
        "--out",
        &arg(&logs, "a.csv"),
    ]);
    let second = run_json(&[
        "run",
        "speed-reg",
        "--speed",
        "60",
        "--out",
        &arg(&logs, "b.csv"),
    ]);
    let setpoint = |v: &Value| format!("set-point {} deg/s", p(&v["setpoint_dps"], 1));
    let md_path = arg(dir.path(), "latest.md");
    run_json(&["report", logs.to_str().unwrap(), "-o", &md_path]);
    let md = std::fs::read_to_string(&md_path).unwrap();
    assert!(md.contains("- log: b.csv") && !md.contains("- log: a.csv"));
    assert!(md.contains(&setpoint(&second)) && !md.contains(&setpoint(&first)));
    let md_path = arg(dir.path(), "all.md");
    run_json(&["report", logs.to_str().unwrap(), "-o", &md_path, "--all"]);
    let md = std::fs::read_to_string(&md_path).unwrap();
    let (a, b) = (
        md.find("- log: a.csv").unwrap(),
        md.find("- log: b.csv").unwrap(),
    );
    assert!(a < b, "oldest first");
    assert!(md.contains(&setpoint(&first)) && md.contains(&setpoint(&second)));
}

#[test]
fn a_log_cut_short_is_drawn_and_the_report_says_where_it_was_cut() {
    // A run killed mid-row (a pulled cable, a full disk): its figure is drawn from the
    // rows that read, and the report notes the cut line beside the run, in the Lab 2
    // steps as in every other part.
    let dir = tempfile::tempdir().unwrap();
    let csv = arg(dir.path(), "pos.csv");
    run_json(&["run", "position", "--duration", "2", "--out", &csv]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let cut = text.len() - 20;
    std::fs::write(&csv, &text[..cut]).unwrap();
    let rows = text[..cut].lines().count();
    let md_path = arg(dir.path(), "r.md");
    run_json(&["report", dir.path().to_str().unwrap(), "-o", &md_path]);
    let md = std::fs::read_to_string(&md_path).unwrap();
    let note = format!("line {rows}: the last row is cut short");
    assert!(md.contains(&note), "{note} in:\n{md}");
    assert!(md.contains("fig01_position_step.png"), "{md}");
}
