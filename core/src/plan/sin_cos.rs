//! `sin` and `cos` of a joint angle by one polynomial, for the collision kinematics.
//!
//! The collision probe poses one configuration at a time and [`all_free`] eight at once, one
//! per vector lane, and both must decide bit for bit alike. The C library's `sincos` is a call
//! per lane that no loop vectorises (a sixth of the instructions of `all_free` went there);
//! this one is straight-line arithmetic with selects, so the same code runs scalar and in the
//! lane loops, giving the same bits in both. No crate gives that guarantee: a vector math
//! library picks its kernel by the target it is compiled for, and the lane loops are compiled
//! for two (the baseline and AVX2).
//!
//! Method (Cephes `sin.c`): the angle is reduced by the nearest multiple `k` of `pi/2`, with
//! `pi/2` split in three parts so that the reduction adds no error that matters for the
//! angles of joints (the tests go to `1e5` rad, far beyond joint limits); on `[-pi/4, pi/4]`
//! Cephes' minimax polynomials give `sin` and `cos` within about one unit in the last place,
//! and the quadrant `k mod 4` swaps and negates them.
//!
//! [`all_free`]: super::CollisionChecker::all_free

/// `pi/2` in three parts (Cephes' `DP1..DP3`, doubled): the first has few enough bits that
/// `k * PI_2_A` is exact for the `k` of joint angles.
const PI_2_A: f64 = 1.570796251296997;
const PI_2_B: f64 = 7.549789415861596e-08;
const PI_2_C: f64 = 5.390302858158119e-15;

/// `1.5 * 2^52`: adding and subtracting it rounds to the nearest integer, and the low bits of
/// the sum are that integer, with no rounding instruction (which the baseline x86-64 lacks).
const ROUND: f64 = 6_755_399_441_055_744.0;

/// Cephes' coefficients of `(sin r - r) / r^3` and `(cos r - 1 + r^2 / 2) / r^4` in `r^2`,
/// highest degree first.
const SIN: [f64; 6] = [
    1.5896230157654656e-10,
    -2.5050747762857807e-08,
    2.7557313621385722e-06,
    -0.0001984126982958954,
    0.008333333333322118,
    -0.1666666666666663,
];
const COS: [f64; 6] = [
    -1.1358536521387682e-11,
    2.087570084197473e-09,
    -2.755731417929674e-07,
    2.4801587288851704e-05,
    -0.0013888888888873056,
    0.041666666666666595,
];

/// `(sin x, cos x)`, within a few units in the last place of the C library's (the tests
/// bound it). Inlined everywhere, so that the lane loops vectorise it.
#[inline(always)]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    let shifted = x * std::f64::consts::FRAC_2_PI + ROUND;
    let k = shifted - ROUND;
    let quadrant = shifted.to_bits();
    let r = ((x - k * PI_2_A) - k * PI_2_B) - k * PI_2_C;
    let z = r * r;
    let horner = |c: &[f64; 6]| c.iter().fold(0.0, |acc, &c| acc * z + c);
    let s = r + r * z * horner(&SIN);
    let c = (1.0 - 0.5 * z) + z * z * horner(&COS);
    // Quadrant 0: (s, c); 1: (c, -s); 2: (-s, -c); 3: (-c, s).
    let (sin, cos) = if quadrant & 1 == 0 { (s, c) } else { (c, s) };
    let sin = if quadrant & 2 == 0 { sin } else { -sin };
    let cos = if quadrant.wrapping_add(1) & 2 == 0 { cos } else { -cos };
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;

    /// Against the C library over a million seeded angles in +-4 pi and a thousand up to 1e5
    /// rad, and at the quadrant boundaries: within 4e-16 absolute (two units in the last
    /// place of a value near 1), with `sin^2 + cos^2` within 1e-15 of 1.
    #[test]
    fn agrees_with_the_c_library() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let boundaries = (-16..=16).map(|k| f64::from(k) * std::f64::consts::FRAC_PI_4);
        let mut angles: Vec<f64> =
            (0..1_000_000).map(|_| rng.random_range(-4.0 * std::f64::consts::PI..4.0 * std::f64::consts::PI)).collect();
        angles.extend((0..1000).map(|_| rng.random_range(-1e5..1e5)));
        angles.extend(boundaries.chain([0.0, -0.0, 1e-300, -1e-300]));
        let mut worst = 0.0f64;
        for x in angles {
            let (s, c) = sin_cos(x);
            let (s_ref, c_ref) = x.sin_cos();
            worst = worst.max((s - s_ref).abs()).max((c - c_ref).abs());
            assert!((s * s + c * c - 1.0).abs() < 1e-15, "{x}");
        }
        assert!(worst < 4e-16, "worst {worst:e}");
    }
}
