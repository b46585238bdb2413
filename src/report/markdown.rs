//! The report as Markdown (pandoc's and GitHub's: pipe tables, `[^n]` footnotes), with
//! its figures as PNG files in `<stem>_files/` beside it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{Part, PartBody, Report, ReportError, RunBlock, Table};
use crate::figure::{self, Existing};

/// The folder of a Markdown report's figures: `REPORT.md` → `REPORT_files`.
pub fn files_dir(report: &Path) -> PathBuf {
    let stem = report
        .file_stem()
        .map_or_else(|| "report".into(), |s| s.to_string_lossy().into_owned());
    report.with_file_name(format!("{stem}_files"))
}

/// Write the report to `out` and its figures beside it; the figures written.
pub fn write(report: &Report, out: &Path, force: bool) -> Result<Vec<PathBuf>, ReportError> {
    let dir = files_dir(out);
    let dir_name = dir.file_name().map_or_else(
        || "report_files".into(),
        |n| n.to_string_lossy().into_owned(),
    );
    let figs = report.figures();
    let mut written = Vec::new();
    if !figs.is_empty() {
        std::fs::create_dir_all(&dir).map_err(|e| ReportError::Write {
            path: dir.clone(),
            source: e,
        })?;
    }
    let existing = if force {
        Existing::Replace
    } else {
        Existing::Refuse
    };
    for f in figs {
        let path = dir.join(format!("{}.png", f.stem));
        figure::save(&f.figure, &path, super::FIGURE_SIZE_PX, existing)?;
        written.push(path);
    }
    super::write_file(out, render(report, &dir_name).as_bytes())?;
    Ok(written)
}

/// The Markdown text, the figures linked as `files/<stem>.png`.
pub fn render(report: &Report, files: &str) -> String {
    let mut w = Writer {
        out: String::new(),
        files: files.to_string(),
        footnotes: 0,
        tables: 0,
    };
    w.header(report);
    for s in &report.sections {
        let _ = write!(w.out, "\n## {}\n\n{}\n", s.title, s.intro);
        for p in &s.parts {
            w.part(p);
        }
    }
    if !report.skipped.is_empty() {
        w.out.push_str("\n## Files not used\n\n");
        for s in &report.skipped {
            let _ = writeln!(w.out, "- `{}`: {}", s.path.display(), cell(&s.why));
        }
    }
    w.out
}

struct Writer {
    out: String,
    files: String,
    footnotes: usize,
    tables: usize,
}

impl Writer {
    fn header(&mut self, r: &Report) {
        let sources: Vec<String> = r
            .sources
            .iter()
            .map(|p| format!("`{}`", p.display()))
            .collect();
        let _ = write!(
            self.out,
            "# Lab report: position and speed control of the NXT motor\n\n\
             Made by nxtscope {} on {} from {} (`nxtscope report`). Every number is the \
             run's own, from its datalog's sidecar; the papers' numbers stand beside them \
             where the papers give them.\n",
            r.version,
            r.built_utc,
            sources.join(", ")
        );
        let missing = r.missing();
        if !missing.is_empty() {
            self.out.push_str("\n**Missing labs:**\n\n");
            for s in missing {
                let _ = writeln!(self.out, "- {}", s.title);
            }
        }
    }

    fn part(&mut self, p: &Part) {
        let _ = write!(self.out, "\n### {}\n\n", p.title);
        match &p.body {
            PartBody::Missing { command } => {
                let _ = writeln!(
                    self.out,
                    "**Missing:** no run of this part in the logs. Make it with `{command}`."
                );
            }
            PartBody::Runs(runs) => {
                for r in runs {
                    self.block(r);
                }
            }
            PartBody::Summary { tables, runs } => {
                for t in tables {
                    self.table(t);
                }
                for r in runs {
                    self.block(r);
                }
            }
        }
    }

    fn block(&mut self, b: &RunBlock) {
        self.out.push_str("Conditions:\n\n");
        for (k, v) in b.conditions.lines() {
            let _ = writeln!(self.out, "- {k}: {}", cell(&v));
        }
        self.out.push('\n');
        for t in &b.tables {
            self.table(t);
        }
        for f in &b.figures {
            let _ = write!(
                self.out,
                "![{}]({}/{}.png)\n\n",
                cell(&f.caption),
                self.files,
                f.stem
            );
        }
        for n in &b.notes {
            let _ = write!(self.out, "*Note:* {}\n\n", cell(n));
        }
    }

    fn table(&mut self, t: &Table) {
        self.tables += 1;
        let marks: Vec<usize> = t
            .footnotes
            .iter()
            .map(|_| {
                self.footnotes += 1;
                self.footnotes
            })
            .collect();
        let refs: String = marks.iter().map(|n| format!("[^{n}]")).collect();
        let _ = write!(
            self.out,
            "**Table {}.** {}{refs}\n\n",
            self.tables,
            cell(&t.caption)
        );
        let head: Vec<String> = t.header.iter().map(|h| cell(h)).collect();
        let _ = writeln!(self.out, "| {} |", head.join(" | "));
        let rule: Vec<&str> = t.header.iter().map(|_| "---").collect();
        let _ = writeln!(self.out, "|{}|", rule.join("|"));
        for row in &t.rows {
            let cells: Vec<String> = row.iter().map(|c| cell(&c.to_string())).collect();
            let _ = writeln!(self.out, "| {} |", cells.join(" | "));
        }
        self.out.push('\n');
        for (n, text) in marks.iter().zip(&t.footnotes) {
            let _ = writeln!(self.out, "[^{n}]: {}", cell(text));
        }
        if !marks.is_empty() {
            self.out.push('\n');
        }
    }
}

/// Text made safe inside a Markdown table cell or line: `|` escaped, no line breaks.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    #[test]
    fn figures_go_beside_the_report_and_cells_keep_their_pipes() {
        assert_eq!(
            super::files_dir(Path::new("out/lab.md")),
            Path::new("out/lab_files")
        );
        assert_eq!(super::cell("1/|L(jω)|\nx"), "1/\\|L(jω)\\| x");
    }
}
