//! The columns of a run's frames as the plain vectors plotters draws, thinned where they are
//! timelines.

use super::axis::span;
use crate::Run;
use crate::thin::{min_max_per_column, segments};

/// A float column (null: missing); a column that is not there or not f64 reads as all missing,
/// which draws nothing: the frames' schemas are fixed when they are read (`run.rs`). NaN and
/// infinities, which `run.rs` refuses, read as missing too.
pub fn floats(df: &polars::prelude::DataFrame, name: &str) -> Vec<Option<f64>> {
    match df.column(name).and_then(|c| c.f64()) {
        Ok(ca) => ca.iter().map(|v| v.filter(|v| v.is_finite())).collect(),
        Err(_) => vec![None; df.height()],
    }
}

pub fn texts(df: &polars::prelude::DataFrame, name: &str) -> Vec<Option<String>> {
    match df.column(name).and_then(|c| c.str()) {
        Ok(ca) => ca.iter().map(|v| v.map(str::to_owned)).collect(),
        Err(_) => vec![None; df.height()],
    }
}

/// The timeline's time span, s (0 to 1 for an empty timeline, 1 s from its one time, so an
/// axis can still be drawn).
pub fn time_span_s(run: &Run) -> (f64, f64) {
    let t = floats(&run.timeline, "t_s");
    let (lo, hi) = t.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| (lo.min(t), hi.max(t)));
    // No time at all leaves lo = inf above hi = -inf.
    let span = if lo > hi {
        0.0..1.0
    } else if hi > lo {
        span(lo, hi)
    } else {
        span(lo, lo + 1.0)
    };
    (span.start, span.end)
}

/// A timeline column as line segments (cut at missing values, and at rows without a time),
/// each thinned to one min/max per pixel column of [`super::WIDTH_PX`].
pub fn timeline(run: &Run, name: &str) -> Vec<Vec<(f64, f64)>> {
    let t = floats(&run.timeline, "t_s");
    let values: Vec<Option<f64>> = t.iter().zip(floats(&run.timeline, name)).map(|(t, v)| t.and(v)).collect();
    let t: Vec<f64> = t.into_iter().map(|v| v.unwrap_or(0.0)).collect();
    let (t0, t1) = time_span_s(run);
    segments(&t, &values).iter().map(|s| min_max_per_column(s, t0, t1, super::WIDTH_PX as usize)).collect()
}

/// The largest value of a set of segments, or `floor` when it is larger or there is none.
pub fn max_or(segments: &[Vec<(f64, f64)>], floor: f64) -> f64 {
    segments.iter().flatten().map(|p| p.1).filter(|v| v.is_finite()).fold(floor, f64::max)
}

/// The smallest finite value, or `ceiling` when it is smaller or there is none.
pub fn min_or(segments: &[Vec<(f64, f64)>], ceiling: f64) -> f64 {
    segments.iter().flatten().map(|p| p.1).filter(|v| v.is_finite()).fold(ceiling, f64::min)
}

/// The stretches `[stop, resume)` of `events.jsonl` in which the robot was held, s; one still
/// open at the end closes at `end_s`.
pub fn stop_stretches(run: &Run, end_s: f64) -> Vec<(f64, f64)> {
    let t = floats(&run.events, "t_s");
    let kinds = texts(&run.events, "kind");
    let mut out = Vec::new();
    let mut since = None;
    for (t, kind) in t.into_iter().zip(kinds) {
        match (kind.as_deref(), t, since) {
            (Some("stop"), Some(t), None) => since = Some(t),
            (Some("resume"), Some(t), Some(s)) => {
                out.push((s, t));
                since = None;
            }
            _ => {}
        }
    }
    if let Some(s) = since {
        out.push((s, end_s));
    }
    out
}
