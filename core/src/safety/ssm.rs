//! Speed and separation monitoring after ISO/TS 15066 (paper Sec. V-A2, Eq. 5-15).

use serde::{Deserialize, Serialize};

use super::SafetyError;
use crate::limits::{DECELERATION_MPS2, HUMAN_SPEED_MPS, REACTION_S, SAFETY_DISTANCE_M};

/// Where the terms of Eq. 15 as written, `sqrt(R)` and `a_max T_r + v_h`, exceed this (m/s),
/// their difference is computed in the form without the subtraction: each carries a rounding
/// error of an ulp, which the subtraction keeps while the bound itself shrinks towards 0
/// (with `v_h = 1e154` the difference of two equal-looking terms is an ulp, 1e138 m/s). Below
/// it that error is under 1e-9 m/s, and the formula as written keeps the bits it always had.
const DIRECT_FORM_MPS: f64 = 1e6;

/// The parameters of the protective separation distance.
///
/// Speeds are the components along the human-robot line: `v_human_mps` is the human's speed
/// towards the robot, the robot speed in [`SsmParams::protective_separation_distance_m`] is the
/// robot's speed towards the human (`v_RH`). The defaults are those of the paper's Fig. 4.
///
/// A cell reads them as keys of its `[safety]` section, which refuses unknown keys itself
/// (`replay::cell::SafetySection::check_keys`): serde cannot refuse them here and flatten.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SsmParams {
    /// `v_h`, the human's directed speed towards the robot, m/s (ISO 13855 walking: 1.6).
    pub v_human_mps: f64,
    /// `a_max`, the robot's braking deceleration as an absolute value, m/s^2.
    pub a_max_mps2: f64,
    /// `T_r`, the robot system's reaction time, s.
    pub t_reaction_s: f64,
    /// `C`, the intrusion distance of the sensing system, m (0.85 for body detection).
    pub c_m: f64,
    /// `Z_d`, the human position uncertainty, m.
    pub z_d_m: f64,
    /// `Z_r`, the robot position uncertainty, m.
    pub z_r_m: f64,
}

impl Default for SsmParams {
    /// Fig. 4: `v_h = 2 m/s`, `a_max = 7.5 m/s^2`, `T_r = 0.002 s`, `C + Z_d + Z_r = 1.3 m`.
    fn default() -> Self {
        Self { v_human_mps: 2.0, a_max_mps2: 7.5, t_reaction_s: 0.002, c_m: 1.3, z_d_m: 0.0, z_r_m: 0.0 }
    }
}

impl SsmParams {
    /// Checks every parameter against its range ([`crate::limits`]): finite, non-negative, a
    /// braking deceleration above zero (a robot that cannot brake has no safe speed, and
    /// Eq. 12 divides by it), and small enough that the squares of Eq. 15 stay exact to far
    /// below a mm/s.
    pub fn validate(&self) -> Result<(), SafetyError> {
        let fields = [
            ("v_human_mps", self.v_human_mps, HUMAN_SPEED_MPS),
            ("a_max_mps2", self.a_max_mps2, DECELERATION_MPS2),
            ("t_reaction_s", self.t_reaction_s, REACTION_S),
            ("c_m", self.c_m, SAFETY_DISTANCE_M),
            ("z_d_m", self.z_d_m, SAFETY_DISTANCE_M),
            ("z_r_m", self.z_r_m, SAFETY_DISTANCE_M),
        ];
        for (field, value, limit) in fields {
            limit.check(value).map_err(|range| SafetyError::OutOfRange { field, range })?;
        }
        Ok(())
    }

    /// `C + Z_d + Z_r`, m: the separation below which the robot must stand still.
    pub fn intrusion_m(&self) -> f64 {
        self.c_m + self.z_d_m + self.z_r_m
    }

    /// Eq. 5 with Eq. 12-14: the protective separation distance `S_p`, m, for a robot moving
    /// towards the human at `v_robot_mps` (>= 0) and braking at `a_max` with `T_s = v_r / a_max`:
    ///
    /// `S_p = v_h (v_r / a_max + T_r) + v_r T_r + v_r^2 / (2 a_max) + C + Z_d + Z_r`.
    pub fn protective_separation_distance_m(&self, v_robot_mps: f64) -> f64 {
        let (v_h, a, t_r, v_r) = (self.v_human_mps, self.a_max_mps2, self.t_reaction_s, v_robot_mps);
        v_h * (v_r / a + t_r) + v_r * t_r + v_r * v_r / (2.0 * a) + self.intrusion_m()
    }

    /// Eq. 15: the largest robot speed towards the human, m/s, whose protective separation
    /// distance does not exceed the measured separation `separation_m`:
    ///
    /// `v_max = sqrt(v_h^2 + (a_max T_r)^2 - 2 a_max K) - a_max T_r - v_h`,
    /// `K = C + Z_d + Z_r - S_p`, with `S_p` the measured separation.
    ///
    /// Clamped at 0: where the root is imaginary or below `a_max T_r + v_h` the robot must
    /// stand still, which covers every separation up to `S_p(0) = v_h T_r + C + Z_d + Z_r`,
    /// the intrusion distance included. An infinite separation (no human) gives an infinite
    /// bound; anything else gives a finite one: NaN, and an overflow of the arithmetic (a
    /// separation or a parameter near the largest float), give 0 (fail safe).
    pub fn v_max_mps(&self, separation_m: f64) -> f64 {
        if separation_m == f64::INFINITY {
            return f64::INFINITY;
        }
        let (v_h, a, t_r) = (self.v_human_mps, self.a_max_mps2, self.t_reaction_s);
        let k = self.intrusion_m() - separation_m;
        let radicand = v_h * v_h + (a * t_r) * (a * t_r) - 2.0 * a * k;
        let (root, offset) = (radicand.sqrt(), a * t_r + v_h);
        let v = if root.max(offset) <= DIRECT_FORM_MPS {
            root - a * t_r - v_h
        } else {
            // `R - (a T_r + v_h)^2 = 2 a (S - S_p(0))`: the same root without the cancellation.
            2.0 * a * (separation_m - self.protective_separation_distance_m(0.0)) / (root + offset)
        };
        // `v > 0` is false for NaN (negative radicand, NaN input, inf - inf, inf / inf), and an
        // overflow that leaves an infinity is no bound either: those stop too.
        if v > 0.0 && v.is_finite() { v } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn fig4_values_by_hand() {
        let p = SsmParams::default();
        // d = 2.0: K = -0.7, radicand = 4 + 0.000225 + 10.5 = 14.500225,
        // sqrt = 3.807916..., v = 3.807916 - 0.015 - 2 = 1.792916...
        let expected = 14.500225f64.sqrt() - 0.015 - 2.0;
        assert!((p.v_max_mps(2.0) - expected).abs() < 1e-15);
        assert!((p.v_max_mps(2.0) - 1.792_916_3).abs() < 1e-6);
        // d = 1.5: K = -0.2, radicand = 4 + 0.000225 + 3 = 7.000225.
        assert!((p.v_max_mps(1.5) - (7.000225f64.sqrt() - 2.015)).abs() < 1e-15);
        // d = 3.0: K = -1.7, radicand = 4.000225 + 25.5.
        assert!((p.v_max_mps(3.0) - (29.500225f64.sqrt() - 2.015)).abs() < 1e-15);
    }

    #[test]
    fn iso_walking_with_body_detection_by_hand() {
        let p = SsmParams { v_human_mps: 1.6, a_max_mps2: 5.0, t_reaction_s: 0.1, c_m: 0.85, z_d_m: 0.1, z_r_m: 0.05 };
        // d = 2: K = 1.0 - 2 = -1.0, radicand = 2.56 + 0.25 + 10 = 12.81, v = sqrt - 0.5 - 1.6.
        assert!((p.v_max_mps(2.0) - (12.81f64.sqrt() - 2.1)).abs() < 1e-14);
        let v = p.v_max_mps(2.0);
        assert!((p.protective_separation_distance_m(v) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn zero_up_to_the_intrusion_distance_and_positive_after() {
        let p = SsmParams::default();
        for d in [0.0, 0.5, 1.0, 1.299_999, 1.3] {
            assert_eq!(p.v_max_mps(d), 0.0, "d = {d}");
        }
        // Standing still still needs S_p(0) = v_h T_r + C = 1.304 m.
        assert_eq!(p.v_max_mps(1.303_9), 0.0);
        assert!(p.v_max_mps(1.304_1) > 0.0);
        assert_eq!(p.v_max_mps(f64::NAN), 0.0);
        assert_eq!(p.v_max_mps(f64::INFINITY), f64::INFINITY);
        assert_eq!(p.protective_separation_distance_m(0.0), 2.0 * 0.002 + 1.3);
    }

    #[test]
    fn bad_parameters_are_named() {
        let mut p = SsmParams { t_reaction_s: -1.0, ..SsmParams::default() };
        assert!(matches!(p.validate(), Err(SafetyError::OutOfRange { field: "t_reaction_s", .. })));
        p = SsmParams { c_m: f64::NAN, ..SsmParams::default() };
        assert!(matches!(p.validate(), Err(SafetyError::OutOfRange { field: "c_m", .. })));
        p = SsmParams { a_max_mps2: 0.0, ..SsmParams::default() };
        assert!(matches!(p.validate(), Err(SafetyError::OutOfRange { field: "a_max_mps2", .. })));
        p = SsmParams { v_human_mps: 1e308, ..SsmParams::default() };
        let expected = "v_human_mps: expected a value in [0, 10] m/s, got 1e308";
        assert_eq!(p.validate().unwrap_err().to_string(), expected);
        assert!(SsmParams::default().validate().is_ok());
    }

    /// Each parameter and the separation NaN, or so large that a square or a product
    /// overflows: the bound is 0 (a stop), never NaN or infinite. `validate` refuses such
    /// parameters; Eq. 15 fails safe without it.
    #[test]
    fn nan_and_overflow_in_any_input_stop() {
        let setters: [fn(&mut SsmParams, f64); 6] = [
            |p, v| p.v_human_mps = v,
            |p, v| p.a_max_mps2 = v,
            |p, v| p.t_reaction_s = v,
            |p, v| p.c_m = v,
            |p, v| p.z_d_m = v,
            |p, v| p.z_r_m = v,
        ];
        for (k, set) in setters.iter().enumerate() {
            for v in [f64::NAN, 1e308, f64::MAX] {
                let mut p = SsmParams::default();
                set(&mut p, v);
                for d in [0.0, 1.0, 2.0, 10.0] {
                    assert_eq!(p.v_max_mps(d), 0.0, "parameter {k} = {v}, d = {d}");
                }
            }
        }
        let p = SsmParams::default();
        for d in [f64::NAN, f64::NEG_INFINITY, -1e308, 1e308, f64::MAX] {
            assert_eq!(p.v_max_mps(d), 0.0, "d = {d}");
        }
        // A finite separation far beyond overflow of nothing: a finite bound.
        assert!(p.v_max_mps(1e300).is_finite() && p.v_max_mps(1e300) > 1e150);
    }

    /// Where the terms of Eq. 15 are huge the subtraction would keep their rounding error (an
    /// ulp of 1e154 is 1e138 m/s): the bound is still the one whose separation distance is
    /// the measured one, and tiny where it must be.
    #[test]
    fn huge_terms_give_the_exact_bound() {
        let tiny = SsmParams { v_human_mps: 1e154, t_reaction_s: 0.0, ..SsmParams::default() };
        // 2 a (d - C) / (sqrt(v_h^2 + ...) + v_h) = 15 * 0.7 / 2e154.
        let v = tiny.v_max_mps(2.0);
        assert!((v / 5.25e-154 - 1.0).abs() < 1e-12, "{v}");
        let fast = SsmParams { v_human_mps: 1e7, t_reaction_s: 0.0, ..SsmParams::default() };
        for d in [1e7, 3e7, 1e9] {
            let v = fast.v_max_mps(d);
            assert!(((fast.protective_separation_distance_m(v) - d) / d).abs() < 1e-12, "d = {d}: {v}");
        }
    }

    fn params() -> impl Strategy<Value = SsmParams> {
        (0.0..3.0f64, 0.1..20.0f64, 0.0..0.5f64, 0.0..2.0f64, 0.0..0.3f64, 0.0..0.3f64).prop_map(
            |(v_human_mps, a_max_mps2, t_reaction_s, c_m, z_d_m, z_r_m)| SsmParams {
                v_human_mps,
                a_max_mps2,
                t_reaction_s,
                c_m,
                z_d_m,
                z_r_m,
            },
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

        /// Eq. 15 inverts Eq. 5: the bound's own separation distance is the measured one.
        #[test]
        fn v_max_inverts_the_separation_distance(p in params(), d in 0.0..20.0f64) {
            let v = p.v_max_mps(d);
            if v > 0.0 {
                let back = p.protective_separation_distance_m(v);
                prop_assert!((back - d).abs() <= 1e-9 * d.max(1.0), "S_p(v_max({d})) = {back}");
            } else {
                // Standing still is the only safe speed: even v_r = 0 needs at least d.
                prop_assert!(p.protective_separation_distance_m(0.0) >= d - 1e-9);
            }
        }

        #[test]
        fn v_max_is_monotone_in_distance(p in params(), d in 0.0..20.0f64, step in 0.0..5.0f64) {
            prop_assert!(p.v_max_mps(d + step) >= p.v_max_mps(d));
        }

        #[test]
        fn zero_inside_intrusion(p in params(), f in 0.0..=1.0f64) {
            prop_assert_eq!(p.v_max_mps(f * p.intrusion_m()), 0.0);
        }
    }
}
