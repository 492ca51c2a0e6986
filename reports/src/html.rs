//! The report as one self-contained HTML page: inline CSS and SVG, no script, nothing loaded
//! from anywhere (a Content-Security-Policy says so to the browser), so it opens from a file.

use std::fmt::Write;

use polars::prelude::{AnyValue, DataFrame};

use crate::Run;

/// Nothing but the page's own inline styles: a figure or a table that tried to load anything
/// would be refused, and the browser test would see the refusal.
pub const CSP: &str = "default-src 'none'; style-src 'unsafe-inline'; img-src data:";

const STYLE: &str = "body{font-family:sans-serif;margin:2em;color:#222;max-width:1000px}\
table{border-collapse:collapse;margin:1em 0;font-size:13px}\
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}\
th{background:#eee}td:first-child,th:first-child{text-align:left}\
figure{margin:1.5em 0}figcaption{color:#555;font-size:13px}\
code{font-size:12px}svg{max-width:100%;height:auto}";

/// The parts of the page, each already made.
#[derive(Debug)]
pub struct Page<'a> {
    pub title: String,
    pub version: &'a str,
    pub comparison: &'a DataFrame,
    pub tasks: &'a DataFrame,
    /// Each figure's caption and SVG document.
    pub figures: Vec<(String, String)>,
    pub runs: &'a [Run],
    /// Said where a figure could not be drawn (no settings file).
    pub notes: Vec<String>,
}

impl Page<'_> {
    pub fn render(&self) -> String {
        let mut h = String::new();
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
             <meta http-equiv=\"Content-Security-Policy\" content=\"{CSP}\">\
             <title>{title}</title><style>{STYLE}</style></head><body>\n<h1>{title}</h1>\n\
             <p>Made by hrc {version} from the run directories listed under Inputs.</p>\n",
            title = escape(&self.title),
            version = escape(self.version),
        );
        h.push_str("<h2>Runs compared</h2>\n");
        h.push_str(&transposed_table(self.comparison));
        h.push_str("<h2>Figures</h2>\n");
        for note in &self.notes {
            let _ = writeln!(h, "<p>{}</p>", escape(note));
        }
        for (caption, svg) in &self.figures {
            let _ = writeln!(h, "<figure>{}<figcaption>{}</figcaption></figure>", strip_prolog(svg), escape(caption));
        }
        h.push_str("<h2>Tasks: nominal against executed</h2>\n");
        h.push_str(&table(self.tasks));
        h.push_str("<h2>Inputs</h2>\n<table><tr><th>run</th><th>file</th><th>bytes</th><th>SHA-256</th></tr>\n");
        for run in self.runs {
            for f in &run.inputs {
                let _ = writeln!(
                    h,
                    "<tr><td>{}</td><td>{}</td><td>{}</td><td><code>{}</code></td></tr>",
                    escape(&run.label),
                    escape(&f.name),
                    f.bytes,
                    f.sha256
                );
            }
        }
        h.push_str("</table>\n</body></html>\n");
        h
    }
}

/// An SVG document as an element of the page: without its XML declaration, if it has one,
/// and without its namespace, which HTML implies (and which reads like an address to load).
fn strip_prolog(svg: &str) -> String {
    svg.find("<svg").map_or(svg, |i| &svg[i..]).replacen(" xmlns=\"http://www.w3.org/2000/svg\"", "", 1)
}

/// One row per column of the frame, one column per row: a run's figures read down.
fn transposed_table(df: &DataFrame) -> String {
    let mut h = String::from("<table>\n<tr><th></th>");
    let first = df.columns().first();
    for i in 0..df.height() {
        let _ = write!(h, "<th>{}</th>", first.map_or(String::new(), |c| cell(c.get(i).ok())));
    }
    h.push_str("</tr>\n");
    for c in df.columns().iter().skip(1) {
        let _ = write!(h, "<tr><td>{}</td>", escape(c.name()));
        for i in 0..df.height() {
            let _ = write!(h, "<td>{}</td>", cell(c.get(i).ok()));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    h
}

fn table(df: &DataFrame) -> String {
    let mut h = String::from("<table>\n<tr>");
    for c in df.columns() {
        let _ = write!(h, "<th>{}</th>", escape(c.name()));
    }
    h.push_str("</tr>\n");
    for i in 0..df.height() {
        h.push_str("<tr>");
        for c in df.columns() {
            let _ = write!(h, "<td>{}</td>", cell(c.get(i).ok()));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    h
}

/// A value for people: floats to 3 decimals (the CSV and Parquet files keep them whole),
/// missing as a dash.
fn cell(v: Option<AnyValue<'_>>) -> String {
    match v {
        None | Some(AnyValue::Null) => "&ndash;".into(),
        Some(AnyValue::Float64(x)) => format!("{x:.3}"),
        Some(AnyValue::String(s)) => escape(s),
        Some(other) => escape(&other.to_string()),
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_strips() {
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
        let svg = "<?xml version=\"1.0\"?>\n<svg x=\"1\" xmlns=\"http://www.w3.org/2000/svg\"/>";
        assert_eq!(strip_prolog(svg), "<svg x=\"1\"/>");
        assert_eq!(cell(Some(AnyValue::Float64(0.123456))), "0.123");
        assert_eq!(cell(Some(AnyValue::Null)), "&ndash;");
    }
}
