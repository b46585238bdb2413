//! Drawing only: [`draw`] takes the [`App`] and a frame and paints the screen: the header,
//! the mode's braille charts, its panels, the lab sheet (`L`), the key line, and the help
//! overlay; below
//! 80×24 it says "terminal too small" instead.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Borders, Chart, Clear, Dataset, GraphType, Paragraph, Wrap};

use super::app::{App, Display, GAIN_ROWS, Progress};
use super::keys;
use super::plot::{self, TraceBuf};
use super::theme::Theme;
use crate::control::metrics;
use crate::session::lab::LabMode;

mod sheet;

/// The smallest screen drawn.
pub const MIN_W: u16 = 80;
pub const MIN_H: u16 = 24;

/// Draw the whole screen.
pub fn draw(app: &App, f: &mut Frame) {
    let area = f.area();
    let th = &app.theme;
    f.render_widget(Block::default().style(th.style(th.text)), area);
    if area.width < MIN_W || area.height < MIN_H {
        let msg = format!(
            "terminal too small: {}×{}, nxtscope needs {MIN_W}×{MIN_H}",
            area.width, area.height
        );
        f.render_widget(
            Paragraph::new(msg)
                .style(th.style(th.warn))
                .wrap(Wrap { trim: true }),
            area,
        );
        return;
    }
    let panel_h = if area.height >= 36 { 8 } else { 7 };
    let [header, body, panel, status, keys] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Min(8),
        Constraint::Length(panel_h),
        Constraint::Length(status_height(app, area.width)),
        Constraint::Length(1),
    ])
    .areas(area);
    draw_header(app, f, header);
    // The lab sheet beside the charts when the screen is wide enough, else over them.
    let body = sheet::beside(app, f, body);
    match app.mode {
        LabMode::SpeedReg => draw_speed(app, f, body, panel),
        LabMode::Position => draw_position(app, f, body, panel),
        LabMode::Identify => draw_identify(app, f, body, panel),
        LabMode::Design => draw_design(app, f, body, panel),
        LabMode::CrossCoupled => draw_cross(app, f, body, panel),
    }
    sheet::over(
        app,
        f,
        Rect::new(area.x, body.y, area.width, body.height + panel.height),
    );
    draw_status(app, f, status);
    draw_keys(app, f, keys);
    if app.help {
        draw_help(app, f, area);
    }
}

/// The live header's items, at a level of detail: level 0 is everything; each level
/// above drops or shortens the next least important item (`? help`,
/// the link's round trips, the jitter and the recording's folder, the display (roll or sweep)
/// and the backend's full name, the loop rate, the recording's file name, the mode's title), so that the rest
/// fits the width. The title, the mode's number, the overruns and whether it records are
/// never dropped.
fn header_items(app: &App, narrow: bool, level: u8) -> Vec<Span<'static>> {
    let (th, st) = (&app.theme, &app.status);
    let freeze = if app.scope.frozen_at_s().is_some() {
        "  ❚❚ FROZEN"
    } else {
        ""
    };
    let backend = if level >= 4 {
        short_backend(&app.backend_name)
    } else {
        app.backend_name.clone()
    };
    // The mode's number alone, at the last: its panels name it too.
    let mode = if level >= 7 {
        format!("▸{} ", app.mode as u8)
    } else {
        format!("▸{} {} ", app.mode as u8, app.mode.title())
    };
    let mut items = vec![
        Span::styled(
            " nxtscope ",
            th.style(th.title).add_modifier(Modifier::BOLD),
        ),
        Span::styled(format!(" {backend} {} ", app.port), th.style(th.text)),
        Span::styled(mode, th.style(th.highlight).add_modifier(Modifier::BOLD)),
    ];
    if st.lost.is_some() {
        // No loop runs: no rate, jitter or battery to show.
        items.push(Span::styled(
            if narrow {
                "✗ no brick "
            } else {
                " ✗ no brick  "
            },
            th.style(th.error).add_modifier(Modifier::BOLD),
        ));
    } else {
        let rate = match (narrow, level) {
            (_, 5..) => String::new(),
            (true, 3..) => format!("{:.0} Hz ", st.rate_hz),
            (true, _) => format!("{:.0} Hz p99 {:.2} ms ", st.rate_hz, st.jitter_p99_ms),
            (false, 3..) => format!(" {:.1} Hz  ", st.rate_hz),
            (false, _) => format!(
                " {:.1} Hz  jitter p99 {:.2} ms  ",
                st.rate_hz, st.jitter_p99_ms
            ),
        };
        let battery = if narrow || level >= 5 {
            format!("{:.2} V ", st.battery_v)
        } else {
            format!("{:.2} V  ", st.battery_v)
        };
        items.push(Span::styled(format!("{rate}{battery}"), th.style(th.text)));
        if level < 2
            && let Some((p50, p99)) = st.rtt_ms
        {
            items.push(Span::styled(
                format!("rtt {p50:.2}/{p99:.2} ms  "),
                th.style(th.text),
            ));
        }
    }
    if st.overruns > 0 {
        items.push(Span::styled(
            if narrow {
                format!("overruns {} (+{:.0} ms) ", st.overruns, st.worst_late_ms)
            } else {
                format!(
                    "overruns {} (worst +{:.0} ms)  ",
                    st.overruns, st.worst_late_ms
                )
            },
            th.style(th.warn).add_modifier(Modifier::BOLD),
        ));
    }
    items.push(match &st.recording {
        Some(_) if level >= 6 => Span::styled("● REC", th.style(th.error)),
        Some(p) => {
            let name = if narrow || level >= 3 {
                p.file_name()
                    .map_or(p.display().to_string(), |n| n.to_string_lossy().to_string())
            } else {
                p.display().to_string()
            };
            Span::styled(format!("● REC {name}"), th.style(th.error))
        }
        None if narrow => Span::styled("○ rec off", th.style(th.border)),
        None => Span::styled("○ not recording", th.style(th.border)),
    });
    // The display (roll or sweep) goes with the backend's full name.
    let display = app.scope.display().name();
    let tail = match (narrow, level) {
        (_, 4..) => freeze.to_string(),
        (true, _) => format!("{freeze} {display}"),
        (false, 0) => format!("{freeze}  {display}  ? help"),
        (false, _) => format!("{freeze}  {display}"),
    };
    if !tail.is_empty() {
        items.push(Span::styled(tail, th.style(th.text)));
    }
    items
}

/// A brick's name for a narrow header: `serial:/dev/rfcomm0` → `serial:rfcomm0`.
fn short_backend(name: &str) -> String {
    match name.strip_prefix("serial:") {
        Some(path) => {
            let short = path.strip_prefix("/dev/").unwrap_or_else(|| {
                std::path::Path::new(path)
                    .file_name()
                    .and_then(|n| n.to_str())
                    .unwrap_or(path)
            });
            format!("serial:{short}")
        }
        None => name.to_string(),
    }
}

/// The header's spans that fit `width`: the most detailed level that fits.
fn header_line(app: &App, width: u16) -> Line<'static> {
    let narrow = width < 110;
    let mut line = Line::default();
    for level in 0..=7 {
        line = Line::from(header_items(app, narrow, level));
        if line.width() <= usize::from(width) {
            break;
        }
    }
    line
}

fn draw_header(app: &App, f: &mut Frame, area: Rect) {
    if let Some(r) = &app.replay {
        let freeze = if app.scope.frozen_at_s().is_some() {
            "  ❚❚ FROZEN"
        } else {
            ""
        };
        return draw_replay_header(app, r, f, area, freeze);
    }
    f.render_widget(Paragraph::new(header_line(app, area.width)), area);
}

/// `name` cut to `max` characters at most, keeping its end (the experiment and `.csv`).
fn tail_chars(name: &str, max: usize) -> String {
    let n = name.chars().count();
    if n <= max {
        name.to_string()
    } else {
        let keep: String = name.chars().skip(n + 1 - max).collect();
        format!("…{keep}")
    }
}

/// The header of a replay: the file, the position in it, the speed and the state, in
/// place of the live loop's figures.
fn draw_replay_header(
    app: &App,
    r: &super::replay::ReplayStatus,
    f: &mut Frame,
    area: Rect,
    freeze: &str,
) {
    let th = &app.theme;
    let narrow = area.width < 110;
    let (symbol, state) = if r.at_end {
        ("■", "end")
    } else if r.paused {
        ("❚❚", "paused")
    } else {
        ("▶", "playing")
    };
    let speed = format!("×{}", r.speed);
    let replay = if narrow {
        format!(
            "{} {:.1}/{:.1} s {speed} {symbol} ",
            tail_chars(&r.file, 16),
            r.position_s,
            r.length_s
        )
    } else {
        format!(
            " {}  {:.2} / {:.2} s  {speed}  {symbol} {state}  ",
            tail_chars(&r.file, 36),
            r.position_s,
            r.length_s
        )
    };
    let state_style = if r.paused {
        th.style(th.warn)
    } else {
        th.style(th.ok)
    };
    let line = Line::from(vec![
        Span::styled(
            " nxtscope ",
            th.style(th.title).add_modifier(Modifier::BOLD),
        ),
        Span::styled(format!(" REPLAY {} ", app.port), th.style(th.highlight)),
        Span::styled(
            format!("▸{} {} ", app.mode as u8, app.mode.title()),
            th.style(th.highlight).add_modifier(Modifier::BOLD),
        ),
        Span::styled(replay, state_style.add_modifier(Modifier::BOLD)),
        Span::styled(
            if narrow {
                freeze.trim_start().to_string()
            } else {
                // No frame rate: a replay's is the display's, nothing to watch; a
                // timestamped log name then still fits 120 columns.
                format!("{:.2} V{freeze}  ? help", app.status.battery_v)
            },
            th.style(th.text),
        ),
    ]);
    f.render_widget(Paragraph::new(line), area);
}

/// The displayed time window and the origin of the x axis.
fn window(app: &App) -> (f64, f64, f64) {
    if app.scope.trigger()
        && let Some(&t0) = app.scope.steps_s().last()
    {
        return (t0, t0 + app.scope.timebase_s(), t0);
    }
    // Scroll in steps of two whole cells: the window's end moves by two cells' worth of
    // time at a time, so that frames between two steps are identical and cost the
    // terminal nothing (only changed cells are sent), and a scroll, which changes every
    // cell of a trace, is sent half as often as one cell at a time would.
    let col_s = app.scope.timebase_s() / SCROLL_STEPS;
    let t1 = app.scope.frozen_at_s().unwrap_or(app.scope.now_s());
    let t1 = (t1 / col_s).floor() * col_s;
    (t1 - app.scope.timebase_s(), t1, t1)
}

/// Scroll steps across a time base: a chart at 120 columns has 110 cell columns, and
/// scrolls two of them a step.
const SCROLL_STEPS: f64 = 55.0;

/// How often a figure that every sample changes (mode 1's last-second means) is
/// updated on the screen.
const SLOW_NUMBERS_HZ: f64 = 3.0;

/// How many cells ahead of a sweep's write position the last pass is erased.
const SWEEP_GAP_CELLS: f64 = 3.0;

/// Decimated, shifted points of `points` (one trace's samples) for a chart `columns`
/// wide whose columns split [g0, g1].
fn points(points: &[(f64, f64)], g0: f64, g1: f64, origin: f64, columns: usize) -> Vec<(f64, f64)> {
    let mut dec = Vec::new();
    plot::decimate_minmax(points, g0, g1, columns, &mut dec);
    let mut out = Vec::new();
    plot::shift_t(&dec, origin, &mut out);
    out
}

/// A chart's time axis, and how a trace is cut into the lines it draws.
#[derive(Debug, Clone, Copy)]
enum TimeAxis {
    /// Rolling or triggered: the samples in [t0, t1], drawn at t − origin.
    Window { t0: f64, t1: f64, origin: f64 },
    /// Sweeping: this pass from `start_s` to the write position `write_s` after it (in
    /// whole cells), and the last pass from `gap_s` beyond the write position to its end,
    /// each drawn at t − its own start.
    Sweep {
        start_s: f64,
        write_s: f64,
        gap_s: f64,
        timebase_s: f64,
    },
}

impl TimeAxis {
    /// The axis of a chart `columns` wide: a sweep unless the display rolls or a
    /// trigger holds a step at t = 0.
    fn of(app: &App, columns: usize) -> TimeAxis {
        let triggered = app.scope.trigger() && !app.scope.steps_s().is_empty();
        if app.scope.display() == Display::Sweep && !triggered {
            let timebase_s = app.scope.timebase_s();
            let at = app.scope.sweep();
            let cell_s = timebase_s / columns as f64;
            return TimeAxis::Sweep {
                start_s: at.start_s,
                write_s: (at.write_s / cell_s).floor() * cell_s,
                gap_s: SWEEP_GAP_CELLS * cell_s,
                timebase_s,
            };
        }
        let (t0, t1, origin) = window(app);
        TimeAxis::Window { t0, t1, origin }
    }

    /// The x axis's bounds, s.
    fn x_bounds(self) -> [f64; 2] {
        match self {
            TimeAxis::Window { t0, t1, origin } => [t0 - origin, t1 - origin],
            TimeAxis::Sweep { timebase_s, .. } => [0.0, timebase_s],
        }
    }

    /// The lines the chart draws of `trace`, decimated to `columns`: one, or a sweep's
    /// two (drawn apart, so that no line joins them across the gap).
    fn lines(self, trace: &TraceBuf, columns: usize) -> Vec<Vec<(f64, f64)>> {
        match self {
            TimeAxis::Window { t0, t1, origin } => {
                vec![points(trace.window(t0, t1), t0, t1, origin, columns)]
            }
            TimeAxis::Sweep {
                start_s,
                write_s,
                gap_s,
                timebase_s,
            } => {
                let end_s = start_s + timebase_s;
                let this = trace.window(start_s, start_s + write_s);
                let last_s = start_s - timebase_s;
                // The last pass up to (not into) this one's start.
                let last = trace.window(last_s + write_s + gap_s, start_s);
                let last = match last.last() {
                    Some(p) if p.0 >= start_s => &last[..last.len() - 1],
                    _ => last,
                };
                vec![
                    points(this, start_s, end_s, start_s, columns),
                    points(last, last_s, start_s, last_s, columns),
                ]
            }
        }
    }
}

/// An x–y chart's series: name, points, colour.
type XySeries<'a> = (&'a str, &'a Vec<(f64, f64)>, Color);

/// A line a chart draws: a trace, or a piece of one.
struct Drawn {
    name: String,
    points: Vec<(f64, f64)>,
    colour: Color,
    marker: Marker,
    /// Named in the chart's title (a trace's first piece).
    legend: bool,
}

/// One scrolling or sweeping chart: `series` are (name, trace, colour).
fn scope_chart(
    app: &App,
    f: &mut Frame,
    area: Rect,
    title: &str,
    series: &[(&str, &TraceBuf, Color)],
    index: usize,
    min_span: f64,
) {
    let (th, steps) = (&app.theme, app.scope.steps_s());
    // Small charts leave the time labels to the chart below them.
    let show_x = area.height >= 9 || index == 0 || app.mode == LabMode::SpeedReg;
    let columns = usize::from(area.width.saturating_sub(10)).max(10);
    let axis = TimeAxis::of(app, columns);
    // Trigger mode: the previous step's angle, dim, beside the current one.
    let previous = app.scope.trigger() && index == 0 && steps.len() >= 2;
    let n = series.len() + usize::from(previous);
    let mut data: Vec<Drawn> = Vec::new();
    for (i, (name, tr, c)) in series.iter().enumerate() {
        for (k, points) in axis.lines(tr, columns).into_iter().enumerate() {
            data.push(Drawn {
                name: name.to_string(),
                points,
                colour: *c,
                marker: trace_marker(th, i, n, name),
                legend: k == 0,
            });
        }
    }
    if previous {
        let p0 = steps[steps.len() - 2];
        let p1 = (p0 + app.scope.timebase_s()).min(steps[steps.len() - 1]);
        let tr = series[series.len() - 1].1;
        data.push(Drawn {
            name: "previous".to_string(),
            points: points(tr.window(p0, p1), p0, p1, p0, columns),
            colour: th.previous,
            marker: trace_marker(th, n - 1, n, "previous"),
            legend: true,
        });
    }
    let refs: Vec<&[(f64, f64)]> = data.iter().map(|d| d.points.as_slice()).collect();
    let yb = match (app.scope.frozen_bounds(), app.scope.autoscale()) {
        (Some(b), false) => plot::nice_bounds(b[index.min(2)], 6).0,
        // PWM lives in ±100 %: a fixed scale reads best.
        _ if index == 2 => plot::nice_bounds([-100.0, 100.0], 6).0,
        _ => app
            .scope
            .steady_bounds(index, plot::auto_bounds(&refs, min_span)),
    };
    let [x0, x1] = axis.x_bounds();
    let datasets: Vec<Dataset> = data
        .iter()
        .map(|d| {
            Dataset::default()
                .name(d.name.clone())
                .marker(d.marker)
                .graph_type(GraphType::Line)
                .style(th.style(d.colour))
                .data(&d.points)
        })
        .collect();
    let legend: Vec<Span> = data
        .iter()
        .filter(|d| d.legend)
        .map(|d| {
            let mark = legend_mark(d.marker);
            Span::styled(format!(" {mark} {}", d.name), th.style(d.colour))
        })
        .collect();
    let mut title_line = vec![Span::styled(format!(" {title} "), th.style(th.title))];
    title_line.extend(legend);
    let chart = Chart::new(datasets)
        .block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(th.style(th.border))
                .title(Line::from(title_line)),
        )
        // The blank cells of the plot in the main trace's colour (a blank shows none):
        // a cell the trace leaves or reaches then needs no change of colour sent.
        .style(th.style(series.last().map_or(th.text, |s| s.2)))
        .x_axis({
            let axis = Axis::default().bounds([x0, x1]).style(th.style(th.border));
            if show_x {
                axis.labels(plot::tick_labels([x0, x1], 2, Some("s")))
            } else {
                axis
            }
        })
        .y_axis(
            Axis::default()
                .bounds(yb)
                .labels(plot::tick_labels(
                    yb,
                    if area.height < 7 { 1 } else { 2 },
                    None,
                ))
                .style(th.style(th.border)),
        )
        .legend_position(None);
    f.render_widget(chart, area);
}

fn panel_block<'a>(app: &App, title: &'a str) -> Block<'a> {
    let th = &app.theme;
    Block::default()
        .borders(Borders::ALL)
        .border_style(th.style(th.border))
        .title(Span::styled(format!(" {title} "), th.style(th.title)))
        .style(th.style(th.text))
}

fn fmt(v: Option<f64>, p: usize) -> String {
    v.map_or("–".to_string(), |v| format!("{v:.p$}"))
}

fn draw_position(app: &App, f: &mut Frame, body: Rect, panel: Rect) {
    let th = &app.theme;
    let tr = app.scope.traces();
    let [a, s, p] = if body.height < 20 {
        Layout::vertical([
            Constraint::Min(5),
            Constraint::Length(4),
            Constraint::Length(4),
        ])
        .areas(body)
    } else {
        Layout::vertical([
            Constraint::Ratio(2, 4),
            Constraint::Ratio(1, 4),
            Constraint::Ratio(1, 4),
        ])
        .areas(body)
    };
    scope_chart(
        app,
        f,
        a,
        "angle [deg]",
        &[
            ("setpoint", &tr.setpoint, th.setpoint),
            ("angle", &tr.angle, th.angle),
        ],
        0,
        10.0,
    );
    scope_chart(
        app,
        f,
        s,
        "speed [deg/s]",
        &[("speed", &tr.speed, th.speed)],
        1,
        20.0,
    );
    scope_chart(app, f, p, "PWM [%]", &[("pwm", &tr.pwm, th.pwm)], 2, 20.0);

    // Below 108 columns the tuning table's full rows do not fit: the gains and the step
    // give up some of their margins, and the table goes compact (draw_tuning).
    let narrow = panel.width < 24 + 34 + TUNING_ROW_WIDTH;
    let [g, m, t] = Layout::horizontal([
        Constraint::Length(if narrow { 20 } else { 24 }),
        Constraint::Length(if narrow { 31 } else { 34 }),
        Constraint::Min(20),
    ])
    .areas(panel);
    draw_gains(app, f, g);
    draw_metrics(app, f, m);
    draw_tuning(app, f, t);
}

/// The width a tuning row takes in full, borders included.
const TUNING_ROW_WIDTH: u16 = 50;

/// A tuning rule's name in six characters: "Z-N PID (paper)" is "ZN PID*" (the * marks
/// paper 000's printing of the rule).
fn short_rule(rule: &str) -> String {
    rule.replace("Z-N ", "ZN ")
        .replace("T-L ", "TL ")
        .replace(" (paper)", "*")
}

/// A gain in at most five characters, three significant digits: 3.06, 30.6, 0.076.
fn gain5(x: f64) -> String {
    let a = x.abs();
    match a {
        _ if !x.is_finite() => "–".to_string(),
        _ if a >= 1000.0 => format!("{x:.0e}"),
        _ if a >= 100.0 => format!("{x:.0}"),
        _ if a >= 10.0 => format!("{x:.1}"),
        _ if a >= 1.0 => format!("{x:.2}"),
        _ => format!("{x:.3}"),
    }
}

/// The marker of a chart's `i`-th trace of `n` (`name`): braille lines, told apart by
/// colour. Without colour ([`Theme::shapes_tell_traces_apart`]) the first of several
/// traces, the reference (the set-point, the prediction, the plant), is drawn in dots and
/// the previous step in blocks, so that a set-point and an angle, a model and a
/// measurement, a plant and a loop still look different.
fn trace_marker(th: &Theme, i: usize, n: usize, name: &str) -> Marker {
    if !th.shapes_tell_traces_apart() {
        return Marker::Braille;
    }
    match (i, name) {
        (_, "previous") => Marker::HalfBlock,
        (0, _) if n > 1 => Marker::Dot,
        _ => Marker::Braille,
    }
}

/// The legend's mark for a trace, as [`trace_marker`] draws it.
fn legend_mark(marker: Marker) -> &'static str {
    match marker {
        Marker::Dot => "••",
        Marker::HalfBlock => "▀▀",
        _ => "──",
    }
}

fn draw_gains(app: &App, f: &mut Frame, area: Rect) {
    let th = &app.theme;
    let vals = [
        format!("{:.4}", app.panel.gains.kp),
        format!("{:.4}", app.panel.gains.ki),
        format!("{:.5}", app.panel.gains.kd),
        format!("{:.0}°", app.panel.step_deg()),
    ];
    let lines: Vec<Line> = GAIN_ROWS
        .iter()
        .zip(vals)
        .enumerate()
        .map(|(i, (name, v))| {
            let sel = app.panel.selected() == i;
            let text = match (app.panel.editing(), sel) {
                (Some(buf), true) => format!("{buf}▏"),
                _ => v,
            };
            let style = if sel {
                th.style(th.highlight).add_modifier(Modifier::BOLD)
            } else {
                th.style(th.text)
            };
            Line::styled(
                format!("{} {name:<4} {text}", if sel { "▶" } else { " " }),
                style,
            )
        })
        .collect();
    let title = if app.panel.fine() {
        "gains (fine)"
    } else {
        "gains"
    };
    f.render_widget(Paragraph::new(lines).block(panel_block(app, title)), area);
}

fn draw_metrics(app: &App, f: &mut Frame, area: Rect) {
    let (th, spec) = (&app.theme, app.panel.spec());
    let (m, y0) = (app.results.metrics(), app.results.step_y0_deg());
    let mut lines = Vec::new();
    let checks = m.map(|m| spec.check(&m)).unwrap_or_default();
    // The spec's limits are rows 4 (overshoot) and 5 (settling) of the selection.
    let mark = |item: &str| -> (String, Style) {
        let row = match item {
            "overshoot" => Some(4),
            "settling" => Some(5),
            _ => None,
        };
        if let Some(r) = row
            && app.panel.selected() == r
        {
            let v = match (app.panel.editing(), r) {
                (Some(buf), _) => format!("{buf}▏"),
                (None, 4) => fmt(spec.max_overshoot_pct, 1),
                _ => fmt(spec.max_settling_time_s, 2),
            };
            return (
                format!(" ≤ {v} ◀"),
                th.style(th.highlight).add_modifier(Modifier::BOLD),
            );
        }
        // Not settled yet, but the limit has not passed either: no verdict yet.
        let since_step = app.scope.steps_s().last().map(|t0| app.scope.now_s() - t0);
        match checks.iter().find(|c| c.item == item) {
            Some(c) if c.pass => (format!(" ≤ {} ✓", c.limit), th.style(th.ok)),
            Some(c) if c.value.is_none() && since_step.is_some_and(|d| d < c.limit) => {
                (format!(" ≤ {} …", c.limit), th.style(th.text))
            }
            Some(c) => (format!(" ≤ {} ✗", c.limit), th.style(th.error)),
            None => match item {
                "overshoot" => (
                    format!(" ≤ {}", fmt(spec.max_overshoot_pct, 1)),
                    th.style(th.text),
                ),
                "settling" => (
                    format!(" ≤ {}", fmt(spec.max_settling_time_s, 2)),
                    th.style(th.text),
                ),
                _ => (String::new(), th.style(th.text)),
            },
        }
    };
    let (os, os_style) = mark("overshoot");
    lines.push(Line::from(vec![
        Span::raw(format!(
            "overshoot {:>7} %",
            fmt(m.map(|m| m.overshoot_pct), 2)
        )),
        Span::styled(os, os_style),
    ]));
    let (rs, rs_style) = mark("rise");
    lines.push(Line::from(vec![
        Span::raw(format!(
            "rise      {:>7} s",
            fmt(m.and_then(|m| m.rise_time_s), 3)
        )),
        Span::styled(rs, rs_style),
    ]));
    let (st, st_style) = mark("settling");
    lines.push(Line::from(vec![
        Span::raw(format!(
            "settling  {:>7} s",
            fmt(m.and_then(|m| m.settling_time_s), 3)
        )),
        Span::styled(st, st_style),
    ]));
    lines.push(Line::raw(format!(
        "error     {:>7} °",
        fmt(m.map(|m| m.steady_state_error_deg), 1)
    )));
    lines.push(Line::raw(format!(
        "peak {:>7}° at {} s",
        // Measured from the start of the step, as `? help` defines it.
        fmt(m.zip(y0).map(|(m, y0)| m.peak_deg - y0), 1),
        fmt(m.map(|m| m.peak_time_s), 2)
    )));
    let title = format!("step ({:.0} % band)", app.panel.band() * 100.0);
    f.render_widget(Paragraph::new(lines).block(panel_block(app, &title)), area);
}

fn draw_tuning(app: &App, f: &mut Frame, area: Rect) {
    let th = &app.theme;
    let title = match (app.results.progress(), app.results.ku_tu) {
        (Progress::Relay { peaks }, _) => format!("relay test running: {peaks} peaks"),
        (Progress::Zn { levels }, _) => {
            let last = levels.last();
            format!(
                "Z-N search: {} levels, last Kp {} ratio {}",
                levels.len(),
                fmt(last.map(|l| l.kp), 3),
                fmt(last.and_then(|l| l.ratio), 2)
            )
        }
        (_, Some((ku, tu, _))) if area.width < TUNING_ROW_WIDTH => {
            format!("Ku {ku:.2} Tu {tu:.3} Kp Ki Kd")
        }
        (_, Some((ku, tu, how))) => format!("tuning ({how})  Ku {ku:.3} %/deg  Tu {tu:.3} s"),
        _ if app.replay.is_some() => "tuning: r / z Ku, Tu from the replayed log".to_string(),
        _ => "tuning: r relay test, z Z-N search".to_string(),
    };
    let rows_fit = usize::from(area.height.saturating_sub(2));
    let sel_rule = app.panel.selected_rule();
    let first = sel_rule.map_or(0, |s| s.saturating_sub(rows_fit.saturating_sub(1)));
    let lines: Vec<Line> = app
        .results
        .rules()
        .iter()
        .enumerate()
        .skip(first)
        .take(rows_fit)
        .map(|(i, r)| {
            let sel = sel_rule == Some(i);
            let style = if sel {
                th.style(th.highlight).add_modifier(Modifier::BOLD)
            } else {
                th.style(th.text)
            };
            let mark = if sel { "▶" } else { " " };
            let text = if area.width < TUNING_ROW_WIDTH {
                format!(
                    "{mark}{:<7}{:>6}{:>6}{:>6}",
                    short_rule(r.rule.name()),
                    gain5(r.kp),
                    gain5(r.ki),
                    gain5(r.kd)
                )
            } else {
                format!(
                    "{mark}{:<16} Kp {:>6.3} Ki {:>7.3} Kd {:>6.4}",
                    r.rule, r.kp, r.ki, r.kd
                )
            };
            Line::styled(text, style)
        })
        .collect();
    f.render_widget(Paragraph::new(lines).block(panel_block(app, &title)), area);
}

fn draw_speed(app: &App, f: &mut Frame, body: Rect, panel: Rect) {
    let th = &app.theme;
    let tr = app.scope.traces();
    let [s, p] = Layout::vertical([Constraint::Ratio(1, 2), Constraint::Ratio(1, 2)]).areas(body);
    scope_chart(
        app,
        f,
        s,
        "speed [deg/s]",
        &[
            ("setpoint", &tr.speed_setpoint, th.setpoint),
            ("speed", &tr.speed, th.speed),
        ],
        1,
        20.0,
    );
    scope_chart(
        app,
        f,
        p,
        "PWM [%]",
        &[
            ("applied", &tr.actual_pwm, th.pwm),
            ("set", &tr.pwm, th.model),
        ],
        2,
        20.0,
    );
    // The last second's means, taken SLOW_NUMBERS_HZ times a second: every sample
    // changes them, and a number that changes each frame cannot be read.
    let every_s = 1.0 / SLOW_NUMBERS_HZ;
    let t1 = app.scope.frozen_at_s().unwrap_or(app.scope.now_s());
    let t1 = (t1 / every_s).floor() * every_s;
    let mean = |b: &TraceBuf| {
        let w = b.window(t1 - 1.0, t1);
        (!w.is_empty()).then(|| w.iter().map(|p| p.1).sum::<f64>() / w.len() as f64)
    };
    let mut lines = speed_setpoint_lines(app);
    lines.extend([
        Line::raw(format!(
            "last second: speed {} deg/s, applied PWM {} %",
            fmt(mean(&tr.speed), 1),
            fmt(mean(&tr.actual_pwm), 1)
        )),
        Line::styled(
            match (app.held, app.replay.is_some()) {
                (true, false) => "wheel HELD (d lets go): watch the firmware raise the PWM",
                (true, true) => "wheel HELD in the log: watch the firmware raise the PWM",
                (false, false) if app.status.simulated => "wheel free: d holds it (simulator)",
                (false, false) => {
                    "wheel free: hold it by hand to load the motor (d: simulator only)"
                }
                (false, true) => "wheel free",
            },
            th.style(if app.held { th.warn } else { th.text }),
        ),
        Line::raw("the stock firmware's regulator: 101 ms period, integer P/I/D 96/32/32"),
    ]);
    f.render_widget(
        Paragraph::new(lines).block(panel_block(app, "lab 1: firmware speed regulation")),
        panel,
    );
}

fn draw_identify(app: &App, f: &mut Frame, body: Rect, panel: Rect) {
    let th = &app.theme;
    let [a, e] = Layout::vertical([Constraint::Ratio(2, 3), Constraint::Ratio(1, 3)]).areas(body);
    if let Some(fit) = app.results.speed_fit() {
        draw_speed_fit(app, f, (a, e, panel), fit);
        return;
    }
    let (meas, model, resid) = match app.results.fit() {
        Some(fit) => (
            fit.t_s
                .iter()
                .zip(&fit.residual_deg)
                .zip(&fit.model_deg)
                .map(|((t, r), m)| (*t, m + r))
                .collect(),
            fit.t_s
                .iter()
                .copied()
                .zip(fit.model_deg.iter().copied())
                .collect(),
            fit.t_s
                .iter()
                .copied()
                .zip(fit.residual_deg.iter().copied())
                .collect(),
        ),
        None => (Vec::new(), Vec::new(), Vec::new()),
    };
    if app.results.fit().is_some() {
        xy_chart(
            app,
            f,
            a,
            "open-loop step: angle [deg]",
            &[("measured", &meas, th.angle), ("model", &model, th.model)],
            ("t [s]", None),
        );
        xy_chart(
            app,
            f,
            e,
            "error [deg]",
            &[("measured − model", &resid, th.error)],
            ("t [s]", None),
        );
    } else {
        let tr = app.scope.traces();
        scope_chart(
            app,
            f,
            a,
            "angle [deg]",
            &[("angle", &tr.angle, th.angle)],
            0,
            10.0,
        );
        scope_chart(app, f, e, "PWM [%]", &[("pwm", &tr.pwm, th.pwm)], 2, 20.0);
    }
    let lines = match app.results.fit() {
        Some(fit) => {
            let m = &fit.model;
            let (n, d) = m.num_den_rad_per_v();
            vec![
                Line::raw("θ/V = K ωn² / (s (s² + 2ζωn s + ωn²))"),
                Line::raw(format!(
                    "K = {:.4} rad/s/V = {:.3} deg/s per %   ωn = {:.2} rad/s   ζ = {:.2}",
                    m.k_rad_per_s_per_v, m.k_dps_per_pct, m.wn_rad_per_s, m.zeta
                )),
                Line::raw(format!(
                    "    = {:.1} / (s³ + {:.2} s² + {:.1} s) rad/V",
                    n[0], d[1], d[2]
                )),
                Line::raw(format!(
                    "fit RMSE {:.3}°; the paper's first estimate θ/(t V) = {:.4}; mode 4 designs on it",
                    m.rmse_deg, fit.initial_k_rad_per_s_per_v
                )),
            ]
        }
        None => identify_hint(app),
    };
    f.render_widget(
        Paragraph::new(lines).block(panel_block(app, "lab 3: identification")),
        panel,
    );
}

/// Mode 1's set-point in the convention in force (`c`), and what it is in deg/s: one
/// line in the firmware's, two in paper 000's (its % and the firmware's counts).
fn speed_setpoint_lines(app: &App) -> Vec<Line<'static>> {
    let fw_dps = f64::from(app.speed_pct) / crate::backend::REGULATION_PERIOD_S;
    let period_ms = crate::backend::REGULATION_PERIOD_MS;
    let keys = if app.replay.is_some() {
        "(the log's)"
    } else {
        "↑↓ change"
    };
    match app.robotc_pct {
        Some(p) => vec![
            Line::raw(format!(
                "speed {p} % of {:.0} deg/s (paper 000's ROBOTC) = {:.0} deg/s   {keys}",
                crate::experiment::PAPER_MAX_REGULATED_DPS,
                f64::from(p) / 100.0 * crate::experiment::PAPER_MAX_REGULATED_DPS,
            )),
            Line::raw(format!(
                "  the firmware's set-point: {} counts per {period_ms} ms = {fw_dps:.1} deg/s",
                app.speed_pct
            )),
        ],
        None => vec![Line::raw(format!(
            "speed set-point {} %  = {fw_dps:.1} deg/s (counts per {period_ms} ms)   {keys}",
            app.speed_pct
        ))],
    }
}

/// Mode 3 before a fit: what `s` runs, with which model (`m` toggles).
fn identify_hint(app: &App) -> Vec<Line<'static>> {
    use crate::control::ident::StepModelKind;
    let speed = app.identify_model == StepModelKind::Speed;
    let (step, fit) = if speed {
        (
            "90 % for 1 s",
            "then K/(τs + 1) is fitted, by least squares and by the 63.2 % point (paper 001)",
        )
    } else {
        (
            "100 % for 10 s",
            "then Levenberg–Marquardt fits K ωn²/(s(s+ωn)²), ζ = 1 as in paper 000",
        )
    };
    let first = match app.results.progress() {
        _ if app.replay.is_some() => {
            "replay: the fit comes at the end of the log; s fits the step so far".to_string()
        }
        Progress::Identify { .. } => format!("step running: {step} (Esc aborts)"),
        _ => format!("s runs the open-loop step: {step} (lift the wheel!); m: the other model"),
    };
    vec![Line::raw(first), Line::raw(fit)]
}

/// Mode 3 after paper 001's step: the speed trace against K/(τs + 1), the error below,
/// and both of the paper's estimates in the panel.
fn draw_speed_fit(
    app: &App,
    f: &mut Frame,
    (a, e, panel): (Rect, Rect, Rect),
    fit: &crate::control::ident::SpeedFit,
) {
    let th = &app.theme;
    let pairs =
        |v: &[f64]| -> Vec<(f64, f64)> { fit.t_s.iter().copied().zip(v.iter().copied()).collect() };
    let meas = pairs(&fit.speed_rpm);
    let model = pairs(&fit.model_rpm);
    let resid: Vec<(f64, f64)> = meas
        .iter()
        .zip(&model)
        .map(|(m, p)| (m.0, m.1 - p.1))
        .collect();
    // Paper 001's 63.2 % point: the speed at τ of its own estimate.
    let p632 = &fit.point_632;
    let at_tau = vec![(p632.tau_s, (1.0 - (-1.0f64).exp()) * p632.steady_rpm)];
    let series = [
        ("measured Δθ/Δt", &meas, th.speed),
        ("model", &model, th.model),
        ("63.2 % at τ", &at_tau, th.setpoint),
    ];
    xy_chart(
        app,
        f,
        a,
        "open-loop step: speed [rpm]",
        &series,
        ("t [s]", None),
    );
    let err = [("measured − model", &resid, th.error)];
    xy_chart(app, f, e, "error [rpm]", &err, ("t [s]", None));
    let (m, p) = (&fit.least_squares, &fit.point_632);
    let lines = vec![
        Line::raw("speed/PWM = K/(τs + 1), paper 001's first-order model (÷100: the paper's K)"),
        Line::raw(format!(
            "least squares: K {:.3} rpm/% (÷100: {:.3}), τ {:.4} s, RMSE {:.2} rpm",
            m.k_rpm_per_pct,
            m.steady_rpm / 100.0,
            m.tau_s,
            m.rmse_rpm
        )),
        Line::raw(format!(
            "63.2 % point:  K {:.3} rpm/%, τ {:.4} s, steady {:.1} rpm",
            p.k_rpm_per_pct, p.tau_s, p.steady_rpm
        )),
    ];
    f.render_widget(
        Paragraph::new(lines).block(panel_block(app, "paper 001: speed model")),
        panel,
    );
}

/// A chart of x–y series with autoscaled axes (no scrolling).
fn xy_chart(
    app: &App,
    f: &mut Frame,
    area: Rect,
    title: &str,
    series: &[XySeries<'_>],
    x: (&str, Option<[f64; 2]>),
) {
    let th = &app.theme;
    let refs: Vec<&[(f64, f64)]> = series.iter().map(|s| s.1.as_slice()).collect();
    let xs: Vec<(f64, f64)> = refs
        .iter()
        .flat_map(|r| r.iter().map(|p| (p.1, p.0)))
        .collect();
    let xb = match x.1 {
        Some(b) => b,
        None => {
            // Time axes start and end where the data does (no padding).
            let lo = xs.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
            let hi = xs.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
            if lo.is_finite() && hi > lo {
                plot::nice_bounds([lo, hi], 4).0
            } else {
                [0.0, 1.0]
            }
        }
    };
    let (yb, _) = plot::nice_bounds(plot::auto_bounds(&refs, 1.0), 6);
    let datasets: Vec<Dataset> = series
        .iter()
        .enumerate()
        .map(|(i, (n, pts, c))| {
            Dataset::default()
                .name(n.to_string())
                .marker(trace_marker(th, i, series.len(), n))
                .graph_type(GraphType::Line)
                .style(th.style(*c))
                .data(pts)
        })
        .collect();
    // The x axis's name only if the series' names still fit beside it.
    let names: usize = series.iter().map(|(n, _, _)| n.chars().count() + 4).sum();
    let full = format!(" {title}, x: {} ", x.0);
    let head = if full.chars().count() + names + 2 <= usize::from(area.width) {
        full
    } else {
        format!(" {title} ")
    };
    let mut title_line = vec![Span::styled(head, th.style(th.title))];
    for (i, (n, _, c)) in series.iter().enumerate() {
        let mark = legend_mark(trace_marker(th, i, series.len(), n));
        title_line.push(Span::styled(format!(" {mark} {n}"), th.style(*c)));
    }
    let chart = Chart::new(datasets)
        .block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(th.style(th.border))
                .title(Line::from(title_line)),
        )
        .style(th.style(th.text))
        .x_axis(
            Axis::default()
                .bounds(xb)
                .labels(plot::tick_labels(xb, 4, None))
                .style(th.style(th.border)),
        )
        .y_axis(
            Axis::default()
                .bounds(yb)
                .labels(plot::tick_labels(yb, 2, None))
                .style(th.style(th.border)),
        )
        .legend_position(None);
    f.render_widget(chart, area);
}

/// Mode 4: the Bode plot of the ZOH model and the loop, the predicted and measured
/// steps, and the design's panel.
fn draw_design(app: &App, f: &mut Frame, body: Rect, panel: Rect) {
    let th = &app.theme;
    let [bode_area, step_area] =
        Layout::horizontal([Constraint::Ratio(3, 5), Constraint::Ratio(2, 5)]).areas(body);
    let measured = app.scope.measured_step();
    xy_chart(
        app,
        f,
        step_area,
        "step [deg]",
        &[
            ("predicted", app.results.predicted(), th.model),
            ("measured", &measured, th.angle),
        ],
        ("t [s]", None),
    );
    draw_bode(app, f, bode_area);
    draw_design_panel(app, f, panel);
}

/// The Bode magnitude and phase of the plant and the loop, the margins marked: a
/// vertical line at the loop's gain crossover ωc (|L| = 0 dB) and at its phase
/// crossover ω180 (∠L = −180°), and the 0 dB and −180° lines.
fn draw_bode(app: &App, f: &mut Frame, area: Rect) {
    let th = &app.theme;
    let [mag, ph] =
        Layout::vertical([Constraint::Ratio(1, 2), Constraint::Ratio(1, 2)]).areas(area);
    let lg = |v: &[(f64, f64, f64)], which: usize| -> Vec<(f64, f64)> {
        v.iter()
            .map(|p| (p.0.log10(), if which == 1 { p.1 } else { p.2 }))
            .collect()
    };
    let b = app.results.bode();
    let (pm, lm) = (lg(&b.plant, 1), lg(&b.loop_, 1));
    let (pp, lp) = (lg(&b.plant, 2), lg(&b.loop_, 2));
    let xb = Some([-1.0, (std::f64::consts::PI / app.period_s).log10()]);
    let span = |v: &[(f64, f64)], w: &[(f64, f64)]| {
        let ys = v.iter().chain(w).map(|p| p.1);
        let lo = ys.clone().fold(f64::INFINITY, f64::min);
        let hi = ys.fold(f64::NEG_INFINITY, f64::max);
        (lo.is_finite() && hi.is_finite()).then_some((lo, hi))
    };
    let vline = |w: Option<f64>, range: Option<(f64, f64)>| -> Vec<(f64, f64)> {
        match (w, range) {
            (Some(w), Some((lo, hi))) if w > 0.0 => vec![(w.log10(), lo), (w.log10(), hi)],
            _ => Vec::new(),
        }
    };
    let lmarg = b.loop_margins;
    let wc = vline(lmarg.and_then(|m| m.gain_crossover_rad_s), span(&pm, &lm));
    let w180 = vline(lmarg.and_then(|m| m.phase_crossover_rad_s), span(&pp, &lp));
    let zero_db = xb.map_or(Vec::new(), |[a, z]| vec![(a, 0.0), (z, 0.0)]);
    let m180 = xb.map_or(Vec::new(), |[a, z]| vec![(a, -180.0), (z, -180.0)]);
    xy_chart(
        app,
        f,
        mag,
        "Bode |G| [dB] (ZOH model, loop C·G)",
        &[
            ("plant", &pm, th.model),
            ("loop", &lm, th.angle),
            ("0 dB", &zero_db, th.border),
            ("ωc", &wc, th.warn),
        ],
        ("log10 ω [rad/s]", xb),
    );
    xy_chart(
        app,
        f,
        ph,
        "phase [deg]",
        &[
            ("plant", &pp, th.model),
            ("loop", &lp, th.angle),
            ("−180°", &m180, th.border),
            ("ω180", &w180, th.warn),
        ],
        ("log10 ω [rad/s]", xb),
    );
}

/// Mode 4's first line: the model, and its own spec, the row ↑↓ selected marked (rows
/// 4 and 5: the overshoot and rise limits, which ← → and Enter change).
fn design_spec_line(app: &App, model_name: &str) -> Line<'static> {
    let th = &app.theme;
    let item = |row: usize, text: String| {
        if app.panel.selected() == row {
            Span::styled(
                format!("▶{text}"),
                th.style(th.highlight).add_modifier(Modifier::BOLD),
            )
        } else {
            Span::raw(format!(" {text}"))
        }
    };
    Line::from(vec![
        Span::raw(format!(
            "model: {model_name}, ZOH at {} ms   spec:",
            app.period_s * 1e3
        )),
        item(
            5,
            format!("rise ≤ {} s", app.panel.design_target().max_rise_time_s),
        ),
        Span::raw(","),
        item(
            4,
            format!(
                "overshoot ≤ {} %",
                app.panel.design_target().max_overshoot_pct
            ),
        ),
        Span::raw("   D designs"),
    ])
}

/// Mode 4's panel: the gains, and the model, the spec, the margins and the steps.
fn draw_design_panel(app: &App, f: &mut Frame, panel: Rect) {
    let th = &app.theme;
    let b = app.results.bode();
    let [g, d] = Layout::horizontal([Constraint::Length(24), Constraint::Min(30)]).areas(panel);
    draw_gains(app, f, g);
    let margin = |m: &Option<crate::control::lti::Margins>| match m {
        Some(m) => format!(
            "GM {} at {} rad/s, PM {}° at {} rad/s",
            fmt(m.gain_margin, 2),
            fmt(m.phase_crossover_rad_s, 2),
            fmt(m.phase_margin_deg, 1),
            fmt(m.gain_crossover_rad_s, 2)
        ),
        None => "–".to_string(),
    };
    let (_, _, model_name) = app.results.model();
    let pred = app.results.design_predicted();
    let meas = app.results.metrics();
    let lines = vec![
        design_spec_line(app, model_name),
        Line::styled(
            format!("plant: {}", margin(&b.plant_margins)),
            th.style(th.model),
        ),
        Line::styled(
            format!("loop:  {}", margin(&b.loop_margins)),
            th.style(th.angle),
        ),
        Line::raw(format!(
            "predicted: rise {} s, overshoot {} %   measured (s): rise {} s, overshoot {} %",
            fmt(pred.and_then(|p| p.rise_time_s), 3),
            fmt(pred.map(|p| p.overshoot_pct), 2),
            fmt(meas.and_then(|m| m.rise_time_s), 3),
            fmt(meas.map(|m| m.overshoot_pct), 2)
        )),
        Line::raw(app.results.motor_design().map_or_else(
            || {
                format!(
                    "D designs for the {}° step at the motor (the PWM within ±100 %)",
                    app.panel.step_deg()
                )
            },
            crate::tui::app::design_verdict,
        )),
    ];
    f.render_widget(
        Paragraph::new(lines).block(panel_block(app, "lab 4: model design")),
        d,
    );
}

fn draw_cross(app: &App, f: &mut Frame, body: Rect, panel: Rect) {
    let th = &app.theme;
    let empty = Vec::new();
    let (wo, wi) = match app.results.cross() {
        Some(c) => (&c.e_without, &c.e_with),
        None => (&empty, &empty),
    };
    xy_chart(
        app,
        f,
        body,
        "E = Ω_R − Ω_L [deg/s] (C − B)",
        &[
            ("independent", wo, th.previous),
            ("cross-coupled", wi, th.angle),
        ],
        ("t [s]", None),
    );
    let lines = match app.results.cross() {
        Some(c) => {
            let (a, b) = (&c.without, &c.with);
            vec![
                Line::raw(format!(
                    "independent:   E rms {:.2} deg/s, max {:.1}, count difference at the end {:.0}°",
                    a.e_rms_dps, a.e_max_dps, a.final_diff_deg
                )),
                Line::raw(format!(
                    "cross-coupled: E rms {:.2} deg/s, max {:.1}, count difference at the end {:.0}°",
                    b.e_rms_dps, b.e_max_dps, b.final_diff_deg
                )),
                Line::styled(
                    format!(
                        "coupling leaves {:.0} % of the RMS speed difference",
                        100.0 * b.e_rms_dps / a.e_rms_dps.max(1e-9)
                    ),
                    th.style(th.ok),
                ),
            ]
        }
        None => vec![
            Line::raw(match app.results.progress() {
                _ if app.replay.is_some() => {
                    "replay: E comes at the end of the log; s works it out from the runs so far"
                }
                Progress::Cross { .. } => "running: B and C at 90 %, independent then coupled",
                _ => "s runs paper 001's test: motors B and C at 90 % for 1.5 s, twice",
            }),
            Line::raw("err = count_B − count_C; pow_B −= K_L·err, pow_C += K_R·err (1 %/deg)"),
        ],
    };
    f.render_widget(
        Paragraph::new(lines).block(panel_block(app, "paper 001: cross-coupled control")),
        panel,
    );
}

/// The status line is one row when its message fits; a longer message wraps to up to
/// three (four once the brick is gone), so that a warning (the motors may still run),
/// the log saved and what to do all show on a narrow screen.
fn status_height(app: &App, width: u16) -> u16 {
    let Some(m) = &app.message else {
        return 1;
    };
    let most = if app.status.lost.is_some() { 4 } else { 3 };
    let w = usize::from(width.saturating_sub(1));
    wrap_words(&m.text, w.saturating_sub(1), w)
        .len()
        .clamp(1, most) as u16
}

fn draw_status(app: &App, f: &mut Frame, area: Rect) {
    let th = &app.theme;
    if let Some(m) = &app.message {
        let style = th.style(if m.error { th.error } else { th.ok });
        let p = Paragraph::new(Span::styled(format!(" {}", m.text), style));
        let p = if area.height > 1 {
            p.wrap(Wrap { trim: false })
        } else {
            p
        };
        f.render_widget(p, area);
    }
}

fn draw_keys(app: &App, f: &mut Frame, area: Rect) {
    let th = &app.theme;
    let table = keys::rows(app.replay.is_some());
    let width = usize::from(area.width.saturating_sub(1));
    let line = keys::key_line(table, &app.key_state(), width);
    f.render_widget(
        Paragraph::new(Span::styled(format!(" {line}"), th.style(th.border))),
        area,
    );
}

/// The "On a brick" section of the live help: what stops a motor whose host is gone,
/// and what only the simulator can do.
pub const ON_A_BRICK: &[&str] = &[
    "dead-man stop: every command carries a tacho limit: a motor whose host goes silent \
     (killed, unplugged, out of Bluetooth range) coasts by itself after a short travel \
     (0.4 to 0.7 s after the last command at full speed); it cannot stop a stalled, held \
     or hand-turned motor, one creeping slower than its limit a second, nor one another \
     program commands. A loop stalled long enough for it to act ends with that reason.",
    "Ctrl-Z and Ctrl-\\ quit with the motors stopped rather than leave them running.",
    "d holds the wheel in the simulator only: on a brick, hold it by hand.",
    "overruns N (worst +M ms) in the header: ticks of the loop that started more than \
     half a period late (the link or the machine too slow); a longer --period-ms, or \
     USB, keeps them away.",
    "after a brick error (a link that dropped) the log being recorded is closed and \
     saved; R reconnects, and the new session records when w asks.",
];

/// `text` in lines of at most `first` characters, then `rest` (words kept whole).
fn wrap_words(text: &str, first: usize, rest: usize) -> Vec<String> {
    let mut out = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let max = if out.is_empty() { first } else { rest }.max(8);
        let len = line.chars().count();
        if len > 0 && len + 1 + word.chars().count() > max {
            out.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() || out.is_empty() {
        out.push(line);
    }
    out
}

/// A help row: the name in its column, the text wrapped beside it.
fn help_row<'a>(app: &App, name: &str, text: &str, width: usize, out: &mut Vec<Line<'a>>) {
    let th = &app.theme;
    let head = format!(" {name:<10} ");
    let indent = 12;
    let first = width.saturating_sub(head.chars().count());
    for (i, part) in wrap_words(text, first, width.saturating_sub(indent))
        .into_iter()
        .enumerate()
    {
        let lead = if i == 0 {
            Span::styled(head.clone(), th.style(th.highlight))
        } else {
            Span::raw(" ".repeat(indent))
        };
        out.push(Line::from(vec![
            lead,
            Span::styled(part, th.style(th.text)),
        ]));
    }
}

/// A help section's paragraph, as a bullet.
fn help_text<'a>(app: &App, text: &str, width: usize, out: &mut Vec<Line<'a>>) {
    let th = &app.theme;
    let w = width.saturating_sub(4);
    for (i, part) in wrap_words(text, w, w).into_iter().enumerate() {
        let lead = if i == 0 { " • " } else { "   " };
        out.push(Line::styled(format!("{lead}{part}"), th.style(th.text)));
    }
}

/// Every line of the help, wrapped to `width`.
fn help_lines(app: &App, width: usize) -> Vec<Line<'static>> {
    let th = &app.theme;
    let mut lines = Vec::new();
    for r in keys::rows(app.replay.is_some()) {
        help_row(app, r.name, r.help, width, &mut lines);
    }
    if app.replay.is_none() {
        lines.push(Line::raw(""));
        lines.push(Line::styled(" On a brick:", th.style(th.title)));
        for t in ON_A_BRICK {
            help_text(app, t, width, &mut lines);
        }
    }
    lines.push(Line::raw(""));
    lines.push(Line::styled(
        " step metrics (python-control step_info):",
        th.style(th.title),
    ));
    for (name, def) in metrics::definitions() {
        help_row(app, name, def, width, &mut lines);
    }
    lines.push(Line::raw(""));
    lines.push(Line::styled(
        " abbreviations on a narrow screen:",
        th.style(th.title),
    ));
    for (name, def) in ABBREVIATIONS {
        help_row(app, name, def, width, &mut lines);
    }
    lines
}

/// What the compact rows (below 108 columns) and the shortened key line write.
const ABBREVIATIONS: &[(&str, &str)] = &[
    (
        "ZN, TL",
        "Ziegler–Nichols, Tyreus–Luyben (the tuning table)",
    ),
    (
        "*",
        "the rule with paper 000's own numbers (its table's rounding)",
    ),
    (
        "sel adj",
        "the key line's select, adjust; type: type a value or apply a rule",
    ),
    ("rec fig abrt", "record, figure, abort"),
];

fn draw_help(app: &App, f: &mut Frame, area: Rect) {
    let w = area.width.saturating_sub(8).min(100);
    let h = area.height.saturating_sub(4);
    let r = Rect::new(area.x + (area.width - w) / 2, area.y + 2, w, h);
    f.render_widget(Clear, r);
    let lines = help_lines(app, usize::from(w.saturating_sub(2)));
    let visible = usize::from(h.saturating_sub(2));
    let max = lines.len().saturating_sub(visible);
    app.help_max_scroll.set(max);
    let first = app.help_scroll.min(max);
    let title = if max == 0 {
        "help".to_string()
    } else {
        format!(
            "help {}–{} of {}: ↑↓ PgUp PgDn scroll, any other key closes",
            first + 1,
            (first + visible).min(lines.len()),
            lines.len()
        )
    };
    let shown: Vec<Line> = lines.into_iter().skip(first).take(visible).collect();
    f.render_widget(Paragraph::new(shown).block(panel_block(app, &title)), r);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::Port;
    use crate::tui::theme::ThemeSet;

    fn brick_app() -> App {
        let themes = ThemeSet::load(None);
        let theme = themes.default_theme().clone();
        let mut app = App::new(
            Port::A,
            "serial:/dev/rfcomm0",
            0.04,
            crate::tui::START_GAINS,
            themes,
            theme,
        );
        app.status.simulated = false;
        app.status.rate_hz = 24.6;
        app.status.jitter_p99_ms = 3.21;
        app.status.battery_v = 7.94;
        app.status.rtt_ms = Some((30.12, 41.5));
        app
    }

    #[test]
    fn the_header_keeps_overruns_and_recording_and_drops_the_rest_to_fit() {
        let mut app = brick_app();
        app.status.overruns = 3;
        app.status.worst_late_ms = 27.4;
        app.status.recording = Some(std::path::PathBuf::from("logs/20250301T101500Z_tui.csv"));
        let line = header_line(&app, 80);
        let text: String = line.spans.iter().map(|s| s.content.as_ref()).collect();
        assert!(line.width() <= 80, "{} columns: {text}", line.width());
        assert_eq!(
            text,
            " nxtscope  serial:rfcomm0 A ▸2 Position PID 7.94 V overruns 3 (+27 ms) ● REC"
        );
        // The overruns in the warning colour.
        let o = line
            .spans
            .iter()
            .find(|s| s.content.starts_with("overruns"))
            .unwrap();
        assert_eq!(o.style.fg, Some(app.theme.warn));
        // At 120 columns there is room for the rest.
        let wide: String = header_line(&app, 120)
            .spans
            .iter()
            .map(|s| s.content.to_string())
            .collect();
        assert!(wide.contains("overruns 3 (worst +27 ms)"), "{wide}");
        assert!(wide.contains("24.6 Hz"), "{wide}");
        // Without overruns nothing is said of them.
        app.status.overruns = 0;
        let none: String = header_line(&app, 120)
            .spans
            .iter()
            .map(|s| s.content.to_string())
            .collect();
        assert!(!none.contains("overruns"), "{none}");
    }

    #[test]
    fn a_header_that_fits_is_drawn_whole() {
        let mut app = brick_app();
        app.backend_name = "sim".to_string();
        app.status.rtt_ms = None;
        let text: String = header_line(&app, 80)
            .spans
            .iter()
            .map(|s| s.content.to_string())
            .collect();
        assert_eq!(
            text,
            " nxtscope  sim A ▸2 Position PID 25 Hz p99 3.21 ms 7.94 V ○ rec off roll"
        );
    }

    #[test]
    fn without_a_brick_the_header_says_so_and_not_recording() {
        let mut app = brick_app();
        app.status.recording = Some(std::path::PathBuf::from("logs/x.csv"));
        app.brick_lost("brick error at t = 2.000 s: link to the brick failed", None);
        let text: String = header_line(&app, 80)
            .spans
            .iter()
            .map(|s| s.content.to_string())
            .collect();
        assert!(text.contains("✗ no brick"), "{text}");
        assert!(text.contains("○ rec off"), "{text}");
        assert!(!text.contains("REC"), "{text}");
    }

    #[test]
    fn words_wrap_whole() {
        assert_eq!(
            wrap_words("aaa bbb ccc dddd", 8, 9),
            vec!["aaa bbb", "ccc dddd"]
        );
        assert_eq!(wrap_words("", 10, 10), vec![""]);
        assert_eq!(short_backend("serial:/dev/pts/3"), "serial:pts/3");
        assert_eq!(short_backend("serial:/tmp/x/nxt.link"), "serial:nxt.link");
        assert_eq!(short_backend("usb"), "usb");
    }
}
