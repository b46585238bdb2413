//! Benchmarks of the figures (criterion): a lab 2 step figure of a 10 s, 50 Hz position
//! run (two panels, five lines, the spec drawn) rendered to a 1600×1000 RGB buffer and to
//! SVG, and the Bode figure of model (6) with a PID (two panels, 400 frequencies, the
//! margins computed). Target: ≤ 100 ms median for the PNG raster, so that `p` in the TUI
//! and `--figure` on a run cost nothing a user notices. Run with
//! `cargo bench --bench figure`.

use std::hint::black_box;

use clap::Parser;
use criterion::{Criterion, criterion_group, criterion_main};
use nxtscope::backend::Port;
use nxtscope::cli::{self, Cli};
use nxtscope::control::pid::PidGains;
use nxtscope::datalog;
use nxtscope::figure::build::{self, Context};
use nxtscope::figure::{DEFAULT_SIZE_PX, FigureKind, render_rgb, render_svg};

fn bench_figure(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let csv = dir.path().join("pos.csv");
    let argv = [
        "nxtscope",
        "run",
        "position",
        "--kp",
        "1",
        "--ki",
        "0.2",
        "--kd",
        "0.02",
        "--max-overshoot",
        "5",
        "--max-settling",
        "1",
        "--json",
        "--out",
    ];
    let mut argv: Vec<String> = argv.iter().map(|s| s.to_string()).collect();
    argv.push(csv.display().to_string());
    let mut out = Vec::new();
    cli::run(Cli::parse_from(&argv), &mut out).expect("position run");
    let samples = datalog::read_log(&csv).expect("log");
    let sidecar = datalog::read_sidecar(&datalog::sidecar_path(&csv)).expect("sidecar");
    let ctx = Context::from_sidecar(Some(&sidecar), &csv).expect("context");
    let step = build::figure(FigureKind::Step, &samples, Port::A, &ctx).expect("figure");
    let mut bode_ctx = Context::bare("model");
    bode_ctx.gains = Some(PidGains {
        kp: 1.0,
        ki: 0.2,
        kd: 0.02,
    });

    let mut g = c.benchmark_group("figure");
    g.sample_size(20);
    g.bench_function("step_png_1600x1000", |b| {
        b.iter(|| render_rgb(black_box(&step), DEFAULT_SIZE_PX).expect("render"))
    });
    g.bench_function("step_svg_1600x1000", |b| {
        b.iter(|| render_svg(black_box(&step), DEFAULT_SIZE_PX).expect("render"))
    });
    g.bench_function("bode_build_and_png", |b| {
        b.iter(|| {
            let f = build::bode(black_box(&bode_ctx)).expect("bode");
            render_rgb(&f, DEFAULT_SIZE_PX).expect("render")
        })
    });
    g.finish();
}

criterion_group!(benches, bench_figure);
criterion_main!(benches);
