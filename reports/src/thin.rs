//! Thinning a long timeline for a plot: per pixel column, the samples with the smallest and
//! the largest value, in time order. A line through them covers the same pixels as the whole
//! series, so no spike (a violation lasts a few 2 ms ticks in a 5 min run) disappears. Tables
//! are never thinned.

/// A series' points `(t_s, value)`, cut where the value is missing (no human seen): a line is
/// drawn through each segment and not across the gaps.
pub fn segments(t_s: &[f64], values: &[Option<f64>]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    for (&t, v) in t_s.iter().zip(values) {
        match (v, open) {
            (Some(v), true) => out.last_mut().expect("an open segment").push((t, *v)),
            (Some(v), false) => {
                out.push(vec![(t, *v)]);
                open = true;
            }
            (None, _) => open = false,
        }
    }
    out
}

/// Keeps, of the points (in time order) that fall into each of `columns` equal slices of
/// `[t0_s, t1_s]`, the first, the last, the minimum and the maximum, in time order.
///
/// The first and last keep the line's joins between columns where they are; the minimum and
/// maximum keep its extent. At most four points per column whatever the series' length.
pub fn min_max_per_column(points: &[(f64, f64)], t0_s: f64, t1_s: f64, columns: usize) -> Vec<(f64, f64)> {
    // No shortcut for a series shorter than 4 * columns: a segment of a gappy series may
    // crowd thousands of points into the few columns it spans.
    if columns == 0 || t1_s <= t0_s {
        return points.to_vec();
    }
    let column = |t: f64| (((t - t0_s) / (t1_s - t0_s) * columns as f64) as usize).min(columns - 1);
    let mut out = Vec::with_capacity(4 * columns);
    let mut start = 0;
    while start < points.len() {
        let c = column(points[start].0);
        let mut end = start + 1;
        while end < points.len() && column(points[end].0) == c {
            end += 1;
        }
        let slice = &points[start..end];
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in slice.iter().enumerate() {
            if p.1 < slice[lo].1 {
                lo = i;
            }
            if p.1 > slice[hi].1 {
                hi = i;
            }
        }
        let mut keep = [0, lo, hi, slice.len() - 1];
        keep.sort_unstable();
        let mut last = None;
        for i in keep {
            if last != Some(i) {
                out.push(slice[i]);
                last = Some(i);
            }
        }
        start = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn min(points: &[(f64, f64)]) -> f64 {
        points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min)
    }

    fn max(points: &[(f64, f64)]) -> f64 {
        points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max)
    }

    /// A 5 min margin at 500 Hz with one violation of three ticks: thinned to 800 columns it
    /// keeps the violation's depth, the series' maximum and both ends.
    #[test]
    fn keeps_the_minimum_margin() {
        let n = 150_000;
        let mut points: Vec<(f64, f64)> =
            (0..n).map(|i| (i as f64 * 0.002, 0.5 + 0.3 * (i as f64 * 1e-3).sin())).collect();
        for (k, v) in [(91_231, -0.01), (91_232, -0.456), (91_233, -0.02)] {
            points[k].1 = v;
        }
        let thin = min_max_per_column(&points, 0.0, 300.0, 800);
        assert!(thin.len() <= 4 * 800, "{} points", thin.len());
        assert_eq!(min(&thin), -0.456);
        assert_eq!(max(&thin), max(&points));
        assert_eq!((thin[0], *thin.last().unwrap()), (points[0], points[n - 1]));
        assert!(thin.windows(2).all(|w| w[0].0 < w[1].0), "in time order");
    }

    /// A segment that spans 10 of 800 columns keeps at most 4 points in each of them, however
    /// short it is against the whole figure.
    #[test]
    fn short_segment_thinned_to_its_columns() {
        let points: Vec<(f64, f64)> = (0..1000).map(|i| (i as f64 * 0.003, (i % 7) as f64)).collect();
        let thin = min_max_per_column(&points, 0.0, 240.0, 800);
        assert!(thin.len() <= 4 * 10, "{} points", thin.len());
        assert_eq!(min(&thin), 0.0);
        assert_eq!(max(&thin), 6.0);
    }

    #[test]
    fn short_series_untouched() {
        let points = vec![(0.0, 1.0), (1.0, -1.0), (2.0, 3.0)];
        assert_eq!(min_max_per_column(&points, 0.0, 2.0, 10), points);
    }

    #[test]
    fn gaps_cut_segments() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let v = [Some(1.0), Some(2.0), None, Some(3.0), None];
        assert_eq!(segments(&t, &v), vec![vec![(0.0, 1.0), (1.0, 2.0)], vec![(3.0, 3.0)]]);
    }
}
