//! The sweep display (`v`, `--display sweep`): the traces written left to right over the
//! time base and wrapping, the last pass erased a few cells ahead of the write position.
//! Whole-screen snapshots (the simulated brick in virtual time, ratatui's TestBackend)
//! before and after a wrap, triggered and frozen, at 80×24 and 120×40, with and without
//! colour; and what a frame changes: only the columns around the write position.

mod common;

use common::TuiRig as Rig;
use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use nxtscope::tui::app::Display;
use nxtscope::tui::theme::Theme;
use nxtscope::tui::{self};
use ratatui::buffer::Buffer;

fn key(r: &mut Rig, c: char) {
    let actions = r
        .app
        .on_key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE));
    tui::apply(&mut r.app, &r.session, actions);
}

/// A rig in sweep mode (by its key), a 500° step at 1 s.
fn sweeping() -> Rig {
    let mut r = Rig::new();
    key(&mut r, 'v');
    assert_eq!(r.app.scope.display(), Display::Sweep);
    r.run(1.0);
    key(&mut r, 's');
    r
}

fn buffer(r: &mut Rig, w: u16, h: u16) -> Buffer {
    r.screen(w, h).backend().buffer().clone()
}

/// The columns of the rows `rows` where two screens differ.
fn changed_columns(a: &Buffer, b: &Buffer, rows: std::ops::Range<u16>) -> Vec<u16> {
    let mut cols: Vec<u16> = Vec::new();
    for y in rows {
        for x in 0..a.area.width {
            if a[(x, y)] != b[(x, y)] && !cols.contains(&x) {
                cols.push(x);
            }
        }
    }
    cols.sort_unstable();
    cols
}

#[test]
fn v_toggles_the_display_and_the_header_says_which() {
    let mut r = Rig::new();
    r.run(0.5);
    let header = |r: &mut Rig| {
        let b = buffer(r, 120, 40);
        (0..120)
            .map(|x| b[(x, 0)].symbol().to_string())
            .collect::<String>()
    };
    assert!(header(&mut r).contains(" roll "), "{}", header(&mut r));
    key(&mut r, 'v');
    assert!(header(&mut r).contains(" sweep "), "{}", header(&mut r));
    let said = r.app.message.clone().expect("v says what it did").text;
    assert!(said.starts_with("sweep:"), "{said}");
    key(&mut r, 'v');
    assert_eq!(r.app.scope.display(), Display::Roll);
}

#[test]
fn a_sweep_before_and_after_its_wrap() {
    let mut r = sweeping();
    // 6 s into the first pass of 10 s: the step and its settling, nothing to the right.
    r.run(5.0);
    assert_eq!(r.app.scope.sweep().start_s, 0.0);
    insta::assert_snapshot!("sweep_before_wrap_120x40", r.screen(120, 40).backend());
    insta::assert_snapshot!("sweep_before_wrap_80x24", r.screen(80, 24).backend());
    // A step back to 0 at 8 s; at 13 s the second pass has written 3 s over the first,
    // whose step back is still there beyond the gap.
    r.run(2.0);
    key(&mut r, 's');
    r.run(5.0);
    let at = r.app.scope.sweep();
    assert!((at.start_s - 10.0).abs() < 1e-9, "{at:?}");
    assert!((at.write_s - 3.0).abs() < 0.05, "{at:?}");
    insta::assert_snapshot!("sweep_after_wrap_120x40", r.screen(120, 40).backend());
    insta::assert_snapshot!("sweep_after_wrap_80x24", r.screen(80, 24).backend());
    r.app.theme = Theme::no_color();
    insta::assert_snapshot!(
        "no_color_sweep_after_wrap_120x40",
        r.screen(120, 40).backend()
    );
    insta::assert_snapshot!(
        "no_color_sweep_after_wrap_80x24",
        r.screen(80, 24).backend()
    );
}

#[test]
fn a_triggered_sweep_draws_each_step_from_its_start() {
    let mut r = sweeping();
    r.run(3.0);
    key(&mut r, 's');
    r.run(2.5);
    key(&mut r, 'T');
    assert!(r.app.scope.trigger());
    insta::assert_snapshot!("sweep_triggered_120x40", r.screen(120, 40).backend());
    insta::assert_snapshot!("sweep_triggered_80x24", r.screen(80, 24).backend());
}

#[test]
fn a_frozen_sweep_stays_as_it_was_while_acquisition_goes_on() {
    let mut r = sweeping();
    r.run(11.0);
    key(&mut r, ' ');
    let frozen = buffer(&mut r, 120, 40);
    r.run(4.0);
    key(&mut r, 's');
    r.run(1.0);
    assert!(r.app.scope.now_s() > 16.9, "{}", r.app.scope.now_s());
    // Only the header could change (its live figures): the charts are as frozen.
    let later = buffer(&mut r, 120, 40);
    assert_eq!(changed_columns(&frozen, &later, 1..31), Vec::<u16>::new());
    insta::assert_snapshot!("sweep_frozen_120x40", r.screen(120, 40).backend());
    insta::assert_snapshot!("sweep_frozen_80x24", r.screen(80, 24).backend());
}

#[test]
fn a_sweep_frame_changes_only_the_columns_at_the_write_position() {
    let mut r = sweeping();
    r.run(12.0);
    // The time labels and the scale are set; from here each 0.1 s moves the write
    // position by about one cell (10 s over 110 columns).
    let mut before = buffer(&mut r, 120, 40);
    let mut band_at = 0;
    for _ in 0..20 {
        r.run(0.1);
        let after = buffer(&mut r, 120, 40);
        // The charts' rows (under the header, above the panels).
        let cols = changed_columns(&before, &after, 1..31);
        let (Some(&first), Some(&last)) = (cols.first(), cols.last()) else {
            continue;
        };
        // A narrow band: the new cell, the cells the gap now erases.
        assert!(
            last - first <= 7,
            "at {:.2} s columns {cols:?} changed",
            r.app.scope.now_s()
        );
        // Moving right with the write position.
        assert!(first >= band_at, "{first} after {band_at}: {cols:?}");
        band_at = first;
        before = after;
    }
    assert!(band_at > 50, "the band reached column {band_at}");
}
