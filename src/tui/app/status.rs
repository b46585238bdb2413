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
    /// Frames drawn per second, as the UI's loop last measured.
    pub fps: f64,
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
            fps: 0.0,
        }
    }

    /// The lab's figures of the last second.
    pub fn set_stats(&mut self, rate_hz: f64, jitter_p99_ms: f64, rtt_ms: Option<(f64, f64)>) {
        self.rate_hz = rate_hz;
        self.jitter_p99_ms = jitter_p99_ms;
        self.rtt_ms = rtt_ms;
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

impl Default for Status {
    fn default() -> Status {
        Status::new()
    }
}
