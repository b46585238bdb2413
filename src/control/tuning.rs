//! Ultimate-gain (closed-loop oscillation) tuning rules: given the ultimate gain `Ku`
//! (%/deg, the proportional gain at which the position loop oscillates steadily) and the
//! ultimate period `Tu` (s) of that oscillation, each rule gives the standard (ISA,
//! non-interacting) form `Kp·(1 + 1/(Ti·s) + Td·s)` from the table in the project's
//! control reference, which is converted to the parallel gains the loop uses with
//! `Ki = Kp/Ti` and `Kd = Kp·Td` ([`standard_to_parallel`]). The textbook rules are
//! Ziegler–Nichols (1942), Tyreus–Luyben (1992), Pessen's integral rule and the "some" /
//! "no overshoot" modifications; where lab paper 000 prints different coefficients, its
//! variant is a separate row marked "(paper)". Beware: paper 000's tables print Ti and Td
//! in the columns headed K_I and K_D, but they are times (multiples of Tu), not gains;
//! using them as Ki and Kd (e.g. Ki = 0.5·Tu) is the classic mistake this module exists to
//! prevent.

use serde::Serialize;
use thiserror::Error;

use crate::control::pid::PidGains;

/// What was wrong with the arguments of a tuning routine.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TuningError {
    /// The ultimate gain is not a finite positive number.
    #[error("the ultimate gain Ku must be a finite number > 0 %/deg, got {0}")]
    BadUltimateGain(f64),
    /// The ultimate period is not a finite positive number.
    #[error("the ultimate period Tu must be a finite number > 0 s, got {0}")]
    BadUltimatePeriod(f64),
    /// The proportional gain is not finite.
    #[error("the proportional gain Kp must be a finite number (%/deg), got {0}")]
    BadKp(f64),
    /// The integral time is not a finite positive number.
    #[error(
        "the integral time Ti must be a finite number > 0 s (or absent for no integral \
         action), got {0}"
    )]
    BadTi(f64),
    /// The derivative time is not a finite non-negative number.
    #[error(
        "the derivative time Td must be a finite number ≥ 0 s (or absent for no derivative \
         action), got {0}"
    )]
    BadTd(f64),
    /// A gain came out infinite.
    #[error("Ku = {ku:e} %/deg with Tu = {tu:e} s gives an infinite gain in rule \"{rule}\"")]
    Overflow { rule: TuningRule, ku: f64, tu: f64 },
    /// No rule has that name.
    #[error("unknown tuning rule {name:?}; known rules: {known}")]
    UnknownRule {
        /// The name asked for.
        name: String,
        /// The known names, quoted and comma-separated.
        known: String,
    },
}

/// A tuning rule of the table (control.md), in display order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TuningRule {
    ZnP,
    ZnPi,
    ZnPiPaper,
    ZnPid,
    ZnPidPaper,
    TlPi,
    TlPiPaper,
    TlPid,
    TlPidPaper,
    PessenIntegral,
    SomeOvershoot,
    NoOvershoot,
}

impl TuningRule {
    /// Every rule, in display order.
    pub const ALL: [TuningRule; 12] = [
        TuningRule::ZnP,
        TuningRule::ZnPi,
        TuningRule::ZnPiPaper,
        TuningRule::ZnPid,
        TuningRule::ZnPidPaper,
        TuningRule::TlPi,
        TuningRule::TlPiPaper,
        TuningRule::TlPid,
        TuningRule::TlPidPaper,
        TuningRule::PessenIntegral,
        TuningRule::SomeOvershoot,
        TuningRule::NoOvershoot,
    ];

    /// The rule's name as the table, the JSON and the screens give it: "Z-N PID", ….
    pub const fn name(self) -> &'static str {
        match self {
            TuningRule::ZnP => "Z-N P",
            TuningRule::ZnPi => "Z-N PI",
            TuningRule::ZnPiPaper => "Z-N PI (paper)",
            TuningRule::ZnPid => "Z-N PID",
            TuningRule::ZnPidPaper => "Z-N PID (paper)",
            TuningRule::TlPi => "T-L PI",
            TuningRule::TlPiPaper => "T-L PI (paper)",
            TuningRule::TlPid => "T-L PID",
            TuningRule::TlPidPaper => "T-L PID (paper)",
            TuningRule::PessenIntegral => "Pessen integral",
            TuningRule::SomeOvershoot => "some overshoot",
            TuningRule::NoOvershoot => "no overshoot",
        }
    }
}

impl std::fmt::Display for TuningRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

impl std::str::FromStr for TuningRule {
    type Err = TuningError;

    /// The rule called `name`, exactly as [`TuningRule::name`] gives it.
    fn from_str(name: &str) -> Result<TuningRule, TuningError> {
        TuningRule::ALL
            .into_iter()
            .find(|r| r.name() == name)
            .ok_or_else(|| TuningError::UnknownRule {
                name: name.to_string(),
                known: TuningRule::ALL
                    .iter()
                    .map(|r| format!("{:?}", r.name()))
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}

impl PartialEq<&str> for TuningRule {
    fn eq(&self, other: &&str) -> bool {
        self.name() == *other
    }
}

/// Serialised as its name (the JSON's `rule`: "Z-N PID").
impl Serialize for TuningRule {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for TuningRule {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<TuningRule, D::Error> {
        let name = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// One row of the tuning table: the standard-form parameters and the parallel gains.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct TuningRow {
    /// The rule, e.g. Z-N PID or Z-N PID (paper) (serialised by name).
    pub rule: TuningRule,
    /// Proportional gain, %/deg (the same in both forms).
    pub kp: f64,
    /// Integral gain `Kp/Ti`, %/(deg·s); 0 without integral action.
    pub ki: f64,
    /// Derivative gain `Kp·Td`, %·s/deg; 0 without derivative action.
    pub kd: f64,
    /// Integral time Ti, s; `None` without integral action.
    pub ti_s: Option<f64>,
    /// Derivative time Td, s; `None` without derivative action.
    pub td_s: Option<f64>,
}

impl TuningRow {
    /// The parallel-form gains of this row, ready for the controller.
    pub fn gains(&self) -> PidGains {
        PidGains {
            kp: self.kp,
            ki: self.ki,
            kd: self.kd,
        }
    }
}

/// A coefficient of Ku or Tu, kept as the table prints it (`0.45 Ku`, `Tu/1.2`) so the
/// arithmetic is the table's own.
#[derive(Debug, Clone, Copy)]
enum Coef {
    Times(f64),
    Over(f64),
}

impl Coef {
    fn of(self, x: f64) -> f64 {
        match self {
            Coef::Times(c) => c * x,
            Coef::Over(c) => x / c,
        }
    }
}

struct Rule {
    rule: TuningRule,
    kp: Coef,
    ti: Option<Coef>,
    td: Option<Coef>,
}

use Coef::{Over, Times};

/// The table of control.md, in display order: Kp in units of Ku, Ti and Td in units of Tu.
const RULES: &[Rule] = &[
    Rule {
        rule: TuningRule::ZnP,
        kp: Times(0.5),
        ti: None,
        td: None,
    },
    Rule {
        rule: TuningRule::ZnPi,
        kp: Times(0.45),
        ti: Some(Over(1.2)),
        td: None,
    },
    Rule {
        rule: TuningRule::ZnPiPaper,
        kp: Times(0.455),
        ti: Some(Times(0.833)),
        td: None,
    },
    Rule {
        rule: TuningRule::ZnPid,
        kp: Times(0.6),
        ti: Some(Times(0.5)),
        td: Some(Times(0.125)),
    },
    Rule {
        rule: TuningRule::ZnPidPaper,
        kp: Times(0.588),
        ti: Some(Times(0.5)),
        td: Some(Times(0.125)),
    },
    Rule {
        rule: TuningRule::TlPi,
        kp: Over(3.2),
        ti: Some(Times(2.2)),
        td: None,
    },
    Rule {
        rule: TuningRule::TlPiPaper,
        kp: Times(0.312),
        ti: Some(Times(2.2)),
        td: None,
    },
    Rule {
        rule: TuningRule::TlPid,
        kp: Over(2.2),
        ti: Some(Times(2.2)),
        td: Some(Over(6.3)),
    },
    Rule {
        rule: TuningRule::TlPidPaper,
        kp: Times(0.454),
        ti: Some(Times(2.2)),
        td: Some(Times(0.159)),
    },
    Rule {
        rule: TuningRule::PessenIntegral,
        kp: Times(0.7),
        ti: Some(Times(0.4)),
        td: Some(Times(0.15)),
    },
    Rule {
        rule: TuningRule::SomeOvershoot,
        kp: Times(0.33),
        ti: Some(Times(0.5)),
        td: Some(Times(0.33)),
    },
    Rule {
        rule: TuningRule::NoOvershoot,
        kp: Times(0.2),
        ti: Some(Times(0.5)),
        td: Some(Times(0.33)),
    },
];

/// The rule names in display order (the names [`rule`] accepts).
pub fn rule_names() -> Vec<&'static str> {
    RULES.iter().map(|r| r.rule.name()).collect()
}

/// Converts the standard form `Kp·(1 + 1/(Ti·s) + Td·s)` to the parallel form
/// `kp + ki/s + kd·s`: `ki = Kp/Ti`, `kd = Kp·Td` (Åström & Hägglund's standard/ISA form).
/// `None` for Ti means no integral action (`ki = 0`, not `Ti = 0`), `None` for Td no
/// derivative action (`kd = 0`). Kp must be finite (a negative one is a reverse-acting
/// loop), Ti finite and > 0, Td finite and ≥ 0.
pub fn standard_to_parallel(
    kp: f64,
    ti_s: Option<f64>,
    td_s: Option<f64>,
) -> Result<PidGains, TuningError> {
    if !kp.is_finite() {
        return Err(TuningError::BadKp(kp));
    }
    let ki = match ti_s {
        None => 0.0,
        Some(ti) if ti.is_finite() && ti > 0.0 => kp / ti,
        Some(ti) => return Err(TuningError::BadTi(ti)),
    };
    let kd = match td_s {
        None => 0.0,
        Some(td) if td.is_finite() && td >= 0.0 => kp * td,
        Some(td) => return Err(TuningError::BadTd(td)),
    };
    Ok(PidGains { kp, ki, kd })
}

fn validate(ku: f64, tu: f64) -> Result<(), TuningError> {
    if !(ku.is_finite() && ku > 0.0) {
        return Err(TuningError::BadUltimateGain(ku));
    }
    if !(tu.is_finite() && tu > 0.0) {
        return Err(TuningError::BadUltimatePeriod(tu));
    }
    Ok(())
}

fn row(r: &Rule, ku: f64, tu: f64) -> Result<TuningRow, TuningError> {
    let kp = r.kp.of(ku);
    let ti_s = r.ti.map(|c| c.of(tu));
    let td_s = r.td.map(|c| c.of(tu));
    let g = standard_to_parallel(kp, ti_s, td_s)?;
    Ok(TuningRow {
        rule: r.rule,
        kp: g.kp,
        ki: g.ki,
        kd: g.kd,
        ti_s,
        td_s,
    })
}

/// Every rule of the table for ultimate gain `ku_pct_per_deg` (%/deg) and ultimate period
/// `tu_s` (s), in display order (see [`rule_names`]). Each row is the table's standard
/// form (Kp in units of Ku; Ti, Td in units of Tu) converted with `Ki = Kp/Ti`,
/// `Kd = Kp·Td`. Textbook coefficients: Z-N P `0.5 Ku`; Z-N PI `0.45 Ku, Tu/1.2`; Z-N PID
/// `0.6 Ku, 0.5 Tu, 0.125 Tu`; T-L PI `Ku/3.2, 2.2 Tu`; T-L PID `Ku/2.2, 2.2 Tu, Tu/6.3`;
/// Pessen integral `0.7 Ku, 0.4 Tu, 0.15 Tu`; some overshoot `0.33 Ku, 0.5 Tu, 0.33 Tu`;
/// no overshoot `0.2 Ku, 0.5 Tu, 0.33 Tu`. Paper 000's variants: Z-N PI `0.455 Ku,
/// 0.833 Tu`; Z-N PID `0.588 Ku`; T-L PI `0.312 Ku`; T-L PID `0.454 Ku, Td 0.159 Tu`.
/// Both Ku and Tu must be finite and > 0.
pub fn rules(ku_pct_per_deg: f64, tu_s: f64) -> Result<Vec<TuningRow>, TuningError> {
    validate(ku_pct_per_deg, tu_s)?;
    let rows: Vec<TuningRow> = RULES
        .iter()
        .map(|r| row(r, ku_pct_per_deg, tu_s))
        .collect::<Result<_, _>>()?;
    // Extreme Ku or Tu can overflow a gain (Ki = Kp/Ti with Ti of 1e-320 s).
    if let Some(r) = rows
        .iter()
        .find(|r| !(r.kp.is_finite() && r.ki.is_finite() && r.kd.is_finite()))
    {
        return Err(TuningError::Overflow {
            rule: r.rule,
            ku: ku_pct_per_deg,
            tu: tu_s,
        });
    }
    Ok(rows)
}

/// The row of the rule called `name` (exactly as in [`rule_names`]) for ultimate gain
/// `ku_pct_per_deg` (%/deg) and period `tu_s` (s); see [`rules`] for the coefficients.
pub fn rule(name: &str, ku_pct_per_deg: f64, tu_s: f64) -> Result<TuningRow, TuningError> {
    let wanted: TuningRule = name.parse()?;
    let r = RULES
        .iter()
        .find(|r| r.rule == wanted)
        .expect("every rule is in the table");
    validate(ku_pct_per_deg, tu_s)?;
    row(r, ku_pct_per_deg, tu_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    const KU: f64 = 5.44;
    const TU: f64 = 0.194;

    #[test]
    fn every_rule_is_in_the_table_once_and_goes_by_its_name() {
        assert_eq!(RULES.len(), TuningRule::ALL.len());
        for (r, want) in RULES.iter().zip(TuningRule::ALL) {
            assert_eq!(r.rule, want);
            assert_eq!(want.name().parse::<TuningRule>(), Ok(want));
            assert_eq!(serde_json::to_value(want).unwrap(), want.name());
            let back: TuningRule = serde_json::from_value(serde_json::json!(want.name())).unwrap();
            assert_eq!(back, want);
            assert_eq!(format!("{want:<18}|"), format!("{:<18}|", want.name()));
        }
        assert!(matches!(
            "Z-N PIDD".parse::<TuningRule>(),
            Err(TuningError::UnknownRule { .. })
        ));
    }

    fn rel_close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-6 * b.abs().max(1e-12)
    }

    /// (rule, kp, ki, kd, ti, td).
    type Expected = (&'static str, f64, f64, f64, Option<f64>, Option<f64>);

    /// Every row computed by hand for Ku = 5.44 %/deg, Tu = 0.194 s.
    #[rustfmt::skip]
    const EXPECTED: &[Expected] = &[
        // 0.5·5.44 = 2.72
        ("Z-N P",           2.72,        0.0,          0.0,          None,          None),
        // 0.45·5.44 = 2.448; Ti = 0.194/1.2 = 0.1616667; Ki = 2.448·1.2/0.194 = 15.142268
        ("Z-N PI",          2.448,       15.142268,    0.0,          Some(0.16166667), None),
        // 0.455·5.44 = 2.4752; Ti = 0.833·0.194 = 0.161602; Ki = 2.4752/0.161602 = 15.316642
        ("Z-N PI (paper)",  2.4752,      15.316642,    0.0,          Some(0.161602), None),
        // 0.6·5.44 = 3.264; Ti = 0.097; Td = 0.02425; Ki = 3.264/0.097 = 33.649485;
        // Kd = 3.264·0.02425 = 0.079152
        ("Z-N PID",         3.264,       33.649485,    0.079152,     Some(0.097),   Some(0.02425)),
        // 0.588·5.44 = 3.19872; Ki = 3.19872/0.097 = 32.976495; Kd = 3.19872·0.02425 = 0.07756896
        ("Z-N PID (paper)", 3.19872,     32.976495,    0.07756896,   Some(0.097),   Some(0.02425)),
        // 5.44/3.2 = 1.7; Ti = 2.2·0.194 = 0.4268; Ki = 1.7/0.4268 = 3.9831303
        ("T-L PI",          1.7,         3.9831303,    0.0,          Some(0.4268),  None),
        // 0.312·5.44 = 1.69728; Ki = 1.69728/0.4268 = 3.9767573
        ("T-L PI (paper)",  1.69728,     3.9767573,    0.0,          Some(0.4268),  None),
        // 5.44/2.2 = 2.4727273; Td = 0.194/6.3 = 0.030793651; Ki = 2.4727273/0.4268 = 5.7936440;
        // Kd = 2.4727273·0.030793651 = 0.076144300
        ("T-L PID",         2.4727273,   5.7936440,    0.076144300,  Some(0.4268),  Some(0.030793651)),
        // 0.454·5.44 = 2.46976; Td = 0.159·0.194 = 0.030846; Ki = 2.46976/0.4268 = 5.7866917;
        // Kd = 2.46976·0.030846 = 0.076182217
        ("T-L PID (paper)", 2.46976,     5.7866917,    0.076182217,  Some(0.4268),  Some(0.030846)),
        // 0.7·5.44 = 3.808; Ti = 0.0776; Td = 0.0291; Ki = 3.808/0.0776 = 49.072165;
        // Kd = 3.808·0.0291 = 0.1108128
        ("Pessen integral", 3.808,       49.072165,    0.1108128,    Some(0.0776),  Some(0.0291)),
        // 0.33·5.44 = 1.7952; Ti = 0.097; Td = 0.33·0.194 = 0.06402; Ki = 18.507216;
        // Kd = 1.7952·0.06402 = 0.114928704
        ("some overshoot",  1.7952,      18.507216,    0.114928704,  Some(0.097),   Some(0.06402)),
        // 0.2·5.44 = 1.088; Ki = 1.088/0.097 = 11.216495; Kd = 1.088·0.06402 = 0.06965376
        ("no overshoot",    1.088,       11.216495,    0.06965376,   Some(0.097),   Some(0.06402)),
    ];

    fn opt_close(a: Option<f64>, b: Option<f64>) -> bool {
        match (a, b) {
            (None, None) => true,
            (Some(a), Some(b)) => rel_close(a, b),
            _ => false,
        }
    }

    #[test]
    fn every_row_pinned() {
        let rows = rules(KU, TU).unwrap();
        assert_eq!(rows.len(), EXPECTED.len());
        for (row, &(name, kp, ki, kd, ti, td)) in rows.iter().zip(EXPECTED) {
            assert_eq!(row.rule, name);
            assert!(rel_close(row.kp, kp), "{name} kp {} vs {kp}", row.kp);
            assert!(rel_close(row.ki, ki), "{name} ki {} vs {ki}", row.ki);
            assert!(rel_close(row.kd, kd), "{name} kd {} vs {kd}", row.kd);
            assert!(
                opt_close(row.ti_s, ti),
                "{name} ti {:?} vs {ti:?}",
                row.ti_s
            );
            assert!(
                opt_close(row.td_s, td),
                "{name} td {:?} vs {td:?}",
                row.td_s
            );
            assert_eq!(rule(name, KU, TU).unwrap(), *row);
            let g = row.gains();
            assert_eq!((g.kp, g.ki, g.kd), (row.kp, row.ki, row.kd));
        }
        assert_eq!(
            rule_names(),
            EXPECTED.iter().map(|e| e.0).collect::<Vec<_>>()
        );
    }

    #[test]
    fn not_the_classic_mistake() {
        // Paper 000 prints 0.5·Tu under "K_I": it is Ti, so Ki = Kp/(0.5·Tu), not 0.5·Tu.
        let r = rule("Z-N PID", KU, TU).unwrap();
        assert!((r.ki - 0.5 * TU).abs() > 1.0, "Ki must not be 0.5·Tu");
        assert!((r.kd - 0.125 * TU).abs() > 1e-3, "Kd must not be 0.125·Tu");
        assert!(rel_close(r.ki, r.kp / (0.5 * TU)));
        assert!(rel_close(r.kd, r.kp * 0.125 * TU));
        assert!(rel_close(r.ti_s.unwrap(), 0.5 * TU));
    }

    #[test]
    fn standard_to_parallel_cases() {
        let g = standard_to_parallel(2.0, Some(0.5), Some(0.1)).unwrap();
        assert_eq!((g.kp, g.ki, g.kd), (2.0, 4.0, 0.2));
        let g = standard_to_parallel(2.0, None, None).unwrap();
        assert_eq!((g.kp, g.ki, g.kd), (2.0, 0.0, 0.0));
        let g = standard_to_parallel(-1.0, Some(2.0), Some(0.0)).unwrap();
        assert_eq!((g.kp, g.ki, g.kd), (-1.0, -0.5, 0.0));
        assert!(matches!(
            standard_to_parallel(f64::NAN, None, None),
            Err(TuningError::BadKp(_))
        ));
        assert_eq!(
            standard_to_parallel(1.0, Some(0.0), None),
            Err(TuningError::BadTi(0.0))
        );
        assert_eq!(
            standard_to_parallel(1.0, Some(-1.0), None),
            Err(TuningError::BadTi(-1.0))
        );
        assert_eq!(
            standard_to_parallel(1.0, None, Some(-0.1)),
            Err(TuningError::BadTd(-0.1))
        );
        assert!(matches!(
            standard_to_parallel(1.0, None, Some(f64::INFINITY)),
            Err(TuningError::BadTd(_))
        ));
    }

    #[test]
    fn errors() {
        for ku in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = rules(ku, TU).unwrap_err();
            assert!(matches!(e, TuningError::BadUltimateGain(_)));
            assert!(e.to_string().contains("ultimate gain Ku"), "{e}");
        }
        for tu in [0.0, -0.2, f64::NAN] {
            let e = rules(KU, tu).unwrap_err();
            assert!(matches!(e, TuningError::BadUltimatePeriod(_)));
            assert!(e.to_string().contains("ultimate period Tu"), "{e}");
        }
        assert!(matches!(
            rule("Z-N PID", -5.44, TU),
            Err(TuningError::BadUltimateGain(_))
        ));
        let e = rule("ZN PID", KU, TU).unwrap_err();
        assert!(matches!(e, TuningError::UnknownRule { .. }));
        let msg = e.to_string();
        assert!(msg.contains("\"ZN PID\""), "{msg}");
        for name in rule_names() {
            assert!(msg.contains(&format!("{name:?}")), "{msg} lacks {name}");
        }
    }

    #[test]
    fn json_keys() {
        let r = rule("Z-N PI", KU, TU).unwrap();
        let v = serde_json::to_value(&r).unwrap();
        let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["kd", "ki", "kp", "rule", "td_s", "ti_s"]);
        assert_eq!(v["rule"], "Z-N PI");
        assert!(v["td_s"].is_null());
    }
}
