//! The separation to the human (m, the safety layer's closest pair) and the scaling alpha of
//! Alg. 3 (1: full speed, 0: held) over time, s from the session start.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axis::Fit;
use super::series::{max_or, time_span_s, timeline};
use super::{palette, time_panel};
use crate::Run;

pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (t0, t1) = time_span_s(run);
    let distance = timeline(run, "distance_m");
    let alpha = timeline(run, "alpha");
    let (top, bottom) = root.split_vertically(280);

    let caption = format!("{}: distance to the human and scaling", run.label);
    let mut chart = time_panel(&top, Some(caption), (t0, t1), 0.0..max_or(&distance, 0.5) * 1.05, "distance [m]")?;
    let fit = Fit::of(&chart);
    for s in &distance {
        chart.draw_series(LineSeries::new(s.iter().map(|&p| fit.point(p)), palette(0)))?;
    }

    let mut chart = time_panel(&bottom, None, (t0, t1), 0.0..1.05, "alpha")?;
    let fit = Fit::of(&chart);
    for s in &alpha {
        chart.draw_series(LineSeries::new(s.iter().map(|&p| fit.point(p)), palette(1)))?;
    }
    Ok(())
}
