//! `p`: the figure of the screen shown, written to the logs folder as PNG next to the
//! datalogs. The figures are the ones `nxtscope plot` draws from a log (one builder,
//! [`crate::figure::build`]), made from the samples the App keeps (its last minute) and
//! from the screen's results: mode 1 the speed and applied PWM, mode 2 the latest step
//! against the spec (or the relay test's / oscillation search's oscillation when that
//! came last), mode 3 the fit, mode 4 the predicted and measured step and the Bode plot,
//! mode 5 the speed difference E of the two runs.

use std::path::{Path, PathBuf};

use super::app::App;
use crate::datalog::Sample;
use crate::experiment::ExperimentKind;
use crate::figure::build::{self, Context, RunOf};
use crate::figure::{self, DEFAULT_SIZE_PX, Figure, FigureError, FigureKind};
use crate::session::lab::LabMode;

/// Why no figure was written.
#[derive(Debug, thiserror::Error)]
pub enum ScreenFigureError {
    /// The screen has nothing to draw yet.
    #[error("{0}")]
    Nothing(&'static str),
    #[error(transparent)]
    Figure(#[from] FigureError),
    #[error("{}: {source}", .path.display())]
    Dir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The thread writing the figure stopped before it was done.
    #[error("the figure's writer stopped: {0}")]
    Writer(String),
}

/// What the App knows of the run, as a figure's context.
pub fn context(app: &App) -> Context {
    let source = match (&app.replay, &app.status.recording) {
        (Some(r), _) => format!("replay of {}", r.file),
        (None, Some(p)) => format!(
            "live, recording {}",
            p.file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into())
        ),
        (None, None) => "live session".to_string(),
    };
    let mut c = Context::bare(source);
    c.experiment = RunOf::Experiment(ExperimentKind::Tui);
    c.backend = match app.replay.as_ref().and_then(|r| r.recorded_on.clone()) {
        Some(b) => format!("{b}, replayed"),
        None => app.backend_name.clone(),
    };
    c.period_s = app.period_s;
    c.spec = app.panel.spec();
    c.band = app.panel.band();
    c.gains = Some(app.panel.gains);
    c.battery_v = (app.status.battery_v > 0.0).then_some(app.status.battery_v);
    let (n, d, _) = app.results.model();
    c.model = Some((n, d));
    if let Some((ku, tu, _)) = app.results.ku_tu {
        c.ku_pct_per_deg = Some(ku);
        c.tu_s = Some(tu);
    }
    c.relay_d_a = app.results.relay_d_a();
    c.ports = vec![app.port];
    c
}

/// The procedure that came last in `rows`: its row and experiment (the relay test, the
/// oscillation search) if it is an oscillation, else `None` (a step came later, or none
/// ran). Its start is the datalog event of the experiment's name.
fn last_oscillation(rows: &[Sample]) -> Option<(usize, ExperimentKind)> {
    let oscillation = |s: &Sample| {
        [ExperimentKind::Relay, ExperimentKind::ZnSearch]
            .into_iter()
            .find(|k| s.event == k.as_str())
    };
    let i = rows
        .iter()
        .rposition(|s| oscillation(s).is_some() || s.is_setpoint_step())?;
    oscillation(&rows[i]).map(|k| (i, k))
}

/// The figures of the screen `app` shows (mode 4 has two: the step and the Bode plot).
pub fn screen_figures(app: &App) -> Result<Vec<Figure>, ScreenFigureError> {
    let mut ctx = context(app);
    let all: Vec<Sample> = app.scope.history().iter().cloned().collect();
    // From the latest step to the next procedure (an identification step, a relay
    // test...) or the end: the step the screen's metrics are of, and nothing else.
    let latest_step = || -> Option<Vec<Sample>> {
        let i = all.iter().rposition(Sample::is_setpoint_step)?;
        let end = all[i + 1..]
            .iter()
            .position(|s| s.setpoint_deg.is_none() || !matches!(s.event.as_str(), "" | "gains"))
            .map_or(all.len(), |k| i + 1 + k);
        Some(all[i..end].to_vec())
    };
    let rows = &all;
    let port = app.port;
    let none_yet = |why| ScreenFigureError::Nothing(why);
    Ok(match app.mode {
        LabMode::SpeedReg => {
            // What the screen shows: the time base up to the newest sample (or the freeze).
            // What the screen shows of the speed regulation: the time base up to the
            // newest sample (or the freeze), from where the regulation last started.
            let t1 = app.scope.frozen_at_s().unwrap_or(app.scope.now_s());
            let last = rows
                .iter()
                .rposition(|s| s.t_s <= t1 && s.setpoint_dps.is_some());
            let first = last.map(|l| {
                rows[..=l]
                    .iter()
                    .rposition(|s| s.setpoint_dps.is_none())
                    .map_or(0, |k| k + 1)
            });
            let shown: Vec<Sample> = match (first, last) {
                (Some(a), Some(b)) => rows[a..=b]
                    .iter()
                    .filter(|s| s.t_s >= t1 - app.scope.timebase_s())
                    .cloned()
                    .collect(),
                _ => Vec::new(),
            };
            if shown.len() < 2 {
                return Err(none_yet("no samples on the screen yet"));
            }
            ctx.experiment = RunOf::Experiment(ExperimentKind::SpeedReg);
            vec![build::figure(FigureKind::SpeedPwm, &shown, port, &ctx)?]
        }
        LabMode::Position => match last_oscillation(rows) {
            Some((i, name)) => {
                ctx.experiment = RunOf::Experiment(name);
                vec![build::figure(
                    FigureKind::Oscillation,
                    &rows[i..],
                    port,
                    &ctx,
                )?]
            }
            None => {
                let step = latest_step().ok_or(none_yet("no step yet: s makes one"))?;
                ctx.experiment = RunOf::Experiment(ExperimentKind::Position);
                vec![build::figure(FigureKind::Step, &step, port, &ctx)?]
            }
        },
        LabMode::Identify => {
            let fit = app
                .results
                .fit()
                .ok_or(none_yet("no fit yet: s runs the identification step"))?;
            ctx.experiment = RunOf::Experiment(ExperimentKind::Identify);
            vec![build::position_fit(fit, &ctx)]
        }
        LabMode::Design => {
            let mut v = Vec::new();
            if let Some(step) = latest_step() {
                ctx.experiment = RunOf::Design;
                v.push(build::figure(FigureKind::ClosedLoop, &step, port, &ctx)?);
            }
            v.push(build::bode(&ctx)?);
            v
        }
        LabMode::CrossCoupled => {
            let c = app
                .results
                .cross()
                .ok_or(none_yet("no comparison yet: s runs both runs"))?;
            ctx.experiment = RunOf::Experiment(ExperimentKind::CrossCoupled);
            vec![build::cross_coupled_runs(
                (c.without, &c.e_without),
                (c.with, &c.e_with),
                &ctx,
            )]
        }
    })
}

/// Write the screen's figures to `dir` as PNG: named after the log being replayed or
/// recorded (`<its name>_<kind>.png`), else `<UTC time>_<mode>_<kind>.png`; never over
/// a file.
pub fn write_screen_figures(app: &App, dir: &Path) -> Result<Vec<PathBuf>, ScreenFigureError> {
    prepare(app, dir)?.write()
}

/// The figures of the screen, built from the app and ready to be drawn and written
/// without it (on another thread: drawing a PNG takes milliseconds).
pub struct FigureJob {
    figs: Vec<crate::figure::Figure>,
    dir: PathBuf,
    base: String,
}

/// Build the figures of the screen now, to be written by [`FigureJob::write`].
pub fn prepare(app: &App, dir: &Path) -> Result<FigureJob, ScreenFigureError> {
    let figs = screen_figures(app)?;
    let stem = |p: &Path| {
        p.file_stem()
            .map_or_else(|| "tui".to_string(), |s| s.to_string_lossy().into())
    };
    let base = match (&app.replay, &app.status.recording) {
        (Some(r), _) => stem(Path::new(&r.file)),
        (None, Some(p)) => stem(p),
        (None, None) => format!(
            "{}_{}",
            crate::datalog::compact_utc_now(),
            mode_name(app.mode)
        ),
    };
    Ok(FigureJob {
        figs,
        dir: dir.to_path_buf(),
        base,
    })
}

impl FigureJob {
    /// Draw and write each figure under the first free name in the folder.
    pub fn write(self) -> Result<Vec<PathBuf>, ScreenFigureError> {
        std::fs::create_dir_all(&self.dir).map_err(|source| ScreenFigureError::Dir {
            path: self.dir.clone(),
            source,
        })?;
        let mut out = Vec::new();
        for f in self.figs {
            // The first free name, claimed with `create_new`: never over a file.
            let path = figure::save_new_png(
                &f,
                &self.dir,
                &format!("{}_{}", self.base, f.kind.name()),
                DEFAULT_SIZE_PX,
            )?;
            out.push(path);
        }
        Ok(out)
    }
}

fn mode_name(m: LabMode) -> &'static str {
    match m {
        LabMode::SpeedReg => "speed-reg",
        LabMode::Position => "position",
        LabMode::Identify => "identify",
        LabMode::Design => "design",
        LabMode::CrossCoupled => "cross-coupled",
    }
}

/// `p`: write the screen's figures to `dir` and say where (or why not) in the status
/// line.
pub fn write_and_say(app: &mut App, dir: &Path) {
    let written = write_screen_figures(app, dir);
    say_written(app, written);
}

/// Say in the status line what writing the screen's figures gave.
pub fn say_written(app: &mut App, written: Result<Vec<PathBuf>, ScreenFigureError>) {
    let (text, error) = match written {
        Ok(paths) => (
            format!(
                "figure written: {}",
                paths
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            false,
        ),
        Err(ScreenFigureError::Nothing(why)) => (format!("no figure: {why}"), true),
        Err(e) => (format!("cannot write the figure: {e}"), true),
    };
    app.say(text, error);
}
