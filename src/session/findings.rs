//! What the procedures a TUI recording spans found, as the recording's sidecar keeps
//! them: one [`ProcedureRecord`] per procedure, with the experiment it is, the lab mode it
//! ran in, its span of the log, and its `params` and `results` under the keys a CLI run
//! of the same procedure leaves (the experiment's own results, and the analysis the
//! report reads, [`crate::report::record`]). The screen hands each finding over as a
//! typed [`Found`] while it records; the recorder turns them into records when it closes
//! the log.

use serde::Serialize;

use crate::control::ident::{PositionFit, PositionModel, SpeedFit, SpeedModel};
use crate::control::metrics::{DesignSpec, SpecCheck, StepMetrics};
use crate::control::pid::PidGains;
use crate::control::relay::RelayResult;
use crate::experiment::{
    CrossCoupledResults, ExperimentKind, Level, PositionResults, ProcedureRecord, RelayResults,
    SpeedDifference, SpeedRegResults, StepResults, UltimateGain, ZnSearchResults,
};
use crate::session::lab::LabMode;

/// A span of session time, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    pub from_s: f64,
    pub to_s: f64,
}

/// A set-point step of mode 2 (lab 2) or 4 (lab 4's validation).
#[derive(Debug, Clone, PartialEq)]
pub struct StepFound {
    pub mode: LabMode,
    /// When the step was made, session time, s.
    pub t0_s: f64,
    pub setpoint_deg: f64,
    pub gains: PidGains,
    pub metrics: StepMetrics,
    /// The spec it was checked against, and the settling band of the metrics.
    pub spec: DesignSpec,
    pub band: f64,
    pub battery_v: f64,
    /// Mode 4: the model's predicted step and the model (continuous, rad/V) at `ts_s`.
    pub predicted: Option<StepMetrics>,
    pub model: Option<(Vec<f64>, Vec<f64>)>,
    pub ts_s: f64,
    /// Mode 4: what the design held at the motor, as the screen said it.
    pub note: Option<String>,
}

/// One finding of the screen while it records.
#[derive(Debug, Clone, PartialEq)]
pub enum Found {
    Step(Box<StepFound>),
    Relay {
        span: Span,
        result: Box<RelayResult>,
    },
    ZnSearch {
        span: Span,
        ku_pct_per_deg: f64,
        tu_s: f64,
        levels: Vec<Level>,
    },
    Identify {
        span: Span,
        fit: Box<PositionFit>,
    },
    SpeedIdentify {
        span: Span,
        fit: Box<SpeedFit>,
    },
    CrossCoupled {
        span: Span,
        without: SpeedDifference,
        with: SpeedDifference,
    },
    /// Lab 1: the firmware's regulation, the wheel free and held (its span's end is
    /// that of the latest means: it lasts until the next finding or the log's end).
    SpeedReg {
        span: Span,
        results: SpeedRegResults,
    },
}

impl Found {
    /// A step made at `t0_s` supersedes the earlier finding of the same step.
    pub fn same_step(&self, other: &Found) -> bool {
        matches!((self, other), (Found::Step(a), Found::Step(b)) if a.t0_s == b.t0_s)
    }

    /// Lab 1's finding of the regulation that began at `from_s` supersedes its earlier one.
    pub fn same_regulation(&self, other: &Found) -> bool {
        matches!(
            (self, other),
            (Found::SpeedReg { span: a, .. }, Found::SpeedReg { span: b, .. }) if a.from_s == b.from_s
        )
    }

    /// When it started, session time, s.
    pub fn from_s(&self) -> f64 {
        match self {
            Found::Step(s) => s.t0_s,
            Found::Relay { span, .. }
            | Found::ZnSearch { span, .. }
            | Found::Identify { span, .. }
            | Found::SpeedIdentify { span, .. }
            | Found::CrossCoupled { span, .. }
            | Found::SpeedReg { span, .. } => span.from_s,
        }
    }

    /// When it ended, session time, s: a step, and lab 1's regulation, last until
    /// `next_s` (the next finding's start, or the log's end).
    fn to_s(&self, next_s: f64) -> f64 {
        match self {
            Found::Step(_) | Found::SpeedReg { .. } => next_s,
            Found::Relay { span, .. }
            | Found::ZnSearch { span, .. }
            | Found::Identify { span, .. }
            | Found::SpeedIdentify { span, .. }
            | Found::CrossCoupled { span, .. } => span.to_s,
        }
    }

    /// The experiment a CLI run of the same procedure is.
    pub fn kind(&self) -> ExperimentKind {
        match self {
            Found::Step(s) if s.mode == LabMode::Design => ExperimentKind::Validate,
            Found::Step(_) => ExperimentKind::Position,
            Found::Relay { .. } => ExperimentKind::Relay,
            Found::ZnSearch { .. } => ExperimentKind::ZnSearch,
            Found::Identify { .. } => ExperimentKind::Identify,
            Found::SpeedIdentify { .. } => ExperimentKind::SpeedIdentify,
            Found::CrossCoupled { .. } => ExperimentKind::CrossCoupled,
            Found::SpeedReg { .. } => ExperimentKind::SpeedReg,
        }
    }

    /// The lab mode it ran in.
    pub fn mode(&self) -> LabMode {
        match self {
            Found::Step(s) => s.mode,
            Found::Relay { .. } | Found::ZnSearch { .. } => LabMode::Position,
            Found::Identify { .. } | Found::SpeedIdentify { .. } => LabMode::Identify,
            Found::CrossCoupled { .. } => LabMode::CrossCoupled,
            Found::SpeedReg { .. } => LabMode::SpeedReg,
        }
    }
}

/// Lab 2's step: the position loop's results with the step's metrics and the spec.
#[derive(Serialize)]
struct PositionRecord {
    #[serde(flatten)]
    results: PositionResults,
    step: StepMetrics,
    #[serde(skip_serializing_if = "Option::is_none")]
    spec: Option<Vec<SpecCheck>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    spec_pass: Option<bool>,
}

/// Lab 4's step: measured against the model's prediction.
#[derive(Serialize)]
struct ValidateRecord {
    #[serde(flatten)]
    results: PositionResults,
    measured: StepMetrics,
    #[serde(skip_serializing_if = "Option::is_none")]
    predicted: Option<StepMetrics>,
    #[serde(skip_serializing_if = "Option::is_none")]
    spec: Option<Vec<SpecCheck>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    spec_pass: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    note: Option<String>,
}

/// Lab 3's fit.
#[derive(Serialize)]
struct IdentifyRecord {
    #[serde(flatten)]
    results: StepResults,
    model: PositionModel,
    initial_k_rad_per_s_per_v: f64,
}

/// Paper 001's speed model.
#[derive(Serialize)]
struct SpeedIdentifyRecord {
    model: SpeedModel,
    point_632: SpeedModel,
    note: &'static str,
}

fn to_json<T: Serialize>(v: &T) -> serde_json::Value {
    // Serialising these types to a JSON value cannot fail (no maps with non-string
    // keys); an empty object if it ever did.
    serde_json::to_value(v).unwrap_or_else(|_| serde_json::json!({}))
}

fn step_records(s: &StepFound) -> (serde_json::Value, serde_json::Value) {
    let results = PositionResults {
        setpoint_deg: s.setpoint_deg,
        final_deg: Some(s.setpoint_deg - s.metrics.steady_state_error_deg),
        final_error_deg: Some(s.metrics.steady_state_error_deg),
    };
    let limited = s.spec.max_overshoot_pct.is_some()
        || s.spec.max_settling_time_s.is_some()
        || s.spec.max_rise_time_s.is_some();
    let spec = limited.then(|| s.spec.check(&s.metrics));
    let spec_pass = limited.then(|| s.spec.passes(&s.metrics));
    let mut params = serde_json::json!({
        "setpoint_deg": s.setpoint_deg,
        "gains": s.gains,
        "derivative_on": "error",
        "band": s.band,
        "battery_v": s.battery_v,
    });
    let results = if s.mode == LabMode::Design {
        if let (Some((num, den)), Some(obj)) = (&s.model, params.as_object_mut()) {
            obj.insert(
                "model".into(),
                serde_json::json!({ "num": num, "den": den, "ts_s": s.ts_s }),
            );
        }
        to_json(&ValidateRecord {
            results,
            measured: s.metrics,
            predicted: s.predicted,
            spec,
            spec_pass,
            note: s.note.clone(),
        })
    } else {
        to_json(&PositionRecord {
            results,
            step: s.metrics,
            spec,
            spec_pass,
        })
    };
    (params, results)
}

impl Found {
    /// Its `params` and `results`, as a CLI run of the procedure has them.
    fn params_results(&self) -> (serde_json::Value, serde_json::Value) {
        use serde_json::json;
        match self {
            Found::Step(s) => step_records(s),
            Found::Relay { result, .. } => (
                json!({ "relay": { "relay_pct": result.relay_pct } }),
                to_json(&RelayResults::converged(result)),
            ),
            Found::ZnSearch {
                ku_pct_per_deg,
                tu_s,
                levels,
                ..
            } => (
                json!({}),
                to_json(&ZnSearchResults {
                    levels: levels.clone(),
                    found: Some(UltimateGain::new(*ku_pct_per_deg, *tu_s)),
                }),
            ),
            Found::Identify { fit, .. } => {
                let theta_rad = fit.theta_k0_rad();
                let record = IdentifyRecord {
                    results: StepResults {
                        theta_2s_deg: Some(theta_rad.to_degrees()),
                        theta_2s_rad: Some(theta_rad),
                        final_deg: None,
                        final_speed_dps: None,
                    },
                    model: fit.model,
                    initial_k_rad_per_s_per_v: fit.initial_k_rad_per_s_per_v,
                };
                (
                    json!({ "power_pct": fit.pwm_pct, "battery_v": fit.battery_v }),
                    to_json(&record),
                )
            }
            Found::SpeedIdentify { fit, .. } => (
                json!({}),
                to_json(&SpeedIdentifyRecord {
                    model: fit.least_squares,
                    point_632: fit.point_632,
                    note: crate::control::ident::PAPER_001_NOTE,
                }),
            ),
            Found::CrossCoupled { without, with, .. } => (
                json!({}),
                to_json(&CrossCoupledResults::of(Some(*without), Some(*with))),
            ),
            Found::SpeedReg { results, .. } => (json!({}), to_json(results)),
        }
    }
}

/// The records of a log's findings (each procedure's latest, in the order they started),
/// in the log's time: the log began at session time `t0_s` and ended at `end_s`; the
/// wheel was held in `holds_s` (session time). A finding from before the log starts
/// where the log does.
pub fn records(
    found: &[Found],
    t0_s: f64,
    end_s: f64,
    holds_s: &[(f64, f64)],
) -> Vec<ProcedureRecord> {
    let mut sorted: Vec<&Found> = found.iter().collect();
    sorted.sort_by(|a, b| a.from_s().total_cmp(&b.from_s()));
    let log_s = |t: f64| ((t.clamp(t0_s, end_s.max(t0_s)) - t0_s) * 1e9).round() / 1e9;
    sorted
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let next_s = sorted.get(i + 1).map_or(end_s, |n| n.from_s());
            let (from_s, to_s) = (f.from_s(), f.to_s(next_s));
            let (mut params, results) = f.params_results();
            if let (Found::SpeedReg { .. }, Some(obj)) = (f, params.as_object_mut()) {
                let held: Vec<[f64; 2]> = holds_s
                    .iter()
                    .filter(|(a, b)| *b > from_s && *a < to_s)
                    .map(|&(a, b)| [log_s(a) - log_s(from_s), log_s(b) - log_s(from_s)])
                    .collect();
                obj.insert("hold_s".into(), serde_json::json!(held));
            }
            ProcedureRecord {
                experiment: f.kind(),
                mode: f.mode() as u8,
                from_s: log_s(from_s),
                to_s: log_s(to_s),
                params,
                results,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::relay::RelayResult;

    fn step_at(t0_s: f64, overshoot_pct: f64) -> Found {
        Found::Step(Box::new(StepFound {
            mode: LabMode::Position,
            t0_s,
            setpoint_deg: 500.0,
            gains: PidGains {
                kp: 1.0,
                ki: 0.0,
                kd: 0.02,
            },
            metrics: StepMetrics {
                rise_time_s: Some(0.46),
                settling_time_s: Some(0.66),
                overshoot_pct,
                peak_deg: 500.0,
                peak_time_s: 0.9,
                steady_state_error_deg: 0.5,
            },
            spec: DesignSpec {
                max_overshoot_pct: Some(5.0),
                max_settling_time_s: None,
                max_rise_time_s: None,
            },
            band: 0.02,
            battery_v: 8.28,
            predicted: None,
            model: None,
            ts_s: 0.02,
            note: None,
        }))
    }

    #[test]
    fn records_are_in_the_logs_time_a_step_lasting_to_the_next_procedure() {
        let relay = Found::Relay {
            span: Span {
                from_s: 13.5,
                to_s: 14.4,
            },
            result: Box::new(RelayResult {
                ku_pct_per_deg: 5.093,
                tu_s: 0.2,
                amplitude_deg: 10.0,
                relay_pct: 40.0,
                peaks: Vec::new(),
                peaks_used: 4,
            }),
        };
        // The log began at session time 10 s and ended at 20 s; the relay came second
        // though handed over first.
        let recs = records(&[relay, step_at(10.5, 1.0)], 10.0, 20.0, &[]);
        assert_eq!(recs.len(), 2);
        let (step, relay) = (&recs[0], &recs[1]);
        assert_eq!(step.experiment, ExperimentKind::Position);
        assert_eq!((step.mode, step.from_s, step.to_s), (2, 0.5, 3.5));
        assert_eq!(step.results["step"]["overshoot_pct"], 1.0);
        assert_eq!(step.results["spec_pass"], true);
        assert_eq!(step.results["final_deg"], 499.5);
        assert_eq!(step.params["gains"]["kd"], 0.02);
        assert_eq!(relay.experiment, ExperimentKind::Relay);
        assert_eq!((relay.from_s, relay.to_s), (3.5, 4.4));
        assert_eq!(relay.results["ku_pct_per_deg"], 5.093);
        assert_eq!(relay.results["relay_pct"], 40.0);
        // A step of 30 % overshoot fails the 5 % spec: it says so.
        let recs = records(&[step_at(12.0, 30.0)], 10.0, 20.0, &[]);
        assert_eq!(recs[0].results["spec_pass"], false);
        assert_eq!((recs[0].from_s, recs[0].to_s), (2.0, 10.0));
    }

    #[test]
    fn lab_1s_holds_are_given_from_the_regulations_start() {
        let reg = Found::SpeedReg {
            span: Span {
                from_s: 11.0,
                to_s: 15.0,
            },
            results: SpeedRegResults {
                setpoint_dps: 247.5,
                free_mean_speed_dps: Some(247.0),
                free_mean_pwm_pct: Some(40.0),
                free_max_pwm_pct: Some(42.0),
                held_mean_speed_dps: Some(240.0),
                held_max_pwm_pct: Some(70.0),
            },
        };
        // Held 14–15.5 s of session time; one hold before the regulation is not its.
        let recs = records(&[reg], 10.0, 18.0, &[(10.2, 10.8), (14.0, 15.5)]);
        assert_eq!(recs[0].experiment, ExperimentKind::SpeedReg);
        assert_eq!((recs[0].mode, recs[0].from_s, recs[0].to_s), (1, 1.0, 8.0));
        assert_eq!(recs[0].params["hold_s"], serde_json::json!([[3.0, 4.5]]));
        assert_eq!(recs[0].results["held_max_pwm_pct"], 70.0);
    }
}
