//! Step-response metrics with python-control's `step_info` definitions (control/timeresp.py,
//! v0.10), so that a number shown here can be checked against `ct.step_info` on the same
//! arrays: rise time between the first crossings of 10 % and 90 % of the final value,
//! settling time as the first sample after which the response stays within a band (2 % by
//! default, 5 % on request) of the final value, overshoot and undershoot in percent of the
//! final value, and the peak of |y| with the time it is first reached. The core,
//! [`step_info`], takes a response already shifted so that `t = 0` at the step and
//! `y = 0` before it; [`step_metrics`] does that shift for a measured position step in
//! degrees (either direction), and [`DesignSpec`] checks the result against design limits
//! with signed margins. [`definitions`] gives one line per metric for the help screen.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// What was wrong with the data or the options given to a metric routine.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MetricsError {
    /// The time and response arrays differ in length.
    #[error(
        "the time array has {t} samples but the response has {y}: they must be the same length"
    )]
    LengthMismatch {
        /// Length of the time array.
        t: usize,
        /// Length of the response array.
        y: usize,
    },
    /// Fewer than two samples.
    #[error("a step response needs at least 2 samples, got {0}")]
    TooFewSamples(usize),
    /// A sample is NaN or infinite.
    #[error("{what}[{index}] is {value}, not a finite number")]
    NonFiniteSample {
        /// Which array ("t" or "y").
        what: &'static str,
        /// Index of the bad sample.
        index: usize,
        /// The bad value.
        value: f64,
    },
    /// Time does not increase strictly.
    #[error(
        "time must increase strictly, but t[{prev_index}] = {prev} s and t[{index}] = {next} s"
    )]
    TimeNotIncreasing {
        /// Index of the earlier sample.
        prev_index: usize,
        /// Index of the later sample.
        index: usize,
        /// Time of the earlier sample, s.
        prev: f64,
        /// Time of the later sample, s.
        next: f64,
    },
    /// The final value is zero, so no percentage of it can be measured.
    #[error(
        "the response never moves: its final value is {0}, so rise, settling and overshoot \
         (fractions of the final value) are undefined"
    )]
    NeverMoves(f64),
    /// A given final value is NaN or infinite.
    #[error("the given final value {0} is not a finite number")]
    NonFiniteFinalValue(f64),
    /// A scalar argument (set-point, step time, initial angle) is NaN or infinite.
    #[error("the {what} is {value}, not a finite number")]
    NonFiniteArgument {
        /// Which argument.
        what: &'static str,
        /// The bad value.
        value: f64,
    },
    /// The settling band is not a fraction in (0, 1).
    #[error(
        "the settling band must be a fraction of the final value in (0, 1), e.g. 0.02 for 2 % \
         or 0.05 for 5 %, got {0}"
    )]
    BadSettlingBand(f64),
    /// The rise-time limits are not `0 ≤ low < high ≤ 1`.
    #[error(
        "the rise-time limits must be fractions of the final value with 0 ≤ low < high ≤ 1, \
         e.g. (0.1, 0.9), got ({0}, {1})"
    )]
    BadRiseLimits(f64, f64),
    /// The response never reaches the upper rise-time limit.
    #[error(
        "the response never reaches the upper rise-time limit, {pct} % of the final value \
         {final_value}, so the rise time is undefined"
    )]
    NeverReachesUpperRiseLimit {
        /// The upper limit in percent.
        pct: f64,
        /// The final value used.
        final_value: f64,
    },
    /// Fewer than two samples at or after the step time.
    #[error(
        "only {n} samples at or after the step time t0 = {t0_s} s; a step response needs at least 2"
    )]
    TooFewSamplesAfterStep {
        /// Number of samples with `t ≥ t0`.
        n: usize,
        /// The step time, s.
        t0_s: f64,
    },
    /// A design-spec limit is out of range.
    #[error("the {item} limit must be a finite number {rule} {unit}, got {value}")]
    BadSpecLimit {
        /// "overshoot", "settling" or "rise".
        item: &'static str,
        /// "> 0" or "≥ 0".
        rule: &'static str,
        /// "%" or "s".
        unit: &'static str,
        /// The bad value.
        value: f64,
    },
}

/// Step-response characteristics, python-control `step_info` semantics (see [`step_info`]).
/// Times are in seconds from the step; values in the units of the response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepInfo {
    /// `RiseTime`: time of the first upper-limit crossing minus that of the first
    /// lower-limit crossing (10 %–90 % by default).
    pub rise_time_s: f64,
    /// `SettlingTime`: time of the first sample after which the response stays within the
    /// band; `None` if the last sample is still outside it (not settled).
    pub settling_time_s: Option<f64>,
    /// `Overshoot`, % of |final value|; 0 if the response never passes the final value.
    pub overshoot_pct: f64,
    /// `Undershoot`, % of |final value|: how far the response goes the wrong way first;
    /// 0 if it never does.
    pub undershoot_pct: f64,
    /// `Peak`: the largest |y|.
    pub peak: f64,
    /// `PeakTime`: the first time |y| reaches [`peak`](StepInfo::peak).
    pub peak_time_s: f64,
    /// `SteadyStateValue`: the final value used (given, or the last sample).
    pub final_value: f64,
    /// Set-point minus final value (not part of python-control's dict).
    pub steady_state_error: f64,
    /// `SettlingMin`: min of y from the upper rise crossing on, and of the final value.
    pub settling_min: f64,
    /// `SettlingMax`: max of y from the upper rise crossing on, and of the final value.
    pub settling_max: f64,
}

/// Options of [`step_info`]. The default is python-control's: final value from the data,
/// 2 % settling band, rise limits (0.1, 0.9), and a unit set-point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfoOptions {
    /// The final (steady-state) value; `None` takes the last sample (python-control's
    /// `final_output` / `yfinal`). For a model, pass its DC gain.
    pub final_value: Option<f64>,
    /// The set-point, for the steady-state error only; 1 for a model's unit step.
    pub setpoint: f64,
    /// Settling band as a fraction of |final value| (`SettlingTimeThreshold`), default
    /// 0.02; must be in (0, 1).
    pub settling_band: f64,
    /// Rise-time limits as fractions of the final value (`RiseTimeLimits`), default
    /// (0.1, 0.9); must satisfy `0 ≤ low < high ≤ 1`.
    pub rise_limits: (f64, f64),
}

impl Default for StepInfoOptions {
    fn default() -> Self {
        StepInfoOptions {
            final_value: None,
            setpoint: 1.0,
            settling_band: 0.02,
            rise_limits: (0.1, 0.9),
        }
    }
}

/// [`StepInfo`] plus the sample indices the data wrapper needs.
struct Detailed {
    info: StepInfo,
    /// Index of the peak of |y|.
    peak_index: usize,
}

/// Step-response characteristics of a sampled response, following python-control's
/// `step_info` (control/timeresp.py, v0.10) exactly, with the response already shifted so
/// that `t_s[0]` is measured from the step (times are "from the step") and `y` from the
/// pre-step value. With `yf` the final value (given, else the last sample) and
/// `s = sgn(yf)`:
///
/// - rise time = `T[i_hi] − T[i_lo]`, where `i_lo`/`i_hi` are the first indices with
///   `s·(y − low·yf) ≥ 0` / `s·(y − high·yf) ≥ 0` (limits default (0.1, 0.9));
/// - settling time = `T[k + 1]` with `k` the last index where `|y/yf − 1| ≥ band`, i.e.
///   the first sample after which `y` stays within `band·|yf|`; `T[0]` if it is never
///   outside; `None` if the last sample is outside (not settled);
/// - overshoot = `|100·(|max(s·y)| − |yf|)/yf|` if `|max(s·y)| > |yf|`, else 0;
/// - undershoot = `−100·y_u/yf` with `y_u = y[argmin(s·y)]`, if `s·y_u < 0`, else 0;
/// - peak = `max |y|`, peak time = the time of its first occurrence;
/// - settling min/max = min/max of `y[i_hi..]` together with `yf`;
/// - steady-state error = `setpoint − yf` (an addition to python-control's dict).
///
/// Deviations from python-control, all where it would return NaN, raise an `IndexError`
/// or silently change meaning: a final value of 0 is an error here (python-control treats
/// `yfinal=0` as "not given" and then divides by zero), as are never reaching the upper
/// rise limit, non-finite samples, unequal lengths, fewer than two samples, time that does
/// not increase strictly, and out-of-range band or limits.
pub fn step_info(t_s: &[f64], y: &[f64], opts: &StepInfoOptions) -> Result<StepInfo, MetricsError> {
    step_info_detailed(t_s, y, opts).map(|d| d.info)
}

fn check_finite(what: &'static str, value: f64) -> Result<(), MetricsError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(MetricsError::NonFiniteArgument { what, value })
    }
}

/// The samples [`step_info`] can measure: as many times as values, at least two, all
/// finite, time strictly increasing.
fn check_samples(t_s: &[f64], y: &[f64]) -> Result<(), MetricsError> {
    if t_s.len() != y.len() {
        return Err(MetricsError::LengthMismatch {
            t: t_s.len(),
            y: y.len(),
        });
    }
    if t_s.len() < 2 {
        return Err(MetricsError::TooFewSamples(t_s.len()));
    }
    for (what, arr) in [("t", t_s), ("y", y)] {
        if let Some((index, &value)) = arr.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(MetricsError::NonFiniteSample { what, index, value });
        }
    }
    if let Some(i) = (1..t_s.len()).find(|&i| t_s[i] <= t_s[i - 1]) {
        return Err(MetricsError::TimeNotIncreasing {
            prev_index: i - 1,
            index: i,
            prev: t_s[i - 1],
            next: t_s[i],
        });
    }
    Ok(())
}

/// A settling band: a fraction of the step in (0, 1), e.g. 0.02 for 2 %.
pub fn check_band(band: f64) -> Result<(), MetricsError> {
    if band.is_finite() && band > 0.0 && band < 1.0 {
        Ok(())
    } else {
        Err(MetricsError::BadSettlingBand(band))
    }
}

/// The options checked (a finite set-point, a band in (0, 1), rise limits
/// `0 <= lo < hi <= 1`), and the final value they give for `y`: the one given (finite),
/// else the last sample; never 0.
fn checked_final_value(y: &[f64], opts: &StepInfoOptions) -> Result<f64, MetricsError> {
    check_finite("set-point", opts.setpoint)?;
    check_band(opts.settling_band)?;
    let (lo, hi) = opts.rise_limits;
    if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.0) {
        return Err(MetricsError::BadRiseLimits(lo, hi));
    }
    let yf = match opts.final_value {
        Some(v) if !v.is_finite() => return Err(MetricsError::NonFiniteFinalValue(v)),
        Some(v) => v,
        None => y[y.len() - 1],
    };
    if yf == 0.0 {
        return Err(MetricsError::NeverMoves(yf));
    }
    Ok(yf)
}

fn step_info_detailed(
    t_s: &[f64],
    y: &[f64],
    opts: &StepInfoOptions,
) -> Result<Detailed, MetricsError> {
    check_samples(t_s, y)?;
    let yf = checked_final_value(y, opts)?;
    let (band, (lo, hi)) = (opts.settling_band, opts.rise_limits);
    let s = yf.signum();

    // Rise time. With lo < hi, reaching the upper limit implies having reached the lower.
    let first_reaching = |frac: f64| y.iter().position(|&v| s * (v - frac * yf) >= 0.0);
    let i_hi = first_reaching(hi).ok_or(MetricsError::NeverReachesUpperRiseLimit {
        pct: (100.0 * hi * 1e6).round() / 1e6,
        final_value: yf,
    })?;
    let i_lo = first_reaching(lo).unwrap_or(i_hi);
    let rise_time_s = t_s[i_hi] - t_s[i_lo];

    // Settling time.
    let settled = match y.iter().rposition(|&v| (v / yf - 1.0).abs() >= band) {
        None => 0,
        Some(k) => k + 1,
    };
    let settling_time_s = t_s.get(settled).copied();

    let tail = &y[i_hi..];
    let settling_min = tail.iter().copied().fold(yf, f64::min);
    let settling_max = tail.iter().copied().fold(yf, f64::max);

    // Overshoot (python-control: dy = |max(s·y)| − |yf|).
    let y_os = y.iter().map(|&v| s * v).fold(f64::NEG_INFINITY, f64::max);
    let dy_os = y_os.abs() - yf.abs();
    let overshoot_pct = if dy_os > 0.0 {
        (100.0 * dy_os / yf).abs()
    } else {
        0.0
    };

    // Undershoot: the first minimum of s·y, if it has the opposite sign to yf.
    let mut i_us = 0;
    for (i, &v) in y.iter().enumerate() {
        if s * v < s * y[i_us] {
            i_us = i;
        }
    }
    let y_us = y[i_us];
    let undershoot_pct = if s * y_us < 0.0 {
        -100.0 * y_us / yf
    } else {
        0.0
    };

    // Peak of |y|, first occurrence.
    let mut peak_index = 0;
    for (i, &v) in y.iter().enumerate() {
        if v.abs() > y[peak_index].abs() {
            peak_index = i;
        }
    }

    Ok(Detailed {
        info: StepInfo {
            rise_time_s,
            settling_time_s,
            overshoot_pct,
            undershoot_pct,
            peak: y[peak_index].abs(),
            peak_time_s: t_s[peak_index],
            final_value: yf,
            steady_state_error: opts.setpoint - yf,
            settling_min,
            settling_max,
        },
        peak_index,
    })
}

/// Metrics of a measured position step, in degrees and seconds from the step. Serialised
/// as the CLI's "step" object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepMetrics {
    /// 10 %–90 % rise time, s (python-control definition, see [`step_info`]); `None` if
    /// the angle never reached 90 % of the step.
    pub rise_time_s: Option<f64>,
    /// Settling time from the step, s; `None` if not settled within the band by the end.
    pub settling_time_s: Option<f64>,
    /// Overshoot in % of the step actually made (last angle − initial angle).
    pub overshoot_pct: f64,
    /// The absolute angle at the peak of |angle − initial angle|, deg.
    pub peak_deg: f64,
    /// Time of that peak from the step, s.
    pub peak_time_s: f64,
    /// Set-point minus last angle, deg.
    pub steady_state_error_deg: f64,
}

/// Step metrics of a measured position step: the loop's set-point steps at `t0_s` from
/// the initial angle `y0_deg` to `setpoint_deg`. Uses the samples with `t ≥ t0_s`, shifts
/// them to `t − t0_s` and `angle − y0_deg` and applies [`step_info`] (python-control
/// definitions) with the final value = the last sample, the given settling band and rise
/// limits (0.1, 0.9), and the final value given as the step asked for, `setpoint_deg −
/// y0_deg` (python-control's `yfinal` argument): overshoot and the settling band are
/// measured against where the loop was told to go, so a loop still oscillating at the end
/// has not settled whatever its last sample. The direction is handled by the sign of the
/// step, so a step 500° → 0° is measured like 0° → 500°. `peak_deg` is `y0_deg` plus the
/// signed shifted response at the peak of `|angle − y0_deg|`; `steady_state_error_deg`
/// is `setpoint_deg − last angle`.
pub fn step_metrics(
    t_s: &[f64],
    angle_deg: &[f64],
    t0_s: f64,
    y0_deg: f64,
    setpoint_deg: f64,
    settling_band: f64,
) -> Result<StepMetrics, MetricsError> {
    if t_s.len() != angle_deg.len() {
        return Err(MetricsError::LengthMismatch {
            t: t_s.len(),
            y: angle_deg.len(),
        });
    }
    check_finite("step time t0", t0_s)?;
    check_finite("initial angle", y0_deg)?;
    check_finite("set-point", setpoint_deg)?;
    let (t, y): (Vec<f64>, Vec<f64>) = t_s
        .iter()
        .zip(angle_deg)
        .filter(|&(&t, _)| t >= t0_s)
        .map(|(&t, &a)| (t - t0_s, a - y0_deg))
        .unzip();
    if t.len() < 2 {
        return Err(MetricsError::TooFewSamplesAfterStep { n: t.len(), t0_s });
    }
    // The reference is the set-point (python-control's `yfinal`), not the last sample:
    // a loop still oscillating at the end has not settled, whatever its last sample.
    let opts = StepInfoOptions {
        final_value: Some(setpoint_deg - y0_deg),
        setpoint: setpoint_deg - y0_deg,
        settling_band,
        rise_limits: (0.1, 0.9),
    };
    let last_angle = y0_deg + y[y.len() - 1];
    let d = match step_info_detailed(&t, &y, &opts) {
        Ok(d) => d,
        // The loop never got to 90 % of the step (stalled, too weak, wrong way): no rise
        // and no settling, which a spec then reports as failed.
        Err(MetricsError::NeverReachesUpperRiseLimit { .. }) => {
            let (i, _) = y.iter().enumerate().fold((0, f64::MIN), |b, (i, v)| {
                if v.abs() > b.1 { (i, v.abs()) } else { b }
            });
            return Ok(StepMetrics {
                rise_time_s: None,
                settling_time_s: None,
                overshoot_pct: 0.0,
                peak_deg: y0_deg + y[i],
                peak_time_s: t[i],
                steady_state_error_deg: setpoint_deg - last_angle,
            });
        }
        Err(e) => return Err(e),
    };
    Ok(StepMetrics {
        rise_time_s: Some(d.info.rise_time_s),
        settling_time_s: d.info.settling_time_s,
        overshoot_pct: d.info.overshoot_pct,
        peak_deg: y0_deg + y[d.peak_index],
        peak_time_s: d.info.peak_time_s,
        steady_state_error_deg: setpoint_deg - last_angle,
    })
}

/// Design limits on a step response; `None` means "no requirement".
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DesignSpec {
    /// Largest allowed overshoot, %; must be finite and ≥ 0 (0 = critically damped).
    pub max_overshoot_pct: Option<f64>,
    /// Largest allowed settling time, s; must be finite and > 0.
    pub max_settling_time_s: Option<f64>,
    /// Largest allowed rise time, s; must be finite and > 0.
    pub max_rise_time_s: Option<f64>,
}

/// One line of a spec check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpecCheck {
    /// "overshoot", "settling" or "rise".
    pub item: &'static str,
    /// The limit (an upper bound).
    pub limit: f64,
    /// The measured value; `None` for a settling time that was never reached.
    pub value: Option<f64>,
    /// `value ≤ limit`; false if `value` is `None`.
    pub pass: bool,
    /// `limit − value`: positive = holds by that much, negative = fails by that much;
    /// `None` if `value` is `None`.
    pub margin: Option<f64>,
    /// "%" or "s".
    pub unit: &'static str,
}

impl DesignSpec {
    /// One [`SpecCheck`] per limit that is set, in the order overshoot, settling, rise.
    /// Each limit is an upper bound: pass iff `value ≤ limit`, margin `limit − value`. A
    /// response that never settled fails the settling item with no value and no margin.
    pub fn check(&self, m: &StepMetrics) -> Vec<SpecCheck> {
        let items = [
            (
                "overshoot",
                "%",
                self.max_overshoot_pct,
                Some(m.overshoot_pct),
            ),
            ("settling", "s", self.max_settling_time_s, m.settling_time_s),
            ("rise", "s", self.max_rise_time_s, m.rise_time_s),
        ];
        items
            .into_iter()
            .filter_map(|(item, unit, limit, value)| {
                let limit = limit?;
                Some(SpecCheck {
                    item,
                    limit,
                    value,
                    pass: value.is_some_and(|v| v <= limit),
                    margin: value.map(|v| limit - v),
                    unit,
                })
            })
            .collect()
    }

    /// True iff every item of [`check`](DesignSpec::check) passes (true for an empty spec).
    pub fn passes(&self, m: &StepMetrics) -> bool {
        self.check(m).iter().all(|c| c.pass)
    }

    /// Checks the limits: overshoot finite and ≥ 0 %, settling and rise finite and > 0 s.
    pub fn validate(&self) -> Result<(), MetricsError> {
        if let Some(v) = self.max_overshoot_pct
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(MetricsError::BadSpecLimit {
                item: "overshoot",
                rule: "≥ 0",
                unit: "%",
                value: v,
            });
        }
        for (item, limit) in [
            ("settling", self.max_settling_time_s),
            ("rise", self.max_rise_time_s),
        ] {
            if let Some(v) = limit
                && !(v.is_finite() && v > 0.0)
            {
                return Err(MetricsError::BadSpecLimit {
                    item,
                    rule: "> 0",
                    unit: "s",
                    value: v,
                });
            }
        }
        Ok(())
    }
}

/// Each metric's name and one-line definition (python-control `step_info`), for the help
/// screen.
pub fn definitions() -> &'static [(&'static str, &'static str)] {
    &[
        (
            "rise time",
            "time from first reaching 10 % to first reaching 90 % of the final value",
        ),
        (
            "settling time",
            "time from the step after which the response stays within ±2 % (or the chosen band) of the final value; — if not settled by the end",
        ),
        (
            "overshoot",
            "100·(furthest excursion in the step's direction − |final|)/|final|, 0 if it never passes the final value",
        ),
        (
            "undershoot",
            "100·(furthest excursion against the step's direction)/|final|, 0 if it never moves the wrong way",
        ),
        (
            "peak",
            "the largest |response| (measured from the start of the step) and the time it is first reached",
        ),
        (
            "final value",
            "the last sample (or a given value); for a model, its DC gain",
        ),
        ("steady-state error", "set-point − final value"),
        (
            "settling min/max",
            "smallest/largest response from the 90 % crossing on, including the final value",
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn assert_close(what: &str, a: f64, b: f64, tol: f64) {
        assert!(close(a, b, tol), "{what}: got {a}, expected {b} ± {tol}");
    }

    fn grid(dt: f64, t_end: f64) -> Vec<f64> {
        let n = (t_end / dt).round() as usize;
        (0..=n).map(|i| i as f64 * dt).collect()
    }

    #[test]
    fn first_order_analytic() {
        // y = 1 − e^{−t/τ}, τ = 1 s, 1 ms samples to 15 s (last sample 1 − 3e-7).
        // Rise 10→90 %: τ·ln 0.9/0.1 = τ·ln 9; settling 2 %: e^{−t/τ} = 0.02, t = τ·ln 50.
        let t = grid(1e-3, 15.0);
        let y: Vec<f64> = t.iter().map(|&t| 1.0 - (-t).exp()).collect();
        let info = step_info(&t, &y, &StepInfoOptions::default()).unwrap();
        assert_close("rise", info.rise_time_s, 9f64.ln(), 2e-3);
        assert_close("rise", info.rise_time_s, 2.1972, 2e-3);
        let ts = info.settling_time_s.unwrap();
        assert_close("settling", ts, 50f64.ln(), 2e-3);
        assert_close("settling", ts, 3.912, 2e-3);
        assert_eq!(info.overshoot_pct, 0.0);
        assert_eq!(info.undershoot_pct, 0.0);
        // 5 % band: τ·ln 20.
        let opts = StepInfoOptions {
            settling_band: 0.05,
            ..Default::default()
        };
        let ts5 = step_info(&t, &y, &opts).unwrap().settling_time_s.unwrap();
        assert_close("settling 5 %", ts5, 20f64.ln(), 2e-3);
        // With the model's DC gain given as the final value the numbers agree.
        let opts = StepInfoOptions {
            final_value: Some(1.0),
            ..Default::default()
        };
        let exact = step_info(&t, &y, &opts).unwrap();
        assert_close("rise", exact.rise_time_s, 9f64.ln(), 2e-3);
        assert_close("sse", exact.steady_state_error, 0.0, 1e-15);
    }

    #[test]
    fn second_order_underdamped() {
        // ζ = 0.5, ωn = 1: y = 1 − e^{−ζt}/√(1−ζ²)·sin(ωd t + acos ζ), ωd = √(1−ζ²).
        // Overshoot 100·exp(−πζ/√(1−ζ²)) = 16.3034 %, peak time π/ωd = 3.62760 s.
        let zeta: f64 = 0.5;
        let wd = (1.0 - zeta * zeta).sqrt();
        let phi = zeta.acos();
        let dt = 1e-3;
        let t = grid(dt, 40.0);
        let y: Vec<f64> = t
            .iter()
            .map(|&t| 1.0 - (-zeta * t).exp() / wd * (wd * t + phi).sin())
            .collect();
        let info = step_info(&t, &y, &StepInfoOptions::default()).unwrap();
        let os = 100.0 * (-std::f64::consts::PI * zeta / wd).exp();
        assert_close("overshoot formula", os, 16.303, 1e-3);
        assert_close("overshoot", info.overshoot_pct, os, 1e-4);
        let tp = std::f64::consts::PI / wd;
        assert_close("peak time formula", tp, 3.6276, 1e-4);
        assert_close("peak time", info.peak_time_s, tp, dt);
        assert_close("peak", info.peak, 1.0 + os / 100.0, 1e-6);
        assert_close("final", info.final_value, 1.0, 1e-6);
        // y(0) evaluates to −2e-16, which python-control counts as a (negligible) undershoot.
        assert_close("undershoot", info.undershoot_pct, 0.0, 1e-9);
        assert_close("settling max", info.settling_max, info.peak, 1e-12);
        assert!(info.settling_min < 1.0 && info.settling_min > 0.9);
    }

    #[test]
    fn hand_computed_array() {
        // i:   0    1    2    3    4    5    6    7    8    9
        // t:   0   0.5  1.0  1.5  2.0  3.0  4.0  5.0  6.0  8.0
        // y:   0   0.3  0.8  1.1  1.04 0.97 1.03 0.99 1.01 1.0
        // yf = y[9] = 1.0, sign +.
        // Rise: first y ≥ 0.1 is i=1 (t 0.5), first y ≥ 0.9 is i=3 (t 1.5) → 1.0 s.
        // |y − 1|: 1, .7, .2, .1, .04, .03, .03, .01, .01, 0.
        //   band 0.02: last ≥ 0.02 is i=6 → settled at i=7, t = 5.0 s.
        //   band 0.05: last ≥ 0.05 is i=3 → settled at i=4, t = 2.0 s.
        // Overshoot: max y = 1.1 → 10 %. Undershoot: min y = 0 is not < 0 → 0.
        // Peak |y| = 1.1 at i=3, t = 1.5 s. Settling min/max over y[3..] and yf: 0.97, 1.1.
        // Set-point 1.05 → steady-state error 0.05.
        let t = [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0];
        let y = [0.0, 0.3, 0.8, 1.1, 1.04, 0.97, 1.03, 0.99, 1.01, 1.0];
        let opts = StepInfoOptions {
            setpoint: 1.05,
            ..Default::default()
        };
        let i = step_info(&t, &y, &opts).unwrap();
        assert_close("rise", i.rise_time_s, 1.0, 1e-12);
        assert_eq!(i.settling_time_s, Some(5.0));
        assert_close("overshoot", i.overshoot_pct, 10.0, 1e-9);
        assert_eq!(i.undershoot_pct, 0.0);
        assert_eq!(i.peak, 1.1);
        assert_eq!(i.peak_time_s, 1.5);
        assert_eq!(i.final_value, 1.0);
        assert_close("sse", i.steady_state_error, 0.05, 1e-12);
        assert_eq!(i.settling_min, 0.97);
        assert_eq!(i.settling_max, 1.1);
        let opts5 = StepInfoOptions {
            settling_band: 0.05,
            ..opts
        };
        let i5 = step_info(&t, &y, &opts5).unwrap();
        assert_eq!(i5.settling_time_s, Some(2.0));
        // Rise limits (0.05, 0.95): first y ≥ 0.05 i=1 (0.5), first y ≥ 0.95 i=3 (1.5) → 1.0;
        // (0.5, 0.75): i=2 (1.0) and i=2 (1.0) → 0.
        let r = step_info(
            &t,
            &y,
            &StepInfoOptions {
                rise_limits: (0.5, 0.75),
                ..opts
            },
        )
        .unwrap();
        assert_eq!(r.rise_time_s, 0.0);
    }

    #[test]
    fn undershoot_and_unsettled_and_always_settled() {
        // Non-minimum phase: y = 0, −0.2, 0.5, 1.0, 1.0. yf = 1. Undershoot: min y = −0.2
        // has the opposite sign → −100·(−0.2)/1 = 20 %. Peak |y| = 1.0, first at t = 3.
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let y = [0.0, -0.2, 0.5, 1.0, 1.0];
        let i = step_info(&t, &y, &StepInfoOptions::default()).unwrap();
        assert_close("undershoot", i.undershoot_pct, 20.0, 1e-12);
        assert_eq!(i.overshoot_pct, 0.0);
        assert_eq!(i.peak_time_s, 3.0);
        // Rise: first ≥ 0.1 is i=2, first ≥ 0.9 is i=3 → 1 s. Settling: last out is i=2 → t 3.
        assert_eq!(i.rise_time_s, 1.0);
        assert_eq!(i.settling_time_s, Some(3.0));

        // Given final value 1.0 but the last sample is 0.9 (10 % off): not settled.
        let y = [0.0, 0.5, 0.95, 0.9];
        let opts = StepInfoOptions {
            final_value: Some(1.0),
            ..Default::default()
        };
        let i = step_info(&t[..4], &y, &opts).unwrap();
        assert_eq!(i.settling_time_s, None);

        // Never outside the band: settling time is the first time.
        let t = [0.5, 1.0, 1.5];
        let y = [1.0, 1.01, 1.0];
        let i = step_info(&t, &y, &StepInfoOptions::default()).unwrap();
        assert_eq!(i.settling_time_s, Some(0.5));
        assert_eq!(i.rise_time_s, 0.0);
    }

    #[test]
    fn negative_final_value() {
        // Mirror of the hand array: every metric the same, values negated.
        let t = [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0];
        let y = [
            0.0, -0.3, -0.8, -1.1, -1.04, -0.97, -1.03, -0.99, -1.01, -1.0,
        ];
        let i = step_info(&t, &y, &StepInfoOptions::default()).unwrap();
        assert_close("rise", i.rise_time_s, 1.0, 1e-12);
        assert_eq!(i.settling_time_s, Some(5.0));
        assert_close("overshoot", i.overshoot_pct, 10.0, 1e-9);
        assert_eq!(i.peak, 1.1);
        assert_eq!(i.settling_min, -1.1);
        assert_eq!(i.settling_max, -0.97);
        assert_close("sse", i.steady_state_error, 2.0, 1e-12);
    }

    #[test]
    fn step_metrics_500_to_0() {
        // Step at t0 = 1.0 from 500° to 0°. Samples before t0 are ignored.
        // t' = t − 1:   0     0.5   1.0   1.5   2.0   2.5   3.0
        // angle:      500    300    50   −20     5     2     1
        // y' = a−500:   0   −200  −450  −520  −495  −498  −499   yf = −499, sign −.
        // Rise: y' ≤ −49.9 first at i=1 (0.5), y' ≤ −449.1 first at i=2 (1.0) → 0.5 s.
        // Overshoot against the step asked for (500°): (520 − 500)/500 = 4 %.
        // Peak |y'| = 520 at t' = 1.5 → −20°.
        // |y'/yf − 1|: 1, .599, .0982, .0421, .00802, .002, 0.
        //   2 %: last out i=3 → settled at t' = 2.0;  5 %: last out i=2 → t' = 1.5.
        // Steady-state error 0 − 1 = −1°.
        let t = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0];
        let a = [500.0, 500.0, 500.0, 300.0, 50.0, -20.0, 5.0, 2.0, 1.0];
        let m = step_metrics(&t, &a, 1.0, 500.0, 0.0, 0.02).unwrap();
        assert_close("rise", m.rise_time_s.unwrap(), 0.5, 1e-12);
        assert_eq!(m.settling_time_s, Some(2.0));
        assert_close("overshoot", m.overshoot_pct, 4.0, 1e-9);
        assert_eq!(m.peak_deg, -20.0);
        assert_eq!(m.peak_time_s, 1.5);
        assert_eq!(m.steady_state_error_deg, -1.0);
        let m5 = step_metrics(&t, &a, 1.0, 500.0, 0.0, 0.05).unwrap();
        assert_eq!(m5.settling_time_s, Some(1.5));
    }

    #[test]
    fn step_metrics_0_to_500_with_overshoot() {
        // Step at t0 = 0.25 (between samples) from 0° to 500°.
        // t ≥ t0:      0.5   1.0   1.5   2.0   2.5   3.0
        // t' = t−0.25: 0.25  0.75  1.25  1.75  2.25  2.75
        // y':          0     260   540   480   505   498      yf = 498.
        // Rise: ≥ 49.8 first at t' 0.75, ≥ 448.2 first at t' 1.25 → 0.5 s.
        // Overshoot against the set-point: (540 − 500)/500 = 8 %. Peak 540° at t' = 1.25.
        // |y'/yf − 1|: 1, .478, .0843, .0361, .0141, 0 → 2 %: last out i=3 → t' = 2.25;
        //   5 %: last out i=2 → t' = 1.75.  Steady-state error 500 − 498 = 2°.
        let t = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0];
        let a = [0.0, 0.0, 260.0, 540.0, 480.0, 505.0, 498.0];
        let m = step_metrics(&t, &a, 0.25, 0.0, 500.0, 0.02).unwrap();
        assert_close("rise", m.rise_time_s.unwrap(), 0.5, 1e-12);
        assert_close("settling", m.settling_time_s.unwrap(), 2.25, 1e-12);
        assert_close("overshoot", m.overshoot_pct, 8.0, 1e-9);
        assert_eq!(m.peak_deg, 540.0);
        assert_close("peak time", m.peak_time_s, 1.25, 1e-12);
        assert_eq!(m.steady_state_error_deg, 2.0);
        let m5 = step_metrics(&t, &a, 0.25, 0.0, 500.0, 0.05).unwrap();
        assert_close("settling 5 %", m5.settling_time_s.unwrap(), 1.75, 1e-12);

        let json = serde_json::to_value(m).unwrap();
        let keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        for k in [
            "rise_time_s",
            "settling_time_s",
            "overshoot_pct",
            "peak_deg",
            "peak_time_s",
            "steady_state_error_deg",
        ] {
            assert!(keys.contains(&k), "missing JSON key {k}");
        }
        assert_eq!(keys.len(), 6);
    }

    #[test]
    fn step_metrics_rise_is_10_to_90_not_10_to_80() {
        // A first-order step from 100° to 600° at t0 = 0.5 s, τ = 0.5 s, sampled every
        // 20 ms (t = k/50): y' = 500·(1 − e^{−t'/τ}) for t' = t − 0.5 ≥ 0.
        // By hand (python-control: first sample at or past each fraction of yf = 500):
        //   10 % (50°):  τ·ln(10/9) = 0.0527 s → t' 0.04: 500·(1 − e^−0.08) = 38.4 < 50,
        //                t' 0.06: 500·(1 − e^−0.12) = 56.5 ≥ 50 → 0.06 s.
        //   90 % (450°): τ·ln 10 = 1.1513 s → t' 1.14: 500·(1 − e^−2.28) = 448.9 < 450,
        //                t' 1.16: 500·(1 − e^−2.32) = 450.9 ≥ 450 → 1.16 s.
        //   80 % (400°): τ·ln 5 = 0.8047 s → t' 0.80: 399.05 < 400, t' 0.82: 403.0 → 0.82 s.
        // Rise 10–90 % = 1.16 − 0.06 = 1.10 s; 10–80 % would be 0.76 s: 17 samples apart.
        // Settling 2 %: e^{−t'/τ} < 0.02 from τ·ln 50 = 1.956 s → t' 1.94 (0.0206) is the
        //   last out, settled at 1.96 s (0.0198).
        // No overshoot; peak at the last sample t' = 3.5 s; error 500·e^−7 = 0.456°.
        let t: Vec<f64> = (0..=200).map(|k| f64::from(k) / 50.0).collect();
        let a: Vec<f64> = t
            .iter()
            .map(|&t| {
                if t < 0.5 {
                    100.0
                } else {
                    100.0 + 500.0 * (1.0 - (-(t - 0.5) / 0.5).exp())
                }
            })
            .collect();
        let m = step_metrics(&t, &a, 0.5, 100.0, 600.0, 0.02).unwrap();
        assert_close("rise 10–90 %", m.rise_time_s.unwrap(), 1.10, 1e-9);
        assert_close("settling", m.settling_time_s.unwrap(), 1.96, 1e-9);
        assert_eq!(m.overshoot_pct, 0.0);
        assert_close("peak time", m.peak_time_s, 3.5, 1e-9);
        assert_close("peak", m.peak_deg, 600.0 - 500.0 * (-7f64).exp(), 1e-9);
        assert_close("error", m.steady_state_error_deg, 0.456, 1e-3);
        // The same response going down (600° → 100°) has the same rise.
        let down: Vec<f64> = a.iter().map(|v| 700.0 - v).collect();
        let m = step_metrics(&t, &down, 0.5, 600.0, 100.0, 0.02).unwrap();
        assert_close("rise down", m.rise_time_s.unwrap(), 1.10, 1e-9);
    }

    fn metrics(os: f64, ts: Option<f64>, tr: f64) -> StepMetrics {
        StepMetrics {
            rise_time_s: Some(tr),
            settling_time_s: ts,
            overshoot_pct: os,
            peak_deg: 0.0,
            peak_time_s: 0.0,
            steady_state_error_deg: 0.0,
        }
    }

    #[test]
    fn spec_check_margins() {
        let spec = DesignSpec {
            max_overshoot_pct: Some(5.0),
            max_settling_time_s: Some(0.5),
            max_rise_time_s: Some(0.2),
        };
        spec.validate().unwrap();
        let m = metrics(4.2, Some(0.61), 0.15);
        let c = spec.check(&m);
        assert_eq!(c.len(), 3);
        // overshoot: 5 − 4.2 = +0.8 holds.
        assert_eq!((c[0].item, c[0].unit, c[0].pass), ("overshoot", "%", true));
        assert_close("os margin", c[0].margin.unwrap(), 0.8, 1e-12);
        // settling: 0.5 − 0.61 = −0.11 fails.
        assert_eq!((c[1].item, c[1].unit, c[1].pass), ("settling", "s", false));
        assert_close("ts margin", c[1].margin.unwrap(), -0.11, 1e-12);
        assert_eq!(c[1].value, Some(0.61));
        // rise: 0.2 − 0.15 = +0.05 holds.
        assert_eq!((c[2].item, c[2].unit, c[2].pass), ("rise", "s", true));
        assert_close("tr margin", c[2].margin.unwrap(), 0.05, 1e-12);
        assert!(!spec.passes(&m));
        assert!(
            spec.passes(&metrics(5.0, Some(0.5), 0.2)),
            "limits are inclusive"
        );

        // Not settled: fail with no value or margin.
        let c = spec.check(&metrics(0.0, None, 0.1));
        assert_eq!(c[1].value, None);
        assert_eq!(c[1].margin, None);
        assert!(!c[1].pass);

        // Only the items that are set; lab 4's "no overshoot, rise ≤ 0.2 s".
        let lab4 = DesignSpec {
            max_overshoot_pct: Some(0.0),
            max_settling_time_s: None,
            max_rise_time_s: Some(0.2),
        };
        lab4.validate().unwrap();
        let c = lab4.check(&metrics(0.0, None, 0.19));
        assert_eq!(
            c.iter().map(|c| c.item).collect::<Vec<_>>(),
            ["overshoot", "rise"]
        );
        assert!(lab4.passes(&metrics(0.0, None, 0.19)));
        assert!(!lab4.passes(&metrics(0.1, None, 0.19)));
        let none = DesignSpec {
            max_overshoot_pct: None,
            max_settling_time_s: None,
            max_rise_time_s: None,
        };
        assert!(none.check(&m).is_empty() && none.passes(&m));
    }

    #[test]
    fn spec_validate_errors() {
        let base = DesignSpec {
            max_overshoot_pct: None,
            max_settling_time_s: None,
            max_rise_time_s: None,
        };
        let bad = [
            DesignSpec {
                max_overshoot_pct: Some(-1.0),
                ..base
            },
            DesignSpec {
                max_overshoot_pct: Some(f64::NAN),
                ..base
            },
            DesignSpec {
                max_settling_time_s: Some(0.0),
                ..base
            },
            DesignSpec {
                max_rise_time_s: Some(f64::INFINITY),
                ..base
            },
        ];
        for s in bad {
            let e = s.validate().unwrap_err();
            assert!(matches!(e, MetricsError::BadSpecLimit { .. }), "{e}");
        }
        let e = DesignSpec {
            max_settling_time_s: Some(-2.0),
            ..base
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "the settling limit must be a finite number > 0 s, got -2"
        );
    }

    #[test]
    fn errors() {
        let d = StepInfoOptions::default();
        let t = [0.0, 1.0, 2.0];
        let y = [0.0, 0.5, 1.0];
        assert_eq!(
            step_info(&t, &y[..2], &d),
            Err(MetricsError::LengthMismatch { t: 3, y: 2 })
        );
        assert_eq!(
            step_info(&t[..1], &y[..1], &d),
            Err(MetricsError::TooFewSamples(1))
        );
        assert!(matches!(
            step_info(&t, &[0.0, f64::NAN, 1.0], &d),
            Err(MetricsError::NonFiniteSample {
                what: "y",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            step_info(&[0.0, f64::INFINITY, 2.0], &y, &d),
            Err(MetricsError::NonFiniteSample {
                what: "t",
                index: 1,
                ..
            })
        ));
        let e = step_info(&[0.0, 1.0, 1.0], &y, &d).unwrap_err();
        assert!(matches!(
            e,
            MetricsError::TimeNotIncreasing { index: 2, .. }
        ));
        assert!(e.to_string().contains("increase"), "{e}");
        let e = step_info(&t, &[0.0, 0.0, 0.0], &d).unwrap_err();
        assert_eq!(e, MetricsError::NeverMoves(0.0));
        assert!(e.to_string().contains("the response never moves"), "{e}");
        option_errors(t, y, d);
        step_metrics_errors(t, y);
    }

    /// [`errors`]: what `step_info`'s options can get wrong.
    fn option_errors(t: [f64; 3], y: [f64; 3], d: StepInfoOptions) {
        let fv = |v| StepInfoOptions {
            final_value: Some(v),
            ..d
        };
        assert_eq!(
            step_info(&t, &y, &fv(0.0)),
            Err(MetricsError::NeverMoves(0.0))
        );
        assert!(matches!(
            step_info(&t, &y, &fv(f64::NAN)),
            Err(MetricsError::NonFiniteFinalValue(_))
        ));
        // Final value 2 but the response stops at 1: never reaches 90 % of 2.
        let e = step_info(&t, &y, &fv(2.0)).unwrap_err();
        assert!(matches!(
            e,
            MetricsError::NeverReachesUpperRiseLimit {
                final_value: 2.0,
                ..
            }
        ));
        assert!(
            e.to_string()
                .contains("never reaches the upper rise-time limit, 90 %"),
            "{e}"
        );
        for band in [0.0, -0.02, 1.0, f64::NAN] {
            let o = StepInfoOptions {
                settling_band: band,
                ..d
            };
            assert!(matches!(
                step_info(&t, &y, &o),
                Err(MetricsError::BadSettlingBand(_))
            ));
        }
        for lim in [
            (0.9, 0.1),
            (0.5, 0.5),
            (-0.1, 0.9),
            (0.1, 1.1),
            (f64::NAN, 0.9),
        ] {
            let o = StepInfoOptions {
                rise_limits: lim,
                ..d
            };
            assert!(matches!(
                step_info(&t, &y, &o),
                Err(MetricsError::BadRiseLimits(..))
            ));
        }
        let o = StepInfoOptions {
            setpoint: f64::NAN,
            ..d
        };
        assert!(matches!(
            step_info(&t, &y, &o),
            Err(MetricsError::NonFiniteArgument {
                what: "set-point",
                ..
            })
        ));
    }

    /// [`errors`]: what `step_metrics` refuses, and the motor that never moved.
    fn step_metrics_errors(t: [f64; 3], y: [f64; 3]) {
        assert!(matches!(
            step_metrics(&t, &y[..2], 0.0, 0.0, 1.0, 0.02),
            Err(MetricsError::LengthMismatch { .. })
        ));
        let e = step_metrics(&t, &y, 1.5, 0.0, 1.0, 0.02).unwrap_err();
        assert_eq!(e, MetricsError::TooFewSamplesAfterStep { n: 1, t0_s: 1.5 });
        assert!(matches!(
            step_metrics(&t, &y, f64::NAN, 0.0, 1.0, 0.02),
            Err(MetricsError::NonFiniteArgument { .. })
        ));
        assert!(matches!(
            step_metrics(&t, &y, 0.0, 0.0, 1.0, f64::NAN),
            Err(MetricsError::BadSettlingBand(_))
        ));
        // The motor never moved from its initial angle: no rise, not settled, error 490°.
        let m = step_metrics(&t, &[10.0, 10.0, 10.0], 0.0, 10.0, 500.0, 0.02).unwrap();
        assert_eq!((m.rise_time_s, m.settling_time_s), (None, None));
        assert_eq!(m.steady_state_error_deg, 490.0);
        // A zero step is still an error: nothing to measure against.
        let e = step_metrics(&t, &[10.0, 10.0, 10.0], 0.0, 10.0, 10.0, 0.02).unwrap_err();
        assert_eq!(e, MetricsError::NeverMoves(0.0));
    }

    #[test]
    fn definitions_cover_the_metrics() {
        let names: Vec<&str> = definitions().iter().map(|(n, _)| *n).collect();
        for n in [
            "rise time",
            "settling time",
            "overshoot",
            "peak",
            "steady-state error",
        ] {
            assert!(names.contains(&n), "{n}");
        }
        assert!(definitions().iter().all(|(_, d)| !d.is_empty()));
    }
}
