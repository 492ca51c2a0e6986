//! Arithmetic on configurations (joint vectors in the model's order), shared by the planner's
//! parts and its benchmarks.

/// `out = a + t (b - a)`.
pub(crate) fn lerp_into(out: &mut [f64], a: &[f64], b: &[f64], t: f64) {
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        *o = x + t * (y - x);
    }
}

/// `a + t (b - a)`.
pub(crate) fn lerp(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    let mut out = vec![0.0; a.len()];
    lerp_into(&mut out, a, b, t);
    out
}

/// Squared Euclidean distance, for comparisons.
pub(crate) fn distance_squared(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Euclidean distance.
pub(crate) fn distance(a: &[f64], b: &[f64]) -> f64 {
    distance_squared(a, b).sqrt()
}

/// The largest difference of any one joint.
pub(crate) fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}
