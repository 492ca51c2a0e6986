//! The CSV files of a run directory (`timeline.csv`, `gantt.csv`), read as `hrc replay` writes
//! them (RFC 4180, one record per line but for quoted line breaks, every line ended) and
//! checked field by field: the header is the one hrc writes, every record has its number of
//! fields, every value parses and lies in its column's range. An error names the line, the
//! column and the value, so that a hand-edited or a cut file says where it went wrong.

use hrc_core::limits::Limit;
use polars::prelude::{Column as FrameColumn, DataFrame};

/// What a column holds.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    /// A number in the range.
    Number(Limit),
    /// A number in the range, never below the previous record's (a timeline's clock).
    Ascending(Limit),
    /// An integer in the range.
    Integer(Limit),
    /// Free text (a task's id).
    Text,
    /// One of these names.
    OneOf(&'static [&'static str]),
    /// `true` or `false`.
    Bool,
}

/// A column of a CSV file: its name in the header, what it holds and whether it may be empty.
#[derive(Debug, Clone, Copy)]
pub struct Column {
    pub name: &'static str,
    pub kind: Kind,
    /// An empty field is a missing value (null: no human seen, no level); else it is refused.
    pub optional: bool,
}

impl Column {
    pub const fn required(name: &'static str, kind: Kind) -> Column {
        Column { name, kind, optional: false }
    }

    pub const fn optional(name: &'static str, kind: Kind) -> Column {
        Column { name, kind, optional: true }
    }
}

/// One record of the file: its fields and the line it starts on (1-based).
#[derive(Debug, PartialEq)]
struct Record {
    line: usize,
    fields: Vec<String>,
}

/// The values of one column, typed as the frame holds them.
enum Values {
    Float(Vec<Option<f64>>),
    Int(Vec<Option<i64>>),
    Str(Vec<Option<String>>),
    Bool(Vec<Option<bool>>),
}

impl Kind {
    /// What a field of this kind must be, for the error that says it is not.
    fn expected(&self) -> String {
        match self {
            Kind::Number(limit) | Kind::Ascending(limit) => limit.to_string(),
            Kind::Integer(limit) => limit.to_string().replacen("a value", "an integer", 1),
            Kind::Text => "a name".into(),
            Kind::OneOf(names) => format!("one of {}", names.join(", ")),
            Kind::Bool => "true or false".into(),
        }
    }

    fn values(&self) -> Values {
        match self {
            Kind::Number(_) | Kind::Ascending(_) => Values::Float(Vec::new()),
            Kind::Integer(_) => Values::Int(Vec::new()),
            Kind::Text | Kind::OneOf(_) => Values::Str(Vec::new()),
            Kind::Bool => Values::Bool(Vec::new()),
        }
    }
}

/// The frame of a CSV file's `text` with exactly these columns (the header must name them, in
/// this order), or what is wrong with it: `line 7, column t_s: expected ..., got NaN`.
pub fn parse(text: &str, columns: &[Column]) -> Result<DataFrame, String> {
    let mut records = records(text)?.into_iter();
    let header: Vec<&str> = columns.iter().map(|c| c.name).collect();
    match records.next() {
        Some(r) if r.fields == header => {}
        Some(r) => {
            return Err(format!(
                "line {}: expected the header {}, got {}",
                r.line,
                header.join(","),
                r.fields.join(",")
            ));
        }
        None => return Err(format!("line 1: expected the header {}, got an empty file", header.join(","))),
    }
    let mut values: Vec<Values> = columns.iter().map(|c| c.kind.values()).collect();
    let mut previous: Vec<Option<f64>> = vec![None; columns.len()];
    for r in records {
        if r.fields.len() != columns.len() {
            return Err(format!(
                "line {}: expected {} fields ({}), got {}",
                r.line,
                columns.len(),
                header.join(","),
                r.fields.len()
            ));
        }
        for (i, (column, field)) in columns.iter().zip(&r.fields).enumerate() {
            push(column, field, &mut values[i], &mut previous[i])
                .map_err(|e| format!("line {}, column {}: {e}", r.line, column.name))?;
        }
    }
    let frame_columns = columns.iter().zip(values).map(|(c, v)| {
        let name = c.name.into();
        match v {
            Values::Float(v) => FrameColumn::new(name, v),
            Values::Int(v) => FrameColumn::new(name, v),
            Values::Str(v) => FrameColumn::new(name, v),
            Values::Bool(v) => FrameColumn::new(name, v),
        }
    });
    DataFrame::new_infer_height(frame_columns.collect()).map_err(|e| e.to_string())
}

/// Checks `field` against `column` and appends its value; `previous` is the column's last
/// value, for [`Kind::Ascending`].
fn push(column: &Column, field: &str, values: &mut Values, previous: &mut Option<f64>) -> Result<(), String> {
    let refused = |got: String| format!("expected {}, got {got}", column.kind.expected());
    if field.is_empty() {
        if !column.optional {
            return Err(refused("an empty field".into()));
        }
        match values {
            Values::Float(v) => v.push(None),
            Values::Int(v) => v.push(None),
            Values::Str(v) => v.push(None),
            Values::Bool(v) => v.push(None),
        }
        return Ok(());
    }
    match (column.kind, values) {
        (Kind::Number(limit), Values::Float(v)) => v.push(Some(number(field, limit)?)),
        (Kind::Ascending(limit), Values::Float(v)) => {
            let t = number(field, limit)?;
            if let Some(p) = previous.filter(|&p| t < p) {
                return Err(format!("{field} is before the previous record's {p}: the records are in time order"));
            }
            *previous = Some(t);
            v.push(Some(t));
        }
        (Kind::Integer(limit), Values::Int(v)) => {
            let n: i64 = field.parse().map_err(|_| refused(format!("{field:?}")))?;
            limit.check(n as f64).map_err(|_| refused(field.to_owned()))?;
            v.push(Some(n));
        }
        (Kind::Text, Values::Str(v)) => v.push(Some(field.to_owned())),
        (Kind::OneOf(names), Values::Str(v)) if names.contains(&field) => v.push(Some(field.to_owned())),
        (Kind::Bool, Values::Bool(v)) if field == "true" || field == "false" => v.push(Some(field == "true")),
        _ => return Err(refused(format!("{field:?}"))),
    }
    Ok(())
}

/// A number in `limit`: `expected a value in [0, 86400] s, got NaN` (the field as written)
/// when it is not.
fn number(field: &str, limit: Limit) -> Result<f64, String> {
    let v: f64 = field.parse().map_err(|_| format!("expected {limit}, got {field:?}"))?;
    if limit.contains(v) { Ok(v) } else { Err(format!("expected {limit}, got {field}")) }
}

/// The records of `text`: fields split at commas, a field in double quotes may hold commas,
/// line breaks and doubled quotes. Every record ends with a line break (`\n` or `\r\n`), as
/// hrc writes them: a last line without one is a file cut short, refused.
fn records(text: &str) -> Result<Vec<Record>, String> {
    let mut out = Vec::new();
    let mut chars = text.chars().peekable();
    let mut line = 1;
    while chars.peek().is_some() {
        let start = line;
        let mut fields = Vec::new();
        let mut field = String::new();
        loop {
            match chars.next() {
                None => return Err(format!("line {start}: the last record has no line break: the file is cut short")),
                Some('"') if field.is_empty() => {
                    quoted(&mut chars, &mut field, &mut line, start)?;
                    if !matches!(chars.peek(), Some(',' | '\n' | '\r') | None) {
                        return Err(format!("line {line}: text after the closing quote of a field"));
                    }
                }
                Some(',') => fields.push(std::mem::take(&mut field)),
                Some('\r') if chars.peek() == Some(&'\n') => {}
                Some('\n') => {
                    fields.push(std::mem::take(&mut field));
                    line += 1;
                    break;
                }
                Some(c) => field.push(c),
            }
        }
        out.push(Record { line: start, fields });
    }
    Ok(out)
}

/// The rest of a quoted field, after its opening quote, up to and without its closing quote.
fn quoted(
    chars: &mut std::iter::Peekable<std::str::Chars<'_>>,
    field: &mut String,
    line: &mut usize,
    start: usize,
) -> Result<(), String> {
    loop {
        match chars.next() {
            None => return Err(format!("line {start}: a quoted field is not closed: the file is cut short")),
            Some('"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            Some('"') => return Ok(()),
            Some(c) => {
                *line += usize::from(c == '\n');
                field.push(c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hrc_core::limits::TIME_S;

    const COLUMNS: [Column; 4] = [
        Column::required("t_s", Kind::Ascending(TIME_S)),
        Column::optional("task", Kind::Text),
        Column::optional("level", Kind::Integer(Limit::closed(1.0, 9.0, ""))),
        Column::required("stop", Kind::Bool),
    ];

    fn parse_err(text: &str) -> String {
        parse(text, &COLUMNS).unwrap_err()
    }

    #[test]
    fn reads_what_hrc_writes() {
        let df = parse("t_s,task,level,stop\n0,,,false\n0.5,\"a,\"\"b\"\"\nc\",3,true\r\n0.5,t2,1,false\n", &COLUMNS)
            .unwrap();
        assert_eq!(df.height(), 3);
        let t: Vec<Option<f64>> = df.column("t_s").unwrap().f64().unwrap().iter().collect();
        assert_eq!(t, [Some(0.0), Some(0.5), Some(0.5)]);
        let task: Vec<Option<&str>> = df.column("task").unwrap().str().unwrap().iter().collect();
        assert_eq!(task, [None, Some("a,\"b\"\nc"), Some("t2")], "an empty field is null, quotes undone");
        let level: Vec<Option<i64>> = df.column("level").unwrap().i64().unwrap().iter().collect();
        assert_eq!(level, [None, Some(3), Some(1)]);
        let stop: Vec<Option<bool>> = df.column("stop").unwrap().bool().unwrap().iter().collect();
        assert_eq!(stop, [Some(false), Some(true), Some(false)]);
        assert_eq!(parse("t_s,task,level,stop\n", &COLUMNS).unwrap().height(), 0, "no record");
    }

    #[test]
    fn errors_name_line_column_and_value() {
        let head = "t_s,task,level,stop\n";
        let cases = [
            ("0,a,1,false\nNaN,b,1,false\n", "line 3, column t_s: expected a value in [0, 86400] s, got NaN"),
            ("1e308,a,1,false\n", "line 2, column t_s: expected a value in [0, 86400] s, got 1e308"),
            ("-1,a,1,false\n", "line 2, column t_s: expected a value in [0, 86400] s, got -1"),
            ("x,a,1,false\n", "line 2, column t_s: expected a value in [0, 86400] s, got \"x\""),
            (",a,1,false\n", "line 2, column t_s: expected a value in [0, 86400] s, got an empty field"),
            ("2,a,1,false\n1,b,1,false\n", "line 3, column t_s: 1 is before the previous record's 2"),
            ("0,a,1.5,false\n", "line 2, column level: expected an integer in [1, 9], got \"1.5\""),
            ("0,a,10,false\n", "line 2, column level: expected an integer in [1, 9], got 10"),
            ("0,a,1,yes\n", "line 2, column stop: expected true or false, got \"yes\""),
            ("0,a,1\n", "line 2: expected 4 fields (t_s,task,level,stop), got 3"),
            ("0,a,1,false,x\n", "line 2: expected 4 fields (t_s,task,level,stop), got 5"),
            ("0,a,1,false\n1,b,1,fa", "line 3: the last record has no line break: the file is cut short"),
            ("0,a,1,false\n1,\"b\n", "line 3: a quoted field is not closed: the file is cut short"),
            ("0,\"a\"b,1,false\n", "line 2: text after the closing quote of a field"),
            ("0,\"a\nb\",1,false\n1,c,1,no\n", "line 4, column stop"),
        ];
        for (body, expected) in cases {
            let got = parse_err(&format!("{head}{body}"));
            assert!(got.starts_with(expected), "{body:?}: {got}");
        }
        assert_eq!(parse_err(""), "line 1: expected the header t_s,task,level,stop, got an empty file");
        assert_eq!(
            parse_err("time,task,level,stop\n0,a,1,false\n"),
            "line 1: expected the header t_s,task,level,stop, got time,task,level,stop"
        );
    }

    #[test]
    fn one_of_names_them() {
        let columns = [Column::required("plan", Kind::OneOf(&["nominal", "executed"]))];
        assert!(parse("plan\nnominal\nexecuted\n", &columns).is_ok());
        assert_eq!(
            parse("plan\nplanned\n", &columns).unwrap_err(),
            "line 2, column plan: expected one of nominal, executed, got \"planned\""
        );
    }
}
