//! What the TUI sends a terminal (in a pseudo-terminal, the simulated brick): nothing
//! while nothing on the screen changes, and a key's answer at once, not at the next
//! frame. Wall-clock limits here are loose: the figures are the bench's
//! (benches/tty_bytes.py).

mod common;

use std::time::{Duration, Instant};

fn args(logs: &std::path::Path, extra: &[&str]) -> Vec<String> {
    let mut a = vec!["--logs".to_string(), logs.display().to_string()];
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// The longest time without a byte from `tui` seen before it reaches a second (or
/// `limit` passes).
fn longest_quiet(tui: &common::TuiInPty, limit: Duration) -> Duration {
    let start = Instant::now();
    let mut seen = tui.written();
    let mut since = Instant::now();
    let mut quiet = Duration::ZERO;
    while start.elapsed() < limit && quiet < Duration::from_secs(1) {
        std::thread::sleep(Duration::from_millis(20));
        let now = tui.written();
        if now != seen {
            seen = now;
            since = Instant::now();
        }
        quiet = quiet.max(since.elapsed());
    }
    quiet
}

#[test]
fn an_idle_screen_writes_nothing_for_a_second() {
    let dir = tempfile::tempdir().unwrap();
    for display in ["roll", "sweep"] {
        let mut tui = common::TuiInPty::start(&args(dir.path(), &["--display", display]), None);
        tui.wait_for("the header's rate", Duration::from_secs(15), |s| {
            s[0].contains(" Hz ")
        });
        // Nothing moves: the motor holds 0°, no experiment runs. A roll's flat traces
        // scroll without changing a cell, and the header's figures stay as they are
        // within their noise. A sweep's write position still moves (the gap ahead of
        // it: two cells a column), so it is still only once frozen. A whole second
        // without a byte must come, on a busy machine too.
        if display == "sweep" {
            let from = tui.written();
            std::thread::sleep(Duration::from_secs(2));
            let moving = tui.written() - from;
            assert!(moving < 4000, "an idle sweep wrote {moving} bytes in 2 s");
            tui.keys(b" ");
            tui.wait_for("frozen", Duration::from_secs(5), |s| {
                s[0].contains("FROZEN")
            });
        }
        let quiet = longest_quiet(&tui, Duration::from_secs(20));
        assert!(
            quiet >= Duration::from_secs(1),
            "--display {display}: at most {quiet:?} without a byte"
        );
        tui.keys(b"q");
        let (status, _) = tui.finish();
        assert!(status.success(), "{status}");
    }
}

#[test]
fn a_key_is_answered_within_a_frame_at_10_fps() {
    let dir = tempfile::tempdir().unwrap();
    let mut tui = common::TuiInPty::start(&args(dir.path(), &["--fps", "10"]), None);
    tui.wait_for("the header", Duration::from_secs(15), |s| {
        s[0].contains(" roll ")
    });
    // v toggles the display, and the header says which: the time from the key to the
    // header that answers it, ten times.
    let mut answers = Vec::new();
    for i in 0..10 {
        let want = if i % 2 == 0 { " sweep " } else { " roll " };
        let t0 = Instant::now();
        tui.keys(b"v");
        loop {
            if tui.screen()[0].contains(want) {
                break;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(5),
                "v was not answered: {}",
                tui.screen()[0]
            );
            std::thread::sleep(Duration::from_millis(2));
        }
        answers.push(t0.elapsed());
        std::thread::sleep(Duration::from_millis(37));
    }
    answers.sort();
    // A frame at 10 fps is 100 ms; the median answer comes well within it.
    let median = answers[answers.len() / 2];
    assert!(
        median < Duration::from_millis(100),
        "the answers took {answers:?}"
    );
    tui.keys(b"q");
    let (status, _) = tui.finish();
    assert!(status.success(), "{status}");
}
