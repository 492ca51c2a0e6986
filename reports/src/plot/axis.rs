//! Axis ranges plotters can lay out and points it can draw, whatever finite data a figure is
//! given (a run directory's values are checked when read, `run.rs`; a figure does not rely on
//! it).
//!
//! plotters asserts that an axis's ends are not NaN, steps its ticks by a power of ten of the
//! axis's width (an infinite width never ends the loop) and maps a point to an `i32` pixel
//! offset (one far outside the axis overflows it). So every range goes through [`span`], and
//! every point through [`Fit::point`].

use std::ops::Range;

use plotters::prelude::DrawingBackend;

use super::Chart;

/// The largest magnitude of an axis's end: twice it, the widest range, is finite.
const END_MAX: f64 = 1e300;

/// How far outside its axis, in widths of the axis, a point is drawn where it is; one farther
/// is drawn at that distance, on its side. A curve that leaves the panel (v_max above the
/// speed axis) leaves it as before, and no pixel offset comes near the range of an `i32`.
const FAR: f64 = 1000.0;

/// The range `lo..hi` as plotters can lay it out: finite ends (NaN taken as 0, or as `lo + 1`
/// for `hi`), and a width that is positive and not lost in the ends' rounding; an empty or
/// reversed range (one point, equal min and max) is widened upwards from `lo` by its
/// magnitude or 1, downwards at the top.
pub fn span(lo: f64, hi: f64) -> Range<f64> {
    let end = |v: f64, nan: f64| if v.is_nan() { nan } else { v.clamp(-END_MAX, END_MAX) };
    let lo = end(lo, 0.0);
    let hi = end(hi, lo + 1.0);
    if hi - lo >= 1e-9 * lo.abs().max(hi.abs()).max(1.0) {
        return lo..hi;
    }
    let width = lo.abs().max(1.0);
    if lo + width <= END_MAX { lo..lo + width } else { lo - width..lo }
}

/// The ranges of a chart, to bring the points drawn on it within [`FAR`] of them.
#[derive(Debug, Clone)]
pub struct Fit {
    x: Range<f64>,
    y: Range<f64>,
}

impl Fit {
    pub fn of<DB: DrawingBackend>(chart: &Chart<'_, DB>) -> Fit {
        Fit { x: chart.x_range(), y: chart.y_range() }
    }

    pub fn point(&self, (x, y): (f64, f64)) -> (f64, f64) {
        (near(&self.x, x), near(&self.y, y))
    }
}

/// `v` within [`FAR`] widths of `range` (NaN: its start).
fn near(range: &Range<f64>, v: f64) -> f64 {
    let far = FAR * (range.end - range.start);
    if v.is_nan() { range.start } else { v.clamp(range.start - far, range.end + far) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_are_finite_and_wide() {
        let cases = [
            (0.0, 1.0, 0.0..1.0),
            (2.0, 2.0, 2.0..4.0),
            (0.0, 0.0, 0.0..1.0),
            (3.0, -1.0, 3.0..6.0),
            (f64::NAN, f64::NAN, 0.0..1.0),
            (f64::NAN, 5.0, 0.0..5.0),
            (1.0, f64::NAN, 1.0..2.0),
            (f64::NEG_INFINITY, f64::INFINITY, -END_MAX..END_MAX),
            (f64::MAX, f64::MAX, 0.0..END_MAX),
            (1e300, 1e300 * (1.0 + 1e-15), 0.0..1e300),
        ];
        for (lo, hi, expected) in cases {
            let got = span(lo, hi);
            assert_eq!(got, expected, "span({lo}, {hi})");
            assert!((got.end - got.start).is_finite() && got.end > got.start);
        }
    }

    #[test]
    fn points_come_near() {
        let fit = Fit { x: 0.0..10.0, y: 0.0..1.0 };
        assert_eq!(fit.point((5.0, 0.5)), (5.0, 0.5));
        assert_eq!(fit.point((5.0, 999.0)), (5.0, 999.0), "a curve leaving the panel is kept");
        assert_eq!(fit.point((1e308, -1e308)), (10_010.0, -1000.0));
        assert_eq!(fit.point((f64::NAN, f64::INFINITY)), (0.0, 1001.0));
    }
}
