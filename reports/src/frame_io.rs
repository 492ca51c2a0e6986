//! Tables written as CSV (for people and spreadsheets) and Parquet (typed, for dataframes),
//! each atomically; and as JSON records for `--json`.

use std::io;
use std::path::Path;

use polars::prelude::*;

use crate::write_atomically;

/// CSV with a header; floats at full precision (they read back equal), nulls as empty fields.
pub fn write_csv(df: &DataFrame, path: &Path) -> io::Result<()> {
    let mut df = df.clone();
    write_atomically(path, |w| CsvWriter::new(w).include_header(true).finish(&mut df).map_err(io::Error::other))
}

/// Parquet, compressed with the default codec, in one thread so the bytes do not depend on
/// the machine.
pub fn write_parquet(df: &DataFrame, path: &Path) -> io::Result<()> {
    let mut df = df.clone();
    write_atomically(path, |w| {
        ParquetWriter::new(w).set_parallel(false).finish(&mut df).map(drop).map_err(io::Error::other)
    })
}

/// The rows as JSON objects keyed by column; nulls and non-finite floats become `null`.
pub fn json_records(df: &DataFrame) -> serde_json::Value {
    let value = |v: AnyValue<'_>| match v {
        AnyValue::Null => serde_json::Value::Null,
        AnyValue::Boolean(b) => b.into(),
        AnyValue::String(s) => s.into(),
        AnyValue::Int64(i) => i.into(),
        AnyValue::UInt64(i) => i.into(),
        AnyValue::UInt32(i) => i.into(),
        AnyValue::Float64(f) => {
            serde_json::Number::from_f64(f).map_or(serde_json::Value::Null, serde_json::Value::Number)
        }
        other => other.to_string().into(),
    };
    let rows = (0..df.height()).map(|i| {
        let obj = df.columns().iter().map(|c| (c.name().to_string(), c.get(i).map_or(serde_json::Value::Null, value)));
        serde_json::Value::Object(obj.collect())
    });
    serde_json::Value::Array(rows.collect())
}
