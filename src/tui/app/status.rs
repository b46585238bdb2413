//! The session's live figures, as the header shows them.

use std::path::PathBuf;

use crate::backend::link::LinkCheck;

/// The session's live state and figures, for the header: the loop's rate and jitter, the
/// link's round trips, the battery, the loop's overruns, which brick it is and whether it
/// is still there, what records, and the screen's frame rate. The session writes them as
/// they come (the lab's figures once a second, the battery with each sample).
#[derive(Debug, Clone)]
pub struct Status {
    /// The loop's rate over the last second, Hz (the lab's figures).
    pub rate_hz: f64,
    /// The loop's period jitter over the last second, p99, ms (the lab's figures).
    pub jitter_p99_ms: f64,
    /// The link's round trips over the last second, (p50, p99) ms.
    pub rtt_ms: Option<(f64, f64)>,
    /// The brick's battery, V, as the newest sample of the main port read it (0 before).
    pub battery_v: f64,
    /// Ticks of the live loop that started more than half a period late, as last read
    /// from the engine (once a second).
    pub overruns: u64,
    /// The worst lateness of a tick (ms), read with `overruns`.
    pub worst_late_ms: f64,
    /// Whether the brick is the simulator (the only one that can hold a wheel).
    pub simulated: bool,
    /// What the round trips to the brick measured when it was opened (a brick only).
    pub link: Option<LinkCheck>,
    /// The session's engine ended (why): no brick behind the screen until `R`.
    pub lost: Option<String>,
    /// The datalog `w` records to, while it records.
    pub recording: Option<PathBuf>,
}

impl Status {
    /// Nothing measured yet, on the simulator.
    pub fn new() -> Status {
        Status {
            rate_hz: 0.0,
            jitter_p99_ms: 0.0,
            rtt_ms: None,
            battery_v: 0.0,
            overruns: 0,
            worst_late_ms: 0.0,
            simulated: true,
            link: None,
            lost: None,
            recording: None,
        }
    }

    /// The lab's figures of the last second (they come once a second). Each is shown
    /// as it comes only when it moved by more than its noise ([`steady`]): a loop that
    /// runs as before keeps its header as it is, and an idle screen is not redrawn.
    pub fn set_stats(&mut self, rate_hz: f64, jitter_p99_ms: f64, rtt_ms: Option<(f64, f64)>) {
        self.rate_hz = steady(self.rate_hz, rate_hz, RATE_NOISE_HZ, 0.0);
        self.jitter_p99_ms = steady(self.jitter_p99_ms, jitter_p99_ms, JITTER_NOISE_MS, 0.25);
        self.rtt_ms = match (self.rtt_ms, rtt_ms) {
            (Some((p50, p99)), Some((n50, n99))) => Some((
                steady(p50, n50, JITTER_NOISE_MS, 0.25),
                steady(p99, n99, JITTER_NOISE_MS, 0.25),
            )),
            (_, new) => new,
        };
    }

    /// A new session is open on a brick (`simulated`, its link check): nothing records
    /// and nothing is lost or late yet.
    pub fn new_session(&mut self, simulated: bool, link: Option<LinkCheck>) {
        self.recording = None;
        self.lost = None;
        self.overruns = 0;
        self.worst_late_ms = 0.0;
        self.simulated = simulated;
        self.link = link;
    }
}

/// The header's loop rate changes only when it moves by this much, Hz.
const RATE_NOISE_HZ: f64 = 0.5;

/// The header's jitter and round trips change only when they move by this much, ms
/// (or by their fraction given to [`steady`], when that is more).
const JITTER_NOISE_MS: f64 = 0.05;

/// The value to show for `new` while `shown` is shown: `new` when it moved by more than
/// `noise` and by more than `fraction` of `shown`, else `shown`.
pub fn steady(shown: f64, new: f64, noise: f64, fraction: f64) -> f64 {
    let band = noise.max(fraction * shown.abs());
    if !shown.is_finite() || shown == 0.0 || (new - shown).abs() > band {
        new
    } else {
        shown
    }
}

impl Default for Status {
    fn default() -> Status {
        Status::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_headers_figures_change_only_beyond_their_noise() {
        let mut s = Status::new();
        s.set_stats(50.0, 0.20, Some((1.0, 2.0)));
        assert_eq!((s.rate_hz, s.jitter_p99_ms), (50.0, 0.20));
        // A second that measured 49.8 Hz and 0.23 ms: as before.
        s.set_stats(49.8, 0.23, Some((1.1, 2.2)));
        assert_eq!((s.rate_hz, s.jitter_p99_ms), (50.0, 0.20));
        assert_eq!(s.rtt_ms, Some((1.0, 2.0)));
        // A loop that slowed, a jitter that doubled: shown.
        s.set_stats(40.0, 0.45, Some((2.0, 4.0)));
        assert_eq!((s.rate_hz, s.jitter_p99_ms), (40.0, 0.45));
        assert_eq!(s.rtt_ms, Some((2.0, 4.0)));
        // Back down to a small jitter: shown too (it moved by more than a quarter).
        s.set_stats(40.0, 0.05, None);
        assert_eq!(s.jitter_p99_ms, 0.05);
        assert_eq!(s.rtt_ms, None);
    }
}
