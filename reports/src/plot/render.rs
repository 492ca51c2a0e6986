//! A figure into SVG text or PNG bytes.

use plotters::prelude::*;

use super::{Figure, WIDTH_PX, font};
use crate::ReportError;

fn failed(figure: &Figure<'_>, e: impl std::fmt::Display) -> ReportError {
    ReportError::Plot { figure: figure_kind(figure), message: e.to_string() }
}

fn figure_kind(figure: &Figure<'_>) -> &'static str {
    match figure {
        Figure::VmaxCurve(_) => "the v_max curve",
        Figure::Speed(_) => "the speed plot",
        Figure::Gantt(_) => "the Gantt chart",
        Figure::DistanceAlpha(_) => "the distance plot",
        Figure::Runs(_) => "the runs' bars",
    }
}

/// The figure as an SVG document; its text is laid out with the embedded font's metrics and
/// shown by the viewer in `sans-serif`.
pub fn svg(figure: &Figure<'_>) -> Result<String, ReportError> {
    font::ensure_registered();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (WIDTH_PX, figure.height_px())).into_drawing_area();
        figure.draw(&root).map_err(|e| failed(figure, e))?;
        root.present().map_err(|e| failed(figure, e))?;
    }
    Ok(out)
}

/// The figure as an 8-bit RGB PNG.
pub fn png(figure: &Figure<'_>) -> Result<Vec<u8>, ReportError> {
    font::ensure_registered();
    let (w, h) = (WIDTH_PX, figure.height_px());
    let mut pixels = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
        figure.draw(&root).map_err(|e| failed(figure, e))?;
        root.present().map_err(|e| failed(figure, e))?;
    }
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| failed(figure, e))?;
    writer.write_image_data(&pixels).map_err(|e| failed(figure, e))?;
    writer.finish().map_err(|e| failed(figure, e))?;
    Ok(out)
}
