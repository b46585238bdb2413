//! Does the control loop fit the link? Before a run or a TUI session on a brick, a few
//! round trips are timed and the smallest control period the link can hold is worked
//! out; a period shorter than that is refused with the feasible one named, and
//! `--period-ms auto` takes it. The simulator has no link: any period fits it.
//!
//! What one tick costs on a brick ([`NxtBackend`](crate::backend::nxt::brick::NxtBackend)):
//! the reads of its ports (one round trip: a READ IO MAP of the motor's block, or of the
//! two blocks of B and C together; other pairs port by port), plus one no-reply
//! telegram per port driven (the output and its dead-man tacho limit), which costs only
//! its sending. The battery is read in a tick only when the tick has the slack for one
//! more round trip (`engine`), so it never makes a tick late. The check times the tick's
//! reads themselves. The period `auto` picks, and the one a refusal names, is `their time
//! (90th percentile) × 1.25`, rounded up to whole 5 ms: the 25 % is the margin for the
//! link's jitter. A period asked for is refused only below `their median time × 1.1`,
//! where the reads cannot fit in it at all: between the two it runs, and its overruns are
//! counted. So a period once named by a refusal is never refused the next time because
//! a few round trips came late on a busy machine.

use std::fmt;
use std::str::FromStr;
use std::time::Instant;

use super::{Backend, BackendError, BackendSpec, Port};

/// The labs' control period, in seconds (20 ms): what `--period-ms auto` picks when the
/// link holds it, and the loop's default.
pub const DEFAULT_PERIOD_S: f64 = 0.020;

/// How many round trips are timed before a run.
pub const PROBE_ROUND_TRIPS: usize = 12;

/// The margin over the measured I/O of a tick (its 90th percentile) for `auto`.
const MARGIN: f64 = 1.25;

/// The margin over the tick's median I/O below which a period is refused.
const FLOOR_MARGIN: f64 = 1.1;

/// The control period asked for: a number of milliseconds, or the smallest the link holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PeriodChoice {
    /// This period, in ms.
    Ms(f64),
    /// The smallest period the link can hold (20 ms, the labs' period, when it can).
    Auto,
}

impl PeriodChoice {
    /// The labs' period, 20 ms.
    pub const DEFAULT: PeriodChoice = PeriodChoice::Ms(20.0);
}

impl fmt::Display for PeriodChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PeriodChoice::Ms(ms) => write!(f, "{ms}"),
            PeriodChoice::Auto => write!(f, "auto"),
        }
    }
}

/// The text was neither a number of milliseconds nor `auto`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("'{0}' is not a control period: give milliseconds (e.g. 20) or auto")]
pub struct ParsePeriodError(pub String);

impl FromStr for PeriodChoice {
    type Err = ParsePeriodError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("auto") {
            return Ok(PeriodChoice::Auto);
        }
        match t.parse::<f64>() {
            Ok(ms) if ms.is_finite() => Ok(PeriodChoice::Ms(ms)),
            _ => Err(ParsePeriodError(s.to_string())),
        }
    }
}

/// Which kind of link a brick is on, for messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LinkKind {
    Usb,
    /// A serial port: Bluetooth, or the virtual brick's pseudo-terminal.
    Bluetooth,
}

impl LinkKind {
    /// The link of a backend spec; `None` for the simulator and replays.
    pub fn of(spec: &BackendSpec) -> Option<LinkKind> {
        match spec {
            BackendSpec::Usb => Some(LinkKind::Usb),
            BackendSpec::Serial(_) => Some(LinkKind::Bluetooth),
            BackendSpec::Sim | BackendSpec::Replay(_) => None,
        }
    }
}

impl fmt::Display for LinkKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LinkKind::Usb => "USB",
            LinkKind::Bluetooth => "Bluetooth",
        })
    }
}

/// What the round trips before a run measured.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LinkCheck {
    pub kind: LinkKind,
    /// Times the tick's reads were timed.
    pub round_trips: usize,
    /// The time of the tick's reads (one round trip for one port, or for B and C).
    pub rtt_ms_p50: f64,
    pub rtt_ms_p90: f64,
    /// Ports read in each tick.
    pub ports: usize,
    /// The period this link holds with its jitter's margin, in ms (what `auto` picks).
    pub min_period_ms: f64,
    /// The shortest period the reads fit in at all, in ms: a shorter one is refused.
    pub floor_ms: f64,
}

/// The loop does not fit the link.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{kind} round trip {rtt_ms:.0} ms: a {period_ms} ms loop cannot run here; use --period-ms {min_period_ms}{usb}",
    rtt_ms = .check.rtt_ms_p90,
    kind = .check.kind,
    min_period_ms = .check.min_period_ms,
    usb = if .check.kind == LinkKind::Bluetooth { ", or USB" } else { "" },
)]
pub struct PeriodTooShort {
    pub period_ms: f64,
    pub check: LinkCheck,
}

/// The smallest period, in ms, for a tick whose reads take `read_ms`: with the margin,
/// rounded up to whole 5 ms.
pub fn min_period_ms(read_ms: f64) -> f64 {
    let need = read_ms * MARGIN;
    ((need / 5.0).ceil() * 5.0).max(5.0)
}

/// Time [`PROBE_ROUND_TRIPS`] times the reads of `ports` a tick makes on `backend`, and
/// work out the smallest period for the loop.
pub fn measure(
    backend: &mut dyn Backend,
    kind: LinkKind,
    ports: &[Port],
) -> Result<LinkCheck, BackendError> {
    let mut rtt_ms = Vec::with_capacity(PROBE_ROUND_TRIPS);
    let mut states = Vec::with_capacity(ports.len());
    for _ in 0..PROBE_ROUND_TRIPS {
        let start = Instant::now();
        backend.read_ports(ports, &mut states)?;
        rtt_ms.push(start.elapsed().as_secs_f64() * 1e3);
    }
    Ok(check_from(kind, &mut rtt_ms, ports.len()))
}

/// The check from measured round trips (ms).
pub fn check_from(kind: LinkKind, rtt_ms: &mut [f64], ports: usize) -> LinkCheck {
    rtt_ms.sort_by(f64::total_cmp);
    let p50 = crate::stats::percentile_sorted(rtt_ms, 0.5);
    let p90 = crate::stats::percentile_sorted(rtt_ms, 0.9);
    LinkCheck {
        kind,
        round_trips: rtt_ms.len(),
        rtt_ms_p50: p50,
        rtt_ms_p90: p90,
        ports,
        min_period_ms: min_period_ms(p90),
        floor_ms: p50 * FLOOR_MARGIN,
    }
}

/// The period to run at: `choice`, unless the tick's reads cannot fit in it at all (below
/// [`LinkCheck::floor_ms`]); for `Auto` the labs' 20 ms if the link holds it, else the
/// smallest it holds with its margin.
pub fn choose(choice: PeriodChoice, check: &LinkCheck) -> Result<f64, PeriodTooShort> {
    match choice {
        PeriodChoice::Auto => Ok(check.min_period_ms.max(20.0)),
        PeriodChoice::Ms(ms) if ms >= check.floor_ms => Ok(ms),
        PeriodChoice::Ms(ms) => Err(PeriodTooShort {
            period_ms: ms,
            check: *check,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periods_parse_as_milliseconds_or_auto() {
        assert_eq!("20".parse(), Ok(PeriodChoice::Ms(20.0)));
        assert_eq!(" 12.5 ".parse(), Ok(PeriodChoice::Ms(12.5)));
        assert_eq!("AUTO".parse(), Ok(PeriodChoice::Auto));
        let e = "fast".parse::<PeriodChoice>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "'fast' is not a control period: give milliseconds (e.g. 20) or auto"
        );
        assert!("inf".parse::<PeriodChoice>().is_err());
    }

    #[test]
    fn the_feasible_period_is_the_reads_with_a_quarter_margin_in_5_ms_steps() {
        // Bluetooth, one round trip: 31 ms × 1.25 = 38.75 → 40 ms.
        assert_eq!(min_period_ms(31.0), 40.0);
        // USB: 1.1 ms × 1.25 = 1.375 → 5 ms.
        assert_eq!(min_period_ms(1.1), 5.0);
        // Two ports read one by one over Bluetooth: 62 × 1.25 = 77.5 → 80 ms.
        assert_eq!(min_period_ms(62.0), 80.0);
        // Exactly on a step stays there: 16 × 1.25 = 20.
        assert_eq!(min_period_ms(16.0), 20.0);
    }

    #[test]
    fn a_bluetooth_link_refuses_20_ms_and_names_the_period_it_holds() {
        let mut rtt = vec![30.5, 31.0, 30.8, 31.2, 30.9, 31.0, 30.7, 31.1, 31.0, 30.6];
        let check = check_from(LinkKind::Bluetooth, &mut rtt, 1);
        assert_eq!(check.rtt_ms_p90, 31.1);
        assert_eq!(check.min_period_ms, 40.0);
        let e = choose(PeriodChoice::Ms(20.0), &check).unwrap_err();
        assert_eq!(
            e.to_string(),
            "Bluetooth round trip 31 ms: a 20 ms loop cannot run here; use --period-ms 40, or USB"
        );
        assert_eq!(choose(PeriodChoice::Auto, &check), Ok(40.0));
        assert_eq!(choose(PeriodChoice::Ms(50.0), &check), Ok(50.0));
        // The median is 30.9 ms: 33.99 ms is the floor. 35 ms runs (tight: its overruns
        // are counted), 33 does not.
        assert!((check.floor_ms - 33.99).abs() < 1e-9);
        assert_eq!(choose(PeriodChoice::Ms(35.0), &check), Ok(35.0));
        assert!(choose(PeriodChoice::Ms(33.0), &check).is_err());
    }

    #[test]
    fn a_period_named_by_a_refusal_is_not_refused_next_time_on_a_busier_machine() {
        // Told 40 ms on a quiet link…
        let mut quiet = vec![30.5, 30.6, 30.7, 30.8, 30.9, 31.0, 31.1, 31.0, 30.6, 30.7];
        let q = check_from(LinkKind::Bluetooth, &mut quiet, 1);
        assert_eq!(q.min_period_ms, 40.0);
        // …then a busier machine puts a few round trips at 36 ms: auto would now say 50,
        // but the 40 the student was told still runs.
        let mut busy = vec![30.5, 30.6, 30.7, 30.8, 36.1, 31.0, 31.1, 36.3, 30.6, 36.2];
        let b = check_from(LinkKind::Bluetooth, &mut busy, 1);
        assert_eq!(b.min_period_ms, 50.0);
        assert_eq!(choose(PeriodChoice::Ms(40.0), &b), Ok(40.0));
    }

    #[test]
    fn auto_keeps_the_labs_20_ms_on_a_fast_link() {
        let mut rtt = vec![1.0, 1.2, 0.9, 1.1];
        let check = check_from(LinkKind::Usb, &mut rtt, 2);
        assert_eq!(check.min_period_ms, 5.0);
        assert_eq!(choose(PeriodChoice::Auto, &check), Ok(20.0));
        assert_eq!(choose(PeriodChoice::Ms(10.0), &check), Ok(10.0));
    }
}
