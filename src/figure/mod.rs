//! Lab-report figures: the papers' plots, drawn with plotters to PNG (print quality,
//! 1600×1000 by default) or SVG (text kept as `<text>`, so it stays searchable and
//! editable). A [`Figure`] is a title and stacked [`Panel`]s sharing one x axis; each
//! panel has labelled axes with units, lines, shaded bands, rules, spans and markers, and
//! a legend of everything labelled. [`build`] makes the figures of a datalog (the kind
//! picked from its sidecar's experiment) and of a model's Bode plot; the TUI makes the
//! figure of the screen it shows. Fonts are DejaVu Sans, built into the binary, so a
//! machine without fonts draws the same figure.

pub mod build;

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The default size of a figure, in pixels (PNG) or user units (SVG).
pub const DEFAULT_SIZE_PX: (u32, u32) = (1600, 1000);

/// The figures nxtscope draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FigureKind {
    /// Speed and applied PWM against time, the hold interval shaded (paper 000 fig. 1).
    SpeedPwm,
    /// Sustained oscillation with Ku and Tu marked (paper 000 fig. 3).
    Oscillation,
    /// A position step with the design spec: overshoot limit, settling band and limit,
    /// pass/fail in the legend (paper 000 fig. 4).
    Step,
    /// Measured against the identified model, with the error below (paper 000 fig. 5,
    /// paper 001 fig. 5).
    ModelFit,
    /// The closed-loop step, predicted by the model and measured (paper 000 fig. 6, 7).
    ClosedLoop,
    /// Bode magnitude and phase with the gain and phase margins marked.
    Bode,
    /// The speed difference E with and without cross-coupling (paper 001 fig. 7).
    CrossCoupled,
    /// Angle, speed and PWM against time (any log).
    Trace,
}

impl FigureKind {
    /// The kind's name on the command line and in file names.
    pub fn name(self) -> &'static str {
        match self {
            FigureKind::SpeedPwm => "speed-pwm",
            FigureKind::Oscillation => "oscillation",
            FigureKind::Step => "step",
            FigureKind::ModelFit => "model-fit",
            FigureKind::ClosedLoop => "closed-loop",
            FigureKind::Bode => "bode",
            FigureKind::CrossCoupled => "cross-coupled",
            FigureKind::Trace => "trace",
        }
    }
}

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("{}: the figure's file name must end in .png or .svg", .0.display())]
    Format(std::path::PathBuf),
    #[error("{}: cannot write the figure: {why}", .path.display())]
    Write {
        path: std::path::PathBuf,
        why: String,
    },
    #[error(
        "{}: already exists: a figure never overwrites a file (give another name, or --force \
         to replace it)",
        .0.display()
    )]
    Exists(std::path::PathBuf),
    #[error("figure size {0}×{1}: give 200×150 to 8000×8000 pixels")]
    Size(u32, u32),
    #[error("drawing the figure failed: {0}")]
    Draw(String),
    #[error("the built-in font could not be loaded")]
    Font,
    #[error("{what}: {why}")]
    Data { what: String, why: String },
    #[error(transparent)]
    Lti(#[from] crate::control::lti::LtiError),
    #[error(transparent)]
    Ident(#[from] crate::control::ident::IdentError),
    #[error(transparent)]
    Metrics(#[from] crate::control::metrics::MetricsError),
    #[error(transparent)]
    Design(#[from] crate::control::design::DesignError),
    #[error(transparent)]
    Experiment(#[from] crate::experiment::ExperimentError),
}

/// An sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// The Okabe–Ito palette (readable by colour-blind readers and in grey print).
    pub const BLACK: Rgb = Rgb(0, 0, 0);
    pub const ORANGE: Rgb = Rgb(230, 159, 0);
    pub const SKY: Rgb = Rgb(86, 180, 233);
    pub const GREEN: Rgb = Rgb(0, 158, 115);
    pub const BLUE: Rgb = Rgb(0, 114, 178);
    pub const VERMILLION: Rgb = Rgb(213, 94, 0);
    pub const PURPLE: Rgb = Rgb(204, 121, 167);
    pub const GREY: Rgb = Rgb(120, 120, 120);

    fn rgb(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

/// How a line is stroked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stroke {
    Solid,
    Dashed,
    Dotted,
}

/// A data line.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Legend text (none: not in the legend).
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: Rgb,
    pub stroke: Stroke,
    /// Width in pixels at the default size.
    pub width: u32,
}

impl Line {
    /// A solid line, 3 px wide (at 1000 px high).
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, color: Rgb) -> Line {
        Line {
            label: label.into(),
            points,
            color,
            stroke: Stroke::Solid,
            width: 3,
        }
    }

    /// The same line, stroked otherwise.
    pub fn stroked(mut self, stroke: Stroke) -> Line {
        self.stroke = stroke;
        self
    }
}

/// A shaded range of x (a time interval) or of y (a tolerance band).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    pub label: String,
    pub from: f64,
    pub to: f64,
    pub color: Rgb,
}

/// A straight line across the panel at one x or y value (a limit).
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    pub label: String,
    pub at: f64,
    pub color: Rgb,
    pub stroke: Stroke,
}

/// A measured interval drawn as |←→| with its text above (Tu between two peaks).
#[derive(Debug, Clone, PartialEq)]
pub struct Span {
    pub label: String,
    pub x0: f64,
    pub x1: f64,
    pub y: f64,
    pub color: Rgb,
}

/// A marked point with a text beside it (a crossover, a peak).
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Legend text (none: not in the legend).
    pub label: String,
    /// Text beside the point (none: no text).
    pub note: String,
    pub x: f64,
    pub y: f64,
    pub color: Rgb,
}

/// Where a panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LegendAt {
    #[default]
    UpperRight,
    LowerRight,
    UpperLeft,
    LowerLeft,
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// The x axis's name with its unit, e.g. "time (s)".
    pub x_label: String,
    /// The y axis's name with its unit, e.g. "angle θ (deg)".
    pub y_label: String,
    /// Share of the figure's height (relative to the other panels).
    pub weight: u32,
    pub lines: Vec<Line>,
    /// Shaded x intervals.
    pub x_bands: Vec<Band>,
    /// Shaded y ranges.
    pub y_bands: Vec<Band>,
    /// Vertical rules at x values.
    pub x_rules: Vec<Rule>,
    /// Horizontal rules at y values.
    pub y_rules: Vec<Rule>,
    pub spans: Vec<Span>,
    pub markers: Vec<Marker>,
    pub legend: LegendAt,
    /// Fixed y range; `None`: fitted to everything drawn.
    pub y_range: Option<(f64, f64)>,
}

impl Panel {
    /// An empty panel with these axis labels and weight 1.
    pub fn new(x_label: impl Into<String>, y_label: impl Into<String>) -> Panel {
        Panel {
            x_label: x_label.into(),
            y_label: y_label.into(),
            weight: 1,
            ..Panel::default()
        }
    }

    /// Whether anything would be drawn in the plot area.
    pub fn is_empty(&self) -> bool {
        self.lines.iter().all(|l| l.points.is_empty())
            && self.x_bands.is_empty()
            && self.y_bands.is_empty()
            && self.markers.is_empty()
    }
}

/// A figure: a title, a line under it, and panels stacked on one x axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub kind: FigureKind,
    pub title: String,
    /// What the figure is of: the log, the conditions, the result in one line.
    pub subtitle: String,
    pub panels: Vec<Panel>,
    /// The x axis is logarithmic (frequency).
    pub log_x: bool,
    /// Draw x only up to here (the part of a long log that matters); `None`: all of it.
    pub x_max: Option<f64>,
}

/// The file format of a figure, from its file name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Png,
    Svg,
}

impl Format {
    /// The format `path`'s extension names (`.png` or `.svg`, any case).
    pub fn of(path: &Path) -> Result<Format, FigureError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => Err(FigureError::Format(path.to_path_buf())),
        }
    }
}

fn check_size(size: (u32, u32)) -> Result<(), FigureError> {
    if (200..=8000).contains(&size.0) && (150..=8000).contains(&size.1) {
        Ok(())
    } else {
        Err(FigureError::Size(size.0, size.1))
    }
}

/// What to do when a figure's file exists already.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Refuse ([`FigureError::Exists`]): the default, as for datalogs.
    Refuse,
    /// Replace it (`--force`), atomically: the figure is written beside it and renamed
    /// over it, so the old file stays whole until the new one is.
    Replace,
}

/// Whether a figure can be written to `path`: its format from the extension, and a
/// folder that exists.
pub fn check_out(path: &Path, existing: Existing) -> Result<Format, FigureError> {
    let format = Format::of(path)?;
    // A file, or a link (even a dangling one), is never written over unless asked.
    if existing == Existing::Refuse && std::fs::symlink_metadata(path).is_ok() {
        return Err(FigureError::Exists(path.to_path_buf()));
    }
    if existing == Existing::Replace && path.is_dir() {
        return Err(FigureError::Write {
            path: path.to_path_buf(),
            why: "it is a folder".to_string(),
        });
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(FigureError::Write {
            path: path.to_path_buf(),
            why: format!("the folder {} does not exist", dir.display()),
        });
    }
    Ok(format)
}

/// Write `fig` to `path` as PNG or SVG (by the extension), `size` pixels; an existing
/// file is refused or replaced as `existing` says.
pub fn save(
    fig: &Figure,
    path: &Path,
    size: (u32, u32),
    existing: Existing,
) -> Result<Format, FigureError> {
    let format = check_out(path, existing)?;
    let bytes = encode(fig, format, size)?;
    match existing {
        Existing::Refuse => write_new(path, &bytes)?,
        Existing::Replace => {
            let name = path
                .file_name()
                .map_or_else(Default::default, |n| n.to_os_string());
            let mut partial = std::ffi::OsString::from(".");
            partial.push(&name);
            partial.push(format!(".{}.partial", std::process::id()));
            let tmp = path.with_file_name(partial);
            write_new(&tmp, &bytes)?;
            std::fs::rename(&tmp, path).map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                FigureError::Write {
                    path: path.to_path_buf(),
                    why: e.to_string(),
                }
            })?;
        }
    }
    Ok(format)
}

/// `bytes` to a file that must not exist yet (claimed with `create_new`, so a file that
/// appeared since the check is not overwritten); half a figure is removed.
fn write_new(path: &Path, bytes: &[u8]) -> Result<(), FigureError> {
    use std::io::Write as _;
    let write_err = |e: std::io::Error| match e.kind() {
        std::io::ErrorKind::AlreadyExists => FigureError::Exists(path.to_path_buf()),
        _ => FigureError::Write {
            path: path.to_path_buf(),
            why: e.to_string(),
        },
    };
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(write_err)?;
    if let Err(e) = file.write_all(bytes).and_then(|()| file.flush()) {
        drop(file);
        let _ = std::fs::remove_file(path);
        return Err(write_err(e));
    }
    Ok(())
}

/// `fig` as the bytes of a PNG or SVG file, `size` pixels.
pub fn encode(fig: &Figure, format: Format, size: (u32, u32)) -> Result<Vec<u8>, FigureError> {
    check_size(size)?;
    match format {
        Format::Png => {
            let rgb = render_rgb(fig, size)?;
            let img = image::RgbImage::from_raw(size.0, size.1, rgb)
                .ok_or_else(|| FigureError::Draw("the image buffer has the wrong size".into()))?;
            let mut out = std::io::Cursor::new(Vec::new());
            img.write_to(&mut out, image::ImageFormat::Png)
                .map_err(|e| FigureError::Draw(e.to_string()))?;
            Ok(out.into_inner())
        }
        Format::Svg => render_svg(fig, size).map(String::into_bytes),
    }
}

/// Write `fig` as PNG to the first free name of `dir/<stem>.png`, `dir/<stem>_2.png`,
/// `dir/<stem>_3.png`, ...: each name is claimed with `create_new`, so nothing is ever
/// overwritten (a symbolic link included), however many figures are there already.
/// Returns the name written.
pub fn save_new_png(
    fig: &Figure,
    dir: &Path,
    stem: &str,
    size: (u32, u32),
) -> Result<std::path::PathBuf, FigureError> {
    use std::io::Write as _;
    let bytes = encode(fig, Format::Png, size)?;
    for n in 1..=u32::MAX {
        let path = if n == 1 {
            dir.join(format!("{stem}.png"))
        } else {
            dir.join(format!("{stem}_{n}.png"))
        };
        let write_err = |e: std::io::Error| FigureError::Write {
            path: path.clone(),
            why: e.to_string(),
        };
        let mut file = match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(write_err(e)),
        };
        if let Err(e) = file.write_all(&bytes).and_then(|()| file.flush()) {
            drop(file);
            // No half figure is left under the name.
            let _ = std::fs::remove_file(&path);
            return Err(write_err(e));
        }
        return Ok(path);
    }
    Err(FigureError::Write {
        path: dir.join(format!("{stem}.png")),
        why: "every numbered name is taken".to_string(),
    })
}

/// Draw `fig` into an RGB buffer (3 bytes a pixel, rows top to bottom).
pub fn render_rgb(fig: &Figure, size: (u32, u32)) -> Result<Vec<u8>, FigureError> {
    check_size(size)?;
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw_on(&root, fig, size)?;
        root.present().map_err(draw_err)?;
    }
    Ok(rgb)
}

/// Draw `fig` as an SVG document.
pub fn render_svg(fig: &Figure, size: (u32, u32)) -> Result<String, FigureError> {
    check_size(size)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_on(&root, fig, size)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

/// The family name the built-in DejaVu Sans is registered under.
const FONT: &str = "sans-serif";

fn ensure_font() -> Result<(), FigureError> {
    static LOADED: OnceLock<bool> = OnceLock::new();
    let ok = *LOADED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok { Ok(()) } else { Err(FigureError::Font) }
}

fn draw_err<E: std::fmt::Display>(e: E) -> FigureError {
    FigureError::Draw(e.to_string())
}

/// Text sizes scale with the figure's height (1000 px: the sizes below).
struct Scale(f64);

impl Scale {
    /// A text size or a distance (at least 8 px).
    fn px(&self, at_1000: f64) -> u32 {
        (at_1000 * self.0).round().max(8.0) as u32
    }

    /// A line width (at least 1 px).
    fn stroke(&self, at_1000: u32) -> u32 {
        (f64::from(at_1000) * self.0).round().max(1.0) as u32
    }
}

fn draw_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    size: (u32, u32),
) -> Result<(), FigureError> {
    ensure_font()?;
    if fig.panels.is_empty() {
        return Err(FigureError::Data {
            what: format!("figure '{}'", fig.title),
            why: "nothing to draw".to_string(),
        });
    }
    let sc = Scale(f64::from(size.1.min(size.0 * 10 / 16)) / 1000.0);
    root.fill(&WHITE).map_err(draw_err)?;
    let head = sc.px(110.0);
    let (top, body) = root.split_vertically(head);
    let (w, _) = top.dim_in_pixel();
    let title_style = TextStyle::from((FONT, sc.px(40.0)).into_font().style(FontStyle::Bold))
        .pos(Pos::new(HPos::Center, VPos::Top));
    top.draw_text(
        &fig.title,
        &title_style,
        ((w / 2) as i32, sc.px(14.0) as i32),
    )
    .map_err(draw_err)?;
    let sub_style = TextStyle::from((FONT, sc.px(24.0)).into_font())
        .color(&RGBColor(70, 70, 70))
        .pos(Pos::new(HPos::Center, VPos::Top));
    top.draw_text(
        &fig.subtitle,
        &sub_style,
        ((w / 2) as i32, sc.px(66.0) as i32),
    )
    .map_err(draw_err)?;

    // One x range for every panel.
    let xs = fig
        .panels
        .iter()
        .flat_map(|p| p.lines.iter().flat_map(|l| l.points.iter().map(|p| p.0)))
        .filter_map(|x| x_axis(x, fig.log_x));
    let (x0, x1) = padded(xs, false).ok_or_else(|| FigureError::Data {
        what: format!("figure '{}'", fig.title),
        why: "no finite data points".to_string(),
    })?;
    let x1 = match fig.x_max.and_then(|x| x_axis(x, fig.log_x)) {
        Some(m) if m > x0 => x1.min(m),
        _ => x1,
    };
    let (x0, x1) = axis_range(x0, x1, false);

    let total: u32 = fig.panels.iter().map(|p| p.weight.max(1)).sum();
    let (_, h) = body.dim_in_pixel();
    let mut breaks = Vec::new();
    let mut acc = 0u32;
    for p in &fig.panels[..fig.panels.len() - 1] {
        acc += p.weight.max(1);
        breaks.push((u64::from(h) * u64::from(acc) / u64::from(total)) as i32);
    }
    let areas = body.split_by_breakpoints(Vec::<i32>::new(), breaks);
    for (i, (panel, area)) in fig.panels.iter().zip(areas.iter()).enumerate() {
        draw_panel(
            area,
            panel,
            (x0, x1),
            fig.log_x,
            &sc,
            i + 1 == fig.panels.len(),
        )?;
    }
    Ok(())
}

/// x as drawn: log10 on a logarithmic axis (positive x only).
fn x_axis(x: f64, log_x: bool) -> Option<f64> {
    if !x.is_finite() {
        None
    } else if log_x {
        (x > 0.0).then(|| x.log10())
    } else {
        Some(x)
    }
}

/// The largest magnitude an axis reaches: beyond it values are drawn at the edge. Far
/// beyond any datalog's [`crate::datalog::limits`], and far from where `f64` spans
/// overflow or ticks stop being distinct numbers.
const AXIS_LIMIT: f64 = 1e15;

/// The range of `v`, with 4 % room each side for y (`pad`), exact for x; finite by
/// construction (see [`axis_range`]). `None`: no finite value.
fn padded(v: impl Iterator<Item = f64>, pad: bool) -> Option<(f64, f64)> {
    let (lo, hi) = v
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    Some(axis_range(lo, hi, pad))
}

/// An axis range plotters can always draw (its tick search ends): both ends finite and
/// within ±[`AXIS_LIMIT`], in order, and a span of at least 10⁻⁹ of the ends' magnitude
/// (a flatter range is widened around its middle), with 4 % room each side if `pad`.
/// A non-finite end is taken as the other one; neither finite: −1 to 1.
fn axis_range(lo: f64, hi: f64, pad: bool) -> (f64, f64) {
    let (lo, hi) = match (lo.is_finite(), hi.is_finite()) {
        (true, true) => (lo, hi),
        (true, false) => (lo, lo),
        (false, true) => (hi, hi),
        (false, false) => (-1.0, 1.0),
    };
    let (lo, hi) = (
        lo.clamp(-AXIS_LIMIT, AXIS_LIMIT),
        hi.clamp(-AXIS_LIMIT, AXIS_LIMIT),
    );
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let flat = (lo.abs().max(hi.abs()) * 1e-9).max(1e-12);
    let (lo, hi, span) = if hi - lo > flat {
        (lo, hi, hi - lo)
    } else {
        let mid = lo / 2.0 + hi / 2.0;
        let span = mid.abs().max(1.0) * 0.1;
        (mid - span / 2.0, mid + span / 2.0, span)
    };
    if pad {
        (lo - 0.04 * span, hi + 0.04 * span)
    } else {
        (lo, hi)
    }
}

/// A box a few spans around a chart's axes: what is drawn is first clipped to it, so
/// that no point plotters maps is far enough out to overflow its pixel arithmetic, and
/// no dashed line is dashed along millions of pixels out of view. Clipping to a box that
/// holds the plot area keeps what is seen exactly as it was.
#[derive(Debug, Clone, Copy)]
struct ClipBox {
    x: (f64, f64),
    y: (f64, f64),
}

impl ClipBox {
    /// How many spans of room each side.
    const ROOM: f64 = 2.0;

    fn around(x: (f64, f64), y: (f64, f64)) -> ClipBox {
        let widen = |(a, b): (f64, f64)| {
            let (a, b) = (a.min(b), a.max(b));
            let w = b - a;
            (a - Self::ROOM * w, b + Self::ROOM * w)
        };
        ClipBox {
            x: widen(x),
            y: widen(y),
        }
    }

    /// `p` moved into the box (for rules, bands, markers: out of view either way).
    fn clamp(&self, (x, y): (f64, f64)) -> (f64, f64) {
        let c = |v: f64, (a, b): (f64, f64)| if v.is_nan() { a } else { v.clamp(a, b) };
        (c(x, self.x), c(y, self.y))
    }

    /// The part of the segment `p`–`q` inside the box (Liang–Barsky), if any.
    fn segment(&self, p: (f64, f64), q: (f64, f64)) -> Option<((f64, f64), (f64, f64))> {
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (num_lo, num_hi, d) in [
            (p.0 - self.x.0, self.x.1 - p.0, dx),
            (p.1 - self.y.0, self.y.1 - p.1, dy),
        ] {
            if !d.is_finite() {
                return None;
            }
            if d == 0.0 {
                if num_lo < 0.0 || num_hi < 0.0 {
                    return None;
                }
                continue;
            }
            // Entering through one side, leaving through the other.
            let (a, b) = ((-num_lo) / d, num_hi / d);
            let (enter, leave) = if d > 0.0 { (a, b) } else { (b, a) };
            t0 = t0.max(enter);
            t1 = t1.min(leave);
            if t0 > t1 {
                return None;
            }
        }
        let at = |t: f64| {
            if t == 0.0 {
                p
            } else if t == 1.0 {
                q
            } else {
                self.clamp((p.0 + t * dx, p.1 + t * dy))
            }
        };
        Some((at(t0), at(t1)))
    }

    fn holds(&self, (x, y): (f64, f64)) -> bool {
        (self.x.0..=self.x.1).contains(&x) && (self.y.0..=self.y.1).contains(&y)
    }

    /// The parts of the polyline inside the box, each a polyline.
    fn polyline(&self, pts: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
        let mut pieces = Vec::new();
        let mut cur: Vec<(f64, f64)> = Vec::new();
        if let [only] = pts {
            if self.holds(*only) {
                pieces.push(vec![*only]);
            }
            return pieces;
        }
        for w in pts.windows(2) {
            match self.segment(w[0], w[1]) {
                Some((a, b)) => {
                    if cur.last() != Some(&a) {
                        if !cur.is_empty() {
                            pieces.push(std::mem::take(&mut cur));
                        }
                        cur.push(a);
                    }
                    cur.push(b);
                    if b != w[1] {
                        pieces.push(std::mem::take(&mut cur));
                    }
                }
                None => {
                    if !cur.is_empty() {
                        pieces.push(std::mem::take(&mut cur));
                    }
                }
            }
        }
        if !cur.is_empty() {
            pieces.push(cur);
        }
        pieces
    }
}

/// A linear axis's tick label: no float noise, no "-0".
fn tick_label(v: f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    if r == 0.0 {
        "0".to_string()
    } else {
        format!("{r}")
    }
}

/// The tick label of a log10 position: 0.1, 1, 10, 100.
fn pow10_label(v: f64) -> String {
    let x = 10f64.powf(v);
    if x >= 1.0 {
        format!("{x:.0}")
    } else {
        let digits = (-v).ceil().max(1.0) as usize;
        format!("{x:.digits$}")
    }
}

fn style(color: Rgb, width: u32, sc: &Scale) -> ShapeStyle {
    color.rgb().stroke_width(sc.stroke(width))
}

/// One panel: its y range, its chart and mesh, then what it shows in the order it is
/// layered (bands, rules, lines, spans, markers), and its legend last.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    x: (f64, f64),
    log_x: bool,
    sc: &Scale,
    last: bool,
) -> Result<(), FigureError> {
    let y = panel_y_range(panel, x, log_x);
    let mut chart = panel_chart(area, panel, x, y, log_x, sc, last)?;
    let frame = Frame {
        x,
        y,
        log_x,
        clip: ClipBox::around(x, y),
        sc,
    };
    draw_bands(&mut chart, panel, &frame)?;
    draw_rules_and_lines(&mut chart, panel, &frame)?;
    let font = TextStyle::from((FONT, sc.px(22.0)).into_font());
    draw_spans(&mut chart, panel, &frame, &font)?;
    draw_markers(&mut chart, panel, &frame, &font)?;
    draw_legend(&mut chart, panel, sc)
}

/// A panel's axes as its drawing phases see them: the x and y ranges (x as drawn, log10
/// on a logarithmic axis), the clip box around them, and the figure's scale.
struct Frame<'s> {
    x: (f64, f64),
    y: (f64, f64),
    log_x: bool,
    clip: ClipBox,
    sc: &'s Scale,
}

impl Frame<'_> {
    /// x as drawn (see [`x_axis`]).
    fn tx(&self, x: f64) -> Option<f64> {
        x_axis(x, self.log_x)
    }
}

/// The panel's y range: the one it asks for, or what its lines (inside the x range),
/// bands, rules, spans and markers reach, padded.
fn panel_y_range(panel: &Panel, (x0, x1): (f64, f64), log_x: bool) -> (f64, f64) {
    let tx = |x: f64| x_axis(x, log_x);
    let ys = panel
        .lines
        .iter()
        .flat_map(|l| {
            l.points
                .iter()
                .filter(|p| tx(p.0).is_some_and(|x| x >= x0 && x <= x1))
                .map(|p| p.1)
        })
        .chain(panel.y_bands.iter().flat_map(|b| [b.from, b.to]))
        .chain(panel.y_rules.iter().map(|r| r.at))
        .chain(panel.spans.iter().map(|s| s.y))
        .chain(panel.markers.iter().map(|m| m.y));
    match panel.y_range {
        Some((lo, hi)) => axis_range(lo, hi, false),
        None => padded(ys, true).unwrap_or((-1.0, 1.0)),
    }
}

/// The panel's chart on `area`, its mesh drawn: tick labels, the y label, and the x
/// label under the last panel only.
fn panel_chart<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    panel: &Panel,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    log_x: bool,
    sc: &Scale,
    last: bool,
) -> Result<Chart<'a, DB>, FigureError> {
    let mut chart = ChartBuilder::on(area)
        .margin_left(sc.px(20.0))
        .margin_right(sc.px(40.0))
        .margin_top(sc.px(16.0))
        .margin_bottom(sc.px(6.0))
        .x_label_area_size(sc.px(if last { 80.0 } else { 40.0 }))
        .y_label_area_size(sc.px(120.0))
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    let decades = (x1 - x0).round().max(1.0) as usize;
    let label_font = (FONT, sc.px(22.0));
    let desc_font = (FONT, sc.px(26.0));
    let x_fmt = |v: &f64| {
        if log_x {
            pow10_label(*v)
        } else {
            tick_label(*v)
        }
    };
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(&panel.y_label)
        .label_style(label_font)
        .axis_desc_style(desc_font)
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(205, 205, 205))
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&|v: &f64| tick_label(*v))
        .y_labels(8);
    if log_x {
        mesh.x_labels(decades + 1);
    } else {
        mesh.x_labels(12);
    }
    if last {
        mesh.x_desc(&panel.x_label);
    }
    mesh.draw().map_err(draw_err)?;
    Ok(chart)
}

/// A band's legend entry: a box `side` pixels high, filled or outlined.
fn legend_box(
    c: RGBColor,
    filled: bool,
    side: i32,
) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y): (i32, i32)| {
        let st = if filled {
            c.mix(0.35).filled()
        } else {
            c.stroke_width(3)
        };
        Rectangle::new([(x, y - side / 2), (x + 2 * side, y + side / 2)], st)
    }
}

/// The shaded bands: across x (a time span) first, then across y (a tolerance).
fn draw_bands<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    panel: &Panel,
    f: &Frame<'_>,
) -> Result<(), FigureError> {
    let ((x0, x1), (y0, y1), clip) = (f.x, f.y, f.clip);
    let side = f.sc.px(10.0) as i32;
    let x_bands = panel.x_bands.iter().filter_map(|b| {
        let (a, z) = (f.tx(b.from)?, f.tx(b.to)?);
        Some((b, (a.max(x0), y0), (z.min(x1), y1)))
    });
    let y_bands = panel.y_bands.iter().map(|b| (b, (x0, b.from), (x1, b.to)));
    for (b, from, to) in x_bands.chain(y_bands) {
        let c = b.color.rgb();
        let s = chart
            .draw_series(std::iter::once(Rectangle::new(
                [clip.clamp(from), clip.clamp(to)],
                c.mix(0.22).filled(),
            )))
            .map_err(draw_err)?;
        if !b.label.is_empty() {
            s.label(&b.label).legend(legend_box(c, true, side));
        }
    }
    Ok(())
}

/// The rules (vertical, then horizontal) as lines across the panel, then the lines.
fn draw_rules_and_lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    panel: &Panel,
    f: &Frame<'_>,
) -> Result<(), FigureError> {
    let ((x0, x1), (y0, y1)) = (f.x, f.y);
    let rules = panel
        .x_rules
        .iter()
        .filter_map(|r| f.tx(r.at).map(|x| (r, vec![(x, y0), (x, y1)])))
        .chain(
            panel
                .y_rules
                .iter()
                .map(|r| (r, vec![(x0, r.at), (x1, r.at)])),
        );
    for (r, pts) in rules {
        let line = Line {
            label: r.label.clone(),
            points: pts,
            color: r.color,
            stroke: r.stroke,
            width: 2,
        };
        draw_line(chart, &line, f.sc, Some)?;
    }
    for l in &panel.lines {
        // Only what is inside the x range (plus the point just past it).
        draw_line(chart, l, f.sc, |x| {
            f.tx(x).filter(|x| *x <= x1 + (x1 - x0) * 0.01)
        })?;
    }
    Ok(())
}

/// The spans: a horizontal bar with end ticks, its label centred above it.
fn draw_spans<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    panel: &Panel,
    f: &Frame<'_>,
    font: &TextStyle<'_>,
) -> Result<(), FigureError> {
    let (y0, y1) = f.y;
    for s in &panel.spans {
        let (Some(a), Some(z)) = (f.tx(s.x0), f.tx(s.x1)) else {
            continue;
        };
        let st = style(s.color, 2, f.sc);
        let tick = 0.025 * (y1 - y0);
        let ((a, y), (z, _)) = (f.clip.clamp((a, s.y)), f.clip.clamp((z, s.y)));
        chart
            .draw_series([
                PathElement::new(vec![(a, y), (z, y)], st),
                PathElement::new(vec![(a, y - tick), (a, y + tick)], st),
                PathElement::new(vec![(z, y - tick), (z, y + tick)], st),
            ])
            .map_err(draw_err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                s.label.clone(),
                ((a + z) / 2.0, y + 1.5 * tick),
                font.clone()
                    .color(&s.color.rgb())
                    .pos(Pos::new(HPos::Center, VPos::Bottom)),
            )))
            .map_err(draw_err)?;
    }
    Ok(())
}

/// The markers: a dot each, with its legend entry and its note on a card.
fn draw_markers<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    panel: &Panel,
    f: &Frame<'_>,
    font: &TextStyle<'_>,
) -> Result<(), FigureError> {
    for m in &panel.markers {
        let Some(x) = f.tx(m.x) else { continue };
        let (x, my) = f.clip.clamp((x, m.y));
        let c = m.color.rgb();
        let r = f.sc.px(8.0);
        let s = chart
            .draw_series(std::iter::once(Circle::new((x, my), r, c.filled())))
            .map_err(draw_err)?;
        if !m.label.is_empty() {
            s.label(&m.label)
                .legend(move |(x, y)| Circle::new((x + r as i32, y), r, c.filled()));
        }
        if !m.note.is_empty() {
            draw_note(chart, &m.note, (x, my), r, c, font)?;
        }
    }
    Ok(())
}

/// A marker's note, on a white card below and to the right of the point (of radius `r`
/// pixels), so that no curve runs through the text.
fn draw_note<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    note: &str,
    at: (f64, f64),
    r: u32,
    c: RGBColor,
    font: &TextStyle<'_>,
) -> Result<(), FigureError> {
    let (tw, th) = chart
        .plotting_area()
        .estimate_text_size(note, font)
        .map_err(draw_err)?;
    let (tw, th) = (tw as i32, th as i32);
    let (dx, dy, pad) = (r as i32 + 6, r as i32 + 4, 4);
    let card = EmptyElement::at(at)
        + Rectangle::new(
            [(dx - pad, dy - pad), (dx + tw + pad, dy + th + pad)],
            WHITE.mix(0.85).filled(),
        )
        + Text::new(
            note.to_string(),
            (dx, dy),
            font.clone().color(&c).pos(Pos::new(HPos::Left, VPos::Top)),
        );
    chart.draw_series(std::iter::once(card)).map_err(draw_err)?;
    Ok(())
}

/// The legend of everything labelled, where the panel asks for it; none if nothing is.
fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    panel: &Panel,
    sc: &Scale,
) -> Result<(), FigureError> {
    let has_labels = panel.lines.iter().any(|l| !l.label.is_empty())
        || panel.x_bands.iter().any(|b| !b.label.is_empty())
        || panel.y_bands.iter().any(|b| !b.label.is_empty())
        || panel.x_rules.iter().any(|r| !r.label.is_empty())
        || panel.y_rules.iter().any(|r| !r.label.is_empty())
        || panel.markers.iter().any(|m| !m.label.is_empty());
    if !has_labels {
        return Ok(());
    }
    let pos = match panel.legend {
        LegendAt::UpperRight => SeriesLabelPosition::UpperRight,
        LegendAt::LowerRight => SeriesLabelPosition::LowerRight,
        LegendAt::UpperLeft => SeriesLabelPosition::UpperLeft,
        LegendAt::LowerLeft => SeriesLabelPosition::LowerLeft,
    };
    chart
        .configure_series_labels()
        .position(pos)
        .margin(sc.px(12.0))
        .legend_area_size(sc.px(40.0))
        .label_font((FONT, sc.px(22.0)))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(120, 120, 120))
        .draw()
        .map_err(draw_err)?;
    Ok(())
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    l: &Line,
    sc: &Scale,
    tx: impl Fn(f64) -> Option<f64>,
) -> Result<(), FigureError> {
    let pts: Vec<(f64, f64)> = l
        .points
        .iter()
        .filter(|p| p.1.is_finite())
        .filter_map(|&(x, y)| tx(x).map(|x| (x, y)))
        .collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let clip = ClipBox::around((xr.start, xr.end), (yr.start, yr.end));
    let pieces = clip.polyline(&pts);
    let st = style(l.color, l.width, sc);
    let dash = match l.stroke {
        Stroke::Solid => None,
        Stroke::Dashed => Some((sc.px(14.0), sc.px(9.0))),
        Stroke::Dotted => Some((sc.px(4.0), sc.px(6.0))),
    };
    for piece in pieces {
        match dash {
            None => chart.draw_series(LineSeries::new(piece, st)),
            Some((on, off)) => chart.draw_series(DashedLineSeries::new(piece, on, off, st)),
        }
        .map_err(draw_err)?;
    }
    // The legend entry, on a series of its own (the line may be in pieces, or out of view).
    let ann = chart
        .draw_series(LineSeries::new(Vec::<(f64, f64)>::new(), st))
        .map_err(draw_err)?;
    if !l.label.is_empty() {
        let c = l.color.rgb();
        let w = sc.stroke(l.width);
        let len = sc.px(36.0) as i32;
        let dashed = l.stroke != Stroke::Solid;
        ann.label(&l.label).legend(move |(x, y)| {
            // Two segments: touching for a solid line, apart for a dashed one.
            let (a, b) = if dashed {
                (len / 3, 2 * len / 3)
            } else {
                (len / 2, len / 2)
            };
            EmptyElement::at((x, y))
                + PathElement::new(vec![(0, 0), (a, 0)], c.stroke_width(w))
                + PathElement::new(vec![(b, 0), (len, 0)], c.stroke_width(w))
        });
    }
    Ok(())
}
