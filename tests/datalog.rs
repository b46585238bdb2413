//! Tests of the CSV datalog: round trip, never-overwrite, malformed files, sidecar.

use std::fs;
use std::path::{Path, PathBuf};

use nxtscope::backend::Port;
use nxtscope::datalog::{
    COLUMNS, DatalogError, DatalogWriter, ReadWarning, SIDECAR_FORMAT, Sample, Sidecar,
    create_timestamped, read_log, read_log_from, read_log_from_checked, read_sidecar, sidecar_path,
    write_sidecar,
};

fn sample(t_s: f64, port: Port) -> Sample {
    Sample {
        t_s,
        port,
        setpoint_deg: Some(90.0),
        setpoint_dps: None,
        angle_deg: 12.5,
        speed_dps: 300.25,
        pwm_pct: 42.0,
        actual_pwm_pct: 40.0,
        battery_v: 8.1,
        kp: Some(0.8),
        ki: Some(0.05),
        kd: Some(0.02),
        hold: false,
        event: String::new(),
    }
}

fn samples() -> Vec<Sample> {
    let mut a = sample(0.0, Port::A);
    a.event = "step".to_string();

    let mut b = sample(0.1 + 0.2, Port::B); // 0.30000000000000004
    b.setpoint_deg = None;
    b.setpoint_dps = Some(-720.0);
    b.angle_deg = -1234.567;
    b.speed_dps = -0.001;
    b.pwm_pct = -100.0;
    b.actual_pwm_pct = -99.5;
    b.kp = None;
    b.ki = None;
    b.kd = None;
    b.hold = true;
    b.event = "gains, kp=1, \"quoted\"".to_string();

    let mut c = sample(1.0 / 3.0, Port::C);
    c.angle_deg = 1e-7;
    c.speed_dps = 123_456.789_123;
    c.battery_v = f64::MIN_POSITIVE;
    c.kd = Some(-0.0);
    c.event = "hold_on".to_string();

    vec![a, b, c]
}

fn write_to_vec(rows: &[Sample]) -> Vec<u8> {
    let mut w = DatalogWriter::new(Vec::new(), "mem.csv").unwrap();
    for s in rows {
        w.write(s).unwrap();
    }
    assert_eq!(w.rows(), rows.len() as u64);
    assert_eq!(w.path(), Path::new("mem.csv"));
    w.finish().unwrap()
}

fn header() -> String {
    COLUMNS.join(",")
}

/// A valid data row for the standard header, with `t_s` given.
fn row(t: &str) -> String {
    format!("{t},A,90,,10,20,30,31,8.1,1,0,0.5,0,")
}

fn read_str(text: &str, name: &str) -> Result<Vec<Sample>, DatalogError> {
    read_log_from(text.as_bytes(), Path::new(name))
}

#[test]
fn round_trip_in_memory_is_exact() {
    let rows = samples();
    let bytes = write_to_vec(&rows);
    let text = String::from_utf8(bytes.clone()).unwrap();

    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t_s,port,setpoint_deg,setpoint_dps,angle_deg,speed_dps,pwm_pct,actual_pwm_pct,\
         battery_v,kp,ki,kd,hold,event"
    );
    assert_eq!(
        lines.next().unwrap(),
        "0,A,90,,12.5,300.25,42,40,8.1,0.8,0.05,0.02,0,step"
    );
    assert_eq!(
        lines.next().unwrap(),
        "0.30000000000000004,B,,-720,-1234.567,-0.001,-100,-99.5,8.1,,,,1,\
         \"gains, kp=1, \"\"quoted\"\"\""
    );
    assert_eq!(text.lines().count(), 4);

    let back = read_log_from(&bytes[..], Path::new("mem.csv")).unwrap();
    assert_eq!(back, rows);
    assert_eq!(back[1].t_s.to_bits(), (0.1f64 + 0.2).to_bits());
    assert_eq!(back[2].t_s.to_bits(), (1.0f64 / 3.0).to_bits());
    assert_eq!(back[2].battery_v, f64::MIN_POSITIVE);
    assert_eq!(back[1].event, "gains, kp=1, \"quoted\"");

    // Identical input gives byte-identical output.
    assert_eq!(write_to_vec(&rows), bytes);
}

#[test]
fn round_trip_through_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub/dir/run.csv");
    let rows = samples();
    let mut w = DatalogWriter::create(&path).unwrap();
    for s in &rows {
        w.write(s).unwrap();
    }
    w.flush().unwrap();
    assert_eq!(w.rows(), 3);
    assert_eq!(w.path(), path);
    drop(w.finish().unwrap());
    assert_eq!(read_log(&path).unwrap(), rows);
}

#[test]
fn header_only_file_reads_as_no_samples() {
    let bytes = write_to_vec(&[]);
    assert_eq!(String::from_utf8(bytes.clone()).unwrap(), header() + "\n");
    assert!(
        read_log_from(&bytes[..], Path::new("h.csv"))
            .unwrap()
            .is_empty()
    );
}

#[test]
fn writer_refuses_non_finite_values() {
    let mut w = DatalogWriter::new(Vec::new(), "nan.csv").unwrap();
    w.write(&sample(0.0, Port::A)).unwrap();
    let mut bad = sample(0.02, Port::A);
    bad.speed_dps = f64::NAN;
    let err = w.write(&bad).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, DatalogError::NonFinite { line: 3, .. }),
        "{msg}"
    );
    assert!(msg.contains("nan.csv"), "{msg}");
    assert!(msg.contains("speed_dps"), "{msg}");
    assert_eq!(w.rows(), 1);
    // Nothing of the refused row reached the output: the file still reads back.
    let bytes = w.finish().unwrap();
    assert_eq!(
        read_str(std::str::from_utf8(&bytes).unwrap(), "nan.csv")
            .unwrap()
            .len(),
        1
    );
}

#[test]
fn create_never_overwrites() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("keep.csv");
    fs::write(&path, "precious data\n").unwrap();

    let err = DatalogWriter::create(&path).unwrap_err();
    assert!(matches!(err, DatalogError::Exists { .. }), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("keep.csv"), "{msg}");
    assert!(msg.contains("already exists"), "{msg}");
    assert_eq!(fs::read_to_string(&path).unwrap(), "precious data\n");
}

#[test]
fn create_timestamped_gives_distinct_paths() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let (p1, mut w1) = create_timestamped(&logs, "position").unwrap();
    let (p2, w2) = create_timestamped(&logs, "position").unwrap();
    let (p3, w3) = create_timestamped(&logs, "position").unwrap();
    assert_ne!(p1, p2);
    assert_ne!(p2, p3);
    assert_ne!(p1, p3);
    assert_eq!(w1.path(), p1);
    assert_eq!(w2.path(), p2);

    let name = p1.file_name().unwrap().to_str().unwrap().to_string();
    // e.g. 20261212T113005Z_position.csv
    assert_eq!(name.len(), "20261212T113005Z_position.csv".len(), "{name}");
    assert!(name.ends_with("Z_position.csv"), "{name}");
    assert_eq!(&name[8..9], "T", "{name}");
    assert!(name[..8].chars().all(|c| c.is_ascii_digit()), "{name}");
    assert!(name[9..15].chars().all(|c| c.is_ascii_digit()), "{name}");
    assert_eq!(p1.parent().unwrap(), logs);

    // If all three were made in the same second, the suffixes are _2 and _3.
    let stem1 = p1.file_stem().unwrap().to_str().unwrap();
    if p2.file_stem().unwrap().to_str().unwrap().starts_with(stem1) {
        assert_eq!(p2, logs.join(format!("{stem1}_2.csv")));
    }

    // Each is a fresh file with its own header, and writing one does not touch another.
    w1.write(&sample(0.0, Port::A)).unwrap();
    w1.finish().unwrap();
    drop((w2, w3));
    assert_eq!(read_log(&p1).unwrap().len(), 1);
    assert_eq!(read_log(&p2).unwrap().len(), 0);
    assert_eq!(read_log(&p3).unwrap().len(), 0);

    // A hostile experiment name cannot escape the directory.
    let (p4, _w4) = create_timestamped(&logs, "../evil/name").unwrap();
    assert_eq!(p4.parent().unwrap(), logs);
    assert!(
        p4.to_str().unwrap().ends_with("Z__evil_name.csv"),
        "{}",
        p4.display()
    );
}

#[test]
fn missing_column_is_named() {
    let text = "t_s,port,setpoint_deg,angle_deg,speed_dps,pwm_pct,actual_pwm_pct,battery_v,\
                kp,ki,kd,event\n1,A,,2,3,4,5,6,,,,\n";
    let err = read_str(text, "short.csv").unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, DatalogError::MissingColumns { .. }), "{msg}");
    assert!(msg.contains("short.csv"), "{msg}");
    assert!(msg.contains("line 1"), "{msg}");
    assert!(msg.contains("'setpoint_dps'"), "{msg}");
    assert!(msg.contains("'hold'"), "{msg}");
    assert!(!msg.contains("'t_s'"), "{msg}");
}

#[test]
fn non_number_names_file_line_column_and_text() {
    let text = format!("{}\n{}\n{}\n", header(), row("0"), row("0.02x"));
    let err = read_str(&text, "logs/bad.csv").unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, DatalogError::BadNumber { line: 3, .. }),
        "{msg}"
    );
    assert!(msg.contains("bad.csv"), "{msg}");
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("t_s"), "{msg}");
    assert!(msg.contains("0.02x"), "{msg}");

    // A non-number in another column, in a file with reordered columns.
    let text = "battery_v,t_s,port,setpoint_deg,setpoint_dps,angle_deg,speed_dps,pwm_pct,\
                actual_pwm_pct,kp,ki,kd,hold,event\n\
                8.1,0,A,,,1,2,3,4,,,,0,\n\
                8.1,0.02,A,,,1,fast,3,4,,,,0,\n";
    let msg = read_str(text, "reorder.csv").unwrap_err().to_string();
    assert!(msg.contains("reorder.csv"), "{msg}");
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("speed_dps"), "{msg}");
    assert!(msg.contains("'fast'"), "{msg}");
}

#[test]
fn non_finite_and_empty_required_numbers_are_rejected() {
    for bad in ["NaN", "inf", "-inf", "infinity"] {
        let text = format!("{}\n{}\n", header(), row(bad));
        let msg = read_str(&text, "nf.csv").unwrap_err().to_string();
        assert!(msg.contains("line 2"), "{msg}");
        assert!(msg.contains("not a finite number"), "{msg}");
        assert!(msg.contains(bad), "{msg}");
    }
    let text = format!("{}\n{}\n{}\n", header(), row("0"), row(""));
    let err = read_str(&text, "hole.csv").unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, DatalogError::MissingValue { line: 3, .. }),
        "{msg}"
    );
    assert!(msg.contains("hole.csv"), "{msg}");
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("t_s"), "{msg}");
}

#[test]
fn empty_file_is_an_error() {
    for text in ["", "\n", "\n\n"] {
        let err = read_str(text, "empty.csv").unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, DatalogError::Empty { .. }), "{text:?}: {msg}");
        assert!(msg.contains("empty.csv"), "{msg}");
        assert!(msg.contains("empty"), "{msg}");
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("zero.csv");
    fs::write(&path, "").unwrap();
    let msg = read_log(&path).unwrap_err().to_string();
    assert!(msg.contains("zero.csv") && msg.contains("empty"), "{msg}");
}

#[test]
fn truncated_last_line_is_left_out_with_a_warning() {
    let text = format!(
        "{}\n{}\n{}\n{}\n0.06,A,90,,10,2",
        header(),
        row("0"),
        row("0.02"),
        row("0.04")
    );
    let read = read_log_from_checked(text.as_bytes(), Path::new("crash.csv")).unwrap();
    assert_eq!(read.samples.len(), 3);
    assert_eq!(read.warnings.len(), 1);
    let ReadWarning::CutLastRow { line, .. } = &read.warnings[0];
    assert_eq!(*line, 5);
    assert_eq!(
        read.warnings[0].to_string(),
        "crash.csv: line 5: the last row is cut short (the run was interrupted?): left out \
         (6 of 14 fields)"
    );
    // The old entry point reads the same rows.
    assert_eq!(read_str(&text, "crash.csv").unwrap(), read.samples);

    // Cut after the comma of the hold column: it still has 14 fields, but no hold.
    let text = format!(
        "{}\n{}\n0.02,A,90,,10,20,30,31,8.1,1,0,0.5,,",
        header(),
        row("0")
    );
    let read = read_log_from_checked(text.as_bytes(), Path::new("c.csv")).unwrap();
    assert_eq!(read.samples.len(), 1);
    assert!(
        read.warnings[0].to_string().contains("line 3")
            && read.warnings[0].to_string().contains("'hold'"),
        "{}",
        read.warnings[0]
    );

    // A short row that is not the last, or a last one that ends with a line break, is
    // an error as before.
    let text = format!(
        "{}\n{}\n0.06,A,90,,10,2\n{}\n",
        header(),
        row("0"),
        row("0.08")
    );
    let err = read_str(&text, "crash.csv").unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(
            err,
            DatalogError::FieldCount {
                line: 3,
                expected: 14,
                found: 6,
                ..
            }
        ),
        "{msg}"
    );
    assert_eq!(
        msg,
        "crash.csv: line 3: expected 14 fields (as in the header), found 6"
    );
    let text = format!("{}\n{}\n0.06,A,90,,10,2\n", header(), row("0"));
    assert!(read_str(&text, "crash.csv").is_err());

    // Too many fields is reported the same way.
    let text = format!("{}\n{},extra\n", header(), row("0"));
    let msg = read_str(&text, "long.csv").unwrap_err().to_string();
    assert!(msg.contains("line 2") && msg.contains("expected 14") && msg.contains("found 15"));
}

#[test]
fn bad_port_and_bad_hold() {
    let text = format!(
        "{}\n{}\n0.02,D,90,,10,20,30,31,8.1,1,0,0.5,0,\n",
        header(),
        row("0")
    );
    let err = read_str(&text, "port.csv").unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, DatalogError::BadPort { line: 3, .. }),
        "{msg}"
    );
    assert!(msg.contains("port.csv") && msg.contains("line 3"), "{msg}");
    assert!(msg.contains("'port'") && msg.contains("'D'"), "{msg}");

    let text = format!("{}\n0,A,90,,10,20,30,31,8.1,1,0,0.5,yes,\n", header());
    let err = read_str(&text, "hold.csv").unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, DatalogError::BadFlag { line: 2, .. }),
        "{msg}"
    );
    assert!(msg.contains("'hold'") && msg.contains("'yes'"), "{msg}");
}

#[test]
fn lenient_input_pandas_excel_style() {
    // Extra columns (pandas index), columns reordered, spaces around fields, TRUE/false for
    // hold, a UTF-8 BOM and CRLF line ends (Excel), a blank line.
    let text = "\u{feff} idx , event ,hold,kd,ki,kp,battery_v,actual_pwm_pct,pwm_pct,speed_dps,\
                angle_deg,setpoint_dps,setpoint_deg,port,t_s\r\n\
                0, step , TRUE ,,,, 7.9 ,1,2,3,4,,, b , 0.5 \r\n\
                \r\n\
                1,,false,0.1,0.2,0.3,7.8,-1,-2,-3,-4,50,,C,1.5e0\r\n";
    let got = read_str(text, "pandas.csv").unwrap();
    assert_eq!(got.len(), 2);
    assert_eq!(
        got[0],
        Sample {
            t_s: 0.5,
            port: Port::B,
            setpoint_deg: None,
            setpoint_dps: None,
            angle_deg: 4.0,
            speed_dps: 3.0,
            pwm_pct: 2.0,
            actual_pwm_pct: 1.0,
            battery_v: 7.9,
            kp: None,
            ki: None,
            kd: None,
            hold: true,
            event: "step".to_string(),
        }
    );
    assert_eq!(got[1].t_s, 1.5);
    assert_eq!(got[1].port, Port::C);
    assert_eq!(got[1].setpoint_dps, Some(50.0));
    assert_eq!(
        (got[1].kp, got[1].ki, got[1].kd),
        (Some(0.3), Some(0.2), Some(0.1))
    );
    assert!(!got[1].hold);
}

#[test]
fn line_numbers_count_physical_lines() {
    // An event with an embedded newline occupies two lines; the next row's line is 4.
    let mut a = sample(0.0, Port::A);
    a.event = "two\nlines".to_string();
    let mut text = String::from_utf8(write_to_vec(&[a])).unwrap();
    text.push_str(&row("oops"));
    text.push('\n');
    let msg = read_str(&text, "nl.csv").unwrap_err().to_string();
    assert!(msg.contains("line 4"), "{msg}");
}

#[test]
fn duplicate_column_is_an_error() {
    let text = format!("{},angle_deg\n", header());
    let msg = read_str(&text, "dup.csv").unwrap_err().to_string();
    assert!(
        msg.contains("dup.csv") && msg.contains("angle_deg"),
        "{msg}"
    );
}

#[test]
fn missing_file_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nope.csv");
    let err = read_log(&path).unwrap_err();
    assert!(matches!(err, DatalogError::Io { .. }));
    assert!(err.to_string().contains("nope.csv"), "{err}");
}

#[test]
fn sidecar_path_replaces_extension() {
    assert_eq!(
        sidecar_path(Path::new("logs/20261212T113005Z_position.csv")),
        PathBuf::from("logs/20261212T113005Z_position.json")
    );
    assert_eq!(sidecar_path(Path::new("x.csv")), PathBuf::from("x.json"));
    assert_eq!(
        sidecar_path(Path::new("noext")),
        PathBuf::from("noext.json")
    );
}

#[test]
fn sidecar_round_trip_and_never_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let json = sidecar_path(&csv);

    let mut s = Sidecar::new("position", "sim", 20.0, false);
    assert_eq!(s.format, SIDECAR_FORMAT);
    assert_eq!(s.format, "nxtscope-datalog/1");
    assert_eq!(s.nxtscope_version, env!("CARGO_PKG_VERSION"));
    assert!(
        humantime::parse_rfc3339(&s.created_utc).is_ok(),
        "{}",
        s.created_utc
    );
    s.profile = Some("nxt-9842".to_string());
    s.seed = Some(u64::MAX);
    s.ports = vec![Port::A, Port::C];
    s.params = serde_json::json!({"kp": 0.8, "ki": 0.05, "kd": 0.02, "setpoint_deg": 90.0});
    s.results = serde_json::json!({"overshoot_pct": 12.5, "rise_time_s": 0.31});

    write_sidecar(&json, &s).unwrap();
    let text = fs::read_to_string(&json).unwrap();
    assert!(
        text.contains("\n  \"format\": \"nxtscope-datalog/1\""),
        "{text}"
    );
    assert!(
        text.contains("\"ports\": [\n    \"A\",\n    \"C\"\n  ]"),
        "{text}"
    );
    assert_eq!(read_sidecar(&json).unwrap(), s);

    let err = write_sidecar(&json, &Sidecar::new("speed", "sim", 10.0, true)).unwrap_err();
    assert!(matches!(err, DatalogError::Exists { .. }), "{err}");
    assert_eq!(fs::read_to_string(&json).unwrap(), text);
}

#[test]
fn bad_sidecars_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("broken.json");
    fs::write(&p, "{\"format\": \"nxtscope-datalog/1\",").unwrap();
    let err = read_sidecar(&p).unwrap_err();
    assert!(matches!(err, DatalogError::Json { .. }), "{err}");
    assert!(err.to_string().contains("broken.json"), "{err}");

    let p = dir.path().join("future.json");
    let mut s = Sidecar::new("position", "sim", 20.0, false);
    s.format = "nxtscope-datalog/2".to_string();
    write_sidecar(&p, &s).unwrap();
    let msg = read_sidecar(&p).unwrap_err().to_string();
    assert!(
        msg.contains("future.json") && msg.contains("written by a newer nxtscope (format 2)"),
        "{msg}"
    );
    // A format that is not a newer one of ours is named as it is.
    let p = dir.path().join("other.json");
    let mut s = Sidecar::new("position", "sim", 20.0, false);
    s.format = "something-else".to_string();
    write_sidecar(&p, &s).unwrap();
    let msg = read_sidecar(&p).unwrap_err().to_string();
    assert!(
        msg.contains("unsupported sidecar format 'something-else'"),
        "{msg}"
    );
}

#[test]
fn error_is_send_sync_static() {
    fn check<T: std::error::Error + Send + Sync + 'static>() {}
    check::<DatalogError>();
    // And at run time: a real error made on another thread, handed back as the boxed
    // `dyn Error + Send + Sync` an application passes around, comes back whole: the same
    // variant (downcast), the message naming the file, and the cause in its source chain.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cut.json");
    fs::write(&p, "{\"format\": \"nxtscope-datalog/1\",").unwrap();
    let boxed: Box<dyn std::error::Error + Send + Sync + 'static> =
        std::thread::spawn(move || -> Box<dyn std::error::Error + Send + Sync> {
            read_sidecar(&p).unwrap_err().into()
        })
        .join()
        .unwrap();
    let msg = boxed.to_string();
    assert!(
        msg.contains("cut.json") && msg.contains("invalid sidecar JSON"),
        "{msg}"
    );
    let cause = boxed
        .source()
        .expect("the JSON error as the source")
        .to_string();
    assert!(cause.contains("EOF"), "{cause}");
    let err = boxed
        .downcast::<DatalogError>()
        .expect("still a DatalogError");
    assert!(matches!(*err, DatalogError::Json { .. }), "{err}");
}

#[test]
fn a_setpoint_step_moves_the_set_point_away_from_the_motor() {
    let mut s = sample(0.5, Port::A);
    s.event = "step".to_string();
    s.angle_deg = 0.0;
    s.setpoint_deg = Some(500.0);
    assert!(s.is_setpoint_step(), "0° → 500°");
    // A loop that starts holding where the motor is (the TUI after a procedure).
    s.angle_deg = 503.0;
    s.setpoint_deg = Some(503.0);
    assert!(!s.is_setpoint_step());
    // Within the encoder's 1°, not a step; 2° is one.
    s.setpoint_deg = Some(504.0);
    assert!(!s.is_setpoint_step());
    s.setpoint_deg = Some(505.0);
    assert!(s.is_setpoint_step());
    // Only at a `step` event.
    s.event = "gains".to_string();
    assert!(!s.is_setpoint_step());
}
