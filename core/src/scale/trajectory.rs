//! Time-parametrized joint trajectories `q_des(t)` and their path-velocity decomposition
//! (paper Eq. 2-3).

use thiserror::Error;

/// One knot of a trajectory: time, and position, velocity and acceleration of every joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Knot {
    pub t_s: f64,
    pub q: Vec<f64>,
    pub q_dot: Vec<f64>,
    pub q_ddot: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrajectoryError {
    #[error("a trajectory needs at least two knots, got {0}")]
    TooFewKnots(usize),
    #[error("knot {index}: expected {expected} values per vector, got {actual}")]
    Width { index: usize, expected: usize, actual: usize },
    #[error("knot {index}: time {t_s} s must be finite and after the previous knot's")]
    Time { index: usize, t_s: f64 },
    #[error("knot {index}: values must be finite")]
    NotFinite { index: usize },
}

/// A joint trajectory through knots, interpolated by quintic Hermite polynomials: position,
/// velocity and acceleration are continuous (C2) and match the knots exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTrajectory {
    times_s: Vec<f64>,
    dof: usize,
    /// Per segment and joint, the coefficients of `q(tau) = sum c_k tau^k`, `tau = t - t_i`.
    coefs: Vec<[f64; 6]>,
    /// Segment of the last lookup: sequential evaluation is O(1).
    cursor: std::cell::Cell<usize>,
}

impl JointTrajectory {
    pub fn new(knots: &[Knot]) -> Result<Self, TrajectoryError> {
        let first = knots.first().ok_or(TrajectoryError::TooFewKnots(0))?;
        // The trajectory of the first knot alone, continued through all of them.
        let mut trajectory =
            Self { times_s: vec![first.t_s], dof: first.q.len(), coefs: Vec::new(), cursor: std::cell::Cell::new(0) };
        trajectory.splice(0, knots)?;
        Ok(trajectory)
    }

    /// Continues the trajectory from its knot `first` through `knots`, whose first is that
    /// knot as it was given (the same time, and the values its pieces were built from), in
    /// place of the knots after it. The pieces before knot `first` are kept, and each piece
    /// depends only on its two knots, so the result is, bit for bit, [`new`](Self::new) on
    /// the whole knot list, at the cost of the new pieces only (Alg. 2 appends a replan or a
    /// brake to a trajectory of thousands of knots). On an error the trajectory is unchanged.
    pub fn splice(&mut self, first: usize, knots: &[Knot]) -> Result<(), TrajectoryError> {
        if knots.len() < 2 {
            return Err(TrajectoryError::TooFewKnots(knots.len()));
        }
        check(knots, first, self.dof)?;
        if self.times_s.get(first) != Some(&knots[0].t_s) {
            return Err(TrajectoryError::Time { index: first, t_s: knots[0].t_s });
        }
        self.times_s.truncate(first);
        self.times_s.extend(knots.iter().map(|k| k.t_s));
        self.coefs.truncate(first * self.dof);
        self.coefs.reserve((knots.len() - 1) * self.dof);
        push_pieces(&mut self.coefs, knots, self.dof);
        // A fresh trajectory's cursor: at a knot's time either piece holds `t`, and the
        // cursor picks which, so the state is that of `new` too.
        self.cursor.set(0);
        Ok(())
    }

    /// A rest-to-rest move from `from` to `to` in `duration_s`: a knot at each end at rest and
    /// one in the middle at the peak speed of a quintic minimum-jerk profile (15/8 of the mean
    /// speed), zero acceleration at all three.
    pub fn rest_to_rest(from: &[f64], to: &[f64], duration_s: f64) -> Result<Self, TrajectoryError> {
        let zero = vec![0.0; from.len()];
        let mid: Vec<f64> = from.iter().zip(to).map(|(a, b)| 0.5 * (a + b)).collect();
        let peak: Vec<f64> = from.iter().zip(to).map(|(a, b)| 1.875 * (b - a) / duration_s).collect();
        Self::new(&[
            Knot { t_s: 0.0, q: from.to_vec(), q_dot: zero.clone(), q_ddot: zero.clone() },
            Knot { t_s: duration_s / 2.0, q: mid, q_dot: peak, q_ddot: zero.clone() },
            Knot { t_s: duration_s, q: to.to_vec(), q_dot: zero.clone(), q_ddot: zero },
        ])
    }

    /// The same motion `k` times slower about its start, `q(t_0 + (t - t_0) / k)`: the
    /// trajectory through the knots at `t_0 + k (t_i - t_0)` with speeds divided by `k` and
    /// accelerations by `k^2`, by scaling each piece's coefficients (`c_m / k^m`).
    pub fn dilate(&mut self, k: f64) {
        let t0 = self.times_s[0];
        for t in &mut self.times_s {
            *t = t0 + (*t - t0) * k;
        }
        let mut scale = [1.0; 6];
        for m in 1..6 {
            scale[m] = scale[m - 1] / k;
        }
        for c in &mut self.coefs {
            for (x, f) in c.iter_mut().zip(scale) {
                *x *= f;
            }
        }
    }

    pub fn dof(&self) -> usize {
        self.dof
    }

    pub fn start_s(&self) -> f64 {
        self.times_s[0]
    }

    pub fn end_s(&self) -> f64 {
        self.times_s[self.times_s.len() - 1]
    }

    pub fn duration_s(&self) -> f64 {
        self.end_s() - self.start_s()
    }

    /// Number of segments, one between each two knots.
    pub fn segments(&self) -> usize {
        self.times_s.len() - 1
    }

    /// Whether the segment `seg` starts at rest: zero speed and acceleration in every joint,
    /// as knot `seg` was given.
    pub fn starts_at_rest(&self, seg: usize) -> bool {
        self.coefs[seg * self.dof..(seg + 1) * self.dof].iter().all(|c| c[1] == 0.0 && c[2] == 0.0)
    }

    /// The largest `|q_ddot_j|` over segment `seg`, exactly: `q_ddot` is a cubic there, whose
    /// extremes are at the segment's ends or where its derivative (a quadratic) vanishes.
    pub fn peak_abs_q_ddot(&self, seg: usize, j: usize) -> f64 {
        let (c, h) = self.piece(seg, j);
        jerk_roots(c, h)
            .fold(q_ddot_at(c, 0.0).abs().max(q_ddot_at(c, h).abs()), |peak, tau| peak.max(q_ddot_at(c, tau).abs()))
    }

    /// A bound on `|q_ddot_j|` over segment `seg` that needs no roots: the cubic's
    /// coefficients' magnitudes summed at the segment's duration `h`, `|2 c2| + |6 c3| h +
    /// |12 c4| h^2 + |20 c5| h^3`, raised by `1e-12` of itself so that it stays at or above
    /// [`peak_abs_q_ddot`](Self::peak_abs_q_ddot) through the rounding of both.
    pub fn q_ddot_bound(&self, seg: usize, j: usize) -> f64 {
        let (c, h) = self.piece(seg, j);
        let sum = (2.0 * c[2]).abs() + h * ((6.0 * c[3]).abs() + h * ((12.0 * c[4]).abs() + h * (20.0 * c[5]).abs()));
        sum * (1.0 + 1e-12)
    }

    /// The largest `|q_dot_j|` over segment `seg`, exactly: `q_dot` is a quartic there, whose
    /// extremes are at the segment's ends or where `q_ddot` (a cubic) vanishes. The cubic is
    /// monotone between the roots of its derivative, so each of its roots in the segment lies
    /// in one of those pieces where it changes sign, and is found there by Newton's method
    /// kept inside the bracket ([`cubic_root`]).
    pub fn peak_abs_q_dot(&self, seg: usize, j: usize) -> f64 {
        let (c, h) = self.piece(seg, j);
        let mut peak = q_dot_at(c, 0.0).abs().max(q_dot_at(c, h).abs());
        let mut lo = 0.0;
        for hi in jerk_roots(c, h).chain(std::iter::once(h)) {
            let (a_lo, a_hi) = (q_ddot_at(c, lo), q_ddot_at(c, hi));
            if a_lo == 0.0 {
                peak = peak.max(q_dot_at(c, lo).abs());
            } else if a_lo * a_hi < 0.0 {
                peak = peak.max(q_dot_at(c, cubic_root(c, [lo, hi], [a_lo, a_hi])).abs());
            }
            lo = hi;
        }
        peak
    }

    /// A bound on `|q_dot_j|` over segment `seg` that needs no root search, given `a_peak >=
    /// |q_ddot_j|` there: from the ends' speeds `v_0`, `v_1` and the duration `h`,
    /// `|q_dot(tau)| <= min(|v_0| + a_peak tau, |v_1| + a_peak (h - tau)) <= (|v_0| + |v_1| +
    /// a_peak h) / 2`.
    pub fn q_dot_bound(&self, seg: usize, j: usize, a_peak: f64) -> f64 {
        let (c, h) = self.piece(seg, j);
        0.5 * (c[1].abs() + q_dot_at(c, h).abs() + a_peak * h)
    }

    /// The coefficients of joint `j` on segment `seg`, and the segment's duration, s.
    fn piece(&self, seg: usize, j: usize) -> (&[f64; 6], f64) {
        (&self.coefs[seg * self.dof + j], self.times_s[seg + 1] - self.times_s[seg])
    }

    /// The segment that holds `t` (clamped to the span).
    pub fn segment(&self, t: f64) -> usize {
        let last = self.times_s.len() - 2;
        let c = self.cursor.get().min(last);
        let seg = if t >= self.times_s[c] && t <= self.times_s[c + 1] {
            c
        } else if c < last && t >= self.times_s[c + 1] && t <= self.times_s[c + 2] {
            c + 1
        } else {
            self.times_s.partition_point(|&x| x <= t).saturating_sub(1).min(last)
        };
        self.cursor.set(seg);
        seg
    }

    /// Position, velocity and acceleration at `t_s`, clamped to the trajectory's time span.
    /// Any output slice may be empty to skip it.
    pub fn eval(&self, t_s: f64, q: &mut [f64], q_dot: &mut [f64], q_ddot: &mut [f64]) {
        let t = t_s.clamp(self.start_s(), self.end_s());
        let seg = self.segment(t);
        let tau = t - self.times_s[seg];
        for j in 0..self.dof {
            let c = &self.coefs[seg * self.dof + j];
            if let Some(o) = q.get_mut(j) {
                *o = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))));
            }
            if let Some(o) = q_dot.get_mut(j) {
                *o = q_dot_at(c, tau);
            }
            if let Some(o) = q_ddot.get_mut(j) {
                *o = q_ddot_at(c, tau);
            }
        }
    }
}

/// Refuses knots of another width than `dof`, values that are not finite, and times that do
/// not increase; `offset` is the index of `knots[0]` in the caller's list.
fn check(knots: &[Knot], offset: usize, dof: usize) -> Result<(), TrajectoryError> {
    for (i, k) in knots.iter().enumerate() {
        let index = offset + i;
        for v in [&k.q, &k.q_dot, &k.q_ddot] {
            if v.len() != dof {
                return Err(TrajectoryError::Width { index, expected: dof, actual: v.len() });
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(TrajectoryError::NotFinite { index });
            }
        }
        if !k.t_s.is_finite() || (i > 0 && k.t_s <= knots[i - 1].t_s) {
            return Err(TrajectoryError::Time { index, t_s: k.t_s });
        }
    }
    Ok(())
}

/// The quintic pieces between consecutive `knots`, joint by joint, appended to `coefs`.
fn push_pieces(coefs: &mut Vec<[f64; 6]>, knots: &[Knot], dof: usize) {
    for w in knots.windows(2) {
        let h = w[1].t_s - w[0].t_s;
        for j in 0..dof {
            coefs.push(quintic(
                h,
                [w[0].q[j], w[0].q_dot[j], w[0].q_ddot[j]],
                [w[1].q[j], w[1].q_dot[j], w[1].q_ddot[j]],
            ));
        }
    }
}

/// Coefficients of the quintic through `(p, v, a)` at 0 and `h`.
fn quintic(h: f64, [p0, v0, a0]: [f64; 3], [p1, v1, a1]: [f64; 3]) -> [f64; 6] {
    let (h2, h3, h4, h5) = (h * h, h * h * h, h * h * h * h, h * h * h * h * h);
    let c3 = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h2) / (2.0 * h3);
    let c4 = (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h2) / (2.0 * h4);
    let c5 = (12.0 * (p1 - p0) - 6.0 * (v1 + v0) * h - (a0 - a1) * h2) / (2.0 * h5);
    [p0, v0, a0 / 2.0, c3, c4, c5]
}

/// Iterations of [`cubic_root`] at most: a bound only, as Newton's steps converge in a few
/// (and a midpoint step, taken when Newton's would leave the bracket, halves it).
const ROOT_STEPS: usize = 64;

/// The root of `q_ddot` (a cubic, monotone on `[lo, hi]`, of values `a_lo`, `a_hi` of
/// opposite signs at its ends): Newton's steps from the secant's root, each replaced by the
/// bracket's midpoint when it would leave the bracket, until a step is below `1e-12` of the
/// bracket. `q_dot` is flat at the root, so its value there is exact to rounding.
fn cubic_root(c: &[f64; 6], [mut lo, mut hi]: [f64; 2], [a_lo, a_hi]: [f64; 2]) -> f64 {
    let tol = 1e-12 * (hi - lo);
    let mut tau = lo + (hi - lo) * a_lo / (a_lo - a_hi);
    for _ in 0..ROOT_STEPS {
        let a = q_ddot_at(c, tau);
        if a == 0.0 {
            break;
        }
        if a * a_lo > 0.0 {
            lo = tau;
        } else {
            hi = tau;
        }
        let jerk = 6.0 * c[3] + tau * (24.0 * c[4] + tau * 60.0 * c[5]);
        let newton = tau - a / jerk;
        let next = if newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        let step = (next - tau).abs();
        tau = next;
        if step <= tol {
            break;
        }
    }
    tau
}

/// The first derivative at `tau` of the quintic `sum c_k tau^k`.
fn q_dot_at(c: &[f64; 6], tau: f64) -> f64 {
    c[1] + tau * (2.0 * c[2] + tau * (3.0 * c[3] + tau * (4.0 * c[4] + tau * 5.0 * c[5])))
}

/// The second derivative at `tau` of the quintic `sum c_k tau^k`.
fn q_ddot_at(c: &[f64; 6], tau: f64) -> f64 {
    2.0 * c[2] + tau * (6.0 * c[3] + tau * (12.0 * c[4] + tau * 20.0 * c[5]))
}

/// The times in `(0, h)` where the quintic's third derivative (the jerk, `6 c3 + 24 c4 tau +
/// 60 c5 tau^2`) vanishes, in increasing order.
fn jerk_roots(c: &[f64; 6], h: f64) -> impl Iterator<Item = f64> {
    let (qa, qb, qc) = (60.0 * c[5], 24.0 * c[4], 6.0 * c[3]);
    // The roots in the form that keeps its precision when `qa` is tiny (a nearly cubic
    // `q`): `r = -(qb + sign(qb) sqrt(disc)) / 2`, roots `r / qa` and `qc / r`.
    let disc = qb * qb - 4.0 * qa * qc;
    let mut roots = [f64::NAN; 2];
    if disc >= 0.0 {
        let r = -0.5 * (qb + qb.signum() * disc.sqrt());
        if qa != 0.0 {
            roots[0] = r / qa;
        }
        if r != 0.0 {
            roots[1] = qc / r;
        }
    }
    if roots[1] < roots[0] {
        roots.swap(0, 1);
    }
    roots.into_iter().filter(move |&tau| tau > 0.0 && tau < h)
}

/// The path-velocity decomposition of Eq. 2-3, `q_dot_des(t) = q'(s(t)) s_dot`.
///
/// The path parameter `s` is the trajectory's own nominal time (inferred: the paper calls it
/// a curvilinear abscissa; any monotone parameter of the path satisfies Eq. 2-3). With it the
/// nominal `s_dot` is 1, `q(s) = q_des(s)` and `q'(s) = q_dot_des(s)`, so `alpha = 1` replays
/// the planned trajectory exactly, and a rest-to-rest trajectory can start (an arc-length
/// parameter would have `s_dot = 0` at rest and never leave it).
#[derive(Debug, Clone, PartialEq)]
pub struct PathVelocity {
    trajectory: JointTrajectory,
}

impl PathVelocity {
    pub fn new(trajectory: JointTrajectory) -> Self {
        Self { trajectory }
    }

    pub fn trajectory(&self) -> &JointTrajectory {
        &self.trajectory
    }

    pub fn s_start(&self) -> f64 {
        self.trajectory.start_s()
    }

    pub fn s_end(&self) -> f64 {
        self.trajectory.end_s()
    }

    /// The nominal `s_dot(s)`: 1 with the time parameter.
    pub fn s_dot_nominal(&self, _s: f64) -> f64 {
        1.0
    }

    /// `q(s)` and `q'(s)` (either slice may be empty).
    pub fn eval(&self, s: f64, q: &mut [f64], dq_ds: &mut [f64]) {
        self.trajectory.eval(s, q, dq_ds, &mut []);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn knot(t_s: f64, q: f64, v: f64, a: f64) -> Knot {
        Knot { t_s, q: vec![q, -q], q_dot: vec![v, -v], q_ddot: vec![a, -a] }
    }

    #[test]
    fn interpolates_knots_exactly_and_continuously() {
        let t = JointTrajectory::new(&[knot(0.0, 0.0, 0.0, 0.0), knot(0.7, 1.0, 0.5, -1.0), knot(2.0, 0.2, 0.0, 0.0)])
            .unwrap();
        let (mut q, mut v, mut a) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        t.eval(0.7, &mut q, &mut v, &mut a);
        assert!((q[0] - 1.0).abs() < 1e-12 && (v[0] - 0.5).abs() < 1e-12 && (a[0] + 1.0).abs() < 1e-9);
        assert!((q[1] + 1.0).abs() < 1e-12);
        // Either side of the knot.
        let mut left = ([0.0; 2], [0.0; 2], [0.0; 2]);
        t.eval(0.7 - 1e-9, &mut left.0, &mut left.1, &mut left.2);
        let mut right = ([0.0; 2], [0.0; 2], [0.0; 2]);
        t.eval(0.7 + 1e-9, &mut right.0, &mut right.1, &mut right.2);
        assert!((left.2[0] - right.2[0]).abs() < 1e-6);
        t.eval(2.0, &mut q, &mut v, &mut a);
        assert!((q[0] - 0.2).abs() < 1e-12 && v[0].abs() < 1e-12);
        // Velocity is the derivative of position.
        let (mut qa, mut qb) = ([0.0; 2], [0.0; 2]);
        for s in [0.1, 0.5, 1.3, 1.9] {
            t.eval(s - 1e-6, &mut qa, &mut [], &mut []);
            t.eval(s + 1e-6, &mut qb, &mut [], &mut []);
            t.eval(s, &mut [], &mut v, &mut []);
            assert!(((qb[0] - qa[0]) / 2e-6 - v[0]).abs() < 1e-6);
        }
    }

    /// Seeded random segments (knots with random position, speed and acceleration, and some
    /// with a zero speed or acceleration at an end): the exact peaks of `|q_dot|` and
    /// `|q_ddot|` are never below the largest of 20 001 samples and exceed it by no more than
    /// the curvature between two samples allows; the cheap bounds are at or above the peaks.
    #[test]
    fn exact_peaks_bound_every_sample_and_are_reached() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let n = 20_000;
        for case in 0..3000 {
            let mut draw = |zero: bool| if zero { 0.0 } else { rng.random_range(-3.0..3.0) };
            let zeros = case % 4;
            let h = 10f64.powf(draw(false) / 3.0 - 1.0);
            let k0 =
                Knot { t_s: 0.0, q: vec![draw(false)], q_dot: vec![draw(zeros == 1)], q_ddot: vec![draw(zeros >= 2)] };
            let k1 =
                Knot { t_s: h, q: vec![draw(false)], q_dot: vec![draw(zeros == 3)], q_ddot: vec![draw(zeros == 1)] };
            let t = JointTrajectory::new(&[k0, k1]).unwrap();
            let (mut v, mut a) = ([0.0], [0.0]);
            let (mut v_max, mut a_max, mut j_max): (f64, f64, f64) = (0.0, 0.0, 0.0);
            let mut a_last: Option<f64> = None;
            for i in 0..=n {
                t.eval(h * f64::from(i) / f64::from(n), &mut [], &mut v, &mut a);
                v_max = v_max.max(v[0].abs());
                a_max = a_max.max(a[0].abs());
                if let Some(last) = a_last {
                    j_max = j_max.max((a[0] - last).abs() * f64::from(n) / h);
                }
                a_last = Some(a[0]);
            }
            let (v_peak, a_peak) = (t.peak_abs_q_dot(0, 0), t.peak_abs_q_ddot(0, 0));
            assert!(t.q_dot_bound(0, 0, a_peak) >= v_peak * (1.0 - 1e-12), "case {case}: the bound");
            assert!(t.q_ddot_bound(0, 0) >= a_peak, "case {case}: the acceleration's bound");
            let dt = h / f64::from(n);
            // Between samples dt apart, a smooth function peaks at most |f''| dt^2 / 8 above
            // them; |q_dot''| is |q_dddot| and |q_ddot'| bounds the change of a.
            let v_slack = j_max * dt * dt / 8.0 + 1e-12 * v_max.max(1.0);
            let a_slack = a_max * 1e-6 + j_max * dt;
            assert!(v_peak >= v_max * (1.0 - 1e-12) && v_peak <= v_max + v_slack, "case {case}: {v_peak} vs {v_max}");
            assert!(a_peak >= a_max * (1.0 - 1e-12) && a_peak <= a_max + a_slack, "case {case}: {a_peak} vs {a_max}");
        }
    }

    /// A dilated trajectory is the one through the dilated knots.
    #[test]
    fn dilating_is_building_from_slowed_knots() {
        let knots =
            [knot(0.5, 0.0, 0.0, 0.0), knot(1.2, 1.0, 0.5, -1.0), knot(2.5, 0.2, 0.3, 2.0), knot(2.6, 0.25, 0.0, 0.0)];
        let k = 1.37;
        let slowed: Vec<Knot> = knots
            .iter()
            .map(|n| Knot {
                t_s: 0.5 + (n.t_s - 0.5) * k,
                q: n.q.clone(),
                q_dot: n.q_dot.iter().map(|v| v / k).collect(),
                q_ddot: n.q_ddot.iter().map(|a| a / (k * k)).collect(),
            })
            .collect();
        let want = JointTrajectory::new(&slowed).unwrap();
        let mut got = JointTrajectory::new(&knots).unwrap();
        got.dilate(k);
        assert!((got.end_s() - want.end_s()).abs() < 1e-12);
        let (mut a, mut b) = (([0.0; 2], [0.0; 2], [0.0; 2]), ([0.0; 2], [0.0; 2], [0.0; 2]));
        for i in 0..=1000 {
            let t = 0.5 + (want.end_s() - 0.5) * f64::from(i) / 1000.0;
            got.eval(t, &mut a.0, &mut a.1, &mut a.2);
            want.eval(t, &mut b.0, &mut b.1, &mut b.2);
            for j in 0..2 {
                assert!((a.0[j] - b.0[j]).abs() < 1e-9 && (a.1[j] - b.1[j]).abs() < 1e-9, "{t}");
                assert!((a.2[j] - b.2[j]).abs() < 1e-7, "{t}: {} vs {}", a.2[j], b.2[j]);
            }
        }
    }

    /// Seeded random knot lists, continued from a random knot by random knots: the spliced
    /// trajectory equals, bit for bit, the one built from the whole list, whatever the old
    /// one's cursor; a splice that does not start at the trajectory's knot changes nothing.
    #[test]
    fn splicing_is_building_the_whole_list() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
        for case in 0..500 {
            // Knots after `t_s`, random steps apart.
            let knots = |t_s: f64, n: usize, rng: &mut rand_chacha::ChaCha8Rng| -> Vec<Knot> {
                let mut t_s = t_s;
                (0..n)
                    .map(|_| {
                        t_s += rng.random_range(1e-3..0.5);
                        let mut draw = || (0..3).map(|_| rng.random_range(-2.0..2.0)).collect::<Vec<f64>>();
                        Knot { t_s, q: draw(), q_dot: draw(), q_ddot: draw() }
                    })
                    .collect()
            };
            let old = knots(0.0, rng.random_range(2..40), &mut rng);
            let mut spliced = JointTrajectory::new(&old).unwrap();
            spliced.eval(rng.random_range(0.0..spliced.end_s()), &mut [], &mut [], &mut []);
            let first = rng.random_range(0..old.len());
            let mut tail = vec![old[first].clone()];
            tail.extend(knots(old[first].t_s, rng.random_range(1..40), &mut rng));
            let unchanged = spliced.clone();
            let mut moved = tail.clone();
            moved[0].t_s += 1e-3;
            assert!(spliced.splice(first, &moved).is_err(), "case {case}");
            assert_eq!(spliced, unchanged, "case {case}");
            spliced.splice(first, &tail).unwrap();
            let whole: Vec<Knot> = old[..first].iter().chain(&tail).cloned().collect();
            assert_eq!(spliced, JointTrajectory::new(&whole).unwrap(), "case {case}");
        }
    }

    #[test]
    fn bad_knots_are_refused() {
        assert_eq!(JointTrajectory::new(&[knot(0.0, 0.0, 0.0, 0.0)]), Err(TrajectoryError::TooFewKnots(1)));
        assert!(matches!(
            JointTrajectory::new(&[knot(0.0, 0.0, 0.0, 0.0), knot(0.0, 1.0, 0.0, 0.0)]),
            Err(TrajectoryError::Time { index: 1, .. })
        ));
        let mut k = knot(1.0, 1.0, 0.0, 0.0);
        k.q.push(3.0);
        assert!(matches!(
            JointTrajectory::new(&[knot(0.0, 0.0, 0.0, 0.0), k]),
            Err(TrajectoryError::Width { index: 1, .. })
        ));
    }
}
