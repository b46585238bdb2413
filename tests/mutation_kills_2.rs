//! Tests that kill the mutants `cargo mutants` found surviving in the files of
//! docs/mutants-2.md (datalog, the simulator, the experiments). Grouped by the source file
//! the mutants are in; each test says which mutant(s) it kills, and where its expected
//! numbers come from (a closed form, the control reference, a hand computation), never
//! from the program's own output.

// ---------------------------------------------------------------------------------------
// src/datalog.rs
// Expected values come from the format the module documents (the header is `COLUMNS`
// joined by commas, numbers in Rust's shortest round-trip form, an empty cell for `None`,
// `hold` as 0/1), the limits in `datalog::limits` (inclusive bounds), and byte counts
// worked out by hand in the comments.
// ---------------------------------------------------------------------------------------

mod datalog {
    use std::cell::RefCell;
    use std::fs;
    use std::io::{self, Write};
    use std::path::Path;
    use std::rc::Rc;

    use nxtscope::backend::Port;
    use nxtscope::datalog::{
        COLUMNS, DatalogError, DatalogWriter, ReadWarning, Sample, Sidecar, check_free,
        compact_utc_now, create_timestamped, read_log, read_log_from, read_log_from_checked,
        read_regular_file, read_sidecar, write_sidecar,
    };

    /// The header line: the 14 names (3+4+12+12+9+9+7+14+9+2+2+2+4+5 = 94 characters)
    /// and 13 commas, then the line break: 108 bytes.
    const HEADER_LEN: usize = 108;

    /// A row whose bytes are known: `1.5,A,,,2,3,4,5,8,,,,0,` and a line break — 23
    /// characters + 1 = 24 bytes (14 fields, the last one, `event`, empty).
    const ROW: &str = "1.5,A,,,2,3,4,5,8,,,,0,\n";

    fn simple() -> Sample {
        Sample {
            t_s: 1.5,
            port: Port::A,
            setpoint_deg: None,
            setpoint_dps: None,
            angle_deg: 2.0,
            speed_dps: 3.0,
            pwm_pct: 4.0,
            actual_pwm_pct: 5.0,
            battery_v: 8.0,
            kp: None,
            ki: None,
            kd: None,
            hold: false,
            event: String::new(),
        }
    }

    /// A writer whose bytes can be looked at while the datalog writer holds it, which
    /// takes at most `capacity` bytes in all and at most `per_call` bytes a call, fails
    /// (or returns `Ok(0)` when `zero`) once full, and fails once with `Interrupted` on
    /// the first call when `interrupt`.
    #[derive(Clone)]
    struct Sink {
        bytes: Rc<RefCell<Vec<u8>>>,
        capacity: usize,
        per_call: usize,
        zero: bool,
        interrupt: Rc<RefCell<bool>>,
    }

    impl Sink {
        fn new(capacity: usize) -> Sink {
            Sink {
                bytes: Rc::new(RefCell::new(Vec::new())),
                capacity,
                per_call: usize::MAX,
                zero: false,
                interrupt: Rc::new(RefCell::new(false)),
            }
        }
        fn len(&self) -> usize {
            self.bytes.borrow().len()
        }
        fn text(&self) -> String {
            String::from_utf8(self.bytes.borrow().clone()).unwrap()
        }
    }

    impl Write for Sink {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if std::mem::take(&mut *self.interrupt.borrow_mut()) {
                return Err(io::Error::from(io::ErrorKind::Interrupted));
            }
            let room = self.capacity - self.len();
            if room == 0 && !buf.is_empty() {
                return if self.zero {
                    Ok(0)
                } else {
                    Err(io::Error::other("disk full"))
                };
            }
            let n = buf.len().min(room).min(self.per_call);
            self.bytes.borrow_mut().extend_from_slice(&buf[..n]);
            Ok(n)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    fn header() -> String {
        COLUMNS.join(",")
    }

    fn read(text: &str) -> Result<Vec<Sample>, DatalogError> {
        read_log_from(text.as_bytes(), Path::new("m.csv"))
    }

    /// A standard-header file whose one row has `value` in column `col`.
    fn one_row_with(col: usize, value: &str) -> String {
        let mut cells: Vec<String> = "1.5,A,,,2,3,4,5,8,,,,0,"
            .split(',')
            .map(str::to_string)
            .collect();
        cells[col] = value.to_string();
        format!("{}\n{}\n", header(), cells.join(","))
    }

    fn with(col: &str, v: f64) -> Sample {
        let mut s = simple();
        match col {
            "t_s" => s.t_s = v,
            "setpoint_deg" => s.setpoint_deg = Some(v),
            "setpoint_dps" => s.setpoint_dps = Some(v),
            "angle_deg" => s.angle_deg = v,
            "speed_dps" => s.speed_dps = v,
            "pwm_pct" => s.pwm_pct = v,
            "actual_pwm_pct" => s.actual_pwm_pct = v,
            "battery_v" => s.battery_v = v,
            "kp" => s.kp = Some(v),
            "ki" => s.ki = Some(v),
            "kd" => s.kd = Some(v),
            _ => unreachable!(),
        }
        s
    }

    /// The limits of `datalog::limits`, each inclusive, with the value just beyond.
    const LIMITS: [(&str, f64, f64); 14] = [
        ("t_s", 1e9, 1.000001e9),
        ("t_s", -1e9, -1.000001e9),
        ("setpoint_deg", 1e9, 1.000001e9),
        ("angle_deg", -1e9, -1.000001e9),
        ("setpoint_dps", 1e6, 1.000001e6),
        ("speed_dps", -1e6, -1.000001e6),
        ("pwm_pct", 100.0, 100.5),
        ("actual_pwm_pct", -100.0, -100.5),
        ("battery_v", 1000.0, 1000.5),
        ("battery_v", 0.0, -0.5),
        ("kp", 1e6, 1.000001e6),
        ("ki", -1e6, -1.000001e6),
        ("kd", 1e6, 1.000001e6),
        ("kd", -1e6, -1.000001e6),
    ];

    /// Kills the mutants of `out_of_range` (`None`, `Some("")`, `Some("xyzzy")`, every
    /// deleted arm, `<=` → `>`, the deleted `!`): each limit of `datalog::limits` is
    /// inclusive for the writer and the reader, and one step beyond it is refused, named.
    #[test]
    fn every_limit_is_inclusive_and_one_step_beyond_is_refused() {
        for (col, at, beyond) in LIMITS {
            let idx = COLUMNS.iter().position(|c| *c == col).unwrap();
            let mut w = DatalogWriter::new(Vec::new(), "w.csv").unwrap();
            w.write(&with(col, at))
                .unwrap_or_else(|e| panic!("{col} = {at}: {e}"));
            let e = w.write(&with(col, beyond)).unwrap_err();
            match e {
                DatalogError::OutOfRange { column, limit, .. } => {
                    assert_eq!(column, col);
                    assert!(!limit.is_empty() && limit != "xyzzy", "{limit}");
                }
                other => panic!("{col} = {beyond}: {other}"),
            }
            let ok = read(&one_row_with(idx, &format!("{at}"))).unwrap();
            assert_eq!(ok.len(), 1, "{col} = {at}");
            match read(&one_row_with(idx, &format!("{beyond}"))).unwrap_err() {
                DatalogError::OutOfRange { column, line, .. } => {
                    assert_eq!((column, line), (col, 2));
                }
                other => panic!("{col} = {beyond}: {other}"),
            }
        }
    }

    /// Kills `replace > with >=` and `- with +`, `- with /` in `is_setpoint_step`: the
    /// set-point must be *more* than 1° from the angle. sp 11 vs angle 10: exactly 1°, not
    /// a step; sp 5 vs 4.5: 0.5° (the mutants' 9.5 and 1.11 would be steps); sp −10 vs
    /// 10: 20° away, a step (the `+` mutant's 0 is not).
    #[test]
    fn a_step_is_more_than_one_degree_away() {
        let step = |sp: f64, angle: f64| {
            let mut s = simple();
            s.event = "step".into();
            s.setpoint_deg = Some(sp);
            s.angle_deg = angle;
            s.is_setpoint_step()
        };
        assert!(!step(11.0, 10.0));
        assert!(!step(5.0, 4.5));
        assert!(step(-10.0, 10.0));
        assert!(step(11.5, 10.0));
    }

    /// Kills `LineAt::fmt -> Ok(())` and `delete !` in `csv_err`: invalid UTF-8 in row 2
    /// is a CSV error (not an I/O error) whose message names line 2.
    #[test]
    fn invalid_utf8_is_a_csv_error_naming_its_line() {
        let mut bytes = format!("{}\n", header()).into_bytes();
        bytes.extend_from_slice(b"1.5,A,,,2,3,4,5,8,,,,0,\xff\xfe\n");
        let e = read_log_from(&bytes[..], Path::new("u.csv")).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, DatalogError::Csv { .. }), "{msg}");
        assert!(msg.starts_with("u.csv: line 2: "), "{msg}");
    }

    /// Kills `quote_list -> String::new()` / `"xyzzy"`: the missing columns are listed
    /// quoted, comma-separated, in `COLUMNS`' order.
    #[test]
    fn missing_columns_are_quoted_in_order() {
        let text = format!("{}\n", COLUMNS[..9].join(","));
        let msg = read(&text).unwrap_err().to_string();
        assert!(msg.ends_with("'kp', 'ki', 'kd', 'hold', 'event'"), "{msg}");
    }

    /// Kills the mutants of `check_free` (`Ok(())`, the symlink guard `true`/`false`, the
    /// `NotFound` guard `true`/`false`, `==` → `!=`): nothing there is free; a file is
    /// `Exists`; a dangling link is `Symlink`; a path under a file (ENOTDIR) is an I/O
    /// error.
    #[test]
    fn check_free_tells_what_is_in_the_way() {
        let dir = tempfile::tempdir().unwrap();
        let free = dir.path().join("free.csv");
        check_free(&free).unwrap();
        let file = dir.path().join("file.csv");
        fs::write(&file, "x").unwrap();
        assert!(matches!(
            check_free(&file),
            Err(DatalogError::Exists { .. })
        ));
        let link = dir.path().join("link.csv");
        std::os::unix::fs::symlink(dir.path().join("nowhere"), &link).unwrap();
        assert!(matches!(
            check_free(&link),
            Err(DatalogError::Symlink { .. })
        ));
        assert!(matches!(
            check_free(&file.join("under")),
            Err(DatalogError::Io { .. })
        ));
        // The writer refuses the same way.
        assert!(matches!(
            DatalogWriter::create(&link),
            Err(DatalogError::Symlink { .. })
        ));
    }

    /// Kills `== AlreadyExists` → `!=` in `create_new_file`: an open that fails for
    /// another reason is that I/O error, not `Exists`. `x.csv/` (a trailing slash) is free
    /// to `lstat` (ENOENT) but cannot be created as a file (Linux: EISDIR).
    #[test]
    fn another_open_error_is_an_io_error() {
        let dir = tempfile::tempdir().unwrap();
        let mut p = dir.path().join("x.csv").into_os_string();
        p.push("/");
        let r = DatalogWriter::create(Path::new(&p));
        assert!(matches!(r, Err(DatalogError::Io { .. })), "{r:?}");
    }

    /// Kills `delete !` in `create_new_file`: missing parent folders are made.
    #[test]
    fn create_makes_the_parent_folders() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a/b/c.csv");
        let w = DatalogWriter::create(&path).unwrap();
        drop(w);
        assert_eq!(
            fs::read_to_string(&path).unwrap(),
            format!("{}\n", header())
        );
    }

    /// Kills the mutants of `PENDING_LIMIT` (`8 * 1024` → `8 + 1024`, `8 / 1024`) and of
    /// the flush condition (`>= PENDING_LIMIT` → `<`, the `||` → `&&`, `elapsed() >=` →
    /// `<`): without `flush_every_row`, rows of 24 bytes stay buffered until 8192 bytes
    /// are: 8192 / 24 = 341.3, so after 341 rows (8184 bytes) the sink holds the header
    /// alone, and the 342nd (8208 bytes) hands them all over. (Well under the second the
    /// time flush waits.)
    #[test]
    fn rows_are_buffered_until_8_kib() {
        let sink = Sink::new(usize::MAX);
        let mut w = DatalogWriter::new(sink.clone(), "b.csv").unwrap();
        assert!(!w.flush_every_row());
        assert_eq!(sink.len(), HEADER_LEN);
        for _ in 0..341 {
            w.write(&simple()).unwrap();
        }
        assert_eq!(sink.len(), HEADER_LEN);
        w.write(&simple()).unwrap();
        assert_eq!(sink.len(), HEADER_LEN + 342 * 24);
        assert_eq!(w.rows(), 342);
    }

    /// Kills `set_flush_every_row -> ()`, `flush_every_row -> false/true`, and the
    /// `flush_every_row ||` → `&&`: with it on, each row reaches the sink at once.
    #[test]
    fn flush_every_row_hands_each_row_over() {
        let sink = Sink::new(usize::MAX);
        let mut w = DatalogWriter::new(sink.clone(), "e.csv").unwrap();
        w.set_flush_every_row(true);
        assert!(w.flush_every_row());
        w.write(&simple()).unwrap();
        assert_eq!(sink.len(), HEADER_LEN + 24);
        assert_eq!(&sink.text()[HEADER_LEN..], ROW);
        w.set_flush_every_row(false);
        assert!(!w.flush_every_row());
    }

    /// Kills `elapsed() >= FLUSH_INTERVAL` → `<` from the other side: a row written more
    /// than a second after the last flush is handed over with the rows before it.
    #[test]
    fn a_second_later_the_rows_are_handed_over() {
        let sink = Sink::new(usize::MAX);
        let mut w = DatalogWriter::new(sink.clone(), "s.csv").unwrap();
        w.write(&simple()).unwrap();
        assert_eq!(sink.len(), HEADER_LEN);
        std::thread::sleep(std::time::Duration::from_millis(1100));
        w.write(&simple()).unwrap();
        assert_eq!(sink.len(), HEADER_LEN + 2 * 24);
    }

    /// Kills `<impl Debug for DatalogWriter>::fmt -> Ok(())`.
    #[test]
    fn the_writer_debugs_with_its_path() {
        let w = DatalogWriter::new(Vec::new(), "dbg.csv").unwrap();
        let text = format!("{w:?}");
        assert!(
            text.contains("DatalogWriter") && text.contains("dbg.csv"),
            "{text}"
        );
    }

    /// Kills `+ 2` → `- 2` / `* 2` in `write`'s line: the refused row's line is the
    /// header's 1 + the rows before + 1, i.e. 3 after one row.
    #[test]
    fn a_refused_row_names_its_line() {
        let mut w = DatalogWriter::new(Vec::new(), "l.csv").unwrap();
        w.write(&simple()).unwrap();
        match w.write(&with("speed_dps", f64::NAN)).unwrap_err() {
            DatalogError::NonFinite { line, column, .. } => {
                assert_eq!((line, column), (3, "speed_dps"))
            }
            other => panic!("{other}"),
        }
        assert_eq!(w.rows(), 1);
    }

    /// Kills `== with !=` in `text_field`: a quote inside a quoted cell is doubled (RFC
    /// 4180): `say "hi", ok` is written `"say ""hi"", ok"`.
    #[test]
    fn quotes_in_an_event_are_doubled() {
        let mut s = simple();
        s.event = "say \"hi\", ok".into();
        let mut w = DatalogWriter::new(Vec::new(), "q.csv").unwrap();
        w.write(&s).unwrap();
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        assert!(
            text.ends_with("1.5,A,,,2,3,4,5,8,,,,0,\"say \"\"hi\"\", ok\"\n"),
            "{text}"
        );
    }

    /// Kills the `Interrupted` guard (`false`: an error; `true`/`!=`: every error is
    /// retried, an endless loop) and `done += n` → `-=`/`*=`: a writer that is
    /// interrupted once and then takes 7 bytes a call still gets every byte, in order.
    #[test]
    fn interrupted_and_short_writes_are_resumed() {
        let mut sink = Sink::new(usize::MAX);
        sink.per_call = 7;
        *sink.interrupt.borrow_mut() = true;
        let mut w = DatalogWriter::new(sink.clone(), "i.csv").unwrap();
        w.set_flush_every_row(true);
        w.write(&simple()).unwrap();
        w.write(&simple()).unwrap();
        assert_eq!(sink.text(), format!("{}\n{ROW}{ROW}", header()));
    }

    /// Kills `rows_written += whole` (after a success) → `-=`/`*=`, `partition_point(end
    /// <= done)` → `>`, and the `Kept` display: one row is flushed whole; the next fails
    /// after 5 of its 24 bytes. The file holds 1 whole row (line 2), line 3 was not
    /// written, and a writer that is not a file cannot be cut back.
    #[test]
    fn a_row_cut_by_a_full_disk_names_its_line() {
        let sink = Sink::new(HEADER_LEN + 24 + 5);
        let mut w = DatalogWriter::new(sink.clone(), "f.csv").unwrap();
        w.set_flush_every_row(true);
        w.write(&simple()).unwrap();
        let e = w.write(&simple()).unwrap_err();
        let msg = e.to_string();
        match e {
            DatalogError::WriteRow {
                line,
                kept_rows,
                cut_failed,
                ..
            } => {
                assert_eq!((line, kept_rows), (3, 1));
                assert!(cut_failed.is_some());
            }
            other => panic!("{other}"),
        }
        assert!(
            msg.contains("could not be cut back to its 1 whole rows"),
            "{msg}"
        );
        assert_eq!(w.rows(), 1);
    }

    /// Kills `whole == 0` → `!=`, `row_ends[whole - 1]` → `+ 1` (out of bounds), and
    /// `done > whole_bytes` → `>=`: two buffered rows, the sink full after the first
    /// exactly: 1 whole row kept, line 3 not written, and nothing to cut.
    #[test]
    fn a_disk_full_at_a_row_boundary_keeps_the_rows_whole() {
        let sink = Sink::new(HEADER_LEN + 24);
        let mut w = DatalogWriter::new(sink.clone(), "g.csv").unwrap();
        w.write(&simple()).unwrap();
        w.write(&simple()).unwrap();
        let e = w.flush().unwrap_err();
        let msg = e.to_string();
        match e {
            DatalogError::WriteRow {
                line,
                kept_rows,
                cut_failed,
                ..
            } => assert_eq!((line, kept_rows, cut_failed), (3, 1, None)),
            other => panic!("{other}"),
        }
        assert!(msg.ends_with("the file keeps its 1 whole rows"), "{msg}");
        assert_eq!(w.rows(), 1);
    }

    /// Kills `+` → `-`/`*` in the failed line (`rows_written + whole + 2`),
    /// `row_ends[whole - 1]` → `whole / 1`, `rows_written += whole` (after a failure) →
    /// `-=`/`*=`, and `bytes_written + whole_bytes` → `-` (108 − 5·24 = 108 − 120 would
    /// underflow): six buffered rows, the sink full 5 bytes into the sixth: rows 1–5
    /// (lines 2–6) are whole, line 7 is not, and the cut is needed.
    #[test]
    fn a_disk_full_inside_a_buffered_row() {
        let sink = Sink::new(HEADER_LEN + 5 * 24 + 5);
        let mut w = DatalogWriter::new(sink.clone(), "h.csv").unwrap();
        for _ in 0..6 {
            w.write(&simple()).unwrap();
        }
        match w.flush().unwrap_err() {
            DatalogError::WriteRow {
                line,
                kept_rows,
                cut_failed,
                ..
            } => {
                assert_eq!((line, kept_rows), (7, 5));
                assert!(cut_failed.is_some());
            }
            other => panic!("{other}"),
        }
        assert_eq!(w.rows(), 5);
    }

    /// A writer that takes nothing (`Ok(0)`) is a `WriteZero` failure, not an endless
    /// loop; a header that cannot be written is line 1 with no row kept.
    #[test]
    fn a_writer_that_takes_nothing_fails_the_header() {
        let mut sink = Sink::new(10);
        sink.zero = true;
        match DatalogWriter::new(sink, "z.csv").unwrap_err() {
            DatalogError::WriteRow {
                line, kept_rows, ..
            } => assert_eq!((line, kept_rows), (1, 0)),
            other => panic!("{other}"),
        }
    }

    /// Kills `Drop::drop -> ()` and `delete !` in it: a writer dropped without `finish`
    /// hands its rows over; and kills `&&` → `||`: one dropped while unwinding does not.
    #[test]
    fn dropping_writes_the_rows_unless_panicking() {
        let sink = Sink::new(usize::MAX);
        {
            let mut w = DatalogWriter::new(sink.clone(), "d.csv").unwrap();
            w.write(&simple()).unwrap();
        }
        assert_eq!(sink.len(), HEADER_LEN + 24);

        let sink = Sink::new(usize::MAX);
        let s2 = sink.clone();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
            let mut w = DatalogWriter::new(s2, "p.csv").unwrap();
            w.write(&simple()).unwrap();
            panic!("on purpose");
        }));
        assert!(r.is_err());
        assert_eq!(sink.len(), HEADER_LEN);
    }

    /// Kills the mutants of `compact_utc_now` (`String::new()`, `"xyzzy"`, `&&` → `||`,
    /// either `!=` → `==`), `sanitize_experiment` and `n == 1` in `create_timestamped`:
    /// the name is `YYYYMMDDTHHMMSSZ` (16 characters, `T` at 8, `Z` at 15, digits
    /// elsewhere), `_`, the experiment with anything but `[A-Za-z0-9._-]` as `_` and no
    /// leading dots, `.csv`; the second of the same second gets `_2`.
    #[test]
    fn timestamped_names() {
        let now = compact_utc_now();
        assert_eq!(now.len(), 16, "{now}");
        for (i, c) in now.chars().enumerate() {
            match i {
                8 => assert_eq!(c, 'T'),
                15 => assert_eq!(c, 'Z'),
                _ => assert!(c.is_ascii_digit(), "{now}"),
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let name = |p: &Path| p.file_name().unwrap().to_string_lossy().into_owned();
        let (p1, _w1) = create_timestamped(dir.path(), " ..a b/c.d-e_fé ").unwrap();
        let n1 = name(&p1);
        assert_eq!(n1.len(), 16 + 1 + "a_b_c.d-e_f_".len() + 4, "{n1}");
        assert!(n1.ends_with("_a_b_c.d-e_f_.csv"), "{n1}");
        let (p2, _w2) = create_timestamped(dir.path(), "").unwrap();
        let (p3, _w3) = create_timestamped(dir.path(), "").unwrap();
        let (n2, n3) = (name(&p2), name(&p3));
        assert!(n2.ends_with("_run.csv"), "{n2}");
        // Within the same second, the second file is `_2` (else a new second: `.csv`).
        assert!(
            n3 == n2.replace(".csv", "_2.csv") || n3.ends_with("Z_run.csv"),
            "{n2} {n3}"
        );
        assert_ne!(n2, n3);
    }

    /// Kills the `AlreadyExists` guard of `temp_beside` (`false`, `==` → `!=`): a
    /// temporary name taken (`.<name>.tmp<pid>_0`) is skipped, the sidecar written.
    #[test]
    fn a_taken_temporary_name_is_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.json");
        let taken = dir
            .path()
            .join(format!(".x.json.tmp{}_0", std::process::id()));
        fs::write(&taken, "in the way").unwrap();
        let s = Sidecar::new("step", "sim", 10.0, false);
        write_sidecar(&path, &s).unwrap();
        assert_eq!(read_sidecar(&path).unwrap(), s);
        assert_eq!(fs::read_to_string(&taken).unwrap(), "in the way");
    }

    /// Kills the `AlreadyExists` guard of `temp_beside` → `true` (every error retried, a
    /// thousand times): a sidecar named with 250 characters is a valid name, but its
    /// temporary name (`.` + 255 + `.tmp<pid>_0`) is longer than the 255 bytes a name may
    /// have: the first error (ENAMETOOLONG) is the one reported.
    #[test]
    fn a_temporary_name_too_long_is_reported_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(format!("{}.json", "s".repeat(245)));
        let s = Sidecar::new("step", "sim", 10.0, false);
        let msg = write_sidecar(&path, &s).unwrap_err().to_string();
        assert!(!msg.contains("no free temporary name"), "{msg}");
        assert!(!path.exists());
    }

    /// Kills the mutants of `file_kind` (`""`, `"xyzzy"`, `||` → `&&`) and `delete !` in
    /// `open_regular`: a folder, a FIFO, a character device and a socket are each named.
    #[test]
    fn what_is_not_a_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let kind = |p: &Path| match read_log(p).unwrap_err() {
            DatalogError::NotRegular { kind, .. } => kind,
            other => panic!("{other}"),
        };
        assert_eq!(kind(dir.path()), "a folder");
        assert_eq!(kind(Path::new("/dev/null")), "a device");
        let fifo = dir.path().join("f");
        let st = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(st.success());
        assert_eq!(kind(&fifo), "a FIFO");
        let sock = dir.path().join("s");
        let _l = std::os::unix::net::UnixListener::bind(&sock).unwrap();
        assert_eq!(kind(&sock), "a socket");
    }

    /// Kills the size checks (`> cap` → `==`, `<`, `>=` in `open_regular` and
    /// `read_capped`, `take(cap + 1)` → `cap - 1`) and `read_regular_file ->
    /// Ok(vec![..])`: a 10-byte file reads whole under a cap of 10; under a cap of 9 it
    /// is too large, its size (10, from the metadata) named.
    #[test]
    fn a_file_of_exactly_the_cap_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ten");
        fs::write(&p, b"0123456789").unwrap();
        assert_eq!(
            read_regular_file(&p, 10, "t", "10 B").unwrap(),
            b"0123456789"
        );
        assert_eq!(
            read_regular_file(&p, 11, "t", "11 B").unwrap(),
            b"0123456789"
        );
        match read_regular_file(&p, 9, "thing", "9 B").unwrap_err() {
            DatalogError::TooLarge {
                size, what, cap, ..
            } => assert_eq!((size, what, cap), (10, "thing", "9 B")),
            other => panic!("{other}"),
        }
        match read_regular_file(&p, 3, "thing", "3 B").unwrap_err() {
            DatalogError::TooLarge { size, .. } => assert_eq!(size, 10),
            other => panic!("{other}"),
        }
    }

    /// Kills the format checks of `read_sidecar` (`> 1` → `>=`, `==`, `<`): format 2 is
    /// newer; `nxtscope-datalog/01` (1, written oddly) and `/0` are not newer, only
    /// unsupported.
    #[test]
    fn sidecar_formats() {
        let dir = tempfile::tempdir().unwrap();
        let s = Sidecar::new("step", "sim", 10.0, false);
        let mut v = serde_json::to_value(&s).unwrap();
        for (i, (format, newer)) in [
            ("nxtscope-datalog/2", Some(2)),
            ("nxtscope-datalog/17", Some(17)),
            ("nxtscope-datalog/01", None),
            ("nxtscope-datalog/0", None),
        ]
        .into_iter()
        .enumerate()
        {
            v["format"] = serde_json::Value::from(format);
            let p = dir.path().join(format!("{i}.json"));
            fs::write(&p, serde_json::to_vec(&v).unwrap()).unwrap();
            match (read_sidecar(&p).unwrap_err(), newer) {
                (DatalogError::SidecarNewer { format: f, .. }, Some(n)) => assert_eq!(f, n),
                (DatalogError::SidecarFormat { found, .. }, None) => assert_eq!(found, format),
                (other, _) => panic!("{format}: {other}"),
            }
        }
    }

    /// Kills `n > 0` → `<` in `LastByte::read` and `buf[n - 1]` → `n + 1`, `n / 1`, and
    /// `!more && !ends_with_newline` → `||`: a bad last row that *does* end with a line
    /// break is an error, not a cut row.
    #[test]
    fn a_bad_last_row_ending_with_a_line_break_is_an_error() {
        let text = format!("{}\n{ROW}1.6,A,,,x,3,4,5,8,,,,0,\n", header());
        let r = read_log_from_checked(text.as_bytes(), Path::new("m.csv"));
        assert!(
            matches!(r, Err(DatalogError::BadNumber { line: 3, .. })),
            "{r:?}"
        );
    }

    /// Kills the first `delete !` in the cut test (`more && ...`): a bad row in the middle
    /// of a file that does not end with a line break is an error.
    #[test]
    fn a_bad_middle_row_is_an_error_whatever_the_end() {
        let text = format!("{}\n1.4,A,,,x,3,4,5,8,,,,0,\n{}", header(), ROW.trim_end());
        let r = read_log_from_checked(text.as_bytes(), Path::new("m.csv"));
        assert!(
            matches!(r, Err(DatalogError::BadNumber { line: 2, .. })),
            "{r:?}"
        );
    }

    /// Kills `delete !` in `cut && !time_error`: a cut-looking last row whose time goes
    /// back is an error (time is checked whatever the end).
    #[test]
    fn a_last_row_going_back_in_time_is_an_error() {
        let text = format!("{}\n{ROW}1.4,A,,,2,3,4,5,8,,,,0,", header());
        let r = read_log_from_checked(text.as_bytes(), Path::new("m.csv"));
        assert!(
            matches!(r, Err(DatalogError::TimeBack { line: 3, .. })),
            "{r:?}"
        );
    }

    /// Kills `cut_reason -> String::new()` / `"xyzzy"`: each kind of cut last row says
    /// what is wrong with it in the words the reader documents.
    #[test]
    fn cut_rows_say_why() {
        let cases = [
            ("1.6,A,,,2", "5 of 14 fields"),
            ("1.6,A,,,,3,4,5,8,,,,0,", "column 'angle_deg' is empty"),
            ("1.6,A,,,zz,3,4,5,8,,,,0,", "column 'angle_deg' holds 'zz'"),
            ("1.6,A,,,2,3,4,5,8,,,,7,", "column 'hold' holds '7'"),
            ("1.6,D,,,2,3,4,5,8,,,,0,", "column 'port' holds 'D'"),
            ("1.6,A,,,2,3,150,5,8,,,,0,", "column 'pwm_pct' holds 150"),
        ];
        for (last, why) in cases {
            let text = format!("{}\n{ROW}{last}", header());
            let r = read_log_from_checked(text.as_bytes(), Path::new("m.csv")).unwrap();
            assert_eq!(r.samples.len(), 1);
            match &r.warnings[..] {
                [ReadWarning::CutLastRow { line, why: w, .. }] => {
                    assert_eq!((*line, w.as_str()), (3, why))
                }
                other => panic!("{last}: {other:?}"),
            }
        }
    }

    /// Kills the `Empty` test's mutants (`||` → `&&`, `&&` → `||`, `== 1` → `!= 1`): a
    /// header of blanks or a byte-order mark only is an empty file; a header of one real
    /// column is a header missing the others.
    #[test]
    fn blank_headers_are_empty_files_and_one_column_is_not() {
        for text in [" \n", "\u{feff}\n", "\u{feff} \n1\n"] {
            assert!(
                matches!(read(text), Err(DatalogError::Empty { .. })),
                "{text:?}"
            );
        }
        match read("t_s\n1\n") {
            Err(DatalogError::MissingColumns { missing, .. }) => assert_eq!(missing.len(), 13),
            other => panic!("{other:?}"),
        }
    }

    /// Kills the time checks of `decode_row` (`t < previous` → `<=`, `==`, `>`; `t -
    /// previous > 86400` → `>=`, `==`, `+`, `/`): equal times pass, increasing times pass,
    /// exactly a day passes, a day and a second does not (86411 − 10 = 86401; the `/`
    /// mutant's 8641.1 would pass), 50000 after 50000 passes (the `+` mutant's 100000
    /// would not).
    #[test]
    fn time_may_stand_still_or_jump_a_day_but_no_more() {
        let rows = |ts: &[&str]| {
            let mut text = format!("{}\n", header());
            for t in ts {
                text.push_str(&format!("{t},A,,,2,3,4,5,8,,,,0,\n"));
            }
            read(&text)
        };
        assert_eq!(rows(&["1", "1", "2"]).unwrap().len(), 3);
        assert_eq!(rows(&["50000", "50000"]).unwrap().len(), 2);
        assert_eq!(rows(&["10", "86410"]).unwrap().len(), 2);
        assert!(matches!(
            rows(&["10", "86411"]),
            Err(DatalogError::TimeJump { line: 3, .. })
        ));
        assert!(matches!(
            rows(&["2", "1"]),
            Err(DatalogError::TimeBack { line: 3, .. })
        ));
    }

    /// Kills the `is_finite` guard → `true` in `Row::opt_number`: `inf` and `NaN` parse
    /// as floats but are not numbers (`BadNumber`, not `OutOfRange`).
    #[test]
    fn inf_and_nan_are_not_numbers() {
        for (col, text) in [(9, "inf"), (10, "NaN"), (0, "-inf")] {
            match read(&one_row_with(col, text)) {
                Err(DatalogError::BadNumber { column, .. }) => assert_eq!(column, COLUMNS[col]),
                other => panic!("{text}: {other:?}"),
            }
        }
    }

    /// Kills the mutants of `Row::flag` (`Ok(true)`, `Ok(false)`, `||` → `&&`, `==` →
    /// `!=`) and `Row::port -> Ok(Default)`: `1`, `true`, `TRUE` hold; `0`, `false`,
    /// `False` do not; port `C` is C.
    #[test]
    fn flags_and_ports() {
        for (text, hold) in [
            ("1", true),
            ("true", true),
            ("TRUE", true),
            ("0", false),
            ("false", false),
            ("False", false),
        ] {
            let s = read(&one_row_with(12, text)).unwrap();
            assert_eq!(s[0].hold, hold, "{text}");
        }
        assert_eq!(read(&one_row_with(1, "C")).unwrap()[0].port, Port::C);
    }
}

// ---------------------------------------------------------------------------------------
// src/backend/sim.rs
// Expected values come from the profiles' documented definitions (paper 001: τ = 0.084 s,
// a held wheel at 60 % of free speed), the firmware's regulation period
// (`REGULATION_PERIOD_MS`, one period every that many 1 ms cycles) and the parser's
// documented rule (finite times, START not negative, END later than START).
// ---------------------------------------------------------------------------------------
mod sim {
    use nxtscope::backend::sim::{
        FirmwareRegulator, HoldInterval, MotorProfile, SimBrick, SimConfig,
    };
    use nxtscope::backend::{Backend, OutputCommand, Port, REGULATION_PERIOD_MS};

    /// The steady open-loop speed at 50 % PWM, free (0..2 s) and held (2..4 s), deg/s.
    fn free_and_held_dps(profile: MotorProfile) -> (f64, f64) {
        let mut sim = SimBrick::new(SimConfig {
            profile,
            holds: vec![(Port::A, "2..4".parse().unwrap())],
            ..SimConfig::default()
        })
        .unwrap();
        sim.set_output(Port::A, &OutputCommand::pwm(50)).unwrap();
        sim.advance_to(1.9).unwrap();
        let free = sim.true_speed_dps(Port::A);
        sim.advance_to(3.9).unwrap();
        (free, sim.true_speed_dps(Port::A))
    }

    /// Kills 116:* (paper001's hold drag, any operator) and 249:28 (`-p - drag` → `-p +
    /// drag` in the one-lag core): held, paper 001's motor runs at 60 % of its free speed,
    /// p/(p + c) = 0.6, as paper 000's does (1.9 s and 3.9 s are > 20 τ after each change).
    #[test]
    fn paper_001_held_runs_at_60_pct_of_free_speed() {
        for profile in [MotorProfile::paper001(), MotorProfile::paper000()] {
            let name = profile.name;
            let (free, held) = free_and_held_dps(profile);
            assert!(free > 100.0, "{name}: {free}");
            assert!((held / free - 0.6).abs() < 1e-3, "{name}: {held} / {free}");
        }
    }

    /// Kills 159:33, 159:55 (`||` → `&&`) and 159:66 (`<` → `<=`, `==`) in
    /// `HoldInterval::from_str`: each condition alone refuses, and START = 0 is allowed.
    #[test]
    fn a_hold_needs_finite_times_from_zero_on() {
        for text in ["1..inf", "inf..5", "-1..2", "NaN..1", "1..NaN"] {
            let e = text.parse::<HoldInterval>().unwrap_err().to_string();
            assert!(
                e.contains("times must be finite and not negative"),
                "{text}: {e}"
            );
        }
        let h: HoldInterval = "0..1".parse().unwrap();
        assert_eq!((h.start_s, h.end_s), (0.0, 1.0));
        let h: HoldInterval = " 0.5 .. 2 ".parse().unwrap();
        assert_eq!((h.start_s, h.end_s), (0.5, 2.0));
    }

    /// Kills 315:25 (`<` → `<=` in `tick_1ms`): the first regulation period runs at the
    /// `REGULATION_PERIOD_MS`-th cycle, not one later, and every that many after.
    #[test]
    fn the_regulator_runs_every_regulation_period() {
        let mut r = FirmwareRegulator::default();
        let ran: Vec<u32> = (1..=3 * REGULATION_PERIOD_MS)
            .filter(|_ms| r.tick_1ms(0, 50).is_some())
            .collect();
        let p = REGULATION_PERIOD_MS;
        assert_eq!(ran, vec![p, 2 * p, 3 * p]);
    }

    /// Kills 305:9 (`restart` → `()`): after a restart at count 1000 the regulator acts as
    /// a fresh one from count 0 (its error, integral and period counter cleared).
    #[test]
    fn a_restarted_regulator_is_a_fresh_one() {
        let mut used = FirmwareRegulator::default();
        for ms in 0..250 {
            used.tick_1ms(ms / 10, 80);
        }
        used.restart(1000);
        let mut fresh = FirmwareRegulator::default();
        for ms in 1..=3 * REGULATION_PERIOD_MS as i32 {
            let a = used.tick_1ms(1000 + ms / 4, 50);
            let b = fresh.tick_1ms(ms / 4, 50);
            assert_eq!(a, b, "{ms} ms after the restart");
        }
    }

    /// The actual PWM and angle every 10 ms for 2 s of `then` after 1 s of `first`,
    /// `then` sent again every `resend_ms` (0: once).
    fn trajectory(first: OutputCommand, then: OutputCommand, resend_ms: u32) -> Vec<(i8, f64)> {
        let mut sim = SimBrick::new(SimConfig::default()).unwrap();
        sim.set_output(Port::A, &first).unwrap();
        sim.advance_to(1.0).unwrap();
        sim.set_output(Port::A, &then).unwrap();
        (1..=200)
            .map(|k| {
                let ms = 10 * k;
                if resend_ms > 0 && ms % resend_ms == 0 {
                    sim.set_output(Port::A, &then).unwrap();
                }
                sim.advance_to(1.0 + f64::from(ms) / 1000.0).unwrap();
                let st = sim.read_port(Port::A).unwrap();
                (st.actual_pwm_pct, sim.true_angle_deg(Port::A))
            })
            .collect()
    }

    /// Kills 490:37 (`==` → `!=` in `apply`'s "was regulated"): the same regulated
    /// command sent again (as a host loop does) leaves the firmware's regulation as it
    /// was; it restarts the regulator only when regulation is switched on.
    #[test]
    fn resending_the_regulated_command_does_not_restart_the_regulator() {
        let speed = OutputCommand::speed_regulated(40);
        let once = trajectory(OutputCommand::COAST, speed, 0);
        let resent = trajectory(OutputCommand::COAST, speed, 50);
        assert_eq!(once, resent);
        // And the regulation did run: the motor moved ~40 counts a period.
        let deg = once.last().unwrap().1 - once[0].1;
        assert!(deg > 0.5 * 40.0 / 0.101 * 1.9, "{deg}°");
    }

    /// Kills 490:13 (`&&` → `||`): a command with the MotorSpeed regulation mode but
    /// without the REGULATED bit does not regulate (`d_output.c` tests the bit), so a
    /// switch from it to real regulation restarts the regulator from the motor's count,
    /// exactly as a switch from plain PWM does.
    #[test]
    fn regulation_starts_afresh_after_unregulated_running() {
        let plain = OutputCommand::pwm(60);
        let unflagged = OutputCommand {
            regulation: nxtscope::backend::RegulationMode::MotorSpeed,
            ..plain
        };
        let speed = OutputCommand::speed_regulated(30);
        assert_eq!(trajectory(unflagged, speed, 0), trajectory(plain, speed, 0));
    }

    /// Kills 492:35 (`==` → `!=` in "regulated") and 493:25 (`delete !`): switching
    /// regulation on restarts the regulator at the motor's count, so its first period
    /// counts only that period's travel (`dOutputEnableRegulation` from `cOutputCtrl`,
    /// c_output.c).
    #[test]
    fn switching_regulation_on_restarts_the_regulator_at_the_count() {
        let mut sim = SimBrick::new(SimConfig::default()).unwrap();
        sim.set_output(Port::A, &OutputCommand::pwm(60)).unwrap();
        sim.advance_to(1.0).unwrap();
        sim.set_output(Port::A, &OutputCommand::speed_regulated(30))
            .unwrap();
        let count = sim.true_angle_deg(Port::A).floor() as i32;
        assert!(count > 300, "{count}");
        let mut want = FirmwareRegulator::default();
        want.restart(count);
        assert_eq!(*sim.regulator_mut(Port::A), want);
    }

    /// Kills 516:59 (`&&` → `||` in "on"): the output is driven only with MOTORON set and
    /// a run state other than IDLE (`cOutputCtrl`, c_output.c: without MOTORON the speed
    /// is set to 0 and regulation off; an IDLE run state leaves the motor idle).
    #[test]
    fn a_motor_runs_only_with_motoron_and_a_running_state() {
        let running = OutputCommand::pwm(50);
        let idle_state = OutputCommand {
            run_state: nxtscope::backend::RunState::Idle,
            ..running
        };
        let motor_off = OutputCommand {
            mode: nxtscope::backend::ModeBits::BRAKE,
            ..running
        };
        for (cmd, moves) in [(running, true), (idle_state, false), (motor_off, false)] {
            let mut sim = SimBrick::new(SimConfig::default()).unwrap();
            sim.set_output(Port::A, &cmd).unwrap();
            sim.advance_to(0.5).unwrap();
            let deg = sim.true_angle_deg(Port::A);
            assert_eq!(deg > 50.0, moves, "{cmd:?}: {deg}°");
            assert_eq!(deg == 0.0, !moves, "{cmd:?}: {deg}°");
        }
    }

    /// Kills 546:73 (`+` → `-` in the drive of the sticking test): paper 001's one-lag
    /// motor on port A (25 rad/s² of Coulomb friction) started at 50 % follows the closed
    /// form of ω' = −pω + pKV − f from rest, ω = (KV − f/p)(1 − e^{−pt}),
    /// θ = (KV − f/p)(t − (1 − e^{−pt})/p): friction opposes the motion from the first
    /// millisecond (the drive pKV > f, so the motor does not stick).
    #[test]
    fn friction_on_a_one_lag_motor_follows_the_closed_form() {
        let profile = MotorProfile::paper001();
        let (k, p) = (profile.k_rad_per_s_per_v, profile.lag_poles_rad_per_s[0]);
        let mut sim = SimBrick::new(SimConfig {
            profile,
            friction: true,
            ..SimConfig::default()
        })
        .unwrap();
        sim.set_output(Port::A, &OutputCommand::pwm(50)).unwrap();
        let v = 0.5 * 8.28;
        let f = 25.0;
        let w_inf = k * v - f / p;
        for t in [0.05, 0.2, 0.5] {
            sim.advance_to(t).unwrap();
            let want = (w_inf * (t - (1.0 - (-p * t).exp()) / p)).to_degrees();
            let got = sim.true_angle_deg(Port::A);
            assert!((got - want).abs() < 1e-6 * want, "t {t}: {got}° vs {want}°");
        }
    }

    /// Kills 573:29 (`||` → `&&` in `advance_to`'s check): a time before the start, or
    /// one that is not a number, is refused, not taken as "now".
    #[test]
    fn simulated_time_is_finite_and_not_negative() {
        let mut sim = SimBrick::new(SimConfig::default()).unwrap();
        for t in [-1.0, -1e-3, f64::NAN, f64::INFINITY] {
            let e = sim.advance_to(t).unwrap_err().to_string();
            assert!(e.contains("simulation time"), "{t}: {e}");
        }
        sim.advance_to(0.0).unwrap();
        assert_eq!(sim.now_s(), 0.0);
    }

    /// Kills 594:49 (`-` → `+` between the count and the reset offset) and 618:9
    /// (`reset_tacho` → `Ok(())`): after a reset the tacho counts from 0 again, in whole
    /// degrees of the encoder.
    #[test]
    fn a_tacho_reset_counts_from_zero() {
        let mut sim = SimBrick::new(SimConfig::default()).unwrap();
        sim.set_output(Port::A, &OutputCommand::pwm(50)).unwrap();
        sim.advance_to(0.5).unwrap();
        let at_reset = sim.true_angle_deg(Port::A);
        assert!(at_reset > 100.0, "{at_reset}");
        sim.reset_tacho(Port::A).unwrap();
        assert_eq!(sim.read_port(Port::A).unwrap().tacho_deg, 0);
        sim.advance_to(0.6).unwrap();
        let want = sim.true_angle_deg(Port::A).floor() as i32 - at_reset.floor() as i32;
        assert_eq!(sim.read_port(Port::A).unwrap().tacho_deg, want);
        assert!(want > 10, "{want}");
    }

    /// Kills 608:43 (`>` → `>=` on the actuation delay): without a delay a command takes
    /// effect at once (the next read shows it, before any time passes); a delay of 1 ms
    /// holds it back.
    #[test]
    fn without_a_link_delay_a_command_is_in_force_at_once() {
        let cmd = OutputCommand::pwm(50);
        let mut sim = SimBrick::new(SimConfig::default()).unwrap();
        sim.set_output(Port::A, &cmd).unwrap();
        let st = sim.read_port(Port::A).unwrap();
        assert_eq!((st.command, st.actual_pwm_pct), (cmd, 0));
        let mut delayed = SimBrick::new(SimConfig {
            actuation_delay_ms: 1,
            ..SimConfig::default()
        })
        .unwrap();
        delayed.set_output(Port::A, &cmd).unwrap();
        assert_eq!(
            delayed.read_port(Port::A).unwrap().command,
            OutputCommand::COAST
        );
    }

    /// Kills 591:23 (`+=` → `*=` on the angle noise): at rest (angle 0) noise of 2° makes
    /// the whole-degree reading vary around 0 (a product with 0 would stay 0); its mean
    /// is that of ⌊n⌋ for n ~ N(0, 2²), −0.5 within the sampling error.
    #[test]
    fn angle_noise_is_added_to_the_true_angle() {
        let mut sim = SimBrick::new(SimConfig {
            noise_deg: 2.0,
            seed: 7,
            ..SimConfig::default()
        })
        .unwrap();
        let reads: Vec<i32> = (0..4000)
            .map(|_| sim.read_port(Port::A).unwrap().tacho_deg)
            .collect();
        let mean = reads.iter().map(|&r| f64::from(r)).sum::<f64>() / reads.len() as f64;
        // ⌊n⌋ = n − frac: mean −0.5 (frac uniform for σ ≫ 1°); 4000 samples of σ ≈ 2.02
        // give a standard error of 0.032.
        assert!((mean + 0.5).abs() < 0.15, "{mean}");
        let sd = (reads
            .iter()
            .map(|&r| (f64::from(r) - mean).powi(2))
            .sum::<f64>()
            / reads.len() as f64)
            .sqrt();
        // √(σ² + 1/12) = 2.02.
        assert!((sd - 2.02).abs() < 0.15, "{sd}");
    }
}
