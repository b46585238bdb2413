//! Lab 2's manual Ziegler–Nichols method, automated: a P-only position loop whose gain is
//! raised geometrically, each level judged by the ratio of successive peak amplitudes
//! after a small set-point step, until the oscillation is sustained; the bracket between
//! the last damped and the first growing level is then refined by bisection.
//!
//! Time: the P-only loop needs no sampling interval; the peaks, their amplitudes and Tu
//! are timed with each sample's measured time (`Tick::t_s`, the wall clock on a brick).

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::{Actuation, Experiment, ExperimentError, ExperimentKind, Flow, Tick};
use super::{ExperimentResults, UltimateGain, ZnSearchResults};
use crate::backend::{OutputCommand, Port};
use crate::control::relay::analyse_oscillation;

/// Settings of the oscillation search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ZnSearchConfig {
    /// The first gain tried, in % per degree.
    pub kp_start: f64,
    /// Each level multiplies the gain by this until the loop stops being damped.
    pub factor: f64,
    /// Set-point step that excites each level, in degrees (small, so the PWM stays
    /// unsaturated near Ku).
    pub step_deg: f64,
    /// How long each level is watched, in seconds.
    pub level_s: f64,
    /// A level ends early as growing when the error exceeds this, in degrees.
    pub excursion_deg: f64,
    /// Sustained oscillation: the successive-peak ratio within [1 − band, 1 + band].
    pub band: f64,
    /// Stop refining when the bracket's gains are within this ratio.
    pub bracket_ratio: f64,
    /// Give up after this many levels.
    pub max_levels: usize,
}

impl Default for ZnSearchConfig {
    fn default() -> Self {
        ZnSearchConfig {
            kp_start: 0.5,
            factor: 1.3,
            step_deg: 15.0,
            level_s: 3.0,
            excursion_deg: 60.0,
            band: 0.05,
            bracket_ratio: 1.02,
            max_levels: 30,
        }
    }
}

/// How a level behaved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Damped,
    Sustained,
    Growing,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(match self {
            Verdict::Damped => "damped",
            Verdict::Sustained => "sustained",
            Verdict::Growing => "growing",
        })
    }
}

/// One level tried.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Level {
    pub kp: f64,
    /// Successive-peak amplitude ratio (None: too few peaks, strongly damped).
    pub ratio: Option<f64>,
    pub period_s: Option<f64>,
    pub verdict: Verdict,
    /// Whether the PWM hit ±100 % during the level (the judgement is then less sure).
    pub saturated: bool,
}

#[derive(Debug, Clone)]
enum Phase {
    /// Bring the motor to rest at the set-point with a safe gain.
    Settle {
        since_s: f64,
        quiet_since_s: Option<f64>,
    },
    /// Watch a level after its set-point step.
    Watch { kp: f64, since_s: f64 },
}

/// The oscillation search as an experiment.
#[derive(Debug, Clone)]
pub struct ZnSearchExperiment {
    port: Port,
    config: ZnSearchConfig,
    phase: Phase,
    setpoint_deg: f64,
    next_kp: f64,
    samples: Vec<(f64, f64)>,
    saturated: bool,
    levels: Vec<Level>,
    result: Option<(f64, f64)>,
}

impl ZnSearchExperiment {
    pub fn new(port: Port, config: ZnSearchConfig) -> Result<ZnSearchExperiment, ExperimentError> {
        let bad = |name, why: &str| ExperimentError::BadParameter {
            name,
            why: why.to_string(),
        };
        if !(config.kp_start.is_finite() && config.kp_start > 0.0) {
            return Err(bad("kp-start", "must be a positive gain in %/deg"));
        }
        if !(config.factor.is_finite() && config.factor > 1.0) {
            return Err(bad("factor", "must be above 1"));
        }
        if !(config.step_deg.is_finite() && config.step_deg >= 3.0) {
            return Err(bad(
                "step",
                "must be at least 3° to rise above the encoder's 1°",
            ));
        }
        if !(config.level_s.is_finite() && config.level_s > 0.0) {
            return Err(bad("level", "must be a positive time in seconds"));
        }
        if config.excursion_deg.is_nan() || config.excursion_deg <= config.step_deg {
            return Err(bad("excursion", "must be larger than the step"));
        }
        if !(config.band > 0.0 && config.band < 0.5) {
            return Err(bad("band", "must be in (0, 0.5)"));
        }
        Ok(ZnSearchExperiment {
            port,
            config,
            phase: Phase::Settle {
                since_s: 0.0,
                quiet_since_s: None,
            },
            setpoint_deg: 0.0,
            next_kp: config.kp_start,
            samples: Vec::new(),
            saturated: false,
            levels: Vec::new(),
            result: None,
        })
    }

    /// The levels tried so far.
    pub fn levels(&self) -> &[Level] {
        &self.levels
    }

    /// (Ku %/deg, Tu s) once found.
    pub fn result(&self) -> Option<(f64, f64)> {
        self.result
    }

    /// Between levels: the gain that holds the motor still, until it has been quiet
    /// (|e| ≤ 1°, |ω| < 5°/s) for 0.3 s or 3 s have passed since `since.0`; then the next
    /// level starts with a step of the set-point, and its event is "level".
    fn settle(
        &mut self,
        t_s: f64,
        since: (f64, Option<f64>),
        e: f64,
        speed_dps: f64,
    ) -> (f64, &'static str) {
        let (since_s, quiet_since_s) = since;
        let quiet = e.abs() <= 1.0 && speed_dps.abs() < 5.0;
        let quiet_since = if quiet {
            Some(quiet_since_s.unwrap_or(t_s))
        } else {
            None
        };
        let settled = quiet_since.is_some_and(|q| t_s - q >= 0.3);
        if !(settled || t_s - since_s >= 3.0) {
            self.phase = Phase::Settle {
                since_s,
                quiet_since_s: quiet_since,
            };
            return (self.safe_kp(), "");
        }
        // Start the next level with a step of the set-point.
        let kp = self.next_kp;
        self.setpoint_deg = if self.levels.len().is_multiple_of(2) {
            self.config.step_deg
        } else {
            0.0
        };
        self.samples.clear();
        self.saturated = false;
        self.phase = Phase::Watch { kp, since_s: t_s };
        (kp, "level")
    }

    /// The gain used to settle between levels: the highest damped gain so far.
    fn safe_kp(&self) -> f64 {
        self.levels
            .iter()
            .filter(|l| l.verdict == Verdict::Damped)
            .map(|l| l.kp)
            .fold(self.config.kp_start, f64::max)
    }

    /// Judge the level just watched and pick the next gain, or finish.
    fn close_level(&mut self, kp: f64) -> Result<Option<f64>, ExperimentError> {
        let c = self.config;
        let (t, e): (Vec<f64>, Vec<f64>) = self.samples.iter().copied().unzip();
        let osc = analyse_oscillation(&t, &e, 1.5);
        let aborted = e.iter().any(|x| x.abs() > c.excursion_deg);
        let ratio = osc.as_ref().map(|o| o.ratio);
        let verdict = judge(ratio, aborted, self.saturated, c.band);
        self.levels.push(Level {
            kp,
            ratio,
            period_s: osc.as_ref().map(|o| o.period_s),
            verdict,
            saturated: self.saturated,
        });
        if verdict == Verdict::Sustained {
            let tu = osc.map_or(0.0, |o| o.period_s);
            self.result = Some((kp, tu));
            return Ok(None);
        }
        let lo = self
            .levels
            .iter()
            .filter(|l| l.verdict == Verdict::Damped)
            .map(|l| l.kp)
            .fold(f64::NAN, f64::max);
        let hi = self
            .levels
            .iter()
            .filter(|l| l.verdict == Verdict::Growing)
            .map(|l| l.kp)
            .fold(f64::NAN, f64::min);
        if hi.is_nan() {
            if self.levels.len() >= c.max_levels {
                return Err(ExperimentError::Search(format!(
                    "no sustained oscillation up to Kp = {kp:.3} %/deg after {} levels",
                    self.levels.len()
                )));
            }
            return Ok(Some(kp * c.factor));
        }
        if lo.is_nan() {
            // Growing from the first level: start lower.
            return Ok(Some(kp / c.factor));
        }
        if hi / lo <= c.bracket_ratio || self.levels.len() >= c.max_levels {
            self.result = Some(self.interpolate(lo, hi));
            return Ok(None);
        }
        Ok(Some((lo * hi).sqrt()))
    }

    /// Ku where the log of the peak ratio crosses 0 between the bracket's levels (linear
    /// in ln Kp), and Tu of the level nearest to it.
    fn interpolate(&self, lo: f64, hi: f64) -> (f64, f64) {
        let find = |kp: f64| self.levels.iter().find(|l| l.kp == kp).copied();
        let (l_lo, l_hi) = (find(lo), find(hi));
        let r_lo = l_lo.and_then(|l| l.ratio).unwrap_or(0.5);
        let r_hi = l_hi.and_then(|l| l.ratio).unwrap_or(2.0).max(1.0 + 1e-6);
        let (x0, x1) = (lo.ln(), hi.ln());
        let (y0, y1) = (r_lo.ln(), r_hi.ln());
        let ku = if y1 > y0 {
            (x0 - y0 * (x1 - x0) / (y1 - y0)).exp()
        } else {
            (lo * hi).sqrt()
        };
        let tu = self
            .levels
            .iter()
            .filter_map(|l| l.period_s.map(|p| ((l.kp / ku).ln().abs(), p)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or(0.0, |(_, p)| p);
        (ku, tu)
    }
}

/// A level's verdict from its successive-peak ratio (`None`: too few peaks), whether it
/// left the excursion limit, whether its PWM saturated, and the sustained band: growing
/// when aborted; growing when saturated and not decaying (a saturated loop cycles at a
/// bounded amplitude whatever its gain, so it is not taken as the ultimate gain); damped
/// below `1 − band` (or with too few peaks); growing above `1 + band`; else sustained.
fn judge(ratio: Option<f64>, aborted: bool, saturated: bool, band: f64) -> Verdict {
    match ratio {
        _ if aborted => Verdict::Growing,
        Some(r) if saturated && r >= 1.0 - band => Verdict::Growing,
        None => Verdict::Damped,
        Some(r) if r < 1.0 - band => Verdict::Damped,
        Some(r) if r > 1.0 + band => Verdict::Growing,
        Some(_) => Verdict::Sustained,
    }
}

impl Experiment for ZnSearchExperiment {
    fn name(&self) -> ExperimentKind {
        ExperimentKind::ZnSearch
    }

    fn ports(&self) -> &[Port] {
        std::slice::from_ref(&self.port)
    }

    fn tick(&mut self, tick: &Tick<'_>, out: &mut Vec<Actuation>) -> Result<Flow, ExperimentError> {
        let r = tick.require(self.port)?;
        let c = self.config;
        let e = self.setpoint_deg - r.angle_deg;
        let mut event = "";
        let kp = match self.phase.clone() {
            Phase::Settle {
                since_s,
                quiet_since_s,
            } => {
                let (kp, level) = self.settle(tick.t_s, (since_s, quiet_since_s), e, r.speed_dps);
                event = level;
                kp
            }
            Phase::Watch { kp, since_s } => {
                self.samples.push((tick.t_s - since_s, e));
                let over = e.abs() > c.excursion_deg;
                if over || tick.t_s - since_s >= c.level_s {
                    match self.close_level(kp)? {
                        Some(next) => {
                            self.next_kp = next;
                            self.phase = Phase::Settle {
                                since_s: tick.t_s,
                                quiet_since_s: None,
                            };
                            self.safe_kp()
                        }
                        None => {
                            let mut a = Actuation::new(self.port, OutputCommand::COAST);
                            a.setpoint_deg = Some(self.setpoint_deg);
                            a.event = "found";
                            out.push(a);
                            return Ok(Flow::Done);
                        }
                    }
                } else {
                    kp
                }
            }
        };
        let e = self.setpoint_deg - r.angle_deg;
        let u = (kp * e).clamp(-100.0, 100.0);
        if u.abs() >= 100.0 {
            self.saturated = true;
        }
        let mut a = Actuation::new(self.port, OutputCommand::pwm(u.round() as i32));
        a.setpoint_deg = Some(self.setpoint_deg);
        a.gains = Some(crate::control::pid::PidGains {
            kp,
            ki: 0.0,
            kd: 0.0,
        });
        a.event = event;
        out.push(a);
        Ok(Flow::Continue)
    }

    fn params(&self) -> serde_json::Value {
        json!({ "port": self.port, "search": self.config })
    }

    fn results(&self) -> ExperimentResults {
        ExperimentResults::ZnSearch(ZnSearchResults {
            levels: self.levels.clone(),
            found: self.result.map(|(ku, tu)| UltimateGain::new(ku, tu)),
        })
    }
}

#[cfg(test)]
mod tests {
    //! The search's rules, each at its boundaries (issue 12: mutants of zn_search.rs).
    use super::*;

    fn exp() -> ZnSearchExperiment {
        ZnSearchExperiment::new(Port::A, ZnSearchConfig::default()).expect("valid")
    }

    fn level(kp: f64, ratio: Option<f64>, period_s: Option<f64>, verdict: Verdict) -> Level {
        Level {
            kp,
            ratio,
            period_s,
            verdict,
            saturated: false,
        }
    }

    /// `e(t) = 20·q^(t/(T/2))·sin(2πt/T)` at 20 ms for 3 s, T = 0.2 s: successive
    /// half-wave peaks in the ratio `q`.
    fn oscillation(q: f64) -> Vec<(f64, f64)> {
        let half = 0.1;
        (0..150)
            .map(|k| {
                let t = k as f64 * 0.02 + 0.005;
                (
                    t,
                    20.0 * q.powf(t / half) * (std::f64::consts::PI * t / half).sin(),
                )
            })
            .collect()
    }

    #[test]
    fn judge_at_the_band_edges() {
        let b = 0.05;
        // The band is closed: 0.95 and 1.05 are sustained, just outside is not.
        assert_eq!(judge(Some(1.0 - b), false, false, b), Verdict::Sustained);
        assert_eq!(judge(Some(1.0 + b), false, false, b), Verdict::Sustained);
        assert_eq!(judge(Some(0.9499), false, false, b), Verdict::Damped);
        assert_eq!(judge(Some(1.0501), false, false, b), Verdict::Growing);
        assert_eq!(judge(None, false, false, b), Verdict::Damped);
        // Aborted beats everything; saturated and not decaying (≥ 1 − band) is growing,
        // saturated and decaying is still damped.
        assert_eq!(judge(None, true, false, b), Verdict::Growing);
        assert_eq!(judge(Some(0.5), true, false, b), Verdict::Growing);
        assert_eq!(judge(Some(1.0 - b), false, true, b), Verdict::Growing);
        assert_eq!(judge(Some(0.9), false, true, b), Verdict::Damped);
        assert_eq!(Verdict::Sustained.to_string(), "sustained");
        assert_eq!(format!("{:>8}", Verdict::Damped), "  damped");
    }

    #[test]
    fn settle_waits_for_0_3_s_of_quiet_or_3_s() {
        let mut x = exp();
        // Quiet is |e| ≤ 1° and |ω| < 5°/s, both.
        assert_eq!(x.settle(1.0, (0.0, None), 1.0, 4.9), (0.5, ""));
        assert!(matches!(
            x.phase,
            Phase::Settle {
                quiet_since_s: Some(q),
                ..
            } if q == 1.0
        ));
        for (e, w) in [(1.01, 0.0), (0.0, 5.0), (2.0, 10.0), (0.0, -5.0)] {
            x.settle(1.0, (0.0, None), e, w);
            assert!(
                matches!(
                    x.phase,
                    Phase::Settle {
                        quiet_since_s: None,
                        ..
                    }
                ),
                "e {e} ω {w}"
            );
        }
        // Quiet since 1.0 s: still settling at 1.29 s, the level starts at 1.3 s with
        // the gain of the next level and the first step (an even level count: +15°).
        assert_eq!(x.settle(1.29, (0.0, Some(1.0)), 0.0, 0.0), (0.5, ""));
        assert_eq!(x.settle(1.3, (0.0, Some(1.0)), 0.0, 0.0), (0.5, "level"));
        assert!(matches!(x.phase, Phase::Watch { kp, since_s } if kp == 0.5 && since_s == 1.3));
        assert_eq!(x.setpoint_deg, 15.0);
        // Never quiet: the level starts 3 s after settling began, not before; after an
        // odd number of levels the step goes back to 0°.
        let mut x = exp();
        x.levels
            .push(level(0.5, Some(0.5), Some(0.3), Verdict::Damped));
        x.next_kp = 0.65;
        assert_eq!(x.settle(12.99, (10.0, None), 30.0, 50.0), (0.5, ""));
        assert_eq!(x.settle(13.0, (10.0, None), 30.0, 50.0), (0.65, "level"));
        assert_eq!(x.setpoint_deg, 0.0);
        assert_eq!(x.levels().len(), 1);
    }

    /// A search with every level but the last one allowed tried, all damped.
    fn at_the_last_level() -> ZnSearchExperiment {
        let mut x = exp();
        for k in 0..x.config.max_levels - 1 {
            let kp = 0.1 + 0.001 * k as f64;
            x.levels.push(level(kp, Some(0.5), None, Verdict::Damped));
        }
        x
    }

    #[test]
    fn close_level_judges_the_trace_and_picks_the_next_gain() {
        let c = ZnSearchConfig::default();
        // Damped, nothing growing yet: the gain rises by the factor.
        let mut x = exp();
        x.samples = oscillation(0.8);
        assert_eq!(x.close_level(2.0).expect("runs"), Some(2.0 * c.factor));
        let l = x.levels()[0];
        assert_eq!(l.verdict, Verdict::Damped);
        assert!((l.ratio.expect("peaks") - 0.8).abs() < 0.02, "{l:?}");
        assert!((l.period_s.expect("peaks") - 0.2).abs() < 0.01, "{l:?}");
        // Growing from the first level: the gain falls by the factor.
        let mut x = exp();
        x.samples = oscillation(1.25);
        assert_eq!(x.close_level(8.0).expect("runs"), Some(8.0 / c.factor));
        assert_eq!(x.levels()[0].verdict, Verdict::Growing);
        // Sustained: the result is this level's gain and period.
        let mut x = exp();
        x.samples = oscillation(1.0);
        assert_eq!(x.close_level(5.0).expect("runs"), None);
        let (ku, tu) = x.result().expect("found");
        assert_eq!(ku, 5.0);
        assert!((tu - 0.2).abs() < 0.01, "{tu}");
        // Saturated and not decaying is growing, not the ultimate gain.
        let mut x = exp();
        x.samples = oscillation(1.0);
        x.saturated = true;
        x.close_level(5.0).expect("runs");
        assert_eq!(x.levels()[0].verdict, Verdict::Growing);
        assert!(x.levels()[0].saturated && x.result().is_none());
        // The excursion limit (60°) is left only beyond it: an error of exactly 60° with
        // too few peaks is damped, 60.5° is growing.
        for (e, verdict) in [(60.0, Verdict::Damped), (60.5, Verdict::Growing)] {
            let mut x = exp();
            x.samples = (0..50).map(|k| (k as f64 * 0.02, e)).collect();
            x.close_level(1.0).expect("runs");
            assert_eq!(x.levels()[0].verdict, verdict, "{e}°");
        }
        // Damped at 4, growing at 6: bisect geometrically, √24.
        let mut x = exp();
        x.levels
            .push(level(4.0, Some(0.8), Some(0.21), Verdict::Damped));
        x.samples = oscillation(1.25);
        let next = x.close_level(6.0).expect("runs").expect("a next level");
        assert!((next - 24f64.sqrt()).abs() < 1e-12, "{next}");
        // A bracket within 2 %: interpolated, done. 4.05/4 = 1.0125.
        let mut x = exp();
        x.levels
            .push(level(4.0, Some(0.9), Some(0.21), Verdict::Damped));
        x.samples = oscillation(1.25);
        assert_eq!(x.close_level(4.05).expect("runs"), None);
        assert!(x.result().is_some());
        // A bracket still wide at the last level allowed: interpolated, done.
        let mut x = at_the_last_level();
        x.samples = oscillation(1.25);
        assert_eq!(x.close_level(8.0).expect("runs"), None);
        assert!(x.result().is_some());
        // Never growing by the last level: an error that says how far it went.
        let mut x = at_the_last_level();
        x.samples = oscillation(0.8);
        let e = x.close_level(9.0).expect_err("gives up");
        assert!(e.to_string().contains("Kp = 9.000"), "{e}");
    }

    #[test]
    fn interpolate_where_the_log_ratio_crosses_zero() {
        // ln Ku = ln lo − ln r_lo·(ln hi − ln lo)/(ln r_hi − ln r_lo): lo 4 at 0.9, hi 6
        // at 1.25 → Ku = 4·1.5^(ln(1/0.9)/ln(1.25/0.9)) = 4.555514; Tu of the level nearer
        // in ln Kp (4: |ln(4/4.56)| = 0.13 < |ln(6/4.56)| = 0.28).
        let mut x = exp();
        x.levels
            .push(level(4.0, Some(0.9), Some(0.21), Verdict::Damped));
        x.levels
            .push(level(6.0, Some(1.25), Some(0.19), Verdict::Growing));
        let (ku, tu) = x.interpolate(4.0, 6.0);
        let want = 4.0 * 1.5f64.powf((1.0 / 0.9f64).ln() / (1.25 / 0.9f64).ln());
        assert!((ku - want).abs() < 1e-12, "{ku} vs {want}");
        assert!((want - 4.555_514).abs() < 1e-6);
        assert_eq!(tu, 0.21);
        // Nearer the top: lo 4 at 0.5, hi 6 at 1.05 → Tu of 6.
        let mut x = exp();
        x.levels
            .push(level(4.0, Some(0.5), Some(0.21), Verdict::Damped));
        x.levels
            .push(level(6.0, Some(1.05), Some(0.19), Verdict::Growing));
        let (ku, tu) = x.interpolate(4.0, 6.0);
        let want = 4.0 * 1.5f64.powf(2f64.ln() / (1.05f64 / 0.5).ln());
        assert!((ku - want).abs() < 1e-12, "{ku} vs {want}");
        assert_eq!(tu, 0.19);
        // Levels without a ratio count as 0.5 (damped) and 2 (growing): the midpoint
        // in ln Kp; a growing ratio is at least 1 + 1e-6.
        let mut x = exp();
        x.levels.push(level(4.0, None, Some(0.21), Verdict::Damped));
        x.levels.push(level(6.0, None, None, Verdict::Growing));
        let (ku, tu) = x.interpolate(4.0, 6.0);
        assert!((ku - 24f64.sqrt()).abs() < 1e-12, "{ku}");
        assert_eq!(tu, 0.21);
        let mut x = exp();
        x.levels.push(level(4.0, Some(0.5), None, Verdict::Damped));
        x.levels.push(level(6.0, Some(0.7), None, Verdict::Growing));
        let (ku, tu) = x.interpolate(4.0, 6.0);
        let want = 4.0 * 1.5f64.powf(2f64.ln() / ((1.0 + 1e-6) / 0.5f64).ln());
        assert!((ku - want).abs() < 1e-9, "{ku} vs {want}");
        assert_eq!(tu, 0.0);
        // A ratio that does not rise from lo to hi (falls, or stays): the geometric mean.
        for r_lo in [3.0, 1.5] {
            let mut x = exp();
            x.levels.push(level(4.0, Some(r_lo), None, Verdict::Damped));
            x.levels.push(level(6.0, Some(1.5), None, Verdict::Growing));
            assert_eq!(x.interpolate(4.0, 6.0).0, 24f64.sqrt(), "r_lo {r_lo}");
        }
    }

    fn tick_at(x: &mut ZnSearchExperiment, t_s: f64, angle_deg: f64) -> Vec<Actuation> {
        let readings = [crate::experiment::Reading {
            port: Port::A,
            angle_deg,
            speed_dps: 0.0,
            actual_pwm_pct: 0.0,
            battery_v: 8.28,
            held: false,
        }];
        let mut out = Vec::new();
        x.tick(
            &Tick {
                t_s,
                dt_s: 0.02,
                sample_period_s: 0.02,
                readings: &readings,
                link_rtt_ms: None,
            },
            &mut out,
        )
        .expect("ticks");
        out
    }

    #[test]
    fn tick_drives_kp_times_the_error_and_notes_saturation() {
        // At rest on 0° the search settles (quiet) and starts the first level at 0.3 s.
        let config = ZnSearchConfig {
            kp_start: 2.0,
            ..ZnSearchConfig::default()
        };
        let mut x = ZnSearchExperiment::new(Port::A, config).expect("valid");
        for k in 0..=15 {
            tick_at(&mut x, k as f64 * 0.02, 0.0);
        }
        assert!(matches!(x.phase, Phase::Watch { kp, .. } if kp == 2.0));
        assert_eq!(x.setpoint_deg, 15.0);
        // Watching: u = kp·(set-point − angle) = 2·(15 − 5) = 20 %, with the gain logged.
        let out = tick_at(&mut x, 0.32, 5.0);
        assert_eq!(out[0].command.power_pct, 20);
        assert_eq!(out[0].gains.expect("logged").kp, 2.0);
        assert!(!x.saturated);
        // The level's samples are timed from its start (0.30 s).
        assert!((x.samples[0].0 - 0.02).abs() < 1e-12, "{:?}", x.samples);
        // 2·(15 − (−40)) = 110 → 100 %: saturated, within the 60° excursion.
        let out = tick_at(&mut x, 0.34, -40.0);
        assert_eq!(out[0].command.power_pct, 100);
        assert!(x.saturated);
        assert!(x.levels().is_empty());
        // An error of exactly 60° is within the excursion; 60.5° ends the level.
        tick_at(&mut x, 0.36, -45.0);
        assert!(x.levels().is_empty());
        tick_at(&mut x, 0.38, -45.5);
        assert_eq!(x.levels().len(), 1);
        assert_eq!(x.levels()[0].verdict, Verdict::Growing);
        // The sidecar's params are the search's settings.
        let p = x.params();
        assert_eq!(p["search"]["kp_start"], 2.0);
        assert_eq!(p["search"]["factor"], 1.3);
        assert_eq!(p["port"], "A");
    }
}
