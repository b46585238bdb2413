//! Other tools' datalogs: reading named numeric columns from any CSV with a header row
//! (an NXC or ROBOTC datalog exported from the brick, a spreadsheet), with the units
//! converted to nxtscope's (seconds, degrees). Errors name the file, the line and the
//! column, so a student can find the cell that is wrong.

use std::path::{Path, PathBuf};

use clap::ValueEnum;

/// Unit of a time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, serde::Serialize)]
pub enum TimeUnit {
    /// Milliseconds (NXC's `CurrentTick()`, ROBOTC's `time1`).
    Ms,
    /// Seconds.
    S,
}

impl TimeUnit {
    /// Factor to seconds.
    pub fn to_s(self) -> f64 {
        match self {
            TimeUnit::Ms => 1e-3,
            TimeUnit::S => 1.0,
        }
    }
}

/// Unit of an angle column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, serde::Serialize)]
pub enum AngleUnit {
    /// Degrees (encoder counts).
    Deg,
    /// Radians.
    Rad,
}

impl AngleUnit {
    /// Factor to degrees.
    pub fn to_deg(self) -> f64 {
        match self {
            AngleUnit::Deg => 1.0,
            AngleUnit::Rad => 180.0 / std::f64::consts::PI,
        }
    }
}

/// Why a foreign CSV could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// Not a regular file, too large, or unreadable.
    #[error(transparent)]
    File(#[from] crate::datalog::DatalogError),
    #[error("{}: {source}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: empty file (no header row)", .path.display())]
    Empty { path: PathBuf },
    #[error("{}: line 1: no column '{column}' (the header has: {available})", .path.display())]
    MissingColumn {
        path: PathBuf,
        column: String,
        available: String,
    },
    #[error("{}: line {line}: expected {expected} fields (as in the header), found {found}", .path.display())]
    FieldCount {
        path: PathBuf,
        line: u64,
        expected: usize,
        found: usize,
    },
    #[error("{}: line {line}, column '{column}': '{text}' is not a finite number", .path.display())]
    BadNumber {
        path: PathBuf,
        line: u64,
        column: String,
        text: String,
    },
    #[error("{}: {source}", .path.display())]
    Csv {
        path: PathBuf,
        #[source]
        source: csv::Error,
    },
    #[error("{}: no data rows under the header", .path.display())]
    NoRows { path: PathBuf },
    #[error("{}: line {line}, column '{column}': time {text} is not after the previous row's {previous}", .path.display())]
    TimeNotIncreasing {
        path: PathBuf,
        line: u64,
        column: String,
        text: String,
        previous: String,
    },
}

/// Read the named columns of a CSV file as numbers, in the order asked. Commas, semicolons
/// or tabs separate fields (whichever the header line uses); whitespace around fields
/// and a UTF-8 byte-order mark are accepted.
pub fn read_columns(path: &Path, columns: &[&str]) -> Result<Vec<Vec<f64>>, ImportError> {
    let bytes = read_file(path)?;
    read_columns_from(&bytes, path, columns)
}

/// Another tool's CSV, whole: a regular file of at most 2 GiB (a FIFO or a device is
/// refused at once, as the datalog reader refuses them).
fn read_file(path: &Path) -> Result<Vec<u8>, ImportError> {
    Ok(crate::datalog::read_regular_file(
        path,
        crate::datalog::limits::MAX_LOG_BYTES,
        "CSV file",
        "2 GiB",
    )?)
}

/// [`read_columns`] on bytes already read; `path` names them in errors.
pub fn read_columns_from(
    bytes: &[u8],
    path: &Path,
    columns: &[&str],
) -> Result<Vec<Vec<f64>>, ImportError> {
    read_columns_lines(bytes, path, columns).map(|(cols, _)| cols)
}

/// [`read_columns_from`], with the file's line number of each row.
fn read_columns_lines(
    bytes: &[u8],
    path: &Path,
    columns: &[&str],
) -> Result<(Vec<Vec<f64>>, Vec<u64>), ImportError> {
    let first_line = bytes.split(|&b| b == b'\n').next().unwrap_or(&[]);
    let delimiter = [b',', b';', b'\t']
        .into_iter()
        .max_by_key(|d| first_line.iter().filter(|b| *b == d).count())
        .unwrap_or(b',');
    let mut rdr = csv::ReaderBuilder::new()
        .delimiter(delimiter)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let csv_err = |source| ImportError::Csv {
        path: path.to_path_buf(),
        source,
    };
    let headers: Vec<String> = rdr
        .headers()
        .map_err(csv_err)?
        .iter()
        .map(|h| h.trim_start_matches('\u{feff}').trim().to_string())
        .collect();
    if headers.iter().all(String::is_empty) {
        return Err(ImportError::Empty {
            path: path.to_path_buf(),
        });
    }
    let mut index = Vec::with_capacity(columns.len());
    for &c in columns {
        let i = headers
            .iter()
            .position(|h| h == c)
            .ok_or_else(|| ImportError::MissingColumn {
                path: path.to_path_buf(),
                column: c.to_string(),
                available: headers.join(", "),
            })?;
        index.push(i);
    }
    let mut out: Vec<Vec<f64>> = vec![Vec::new(); columns.len()];
    let mut lines = Vec::new();
    let mut record = csv::StringRecord::new();
    while rdr.read_record(&mut record).map_err(csv_err)? {
        let line = record.position().map_or(0, |p| p.line());
        lines.push(line);
        if record.len() != headers.len() {
            return Err(ImportError::FieldCount {
                path: path.to_path_buf(),
                line,
                expected: headers.len(),
                found: record.len(),
            });
        }
        for (k, &i) in index.iter().enumerate() {
            let text = record.get(i).unwrap_or("");
            let v: f64 = text
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| ImportError::BadNumber {
                    path: path.to_path_buf(),
                    line,
                    column: columns[k].to_string(),
                    text: text.to_string(),
                })?;
            out[k].push(v);
        }
    }
    if out.first().is_none_or(Vec::is_empty) {
        return Err(ImportError::NoRows {
            path: path.to_path_buf(),
        });
    }
    Ok((out, lines))
}

/// How another tool's CSV maps onto nxtscope's samples: which columns hold time, angle
/// and (optionally) PWM, and in which units.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnMap {
    pub time_col: String,
    pub angle_col: String,
    /// The PWM column, in % (the power the program set); absent: the log has no PWM.
    pub pwm_col: Option<String>,
    pub time_unit: TimeUnit,
    pub angle_unit: AngleUnit,
}

/// Read a foreign CSV as nxtscope samples of `port`, with the battery at `battery_v`:
/// time in s and angle in degrees, both from the first row (an NXC `CurrentTick()`
/// counts from the brick's start); speed `Δθ/Δt` over each row's interval (0 on the
/// first row); PWM from the PWM column as both the commanded and the applied PWM, or
/// NaN (not drawn) without one. Times must increase from row to row: a repeated or
/// earlier time is an error naming its line.
pub fn read_mapped(
    path: &Path,
    map: &ColumnMap,
    port: crate::backend::Port,
    battery_v: f64,
) -> Result<Vec<crate::datalog::Sample>, ImportError> {
    let bytes = read_file(path)?;
    read_mapped_from(&bytes, path, map, port, battery_v)
}

/// [`read_mapped`] on bytes already read; `path` names them in errors.
pub fn read_mapped_from(
    bytes: &[u8],
    path: &Path,
    map: &ColumnMap,
    port: crate::backend::Port,
    battery_v: f64,
) -> Result<Vec<crate::datalog::Sample>, ImportError> {
    let mut names = vec![map.time_col.as_str(), map.angle_col.as_str()];
    if let Some(p) = &map.pwm_col {
        names.push(p.as_str());
    }
    let (cols, lines) = read_columns_lines(bytes, path, &names)?;
    let (t0, a0) = (cols[0][0], cols[1][0]);
    let mut out = Vec::with_capacity(cols[0].len());
    let mut prev: Option<(f64, f64)> = None;
    for i in 0..cols[0].len() {
        let t_s = (cols[0][i] - t0) * map.time_unit.to_s();
        let angle_deg = (cols[1][i] - a0) * map.angle_unit.to_deg();
        let speed_dps = match prev {
            None => 0.0,
            Some((pt, pa)) => {
                if t_s <= pt {
                    return Err(ImportError::TimeNotIncreasing {
                        path: path.to_path_buf(),
                        line: lines[i],
                        column: map.time_col.clone(),
                        text: cols[0][i].to_string(),
                        previous: cols[0][i - 1].to_string(),
                    });
                }
                (angle_deg - pa) / (t_s - pt)
            }
        };
        prev = Some((t_s, angle_deg));
        let pwm_pct = cols.get(2).map_or(f64::NAN, |c| c[i]);
        out.push(crate::datalog::Sample::measured(
            t_s, port, angle_deg, speed_dps, pwm_pct, battery_v,
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_named_columns_with_any_delimiter() {
        let csv = b"time;motorPIDdegrees;power\n0;0;100\n50;12;100\n100;40;100\n";
        let cols =
            read_columns_from(csv, Path::new("robotc.csv"), &["time", "motorPIDdegrees"]).unwrap();
        assert_eq!(cols, vec![vec![0.0, 50.0, 100.0], vec![0.0, 12.0, 40.0]]);
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let csv = b"t,deg\n0,0\n20,abc\n";
        let e = read_columns_from(csv, Path::new("nxc.csv"), &["t", "deg"]).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("nxc.csv")
                && m.contains("line 3")
                && m.contains("'deg'")
                && m.contains("abc"),
            "{m}"
        );
        let e = read_columns_from(csv, Path::new("nxc.csv"), &["time"]).unwrap_err();
        assert!(
            e.to_string()
                .contains("no column 'time' (the header has: t, deg)"),
            "{e}"
        );
        let e = read_columns_from(b"t,deg\n", Path::new("x.csv"), &["t"]).unwrap_err();
        assert!(matches!(e, ImportError::NoRows { .. }));
        let e = read_columns_from(b"t,deg\n0,1\n2\n", Path::new("x.csv"), &["t"]).unwrap_err();
        assert!(e.to_string().contains("line 3: expected 2 fields"), "{e}");
    }
}
