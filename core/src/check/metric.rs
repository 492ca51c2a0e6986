//! Metric paths into `summary.json`: `makespan_s`, `safety.violations.count`,
//! `reschedules.0.at_s` (array indices as numbers, from 0), `unfinished.len` (the length of an
//! array, an object or a string; a key named `len` wins where an object has one).

use std::fmt;

use serde_json::Value;

/// A parsed metric path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetricPath {
    text: String,
}

/// What a path finds in a summary.
#[derive(Debug, Clone, PartialEq)]
pub enum Lookup {
    /// A value that is not null.
    Found(Value),
    /// Nothing there: the reason, for the user (`no key "x" in safety`, `null`).
    NoData(String),
}

/// A metric path that is empty or has an empty segment (`a..b`, `.a`): the text given.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?}: expected a dotted path into summary.json such as safety.violations.count")]
pub struct BadMetricPath(pub String);

impl MetricPath {
    pub fn parse(text: &str) -> Result<MetricPath, BadMetricPath> {
        if text.is_empty() || text.split('.').any(str::is_empty) {
            return Err(BadMetricPath(text.to_owned()));
        }
        Ok(MetricPath { text: text.to_owned() })
    }

    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Follows the path through `summary`.
    pub fn lookup(&self, summary: &Value) -> Lookup {
        let mut at = summary;
        let mut walked = String::new();
        let segments: Vec<&str> = self.text.split('.').collect();
        let place = |walked: &str| if walked.is_empty() { "the summary".to_owned() } else { walked.to_owned() };
        for (i, seg) in segments.iter().enumerate() {
            let last = i + 1 == segments.len();
            let next = match at {
                Value::Object(map) => match map.get(*seg) {
                    Some(v) => v,
                    None if last && *seg == "len" => return Lookup::Found(map.len().into()),
                    None => {
                        let keys: Vec<&str> = map.keys().map(String::as_str).collect();
                        return Lookup::NoData(format!(
                            "no key {seg:?} in {} (it has {})",
                            place(&walked),
                            keys.join(", ")
                        ));
                    }
                },
                Value::Array(items) => {
                    if last && *seg == "len" {
                        return Lookup::Found(items.len().into());
                    }
                    match seg.parse::<usize>() {
                        Ok(k) if k < items.len() => &items[k],
                        Ok(k) => {
                            return Lookup::NoData(format!(
                                "{} has {} entries, no entry {k}",
                                place(&walked),
                                items.len()
                            ));
                        }
                        Err(_) => {
                            return Lookup::NoData(format!(
                                "{} is an array: expected an index or len, got {seg:?}",
                                place(&walked)
                            ));
                        }
                    }
                }
                Value::String(s) if last && *seg == "len" => return Lookup::Found(s.chars().count().into()),
                Value::Null => return Lookup::NoData(format!("{} is null", place(&walked))),
                other => {
                    return Lookup::NoData(format!("{} is {other}, which has no {seg:?}", place(&walked)));
                }
            };
            if !walked.is_empty() {
                walked.push('.');
            }
            walked.push_str(seg);
            at = next;
        }
        match at {
            Value::Null => Lookup::NoData(format!("{walked} is null")),
            v => Lookup::Found(v.clone()),
        }
    }
}

impl fmt::Display for MetricPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn look(path: &str, v: &Value) -> Lookup {
        MetricPath::parse(path).unwrap().lookup(v)
    }

    #[test]
    fn follows_keys_indices_and_len() {
        let s = json!({"makespan_s": 35.0, "unfinished": [], "tasks": [{"id": "r1"}, {"id": "h1"}],
                       "safety": {"min_distance_m": null, "violations": {"count": 0}}, "o": {"len": 7}});
        assert_eq!(look("makespan_s", &s), Lookup::Found(json!(35.0)));
        assert_eq!(look("safety.violations.count", &s), Lookup::Found(json!(0)));
        assert_eq!(look("tasks.1.id", &s), Lookup::Found(json!("h1")));
        assert_eq!(look("tasks.len", &s), Lookup::Found(json!(2)));
        assert_eq!(look("unfinished.len", &s), Lookup::Found(json!(0)));
        assert_eq!(look("tasks.1.id.len", &s), Lookup::Found(json!(2)));
        assert_eq!(look("safety.len", &s), Lookup::Found(json!(2)));
        assert_eq!(look("o.len", &s), Lookup::Found(json!(7)), "a key named len wins");
        for path in
            ["safety.min_distance_m", "safety.min_distance_m.x", "nothing", "tasks.2.id", "tasks.x", "makespan_s.x"]
        {
            assert!(matches!(look(path, &s), Lookup::NoData(_)), "{path}");
        }
        let Lookup::NoData(why) = look("safety.nothing", &s) else { panic!() };
        assert!(why.contains("no key \"nothing\" in safety"), "{why}");
        assert!(MetricPath::parse("a..b").is_err());
        assert!(MetricPath::parse("").is_err());
    }
}
