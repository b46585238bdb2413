//! Drawing the lab sheet ([`crate::tui::lab_sheet`]): beside the charts on a wide screen,
//! over the charts and panels on a narrow one.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Clear, Paragraph};

use super::{panel_block, wrap_words};
use crate::tui::app::App;
use crate::tui::lab_sheet::{self, Sheet, Step, Value};

/// From this width the sheet goes beside the charts; below it, over them.
pub const SIDE_MIN_W: u16 = 120;

/// The sheet's width beside the charts, borders included.
pub const SIDE_W: u16 = 46;

/// The widest the sheet is drawn over the screen, borders included.
const OVER_MAX_W: u16 = 100;

/// Where a value's text starts: its name's column.
const NAME_W: usize = 10;
const VALUE_INDENT: usize = 4;

/// The lines of a value: its name, the measured value (– until done) and the paper's
/// in parentheses, wrapped to `width`.
fn value_lines(app: &App, v: &Value, width: usize, out: &mut Vec<Line<'static>>) {
    let th = &app.theme;
    let measured = v.measured.clone().unwrap_or_else(|| "–".to_string());
    let text = match &v.paper {
        Some(p) => format!("{measured}  (paper {p})"),
        None => measured,
    };
    let head = format!("{}{:<NAME_W$} ", " ".repeat(VALUE_INDENT), v.name);
    let indent = head.chars().count();
    let rest = width.saturating_sub(indent);
    for (i, part) in wrap_words(&text, rest, rest).into_iter().enumerate() {
        let lead = if i == 0 {
            Span::styled(head.clone(), th.style(th.text))
        } else {
            Span::raw(" ".repeat(indent))
        };
        let style = if v.measured.is_some() { th.ok } else { th.text };
        out.push(Line::from(vec![lead, Span::styled(part, th.style(style))]));
    }
}

/// A step's lines: its mark, number and text, then its values.
fn step_lines(app: &App, n: usize, s: &Step, width: usize, out: &mut Vec<Line<'static>>) {
    let th = &app.theme;
    let head = format!("{} {n}. ", s.mark());
    let indent = head.chars().count();
    let style = th.style(if s.done { th.ok } else { th.highlight });
    let rest = width.saturating_sub(indent);
    for (i, part) in wrap_words(&s.text, rest, rest).into_iter().enumerate() {
        let lead = if i == 0 {
            head.clone()
        } else {
            " ".repeat(indent)
        };
        out.push(Line::styled(format!("{lead}{part}"), style));
    }
    for v in &s.values {
        value_lines(app, v, width, out);
    }
}

/// Every line of `sheet` in `width` columns.
fn sheet_lines(app: &App, sheet: &Sheet, width: usize) -> Vec<Line<'static>> {
    let th = &app.theme;
    let mut out = Vec::new();
    for part in wrap_words(sheet.title, width, width) {
        out.push(Line::styled(part, th.style(th.title)));
    }
    for part in wrap_words(&sheet.conditions, width, width) {
        out.push(Line::styled(part, th.style(th.border)));
    }
    for (i, s) in sheet.steps.iter().enumerate() {
        step_lines(app, i + 1, s, width, &mut out);
    }
    for part in wrap_words(&sheet.report, width, width) {
        out.push(Line::styled(part, th.style(th.highlight)));
    }
    out
}

/// The sheet in `area` (already cleared if over the screen).
fn draw_in(app: &App, f: &mut Frame, area: Rect) {
    let sheet = lab_sheet::sheet(app);
    let title = format!(
        "lab sheet: {}/{} done (L closes)",
        sheet.ticked(),
        sheet.steps.len()
    );
    let mut lines = sheet_lines(app, &sheet, usize::from(area.width.saturating_sub(2)));
    // Too long for the screen: what does not fit is said, not silently cut.
    let visible = usize::from(area.height.saturating_sub(2));
    if lines.len() > visible && visible > 0 {
        let more = lines.len() - visible + 1;
        lines.truncate(visible - 1);
        lines.push(Line::styled(
            format!("… {more} more lines: a taller terminal shows them"),
            app.theme.style(app.theme.warn),
        ));
    }
    f.render_widget(Paragraph::new(lines).block(panel_block(app, &title)), area);
}

/// Whether the sheet goes beside the charts (open, and the screen wide enough).
fn is_beside(app: &App, width: u16) -> bool {
    app.sheet && width >= SIDE_MIN_W
}

/// The sheet beside the charts of `body`, if it goes there: the charts' area left.
pub fn beside(app: &App, f: &mut Frame, body: Rect) -> Rect {
    if !is_beside(app, body.width) {
        return body;
    }
    let [charts, side] =
        Layout::horizontal([Constraint::Min(40), Constraint::Length(SIDE_W)]).areas(body);
    draw_in(app, f, side);
    charts
}

/// The sheet over `area` (the charts and the panels, full width), centred, at most 100
/// wide, if it is open and does not go beside them.
pub fn over(app: &App, f: &mut Frame, area: Rect) {
    if !app.sheet || is_beside(app, area.width) {
        return;
    }
    let w = area.width.min(OVER_MAX_W);
    let r = Rect::new(area.x + (area.width - w) / 2, area.y, w, area.height);
    f.render_widget(Clear, r);
    draw_in(app, f, r);
}
