//! The conditions of a run, as a report states them: what it ran on (the simulator's
//! profile and seed, or the brick), the battery, the control period and its measured
//! jitter, the date and nxtscope's version.

use std::fmt;

use super::find::Run;
use super::record::{Analysis, LoopRecord};
use crate::backend::FirmwareVersion;
use crate::experiment::RunParams;

/// What a run was made on.
#[derive(Debug, Clone, PartialEq)]
pub enum Made {
    /// The simulator, with its motor profile and noise seed.
    Simulator {
        profile: Option<String>,
        seed: Option<u64>,
    },
    /// A brick, by the name its backend gave, with the firmware and protocol versions it
    /// said when opened (`None`: it did not say, or the log predates their recording).
    Brick {
        name: String,
        firmware: Option<FirmwareVersion>,
    },
}

/// The conditions of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Conditions {
    /// The datalog's file name.
    pub log: String,
    pub made: Made,
    /// The battery, in V: the simulator's set voltage, or the brick's measured one.
    pub battery_v: Option<f64>,
    /// The nominal control period, in ms.
    pub period_ms: f64,
    /// Paced by the wall clock (a brick always is) or in virtual time.
    pub realtime: bool,
    /// The loop's measured timing.
    pub timing: LoopRecord,
    /// When the run started, RFC 3339 UTC.
    pub date_utc: String,
    /// nxtscope's version that made the run.
    pub version: String,
    /// The run was stopped before its end.
    pub stopped_early: bool,
    /// A procedure of a TUI recording: its span of the log, s.
    pub span_s: Option<(f64, f64)>,
}

impl Conditions {
    /// The conditions of `run`, from its sidecar.
    pub fn of(run: &Run) -> Conditions {
        let s = &run.sidecar;
        let params = RunParams::from_json(&s.params);
        let analysis = Analysis::from_json(&s.results);
        let simulated = s.backend == "sim" || s.profile.is_some();
        Conditions {
            log: run.name(),
            made: if simulated {
                Made::Simulator {
                    profile: s.profile.clone(),
                    seed: s.seed,
                }
            } else {
                Made::Brick {
                    name: s.backend.clone(),
                    firmware: s.firmware.clone(),
                }
            },
            battery_v: params.battery_v,
            period_ms: s.period_ms,
            realtime: s.realtime,
            timing: analysis.loop_timing.unwrap_or_default(),
            date_utc: s.created_utc.clone(),
            version: s.nxtscope_version.clone(),
            stopped_early: analysis.stopped_early.unwrap_or(false),
            span_s: run.span_s,
        }
    }

    /// Whether the run was made on the simulator (its numbers agree with the papers'
    /// by construction: the simulator is the papers' model).
    pub fn simulated(&self) -> bool {
        matches!(self.made, Made::Simulator { .. })
    }

    /// The backend, as one phrase.
    pub fn backend_text(&self) -> String {
        match &self.made {
            Made::Simulator { profile, seed } => format!(
                "simulator (profile {}, seed {})",
                profile.as_deref().unwrap_or("—"),
                seed.map_or("—".to_string(), |s| s.to_string())
            ),
            Made::Brick {
                name,
                firmware: Some(v),
            } => format!(
                "brick {name}, firmware {}, protocol {}",
                v.firmware, v.protocol
            ),
            Made::Brick {
                name,
                firmware: None,
            } => format!("brick {name}, firmware unknown (the brick did not say)"),
        }
    }

    /// The log, and the part of it a TUI recording's procedure is.
    pub fn log_text(&self) -> String {
        match self.span_s {
            Some((a, b)) => format!("{} (TUI recording: {a:.2}–{b:.2} s of it)", self.log),
            None => self.log.clone(),
        }
    }

    /// The battery, as one phrase.
    pub fn battery_text(&self) -> String {
        let how = if self.simulated() {
            "simulated"
        } else {
            "measured on the brick"
        };
        match self.battery_v {
            Some(v) => format!("{v:.2} V ({how})"),
            None => "not recorded".to_string(),
        }
    }

    /// The period and its jitter, as one phrase.
    pub fn period_text(&self) -> String {
        let t = &self.timing;
        let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.2}"));
        format!(
            "{} ms ({}; measured median {} ms, |period error| p99 {} ms, max {} ms, {} overruns)",
            self.period_ms,
            if self.realtime {
                "wall clock"
            } else {
                "virtual clock"
            },
            f(t.period_ms_p50),
            f(t.period_err_ms_p99),
            f(t.period_err_ms_max),
            t.overruns.map_or("—".to_string(), |o| o.to_string())
        )
    }

    /// The conditions as (label, value) lines, in the order every writer prints them.
    pub fn lines(&self) -> Vec<(&'static str, String)> {
        let mut v = vec![
            ("log", self.log_text()),
            ("backend", self.backend_text()),
            ("battery", self.battery_text()),
            ("control period", self.period_text()),
            ("date", self.date_utc.clone()),
            ("nxtscope", self.version.clone()),
        ];
        if self.stopped_early {
            v.push((
                "note",
                "the run was stopped early: its numbers are of the part it ran".to_string(),
            ));
        }
        v
    }
}

impl fmt::Display for Conditions {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let parts: Vec<String> = self
            .lines()
            .iter()
            .map(|(k, v)| format!("{k}: {v}"))
            .collect();
        f.write_str(&parts.join("; "))
    }
}
