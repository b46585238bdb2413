//! The loop's core (issue 16): by default a real-clock run pins nothing; with
//! `NXTSCOPE_PIN_LOOP=1` it pins its loop to the highest CPU the process may use, where
//! there are two or more, and says so in its JSON.

use std::process::Command;

/// The CPUs this process may run on, from /proc (the child inherits them).
fn allowed_cpus() -> Vec<usize> {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let line = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .expect("Cpus_allowed_list");
    let mut cpus = Vec::new();
    for part in line.trim().split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (usize, usize) = (a.parse().expect("cpu"), b.parse().expect("cpu"));
                cpus.extend(a..=b);
            }
            None => cpus.push(part.parse().expect("cpu")),
        }
    }
    cpus
}

fn pinned_cpu(env_on: bool) -> serde_json::Value {
    let logs = tempfile::tempdir().expect("tempdir");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nxtscope"));
    cmd.args([
        "run",
        "position",
        "--duration",
        "0.3",
        "--realtime",
        "--json",
        "--logs",
    ])
    .arg(logs.path())
    .env_remove(nxtscope::loop_core::PIN_ENV);
    if env_on {
        cmd.env(nxtscope::loop_core::PIN_ENV, "1");
    }
    let out = cmd.output().expect("run nxtscope");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    json["loop"]["pinned_cpu"].clone()
}

#[cfg(target_os = "linux")]
#[test]
fn nxtscope_pin_loop_1_pins_the_loop_to_the_highest_cpu() {
    let cpus = allowed_cpus();
    let expected = if cpus.len() >= 2 {
        serde_json::json!(cpus.iter().max())
    } else {
        serde_json::Value::Null
    };
    assert_eq!(pinned_cpu(true), expected, "allowed CPUs {cpus:?}");
}

#[cfg(target_os = "linux")]
#[test]
fn by_default_nothing_is_pinned() {
    assert_eq!(pinned_cpu(false), serde_json::Value::Null);
}
