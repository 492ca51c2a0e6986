//! `expect.toml`: what to replay and the figures its summary must show.
//!
//! ```toml
//! [replay]                       # paths relative to this file
//! bag = "session.mcap"
//! cell = "cell.toml"
//! job = "job.toml"
//! events = "events.toml"         # optional: no events when absent
//! scheduler = "levels"           # or "baseline"
//! set = ["safety.a_max_mps2=5"]  # optional: cell overrides, as `hrc replay --set`
//!
//! [[expect]]
//! metric = "makespan_s"          # a path into summary.json
//! eq = 176.0
//! abs_tol = 0.5                  # or rel_tol; default exact
//! [[expect]]
//! metric = "safety.min_margin_mps"
//! ge = 0.0
//! optional = true                # a failure is only a warning
//! ```
//!
//! Every key is checked: a file that does not parse, lacks a key, has one of the wrong type or
//! one this format does not know is refused with the file and the key (`expect[2].abs_tol`,
//! entries counted from 0).

use std::fmt;
use std::path::{Path, PathBuf};

use super::CheckError;
use super::metric::MetricPath;
use crate::replay::Override;
use crate::schedule::SchedulerKind;

/// One parsed `expect.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectFile {
    /// The file itself, as found.
    pub path: PathBuf,
    pub replay: ReplaySpec,
    pub expects: Vec<Expect>,
}

/// `[replay]`: the session to replay, its paths resolved against the file's directory.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySpec {
    pub bag: PathBuf,
    pub cell: PathBuf,
    pub job: PathBuf,
    pub events: Option<PathBuf>,
    pub scheduler: SchedulerKind,
    pub set: Vec<Override>,
}

/// One `[[expect]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Expect {
    pub metric: MetricPath,
    pub eq: Option<Expected>,
    pub abs_tol: Option<f64>,
    pub rel_tol: Option<f64>,
    pub ge: Option<f64>,
    pub le: Option<f64>,
    pub optional: bool,
}

/// An `eq` value: a number (kept as written, integer or float, for the table and for
/// blessing), a string or a boolean.
#[derive(Debug, Clone, PartialEq)]
pub enum Expected {
    Int(i64),
    Float(f64),
    Text(String),
    Bool(bool),
}

impl Expected {
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Expected::Int(i) => Some(i as f64),
            Expected::Float(f) => Some(f),
            _ => None,
        }
    }
}

impl fmt::Display for Expected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Expected::Int(i) => write!(f, "{i}"),
            Expected::Float(x) => write!(f, "{}", float_text(*x)),
            Expected::Text(s) => write!(f, "{s:?}"),
            Expected::Bool(b) => write!(f, "{b}"),
        }
    }
}

/// A float as JSON and TOML write it: shortest round trip, with `.0` when integral.
pub(crate) fn float_text(x: f64) -> String {
    format!("{x:?}")
}

impl Expect {
    /// What the entry asks, as one line: `== 35.0 ± 0.5`, `>= 0`, `== 3.7 ± rel 1e-9, <= 4`.
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if let Some(eq) = &self.eq {
            let mut s = format!("== {eq}");
            if let Some(a) = self.abs_tol {
                s += &format!(" ± {}", num_text(a));
            }
            if let Some(r) = self.rel_tol {
                s += &format!(" ± rel {}", num_text(r));
            }
            parts.push(s);
        }
        if let Some(ge) = self.ge {
            parts.push(format!(">= {}", num_text(ge)));
        }
        if let Some(le) = self.le {
            parts.push(format!("<= {}", num_text(le)));
        }
        let mut s = parts.join(", ");
        if self.optional {
            s += " (optional)";
        }
        s
    }

    /// The tolerance of `eq` around `value`: the larger of `abs_tol` and `rel_tol * |value|`.
    pub fn tolerance(&self, value: f64) -> f64 {
        self.abs_tol.unwrap_or(0.0).max(self.rel_tol.unwrap_or(0.0) * value.abs())
    }
}

/// A bound as written in the description: integral values without `.0`.
fn num_text(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 { format!("{x}") } else { float_text(x) }
}

/// A TOML value in a message: scalars as written, the rest by their kind.
fn shown(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => float_text(*f),
        toml::Value::Boolean(b) => b.to_string(),
        other => other.type_str().to_owned(),
    }
}

const REPLAY_KEYS: &[&str] = &["bag", "cell", "job", "events", "scheduler", "set"];
const EXPECT_KEYS: &[&str] = &["metric", "eq", "abs_tol", "rel_tol", "ge", "le", "optional"];

impl ExpectFile {
    /// Reads and checks `path`; the replay's files must exist.
    pub fn load(path: &Path) -> Result<ExpectFile, CheckError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| CheckError::new(path, "(file)", format!("cannot read: {e}")))?;
        ExpectFile::parse(&text, path)
    }

    /// Parses `text` as the contents of `path` (which names it in errors and anchors its paths).
    pub fn parse(text: &str, path: &Path) -> Result<ExpectFile, CheckError> {
        let err = |key: &str, message: String| CheckError::new(path, key, message);
        let mut doc: toml::Table = toml::from_str(text).map_err(|e| err("(syntax)", e.message().to_owned()))?;
        let dir = path.parent().unwrap_or(Path::new(""));

        let replay = match doc.remove("replay") {
            Some(toml::Value::Table(t)) => parse_replay(t, dir, &err)?,
            Some(other) => return Err(err("replay", format!("expected a table [replay], got {}", other.type_str()))),
            None => return Err(err("replay", "missing: the [replay] table names the session to run".into())),
        };
        let entries = match doc.remove("expect") {
            Some(toml::Value::Array(a)) => a,
            Some(other) => {
                return Err(err("expect", format!("expected [[expect]] entries, got {}", other.type_str())));
            }
            None => Vec::new(),
        };
        if let Some(key) = doc.keys().next() {
            return Err(err(key, "unknown key: an expect.toml holds [replay] and [[expect]] entries".into()));
        }
        if entries.is_empty() {
            return Err(err("expect", "no [[expect]] entries: a check of nothing never passes".into()));
        }
        let expects =
            entries.into_iter().enumerate().map(|(i, v)| parse_expect(i, v, &err)).collect::<Result<Vec<_>, _>>()?;
        Ok(ExpectFile { path: path.to_path_buf(), replay, expects })
    }
}

fn parse_replay(
    mut t: toml::Table,
    dir: &Path,
    err: &dyn Fn(&str, String) -> CheckError,
) -> Result<ReplaySpec, CheckError> {
    if let Some(key) = t.keys().find(|k| !REPLAY_KEYS.contains(&k.as_str())) {
        return Err(err(&format!("replay.{key}"), format!("unknown key: [replay] takes {}", REPLAY_KEYS.join(", "))));
    }
    let mut file = |key: &str, what: &str, required: bool| -> Result<Option<PathBuf>, CheckError> {
        let full = format!("replay.{key}");
        match t.remove(key) {
            Some(toml::Value::String(s)) => {
                let p = dir.join(&s);
                if !p.exists() {
                    return Err(err(
                        &full,
                        format!("{} does not exist (paths are relative to this file)", p.display()),
                    ));
                }
                Ok(Some(p))
            }
            Some(other) => Err(err(&full, format!("expected the path of {what} (a string), got {}", other.type_str()))),
            None if required => Err(err(&full, format!("missing: the path of {what}, relative to this file"))),
            None => Ok(None),
        }
    };
    let bag = file("bag", "the session log (.mcap or rosbag2 directory)", true)?.unwrap_or_default();
    let cell = file("cell", "the cell file", true)?.unwrap_or_default();
    let job = file("job", "the job file", true)?.unwrap_or_default();
    let events = file("events", "the events file", false)?;
    let scheduler = match t.remove("scheduler") {
        Some(toml::Value::String(s)) if s == "levels" => SchedulerKind::Levels,
        Some(toml::Value::String(s)) if s == "baseline" => SchedulerKind::Baseline,
        Some(other) => {
            return Err(err("replay.scheduler", format!("expected \"levels\" or \"baseline\", got {}", shown(&other))));
        }
        None => return Err(err("replay.scheduler", "missing: \"levels\" or \"baseline\"".into())),
    };
    let set = match t.remove("set") {
        None => Vec::new(),
        Some(toml::Value::Array(items)) => items
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let key = format!("replay.set[{i}]");
                let s = v.as_str().ok_or_else(|| err(&key, format!("expected \"KEY=VALUE\", got {}", shown(v))))?;
                Override::parse(s).map_err(|m| err(&key, m.to_string()))
            })
            .collect::<Result<_, _>>()?,
        Some(other) => {
            return Err(err(
                "replay.set",
                format!("expected a list of \"KEY=VALUE\" strings, got {}", other.type_str()),
            ));
        }
    };
    Ok(ReplaySpec { bag, cell, job, events, scheduler, set })
}

fn parse_expect(i: usize, v: toml::Value, err: &dyn Fn(&str, String) -> CheckError) -> Result<Expect, CheckError> {
    let at = |key: &str| format!("expect[{i}].{key}");
    let toml::Value::Table(mut t) = v else {
        return Err(err(&format!("expect[{i}]"), format!("expected a table, got {}", v.type_str())));
    };
    if let Some(key) = t.keys().find(|k| !EXPECT_KEYS.contains(&k.as_str())) {
        return Err(err(&at(key), format!("unknown key: an [[expect]] takes {}", EXPECT_KEYS.join(", "))));
    }
    let metric = match t.remove("metric") {
        Some(toml::Value::String(s)) => MetricPath::parse(&s).map_err(|m| err(&at("metric"), m.to_string()))?,
        Some(other) => {
            return Err(err(&at("metric"), format!("expected a path into summary.json, got {}", shown(&other))));
        }
        None => return Err(err(&at("metric"), "missing: a path into summary.json, e.g. \"makespan_s\"".into())),
    };
    let mut number = |key: &str, non_negative: bool| -> Result<Option<f64>, CheckError> {
        let x = match t.remove(key) {
            None => return Ok(None),
            Some(toml::Value::Integer(i)) => i as f64,
            Some(toml::Value::Float(f)) => f,
            Some(other) => return Err(err(&at(key), format!("expected a number, got {}", shown(&other)))),
        };
        if !x.is_finite() || (non_negative && x < 0.0) {
            let what = if non_negative { "a finite number >= 0" } else { "a finite number" };
            return Err(err(&at(key), format!("expected {what}, got {x}")));
        }
        Ok(Some(x))
    };
    let abs_tol = number("abs_tol", true)?;
    let rel_tol = number("rel_tol", true)?;
    let ge = number("ge", false)?;
    let le = number("le", false)?;
    let eq = match t.remove("eq") {
        None => None,
        Some(toml::Value::Integer(i)) => Some(Expected::Int(i)),
        Some(toml::Value::Float(f)) if f.is_finite() => Some(Expected::Float(f)),
        Some(toml::Value::String(s)) => Some(Expected::Text(s)),
        Some(toml::Value::Boolean(b)) => Some(Expected::Bool(b)),
        Some(other) => {
            return Err(err(
                &at("eq"),
                format!("expected a finite number, a string or a boolean, got {}", shown(&other)),
            ));
        }
    };
    let optional = match t.remove("optional") {
        None => false,
        Some(toml::Value::Boolean(b)) => b,
        Some(other) => return Err(err(&at("optional"), format!("expected true or false, got {}", shown(&other)))),
    };
    if eq.is_none() && ge.is_none() && le.is_none() {
        return Err(err(&at("eq"), "missing: an [[expect]] needs a bound: eq, ge or le".into()));
    }
    for (key, tol) in [("abs_tol", abs_tol), ("rel_tol", rel_tol)] {
        if tol.is_some() && eq.as_ref().and_then(Expected::as_f64).is_none() {
            return Err(err(&at(key), "a tolerance needs a numeric eq".into()));
        }
    }
    if let (Some(ge), Some(le)) = (ge, le)
        && ge > le
    {
        return Err(err(&at("le"), format!("le = {le} is below ge = {ge}: no value can pass")));
    }
    Ok(Expect { metric, eq, abs_tol, rel_tol, ge, le, optional })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir() -> PathBuf {
        // Paths are checked to exist: the demo session's files do.
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sessions/demo/expect.toml")
    }

    const REPLAY: &str =
        "[replay]\nbag = \"session.mcap\"\ncell = \"cell.toml\"\njob = \"job.toml\"\nscheduler = \"levels\"\n";

    fn parse(text: &str) -> Result<ExpectFile, CheckError> {
        ExpectFile::parse(text, &dir())
    }

    fn key_of(text: &str) -> String {
        parse(text).unwrap_err().key
    }

    #[test]
    fn parses_bounds_and_overrides() {
        let text = format!(
            "{REPLAY}set = [\"safety.a_max_mps2=5\"]\n[[expect]]\nmetric = \"makespan_s\"\neq = 35.0\nabs_tol = 0.5\n\
             [[expect]]\nmetric = \"unfinished.len\"\neq = 0\n[[expect]]\nmetric = \"x\"\nge = 0\nle = 2.5\noptional = true\n"
        );
        let f = parse(&text).unwrap();
        assert_eq!(f.replay.scheduler, SchedulerKind::Levels);
        assert_eq!(f.replay.set.len(), 1);
        assert!(f.replay.events.is_none());
        assert_eq!(f.expects.len(), 3);
        assert_eq!(f.expects[0].eq, Some(Expected::Float(35.0)));
        assert_eq!(f.expects[0].describe(), "== 35.0 ± 0.5");
        assert_eq!(f.expects[1].describe(), "== 0");
        assert_eq!(f.expects[2].describe(), ">= 0, <= 2.5 (optional)");
    }

    #[test]
    fn errors_name_the_key() {
        let e = |body: &str| key_of(&format!("{REPLAY}{body}"));
        assert_eq!(key_of("[[expect]]\nmetric = \"a\"\neq = 1\n"), "replay");
        assert_eq!(key_of(&REPLAY.replace("session.mcap", "nothing.mcap")), "replay.bag");
        assert_eq!(key_of(&REPLAY.replace("levels", "fifo")), "replay.scheduler");
        assert_eq!(key_of(&REPLAY.replace("job = \"job.toml\"\n", "")), "replay.job");
        assert_eq!(e(""), "expect");
        assert_eq!(e("[[expect]]\nmetric = \"a\"\n"), "expect[0].eq");
        assert_eq!(
            e("[[expect]]\nmetric = \"a\"\neq = 1\n[[expect]]\nmetric = \"b\"\neq = 1\nabs_tol = \"x\"\n"),
            "expect[1].abs_tol"
        );
        assert_eq!(e("[[expect]]\nmetric = \"a\"\neq = 1\nabs_tol = -1\n"), "expect[0].abs_tol");
        assert_eq!(e("[[expect]]\nmetric = \"a\"\neq = 1\ntol = 1\n"), "expect[0].tol");
        assert_eq!(e("[[expect]]\nmetric = \"a..b\"\neq = 1\n"), "expect[0].metric");
        assert_eq!(e("[[expect]]\neq = 1\n"), "expect[0].metric");
        assert_eq!(e("[[expect]]\nmetric = \"a\"\neq = \"x\"\nrel_tol = 0.1\n"), "expect[0].rel_tol");
        assert_eq!(e("[[expect]]\nmetric = \"a\"\nge = 2\nle = 1\n"), "expect[0].le");
        assert_eq!(e("set = [\"nokey\"]\n[[expect]]\nmetric = \"a\"\neq = 1\n"), "replay.set[0]");
        assert_eq!(e("other = 1\n[[expect]]\nmetric = \"a\"\neq = 1\n"), "replay.other");
        assert_eq!(key_of("[replay\n"), "(syntax)");
        let err = parse("x = 1\n").unwrap_err();
        assert!(err.to_string().contains("expect.toml: replay: missing"), "{err}");
    }

    #[test]
    fn numbers_are_finite_and_tolerances_not_negative() {
        let entry = |key: &str, value: &str| {
            let eq = if key == "eq" { String::new() } else { "eq = 1\n".into() };
            format!("{REPLAY}[[expect]]\nmetric = \"a\"\n{eq}{key} = {value}\n")
        };
        for (key, value, got) in [
            ("eq", "nan", "got NaN"),
            ("eq", "-inf", "got -inf"),
            ("abs_tol", "inf", "got inf"),
            ("abs_tol", "-0.5", "got -0.5"),
            ("rel_tol", "nan", "got NaN"),
            ("ge", "-inf", "got -inf"),
            ("le", "inf", "got inf"),
        ] {
            let text = entry(key, value);
            let e = parse(&text).unwrap_err();
            assert_eq!(e.key, format!("expect[0].{key}"), "{text}");
            assert!(
                e.to_string().contains("expect.toml: ") && e.message.contains("finite") && e.message.ends_with(got),
                "{e}"
            );
        }
        assert!(parse(&entry("abs_tol", "0")).is_ok() && parse(&entry("le", "1e308")).is_ok());
    }

    #[test]
    fn every_bundled_expect_file_parses() {
        let sessions = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sessions");
        let mut n = 0;
        for dir in std::fs::read_dir(sessions).unwrap() {
            let path = dir.unwrap().path().join("expect.toml");
            if path.exists() {
                ExpectFile::load(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 6, "{n} files");
    }
}
