//! The low-pass filter on `v_max` of Alg. 3, line 5.

/// A first-order low-pass filter, `y += k (x - y)` with `k = 1 - exp(-2 pi f_c T)`.
///
/// Alg. 3 keeps `min(v_max, filter(v_max))`: the filter smooths the rises of the bound (the
/// robot speeds up gently when the human steps back) but never delays a fall (the bound is
/// obeyed at once when the human approaches).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass {
    k: f64,
    state: Option<f64>,
}

impl LowPass {
    pub fn new(cutoff_hz: f64, period_s: f64) -> Self {
        Self { k: 1.0 - (-2.0 * std::f64::consts::PI * cutoff_hz * period_s).exp(), state: None }
    }

    /// Feeds one sample and returns `min(x, filtered)`. The first sample passes unchanged.
    pub fn apply_min(&mut self, x: f64) -> f64 {
        let y = match self.state {
            None => x,
            Some(y) => y + self.k * (x - y),
        };
        self.state = Some(y);
        x.min(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn falls_at_once_rises_smoothly() {
        let mut f = LowPass::new(5.0, 0.002);
        assert_eq!(f.apply_min(1.0), 1.0);
        assert_eq!(f.apply_min(0.2), 0.2, "a drop is obeyed at once");
        let after_rise = f.apply_min(1.0);
        assert!(after_rise > 0.2 && after_rise < 1.0, "{after_rise}");
        let mut prev = after_rise;
        for _ in 0..2000 {
            let v = f.apply_min(1.0);
            assert!(v >= prev);
            prev = v;
        }
        assert!((prev - 1.0).abs() < 1e-9);
    }
}
