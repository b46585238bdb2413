//! The gains panel of modes 2 and 4 and its edit state: which row is selected, what is
//! being typed, and what each row holds and accepts.

use crate::control::design::DesignTarget;
use crate::control::metrics::DesignSpec;
use crate::control::pid::PidGains;
use crate::session::lab::LabMode;

/// The rows of the gains panel (mode 2 and 4).
pub const GAIN_ROWS: [&str; 4] = ["Kp", "Ki", "Kd", "step"];

/// What each editable row accepts, in the order of the rows (see [`EDIT_ROWS`]): its
/// name, its range (inclusive) and unit. A gain above 100 %/deg (or 1000 %/(deg·s), 10
/// %·s/deg) saturates the PWM at a degree of error; a negative gain drives the motor away
/// from the set-point; a step beyond ±100 000° is minutes of full power.
pub const ROW_RANGES: [(&str, f64, f64, &str); EDIT_ROWS] = [
    // The gains: the lab's ranges, as the CLI's --kp/--ki/--kd take them.
    crate::control::pid::LAB_GAIN_RANGES[0],
    crate::control::pid::LAB_GAIN_RANGES[1],
    crate::control::pid::LAB_GAIN_RANGES[2],
    ("step", -100_000.0, 100_000.0, "°"),
    ("overshoot limit", 0.0, 1000.0, "%"),
    ("settling limit", 0.001, 1000.0, "s"),
];

/// Rows that ↑↓ select before the tuning rules: the gains panel's four, then the spec's
/// overshoot limit (row 4) and settling-time limit (row 5) in the step panel.
pub const EDIT_ROWS: usize = 6;

/// Mode 4's own spec in the rows of mode 2's limits: the design's overshoot (row 4) and
/// rise time (row 5) limits, with their ranges.
pub const DESIGN_ROW_RANGES: [(&str, f64, f64, &str); 2] = [
    ("design overshoot limit", 0.0, 100.0, "%"),
    ("design rise limit", 0.001, 10.0, "s"),
];

/// Whether `v` is a value row `row` accepts ([`ROW_RANGES`]; in mode 4 its rows 4 and 5
/// are [`DESIGN_ROW_RANGES`]); if not, why, with the range.
pub fn check_row(mode: LabMode, row: usize, v: f64) -> Result<(), String> {
    let range = match (mode, row) {
        (LabMode::Design, 4 | 5) => DESIGN_ROW_RANGES.get(row - 4),
        _ => ROW_RANGES.get(row),
    };
    let Some(&(name, lo, hi, unit)) = range else {
        return Err(format!("row {row} takes no value"));
    };
    if !v.is_finite() {
        return Err(format!("{name}: {v} is not a number"));
    }
    if v < lo && lo == 0.0 && row < 3 {
        return Err(format!(
            "{name} {v}: a negative gain drives the motor away from the set-point; \
             {name} is {lo} … {hi} {unit}"
        ));
    }
    if !(lo..=hi).contains(&v) {
        return Err(format!("{name} {v}: {name} is {lo} … {hi} {unit}"));
    }
    Ok(())
}

/// `v` one press of ← (`up` false) or → further: ×1.1, or ×1.01 when `fine`.
fn adjust(v: f64, up: bool, fine: bool) -> f64 {
    let f = if fine { 1.01 } else { 1.1 };
    if v == 0.0 {
        // From zero, the first press gives a small value to grow from.
        if up { 0.01 } else { 0.0 }
    } else if up {
        v * f
    } else {
        v / f
    }
}

/// The gains panel and what its rows edit: the gains in force, the set-point step `s`
/// makes, mode 2's spec (with the settling band its metrics use) and mode 4's design
/// target; which row is selected (the rules table's rows follow the [`EDIT_ROWS`]),
/// whether ← → step finely, and the value being typed. It checks and stores a row's
/// value; what the session is told of it is the app's.
#[derive(Debug, Clone)]
pub struct Panel {
    /// The gains in force (a replay follows the log's).
    pub gains: PidGains,
    /// Selected row: 0..4 gains panel, 4..6 the spec's limits, [`EDIT_ROWS`].. rules table.
    selected: usize,
    /// Fine adjustment (×1.01 instead of ×1.1).
    fine: bool,
    /// A value being typed for the selected row.
    editing: Option<String>,
    /// Size of the set-point step, in degrees.
    step_deg: f64,
    /// The set-point the last `s` went to (`s` toggles between base and base + step).
    setpoint_deg: f64,
    /// Whether the next `s` steps up by `step_deg` (else back down to the base).
    step_up: bool,
    /// Mode 2's spec: the step's overshoot and settling-time limits.
    spec: DesignSpec,
    /// The settling band of the step metrics, a fraction of the step.
    band: f64,
    /// Mode 4's spec: what the PID design aims for.
    design_target: DesignTarget,
}

impl Panel {
    /// The panel with `gains` in force, the first row selected, a 500° step, mode 2's
    /// spec of 5 % overshoot and 1 s settling in a 2 % band, and a design for a 0.2 s
    /// rise with 1 % overshoot.
    pub fn new(gains: PidGains) -> Panel {
        Panel {
            gains,
            selected: 0,
            fine: false,
            editing: None,
            step_deg: 500.0,
            setpoint_deg: 0.0,
            step_up: true,
            spec: DesignSpec {
                max_overshoot_pct: Some(5.0),
                max_settling_time_s: Some(1.0),
                max_rise_time_s: None,
            },
            band: 0.02,
            design_target: DesignTarget {
                max_rise_time_s: 0.2,
                max_overshoot_pct: 1.0,
                max_settling_time_s: None,
            },
        }
    }

    /// The selected row (the rules table's rows follow the [`EDIT_ROWS`]).
    pub fn selected(&self) -> usize {
        self.selected
    }

    /// The rule selected in the rules table, if a rule's row is.
    pub fn selected_rule(&self) -> Option<usize> {
        self.selected.checked_sub(EDIT_ROWS)
    }

    /// Whether ← → step by 1 % (else 10 %).
    pub fn fine(&self) -> bool {
        self.fine
    }

    /// The value being typed for the selected row, if one is.
    pub fn editing(&self) -> Option<&str> {
        self.editing.as_deref()
    }

    /// Size of the set-point step, in degrees.
    pub fn step_deg(&self) -> f64 {
        self.step_deg
    }

    /// The set-point the last `s` went to, deg.
    pub fn setpoint_deg(&self) -> f64 {
        self.setpoint_deg
    }

    /// Mode 2's spec.
    pub fn spec(&self) -> DesignSpec {
        self.spec
    }

    /// The settling band of the step metrics, a fraction of the step.
    pub fn band(&self) -> f64 {
        self.band
    }

    /// Mode 4's design target.
    pub fn design_target(&self) -> DesignTarget {
        self.design_target
    }

    /// Select `row`.
    pub fn select(&mut self, row: usize) {
        self.selected = row;
    }

    /// Select the row above (`up`) or below, round the `rows` rows there are.
    pub fn select_next(&mut self, up: bool, rows: usize) {
        self.selected = if up {
            (self.selected + rows - 1) % rows
        } else {
            (self.selected + 1) % rows
        };
    }

    /// Leave the rules table (its rules are gone) for the first row.
    pub fn leave_rules(&mut self) {
        if self.selected >= EDIT_ROWS {
            self.selected = 0;
        }
    }

    /// Fine steps on or off; whether they are on.
    pub fn toggle_fine(&mut self) -> bool {
        self.fine = !self.fine;
        self.fine
    }

    /// Start typing a value for the selected row.
    pub fn start_editing(&mut self) {
        self.editing = Some(String::new());
    }

    /// The value being typed, to type on.
    pub fn editing_mut(&mut self) -> Option<&mut String> {
        self.editing.as_mut()
    }

    /// Leave the field being typed.
    pub fn stop_editing(&mut self) {
        self.editing = None;
    }

    /// What row `row` holds in `mode` (mode 4's rows 4 and 5 are its design target).
    pub fn row_value(&self, mode: LabMode, row: usize) -> f64 {
        match (mode, row) {
            (_, 0) => self.gains.kp,
            (_, 1) => self.gains.ki,
            (_, 2) => self.gains.kd,
            (_, 3) => self.step_deg,
            // Mode 4 edits its own spec, which its panel shows.
            (LabMode::Design, 4) => self.design_target.max_overshoot_pct,
            (LabMode::Design, _) => self.design_target.max_rise_time_s,
            (_, 4) => self.spec.max_overshoot_pct.unwrap_or(5.0),
            _ => self.spec.max_settling_time_s.unwrap_or(1.0),
        }
    }

    /// The selected row's value one press of ← (`up` false) or → further in `mode`
    /// (finely when fine steps are on, or `fine`).
    pub fn adjusted(&self, mode: LabMode, up: bool, fine: bool) -> f64 {
        adjust(self.row_value(mode, self.selected), up, self.fine || fine)
    }

    /// Set row `row` to `v` in `mode`, if the row accepts it ([`check_row`]; if not, why);
    /// the new gains if a gain changed.
    pub fn set_row(
        &mut self,
        mode: LabMode,
        row: usize,
        v: f64,
    ) -> Result<Option<PidGains>, String> {
        check_row(mode, row, v)?;
        match (mode, row) {
            (LabMode::Design, 4) => self.design_target.max_overshoot_pct = v,
            (LabMode::Design, 5) => self.design_target.max_rise_time_s = v,
            (_, 0) => self.gains.kp = v,
            (_, 1) => self.gains.ki = v,
            (_, 2) => self.gains.kd = v,
            (_, 3) => self.step_deg = v,
            (_, 4) => self.spec.max_overshoot_pct = Some(v),
            _ => self.spec.max_settling_time_s = Some(v),
        }
        Ok((row < 3).then_some(self.gains))
    }

    /// The set-point the next `s` goes to, from the newest set-point `last_sp` (deg):
    /// up by the step from where the loop is, or back down to the base.
    pub fn next_step(&mut self, last_sp: Option<f64>) -> f64 {
        let base = last_sp.map_or(0.0, |sp| {
            sp - if self.step_up { 0.0 } else { self.step_deg }
        });
        let target = if self.step_up {
            base + self.step_deg
        } else {
            base
        };
        self.step_up = !self.step_up;
        self.setpoint_deg = target;
        target
    }
}
