//! Fig. 16: the Gantt chart of a run, the nominal plan (the first one) above the execution,
//! one lane per actor, s from the session start; failed tasks in red, each reschedule a
//! dashed line at its time.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axis::{Fit, span};
use super::palette;
use super::series::{floats, texts};
use crate::Run;

const LANES: [(&str, &str); 4] =
    [("nominal", "robot"), ("nominal", "human"), ("executed", "robot"), ("executed", "human")];

pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let g = &run.gantt;
    let (plan, task, actor, outcome) = (texts(g, "plan"), texts(g, "task"), texts(g, "actor"), texts(g, "outcome"));
    let (start, end) = (floats(g, "start_s"), floats(g, "end_s"));
    let t1 = end.iter().flatten().copied().fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(root)
        .caption(format!("{}: nominal against executed (Fig. 16)", run.label), ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(120)
        .build_cartesian_2d(span(0.0, t1 * 1.02), 0.0..LANES.len() as f64)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(LANES.len() * 2 + 1)
        .y_label_formatter(&|y| {
            // Lane i is drawn between y = n - i - 1 and n - i: its label sits at the centre.
            let lane = LANES.len() as f64 - 0.5 - y;
            match LANES.get(lane.round() as usize) {
                Some((p, a)) if (lane - lane.round()).abs() < 1e-9 => format!("{p} {a}"),
                _ => String::new(),
            }
        })
        .x_desc("t [s]")
        .draw()?;
    let fit = Fit::of(&chart);
    for i in 0..g.height() {
        let (Some(p), Some(a), Some(t), Some(s), Some(e)) = (&plan[i], &actor[i], &task[i], start[i], end[i]) else {
            continue;
        };
        let Some(lane) = LANES.iter().position(|(lp, la)| *lp == p.as_str() && *la == a.as_str()) else { continue };
        let y = (LANES.len() - lane) as f64;
        let colour = match outcome[i].as_deref() {
            Some("failed") => RED,
            _ => palette(if a == "robot" { 0 } else { 1 }),
        };
        let corners = [fit.point((s, y - 0.85)), fit.point((e, y - 0.15))];
        chart.draw_series([
            Rectangle::new(corners, colour.mix(0.55).filled()),
            Rectangle::new(corners, BLACK.mix(0.6)),
        ])?;
        chart.draw_series([Text::new(t.clone(), fit.point((s + 0.01 * t1, y - 0.35)), ("sans-serif", 12))])?;
    }
    for r in &run.summary.reschedules {
        chart.draw_series(DashedLineSeries::new(
            [(r.at_s, 0.0), (r.at_s, LANES.len() as f64)].map(|p| fit.point(p)),
            6,
            4,
            BLACK.stroke_width(2),
        ))?;
    }
    Ok(())
}
