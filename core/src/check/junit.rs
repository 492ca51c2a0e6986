//! `hrc check --junit FILE`: the verdicts as a JUnit XML report, which CI systems (GitLab,
//! Jenkins, GitHub's test reporters) show per test: one testsuite, one testcase per dataset and
//! metric (`classname` the dataset, `name` the metric). `fail` and `no_data` are failures with
//! the reason as their message; a warning passes, with the reason in `system-out`.

use super::verdict::{Row, Tally, Verdict};

/// The report of `rows`, as XML text.
pub fn junit_xml(rows: &[Row]) -> String {
    let tally = Tally::of(rows);
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    out += &format!(
        "<testsuite name=\"hrc check\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"0\">\n",
        rows.len(),
        tally.failed()
    );
    for r in rows {
        out += &format!("  <testcase classname=\"{}\" name=\"{}\"", escape(&r.dataset), escape(&r.metric));
        match r.verdict {
            Verdict::Pass => out += "/>\n",
            Verdict::Fail | Verdict::NoData => {
                let message = r.message();
                out += &format!(
                    ">\n    <failure type=\"{}\" message=\"{}\">{}</failure>\n  </testcase>\n",
                    r.verdict.name(),
                    escape(&message),
                    escape(&message)
                );
            }
            Verdict::Warn => {
                out += &format!(">\n    <system-out>warning: {}</system-out>\n  </testcase>\n", escape(&r.message()));
            }
        }
    }
    out += "</testsuite>\n";
    out
}

/// Text for an XML attribute or element: the five special characters escaped, and control
/// characters (which XML 1.0 cannot carry) as `?`.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out += "&amp;",
            '<' => out += "&lt;",
            '>' => out += "&gt;",
            '"' => out += "&quot;",
            '\'' => out += "&apos;",
            '\n' | '\t' => out.push(c),
            c if (c as u32) < 0x20 => out.push('?'),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn counts_and_escapes() {
        let row = |metric: &str, verdict| Row {
            dataset: "datasets/<a&b>".into(),
            metric: metric.into(),
            expected: "== \"x\"".into(),
            actual: json!(1),
            verdict,
        };
        let xml = junit_xml(&[
            row("a", Verdict::Pass),
            row("b", Verdict::Fail),
            row("c", Verdict::NoData),
            row("d", Verdict::Warn),
        ]);
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let suite = doc.root_element();
        assert_eq!((suite.attribute("tests"), suite.attribute("failures")), (Some("4"), Some("2")));
        let cases: Vec<_> = suite.children().filter(|n| n.has_tag_name("testcase")).collect();
        assert_eq!(cases.len(), 4);
        assert_eq!(cases[0].attribute("classname"), Some("datasets/<a&b>"));
        let failure = cases[1].children().find(|n| n.has_tag_name("failure")).unwrap();
        assert_eq!(failure.attribute("message"), Some("b: expected == \"x\", got 1"));
    }
}
