//! Whole-screen snapshots of the TUI (ratatui's TestBackend, insta), driven by the
//! simulated brick in virtual time so every screen is deterministic; and the colours of
//! each theme, which snapshots do not carry, checked cell by cell.

mod common;

use common::TuiRig as Rig;
use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use nxtscope::backend::Port;
use nxtscope::backend::sim::{SimBrick, SimConfig};
use nxtscope::engine::Clock;
use nxtscope::session::{Session, SessionConfig};
use nxtscope::tui::app::App;
use nxtscope::tui::theme::{Theme, ThemeSet};
use nxtscope::tui::{self, START_GAINS, view};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

impl Rig {
    fn key(&mut self, code: KeyCode) -> &mut Rig {
        self.key_mod(code, KeyModifiers::NONE)
    }

    fn key_mod(&mut self, code: KeyCode, m: KeyModifiers) -> &mut Rig {
        let actions = self.app.on_key(KeyEvent::new(code, m));
        tui::apply(&mut self.app, &self.session, actions);
        self
    }
}

#[test]
fn position_mode_after_a_500_degree_step() {
    let mut r = Rig::new();
    r.run(1.0).key(KeyCode::Char('s')).run(3.0);
    r.app.refresh();
    let m = r.app.results.metrics().expect("metrics of the step");
    assert_eq!(m.steady_state_error_deg, 0.0);
    insta::assert_snapshot!("position_120x40", r.screen(120, 40).backend());
    insta::assert_snapshot!("position_80x24", r.screen(80, 24).backend());
}

#[test]
fn relay_to_completion_then_the_zn_pid_row_applied() {
    let mut r = Rig::new();
    r.run(0.5).key(KeyCode::Char('r')).run(3.0);
    let (ku, tu, _) = r.app.results.ku_tu.expect("the relay test converged");
    assert!((ku - 5.44).abs() <= 0.12 * 5.44, "{ku}");
    assert!((tu - 0.194).abs() <= 0.1 * 0.194, "{tu}");
    // The Z-N PID row is selected; Enter applies it and the next step runs with it.
    r.key(KeyCode::Enter);
    let zn = r
        .app
        .results
        .rules()
        .iter()
        .find(|x| x.rule == "Z-N PID")
        .unwrap()
        .clone();
    assert_eq!(r.app.panel.gains, zn.gains());
    r.key(KeyCode::Char('s')).run(3.0);
    insta::assert_snapshot!("relay_zn_pid_applied_120x40", r.screen(120, 40).backend());
}

#[test]
fn a_gain_raised_three_times() {
    let mut r = Rig::new();
    r.run(0.5);
    for _ in 0..3 {
        r.key(KeyCode::Right);
    }
    // 1.0 × 1.1³ = 1.331 %/deg, and the loop runs with it.
    assert!(
        (r.app.panel.gains.kp - 1.331).abs() < 1e-12,
        "{}",
        r.app.panel.gains.kp
    );
    r.key(KeyCode::Char('s')).run(2.0);
    insta::assert_snapshot!("gain_raised_3x_120x40", r.screen(120, 40).backend());
}

#[test]
fn typing_an_exact_gain() {
    let mut r = Rig::new();
    r.key(KeyCode::Down).key(KeyCode::Enter);
    for c in "0.25".chars() {
        r.key(KeyCode::Char(c));
    }
    r.key(KeyCode::Enter);
    assert_eq!(r.app.panel.gains.ki, 0.25);
    // A bad value is refused with a message, and the gain stays.
    r.key(KeyCode::Enter)
        .key(KeyCode::Char('.'))
        .key(KeyCode::Char('.'))
        .key(KeyCode::Enter);
    assert_eq!(r.app.panel.gains.ki, 0.25);
    assert!(r.app.message.as_ref().is_some_and(|m| m.error));
}

#[test]
fn speed_regulation_mode_with_the_wheel_held() {
    let mut r = Rig::new();
    r.key(KeyCode::Char('1'))
        .run(2.0)
        .key(KeyCode::Char('d'))
        .run(0.5);
    assert!(r.app.held);
    insta::assert_snapshot!("speed_reg_held_120x40", r.screen(120, 40).backend());
    r.key(KeyCode::Char('d')).run(1.0);
    assert!(!r.app.held);
    insta::assert_snapshot!("speed_reg_80x24", r.screen(80, 24).backend());
    // Without colour: set-point and speed, applied and set PWM told apart by shape.
    r.app.theme = Theme::no_color();
    insta::assert_snapshot!("no_color_speed_reg_80x24", r.screen(80, 24).backend());
    insta::assert_snapshot!("no_color_speed_reg_120x40", r.screen(120, 40).backend());
}

#[test]
fn identify_mode_fits_model_6() {
    let mut r = Rig::new();
    r.key(KeyCode::Char('3'))
        .run(0.2)
        .key(KeyCode::Char('s'))
        .run(10.5);
    let fit = r.app.results.fit().expect("the fit");
    assert!((fit.model.k_rad_per_s_per_v - 1.9356).abs() <= 0.03 * 1.9356);
    insta::assert_snapshot!("identify_120x40", r.screen(120, 40).backend());
    insta::assert_snapshot!("identify_80x24", r.screen(80, 24).backend());
    r.app.theme = Theme::no_color();
    insta::assert_snapshot!("no_color_identify_80x24", r.screen(80, 24).backend());
    insta::assert_snapshot!("no_color_identify_120x40", r.screen(120, 40).backend());
}

#[test]
fn design_mode_bode_and_design() {
    let mut r = Rig::new();
    r.run(0.5)
        .key(KeyCode::Char('4'))
        .run(0.5)
        .key(KeyCode::Char('D'));
    // Paper 000's rise ≤ 0.2 s is out of reach for the 500° step at the motor: 100 %
    // PWM takes longer; the design is for the fastest rise that holds there.
    let md = r.app.results.motor_design().expect("a design").clone();
    let full_s = md.full_power_rise_s.expect("full power reaches 90 %");
    assert!(full_s > 0.2, "{full_s}");
    assert_eq!(md.asked.max_rise_time_s, 0.2);
    let designed_s = md.designed_for.max_rise_time_s;
    assert!(designed_s > full_s && designed_s < 0.6, "{designed_s}");
    let predicted_s = md.at_the_motor.step.rise_time_s.expect("it rises");
    assert!(predicted_s <= designed_s, "{predicted_s} vs {designed_s}");
    r.key(KeyCode::Char('s')).run(2.0);
    r.app.refresh();
    // On the motor it rises as predicted, to the sample.
    let measured_s = r
        .app
        .results
        .metrics()
        .and_then(|m| m.rise_time_s)
        .expect("it rose");
    assert!(
        (measured_s - predicted_s).abs() <= 0.02 + 1e-9,
        "measured {measured_s} vs predicted {predicted_s}"
    );
    insta::assert_snapshot!("design_120x40", r.screen(120, 40).backend());
    insta::assert_snapshot!("design_80x24", r.screen(80, 24).backend());
    r.app.theme = Theme::no_color();
    insta::assert_snapshot!("no_color_design_80x24", r.screen(80, 24).backend());
    insta::assert_snapshot!("no_color_design_120x40", r.screen(120, 40).backend());
}

#[test]
fn cross_coupled_mode() {
    let mut r = Rig::new();
    r.key(KeyCode::Char('5'))
        .run(0.2)
        .key(KeyCode::Char('s'))
        .run(4.5);
    let c = r.app.results.cross().expect("both runs");
    assert!(c.with.e_rms_dps <= 0.5 * c.without.e_rms_dps);
    insta::assert_snapshot!("cross_coupled_120x40", r.screen(120, 40).backend());
    insta::assert_snapshot!("cross_coupled_80x24", r.screen(80, 24).backend());
    r.app.theme = Theme::no_color();
    insta::assert_snapshot!("no_color_cross_coupled_80x24", r.screen(80, 24).backend());
    insta::assert_snapshot!("no_color_cross_coupled_120x40", r.screen(120, 40).backend());
}

#[test]
fn help_overlay_and_too_small() {
    let mut r = Rig::new();
    r.run(0.5).key(KeyCode::Char('?'));
    assert!(r.app.help);
    insta::assert_snapshot!("help_120x40", r.screen(120, 40).backend());
    // At 80×24 it scrolls: End shows its last line, the title says where it stands.
    let top = format!("{:?}", r.screen(80, 24).backend());
    assert!(top.contains("help 1–18 of"), "{top}");
    assert!(!top.contains("steady-state"));
    r.key(KeyCode::End);
    let end = r.screen(80, 24);
    let text = format!("{:?}", end.backend());
    assert!(
        text.contains("settling min/max"),
        "the last definition shows: {text}"
    );
    assert!(!text.contains("mode: speed regulation"));
    insta::assert_snapshot!("help_end_80x24", end.backend());
    // Up scrolls back by one line from the end, Home to the top; still open.
    let max = r.app.help_max_scroll.get();
    assert_eq!(r.app.help_scroll, max);
    r.key(KeyCode::Up);
    assert_eq!(r.app.help_scroll, max - 1);
    r.key(KeyCode::Home);
    assert_eq!(r.app.help_scroll, 0);
    assert!(r.app.help);
    r.key(KeyCode::Char('x'));
    assert!(!r.app.help, "any other key closes the help");
    insta::assert_snapshot!("too_small_60x20", r.screen(60, 20).backend());
}

#[test]
fn esc_aborts_and_leaves_the_motor_stopped() {
    let mut r = Rig::new();
    r.key(KeyCode::Char('3'))
        .run(0.2)
        .key(KeyCode::Char('s'))
        .run(1.0);
    r.key(KeyCode::Esc).run(0.5);
    let last = r.app.scope.traces().pwm.last().unwrap();
    assert_eq!(last.1, 0.0, "the motor is left stopped");
    assert!(r.app.message.as_ref().unwrap().text.contains("aborted"));
}

#[test]
fn recording_writes_a_datalog_in_the_logs_folder() {
    let mut r = Rig::new();
    r.run(0.2).key(KeyCode::Char('w'));
    let path = r.app.status.recording.clone().expect("recording");
    r.run(1.0).key(KeyCode::Char('w')).run(0.1);
    // Closing happens on a thread of its own: wait for its word.
    for _ in 0..100 {
        tui::pump(&mut r.app, &r.session);
        if r.app
            .message
            .as_ref()
            .is_some_and(|m| m.text.starts_with("saved"))
        {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let rows = nxtscope::datalog::read_log(&path).unwrap();
    assert!((49..=52).contains(&rows.len()), "{}", rows.len());
    assert!(nxtscope::datalog::sidecar_path(&path).exists());
}

#[test]
fn each_theme_colours_the_cells_it_names() {
    let mut r = Rig::new();
    r.run(1.0).key(KeyCode::Char('s')).run(1.0);
    let names: Vec<String> = r.app.themes.names().iter().map(|s| s.to_string()).collect();
    assert_eq!(names, ["dark", "light", "high-contrast", "monochrome"]);
    for name in names {
        let theme = r.app.themes.get(&name).unwrap().clone();
        r.app.theme = theme.clone();
        let term = r.screen(120, 40);
        let buf = term.backend().buffer();
        // The title "nxtscope" in the header is in the title colour on the background.
        let cell = &buf[(1, 0)];
        assert_eq!(cell.symbol(), "n");
        assert_eq!(cell.fg, theme.title, "{name}");
        assert_eq!(cell.bg, theme.background, "{name}");
        // Somewhere in the angle chart, braille cells in the angle colour.
        let angle_cells = (2..16)
            .flat_map(|y| (6..118).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let c = &buf[(x, y)];
                c.fg == theme.angle
                    && c.symbol()
                        .chars()
                        .any(|ch| ('\u{2800}'..='\u{28ff}').contains(&ch))
            })
            .count();
        assert!(angle_cells > 10, "{name}: {angle_cells} angle cells");
    }
    // NO_COLOR: no colour at all.
    r.app.theme = Theme::no_color();
    let term = r.screen(120, 40);
    let buf = term.backend().buffer();
    for y in 0..40 {
        for x in 0..120 {
            let c = &buf[(x, y)];
            assert_eq!(
                (c.fg, c.bg),
                (ratatui::style::Color::Reset, ratatui::style::Color::Reset)
            );
        }
    }
}

#[test]
fn editing_the_spec_turns_a_pass_into_a_fail() {
    let mut r = Rig::new();
    r.run(0.5).key(KeyCode::Char('s')).run(3.0);
    r.app.refresh();
    let m = r.app.results.metrics().unwrap();
    assert!(
        r.app.panel.spec().passes(&m),
        "Kp 1, Kd 0.02 meets OS ≤ 5 %, ts ≤ 1 s"
    );
    // Row 5 is the settling-time limit: type 0.5 s, which the 0.66 s settling misses.
    for _ in 0..5 {
        r.key(KeyCode::Down);
    }
    r.key(KeyCode::Enter);
    for c in "0.5".chars() {
        r.key(KeyCode::Char(c));
    }
    r.key(KeyCode::Enter);
    assert_eq!(r.app.panel.spec().max_settling_time_s, Some(0.5));
    r.app.refresh();
    assert!(!r.app.panel.spec().passes(&r.app.results.metrics().unwrap()));
    insta::assert_snapshot!("spec_edited_fails_120x40", r.screen(120, 40).backend());
}

#[test]
fn trigger_mode_overlays_the_previous_step() {
    let mut r = Rig::new();
    r.run(0.5).key(KeyCode::Char('s')).run(3.0);
    r.key(KeyCode::Right).key(KeyCode::Right);
    r.key(KeyCode::Char('s')).run(3.0);
    r.key(KeyCode::Char('T'));
    assert!(r.app.scope.trigger());
    insta::assert_snapshot!("trigger_two_steps_120x40", r.screen(120, 40).backend());
}

/// The figure files the status line names after `p`.
fn written(r: &Rig) -> Vec<std::path::PathBuf> {
    let m = r.app.message.as_ref().expect("a message after p");
    assert!(!m.error, "{}", m.text);
    let list = m.text.strip_prefix("figure written: ").expect(&m.text);
    list.split(", ").map(std::path::PathBuf::from).collect()
}

fn png_size(p: &std::path::Path) -> (u32, u32) {
    let img = image::open(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    (img.width(), img.height())
}

#[test]
fn p_writes_the_screens_figure_to_the_logs_folder() {
    let mut r = Rig::new();
    let logs = r._logs.path().to_path_buf();
    // Mode 3 before its step: nothing to draw, said so, nothing written.
    r.key(KeyCode::Char('3')).key(KeyCode::Char('p'));
    let m = r.app.message.clone().unwrap();
    assert!(m.error && m.text == "no figure: no fit yet: s runs the identification step");
    assert_eq!(std::fs::read_dir(&logs).map_or(0, |d| d.count()), 0);

    // Mode 2: the latest step against the spec.
    r.key(KeyCode::Char('2'))
        .run(0.5)
        .key(KeyCode::Char('s'))
        .run(3.0);
    r.app.refresh();
    let figs = tui::figure::screen_figures(&r.app).unwrap();
    assert_eq!(figs.len(), 1);
    assert!(
        figs[0].title.starts_with("Position step"),
        "{}",
        figs[0].title
    );
    let m = r.app.results.metrics().expect("the step's metrics");
    let legend = &figs[0].panels[0].y_rules[0].label;
    assert!(
        legend.contains(&format!("(measured {:.2} %", m.overshoot_pct)),
        "the screen's overshoot in the figure: {legend}"
    );
    r.key(KeyCode::Char('p'));
    let files = written(&r);
    assert_eq!(files.len(), 1);
    assert!(files[0].starts_with(&logs));
    assert!(files[0].to_string_lossy().ends_with("_position_step.png"));
    assert_eq!(png_size(&files[0]), (1600, 1000));
    // Again: a new file, never over the first.
    r.key(KeyCode::Char('p'));
    let again = written(&r);
    assert_ne!(again[0], files[0]);
    assert!(files[0].exists() && again[0].exists());

    // The relay test came last: its oscillation, with the Ku and Tu it found.
    r.key(KeyCode::Char('r')).run(8.0);
    let (ku, tu, _) = r.app.results.ku_tu.expect("Ku and Tu");

    let figs = tui::figure::screen_figures(&r.app).unwrap();
    assert_eq!(
        figs[0].title,
        format!("Sustained oscillation: Ku = {ku:.3} %/deg, Tu = {tu:.3} s")
    );
    let (d, a) = r.app.results.relay_d_a().expect("the relay's d and a");
    assert!((ku - 4.0 * d / (std::f64::consts::PI * a)).abs() < 1e-9);
    assert!(
        figs[0]
            .subtitle
            .contains(&format!("Ku = 4d/(πa) with d = {d} %, a = {a:.1}°")),
        "{}",
        figs[0].subtitle
    );

    // Mode 4: the step predicted and measured, and the Bode plot.
    r.key(KeyCode::Char('4'))
        .run(0.5)
        .key(KeyCode::Char('s'))
        .run(2.0);
    r.key(KeyCode::Char('p'));
    let files = written(&r);
    assert_eq!(files.len(), 2, "{files:?}");
    assert!(
        files[0]
            .to_string_lossy()
            .ends_with("_design_closed-loop.png")
    );
    assert!(files[1].to_string_lossy().ends_with("_design_bode.png"));

    // Mode 1: speed and applied PWM of what the screen shows.
    r.key(KeyCode::Char('1')).run(2.0).key(KeyCode::Char('p'));
    let files = written(&r);
    assert!(
        files[0]
            .to_string_lossy()
            .ends_with("_speed-reg_speed-pwm.png")
    );
    assert_eq!(png_size(&files[0]), (1600, 1000));
}

#[test]
fn p_after_identify_and_cross_coupled_draws_their_results() {
    let mut r = Rig::new();
    r.key(KeyCode::Char('3'))
        .run(0.2)
        .key(KeyCode::Char('s'))
        .run(10.5);
    let k = r.app.results.fit().unwrap().model.k_rad_per_s_per_v;
    let figs = tui::figure::screen_figures(&r.app).unwrap();
    assert!(
        figs[0].panels[0].lines[1]
            .label
            .contains(&format!("K = {k:.4} rad/s/V")),
        "{}",
        figs[0].panels[0].lines[1].label
    );
    r.key(KeyCode::Char('p'));
    assert!(
        written(&r)[0]
            .to_string_lossy()
            .ends_with("_identify_model-fit.png")
    );

    r.key(KeyCode::Char('5'))
        .run(0.2)
        .key(KeyCode::Char('s'))
        .run(4.5);
    let c = r.app.results.cross().cloned().unwrap();
    let figs = tui::figure::screen_figures(&r.app).unwrap();
    assert!(
        figs[0].panels[0].lines[1]
            .label
            .contains(&format!("E rms {:.1} deg/s", c.with.e_rms_dps))
    );
    // While recording, the figure is named after the datalog.
    r.key(KeyCode::Char('w'));
    let log = r.app.status.recording.clone().unwrap();
    r.key(KeyCode::Char('p'));
    let f = written(&r);
    let stem = log.file_stem().unwrap().to_string_lossy().to_string();
    assert_eq!(
        f[0].file_name().unwrap().to_string_lossy(),
        format!("{stem}_cross-coupled.png")
    );
}

#[test]
fn p_in_mode_4_draws_the_latest_step_alone_with_the_gains_it_ran_with() {
    let mut r = Rig::new();
    // A step in mode 2 with the start gains, then lab 3's open-loop step.
    r.run(0.5).key(KeyCode::Char('s')).run(3.0);
    r.key(KeyCode::Char('3'))
        .run(0.2)
        .key(KeyCode::Char('s'))
        .run(10.5);
    // Mode 4: a design changes the gains, but no step has run with them yet.
    r.key(KeyCode::Char('4')).run(0.5).key(KeyCode::Char('D'));
    let designed = r.app.panel.gains;
    assert_ne!(designed, START_GAINS);
    let figs = tui::figure::screen_figures(&r.app).unwrap();
    assert_eq!(figs.len(), 2);
    let cl = &figs[0];
    assert_eq!(cl.kind, nxtscope::figure::FigureKind::ClosedLoop);
    // The step as it ran: 3 s of it, not the identification step after it.
    let measured = &cl.panels[0].lines[0];
    let t_end = measured.points.last().unwrap().0;
    assert!(t_end < 3.1, "the measured step ends with it: {t_end} s");
    let peak = measured.points.iter().map(|p| p.1).fold(f64::MIN, f64::max);
    assert!(peak < 520.0, "no identification ramp in it: peak {peak}°");
    assert!(
        cl.subtitle
            .contains("Kp 1 %/deg, Ki 0 %/(deg·s), Kd 0.02 %·s/deg"),
        "the gains that ran, not the design's: {}",
        cl.subtitle
    );
    assert_eq!(figs[1].kind, nxtscope::figure::FigureKind::Bode);
    // Mode 1 after it all: only the speed regulation's own rows.
    r.key(KeyCode::Char('1')).run(3.0);
    let figs = tui::figure::screen_figures(&r.app).unwrap();
    let speed = &figs[0].panels[0].lines[0].points;
    let t0 = speed.first().unwrap().0;
    assert!(
        r.app.scope.now_s() - t0 <= 3.05,
        "from where the regulation started: {t0} vs now {}",
        r.app.scope.now_s()
    );
    assert!(figs[0].subtitle.contains("no hold"), "{}", figs[0].subtitle);
}

#[test]
fn the_settling_verdict_waits_for_its_limit() {
    let mut r = Rig::new();
    r.run(0.5).key(KeyCode::Char('s')).run(0.3);
    let screen = format!("{:?}", r.screen(120, 40).backend());
    assert!(
        screen.contains("≤ 1 …") && !screen.contains("≤ 1 ✗"),
        "0.3 s into the step, the 1 s settling limit has not passed"
    );
    r.run(2.0);
    let screen = format!("{:?}", r.screen(120, 40).backend());
    assert!(screen.contains("≤ 1 ✓"), "settled in 0.66 s");
}

/// A brick whose link drops after `reads` port reads: the simulator behind a link that
/// goes silent, as a Bluetooth brick carried out of range does.
struct DroppingBrick {
    sim: SimBrick,
    reads: u32,
}

impl nxtscope::backend::Backend for DroppingBrick {
    fn info(&self) -> nxtscope::backend::BackendInfo {
        nxtscope::backend::BackendInfo {
            name: "serial:/dev/rfcomm0".to_string(),
            profile: None,
            simulated: false,
            firmware: None,
        }
    }
    fn advance_to(&mut self, t_s: f64) -> Result<(), nxtscope::backend::BackendError> {
        self.sim.advance_to(t_s)
    }
    fn read_port(
        &mut self,
        port: Port,
    ) -> Result<nxtscope::backend::PortState, nxtscope::backend::BackendError> {
        if self.reads == 0 {
            return Err(nxtscope::backend::BackendError::Link(
                "GETOUTPUTSTATE: no reply within 1000 ms".to_string(),
            ));
        }
        self.reads -= 1;
        self.sim.read_port(port)
    }
    fn set_output(
        &mut self,
        port: Port,
        command: &nxtscope::backend::OutputCommand,
    ) -> Result<(), nxtscope::backend::BackendError> {
        self.sim.set_output(port, command)
    }
    fn reset_tacho(&mut self, port: Port) -> Result<(), nxtscope::backend::BackendError> {
        self.sim.reset_tacho(port)
    }
    fn battery_v(&mut self) -> Result<f64, nxtscope::backend::BackendError> {
        self.sim.battery_v()
    }
}

fn header(term: &Terminal<TestBackend>) -> String {
    let buf = term.backend().buffer();
    (0..buf.area.width)
        .map(|x| buf[(x, 0)].symbol().to_string())
        .collect()
}

#[test]
fn a_brick_error_closes_the_recording_and_the_screen_says_which_file_was_saved() {
    use nxtscope::backend::Backend;
    let logs = tempfile::tempdir().unwrap();
    // 40 reads at 20 ms: the link drops 0.8 s in.
    let brick = DroppingBrick {
        sim: SimBrick::new(SimConfig::default()).unwrap(),
        reads: 40,
    };
    assert!(!brick.info().simulated);
    let session = Session::start(
        Box::new(brick),
        SessionConfig {
            port: Port::A,
            period_s: 0.02,
            gains: START_GAINS,
            logs_dir: logs.path().to_path_buf(),
            clock: Clock::Real,
        },
    )
    .unwrap();
    let themes = ThemeSet::load(None);
    let theme = themes.default_theme().clone();
    let mut app = App::new(
        Port::A,
        &session.info.name,
        0.02,
        START_GAINS,
        themes,
        theme,
    );
    app.status.simulated = session.info.simulated;
    let press = |app: &mut App, c: char| {
        let actions = app.on_key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE));
        tui::apply(app, &session, actions);
    };
    std::thread::sleep(std::time::Duration::from_millis(200));
    tui::pump(&mut app, &session);
    press(&mut app, 'w');
    let path = app.status.recording.clone().expect("recording");
    let mut term = Terminal::new(TestBackend::new(120, 40)).unwrap();
    term.draw(|f| view::draw(&app, f)).unwrap();
    assert!(header(&term).contains("● REC"), "{}", header(&term));
    // d on this brick: nothing sent (a brick refuses it), the session goes on.
    press(&mut app, 'd');
    assert_eq!(app.message.as_ref().unwrap().text, tui::app::HOLD_BY_HAND);
    let start = std::time::Instant::now();
    while app.status.lost.is_none() {
        assert!(start.elapsed().as_secs() < 10, "the engine did not end");
        std::thread::sleep(std::time::Duration::from_millis(20));
        tui::pump(&mut app, &session);
    }
    // The engine ended on the link's error, not on the d.
    let why = app.status.lost.clone().unwrap();
    assert!(why.contains("GETOUTPUTSTATE: no reply"), "{why}");
    assert_eq!(app.status.recording, None);
    let rows = nxtscope::datalog::read_log(&path).unwrap();
    // Recorded from 0.2 s to the drop at 0.8 s: 30 ticks, give or take the start.
    assert!((20..=32).contains(&rows.len()), "{} rows", rows.len());
    let m = app.message.clone().unwrap();
    assert!(m.error);
    assert!(
        m.text.contains(&format!(
            "The recording is saved: {} rows in {}.",
            rows.len(),
            path.display()
        )),
        "{}",
        m.text
    );
    assert!(m.text.ends_with("R reconnects, q quits"), "{}", m.text);
    // Its sidecar: every row, and the loop's overruns on the wall clock.
    let side: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(nxtscope::datalog::sidecar_path(&path)).unwrap(),
    )
    .unwrap();
    assert_eq!(side["results"]["samples"], rows.len() as u64);
    assert_eq!(side["realtime"], true);
    assert!(side["results"]["loop"]["overruns"].is_u64(), "{side}");
    assert!(side["results"]["loop"]["session_worst_late_ms"].is_f64());
    // The screen: not recording, no brick, the saved file named in the status line.
    term.draw(|f| view::draw(&app, f)).unwrap();
    let head = header(&term);
    assert!(head.contains("○ not recording"), "{head}");
    assert!(head.contains("✗ no brick"), "{head}");
    let screen = format!("{:?}", term.backend());
    assert!(screen.contains("The recording is saved"), "{screen}");
    // The key line: R first, the keys that wait for it gone, and why.
    let keys = (screen.lines())
        .find(|l| l.trim_start().starts_with("\" R reconnect"))
        .unwrap_or_default();
    assert!(keys.contains(" no brick "), "{keys}");
    assert!(
        keys.contains("q quit") && !keys.contains("w record"),
        "{keys}"
    );
    // w does not pretend: nothing starts, nothing is written.
    press(&mut app, 'w');
    assert_eq!(app.message.as_ref().unwrap().text, tui::app::NO_BRICK);
    assert_eq!(app.status.recording, None);
    let files = std::fs::read_dir(logs.path()).unwrap().count();
    assert_eq!(files, 2, "the one log and its sidecar");
    session.shutdown().unwrap_err();
}

#[test]
fn the_header_shows_overruns_in_the_warning_colour_at_80x24() {
    let mut r = Rig::new();
    r.run(1.5);
    // The simulator in virtual time is never late: nothing to show.
    assert_eq!(r.session.health().overruns(), 0);
    assert_eq!(r.app.status.overruns, 0);
    assert!(!header(&r.screen(80, 24)).contains("overruns"));
    // As a brick over Bluetooth would report it.
    r.app.backend_name = "serial:/dev/rfcomm0".to_string();
    r.app.status.simulated = false;
    r.app.status.rtt_ms = Some((30.4, 44.9));
    r.app.status.overruns = 3;
    r.app.status.worst_late_ms = 27.2;
    let term = r.screen(80, 24);
    let head = header(&term);
    assert!(head.contains("overruns 3 (+27 ms)"), "{head}");
    assert!(head.contains("○ rec off"), "{head}");
    let x = head.find("overruns").unwrap();
    let col = head[..x].chars().count() as u16;
    assert_eq!(term.backend().buffer()[(col, 0)].fg, r.app.theme.warn);
    insta::assert_snapshot!("header_overruns_80x24", term.backend());
}

#[test]
fn at_80_columns_a_brick_recording_with_overruns_still_shows_both() {
    let mut r = Rig::new();
    r.key(KeyCode::Char('1')).run(1.5);
    r.app.backend_name = "serial:nxt.link".to_string();
    r.app.status.simulated = false;
    r.app.status.rtt_ms = Some((0.31, 0.52));
    r.app.status.overruns = 1;
    r.app.status.worst_late_ms = 26.0;
    r.app.status.recording = Some(std::path::PathBuf::from("logs/20250301T101500Z_tui.csv"));
    let head = header(&r.screen(80, 24));
    assert_eq!(
        head.trim_end(),
        " nxtscope  serial:nxt.link A ▸1 8.28 V overruns 1 (+26 ms) ● REC"
    );
}

#[test]
fn at_80x24_the_tuning_table_shows_each_rules_gains() {
    // 80×24 is the stated minimum: after the relay test the table must show the gains,
    // not only the rules' names (three significant digits, the names shortened).
    let mut r = Rig::new();
    r.run(0.5).key(KeyCode::Char('r')).run(3.0);
    let (ku, tu, _) = r.app.results.ku_tu.expect("the relay test converged");
    let screen = r.screen(80, 24);
    let rows: Vec<String> = (0..24)
        .map(|y| {
            (0..80)
                .map(|x| screen.backend().buffer()[(x, y)].symbol().to_string())
                .collect()
        })
        .collect();
    let row = rows
        .iter()
        .find(|l| l.contains("▶ZN PID "))
        .unwrap_or_else(|| panic!("no Z-N PID row:\n{}", rows.join("\n")));
    // Z-N PID (control.md): Kp = 0.6 Ku, Ti = Tu/2, Td = Tu/8; Ki = Kp/Ti, Kd = Kp·Td.
    let kp = 0.6 * ku;
    let (ki, kd) = (kp / (0.5 * tu), kp * tu / 8.0);
    for (name, v, text) in [
        ("Kp", kp, format!("{kp:.2}")),
        ("Ki", ki, format!("{ki:.1}")),
        ("Kd", kd, format!("{kd:.3}")),
    ] {
        assert!(row.contains(&text), "{name} {v}: {text} not in {row:?}");
    }
    assert!(
        rows.iter()
            .any(|l| l.contains(&format!("Ku {ku:.2} Tu {tu:.3}"))),
        "Ku and Tu in the title"
    );
}

#[test]
fn without_colour_the_set_point_and_the_angle_differ_in_shape() {
    // NO_COLOR and the monochrome theme: the set-point is drawn in dots, the angle in a
    // braille line, and the legend says which is which; with colours, both are lines.
    let mut r = Rig::new();
    r.run(1.0).key(KeyCode::Char('s')).run(1.0);
    let chart_cells = |r: &mut Rig| {
        let term = r.screen(120, 40);
        let buf = term.backend().buffer().clone();
        let mut dots = 0;
        let mut braille = 0;
        for y in 2..16 {
            for x in 6..118 {
                let sym = buf[(x, y)].symbol().to_string();
                dots += usize::from(sym == "•");
                braille += usize::from(sym.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)));
            }
        }
        let title: String = (0..120).map(|x| buf[(x, 1)].symbol().to_string()).collect();
        (dots, braille, title)
    };
    for theme in [
        Theme::no_color(),
        r.app.themes.get("monochrome").unwrap().clone(),
    ] {
        r.app.theme = theme.clone();
        let (dots, braille, title) = chart_cells(&mut r);
        // The set-point: 0 then 500° over the 2 s of the session, about 22 of the 112
        // columns (10 s shown), a dot in most of them.
        assert!(dots > 8, "{}: {dots} dots", theme.name);
        assert!(braille > 20, "{}: {braille} braille cells", theme.name);
        assert!(
            title.contains("•• setpoint") && title.contains("── angle"),
            "{}: {title}",
            theme.name
        );
    }
    r.app.theme = r.app.themes.get("dark").unwrap().clone();
    let (dots, _, title) = chart_cells(&mut r);
    assert_eq!(dots, 0, "in colour both are lines");
    assert!(
        title.contains("── setpoint") && title.contains("── angle"),
        "{title}"
    );
}

#[test]
fn a_steps_verdict_stays_about_that_step_after_another_mode_moved_the_motor() {
    // The sequence: mode 2, s, 2 s; mode 1 (the firmware drives the motor) for
    // 3 s; back to mode 2. The panel must say what it said about the step, not judge
    // the motion of mode 1 as part of it.
    let mut r = Rig::new();
    r.run(0.5).key(KeyCode::Char('s')).run(2.0);
    r.app.refresh();
    let before = r.app.results.metrics().expect("the step's metrics");
    assert!(
        before.overshoot_pct < 5.0 && before.settling_time_s.is_some(),
        "{before:?}"
    );
    r.key(KeyCode::Char('1')).run(3.0);
    r.key(KeyCode::Char('2')).run(0.1);
    r.app.refresh();
    assert_eq!(r.app.results.metrics(), Some(before), "the same verdict");
    let text = format!("{:?}", r.screen(120, 40).backend());
    assert!(!text.contains('✗'), "no failed item on the panel");
    // A new step is judged afresh.
    r.key(KeyCode::Char('s')).run(2.0);
    r.app.refresh();
    assert!(r.app.results.step_closed().is_none());
    assert!(
        r.app
            .results
            .metrics()
            .is_some_and(|m| m.settling_time_s.is_some())
    );
}

#[test]
fn a_tui_recordings_sidecar_is_as_complete_as_a_runs_and_its_time_starts_at_0() {
    // Recording starts 1.5 s into the session: the log's t_s counts from 0, the sidecar
    // keeps the offset, and says the port, the profile, the seed, the battery and the
    // gains it started with (each row's kp/ki/kd columns have them tick by tick).
    let mut r = Rig::new();
    r.run(1.5).key(KeyCode::Char('w'));
    let path = r.app.status.recording.clone().expect("recording");
    r.run(0.5)
        .key(KeyCode::Char('s'))
        .run(1.0)
        .key(KeyCode::Char('w'));
    // The log is closed, with its sidecar, on a thread of its own.
    let side_path = nxtscope::datalog::sidecar_path(&path);
    let start = std::time::Instant::now();
    while !side_path.exists() {
        assert!(start.elapsed().as_secs() < 10, "no sidecar");
        r.run(0.02);
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let rows = nxtscope::datalog::read_log(&path).unwrap();
    assert_eq!(rows[0].t_s, 0.0, "the first row at t = 0");
    assert!((rows[1].t_s - 0.02).abs() < 1e-9);
    let side = nxtscope::datalog::read_sidecar(&side_path).unwrap();
    assert_eq!(side.experiment, "tui");
    assert_eq!(side.ports, vec![nxtscope::backend::Port::A]);
    assert_eq!(side.profile.as_deref(), Some("paper000"));
    assert_eq!(side.seed, Some(0));
    let t0 = side.params["session_t0_s"].as_f64().unwrap();
    assert!(
        (t0 - 1.5).abs() < 0.03,
        "recording started at {t0} s of the session"
    );
    assert_eq!(side.params["battery_v"].as_f64(), Some(rows[0].battery_v));
    let g = &side.params["gains_at_start"];
    assert_eq!(
        (g[0].as_f64(), g[1].as_f64(), g[2].as_f64()),
        (rows[0].kp, rows[0].ki, rows[0].kd)
    );
    assert_eq!(g[0].as_f64(), Some(1.0), "the TUI's starting Kp");
    assert_eq!(side.results["samples"].as_u64(), Some(rows.len() as u64));
}

#[test]
fn snapshots_at_80x24_after_the_relay_and_without_colour() {
    // 80×24 with mode 2's procedure finished (the tuning table compact, every rule's
    // gains shown), and the same screens without colour (NO_COLOR), where the set-point
    // is drawn in dots: the shapes are what the snapshots keep.
    let mut r = Rig::new();
    r.run(0.5).key(KeyCode::Char('r')).run(3.0);
    assert!(r.app.results.ku_tu.is_some(), "the relay test converged");
    insta::assert_snapshot!("relay_done_80x24", r.screen(80, 24).backend());
    r.key(KeyCode::Char('s')).run(2.0);
    r.app.theme = Theme::no_color();
    insta::assert_snapshot!(
        "no_color_step_after_relay_80x24",
        r.screen(80, 24).backend()
    );
    insta::assert_snapshot!(
        "no_color_step_after_relay_120x40",
        r.screen(120, 40).backend()
    );
}
