//! Engine benchmarks (criterion): a 10 s lab 2 position run in virtual time, with the
//! datalog formatted to CSV (written to `io::sink`). Target: ≤ 20 ms median, i.e. at least
//! 500× faster than real time. Run with `cargo bench --bench engine`.

use criterion::{Criterion, criterion_group, criterion_main};
use nxtscope::backend::Port;
use nxtscope::backend::sim::{SimBrick, SimConfig};
use nxtscope::control::pid::{PidConfig, PidGains};
use nxtscope::datalog::DatalogWriter;
use nxtscope::engine::{self, Clock, EngineConfig, SampleSink};
use nxtscope::experiment::PositionExperiment;

fn position_run(noise_and_friction: bool) -> u64 {
    let mut brick = SimBrick::new(SimConfig {
        friction: noise_and_friction,
        noise_deg: if noise_and_friction { 0.5 } else { 0.0 },
        seed: 1,
        ..SimConfig::default()
    })
    .expect("valid simulator config");
    let gains = PidGains {
        kp: 1.0,
        ki: 0.2,
        kd: 0.02,
    };
    let mut exp =
        PositionExperiment::new(Port::A, 500.0, PidConfig::new(gains)).expect("valid experiment");
    let mut writer = DatalogWriter::new(std::io::sink(), "bench.csv").expect("header");
    let config = EngineConfig::new(0.020, 10.0, Clock::Virtual);
    let report = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut writer];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).expect("run")
    };
    report.samples
}

fn bench_engine(c: &mut Criterion) {
    let mut g = c.benchmark_group("engine");
    g.bench_function("position_10s_virtual_csv", |b| {
        b.iter(|| position_run(false))
    });
    g.bench_function("position_10s_virtual_csv_noise_friction", |b| {
        b.iter(|| position_run(true))
    });
    g.finish();
}

criterion_group!(benches, bench_engine);
criterion_main!(benches);
