//! The report's sections in the papers' order: each lab's parts, the runs of each part
//! (the latest, or all), its tables ([`tables`](super::tables)) and its figures (drawn by
//! [`crate::figure::build`], exactly as `nxtscope plot` draws them from the log), and the
//! command that makes a missing run.

use std::collections::BTreeMap;

use super::find::{Run, Skipped};
use super::tables;
use super::{Conditions, Part, PartBody, ReportFigure, RunBlock, Section, Selection, Table};
use crate::experiment::{ExperimentKind as K, RunParams};
use crate::figure::FigureKind;
use crate::figure::build::{self, Context};

/// The labs, in the papers' order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lab {
    /// Paper 000, lab 1: the firmware's speed regulation with a disturbance.
    SpeedRegulation,
    /// Lab 2: the oscillation (relay or search), the tuning table, the steps.
    Tuning,
    /// Lab 3: identification of the position model.
    Identification,
    /// Lab 4: the ZOH model, the margins, the design and its validation.
    Design,
    /// Paper 001: the speed model.
    SpeedModel,
    /// Paper 001: cross-coupled control of two motors.
    CrossCoupled,
    /// The TUI's recordings (`w`) in which no procedure ran (those of the others are
    /// placed in their labs, [`super::find::placed`]): not one lab's procedure, so not in
    /// [`Lab::ALL`]; its section is there only when such a recording is.
    Recordings,
}

impl Lab {
    pub const ALL: [Lab; 6] = [
        Lab::SpeedRegulation,
        Lab::Tuning,
        Lab::Identification,
        Lab::Design,
        Lab::SpeedModel,
        Lab::CrossCoupled,
    ];

    pub fn title(self) -> &'static str {
        match self {
            Lab::SpeedRegulation => "Lab 1 — speed regulation with a disturbance",
            Lab::Tuning => "Lab 2 — oscillation, tuning rules and steps",
            Lab::Identification => "Lab 3 — identification of the position model",
            Lab::Design => "Lab 4 — ZOH model, margins, design and validation",
            Lab::SpeedModel => "Paper 001 — the speed model",
            Lab::CrossCoupled => "Paper 001 — cross-coupled control of two motors",
            Lab::Recordings => "TUI recordings",
        }
    }

    fn intro(self) -> &'static str {
        match self {
            Lab::SpeedRegulation => {
                "The firmware's speed regulation holds the set-point; the wheel is held to \
                 show how the regulator answers a load."
            }
            Lab::Tuning => {
                "Ku and Tu from a sustained oscillation give the Ziegler–Nichols and \
                 Tyreus–Luyben gains; each is run on the 500° step against the spec."
            }
            Lab::Identification => {
                "A 100 % open-loop step for 10 s; the integrator and double lag of paper 000 \
                 eq. (4)–(6) fitted to it."
            }
            Lab::Design => {
                "The model discretised with a zero-order hold (paper 000 eq. (7)), its \
                 margins, and the designed PID run on the motor against the model's prediction."
            }
            Lab::SpeedModel => {
                "A 90 % open-loop step for 1 s; the first-order model of paper 001 eq. (8)."
            }
            Lab::CrossCoupled => {
                "Motors B and C at the same power, independent and then cross-coupled \
                 (paper 001 §3, §4.2)."
            }
            Lab::Recordings => {
                "What the TUI recorded with w while no procedure ran: each recording's \
                 conditions, what it started with, and its traces."
            }
        }
    }
}

/// One part of a lab: the kinds of run that make it and the command for a missing one.
struct PartSpec {
    title: &'static str,
    kinds: &'static [K],
    command: &'static str,
}

fn parts_of(lab: Lab) -> Vec<PartSpec> {
    let one = |title, kinds, command| PartSpec {
        title,
        kinds,
        command,
    };
    match lab {
        Lab::SpeedRegulation => vec![one(
            "Speed regulation, the wheel held",
            &[K::SpeedReg],
            "nxtscope run speed-reg --speed 50 --hold 3..3.5",
        )],
        Lab::Tuning => vec![
            one(
                "Oscillation and the tuning table",
                &[K::Relay, K::ZnSearch],
                "nxtscope run relay (or nxtscope run zn-search)",
            ),
            one(
                "Steps with each rule's gains",
                &[K::Position],
                "nxtscope run position --kp KP --ki KI --kd KD --max-overshoot 5 --max-settling 1 \
                 (the gains of a rule of the table)",
            ),
        ],
        Lab::Identification => vec![one(
            "Open-loop step and fit",
            &[K::Identify],
            "nxtscope run identify",
        )],
        Lab::Design => vec![one(
            "The design and its validation",
            &[K::Validate],
            "nxtscope design --rise 0.2 --overshoot 1, then nxtscope run validate --kp KP --ki KI \
             --kd KD --max-rise 0.2 --max-overshoot 1",
        )],
        Lab::SpeedModel => vec![one(
            "The 90 % step and the first-order fit",
            &[K::SpeedIdentify],
            "nxtscope run speed-identify --profile paper001",
        )],
        Lab::CrossCoupled => vec![one(
            "Independent and cross-coupled",
            &[K::CrossCoupled],
            "nxtscope run cross-coupled --profile paper001",
        )],
        Lab::Recordings => vec![one(
            "Recordings",
            &[K::Tui],
            "nxtscope (the TUI), w records",
        )],
    }
}

/// Builds the sections: the selection, the figures' numbering and what was skipped.
struct Builder<'a> {
    selection: Selection,
    skipped: &'a mut Vec<Skipped>,
    figure_n: usize,
}

/// The report's sections from the session's runs (oldest first).
pub fn sections(runs: &[Run], selection: Selection, skipped: &mut Vec<Skipped>) -> Vec<Section> {
    let mut b = Builder {
        selection,
        skipped,
        figure_n: 0,
    };
    // The TUI's recordings, all of them, after the labs: only when there is one.
    let recordings = runs
        .iter()
        .any(|r| r.kind == K::Tui)
        .then_some(Lab::Recordings);
    Lab::ALL
        .iter()
        .copied()
        .chain(recordings)
        .map(|lab| {
            let parts = parts_of(lab)
                .into_iter()
                .map(|spec| b.part(lab, &spec, runs))
                .collect();
            Section {
                lab,
                title: lab.title().to_string(),
                intro: lab.intro().to_string(),
                parts,
            }
        })
        .collect()
}

impl Builder<'_> {
    fn part(&mut self, lab: Lab, spec: &PartSpec, runs: &[Run]) -> Part {
        let of: Vec<&Run> = runs
            .iter()
            .filter(|r| spec.kinds.contains(&r.kind))
            .collect();
        let title = spec.title.to_string();
        if of.is_empty() {
            return Part {
                title,
                body: PartBody::Missing {
                    command: spec.command.to_string(),
                },
            };
        }
        let body = if spec.kinds == [K::Position] {
            self.steps(&of, runs)
        } else {
            let chosen = self.choose(&of);
            PartBody::Runs(chosen.iter().map(|r| self.block(lab, r)).collect())
        };
        Part { title, body }
    }

    /// The latest run, or all of them (oldest first); every recording of the TUI.
    fn choose<'r>(&self, of: &[&'r Run]) -> Vec<&'r Run> {
        if of.iter().all(|r| r.kind == K::Tui) {
            return of.to_vec();
        }
        match self.selection {
            Selection::All => of.to_vec(),
            Selection::Latest => of.last().map(|r| vec![*r]).unwrap_or_default(),
        }
    }

    /// Lab 2's steps: one table of every step shown (the latest of each set of gains, or
    /// all), against the latest tuning table; each step's conditions and figure below.
    fn steps(&mut self, of: &[&Run], all_runs: &[Run]) -> PartBody {
        let shown: Vec<&Run> = match self.selection {
            Selection::All => of.to_vec(),
            Selection::Latest => {
                let mut by_gains: BTreeMap<String, &Run> = BTreeMap::new();
                for r in of {
                    let g = RunParams::from_json(&r.sidecar.params).gains;
                    by_gains.insert(format!("{g:?}"), r);
                }
                let mut v: Vec<&Run> = by_gains.into_values().collect();
                v.sort_by(|a, b| a.sidecar.created_utc.cmp(&b.sidecar.created_utc));
                v
            }
        };
        let rules = all_runs
            .iter()
            .filter(|r| matches!(r.kind, K::Relay | K::ZnSearch))
            .filter_map(tables::ultimate)
            .filter_map(|u| u.rules)
            .next_back();
        let table = tables::steps(&shown, rules.as_deref());
        let runs = shown
            .iter()
            .map(|r| self.block_with(r, Vec::new(), &[FigureKind::Step]))
            .collect();
        PartBody::Summary {
            tables: vec![table],
            runs,
        }
    }

    /// A run's block: its tables and figures by lab.
    fn block(&mut self, lab: Lab, run: &Run) -> RunBlock {
        let (tables, kinds): (Vec<Table>, &[FigureKind]) = match lab {
            Lab::SpeedRegulation => (tables::speed_reg(run), &[FigureKind::SpeedPwm]),
            Lab::Tuning => (tables::tuning(run), &[FigureKind::Oscillation]),
            Lab::Identification => (tables::identify(run), &[FigureKind::ModelFit]),
            Lab::Design => match tables::design(run) {
                Ok(t) => (t, &[FigureKind::ClosedLoop, FigureKind::Bode]),
                Err(e) => {
                    let mut b = self.block_with(run, Vec::new(), &[FigureKind::ClosedLoop]);
                    b.notes.push(format!("the model's tables: {e}"));
                    return b;
                }
            },
            Lab::SpeedModel => (tables::speed_model(run), &[FigureKind::ModelFit]),
            Lab::CrossCoupled => (tables::cross_coupled(run), &[FigureKind::CrossCoupled]),
            Lab::Recordings => (tables::recording(run), &[FigureKind::Trace]),
        };
        self.block_with(run, tables, kinds)
    }

    fn block_with(&mut self, run: &Run, tables: Vec<Table>, kinds: &[FigureKind]) -> RunBlock {
        let mut notes = Vec::new();
        let mut figures = Vec::new();
        match figures_of(run, kinds) {
            Ok((figs, warnings)) => {
                // A log cut short (a killed run) is drawn as far as it reads; say so.
                notes.extend(warnings);
                for (kind, fig) in figs {
                    self.figure_n += 1;
                    figures.push(ReportFigure {
                        stem: format!("fig{:02}_{}_{}", self.figure_n, run.kind, kind.name()),
                        caption: format!("{} — {}", fig.title, run.name()),
                        figure: fig,
                    });
                }
            }
            Err(e) => {
                let why = format!("its figure could not be drawn: {e}");
                notes.push(why.clone());
                self.skipped.push(Skipped {
                    path: run.csv.clone(),
                    why,
                });
            }
        }
        RunBlock {
            conditions: Conditions::of(run),
            tables,
            figures,
            notes,
        }
    }
}

/// A run's figures, and what reading its datalog warned of (a cut last row).
type Figures = (Vec<(FigureKind, crate::figure::Figure)>, Vec<String>);

/// The figures of `kinds` of a run, from its datalog and sidecar.
fn figures_of(run: &Run, kinds: &[FigureKind]) -> Result<Figures, String> {
    let mut read = crate::datalog::read_log_checked(&run.csv).map_err(|e| e.to_string())?;
    // A TUI recording's procedure: its part of the log, its time from its start.
    let mut span_warning = None;
    if let Some((from_s, to_s)) = run.span_s {
        let last_s = read.samples.last().map(|s| s.t_s);
        read.samples
            .retain(|s| s.t_s >= from_s - 1e-9 && s.t_s <= to_s + 1e-9);
        // A log cut short (a full disk, a killed run) may end before a procedure its
        // sidecar names: say where, rather than "no rows".
        match last_s {
            Some(last) if read.samples.is_empty() => {
                return Err(format!(
                    "the log ends at {last:.2} s, before this procedure's {from_s:.2}–{to_s:.2} s"
                ));
            }
            None => return Err("the log has no rows".to_string()),
            Some(last) if last + 1e-9 < to_s => {
                span_warning = Some(format!(
                    "the log ends at {last:.2} s, before this procedure's end at {to_s:.2} s: \
                     drawn as far as it reads"
                ));
            }
            Some(_) => {}
        }
        for s in &mut read.samples {
            s.t_s = ((s.t_s - from_s) * 1e9).round() / 1e9;
        }
    }
    let ctx = Context::from_sidecar(Some(&run.sidecar), &run.csv).map_err(|e| e.to_string())?;
    let port = ctx
        .ports
        .first()
        .copied()
        .or_else(|| read.samples.first().map(|s| s.port))
        .unwrap_or(crate::backend::Port::A);
    kinds
        .iter()
        .map(|&k| {
            let fig = if k == FigureKind::Bode {
                build::bode(&ctx)
            } else {
                build::figure(k, &read.samples, port, &ctx)
            };
            fig.map(|f| (k, f)).map_err(|e| e.to_string())
        })
        .collect::<Result<Vec<_>, _>>()
        .map(|figs| {
            let mut warnings: Vec<String> = read.warnings.iter().map(|w| w.to_string()).collect();
            warnings.extend(span_warning);
            (figs, warnings)
        })
}
