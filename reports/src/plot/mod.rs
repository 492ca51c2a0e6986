//! The report's figures, each one of the paper's for the user's run, drawn by plotters into
//! PNG or SVG (`render`). The same inputs give the same bytes: the font is embedded (`font`)
//! and nothing reads the clock or the machine.

mod distance;
mod font;
mod gantt;
mod render;
mod runs;
mod series;
mod speed;
mod ssm_curve;

use hrc_core::safety::SsmParams;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

pub use render::{png, svg};
pub use series::timeline as thinned_timeline;

use crate::Run;

/// Every figure is this wide and its timelines are thinned to one min/max pair per pixel
/// column of it.
pub const WIDTH_PX: u32 = 900;

/// One figure of a report.
#[derive(Debug, Clone, Copy)]
pub enum Figure<'a> {
    /// Fig. 4: v_max against the separation for each run's SSM settings.
    VmaxCurve(&'a [(String, SsmParams)]),
    /// Fig. 13: the robot's speed towards the human against v_max, stop stretches shaded.
    Speed(&'a Run),
    /// Fig. 16: the Gantt chart, nominal against executed, reschedules marked.
    Gantt(&'a Run),
    /// The separation to the human and the scaling alpha (Alg. 3) over time.
    DistanceAlpha(&'a Run),
    /// With several runs: makespans and reschedule solve times side by side.
    Runs(&'a [Run]),
}

impl Figure<'_> {
    /// The file stem (`speed-levels`), unique in a report whose run labels are.
    pub fn name(&self) -> String {
        let slug = |r: &Run| r.label.replace(|c: char| !c.is_ascii_alphanumeric() && c != '-', "_");
        match self {
            Figure::VmaxCurve(_) => "vmax".into(),
            Figure::Speed(r) => format!("speed-{}", slug(r)),
            Figure::Gantt(r) => format!("gantt-{}", slug(r)),
            Figure::DistanceAlpha(r) => format!("distance-{}", slug(r)),
            Figure::Runs(_) => "runs".into(),
        }
    }

    /// What the HTML page says under the figure.
    pub fn caption(&self) -> String {
        match self {
            Figure::VmaxCurve(_) => "v_max against the separation for the runs' SSM settings (Fig. 4)".into(),
            Figure::Speed(r) => format!("{}: speed towards the human against v_max, stops shaded (Fig. 13)", r.label),
            Figure::Gantt(r) => format!("{}: nominal against executed, reschedules marked (Fig. 16)", r.label),
            Figure::DistanceAlpha(r) => format!("{}: distance to the human and scaling alpha", r.label),
            Figure::Runs(_) => "makespan and reschedule solve time per run".into(),
        }
    }

    pub fn height_px(&self) -> u32 {
        match self {
            Figure::VmaxCurve(_) => 400,
            Figure::Gantt(_) => 300,
            Figure::Runs(_) => 360,
            Figure::Speed(_) | Figure::DistanceAlpha(_) => 520,
        }
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        match self {
            Figure::VmaxCurve(settings) => ssm_curve::draw(root, settings),
            Figure::Speed(run) => speed::draw(root, run),
            Figure::Gantt(run) => gantt::draw(root, run),
            Figure::DistanceAlpha(run) => distance::draw(root, run),
            Figure::Runs(runs) => runs::draw(root, runs),
        }
    }
}

/// Colours of the n-th curve or run, the same in every figure.
fn palette(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
    ];
    COLOURS[i % COLOURS.len()]
}

/// The axes every panel of these figures has: linear in x and y.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A timeline panel: t [s] from the session start over `t_s`, against `y` labelled `y_desc`,
/// its mesh drawn; with a caption above when given.
fn time_panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: Option<String>,
    t_s: (f64, f64),
    y: std::ops::Range<f64>,
    y_desc: &str,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut builder = ChartBuilder::on(area);
    if let Some(caption) = caption {
        builder.caption(caption, ("sans-serif", 16));
    }
    let mut chart =
        builder.margin(8).x_label_area_size(30).y_label_area_size(55).build_cartesian_2d(t_s.0..t_s.1, y)?;
    chart.configure_mesh().x_desc("t [s]").y_desc(y_desc).draw()?;
    Ok(chart)
}

/// The legend box every figure with several series uses.
fn legend<'a, DB: DrawingBackend + 'a, X: Ranged, Y: Ranged>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK.mix(0.4)).draw()
}
