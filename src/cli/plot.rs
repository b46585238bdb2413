//! `nxtscope plot`: a lab-report figure of a datalog (nxtscope's, or another tool's
//! through a column mapping), or the Bode plot of a model.

use std::io::Write;
use std::path::Path;

use serde_json::json;

use super::{CliError, PlotArgs, ZetaArg};
use crate::backend::Port;
use crate::control::ident::Zeta;
use crate::control::pid::PidGains;
use crate::datalog::{self, Sample};
use crate::figure::build::{self, Context, RunOf};
use crate::figure::{self, FigureKind};
use crate::import;

/// Parse `WIDTHxHEIGHT`, e.g. `1600x1000`.
pub(super) fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X', '×'])
        .ok_or_else(|| format!("'{s}' is not a size: give WIDTHxHEIGHT, e.g. 1600x1000"))?;
    let p = |v: &str| {
        v.trim().parse::<u32>().map_err(|_| {
            format!("'{s}' is not a size: give WIDTHxHEIGHT in pixels, e.g. 1600x1000")
        })
    };
    Ok((p(w)?, p(h)?))
}

/// The samples and context of the file, read as nxtscope's datalog or, with a column
/// mapping, as another tool's CSV.
fn read(a: &PlotArgs, file: &Path) -> Result<(Vec<Sample>, Context), CliError> {
    if let Some(map) = a.import.map()? {
        let battery = a.battery.unwrap_or(crate::backend::sim::PAPER_BATTERY_V);
        let samples = import::read_mapped(file, &map, a.port.unwrap_or(Port::A), battery)?;
        let mut ctx = Context::from_sidecar(None, file)?;
        ctx.experiment = RunOf::Foreign;
        ctx.battery_v = Some(battery);
        ctx.battery_assumed = a.battery.is_none();
        ctx.angle_label = Some(map.angle_col);
        return Ok((samples, ctx));
    }
    let samples = super::read_nxtscope_log(file)?;
    let side = datalog::sidecar_path(file);
    let sidecar = if side.exists() {
        Some(datalog::read_sidecar(&side)?)
    } else {
        None
    };
    Ok((samples, Context::from_sidecar(sidecar.as_ref(), file)?))
}

/// The options that override what the log (or the sidecar) says, each checked: the
/// step and the spec here, the rest in [`apply_model_overrides`].
fn apply_overrides(a: &PlotArgs, ctx: &mut Context) -> Result<(), CliError> {
    if let Some(v) = a.power {
        ctx.power_pct = Some(v);
    }
    if let Some(v) = a.battery {
        ctx.battery_v = Some(v);
    }
    if let Some(v) = a.setpoint {
        ctx.setpoint_deg = Some(v);
    }
    if let Some(v) = a.max_overshoot {
        ctx.spec.max_overshoot_pct = Some(v);
    }
    if let Some(v) = a.max_settling {
        ctx.spec.max_settling_time_s = Some(v);
    }
    if let Some(v) = a.max_rise {
        ctx.spec.max_rise_time_s = Some(v);
    }
    ctx.spec.validate()?;
    if let Some(b) = a.band {
        if !(b.is_finite() && b > 0.0 && b < 1.0) {
            return Err(CliError::BadArg {
                name: "band",
                why: format!("{b} must be a fraction of the step between 0 and 1 (0.02 = 2 %)"),
            });
        }
        ctx.band = b;
    }
    apply_model_overrides(a, ctx)
}

/// The gains, the model, the period and the axes given on the command line.
fn apply_model_overrides(a: &PlotArgs, ctx: &mut Context) -> Result<(), CliError> {
    if let Some(kp) = a.kp {
        ctx.gains_given = true;
        ctx.gains = Some(PidGains {
            kp,
            ki: a.ki.unwrap_or(0.0),
            kd: a.kd.unwrap_or(0.0),
        });
    } else if a.ki.is_some() || a.kd.is_some() {
        return Err(CliError::BadInput(
            "--ki and --kd go with --kp (the whole set of gains)".to_string(),
        ));
    }
    match (&a.num, &a.den) {
        (Some(n), Some(d)) => ctx.model = Some((n.clone(), d.clone())),
        (None, None) => {}
        _ => {
            return Err(CliError::BadInput(
                "give the model with both --num and --den".to_string(),
            ));
        }
    }
    if let Some(ts) = a.ts {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(CliError::BadArg {
                name: "ts",
                why: format!("{ts} s must be a positive sample period"),
            });
        }
        ctx.period_s = ts;
    }
    if let Some(x) = a.x_max {
        if !(x.is_finite() && x > 0.0) {
            return Err(CliError::BadArg {
                name: "x-max",
                why: format!("{x} must be a positive time (s) or frequency (rad/s)"),
            });
        }
        ctx.x_max = Some(x);
    }
    ctx.title.clone_from(&a.title);
    if let Some(ku) = a.ku {
        ctx.ku_pct_per_deg = Some(ku);
    }
    if let Some(z) = a.zeta {
        ctx.zeta = match z {
            ZetaArg::Fixed => Zeta::Fixed1,
            ZetaArg::Free => Zeta::Free,
        };
    }
    Ok(())
}

pub(super) fn plot(a: &PlotArgs, out: &mut dyn Write) -> Result<(), CliError> {
    figure::check_out(&a.out, super::existing(a.force))?;
    let (samples, mut ctx) = match &a.file {
        Some(f) => read(a, f)?,
        None if a.kind == Some(FigureKind::Bode) => (Vec::new(), Context::bare("")),
        None => {
            return Err(CliError::BadInput(
                "give the datalog to plot (only --kind bode draws a model without one)".to_string(),
            ));
        }
    };
    // The command line overrides what the log says.
    apply_overrides(a, &mut ctx)?;
    let kind = a.kind.unwrap_or_else(|| build::auto_kind(ctx.experiment));
    let port = a
        .port
        .or_else(|| ctx.ports.first().copied())
        .or_else(|| samples.first().map(|s| s.port))
        .unwrap_or(Port::A);
    let fig = build::figure(kind, &samples, port, &ctx)?;
    let format = figure::save(&fig, &a.out, a.size, super::existing(a.force))?;
    if a.json {
        let v = json!({
            "out": a.out.display().to_string(),
            "kind": kind,
            "format": match format { figure::Format::Png => "png", figure::Format::Svg => "svg" },
            "size_px": [a.size.0, a.size.1],
            "title": fig.title,
            "source": a.file.as_ref().map(|f| f.display().to_string()),
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        writeln!(
            out,
            "wrote {} ({} figure, {}×{}): {}",
            a.out.display(),
            kind.name(),
            a.size.0,
            a.size.1,
            fig.title
        )?;
    }
    Ok(())
}
