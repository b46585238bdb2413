//! The lab sheet (`L`): each lab's checklist at 80×24 and 120×40 before and after its
//! steps, run headless on the seeded simulator in virtual time (deterministic), the
//! ticks and numbers it shows checked against what the session measured and the papers'
//! values; and `W`, the report of the session's recordings.

mod common;

use common::TuiRig as Rig;
use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use nxtscope::session::lab::LabMode;
use nxtscope::tui::{self, lab_sheet};

impl Rig {
    fn key(&mut self, c: char) -> &mut Rig {
        let actions = self
            .app
            .on_key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE));
        tui::apply(&mut self.app, &self.session, actions);
        self
    }

    fn esc(&mut self) -> &mut Rig {
        let actions = self
            .app
            .on_key(KeyEvent::new(KeyCode::Esc, KeyModifiers::NONE));
        tui::apply(&mut self.app, &self.session, actions);
        self
    }

    /// Run `seconds` on with a frame (the App's refresh) every 0.1 s, as the screen
    /// would: the sheet's step records are taken at frames.
    fn frames(&mut self, seconds: f64) -> &mut Rig {
        let mut left = seconds;
        while left > 1e-9 {
            let dt = left.min(0.1);
            self.run(dt);
            self.app.refresh();
            left -= dt;
        }
        self
    }

    fn sheet(&mut self) -> lab_sheet::Sheet {
        self.app.refresh();
        lab_sheet::sheet(&self.app)
    }

    /// The measured value named `name` of step `i` (0-based).
    fn value(&mut self, i: usize, name: &str) -> String {
        let s = self.sheet();
        let v = s.steps[i]
            .values
            .iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("no {name} in step {i}: {s:?}"));
        v.measured
            .clone()
            .unwrap_or_else(|| panic!("{name} not measured: {s:?}"))
    }

    fn snapshots(&mut self, name: &str) {
        insta::assert_snapshot!(format!("{name}_80x24"), self.screen(80, 24).backend());
        insta::assert_snapshot!(format!("{name}_120x40"), self.screen(120, 40).backend());
    }
}

/// The first number in `text`.
fn number(text: &str) -> f64 {
    let start = text
        .find(|c: char| c.is_ascii_digit() || c == '-')
        .unwrap_or_else(|| panic!("no number in {text:?}"));
    let end = text[start..]
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .map_or(text.len(), |e| start + e);
    text[start..end].parse().unwrap()
}

#[test]
fn lab_1_sheet_free_held_and_let_go() {
    let mut r = Rig::new();
    r.key('1').key('L').frames(0.2);
    assert!(r.app.sheet);
    let s = r.sheet();
    assert_eq!(s.ticked(), 0, "{s:?}");
    assert_eq!(s.steps.len(), 3);
    r.snapshots("lab_sheet_1_before");
    // Paper 000's own set-point: motor[] = 50 of nMaxRegulatedSpeedNxt = 500 (c).
    r.key('c')
        .frames(3.0)
        .key('d')
        .frames(1.5)
        .key('d')
        .frames(3.0);
    let s = r.sheet();
    assert_eq!(s.ticked(), 3, "{s:?}");
    let sp = r.app.done.speed.clone();
    let (free, held, back) = (sp.free.unwrap(), sp.held.unwrap(), sp.released.unwrap());
    // The firmware holds its set-point free, and raises the PWM when the wheel is held
    // (the simulator's load: the regulator keeps the speed by raising the PWM).
    assert!(
        (free.speed_dps - free.setpoint_dps).abs() < 0.1 * free.setpoint_dps,
        "{free:?}"
    );
    assert!(held.pwm_pct > free.pwm_pct + 15.0, "{held:?} vs {free:?}");
    assert!(
        (held.speed_dps - free.setpoint_dps).abs() < 0.05 * free.setpoint_dps,
        "the regulator keeps the speed: {held:?}"
    );
    assert!(
        (back.speed_dps - free.setpoint_dps).abs() < 0.1 * free.setpoint_dps,
        "{back:?}"
    );
    // In the firmware's units of counts per 101 ms: 25 counts, 247.5 deg/s.
    assert_eq!(r.value(0, "set-point"), "248 deg/s");
    assert_eq!(
        r.sheet().steps[0].values[0].paper.as_deref(),
        Some("250 deg/s")
    );
    assert_eq!(
        r.value(1, "held"),
        format!("{:.0} deg/s, PWM {:.0} %", held.speed_dps, held.pwm_pct)
    );
    r.snapshots("lab_sheet_1_after");
}

#[test]
fn lab_2_sheet_step_relay_search_and_a_rule() {
    let mut r = Rig::new();
    r.key('L').frames(0.5);
    assert_eq!(r.sheet().ticked(), 0);
    r.snapshots("lab_sheet_2_before");
    r.key('s').frames(3.0);
    assert_eq!(r.sheet().ticked(), 1);
    r.key('r').frames(4.0);
    let relay = r.app.done.relay.expect("the relay test converged");
    r.key('z');
    for _ in 0..120 {
        if r.app.done.zn_search.is_some() {
            break;
        }
        r.frames(1.0);
    }
    let (ku, tu) = r.app.done.zn_search.expect("the search found Ku");
    // Both ways to Ku and Tu find the same oscillation, roughly.
    assert!(
        (tu - relay.tu_s).abs() < 0.3 * relay.tu_s,
        "{tu} vs {}",
        relay.tu_s
    );
    assert!(ku > 0.0);
    // The search came last: a applies its Z-N PID; s steps with it.
    r.key('a').key('s').frames(3.0);
    let s = r.sheet();
    assert_eq!(s.ticked(), 4, "{s:?}");
    let rule = r.value(3, "rule");
    assert!(rule.starts_with("Z-N PID: Kp "), "{rule}");
    let kp = number(rule.trim_start_matches("Z-N PID: Kp"));
    assert!((kp - 0.6 * ku).abs() < 1e-3, "{kp} vs 0.6 × {ku}");
    assert_eq!(
        s.steps[3].values[0].paper.as_deref(),
        Some("0.588 Ku, Ti 0.5 Tu, Td 0.125 Tu")
    );
    assert_eq!(
        r.value(1, "Ku, Tu"),
        format!(
            "Ku {:.3} %/deg, Tu {:.3} s",
            relay.ku_pct_per_deg, relay.tu_s
        )
    );
    r.snapshots("lab_sheet_2_after");
}

#[test]
fn lab_3_sheet_both_models_beside_the_papers() {
    let mut r = Rig::new();
    r.key('3').key('L').frames(0.2);
    assert_eq!(r.sheet().ticked(), 0);
    r.snapshots("lab_sheet_3_before");
    r.key('s').frames(10.5);
    assert_eq!(r.sheet().ticked(), 1);
    // Paper 000 §IV: θ(2 s) = 31.3 rad, K = 1.9356 rad/s/V.
    let theta = number(&r.value(0, "θ(2 s)"));
    assert!((theta - 31.3).abs() < 0.03 * 31.3, "{theta}");
    let k = number(&r.value(0, "K"));
    assert!((k - 1.9356).abs() < 0.03 * 1.9356, "{k}");
    r.key('m').key('s').frames(1.5);
    let s = r.sheet();
    assert_eq!(
        s.ticked(),
        2,
        "the position fit is kept after the speed step: {s:?}"
    );
    let tau = number(&r.value(1, "τ 63.2 %"));
    assert!(tau > 0.02 && tau < 0.3, "{tau}");
    r.snapshots("lab_sheet_3_after");
}

#[test]
fn lab_4_sheet_model_design_and_validation() {
    let mut r = Rig::new();
    r.key('4').key('L').frames(0.2);
    assert_eq!(r.sheet().ticked(), 0);
    r.snapshots("lab_sheet_4_before");
    r.key('3').frames(0.2).key('s').frames(10.5);
    r.key('4').frames(0.5).key('D');
    let designed = r.app.panel.gains;
    r.key('s').frames(2.0);
    let s = r.sheet();
    assert_eq!(s.ticked(), 3, "{s:?}");
    assert_eq!(r.app.done.designed, Some(designed));
    // The validation is the step run with the designed gains, as measured.
    let step = *r.app.done.steps(LabMode::Design).last().unwrap();
    assert_eq!(step.gains, designed);
    assert_eq!(
        r.value(2, "measured"),
        format!(
            "rise {:.3} s, OS {:.1} %",
            step.metrics.rise_time_s.unwrap(),
            step.metrics.overshoot_pct
        )
    );
    // Predicted at the motor (the PWM within ±100 %), for the 500° step: the rise the
    // motor makes, to the sample.
    let predicted = r
        .app
        .results
        .design_predicted()
        .unwrap()
        .rise_time_s
        .unwrap();
    let measured = step.metrics.rise_time_s.unwrap();
    assert!(
        (predicted - measured).abs() <= 0.02 + 1e-9,
        "{predicted} vs {measured}"
    );
    assert_eq!(
        r.value(1, "predicted"),
        format!("rise {predicted:.3} s, OS 0.0 %")
    );
    r.snapshots("lab_sheet_4_after");
}

#[test]
fn lab_5_sheet_e_without_and_with_the_coupling() {
    let mut r = Rig::new();
    r.key('5').key('L').frames(0.2);
    assert_eq!(r.sheet().ticked(), 0);
    r.snapshots("lab_sheet_5_before");
    r.key('s').frames(4.5);
    assert_eq!(r.sheet().ticked(), 2);
    let (without, with) = r.app.done.cross.expect("both runs");
    assert_eq!(
        number(&r.value(1, "E rms")),
        (with.e_rms_dps * 10.0).round() / 10.0
    );
    let less = number(&r.value(1, "E smaller"));
    let want = 100.0 * (1.0 - with.e_rms_dps / without.e_rms_dps);
    assert!(
        (less - want).abs() <= 0.5 && less > 40.0,
        "{less} vs {want}"
    );
    r.snapshots("lab_sheet_5_after");
}

#[test]
fn on_a_brick_the_papers_values_are_the_papers_motors() {
    let mut r = Rig::new();
    r.app.status.simulated = false;
    r.app.backend_name = "serial:/dev/rfcomm0".to_string();
    r.key('L');
    let s = r.sheet();
    assert!(
        s.conditions.starts_with("on the brick serial:/dev/rfcomm0"),
        "{}",
        s.conditions
    );
    // Mode 4 without lab 3: the model is the paper's, said not to be this motor's.
    r.key('4');
    let s = r.sheet();
    let model = &s.steps[0].values[0];
    assert_eq!(model.measured, None, "no model of this motor was measured");
    assert_eq!(
        model.paper.as_deref(),
        Some("K 1.9356, ωn 45: not this motor")
    );
    // Lab 1: no d on a brick; the wheel is held by hand.
    r.key('1');
    let s = r.sheet();
    assert_eq!(s.steps[1].text, "hold the wheel by hand: the PWM rises");
    let screen = format!("{:?}", r.screen(80, 24).backend());
    assert!(screen.contains("[ ] 2. hold the wheel by hand"), "{screen}");
    assert!(!screen.contains("more lines"), "{screen}");
    assert!(screen.contains("(paper 250 deg/s)"), "{screen}");
    // Beside the charts at 120×25 lab 2's sheet is taller than the screen: said so.
    r.key('2');
    let screen = format!("{:?}", r.screen(120, 25).backend());
    assert!(
        screen.contains("more lines: a taller terminal shows them"),
        "{screen}"
    );
}

#[test]
fn l_closes_the_sheet_and_the_key_line_offers_w_while_it_is_open() {
    let mut r = Rig::new();
    let keys = |r: &mut Rig| {
        let t = r.screen(120, 40);
        let buf = t.backend().buffer().clone();
        (0..120)
            .map(|x| buf[(x, 39)].symbol().to_string())
            .collect::<String>()
    };
    assert!(!keys(&mut r).contains("W report"));
    r.key('L');
    assert!(keys(&mut r).contains("W report"), "{}", keys(&mut r));
    r.key('L');
    assert!(!r.app.sheet);
    assert!(!format!("{:?}", r.screen(120, 40).backend()).contains("lab sheet:"));
}

#[test]
fn a_key_alone_ticks_nothing_the_result_does() {
    // r starts the relay test; aborted before it converged, nothing is ticked. The
    // same for mode 3's s, aborted before its fit.
    let mut r = Rig::new();
    r.key('L').frames(0.5).key('r').frames(0.3);
    r.app
        .on_key(KeyEvent::new(KeyCode::Esc, KeyModifiers::NONE));
    r.frames(0.5);
    assert_eq!(r.sheet().ticked(), 0, "{:?}", r.sheet());
    r.key('3')
        .frames(0.2)
        .key('s')
        .frames(2.0)
        .esc()
        .frames(10.0);
    let s = r.sheet();
    assert_eq!(s.ticked(), 0, "{s:?}");
    assert_eq!(s.steps[0].values[0].measured, None);
    assert_eq!(s.steps[0].values[0].paper.as_deref(), Some("31.3 rad"));
}

/// The status line's text after `W`.
/// Run on until the recorder has closed `log` with its sidecar (on a thread of its own).
fn wait_for_sidecar(r: &mut Rig, log: &std::path::Path) {
    let side = nxtscope::datalog::sidecar_path(log);
    let start = std::time::Instant::now();
    while !side.exists() {
        assert!(start.elapsed().as_secs() < 10, "no sidecar");
        r.frames(0.1);
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// The path of the report `W` said it wrote.
fn report_written(r: &Rig) -> std::path::PathBuf {
    let (text, error) = said(r);
    assert!(!error, "{text}");
    std::path::PathBuf::from(
        text.strip_prefix("report written: ")
            .and_then(|t| t.split(" (").next())
            .unwrap_or_else(|| panic!("{text}")),
    )
}

/// The cells of the first Markdown table row whose first cell is `label`.
fn md_row(md: &str, label: &str) -> Vec<String> {
    md.lines()
        .filter(|l| l.starts_with("| "))
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        .find(|cells| cells.first().map(String::as_str) == Some(label))
        .unwrap_or_else(|| panic!("no table row '{label}' in the report: {md}"))
}

/// The Markdown of the section titled `title` (up to the next section).
fn md_section<'a>(md: &'a str, title: &str) -> &'a str {
    let start = md
        .find(&format!("## {title}"))
        .unwrap_or_else(|| panic!("no section {title}: {md}"));
    let rest = &md[start + 3..];
    &md[start..start + 3 + rest.find("\n## ").unwrap_or(rest.len())]
}

#[test]
fn w_places_a_recordings_step_relay_and_fit_in_labs_2_and_3() {
    let mut r = Rig::new();
    r.key('w');
    let log = r.app.status.recording.clone().expect("recording");
    // Lab 2: the 500° step, then the relay test; lab 3: the 100 % step and its fit.
    r.frames(0.5).key('s').frames(3.0);
    let step = r.app.results.metrics().expect("the step measured");
    r.key('r').frames(4.0);
    let relay = r.app.done.relay.expect("the relay test converged");
    r.key('3').key('s').frames(10.5);
    let fit = r.app.results.fit().expect("the fit").clone();
    let theta = r.app.done.position_fit.expect("lab 3 done").theta_2s_rad;
    r.key('w');
    wait_for_sidecar(&mut r, &log);
    r.key('L').key('W');
    let md = std::fs::read_to_string(report_written(&r)).unwrap();
    let (text, _) = said(&r);
    // The step's, the relay's and the fit's figures: each drawn from its part of the log.
    assert!(text.ends_with("(1 recording, 3 figures)"), "{text}");
    assert!(
        !md.contains("## TUI recordings"),
        "every part is placed: {md}"
    );
    // Labs 2 and 3 are there; the others are missing.
    let missing = md
        .split("**Missing labs:**")
        .nth(1)
        .expect("missing labs listed");
    let missing = &missing[..missing.find("\n## ").unwrap_or(missing.len())];
    for lab in [
        "Lab 1 —",
        "Lab 4 —",
        "Paper 001 — the speed model",
        "Paper 001 — cross",
    ] {
        assert!(missing.contains(lab), "{lab} missing: {missing}");
    }
    for lab in ["Lab 2 —", "Lab 3 —"] {
        assert!(!missing.contains(lab), "{lab} is done: {missing}");
    }
    let lab2 = md_section(&md, "Lab 2 —");
    assert!(!lab2.contains("**Missing:**"), "{lab2}");
    // Ku and Tu as the status line and the sheet printed them (3 decimals).
    let ku = md_row(lab2, "Ku");
    assert_eq!(ku[1], format!("{:.3}", relay.ku_pct_per_deg), "{ku:?}");
    let tu: f64 = md_row(lab2, "Tu")[1].parse().unwrap();
    assert_eq!(format!("{tu:.3}"), format!("{:.3}", relay.tu_s));
    // The step, with the gains it ran with and its metrics as the step panel shows them.
    let csv = log.file_name().unwrap().to_string_lossy().to_string();
    let row = md_row(lab2, &csv);
    let g = nxtscope::tui::START_GAINS;
    assert_eq!(
        row[2..5],
        [
            format!("{:.3}", g.kp),
            format!("{:.3}", g.ki),
            format!("{:.4}", g.kd)
        ]
    );
    let rise = step.rise_time_s.expect("it rose");
    assert_eq!(row[5], format!("{rise:.2}"), "{row:?}");
    assert_eq!(row[6], format!("{:.1}", step.overshoot_pct), "{row:?}");
    assert!(
        lab2.contains("TUI recording: "),
        "its part of the log: {lab2}"
    );
    let lab3 = md_section(&md, "Lab 3 —");
    assert!(!lab3.contains("**Missing:**"), "{lab3}");
    // The fit as the status line printed it: K to 4 decimals, ωn to 2.
    let k = md_row(lab3, "K (fitted)");
    assert_eq!(k[1], format!("{:.4}", fit.model.k_rad_per_s_per_v), "{k:?}");
    assert_eq!(k[2], "1.9356");
    assert_eq!(
        md_row(lab3, "ωn")[1],
        format!("{:.2}", fit.model.wn_rad_per_s)
    );
    assert_eq!(md_row(lab3, "θ(2 s)")[1], format!("{theta:.2}"));
    assert!((theta - 31.3).abs() < 0.03 * 31.3, "{theta}");
}

#[test]
fn w_places_a_recordings_speed_regulation_with_the_wheel_held_in_lab_1() {
    let mut r = Rig::new();
    r.key('w');
    let log = r.app.status.recording.clone().expect("recording");
    // Lab 1 at paper 000's set-point: free, held (d), let go.
    r.key('1')
        .key('c')
        .frames(3.0)
        .key('d')
        .frames(1.5)
        .key('d')
        .frames(1.0)
        .key('w');
    let sp = r.app.done.speed.clone();
    let (free, held) = (sp.free.expect("free"), sp.held.expect("held"));
    wait_for_sidecar(&mut r, &log);
    r.key('L').key('W');
    let md = std::fs::read_to_string(report_written(&r)).unwrap();
    let lab1 = md_section(&md, "Lab 1 —");
    assert!(!lab1.contains("**Missing:**"), "{lab1}");
    assert!(!md.contains("## TUI recordings"), "{md}");
    // The means as the sheet took them, free and held; the PWM the firmware raised.
    let speed = md_row(lab1, "mean speed");
    assert_eq!(
        speed[1..3],
        [
            format!("{:.1}", free.speed_dps),
            format!("{:.1}", held.speed_dps)
        ]
    );
    let pwm = md_row(lab1, "largest PWM");
    assert_eq!(pwm[2], format!("{:.1}", held.max_pwm_pct), "{pwm:?}");
    assert!(held.pwm_pct > free.pwm_pct + 15.0, "{held:?} vs {free:?}");
    assert!(held.max_pwm_pct >= held.pwm_pct, "{held:?}");
    // The hold, from the regulation's start (3 s after it, for 1.5 s).
    let hold = lab1
        .lines()
        .find(|l| l.contains("The disturbance: the wheel held "))
        .unwrap_or_else(|| panic!("no hold: {lab1}"));
    let from: f64 = hold
        .split("held ")
        .nth(1)
        .and_then(|t| t.split('–').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!((from - 3.0).abs() <= 0.15, "{hold}");
}

#[test]
fn w_places_a_recordings_design_and_its_step_in_lab_4() {
    let mut r = Rig::new();
    r.key('w');
    let log = r.app.status.recording.clone().expect("recording");
    r.key('4').frames(0.5).key('D').key('s').frames(2.5);
    let predicted = r.app.results.design_predicted().expect("designed");
    let measured = r.app.results.metrics().expect("the step measured");
    let verdict = nxtscope::tui::app::design_verdict(r.app.results.motor_design().unwrap());
    r.key('w');
    wait_for_sidecar(&mut r, &log);
    r.key('L').key('W');
    let md = std::fs::read_to_string(report_written(&r)).unwrap();
    let lab4 = md_section(&md, "Lab 4 —");
    assert!(!lab4.contains("**Missing:**"), "{lab4}");
    // Paper 000 §V's spec, the prediction at the motor and the motor's step: the rise
    // as the panel showed them, the spec not met (out of reach at 500°), and why.
    let rise = md_row(lab4, "rise time");
    assert_eq!(
        rise[1..5],
        [
            "0.20".to_string(),
            format!("{:.2}", predicted.rise_time_s.unwrap()),
            format!("{:.2}", measured.rise_time_s.unwrap()),
            "no".to_string()
        ],
        "{rise:?}"
    );
    assert!(verdict.contains("out of reach at 500°"), "{verdict}");
    assert!(lab4.contains(&verdict), "{lab4}");
    // The model is paper 000's (6) at 20 ms: eq. (7) beside the ZOH's coefficients.
    assert_eq!(md_row(lab4, "numerator z^2")[2], "0.00340065");
}

fn said(r: &Rig) -> (String, bool) {
    let m = r.app.message.clone().expect("a message after W");
    (m.text, m.error)
}

#[test]
fn w_with_nothing_recorded_says_so_and_writes_nothing() {
    let mut r = Rig::new();
    let logs = r._logs.path().to_path_buf();
    r.key('L').frames(0.5).key('W');
    let (text, error) = said(&r);
    assert!(error);
    assert_eq!(
        text,
        "no report: nothing recorded in this session yet: w records a datalog, W then \
         reports it"
    );
    assert_eq!(std::fs::read_dir(&logs).map_or(0, |d| d.count()), 0);
    // While the only recording is going: said, and nothing written either.
    r.key('w').frames(0.5).key('W');
    let (text, error) = said(&r);
    assert!(
        error && text.contains("is still going: w stops it"),
        "{text}"
    );
    let reports = std::fs::read_dir(&logs)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.file_name().to_string_lossy().starts_with("report-"))
        })
        .count();
    assert_eq!(reports, 0);
}

#[test]
fn w_writes_the_report_of_the_sessions_recordings_and_never_over_one() {
    let mut r = Rig::new();
    let logs = r._logs.path().to_path_buf();
    r.key('w');
    let log = r.app.status.recording.clone().expect("recording");
    // The loop holds: no procedure, no step: the recording is in no lab.
    r.frames(2.5).key('w');
    wait_for_sidecar(&mut r, &log);
    r.key('L').key('W');
    let (text, error) = said(&r);
    assert!(!error, "{text}");
    let path = std::path::PathBuf::from(
        text.strip_prefix("report written: ")
            .and_then(|t| t.split(" (").next())
            .unwrap_or_else(|| panic!("{text}")),
    );
    assert!(text.ends_with("(1 recording, 1 figure)"), "{text}");
    assert_eq!(path.parent(), Some(logs.as_path()));
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    assert!(
        name.starts_with("report-") && name.ends_with(".md"),
        "{name}"
    );
    let md = std::fs::read_to_string(&path).unwrap();
    let csv = log.file_name().unwrap().to_string_lossy().to_string();
    assert!(md.contains("TUI recordings"), "{md}");
    assert!(md.contains(&csv), "the session's run is in it: {md}");
    let rows = nxtscope::datalog::read_log(&log).unwrap().len();
    assert!(md.contains(&format!("| rows | {rows} |")), "{md}");
    let files = nxtscope::report::markdown::files_dir(&path);
    assert_eq!(
        std::fs::read_dir(&files).unwrap().count(),
        1,
        "its trace figure"
    );
    // Again: a new file beside the first, the first as it was.
    r.key('W');
    let (again, _) = said(&r);
    let second = again
        .strip_prefix("report written: ")
        .and_then(|t| t.split(" (").next())
        .unwrap();
    assert_ne!(std::path::Path::new(second), path);
    assert_eq!(std::fs::read_to_string(&path).unwrap(), md);
    // Nothing recorded was touched.
    assert_eq!(nxtscope::datalog::read_log(&log).unwrap().len(), rows);
}

#[test]
fn in_the_tui_w_writes_the_report_off_the_screens_thread() {
    // The binary in a pseudo-terminal, on the wall clock: the event loop's way, the
    // report drawn and written on the blocking pool while the screen goes on.
    use std::time::Duration;
    let dir = tempfile::tempdir().unwrap();
    let args = vec!["--logs".to_string(), dir.path().display().to_string()];
    let mut tui = common::TuiInPty::start(&args, None);
    let on_screen = |want: &'static str| move |s: &[String]| s.iter().any(|l| l.contains(want));
    tui.wait_for("the header", Duration::from_secs(15), on_screen(" Hz "));
    tui.keys(b"LW");
    tui.wait_for(
        "nothing recorded",
        Duration::from_secs(10),
        on_screen("no report: nothing recorded"),
    );
    tui.keys(b"w");
    tui.wait_for("recording", Duration::from_secs(10), on_screen("● REC"));
    std::thread::sleep(Duration::from_millis(600));
    tui.keys(b"w");
    tui.wait_for(
        "the log saved",
        Duration::from_secs(10),
        on_screen("saved "),
    );
    tui.keys(b"W");
    tui.wait_for(
        "the report",
        Duration::from_secs(30),
        on_screen("report written:"),
    );
    let reports: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("report-") && n.ends_with(".md"))
        .collect();
    assert_eq!(reports.len(), 1, "{reports:?}");
    tui.keys(b"q");
    let (status, _) = tui.finish();
    assert!(status.success(), "{status}");
}

#[test]
fn w_on_a_recording_cut_before_its_procedures_end_says_where_the_log_ends() {
    // A log cut short (a full disk, a killed process) after its sidecar was written:
    // the step's part of the log ends early and the relay's is gone. The report keeps
    // both procedures' tables and says where the log ends, instead of "no rows".
    let mut r = Rig::new();
    r.key('w');
    let log = r.app.status.recording.clone().expect("recording");
    r.frames(0.5).key('s').frames(3.0);
    r.key('r').frames(4.0);
    assert!(r.app.done.relay.is_some(), "the relay test converged");
    r.key('w');
    wait_for_sidecar(&mut r, &log);
    let text = std::fs::read_to_string(&log).unwrap();
    let mut kept: Vec<&str> = text.lines().take(1).collect();
    kept.extend(text.lines().skip(1).filter(|l| {
        let t: f64 = l.split(',').next().unwrap().parse().unwrap();
        t <= 2.0
    }));
    std::fs::write(&log, kept.join("\n") + "\n").unwrap();
    r.key('L').key('W');
    let md = std::fs::read_to_string(report_written(&r)).unwrap();
    let lab2 = md_section(&md, "Lab 2 —");
    assert!(
        md_row(lab2, "Ku").len() > 1,
        "the relay's table is kept: {lab2}"
    );
    assert!(
        lab2.contains("the log ends at 2.00 s, before this procedure's end at"),
        "{lab2}"
    );
    assert!(
        lab2.contains(
            "its figure could not be drawn: the log ends at 2.00 s, before this procedure's"
        ),
        "{lab2}"
    );
    assert!(!md.contains("the log has no rows"), "{md}");
}
