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
}

/// Read the named columns of a CSV file as numbers, in the order asked. Commas, semicolons
/// or tabs separate fields (whichever the header line uses); whitespace around fields
/// and a UTF-8 byte-order mark are accepted.
pub fn read_columns(path: &Path, columns: &[&str]) -> Result<Vec<Vec<f64>>, ImportError> {
    let bytes = std::fs::read(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_columns_from(&bytes, path, columns)
}

/// [`read_columns`] on bytes already read; `path` names them in errors.
pub fn read_columns_from(
    bytes: &[u8],
    path: &Path,
    columns: &[&str],
) -> Result<Vec<Vec<f64>>, ImportError> {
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
    let mut record = csv::StringRecord::new();
    while rdr.read_record(&mut record).map_err(csv_err)? {
        let line = record.position().map_or(0, |p| p.line());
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
