//! The TUI's keys, in one table per kind of session (live, replay): what each key does in
//! which mode and state ([`command`], which `App::on_key` carries out), the key line at
//! the foot of the screen ([`key_line`]), `? help` ([`rows`]) and the README's key
//! tables ([`markdown`], which a test compares with README.md) are all read from it.
//! Adding a key is one entry here and one arm where its [`Command`] is carried out.
//!
//! Two states have keys of their own and are not in the table: `? help` open (↑ ↓ PgUp
//! PgDn Home End scroll it, any other key closes it) and a value being typed (digits,
//! `.`, `-`, `e`, Backspace, Esc, Enter); their rows in the table say so.

use crossterm::event::KeyCode;

use super::replay::{Analysis, ReplayCmd, SEEK_STEP_S};
use crate::session::lab::LabMode;

/// What a key asks for, whichever key it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    Quit,
    Help,
    /// After a brick error: a new session on the brick.
    Reconnect,
    /// A key that would drive or record, once the brick is gone: say R first.
    NoBrick,
    Abort,
    /// The mode of the digit pressed.
    Mode,
    Figure,
    Record,
    Theme,
    Freeze,
    TimeBaseUp,
    TimeBaseDown,
    Autoscale,
    Trigger,
    /// Sweep or roll.
    Display,
    Fine,
    /// Mode 1: the firmware's speed set-point ±5 %.
    SpeedUp,
    SpeedDown,
    SelectUp,
    SelectDown,
    AdjustDown,
    AdjustUp,
    /// Type a value for the selected row, or apply the selected rule.
    EnterRow,
    Step,
    Relay,
    ZnSearch,
    ApplyRule,
    Hold,
    /// `d` on a brick: only the simulator holds a wheel.
    HoldByHand,
    Design,
    RunIdentify,
    /// Mode 3: the model `s` identifies, paper 000's or paper 001's.
    IdentifyModel,
    /// Mode 1: the speed set-point's convention, the firmware's or paper 000's ROBOTC.
    SpeedConvention,
    RunCrossCoupled,
    /// The lab sheet: open / close (`L`).
    LabSheet,
    /// With the lab sheet open: write the report of the session's recordings (`W`).
    WriteReport,
    /// A replay's playback or analysis.
    Replay(ReplayCmd),
    /// In a replay: `w` has nothing to record.
    NothingToRecord,
    /// In a replay: a key that would drive the motor.
    NoMotor,
    /// In a replay, mode 1's arrows: the set-point is the log's.
    SetpointIsTheLogs,
    /// A key that is known and does nothing here (Esc in a replay).
    Nothing,
}

/// A set of lab modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Modes(u8);

impl Modes {
    pub const ALL: Modes = Modes::of(&LabMode::ALL);

    pub const fn of(modes: &[LabMode]) -> Modes {
        let mut bits = 0;
        let mut i = 0;
        while i < modes.len() {
            bits |= 1 << modes[i] as u8;
            i += 1;
        }
        Modes(bits)
    }

    pub fn contains(self, mode: LabMode) -> bool {
        self.0 & (1 << mode as u8) != 0
    }
}

const M1: Modes = Modes::of(&[LabMode::SpeedReg]);
const M2: Modes = Modes::of(&[LabMode::Position]);
const M3: Modes = Modes::of(&[LabMode::Identify]);
const M4: Modes = Modes::of(&[LabMode::Design]);
const M5: Modes = Modes::of(&[LabMode::CrossCoupled]);
const M24: Modes = Modes::of(&[LabMode::Position, LabMode::Design]);
const M235: Modes = Modes::of(&[LabMode::Position, LabMode::Identify, LabMode::CrossCoupled]);

/// The state of the session that decides what a key does, besides the mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum When {
    Always,
    /// The brick was lost (a link that dropped): only until R reconnects.
    Lost,
    /// A brick (or the simulator) is there.
    Connected,
    /// The simulator is there.
    OnSimulator,
    /// A real or virtual brick is there.
    OnBrick,
    /// The lab sheet is open (`L`), whether or not a brick is there.
    Sheet,
}

/// What a binding needs to know of the session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeyState {
    pub mode: LabMode,
    pub lost: bool,
    pub simulated: bool,
    /// The lab sheet is open.
    pub sheet: bool,
}

impl When {
    fn holds(self, s: &KeyState) -> bool {
        match self {
            When::Always => true,
            When::Lost => s.lost,
            When::Connected => !s.lost,
            When::OnSimulator => !s.lost && s.simulated,
            When::OnBrick => !s.lost && !s.simulated,
            When::Sheet => s.sheet,
        }
    }
}

/// A binding's word on the key line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Word {
    pub text: &'static str,
    /// Its place on the line, left to right.
    pub at: u8,
    /// When the line is too narrow, the words with the lowest `keep` go first.
    pub keep: u8,
    /// The modes whose key line shows it (within the binding's own).
    pub modes: Modes,
}

/// Keys that do one thing in some modes and states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Binding {
    pub codes: &'static [KeyCode],
    pub modes: Modes,
    pub when: When,
    pub command: Command,
    pub word: Option<Word>,
}

impl Binding {
    const fn new(codes: &'static [KeyCode], command: Command) -> Binding {
        Binding {
            codes,
            modes: Modes::ALL,
            when: When::Always,
            command,
            word: None,
        }
    }

    const fn modes(mut self, modes: Modes) -> Binding {
        self.modes = modes;
        self
    }

    const fn when(mut self, when: When) -> Binding {
        self.when = when;
        self
    }

    /// Shown on the key line in every mode the binding has.
    const fn word(self, text: &'static str, at: u8, keep: u8) -> Binding {
        let modes = self.modes;
        self.word_in(text, at, keep, modes)
    }

    const fn word_in(mut self, text: &'static str, at: u8, keep: u8, modes: Modes) -> Binding {
        self.word = Some(Word {
            text,
            at,
            keep,
            modes,
        });
        self
    }

    fn applies(&self, code: KeyCode, s: &KeyState) -> bool {
        self.codes.contains(&code) && self.modes.contains(s.mode) && self.when.holds(s)
    }
}

/// A row of `? help` (and of the README's table): its keys' name, what they do, and
/// the bindings it documents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub name: &'static str,
    pub help: &'static str,
    pub bindings: &'static [Binding],
}

const fn row(name: &'static str, help: &'static str, bindings: &'static [Binding]) -> Row {
    Row {
        name,
        help,
        bindings,
    }
}

use Command as C;
use KeyCode::{Char as K, Down, End, Enter, Esc, Home, Left, Right, Up};

const DIGITS: &[KeyCode] = &[K('1'), K('2'), K('3'), K('4'), K('5')];

// The words' keep: 9 is never dropped; the mode's own keys 7–8; w, Esc 6; p 5; 1-5 4;
// space 3; +- 2.
const MODE_ROW: Row = row(
    "1 … 5",
    "mode: speed regulation, position PID, identify, model design, cross-coupled",
    &[Binding::new(DIGITS, C::Mode).word("1-5 mode", 60, 4)],
);
const THEME_ROW: Row = row(
    "t",
    "next colour theme (its name in the status line)",
    &[Binding::new(&[K('t')], C::Theme)],
);
const TIME_ROW: Row = row(
    "+ / -",
    "time base 2 … 60 s",
    &[
        Binding::new(&[K('+'), K('=')], C::TimeBaseUp).word_in("+- time", 41, 2, M1),
        Binding::new(&[K('-')], C::TimeBaseDown),
    ],
);
const AUTOSCALE_ROW: Row = row(
    "A",
    "autoscale on / off (off keeps the current scale); the status line says which",
    &[Binding::new(&[K('A')], C::Autoscale)],
);
const TRIGGER_ROW: Row = row(
    "T",
    "trigger: each set-point step at t = 0, the previous step dim beside it (said on / off)",
    &[Binding::new(&[K('T')], C::Trigger)],
);
const DISPLAY_ROW: Row = row(
    "v",
    "sweep / roll: the traces written left to right over the time base and wrapping, the \
     old trace erased just ahead (a frame changes only the columns new samples reach: the \
     display for a slow link), or scrolling under the newest sample; the header says which",
    &[Binding::new(&[K('v')], C::Display)],
);
const FINE_ROW: Row = row(
    "f",
    "fine steps for ← →: ×1.01 instead of ×1.1 (f again for coarse; said which)",
    &[Binding::new(&[K('f')], C::Fine)],
);
const APPLY_ROW: Row = row(
    "a",
    "apply the selected tuning rule (Z-N PID if none is selected) (mode 2)",
    &[Binding::new(&[K('a')], C::ApplyRule)
        .modes(M2)
        .word("a apply", 17, 7)],
);
const DESIGN_ROW: Row = row(
    "D",
    "design a PID for the model (identified in mode 3, else paper 000's) to the spec (mode 4)",
    &[Binding::new(&[K('D')], C::Design)
        .modes(M4)
        .word("D design", 9, 8)],
);

/// The keys of a live session (the simulator or a brick).
pub const LIVE: &[Row] = &[
    MODE_ROW,
    row(
        "?",
        "this help: every key, the step-metric definitions and what happens on a brick \
         (↑ ↓ PgUp PgDn Home End scroll it, any other key closes it)",
        &[Binding::new(&[K('?')], C::Help).word("? help", 90, 9)],
    ),
    row(
        "q, Ctrl-C",
        "quit: the motors stop and the terminal is restored",
        &[Binding::new(&[K('q')], C::Quit).word("q quit", 91, 9)],
    ),
    row(
        "R",
        "after a brick error: reconnect (the header says \"✗ no brick\", the recording was \
         closed with its sidecar and the status line says where; w, s, d, r, z wait for R; \
         the new session records when w asks)",
        &[
            Binding::new(&[K('R')], C::Reconnect)
                .when(When::Lost)
                .word("R reconnect", 0, 9),
            Binding::new(&[K('w'), K('s'), K('d'), K('r'), K('z')], C::NoBrick)
                .when(When::Lost)
                .word("no brick: nothing runs or records", 99, 8),
        ],
    ),
    row(
        "Esc",
        "abort the running experiment; the motor is left stopped",
        &[Binding::new(&[Esc], C::Abort).word_in("Esc abort", 30, 6, M235)],
    ),
    row(
        "w",
        "start / stop recording a datalog (CSV + sidecar) in logs/; the file is shown in \
         the header",
        &[Binding::new(&[K('w')], C::Record).word("w record", 50, 6)],
    ),
    row(
        "p",
        "write the screen's lab-report figure (PNG, 1600×1000) to logs/, named after the \
         datalog being recorded",
        &[Binding::new(&[K('p')], C::Figure).word("p figure", 51, 5)],
    ),
    row(
        "L",
        "the lab sheet beside the plots (over them below 120 columns): the mode's lab \
         steps from the papers as a checklist, each ticked once the session has done it, \
         with the numbers to write down and the paper's value beside them (L again closes \
         it; every other key works as before)",
        &[Binding::new(&[K('L')], C::LabSheet).word("L sheet", 52, 5)],
    ),
    row(
        "W",
        "with the lab sheet open: write the lab report (as nxtscope report) of the \
         datalogs this session recorded with w, to logs/report-TIME.md with its figures \
         in logs/report-TIME_files/ (never over a file); the status line says where",
        &[Binding::new(&[K('W')], C::WriteReport)
            .when(When::Sheet)
            .word("W report", 53, 8)],
    ),
    THEME_ROW,
    row(
        "space",
        "freeze the display (acquisition and recording go on)",
        &[Binding::new(&[K(' ')], C::Freeze).word_in("space freeze", 40, 3, M1)],
    ),
    TIME_ROW,
    AUTOSCALE_ROW,
    TRIGGER_ROW,
    DISPLAY_ROW,
    row(
        "↑ ↓",
        "select a gain, the step size, the spec's limits or a tuning rule (modes 2, 4); \
         mode 1: the speed set-point ±5 %",
        &[
            Binding::new(&[Up], C::SpeedUp)
                .modes(M1)
                .word("↑↓ speed", 10, 7),
            Binding::new(&[Down], C::SpeedDown).modes(M1),
            Binding::new(&[Up], C::SelectUp)
                .modes(M24)
                .word_in("↑↓ select", 10, 7, M2),
            Binding::new(&[Down], C::SelectDown)
                .modes(M24)
                .word_in("↑↓←→ gains", 15, 7, M4),
        ],
    ),
    row(
        "← →",
        "adjust the selected value ×1.1 (fine ×1.01 with Shift or f); mode 1: as ↑ ↓",
        &[
            Binding::new(&[Right], C::SpeedUp).modes(M1),
            Binding::new(&[Left], C::SpeedDown).modes(M1),
            Binding::new(&[Left], C::AdjustDown)
                .modes(M24)
                .word_in("←→ adjust", 11, 7, M2),
            Binding::new(&[Right], C::AdjustUp).modes(M24),
        ],
    ),
    FINE_ROW,
    row(
        "Enter",
        "type an exact value for the selected row (checked: Kp 0 … 100 %/deg, Ki 0 … 1000, \
         Kd 0 … 10, step ±100 000°; a bad value keeps the field open and says the range; \
         Backspace, Esc leaves it), or apply the selected rule",
        &[Binding::new(&[Enter], C::EnterRow)
            .modes(M24)
            .word_in("⏎ type/apply", 12, 7, M2)],
    ),
    row(
        "s",
        "set-point step (modes 2, 4); run the open-loop step (3) or the two-motor test (5)",
        &[
            Binding::new(&[K('s')], C::Step)
                .modes(M24)
                .word("s step", 14, 8),
            Binding::new(&[K('s')], C::RunIdentify)
                .modes(M3)
                .word("s run step", 14, 8),
            Binding::new(&[K('s')], C::RunCrossCoupled)
                .modes(M5)
                .word("s run", 14, 8),
        ],
    ),
    row(
        "c",
        "mode 1's speed convention: the firmware's % (counts per 101 ms: 50 % is 495 deg/s) \
         or paper 000's ROBOTC % of nMaxRegulatedSpeedNxt = 500 deg/s (50 % is 250 deg/s)",
        &[Binding::new(&[K('c')], C::SpeedConvention)
            .modes(M1)
            .word("c convention", 19, 5)],
    ),
    row(
        "m",
        "the model mode 3's s identifies: paper 000's position model (100 % for 10 s) or \
         paper 001's first-order speed model (90 % for 1 s)",
        &[Binding::new(&[K('m')], C::IdentifyModel)
            .modes(M3)
            .word("m model", 15, 7)],
    ),
    row(
        "r / z",
        "relay test / Z-N oscillation search (mode 2), with their progress",
        &[
            Binding::new(&[K('r')], C::Relay)
                .modes(M2)
                .word("r relay", 15, 7),
            Binding::new(&[K('z')], C::ZnSearch)
                .modes(M2)
                .word("z Z-N", 16, 7),
        ],
    ),
    APPLY_ROW,
    row(
        "d",
        "hold the wheel / let go (the simulator alone; on a brick the status line says to \
         hold it by hand, and the session goes on)",
        &[
            Binding::new(&[K('d')], C::Hold)
                .when(When::OnSimulator)
                .word_in("d hold", 18, 7, M1),
            Binding::new(&[K('d')], C::HoldByHand).when(When::OnBrick),
        ],
    ),
    DESIGN_ROW,
    row(
        "replay",
        "nxtscope --backend replay:FILE plays a saved log (? there lists its keys)",
        &[],
    ),
];

const fn replay(cmd: ReplayCmd) -> Command {
    Command::Replay(cmd)
}

/// The keys of a replay (`--backend replay:FILE`).
pub const REPLAY: &[Row] = &[
    row(
        "k",
        "play / pause (at the end: play again from the start)",
        &[Binding::new(&[K('k')], replay(ReplayCmd::TogglePause)).word("k play/pause", 1, 8)],
    ),
    row(
        "< / >",
        "playback speed ×0.25 ×0.5 ×1 ×2 ×4 ×8",
        &[
            Binding::new(&[K('<')], replay(ReplayCmd::Slower)).word("< > speed", 2, 7),
            Binding::new(&[K('>')], replay(ReplayCmd::Faster)),
        ],
    ),
    row(
        "[ / ]",
        "seek 5 s back / forward (back rebuilds the traces exactly as a straight play)",
        &[
            Binding::new(&[K('[')], replay(ReplayCmd::SeekBy(-SEEK_STEP_S))).word("[ ] ±5 s", 3, 6),
            Binding::new(&[K(']')], replay(ReplayCmd::SeekBy(SEEK_STEP_S))),
        ],
    ),
    row(
        "Home, 0",
        "back to the start",
        &[Binding::new(&[Home, K('0')], replay(ReplayCmd::ToStart)).word("Home End", 4, 6)],
    ),
    row(
        "End",
        "to the end (the replay pauses there, as it does when the log ends)",
        &[Binding::new(&[End], replay(ReplayCmd::ToEnd))],
    ),
    row(
        "p",
        "write the replayed screen's figure (PNG) to logs/, named after the log",
        &[Binding::new(&[K('p')], C::Figure)],
    ),
    MODE_ROW,
    row(
        "?",
        "this help (↑ ↓ PgUp PgDn Home End scroll it, any other key closes it)",
        &[Binding::new(&[K('?')], C::Help).word("? help", 90, 9)],
    ),
    row(
        "q, Ctrl-C",
        "quit: the terminal is restored (no brick is driven)",
        &[Binding::new(&[K('q')], C::Quit).word("q quit", 91, 9)],
    ),
    THEME_ROW,
    row(
        "space",
        "freeze the display (the replay goes on)",
        &[Binding::new(&[K(' ')], C::Freeze).word_in("space freeze", 40, 3, M1)],
    ),
    TIME_ROW,
    AUTOSCALE_ROW,
    TRIGGER_ROW,
    DISPLAY_ROW,
    row(
        "↑ ↓ ← → ⏎",
        "select, adjust or type the gains and the spec's limits (✓/✗ follow them) \
         (modes 2, 4)",
        &[
            Binding::new(&[Up, Down, Left, Right], C::SetpointIsTheLogs).modes(M1),
            Binding::new(&[Up], C::SelectUp).modes(M24),
            Binding::new(&[Down], C::SelectDown).modes(M24),
            Binding::new(&[Left], C::AdjustDown).modes(M24),
            Binding::new(&[Right], C::AdjustUp).modes(M24),
            Binding::new(&[Enter], C::EnterRow).modes(M24),
        ],
    ),
    FINE_ROW,
    row(
        "r / z",
        "Ku, Tu of the relay test / oscillation search replayed so far (mode 2)",
        &[
            Binding::new(&[K('r')], replay(ReplayCmd::Analyse(Analysis::Relay)))
                .modes(M2)
                .word("r/z Ku, Tu", 15, 7),
            Binding::new(&[K('z')], replay(ReplayCmd::Analyse(Analysis::ZnSearch))).modes(M2),
        ],
    ),
    row(
        "s",
        "fit the step replayed so far (mode 3); E of the runs so far (mode 5)",
        &[
            Binding::new(&[K('s')], replay(ReplayCmd::Analyse(Analysis::Fit)))
                .modes(M3)
                .word("s fit", 14, 7),
            Binding::new(
                &[K('s')],
                replay(ReplayCmd::Analyse(Analysis::CrossCoupled)),
            )
            .modes(M5)
            .word("s E", 14, 7),
            Binding::new(&[K('s')], C::NoMotor).modes(M24),
        ],
    ),
    APPLY_ROW,
    DESIGN_ROW,
    row(
        "w, d, Esc",
        "nothing to record, hold or abort: the file is a recording",
        &[
            Binding::new(&[K('w')], C::NothingToRecord),
            Binding::new(&[K('d')], C::NoMotor),
            Binding::new(&[Esc], C::Nothing),
        ],
    ),
];

/// The table for a live session or a replay.
pub fn rows(replay: bool) -> &'static [Row] {
    if replay { REPLAY } else { LIVE }
}

/// The first binding in `table` that applies to `code` in state `s`.
pub fn binding(table: &'static [Row], s: &KeyState, code: KeyCode) -> Option<&'static Binding> {
    table
        .iter()
        .flat_map(|r| r.bindings.iter())
        .find(|b| b.applies(code, s))
}

/// What `code` asks for in state `s`, if anything.
pub fn command(table: &'static [Row], s: &KeyState, code: KeyCode) -> Option<Command> {
    binding(table, s, code).map(|b| b.command)
}

/// The words the key line shows in state `s`, left to right, each once.
pub fn words(table: &'static [Row], s: &KeyState) -> Vec<Word> {
    let mut out: Vec<Word> = Vec::new();
    for b in table.iter().flat_map(|r| r.bindings.iter()) {
        let Some(w) = b.word else { continue };
        let shown = b.modes.contains(s.mode) && w.modes.contains(s.mode) && b.when.holds(s);
        // A key an earlier binding takes in this state is not this binding's to show.
        let first = b
            .codes
            .first()
            .is_some_and(|c| binding(table, s, *c).is_some_and(|f| f == b));
        if shown && first && !out.iter().any(|o| o.text == w.text) {
            out.push(w);
        }
    }
    out.sort_by_key(|w| w.at);
    out
}

/// The key line in `width` columns: every word if it fits, else the words shortened
/// ("select" to "sel", …) and single-spaced, and then the words kept least dropped
/// until it fits ("? help" and "q quit" stay).
pub fn key_line(table: &'static [Row], s: &KeyState, width: usize) -> String {
    let mut words = words(table, s);
    let join = |w: &[Word], short: bool| -> String {
        let sep = if short { " " } else { "  " };
        w.iter()
            .map(|w| {
                if short {
                    shorten(w.text)
                } else {
                    w.text.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join(sep)
    };
    let line = join(&words, false);
    if line.chars().count() <= width {
        return line;
    }
    loop {
        let line = join(&words, true);
        if line.chars().count() <= width {
            return line;
        }
        // The least kept, the rightmost of those; never a 9.
        let drop = words
            .iter()
            .enumerate()
            .filter(|(_, w)| w.keep < 9)
            .min_by_key(|(i, w)| (w.keep, std::cmp::Reverse(*i)))
            .map(|(i, _)| i);
        match drop {
            Some(i) => {
                words.remove(i);
            }
            None => return line,
        }
    }
}

/// A word in its short form.
fn shorten(text: &str) -> String {
    let mut short = text.to_string();
    for (long, brief) in [
        ("no brick: nothing runs or records", "no brick"),
        ("select", "sel"),
        ("adjust", "adj"),
        ("type/apply", "type"),
        ("record", "rec"),
        ("figure", "fig"),
        ("abort", "abrt"),
        ("play/pause", "play"),
    ] {
        short = short.replace(long, brief);
    }
    short
}

/// The README's table of `table`'s keys, as Markdown.
pub fn markdown(table: &[Row], what: &str) -> String {
    let mut out = format!("| key | {what} |\n|---|---|\n");
    for r in table {
        out.push_str(&format!("| `{}` | {} |\n", r.name, r.help));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(mode: LabMode, lost: bool, simulated: bool) -> KeyState {
        KeyState {
            mode,
            lost,
            simulated,
            sheet: false,
        }
    }

    /// Every state a session can be in.
    fn states() -> Vec<(bool, KeyState)> {
        let mut out = Vec::new();
        for mode in LabMode::ALL {
            for (lost, simulated) in [(false, true), (false, false), (true, true), (true, false)] {
                out.push((false, state(mode, lost, simulated)));
                let sheet = KeyState {
                    sheet: true,
                    ..state(mode, lost, simulated)
                };
                out.push((false, sheet));
            }
            out.push((true, state(mode, false, true)));
        }
        out
    }

    #[test]
    fn every_binding_acts_in_some_state() {
        // A binding that an earlier one always takes would be a key the help promises
        // and nothing does.
        for replay in [false, true] {
            let table = rows(replay);
            for (ri, r) in table.iter().enumerate() {
                for b in r.bindings {
                    let reached = states()
                        .iter()
                        .filter(|(rp, _)| *rp == replay)
                        .any(|(_, s)| {
                            b.codes
                                .iter()
                                .any(|c| binding(table, s, *c).is_some_and(|f| f == b))
                        });
                    assert!(reached, "replay {replay}: row {ri} '{}': {b:?}", r.name);
                }
            }
        }
    }

    #[test]
    fn the_key_line_keeps_help_and_quit_and_fits_80_columns() {
        for (replay, s) in states() {
            let line = key_line(rows(replay), &s, 79);
            assert!(line.chars().count() <= 79, "{s:?}: {line}");
            assert!(
                line.contains("? help") && line.contains("q quit"),
                "{s:?}: {line}"
            );
            if s.lost {
                assert!(line.starts_with("R reconnect"), "{line}");
            }
        }
    }

    #[test]
    fn the_key_line_shows_the_modes_own_keys_first() {
        let s = state(LabMode::Position, false, true);
        assert_eq!(
            key_line(LIVE, &s, 200),
            "↑↓ select  ←→ adjust  ⏎ type/apply  s step  r relay  z Z-N  a apply  \
             Esc abort  w record  p figure  L sheet  1-5 mode  ? help  q quit"
        );
        // At 80 columns: shortened, single-spaced, then 1-5 and p dropped (keep 4, 5).
        assert_eq!(
            key_line(LIVE, &s, 79),
            "↑↓ sel ←→ adj ⏎ type s step r relay z Z-N a apply Esc abrt w rec ? help q quit"
        );
        // Mode 1 on a brick: no d.
        let brick = state(LabMode::SpeedReg, false, false);
        assert!(!key_line(LIVE, &brick, 200).contains("d hold"));
        let sim = state(LabMode::SpeedReg, false, true);
        assert!(
            key_line(LIVE, &sim, 200).starts_with("↑↓ speed  d hold  c convention  space freeze")
        );
    }

    #[test]
    fn w_writes_the_report_only_with_the_lab_sheet_open() {
        let closed = state(LabMode::Identify, false, true);
        assert_eq!(command(LIVE, &closed, K('L')), Some(C::LabSheet));
        assert_eq!(command(LIVE, &closed, K('W')), None);
        assert!(!key_line(LIVE, &closed, 200).contains("W report"));
        let open = KeyState {
            sheet: true,
            ..closed
        };
        assert_eq!(command(LIVE, &open, K('W')), Some(C::WriteReport));
        // Kept on an 80-column line (mode 3's own keys stay too), and after a brick error.
        let line = key_line(LIVE, &open, 79);
        assert!(
            line.contains("W report") && line.contains("s run step"),
            "{line}"
        );
        let lost = KeyState { lost: true, ..open };
        assert_eq!(command(LIVE, &lost, K('W')), Some(C::WriteReport));
        // A replay has no session recordings and no sheet.
        assert_eq!(command(REPLAY, &open, K('L')), None);
        assert_eq!(command(REPLAY, &open, K('W')), None);
    }

    #[test]
    fn lost_keys_say_reconnect_first_and_r_reconnects() {
        let s = state(LabMode::Position, true, true);
        for c in ['w', 's', 'd', 'r', 'z'] {
            assert_eq!(command(LIVE, &s, K(c)), Some(C::NoBrick), "{c}");
        }
        assert_eq!(command(LIVE, &s, K('R')), Some(C::Reconnect));
        let here = state(LabMode::Position, false, true);
        assert_eq!(command(LIVE, &here, K('R')), None);
        assert_eq!(command(LIVE, &here, K('s')), Some(C::Step));
    }

    #[test]
    fn the_readme_lists_the_keys_as_the_table_does() {
        let readme = include_str!("../../README.md");
        for (table, what) in [(LIVE, "what it does"), (REPLAY, "in a replay")] {
            let md = markdown(table, what);
            assert!(
                readme.contains(&md),
                "README.md should hold this table (keys::markdown):\n{md}"
            );
        }
    }
}
