//! Paper 001 §3 and §4.2: two motors driven at the same power, first by independent
//! open loops, then with cross-coupled control (`err = count_B − count_C`,
//! `pow_B = P − K_L·err`, `pow_C = P + K_R·err`), comparing the speed difference
//! `E = Ω_R − Ω_L` (right motor C, left motor B) of the two runs.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::{Actuation, Experiment, ExperimentError, ExperimentKind, Flow, Tick};
use super::{CrossCoupledResults, ExperimentResults};
use crate::backend::{OutputCommand, Port};

/// Settings of the cross-coupled comparison.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CrossCoupledConfig {
    /// Power of both motors, in % (paper 001: 90).
    pub power_pct: f64,
    /// Length of each run, in seconds (paper 001: 1.5).
    pub run_s: f64,
    /// Pause between the runs so the motors come to rest, in seconds.
    pub rest_s: f64,
    /// Cross-coupling gains, in % per degree of count difference.
    pub k_l_pct_per_deg: f64,
    pub k_r_pct_per_deg: f64,
    /// Window over which Ω is estimated from the encoder, in seconds: Ω = Δθ/Δt over it.
    /// A 1° encoder read every 20 ms gives speeds in steps of 50 deg/s; over 100 ms the
    /// steps are 10 deg/s, small against the difference being measured.
    pub speed_window_s: f64,
}

impl Default for CrossCoupledConfig {
    fn default() -> Self {
        CrossCoupledConfig {
            power_pct: 90.0,
            run_s: 1.5,
            rest_s: 1.0,
            k_l_pct_per_deg: 1.0,
            k_r_pct_per_deg: 1.0,
            speed_window_s: 0.1,
        }
    }
}

/// The speed difference of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedDifference {
    /// RMS of E = Ω_R − Ω_L over the run, in deg/s.
    pub e_rms_dps: f64,
    /// Largest |E|, in deg/s.
    pub e_max_dps: f64,
    /// count_B − count_C at the end of the run, in degrees.
    pub final_diff_deg: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Independent,
    Rest,
    Coupled,
}

/// One run's record, in memory bounded by the speed window whatever the run's length:
/// the (t since run start, angle B, angle C) of the last window, and E's running sums.
#[derive(Debug, Clone, Default)]
struct RunTrace {
    start: Option<(f64, f64, f64)>,
    /// From the newest sample at least a window old (or the run's first, early on) to
    /// the newest.
    window: VecDeque<(f64, f64, f64)>,
    e_count: u64,
    e_sum_sq: f64,
    e_max_abs: f64,
    /// Every (t s, E deg/s), kept only for a figure (the TUI's, a log's).
    e_trace: Option<Vec<(f64, f64)>>,
}

impl RunTrace {
    fn push(&mut self, t: f64, b: f64, c: f64, window_s: f64) {
        let (t0, b0, c0) = *self.start.get_or_insert((t, b, c));
        let (t, b, c) = (t - t0, b - b0, c - c0);
        self.window.push_back((t, b, c));
        if t <= 0.0 {
            return;
        }
        // Ω over the last window (or since the start, early in the run): the newest
        // sample at least a window old, which stays at the front once the one after it
        // is too old as well.
        let old_enough = |h: &(f64, f64, f64)| t - h.0 >= window_s - 1e-9;
        while self.window.len() >= 2 && self.window.get(1).is_some_and(old_enough) {
            self.window.pop_front();
        }
        let Some(&from) = self.window.front() else {
            return;
        };
        let dt = t - from.0;
        if dt > 0.0 {
            let w_l = (b - from.1) / dt;
            let w_r = (c - from.2) / dt;
            let e = w_r - w_l;
            self.e_count += 1;
            self.e_sum_sq += e * e;
            self.e_max_abs = self.e_max_abs.max(e.abs());
            if let Some(trace) = &mut self.e_trace {
                trace.push((t, e));
            }
        }
    }

    fn summary(&self) -> Option<SpeedDifference> {
        if self.e_count == 0 {
            return None;
        }
        let rms = (self.e_sum_sq / self.e_count as f64).sqrt();
        let last = self.window.back().map_or(0.0, |h| h.1 - h.2);
        Some(SpeedDifference {
            e_rms_dps: rms,
            e_max_dps: self.e_max_abs,
            final_diff_deg: last,
        })
    }
}

/// The two runs as one experiment: independent, rest, cross-coupled.
#[derive(Debug, Clone)]
pub struct CrossCoupledExperiment {
    config: CrossCoupledConfig,
    phase: Option<Phase>,
    without: RunTrace,
    with: RunTrace,
}

impl CrossCoupledExperiment {
    pub fn new(config: CrossCoupledConfig) -> Result<CrossCoupledExperiment, ExperimentError> {
        let bad = |name, why: String| ExperimentError::BadParameter { name, why };
        if !(config.power_pct.is_finite() && config.power_pct.abs() <= 100.0) {
            return Err(bad(
                "power",
                format!("{} % is outside -100..100", config.power_pct),
            ));
        }
        if !(config.run_s.is_finite() && config.run_s > config.speed_window_s) {
            return Err(bad(
                "duration",
                format!("{} s must exceed the speed window", config.run_s),
            ));
        }
        if !(config.rest_s.is_finite() && config.rest_s >= 0.0) {
            return Err(bad(
                "rest",
                format!("{} s must not be negative", config.rest_s),
            ));
        }
        for (name, k) in [
            ("kl", config.k_l_pct_per_deg),
            ("kr", config.k_r_pct_per_deg),
        ] {
            if !(k.is_finite() && k >= 0.0) {
                return Err(bad(name, format!("{k} must be a gain ≥ 0 in %/deg")));
            }
        }
        Ok(CrossCoupledExperiment {
            config,
            phase: None,
            without: RunTrace::default(),
            with: RunTrace::default(),
        })
    }

    /// The whole experiment's length, in seconds.
    pub fn total_s(&self) -> f64 {
        2.0 * self.config.run_s + self.config.rest_s
    }

    /// The independent run's speed difference, once it has samples.
    pub fn summary_without(&self) -> Option<SpeedDifference> {
        self.without.summary()
    }

    /// The cross-coupled run's speed difference, once it has samples.
    pub fn summary_with(&self) -> Option<SpeedDifference> {
        self.with.summary()
    }

    /// E = Ω_R − Ω_L of the independent run, (t since the run's start s, E deg/s).
    /// Empty unless kept ([`keeping_traces`](Self::keeping_traces)).
    pub fn e_without(&self) -> &[(f64, f64)] {
        self.without.e_trace.as_deref().unwrap_or_default()
    }

    /// E = Ω_R − Ω_L of the cross-coupled run, (t since the run's start s, E deg/s).
    /// Empty unless kept ([`keeping_traces`](Self::keeping_traces)).
    pub fn e_with(&self) -> &[(f64, f64)] {
        self.with.e_trace.as_deref().unwrap_or_default()
    }

    /// Keep both runs' E traces for a figure ([`e_without`](Self::e_without),
    /// [`e_with`](Self::e_with)): 16 bytes a tick, where the summaries alone keep a
    /// speed window whatever the run's length.
    pub fn keeping_traces(mut self) -> CrossCoupledExperiment {
        self.without.e_trace = Some(Vec::new());
        self.with.e_trace = Some(Vec::new());
        self
    }

    /// Account the angles of B and C at run time `t_s` to the run they belong to.
    /// Returns the phase at `t_s` and whether it was just entered, or `None` at the end
    /// (the last instant, which closes the coupled run).
    fn record(&mut self, t_s: f64, b_deg: f64, c_deg: f64) -> Option<(Phase, bool)> {
        let c = self.config;
        let eps = 1e-9;
        let phase = if t_s < c.run_s - eps {
            Phase::Independent
        } else if t_s < c.run_s + c.rest_s - eps {
            Phase::Rest
        } else if t_s < self.total_s() - eps {
            Phase::Coupled
        } else {
            self.with.push(t_s, b_deg, c_deg, c.speed_window_s);
            return None;
        };
        if self.phase == Some(Phase::Independent) && phase == Phase::Rest {
            // Close the independent run at its last instant.
            self.without.push(t_s, b_deg, c_deg, c.speed_window_s);
        }
        let entered = self.phase != Some(phase);
        self.phase = Some(phase);
        match phase {
            Phase::Independent => self.without.push(t_s, b_deg, c_deg, c.speed_window_s),
            Phase::Rest => {}
            Phase::Coupled => self.with.push(t_s, b_deg, c_deg, c.speed_window_s),
        }
        Some((phase, entered))
    }

    /// The same accounting over a recorded run: `rows` are (t s, angle of B deg, angle
    /// of C deg) from the run's start, as a datalog holds them. The E traces and
    /// summaries are then exactly what the live run reported.
    pub fn from_log(
        config: CrossCoupledConfig,
        rows: &[(f64, f64, f64)],
    ) -> Result<CrossCoupledExperiment, ExperimentError> {
        let mut e = CrossCoupledExperiment::new(config)?.keeping_traces();
        for &(t, b, c) in rows {
            if e.record(t, b, c).is_none() {
                break;
            }
        }
        Ok(e)
    }
}

impl Experiment for CrossCoupledExperiment {
    fn name(&self) -> ExperimentKind {
        ExperimentKind::CrossCoupled
    }

    fn ports(&self) -> &[Port] {
        &[Port::B, Port::C]
    }

    fn tick(&mut self, tick: &Tick<'_>, out: &mut Vec<Actuation>) -> Result<Flow, ExperimentError> {
        let c = self.config;
        let b = tick.require(Port::B)?;
        let cc = tick.require(Port::C)?;
        let t = tick.t_s;
        let Some((phase, entered)) = self.record(t, b.angle_deg, cc.angle_deg) else {
            for port in [Port::B, Port::C] {
                let mut a = Actuation::new(port, OutputCommand::COAST);
                a.event = "end";
                out.push(a);
            }
            return Ok(Flow::Done);
        };
        let event = if entered {
            match phase {
                Phase::Independent => "independent",
                Phase::Rest => "rest",
                Phase::Coupled => "cross-coupled",
            }
        } else {
            ""
        };
        let (pow_b, pow_c) = match phase {
            Phase::Independent => (c.power_pct, c.power_pct),
            Phase::Rest => (0.0, 0.0),
            Phase::Coupled => {
                let (_, b0, c0) = self.with.start.unwrap_or((t, b.angle_deg, cc.angle_deg));
                let err = (b.angle_deg - b0) - (cc.angle_deg - c0);
                (
                    c.power_pct - c.k_l_pct_per_deg * err,
                    c.power_pct + c.k_r_pct_per_deg * err,
                )
            }
        };
        for (port, p) in [(Port::B, pow_b), (Port::C, pow_c)] {
            let cmd = if phase == Phase::Rest {
                OutputCommand::pwm(0)
            } else {
                OutputCommand::pwm(p.round() as i32)
            };
            let mut a = Actuation::new(port, cmd);
            a.event = event;
            out.push(a);
        }
        Ok(Flow::Continue)
    }

    fn params(&self) -> serde_json::Value {
        json!({
            "ports": { "left": "B", "right": "C" },
            "config": self.config,
        })
    }

    fn results(&self) -> ExperimentResults {
        ExperimentResults::CrossCoupled(CrossCoupledResults::of(
            self.without.summary(),
            self.with.summary(),
        ))
    }
}
