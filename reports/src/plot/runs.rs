//! With several runs: each run's makespan beside its nominal makespan (s), and the wall-clock
//! solve time of its reschedules (ms, mean with the largest marked).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axis::{Fit, span};
use super::{Chart, legend, palette};
use crate::Run;

pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[Run],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (left, right) = root.split_horizontally(super::WIDTH_PX / 2);

    let top_s = runs
        .iter()
        .flat_map(|r| [r.summary.makespan_s.unwrap_or(0.0), r.summary.nominal_makespan_s])
        .fold(1.0, f64::max)
        * 1.1;
    let mut chart = run_panel(&left, "makespan", runs, top_s, "s")?;
    let fit = Fit::of(&chart);
    let bars = |x: f64, w: f64, v: f64| Rectangle::new([(x, 0.0), fit.point((x + w, v))], palette(0).filled());
    chart
        .draw_series(
            runs.iter().enumerate().filter_map(|(i, r)| r.summary.makespan_s.map(|m| bars(i as f64 + 0.15, 0.35, m))),
        )?
        .label("executed")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], palette(0).filled()));
    let nominal = palette(1);
    chart
        .draw_series(runs.iter().enumerate().map(|(i, r)| {
            let top = fit.point((i as f64 + 0.85, r.summary.nominal_makespan_s));
            Rectangle::new([(i as f64 + 0.5, 0.0), top], nominal.filled())
        }))?
        .label("nominal")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], nominal.filled()));
    legend(&mut chart)?;

    let top_ms = runs.iter().flat_map(|r| r.reschedule_solves_ms()).copied().fold(0.01, f64::max) * 1.2;
    let mut chart = run_panel(&right, "reschedule solve time (wall clock)", runs, top_ms, "ms")?;
    let fit = Fit::of(&chart);
    for (i, r) in runs.iter().enumerate() {
        let Some(mean) = r.reschedule_solve_mean_ms() else { continue };
        let max = r.reschedule_solves_ms().iter().copied().fold(0.0, f64::max);
        let x = i as f64;
        chart.draw_series([
            Rectangle::new([(x + 0.25, 0.0), fit.point((x + 0.75, mean))], palette(i).filled()),
            Rectangle::new([fit.point((x + 0.2, max)), fit.point((x + 0.8, max))], BLACK.stroke_width(2)),
        ])?;
    }
    Ok(())
}

/// A panel of one slot per run (x in `[i, i + 1)`, labelled with the run's label at its
/// centre) against `0..top` labelled `y_desc`, its mesh drawn.
fn run_panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    runs: &[Run],
    top: f64,
    y_desc: &str,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let labels =
        |x: &f64| runs.get(x.floor() as usize).filter(|_| x.fract() == 0.5).map_or(String::new(), |r| r.label.clone());
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(span(0.0, runs.len() as f64), span(0.0, top))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(2 * runs.len() + 1)
        .x_label_formatter(&labels)
        .y_desc(y_desc)
        .draw()?;
    Ok(chart)
}
