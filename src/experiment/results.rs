//! What each procedure found ([`Experiment::results`](super::Experiment::results)), as
//! types: serialised into the run's JSON and sidecar (the keys of the README's "JSON
//! keys"), read back from a sidecar by its experiment's kind, and shown in the CLI's
//! readable summary by `Display` (two-space indented lines, each ending in a newline).

use std::fmt;

use serde::{Deserialize, Serialize};

use super::{ExperimentKind, Level, SpeedDifference};
use crate::control::tuning::TuningRow;

/// `v` to `prec` decimals, or "-" when there is none.
pub(crate) fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.prec$}"))
}

/// Paper 000 §IV's open-loop step (also lab 3's identification steps).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepResults {
    /// θ(2 s), once the run has reached 2 s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_2s_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_2s_rad: Option<f64>,
    /// The last tick's angle and speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_speed_dps: Option<f64>,
}

impl fmt::Display for StepResults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "  angle at 2 s: {} deg = {} rad",
            fmt_opt(self.theta_2s_deg, 0),
            fmt_opt(self.theta_2s_rad, 2)
        )?;
        writeln!(
            f,
            "  final angle {} deg, speed {} deg/s",
            fmt_opt(self.final_deg, 0),
            fmt_opt(self.final_speed_dps, 0)
        )
    }
}

/// Lab 1: the firmware's speed regulation, the wheel free and held (from 1 s on).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedRegResults {
    pub setpoint_dps: f64,
    pub free_mean_speed_dps: Option<f64>,
    pub free_mean_pwm_pct: Option<f64>,
    pub free_max_pwm_pct: Option<f64>,
    pub held_mean_speed_dps: Option<f64>,
    pub held_max_pwm_pct: Option<f64>,
}

impl fmt::Display for SpeedRegResults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "  set-point {} deg/s",
            fmt_opt(Some(self.setpoint_dps), 1)
        )?;
        writeln!(
            f,
            "  wheel free: mean speed {} deg/s at mean PWM {} %",
            fmt_opt(self.free_mean_speed_dps, 1),
            fmt_opt(self.free_mean_pwm_pct, 1)
        )?;
        writeln!(
            f,
            "  wheel held: mean speed {} deg/s, PWM up to {} %",
            fmt_opt(self.held_mean_speed_dps, 1),
            fmt_opt(self.held_max_pwm_pct, 1)
        )
    }
}

/// Lab 2's position loop (and lab 4's validation of it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionResults {
    pub setpoint_deg: f64,
    pub final_deg: Option<f64>,
    pub final_error_deg: Option<f64>,
}

impl fmt::Display for PositionResults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "  final angle {} deg (set-point {} deg)",
            fmt_opt(self.final_deg, 0),
            fmt_opt(Some(self.setpoint_deg), 0)
        )
    }
}

/// Ku and Tu with the table of tuning rules (the relay test and the oscillation search).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UltimateGain {
    pub ku_pct_per_deg: f64,
    pub tu_s: f64,
    /// `None` where Ku and Tu give no table (an infinite gain).
    pub rules: Option<Vec<TuningRow>>,
}

impl UltimateGain {
    /// The gain and the period with their rules.
    pub fn new(ku_pct_per_deg: f64, tu_s: f64) -> UltimateGain {
        UltimateGain {
            ku_pct_per_deg,
            tu_s,
            rules: crate::control::tuning::rules(ku_pct_per_deg, tu_s).ok(),
        }
    }
}

/// The Ku, Tu line of a summary, with the relay's amplitude if there is one.
fn write_ku_tu(
    f: &mut fmt::Formatter<'_>,
    ku: Option<f64>,
    tu: Option<f64>,
    amplitude_deg: Option<f64>,
) -> fmt::Result {
    writeln!(
        f,
        "  Ku = {} %/deg, Tu = {} s{}",
        fmt_opt(ku, 3),
        fmt_opt(tu, 4),
        amplitude_deg.map_or(String::new(), |a| format!(", a = {a:.2} deg"))
    )
}

/// The table of rules of a summary.
fn write_rules(f: &mut fmt::Formatter<'_>, rules: &[TuningRow]) -> fmt::Result {
    writeln!(f, "  {:<18} {:>8} {:>9} {:>8}", "rule", "Kp", "Ki", "Kd")?;
    for r in rules {
        writeln!(
            f,
            "  {:<18} {:>8} {:>9} {:>8}",
            r.rule,
            fmt_opt(Some(r.kp), 3),
            fmt_opt(Some(r.ki), 3),
            fmt_opt(Some(r.kd), 4)
        )?;
    }
    Ok(())
}

/// Lab 2's relay test: Ku, Tu and the rules once converged, else the peaks so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RelayResults {
    Converged {
        #[serde(flatten)]
        ultimate: UltimateGain,
        amplitude_deg: f64,
        relay_pct: f64,
        peaks: usize,
        peaks_used: usize,
    },
    Running {
        peaks: usize,
    },
}

impl RelayResults {
    /// The converged test's results, from the relay tuner's result.
    pub fn converged(res: &crate::control::relay::RelayResult) -> RelayResults {
        RelayResults::Converged {
            ultimate: UltimateGain::new(res.ku_pct_per_deg, res.tu_s),
            amplitude_deg: res.amplitude_deg,
            relay_pct: res.relay_pct,
            peaks: res.peaks.len(),
            peaks_used: res.peaks_used,
        }
    }
}

impl fmt::Display for RelayResults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RelayResults::Converged {
                ultimate,
                amplitude_deg,
                ..
            } => {
                write_ku_tu(
                    f,
                    Some(ultimate.ku_pct_per_deg),
                    Some(ultimate.tu_s),
                    Some(*amplitude_deg),
                )?;
                match &ultimate.rules {
                    Some(rules) => write_rules(f, rules),
                    None => Ok(()),
                }
            }
            RelayResults::Running { .. } => write_ku_tu(f, None, None, None),
        }
    }
}

/// Lab 2's oscillation search: the levels tried, and Ku, Tu and the rules once found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZnSearchResults {
    pub levels: Vec<Level>,
    #[serde(flatten)]
    pub found: Option<UltimateGain>,
}

impl fmt::Display for ZnSearchResults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let found = self.found.as_ref();
        write_ku_tu(
            f,
            found.map(|u| u.ku_pct_per_deg),
            found.map(|u| u.tu_s),
            None,
        )?;
        for l in &self.levels {
            writeln!(
                f,
                "    Kp {:>7}  ratio {:>6}  {}",
                fmt_opt(Some(l.kp), 3),
                fmt_opt(l.ratio, 3),
                l.verdict
            )?;
        }
        match found.and_then(|u| u.rules.as_deref()) {
            Some(rules) => write_rules(f, rules),
            None => Ok(()),
        }
    }
}

/// Paper 001: the speed difference E without and with cross-coupling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CrossCoupledResults {
    pub without: Option<SpeedDifference>,
    pub with: Option<SpeedDifference>,
    /// RMS of E with over without.
    pub rms_ratio: Option<f64>,
}

impl CrossCoupledResults {
    /// The two runs' speed differences, and the ratio of their RMS (with / without).
    pub fn of(without: Option<SpeedDifference>, with: Option<SpeedDifference>) -> Self {
        let rms_ratio = match (without, with) {
            (Some(a), Some(b)) if a.e_rms_dps > 0.0 => Some(b.e_rms_dps / a.e_rms_dps),
            _ => None,
        };
        CrossCoupledResults {
            without,
            with,
            rms_ratio,
        }
    }
}

impl fmt::Display for CrossCoupledResults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (key, m) in [("without", self.without), ("with", self.with)] {
            writeln!(
                f,
                "  {key:<7} coupling: E rms {} deg/s, max {} deg/s, final count difference {} deg",
                fmt_opt(m.map(|m| m.e_rms_dps), 2),
                fmt_opt(m.map(|m| m.e_max_dps), 1),
                fmt_opt(m.map(|m| m.final_diff_deg), 0)
            )?;
        }
        Ok(())
    }
}

/// What an experiment found, by procedure. Serialised as the procedure's own object
/// (no tag: the kind is the sidecar's `experiment`); [`ExperimentResults::None`] as `{}`.
#[derive(Debug, Clone, PartialEq)]
pub enum ExperimentResults {
    /// Nothing (the TUI's session: its procedures report by events).
    None,
    Step(StepResults),
    SpeedReg(SpeedRegResults),
    Position(PositionResults),
    Relay(RelayResults),
    ZnSearch(ZnSearchResults),
    CrossCoupled(CrossCoupledResults),
}

impl ExperimentResults {
    /// Ku and Tu, if the procedure found them.
    pub fn ultimate_gain(&self) -> Option<&UltimateGain> {
        match self {
            ExperimentResults::Relay(RelayResults::Converged { ultimate, .. }) => Some(ultimate),
            ExperimentResults::ZnSearch(z) => z.found.as_ref(),
            _ => None,
        }
    }

    /// The results of a `kind` run as its sidecar (or JSON summary) holds them: the
    /// serde boundary of a sidecar's `results`.
    pub fn from_json(
        kind: ExperimentKind,
        v: &serde_json::Value,
    ) -> Result<ExperimentResults, serde_json::Error> {
        use ExperimentKind as K;
        let v = v.clone();
        Ok(match kind {
            K::Step | K::Identify | K::SpeedIdentify => {
                ExperimentResults::Step(serde_json::from_value(v)?)
            }
            K::SpeedReg => ExperimentResults::SpeedReg(serde_json::from_value(v)?),
            K::Position | K::Validate => ExperimentResults::Position(serde_json::from_value(v)?),
            K::Relay => ExperimentResults::Relay(serde_json::from_value(v)?),
            K::ZnSearch => ExperimentResults::ZnSearch(serde_json::from_value(v)?),
            K::CrossCoupled => ExperimentResults::CrossCoupled(serde_json::from_value(v)?),
            K::Tui => ExperimentResults::None,
        })
    }
}

impl Serialize for ExperimentResults {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            ExperimentResults::None => serde::Serialize::serialize(&serde_json::Map::new(), s),
            ExperimentResults::Step(r) => r.serialize(s),
            ExperimentResults::SpeedReg(r) => r.serialize(s),
            ExperimentResults::Position(r) => r.serialize(s),
            ExperimentResults::Relay(r) => r.serialize(s),
            ExperimentResults::ZnSearch(r) => r.serialize(s),
            ExperimentResults::CrossCoupled(r) => r.serialize(s),
        }
    }
}

impl fmt::Display for ExperimentResults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExperimentResults::None => Ok(()),
            ExperimentResults::Step(r) => r.fmt(f),
            ExperimentResults::SpeedReg(r) => r.fmt(f),
            ExperimentResults::Position(r) => r.fmt(f),
            ExperimentResults::Relay(r) => r.fmt(f),
            ExperimentResults::ZnSearch(r) => r.fmt(f),
            ExperimentResults::CrossCoupled(r) => r.fmt(f),
        }
    }
}

/// Deserialise a field on its own: a value of the wrong shape reads as absent, and the
/// rest of the record still reads (a sidecar of an older or failed run).
pub(crate) fn lenient<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::de::DeserializeOwned,
{
    let v = serde_json::Value::deserialize(d)?;
    Ok(serde_json::from_value(v).ok())
}

/// One procedure of a TUI recording, in its sidecar's `results.procedures`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcedureRecord {
    pub experiment: ExperimentKind,
    /// The lab mode (1–5) it ran in.
    pub mode: u8,
    /// Its span of the log, in the log's time (`t_s`), s.
    pub from_s: f64,
    pub to_s: f64,
    /// What a CLI run of it has in its sidecar's `params` and `results`.
    pub params: serde_json::Value,
    pub results: serde_json::Value,
}

/// A plant model as a sidecar records it: continuous (num, den) in rad/V.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ModelParams {
    pub num: Vec<f64>,
    pub den: Vec<f64>,
}

/// What readers of a sidecar use of its `params` (the experiment's
/// [`params`](super::Experiment::params) and what the run added): each field read on its
/// own, absent where the run has none or the log predates it.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
pub struct RunParams {
    #[serde(default, deserialize_with = "lenient")]
    pub gains: Option<crate::control::pid::PidGains>,
    #[serde(default, deserialize_with = "lenient")]
    pub derivative_filter_s: Option<f64>,
    /// What the PID's derivative acts on: `"error"` or `"measurement"`.
    #[serde(default, deserialize_with = "lenient")]
    pub derivative_on: Option<String>,
    /// The set-point weight b of the P term (absent before it existed: 1).
    #[serde(default, deserialize_with = "lenient")]
    pub setpoint_weight: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub battery_v: Option<f64>,
    /// The settling band the step metrics used.
    #[serde(default, deserialize_with = "lenient")]
    pub band: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub setpoint_deg: Option<f64>,
    #[serde(default, deserialize_with = "lenient")]
    pub power_pct: Option<f64>,
    /// Validation: the model the prediction came from.
    #[serde(default, deserialize_with = "lenient")]
    pub model: Option<ModelParams>,
    /// The cross-coupled comparison's settings.
    #[serde(default, deserialize_with = "lenient")]
    pub config: Option<super::CrossCoupledConfig>,
    /// The relay test's settings.
    #[serde(default, deserialize_with = "lenient")]
    pub relay: Option<crate::control::relay::RelayConfig>,
    /// The oscillation search's settings.
    #[serde(default, deserialize_with = "lenient")]
    pub search: Option<super::ZnSearchConfig>,
}

impl RunParams {
    /// The parameters of a sidecar's `params` (none from anything but an object).
    pub fn from_json(v: &serde_json::Value) -> RunParams {
        serde_json::from_value(v.clone()).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn diff(e_rms_dps: f64) -> SpeedDifference {
        SpeedDifference {
            e_rms_dps,
            e_max_dps: 2.0 * e_rms_dps,
            final_diff_deg: 0.0,
        }
    }

    /// The RMS ratio is with / without, and none without both runs or when the run
    /// without the coupling had no speed difference at all (no ratio to 0).
    #[test]
    fn the_rms_ratio_is_with_over_without() {
        let r = CrossCoupledResults::of(Some(diff(8.0)), Some(diff(2.0)));
        assert_eq!(r.rms_ratio, Some(0.25));
        assert_eq!(
            CrossCoupledResults::of(Some(diff(0.0)), Some(diff(2.0))).rms_ratio,
            None
        );
        assert_eq!(
            CrossCoupledResults::of(None, Some(diff(2.0))).rms_ratio,
            None
        );
        assert_eq!(
            CrossCoupledResults::of(Some(diff(8.0)), None).rms_ratio,
            None
        );
    }
}
