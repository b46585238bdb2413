//! `nxtscope report`: the lab report of a session's logs ([`crate::report`]).

use std::io::Write;

use super::{CliError, ReportArgs};
use crate::report::{self, Selection};

pub(super) fn report(a: &ReportArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let sources = if a.logs.is_empty() {
        vec![std::path::PathBuf::from("logs")]
    } else {
        a.logs.clone()
    };
    let selection = if a.all {
        Selection::All
    } else {
        Selection::Latest
    };
    // The format first: a wrong name is refused before any log is read.
    report::OutFormat::of(&a.out)?;
    let built = report::build(&sources, selection)?;
    for s in &built.skipped {
        eprintln!("nxtscope: warning: {s}");
    }
    let written = report::write(&built, &a.out, a.force, a.tex)?;
    let missing: Vec<&str> = built.missing().iter().map(|s| s.title.as_str()).collect();
    if a.json {
        let v = serde_json::json!({
            "out": written.report.display().to_string(),
            "figures": written.figures.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "tex": written.tex.as_ref().map(|p| p.display().to_string()),
            "labs": built.sections.len(),
            "missing": missing,
            "skipped": built.skipped.iter().map(ToString::to_string).collect::<Vec<_>>(),
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        writeln!(
            out,
            "wrote {} ({} labs, {} missing{}{})",
            written.report.display(),
            built.sections.len(),
            missing.len(),
            if written.figures.is_empty() {
                String::new()
            } else {
                format!(", {} figures beside it", written.figures.len())
            },
            written
                .tex
                .as_ref()
                .map_or(String::new(), |t| format!(", tables in {}", t.display()))
        )?;
        for m in missing {
            writeln!(out, "  missing: {m}")?;
        }
    }
    Ok(())
}
