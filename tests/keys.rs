//! Every TUI key that no other test pressed, each with the effect `? help` gives: on the
//! app's state, on what the session's loop then does (the samples it records), and on
//! the screen (ratatui's TestBackend), driven by the simulated brick in virtual time.
//! The brick fault inside the TUI and `R`'s reconnect run in a pseudo-terminal against
//! the virtual brick in `tests/tui_brick.rs`
//! (`a_link_that_drops_while_recording_saves_the_log_and_r_starts_afresh`).

mod common;

use common::TuiRig as Rig;
use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use nxtscope::tui::app::{Action, EDIT_ROWS, Progress};
use nxtscope::tui::{self, START_GAINS};

impl Rig {
    fn key(&mut self, code: KeyCode) -> Vec<Action> {
        self.key_mod(code, KeyModifiers::NONE)
    }

    fn key_mod(&mut self, code: KeyCode, m: KeyModifiers) -> Vec<Action> {
        let actions = self.app.on_key(KeyEvent::new(code, m));
        tui::apply(&mut self.app, &self.session, actions.clone());
        actions
    }

    fn ch(&mut self, c: char) -> Vec<Action> {
        self.key(KeyCode::Char(c))
    }

    /// Type `text`, a key a character.
    fn type_text(&mut self, text: &str) {
        for c in text.chars() {
            self.ch(c);
        }
    }

    /// What the status line says now.
    fn said(&self) -> String {
        self.app
            .message
            .as_ref()
            .map(|m| m.text.clone())
            .unwrap_or_default()
    }

    fn lines(&mut self) -> Vec<String> {
        let term = self.screen(120, 40);
        let buf = term.backend().buffer();
        (0..40)
            .map(|y| (0..120).map(|x| buf[(x, y)].symbol()).collect())
            .collect()
    }

    /// The gains the loop ran with at its last sample (the kp, ki, kd columns).
    fn gains_in_force(&self) -> (f64, f64, f64) {
        let s = self.app.scope.history().back().expect("a sample");
        (s.kp.unwrap(), s.ki.unwrap(), s.kd.unwrap())
    }

    /// The mean speed over the last `secs`, from the recorded angles.
    fn speed_over(&self, secs: f64) -> f64 {
        let h = self.app.scope.history();
        let last = h.back().unwrap();
        let first = h.iter().find(|s| s.t_s >= last.t_s - secs - 1e-9).unwrap();
        (last.angle_deg - first.angle_deg) / (last.t_s - first.t_s)
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

#[test]
fn t_steps_through_the_themes_and_the_screen_takes_their_colours() {
    let mut r = Rig::new();
    r.run(0.5);
    let names: Vec<String> = r.app.themes.names().iter().map(|s| s.to_string()).collect();
    assert_eq!(r.app.theme.name, "dark");
    for k in 1..=names.len() {
        assert!(r.ch('t').is_empty());
        let want = &names[k % names.len()];
        assert_eq!(&r.app.theme.name, want, "after {k} t");
        let theme = r.app.themes.get(want).unwrap().clone();
        let term = r.screen(120, 40);
        let cell = &term.backend().buffer()[(1, 0)];
        assert_eq!(cell.symbol(), "n");
        assert_eq!(
            (cell.fg, cell.bg),
            (theme.title, theme.background),
            "{want}"
        );
    }
    assert_eq!(r.app.theme.name, "dark", "t comes round to the first");
}

/// The x axis's labels of the angle chart (its row), e.g. "-10 … -5 … 0 s".
fn x_axis(lines: &[String]) -> String {
    lines
        .iter()
        .find(|l| l.contains(" s│"))
        .cloned()
        .expect("the angle chart's time axis")
}

#[test]
fn plus_equals_and_minus_step_the_time_base() {
    let mut r = Rig::new();
    r.run(1.0);
    assert_eq!(r.app.scope.timebase_s(), 10.0);
    assert!(x_axis(&r.lines()).contains("-10"));
    // + and = go one up, - one down, among 2, 5, 10, 20, 30, 45, 60 s.
    r.ch('+');
    assert_eq!(r.app.scope.timebase_s(), 20.0);
    let axis = x_axis(&r.lines());
    assert!(axis.contains("-20") && axis.contains("-10"), "{axis}");
    r.ch('=');
    assert_eq!(r.app.scope.timebase_s(), 30.0);
    assert!(x_axis(&r.lines()).contains("-30"));
    for want in [20.0, 10.0, 5.0, 2.0, 2.0] {
        r.ch('-');
        assert_eq!(r.app.scope.timebase_s(), want);
    }
    assert!(x_axis(&r.lines()).contains("-2"));
    for want in [5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 60.0] {
        r.ch('+');
        assert_eq!(r.app.scope.timebase_s(), want);
    }
    assert!(x_axis(&r.lines()).contains("-60"));
}

/// The y labels of the angle chart: the numbers left of its axis.
fn angle_labels(lines: &[String]) -> Vec<String> {
    lines[2..14]
        .iter()
        .filter_map(|l| {
            let t = l
                .trim_start_matches('│')
                .split('│')
                .next()?
                .trim()
                .to_string();
            (!t.is_empty()).then_some(t)
        })
        .collect()
}

#[test]
fn capital_a_keeps_the_scale_until_pressed_again() {
    let mut r = Rig::new();
    r.run(1.0).ch('s');
    r.run(2.0);
    let before = r.app.scope.current_bounds();
    let labels = angle_labels(&r.lines());
    assert!(labels.len() >= 2, "the angle chart's labels: {labels:?}");
    assert!(r.ch('A').is_empty());
    assert!(!r.app.scope.autoscale());
    assert_eq!(r.app.scope.frozen_bounds(), Some(before));
    // The 2 s time base: the step scrolls out, autoscale would narrow to the flat 500°.
    for _ in 0..3 {
        r.ch('-');
    }
    r.run(3.0);
    let narrowed = r.app.scope.current_bounds();
    assert_ne!(
        narrowed[0], before[0],
        "autoscale would move the angle range"
    );
    assert_eq!(angle_labels(&r.lines()), labels, "A off keeps the scale");
    r.ch('A');
    assert!(r.app.scope.autoscale() && r.app.scope.frozen_bounds().is_none());
    assert_ne!(angle_labels(&r.lines()), labels, "A on scales again");
}

#[test]
fn arrows_f_and_shift_adjust_the_selected_gain_and_the_loop_runs_with_it() {
    let mut r = Rig::new();
    r.run(0.2);
    let kp0 = r.app.panel.gains.kp;
    assert_eq!(kp0, 1.0);
    // ← divides by 1.1.
    r.key(KeyCode::Left);
    assert!(
        close(r.app.panel.gains.kp, 1.0 / 1.1),
        "{}",
        r.app.panel.gains.kp
    );
    // f: fine, → multiplies by 1.01; f again: coarse.
    r.ch('f');
    assert!(r.app.panel.fine());
    r.key(KeyCode::Right);
    assert!(
        close(r.app.panel.gains.kp, 1.01 / 1.1),
        "{}",
        r.app.panel.gains.kp
    );
    r.ch('f');
    assert!(!r.app.panel.fine());
    r.key(KeyCode::Right);
    assert!(
        close(r.app.panel.gains.kp, 1.01),
        "{}",
        r.app.panel.gains.kp
    );
    // Shift: fine for one press.
    r.key_mod(KeyCode::Right, KeyModifiers::SHIFT);
    assert!(
        close(r.app.panel.gains.kp, 1.01 * 1.01),
        "{}",
        r.app.panel.gains.kp
    );
    r.key_mod(KeyCode::Left, KeyModifiers::SHIFT);
    assert!(
        close(r.app.panel.gains.kp, 1.01),
        "{}",
        r.app.panel.gains.kp
    );
    // The loop runs with the gain the screen shows.
    r.run(0.2);
    assert_eq!(r.gains_in_force().0, r.app.panel.gains.kp);
    let lines = r.lines();
    assert!(
        lines.iter().any(|l| l.contains("Kp   1.0100")),
        "the gains panel shows 1.0100"
    );
}

#[test]
fn up_wraps_to_the_spec_limits_and_the_arrows_change_them() {
    let mut r = Rig::new();
    r.run(0.2);
    assert_eq!(r.app.panel.selected(), 0);
    // ↑ from Kp wraps to the last row: the settling-time limit (row 5).
    r.key(KeyCode::Up);
    assert_eq!(r.app.panel.selected(), EDIT_ROWS - 1);
    r.key(KeyCode::Right);
    assert!(close(r.app.panel.spec().max_settling_time_s.unwrap(), 1.1));
    // ↑ again: the overshoot limit; ← lowers it.
    r.key(KeyCode::Up);
    assert_eq!(r.app.panel.selected(), 4);
    r.key(KeyCode::Left);
    assert!(close(
        r.app.panel.spec().max_overshoot_pct.unwrap(),
        5.0 / 1.1
    ));
    // ↑ again: the step size; → makes the next step 550°.
    r.key(KeyCode::Up);
    assert_eq!(r.app.panel.selected(), 3);
    r.key(KeyCode::Right);
    r.ch('s');
    r.run(3.0);
    let last = r.app.scope.history().back().unwrap();
    assert!(close(last.setpoint_deg.unwrap(), 550.0));
    assert!((last.angle_deg - 550.0).abs() <= 1.0, "{}", last.angle_deg);
    let lines = r.lines().join("\n");
    assert!(lines.contains("≤ 1.1"), "the settling limit shown");
}

#[test]
fn a_applies_ziegler_nichols_pid_and_a_selected_rule_its_own() {
    let mut r = Rig::new();
    r.run(0.5).ch('r');
    r.run(3.0);
    let (ku, tu, _) = r.app.results.ku_tu.expect("the relay test converged");
    // Z-N PID (control.md): Kp = 0.6 Ku, Ti = 0.5 Tu, Td = 0.125 Tu; Ki = Kp/Ti, Kd = Kp·Td.
    let zn_pid = |kp: f64| (kp, kp / (0.5 * tu), kp * 0.125 * tu);
    let (kp, ki, kd) = zn_pid(0.6 * ku);
    let check = |r: &Rig, want: (f64, f64, f64), what: &str| {
        let g = r.app.panel.gains;
        assert!(
            close(g.kp, want.0) && close(g.ki, want.1) && close(g.kd, want.2),
            "{what}: Kp {} Ki {} Kd {} vs {want:?}",
            g.kp,
            g.ki,
            g.kd
        );
    };
    // 1. a, with the row the relay selected (Z-N PID).
    r.ch('a');
    check(&r, (kp, ki, kd), "a after the relay test");
    // 2. a with a gain row selected (no rule): Z-N PID too.
    r.app.panel.gains = START_GAINS;
    while r.app.panel.selected() != 0 {
        r.key(KeyCode::Down);
    }
    r.ch('a');
    check(&r, (kp, ki, kd), "a with no rule selected");
    // The loop runs with them: a step takes them.
    r.ch('s');
    r.run(0.5);
    let g = r.gains_in_force();
    assert!(close(g.0, kp) && close(g.1, ki) && close(g.2, kd), "{g:?}");
    // 3. a with Z-N PI selected: Kp = 0.45 Ku, Ti = Tu/1.2, no D.
    let pi = r
        .app
        .results
        .rules()
        .iter()
        .position(|x| x.rule == "Z-N PI")
        .unwrap();
    while r.app.panel.selected() != EDIT_ROWS + pi {
        r.key(KeyCode::Up);
    }
    r.ch('a');
    let kp_pi = 0.45 * ku;
    check(&r, (kp_pi, kp_pi / (tu / 1.2), 0.0), "a on the Z-N PI row");
}

#[test]
fn backspace_and_esc_while_typing_a_value() {
    let mut r = Rig::new();
    r.run(0.5);
    // Ki's row; Enter, type 0.55, Backspace, Enter: 0.5.
    r.key(KeyCode::Down);
    r.key(KeyCode::Enter);
    for c in "0.55".chars() {
        r.ch(c);
    }
    r.key(KeyCode::Backspace);
    assert_eq!(r.app.panel.editing(), Some("0.5"));
    r.key(KeyCode::Enter);
    assert_eq!(r.app.panel.gains.ki, 0.5);
    // Esc while typing drops the text, keeps the gain, and aborts nothing: a relay test
    // that runs goes on to its result.
    r.key(KeyCode::Up);
    r.ch('r');
    r.run(0.3);
    assert!(matches!(r.app.results.progress(), Progress::Relay { .. }));
    r.key(KeyCode::Down);
    r.key(KeyCode::Enter);
    r.ch('9');
    assert!(
        r.key(KeyCode::Esc).is_empty(),
        "Esc while typing sends nothing"
    );
    assert_eq!(r.app.panel.editing(), None);
    assert_eq!(r.app.panel.gains.ki, 0.5);
    r.run(3.0);
    assert!(r.app.results.ku_tu.is_some(), "the relay test finished");
    // Esc outside typing aborts: a new relay test ends with no result, motor stopped.
    r.app.results.ku_tu = None;
    r.ch('r');
    r.run(0.3);
    r.key(KeyCode::Esc);
    r.run(3.0);
    assert!(r.app.results.ku_tu.is_none());
    assert_eq!(r.app.scope.history().back().unwrap().pwm_pct, 0.0);
}

#[test]
fn mode_1_arrows_change_the_firmwares_speed_set_point() {
    let mut r = Rig::new();
    r.ch('1');
    r.run(2.0);
    // Speed 50: 50 counts per 101 ms.
    let v = r.speed_over(1.0);
    assert!((v - 50.0 / 0.101).abs() <= 0.02 * 495.0, "{v}");
    for (key, pct) in [
        (KeyCode::Up, 55),
        (KeyCode::Right, 60),
        (KeyCode::Down, 55),
        (KeyCode::Left, 50),
        (KeyCode::Left, 45),
    ] {
        r.key(key);
        assert_eq!(r.app.speed_pct, pct, "{key:?}");
    }
    r.run(3.0);
    let sp = 45.0 / 0.101;
    let last = r.app.scope.history().back().unwrap();
    assert!(close(last.setpoint_dps.unwrap(), sp));
    let v = r.speed_over(1.0);
    assert!((v - sp).abs() <= 0.02 * sp, "speed 45: {v} deg/s vs {sp}");
}

#[test]
fn space_freezes_the_display_while_acquisition_goes_on() {
    let mut r = Rig::new();
    r.run(1.0).ch('s');
    r.run(0.5);
    r.ch(' ');
    let at = r.app.scope.frozen_at_s().expect("frozen");
    assert_eq!(at, r.app.scope.now_s());
    let frozen = r.lines();
    let n = r.app.scope.history().len();
    r.run(1.0);
    assert!(r.app.scope.now_s() > at + 0.99, "acquisition goes on");
    assert!(r.app.scope.history().len() >= n + 49);
    // The charts (rows 1 to 32) stand still.
    assert_eq!(r.lines()[1..32], frozen[1..32]);
    r.ch(' ');
    assert_eq!(r.app.scope.frozen_at_s(), None);
    assert_ne!(r.lines()[1..32], frozen[1..32], "live again");
}

#[test]
fn capital_r_with_the_brick_there_does_nothing() {
    let mut r = Rig::new();
    r.run(0.5);
    assert!(r.ch('R').is_empty());
    assert_eq!(r.app.message, None);
    assert_eq!(r.app.status.lost, None);
}

#[test]
fn a_typed_gain_out_of_range_is_refused_naming_the_range_and_the_field_stays_open() {
    let mut r = Rig::new();
    r.run(0.5);
    let kp = r.app.panel.gains.kp;
    // Enter on the Kp row opens the field; "-1" is refused, the range named.
    r.key(KeyCode::Enter);
    r.type_text("-1");
    r.key(KeyCode::Enter);
    let said = r.said();
    assert!(
        said.contains("Kp -1: a negative gain drives the motor away from the set-point")
            && said.contains("Kp is 0 … 100 %/deg"),
        "{said}"
    );
    assert_eq!(r.app.panel.gains.kp, kp, "the gain is unchanged");
    assert_eq!(
        r.app.panel.editing(),
        Some("-1"),
        "the field stays open, its text kept"
    );
    // 1e9 is beyond the range.
    for _ in 0..2 {
        r.key(KeyCode::Backspace);
    }
    r.type_text("1e9");
    r.key(KeyCode::Enter);
    let said = r.said();
    assert!(
        said.contains("Kp 1000000000: Kp is 0 … 100 %/deg"),
        "{said}"
    );
    // A letter is said, not dropped silently.
    r.key(KeyCode::Char('x'));
    let said = r.said();
    assert!(said.contains("'x' is not part of a number"), "{said}");
    // A good value is taken and the message goes with the field.
    for _ in 0..3 {
        r.key(KeyCode::Backspace);
    }
    r.type_text("2.5");
    r.key(KeyCode::Enter);
    assert_eq!(r.app.panel.gains.kp, 2.5);
    assert_eq!(r.app.panel.editing(), None);
    assert!(r.app.message.is_none(), "{:?}", r.app.message);
}

#[test]
fn t_a_f_and_capital_t_say_what_they_changed() {
    let mut r = Rig::new();
    r.run(0.2);
    let said = |r: &Rig| {
        r.app
            .message
            .as_ref()
            .map(|m| m.text.clone())
            .unwrap_or_default()
    };
    r.key(KeyCode::Char('t'));
    assert_eq!(
        said(&r),
        format!("theme: {} (t for the next)", r.app.theme.name)
    );
    r.key(KeyCode::Char('A'));
    assert!(said(&r).starts_with("autoscale off"), "{}", said(&r));
    r.key(KeyCode::Char('A'));
    assert!(said(&r).starts_with("autoscale on"), "{}", said(&r));
    r.key(KeyCode::Char('f'));
    assert!(
        said(&r).starts_with("fine steps: ← → change a value by 1 %"),
        "{}",
        said(&r)
    );
    r.key(KeyCode::Char('T'));
    assert!(said(&r).starts_with("trigger on"), "{}", said(&r));
}

#[test]
fn mode_4_edits_its_own_spec_where_its_panel_shows_it() {
    // Mode 4's rows 4 and 5 are its design spec (overshoot, rise), marked on its panel;
    // mode 2's limits stay as they were.
    let mut r = Rig::new();
    r.run(0.2);
    r.key(KeyCode::Char('4'));
    let (spec2, rise) = (
        r.app.panel.spec(),
        r.app.panel.design_target().max_rise_time_s,
    );
    for _ in 0..5 {
        r.key(KeyCode::Down);
    }
    assert_eq!(r.app.panel.selected(), 5);
    let screen = r.screen(120, 40);
    let text = format!("{:?}", screen.backend());
    assert!(
        text.contains(&format!("▶rise ≤ {rise} s")),
        "the row is marked"
    );
    r.key(KeyCode::Right);
    assert!((r.app.panel.design_target().max_rise_time_s - rise * 1.1).abs() < 1e-12);
    assert_eq!(r.app.panel.spec(), spec2, "mode 2's limits are untouched");
    // Row 4: the design's overshoot limit, typed.
    r.key(KeyCode::Up);
    r.key(KeyCode::Enter);
    r.type_text("2.5");
    r.key(KeyCode::Enter);
    assert_eq!(r.app.panel.design_target().max_overshoot_pct, 2.5);
    assert_eq!(r.app.panel.spec(), spec2);
    let text = format!("{:?}", r.screen(120, 40).backend());
    assert!(text.contains("▶overshoot ≤ 2.5 %"), "the new value, marked");
}

#[test]
fn m_in_mode_3_identifies_paper_001s_speed_model_on_screen() {
    use nxtscope::control::ident::{self, StepModelKind};
    use nxtscope::session::lab::LabCommand;
    let mut rig = Rig::new();
    rig.ch('3');
    assert_eq!(rig.app.identify_model, StepModelKind::Position);
    rig.ch('m');
    assert_eq!(rig.app.identify_model, StepModelKind::Speed);
    assert!(
        rig.said()
            .contains("paper 001's first-order speed model, a 90 % step for 1 s")
    );
    // s runs paper 001's step: 90 % for 1 s.
    let a = rig.ch('s');
    assert_eq!(
        a,
        vec![Action::Lab(LabCommand::StartIdentify {
            power_pct: 90,
            duration_s: 1.0,
            model: StepModelKind::Speed,
        })]
    );
    rig.run(1.5);
    let fit = rig
        .app
        .results
        .speed_fit()
        .expect("the speed model")
        .clone();
    assert!(rig.app.results.fit().is_none(), "not the position model");
    // The same fit from the step's recorded samples: from its first 90 % row for 1 s (the
    // last one's output is already the coast that ends the procedure).
    let h = rig.app.scope.history();
    let first = h.iter().position(|s| s.pwm_pct == 90.0).unwrap();
    let t_step = h[first].t_s;
    let rows: Vec<_> = h
        .iter()
        .skip(first)
        .take_while(|s| s.t_s - t_step <= 1.0 + 1e-9)
        .collect();
    let (t0, a0) = (rows[0].t_s, rows[0].angle_deg);
    let t: Vec<f64> = rows.iter().map(|s| s.t_s - t0).collect();
    let y: Vec<f64> = rows.iter().map(|s| s.angle_deg - a0).collect();
    let want = ident::fit_speed_step(&t, &y, 90.0).unwrap();
    let (got, exp) = (fit.least_squares, want.least_squares);
    assert!(
        (got.tau_s - exp.tau_s).abs() < 1e-3 * exp.tau_s,
        "{got:?} vs {exp:?}"
    );
    assert!((got.k_rpm_per_pct - exp.k_rpm_per_pct).abs() < 1e-3 * exp.k_rpm_per_pct);
    // Paper 000's motor under a first-order fit: its double lag at 45 rad/s reads as
    // τ ≈ 2/45 s (the sum of the lags' time constants), within 25 %.
    assert!(
        (got.tau_s - 2.0 / 45.0).abs() < 0.25 * (2.0 / 45.0),
        "{got:?}"
    );
    // On screen: the speed model's panel and charts.
    let lines = rig.lines();
    let screen = lines.join("\n");
    assert!(screen.contains("paper 001: speed model"), "{screen}");
    assert!(screen.contains("open-loop step: speed [rpm]"), "{screen}");
    assert!(
        screen.contains(&format!("τ {:.4} s", got.tau_s)),
        "{screen}"
    );
    insta::assert_snapshot!("speed_fit_120x40", screen);
    let small = rig.screen(80, 24);
    insta::assert_snapshot!("speed_fit_80x24", small.backend());
    // m again: back to paper 000's, and s runs its 100 % step for 10 s.
    rig.ch('m');
    assert_eq!(
        rig.ch('s'),
        vec![Action::Lab(LabCommand::StartIdentify {
            power_pct: 100,
            duration_s: 10.0,
            model: StepModelKind::Position,
        })]
    );
}

#[test]
fn c_in_mode_1_takes_paper_000s_robotc_speed_convention() {
    use nxtscope::session::lab::LabCommand;
    let mut rig = Rig::new();
    rig.ch('1');
    // Paper 000's motor[] = 50 with nMaxRegulatedSpeedNxt = 500: 250 deg/s, which the
    // firmware takes as 250 × 0.101 s = 25.25 counts a period: 25.
    assert_eq!(rig.ch('c'), vec![Action::Lab(LabCommand::Speed(25))]);
    assert_eq!(rig.app.robotc_pct, Some(50));
    assert!(
        rig.said()
            .contains("paper 000's % of nMaxRegulatedSpeedNxt = 500 deg/s")
    );
    // ↑ is 5 % of 500 deg/s more: 275 deg/s, 27.775 counts: 28.
    assert_eq!(
        rig.key(KeyCode::Up),
        vec![Action::Lab(LabCommand::Speed(28))]
    );
    for _ in 0..4 {
        rig.key(KeyCode::Down);
    }
    // 35 %: 175 deg/s, 17.675 counts: 18.
    assert_eq!(rig.app.robotc_pct, Some(35));
    assert_eq!(rig.app.speed_pct, 18);
    let screen = rig.lines().join("\n");
    assert!(
        screen.contains("speed 35 % of 500 deg/s (paper 000's ROBOTC) = 175 deg/s")
            && screen.contains("the firmware's set-point: 18 counts per 101 ms = 178.2 deg/s"),
        "{screen}"
    );
    // The motor runs at what the firmware was given: 18 counts a period, 178 deg/s.
    rig.run(3.0);
    let h = rig.app.scope.history();
    let last = h.back().unwrap();
    let then = h.iter().find(|s| s.t_s >= last.t_s - 1.0).unwrap();
    let dps = (last.angle_deg - then.angle_deg) / (last.t_s - then.t_s);
    assert!((dps - 18.0 / 0.101).abs() < 10.0, "{dps}");
    // c again: the firmware's convention, the same 18 counts.
    assert_eq!(rig.ch('c'), vec![Action::Lab(LabCommand::Speed(18))]);
    assert_eq!(rig.app.robotc_pct, None);
}
