//! Step metrics of a position step computed as the samples come, in constant memory for
//! a run of any length: the same numbers as [`step_metrics`](super::metrics::step_metrics)
//! (python-control's `step_info` definitions, the final value the set-point), to the bit,
//! without keeping the trace.

use super::metrics::{MetricsError, StepMetrics};

/// Rise limits of the 10 %–90 % rise time (python-control's default `RiseTimeLimits`).
const RISE_LIMITS: (f64, f64) = (0.1, 0.9);

/// The first non-finite value of a series: (index among the samples after the step,
/// value).
type FirstBad = Option<(usize, f64)>;

/// [`step_metrics`](super::metrics::step_metrics) fed one sample at a time: the loop's
/// set-point steps at `t0_s` from `y0_deg` to `setpoint_deg`; samples before `t0_s` are
/// ignored. [`finish`](StepMetricsStream::finish) gives exactly what `step_metrics` gives
/// on the same samples, errors included, in the same order of checks.
#[derive(Debug, Clone)]
pub struct StepMetricsStream {
    t0_s: f64,
    y0_deg: f64,
    setpoint_deg: f64,
    band: f64,
    /// Samples at or after the step.
    n: usize,
    bad_t: FirstBad,
    bad_y: FirstBad,
    /// The first pair (index, previous t, t) whose time did not increase.
    not_increasing: Option<(usize, f64, f64)>,
    prev_t: Option<f64>,
    /// Times (from the step) of the first samples at 10 % and 90 % of the step.
    t_lo: Option<f64>,
    t_hi: Option<f64>,
    /// The settling time as of now: the time of the sample after the last one outside
    /// the band (`None` while the latest is outside).
    settled_at: Option<f64>,
    /// Whether the sample to come sets `settled_at` (the latest was outside, or none yet).
    settle_next: bool,
    /// max(s·y), for the overshoot.
    max_signed: f64,
    /// The first peak of |y|: (|y|, y, t).
    peak: Option<(f64, f64, f64)>,
    last_y: f64,
}

impl StepMetricsStream {
    /// Metrics of a step at `t0_s` from `y0_deg` to `setpoint_deg`, settling band
    /// `settling_band` (a fraction of the step, e.g. 0.02).
    pub fn new(t0_s: f64, y0_deg: f64, setpoint_deg: f64, settling_band: f64) -> StepMetricsStream {
        StepMetricsStream {
            t0_s,
            y0_deg,
            setpoint_deg,
            band: settling_band,
            n: 0,
            bad_t: None,
            bad_y: None,
            not_increasing: None,
            prev_t: None,
            t_lo: None,
            t_hi: None,
            settled_at: None,
            settle_next: true,
            max_signed: f64::NEG_INFINITY,
            peak: None,
            last_y: 0.0,
        }
    }

    /// The step's size, `setpoint − y0` (python-control's `yfinal`).
    fn final_value(&self) -> f64 {
        self.setpoint_deg - self.y0_deg
    }

    /// One sample: the angle at `t_s`, both as measured.
    pub fn push(&mut self, t_s: f64, angle_deg: f64) {
        // `step_metrics` keeps the samples with t ≥ t0 (a NaN time is left out there too).
        if t_s.is_nan() || self.t0_s.is_nan() || t_s < self.t0_s {
            return;
        }
        let (t, y) = (t_s - self.t0_s, angle_deg - self.y0_deg);
        let index = self.n;
        self.n += 1;
        self.last_y = y;
        if !t.is_finite() && self.bad_t.is_none() {
            self.bad_t = Some((index, t));
        }
        if !y.is_finite() && self.bad_y.is_none() {
            self.bad_y = Some((index, y));
        }
        if let Some(prev) = self.prev_t.replace(t)
            && t <= prev
            && self.not_increasing.is_none()
        {
            self.not_increasing = Some((index, prev, t));
        }
        // After a fault the sums below go on, but nothing of them is seen: `finish`
        // reports the fault before any metric.
        let yf = self.final_value();
        let s = yf.signum();
        if self.t_lo.is_none() && s * (y - RISE_LIMITS.0 * yf) >= 0.0 {
            self.t_lo = Some(t);
        }
        if self.t_hi.is_none() && s * (y - RISE_LIMITS.1 * yf) >= 0.0 {
            self.t_hi = Some(t);
        }
        if (y / yf - 1.0).abs() >= self.band {
            self.settled_at = None;
            self.settle_next = true;
        } else if self.settle_next {
            self.settled_at = Some(t);
            self.settle_next = false;
        }
        self.max_signed = self.max_signed.max(s * y);
        match self.peak {
            Some((a, _, _)) if y.abs() <= a => {}
            _ => self.peak = Some((y.abs(), y, t)),
        }
    }

    /// The metrics of the samples pushed so far, or the error `step_metrics` gives.
    pub fn finish(&self) -> Result<StepMetrics, MetricsError> {
        for (what, v) in [
            ("step time t0", self.t0_s),
            ("initial angle", self.y0_deg),
            ("set-point", self.setpoint_deg),
        ] {
            if !v.is_finite() {
                return Err(MetricsError::NonFiniteArgument { what, value: v });
            }
        }
        if self.n < 2 {
            return Err(MetricsError::TooFewSamplesAfterStep {
                n: self.n,
                t0_s: self.t0_s,
            });
        }
        for (what, bad) in [("t", self.bad_t), ("y", self.bad_y)] {
            if let Some((index, value)) = bad {
                return Err(MetricsError::NonFiniteSample { what, index, value });
            }
        }
        if let Some((index, prev, next)) = self.not_increasing {
            return Err(MetricsError::TimeNotIncreasing {
                prev_index: index - 1,
                index,
                prev,
                next,
            });
        }
        let yf = self.final_value();
        // `step_info` checks its set-point, the step's size, before the band.
        if !yf.is_finite() {
            return Err(MetricsError::NonFiniteArgument {
                what: "set-point",
                value: yf,
            });
        }
        super::metrics::check_band(self.band)?;
        if yf == 0.0 {
            return Err(MetricsError::NeverMoves(yf));
        }
        let (peak_y, peak_t) = self.peak.map_or((0.0, 0.0), |(_, y, t)| (y, t));
        let last_angle = self.y0_deg + self.last_y;
        let steady_state_error_deg = self.setpoint_deg - last_angle;
        let (Some(t_lo), Some(t_hi)) = (self.t_lo, self.t_hi) else {
            // Never at 90 % of the step: no rise and no settling.
            return Ok(StepMetrics {
                rise_time_s: None,
                settling_time_s: None,
                overshoot_pct: 0.0,
                peak_deg: self.y0_deg + peak_y,
                peak_time_s: peak_t,
                steady_state_error_deg,
            });
        };
        let dy_os = self.max_signed.abs() - yf.abs();
        let overshoot_pct = if dy_os > 0.0 {
            (100.0 * dy_os / yf).abs()
        } else {
            0.0
        };
        Ok(StepMetrics {
            rise_time_s: Some(t_hi - t_lo),
            settling_time_s: self.settled_at,
            overshoot_pct,
            peak_deg: self.y0_deg + peak_y,
            peak_time_s: peak_t,
            steady_state_error_deg,
        })
    }
}
