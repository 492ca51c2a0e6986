//! Fig. 13: the robot's speed towards the human, v_RH, against the bound v_max over time
//! (m/s, s from the session start), the stretches the robot was held shaded; below, the
//! margin v_max - v_RH with its zero line, where a violation dips below.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axis::Fit;
use super::series::{max_or, min_or, stop_stretches, time_span_s, timeline};
use super::{legend, palette, time_panel};
use crate::Run;

/// v_max is infinite with no human and large with one far away: the axis follows v_RH, which
/// is what the figure compares against it.
const SPEED_HEADROOM: f64 = 1.5;

pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (t0, t1) = time_span_s(run);
    let v_max = timeline(run, "v_max_mps");
    let v_rh = timeline(run, "v_rh_mps");
    let margin = timeline(run, "margin_mps");
    let (top, bottom) = root.split_vertically(330);

    let y1 = max_or(&v_rh, 0.1) * SPEED_HEADROOM;
    let caption = format!("{}: speed towards the human (Fig. 13)", run.label);
    let mut chart = time_panel(&top, Some(caption), (t0, t1), 0.0..y1, "speed [m/s]")?;
    let fit = Fit::of(&chart);
    let shade = RGBColor(214, 39, 40).mix(0.15);
    chart
        .draw_series(
            stop_stretches(run, t1)
                .into_iter()
                .map(|(a, b)| Rectangle::new([fit.point((a, 0.0)), fit.point((b, y1))], shade.filled())),
        )?
        .label("robot held")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], shade.filled()));
    for (name, segments, colour) in [("v_max", &v_max, palette(0)), ("v_RH", &v_rh, palette(1))] {
        for (k, s) in segments.iter().enumerate() {
            let series = chart.draw_series(LineSeries::new(s.iter().map(|&p| fit.point(p)), colour.stroke_width(1)))?;
            if k == 0 {
                series.label(name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
            }
        }
    }
    legend(&mut chart)?;

    let lo = min_or(&margin, 0.0);
    let hi = max_or(&margin, 0.1).min(y1).max(0.1);
    let mut chart = time_panel(&bottom, None, (t0, t1), (lo - 0.05 * (hi - lo))..hi, "margin [m/s]")?;
    let fit = Fit::of(&chart);
    chart.draw_series(LineSeries::new([(t0, 0.0), (t1, 0.0)].map(|p| fit.point(p)), RED.stroke_width(1)))?;
    for s in &margin {
        chart.draw_series(LineSeries::new(s.iter().map(|&p| fit.point(p)), palette(2)))?;
    }
    Ok(())
}
