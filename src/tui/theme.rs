//! Colour themes of the TUI: named colours (background, text, border, title, the traces
//! angle, speed, pwm, setpoint, model and previous, the status colours ok, warn and
//! error, and highlight) loaded from TOML files whose format `themes/README.md`
//! documents. The shipped themes ([`BUILTIN`]: dark, light, high-contrast, monochrome)
//! are compiled into the binary, so an installed binary works anywhere; a theme file of
//! the same name in the user's config folder (`$XDG_CONFIG_HOME/nxtscope/themes/NAME.toml`,
//! that is `dirs::config_dir()/nxtscope/themes/`, see [`user_dir`]) overrides the
//! built-in one, and any other file there adds a theme. A broken user file never stops
//! the program: [`ThemeSet::load`] skips it, keeps the built-in of that name and reports
//! the error, with file, line and key, in [`ThemeSet::warnings`]. `NO_COLOR` set to any
//! non-empty value (per <https://no-color.org>) means no colour at all
//! ([`no_color_from_env`], [`Theme::no_color`]).

use std::fmt::Write as _;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use ratatui::style::{Color, Style};
use toml::de::{DeTable, DeValue};

/// The shipped themes, `(name, TOML text)`, in the order the `t` key cycles through them.
/// The first, `dark`, is the default.
pub const BUILTIN: [(&str, &str); 4] = [
    ("dark", include_str!("../../themes/dark.toml")),
    ("light", include_str!("../../themes/light.toml")),
    (
        "high-contrast",
        include_str!("../../themes/high-contrast.toml"),
    ),
    ("monochrome", include_str!("../../themes/monochrome.toml")),
];

/// The name of the default theme.
pub const DEFAULT_THEME: &str = "dark";

/// The colour keys every theme file must set, in the order of [`Theme`]'s fields.
pub const COLOUR_KEYS: [&str; 14] = [
    "background",
    "text",
    "border",
    "title",
    "angle",
    "speed",
    "pwm",
    "setpoint",
    "model",
    "previous",
    "ok",
    "warn",
    "error",
    "highlight",
];

/// Keys a theme file may set besides the colours: free text, for people reading it.
const TEXT_KEYS: [&str; 2] = ["name", "description"];

/// What a colour value may be, said in every "not a colour" message.
const COLOUR_FORMS: &str = "use #rrggbb, a colour name, ansi:N or reset";

/// A colour theme: one colour for each part of the screen.
#[derive(Debug, Clone, PartialEq)]
pub struct Theme {
    /// The theme's name: its file name without `.toml` (this is what `get` and
    /// `next_after` take; a `name` key in the file is for readers only).
    pub name: String,
    /// Behind everything.
    pub background: Color,
    /// Ordinary text: values, labels, the key bar.
    pub text: Color,
    /// Block borders and chart axes.
    pub border: Color,
    /// Block titles and the header.
    pub title: Color,
    /// Trace: the measured angle.
    pub angle: Color,
    /// Trace: the measured speed.
    pub speed: Color,
    /// Trace: the applied PWM.
    pub pwm: Color,
    /// Trace: the set-point.
    pub setpoint: Color,
    /// Trace: a model's prediction.
    pub model: Color,
    /// Trace: the previous run, shown behind the current one (meant to be dim).
    pub previous: Color,
    /// A check that passes (✓).
    pub ok: Color,
    /// Something to watch: timing jitter, saturation.
    pub warn: Color,
    /// A check that fails (✗), a backend error.
    pub error: Color,
    /// The selected item, e.g. the gain being edited.
    pub highlight: Color,
    /// No colour at all (`NO_COLOR`): [`Theme::style`] then returns a plain style.
    pub no_color: bool,
}

impl Theme {
    /// The style for something drawn in `fg` on the theme's background; with
    /// `no_color`, the plain style (no foreground, no background), so the terminal's own
    /// colours are used. Modifiers (bold, reversed) the caller adds still apply.
    pub fn style(&self, fg: Color) -> Style {
        if self.no_color {
            Style::default()
        } else {
            Style::default().fg(fg).bg(self.background)
        }
    }

    /// Whether traces must be told apart by their shape, not their colour: without
    /// colour (`NO_COLOR`), or in a theme whose traces are all greys (monochrome), where
    /// the brightness alone would not tell a set-point from an angle.
    pub fn shapes_tell_traces_apart(&self) -> bool {
        self.no_color
            || [
                self.angle,
                self.speed,
                self.pwm,
                self.setpoint,
                self.model,
                self.previous,
            ]
            .into_iter()
            .all(is_grey)
    }

    /// The theme for `NO_COLOR`: every colour [`Color::Reset`] and `no_color` set.
    pub fn no_color() -> Theme {
        Theme {
            no_color: true,
            ..Theme::all_reset("no-color")
        }
    }

    /// Every colour the terminal's default: what a built-in theme falls back to if its
    /// text were ever broken (the tests make sure it is not).
    fn all_reset(name: &str) -> Theme {
        let r = Color::Reset;
        Theme {
            name: name.to_owned(),
            background: r,
            text: r,
            border: r,
            title: r,
            angle: r,
            speed: r,
            pwm: r,
            setpoint: r,
            model: r,
            previous: r,
            ok: r,
            warn: r,
            error: r,
            highlight: r,
            no_color: false,
        }
    }

    /// The colour slot of a key of [`COLOUR_KEYS`].
    fn slot(&mut self, key: &str) -> Option<&mut Color> {
        Some(match key {
            "background" => &mut self.background,
            "text" => &mut self.text,
            "border" => &mut self.border,
            "title" => &mut self.title,
            "angle" => &mut self.angle,
            "speed" => &mut self.speed,
            "pwm" => &mut self.pwm,
            "setpoint" => &mut self.setpoint,
            "model" => &mut self.model,
            "previous" => &mut self.previous,
            "ok" => &mut self.ok,
            "warn" => &mut self.warn,
            "error" => &mut self.error,
            "highlight" => &mut self.highlight,
            _ => return None,
        })
    }

    /// Parses the theme `name` from the TOML `text` read from `source` (used in error
    /// messages only). Every key of [`COLOUR_KEYS`] is required, `name` and
    /// `description` are optional strings, and any other key is an error (it is most
    /// likely a typo). The first problem found is returned.
    pub fn parse(name: &str, text: &str, source: &Path) -> Result<Theme, ThemeError> {
        let table = DeTable::parse(text).map_err(|e| syntax_error(e, text, source))?;
        let mut theme = Theme::all_reset(name);
        let mut seen = [false; COLOUR_KEYS.len()];
        // The table is ordered by key; report problems in the order of the file.
        let mut entries: Vec<_> = table.get_ref().iter().collect();
        entries.sort_by_key(|(key, _)| key.span().start);
        for (key, value) in entries {
            let key_name: &str = key.get_ref();
            let value_line = line_of(text, value.span().start);
            if TEXT_KEYS.contains(&key_name) {
                if !value.get_ref().is_str() {
                    return Err(ThemeError::NotAString {
                        file: source.to_owned(),
                        line: value_line,
                        key: key_name.to_owned(),
                        found: value.get_ref().type_str(),
                    });
                }
                continue;
            }
            let Some(index) = COLOUR_KEYS.iter().position(|k| *k == key_name) else {
                return Err(ThemeError::UnknownKey {
                    file: source.to_owned(),
                    line: line_of(text, key.span().start),
                    key: key_name.to_owned(),
                    suggestion: suggest(key_name),
                });
            };
            let DeValue::String(value_text) = value.get_ref() else {
                return Err(ThemeError::NotAString {
                    file: source.to_owned(),
                    line: value_line,
                    key: key_name.to_owned(),
                    found: value.get_ref().type_str(),
                });
            };
            let colour = parse_colour(value_text).ok_or_else(|| ThemeError::BadColour {
                file: source.to_owned(),
                line: value_line,
                key: key_name.to_owned(),
                value: value_text.to_string(),
            })?;
            if let Some(slot) = theme.slot(key_name) {
                *slot = colour;
            }
            seen[index] = true;
        }
        let missing: Vec<&'static str> = COLOUR_KEYS
            .iter()
            .zip(seen)
            .filter(|(_, seen)| !seen)
            .map(|(key, _)| *key)
            .collect();
        if !missing.is_empty() {
            return Err(ThemeError::MissingKeys {
                file: source.to_owned(),
                keys: missing,
            });
        }
        Ok(theme)
    }
}

/// Parses a colour value: `#rrggbb`, one of the 16 ANSI colour names (`black`, `red`,
/// `green`, `yellow`, `blue`, `magenta`, `cyan`, `gray`, `darkgray`, `lightred`,
/// `lightgreen`, `lightyellow`, `lightblue`, `lightmagenta`, `lightcyan`, `white`),
/// `reset` (the terminal's default) or `ansi:N` (N in 0..=255, the 256-colour palette).
/// Case does not matter; names may be written with `-`, `_` or spaces (`light-blue`) and
/// `grey` for `gray`. `None` if it is none of these.
pub fn parse_colour(value: &str) -> Option<Color> {
    let value = value.trim().to_ascii_lowercase();
    if let Some(hex) = value.strip_prefix('#') {
        if hex.len() != 6 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        let channel = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).ok();
        return Some(Color::Rgb(channel(0)?, channel(2)?, channel(4)?));
    }
    if let Some(index) = value.strip_prefix("ansi:") {
        let index = index.trim();
        if index.is_empty() || !index.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        return index.parse::<u8>().ok().map(Color::Indexed);
    }
    let name: String = value
        .chars()
        .filter(|c| !matches!(c, '-' | '_' | ' '))
        .collect();
    Some(match name.replace("grey", "gray").as_str() {
        "reset" => Color::Reset,
        "black" => Color::Black,
        "red" => Color::Red,
        "green" => Color::Green,
        "yellow" => Color::Yellow,
        "blue" => Color::Blue,
        "magenta" => Color::Magenta,
        "cyan" => Color::Cyan,
        "gray" => Color::Gray,
        "darkgray" => Color::DarkGray,
        "lightred" => Color::LightRed,
        "lightgreen" => Color::LightGreen,
        "lightyellow" => Color::LightYellow,
        "lightblue" => Color::LightBlue,
        "lightmagenta" => Color::LightMagenta,
        "lightcyan" => Color::LightCyan,
        "white" => Color::White,
        _ => return None,
    })
}

/// Why a theme file could not be used. Every message starts with the file (the home
/// folder shown as `~`), then the line (1-based) and the key where there is one.
#[derive(Debug, thiserror::Error)]
pub enum ThemeError {
    /// The file or the themes folder could not be read.
    #[error("{}: cannot read it: {source}", show(file))]
    Io {
        /// The file or folder.
        file: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// Not valid TOML.
    #[error("{}: not valid TOML: {message}", at(file, *line, key.as_deref()))]
    Syntax {
        /// The file.
        file: PathBuf,
        /// Where the parser stopped (1-based), when it says.
        line: Option<usize>,
        /// The key on that line, if the line has one.
        key: Option<String>,
        /// What the parser said.
        message: String,
    },
    /// A colour key whose value is not a colour.
    #[error("{}: '{value}' is not a colour ({COLOUR_FORMS})", at(file, Some(*line), Some(key)))]
    BadColour {
        /// The file.
        file: PathBuf,
        /// The line of the value (1-based).
        line: usize,
        /// The key.
        key: String,
        /// The value as written.
        value: String,
    },
    /// A value that is not a quoted string.
    #[error(
        "{}: expected a quoted string such as \"#5fafff\" or \"lightblue\", found {found}",
        at(file, Some(*line), Some(key))
    )]
    NotAString {
        /// The file.
        file: PathBuf,
        /// The line of the value (1-based).
        line: usize,
        /// The key.
        key: String,
        /// The TOML type found instead ("integer", "table", ...).
        found: &'static str,
    },
    /// A key that is not a theme key (most likely a typo).
    #[error("{}: unknown key ({})", at(file, Some(*line), Some(key)), unknown_hint(*suggestion))]
    UnknownKey {
        /// The file.
        file: PathBuf,
        /// The line of the key (1-based).
        line: usize,
        /// The key as written.
        key: String,
        /// The theme key it most likely means.
        suggestion: Option<&'static str>,
    },
    /// Colour keys the file does not set (all of them are required).
    #[error("{}: {}", show(file), missing_list(keys))]
    MissingKeys {
        /// The file.
        file: PathBuf,
        /// The keys missing, in the order of [`COLOUR_KEYS`]; never empty.
        keys: Vec<&'static str>,
    },
}

impl ThemeError {
    /// The file (or folder) the error is about.
    pub fn file(&self) -> &Path {
        match self {
            ThemeError::Io { file, .. }
            | ThemeError::Syntax { file, .. }
            | ThemeError::BadColour { file, .. }
            | ThemeError::NotAString { file, .. }
            | ThemeError::UnknownKey { file, .. }
            | ThemeError::MissingKeys { file, .. } => file,
        }
    }

    /// The line (1-based), where the error has one.
    pub fn line(&self) -> Option<usize> {
        match self {
            ThemeError::Syntax { line, .. } => *line,
            ThemeError::BadColour { line, .. }
            | ThemeError::NotAString { line, .. }
            | ThemeError::UnknownKey { line, .. } => Some(*line),
            ThemeError::Io { .. } | ThemeError::MissingKeys { .. } => None,
        }
    }

    /// The key, where the error has one (the first missing key for `MissingKeys`).
    pub fn key(&self) -> Option<&str> {
        match self {
            ThemeError::Syntax { key, .. } => key.as_deref(),
            ThemeError::BadColour { key, .. }
            | ThemeError::NotAString { key, .. }
            | ThemeError::UnknownKey { key, .. } => Some(key),
            ThemeError::MissingKeys { keys, .. } => keys.first().copied(),
            ThemeError::Io { .. } => None,
        }
    }
}

/// A path for a message: under the home folder, written from `~`.
fn show(path: &Path) -> String {
    if let Some(home) = dirs::home_dir()
        && let Ok(rest) = path.strip_prefix(&home)
        && !rest.as_os_str().is_empty()
    {
        return Path::new("~").join(rest).display().to_string();
    }
    path.display().to_string()
}

/// "FILE: line N, key 'K'", leaving out what is unknown.
fn at(file: &Path, line: Option<usize>, key: Option<&str>) -> String {
    let mut out = show(file);
    out.push(':');
    let mut sep = " ";
    if let Some(line) = line {
        let _ = write!(out, " line {line}");
        sep = ", ";
    }
    if let Some(key) = key {
        let _ = write!(out, "{sep}key '{key}'");
    }
    out
}

fn unknown_hint(suggestion: Option<&str>) -> String {
    match suggestion {
        Some(key) => format!("did you mean '{key}'?"),
        None => format!(
            "the keys are {}, and optionally {}",
            COLOUR_KEYS.join(", "),
            TEXT_KEYS.join(" and ")
        ),
    }
}

fn missing_list(keys: &[&str]) -> String {
    let quoted: Vec<String> = keys.iter().map(|k| format!("'{k}'")).collect();
    if quoted.len() == 1 {
        format!(
            "key {} is missing (every colour key is required)",
            quoted[0]
        )
    } else {
        format!(
            "keys {} are missing (every colour key is required)",
            quoted.join(", ")
        )
    }
}

/// The 1-based line of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    let end = at.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// A TOML syntax error, with the line from its span and the key written on that line.
fn syntax_error(error: toml::de::Error, text: &str, source: &Path) -> ThemeError {
    let line = error.span().map(|span| line_of(text, span.start));
    let key = line
        .and_then(|line| text.lines().nth(line - 1))
        .and_then(key_on_line);
    let message = error
        .message()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    ThemeError::Syntax {
        file: source.to_owned(),
        line,
        key,
        message,
    }
}

/// The key of a `key = value` line, if it looks like one.
fn key_on_line(line: &str) -> Option<String> {
    let line = line.trim_start();
    if line.starts_with('#') || line.starts_with('[') {
        return None;
    }
    let (key, _) = line.split_once('=')?;
    let key = key.trim().trim_matches(|c| c == '"' || c == '\'').trim();
    (!key.is_empty()).then(|| key.to_owned())
}

/// The theme key closest to a mistyped one, if it is close (edit distance ≤ 2, and at
/// most half the length of what was typed, so `x` does not become `ok`).
fn suggest(key: &str) -> Option<&'static str> {
    let key = key.to_ascii_lowercase();
    COLOUR_KEYS
        .iter()
        .chain(TEXT_KEYS.iter())
        .map(|k| (edit_distance(&key, k), *k))
        .filter(|(d, _)| *d <= 2 && 2 * d <= key.chars().count())
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

/// Levenshtein distance, by characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitute = diagonal + usize::from(ca != *cb);
            diagonal = row[j + 1];
            row[j + 1] = substitute.min(row[j] + 1).min(diagonal + 1);
        }
    }
    row[b.len()]
}

/// The user's themes folder: `dirs::config_dir()/nxtscope/themes` (on Linux
/// `$XDG_CONFIG_HOME/nxtscope/themes`, by default `~/.config/nxtscope/themes`).
pub fn user_dir() -> Option<PathBuf> {
    dirs::config_dir().map(|dir| dir.join("nxtscope").join("themes"))
}

/// Applies `NO_COLOR` (<https://no-color.org>): given the variable's value, whether
/// colour is off. Unset or empty means colour on; any other value means off.
pub fn no_color_from_env(value: Option<&std::ffi::OsStr>) -> bool {
    value.is_some_and(|v| !v.is_empty())
}

/// [`no_color_from_env`] applied to this process's `NO_COLOR`.
pub fn no_color_requested() -> bool {
    no_color_from_env(std::env::var_os("NO_COLOR").as_deref())
}

/// The themes available, in order: the built-ins (each possibly overridden by the user's
/// file of that name), then the user's other themes sorted by name. Never empty, and it
/// always has [`DEFAULT_THEME`].
#[derive(Debug)]
pub struct ThemeSet {
    themes: Vec<Theme>,
    warnings: Vec<ThemeError>,
}

impl ThemeSet {
    /// The built-ins, then the `*.toml` files of `user_dir` if it exists (a file's name
    /// without `.toml` is the theme's name). Bad user files don't abort: they are skipped
    /// and reported in [`warnings`](Self::warnings) (so the caller can show them), and the
    /// built-in of that name stays. A missing folder is not an error.
    pub fn load(user_dir: Option<&Path>) -> ThemeSet {
        let mut warnings = Vec::new();
        let mut themes = Vec::with_capacity(BUILTIN.len());
        for (name, text) in BUILTIN {
            let source = PathBuf::from(format!("themes/{name}.toml (built-in)"));
            match Theme::parse(name, text, &source) {
                Ok(theme) => themes.push(theme),
                Err(e) => {
                    warnings.push(e);
                    themes.push(Theme::all_reset(name));
                }
            }
        }
        if let Some(dir) = user_dir {
            let mut extras = Vec::new();
            for path in theme_files(dir, &mut warnings) {
                let Some(name) = path.file_stem().and_then(|s| s.to_str()) else {
                    continue;
                };
                let loaded = fs::read_to_string(&path)
                    .map_err(|source| ThemeError::Io {
                        file: path.clone(),
                        source,
                    })
                    .and_then(|text| Theme::parse(name, &text, &path));
                match loaded {
                    Ok(theme) => match themes.iter_mut().find(|t| t.name == theme.name) {
                        Some(builtin) => *builtin = theme,
                        None => extras.push(theme),
                    },
                    Err(e) => warnings.push(e),
                }
            }
            extras.sort_by(|a, b| a.name.cmp(&b.name));
            themes.extend(extras);
        }
        ThemeSet { themes, warnings }
    }

    /// [`load`](Self::load) with the user's folder, [`user_dir`].
    pub fn load_default() -> ThemeSet {
        ThemeSet::load(user_dir().as_deref())
    }

    /// The user files that were skipped, and why.
    pub fn warnings(&self) -> &[ThemeError] {
        &self.warnings
    }

    /// The themes' names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.themes.iter().map(|t| t.name.as_str()).collect()
    }

    /// The theme called `name`.
    pub fn get(&self, name: &str) -> Option<&Theme> {
        self.themes.iter().find(|t| t.name == name)
    }

    /// The theme after `name`, wrapping around to the first after the last (the `t`
    /// key). An unknown name gives the default theme.
    pub fn next_after(&self, name: &str) -> &Theme {
        match self.themes.iter().position(|t| t.name == name) {
            Some(i) => &self.themes[(i + 1) % self.themes.len()],
            None => self.default_theme(),
        }
    }

    /// The default theme, [`DEFAULT_THEME`] ("dark", possibly the user's version).
    pub fn default_theme(&self) -> &Theme {
        // `load` always puts every built-in in, so neither fallback is reached.
        self.get(DEFAULT_THEME).unwrap_or(&self.themes[0])
    }
}

/// The `*.toml` files directly in `dir`, sorted; nothing if `dir` does not exist.
fn theme_files(dir: &Path, warnings: &mut Vec<ThemeError>) -> Vec<PathBuf> {
    let entries = match fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Vec::new(),
        Err(source) => {
            warnings.push(ThemeError::Io {
                file: dir.to_owned(),
                source,
            });
            return Vec::new();
        }
    };
    let mut files = Vec::new();
    for entry in entries {
        match entry {
            Ok(entry) => {
                let path = entry.path();
                let is_toml = path.extension().is_some_and(|ext| ext == "toml");
                let has_name = path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .is_some_and(|s| !s.is_empty());
                if is_toml && has_name && path.is_file() {
                    files.push(path);
                }
            }
            Err(source) => warnings.push(ThemeError::Io {
                file: dir.to_owned(),
                source,
            }),
        }
    }
    files.sort();
    files
}

/// Black, white, a named grey, the 256-colour palette's grey ramp, an RGB grey, or the
/// terminal's default: a colour with no hue.
pub fn is_grey(c: Color) -> bool {
    match c {
        Color::Reset | Color::Black | Color::White | Color::Gray | Color::DarkGray => true,
        Color::Indexed(i) => i == 16 || i >= 231,
        Color::Rgb(r, g, b) => r == g && g == b,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsStr;

    /// A complete theme, one `key = "value"` per line from line 1, every colour `value`.
    fn full_theme(value: &str) -> String {
        COLOUR_KEYS
            .iter()
            .map(|k| format!("{k} = \"{value}\"\n"))
            .collect()
    }

    fn parse_err(text: &str) -> ThemeError {
        match Theme::parse("x", text, Path::new("/somewhere/x.toml")) {
            Ok(theme) => panic!("expected an error, parsed {theme:?}"),
            Err(e) => e,
        }
    }

    fn colours(t: &Theme) -> [Color; 14] {
        [
            t.background,
            t.text,
            t.border,
            t.title,
            t.angle,
            t.speed,
            t.pwm,
            t.setpoint,
            t.model,
            t.previous,
            t.ok,
            t.warn,
            t.error,
            t.highlight,
        ]
    }

    fn builtin(name: &str) -> Theme {
        let (_, text) = BUILTIN.iter().find(|(n, _)| *n == name).expect("built-in");
        Theme::parse(name, text, Path::new("builtin")).expect("built-in parses")
    }

    #[test]
    fn every_builtin_parses_and_sets_all_colours() {
        let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, ["dark", "light", "high-contrast", "monochrome"]);
        for (name, text) in BUILTIN {
            let theme = Theme::parse(name, text, Path::new("builtin"))
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(theme.name, name);
            assert!(!theme.no_color);
            for key in COLOUR_KEYS {
                assert!(
                    text.lines().any(|l| l.starts_with(&format!("{key} = "))),
                    "{name} sets {key}"
                );
            }
            for colour in colours(&theme) {
                assert_ne!(colour, Color::Reset, "{name} sets every colour");
            }
            assert_ne!(theme.text, theme.background, "{name}: text readable");
        }
    }

    #[test]
    fn builtin_traces_are_distinct() {
        for name in ["dark", "light", "high-contrast", "monochrome"] {
            let t = builtin(name);
            let traces = [t.angle, t.speed, t.pwm, t.setpoint, t.model, t.previous];
            for (i, a) in traces.iter().enumerate() {
                for b in &traces[i + 1..] {
                    assert_ne!(a, b, "{name}: two traces share a colour");
                }
                assert_ne!(*a, t.background, "{name}: a trace is invisible");
            }
        }
    }

    #[test]
    fn dark_is_the_256_colour_palette_and_previous_is_dim() {
        let t = builtin("dark");
        for colour in colours(&t) {
            assert!(matches!(colour, Color::Indexed(_)), "{colour:?}");
        }
        // The grey ramp is 232 (darkest) ..= 255; previous sits well below the text.
        let (Color::Indexed(previous), Color::Indexed(text)) = (t.previous, t.text) else {
            unreachable!()
        };
        assert!((232..=255).contains(&previous) && previous + 6 <= text);
    }

    #[test]
    fn monochrome_has_only_greys() {
        let t = builtin("monochrome");
        for colour in colours(&t) {
            assert!(is_grey(colour), "{colour:?} is not a grey");
        }
        assert!(t.shapes_tell_traces_apart());
        assert!(Theme::no_color().shapes_tell_traces_apart());
        for name in ["dark", "light", "high-contrast"] {
            assert!(!builtin(name).shapes_tell_traces_apart(), "{name} has hues");
        }
    }

    #[test]
    fn no_color_env() {
        assert!(!no_color_from_env(None));
        assert!(!no_color_from_env(Some(OsStr::new(""))));
        assert!(no_color_from_env(Some(OsStr::new("1"))));
        assert!(no_color_from_env(Some(OsStr::new("0"))), "any value");
    }

    #[test]
    fn style_with_and_without_colour() {
        let plain = Theme::no_color();
        assert!(plain.no_color);
        assert!(colours(&plain).iter().all(|c| *c == Color::Reset));
        let style = plain.style(Color::Red);
        assert_eq!(style, Style::default());
        assert_eq!(style.fg, None);
        assert_eq!(style.bg, None);

        let dark = builtin("dark");
        let style = dark.style(dark.angle);
        assert_eq!(style.fg, Some(dark.angle));
        assert_eq!(style.bg, Some(dark.background));
    }

    #[test]
    fn colour_values() {
        assert_eq!(parse_colour("#5fAF0a"), Some(Color::Rgb(0x5f, 0xaf, 0x0a)));
        assert_eq!(parse_colour("ansi:0"), Some(Color::Indexed(0)));
        assert_eq!(parse_colour("ansi:255"), Some(Color::Indexed(255)));
        assert_eq!(parse_colour("reset"), Some(Color::Reset));
        assert_eq!(parse_colour("LightBlue"), Some(Color::LightBlue));
        assert_eq!(parse_colour("light-blue"), Some(Color::LightBlue));
        assert_eq!(parse_colour("dark_grey"), Some(Color::DarkGray));
        let names = [
            ("black", Color::Black),
            ("red", Color::Red),
            ("green", Color::Green),
            ("yellow", Color::Yellow),
            ("blue", Color::Blue),
            ("magenta", Color::Magenta),
            ("cyan", Color::Cyan),
            ("gray", Color::Gray),
            ("darkgray", Color::DarkGray),
            ("lightred", Color::LightRed),
            ("lightgreen", Color::LightGreen),
            ("lightyellow", Color::LightYellow),
            ("lightblue", Color::LightBlue),
            ("lightmagenta", Color::LightMagenta),
            ("lightcyan", Color::LightCyan),
            ("white", Color::White),
        ];
        for (name, colour) in names {
            assert_eq!(parse_colour(name), Some(colour), "{name}");
        }
        for bad in [
            "",
            "blu",
            "#12345",
            "#1234567",
            "#12345g",
            "#+12345",
            "ansi:",
            "ansi:256",
            "ansi:-1",
            "ansi:+1",
            "rgb(1,2,3)",
        ] {
            assert_eq!(parse_colour(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn bad_colour_names_file_line_and_key() {
        let text = full_theme("#000000").replace("angle = \"#000000\"", "angle = \"blu\"");
        let text = format!("# my theme\nname = \"x\"\n{text}");
        let e = parse_err(&text);
        let angle_line = text.lines().position(|l| l.starts_with("angle")).unwrap() + 1;
        assert!(matches!(&e, ThemeError::BadColour { line, key, value, .. }
            if *line == angle_line && key == "angle" && value == "blu"));
        assert_eq!(
            e.to_string(),
            format!(
                "/somewhere/x.toml: line {angle_line}, key 'angle': 'blu' is not a colour \
                 (use #rrggbb, a colour name, ansi:N or reset)"
            )
        );
    }

    #[test]
    fn bad_colour_on_line_3() {
        let text = "background = \"black\"\ntext = \"white\"\nangle = \"blu\"\n";
        let e = parse_err(text);
        let msg = e.to_string();
        assert!(
            msg.starts_with("/somewhere/x.toml: line 3, key 'angle': 'blu'"),
            "{msg}"
        );
        assert_eq!(e.line(), Some(3));
        assert_eq!(e.key(), Some("angle"));
    }

    #[test]
    fn missing_key_is_named() {
        let text: String = full_theme("red")
            .lines()
            .filter(|l| !l.starts_with("pwm"))
            .map(|l| format!("{l}\n"))
            .collect();
        let e = parse_err(&text);
        assert!(matches!(&e, ThemeError::MissingKeys { keys, .. } if keys == &["pwm"]));
        assert_eq!(
            e.to_string(),
            "/somewhere/x.toml: key 'pwm' is missing (every colour key is required)"
        );
        let e = parse_err("background = \"red\"\n");
        assert!(e.to_string().contains("keys 'text', 'border',"), "{e}");
        assert_eq!(e.key(), Some("text"));
    }

    #[test]
    fn unknown_key_is_named_with_a_suggestion() {
        let text = full_theme("red").replace("angle =", "angel =");
        let line = text.lines().position(|l| l.starts_with("angel")).unwrap() + 1;
        let e = parse_err(&text);
        assert!(
            matches!(&e, ThemeError::UnknownKey { key, suggestion: Some("angle"), .. }
            if key == "angel")
        );
        assert_eq!(
            e.to_string(),
            format!(
                "/somewhere/x.toml: line {line}, key 'angel': unknown key (did you mean 'angle'?)"
            )
        );
        // Far from every key: list them.
        assert_eq!(suggest("x"), None);
        assert_eq!(suggest("tex"), Some("text"));
        assert_eq!(suggest("Setpoint"), Some("setpoint"));
        let e = parse_err(&format!("{}colours = 3\n", full_theme("red")));
        assert!(
            e.to_string()
                .contains("key 'colours': unknown key (the keys are background")
        );
        // A table is unknown too.
        let e = parse_err(&format!("{}[extra]\nangle = \"red\"\n", full_theme("red")));
        assert!(matches!(&e, ThemeError::UnknownKey { key, line: 15, .. } if key == "extra"));
    }

    #[test]
    fn first_problem_in_file_order() {
        // "zzz" sorts last but comes first in the file.
        let e = parse_err("zzz = 1\nangle = \"blu\"\n");
        assert_eq!(e.key(), Some("zzz"));
    }

    #[test]
    fn syntax_error_names_file_line_and_key() {
        let text =
            "background = \"black\"\ntext = \"white\"\nborder = \"gray\"\nspeed = \"#00ff00\n";
        let e = parse_err(text);
        assert!(
            matches!(&e, ThemeError::Syntax { line: Some(4), key: Some(k), .. } if k == "speed")
        );
        let msg = e.to_string();
        assert!(
            msg.starts_with("/somewhere/x.toml: line 4, key 'speed': not valid TOML: "),
            "{msg}"
        );
        assert!(!msg.contains('\n'), "one line: {msg}");

        let e = parse_err("text = \"white\"\ntext = \"black\"\n");
        assert!(
            matches!(&e, ThemeError::Syntax { line: Some(2), .. }),
            "duplicate: {e}"
        );
    }

    #[test]
    fn wrong_types() {
        let text = full_theme("red").replace("model = \"red\"", "model = 5");
        let e = parse_err(&text);
        assert!(
            matches!(&e, ThemeError::NotAString { key, found: "integer", line: 9, .. }
            if key == "model")
        );
        let e = parse_err(&format!("name = 1\n{}", full_theme("red")));
        assert!(
            e.to_string()
                .contains("line 1, key 'name': expected a quoted string"),
            "{e}"
        );
        let text = format!(
            "name = \"x\"\ndescription = \"y\"\n{}",
            full_theme("ansi:1")
        );
        let theme = Theme::parse("mine", &text, Path::new("mine.toml")).expect("parses");
        assert_eq!(theme.name, "mine");
        assert!(colours(&theme).iter().all(|c| *c == Color::Indexed(1)));
    }

    #[test]
    fn home_is_shown_as_tilde() {
        if let Some(home) = dirs::home_dir() {
            let file = home.join(".config/nxtscope/themes/dark.toml");
            let e = parse_err_at(&file);
            assert!(
                e.to_string()
                    .starts_with("~/.config/nxtscope/themes/dark.toml: line 1"),
                "{e}"
            );
        }
    }

    fn parse_err_at(file: &Path) -> ThemeError {
        match Theme::parse("dark", "angle = \"blu\"\n", file) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e,
        }
    }

    #[test]
    fn load_with_user_folder() {
        let dir = tempfile::tempdir().expect("temp dir");
        let write = |name: &str, text: &str| {
            fs::write(dir.path().join(name), text).expect("write");
        };
        let mine = BUILTIN[0]
            .1
            .replace("angle = \"ansi:81\"", "angle = \"#123456\"");
        assert_ne!(mine, BUILTIN[0].1);
        write("dark.toml", &mine);
        write("solarized.toml", &full_theme("#839496"));
        write("aaa.toml", &full_theme("ansi:7"));
        write("light.toml", &BUILTIN[1].1.replace("ansi:26", "blu"));
        write("notes.txt", "not a theme");
        fs::create_dir(dir.path().join("folder.toml")).expect("mkdir");

        let set = ThemeSet::load(Some(dir.path()));
        assert_eq!(
            set.names(),
            [
                "dark",
                "light",
                "high-contrast",
                "monochrome",
                "aaa",
                "solarized"
            ]
        );
        let dark = set.get("dark").expect("dark");
        assert_eq!(dark.angle, Color::Rgb(0x12, 0x34, 0x56));
        assert_eq!(set.default_theme().angle, Color::Rgb(0x12, 0x34, 0x56));
        assert_eq!(
            set.get("solarized").map(|t| t.text),
            Some(Color::Rgb(0x83, 0x94, 0x96))
        );

        assert_eq!(set.warnings().len(), 1, "{:?}", set.warnings());
        let warning = &set.warnings()[0];
        assert_eq!(warning.file(), dir.path().join("light.toml"));
        assert_eq!(warning.key(), Some("angle"));
        assert!(warning.to_string().contains("'blu' is not a colour"));
        assert_eq!(set.get("light"), Some(&builtin("light")));
    }

    #[test]
    fn load_without_user_folder() {
        let dir = tempfile::tempdir().expect("temp dir");
        for set in [
            ThemeSet::load(None),
            ThemeSet::load(Some(&dir.path().join("absent"))),
        ] {
            assert_eq!(
                set.names(),
                ["dark", "light", "high-contrast", "monochrome"]
            );
            assert!(set.warnings().is_empty());
            assert_eq!(set.default_theme(), &builtin("dark"));
        }
        // A file where the folder should be is reported, not fatal.
        let file = dir.path().join("themes");
        fs::write(&file, "").expect("write");
        let set = ThemeSet::load(Some(&file));
        assert_eq!(set.names().len(), 4);
        assert_eq!(set.warnings().len(), 1);
    }

    #[test]
    fn next_after_cycles_and_wraps() {
        let set = ThemeSet::load(None);
        let mut name = set.default_theme().name.clone();
        let mut seen = vec![name.clone()];
        for _ in 0..4 {
            name = set.next_after(&name).name.clone();
            seen.push(name.clone());
        }
        assert_eq!(
            seen,
            ["dark", "light", "high-contrast", "monochrome", "dark"]
        );
        assert_eq!(set.next_after("no such theme").name, "dark");
    }
}
