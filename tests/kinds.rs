//! Experiment names are one enum (`ExperimentKind`): the sidecars that nxtscope wrote
//! before it (tests/fixtures/sidecars, written by main at f548796 with
//! `nxtscope run <experiment> --duration 2`, zn-search with its own 300 s, and a position
//! run with a spec) still read, and a name that is no experiment's is an error naming it.

mod common;

use std::path::{Path, PathBuf};

use nxtscope::backend::Port;
use nxtscope::datalog::{self, Sample, Sidecar};
use nxtscope::experiment::ExperimentKind;
use nxtscope::figure::FigureKind;
use nxtscope::figure::build::{self, Context, RunOf};
use nxtscope::session::lab::LabMode;
use nxtscope::tui::replay::{Replay, ReplayError};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/sidecars")
        .join(format!("{name}.json"))
}

fn sidecar(name: &str) -> Sidecar {
    datalog::read_sidecar(&fixture(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A few rows of port A, enough for a replay to open.
fn rows() -> Vec<Sample> {
    (0..5)
        .map(|i| common::sample_a(f64::from(i) * 0.02, 0.0, 0.0, 8.28))
        .collect()
}

#[test]
fn every_sidecar_main_wrote_still_reads_as_its_experiment() {
    use ExperimentKind as K;
    for (name, kind, figure, mode) in [
        ("step", K::Step, FigureKind::Trace, LabMode::Identify),
        (
            "speed-reg",
            K::SpeedReg,
            FigureKind::SpeedPwm,
            LabMode::SpeedReg,
        ),
        ("position", K::Position, FigureKind::Step, LabMode::Position),
        (
            "position-spec",
            K::Position,
            FigureKind::Step,
            LabMode::Position,
        ),
        (
            "relay",
            K::Relay,
            FigureKind::Oscillation,
            LabMode::Position,
        ),
        (
            "zn-search",
            K::ZnSearch,
            FigureKind::Oscillation,
            LabMode::Position,
        ),
        (
            "identify",
            K::Identify,
            FigureKind::ModelFit,
            LabMode::Identify,
        ),
        (
            "speed-identify",
            K::SpeedIdentify,
            FigureKind::ModelFit,
            LabMode::Identify,
        ),
        (
            "validate",
            K::Validate,
            FigureKind::ClosedLoop,
            LabMode::Design,
        ),
        (
            "cross-coupled",
            K::CrossCoupled,
            FigureKind::CrossCoupled,
            LabMode::CrossCoupled,
        ),
    ] {
        let side = sidecar(name);
        assert_eq!(
            side.experiment.parse::<ExperimentKind>(),
            Ok(kind),
            "{name}"
        );
        let csv = fixture(name).with_extension("csv");
        let ctx = Context::from_sidecar(Some(&side), &csv).unwrap();
        assert_eq!(ctx.experiment, RunOf::Experiment(kind), "{name}");
        assert_eq!(build::auto_kind(ctx.experiment), figure, "{name}");
        let replay = Replay::new(&csv, rows(), Some(side)).unwrap();
        assert_eq!(replay.experiment(), Some(kind), "{name}");
        assert_eq!(replay.start_mode(), mode, "{name}");
    }
}

#[test]
fn the_results_main_wrote_reach_the_figure() {
    let relay = Context::from_sidecar(Some(&sidecar("relay")), Path::new("relay.csv")).unwrap();
    let ku = relay.ku_pct_per_deg.expect("Ku");
    let tu = relay.tu_s.expect("Tu");
    assert!(ku > 1.0 && tu > 0.1, "Ku {ku}, Tu {tu}");
    assert!(relay.relay_d_a.is_some());
    let zn = Context::from_sidecar(Some(&sidecar("zn-search")), Path::new("zn.csv")).unwrap();
    assert!(zn.ku_pct_per_deg.is_some() && zn.tu_s.is_some());
    assert!(zn.relay_d_a.is_none());
    let spec = Context::from_sidecar(Some(&sidecar("position-spec")), Path::new("p.csv")).unwrap();
    assert_eq!(spec.spec.max_overshoot_pct, Some(5.0));
    assert_eq!(spec.spec.max_settling_time_s, Some(1.0));
    assert_eq!(spec.spec.max_rise_time_s, None);
    let validate = Context::from_sidecar(Some(&sidecar("validate")), Path::new("v.csv")).unwrap();
    assert!(validate.gains.is_some() && validate.model.is_some());
    let cross = Context::from_sidecar(Some(&sidecar("cross-coupled")), Path::new("c.csv")).unwrap();
    assert_eq!(cross.cross.power_pct, 90.0);
}

#[test]
fn a_tui_recording_reads_as_one() {
    let side = Sidecar::new("tui", "sim", 20.0, false);
    let csv = Path::new("logs/20261212T115237Z_tui.csv");
    let ctx = Context::from_sidecar(Some(&side), csv).unwrap();
    assert_eq!(ctx.experiment, RunOf::Experiment(ExperimentKind::Tui));
    let replay = Replay::new(csv, rows(), Some(side)).unwrap();
    assert_eq!(replay.experiment(), Some(ExperimentKind::Tui));
    // What a TUI log holds decides its screen: these rows hold no procedure.
    assert_eq!(replay.start_mode(), LabMode::Position);
}

#[test]
fn an_unknown_experiment_is_an_error_naming_it() {
    let mut side = sidecar("position");
    side.experiment = "frobnicate".to_string();
    let csv = Path::new("logs/x.csv");
    let e = Context::from_sidecar(Some(&side), csv)
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"frobnicate\""), "{e}");
    assert!(e.contains("x.csv"), "{e}");
    let e = Replay::new(csv, rows(), Some(side.clone())).unwrap_err();
    assert!(matches!(e, ReplayError::UnknownExperiment(_)), "{e:?}");
    assert!(e.to_string().contains("\"frobnicate\""), "{e}");

    // Opening the log says so in the replay's notes, and plays the samples without it.
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("x.csv");
    let mut w = datalog::DatalogWriter::create(&csv).unwrap();
    for s in rows() {
        w.write(&s).unwrap();
    }
    w.finish().unwrap();
    datalog::write_sidecar(&datalog::sidecar_path(&csv), &side).unwrap();
    let r = Replay::open(&csv).unwrap();
    assert_eq!(r.experiment(), None);
    assert!(r.sidecar().is_none());
    let themes = nxtscope::tui::theme::ThemeSet::load(None);
    let theme = themes.default_theme().clone();
    let gains = nxtscope::control::pid::PidGains {
        kp: 1.0,
        ki: 0.0,
        kd: 0.02,
    };
    let mut app = nxtscope::tui::app::App::new(Port::A, "replay", 0.02, gains, themes, theme);
    let mut r = r;
    r.attach(&mut app);
    let m = app.message.expect("a status line");
    assert!(m.error, "{}", m.text);
    assert!(m.text.contains("\"frobnicate\""), "{}", m.text);

    // `plot` refuses it, naming it.
    let out = dir.path().join("x.png");
    let got = std::process::Command::new(env!("CARGO_BIN_EXE_nxtscope"))
        .args([
            "plot",
            &csv.display().to_string(),
            "-o",
            &out.display().to_string(),
        ])
        .output()
        .unwrap();
    assert!(!got.status.success());
    let stderr = String::from_utf8_lossy(&got.stderr);
    assert!(stderr.contains("\"frobnicate\""), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn the_results_main_wrote_read_back_as_their_types_and_serialise_to_the_same_json() {
    use nxtscope::experiment::ExperimentResults;
    for name in [
        "step",
        "speed-reg",
        "position",
        "position-spec",
        "relay",
        "zn-search",
        "identify",
        "speed-identify",
        "validate",
        "cross-coupled",
    ] {
        let side = sidecar(name);
        let kind: ExperimentKind = side.experiment.parse().unwrap();
        let typed = ExperimentResults::from_json(kind, &side.results)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        // Every key the type writes is the sidecar's, with the same value.
        let again = serde_json::to_value(&typed).unwrap();
        let obj = again.as_object().expect("an object");
        assert!(!obj.is_empty(), "{name}");
        for (k, v) in obj {
            assert_eq!(Some(v), side.results.get(k), "{name}: {k}");
        }
        let found = typed.ultimate_gain().is_some();
        assert_eq!(found, matches!(name, "relay" | "zn-search"), "{name}");
    }
}
