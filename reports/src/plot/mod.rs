//! The report's figures, each one of the paper's for the user's run, drawn by plotters into
//! PNG or SVG (`render`). The same inputs give the same bytes: the font is embedded (`font`)
//! and nothing reads the clock or the machine. No figure panics on finite data, however
//! short, flat or large (`axis`).

mod axis;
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
use axis::span;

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
    let mut chart = builder
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(span(t_s.0, t_s.1), span(y.start, y.end))?;
    chart.configure_mesh().x_desc("t [s]").y_desc(y_desc).draw()?;
    Ok(chart)
}

/// The legend box every figure with several series uses.
fn legend<'a, DB: DrawingBackend + 'a, X: Ranged, Y: Ranged>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK.mix(0.4)).draw()
}

#[cfg(test)]
mod tests {
    use polars::prelude::{Column, DataFrame};

    use super::*;

    /// A run whose timeline has times `t_s` and every float column `values`, whose Gantt chart
    /// has one executed robot task from the first time to the last value, and whose summary's
    /// times are the last value too.
    fn run(label: &str, t_s: &[f64], values: &[f64]) -> Run {
        let last = values.last().copied().unwrap_or(0.0);
        let summary = serde_json::json!({
            "schema": "hrc.replay/1", "scheduler": "levels", "cell": "cell.toml",
            "session": {"bag": "b.mcap", "start_ns": 0, "duration_s": 0.0, "maps": 1, "replayed_s": 0.0},
            "makespan_s": null, "nominal_makespan_s": 0.0, "nominal_objective": 0.0,
            "unfinished": [], "tasks": [],
            "reschedules": [{"at_s": 0.0, "cause": [], "objective": 0.0, "makespan_s": 0.0}],
            "replans": {"count": 0, "solved": 0, "tmp_fails": 0, "retries": 0, "retries_solved": 0, "fails": 0},
            "safety": {"min_distance_m": null, "min_margin_mps": null,
                "violations": {"count": 0, "duration_s": 0.0, "worst_mps": 0.0, "outside_give_ups": 0},
                "stop_s": 0.0, "slowed_s": 0.0, "accel_relaxed_ticks": 0, "stale_maps": 0},
            "robot": {"busy_s": 0.0, "idle_s": 0.0}, "human": {"busy_s": 0.0, "idle_s": 0.0},
            "problems": [],
        });
        let mut summary: hrc_core::replay::summary::Summary = serde_json::from_value(summary).unwrap();
        (summary.makespan_s, summary.nominal_makespan_s, summary.reschedules[0].at_s) = (Some(last), last, last);
        let floats = |name: &str, v: &[f64]| Column::new(name.into(), v.to_vec());
        let timeline = ["v_max_mps", "v_rh_mps", "margin_mps", "distance_m", "alpha"].iter().map(|n| floats(n, values));
        let first = t_s.first().copied().unwrap_or(0.0);
        let text = |name: &str, v: &str| Column::new(name.into(), [v]);
        let events: Vec<f64> = t_s.iter().take(2).copied().collect();
        let kinds: Vec<&str> = ["stop", "resume"].into_iter().take(events.len()).collect();
        Run {
            label: label.into(),
            dir: label.into(),
            summary,
            reschedules_ms: values.to_vec(),
            timeline: DataFrame::new_infer_height(std::iter::once(floats("t_s", t_s)).chain(timeline).collect())
                .unwrap(),
            events: DataFrame::new_infer_height(vec![floats("t_s", &events), Column::new("kind".into(), kinds)])
                .unwrap(),
            gantt: DataFrame::new_infer_height(vec![
                text("plan", "executed"),
                text("task", "t1"),
                text("actor", "robot"),
                floats("start_s", &[first]),
                floats("end_s", &[last]),
                text("outcome", "failed"),
            ])
            .unwrap(),
            settings: None,
            inputs: Vec::new(),
        }
    }

    /// Every figure draws, as PNG and as SVG, whatever finite data it is given: none, one
    /// point, flat, out of order, tiny, huge; and NaN, which the reader refuses, as missing.
    #[test]
    fn figures_draw_any_data() {
        let cases: [(&str, &[f64], &[f64]); 8] = [
            ("empty", &[], &[]),
            ("one", &[5.0], &[1.0]),
            ("flat", &[2.0, 2.0, 2.0], &[3.0, 3.0, 3.0]),
            ("unordered", &[3.0, 1.0, 2.0], &[0.5, -0.5, 0.25]),
            ("tiny", &[1e-300, 2e-300], &[1e-300, -1e-300]),
            ("huge", &[0.0, f64::MAX], &[-f64::MAX, f64::MAX]),
            ("large-time", &[1e300, 1e300], &[0.0, 1e300]),
            ("nan", &[f64::NAN, 1.0, 2.0], &[1.0, f64::NAN, f64::INFINITY]),
        ];
        for (name, t_s, values) in cases {
            let runs = [run(name, t_s, values), run("other", t_s, values)];
            let last = values.last().copied().unwrap_or(0.0);
            let ssm = SsmParams { a_max_mps2: last.abs(), v_human_mps: last.abs(), ..SsmParams::default() };
            let settings = [(name.to_owned(), ssm)];
            let figures = [
                Figure::VmaxCurve(&settings),
                Figure::Speed(&runs[0]),
                Figure::DistanceAlpha(&runs[0]),
                Figure::Gantt(&runs[0]),
                Figure::Runs(&runs),
            ];
            for figure in &figures {
                let svg = svg(figure).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert!(svg.contains("</svg>"), "{name}: {}", figure.name());
                let png = png(figure).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert!(png.starts_with(b"\x89PNG"), "{name}: {}", figure.name());
            }
        }
    }
}
