//! What the CLI's analysis leaves in a sidecar's `results` beside the experiment's own
//! results (the loop's timing, the step metrics, the spec check, the fitted models),
//! read back as types. Every field is read on its own ([`lenient`]): a sidecar of an
//! older or failed run gives what it has, and the report shows "—" for the rest.

use serde::Deserialize;

use crate::experiment::lenient;

/// The loop's timing (`results.loop`), in ms.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct LoopRecord {
    #[serde(default, deserialize_with = "lenient")]
    pub period_ms_p50: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub period_err_ms_p99: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub period_err_ms_max: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub overruns: Option<u64>,
}

/// Step metrics as the CLI records them (python-control `step_info` definitions).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct StepRecord {
    #[serde(default, deserialize_with = "lenient")]
    pub rise_time_s: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub overshoot_pct: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub settling_time_s: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub steady_state_error_deg: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub peak_deg: Option<f64>,
}

/// One line of a spec check.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SpecLine {
    #[serde(default, deserialize_with = "lenient")]
    pub item: Option<String>,
    #[serde(default, deserialize_with = "lenient")]
    pub limit: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub value: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub pass: Option<bool>,
    #[serde(default, deserialize_with = "lenient")]
    pub unit: Option<String>,
}

/// Lab 3's fitted position model (`results.model` of an identify run).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct PositionModelRecord {
    #[serde(default, deserialize_with = "lenient")]
    pub k_rad_per_s_per_v: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub k_dps_per_pct: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub wn_rad_per_s: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub zeta: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub rmse_deg: Option<f64>,
}

/// Paper 001's fitted speed model (`results.model` or `results.point_632`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct SpeedModelRecord {
    #[serde(default, deserialize_with = "lenient")]
    pub steady_rpm: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub k_rpm_per_pct: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub tau_s: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub rmse_rpm: Option<f64>,
}

/// Everything of `results` the report reads besides the experiment's own results.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
pub struct Analysis {
    #[serde(default, rename = "loop", deserialize_with = "lenient")]
    pub loop_timing: Option<LoopRecord>,
    /// Lab 2's step.
    #[serde(default, deserialize_with = "lenient")]
    pub step: Option<StepRecord>,
    /// Lab 4: the motor's step and the model's prediction (with the actuator's limit).
    #[serde(default, deserialize_with = "lenient")]
    pub measured: Option<StepRecord>,
    #[serde(default, deserialize_with = "lenient")]
    pub predicted: Option<StepRecord>,
    #[serde(default, deserialize_with = "lenient")]
    pub spec: Option<Vec<SpecLine>>,
    #[serde(default, deserialize_with = "lenient")]
    pub spec_pass: Option<bool>,
    /// Lab 3: the first estimate K = θ/(t·V), rad/s/V.
    #[serde(default, deserialize_with = "lenient")]
    pub initial_k_rad_per_s_per_v: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub theta_2s_rad: Option<f64>,
    /// The fitted model: lab 3's position model or paper 001's speed model, by kind.
    #[serde(default, deserialize_with = "lenient")]
    pub model: Option<serde_json::Value>,
    #[serde(default, deserialize_with = "lenient")]
    pub point_632: Option<SpeedModelRecord>,
    #[serde(default, deserialize_with = "lenient")]
    pub note: Option<String>,
    #[serde(default, deserialize_with = "lenient")]
    pub stopped_early: Option<bool>,
}

impl Analysis {
    /// The analysis in a sidecar's `results` (nothing from anything but an object).
    pub fn from_json(results: &serde_json::Value) -> Analysis {
        serde_json::from_value(results.clone()).unwrap_or_default()
    }

    /// The fitted position model (lab 3).
    pub fn position_model(&self) -> Option<PositionModelRecord> {
        self.model
            .as_ref()
            .and_then(|m| serde_json::from_value(m.clone()).ok())
    }

    /// The fitted speed model (paper 001).
    pub fn speed_model(&self) -> Option<SpeedModelRecord> {
        self.model
            .as_ref()
            .and_then(|m| serde_json::from_value(m.clone()).ok())
    }
}
