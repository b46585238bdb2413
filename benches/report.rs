//! Benchmark of `nxtscope report` (criterion): the report of a full session (every lab
//! run once on the simulator: speed regulation, relay, a position step, identification,
//! validation, paper 001's speed model and cross-coupled runs) built from its folder of
//! logs and written as Markdown with its PNG figures, and as one HTML file with inline
//! SVG. Target: under 1 s each, so that the report after a session is a command, not a
//! wait. Run with `cargo bench --bench report`.

use std::hint::black_box;
use std::path::{Path, PathBuf};

use clap::Parser;
use criterion::{Criterion, criterion_group, criterion_main};
use nxtscope::cli::{self, Cli};
use nxtscope::report::{self, Selection};

fn run(args: &[&str], out: &Path) {
    let mut argv = vec!["nxtscope".to_string(), "run".to_string()];
    argv.extend(args.iter().map(|s| s.to_string()));
    argv.extend([
        "--json".to_string(),
        "--out".to_string(),
        out.display().to_string(),
    ]);
    let mut sink = Vec::new();
    cli::run(Cli::parse_from(&argv), &mut sink).expect("the lab's run");
}

/// A full session's logs in `dir`.
fn session(dir: &Path) {
    let labs: [(&[&str], &str); 7] = [
        (&["speed-reg", "--hold", "3..3.5"], "speedreg.csv"),
        (&["relay"], "relay.csv"),
        (
            &[
                "position", "--kp", "2.995", "--ki", "29.947", "--kd", "0.0749",
            ],
            "pos.csv",
        ),
        (&["identify"], "ident.csv"),
        (
            &["validate", "--kp", "3", "--kd", "0.05", "--max-rise", "0.3"],
            "val.csv",
        ),
        (&["speed-identify", "--profile", "paper001"], "sid.csv"),
        (&["cross-coupled", "--profile", "paper001"], "cc.csv"),
    ];
    for (args, name) in labs {
        run(args, &dir.join(name));
    }
}

fn bench_report(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let logs = dir.path().join("logs");
    std::fs::create_dir(&logs).expect("logs folder");
    session(&logs);
    let sources: Vec<PathBuf> = vec![logs];
    let md = dir.path().join("report.md");
    let html = dir.path().join("report.html");
    let mut g = c.benchmark_group("report");
    g.sample_size(10);
    g.bench_function("full_session_markdown_png", |b| {
        b.iter(|| {
            let r = report::build(black_box(&sources), Selection::Latest).expect("report");
            report::write(&r, &md, true, false).expect("written")
        })
    });
    g.bench_function("full_session_html_svg", |b| {
        b.iter(|| {
            let r = report::build(black_box(&sources), Selection::Latest).expect("report");
            report::write(&r, &html, true, false).expect("written")
        })
    });
    g.finish();
}

criterion_group!(benches, bench_report);
criterion_main!(benches);
