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
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use serde::{Deserialize, Serialize};

use crate::backend::Port;

/// The header row, in the order the writer emits it. The reader accepts the columns in any
/// order and ignores extra columns, but requires all of these.
pub const COLUMNS: [&str; 14] = [
    "t_s",
    "port",
    "setpoint_deg",
    "setpoint_dps",
    "angle_deg",
    "speed_dps",
    "pwm_pct",
    "actual_pwm_pct",
    "battery_v",
    "kp",
    "ki",
    "kd",
    "hold",
    "event",
];

/// The value of [`Sidecar::format`] this version writes and reads.
pub const SIDECAR_FORMAT: &str = "nxtscope-datalog/1";

/// How often (wall time) the writer hands its buffer to the OS at the latest.
const FLUSH_INTERVAL: Duration = Duration::from_secs(1);

/// How many `_2`, `_3`, ... suffixes [`create_timestamped`] tries before giving up.
const MAX_SUFFIX: u32 = 10_000;

// Column indices into `COLUMNS`.
const T_S: usize = 0;
const PORT: usize = 1;
const SETPOINT_DEG: usize = 2;
const SETPOINT_DPS: usize = 3;
const ANGLE_DEG: usize = 4;
const SPEED_DPS: usize = 5;
const PWM_PCT: usize = 6;
const ACTUAL_PWM_PCT: usize = 7;
const BATTERY_V: usize = 8;
const KP: usize = 9;
const KI: usize = 10;
const KD: usize = 11;
const HOLD: usize = 12;
const EVENT: usize = 13;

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

/// Open `path` for writing, creating parent directories, never overwriting.
fn create_new_file(path: &Path) -> Result<File, DatalogError> {
    if let Some(parent) = path.parent()
        && !parent.as_os_str().is_empty()
    {
        fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
    }
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(|e| {
            if e.kind() == io::ErrorKind::AlreadyExists {
                DatalogError::Exists {
                    path: path.to_path_buf(),
                }
            } else {
                io_err(path, e)
            }
        })
}

/// Streaming CSV writer: one [`Sample`] per call to [`write`](Self::write). The output is
/// buffered and handed to the OS at least once per second of wall time, so a crash loses at
/// most about a second of data.
pub struct DatalogWriter<W: Write> {
    csv: csv::Writer<W>,
    path: PathBuf,
    rows: u64,
    last_flush: Instant,
    /// Reused formatting buffer for numbers (no allocation per field once it has grown).
    buf: String,
}

impl<W: Write> fmt::Debug for DatalogWriter<W> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("DatalogWriter")
            .field("path", &self.path)
            .field("rows", &self.rows)
            .finish_non_exhaustive()
    }
}

impl DatalogWriter<File> {
    /// Create a new datalog file at `path` and write the header. Never overwrites an
    /// existing file ([`DatalogError::Exists`]); creates missing parent directories.
    pub fn create(path: &Path) -> Result<Self, DatalogError> {
        let file = create_new_file(path)?;
        DatalogWriter::new(file, path)
    }
}

impl<W: Write> DatalogWriter<W> {
    /// Wrap `inner` and write the header row (flushed at once). `name` is the path used in
    /// error messages and returned by [`path`](Self::path).
    pub fn new(inner: W, name: impl Into<PathBuf>) -> Result<Self, DatalogError> {
        let path = name.into();
        let mut csv = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(inner);
        csv.write_record(COLUMNS).map_err(|e| csv_err(&path, e))?;
        csv.flush().map_err(|e| io_err(&path, e))?;
        Ok(DatalogWriter {
            csv,
            path,
            rows: 0,
            last_flush: Instant::now(),
            buf: String::with_capacity(32),
        })
    }

    /// Write one row. Non-finite numbers are refused ([`DatalogError::NonFinite`]) before
    /// anything is written, so the file stays readable. Flushes to the OS if at least one
    /// second of wall time has passed since the last flush.
    pub fn write(&mut self, s: &Sample) -> Result<(), DatalogError> {
        let numbers = [
            (T_S, Some(s.t_s)),
            (SETPOINT_DEG, s.setpoint_deg),
            (SETPOINT_DPS, s.setpoint_dps),
            (ANGLE_DEG, Some(s.angle_deg)),
            (SPEED_DPS, Some(s.speed_dps)),
            (PWM_PCT, Some(s.pwm_pct)),
            (ACTUAL_PWM_PCT, Some(s.actual_pwm_pct)),
            (BATTERY_V, Some(s.battery_v)),
            (KP, s.kp),
            (KI, s.ki),
            (KD, s.kd),
        ];
        for (col, value) in numbers {
            if let Some(v) = value
                && !v.is_finite()
            {
                return Err(DatalogError::NonFinite {
                    path: self.path.clone(),
                    line: self.rows + 2,
                    column: COLUMNS[col],
                    value: v,
                });
            }
        }

        let mut port = [0u8; 4];
        let port = s.port.letter().encode_utf8(&mut port);
        self.number(s.t_s)?;
        self.field(port.as_bytes())?;
        self.opt_number(s.setpoint_deg)?;
        self.opt_number(s.setpoint_dps)?;
        self.number(s.angle_deg)?;
        self.number(s.speed_dps)?;
        self.number(s.pwm_pct)?;
        self.number(s.actual_pwm_pct)?;
        self.number(s.battery_v)?;
        self.opt_number(s.kp)?;
        self.opt_number(s.ki)?;
        self.opt_number(s.kd)?;
        self.field(if s.hold { b"1" } else { b"0" })?;
        self.field(s.event.as_bytes())?;
        self.csv
            .write_record(None::<&[u8]>)
            .map_err(|e| csv_err(&self.path, e))?;
        self.rows += 1;

        if self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush()?;
        }
        Ok(())
    }

    fn field(&mut self, bytes: &[u8]) -> Result<(), DatalogError> {
        self.csv
            .write_field(bytes)
            .map_err(|e| csv_err(&self.path, e))
    }

    fn number(&mut self, v: f64) -> Result<(), DatalogError> {
        self.buf.clear();
        // Writing into a String cannot fail.
        let _ = write!(self.buf, "{v}");
        self.csv
            .write_field(self.buf.as_bytes())
            .map_err(|e| csv_err(&self.path, e))
    }

    fn opt_number(&mut self, v: Option<f64>) -> Result<(), DatalogError> {
        match v {
            Some(v) => self.number(v),
            None => self.field(b""),
        }
    }

    /// Hand everything buffered to the inner writer and flush it.
    pub fn flush(&mut self) -> Result<(), DatalogError> {
        self.csv.flush().map_err(|e| io_err(&self.path, e))?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Number of data rows written so far (the header not counted).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The path (or name) of the datalog, as used in error messages.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flush and give back the inner writer.
    pub fn finish(self) -> Result<W, DatalogError> {
        let path = self.path;
        self.csv
            .into_inner()
            .map_err(|e| io_err(&path, e.into_error()))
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
        if sidecar_path(&path).exists() {
            last = path;
            continue;
        }
        match create_new_file(&path) {
            Ok(file) => {
                let writer = DatalogWriter::new(file, path.clone())?;
                return Ok((path, writer));
            }
            Err(DatalogError::Exists { .. }) => last = path,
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
            period_ms,
            realtime,
            ports: Vec::new(),
            params: serde_json::Value::Object(serde_json::Map::new()),
            results: serde_json::Value::Object(serde_json::Map::new()),
        }
    }
}

/// Write `s` as pretty JSON to a new file at `path` (never overwrites: [`DatalogError::Exists`]).
pub fn write_sidecar(path: &Path, s: &Sidecar) -> Result<(), DatalogError> {
    // Serialize first so that a serialization failure leaves no empty file behind.
    let mut json = serde_json::to_vec_pretty(s).map_err(|e| DatalogError::Json {
        path: path.to_path_buf(),
        source: e,
    })?;
    json.push(b'\n');
    let mut file = create_new_file(path)?;
    file.write_all(&json).map_err(|e| io_err(path, e))?;
    file.flush().map_err(|e| io_err(path, e))
}

/// Read a sidecar written by [`write_sidecar`].
pub fn read_sidecar(path: &Path) -> Result<Sidecar, DatalogError> {
    let bytes = fs::read(path).map_err(|e| io_err(path, e))?;
    let sidecar: Sidecar = serde_json::from_slice(&bytes).map_err(|e| DatalogError::Json {
        path: path.to_path_buf(),
        source: e,
    })?;
    if sidecar.format != SIDECAR_FORMAT {
        return Err(DatalogError::SidecarFormat {
            path: path.to_path_buf(),
            found: sidecar.format,
        });
    }
    Ok(sidecar)
}

/// Read a whole datalog file.
pub fn read_log(path: &Path) -> Result<Vec<Sample>, DatalogError> {
    let file = File::open(path).map_err(|e| io_err(path, e))?;
    read_log_from(file, path)
}

/// Read a datalog from any reader; `name` is the path used in error messages. Columns may
/// be in any order, unknown columns are ignored, fields are trimmed of whitespace, blank
/// lines are skipped, and a UTF-8 byte-order mark (as Excel writes) is accepted.
pub fn read_log_from<R: Read>(reader: R, name: &Path) -> Result<Vec<Sample>, DatalogError> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(reader);

    let headers = rdr.headers().map_err(|e| csv_err(name, e))?.clone();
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
    let index: [usize; COLUMNS.len()] = index.map(|i| i.unwrap_or(0));

    let expected = headers.len();
    let mut samples = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        match rdr.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(csv_err(name, e)),
        }
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != expected {
            return Err(DatalogError::FieldCount {
                path: name.to_path_buf(),
                line,
                expected,
                found: record.len(),
            });
        }
        let row = Row {
            record: &record,
            index: &index,
            path: name,
            line,
        };
        samples.push(Sample {
            t_s: row.number(T_S)?,
            port: row.port(PORT)?,
            setpoint_deg: row.opt_number(SETPOINT_DEG)?,
            setpoint_dps: row.opt_number(SETPOINT_DPS)?,
            angle_deg: row.number(ANGLE_DEG)?,
            speed_dps: row.number(SPEED_DPS)?,
            pwm_pct: row.number(PWM_PCT)?,
            actual_pwm_pct: row.number(ACTUAL_PWM_PCT)?,
            battery_v: row.number(BATTERY_V)?,
            kp: row.opt_number(KP)?,
            ki: row.opt_number(KI)?,
            kd: row.opt_number(KD)?,
            hold: row.flag(HOLD)?,
            event: row.text(EVENT).to_string(),
        });
    }
    Ok(samples)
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

    fn opt_number(&self, col: usize) -> Result<Option<f64>, DatalogError> {
        let text = self.text(col);
        if text.is_empty() {
            return Ok(None);
        }
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(DatalogError::BadNumber {
                path: self.path.to_path_buf(),
                line: self.line,
                column: COLUMNS[col],
                text: text.to_string(),
            }),
        }
    }

    fn number(&self, col: usize) -> Result<f64, DatalogError> {
        self.opt_number(col)?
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
