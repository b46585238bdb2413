//! The runs of a session: every datalog whose sidecar reads, from the folders searched
//! (not recursively) and the files named, each with its experiment's kind.
//!
//! A sidecar that does not read (broken JSON, a newer format, an unknown experiment)
//! is skipped with a warning naming the file and why, never an error: a session's
//! folder often holds a run that was killed or a file from elsewhere, and the report
//! of everything that does read is still wanted. The warnings are printed on stderr
//! and listed at the end of the report.

use std::path::{Path, PathBuf};

use super::ReportError;
use crate::datalog::{self, Sidecar};
use crate::experiment::ExperimentKind;

/// One run: its datalog, its sidecar and its kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub csv: PathBuf,
    pub sidecar: Sidecar,
    pub kind: ExperimentKind,
}

impl Run {
    /// The datalog's file name, for tables and captions.
    pub fn name(&self) -> String {
        self.csv.file_name().map_or_else(
            || self.csv.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    }
}

/// A file the report did not use, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    pub path: PathBuf,
    pub why: String,
}

impl std::fmt::Display for Skipped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: skipped: {}", self.path.display(), self.why)
    }
}

/// The runs found, oldest first, and the files skipped.
#[derive(Debug, Clone, Default)]
pub struct Found {
    pub runs: Vec<Run>,
    pub skipped: Vec<Skipped>,
}

/// The runs of `paths`: a folder's `*.json` sidecars that have their `.csv` beside them,
/// and each file named (its `.csv` or its `.json`). Sorted by start time, then name.
pub fn find(paths: &[PathBuf]) -> Result<Found, ReportError> {
    let mut sidecars = Vec::new();
    for p in paths {
        let meta = std::fs::metadata(p).map_err(|_| ReportError::NotFound(p.clone()))?;
        if meta.is_dir() {
            sidecars.extend(sidecars_in(p)?);
        } else {
            sidecars.push(datalog::sidecar_path(p));
        }
    }
    sidecars.sort();
    sidecars.dedup();
    let mut found = Found::default();
    for side in sidecars {
        match read_run(&side) {
            Ok(run) => found.runs.push(run),
            Err(why) => found.skipped.push(Skipped { path: side, why }),
        }
    }
    found.runs.sort_by(|a, b| {
        a.sidecar
            .created_utc
            .cmp(&b.sidecar.created_utc)
            .then_with(|| a.csv.cmp(&b.csv))
    });
    Ok(found)
}

/// The sidecars of a folder (`*.json`, not hidden).
fn sidecars_in(dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let read_err = |e| ReportError::Read {
        path: dir.to_path_buf(),
        source: e,
    };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(read_err)? {
        let path = entry.map_err(read_err)?.path();
        let hidden = path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with('.'));
        if !hidden && path.extension().is_some_and(|e| e == "json") {
            out.push(path);
        }
    }
    Ok(out)
}

/// The run of a sidecar, or why it cannot be used.
fn read_run(side: &Path) -> Result<Run, String> {
    let csv = side.with_extension("csv");
    if !csv.is_file() {
        return Err(format!("its datalog {} is not there", csv.display()));
    }
    // The error names the file first; the report names it already.
    let sidecar = datalog::read_sidecar(side).map_err(|e| {
        let text = e.to_string();
        let prefix = format!("{}: ", side.display());
        text.strip_prefix(&prefix)
            .map_or(text.clone(), str::to_string)
    })?;
    let kind = sidecar
        .experiment
        .parse::<ExperimentKind>()
        .map_err(|e| format!("its sidecar names an {e}"))?;
    Ok(Run { csv, sidecar, kind })
}
