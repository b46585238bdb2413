//! The experiments by name: one enum for what a sidecar's `experiment`, a log file's name
//! and the CLI's summary call a run.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Which lab procedure a run is. Serialised kebab-case, as the sidecars have always
/// named them (`"speed-reg"`, `"zn-search"`, …), so that old logs still open.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExperimentKind {
    /// Paper 000 §IV: an open-loop step.
    Step,
    /// Lab 1: the firmware's speed regulation.
    SpeedReg,
    /// Lab 2: the host PID on the position.
    Position,
    /// Lab 2: the relay test.
    Relay,
    /// Lab 2: Kp raised until the oscillation lasts.
    ZnSearch,
    /// Lab 3: the open-loop step the position model is fitted to.
    Identify,
    /// Paper 001's speed model from an open-loop step.
    SpeedIdentify,
    /// Lab 4: the designed PID on the motor, against the model's prediction.
    Validate,
    /// Paper 001: cross-coupled against independent control of B and C.
    CrossCoupled,
    /// A TUI session's recording (any of the above, as the user steered it).
    Tui,
}

impl ExperimentKind {
    /// Every kind, in the order above.
    pub const ALL: [ExperimentKind; 10] = [
        ExperimentKind::Step,
        ExperimentKind::SpeedReg,
        ExperimentKind::Position,
        ExperimentKind::Relay,
        ExperimentKind::ZnSearch,
        ExperimentKind::Identify,
        ExperimentKind::SpeedIdentify,
        ExperimentKind::Validate,
        ExperimentKind::CrossCoupled,
        ExperimentKind::Tui,
    ];

    /// The name sidecars, log file names and the CLI use: "step", "speed-reg", ….
    pub const fn as_str(self) -> &'static str {
        match self {
            ExperimentKind::Step => "step",
            ExperimentKind::SpeedReg => "speed-reg",
            ExperimentKind::Position => "position",
            ExperimentKind::Relay => "relay",
            ExperimentKind::ZnSearch => "zn-search",
            ExperimentKind::Identify => "identify",
            ExperimentKind::SpeedIdentify => "speed-identify",
            ExperimentKind::Validate => "validate",
            ExperimentKind::CrossCoupled => "cross-coupled",
            ExperimentKind::Tui => "tui",
        }
    }
}

impl fmt::Display for ExperimentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

/// A name that is no experiment's (a sidecar of another program, or of a newer nxtscope).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown experiment {name:?} (known: {})", known())]
pub struct UnknownExperiment {
    pub name: String,
}

fn known() -> String {
    ExperimentKind::ALL
        .iter()
        .map(|k| k.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

impl FromStr for ExperimentKind {
    type Err = UnknownExperiment;

    fn from_str(s: &str) -> Result<ExperimentKind, UnknownExperiment> {
        ExperimentKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| UnknownExperiment {
                name: s.to_string(),
            })
    }
}

impl PartialEq<&str> for ExperimentKind {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl PartialEq<str> for ExperimentKind {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serde_names_are_the_sidecars_names() {
        for k in ExperimentKind::ALL {
            assert_eq!(
                serde_json::to_value(k).unwrap(),
                serde_json::json!(k.as_str())
            );
            assert_eq!(k.as_str().parse::<ExperimentKind>(), Ok(k));
            let back: ExperimentKind =
                serde_json::from_value(serde_json::json!(k.as_str())).unwrap();
            assert_eq!(back, k);
        }
    }

    /// Written as its sidecar name, padded as a `str` is (a table's column), and equal
    /// to that name and no other, as `&str` and as `str`.
    #[test]
    fn a_kind_is_written_and_compared_as_its_name() {
        assert_eq!(ExperimentKind::ZnSearch.to_string(), "zn-search");
        assert_eq!(format!("[{:>10}]", ExperimentKind::Relay), "[     relay]");
        assert!(ExperimentKind::Relay == "relay");
        assert!(ExperimentKind::Relay != "position");
        assert!(<ExperimentKind as PartialEq<str>>::eq(
            &ExperimentKind::Relay,
            "relay"
        ));
        assert!(!<ExperimentKind as PartialEq<str>>::eq(
            &ExperimentKind::Relay,
            "step"
        ));
    }

    #[test]
    fn an_unknown_name_is_an_error_naming_it() {
        let e = "frobnicate".parse::<ExperimentKind>().unwrap_err();
        assert_eq!(e.name, "frobnicate");
        let msg = e.to_string();
        assert!(msg.contains("\"frobnicate\""), "{msg}");
        assert!(msg.contains("zn-search"), "{msg}");
    }
}
