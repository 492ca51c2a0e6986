//! `hrc check --bless`: the `eq` values of an `expect.toml` rewritten from a run.
//!
//! Only `eq` values change: tolerances, `ge`/`le` bounds, comments, key order and layout stay as
//! written (the file is edited through `toml_edit`, which keeps every byte it is not asked to
//! change; a value's own trailing comment stays with it). An entry whose metric has no data, or
//! whose value is of another kind than its `eq` (a string for a number), is left as it is.

use serde_json::Value;
use toml_edit::{DocumentMut, Item, TableLike};

use super::CheckError;
use super::format::Expected;

/// One `eq` that blessing rewrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Blessed {
    /// The `[[expect]]` entry, from 0.
    pub index: usize,
    pub metric: String,
    pub old: String,
    pub new: String,
}

/// The blessed file.
#[derive(Debug, Clone, PartialEq)]
pub struct Blessing {
    pub text: String,
    pub changes: Vec<Blessed>,
}

/// Rewrites the `eq` of each entry `i` of `text` to `actuals[i]` (`None`: no data, kept).
/// `file` names the file in errors and in the diff.
pub fn bless(text: &str, file: &str, actuals: &[Option<Value>]) -> Result<Blessing, CheckError> {
    let err = |key: &str, m: String| CheckError { file: file.to_owned(), key: key.to_owned(), message: m };
    let mut doc: DocumentMut =
        text.parse().map_err(|e: toml_edit::TomlError| err("(syntax)", e.message().to_owned()))?;
    let mut changes = Vec::new();
    for (index, actual) in actuals.iter().enumerate() {
        let Some(actual) = actual else { continue };
        let entry =
            entry_mut(&mut doc, index).ok_or_else(|| err(&format!("expect[{index}]"), "no such entry".into()))?;
        let metric = entry.get("metric").and_then(Item::as_str).unwrap_or_default().to_owned();
        let Some(item) = entry.get_mut("eq") else { continue };
        let Some(old) = item.as_value() else { continue };
        let Some(new) = blessed_value(old, actual) else { continue };
        let (old_text, new_text) = (plain(old), plain(&new));
        let mut new = new;
        *new.decor_mut() = old.decor().clone();
        *item = Item::Value(new);
        changes.push(Blessed { index, metric, old: old_text, new: new_text });
    }
    Ok(Blessing { text: doc.to_string(), changes })
}

/// A value as written, without its surrounding spaces and comment.
fn plain(v: &toml_edit::Value) -> String {
    v.clone().decorated("", "").to_string()
}

/// The `index`-th `[[expect]]` (or entry of an inline `expect = [...]`).
fn entry_mut(doc: &mut DocumentMut, index: usize) -> Option<&mut dyn TableLike> {
    match doc.get_mut("expect")? {
        Item::ArrayOfTables(a) => a.get_mut(index).map(|t| t as &mut dyn TableLike),
        Item::Value(toml_edit::Value::Array(a)) => {
            a.get_mut(index)?.as_inline_table_mut().map(|t| t as &mut dyn TableLike)
        }
        _ => None,
    }
}

/// The new `eq`, when `actual` differs from `old` and is of its kind. An integer stays an
/// integer while the value is integral.
fn blessed_value(old: &toml_edit::Value, actual: &Value) -> Option<toml_edit::Value> {
    let old_expected = match old {
        toml_edit::Value::Integer(i) => Expected::Int(*i.value()),
        toml_edit::Value::Float(f) => Expected::Float(*f.value()),
        toml_edit::Value::String(s) => Expected::Text(s.value().clone()),
        toml_edit::Value::Boolean(b) => Expected::Bool(*b.value()),
        _ => return None,
    };
    match (&old_expected, actual) {
        (Expected::Text(s), Value::String(a)) => (s != a).then(|| a.as_str().into()),
        (Expected::Bool(b), Value::Bool(a)) => (b != a).then_some((*a).into()),
        (Expected::Int(_) | Expected::Float(_), Value::Number(n)) => {
            let x = n.as_f64()?;
            if old_expected.as_f64() == Some(x) {
                return None;
            }
            match (&old_expected, n.as_i64()) {
                (Expected::Int(_), Some(i)) => Some(i.into()),
                (Expected::Int(_), None) if x.fract() == 0.0 && x.abs() < 9.0e15 => Some((x as i64).into()),
                _ => Some(x.into()),
            }
        }
        _ => None,
    }
}

/// A unified diff of `old` and `new` (lines), two lines of context; empty when equal.
pub fn unified_diff(old: &str, new: &str, name: &str) -> String {
    let a: Vec<&str> = old.lines().collect();
    let b: Vec<&str> = new.lines().collect();
    if a == b {
        return String::new();
    }
    // The longest common subsequence, by dynamic programming from the end.
    let (n, m) = (a.len(), b.len());
    let mut lcs = vec![vec![0u32; m + 1]; n + 1];
    for i in (0..n).rev() {
        for j in (0..m).rev() {
            lcs[i][j] = if a[i] == b[j] { lcs[i + 1][j + 1] + 1 } else { lcs[i + 1][j].max(lcs[i][j + 1]) };
        }
    }
    // The edit script: (' ' | '-' | '+', old line index, new line index).
    let mut ops: Vec<(char, usize, usize)> = Vec::new();
    let (mut i, mut j) = (0, 0);
    while i < n || j < m {
        if i < n && j < m && a[i] == b[j] {
            ops.push((' ', i, j));
            i += 1;
            j += 1;
        } else if i < n && (j == m || lcs[i + 1][j] >= lcs[i][j + 1]) {
            // Removals before additions, as diff(1) writes them.
            ops.push(('-', i, j));
            i += 1;
        } else {
            ops.push(('+', i, j));
            j += 1;
        }
    }
    const CONTEXT: usize = 2;
    let mut out = format!("--- {name}\n+++ {name} (blessed)\n");
    let changed: Vec<usize> = ops.iter().enumerate().filter(|(_, o)| o.0 != ' ').map(|(k, _)| k).collect();
    let mut k = 0;
    while k < changed.len() {
        // A hunk: changes closer than twice the context join.
        let start = changed[k].saturating_sub(CONTEXT);
        let mut end = changed[k];
        while k + 1 < changed.len() && changed[k + 1] <= end + 2 * CONTEXT + 1 {
            k += 1;
            end = changed[k];
        }
        let end = (end + CONTEXT + 1).min(ops.len());
        let hunk = &ops[start..end];
        let old_len = hunk.iter().filter(|o| o.0 != '+').count();
        let new_len = hunk.iter().filter(|o| o.0 != '-').count();
        out += &format!("@@ -{},{old_len} +{},{new_len} @@\n", hunk[0].1 + 1, hunk[0].2 + 1);
        for &(op, i, j) in hunk {
            let line = if op == '+' { b[j] } else { a[i] };
            out += &format!("{op}{line}\n");
        }
        k += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::format::float_text;
    use serde_json::json;

    const TEXT: &str = "# The demo.\n[replay]\nbag = \"session.mcap\"\n\n[[expect]]\nmetric = \"makespan_s\"\neq = 35.0   # s\nabs_tol = 0.5\n\n[[expect]]\nmetric = \"unfinished.len\"\neq = 0\n\n[[expect]]\nmetric = \"safety.min_margin_mps\"\nge = 0.0\n\n[[expect]]\nmetric = \"scheduler\"\neq = \"levels\"\n";

    #[test]
    fn rewrites_eq_and_keeps_the_rest() {
        let actuals = [Some(json!(36.25)), Some(json!(2)), Some(json!(-1.0)), Some(json!("levels"))];
        let b = bless(TEXT, "expect.toml", &actuals).unwrap();
        assert_eq!(b.text, TEXT.replace("eq = 35.0   # s", "eq = 36.25   # s").replace("eq = 0\n", "eq = 2\n"));
        assert_eq!(b.changes.len(), 2);
        assert_eq!((b.changes[0].old.as_str(), b.changes[0].new.as_str()), ("35.0", "36.25"));
        let diff = unified_diff(TEXT, &b.text, "expect.toml");
        assert!(diff.contains("-eq = 35.0   # s\n+eq = 36.25   # s\n"), "{diff}");
        assert!(diff.contains("-eq = 0\n+eq = 2\n"), "{diff}");
        assert!(diff.starts_with("--- expect.toml\n+++ expect.toml (blessed)\n@@ -5,"), "{diff}");
        // Blessing again changes nothing.
        let again = bless(&b.text, "expect.toml", &actuals).unwrap();
        assert_eq!((again.text.as_str(), again.changes.len()), (b.text.as_str(), 0));
        assert_eq!(unified_diff(&b.text, &again.text, "x"), "");
    }

    #[test]
    fn no_data_and_other_kinds_are_kept() {
        let b = bless(TEXT, "expect.toml", &[None, Some(json!(2.5)), None, Some(json!(3))]).unwrap();
        assert_eq!(b.text, TEXT.replace("eq = 0\n", "eq = 2.5\n"));
        assert_eq!(float_text(36.0), "36.0", "the table writes floats as blessing does");
    }

    #[test]
    fn inline_entries() {
        let text = "expect = [{ metric = \"a\", eq = 1.5 }, { metric = \"b\", eq = 2 }]\n";
        let b = bless(text, "e.toml", &[Some(json!(1.75)), Some(json!(2))]).unwrap();
        assert_eq!(b.text, "expect = [{ metric = \"a\", eq = 1.75 }, { metric = \"b\", eq = 2 }]\n");
    }
}
