//! `nxtscope themes`: the colour themes the TUI can use (the built-ins and the user's
//! folder), and with `--check` every theme file that cannot be used and why.

use std::io::Write;

use super::CliError;
use crate::tui::theme::{self, ThemeSet};

/// List the themes of `set` (from `dir`, the user's folder); with `check`, fail if any
/// theme file was skipped, naming every one.
pub fn themes(
    set: &ThemeSet,
    dir: Option<&std::path::Path>,
    check: bool,
    out: &mut dyn Write,
) -> Result<(), CliError> {
    writeln!(out, "themes: {}", set.names().join(", "))?;
    match dir {
        Some(d) => writeln!(out, "user themes folder: {}", d.display())?,
        None => writeln!(out, "user themes folder: none (no configuration folder)")?,
    }
    let bad = set.warnings();
    for w in bad {
        writeln!(out, "skipped: {w}")?;
    }
    if check && !bad.is_empty() {
        return Err(CliError::BadInput(format!(
            "{} theme file{} cannot be used (listed above)",
            bad.len(),
            if bad.len() == 1 { "" } else { "s" }
        )));
    }
    if bad.is_empty() {
        writeln!(out, "every theme file is usable")?;
    }
    Ok(())
}

/// [`themes`] on the user's own folder ([`theme::user_dir`]).
pub fn themes_default(check: bool, out: &mut dyn Write) -> Result<(), CliError> {
    let dir = theme::user_dir();
    let set = ThemeSet::load(dir.as_deref());
    themes(&set, dir.as_deref(), check, out)
}
