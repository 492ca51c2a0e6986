//! Mutations of the input files: TOML (cell, scenario, job, events, expect) through toml_edit,
//! so that one value changes and the rest of the file stays as written; JSON and CSV of a run
//! directory; bytes of a log.

use std::fmt;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde_json::Value as Json;
use toml_edit::{DocumentMut, Item, Value};

/// What replaces a number: the values that overflow, vanish or turn the arithmetic into NaN,
/// the edges of every range, and a huge integer.
pub const NUMBERS: [&str; 11] =
    ["nan", "inf", "-inf", "1e308", "-1e308", "0", "-1", "1e12", "1e9", "1e-300", "9223372036854775807"];

/// What replaces a value of any type: another type.
pub const WRONG_TYPES: [&str; 6] =
    ["\"fuzz\"", "true", "[]", "[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]", "{ fuzz = 1 }", "1979-05-27T07:32:00Z"];

pub fn pick<'a>(rng: &mut ChaCha8Rng, from: &[&'a str]) -> &'a str {
    from[rng.random_range(0..from.len())]
}

/// One step of a path into a TOML document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// A path into a TOML document, shown as `robot_task[1].dwell_s[0]`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TomlPath(pub Vec<Seg>);

impl fmt::Display for TomlPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Seg::Key(k) if i == 0 => write!(f, "{k}")?,
                Seg::Key(k) => write!(f, ".{k}")?,
                Seg::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

impl TomlPath {
    /// The path as `--set` takes it (`safety.v_human_mps`): keys only, no array index.
    pub fn as_set_key(&self) -> Option<String> {
        let keys: Option<Vec<&str>> =
            self.0.iter().map(|s| if let Seg::Key(k) = s { Some(k.as_str()) } else { None }).collect();
        keys.filter(|k| !k.is_empty()).map(|k| k.join("."))
    }

    fn child(&self, s: Seg) -> TomlPath {
        let mut p = self.clone();
        p.0.push(s);
        p
    }
}

/// What is at a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Number,
    /// A string, a boolean, a date.
    Scalar,
    Array,
    /// A `[table]` or an inline `{ table }`.
    Table,
    /// A `[[table]]` array.
    Tables,
}

/// Every path of `doc` with what is there, in document order.
pub fn sites(doc: &DocumentMut) -> Vec<(TomlPath, Kind)> {
    let mut out = Vec::new();
    walk(doc.as_item(), TomlPath::default(), &mut out);
    out
}

fn walk(item: &Item, path: TomlPath, out: &mut Vec<(TomlPath, Kind)>) {
    match item {
        Item::Table(t) => {
            if !path.0.is_empty() {
                out.push((path.clone(), Kind::Table));
            }
            for (k, v) in t.iter() {
                walk(v, path.child(Seg::Key(k.to_owned())), out);
            }
        }
        Item::ArrayOfTables(a) => {
            out.push((path.clone(), Kind::Tables));
            for (i, t) in a.iter().enumerate() {
                for (k, v) in t.iter() {
                    walk(v, path.child(Seg::Index(i)).child(Seg::Key(k.to_owned())), out);
                }
            }
        }
        Item::Value(v) => walk_value(v, path, out),
        Item::None => {}
    }
}

fn walk_value(v: &Value, path: TomlPath, out: &mut Vec<(TomlPath, Kind)>) {
    match v {
        Value::Integer(_) | Value::Float(_) => out.push((path, Kind::Number)),
        Value::Array(a) => {
            out.push((path.clone(), Kind::Array));
            for (i, e) in a.iter().enumerate() {
                walk_value(e, path.child(Seg::Index(i)), out);
            }
        }
        Value::InlineTable(t) => {
            out.push((path.clone(), Kind::Table));
            for (k, e) in t.iter() {
                walk_value(e, path.child(Seg::Key(k.to_owned())), out);
            }
        }
        _ => out.push((path, Kind::Scalar)),
    }
}

fn item_mut<'a>(root: &'a mut Item, path: &[Seg]) -> Option<&'a mut Item> {
    let mut at = root;
    for s in path {
        at = match s {
            Seg::Key(k) => {
                // `get_mut` by key inserts what is missing: look first.
                at.get(k.as_str())?;
                at.get_mut(k.as_str())?
            }
            Seg::Index(i) => at.get_mut(*i)?,
        };
    }
    Some(at)
}

/// One change to a TOML file.
#[derive(Debug, Clone, PartialEq)]
pub enum TomlMutation {
    /// The value at the path becomes this TOML text.
    Replace(TomlPath, String),
    Delete(TomlPath),
    /// An array gets one more element (a copy of its last, or this text when empty).
    Push(TomlPath, String),
    /// An array loses its last element.
    Pop(TomlPath),
    /// A `[table]` appears twice: a TOML syntax error every reader must name.
    DuplicateTable(TomlPath),
    /// A `[[table]]` array gets a copy of one of its entries (a task or camera twice).
    DuplicateEntry(TomlPath, usize),
    /// A key no format has.
    UnknownKey(TomlPath),
}

impl fmt::Display for TomlMutation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TomlMutation::Replace(p, v) => write!(f, "{p} = {v}"),
            TomlMutation::Delete(p) => write!(f, "{p} deleted"),
            TomlMutation::Push(p, _) => write!(f, "{p} one element longer"),
            TomlMutation::Pop(p) => write!(f, "{p} one element shorter"),
            TomlMutation::DuplicateTable(p) => write!(f, "[{p}] twice"),
            TomlMutation::DuplicateEntry(p, i) => write!(f, "{p}[{i}] twice"),
            TomlMutation::UnknownKey(p) => write!(f, "{p}.fuzz_unknown = 1"),
        }
    }
}

impl TomlMutation {
    /// The path the mutation changes.
    pub fn path(&self) -> &TomlPath {
        match self {
            TomlMutation::Replace(p, _)
            | TomlMutation::Delete(p)
            | TomlMutation::Push(p, _)
            | TomlMutation::Pop(p)
            | TomlMutation::DuplicateTable(p)
            | TomlMutation::DuplicateEntry(p, _)
            | TomlMutation::UnknownKey(p) => p,
        }
    }

    /// A random mutation of `text`, never at a path `protected` refuses (e.g. a scenario's
    /// `duration_s`, which keeps a recording short).
    pub fn random(text: &str, rng: &mut ChaCha8Rng, protected: &dyn Fn(&TomlPath) -> bool) -> TomlMutation {
        let doc: DocumentMut = text.parse().expect("a bundled TOML file parses");
        let all: Vec<(TomlPath, Kind)> = sites(&doc).into_iter().filter(|(p, _)| !protected(p)).collect();
        let of = |kinds: &[Kind]| -> Vec<TomlPath> {
            all.iter().filter(|(_, k)| kinds.contains(k)).map(|(p, _)| p.clone()).collect()
        };
        let choose =
            |rng: &mut ChaCha8Rng, from: Vec<TomlPath>| from.get(rng.random_range(0..from.len().max(1))).cloned();
        let roll = rng.random_range(0..100);
        let mutation = match roll {
            0..55 => choose(rng, of(&[Kind::Number])).map(|p| TomlMutation::Replace(p, pick(rng, &NUMBERS).into())),
            55..70 => choose(rng, of(&[Kind::Number, Kind::Scalar, Kind::Array, Kind::Table]))
                .map(|p| TomlMutation::Replace(p, pick(rng, &WRONG_TYPES).into())),
            70..80 => choose(rng, of(&[Kind::Array]))
                .map(|p| if rng.random_bool(0.5) { TomlMutation::Pop(p) } else { TomlMutation::Push(p, "0".into()) }),
            80..90 => choose(rng, all.iter().map(|(p, _)| p.clone()).collect()).map(TomlMutation::Delete),
            90..95 => {
                let tables = of(&[Kind::Tables]);
                match choose(rng, tables) {
                    Some(p) => {
                        let n = item_count(&doc, &p);
                        Some(TomlMutation::DuplicateEntry(p, rng.random_range(0..n.max(1))))
                    }
                    None => choose(rng, std_tables(&doc)).map(TomlMutation::DuplicateTable),
                }
            }
            _ => choose(rng, of(&[Kind::Table])).map(TomlMutation::UnknownKey),
        };
        mutation.unwrap_or_else(|| {
            let numbers = of(&[Kind::Number]);
            TomlMutation::Replace(numbers[rng.random_range(0..numbers.len())].clone(), pick(rng, &NUMBERS).into())
        })
    }

    /// `text` with the mutation applied.
    pub fn apply(&self, text: &str) -> String {
        let mut doc: DocumentMut = text.parse().expect("a bundled TOML file parses");
        if let TomlMutation::DuplicateTable(p) = self {
            // toml_edit keeps one table per key, so the second copy is added as text.
            let item = item_mut(doc.as_item_mut(), &p.0).cloned().expect("the table is there");
            let mut copy = DocumentMut::new();
            let mut nested = copy.as_item_mut();
            for s in &p.0 {
                if let Seg::Key(k) = s {
                    nested = &mut nested[k.as_str()];
                }
            }
            *nested = item;
            return format!("{doc}\n{copy}");
        }
        let root = doc.as_item_mut();
        match self {
            TomlMutation::Replace(p, v) => {
                let value: Value = v.parse().expect("a TOML value");
                *item_mut(root, &p.0).expect("the path is there") = Item::Value(value);
            }
            TomlMutation::Delete(p) => {
                let (last, parent) = p.0.split_last().expect("not the root");
                let parent = item_mut(root, parent).expect("the parent is there");
                remove(parent, last);
            }
            TomlMutation::Push(p, v) => {
                if let Some(a) = item_mut(root, &p.0).and_then(Item::as_array_mut) {
                    let next = a.iter().last().cloned().unwrap_or_else(|| v.parse().expect("a TOML value"));
                    a.push(next.decorated(" ", ""));
                }
            }
            TomlMutation::Pop(p) => {
                if let Some(a) = item_mut(root, &p.0).and_then(Item::as_array_mut).filter(|a| !a.is_empty()) {
                    a.remove(a.len() - 1);
                }
            }
            TomlMutation::DuplicateEntry(p, i) => {
                if let Some(a) = item_mut(root, &p.0).and_then(Item::as_array_of_tables_mut) {
                    let copy = a.get(*i).cloned().expect("the entry is there");
                    a.push(copy);
                }
            }
            TomlMutation::UnknownKey(p) => {
                if let Some(t) = item_mut(root, &p.0).and_then(Item::as_table_like_mut) {
                    t.insert("fuzz_unknown", toml_edit::value(1));
                }
            }
            TomlMutation::DuplicateTable(_) => unreachable!("handled above"),
        }
        doc.to_string()
    }
}

fn item_count(doc: &DocumentMut, p: &TomlPath) -> usize {
    let mut doc = doc.clone();
    item_mut(doc.as_item_mut(), &p.0).and_then(|i| i.as_array_of_tables().map(|a| a.len())).unwrap_or(0)
}

/// The `[table]`s of a document (not inline, not in an array of tables).
fn std_tables(doc: &DocumentMut) -> Vec<TomlPath> {
    doc.as_table().iter().filter(|(_, v)| v.is_table()).map(|(k, _)| TomlPath(vec![Seg::Key(k.to_owned())])).collect()
}

fn remove(parent: &mut Item, last: &Seg) {
    match (parent, last) {
        (Item::Table(t), Seg::Key(k)) => {
            t.remove(k);
        }
        (Item::Value(Value::InlineTable(t)), Seg::Key(k)) => {
            t.remove(k);
        }
        (Item::Value(Value::Array(a)), Seg::Index(i)) => {
            a.remove(*i);
        }
        (Item::ArrayOfTables(a), Seg::Index(i)) => {
            a.remove(*i);
        }
        (other, _) => {
            if let Some(t) = other.as_table_like_mut()
                && let Seg::Key(k) = last
            {
                t.remove(k);
            }
        }
    }
}

/// The TOML text of the value at `path` of `text` (an array, a number), if there is one.
pub fn value_text(text: &str, path: &TomlPath) -> Option<String> {
    let mut doc: DocumentMut = text.parse().ok()?;
    let item = item_mut(doc.as_item_mut(), &path.0)?;
    item.as_value().map(|v| v.clone().decorated("", "").to_string())
}

/// `array_text` (a TOML array) with element `index` replaced by `element`.
pub fn with_element(array_text: &str, index: usize, element: &str) -> String {
    let mut a: Value = array_text.parse().expect("a TOML array");
    if let Some(arr) = a.as_array_mut() {
        let decor = if index == 0 { "" } else { " " };
        arr.replace(index, element.parse::<Value>().expect("a TOML value").decorated(decor, ""));
    }
    a.decorated("", "").to_string()
}

/// A JSON document with one value changed: the value at a random leaf (or an object's key
/// removed) becomes `token`, raw JSON text (which may be `NaN`, not JSON at all).
pub fn json_mutation(text: &str, rng: &mut ChaCha8Rng) -> (String, String) {
    let mut doc: Json = serde_json::from_str(text).expect("a run file is JSON");
    let mut leaves = Vec::new();
    json_leaves(&doc, String::new(), &mut leaves);
    let (path, was_number) = leaves[rng.random_range(0..leaves.len())].clone();
    if rng.random_range(0..10) == 0 {
        let (parent, key) = path.rsplit_once('/').expect("a leaf below the root");
        if let Some(obj) = doc.pointer_mut(parent).and_then(Json::as_object_mut) {
            obj.remove(key);
            return (serde_json::to_string_pretty(&doc).expect("JSON"), format!("{path} deleted"));
        }
    }
    let token = if was_number && rng.random_bool(0.7) {
        pick(
            rng,
            &[
                "NaN",
                "Infinity",
                "-Infinity",
                "1e308",
                "-1e308",
                "0",
                "-1",
                "1e12",
                "1e9",
                "1e-300",
                "1e400",
                "18446744073709551616",
            ],
        )
    } else {
        pick(rng, &["\"fuzz\"", "null", "true", "[]", "{}", "-1", "\"hrc.replay/99\""])
    };
    *doc.pointer_mut(&path).expect("the leaf is there") = Json::String("\u{1}FUZZ\u{1}".into());
    let text = serde_json::to_string_pretty(&doc).expect("JSON").replace("\"\\u0001FUZZ\\u0001\"", token);
    (text, format!("{path} = {token}"))
}

fn json_leaves(v: &Json, path: String, out: &mut Vec<(String, bool)>) {
    match v {
        Json::Object(m) => m
            .iter()
            .for_each(|(k, e)| json_leaves(e, format!("{path}/{}", k.replace('~', "~0").replace('/', "~1")), out)),
        Json::Array(a) => a.iter().enumerate().for_each(|(i, e)| json_leaves(e, format!("{path}/{i}"), out)),
        other if !path.is_empty() => out.push((path, other.is_number())),
        _ => {}
    }
}

/// A CSV file (header and rows) with one change, and what it was.
pub fn csv_mutation(text: &str, rng: &mut ChaCha8Rng) -> (String, String) {
    let mut lines: Vec<Vec<String>> = text.lines().map(|l| l.split(',').map(str::to_owned).collect()).collect();
    let rows = lines.len();
    let row = rng.random_range(1..rows.max(2)).min(rows - 1);
    let joined = |lines: &[Vec<String>]| lines.iter().map(|l| l.join(",") + "\n").collect::<String>();
    match rng.random_range(0..10) {
        0 => {
            let cut = rng.random_range(0..text.len());
            (text[..floor_char(text, cut)].to_owned(), format!("cut at byte {cut}"))
        }
        1 => {
            lines[0] = vec!["when".into(), "what".into(), "how_much".into()];
            (joined(&lines), "a foreign header".into())
        }
        2 => {
            let col = rng.random_range(0..lines[0].len());
            lines.iter_mut().for_each(|l| {
                if col < l.len() {
                    l.remove(col);
                }
            });
            (joined(&lines), format!("column {col} removed"))
        }
        3 if rows > 2 => {
            lines.swap(row, rows - 1);
            (joined(&lines), format!("rows {row} and {} swapped", rows - 1))
        }
        4 => {
            let copy = lines[row].clone();
            lines.insert(row, copy);
            (joined(&lines), format!("row {row} twice"))
        }
        _ => {
            let col = rng.random_range(0..lines[row].len().max(1));
            let v = pick(rng, &["NaN", "inf", "-inf", "1e308", "-1e308", "", "x", "-1", "1e12", "9223372036854775807"]);
            if let Some(cell) = lines[row].get_mut(col) {
                *cell = v.into();
            }
            (joined(&lines), format!("row {row} column {col} = {v:?}"))
        }
    }
}

fn floor_char(text: &str, mut at: usize) -> usize {
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// A log with damage: bits flipped in one chunk (the chunks' byte ranges given), the file cut,
/// or a range zeroed; what was done, and the first byte damaged.
pub fn bytes_mutation(bytes: &mut Vec<u8>, chunks: &[(usize, usize)], rng: &mut ChaCha8Rng) -> (String, usize) {
    match rng.random_range(0..10) {
        0..6 if !chunks.is_empty() => {
            let (at, len) = chunks[rng.random_range(0..chunks.len())];
            let flips = rng.random_range(1..9);
            let mut first = usize::MAX;
            for _ in 0..flips {
                let i = at + rng.random_range(0..len);
                bytes[i] ^= 1 << rng.random_range(0..8);
                first = first.min(i);
            }
            (format!("{flips} bits flipped in the chunk at byte {at}"), first)
        }
        6..8 => {
            let cut = rng.random_range(0..bytes.len());
            bytes.truncate(cut);
            (format!("cut at byte {cut}"), cut)
        }
        _ => {
            let at = rng.random_range(0..bytes.len());
            let len = rng.random_range(1..4096).min(bytes.len() - at);
            bytes[at..at + len].iter_mut().for_each(|b| *b = 0);
            (format!("{len} bytes zeroed at byte {at}"), at)
        }
    }
}
