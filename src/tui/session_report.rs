//! `W` on the lab sheet: the lab report ([`crate::report`], as `nxtscope report` writes
//! it) of the datalogs this session recorded with `w`, written to a new file in the
//! logs folder, `report-<UTC time>.md` with its figures in `report-<UTC time>_files/`,
//! never over a file. A recording still going is left out (its sidecar is written when
//! it stops); nothing is written when nothing was recorded.

use std::path::{Path, PathBuf};

use super::app::App;
use crate::report::{self, ReportError, Selection};

/// Why no report was written.
#[derive(Debug, thiserror::Error)]
pub enum SessionReportError {
    #[error("nothing recorded in this session yet: w records a datalog, W then reports it")]
    NothingRecorded,
    #[error(
        "the only recording, {}, is still going: w stops it, then W reports it",
        .0.display()
    )]
    StillRecording(PathBuf),
    #[error("no free report name in {}", .0.display())]
    NoName(PathBuf),
    #[error(transparent)]
    Report(#[from] ReportError),
    #[error("the report's writer stopped: {0}")]
    Writer(String),
}

/// The report to write, taken from the App: the closed recordings and where to write.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportJob {
    logs: Vec<PathBuf>,
    dir: PathBuf,
    /// The recording going on, left out.
    left_out: Option<PathBuf>,
}

/// What [`ReportJob::write`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Wrote {
    pub written: report::Written,
    /// The recordings in it.
    pub recordings: usize,
    pub left_out: Option<PathBuf>,
    /// Files the report could not use (their warnings are in it).
    pub skipped: usize,
}

/// The report of the App's closed recordings, to be written in `dir`.
pub fn prepare(app: &App, dir: &Path) -> Result<ReportJob, SessionReportError> {
    let going = app.status.recording.clone();
    let logs: Vec<PathBuf> = app
        .recorded
        .iter()
        .filter(|p| going.as_deref() != Some(p.as_path()))
        .cloned()
        .collect();
    match (logs.is_empty(), going) {
        (true, Some(p)) => Err(SessionReportError::StillRecording(p)),
        (true, None) => Err(SessionReportError::NothingRecorded),
        (false, left_out) => Ok(ReportJob {
            logs,
            dir: dir.to_path_buf(),
            left_out,
        }),
    }
}

/// The most report names tried in one second.
const MAX_NAMES: u32 = 100;

/// `dir/report-<time>.md` (then `-2`, `-3`, …) whose file and figure folder are both free.
fn free_name(dir: &Path) -> Result<PathBuf, SessionReportError> {
    let stamp = crate::datalog::compact_utc_now();
    (1..=MAX_NAMES)
        .map(|n| match n {
            1 => dir.join(format!("report-{stamp}.md")),
            n => dir.join(format!("report-{stamp}-{n}.md")),
        })
        .find(|p| {
            let free = |p: &Path| std::fs::symlink_metadata(p).is_err();
            free(p) && free(&report::markdown::files_dir(p))
        })
        .ok_or_else(|| SessionReportError::NoName(dir.to_path_buf()))
}

impl ReportJob {
    /// Build the report from the recordings and write it (figures drawn: take it off
    /// the screen's thread).
    pub fn write(self) -> Result<Wrote, SessionReportError> {
        // A recording removed since is not there to report; the others are.
        let logs: Vec<PathBuf> = self.logs.into_iter().filter(|p| p.is_file()).collect();
        if logs.is_empty() {
            return Err(SessionReportError::NothingRecorded);
        }
        let built = report::build(&logs, Selection::All)?;
        let out = free_name(&self.dir)?;
        let written = report::write(&built, &out, false, false)?;
        Ok(Wrote {
            written,
            recordings: logs.len(),
            left_out: self.left_out,
            skipped: built.skipped.len(),
        })
    }
}

/// `W` at once (the tests' and the headless loop's way): write and say.
pub fn write_and_say(app: &mut App, dir: &Path) {
    let wrote = prepare(app, dir).and_then(ReportJob::write);
    say_written(app, wrote);
}

/// Say in the status line where the report went, or why there is none.
pub fn say_written(app: &mut App, wrote: Result<Wrote, SessionReportError>) {
    match wrote {
        Ok(w) => {
            let plural = |n: usize, one: &str| {
                if n == 1 {
                    format!("1 {one}")
                } else {
                    format!("{n} {one}s")
                }
            };
            let mut text = format!(
                "report written: {} ({}, {})",
                w.written.report.display(),
                plural(w.recordings, "recording"),
                plural(w.written.figures.len(), "figure")
            );
            if w.skipped > 0 {
                text.push_str(&format!(
                    "; {} skipped, said in it",
                    plural(w.skipped, "file")
                ));
            }
            if let Some(p) = &w.left_out {
                text.push_str(&format!("; {} is still recording: not in it", p.display()));
            }
            app.say(text, false);
        }
        Err(e @ (SessionReportError::NothingRecorded | SessionReportError::StillRecording(_))) => {
            app.say(format!("no report: {e}"), true)
        }
        Err(e) => app.say(format!("cannot write the report: {e}"), true),
    }
}
