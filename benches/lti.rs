//! Benchmarks of control::lti and control::design (criterion). Run with
//! `cargo bench --bench lti`.
//!
//! - `lti/c2d_margins_third_order`: paper 000's model (6), 3920/(s(s² + 90 s + 2025)),
//!   discretised by ZOH at 20 ms, then the gain and phase margins of that discrete loop.
//!   Target: ≤ 100 µs median.
//! - `design/design_pid_lab4`: the lab 4 design (rise ≤ 0.2 s, overshoot ≤ 1 %) on the same
//!   discrete model, for information.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nxtscope::control::design::{DesignTarget, design_pid};
use nxtscope::control::lti::{Tf, margins};

fn model6() -> Tf {
    Tf::new([3920.0], [1.0, 90.0, 2025.0, 0.0]).expect("valid model (6)")
}

fn bench_lti(c: &mut Criterion) {
    let g = model6();
    let mut group = c.benchmark_group("lti");
    group.bench_function("c2d_margins_third_order", |b| {
        b.iter(|| {
            let gd = black_box(&g).c2d_zoh(black_box(0.02)).expect("c2d");
            margins(&gd).expect("margins")
        })
    });
    group.finish();

    let gd = g.c2d_zoh(0.02).expect("c2d");
    let target = DesignTarget {
        max_rise_time_s: 0.2,
        max_overshoot_pct: 1.0,
        max_settling_time_s: None,
    };
    let mut group = c.benchmark_group("design");
    group.sample_size(10);
    group.bench_function("design_pid_lab4", |b| {
        b.iter(|| design_pid(black_box(&gd), black_box(&target)).expect("design"))
    });
    group.finish();
}

criterion_group!(benches, bench_lti);
criterion_main!(benches);
