//! Finding the ultimate gain Ku and period Tu of a loop, two ways, as pure state machines
//! and analyses (no clock, no I/O): the relay feedback test of Åström and Hägglund
//! ([`RelayTuner`]), and the analysis of a P-only loop's oscillation that the papers'
//! manual Ziegler–Nichols method relies on ([`analyse_oscillation`]): the ratio of
//! successive peak amplitudes, which is below 1 for a damped loop, 1 at the ultimate
//! gain, and above 1 past it.

use serde::{Deserialize, Serialize};

/// Settings of a relay test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RelayConfig {
    /// Relay amplitude d, in % PWM (bounded to 1..=100; 40 by default).
    pub amplitude_pct: f64,
    /// Relay bias u0, in % PWM (0 for a motor's position: the plant integrates).
    pub bias_pct: f64,
    /// Hysteresis ε, in degrees: the relay switches when the error passes ±ε.
    pub hysteresis_deg: f64,
    /// Give up when the angle leaves the set-point by more than this, in degrees.
    pub excursion_limit_deg: f64,
    /// Cycles ignored at the start (the transient from rest).
    pub ignore_cycles: usize,
    /// Give up after this many peaks without convergence.
    pub max_peaks: usize,
    /// Successive amplitudes must agree within this fraction (0.05 = 5 %).
    pub tolerance: f64,
    /// Give up if the relay has not switched for this long, in seconds.
    pub switch_timeout_s: f64,
    /// Switch between samples: find when the error crossed (or will cross) the threshold
    /// by linear interpolation, and switch half a sample later, inside the sample
    /// interval as a duty-averaged output. A relay that can switch only at samples adds
    /// a random delay of up to one sample, which at 20 ms and a 0.19 s cycle forces the
    /// cycle to a whole number of samples and drags Tu and Ku far from the sampled loop's
    /// (0.24 s and −31 % on model (6)); the half-sample delay is the one a zero-order hold
    /// puts into the P-only sampled loop whose ultimate point the test is after.
    pub interpolate: bool,
    /// Resolution of the measurement, in degrees (the NXT encoder's 1°). Peaks are whole
    /// counts, so amplitudes come in half-count steps: successive amplitudes also agree
    /// when they differ by no more than half the resolution.
    pub resolution_deg: f64,
}

impl Default for RelayConfig {
    fn default() -> Self {
        RelayConfig {
            amplitude_pct: 40.0,
            bias_pct: 0.0,
            hysteresis_deg: 0.0,
            excursion_limit_deg: 90.0,
            ignore_cycles: 2,
            max_peaks: 20,
            tolerance: 0.05,
            switch_timeout_s: 5.0,
            interpolate: true,
            resolution_deg: 1.0,
        }
    }
}

/// A bad relay setting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RelayConfigError {
    #[error("relay amplitude {0} % must be in 1..=100")]
    Amplitude(f64),
    #[error("relay bias {bias} % plus amplitude {amplitude} % leaves -100..100")]
    Bias { bias: f64, amplitude: f64 },
    #[error("hysteresis {0}° must be finite and not negative")]
    Hysteresis(f64),
    #[error("excursion limit {0}° must be positive and larger than the hysteresis")]
    Excursion(f64),
    #[error("tolerance {0} must be in (0, 1)")]
    Tolerance(f64),
    #[error("at least {min} peaks are needed to judge convergence, max_peaks is {got}")]
    MaxPeaks { min: usize, got: usize },
    #[error("measurement resolution {0}° must be finite and not negative")]
    Resolution(f64),
    #[error("switch time-out {0} s must be positive")]
    Timeout(f64),
}

impl RelayConfig {
    /// Check every setting.
    pub fn validate(&self) -> Result<(), RelayConfigError> {
        let d = self.amplitude_pct;
        if !(d.is_finite() && (1.0..=100.0).contains(&d)) {
            return Err(RelayConfigError::Amplitude(d));
        }
        if !(self.bias_pct.is_finite() && (self.bias_pct.abs() + d) <= 100.0) {
            return Err(RelayConfigError::Bias {
                bias: self.bias_pct,
                amplitude: d,
            });
        }
        if !(self.hysteresis_deg.is_finite() && self.hysteresis_deg >= 0.0) {
            return Err(RelayConfigError::Hysteresis(self.hysteresis_deg));
        }
        if !(self.excursion_limit_deg.is_finite() && self.excursion_limit_deg > self.hysteresis_deg)
        {
            return Err(RelayConfigError::Excursion(self.excursion_limit_deg));
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(RelayConfigError::Tolerance(self.tolerance));
        }
        let min = 2 * self.ignore_cycles + MIN_PEAKS;
        if self.max_peaks < min {
            return Err(RelayConfigError::MaxPeaks {
                min,
                got: self.max_peaks,
            });
        }
        if !(self.resolution_deg.is_finite() && self.resolution_deg >= 0.0) {
            return Err(RelayConfigError::Resolution(self.resolution_deg));
        }
        if !(self.switch_timeout_s.is_finite() && self.switch_timeout_s > 0.0) {
            return Err(RelayConfigError::Timeout(self.switch_timeout_s));
        }
        Ok(())
    }
}

/// Peaks needed after the ignored ones: 5 peaks give 4 half-period amplitudes (the last
/// three span 1.5 cycles) and two full periods of each kind.
const MIN_PEAKS: usize = 5;

/// A maximum or a minimum of the measured angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    pub t_s: f64,
    pub angle_deg: f64,
    pub is_max: bool,
}

/// What a converged relay test found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RelayResult {
    /// Ultimate gain Ku = 4d/(π a), in % per degree.
    pub ku_pct_per_deg: f64,
    /// Ultimate period Tu, in seconds (mean of the periods used).
    pub tu_s: f64,
    /// Limit-cycle amplitude a (half of peak-to-peak), in degrees.
    pub amplitude_deg: f64,
    /// Relay amplitude d, in %.
    pub relay_pct: f64,
    /// Every peak seen, the ignored ones included.
    pub peaks: Vec<Peak>,
    /// How many of them the estimate used.
    pub peaks_used: usize,
}

/// Why a relay test gave up.
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize)]
pub enum RelayFailure {
    #[error(
        "the angle left the set-point by {excursion_deg:.1}° (limit {limit_deg}°) at t = {t_s:.2} s: lower the relay amplitude"
    )]
    Excursion {
        t_s: f64,
        excursion_deg: f64,
        limit_deg: f64,
    },
    #[error(
        "no steady limit cycle after {peaks} peaks: the last amplitudes were {last_amplitudes_deg:?}°; a larger relay amplitude (--amplitude) gives a cycle the 1° encoder resolves better"
    )]
    NoConvergence {
        peaks: usize,
        last_amplitudes_deg: Vec<f64>,
    },
    #[error(
        "the relay has not switched for {waited_s:.1} s: the loop does not oscillate (is the motor connected and free?)"
    )]
    NoOscillation { waited_s: f64 },
}

/// Where a relay test stands after a sample.
#[derive(Debug, Clone, PartialEq)]
pub enum RelayStatus {
    Running,
    Converged(RelayResult),
    Failed(RelayFailure),
}

/// The relay test as a state machine: feed it the angle each tick, apply what it returns.
///
/// Åström–Hägglund relay feedback around the set-point: `u = u0 + d` while the error
/// `e = r − y` is above `+ε`, `u0 − d` below `−ε`, unchanged in between. The maximum of the
/// angle is tracked while the relay is low and the minimum while it is high; each switch
/// closes one peak. After `ignore_cycles` cycles, the test has converged when the last
/// three half-period amplitudes `|p_k − p_{k−1}|/2` (1.5 cycles) agree within the
/// tolerance of their mean; then `a` is their mean, `Tu` the mean of the periods between
/// same-kind peaks among the used ones (at least two), and `Ku = 4d/(π a)` — with `a` half
/// of peak-to-peak, never the full peak-to-peak.
#[derive(Debug, Clone)]
pub struct RelayTuner {
    config: RelayConfig,
    setpoint_deg: f64,
    high: Option<bool>,
    prev: Option<(f64, f64)>,
    last_switch_s: Option<f64>,
    extreme: Option<(f64, f64)>,
    peaks: Vec<Peak>,
    done: Option<RelayStatus>,
}

impl RelayTuner {
    /// A relay test around `setpoint_deg`.
    pub fn new(config: RelayConfig, setpoint_deg: f64) -> Result<RelayTuner, RelayConfigError> {
        config.validate()?;
        Ok(RelayTuner {
            config,
            setpoint_deg,
            high: None,
            prev: None,
            last_switch_s: None,
            extreme: None,
            peaks: Vec::new(),
            done: None,
        })
    }

    /// The settings.
    pub fn config(&self) -> &RelayConfig {
        &self.config
    }

    /// The peaks so far.
    pub fn peaks(&self) -> &[Peak] {
        &self.peaks
    }

    /// One sample of the angle at `t_s`: returns the relay output in % for the coming
    /// sample interval, and the status. Once converged or failed, the output is the bias
    /// and the status stays.
    pub fn update(&mut self, t_s: f64, angle_deg: f64) -> (f64, RelayStatus) {
        if let Some(done) = &self.done {
            return (self.config.bias_pct, done.clone());
        }
        let c = self.config;
        let e = self.setpoint_deg - angle_deg;
        if e.abs() > c.excursion_limit_deg {
            return self.finish(RelayStatus::Failed(RelayFailure::Excursion {
                t_s,
                excursion_deg: e.abs(),
                limit_deg: c.excursion_limit_deg,
            }));
        }
        let prev = self.prev.replace((t_s, e));
        let Some(high) = self.high else {
            // First sample: start on the side the error asks for.
            let high = e >= 0.0;
            self.high = Some(high);
            self.last_switch_s = Some(t_s);
            self.extreme = Some((t_s, angle_deg));
            return (self.output(high, true, 1.0), RelayStatus::Running);
        };
        // The relay leaves `high` when e falls below -ε, and leaves low when e rises above +ε.
        let thr = if high {
            -c.hysteresis_deg
        } else {
            c.hysteresis_deg
        };
        let crossing_s = crossing(prev, (t_s, e), thr, high, c.interpolate);
        let dt = prev.map_or(0.0, |(tp, _)| t_s - tp);
        let (switch, g) = switch_timing(crossing_s, t_s, dt, c.interpolate);
        let start = self.last_switch_s.unwrap_or(t_s);
        // Track the half-cycle's extreme: while low the angle overshoots upward (maximum),
        // while high downward (minimum).
        let better = |y: f64, best: f64| if high { y < best } else { y > best };
        match self.extreme {
            Some((_, best)) if !better(angle_deg, best) => {}
            _ => self.extreme = Some((t_s, angle_deg)),
        }
        if switch {
            // The relay switches: the half-cycle's extreme is a peak.
            if let Some((pt, py)) = self.extreme.take() {
                self.peaks.push(Peak {
                    t_s: pt,
                    angle_deg: py,
                    is_max: !high,
                });
            }
            self.extreme = Some((t_s, angle_deg));
            self.last_switch_s = Some(t_s);
            self.high = Some(!high);
            if let Some(status) = self.judge() {
                return self.finish(status);
            }
        } else if t_s - start > c.switch_timeout_s {
            return self.finish(RelayStatus::Failed(RelayFailure::NoOscillation {
                waited_s: t_s - start,
            }));
        }
        (self.output(high, !switch, g), RelayStatus::Running)
    }

    /// The output over the coming interval: a fraction `g` of it on the old side
    /// (`was_high`), the rest on the new one; `stays` means no switch at all.
    fn output(&self, was_high: bool, stays: bool, g: f64) -> f64 {
        let c = self.config;
        let side = |h: bool| if h { c.amplitude_pct } else { -c.amplitude_pct };
        let u = if stays {
            side(was_high)
        } else {
            g * side(was_high) + (1.0 - g) * side(!was_high)
        };
        c.bias_pct + u
    }

    fn finish(&mut self, status: RelayStatus) -> (f64, RelayStatus) {
        self.done = Some(status.clone());
        (self.config.bias_pct, status)
    }

    /// Convergence test after a new peak.
    fn judge(&self) -> Option<RelayStatus> {
        let c = self.config;
        let skip = 2 * c.ignore_cycles;
        let used = self.peaks.get(skip..).unwrap_or(&[]);
        let amps: Vec<f64> = used
            .windows(2)
            .map(|w| (w[1].angle_deg - w[0].angle_deg).abs() / 2.0)
            .collect();
        if used.len() >= MIN_PEAKS {
            let last3 = &amps[amps.len() - 3..];
            let mean = last3.iter().sum::<f64>() / 3.0;
            let spread = last3.iter().fold(f64::MIN, |m, &a| m.max(a))
                - last3.iter().fold(f64::MAX, |m, &a| m.min(a));
            let allowed = (c.tolerance * mean).max(0.5 * c.resolution_deg);
            if mean > 0.0 && spread <= allowed {
                let periods: Vec<f64> = used.windows(3).map(|w| w[2].t_s - w[0].t_s).collect();
                let tu_s = periods.iter().sum::<f64>() / periods.len() as f64;
                return Some(RelayStatus::Converged(RelayResult {
                    ku_pct_per_deg: 4.0 * c.amplitude_pct / (std::f64::consts::PI * mean),
                    tu_s,
                    amplitude_deg: mean,
                    relay_pct: c.amplitude_pct,
                    peaks: self.peaks.clone(),
                    peaks_used: used.len(),
                }));
            }
        }
        if self.peaks.len() >= c.max_peaks {
            let n = amps.len().saturating_sub(3);
            return Some(RelayStatus::Failed(RelayFailure::NoConvergence {
                peaks: self.peaks.len(),
                last_amplitudes_deg: amps[n..].to_vec(),
            }));
        }
        None
    }
}

/// A P-only loop's oscillation, judged from its error trace.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Oscillation {
    /// Geometric mean of the ratio of successive peak amplitudes (half-waves); 1 means
    /// sustained oscillation, below 1 damped, above 1 growing.
    pub ratio: f64,
    /// Oscillation period, in seconds: twice the mean spacing of successive peaks.
    pub period_s: f64,
    /// The peaks used: (time s, |error| deg).
    pub peaks: Vec<(f64, f64)>,
}

/// Analyse the error `e = r − y` of a P-only loop after a set-point step.
///
/// The trace is cut into half-waves at the sign changes of `e`; each half-wave's peak is
/// its largest `|e|`. Peaks below `min_peak_deg` (the encoder's resolution) end the
/// analysis, and the first peak is skipped (it holds the step itself). The ratio is
/// `exp(slope)` of a least-squares line through `ln|peak|` against the peak index, the
/// geometric mean of successive ratios, which averages out the encoder's 1° steps far
/// better than the ratio of two peaks. Returns `None` with fewer than three peaks (a
/// loop this damped is well below its ultimate gain), or when the peaks are not evenly
/// spaced (coefficient of variation of their spacing above 30 %: noise, not a cycle).
pub fn analyse_oscillation(t_s: &[f64], e_deg: &[f64], min_peak_deg: f64) -> Option<Oscillation> {
    let mut peaks: Vec<(f64, f64)> = Vec::new();
    let mut best: Option<(f64, f64)> = None;
    let mut sign = 0.0f64;
    for (&t, &e) in t_s.iter().zip(e_deg) {
        let s = if e > 0.0 {
            1.0
        } else if e < 0.0 {
            -1.0
        } else {
            0.0
        };
        if s != 0.0 && s != sign {
            if let Some(p) = best.take() {
                peaks.push(p);
            }
            sign = s;
        }
        if s != 0.0 && best.is_none_or(|(_, b)| e.abs() > b) {
            best = Some((t, e.abs()));
        }
    }
    // The last half-wave is still open: its peak may not have come yet.
    let peaks: Vec<(f64, f64)> = peaks
        .into_iter()
        .skip(1)
        .take_while(|&(_, a)| a >= min_peak_deg)
        .collect();
    if peaks.len() < 3 {
        return None;
    }
    // An oscillation has evenly spaced peaks; measurement noise does not. Spacings whose
    // coefficient of variation exceeds 30 % are not an oscillation to judge.
    let gaps: Vec<f64> = peaks.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let mean_gap = gaps.iter().sum::<f64>() / gaps.len() as f64;
    let var_gap = gaps.iter().map(|g| (g - mean_gap).powi(2)).sum::<f64>() / gaps.len() as f64;
    if mean_gap <= 0.0 || var_gap.sqrt() > 0.3 * mean_gap {
        return None;
    }
    let n = peaks.len() as f64;
    let xs: Vec<f64> = (0..peaks.len()).map(|i| i as f64).collect();
    let ys: Vec<f64> = peaks.iter().map(|&(_, a)| a.ln()).collect();
    let mx = xs.iter().sum::<f64>() / n;
    // Σ(x − x̄)(y − ȳ) = Σ(x − x̄)·y, as Σ(x − x̄) = 0.
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * y).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let slope = sxy / sxx;
    let span = peaks[peaks.len() - 1].0 - peaks[0].0;
    Some(Oscillation {
        ratio: slope.exp(),
        period_s: 2.0 * span / (n - 1.0),
        peaks,
    })
}

/// When the error passes the relay's threshold `thr` (below it while `high`, above it
/// while low): in the interval from `prev` to `now` (interpolated), or in the next one
/// (extrapolated), each a (time s, error deg); `None`: not within one sample. Without
/// interpolation, now if it has passed.
fn crossing(
    prev: Option<(f64, f64)>,
    now: (f64, f64),
    thr: f64,
    high: bool,
    interpolate: bool,
) -> Option<f64> {
    let (t_s, e) = now;
    let passed = |x: f64| if high { x < thr } else { x > thr };
    match prev {
        Some((tp, ep)) if interpolate && t_s > tp => {
            let dt = t_s - tp;
            if passed(e) && !passed(ep) {
                Some(tp + dt * (ep - thr) / (ep - e))
            } else if !passed(e) && e != ep {
                let t_c = t_s + dt * (thr - e) / (e - ep);
                (t_c > t_s && t_c < t_s + dt).then_some(t_c)
            } else if passed(e) {
                Some(t_s)
            } else {
                None
            }
        }
        _ => passed(e).then_some(t_s),
    }
}

/// Whether the relay switches in the coming interval of `dt_s`, and the fraction of it
/// still on the old side. The switch happens half a sample after the crossing (a ZOH's
/// delay), inside the coming interval as a duty-averaged output, or now if that moment
/// has passed.
fn switch_timing(crossing_s: Option<f64>, t_s: f64, dt_s: f64, interpolate: bool) -> (bool, f64) {
    match crossing_s {
        Some(t_c) if interpolate && dt_s > 0.0 => {
            let t_sw = t_c + 0.5 * dt_s;
            if t_sw <= t_s {
                (true, 0.0)
            } else if t_sw < t_s + dt_s {
                (true, (t_sw - t_s) / dt_s)
            } else {
                (false, 1.0)
            }
        }
        Some(_) => (true, 0.0),
        None => (false, 1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sine of amplitude `a` and period `tu` around the set-point 0, sampled at 20 ms.
    fn feed_sine(tuner: &mut RelayTuner, a: f64, tu: f64, until_s: f64) -> RelayStatus {
        let mut status = RelayStatus::Running;
        let mut k = 0;
        loop {
            let t = k as f64 * 0.02;
            if t > until_s {
                return status;
            }
            // The plant lags the relay by a quarter period: a sine in phase with -sin.
            let y = a * (2.0 * std::f64::consts::PI * t / tu).sin();
            let (_, s) = tuner.update(t, y);
            status = s;
            if status != RelayStatus::Running {
                return status;
            }
            k += 1;
        }
    }

    #[test]
    fn relay_on_a_steady_sine_gives_ku_from_half_peak_to_peak() {
        let mut r = RelayTuner::new(RelayConfig::default(), 0.0).unwrap();
        // a = 10°, Tu = 0.16 s (8 samples, so that the peaks fall on samples):
        // Ku = 4·40/(π·10) = 5.0930 %/deg.
        let status = feed_sine(&mut r, 10.0, 0.16, 10.0);
        let RelayStatus::Converged(res) = status else {
            panic!("{status:?}")
        };
        assert!(
            (res.amplitude_deg - 10.0).abs() < 1e-9,
            "{}",
            res.amplitude_deg
        );
        assert!((res.ku_pct_per_deg - 5.092958).abs() < 1e-5);
        assert!((res.tu_s - 0.16).abs() < 1e-9, "{}", res.tu_s);
        // Two cycles ignored (4 peaks), then 5 used.
        assert_eq!(res.peaks_used, 5);
        assert_eq!(res.peaks.len(), 9);
    }

    #[test]
    fn relay_gives_up_on_a_growing_oscillation() {
        let mut r = RelayTuner::new(RelayConfig::default(), 0.0).unwrap();
        let mut status = RelayStatus::Running;
        for k in 0..5000 {
            let t = k as f64 * 0.02;
            // Amplitude grows 20 % per cycle, from 5° (so that the growth between successive
            // amplitudes is more than the half-degree the encoder's resolution forgives).
            let y = 5.0 * 1.2f64.powf(t / 0.2) * (2.0 * std::f64::consts::PI * t / 0.2).sin();
            status = r.update(t, y).1;
            if status != RelayStatus::Running {
                break;
            }
        }
        match status {
            RelayStatus::Failed(RelayFailure::NoConvergence { peaks, .. }) => assert_eq!(peaks, 20),
            RelayStatus::Failed(RelayFailure::Excursion { limit_deg, .. }) => {
                assert_eq!(limit_deg, 90.0)
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn relay_reports_excursion_and_no_oscillation() {
        let mut r = RelayTuner::new(RelayConfig::default(), 0.0).unwrap();
        let (u, s) = r.update(0.0, 120.0);
        assert_eq!(u, 0.0);
        let RelayStatus::Failed(f) = s else { panic!() };
        assert!(f.to_string().contains("120.0°"), "{f}");

        let mut r = RelayTuner::new(RelayConfig::default(), 50.0).unwrap();
        let mut last = RelayStatus::Running;
        for k in 0..400 {
            // A motor that never moves: the relay stays high.
            last = r.update(k as f64 * 0.02, 0.0).1;
            if last != RelayStatus::Running {
                break;
            }
        }
        let RelayStatus::Failed(f) = last else {
            panic!()
        };
        assert!(matches!(f, RelayFailure::NoOscillation { .. }));
        assert!(f.to_string().contains("does not oscillate"));
    }

    #[test]
    fn relay_settings_are_checked() {
        let bad = RelayConfig {
            amplitude_pct: 0.0,
            ..RelayConfig::default()
        };
        assert_eq!(bad.validate(), Err(RelayConfigError::Amplitude(0.0)));
        let bad = RelayConfig {
            amplitude_pct: 80.0,
            bias_pct: 30.0,
            ..RelayConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    /// Each setting at its boundary: the last value accepted and the first refused.
    #[test]
    fn relay_settings_are_checked_at_each_boundary() {
        let with = |f: &dyn Fn(&mut RelayConfig)| {
            let mut c = RelayConfig::default();
            f(&mut c);
            c.validate()
        };
        // Amplitude in 1..=100 %.
        assert_eq!(with(&|c| c.amplitude_pct = 1.0), Ok(()));
        assert_eq!(with(&|c| c.amplitude_pct = 100.0), Ok(()));
        for d in [0.999, 100.001, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(
                    with(&|c| c.amplitude_pct = d),
                    Err(RelayConfigError::Amplitude(_))
                ),
                "{d}"
            );
        }
        // |bias| + amplitude <= 100 %, either sign of the bias.
        let bias = |b: f64| with(&|c| c.bias_pct = b);
        assert_eq!(bias(60.0), Ok(()));
        assert_eq!(bias(-60.0), Ok(()));
        for b in [60.5, -60.5, 200.0, f64::NAN] {
            assert!(matches!(bias(b), Err(RelayConfigError::Bias { .. })), "{b}");
        }
        // Hysteresis >= 0 and finite.
        assert_eq!(with(&|c| c.hysteresis_deg = 0.0), Ok(()));
        for h in [-0.1, f64::INFINITY, f64::NAN] {
            assert!(
                matches!(
                    with(&|c| c.hysteresis_deg = h),
                    Err(RelayConfigError::Hysteresis(_))
                ),
                "{h}"
            );
        }
        // The excursion limit above the hysteresis, finite.
        let exc = |h: f64, e: f64| {
            with(&|c| {
                c.hysteresis_deg = h;
                c.excursion_limit_deg = e;
            })
        };
        assert_eq!(exc(2.0, 2.001), Ok(()));
        for (h, e) in [
            (2.0, 2.0),
            (2.0, 1.0),
            (0.0, f64::INFINITY),
            (0.0, f64::NAN),
        ] {
            assert!(
                matches!(exc(h, e), Err(RelayConfigError::Excursion(_))),
                "{h} {e}"
            );
        }
        // Tolerance in (0, 1).
        assert_eq!(with(&|c| c.tolerance = 1e-9), Ok(()));
        assert_eq!(with(&|c| c.tolerance = 0.999), Ok(()));
        for t in [0.0, 1.0, -0.1, f64::NAN] {
            assert!(
                matches!(
                    with(&|c| c.tolerance = t),
                    Err(RelayConfigError::Tolerance(_))
                ),
                "{t}"
            );
        }
        // max_peaks >= 2·ignore_cycles + 5: with 3 ignored cycles, 11.
        let peaks = |ignore: usize, max: usize| {
            with(&|c| {
                c.ignore_cycles = ignore;
                c.max_peaks = max;
            })
        };
        assert_eq!(peaks(3, 11), Ok(()));
        assert_eq!(
            peaks(3, 10),
            Err(RelayConfigError::MaxPeaks { min: 11, got: 10 })
        );
        assert_eq!(peaks(0, 5), Ok(()));
        assert_eq!(
            peaks(0, 4),
            Err(RelayConfigError::MaxPeaks { min: 5, got: 4 })
        );
        // Resolution >= 0 and finite.
        assert_eq!(with(&|c| c.resolution_deg = 0.0), Ok(()));
        for r in [-0.1, f64::INFINITY, f64::NAN] {
            assert!(
                matches!(
                    with(&|c| c.resolution_deg = r),
                    Err(RelayConfigError::Resolution(_))
                ),
                "{r}"
            );
        }
        // The switch time-out positive and finite.
        assert_eq!(with(&|c| c.switch_timeout_s = 1e-3), Ok(()));
        for s in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            assert!(
                matches!(
                    with(&|c| c.switch_timeout_s = s),
                    Err(RelayConfigError::Timeout(_))
                ),
                "{s}"
            );
        }
    }

    /// A relay test fed `errors` (set-point 0, so the angle is −e), one per 20 ms:
    /// the outputs it returned.
    fn outputs(config: RelayConfig, errors: &[f64]) -> (RelayTuner, Vec<f64>) {
        let mut r = RelayTuner::new(config, 0.0).expect("valid");
        let u = errors
            .iter()
            .enumerate()
            .map(|(k, &e)| r.update(k as f64 * 0.02, -e).0)
            .collect();
        (r, u)
    }

    #[test]
    fn the_tuner_keeps_its_settings_and_shows_its_peaks() {
        let config = RelayConfig {
            amplitude_pct: 30.0,
            hysteresis_deg: 1.5,
            ..RelayConfig::default()
        };
        let mut r = RelayTuner::new(config, 0.0).expect("valid");
        assert_eq!(r.config(), &config);
        assert!(r.peaks().is_empty());
        let RelayStatus::Converged(res) = feed_sine(&mut r, 10.0, 0.16, 10.0) else {
            panic!("no convergence")
        };
        assert_eq!(r.peaks(), &res.peaks[..]);
        assert_eq!(r.peaks().len(), 9);
    }

    /// The first sample starts the relay on the side its error asks for, an error of
    /// exactly 0 on the high side; bias u0 = 10 % and d = 40 %.
    #[test]
    fn the_first_sample_starts_on_the_errors_side() {
        let c = RelayConfig {
            bias_pct: 10.0,
            ..RelayConfig::default()
        };
        assert_eq!(outputs(c, &[3.0]).1, [50.0]);
        assert_eq!(outputs(c, &[0.0]).1, [50.0]);
        assert_eq!(outputs(c, &[-3.0]).1, [-30.0]);
    }

    /// An error of exactly the excursion limit is still inside it.
    #[test]
    fn the_excursion_limit_is_inclusive() {
        let c = RelayConfig::default();
        let (r, u) = outputs(c, &[90.0]);
        assert_eq!(u, [40.0]);
        assert!(r.done.is_none());
        let mut r = RelayTuner::new(c, 0.0).expect("valid");
        let (u, status) = r.update(0.0, -90.5);
        assert_eq!(u, 0.0);
        assert!(matches!(
            status,
            RelayStatus::Failed(RelayFailure::Excursion { excursion_deg, .. }) if excursion_deg == 90.5
        ));
    }

    /// Without interpolation, the relay switches at the first sample past ±ε: high until e
    /// falls below −2°, low until it rises above +2°.
    #[test]
    fn hysteresis_switches_past_minus_and_plus_epsilon() {
        let c = RelayConfig {
            hysteresis_deg: 2.0,
            interpolate: false,
            ..RelayConfig::default()
        };
        let e = [5.0, 3.0, 1.0, -1.0, -2.0, -2.1, -1.0, 1.0, 2.0, 2.1];
        let u = outputs(c, &e).1;
        assert_eq!(
            u,
            [
                40.0, 40.0, 40.0, 40.0, 40.0, -40.0, -40.0, -40.0, -40.0, 40.0
            ]
        );
    }

    /// With interpolation the switch comes half a sample after the crossing, as a duty
    /// within the interval: e = 0.4° at 20 ms and −0.1° at 40 ms cross 0 at 36 ms; the
    /// switch at 46 ms leaves 6 of the 20 ms high, u = 0.3·40 − 0.7·40 = −16 %.
    #[test]
    fn an_interpolated_switch_is_a_duty_within_the_sample() {
        let u = outputs(RelayConfig::default(), &[1.0, 0.4, -0.1, -0.5]).1;
        assert_eq!(u.len(), 4);
        assert_eq!(u[0], 40.0);
        // 0.4° at 20 ms, extrapolated from 1°, would cross at 33.3 ms: a switch at
        // 43.3 ms, after the coming interval.
        assert_eq!(u[1], 40.0);
        assert!((u[2] + 16.0).abs() < 1e-9, "{}", u[2]);
        assert_eq!(u[3], -40.0);
    }

    /// The relay gives up when it has not switched for more than the time-out, counted
    /// from its last switch (here its start at 1 s): exactly 1 s is still waiting.
    #[test]
    fn no_switch_for_longer_than_the_time_out_is_no_oscillation() {
        let c = RelayConfig {
            switch_timeout_s: 1.0,
            ..RelayConfig::default()
        };
        let mut r = RelayTuner::new(c, 0.0).expect("valid");
        for t in [1.0, 1.25, 1.5, 1.75, 2.0] {
            assert_eq!(r.update(t, -1.0), (40.0, RelayStatus::Running), "{t}");
        }
        let (u, status) = r.update(2.25, -1.0);
        assert_eq!(u, 0.0);
        assert_eq!(
            status,
            RelayStatus::Failed(RelayFailure::NoOscillation { waited_s: 1.25 })
        );
    }

    /// A tuner that has seen `peaks` (alternating, each a half-amplitude `a_k` from the
    /// last: p_k = p_{k−1} ∓ 2·a_k, the first at +10°), 0.1 s apart unless `t_s` says.
    fn judged(config: RelayConfig, halves: &[f64], t_s: Option<&[f64]>) -> Option<RelayStatus> {
        let mut r = RelayTuner::new(config, 0.0).expect("valid");
        let mut p = 10.0;
        let mut angles = vec![p];
        for (k, a) in halves.iter().enumerate() {
            p += if k % 2 == 0 { -2.0 * a } else { 2.0 * a };
            angles.push(p);
        }
        r.peaks = angles
            .iter()
            .enumerate()
            .map(|(k, &angle_deg)| Peak {
                t_s: t_s.map_or(k as f64 * 0.1, |t| t[k]),
                angle_deg,
                is_max: k % 2 == 0,
            })
            .collect();
        r.judge()
    }

    fn converged(status: Option<RelayStatus>) -> RelayResult {
        match status {
            Some(RelayStatus::Converged(res)) => res,
            other => panic!("not converged: {other:?}"),
        }
    }

    /// Convergence is judged on the last three half-amplitudes of the peaks after the
    /// ignored cycles (two peaks each), within the tolerance of their mean or half the
    /// resolution, whichever is larger; Tu is the mean of the periods between same-kind
    /// peaks, and Ku = 4d/(πa).
    #[test]
    fn convergence_is_judged_on_the_last_three_amplitudes() {
        let exact = RelayConfig {
            ignore_cycles: 0,
            resolution_deg: 0.0,
            ..RelayConfig::default()
        };
        // Five peaks, amplitudes 12, 10, 10, 10: converged on the last three, a = 10°.
        // Same-kind periods 0.2, 0.25, 0.25 s (peaks at 0, 0.1, 0.2, 0.35, 0.45 s).
        let res = converged(judged(
            exact,
            &[12.0, 10.0, 10.0, 10.0],
            Some(&[0.0, 0.1, 0.2, 0.35, 0.45]),
        ));
        assert_eq!(res.amplitude_deg, 10.0);
        assert!((res.ku_pct_per_deg - 160.0 / (std::f64::consts::PI * 10.0)).abs() < 1e-12);
        assert!((res.tu_s - 0.7 / 3.0).abs() < 1e-12, "{}", res.tu_s);
        assert_eq!(res.peaks_used, 5);
        // Four peaks are too few.
        assert_eq!(judged(exact, &[10.0, 10.0, 10.0], None), None);
        // Seven peaks, converging only on the last three of six amplitudes.
        let res = converged(judged(exact, &[14.0, 13.0, 12.0, 10.0, 10.0, 10.0], None));
        assert_eq!(res.amplitude_deg, 10.0);
        assert_eq!(res.peaks_used, 7);
        // A cycle of no amplitude is no cycle.
        assert_eq!(judged(exact, &[0.0, 0.0, 0.0, 0.0], None), None);
        // Spread 0.4° within 5 % of the mean 10.13°, 0.6° not within 5 % of 10.2°.
        let res = converged(judged(exact, &[10.0, 10.0, 10.4, 10.0], None));
        assert!((res.amplitude_deg - 30.4 / 3.0).abs() < 1e-12);
        assert_eq!(judged(exact, &[10.0, 10.0, 10.6, 10.0], None), None);
        // Half the resolution when the tolerance allows less: a 2° encoder forgives 1°.
        let coarse = RelayConfig {
            resolution_deg: 2.0,
            tolerance: 0.001,
            ..exact
        };
        converged(judged(coarse, &[10.0, 10.0, 11.0, 10.0], None));
        assert_eq!(judged(coarse, &[10.0, 10.0, 11.2, 10.0], None), None);
    }

    /// Two peaks per ignored cycle are left out; the test gives up at `max_peaks` with
    /// the last three amplitudes.
    #[test]
    fn ignored_cycles_and_the_peak_limit() {
        let one = RelayConfig {
            ignore_cycles: 1,
            resolution_deg: 0.0,
            ..RelayConfig::default()
        };
        // Peaks 0 and 1 ignored: amplitudes from peak 2 on.
        let res = converged(judged(one, &[30.0, 20.0, 10.0, 10.0, 10.0, 10.0], None));
        assert_eq!(res.peaks_used, 5);
        assert_eq!(res.peaks.len(), 7);
        assert_eq!(res.amplitude_deg, 10.0);
        // With three ignored cycles, these seven peaks are not enough.
        let three = RelayConfig {
            ignore_cycles: 3,
            max_peaks: 11,
            ..one
        };
        assert_eq!(
            judged(three, &[30.0, 20.0, 10.0, 10.0, 10.0, 10.0], None),
            None
        );
        // Eleven peaks that never settle: given up, with the last three amplitudes.
        let growing = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0, 18.0, 19.0];
        assert_eq!(
            judged(three, &growing, None),
            Some(RelayStatus::Failed(RelayFailure::NoConvergence {
                peaks: 11,
                last_amplitudes_deg: vec![17.0, 18.0, 19.0],
            }))
        );
        assert_eq!(judged(three, &growing[..9], None), None);
    }

    /// A half-wave runs from one sign change of e to the next: an error that touches 0
    /// and turns back (the 1° encoder reads exact zeros) is still one half-wave.
    #[test]
    fn an_error_that_touches_zero_is_no_sign_change() {
        let lobe = [5.0, 10.0, 6.0, 0.0, 6.0, 9.0, 5.0];
        let e: Vec<f64> = (0..10)
            .flat_map(|k| {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                lobe.iter().map(move |v| sign * v)
            })
            .collect();
        let t: Vec<f64> = (0..e.len()).map(|k| k as f64 * 0.01).collect();
        let o = analyse_oscillation(&t, &e, 0.5).expect("an oscillation");
        // Peaks of 10° every 7 samples: the first skipped, the open last one not counted.
        assert_eq!(o.peaks.len(), 8);
        assert!((o.ratio - 1.0).abs() < 1e-12, "{}", o.ratio);
        assert!((o.period_s - 0.14).abs() < 1e-12, "{}", o.period_s);
        assert!((o.peaks[0].0 - 0.08).abs() < 1e-12, "{:?}", o.peaks[0]);
    }

    /// Half-waves of `lens` samples each (1/64 s apart from `t0_s`), alternating in sign
    /// from +, each starting at its 10° peak (flat for two samples) and falling.
    fn half_waves(t0_s: f64, lens: &[usize]) -> (Vec<f64>, Vec<f64>) {
        let mut e = Vec::new();
        for (k, &len) in lens.iter().enumerate() {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            e.extend((0..len).map(|i| sign * if i < 2 { 10.0 } else { 10.0 / i as f64 }));
        }
        let t = (0..e.len()).map(|k| t0_s + k as f64 / 64.0).collect();
        (t, e)
    }

    /// Three peaks (after the first, skipped) are enough; a flat peak is timed at its
    /// first sample.
    #[test]
    fn three_peaks_are_enough_and_a_flat_one_is_timed_at_its_start() {
        let (t, e) = half_waves(0.0, &[8; 5]);
        let o = analyse_oscillation(&t, &e, 0.5).expect("three peaks");
        let times: Vec<f64> = o.peaks.iter().map(|p| p.0).collect();
        assert_eq!(times, [0.125, 0.25, 0.375]);
        assert_eq!(o.ratio, 1.0);
        assert_eq!(o.period_s, 0.25);
        let (t, e) = half_waves(0.0, &[8; 4]);
        assert_eq!(analyse_oscillation(&t, &e, 0.5), None);
    }

    /// Peaks whose spacing varies by more than 30 % (coefficient of variation) are no
    /// oscillation; exactly 30 % still is. Gaps alternate 13/64 and 7/64 s (30 %), or
    /// 14/64 and 6/64 s (40 %), from t = 100 s.
    #[test]
    fn unevenly_spaced_peaks_are_no_oscillation() {
        let lens = |a: usize, b: usize| [a, a, b, a, b, a, b, a, b];
        let (t, e) = half_waves(100.0, &lens(13, 7));
        let o = analyse_oscillation(&t, &e, 0.5).expect("30 % is within");
        assert_eq!(o.peaks.len(), 7);
        assert_eq!(o.period_s, 2.0 * 60.0 / 64.0 / 6.0);
        let (t, e) = half_waves(100.0, &lens(14, 6));
        assert_eq!(analyse_oscillation(&t, &e, 0.5), None);
        // Evenly spaced, the same peaks are an oscillation.
        let (t, e) = half_waves(100.0, &[10; 9]);
        assert!(analyse_oscillation(&t, &e, 0.5).is_some());
    }

    /// When the error passes the threshold: interpolated inside the last interval,
    /// extrapolated inside the next, or now. Samples 0.25 s apart (exact in binary).
    #[test]
    fn crossings_are_interpolated_or_extrapolated_within_one_sample() {
        // High: passed below thr. 1 → −1 crosses 0 half-way; 1.5 → −1.5 crosses −0.5 at 2/3.
        assert_eq!(
            crossing(Some((0.0, 1.0)), (0.25, -1.0), 0.0, true, true),
            Some(0.125)
        );
        assert_eq!(
            crossing(Some((0.0, 1.5)), (0.25, -1.5), -0.5, true, true),
            Some(0.5 / 3.0)
        );
        // Low: passed above thr = 0.5; 0 → 1 crosses it half-way.
        assert_eq!(
            crossing(Some((0.0, 0.0)), (0.25, 1.0), 0.5, false, true),
            Some(0.125)
        );
        // Not yet: 2.5 → 1 reaches 0 two thirds into the next interval; 2 → 1 at its end,
        // which is the next sample's business; 1 → 2 goes away; a flat error never does.
        let t = crossing(Some((0.0, 2.5)), (0.25, 1.0), 0.0, true, true).expect("next interval");
        assert!((t - (0.25 + 0.25 / 1.5)).abs() < 1e-12, "{t}");
        assert_eq!(
            crossing(Some((0.0, 2.0)), (0.25, 1.0), 0.0, true, true),
            None
        );
        assert_eq!(
            crossing(Some((0.0, 1.0)), (0.25, 2.0), 0.0, true, true),
            None
        );
        assert_eq!(
            crossing(Some((0.0, 1.0)), (0.25, 1.0), 0.0, true, true),
            None
        );
        // An error exactly at the threshold has not passed it, on either side.
        assert_eq!(
            crossing(Some((0.0, 1.0)), (0.25, 0.0), 0.0, true, true),
            None
        );
        assert_eq!(
            crossing(Some((0.0, 0.0)), (0.25, 0.5), 0.5, false, true),
            None
        );
        // Past already (both samples beyond), or no interval to interpolate in: now.
        assert_eq!(
            crossing(Some((0.0, -1.0)), (0.25, -2.0), 0.0, true, true),
            Some(0.25)
        );
        assert_eq!(
            crossing(Some((0.25, 1.0)), (0.25, -1.0), 0.0, true, true),
            Some(0.25)
        );
        assert_eq!(crossing(None, (0.25, -1.0), 0.0, true, true), Some(0.25));
        assert_eq!(crossing(None, (0.25, 1.0), 0.0, true, true), None);
        // Without interpolation: the sample past it, never before.
        assert_eq!(
            crossing(Some((0.0, 1.0)), (0.25, -1.0), 0.0, true, false),
            Some(0.25)
        );
        assert_eq!(
            crossing(Some((0.0, 2.5)), (0.25, 1.0), 0.0, true, false),
            None
        );
    }

    /// The switch half a sample after the crossing: now if that has passed, as a duty
    /// within the coming interval, or not in it.
    #[test]
    fn the_switch_comes_half_a_sample_after_the_crossing() {
        let dt = 0.25;
        assert_eq!(switch_timing(Some(0.125), 0.25, dt, true), (true, 0.0));
        assert_eq!(switch_timing(Some(0.0625), 0.25, dt, true), (true, 0.0));
        assert_eq!(switch_timing(Some(0.1875), 0.25, dt, true), (true, 0.25));
        assert_eq!(switch_timing(Some(0.3125), 0.25, dt, true), (true, 0.75));
        assert_eq!(switch_timing(Some(0.375), 0.25, dt, true), (false, 1.0));
        // No interval (the first sample), or no interpolation: now.
        assert_eq!(switch_timing(Some(0.1875), 0.25, 0.0, true), (true, 0.0));
        assert_eq!(switch_timing(Some(0.3), 0.25, 0.0, true), (true, 0.0));
        assert_eq!(switch_timing(Some(0.3125), 0.25, dt, false), (true, 0.0));
        assert_eq!(switch_timing(None, 0.25, dt, true), (false, 1.0));
    }

    /// A peak is the first sample of a flat extreme (the 1° encoder makes them flat).
    #[test]
    fn a_flat_peak_is_timed_at_its_first_sample() {
        let c = RelayConfig {
            interpolate: false,
            ..RelayConfig::default()
        };
        // Angle −e: down to −3° (two samples), back up, through 0; up to +3° (two samples).
        let e = [1.0, 3.0, 3.0, 2.0, -1.0, -3.0, -3.0, -2.0, 1.0];
        let (r, _) = outputs(c, &e);
        let p = r.peaks();
        assert_eq!(p.len(), 2, "{p:?}");
        assert_eq!((p[0].t_s, p[0].angle_deg, p[0].is_max), (0.02, -3.0, false));
        assert_eq!((p[1].t_s, p[1].angle_deg, p[1].is_max), (0.1, 3.0, true));
    }

    #[test]
    fn oscillation_ratio_of_a_damped_and_a_sustained_wave() {
        let t: Vec<f64> = (0..500).map(|k| k as f64 * 0.01).collect();
        // Half-wave ratio 0.8: amplitude × 0.8 every half period of 0.5 s.
        let damped: Vec<f64> = t
            .iter()
            .map(|&t| 20.0 * 0.8f64.powf(t / 0.25) * (2.0 * std::f64::consts::PI * t / 0.5).cos())
            .collect();
        let o = analyse_oscillation(&t, &damped, 0.5).unwrap();
        assert!((o.ratio - 0.8).abs() < 0.02, "{}", o.ratio);
        assert!((o.period_s - 0.5).abs() < 0.02, "{}", o.period_s);
        let sustained: Vec<f64> = t
            .iter()
            .map(|&t| 20.0 * (2.0 * std::f64::consts::PI * t / 0.5).cos())
            .collect();
        let o = analyse_oscillation(&t, &sustained, 0.5).unwrap();
        assert!((o.ratio - 1.0).abs() < 1e-3, "{}", o.ratio);
        // A heavily damped response has too few peaks to judge.
        let dead: Vec<f64> = t.iter().map(|&t| 20.0 * (-5.0 * t).exp()).collect();
        assert!(analyse_oscillation(&t, &dead, 0.5).is_none());
    }
}
