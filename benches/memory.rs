//! The peak memory of long runs in virtual time (issue 11's figure of record): `run
//! position` for 1 h and for 24 h at the paper's 20 ms on the simulator, each measured by
//! the kernel (`wait4`'s peak RSS of the child), with the wall time it took. A run keeps
//! what its analysis needs as it streams, so the two peak alike; the target is under 64 MB.
//! Run with `cargo bench --bench memory` (about a minute).

#[path = "../tests/support/rss.rs"]
mod rss;

use std::process::Command;
use std::time::Instant;

fn main() {
    // `cargo bench` passes `--bench`; a filter argument, if any, is ignored.
    let dir = std::env::temp_dir().join(format!("nxtscope-bench-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut peaks = Vec::new();
    for (label, duration_s) in [("1 h", 3600u32), ("24 h", 86_400)] {
        let out = dir.join(format!("position_{duration_s}.csv"));
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_nxtscope"));
        cmd.args([
            "run",
            "position",
            "--setpoint",
            "500",
            "--json",
            "--duration",
        ])
        .arg(duration_s.to_string())
        .arg("--out")
        .arg(&out);
        let start = Instant::now();
        let (status, kb, _stdout, stderr) = rss::run_measured(&mut cmd);
        let wall_s = start.elapsed().as_secs_f64();
        assert!(status.success(), "{cmd:?}: {stderr}");
        let rows = u64::from(duration_s) * 50 + 1;
        println!(
            "memory/run_position_{label:<4}  peak RSS {:>7.1} MiB  {rows:>8} rows  {wall_s:>6.1} s wall",
            kb as f64 / 1024.0
        );
        peaks.push(kb);
        let _ = std::fs::remove_file(&out);
        let _ = std::fs::remove_file(out.with_extension("json"));
    }
    println!(
        "memory/ratio 24 h / 1 h peak: {:.3} (24× the samples); target: 24 h under 64 MiB",
        peaks[1] as f64 / peaks[0] as f64
    );
    let _ = std::fs::remove_dir(&dir);
}
