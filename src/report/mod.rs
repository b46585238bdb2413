//! The lab report (`nxtscope report`): the session's runs found by their sidecars
//! ([`find`]), each lab's tables and figures assembled in the papers' order ([`labs`],
//! the conditions of each run in [`conditions`], what the CLI's analysis left in a
//! sidecar's `results` read back in [`record`]), and the report written as Markdown
//! with its figures beside it ([`markdown`]), as one self-contained HTML file
//! ([`html`]), or its tables as a LaTeX fragment ([`tex`]).
//!
//! The [`Report`] is data (sections, tables of typed cells, figures to draw); the
//! writers only lay it out, so every format prints the same numbers.

pub mod conditions;
pub mod find;
pub mod html;
pub mod labs;
pub mod markdown;
pub mod record;
pub mod tables;
pub mod tex;

use std::fmt;
use std::path::{Path, PathBuf};

pub use conditions::Conditions;
pub use find::{Run, Skipped};
pub use labs::Lab;

/// Everything that can stop a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A path named on the command line that is not there.
    #[error("{}: no such file or folder", .0.display())]
    NotFound(PathBuf),
    #[error("{}: cannot read: {source}", .path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: cannot write: {source}", .path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The report's file exists and `--force` was not given.
    #[error("{}: already exists (give another name, or --force to replace it)", .0.display())]
    Exists(PathBuf),
    #[error("{}: the report's name must end in .md or .html", .0.display())]
    Format(PathBuf),
    #[error(transparent)]
    Figure(#[from] crate::figure::FigureError),
}

/// Which runs of a lab the report shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// The latest run of each lab (for lab 2's steps, the latest of each set of gains).
    Latest,
    /// Every run.
    All,
}

/// One cell of a table: text, or a number with its printed precision.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Text(String),
    /// `value` printed with `decimals` decimals.
    Num {
        value: f64,
        decimals: usize,
    },
    /// Nothing to show (the run has no such value, or the paper gives none).
    Empty,
}

impl Cell {
    pub fn text(s: impl Into<String>) -> Cell {
        Cell::Text(s.into())
    }

    pub fn num(value: f64, decimals: usize) -> Cell {
        Cell::Num { value, decimals }
    }

    /// A number, or [`Cell::Empty`] where there is none.
    pub fn opt(value: Option<f64>, decimals: usize) -> Cell {
        value.map_or(Cell::Empty, |v| Cell::num(v, decimals))
    }
}

impl fmt::Display for Cell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Cell::Text(s) => f.write_str(s),
            Cell::Num { value, decimals } => write!(f, "{value:.decimals$}"),
            Cell::Empty => f.write_str("—"),
        }
    }
}

/// A table as the papers print one: a caption, a header, rows, and footnotes.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub caption: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<Cell>>,
    pub footnotes: Vec<String>,
}

impl Table {
    pub fn new(caption: impl Into<String>, header: &[&str]) -> Table {
        Table {
            caption: caption.into(),
            header: header.iter().map(|h| h.to_string()).collect(),
            rows: Vec::new(),
            footnotes: Vec::new(),
        }
    }

    pub fn row(&mut self, cells: Vec<Cell>) {
        self.rows.push(cells);
    }
}

/// A figure of a run, to be drawn by the writer (PNG beside Markdown, SVG inline in HTML).
#[derive(Debug, Clone)]
pub struct ReportFigure {
    /// The file stem of the figure beside a Markdown report, unique in the report.
    pub stem: String,
    pub caption: String,
    pub figure: crate::figure::Figure,
}

/// What one run contributes to its lab's section.
#[derive(Debug, Clone)]
pub struct RunBlock {
    pub conditions: Conditions,
    pub tables: Vec<Table>,
    pub figures: Vec<ReportFigure>,
    /// What the reader should know: a note of the run's analysis, a figure that could
    /// not be drawn.
    pub notes: Vec<String>,
}

/// A part of a lab: its runs, or the command that makes the missing one.
#[derive(Debug, Clone)]
pub struct Part {
    pub title: String,
    pub body: PartBody,
}

#[derive(Debug, Clone)]
pub enum PartBody {
    /// The runs shown (at least one).
    Runs(Vec<RunBlock>),
    /// No run: the command (and TUI key) that makes one.
    Missing { command: String },
    /// Tables made of several runs at once (lab 2's steps against the tuning table).
    Summary {
        tables: Vec<Table>,
        runs: Vec<RunBlock>,
    },
}

/// One lab's section, in the papers' order.
#[derive(Debug, Clone)]
pub struct Section {
    pub lab: Lab,
    pub title: String,
    /// One line on what the lab is, from the papers.
    pub intro: String,
    pub parts: Vec<Part>,
}

impl Section {
    /// Whether no part of the lab has a run.
    pub fn is_missing(&self) -> bool {
        self.parts
            .iter()
            .all(|p| matches!(p.body, PartBody::Missing { .. }))
    }
}

/// The whole report.
#[derive(Debug, Clone)]
pub struct Report {
    /// nxtscope's version that built the report.
    pub version: String,
    /// When it was built, RFC 3339 UTC.
    pub built_utc: String,
    /// Where the runs were looked for.
    pub sources: Vec<PathBuf>,
    pub sections: Vec<Section>,
    /// Files that were not used, and why.
    pub skipped: Vec<Skipped>,
}

impl Report {
    /// The labs with no run at all.
    pub fn missing(&self) -> Vec<&Section> {
        self.sections.iter().filter(|s| s.is_missing()).collect()
    }

    /// Every figure of the report, in order.
    pub fn figures(&self) -> Vec<&ReportFigure> {
        let mut out = Vec::new();
        for s in &self.sections {
            for p in &s.parts {
                let runs = match &p.body {
                    PartBody::Runs(r) | PartBody::Summary { runs: r, .. } => r.as_slice(),
                    PartBody::Missing { .. } => &[],
                };
                for r in runs {
                    out.extend(r.figures.iter());
                }
            }
        }
        out
    }
}

/// Build the report of the logs in `paths` (folders are searched, files taken as named).
pub fn build(paths: &[PathBuf], selection: Selection) -> Result<Report, ReportError> {
    let found = find::find(paths)?;
    let mut skipped = found.skipped;
    let sections = labs::sections(&found.runs, selection, &mut skipped);
    Ok(Report {
        version: env!("CARGO_PKG_VERSION").to_string(),
        built_utc: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        sources: paths.to_vec(),
        sections,
        skipped,
    })
}

/// The output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutFormat {
    Markdown,
    Html,
}

impl OutFormat {
    /// The format of `path`, by its extension.
    pub fn of(path: &Path) -> Result<OutFormat, ReportError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("md" | "markdown") => Ok(OutFormat::Markdown),
            Some("html" | "htm") => Ok(OutFormat::Html),
            _ => Err(ReportError::Format(path.to_path_buf())),
        }
    }
}

/// What [`write`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    pub report: PathBuf,
    /// The figure files (Markdown), or none (HTML: inline).
    pub figures: Vec<PathBuf>,
    /// The LaTeX fragment, if asked for.
    pub tex: Option<PathBuf>,
}

/// Size of the report's figures, in pixels.
pub const FIGURE_SIZE_PX: (u32, u32) = (1200, 750);

/// Write `report` to `out` (.md with `<stem>_files/` beside it, or .html), and with
/// `tex` the tables as a LaTeX fragment `<stem>.tex`. An existing file is refused unless
/// `force`.
pub fn write(report: &Report, out: &Path, force: bool, tex: bool) -> Result<Written, ReportError> {
    let format = OutFormat::of(out)?;
    let tex_path = tex.then(|| out.with_extension("tex"));
    for p in std::iter::once(out).chain(tex_path.as_deref()) {
        if !force && std::fs::symlink_metadata(p).is_ok() {
            return Err(ReportError::Exists(p.to_path_buf()));
        }
    }
    let figures = match format {
        OutFormat::Markdown => markdown::write(report, out, force)?,
        OutFormat::Html => {
            let text = html::render(report)?;
            write_file(out, text.as_bytes())?;
            Vec::new()
        }
    };
    if let Some(p) = &tex_path {
        write_file(p, tex::render(report).as_bytes())?;
    }
    Ok(Written {
        report: out.to_path_buf(),
        figures,
        tex: tex_path,
    })
}

/// Write `bytes` to `path` (replacing it: the caller has checked `--force`).
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    std::fs::write(path, bytes).map_err(|e| ReportError::Write {
        path: path.to_path_buf(),
        source: e,
    })
}
