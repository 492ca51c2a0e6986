//! The ranges every number a user gives must lie in (`docs/limits.md` lists them all).
//!
//! Each input file checks each of its numbers once, where it is read, against one of these
//! ranges, and names the file and key when it is outside. A range is finite at both ends: a
//! value that is NaN or infinite never passes, and the upper ends keep the memory and time a
//! run may take bounded (a grid or a ray count whose buffers would exceed [`MAX_CELLS`] or
//! [`MAX_RAYS`] is refused before anything is allocated). The upper ends are far beyond any
//! real cell; they exist so that a typo or a hostile file cannot overflow the arithmetic of
//! the safety layer (a `v_human_mps` of 1e308 squares to infinity) or exhaust the machine.

use std::fmt;

/// A closed or half-open interval of allowed values, with its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    pub min: f64,
    pub max: f64,
    /// `min` itself is refused (`(min, max]`), as for a deceleration or a rate.
    pub min_exclusive: bool,
    /// The unit as written after the numbers, e.g. `"s"`, `"m/s"`; empty for a count.
    pub unit: &'static str,
}

/// A value outside its [`Limit`]: what was given and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("expected {limit}, got {}", Number(*.value))]
pub struct OutOfRange {
    pub value: f64,
    pub limit: Limit,
}

/// A number as a user wrote it: a whole number below 1e16 without a fraction (`1000000000`,
/// `0`), anything else in Rust's shortest round-trip form (`1e308`, `0.05`, `NaN`, `inf`), where
/// `{}` alone would write 1e308 with all its 309 digits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Number(pub f64);

impl fmt::Display for Number {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if v.fract() == 0.0 && v.abs() < 1e16 { write!(f, "{v}") } else { write!(f, "{v:?}") }
    }
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.min_exclusive { '(' } else { '[' };
        let unit = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
        write!(f, "a value in {open}{}, {}]{unit}", self.min, self.max)
    }
}

impl Limit {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64, unit: &'static str) -> Limit {
        Limit { min, max, min_exclusive: false, unit }
    }

    /// `(min, max]`.
    pub const fn above(min: f64, max: f64, unit: &'static str) -> Limit {
        Limit { min, max, min_exclusive: true, unit }
    }

    pub fn contains(&self, value: f64) -> bool {
        let low = if self.min_exclusive { value > self.min } else { value >= self.min };
        low && value <= self.max
    }

    /// `value` when it lies in the range (never NaN or infinite, since both ends are finite).
    pub fn check(&self, value: f64) -> Result<f64, OutOfRange> {
        if self.contains(value) { Ok(value) } else { Err(OutOfRange { value, limit: *self }) }
    }

    /// A count or size, checked as a number (exact up to 2^53, far above every count limit).
    pub fn check_count(&self, value: u64) -> Result<u64, OutOfRange> {
        self.check(value as f64).map(|_| value)
    }

    /// Every element of `values`, in order; the first outside is the error.
    pub fn check_all(&self, values: &[f64]) -> Result<(), OutOfRange> {
        values.iter().try_for_each(|&v| self.check(v).map(|_| ()))
    }
}

/// One day: the longest time of a session, a task, a dwell or an event, s. A replay's clock is
/// integer nanoseconds in an `i64`, so any time below ~292 years would fit; a day keeps every
/// loop over time bounded to what a machine finishes.
pub const TIME_S: Limit = Limit::closed(0.0, 86_400.0, "s");

/// A computation latency the replay charges (map, replan, reschedule), s.
pub const LATENCY_S: Limit = Limit::closed(0.0, 60.0, "s");

/// The watchdog's largest map age (`safety.max_map_age_s`), s: above zero, and short enough
/// that a watchdog this lax is still one.
pub const MAP_AGE_S: Limit = Limit::above(0.0, 10.0, "s");

/// The human's directed speed towards the robot, m/s (running is about 5 m/s).
pub const HUMAN_SPEED_MPS: Limit = Limit::closed(0.0, 10.0, "m/s");

/// A braking deceleration, m/s^2: above zero (Eq. 12 divides by it).
pub const DECELERATION_MPS2: Limit = Limit::above(0.0, 100.0, "m/s^2");

/// The reaction time `T_r`, s.
pub const REACTION_S: Limit = Limit::closed(0.0, 10.0, "s");

/// A safety distance (`C`, `Z_d`, `Z_r`, `d_adm`), m.
pub const SAFETY_DISTANCE_M: Limit = Limit::closed(0.0, 10.0, "m");

/// A coordinate of a position in the cell or base frame, m.
pub const POSITION_M: Limit = Limit::closed(-1000.0, 1000.0, "m");

/// An angle (roll, pitch, yaw, a joint position), rad: a few turns either way.
pub const ANGLE_RAD: Limit = Limit::closed(-100.0, 100.0, "rad");

/// A length that must be positive: a voxel, a range, a body size, m.
pub const LENGTH_M: Limit = Limit::above(0.0, 1000.0, "m");

/// A rate of sensors or of recording, Hz: above zero, at most the 500 Hz control loop.
pub const RATE_HZ: Limit = Limit::above(0.0, 500.0, "Hz");

/// The largest voxel grid: cells of one map (a byte each, with a few copies per map).
pub const MAX_CELLS: u64 = 1 << 26;

/// The largest ray count of one simulated camera (a 4K sensor has 8.3 million pixels).
pub const MAX_RAYS: u64 = 1 << 24;

/// A grid's number of cells, checked against [`MAX_CELLS`] before anything is allocated.
pub const CELLS: Limit = Limit::closed(1.0, MAX_CELLS as f64, "cells");

/// A camera's number of rays, checked against [`MAX_RAYS`] before anything is allocated.
pub const RAYS: Limit = Limit::closed(1.0, MAX_RAYS as f64, "rays");

/// A cost or a job-quality load: any finite size a MILP can still solve with.
pub const COST: Limit = Limit::closed(-1e6, 1e6, "");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_nan_infinities_and_their_outside() {
        for limit in [TIME_S, LATENCY_S, MAP_AGE_S, HUMAN_SPEED_MPS, DECELERATION_MPS2, POSITION_M, CELLS] {
            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308] {
                assert!(limit.check(v).is_err(), "{limit} let {v} through");
            }
            assert_eq!(limit.check(limit.max), Ok(limit.max));
            assert_eq!(limit.check(limit.min).is_ok(), !limit.min_exclusive);
        }
        assert_eq!(DECELERATION_MPS2.check(0.0).unwrap_err().to_string(), "expected a value in (0, 100] m/s^2, got 0");
        assert_eq!(TIME_S.check(f64::NAN).unwrap_err().to_string(), "expected a value in [0, 86400] s, got NaN");
        assert!(TIME_S.check(1e308).unwrap_err().to_string().ends_with("got 1e308"));
        let shown: Vec<String> = [1e10, 0.0, -1.0, 0.05, 1e16, f64::NEG_INFINITY].map(|v| Number(v).to_string()).into();
        assert_eq!(shown, ["10000000000", "0", "-1", "0.05", "1e16", "-inf"]);
        assert_eq!(RAYS.check_count(MAX_RAYS + 1).unwrap_err().value, (MAX_RAYS + 1) as f64);
        assert!(TIME_S.check_all(&[1.0, 1e12]).is_err() && TIME_S.check_all(&[1.0, 2.0]).is_ok());
    }
}
