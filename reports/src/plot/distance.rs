//! The separation to the human (m, the safety layer's closest pair) and the scaling alpha of
//! Alg. 3 (1: full speed, 0: held) over time, s from the session start.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::palette;
use super::series::{max_or, time_span_s, timeline};
use crate::Run;

pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (t0, t1) = time_span_s(run);
    let distance = timeline(run, "distance_m");
    let alpha = timeline(run, "alpha");
    let (top, bottom) = root.split_vertically(280);

    let mut chart = ChartBuilder::on(&top)
        .caption(format!("{}: distance to the human and scaling", run.label), ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(t0..t1, 0.0..max_or(&distance, 0.5) * 1.05)?;
    chart.configure_mesh().x_desc("t [s]").y_desc("distance [m]").draw()?;
    for s in &distance {
        chart.draw_series(LineSeries::new(s.iter().copied(), palette(0)))?;
    }

    let mut chart = ChartBuilder::on(&bottom)
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(t0..t1, 0.0..1.05)?;
    chart.configure_mesh().x_desc("t [s]").y_desc("alpha").draw()?;
    for s in &alpha {
        chart.draw_series(LineSeries::new(s.iter().copied(), palette(1)))?;
    }
    Ok(())
}
