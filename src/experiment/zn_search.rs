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
        let verdict = match ratio {
            _ if aborted => Verdict::Growing,
            // A saturated loop cycles at a bounded amplitude whatever its gain: a level
            // that saturated and did not decay is not taken as the ultimate gain.
            Some(r) if self.saturated && r >= 1.0 - c.band => Verdict::Growing,
            None => Verdict::Damped,
            Some(r) if r < 1.0 - c.band => Verdict::Damped,
            Some(r) if r > 1.0 + c.band => Verdict::Growing,
            Some(_) => Verdict::Sustained,
        };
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

impl Experiment for ZnSearchExperiment {
    fn name(&self) -> ExperimentKind {
        ExperimentKind::ZnSearch
    }

    fn ports(&self) -> Vec<Port> {
        vec![self.port]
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
