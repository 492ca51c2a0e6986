//! Verdicts: one row per dataset and `[[expect]]`, the lines of `hrc check --json`.

use std::cmp::Ordering;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::format::{Expect, Expected};
use super::metric::Lookup;

/// How one expectation came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Pass,
    /// The value broke a bound.
    Fail,
    /// An `optional` entry that would have failed, or a replay with data gaps.
    Warn,
    /// The metric is missing or null (or the replay did not run): a failure.
    NoData,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Pass => "pass",
            Verdict::Fail => "fail",
            Verdict::Warn => "warn",
            Verdict::NoData => "no_data",
        }
    }

    /// `fail` and `no_data` fail a check; `warn` does not.
    pub fn is_failure(self) -> bool {
        matches!(self, Verdict::Fail | Verdict::NoData)
    }
}

/// One line of `hrc check --json`: exactly these five keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Row {
    /// The directory of the `expect.toml`.
    pub dataset: String,
    pub metric: String,
    /// The bounds, as one line (`== 35.0 ± 0.5`).
    pub expected: String,
    /// The value found, `null` without data.
    pub actual: Value,
    pub verdict: Verdict,
}

/// The metric of the row a dataset gets when its replay had data gaps (damage in the log):
/// `warn`, `actual` the summary's `problems`; with no failure, `hrc check` exits 3.
pub const GAPS_METRIC: &str = "problems";

impl Row {
    /// Is this the row that says a replay had data gaps?
    pub fn is_gaps(&self) -> bool {
        self.metric == GAPS_METRIC
            && self.verdict == Verdict::Warn
            && self.actual.as_array().is_some_and(|a| !a.is_empty())
    }

    /// The row for a replay whose summary lists `problems`.
    pub fn gaps(dataset: &str, problems: Value) -> Row {
        Row {
            dataset: dataset.to_owned(),
            metric: GAPS_METRIC.to_owned(),
            expected: "no data gaps".to_owned(),
            actual: problems,
            verdict: Verdict::Warn,
        }
    }

    /// Why a row did not pass, for messages and JUnit.
    pub fn message(&self) -> String {
        match self.verdict {
            Verdict::Pass => format!("{} {}: {}", self.metric, self.expected, value_text(&self.actual)),
            _ if self.is_gaps() => format!("the replay had data gaps: {}", value_text(&self.actual)),
            Verdict::NoData => {
                format!("{}: expected {}, but the metric has no data (missing or null)", self.metric, self.expected)
            }
            Verdict::Warn if self.actual.is_null() => {
                format!("{}: expected {}, no data (optional: a warning)", self.metric, self.expected)
            }
            Verdict::Warn => format!(
                "{}: expected {}, got {} (optional: a warning)",
                self.metric,
                self.expected,
                value_text(&self.actual)
            ),
            Verdict::Fail => format!("{}: expected {}, got {}", self.metric, self.expected, value_text(&self.actual)),
        }
    }
}

/// A JSON value as the table shows it (long arrays and objects cut).
pub fn value_text(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 { format!("{}...", s.chars().take(57).collect::<String>()) } else { s }
}

/// Compares what `lookup` found with `expect`: the verdict, the value for the row, and why it
/// failed (for the user: which bound, or why there was no data).
pub fn evaluate(expect: &Expect, lookup: &Lookup) -> (Verdict, Value, Option<String>) {
    let soften = |v: Verdict| if expect.optional && v.is_failure() { Verdict::Warn } else { v };
    let actual = match lookup {
        Lookup::NoData(why) => return (soften(Verdict::NoData), Value::Null, Some(why.clone())),
        Lookup::Found(v) => v,
    };
    let broken = broken_bound(expect, actual);
    let verdict = if broken.is_some() { Verdict::Fail } else { Verdict::Pass };
    (soften(verdict), actual.clone(), broken)
}

/// The first bound `actual` breaks, described.
fn broken_bound(expect: &Expect, actual: &Value) -> Option<String> {
    if let Some(eq) = &expect.eq {
        match (eq, actual) {
            (Expected::Text(s), Value::String(a)) if s == a => {}
            (Expected::Bool(b), Value::Bool(a)) if b == a => {}
            (Expected::Text(_) | Expected::Bool(_), _) => return Some(format!("not equal to {eq}")),
            (_, a) => {
                let Some(x) = a.as_f64() else {
                    let hint = if a.is_array() || a.is_object() { " (its count: append .len)" } else { "" };
                    return Some(format!("not a number{hint}"));
                };
                let e = eq.as_f64().unwrap_or(f64::NAN);
                let tol = expect.tolerance(e);
                if (x - e).abs() > tol || (tol == 0.0 && x != e) {
                    return Some(format!("off by {} (tolerance {})", x - e, tol));
                }
            }
        }
    }
    for (bound, ord, name) in [(expect.ge, Ordering::Less, ">="), (expect.le, Ordering::Greater, "<=")] {
        let Some(b) = bound else { continue };
        let Some(x) = actual.as_f64() else {
            return Some(format!("not a number, so not {name} {b}"));
        };
        if x.partial_cmp(&b) == Some(ord) {
            return Some(format!("not {name} {b}"));
        }
    }
    None
}

/// The counts of a set of rows and what they mean for the exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Tally {
    pub pass: usize,
    pub fail: usize,
    pub warn: usize,
    pub no_data: usize,
    /// Datasets whose replay had data gaps.
    pub gaps: usize,
}

impl Tally {
    pub fn of(rows: &[Row]) -> Tally {
        let mut t = Tally::default();
        for r in rows {
            match r.verdict {
                Verdict::Pass => t.pass += 1,
                Verdict::Fail => t.fail += 1,
                Verdict::Warn if r.is_gaps() => t.gaps += 1,
                Verdict::Warn => t.warn += 1,
                Verdict::NoData => t.no_data += 1,
            }
        }
        t
    }

    pub fn failed(&self) -> usize {
        self.fail + self.no_data
    }
}

/// The order of datasets: by path components, as the directory walk sorts them.
pub fn dataset_order(a: &str, b: &str) -> Ordering {
    Path::new(a).cmp(Path::new(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::format::Expect;
    use crate::check::metric::MetricPath;
    use serde_json::json;

    fn expect(eq: Option<Expected>, abs: Option<f64>, rel: Option<f64>, ge: Option<f64>, le: Option<f64>) -> Expect {
        Expect { metric: MetricPath::parse("m").unwrap(), eq, abs_tol: abs, rel_tol: rel, ge, le, optional: false }
    }

    fn verdict(e: &Expect, v: Value) -> Verdict {
        evaluate(e, &Lookup::Found(v)).0
    }

    #[test]
    fn bounds_and_tolerances() {
        let exact = expect(Some(Expected::Float(35.0)), None, None, None, None);
        assert_eq!(verdict(&exact, json!(35.0)), Verdict::Pass);
        assert_eq!(verdict(&exact, json!(35)), Verdict::Pass);
        assert_eq!(verdict(&exact, json!(35.000001)), Verdict::Fail);
        let abs = expect(Some(Expected::Float(35.0)), Some(0.5), None, None, None);
        assert_eq!(verdict(&abs, json!(35.5)), Verdict::Pass);
        assert_eq!(verdict(&abs, json!(35.6)), Verdict::Fail);
        let rel = expect(Some(Expected::Int(100)), None, Some(0.01), None, None);
        assert_eq!(verdict(&rel, json!(101)), Verdict::Pass);
        assert_eq!(verdict(&rel, json!(98.9)), Verdict::Fail);
        let range = expect(None, None, None, Some(0.0), Some(1.0));
        assert_eq!(verdict(&range, json!(0.0)), Verdict::Pass);
        assert_eq!(verdict(&range, json!(-0.1)), Verdict::Fail);
        assert_eq!(verdict(&range, json!(1.1)), Verdict::Fail);
        assert_eq!(verdict(&range, json!("x")), Verdict::Fail);
        assert_eq!(verdict(&exact, json!([1])), Verdict::Fail);
        let text = expect(Some(Expected::Text("levels".into())), None, None, None, None);
        assert_eq!(verdict(&text, json!("levels")), Verdict::Pass);
        assert_eq!(verdict(&text, json!("baseline")), Verdict::Fail);
        assert_eq!(evaluate(&exact, &Lookup::NoData("null".into())).0, Verdict::NoData);
        let mut optional = exact.clone();
        optional.optional = true;
        assert_eq!(verdict(&optional, json!(1.0)), Verdict::Warn);
        assert_eq!(evaluate(&optional, &Lookup::NoData("null".into())).0, Verdict::Warn);
    }

    #[test]
    fn rows_have_the_five_keys_and_tally() {
        let row = Row {
            dataset: "d".into(),
            metric: "m".into(),
            expected: "== 1".into(),
            actual: json!(1),
            verdict: Verdict::NoData,
        };
        let text = serde_json::to_string(&row).unwrap();
        assert_eq!(text, r#"{"dataset":"d","metric":"m","expected":"== 1","actual":1,"verdict":"no_data"}"#);
        assert_eq!(serde_json::from_str::<Row>(&text).unwrap(), row);
        assert!(serde_json::from_str::<Row>(&text.replace("}", r#","extra":1}"#)).is_err());
        assert!(serde_json::from_str::<Row>(r#"{"dataset":"d","metric":"m","expected":"","verdict":"pass"}"#).is_err());
        let gaps = Row::gaps("d", json!([{"file": "x", "what": "truncated", "lost": 1}]));
        let t = Tally::of(&[row, gaps]);
        assert_eq!((t.no_data, t.gaps, t.failed()), (1, 1, 1));
        assert_eq!(dataset_order("a/b", "a-b"), Ordering::Less);
    }
}
