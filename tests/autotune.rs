//! Lab 2's automatic tuning on the simulated motor (paper000, 20 ms loop): the relay test
//! and the oscillation search find the ultimate gain and period of model (6) under ZOH at
//! 20 ms, Ku = 25.8 V/rad = 5.44 %/deg at 8.28 V and Tu = 2π/32.35 rad/s = 0.194 s.

use nxtscope::backend::Port;
use nxtscope::backend::sim::{SimBrick, SimConfig};
use nxtscope::control::relay::RelayConfig;
use nxtscope::engine::{self, Clock, EngineConfig, MemorySink, SampleSink};
use nxtscope::experiment::{
    CrossCoupledConfig, CrossCoupledExperiment, Experiment, RelayExperiment, ZnSearchConfig,
    ZnSearchExperiment,
};

const KU: f64 = 5.44;
const TU: f64 = 0.194;

fn run(
    exp: &mut dyn Experiment,
    duration_s: f64,
) -> (engine::RunReport, Vec<nxtscope::datalog::Sample>) {
    let mut brick = SimBrick::new(SimConfig::default()).unwrap();
    let config = EngineConfig::new(0.02, duration_s, Clock::Virtual);
    let mut mem = MemorySink::default();
    let report = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut brick, exp, &config, &mut sinks).unwrap()
    };
    (report, mem.0)
}

#[test]
fn relay_test_finds_ku_and_tu_of_model_6_at_20_ms() {
    let mut exp = RelayExperiment::new(Port::A, 0.0, RelayConfig::default()).unwrap();
    let (report, samples) = run(&mut exp, 30.0);
    let res = exp.result().expect("converged").clone();
    eprintln!(
        "relay: {:?} after {} s",
        (res.ku_pct_per_deg, res.tu_s, res.amplitude_deg),
        report.end_s
    );
    assert!(
        (res.ku_pct_per_deg - KU).abs() <= 0.12 * KU,
        "Ku {}",
        res.ku_pct_per_deg
    );
    assert!((res.tu_s - TU).abs() <= 0.10 * TU, "Tu {}", res.tu_s);
    assert!(samples.iter().all(|s| s.pwm_pct.abs() <= 40.0));
    assert!(
        report.results["rules"]
            .as_array()
            .is_some_and(|r| r.len() == 12)
    );
}

#[test]
fn oscillation_search_finds_ku_and_tu_of_model_6_at_20_ms() {
    let mut exp = ZnSearchExperiment::new(Port::A, ZnSearchConfig::default()).unwrap();
    let (report, _) = run(&mut exp, 300.0);
    for l in exp.levels() {
        eprintln!("{l:?}");
    }
    let (ku, tu) = exp.result().expect("found");
    eprintln!("zn: {ku} {tu} after {} s", report.end_s);
    assert!((ku - KU).abs() <= 0.08 * KU, "Ku {ku}");
    assert!((tu - TU).abs() <= 0.08 * TU, "Tu {tu}");
}

#[test]
fn cross_coupling_halves_the_speed_difference() {
    let mut exp = CrossCoupledExperiment::new(CrossCoupledConfig::default()).unwrap();
    let total = exp.total_s();
    let (report, _) = run(&mut exp, total);
    eprintln!("{}", report.results);
    let without = report.results["without"]["e_rms_dps"].as_f64().unwrap();
    let with = report.results["with"]["e_rms_dps"].as_f64().unwrap();
    assert!(with <= 0.5 * without, "{with} vs {without}");
}
