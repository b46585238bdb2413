//! The runs of a session: every datalog whose sidecar reads, from the folders searched
//! (not recursively) and the files named, each with its experiment's kind; a TUI
//! recording's procedures each a run of its own, in their labs.
//!
//! A sidecar that does not read (broken JSON, a newer format, an unknown experiment)
//! is skipped with a warning naming the file and why, never an error: a session's
//! folder often holds a run that was killed or a file from elsewhere, and the report
//! of everything that does read is still wanted. The warnings are printed on stderr
//! and listed at the end of the report.

use std::path::{Path, PathBuf};

use super::ReportError;
use crate::datalog::{self, Sidecar};
use crate::experiment::{ExperimentKind, ProcedureRecord};

/// One run: its datalog, its sidecar and its kind. A procedure of a TUI recording is a
/// run of its own ([`placed`]): its sidecar is the recording's with the procedure's
/// experiment, params and results, and `span_s` is its part of the log.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub csv: PathBuf,
    pub sidecar: Sidecar,
    pub kind: ExperimentKind,
    /// A TUI recording's procedure: its span of the log's time (`t_s`), s.
    pub span_s: Option<(f64, f64)>,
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
            Ok(run) => found.runs.extend(placed(run)),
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
    Ok(Run {
        csv,
        sidecar,
        kind,
        span_s: None,
    })
}

/// A TUI recording's procedures, each a run of the experiment a CLI run of it is, in
/// the order they ran (the recording as it is when it holds none, or is no recording).
pub fn placed(run: Run) -> Vec<Run> {
    if run.kind != ExperimentKind::Tui {
        return vec![run];
    }
    let records: Vec<ProcedureRecord> = run
        .sidecar
        .results
        .get("procedures")
        .and_then(|p| serde_json::from_value(p.clone()).ok())
        .unwrap_or_default();
    if records.is_empty() {
        return vec![run];
    }
    let timing = run.sidecar.results.get("loop").cloned();
    records
        .into_iter()
        .map(|r| {
            let mut sidecar = run.sidecar.clone();
            sidecar.experiment = r.experiment.as_str().to_string();
            merge(&mut sidecar.params, &r.params);
            sidecar.results = r.results;
            if let (Some(t), Some(obj)) = (&timing, sidecar.results.as_object_mut()) {
                obj.insert("loop".into(), t.clone());
            }
            Run {
                csv: run.csv.clone(),
                sidecar,
                kind: r.experiment,
                span_s: Some((r.from_s, r.to_s)),
            }
        })
        .collect()
}

/// Copy the keys of `from` (an object) into `into` (an object).
fn merge(into: &mut serde_json::Value, from: &serde_json::Value) {
    if let (Some(obj), Some(src)) = (into.as_object_mut(), from.as_object()) {
        for (k, v) in src {
            obj.insert(k.clone(), v.clone());
        }
    }
}
