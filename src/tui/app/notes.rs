//! What the screen found while it records, for the recording's sidecar: each procedure's
//! result as it came, the steps of modes 2 and 4 as last measured, and lab 1's means with
//! the wheel free and held ([`Found`]). The App hands them to the session, which hands
//! them to the recorder ([`crate::session::Session::note`]); nothing is kept while
//! nothing records.

use crate::experiment::SpeedRegResults;
use crate::session::findings::{Found, Span, StepFound};
use crate::session::lab::{LabEvent, Procedure};
use crate::tui::lab_sheet::SpeedPhases;

/// The findings not yet handed over, and what they need to say when they began.
#[derive(Debug, Clone, Default)]
pub struct Notes {
    /// Findings are kept (a recording is going).
    pub recording: bool,
    pending: Vec<Found>,
    /// When the running procedure started, session time, s.
    started_s: Option<(Procedure, f64)>,
    /// When lab 1's regulation at its set-point started (mode 1 entered), s.
    regulating_since_s: Option<f64>,
    /// The latest findings handed over of a step and of lab 1 (nothing new: nothing sent).
    last_step: Option<StepFound>,
    last_speed: Option<SpeedRegResults>,
}

impl Notes {
    fn keep(&mut self, f: Found) {
        if self.recording {
            self.pending.push(f);
        }
    }

    /// The findings to hand over now.
    pub fn take(&mut self) -> Vec<Found> {
        std::mem::take(&mut self.pending)
    }

    /// A lab event, at session time `now_s` (the latest sample's).
    pub fn on_event(&mut self, e: &LabEvent, now_s: f64) {
        let span = |started: Option<(Procedure, f64)>, p: Procedure| Span {
            from_s: started.filter(|(q, _)| *q == p).map_or(now_s, |(_, t)| t),
            to_s: now_s,
        };
        let s = self.started_s;
        let found = match e {
            LabEvent::Started { name, t_s } => {
                self.started_s = Some((*name, *t_s));
                None
            }
            LabEvent::RelayDone(r) => Some(Found::Relay {
                span: span(s, Procedure::Relay),
                result: Box::new(r.clone()),
            }),
            LabEvent::ZnDone {
                ku_pct_per_deg,
                tu_s,
                levels,
            } => Some(Found::ZnSearch {
                span: span(s, Procedure::ZnSearch),
                ku_pct_per_deg: *ku_pct_per_deg,
                tu_s: *tu_s,
                levels: levels.clone(),
            }),
            LabEvent::Identified(fit) => Some(Found::Identify {
                span: span(s, Procedure::Identify),
                fit: fit.clone(),
            }),
            LabEvent::SpeedIdentified(fit) => Some(Found::SpeedIdentify {
                span: span(s, Procedure::Identify),
                fit: fit.clone(),
            }),
            LabEvent::CrossCoupled { without, with, .. } => Some(Found::CrossCoupled {
                span: span(s, Procedure::CrossCoupled),
                without: *without,
                with: *with,
            }),
            _ => None,
        };
        if let Some(f) = found {
            self.started_s = None;
            self.keep(f);
        }
    }

    /// The latest step as measured now (each frame): handed over when it changed.
    pub fn on_step(&mut self, step: StepFound) {
        if self.last_step.as_ref() != Some(&step) {
            self.last_step = Some(step.clone());
            self.keep(Found::Step(Box::new(step)));
        }
    }

    /// Lab 1's phases at session time `now_s`, in mode 1 (`regulating`) or not.
    pub fn on_speed(&mut self, regulating: bool, phases: &SpeedPhases, now_s: f64) {
        if !regulating {
            self.regulating_since_s = None;
            return;
        }
        let from_s = *self.regulating_since_s.get_or_insert(now_s);
        let Some(free) = phases.free else {
            return;
        };
        let results = SpeedRegResults {
            setpoint_dps: free.setpoint_dps,
            free_mean_speed_dps: Some(free.speed_dps),
            free_mean_pwm_pct: Some(free.pwm_pct),
            free_max_pwm_pct: Some(free.max_pwm_pct),
            held_mean_speed_dps: phases.held.map(|h| h.speed_dps),
            held_max_pwm_pct: phases.held.map(|h| h.max_pwm_pct),
        };
        if self.last_speed != Some(results) {
            self.last_speed = Some(results);
            self.keep(Found::SpeedReg {
                span: Span {
                    from_s,
                    to_s: now_s,
                },
                results,
            });
        }
    }
}
