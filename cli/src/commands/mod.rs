//! One module per verb: parse, call one function of `hrc-core`, print.

pub mod audit;
pub mod bench;
pub mod check;
pub mod info;
pub mod plan;
pub mod progress;
pub mod record;
pub mod replay;
pub mod report;
pub mod robot;
pub mod schedule;
pub mod ssm;
pub mod synth;

use std::io::Write;

use crate::exit::Outcome;

/// Prints a JSON value on stdout as one line.
pub fn print_json(value: &serde_json::Value) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    serde_json::to_writer(&mut out, value)?;
    writeln!(out)?;
    Ok(())
}

/// Parses a number that must be finite and >= 0, for clap.
pub fn non_negative(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        Ok(v) => Err(format!("expected a finite number >= 0, got {v}")),
        Err(_) => Err(format!("expected a number, got {s:?}")),
    }
}

/// Parses a number that must be finite and > 0, for clap.
pub fn positive(s: &str) -> Result<f64, String> {
    match non_negative(s)? {
        0.0 => Err("expected a number > 0, got 0".into()),
        v => Ok(v),
    }
}

/// Prints the problems met reading a log on stderr; `Gaps` (exit code 3) if there were any.
pub fn report_problems(problems: &[hrc_core::bag::Problem]) -> Outcome {
    for p in problems {
        eprintln!("hrc: warning: {p}");
    }
    if problems.is_empty() { Outcome::Complete } else { Outcome::Gaps }
}

/// Messages the problems say were lost (those whose count is known).
pub fn lost_messages(problems: &[hrc_core::bag::Problem]) -> u64 {
    problems.iter().map(|p| p.lost).sum()
}
