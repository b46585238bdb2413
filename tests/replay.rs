//! `--backend replay:FILE`: real runs written by the CLI (virtual time), replayed into the
//! TUI's app in virtual wall time; the step metrics, the relay and oscillation-search Ku
//! and Tu, lab 3's fit and the cross-coupled E must come out as the run's sidecar has
//! them. And whole-screen snapshots of a replay (ratatui's TestBackend, insta).

mod common;

use std::path::{Path, PathBuf};

use common::{arg, run_err, run_json};
use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use nxtscope::backend::Port;
use nxtscope::session::lab::LabMode;
use nxtscope::tui::app::App;
use nxtscope::tui::replay::{Replay, ReplayCmd};
use nxtscope::tui::theme::ThemeSet;
use nxtscope::tui::{START_GAINS, view};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

/// A run of `nxtscope run ARGS… --out DIR/NAME`, with its log's path and sidecar results.
struct Run {
    _dir: tempfile::TempDir,
    csv: PathBuf,
    results: serde_json::Value,
}

fn run(name: &str, args: &[&str]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let out = arg(dir.path(), name);
    let mut argv = vec!["run"];
    argv.extend_from_slice(args);
    argv.extend_from_slice(&["--out", &out]);
    run_json(&argv);
    let csv = PathBuf::from(&out);
    let side = nxtscope::datalog::read_sidecar(&nxtscope::datalog::sidecar_path(&csv)).unwrap();
    Run {
        _dir: dir,
        csv,
        results: side.results,
    }
}

/// The frame rate of the virtual wall clock.
const FPS: f64 = 32.0;

/// A log replayed into an app, the way `nxtscope --backend replay:FILE` does.
struct Played {
    app: App,
    replay: Replay,
}

impl Played {
    fn open(csv: &Path, port: Port) -> Played {
        let mut replay = Replay::open(csv).unwrap();
        let port = replay.choose_port(port);
        let period_s = replay.period_s().expect("the log's period");
        let themes = ThemeSet::load(None);
        let theme = themes.default_theme().clone();
        let mut app = App::new(port, "replay", period_s, START_GAINS, themes, theme);
        replay.attach(&mut app);
        Played { app, replay }
    }

    fn key(&mut self, code: KeyCode) -> &mut Played {
        let actions = self.app.on_key(KeyEvent::new(code, KeyModifiers::NONE));
        self.replay.apply(&mut self.app, actions);
        self
    }

    /// Let `seconds` of wall time pass, in frames of 1/32 s (exact in binary, so that
    /// positions add up exactly); at least one frame, which shows a seek.
    fn wall(&mut self, seconds: f64) -> &mut Played {
        let frames = (seconds * FPS).round() as usize;
        if frames == 0 {
            self.replay.step(&mut self.app, 0.0);
        }
        for _ in 0..frames {
            self.replay.step(&mut self.app, 1.0 / FPS);
        }
        self.app.refresh();
        self
    }

    /// Play to the end at ×8.
    fn play_to_the_end(&mut self) -> &mut Played {
        for _ in 0..3 {
            self.key(KeyCode::Char('>'));
        }
        let mut frames = 0;
        while !self.replay.player().at_end() {
            self.replay.step(&mut self.app, 1.0 / FPS);
            frames += 1;
            assert!(frames < 100_000, "the replay never ended");
        }
        self.app.refresh();
        self
    }

    fn screen(&mut self, w: u16, h: u16) -> Terminal<TestBackend> {
        self.app.refresh();
        let mut term = Terminal::new(TestBackend::new(w, h)).unwrap();
        term.draw(|f| view::draw(&self.app, f)).unwrap();
        term
    }
}

/// `a` equals `b` to the last few bits: a fit or a search re-run on the log reads back
/// the same numbers but may sum them in another order (a mean battery voltage, say).
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs()
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

#[test]
fn a_replayed_position_run_has_the_sidecars_step_metrics() {
    let r = run(
        "x.csv",
        &["position", "--kp", "1", "--ki", "0.2", "--kd", "0.02"],
    );
    let mut p = Played::open(&r.csv, Port::A);
    assert_eq!(p.app.mode, LabMode::Position);
    p.play_to_the_end();
    let m = p.app.results.metrics().expect("the step's metrics");
    let want = &r.results["step"];
    assert_eq!(m.overshoot_pct, num(&want["overshoot_pct"]));
    assert_eq!(m.rise_time_s, Some(num(&want["rise_time_s"])));
    assert_eq!(m.settling_time_s, Some(num(&want["settling_time_s"])));
    assert_eq!(m.peak_deg, num(&want["peak_deg"]));
    assert_eq!(m.peak_time_s, num(&want["peak_time_s"]));
    assert_eq!(
        m.steady_state_error_deg,
        num(&want["steady_state_error_deg"])
    );
    // Independently, from the CSV the run wrote, by the definitions (python-control's
    // step_info, control.md) done the plain way: the step's row gives t0, the angle then
    // and the set-point; rise = first time at ≥ 90 % of the step − first at ≥ 10 %;
    // settling = the sample after the last one outside ±2 % of the step; overshoot =
    // 100·(max − set-point)/step. The encoder's whole degrees make these exact.
    let rows = nxtscope::datalog::read_log(&r.csv).unwrap();
    let k0 = rows.iter().position(|s| s.event == "step").unwrap();
    let (t0, y0) = (rows[k0].t_s, rows[k0].angle_deg);
    let sp = rows[k0].setpoint_deg.unwrap();
    let after = &rows[k0..];
    let first_at = |frac: f64| {
        let s = after
            .iter()
            .find(|s| s.angle_deg - y0 >= frac * (sp - y0))
            .unwrap();
        s.t_s - t0
    };
    let rise = first_at(0.9) - first_at(0.1);
    let last_out = after
        .iter()
        .rposition(|s| ((s.angle_deg - y0) / (sp - y0) - 1.0).abs() >= 0.02)
        .unwrap();
    let settling = after[last_out + 1].t_s - t0;
    let max = after.iter().map(|s| s.angle_deg).fold(f64::MIN, f64::max);
    let overshoot = (100.0 * (max - sp) / (sp - y0)).max(0.0);
    assert!((m.overshoot_pct - overshoot).abs() < 1e-9, "{overshoot}");
    assert!((m.rise_time_s.unwrap() - rise).abs() < 1e-9, "{rise}");
    assert!(
        (m.settling_time_s.unwrap() - settling).abs() < 1e-9,
        "{settling}"
    );
    assert_eq!(m.peak_deg, max);
    // Kp 1, Ki 0.2, Kd 0.02: 0.40 % overshoot (a peak of 502°), rise 0.46 s, settling
    // 0.66 s. Our own output, pinned to catch change (the checks above are the
    // independent ones).
    assert!((m.overshoot_pct - 0.4).abs() < 1e-9);
    assert!((rise - 0.46).abs() < 1e-9 && (settling - 0.66).abs() < 1e-9);
    assert!(p.app.panel.spec().passes(&m));
    // The gains panel shows the gains the run had.
    assert_eq!(
        (
            p.app.panel.gains.kp,
            p.app.panel.gains.ki,
            p.app.panel.gains.kd
        ),
        (1.0, 0.2, 0.02)
    );
    // The end pauses there; nothing more comes.
    let s = p.app.replay.clone().unwrap();
    assert!(s.paused && s.at_end);
    assert_eq!((s.position_s, s.length_s, s.speed), (10.0, 10.0, 8.0));
    let n = p.app.scope.traces().angle.len();
    p.wall(5.0);
    assert_eq!(p.app.scope.traces().angle.len(), n);
    assert_eq!(n, 501);
    // p's figure of the replayed screen: the step as `plot` draws it from the log,
    // named after the log and saying where it was recorded.
    let figs = nxtscope::tui::figure::screen_figures(&p.app).unwrap();
    assert!(
        figs[0].subtitle.contains("replay of x.csv")
            && figs[0].subtitle.contains("sim (paper000), replayed"),
        "{}",
        figs[0].subtitle
    );
    let logs = tempfile::tempdir().unwrap();
    let files = nxtscope::tui::figure::write_screen_figures(&p.app, logs.path()).unwrap();
    assert_eq!(files, vec![logs.path().join("x_step.png")]);
}

#[test]
fn a_seek_back_shows_what_the_run_showed_then() {
    let r = run("x.csv", &["position", "--kp", "1", "--kd", "0.02"]);
    // Straight to 3 s at ×1.
    let mut straight = Played::open(&r.csv, Port::A);
    straight.wall(3.0);
    // To the end at ×8, then back 5 s and 2 s more (×8: 0.25 s of wall).
    let mut seeking = Played::open(&r.csv, Port::A);
    seeking
        .play_to_the_end()
        .key(KeyCode::Char('['))
        .key(KeyCode::Char('['));
    seeking.wall(0.0);
    assert_eq!(seeking.app.scope.now_s(), 0.0, "10 s − 2 × 5 s: the start");
    seeking.key(KeyCode::Char('k')).wall(0.375);
    assert!(
        (seeking.app.scope.now_s() - 3.0).abs() < 1e-9,
        "{}",
        seeking.app.scope.now_s()
    );
    assert_eq!(
        seeking.app.scope.traces().angle.as_slice(),
        straight.app.scope.traces().angle.as_slice()
    );
    assert_eq!(
        seeking.app.scope.traces().pwm.as_slice(),
        straight.app.scope.traces().pwm.as_slice()
    );
    assert_eq!(seeking.app.scope.steps_s(), straight.app.scope.steps_s());
    assert_eq!(
        seeking.app.results.metrics(),
        straight.app.results.metrics()
    );
    assert!(seeking.app.results.metrics().is_some());
}

#[test]
fn a_replayed_relay_test_gives_the_runs_ku_and_tu() {
    let r = run("relay.csv", &["relay"]);
    let mut p = Played::open(&r.csv, Port::A);
    assert_eq!(p.app.mode, LabMode::Position);
    assert!(p.app.results.ku_tu.is_none());
    p.play_to_the_end();
    let (ku, tu, how) = p
        .app
        .results
        .ku_tu
        .expect("Ku and Tu at the end of the log");
    assert_eq!(how, "relay");
    assert_eq!(ku, num(&r.results["ku_pct_per_deg"]));
    assert_eq!(tu, num(&r.results["tu_s"]));
    assert!(!p.app.results.rules().is_empty());
    // Seeking back forgets them until the end comes again; r works them out on demand.
    p.key(KeyCode::Home).wall(0.0);
    assert!(p.app.results.ku_tu.is_none());
    p.key(KeyCode::End).wall(0.0);
    assert!(p.app.results.ku_tu.is_some());
    p.key(KeyCode::Home).wall(0.0);
    p.key(KeyCode::Char('r'));
    assert!(
        p.app.message.as_ref().is_some_and(|m| m.error),
        "{:?}",
        p.app.message
    );
}

#[test]
fn a_replayed_oscillation_search_gives_the_runs_ku_and_tu() {
    let r = run("zn.csv", &["zn-search"]);
    let mut p = Played::open(&r.csv, Port::A);
    p.play_to_the_end();
    let (ku, tu, how) = p
        .app
        .results
        .ku_tu
        .expect("Ku and Tu at the end of the log");
    assert_eq!(how, "Z-N search");
    assert!(close(ku, num(&r.results["ku_pct_per_deg"])), "{ku}");
    assert!(close(tu, num(&r.results["tu_s"])), "{tu}");
}

#[test]
fn a_replayed_identification_step_is_fitted_as_the_run_was() {
    let r = run("id.csv", &["identify"]);
    let mut p = Played::open(&r.csv, Port::A);
    assert_eq!(p.app.mode, LabMode::Identify);
    p.wall(2.0);
    assert!(p.app.results.fit().is_none(), "the fit comes at the end");
    p.play_to_the_end();
    let fit = p.app.results.fit().expect("the fit");
    let want = &r.results["model"];
    let m = &fit.model;
    assert!(close(m.k_rad_per_s_per_v, num(&want["k_rad_per_s_per_v"])));
    assert!(close(m.wn_rad_per_s, num(&want["wn_rad_per_s"])));
    assert!(close(m.rmse_deg, num(&want["rmse_deg"])));
    assert_eq!(m.zeta, 1.0);
    insta::assert_snapshot!("identify_end_120x40", p.screen(120, 40).backend());
}

#[test]
fn a_replayed_speed_identification_gives_paper_001s_model() {
    let r = run("si.csv", &["speed-identify", "--profile", "paper001"]);
    let mut p = Played::open(&r.csv, Port::A);
    assert_eq!(p.app.mode, LabMode::Identify);
    p.play_to_the_end();
    let text = p.app.message.clone().unwrap().text;
    let k = num(&r.results["model"]["k_rpm_per_pct"]);
    let tau = num(&r.results["model"]["tau_s"]);
    assert!(
        text.contains(&format!("K {k:.3} rpm/%, τ {tau:.3} s (least squares)")),
        "{text}"
    );
}

#[test]
fn a_replayed_cross_coupled_run_shows_port_b_and_the_runs_e() {
    let r = run("cc.csv", &["cross-coupled"]);
    let mut p = Played::open(&r.csv, Port::A);
    assert_eq!(p.app.port, Port::B, "the log has no port A");
    let text = p.app.message.clone().unwrap().text;
    assert!(
        text.starts_with("the log has no rows for port A: showing port B (it has B, C)"),
        "{text}"
    );
    assert_eq!(p.app.mode, LabMode::CrossCoupled);
    p.play_to_the_end();
    let c = p.app.results.cross().expect("E of both runs");
    assert_eq!(c.without.e_rms_dps, num(&r.results["without"]["e_rms_dps"]));
    assert_eq!(c.with.e_rms_dps, num(&r.results["with"]["e_rms_dps"]));
    assert_eq!(
        c.with.final_diff_deg,
        num(&r.results["with"]["final_diff_deg"])
    );
    insta::assert_snapshot!("cross_coupled_end_80x24", p.screen(80, 24).backend());
    // --port C follows C.
    let p = Played::open(&r.csv, Port::C);
    assert_eq!(p.app.port, Port::C);
}

#[test]
fn each_experiment_opens_on_its_lab_screen() {
    let sr = run("sr.csv", &["speed-reg", "--speed", "40"]);
    let mut p = Played::open(&sr.csv, Port::A);
    assert_eq!(p.app.mode, LabMode::SpeedReg);
    p.wall(0.5);
    assert_eq!(p.app.speed_pct, 40, "the set-point the run had");
    let val = run(
        "val.csv",
        &["validate", "--kp", "1.0801", "--kd", "0.08514"],
    );
    let mut p = Played::open(&val.csv, Port::A);
    assert_eq!(p.app.mode, LabMode::Design);
    p.play_to_the_end();
    let m = p.app.results.metrics().expect("the measured step");
    assert_eq!(
        m.settling_time_s,
        Some(num(&val.results["measured"]["settling_time_s"]))
    );
    assert_eq!(p.app.panel.gains.kp, 1.0801);
    assert!(!p.app.results.predicted().is_empty(), "mode 4's prediction");
}

#[test]
fn the_scope_during_a_replay() {
    let r = run(
        "x.csv",
        &["position", "--kp", "1", "--ki", "0.2", "--kd", "0.02"],
    );
    let mut p = Played::open(&r.csv, Port::A);
    p.key(KeyCode::Char('>')).wall(1.5);
    p.key(KeyCode::Char('k')).wall(1.0);
    let s = p.app.replay.clone().unwrap();
    assert!(s.paused && !s.at_end);
    assert!((s.position_s - 3.0).abs() < 1e-9, "{}", s.position_s);
    insta::assert_snapshot!("position_paused_120x40", p.screen(120, 40).backend());
    insta::assert_snapshot!("position_paused_80x24", p.screen(80, 24).backend());
    // Recording is refused; the help lists the replay's keys.
    p.key(KeyCode::Char('w'));
    assert_eq!(
        p.app.message.clone().unwrap().text,
        "replay: x.csv is already a recording; nothing is written"
    );
    p.key(KeyCode::Char('?'));
    insta::assert_snapshot!("help_120x40", p.screen(120, 40).backend());
    // Space freezes the display; a seek shows its time.
    p.key(KeyCode::Char('?')).key(KeyCode::Char(' '));
    assert!(p.app.scope.frozen_at_s().is_some());
    p.replay.command(&mut p.app, ReplayCmd::SeekBy(5.0));
    assert!(p.app.scope.frozen_at_s().is_none());
}

#[test]
fn a_run_cannot_drive_a_recording_and_a_bad_log_is_named() {
    let e = run_err(&["run", "position", "--backend", "replay:logs/x.csv"]);
    assert_eq!(
        e,
        "replay:logs/x.csv plays a saved run in the scope (nxtscope --backend \
         replay:logs/x.csv); a run needs a brick: sim, usb or serial:PATH"
    );
    // The TUI reads the log before it touches the terminal: a bad one is an error.
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    let header = nxtscope::datalog::COLUMNS.join(",");
    std::fs::write(&bad, format!("{header}\n0,A,,,zero,0,0,0,8.28,,,,0,\n")).unwrap();
    let e = run_err(&["--backend", &format!("replay:{}", bad.display())]);
    assert!(
        e.contains("bad.csv: line 2, column 'angle_deg': 'zero' is not a finite number"),
        "{e}"
    );
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, format!("{header}\n")).unwrap();
    let e = run_err(&["--backend", &format!("replay:{}", empty.display())]);
    assert!(
        e.ends_with("empty.csv: the log has no rows to replay"),
        "{e}"
    );
}

/// Run `nxtscope --backend replay:FILE` in a pseudo-terminal, play 1 s, then end it one
/// way: `keys`, a signal, or (with `panic_after_s`) a panic on purpose. Returns the exit
/// status and everything written to the terminal.
fn replay_in_a_terminal(
    csv: &Path,
    keys: &[u8],
    signal: Option<nix::sys::signal::Signal>,
    panic_after_s: Option<f64>,
) -> (std::process::ExitStatus, String) {
    let args = ["--backend".to_string(), format!("replay:{}", csv.display())];
    let mut tui = common::TuiInPty::start(&args, panic_after_s);
    std::thread::sleep(std::time::Duration::from_millis(1000));
    tui.keys(keys);
    if let Some(sig) = signal {
        tui.signal(sig);
    }
    tui.finish()
}

#[test]
fn every_way_out_of_a_replay_restores_the_terminal() {
    use nix::sys::signal::Signal;
    let r = run("x.csv", &["position", "--kp", "1", "--kd", "0.02"]);
    let before = std::fs::read_dir(r.csv.parent().unwrap()).unwrap().count();
    /// How: keys, a signal, a panic after so many seconds.
    type Way<'a> = (&'a str, &'a [u8], Option<Signal>, Option<f64>);
    let ways: [Way; 5] = [
        ("q", b"q", None, None),
        // In raw mode Ctrl-C arrives as the byte 0x03, a key event.
        ("Ctrl-C", &[0x03], None, None),
        ("SIGTERM", b"", Some(Signal::SIGTERM), None),
        ("SIGHUP", b"", Some(Signal::SIGHUP), None),
        ("panic", b"", None, Some(1.5)),
    ];
    for (how, keys, signal, panic_after_s) in ways {
        let (status, text) = replay_in_a_terminal(&r.csv, keys, signal, panic_after_s);
        assert!(text.contains("REPLAY A"), "{how}: the replay drew");
        assert!(text.contains("x.csv"), "{how}: the header names the file");
        assert!(text.contains("\x1b[?1049l"), "{how}: terminal restored");
        if panic_after_s.is_some() {
            assert_eq!(status.code(), Some(101), "{how}: a panic exits 101");
            assert!(text.contains("a panic on purpose"), "{how}");
        } else if let Some(sig) = signal {
            // Ended by a signal: the conventional 128 + its number, and said.
            assert_eq!(status.code(), Some(128 + sig as i32), "{how}: {status}");
            assert!(text.contains(&format!("ended by {sig}")), "{how}");
        } else {
            assert!(status.success(), "{how}: {status}");
        }
    }
    // Nothing was written next to the log.
    let after = std::fs::read_dir(r.csv.parent().unwrap()).unwrap().count();
    assert_eq!(after, before);
}

/// Record `procedure` (a key, after `mode`) in a TUI session on the simulator in virtual
/// time, with `w` around it; returns the live app and the log it wrote.
fn recorded_in_the_tui(
    mode: char,
    procedure: char,
    seconds: f64,
) -> (App, PathBuf, tempfile::TempDir) {
    use nxtscope::session::Session;
    let common::TuiRig {
        mut app,
        mut session,
        _logs: logs,
    } = common::TuiRig::new();
    let key = |app: &mut App, session: &Session, c: char| {
        let actions = app.on_key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE));
        nxtscope::tui::apply(app, session, actions);
    };
    let run = |app: &mut App, session: &mut Session, seconds: f64| {
        let mut left = seconds;
        while left > 1e-9 {
            session.advance(left.min(0.1)).unwrap();
            nxtscope::tui::pump(app, session);
            left -= 0.1;
        }
    };
    key(&mut app, &session, mode);
    run(&mut app, &mut session, 0.5);
    key(&mut app, &session, 'w');
    let path = app.status.recording.clone().expect("recording");
    run(&mut app, &mut session, 0.3);
    key(&mut app, &session, procedure);
    run(&mut app, &mut session, seconds);
    key(&mut app, &session, 'w');
    // Closing happens on a thread of its own: wait for its word.
    for _ in 0..200 {
        run(&mut app, &mut session, 0.02);
        if app
            .message
            .as_ref()
            .is_some_and(|m| m.text.starts_with("saved"))
        {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let _ = session.shutdown();
    (app, path, logs)
}

#[test]
fn procedures_recorded_in_the_tui_replay_to_what_the_tui_showed() {
    // The relay test: the log's sidecar says "tui"; the relay event tells the replay.
    let (live, csv, _logs) = recorded_in_the_tui('2', 'r', 3.0);
    let (ku, tu, _) = live.results.ku_tu.expect("the live relay test converged");
    let mut p = Played::open(&csv, Port::A);
    assert_eq!(p.app.mode, LabMode::Position);
    p.play_to_the_end();
    let (rku, rtu, how) = p.app.results.ku_tu.expect("Ku and Tu from the recording");
    assert_eq!(how, "relay");
    assert!(close(rku, ku) && close(rtu, tu), "{rku} {rtu} vs {ku} {tu}");

    // The oscillation search: its first row is marked, the search re-runs from there.
    let (live, csv, _logs) = recorded_in_the_tui('2', 'z', 40.0);
    let (ku, tu, _) = live.results.ku_tu.expect("the live search found Ku");
    let mut p = Played::open(&csv, Port::A);
    p.play_to_the_end();
    let (rku, rtu, how) = p.app.results.ku_tu.expect("Ku and Tu from the recording");
    assert_eq!(how, "Z-N search");
    assert!(close(rku, ku) && close(rtu, tu), "{rku} {rtu} vs {ku} {tu}");

    // Lab 3's step: the fit of the recording is `nxtscope identify FILE`'s, and the live
    // one but for its last sample (the live fit has the angle at 10 s, which the log
    // records with the PWM already off, so the log's step ends a sample earlier).
    let (live, csv, _logs) = recorded_in_the_tui('3', 's', 10.5);
    let k = live
        .results
        .fit()
        .expect("the live fit")
        .model
        .k_rad_per_s_per_v;
    let offline = run_json(&["identify", &csv.display().to_string()]);
    let mut p = Played::open(&csv, Port::A);
    assert_eq!(p.app.mode, LabMode::Identify);
    p.play_to_the_end();
    let fit = p.app.results.fit().expect("the fit of the recording");
    let rk = fit.model.k_rad_per_s_per_v;
    assert!(
        close(rk, num(&offline["model"]["k_rad_per_s_per_v"])),
        "{rk}"
    );
    assert!((rk - k).abs() <= 1e-6 * k, "{rk} vs {k}");

    // Paper 001's two runs on B and C.
    let (live, csv, _logs) = recorded_in_the_tui('5', 's', 4.5);
    let e = live.results.cross().expect("the live comparison");
    let mut p = Played::open(&csv, Port::A);
    assert_eq!(p.app.mode, LabMode::CrossCoupled);
    p.play_to_the_end();
    let c = p.app.results.cross().expect("E of the recording");
    assert!(close(c.without.e_rms_dps, e.without.e_rms_dps));
    assert!(close(c.with.e_rms_dps, e.with.e_rms_dps));
}
