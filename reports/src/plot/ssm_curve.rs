//! Fig. 4: the speed bound v_max (m/s) against the separation between human and robot (m),
//! Eq. 15 as `hrc-core` computes it, one curve per run's SSM settings.

use hrc_core::safety::SsmParams;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::axis::{Fit, span};
use super::{legend, palette};

/// The paper's figure spans 0 to 3 m.
const SEPARATION_M: f64 = 3.0;
const SAMPLES: usize = 601;

pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    settings: &[(String, SsmParams)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let curve = |p: &SsmParams| -> Vec<(f64, f64)> {
        (0..SAMPLES)
            .map(|i| {
                let d = SEPARATION_M * i as f64 / (SAMPLES - 1) as f64;
                (d, p.v_max_mps(d))
            })
            .collect()
    };
    let curves: Vec<(&str, Vec<(f64, f64)>)> = settings.iter().map(|(name, p)| (name.as_str(), curve(p))).collect();
    let top = curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.1)).fold(0.5, f64::max) * 1.05;
    let mut chart = ChartBuilder::on(root)
        .caption("v_max against the separation (Fig. 4)", ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..SEPARATION_M, span(0.0, top))?;
    chart.configure_mesh().x_desc("separation [m]").y_desc("v_max [m/s]").draw()?;
    let fit = Fit::of(&chart);
    for (i, (name, points)) in curves.into_iter().enumerate() {
        let colour = palette(i);
        chart
            .draw_series(LineSeries::new(points.into_iter().map(|p| fit.point(p)), colour.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    legend(&mut chart)
}
