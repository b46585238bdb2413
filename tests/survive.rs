//! Datalogs that survive a full disk and a crash whole, readers that refuse impossible
//! values, and files that are not regular files refused at once.

use std::fs;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use nxtscope::backend::Port;
use nxtscope::datalog::{self, COLUMNS, DatalogError, DatalogWriter, ReadWarning, Sample, Sidecar};

const BIN: &str = env!("CARGO_BIN_EXE_nxtscope");

fn header() -> String {
    COLUMNS.join(",")
}

/// A valid data row with `t_s` and `angle_deg` given.
fn row(t: &str, angle: &str) -> String {
    format!("{t},A,90,,{angle},20,30,31,8.1,1,0,0.5,0,")
}

fn write_log(dir: &Path, name: &str, rows: &[String]) -> PathBuf {
    let p = dir.join(name);
    let mut text = header();
    text.push('\n');
    for r in rows {
        text.push_str(r);
        text.push('\n');
    }
    fs::write(&p, text).unwrap();
    p
}

/// Run `f` on a thread of its own; fail if it takes longer than `limit`.
fn within<T: Send + 'static>(
    limit: Duration,
    what: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|_| panic!("{what} did not finish within {limit:?}"))
}

/// `nxtscope ARGS` with the file-size limit at `fsize` bytes and SIGXFSZ ignored (as a
/// full disk: writes past the limit fail with EFBIG).
fn run_limited(args: &[&str], fsize: u64) -> std::process::Output {
    let mut cmd = Command::new(BIN);
    cmd.args(args);
    // SAFETY: between fork and exec only async-signal-safe calls are made: setrlimit and
    // signal(2) through nix, which allocate nothing.
    unsafe {
        cmd.pre_exec(move || {
            let limit = libc::rlimit {
                rlim_cur: fsize as libc::rlim_t,
                rlim_max: fsize as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            nix::sys::signal::signal(
                nix::sys::signal::Signal::SIGXFSZ,
                nix::sys::signal::SigHandler::SigIgn,
            )
            .map_err(std::io::Error::from)?;
            Ok(())
        });
    }
    cmd.output().expect("nxtscope runs")
}

#[test]
fn a_full_disk_leaves_whole_rows_that_every_reader_reads() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("full.csv");
    let limit = 64 * 1024;
    let out = run_limited(
        &[
            "run",
            "position",
            "--duration",
            "60",
            "--out",
            csv.to_str().unwrap(),
        ],
        limit,
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the run must fail: {stderr}");
    // The datalog's own failure is what is said, naming the file and the line.
    assert!(
        stderr.contains("full.csv: line ") && stderr.contains("could not be written"),
        "{stderr}"
    );

    let bytes = fs::read(&csv).unwrap();
    assert!(bytes.len() as u64 <= limit, "{}", bytes.len());
    assert!(bytes.len() as u64 > limit / 2, "{}", bytes.len());
    assert_eq!(bytes.last(), Some(&b'\n'), "the CSV ends with a whole row");
    let read = datalog::read_log_checked(&csv).unwrap();
    assert!(read.warnings.is_empty(), "{:?}", read.warnings);
    assert!(read.samples.len() > 100, "{}", read.samples.len());

    // No sidecar of 0 bytes, nor a temporary one, is left.
    let side = datalog::sidecar_path(&csv);
    if let Ok(m) = fs::metadata(&side) {
        assert!(m.len() > 0, "a 0-byte sidecar");
        datalog::read_sidecar(&side).expect("a whole sidecar");
    }
    for e in fs::read_dir(dir.path()).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp"), "a temporary file is left: {name}");
    }

    // The tools read it.
    let ident = Command::new(BIN)
        .args(["identify", csv.to_str().unwrap()])
        .output()
        .unwrap();
    let ident_err = String::from_utf8_lossy(&ident.stderr);
    assert!(
        !ident_err.contains("expected 14 fields"),
        "identify refuses the log: {ident_err}"
    );
    let svg = dir.path().join("x.svg");
    let plot = Command::new(BIN)
        .args(["plot", csv.to_str().unwrap(), "-o", svg.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        plot.status.success(),
        "plot: {}",
        String::from_utf8_lossy(&plot.stderr)
    );
    assert!(fs::metadata(&svg).unwrap().len() > 1000);
}

fn sample(t_s: f64) -> Sample {
    Sample {
        t_s,
        port: Port::A,
        setpoint_deg: Some(90.0),
        setpoint_dps: None,
        angle_deg: 12.5,
        speed_dps: 300.25,
        pwm_pct: 42.0,
        actual_pwm_pct: 40.0,
        battery_v: 8.1,
        kp: Some(0.8),
        ki: None,
        kd: None,
        hold: false,
        event: String::new(),
    }
}

#[test]
fn flush_every_row_puts_each_row_in_the_file_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rows.csv");
    let mut w = DatalogWriter::create(&path).unwrap();
    assert!(!w.flush_every_row());
    w.set_flush_every_row(true);
    for i in 0..5 {
        w.write(&sample(f64::from(i) * 0.01)).unwrap();
        // Read while the writer is still open, as after a SIGKILL.
        assert_eq!(datalog::read_log(&path).unwrap().len(), i as usize + 1);
    }

    // Its cost a row, against the buffered writer (printed for the report).
    let n = 20_000;
    let time = |every: bool, name: &str| {
        let mut w = DatalogWriter::create(&dir.path().join(name)).unwrap();
        w.set_flush_every_row(every);
        let s = sample(0.5);
        let start = Instant::now();
        for _ in 0..n {
            w.write(&s).unwrap();
        }
        w.finish().unwrap();
        start.elapsed().as_secs_f64() / f64::from(n) * 1e6
    };
    let buffered = time(false, "buffered.csv");
    let every = time(true, "every.csv");
    println!("datalog row: buffered {buffered:.2} µs, flushed every row {every:.2} µs");
    assert_eq!(
        fs::read(dir.path().join("buffered.csv")).unwrap(),
        fs::read(dir.path().join("every.csv")).unwrap()
    );
}

#[test]
fn impossible_values_are_refused_with_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The attack's log: two rows at ±1e308, refused at once.
    let p = write_log(d, "huge.csv", &[row("0", "1e308"), row("0.01", "-1e308")]);
    let start = Instant::now();
    let err = within(Duration::from_secs(5), "reading ±1e308", move || {
        datalog::read_log(&p).unwrap_err().to_string()
    });
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(
        err,
        format!(
            "{}: line 2, column 'angle_deg': 1e308 is beyond what a motor can produce \
             (|angle| at most 1e9 deg)",
            d.join("huge.csv").display()
        )
    );

    let cases = [
        (
            "0,A,90,,10,2e6,30,31,8.1,1,0,0.5,0,".to_string(),
            "line 2, column 'speed_dps': 2e6 is beyond what a motor can produce (|speed| at most 1e6 deg/s)",
        ),
        (
            "0,A,90,,10,20,150,31,8.1,1,0,0.5,0,".to_string(),
            "line 2, column 'pwm_pct': 150 is beyond what a motor can produce (|PWM| at most 100 %)",
        ),
        (
            "0,A,90,,10,20,30,-101,8.1,1,0,0.5,0,".to_string(),
            "line 2, column 'actual_pwm_pct': -101 is beyond what a motor can produce (|PWM| at most 100 %)",
        ),
        (
            "0,A,90,,10,20,30,31,-1,1,0,0.5,0,".to_string(),
            "line 2, column 'battery_v': -1 is beyond what a motor can produce (0 to 1000 V)",
        ),
        (
            "2e9,A,90,,10,20,30,31,8,1,0,0.5,0,".to_string(),
            "line 2, column 't_s': 2e9 is beyond what a motor can produce (|t| at most 1e9 s)",
        ),
    ];
    for (i, (r, msg)) in cases.iter().enumerate() {
        let p = write_log(d, &format!("bad{i}.csv"), &[r.clone(), row("1", "0")]);
        let err = datalog::read_log(&p).unwrap_err();
        assert!(matches!(err, DatalogError::OutOfRange { .. }), "{err}");
        assert_eq!(err.to_string(), format!("{}: {msg}", p.display()));
    }

    let p = write_log(
        d,
        "back.csv",
        &[row("0", "0"), row("0.02", "0"), row("0.01", "0")],
    );
    assert_eq!(
        datalog::read_log(&p).unwrap_err().to_string(),
        format!(
            "{}: line 4, column 't_s': time 0.01 s goes back (the row before is at 0.02 s)",
            p.display()
        )
    );
    let p = write_log(d, "jump.csv", &[row("0", "0"), row("90000", "0")]);
    assert_eq!(
        datalog::read_log(&p).unwrap_err().to_string(),
        format!(
            "{}: line 3, column 't_s': time 90000 s jumps more than a day after the row before (0 s)",
            p.display()
        )
    );
    // Rows of two ports at one time are not "going back".
    let p = write_log(
        d,
        "same.csv",
        &[row("0", "0"), row("0", "1"), row("0.01", "2")],
    );
    assert_eq!(datalog::read_log(&p).unwrap().len(), 3);

    // The writer refuses what the reader would, and writes nothing of the row.
    let mut w = DatalogWriter::new(Vec::new(), "w.csv").unwrap();
    let mut s = sample(0.0);
    s.angle_deg = 1e308;
    let err = w.write(&s).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("w.csv: line 2, column 'angle_deg': 1e308 is beyond"),
        "{err}"
    );
    assert_eq!(w.rows(), 0);
    assert_eq!(w.finish().unwrap(), format!("{}\n", header()).into_bytes());
}

#[test]
fn a_cut_last_row_is_left_out_with_a_warning_naming_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("crash.csv");
    let text = format!(
        "{}\n{}\n{}\n0.02,A,90,,10,2",
        header(),
        row("0", "1"),
        row("0.01", "2")
    );
    fs::write(&p, text).unwrap();
    let read = datalog::read_log_checked(&p).unwrap();
    assert_eq!(read.samples.len(), 2);
    assert_eq!(
        read.warnings,
        vec![ReadWarning::CutLastRow {
            path: p.clone(),
            line: 4,
            why: "6 of 14 fields".to_string(),
        }]
    );
    assert_eq!(
        read.warnings[0].to_string(),
        format!(
            "{}: line 4: the last row is cut short (the run was interrupted?): left out (6 of 14 fields)",
            p.display()
        )
    );
    // `plot` draws it.
    let svg = dir.path().join("crash.svg");
    let plot = Command::new(BIN)
        .args(["plot", p.to_str().unwrap(), "-o", svg.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&plot.stderr);
    assert!(plot.status.success(), "{err}");
    // …and says what it left out.
    assert!(
        err.contains("nxtscope: warning: ") && err.contains("line 4: the last row is cut short"),
        "{err}"
    );
}

#[test]
fn a_fifo_a_device_or_a_folder_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.json");
    nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).unwrap();
    let f = fifo.clone();
    let err = within(
        Duration::from_secs(5),
        "reading a FIFO sidecar",
        move || datalog::read_sidecar(&f).unwrap_err().to_string(),
    );
    assert_eq!(
        err,
        format!(
            "{}: not a regular file (a FIFO): only regular files are read",
            fifo.display()
        )
    );
    let f = fifo.clone();
    let err = within(Duration::from_secs(5), "reading a FIFO log", move || {
        datalog::read_log(&f).unwrap_err().to_string()
    });
    assert!(err.contains("not a regular file (a FIFO)"), "{err}");

    // A sidecar linked to /dev/zero is a device, not read without end.
    let zero = dir.path().join("zero.json");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let err = datalog::read_sidecar(&zero).unwrap_err().to_string();
    assert_eq!(
        err,
        format!(
            "{}: not a regular file (a device): only regular files are read",
            zero.display()
        )
    );
    let err = datalog::read_log(dir.path()).unwrap_err().to_string();
    assert!(err.contains("not a regular file (a folder)"), "{err}");

    // A sidecar beyond 16 MiB is refused, named.
    let big = dir.path().join("big.json");
    let f = fs::File::create(&big).unwrap();
    f.set_len(17 << 20).unwrap();
    let err = datalog::read_sidecar(&big).unwrap_err().to_string();
    assert_eq!(
        err,
        format!(
            "{}: 17825792 bytes is more than the 16 MiB a sidecar may have",
            big.display()
        )
    );

    // `plot` with a FIFO sidecar says so instead of waiting for ever.
    let csv = write_log(dir.path(), "pipe.csv", &[row("0", "0"), row("0.01", "1")]);
    let svg = dir.path().join("pipe.svg");
    let mut child = Command::new(BIN)
        .args(["plot", csv.to_str().unwrap(), "-o", svg.to_str().unwrap()])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("plot waits on a FIFO sidecar");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_dangling_symlink_is_never_written_through() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let csv = d.join("link.csv");
    std::os::unix::fs::symlink(d.join("nowhere/target.csv"), &csv).unwrap();
    let err = DatalogWriter::create(&csv).unwrap_err();
    assert_eq!(
        err.to_string(),
        format!(
            "{}: is a symbolic link (refusing to write through it)",
            csv.display()
        )
    );
    assert!(!d.join("nowhere").exists());
    let side = d.join("side.json");
    std::os::unix::fs::symlink(d.join("gone.json"), &side).unwrap();
    assert!(matches!(
        datalog::check_free(&side),
        Err(DatalogError::Symlink { .. })
    ));
    let err =
        datalog::write_sidecar(&side, &Sidecar::new("position", "sim", 10.0, false)).unwrap_err();
    assert!(matches!(err, DatalogError::Symlink { .. }), "{err}");
    assert!(!d.join("gone.json").exists());

    // A run whose datalog is a dangling link is refused before it runs: no sidecar.
    let out = Command::new(BIN)
        .args([
            "run",
            "position",
            "--duration",
            "1",
            "--out",
            csv.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("is a symbolic link"), "{stderr}");
    assert!(fs::symlink_metadata(d.join("link.json")).is_err());
}

/// Needs `cli/run.rs` to check the sidecar with `datalog::check_free` (it uses
/// `Path::exists`, which a dangling link passes).
#[test]
fn a_dangling_symlink_as_the_sidecar_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    std::os::unix::fs::symlink(dir.path().join("gone.json"), dir.path().join("run.json")).unwrap();
    let out = Command::new(BIN)
        .args([
            "run",
            "position",
            "--duration",
            "1",
            "--out",
            csv.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("run.json: is a symbolic link"), "{stderr}");
    assert!(!csv.exists(), "the run ran");
}

#[test]
fn a_sidecar_write_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.json");
    datalog::write_sidecar(&p, &Sidecar::new("position", "sim", 10.0, false)).unwrap();
    assert!(datalog::write_sidecar(&p, &Sidecar::new("x", "sim", 10.0, false)).is_err());
    let names: Vec<String> = fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["s.json".to_string()]);
    assert_eq!(datalog::read_sidecar(&p).unwrap().experiment, "position");
}

#[test]
fn another_tools_csv_that_is_a_fifo_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("nxc.csv");
    nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).unwrap();
    let f = fifo.clone();
    let err = within(Duration::from_secs(5), "importing a FIFO", move || {
        let map = nxtscope::import::ColumnMap {
            time_col: "t".to_string(),
            angle_col: "deg".to_string(),
            pwm_col: None,
            time_unit: nxtscope::import::TimeUnit::Ms,
            angle_unit: nxtscope::import::AngleUnit::Deg,
        };
        nxtscope::import::read_mapped(&f, &map, nxtscope::backend::Port::A, 8.28)
            .unwrap_err()
            .to_string()
    });
    assert_eq!(
        err,
        format!(
            "{}: not a regular file (a FIFO): only regular files are read",
            fifo.display()
        )
    );
}
