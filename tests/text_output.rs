//! The human-readable output of every command (no `--json`), snapshot-tested with insta.
//! A snapshot is our own output, pinned to catch change; beside each, the numbers that
//! matter are checked against an independent source (paper 000, control.md's closed
//! forms and python-control's values, or the CSV the run wrote). Inputs are
//! deterministic: the simulator, seed 0, virtual time. The temporary folder's path is
//! written `[DIR]`, a pseudo-terminal's `[PTY]`; nothing prints a date or a version.
//! Last, the README's example output is checked line by line against what the program
//! prints.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use clap::Parser;
use common::{K_DPS_PER_V, rows, run_text, words};
use nxtscope::cli::{self, Cli};

/// `run_text` with the folder's path written `[DIR]`.
fn text_in(dir: &tempfile::TempDir, args: &[&str]) -> String {
    redact(dir, &run_text(args))
}

fn redact(dir: &tempfile::TempDir, s: &str) -> String {
    s.replace(&dir.path().display().to_string(), "[DIR]")
}

/// `nxtscope run CMD ARGS --out [DIR]/CMD.csv`, readable.
fn run_cmd(dir: &tempfile::TempDir, cmd: &str, args: &[&str]) -> String {
    let out = common::out_in(dir, &format!("{cmd}.csv"));
    let mut a = vec!["run", cmd];
    a.extend_from_slice(args);
    a.extend_from_slice(&["--out", &out]);
    text_in(dir, &a)
}

/// The number after `label` in `text` (up to the next space or comma).
fn number_after(text: &str, label: &str) -> f64 {
    let i = text
        .find(label)
        .unwrap_or_else(|| panic!("{label:?} in {text}"));
    text[i + label.len()..]
        .trim_start()
        .split([' ', ',', ';', '\n'])
        .next()
        .unwrap()
        .parse()
        .unwrap_or_else(|e| panic!("after {label:?}: {e} in {text}"))
}

// ---------------------------------------------------------------- run summaries

#[test]
fn run_step_summary() {
    let dir = tempfile::tempdir().unwrap();
    let t = run_cmd(&dir, "step", &["--power", "100"]);
    insta::assert_snapshot!("run_step", t);
    // Paper 000 §IV: θ(2 s) = 31.3 rad; the model's steady speed K·V = 918 deg/s
    // (the last tick's, whole degrees per 20 ms: ±50).
    assert!((number_after(&t, "deg =") - 31.3).abs() < 0.05, "{t}");
    assert!((number_after(&t, "deg, speed") - K_DPS_PER_V * 8.28).abs() <= 50.0);
}

#[test]
fn run_speed_reg_summary() {
    let dir = tempfile::tempdir().unwrap();
    let t = run_cmd(&dir, "speed-reg", &["--speed", "50", "--hold", "3..3.5"]);
    insta::assert_snapshot!("run_speed_reg", t);
    // Speed 50: 50 counts per 101 ms = 495.0 deg/s (README, Conventions).
    assert_eq!(number_after(&t, "set-point"), 495.0);
    let r = rows(dir.path().join("speed-reg.csv").as_ref());
    let free: Vec<f64> = r
        .iter()
        .filter(|s| s.t_s >= 1.0 && !s.hold)
        .map(|s| s.speed_dps)
        .collect();
    let mean = free.iter().sum::<f64>() / free.len() as f64;
    assert!((number_after(&t, "mean speed") - mean).abs() <= 0.05, "{t}");
}

#[test]
fn run_position_summary_with_the_spec_block() {
    let dir = tempfile::tempdir().unwrap();
    let pass = run_cmd(
        &dir,
        "position",
        &words("--kp 1 --kd 0.02 --max-overshoot 5 --max-settling 1"),
    );
    insta::assert_snapshot!("run_position_pass", pass);
    // The CSV's step: settled (within 2 % of 500°) from 0.66 s, never above 500°.
    let r = rows(dir.path().join("position.csv").as_ref());
    let out = r
        .iter()
        .rposition(|s| (s.angle_deg - 500.0).abs() > 10.0)
        .unwrap();
    let ts = number_after(&pass, "settling  ");
    assert!(
        (ts - r[out + 1].t_s).abs() <= 0.02,
        "{ts} vs {}",
        r[out + 1].t_s
    );
    assert!(r.iter().all(|s| s.angle_deg <= 500.0));
    assert!(pass.contains(&format!("margin {:.3})", 1.0 - ts)));
    // Stricter limits fail, ✗ with a negative margin; --max-rise adds its line.
    let dir2 = tempfile::tempdir().unwrap();
    let fail = run_cmd(
        &dir2,
        "position",
        &words("--kp 1 --kd 0.02 --max-overshoot 5 --max-settling 0.5 --max-rise 0.3"),
    );
    insta::assert_snapshot!("run_position_fail", fail);
    assert!(fail.contains(&format!(
        "✗ settling  {ts:.3} s (limit 0.500, margin {:.3})",
        0.5 - ts
    )));
    assert!(fail.contains("✗ rise"));
    assert!(fail.contains("✓ overshoot"));
}

#[test]
fn run_relay_and_zn_search_summaries() {
    let dir = tempfile::tempdir().unwrap();
    let relay = run_cmd(&dir, "relay", &[]);
    insta::assert_snapshot!("run_relay", relay);
    // README, Conventions: the relay gives Ku 5.09 %/deg, Tu 0.200 s; the Z-N PID row is
    // 0.6 Ku, Ku/(0.5 Tu)·0.6, 0.6 Ku·0.125 Tu (control.md).
    let ku = number_after(&relay, "Ku =");
    let tu = number_after(&relay, "Tu =");
    assert!(
        (ku - 5.09).abs() < 0.01 && (tu - 0.200).abs() < 1e-3,
        "{relay}"
    );
    // Ku = 4d/(πa), d = 40 %.
    let a = number_after(&relay, "a =");
    assert!((ku - 160.0 / (std::f64::consts::PI * a)).abs() < 2e-3);
    let kp = 0.6 * ku;
    let row = format!(
        "  {:<18} {:>8.3} {:>9.3} {:>8.4}",
        "Z-N PID",
        kp,
        kp / (0.5 * tu),
        kp * 0.125 * tu
    );
    assert!(relay.contains(&row), "{row}\n{relay}");
    let zn = run_cmd(&dir, "zn-search", &[]);
    insta::assert_snapshot!("run_zn_search", zn);
    // README: the search gets 5.30 %/deg and 0.196 s; its levels are 0.5·1.3^k.
    assert!((number_after(&zn, "Ku =") - 5.30).abs() < 0.01, "{zn}");
    assert!((number_after(&zn, "Tu =") - 0.196).abs() < 1e-3, "{zn}");
    for k in 0..10 {
        let line = format!("    Kp {:>7.3}", 0.5 * 1.3_f64.powi(k));
        assert!(zn.contains(&line), "{line}");
    }
}

#[test]
fn run_identify_and_identify_file_summaries() {
    let dir = tempfile::tempdir().unwrap();
    let run = run_cmd(&dir, "identify", &[]);
    insta::assert_snapshot!("run_identify", run);
    // Model (6): K = 3920/2025 = 1.9358 rad/s/V = K·8.28/100 … in deg/s per %; ωn 45
    // rad/s, 1 % low from the floored encoder (README: 44.45).
    assert_eq!(number_after(&run, "K ="), 1.9358);
    assert!((number_after(&run, "rad/s/V =") - K_DPS_PER_V * 8.28 / 100.0).abs() < 1e-3);
    assert!((number_after(&run, "wn =") - 44.45).abs() < 0.01);
    let csv = dir.path().join("identify.csv").display().to_string();
    let file = text_in(&dir, &["identify", &csv]);
    insta::assert_snapshot!("identify_file", file);
    // The same fit as the run's, and the polynomial form K·ωn²/(s³ + 2ωn s² + ωn² s).
    let wn = number_after(&file, "wn =");
    assert_eq!(wn, number_after(&run, "wn ="));
    assert!(
        (number_after(&file, "s^3 +") - 2.0 * wn).abs() < 0.01,
        "{file}"
    );
    // The paper's first estimate K = θ(2 s)/(2 s · 8.28 V) (paper 000 §IV: 31.3 rad at
    // 2 s), from the CSV's row at 2 s.
    let r = rows(csv.as_ref());
    let at2 = r.iter().find(|s| (s.t_s - 2.0).abs() < 1e-9).unwrap();
    let k0 = at2.angle_deg.to_radians() / (2.0 * 8.28);
    assert!(
        (number_after(&file, "theta/(t V) =") - k0).abs() < 2e-3,
        "{k0}"
    );
}

#[test]
fn run_speed_identify_summary() {
    let dir = tempfile::tempdir().unwrap();
    let t = run_cmd(&dir, "speed-identify", &["--profile", "paper001"]);
    insta::assert_snapshot!("run_speed_identify", t);
    // Paper 001's model (8): 133 rpm at 90 %, τ = 0.084 s, K = 133/90 = 1.478 rpm/%.
    assert!(
        (number_after(&t, "squares: steady") - 133.0).abs() < 0.5,
        "{t}"
    );
    assert!((number_after(&t, "rpm, K =") - 133.0 / 90.0).abs() < 0.005);
    assert!((number_after(&t, "tau =") - 0.084).abs() < 0.002);
}

#[test]
fn run_validate_summary() {
    let dir = tempfile::tempdir().unwrap();
    let t = run_cmd(&dir, "validate", &["--kp", "1.0801", "--kd", "0.08514"]);
    insta::assert_snapshot!("run_validate", t);
    // Lab 4's design target: the linear model gives rise 0.2 s, no overshoot (paper 000
    // §V); with the PWM saturating on a 500° step the motor, and the prediction with the
    // actuator, take 0.5 s.
    assert!(t.contains("linear:    rise 0.200 s") && t.contains("overshoot 0.00 %"));
    assert!(t.contains("predicted: rise 0.500 s") && t.contains("measured:  rise 0.500 s"));
    // The saturation the note gives: the CSV's rows at ±100 %, 20 ms each.
    let r = rows(dir.path().join("validate.csv").as_ref());
    let sat = r.iter().filter(|s| s.pwm_pct.abs() >= 100.0).count() as f64 * 0.02;
    assert!(
        t.contains(&format!("saturated at ±100 % for {sat:.2} s")),
        "{sat}"
    );
}

#[test]
fn run_cross_coupled_summary() {
    let dir = tempfile::tempdir().unwrap();
    let t = run_cmd(&dir, "cross-coupled", &[]);
    insta::assert_snapshot!("run_cross_coupled", t);
    // Without coupling B runs ahead by 0.04·K·0.9·8.28·(1.5 − 2/45) = 48.1° (C's gain is
    // 0.96 of B's), floored counts: ±2.
    let ahead = 0.04 * K_DPS_PER_V * 0.9 * 8.28 * (1.5 - 2.0 / 45.0);
    let without = t.lines().find(|l| l.contains("without")).unwrap();
    assert!(
        (number_after(without, "difference") - ahead).abs() <= 2.0,
        "{t}"
    );
}

// ---------------------------------------------------------------- offline tables

#[test]
fn tune_table() {
    let t = run_text(&["tune", "--ku", "5.44", "--tu", "0.194"]);
    insta::assert_snapshot!("tune", t);
    // control.md's table: Kp, Ti, Td from Ku, Tu; Ki = Kp/Ti, Kd = Kp·Td.
    let (ku, tu) = (5.44, 0.194);
    for (rule, kp, ti, td) in [
        ("Z-N P", 0.5 * ku, None, None),
        ("Z-N PI", 0.45 * ku, Some(tu / 1.2), None),
        ("Z-N PID", 0.6 * ku, Some(0.5 * tu), Some(0.125 * tu)),
        ("T-L PI", ku / 3.2, Some(2.2 * tu), None),
        ("T-L PID", ku / 2.2, Some(2.2 * tu), Some(tu / 6.3)),
        ("Pessen integral", 0.7 * ku, Some(0.4 * tu), Some(0.15 * tu)),
        ("some overshoot", 0.33 * ku, Some(0.5 * tu), Some(0.33 * tu)),
        ("no overshoot", 0.2 * ku, Some(0.5 * tu), Some(0.33 * tu)),
    ] {
        let line = t
            .lines()
            .find(|l| {
                l.trim_start().starts_with(rule) && l[2..].starts_with(&format!("{rule:<17}"))
            })
            .unwrap_or_else(|| panic!("{rule}"));
        let nums: Vec<f64> = line[19..]
            .split_whitespace()
            .map(|x| x.parse().unwrap_or(f64::NAN))
            .collect();
        assert!((nums[0] - kp).abs() < 6e-5, "{rule} Kp: {line}");
        let ki = ti.map_or(0.0, |ti| kp / ti);
        assert!((nums[1] - ki).abs() < 6e-5, "{rule} Ki: {line}");
        let kd = td.map_or(0.0, |td| kp * td);
        assert!((nums[2] - kd).abs() < 6e-6, "{rule} Kd: {line}");
    }
}

/// `nxtscope CMD` of paper 000's plant, model (6) 3920/(s³ + 90s² + 2025s), at 20 ms.
fn plant_text(cmd: &str) -> String {
    let mut a = vec![cmd];
    a.extend(words("--num 3920 --den 1,90,2025,0 --ts 0.02"));
    run_text(&a)
}

#[test]
fn c2d_table() {
    let t = plant_text("c2d");
    insta::assert_snapshot!("c2d", t);
    // Paper 000 eq. (7), exact to 6 digits (control.md).
    assert!(
        t.contains("+0.00340065 z^2 +0.00885098 z +0.00138260"),
        "{t}"
    );
    assert!(t.contains("+1.00000000 z^3 -1.81313932 z^2 +0.97843821 z -0.16529889"));
}

#[test]
fn margins_table() {
    let t = plant_text("margins");
    insta::assert_snapshot!("margins_plant", t);
    // control.md: model (6) continuous, unity loop: GM 46.5 at 45 rad/s, PM 85.1° at
    // 1.93 rad/s. Closed form: |G(j45)| = 3920/(45·2·45·45) = 1/46.49.
    let cont = t.lines().find(|l| l.contains("continuous")).unwrap();
    assert!((number_after(cont, "GM") - 2.0 * 45.0_f64.powi(3) / 3920.0).abs() < 1e-3);
    assert!((number_after(cont, "at") - 45.0).abs() < 1e-3);
    assert!((number_after(cont, "PM") - 85.1).abs() < 0.05, "{cont}");
    let t = run_text(&["margins", "--kp", "1", "--ki", "0.2", "--kd", "0.02"]);
    insta::assert_snapshot!("margins_loop", t);
}

#[test]
fn design_table() {
    // At 500° the spec is out of reach (full power rises the step in 0.437 s): the table
    // says so and what it designed instead.
    let t = run_text(&["design", "--rise", "0.2", "--overshoot", "1"]);
    insta::assert_snapshot!("design", t);
    assert!(
        t.contains(
            "is out of reach at a 500° step: 100 % PWM at 8.28 V rises a 500° step in 0.437 s"
        ),
        "{t}"
    );
    // At 100° it holds: the README's lab 4 example.
    let t = run_text(&[
        "design",
        "--rise",
        "0.2",
        "--overshoot",
        "1",
        "--setpoint",
        "100",
    ]);
    insta::assert_snapshot!("design_holds", t);
    assert!(t.contains("the spec holds at a 100° step"), "{t}");
    // %/deg from V/rad: Kp[%/deg] = Kp[V/rad]·(π/180)·100/8.28 (to the digits printed).
    let kp_pct = number_after(&t, "Kp =");
    let kp_v = number_after(&t, "     =");
    assert!(
        (kp_pct - kp_v.to_radians() * 100.0 / 8.28).abs() < 1e-4,
        "{kp_pct} vs {kp_v}"
    );
    // The margins, by hand: L(z) = C(z)·G(z) at z = e^{jωTs} with paper 000's eq. (7)
    // coefficients to 8 digits (control.md) and C = kp + kd·(z − 1)/(Ts·z) in V/rad:
    // |L| = 1 at ωc, ∠L = −180° with |L| = 1/GM at ω180, PM = 180° + ∠L(ωc), and the
    // delay margin PM(rad)/ωc.
    let kd_v = number_after(&t, "V/(rad s),");
    let (gm, w180) = (number_after(&t, "GM"), number_after(&t, "dB) at"));
    let (pm, wc) = (number_after(&t, "PM"), number_after(&t, "deg at"));
    let ts = 0.02;
    let l = |w: f64| {
        let z = nalgebra::Complex::from_polar(1.0, w * ts);
        let g = (z * z * 0.003_400_65 + z * 0.008_850_98 + 0.001_382_60)
            / (z * z * z - z * z * 1.813_139_32 + z * 0.978_438_21 - 0.165_298_89);
        ((z - 1.0) / (z * ts) * kd_v + kp_v) * g
    };
    assert!(
        (l(wc).norm() - 1.0).abs() < 2e-3,
        "|L(ωc)| = {}",
        l(wc).norm()
    );
    assert!(
        (180.0 + l(wc).arg().to_degrees() - pm).abs() < 0.05,
        "{pm} vs {}",
        l(wc)
    );
    assert!(
        (l(w180).norm() - 1.0 / gm).abs() < 2e-3,
        "{}",
        l(w180).norm()
    );
    assert!(l(w180).im.abs() < 2e-3 && l(w180).re < 0.0, "{}", l(w180));
    let dm_ms = number_after(&t, "delay margin");
    assert!((dm_ms - pm.to_radians() / wc * 1e3).abs() < 0.1, "{dm_ms}");
    // The validation command it prints is the one README's lab 4 example runs.
    let readme = include_str!("../README.md");
    let printed = t
        .lines()
        .find_map(|l| l.split("validate on the motor: nxtscope ").nth(1));
    let printed = printed.expect("a validate line");
    assert!(
        readme.contains(&format!("cargo run --release -- {printed}\n")),
        "{printed}"
    );
}

// ---------------------------------------------------------------- plot, probe, emulate

#[test]
fn plot_messages() {
    let dir = tempfile::tempdir().unwrap();
    let csv = common::out_in(&dir, "position.csv");
    run_text(&["run", "position", "--duration", "2", "--out", &csv]);
    let svg = common::out_in(&dir, "step.svg");
    let t = text_in(&dir, &["plot", &csv, "-o", &svg]);
    insta::assert_snapshot!("plot_step", t);
    let png = common::out_in(&dir, "bode.png");
    let b = text_in(
        &dir,
        &[
            "plot", "--kind", "bode", "--kp", "1", "--ki", "0.2", "--kd", "0.02", "-o", &png,
            "--size", "800x500",
        ],
    );
    insta::assert_snapshot!("plot_bode", b);
    // The PNG's own header gives the size the message says.
    let bytes = std::fs::read(&png).unwrap();
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((w, h), (800, 500));
    assert!(b.contains("800×500"));
}

/// In-process, what the command printed and its error, if any.
fn run_both(args: &[&str]) -> (String, Option<String>) {
    let mut argv = vec!["nxtscope"];
    argv.extend_from_slice(args);
    let parsed = Cli::try_parse_from(&argv).unwrap();
    let mut out = Vec::new();
    let r = cli::run(parsed, &mut out);
    (
        String::from_utf8(out).unwrap(),
        r.err().map(|e| e.to_string()),
    )
}

/// Probe's lines about the serial ports in the test's folder: what it says about USB
/// (probed first) depends on the machine.
fn only_ours(dir: &tempfile::TempDir, s: &str) -> String {
    redact(dir, s)
        .lines()
        .filter(|l| l.contains("[DIR]"))
        .map(|l| format!("{l}\n"))
        .collect()
}

#[test]
fn probe_messages() {
    let dir = tempfile::tempdir().unwrap();
    let brick = common::Brick::start(Default::default());
    let link = dir.path().join("nxt");
    std::os::unix::fs::symlink(&brick.path, &link).unwrap();
    let l = link.display().to_string();
    let (found, err) = run_both(&["probe", "--serial", &l]);
    assert_eq!(err, None);
    let found = only_ours(&dir, &found);
    insta::assert_snapshot!("probe_found", found);
    // The simulated brick's battery, paper 000's 8.28 V.
    assert!(found.contains("battery 8.28 V"));
    let missing = dir.path().join("missing");
    let (none, err) = run_both(&["probe", "--serial", &missing.display().to_string()]);
    let none = only_ours(&dir, &none);
    insta::assert_snapshot!("probe_none", format!("{none}error: {}", err.unwrap()));
    drop(brick);
}

#[test]
fn emulate_messages() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("nxt");
    let mut child = Command::new(env!("CARGO_BIN_EXE_nxtscope"))
        .args(["emulate", "--link"])
        .arg(&link)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let pty = line.trim().to_string();
    assert_eq!(
        std::fs::read_link(&link).unwrap().display().to_string(),
        pty
    );
    // Ctrl-C as soon as it has said where it serves: it ends as a signal's way out does,
    // and takes its link away.
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).unwrap();
    let status = common::wait_exit(&mut child, Duration::from_secs(10));
    assert!(
        std::fs::symlink_metadata(&link).is_err(),
        "the link is removed on the way out"
    );
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    let text = format!("{line}{rest}--- stderr\n{err}").replace(&pty, "[PTY]");
    insta::assert_snapshot!("emulate", text);
    // SIGINT: 128 + 2.
    assert_eq!(status.code(), Some(130));
}

// ---------------------------------------------------------------- the README

/// The code block of README.md that follows the line containing `intro`.
fn readme_block(intro: &str) -> Vec<String> {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let mut lines = readme.lines().skip_while(|l| !l.contains(intro));
    assert!(lines.next().is_some(), "README: {intro:?}");
    lines
        .skip_while(|l| !l.starts_with("```"))
        .skip(1)
        .take_while(|l| !l.starts_with("```"))
        .map(str::to_string)
        .collect()
}

/// A run summary's "N samples -> PATH" line with the path written `[LOG]`.
fn log_path_out(line: &str) -> String {
    match line.split_once(" -> ") {
        Some((a, _)) => format!("{a} -> [LOG]"),
        None => line.to_string(),
    }
}

#[test]
fn the_readmes_example_output_is_what_the_program_prints() {
    let dir = tempfile::tempdir().unwrap();
    let args = "--kp 1 --kd 0.02 --max-overshoot 5 --max-settling 1";
    let block = readme_block(&format!("What `run position {args}` prints:"));
    let a: Vec<&str> = args.split(' ').collect();
    let printed = run_cmd(&dir, "position", &a);
    let printed: Vec<String> = printed.lines().map(log_path_out).collect();
    let block: Vec<String> = block.iter().map(|l| log_path_out(l)).collect();
    assert_eq!(
        block, printed,
        "README's block against the program's output"
    );
    // The numbers the README quotes in its lab examples and conventions.
    let relay = run_cmd(&dir, "relay", &[]);
    let zn = run_cmd(&dir, "zn-search", &[]);
    let ident = run_cmd(&dir, "identify", &[]);
    // (The README's text with its line breaks as spaces.)
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .unwrap()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    for (quote, shown) in [
        (
            "Tu = 0.200 s against 0.194 s",
            format!("Tu = {:.3}", number_after(&relay, "Tu =")),
        ),
        (
            "(5.09 against 5.44 %/deg)",
            format!("{:.2}", number_after(&relay, "Ku =")),
        ),
        (
            "gets 5.30 %/deg and 0.196 s",
            format!("{:.2}", number_after(&zn, "Ku =")),
        ),
        (
            "gets 5.30 %/deg and 0.196 s",
            format!("{:.3} s", number_after(&zn, "Tu =")),
        ),
        (
            "(44.45 against 45 rad/s)",
            format!("{:.2}", number_after(&ident, "wn =")),
        ),
    ] {
        assert!(readme.contains(quote), "README: {quote}");
        assert!(
            quote.contains(&shown),
            "README says {quote:?}, the program {shown:?}"
        );
    }
    // The TUI screen the README shows: the relay's Ku and Tu and the Z-N PID row.
    let screen = readme_block("What it looks like at 120×40").join("\n");
    let ku = number_after(&relay, "Ku =");
    assert!(screen.contains(&format!(
        "Ku {ku:.3} %/deg  Tu {:.3} s",
        number_after(&relay, "Tu =")
    )));
    let zn_pid = relay.lines().find(|l| l.contains("Z-N PID  ")).unwrap();
    let kp: f64 = zn_pid.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!(
        screen.contains(&format!("Z-N PID          Kp  {kp:.3}")),
        "{zn_pid}"
    );
}

#[test]
fn the_readmes_link_delay_numbers_are_the_simulators() {
    let dir = tempfile::tempdir().unwrap();
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .unwrap()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    let run = |delay: &str| {
        let out = common::out_in(&dir, &format!("d{delay}.csv"));
        let mut a = words("run position --kp 1 --kd 0.02 --period-ms 40 --duration 3");
        a.extend_from_slice(&["--link-delay-ms", delay, "--out", &out]);
        let t = run_text(&a);
        (number_after(&t, "settling"), number_after(&t, "overshoot"))
    };
    let (ts0, os0) = run("0");
    let (ts30, os30) = run("30");
    let (_, os31) = run("31");
    let quote = format!(
        "settles in {ts30:.2} s with {os31:.1} % overshoot where the undelayed loop settles in \
         {ts0:.2} s with none"
    );
    assert!(readme.contains(&quote), "README should say: {quote}");
    assert_eq!(os0, 0.0);
    let quote =
        format!("on the simulator: {ts30:.2} s and {os30:.1} % ({os31:.1} % with the 31 ms");
    assert!(readme.contains(&quote), "README should say: {quote}");
}
