//! The CSV datalog: schema, streaming writer, reader, and the JSON metadata sidecar.
//! Format: one header row that Excel, pandas and MATLAB readtable open as-is, units in the
//! column names. Every row is one [`Sample`] of one motor port; numbers are written with
//! Rust's shortest round-trip representation (so values read back exactly and identical
//! runs give byte-identical files), a value that does not apply is an empty cell, `hold`
//! is `0`/`1` and `port` is the port letter. A run's metadata (experiment, backend,
//! parameters, results) lives next to the CSV in a pretty-printed JSON [`Sidecar`] with the
//! same stem (`x.csv` → `x.json`). Files are never overwritten: every create uses
//! `create_new`.

use std::fmt::{self, Write as _};
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use serde::{Deserialize, Serialize};

use crate::backend::Port;

/// The header row, in the order the writer emits it (the names of `TABLE`). The reader
/// accepts the columns in any order and ignores extra columns, but requires all of these.
pub const COLUMNS: [&str; 14] = {
    let mut names = [""; 14];
    let mut i = 0;
    while i < names.len() {
        names[i] = TABLE[i].name;
        i += 1;
    }
    names
};

/// The value of [`Sidecar::format`] this version writes and reads.
pub const SIDECAR_FORMAT: &str = "nxtscope-datalog/1";

/// How often (wall time) the writer hands its buffer to the OS at the latest.
const FLUSH_INTERVAL: Duration = Duration::from_secs(1);

/// How many `_2`, `_3`, ... suffixes [`create_timestamped`] tries before giving up.
const MAX_SUFFIX: u32 = 10_000;

/// The values a datalog may hold: beyond them, no NXT motor (or battery) produced the
/// value, so the writer refuses to write it and the reader refuses the file, naming the
/// line and the column ([`DatalogError::OutOfRange`]). They also keep every figure's axes
/// far from where floating point breaks down.
pub mod limits {
    /// `t_s`: |t| at most 10⁹ s (about 31 years).
    pub const MAX_TIME_S: f64 = 1e9;
    /// `t_s`: at most a day between one row and the next (a run lasts at most 24 h).
    pub const MAX_TIME_STEP_S: f64 = 86_400.0;
    /// `angle_deg`, `setpoint_deg`: |θ| at most 10⁹ ° (2.8 million turns).
    pub const MAX_ANGLE_DEG: f64 = 1e9;
    /// `speed_dps`, `setpoint_dps`: |ω| at most 10⁶ °/s (an NXT motor runs below 1000).
    pub const MAX_SPEED_DPS: f64 = 1e6;
    /// `pwm_pct`, `actual_pwm_pct`: |u| at most 100 %.
    pub const MAX_PWM_PCT: f64 = 100.0;
    /// `battery_v`: 0 to 1000 V.
    pub const MAX_BATTERY_V: f64 = 1000.0;
    /// `kp`, `ki`, `kd`: |gain| at most 10⁶.
    pub const MAX_GAIN: f64 = 1e6;
    /// The largest sidecar read: 16 MiB.
    pub const MAX_SIDECAR_BYTES: u64 = 16 << 20;
    /// The largest datalog read: 2 GiB.
    pub const MAX_LOG_BYTES: u64 = 2 << 30;
}

/// The range a number column's values must lie in, and how an error says it.
#[derive(Debug, Clone, Copy)]
struct Limit {
    min: f64,
    max: f64,
    says: &'static str,
}

impl Limit {
    /// `|v| <= max`.
    const fn abs(max: f64, says: &'static str) -> Limit {
        Limit {
            min: -max,
            max,
            says,
        }
    }

    /// The limit `v` (finite) breaks, as said in the error, if it breaks this one.
    fn broken_by(self, v: f64) -> Option<&'static str> {
        (!(self.min..=self.max).contains(&v)).then_some(self.says)
    }
}

const TIME: Limit = Limit::abs(limits::MAX_TIME_S, "|t| at most 1e9 s");
const ANGLE: Limit = Limit::abs(limits::MAX_ANGLE_DEG, "|angle| at most 1e9 deg");
const SPEED: Limit = Limit::abs(limits::MAX_SPEED_DPS, "|speed| at most 1e6 deg/s");
const PWM: Limit = Limit::abs(limits::MAX_PWM_PCT, "|PWM| at most 100 %");
const BATTERY: Limit = Limit {
    min: 0.0,
    max: limits::MAX_BATTERY_V,
    says: "0 to 1000 V",
};
const GAIN: Limit = Limit::abs(limits::MAX_GAIN, "|gain| at most 1e6");

/// Where a column's value lives in a [`Sample`] (read it, set it) and what it may hold.
#[derive(Clone, Copy)]
enum Field {
    /// A finite number within the limit, in every row.
    Number(fn(&Sample) -> f64, fn(&mut Sample, f64), Limit),
    /// A finite number within the limit, or an empty cell where it does not apply.
    OptNumber(
        fn(&Sample) -> Option<f64>,
        fn(&mut Sample, Option<f64>),
        Limit,
    ),
    /// The port letter.
    Port(fn(&Sample) -> Port, fn(&mut Sample, Port)),
    /// `0`/`1` (read also `true`/`false`).
    Flag(fn(&Sample) -> bool, fn(&mut Sample, bool)),
    /// Free text, quoted as CSV needs.
    Text(fn(&Sample) -> &str, fn(&mut Sample, String)),
}

impl Field {
    /// The number this column holds in `s`, if it is a number column and has one.
    fn number(self, s: &Sample) -> Option<(f64, Limit)> {
        match self {
            Field::Number(get, _, limit) => Some((get(s), limit)),
            Field::OptNumber(get, _, limit) => get(s).map(|v| (v, limit)),
            Field::Port(..) | Field::Flag(..) | Field::Text(..) => None,
        }
    }
}

/// One column of the datalog: its name in the header and its field.
#[derive(Clone, Copy)]
struct Column {
    name: &'static str,
    field: Field,
}

/// The datalog's columns, in the order the writer emits them: the one place that names
/// them, for the header ([`COLUMNS`]), the writer, the reader and the checks.
const TABLE: [Column; 14] = [
    Column {
        name: "t_s",
        field: Field::Number(|s| s.t_s, |s, v| s.t_s = v, TIME),
    },
    Column {
        name: "port",
        field: Field::Port(|s| s.port, |s, v| s.port = v),
    },
    Column {
        name: "setpoint_deg",
        field: Field::OptNumber(|s| s.setpoint_deg, |s, v| s.setpoint_deg = v, ANGLE),
    },
    Column {
        name: "setpoint_dps",
        field: Field::OptNumber(|s| s.setpoint_dps, |s, v| s.setpoint_dps = v, SPEED),
    },
    Column {
        name: "angle_deg",
        field: Field::Number(|s| s.angle_deg, |s, v| s.angle_deg = v, ANGLE),
    },
    Column {
        name: "speed_dps",
        field: Field::Number(|s| s.speed_dps, |s, v| s.speed_dps = v, SPEED),
    },
    Column {
        name: "pwm_pct",
        field: Field::Number(|s| s.pwm_pct, |s, v| s.pwm_pct = v, PWM),
    },
    Column {
        name: "actual_pwm_pct",
        field: Field::Number(|s| s.actual_pwm_pct, |s, v| s.actual_pwm_pct = v, PWM),
    },
    Column {
        name: "battery_v",
        field: Field::Number(|s| s.battery_v, |s, v| s.battery_v = v, BATTERY),
    },
    Column {
        name: "kp",
        field: Field::OptNumber(|s| s.kp, |s, v| s.kp = v, GAIN),
    },
    Column {
        name: "ki",
        field: Field::OptNumber(|s| s.ki, |s, v| s.ki = v, GAIN),
    },
    Column {
        name: "kd",
        field: Field::OptNumber(|s| s.kd, |s, v| s.kd = v, GAIN),
    },
    Column {
        name: "hold",
        field: Field::Flag(|s| s.hold, |s, v| s.hold = v),
    },
    Column {
        name: "event",
        field: Field::Text(|s| &s.event, |s, v| s.event = v),
    },
];

/// One row of the datalog: the state of one motor port at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Seconds since the start of the run.
    pub t_s: f64,
    /// The motor port this row describes.
    pub port: Port,
    /// Position set-point, degrees; empty cell when not applicable.
    pub setpoint_deg: Option<f64>,
    /// Speed set-point, deg/s; empty cell when not applicable.
    pub setpoint_dps: Option<f64>,
    /// Encoder angle, degrees.
    pub angle_deg: f64,
    /// Speed, deg/s.
    pub speed_dps: f64,
    /// PWM/power commanded by the host, %.
    pub pwm_pct: f64,
    /// PWM the firmware applies (ActualSpeed), %.
    pub actual_pwm_pct: f64,
    /// Battery voltage, V.
    pub battery_v: f64,
    /// Proportional gain in force, %/deg; empty when not applicable.
    pub kp: Option<f64>,
    /// Integral gain in force, %/(deg*s); empty when not applicable.
    pub ki: Option<f64>,
    /// Derivative gain in force, %*s/deg; empty when not applicable.
    pub kd: Option<f64>,
    /// Whether the "hold the wheel" load is active; written `0`/`1`.
    pub hold: bool,
    /// Usually empty; e.g. `step`, `hold_on`, `gains`. Surrounding whitespace is not
    /// preserved (the reader trims every field).
    pub event: String,
}

impl Sample {
    /// A row of what a motor did and nothing else: no set-point, no gains, no hold, no
    /// event, and the firmware's PWM the same as the host's (an imported log's row, or a
    /// test's).
    pub fn measured(
        t_s: f64,
        port: Port,
        angle_deg: f64,
        speed_dps: f64,
        pwm_pct: f64,
        battery_v: f64,
    ) -> Sample {
        Sample {
            t_s,
            port,
            setpoint_deg: None,
            setpoint_dps: None,
            angle_deg,
            speed_dps,
            pwm_pct,
            actual_pwm_pct: pwm_pct,
            battery_v,
            kp: None,
            ki: None,
            kd: None,
            hold: false,
            event: String::new(),
        }
    }

    /// Whether this row is a set-point step: a `step` event whose set-point is more than
    /// the encoder's 1° away from the angle at this tick (read before the new set-point
    /// acts). A loop that starts holding where the motor is, as the TUI's after a
    /// procedure, marks `step` too, but moves nothing.
    pub fn is_setpoint_step(&self) -> bool {
        self.event == "step"
            && self
                .setpoint_deg
                .is_some_and(|sp| (sp - self.angle_deg).abs() > 1.0)
    }
}

/// Everything that can go wrong writing or reading a datalog or its sidecar. Every message
/// starts with the file's path; errors about a row also name its line (1-based, the header
/// is line 1) and, where one is to blame, the column.
#[derive(Debug, thiserror::Error)]
pub enum DatalogError {
    /// An I/O error on the file.
    #[error("{}: {source}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// The file already exists; datalogs and sidecars are never overwritten.
    #[error("{}: file already exists (refusing to overwrite it)", .path.display())]
    Exists { path: PathBuf },
    /// The file is empty: not even a header row.
    #[error("{}: empty file (no header row)", .path.display())]
    Empty { path: PathBuf },
    /// The header lacks required columns.
    #[error(
        "{}: line 1: header is missing required column(s) {}",
        .path.display(),
        quote_list(.missing)
    )]
    MissingColumns { path: PathBuf, missing: Vec<String> },
    /// A required column appears more than once in the header.
    #[error("{}: line 1: column '{column}' appears more than once in the header", .path.display())]
    DuplicateColumn { path: PathBuf, column: String },
    /// A row has a different number of fields than the header (e.g. a truncated last line).
    #[error(
        "{}: line {line}: expected {expected} fields (as in the header), found {found}",
        .path.display()
    )]
    FieldCount {
        path: PathBuf,
        line: u64,
        expected: usize,
        found: usize,
    },
    /// A required numeric cell is empty.
    #[error("{}: line {line}, column '{column}': empty cell, a number is required", .path.display())]
    MissingValue {
        path: PathBuf,
        line: u64,
        column: &'static str,
    },
    /// A numeric cell does not hold a finite number.
    #[error("{}: line {line}, column '{column}': '{text}' is not a finite number", .path.display())]
    BadNumber {
        path: PathBuf,
        line: u64,
        column: &'static str,
        text: String,
    },
    /// The `hold` cell is not `0`, `1`, `true` or `false`.
    #[error(
        "{}: line {line}, column '{column}': '{text}' is not a flag (use 0, 1, true or false)",
        .path.display()
    )]
    BadFlag {
        path: PathBuf,
        line: u64,
        column: &'static str,
        text: String,
    },
    /// The `port` cell is not a port.
    #[error(
        "{}: line {line}, column '{column}': '{text}' is not an output port (use A, B or C)",
        .path.display()
    )]
    BadPort {
        path: PathBuf,
        line: u64,
        column: &'static str,
        text: String,
    },
    /// The writer was given a NaN or infinite value, which the reader would reject; the row
    /// was not written.
    #[error(
        "{}: line {line}, column '{column}': refusing to write non-finite value {value}",
        .path.display()
    )]
    NonFinite {
        path: PathBuf,
        line: u64,
        column: &'static str,
        value: f64,
    },
    /// A value beyond what a motor (or its battery) can produce: see [`limits`].
    #[error(
        "{}: line {line}, column '{column}': {text} is beyond what a motor can produce ({limit})",
        .path.display()
    )]
    OutOfRange {
        path: PathBuf,
        line: u64,
        column: &'static str,
        text: String,
        limit: &'static str,
    },
    /// A row's time is earlier than the row before it.
    #[error(
        "{}: line {line}, column 't_s': time {t_s} s goes back (the row before is at {previous} s)",
        .path.display()
    )]
    TimeBack {
        path: PathBuf,
        line: u64,
        t_s: f64,
        previous: f64,
    },
    /// A row's time is more than a day after the row before it.
    #[error(
        "{}: line {line}, column 't_s': time {t_s} s jumps more than a day after the row before ({previous} s)",
        .path.display()
    )]
    TimeJump {
        path: PathBuf,
        line: u64,
        t_s: f64,
        previous: f64,
    },
    /// A row could not be written whole (a full disk, a file-size limit): the file was cut
    /// back to the last whole row, so it ends with line `line - 1`.
    #[error(
        "{}: line {line} could not be written: {source}; {}",
        .path.display(),
        Kept(*.kept_rows, .cut_failed.as_deref())
    )]
    WriteRow {
        path: PathBuf,
        line: u64,
        kept_rows: u64,
        /// Why the file could not be cut back to its last whole row, if it could not.
        cut_failed: Option<String>,
        #[source]
        source: io::Error,
    },
    /// The path is a symbolic link: a datalog or a sidecar is never written through one.
    #[error("{}: is a symbolic link (refusing to write through it)", .path.display())]
    Symlink { path: PathBuf },
    /// The path is not a regular file (a FIFO, a device, a folder, a socket).
    #[error("{}: not a regular file ({kind}): only regular files are read", .path.display())]
    NotRegular { path: PathBuf, kind: &'static str },
    /// The file is larger than nxtscope reads.
    #[error("{}: {size} bytes is more than the {cap} a {what} may have", .path.display())]
    TooLarge {
        path: PathBuf,
        size: u64,
        what: &'static str,
        cap: &'static str,
    },
    /// The sidecar is of a newer format than this version reads.
    #[error(
        "{}: written by a newer nxtscope (format {format}); this one reads format 1 ('{SIDECAR_FORMAT}'): update nxtscope",
        .path.display()
    )]
    SidecarNewer { path: PathBuf, format: u64 },
    /// A CSV-level error (e.g. invalid UTF-8).
    #[error("{}: {}{source}", .path.display(), LineAt(*.line))]
    Csv {
        path: PathBuf,
        line: Option<u64>,
        #[source]
        source: csv::Error,
    },
    /// The sidecar is not valid JSON or does not have the expected fields.
    #[error("{}: invalid sidecar JSON: {source}", .path.display())]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// The sidecar's `format` field is not one this version reads.
    #[error(
        "{}: unsupported sidecar format '{found}' (expected '{SIDECAR_FORMAT}')",
        .path.display()
    )]
    SidecarFormat { path: PathBuf, found: String },
}

/// `"line N: "` or nothing, for messages where the line may be unknown.
struct LineAt(Option<u64>);

impl fmt::Display for LineAt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(line) => write!(f, "line {line}: "),
            None => Ok(()),
        }
    }
}

/// The end of a [`DatalogError::WriteRow`] message: what the file keeps.
struct Kept<'a>(u64, Option<&'a str>);

impl fmt::Display for Kept<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.1 {
            None => write!(f, "the file keeps its {} whole rows", self.0),
            Some(why) => write!(
                f,
                "the file could not be cut back to its {} whole rows ({why}): its last line may be cut",
                self.0
            ),
        }
    }
}

fn quote_list(names: &[String]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("'{n}'")).collect();
    quoted.join(", ")
}

fn io_err(path: &Path, source: io::Error) -> DatalogError {
    DatalogError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn csv_err(path: &Path, source: csv::Error) -> DatalogError {
    let line = source.position().map(|p| p.line());
    if !source.is_io_error() {
        return DatalogError::Csv {
            path: path.to_path_buf(),
            line,
            source,
        };
    }
    match source.into_kind() {
        csv::ErrorKind::Io(e) => io_err(path, e),
        // Unreachable: `is_io_error` said it is the `Io` kind.
        other => io_err(path, io::Error::other(format!("{other:?}"))),
    }
}

/// Whether a datalog or a sidecar could be created at `path`: nothing is there, not even
/// a symbolic link (a dangling one included, which `Path::exists` does not see). Call it
/// for every file a run will write, before anything runs.
pub fn check_free(path: &Path) -> Result<(), DatalogError> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => Err(DatalogError::Symlink {
            path: path.to_path_buf(),
        }),
        Ok(_) => Err(DatalogError::Exists {
            path: path.to_path_buf(),
        }),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io_err(path, e)),
    }
}

/// Open `path` for writing, creating parent directories, never overwriting nor following
/// a symbolic link.
fn create_new_file(path: &Path) -> Result<File, DatalogError> {
    if let Some(parent) = path.parent()
        && !parent.as_os_str().is_empty()
    {
        fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
    }
    check_free(path)?;
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(|e| {
            if e.kind() == io::ErrorKind::AlreadyExists {
                // Made in between: say what it is.
                check_free(path).err().unwrap_or(DatalogError::Exists {
                    path: path.to_path_buf(),
                })
            } else {
                io_err(path, e)
            }
        })
}

/// Streaming CSV writer: one [`Sample`] per call to [`write`](Self::write). Each row is
/// formatted whole into a buffer of whole rows, which is handed to the OS at least once
/// per second of wall time (or when it holds 8 KiB), so a crash loses at most about a
/// second of data — or, with [`set_flush_every_row`](Self::set_flush_every_row), at most
/// the row in progress. The file never ends in part of a row: when the OS takes only
/// part of the buffer (a full disk, a file-size limit), the file is cut back to the last
/// whole row it holds ([`DatalogError::WriteRow`] says which line was not written).
pub struct DatalogWriter<W: Write> {
    inner: Option<W>,
    path: PathBuf,
    /// Rows accepted and not lost (in the file or in `pending`).
    rows: u64,
    /// Rows known to be whole in the inner writer.
    rows_written: u64,
    /// Bytes known to be whole rows (the header included) in the inner writer.
    bytes_written: u64,
    /// Whole rows not yet handed to the inner writer.
    pending: Vec<u8>,
    /// The end of each row in `pending`.
    row_ends: Vec<usize>,
    last_flush: Instant,
    flush_every_row: bool,
    /// Cuts the inner writer back to a length (files); `None`: it cannot be cut.
    cut: Option<fn(&mut W, u64) -> io::Result<()>>,
    /// Reused formatting buffer for numbers (no allocation per field once it has grown).
    buf: String,
}

/// How much of whole rows is buffered before it is handed to the OS at the latest.
const PENDING_LIMIT: usize = 8 * 1024;

impl<W: Write> fmt::Debug for DatalogWriter<W> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("DatalogWriter")
            .field("path", &self.path)
            .field("rows", &self.rows)
            .field("flush_every_row", &self.flush_every_row)
            .finish_non_exhaustive()
    }
}

/// Cut a file back to `len` bytes and go on writing there.
fn cut_file(file: &mut File, len: u64) -> io::Result<()> {
    file.set_len(len)?;
    file.seek(SeekFrom::Start(len)).map(|_| ())
}

impl DatalogWriter<File> {
    /// Create a new datalog file at `path` and write the header. Never overwrites an
    /// existing file ([`DatalogError::Exists`]) nor follows a symbolic link
    /// ([`DatalogError::Symlink`]); creates missing parent directories. If the header
    /// cannot be written, the file is removed again (no empty datalog is left).
    pub fn create(path: &Path) -> Result<Self, DatalogError> {
        let file = create_new_file(path)?;
        DatalogWriter::with_file(file, path.to_path_buf())
    }

    fn with_file(file: File, path: PathBuf) -> Result<Self, DatalogError> {
        match DatalogWriter::build(file, path.clone(), Some(cut_file)) {
            Ok(w) => Ok(w),
            Err(e) => {
                let _ = fs::remove_file(&path);
                Err(e)
            }
        }
    }
}

impl<W: Write> DatalogWriter<W> {
    /// Wrap `inner` and write the header row (flushed at once). `name` is the path used in
    /// error messages and returned by [`path`](Self::path). A writer that is not a file
    /// cannot be cut back after a partial write; use [`create`](DatalogWriter::create)
    /// for files.
    pub fn new(inner: W, name: impl Into<PathBuf>) -> Result<Self, DatalogError> {
        DatalogWriter::build(inner, name.into(), None)
    }

    fn build(
        inner: W,
        path: PathBuf,
        cut: Option<fn(&mut W, u64) -> io::Result<()>>,
    ) -> Result<Self, DatalogError> {
        let mut w = DatalogWriter {
            inner: Some(inner),
            path,
            rows: 0,
            rows_written: 0,
            bytes_written: 0,
            pending: Vec::with_capacity(PENDING_LIMIT + 512),
            row_ends: Vec::new(),
            last_flush: Instant::now(),
            flush_every_row: false,
            cut,
            buf: String::with_capacity(32),
        };
        w.pending.extend_from_slice(COLUMNS.join(",").as_bytes());
        w.pending.push(b'\n');
        w.row_ends.push(w.pending.len());
        // The header is not a data row: `write_pending` counts it out.
        w.write_pending(true)?;
        Ok(w)
    }

    /// Hand every row to the OS as soon as it is written (one `write` call a row), so that
    /// a crash (SIGKILL, a panic elsewhere) loses at most the row in progress. Off by
    /// default: rows are then handed over once a second or every 8 KiB. It is not an
    /// `fsync`: a power cut may still lose what the OS had not stored.
    pub fn set_flush_every_row(&mut self, on: bool) {
        self.flush_every_row = on;
    }

    /// Whether every row is handed to the OS at once (see
    /// [`set_flush_every_row`](Self::set_flush_every_row)).
    pub fn flush_every_row(&self) -> bool {
        self.flush_every_row
    }

    /// Write one row. Non-finite numbers ([`DatalogError::NonFinite`]) and values beyond
    /// what a motor can produce ([`DatalogError::OutOfRange`], the limits
    /// [`read_log`] checks) are refused before anything is written, so the file stays
    /// readable. Hands the buffered rows to the OS when the row is to be flushed at once,
    /// when a second of wall time has passed since the last flush, or when 8 KiB are
    /// buffered.
    pub fn write(&mut self, s: &Sample) -> Result<(), DatalogError> {
        let line = self.rows + 2;
        for col in &TABLE {
            let Some((v, limit)) = col.field.number(s) else {
                continue;
            };
            if !v.is_finite() {
                return Err(DatalogError::NonFinite {
                    path: self.path.clone(),
                    line,
                    column: col.name,
                    value: v,
                });
            }
            if let Some(limit) = limit.broken_by(v) {
                return Err(DatalogError::OutOfRange {
                    path: self.path.clone(),
                    line,
                    column: col.name,
                    text: format!("{v:e}"),
                    limit,
                });
            }
        }

        let start = self.pending.len();
        for col in &TABLE {
            match col.field {
                Field::Number(get, ..) => self.number(get(s)),
                Field::OptNumber(get, ..) => self.opt_number(get(s)),
                Field::Port(get, _) => {
                    let mut port = [0u8; 4];
                    self.field(get(s).letter().encode_utf8(&mut port).as_bytes());
                }
                Field::Flag(get, _) => self.field(if get(s) { b"1" } else { b"0" }),
                Field::Text(get, _) => self.text_field(get(s)),
            }
        }
        // The last field has no comma after it: the row's end replaces it.
        if self.pending.len() > start {
            self.pending.pop();
        }
        self.pending.push(b'\n');
        self.row_ends.push(self.pending.len());
        self.rows += 1;

        if self.flush_every_row
            || self.pending.len() >= PENDING_LIMIT
            || self.last_flush.elapsed() >= FLUSH_INTERVAL
        {
            self.flush()?;
        }
        Ok(())
    }

    fn field(&mut self, bytes: &[u8]) {
        self.pending.extend_from_slice(bytes);
        self.pending.push(b',');
    }

    /// A text cell, quoted as CSV needs (a comma, a quote or a line break in it).
    fn text_field(&mut self, text: &str) {
        if text.contains([',', '"', '\n', '\r']) {
            self.pending.push(b'"');
            for b in text.bytes() {
                if b == b'"' {
                    self.pending.push(b'"');
                }
                self.pending.push(b);
            }
            self.pending.push(b'"');
            self.pending.push(b',');
        } else {
            self.field(text.as_bytes());
        }
    }

    fn number(&mut self, v: f64) {
        self.buf.clear();
        // Writing into a String cannot fail.
        let _ = write!(self.buf, "{v}");
        self.pending.extend_from_slice(self.buf.as_bytes());
        self.pending.push(b',');
    }

    fn opt_number(&mut self, v: Option<f64>) {
        match v {
            Some(v) => self.number(v),
            None => self.field(b""),
        }
    }

    /// Hand the buffered rows to the inner writer. On an error, the inner writer is cut
    /// back to the last whole row it holds, the rows not written are dropped, and the
    /// error names the first of them. `header`: the only pending row is the header.
    fn write_pending(&mut self, header: bool) -> Result<(), DatalogError> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let Some(inner) = self.inner.as_mut() else {
            return Err(io_err(
                &self.path,
                io::Error::other("the datalog is closed"),
            ));
        };
        let mut done = 0;
        let mut failure = None;
        while done < self.pending.len() {
            match inner.write(&self.pending[done..]) {
                Ok(0) => {
                    failure = Some(io::Error::from(io::ErrorKind::WriteZero));
                    break;
                }
                Ok(n) => done += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            }
        }
        let whole = self.row_ends.partition_point(|&end| end <= done);
        let whole_bytes = if whole == 0 {
            0
        } else {
            self.row_ends[whole - 1]
        };
        let data_rows = |n: usize| if header { 0 } else { n as u64 };
        let Some(source) = failure else {
            self.bytes_written += done as u64;
            self.rows_written += data_rows(whole);
            self.pending.clear();
            self.row_ends.clear();
            return Ok(());
        };
        let line = self.rows_written + data_rows(whole) + 2;
        let keep = self.bytes_written + whole_bytes as u64;
        let cut = if done > whole_bytes {
            match self.cut {
                Some(cut) => Some(cut(inner, keep).err()),
                None => Some(Some(io::Error::other(
                    "this writer cannot be cut back to the last whole row",
                ))),
            }
        } else {
            None
        };
        self.bytes_written = keep;
        self.rows_written += data_rows(whole);
        self.rows = self.rows_written;
        self.pending.clear();
        self.row_ends.clear();
        Err(DatalogError::WriteRow {
            path: self.path.clone(),
            line: if header { 1 } else { line },
            kept_rows: self.rows_written,
            cut_failed: cut.flatten().map(|e| e.to_string()),
            source,
        })
    }

    /// Hand everything buffered to the inner writer and flush it.
    pub fn flush(&mut self) -> Result<(), DatalogError> {
        self.write_pending(false)?;
        if let Some(inner) = self.inner.as_mut() {
            inner.flush().map_err(|e| io_err(&self.path, e))?;
        }
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Number of data rows written so far (the header not counted); after a failed write,
    /// the rows the file holds whole.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The path (or name) of the datalog, as used in error messages.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flush and give back the inner writer.
    pub fn finish(mut self) -> Result<W, DatalogError> {
        self.flush()?;
        self.inner
            .take()
            .ok_or_else(|| io_err(&self.path, io::Error::other("the datalog is closed")))
    }
}

impl<W: Write> Drop for DatalogWriter<W> {
    /// Whatever is buffered is written out (errors are for [`flush`](Self::flush) and
    /// [`finish`](Self::finish) to report).
    fn drop(&mut self) {
        if self.inner.is_some() && !std::thread::panicking() {
            let _ = self.flush();
        }
    }
}

/// Keep file names portable: ASCII letters, digits, `-`, `_` and `.` pass, anything else
/// (path separators included) becomes `_`; an empty name becomes `run`.
fn sanitize_experiment(experiment: &str) -> String {
    let name: String = experiment
        .trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let name = name.trim_start_matches('.');
    if name.is_empty() {
        "run".to_string()
    } else {
        name.to_string()
    }
}

/// The current UTC time as `YYYYMMDDTHHMMSSZ`, as datalog names start.
pub fn compact_utc_now() -> String {
    humantime::format_rfc3339_seconds(SystemTime::now())
        .to_string()
        .chars()
        .filter(|c| *c != '-' && *c != ':')
        .collect()
}

/// Create `dir/<UTC timestamp>_<experiment>.csv` (e.g. `logs/20261212T113005Z_position.csv`)
/// and write its header. If that name is taken, `_2`, `_3`, ... is appended to the stem. The
/// file is created atomically with `create_new` (retrying on `AlreadyExists`), never
/// overwriting anything; a name whose sidecar (`.json`) already exists is skipped too.
/// `dir` is created if missing. Characters in `experiment` other than ASCII letters,
/// digits, `-`, `_` and `.` become `_`.
pub fn create_timestamped(
    dir: &Path,
    experiment: &str,
) -> Result<(PathBuf, DatalogWriter<File>), DatalogError> {
    fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let stem = format!("{}_{}", compact_utc_now(), sanitize_experiment(experiment));
    let mut last = dir.join(format!("{stem}.csv"));
    for n in 1..=MAX_SUFFIX {
        let path = if n == 1 {
            dir.join(format!("{stem}.csv"))
        } else {
            dir.join(format!("{stem}_{n}.csv"))
        };
        if check_free(&sidecar_path(&path)).is_err() {
            last = path;
            continue;
        }
        match create_new_file(&path) {
            Ok(file) => {
                let writer = DatalogWriter::with_file(file, path.clone())?;
                return Ok((path, writer));
            }
            Err(DatalogError::Exists { .. } | DatalogError::Symlink { .. }) => last = path,
            Err(e) => return Err(e),
        }
    }
    Err(DatalogError::Exists { path: last })
}

/// The sidecar path of a datalog: `x.csv` → `x.json`.
pub fn sidecar_path(csv: &Path) -> PathBuf {
    csv.with_extension("json")
}

/// The JSON metadata written next to a datalog.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sidecar {
    /// Always [`SIDECAR_FORMAT`] (`nxtscope-datalog/1`).
    pub format: String,
    /// The nxtscope version that wrote the log.
    pub nxtscope_version: String,
    /// When the run started, RFC 3339 UTC.
    pub created_utc: String,
    /// Experiment name (e.g. `position`).
    pub experiment: String,
    /// Backend name (e.g. `sim`).
    pub backend: String,
    /// Simulator profile, if any.
    #[serde(default)]
    pub profile: Option<String>,
    /// Random seed, if any.
    #[serde(default)]
    pub seed: Option<u64>,
    /// A brick's firmware and protocol versions, as it said when opened (absent: not a
    /// brick, a brick that did not say, or a log from before they were recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub firmware: Option<crate::backend::FirmwareVersion>,
    /// Control-loop period, ms.
    pub period_ms: f64,
    /// Whether the run was paced in real time (as opposed to a virtual clock).
    pub realtime: bool,
    /// The motor ports logged.
    #[serde(default)]
    pub ports: Vec<Port>,
    /// Experiment parameters (gains, set-point, ...).
    #[serde(default)]
    pub params: serde_json::Value,
    /// Results summary.
    #[serde(default)]
    pub results: serde_json::Value,
}

impl Sidecar {
    /// A sidecar with `format`, `nxtscope_version` and `created_utc` (now) filled in, no
    /// profile, seed or ports, and empty JSON objects for `params` and `results`.
    pub fn new(
        experiment: impl Into<String>,
        backend: impl Into<String>,
        period_ms: f64,
        realtime: bool,
    ) -> Self {
        Sidecar {
            format: SIDECAR_FORMAT.to_string(),
            nxtscope_version: env!("CARGO_PKG_VERSION").to_string(),
            created_utc: humantime::format_rfc3339_seconds(SystemTime::now()).to_string(),
            experiment: experiment.into(),
            backend: backend.into(),
            profile: None,
            seed: None,
            firmware: None,
            period_ms,
            realtime,
            ports: Vec::new(),
            params: serde_json::Value::Object(serde_json::Map::new()),
            results: serde_json::Value::Object(serde_json::Map::new()),
        }
    }
}

/// Write `s` as pretty JSON to a new file at `path`: never over anything
/// ([`DatalogError::Exists`], [`DatalogError::Symlink`]), and never in part. The JSON goes
/// to a temporary file in the same folder first, which then takes the name (a hard link,
/// or a rename where the file system has no hard links), so that `path` either does not
/// exist or holds the whole sidecar; a failed write leaves nothing behind.
pub fn write_sidecar(path: &Path, s: &Sidecar) -> Result<(), DatalogError> {
    // Serialize first so that a serialization failure leaves no file behind.
    let mut json = serde_json::to_vec_pretty(s).map_err(|e| DatalogError::Json {
        path: path.to_path_buf(),
        source: e,
    })?;
    json.push(b'\n');
    check_free(path)?;
    let tmp = temp_beside(path)?;
    let result = write_then_name(&tmp.1, tmp.0, &json, path);
    // Whatever happened, the temporary name goes (after a hard link, `path` keeps it).
    let _ = fs::remove_file(&tmp.1);
    result
}

/// A new temporary file next to `path`: `.<name>.tmp<pid>_<n>`.
fn temp_beside(path: &Path) -> Result<(File, PathBuf), DatalogError> {
    let name = path
        .file_name()
        .map_or_else(|| "sidecar".into(), |n| n.to_string_lossy().into_owned());
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
    let pid = std::process::id();
    for n in 0..1000u32 {
        let tmp = dir.join(format!(".{name}.tmp{pid}_{n}"));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => return Ok((f, tmp)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(io_err(path, e)),
        }
    }
    Err(io_err(
        path,
        io::Error::other("no free temporary name in its folder"),
    ))
}

fn write_then_name(
    tmp: &Path,
    mut file: File,
    bytes: &[u8],
    path: &Path,
) -> Result<(), DatalogError> {
    file.write_all(bytes).map_err(|e| io_err(path, e))?;
    file.sync_all().map_err(|e| io_err(path, e))?;
    drop(file);
    match fs::hard_link(tmp, path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
            Err(check_free(path).err().unwrap_or(DatalogError::Exists {
                path: path.to_path_buf(),
            }))
        }
        // No hard links here (e.g. FAT on a USB stick): a rename, once more checked free.
        Err(_) => {
            check_free(path)?;
            fs::rename(tmp, path).map_err(|e| io_err(path, e))
        }
    }
}

/// What kind of file a non-regular one is, for [`DatalogError::NotRegular`].
fn file_kind(t: fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() { "a folder" } else { "not a file" }
}

/// Open `path` for reading if it is a regular file of at most `cap` bytes (the link
/// followed, if it is one). A FIFO is never opened (opening one waits for a writer).
fn open_regular(
    path: &Path,
    cap: u64,
    what: &'static str,
    cap_text: &'static str,
) -> Result<(File, u64), DatalogError> {
    let check = |m: &fs::Metadata| -> Result<u64, DatalogError> {
        if !m.is_file() {
            return Err(DatalogError::NotRegular {
                path: path.to_path_buf(),
                kind: file_kind(m.file_type()),
            });
        }
        if m.len() > cap {
            return Err(DatalogError::TooLarge {
                path: path.to_path_buf(),
                size: m.len(),
                what,
                cap: cap_text,
            });
        }
        Ok(m.len())
    };
    check(&fs::metadata(path).map_err(|e| io_err(path, e))?)?;
    let mut options = OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // Should it have become a FIFO since: do not wait for a writer.
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(|e| io_err(path, e))?;
    let len = check(&file.metadata().map_err(|e| io_err(path, e))?)?;
    Ok((file, len))
}

/// Read all of the regular file at `path`, at most `cap` bytes (`what` and `cap_text`
/// name it and its cap in the errors): a FIFO, a device or a folder is refused at once,
/// without waiting on it, and a file over the cap is refused, named.
pub fn read_regular_file(
    path: &Path,
    cap: u64,
    what: &'static str,
    cap_text: &'static str,
) -> Result<Vec<u8>, DatalogError> {
    let (file, len) = open_regular(path, cap, what, cap_text)?;
    read_capped(file, len, path, cap, what, cap_text)
}

/// Read all of an opened regular file, at most `cap` bytes.
fn read_capped(
    file: File,
    len: u64,
    path: &Path,
    cap: u64,
    what: &'static str,
    cap_text: &'static str,
) -> Result<Vec<u8>, DatalogError> {
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0).min(1 << 24));
    file.take(cap + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| io_err(path, e))?;
    if bytes.len() as u64 > cap {
        return Err(DatalogError::TooLarge {
            path: path.to_path_buf(),
            size: bytes.len() as u64,
            what,
            cap: cap_text,
        });
    }
    Ok(bytes)
}

/// Read a sidecar written by [`write_sidecar`]: a regular file of at most 16 MiB. A
/// sidecar of a newer format says so ([`DatalogError::SidecarNewer`]) rather than which
/// field it lacks.
pub fn read_sidecar(path: &Path) -> Result<Sidecar, DatalogError> {
    let (cap, what, cap_text) = (limits::MAX_SIDECAR_BYTES, "sidecar", "16 MiB");
    let (file, len) = open_regular(path, cap, what, cap_text)?;
    let bytes = read_capped(file, len, path, cap, what, cap_text)?;
    let json_err = |e| DatalogError::Json {
        path: path.to_path_buf(),
        source: e,
    };
    let value: serde_json::Value = serde_json::from_slice(&bytes).map_err(json_err)?;
    if let Some(format) = value.get("format").and_then(serde_json::Value::as_str)
        && format != SIDECAR_FORMAT
    {
        let newer = format
            .strip_prefix("nxtscope-datalog/")
            .and_then(|n| n.parse::<u64>().ok())
            .filter(|n| *n > 1);
        return Err(match newer {
            Some(format) => DatalogError::SidecarNewer {
                path: path.to_path_buf(),
                format,
            },
            None => DatalogError::SidecarFormat {
                path: path.to_path_buf(),
                found: format.to_string(),
            },
        });
    }
    let sidecar: Sidecar = serde_json::from_value(value).map_err(json_err)?;
    if sidecar.format != SIDECAR_FORMAT {
        return Err(DatalogError::SidecarFormat {
            path: path.to_path_buf(),
            found: sidecar.format,
        });
    }
    Ok(sidecar)
}

/// Something the reader let pass but the reader's caller should say.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReadWarning {
    /// The file's last row is cut short (it does not end with a line break and cannot be
    /// read): the run that wrote it was interrupted. The row was left out.
    #[error(
        "{}: line {line}: the last row is cut short (the run was interrupted?): left out ({why})",
        .path.display()
    )]
    CutLastRow {
        path: PathBuf,
        line: u64,
        /// What is wrong with it.
        why: String,
    },
}

/// A datalog as read: its rows and what the reader let pass.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LogRead {
    pub samples: Vec<Sample>,
    /// To be shown to the user (e.g. on stderr or the status line).
    pub warnings: Vec<ReadWarning>,
}

/// Read a whole datalog file; see [`read_log_checked`]. A warning (a cut last row) is
/// not returned: callers that can show one should call [`read_log_checked`].
pub fn read_log(path: &Path) -> Result<Vec<Sample>, DatalogError> {
    read_log_checked(path).map(|r| r.samples)
}

/// Read a whole datalog file, with the warnings to show: only a regular file of at most
/// 2 GiB ([`DatalogError::NotRegular`], [`DatalogError::TooLarge`]; a FIFO is refused at
/// once, not waited on). See [`read_log_from_checked`] for what is read.
pub fn read_log_checked(path: &Path) -> Result<LogRead, DatalogError> {
    let (file, _) = open_regular(path, limits::MAX_LOG_BYTES, "datalog", "2 GiB")?;
    read_log_from_checked(
        io::BufReader::new(file).take(limits::MAX_LOG_BYTES + 1),
        path,
    )
}

/// Read a datalog from any reader; see [`read_log_from_checked`] (the warnings are
/// dropped).
pub fn read_log_from<R: Read>(reader: R, name: &Path) -> Result<Vec<Sample>, DatalogError> {
    read_log_from_checked(reader, name).map(|r| r.samples)
}

/// Remembers the last byte read, to tell whether the file ends with a line break.
struct LastByte<R> {
    inner: R,
    last: Option<u8>,
}

impl<R: Read> Read for LastByte<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        if n > 0 {
            self.last = Some(buf[n - 1]);
        }
        Ok(n)
    }
}

/// Read a datalog from any reader; `name` is the path used in error messages. Columns may
/// be in any order, unknown columns are ignored, fields are trimmed of whitespace, blank
/// lines are skipped, and a UTF-8 byte-order mark (as Excel writes) is accepted.
///
/// Refused, naming the line and the column: a row with another number of fields than the
/// header, a cell that is not a finite number, a value beyond [`limits`]
/// ([`DatalogError::OutOfRange`]), a time earlier than the row before
/// ([`DatalogError::TimeBack`]) or more than a day after it ([`DatalogError::TimeJump`]).
/// Let pass with a [`ReadWarning::CutLastRow`]: a last row that does not end with a line
/// break and cannot be read (what a crash or a full disk leaves); it is left out.
pub fn read_log_from_checked<R: Read>(reader: R, name: &Path) -> Result<LogRead, DatalogError> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(LastByte {
            inner: reader,
            last: None,
        });

    let headers = rdr.headers().map_err(|e| csv_err(name, e))?.clone();
    let index = column_index(&headers, name)?;

    let expected = headers.len();
    let mut out = LogRead::default();
    // One row of look-ahead: only the last row may be a cut one.
    let mut current = csv::StringRecord::new();
    let mut next = csv::StringRecord::new();
    let mut have = match rdr.read_record(&mut current) {
        Ok(more) => more,
        Err(e) => return Err(csv_err(name, e)),
    };
    let mut previous_t: Option<f64> = None;
    while have {
        let more = match rdr.read_record(&mut next) {
            Ok(more) => more,
            Err(e) => return Err(csv_err(name, e)),
        };
        let line = current.position().map_or(0, |p| p.line());
        let decoded = decode_row(&current, &index, expected, name, line, previous_t);
        match decoded {
            Ok(sample) => {
                previous_t = Some(sample.t_s);
                out.samples.push(sample);
            }
            Err(e) => {
                let cut = !more && !matches!(rdr.get_ref().last, Some(b'\n' | b'\r'));
                let time_error = matches!(
                    e,
                    DatalogError::TimeBack { .. } | DatalogError::TimeJump { .. }
                );
                if cut && !time_error {
                    out.warnings.push(ReadWarning::CutLastRow {
                        path: name.to_path_buf(),
                        line,
                        why: cut_reason(&e),
                    });
                } else {
                    return Err(e);
                }
            }
        }
        std::mem::swap(&mut current, &mut next);
        have = more;
    }
    Ok(out)
}

/// Where each of [`COLUMNS`] is in the header (any order, other columns ignored): an
/// empty header, a column twice or one missing is refused.
fn column_index(
    headers: &csv::StringRecord,
    name: &Path,
) -> Result<[usize; COLUMNS.len()], DatalogError> {
    if headers.is_empty() || (headers.len() == 1 && clean_header(&headers[0]).is_empty()) {
        return Err(DatalogError::Empty {
            path: name.to_path_buf(),
        });
    }

    let mut index: [Option<usize>; COLUMNS.len()] = [None; COLUMNS.len()];
    for (i, h) in headers.iter().enumerate() {
        let h = clean_header(h);
        if let Some(col) = COLUMNS.iter().position(|c| *c == h) {
            if index[col].is_some() {
                return Err(DatalogError::DuplicateColumn {
                    path: name.to_path_buf(),
                    column: h.to_string(),
                });
            }
            index[col] = Some(i);
        }
    }
    let missing: Vec<String> = COLUMNS
        .iter()
        .zip(index.iter())
        .filter(|(_, i)| i.is_none())
        .map(|(c, _)| c.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(DatalogError::MissingColumns {
            path: name.to_path_buf(),
            missing,
        });
    }
    Ok(index.map(|i| i.unwrap_or(0)))
}

/// What is wrong with a cut row, without the path and line the warning says already.
fn cut_reason(e: &DatalogError) -> String {
    match e {
        DatalogError::FieldCount {
            expected, found, ..
        } => format!("{found} of {expected} fields"),
        DatalogError::MissingValue { column, .. } => format!("column '{column}' is empty"),
        DatalogError::BadNumber { column, text, .. }
        | DatalogError::BadFlag { column, text, .. }
        | DatalogError::BadPort { column, text, .. } => {
            format!("column '{column}' holds '{text}'")
        }
        DatalogError::OutOfRange { column, text, .. } => {
            format!("column '{column}' holds {text}")
        }
        other => other.to_string(),
    }
}

/// Decode and check one data record.
fn decode_row(
    record: &csv::StringRecord,
    index: &[usize; COLUMNS.len()],
    expected: usize,
    name: &Path,
    line: u64,
    previous_t: Option<f64>,
) -> Result<Sample, DatalogError> {
    if record.len() != expected {
        return Err(DatalogError::FieldCount {
            path: name.to_path_buf(),
            line,
            expected,
            found: record.len(),
        });
    }
    let row = Row {
        record,
        index,
        path: name,
        line,
    };
    let mut sample = Sample {
        t_s: 0.0,
        port: Port::A,
        setpoint_deg: None,
        setpoint_dps: None,
        angle_deg: 0.0,
        speed_dps: 0.0,
        pwm_pct: 0.0,
        actual_pwm_pct: 0.0,
        battery_v: 0.0,
        kp: None,
        ki: None,
        kd: None,
        hold: false,
        event: String::new(),
    };
    for (col, c) in TABLE.iter().enumerate() {
        match c.field {
            Field::Number(_, set, limit) => set(&mut sample, row.number(col, limit)?),
            Field::OptNumber(_, set, limit) => set(&mut sample, row.opt_number(col, limit)?),
            Field::Port(_, set) => set(&mut sample, row.port(col)?),
            Field::Flag(_, set) => set(&mut sample, row.flag(col)?),
            Field::Text(_, set) => set(&mut sample, row.text(col).to_string()),
        }
    }
    if let Some(previous) = previous_t {
        if sample.t_s < previous {
            return Err(DatalogError::TimeBack {
                path: name.to_path_buf(),
                line,
                t_s: sample.t_s,
                previous,
            });
        }
        if sample.t_s - previous > limits::MAX_TIME_STEP_S {
            return Err(DatalogError::TimeJump {
                path: name.to_path_buf(),
                line,
                t_s: sample.t_s,
                previous,
            });
        }
    }
    Ok(sample)
}

/// A header name without surrounding whitespace or a leading byte-order mark.
fn clean_header(h: &str) -> &str {
    h.trim_start_matches('\u{feff}').trim()
}

/// One data record being decoded, with what error messages need.
struct Row<'a> {
    record: &'a csv::StringRecord,
    index: &'a [usize; COLUMNS.len()],
    path: &'a Path,
    line: u64,
}

impl Row<'_> {
    fn text(&self, col: usize) -> &str {
        self.record.get(self.index[col]).map_or("", str::trim)
    }

    fn opt_number(&self, col: usize, limit: Limit) -> Result<Option<f64>, DatalogError> {
        let text = self.text(col);
        if text.is_empty() {
            return Ok(None);
        }
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => match limit.broken_by(v) {
                None => Ok(Some(v)),
                Some(limit) => Err(DatalogError::OutOfRange {
                    path: self.path.to_path_buf(),
                    line: self.line,
                    column: COLUMNS[col],
                    text: text.to_string(),
                    limit,
                }),
            },
            _ => Err(DatalogError::BadNumber {
                path: self.path.to_path_buf(),
                line: self.line,
                column: COLUMNS[col],
                text: text.to_string(),
            }),
        }
    }

    fn number(&self, col: usize, limit: Limit) -> Result<f64, DatalogError> {
        self.opt_number(col, limit)?
            .ok_or_else(|| DatalogError::MissingValue {
                path: self.path.to_path_buf(),
                line: self.line,
                column: COLUMNS[col],
            })
    }

    fn flag(&self, col: usize) -> Result<bool, DatalogError> {
        let text = self.text(col);
        if text == "1" || text.eq_ignore_ascii_case("true") {
            Ok(true)
        } else if text == "0" || text.eq_ignore_ascii_case("false") {
            Ok(false)
        } else {
            Err(DatalogError::BadFlag {
                path: self.path.to_path_buf(),
                line: self.line,
                column: COLUMNS[col],
                text: text.to_string(),
            })
        }
    }

    fn port(&self, col: usize) -> Result<Port, DatalogError> {
        let text = self.text(col);
        text.parse::<Port>().map_err(|_| DatalogError::BadPort {
            path: self.path.to_path_buf(),
            line: self.line,
            column: COLUMNS[col],
            text: text.to_string(),
        })
    }
}
