//! Tables as CSV (for people and spreadsheets) and Parquet (typed, for dataframes), made in
//! memory for the report to write; and as JSON records for `--json`.

use polars::prelude::*;

/// CSV with a header; floats at full precision (they read back equal), nulls as empty fields.
pub fn csv_bytes(df: &DataFrame) -> PolarsResult<Vec<u8>> {
    let mut out = Vec::new();
    CsvWriter::new(&mut out).include_header(true).finish(&mut df.clone())?;
    Ok(out)
}

/// Parquet, compressed with the default codec, in one thread so the bytes do not depend on
/// the machine.
pub fn parquet_bytes(df: &DataFrame) -> PolarsResult<Vec<u8>> {
    let mut out = Vec::new();
    ParquetWriter::new(&mut out).set_parallel(false).finish(&mut df.clone())?;
    Ok(out)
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
