//! Benchmarks of control::ident (criterion): the identification fits of paper 000's lab 3
//! (position model, ζ = 1 and ζ free) on a 10 s, 50 Hz simulated step log, and paper
//! 001's speed fit on a 1 s, 50 Hz log. Target: ≤ 5 ms median for the position fit.
//! Run with `cargo bench --bench ident`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nxtscope::backend::sim::{MotorProfile, SimBrick, SimConfig};
use nxtscope::backend::{Backend, OutputCommand, Port};
use nxtscope::control::ident::{Zeta, fit_position_step, fit_speed_step};

/// An open-loop step of `pwm` % from rest, sampled at 20 ms for `duration_s`.
fn step_log(profile: MotorProfile, pwm: i32, duration_s: f64) -> (Vec<f64>, Vec<f64>) {
    let mut sim = SimBrick::new(SimConfig {
        profile,
        ..SimConfig::default()
    })
    .expect("valid simulator config");
    sim.set_output(Port::A, &OutputCommand::pwm(pwm))
        .expect("set output");
    let n = (duration_s / 0.02).round() as usize;
    let mut t = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for k in 1..=n {
        let tk = k as f64 * 0.02;
        sim.advance_to(tk).expect("advance");
        t.push(tk);
        y.push(f64::from(sim.read_port(Port::A).expect("read").tacho_deg));
    }
    (t, y)
}

fn bench_ident(c: &mut Criterion) {
    let (t, y) = step_log(MotorProfile::paper000(), 100, 10.0);
    let (ts, ys) = step_log(MotorProfile::paper001(), 90, 1.0);
    let mut g = c.benchmark_group("ident");
    g.bench_function("position_10s_50hz_zeta1", |b| {
        b.iter(|| {
            fit_position_step(black_box(&t), black_box(&y), 100.0, 8.28, Zeta::Fixed1).expect("fit")
        })
    });
    g.bench_function("position_10s_50hz_zeta_free", |b| {
        b.iter(|| {
            fit_position_step(black_box(&t), black_box(&y), 100.0, 8.28, Zeta::Free).expect("fit")
        })
    });
    g.bench_function("speed_1s_50hz", |b| {
        b.iter(|| fit_speed_step(black_box(&ts), black_box(&ys), 90.0).expect("fit"))
    });
    g.finish();
}

criterion_group!(benches, bench_ident);
criterion_main!(benches);
