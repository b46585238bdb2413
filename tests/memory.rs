//! Memory flat in the length of a run (issue 11): a run keeps what its analysis needs
//! as it streams (step metrics, loop timing, the cross-coupled E's sums), never every
//! sample. Measured by the kernel on the binary itself (`wait4`'s peak RSS).
//!
//! The figure of record, a 24 h virtual run at the paper's 20 ms, takes about 45 s in a
//! release build (the simulator steps its physics every 1 ms, whatever the period) and
//! is `cargo bench --bench memory`. Here, in the debug build, half an hour against five
//! minutes at 20 ms: a run that kept its samples (about 140 bytes each, as the code once
//! did) would grow by 10 MB between the two.

#[path = "support/rss.rs"]
mod rss;

use std::process::Command;

fn peak_kb(experiment: &[&str], duration_s: u32, dir: &std::path::Path) -> u64 {
    let out = dir.join(format!("{}_{duration_s}.csv", experiment[0]));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nxtscope"));
    cmd.arg("run")
        .args(experiment)
        .args(["--json", "--duration"])
        .arg(duration_s.to_string())
        .arg("--out")
        .arg(&out);
    let (status, kb, stdout, stderr) = rss::run_measured(&mut cmd);
    assert!(status.success(), "{cmd:?}: {stderr}");
    let v: serde_json::Value =
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    // Every tick was run and written, from t = 0 to the end: the run is as long as asked.
    assert_eq!(v["samples"], u64::from(duration_s * 50 + 1), "{stdout}");
    kb
}

#[test]
fn a_long_run_peaks_where_a_short_one_does() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let short = peak_kb(&["position", "--setpoint", "500"], 300, dir.path());
    let long = peak_kb(&["position", "--setpoint", "500"], 1800, dir.path());
    eprintln!("peak RSS: 5 min {short} KiB, 30 min {long} KiB (20 ms period)");
    assert!(long < 64 * 1024, "a 30 min run peaked at {long} KiB");
    // 75 000 more samples, at most 2 MiB more (allocator noise): flat.
    assert!(
        long < short + 2048,
        "a 30 min run peaked at {long} KiB, a 5 min one at {short} KiB"
    );
}
