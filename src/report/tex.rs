//! The report's tables as a LaTeX fragment (`--tex`): one `table` with a `tabular` per
//! table, footnotes as `\footnotesize` lines under it, for `\input{}` into a report.
//! UTF-8 text (θ, ω, ζ): compile with XeLaTeX or LuaLaTeX, or pdflatex with
//! `\usepackage[utf8]{inputenc}` and the Greek set up.

use std::fmt::Write as _;

use super::{PartBody, Report, Table};

/// The fragment.
pub fn render(report: &Report) -> String {
    let mut out = format!(
        "% The tables of nxtscope {}'s lab report, {}.\n",
        report.version, report.built_utc
    );
    for s in &report.sections {
        let _ = writeln!(out, "\n% {}", s.title);
        for p in &s.parts {
            let tables: Vec<&Table> = match &p.body {
                PartBody::Missing { command } => {
                    let _ = writeln!(out, "% missing: {}", esc(command));
                    Vec::new()
                }
                PartBody::Runs(runs) => runs.iter().flat_map(|r| r.tables.iter()).collect(),
                PartBody::Summary { tables, runs } => tables
                    .iter()
                    .chain(runs.iter().flat_map(|r| r.tables.iter()))
                    .collect(),
            };
            for t in tables {
                table(&mut out, t);
            }
        }
    }
    out
}

fn table(out: &mut String, t: &Table) {
    let cols = "l".to_string() + &"r".repeat(t.header.len().saturating_sub(1));
    let _ = writeln!(
        out,
        "\\begin{{table}}[htbp]\n\\centering\n\\caption{{{}}}\n\\begin{{tabular}}{{{cols}}}\n\\hline",
        esc(&t.caption)
    );
    let head: Vec<String> = t.header.iter().map(|h| esc(h)).collect();
    let _ = writeln!(out, "{} \\\\\n\\hline", head.join(" & "));
    for row in &t.rows {
        let cells: Vec<String> = row.iter().map(|c| esc(&c.to_string())).collect();
        let _ = writeln!(out, "{} \\\\", cells.join(" & "));
    }
    out.push_str("\\hline\n\\end{tabular}\n");
    for f in &t.footnotes {
        let _ = writeln!(out, "\n{{\\footnotesize {}}}", esc(f));
    }
    out.push_str("\\end{table}\n");
}

/// Text escaped for LaTeX.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\\' => o.push_str("\\textbackslash{}"),
            '&' | '%' | '$' | '#' | '_' | '{' | '}' => {
                o.push('\\');
                o.push(c);
            }
            '~' => o.push_str("\\textasciitilde{}"),
            '^' => o.push_str("\\textasciicircum{}"),
            c => o.push(c),
        }
    }
    o
}

#[cfg(test)]
mod tests {
    #[test]
    fn latex_specials_are_escaped() {
        assert_eq!(
            super::esc("Ki = Kp/Ti (%/(deg·s)) & K_I {x} #1 $ ~ ^ \\"),
            "Ki = Kp/Ti (\\%/(deg·s)) \\& K\\_I \\{x\\} \\#1 \\$ \\textasciitilde{} \\textasciicircum{} \\textbackslash{}"
        );
    }
}
