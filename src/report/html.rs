//! The report as one self-contained HTML file: the figures as inline SVG, the style
//! inline, nothing fetched from anywhere (no `src` or `href` to a network), readable in
//! a browser and printable (each figure kept on one page). The markup is XHTML-clean
//! (every element closed, every attribute quoted, text escaped), so that an XML parser
//! reads it as well as an HTML one.

use std::fmt::Write as _;

use super::{FIGURE_SIZE_PX, Part, PartBody, Report, ReportError, RunBlock, Table};

const STYLE: &str = "body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;\
line-height:1.4;color:#111}\
table{border-collapse:collapse;margin:1em 0}\
caption{text-align:left;font-weight:bold;padding:.3em 0}\
th,td{border:1px solid #999;padding:.2em .5em}td.n{text-align:right;font-variant-numeric:tabular-nums}\
th{background:#eee}ul.cond{font-size:.9em;color:#333}p.missing{color:#a00;font-weight:bold}\
p.fn{font-size:.85em;margin:.2em 0}figure{margin:1em 0;break-inside:avoid}\
figure svg{width:100%;height:auto}figcaption{font-size:.9em;color:#333}\
@media print{body{margin:0;max-width:none}h2{break-before:page}}";

/// The HTML document.
pub fn render(report: &Report) -> Result<String, ReportError> {
    let mut w = Writer {
        out: String::new(),
        tables: 0,
        figures: 0,
    };
    w.out.push_str(
        "<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\" lang=\"en\">\n<head>\n\
         <meta charset=\"utf-8\"/>\n<title>Lab report — nxtscope</title>\n<style>",
    );
    w.out.push_str(STYLE);
    w.out.push_str("</style>\n</head>\n<body>\n");
    w.header(report);
    for s in &report.sections {
        let _ = write!(
            w.out,
            "<section>\n<h2>{}</h2>\n<p>{}</p>\n",
            esc(&s.title),
            esc(&s.intro)
        );
        for p in &s.parts {
            w.part(p)?;
        }
        w.out.push_str("</section>\n");
    }
    if !report.skipped.is_empty() {
        w.out.push_str("<section>\n<h2>Files not used</h2>\n<ul>\n");
        for s in &report.skipped {
            let _ = writeln!(
                w.out,
                "<li><code>{}</code>: {}</li>",
                esc(&s.path.display().to_string()),
                esc(&s.why)
            );
        }
        w.out.push_str("</ul>\n</section>\n");
    }
    w.out.push_str("</body>\n</html>\n");
    Ok(w.out)
}

struct Writer {
    out: String,
    tables: usize,
    figures: usize,
}

impl Writer {
    fn header(&mut self, r: &Report) {
        let sources: Vec<String> = r
            .sources
            .iter()
            .map(|p| format!("<code>{}</code>", esc(&p.display().to_string())))
            .collect();
        let _ = write!(
            self.out,
            "<h1>Lab report: position and speed control of the NXT motor</h1>\n\
             <p>Made by nxtscope {} on {} from {} (<code>nxtscope report</code>). Every \
             number is the run's own, from its datalog's sidecar; the papers' numbers stand \
             beside them where the papers give them.</p>\n",
            esc(&r.version),
            esc(&r.built_utc),
            sources.join(", ")
        );
        let missing = r.missing();
        if !missing.is_empty() {
            self.out
                .push_str("<p class=\"missing\">Missing labs:</p>\n<ul>\n");
            for s in missing {
                let _ = writeln!(self.out, "<li>{}</li>", esc(&s.title));
            }
            self.out.push_str("</ul>\n");
        }
    }

    fn part(&mut self, p: &Part) -> Result<(), ReportError> {
        let _ = writeln!(self.out, "<h3>{}</h3>", esc(&p.title));
        match &p.body {
            PartBody::Missing { command } => {
                let _ = writeln!(
                    self.out,
                    "<p class=\"missing\">Missing: no run of this part in the logs. Make it \
                     with <code>{}</code>.</p>",
                    esc(command)
                );
            }
            PartBody::Runs(runs) => {
                for r in runs {
                    self.block(r)?;
                }
            }
            PartBody::Summary { tables, runs } => {
                for t in tables {
                    self.table(t);
                }
                for r in runs {
                    self.block(r)?;
                }
            }
        }
        Ok(())
    }

    fn block(&mut self, b: &RunBlock) -> Result<(), ReportError> {
        self.out.push_str("<ul class=\"cond\">\n");
        for (k, v) in b.conditions.lines() {
            let _ = writeln!(self.out, "<li>{}: {}</li>", esc(k), esc(&v));
        }
        self.out.push_str("</ul>\n");
        for t in &b.tables {
            self.table(t);
        }
        for f in &b.figures {
            self.figures += 1;
            let svg = crate::figure::render_svg(&f.figure, FIGURE_SIZE_PX)?;
            let _ = write!(
                self.out,
                "<figure id=\"{}\">\n{}\n<figcaption>Figure {}. {}</figcaption>\n</figure>\n",
                esc(&f.stem),
                svg.trim(),
                self.figures,
                esc(&f.caption)
            );
        }
        for n in &b.notes {
            let _ = writeln!(self.out, "<p class=\"fn\">Note: {}</p>", esc(n));
        }
        Ok(())
    }

    fn table(&mut self, t: &Table) {
        self.tables += 1;
        let _ = write!(
            self.out,
            "<table>\n<caption>Table {}. {}{}</caption>\n<thead><tr>",
            self.tables,
            esc(&t.caption),
            (1..=t.footnotes.len())
                .map(|n| format!("<sup>{n}</sup>"))
                .collect::<String>()
        );
        for h in &t.header {
            let _ = write!(self.out, "<th>{}</th>", esc(h));
        }
        self.out.push_str("</tr></thead>\n<tbody>\n");
        for row in &t.rows {
            self.out.push_str("<tr>");
            for c in row {
                let class = if matches!(c, super::Cell::Num { .. }) {
                    " class=\"n\""
                } else {
                    ""
                };
                let _ = write!(self.out, "<td{class}>{}</td>", esc(&c.to_string()));
            }
            self.out.push_str("</tr>\n");
        }
        self.out.push_str("</tbody>\n</table>\n");
        for (n, text) in t.footnotes.iter().enumerate() {
            let _ = writeln!(
                self.out,
                "<p class=\"fn\"><sup>{}</sup> {}</p>",
                n + 1,
                esc(text)
            );
        }
    }
}

/// Text escaped for HTML (and XML): `&`, `<`, `>`, `"`.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            c => o.push(c),
        }
    }
    o
}

#[cfg(test)]
mod tests {
    #[test]
    fn text_is_escaped_for_html_and_xml() {
        assert_eq!(
            super::esc("a < b & \"c\" > d"),
            "a &lt; b &amp; &quot;c&quot; &gt; d"
        );
        assert_eq!(super::esc("θ(2 s) = 31.3 rad"), "θ(2 s) = 31.3 rad");
    }
}
