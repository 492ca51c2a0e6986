//! Time-optimal path parametrization by reachability analysis (TOPP-RA: Pham & Pham, "A new
//! approach to time-optimal path parameterization based on reachability analysis", IEEE T-RO
//! 2018, Alg. 1), under joint velocity and acceleration limits.
//!
//! Along a path `q(s)` (arc length `s`, rad) the joint velocity is `q'(s) s_dot` and the
//! acceleration `q'(s) u + q''(s) x` with `x = s_dot^2` and `u = s_ddot`, so both limits are
//! linear in `(u, x)` at each point: `x <= (v_j / |q'_j|)^2` and
//! `-a_j <= q'_j u + q''_j x <= a_j`. On a grid `s_0 < ... < s_N`, with `u` constant on each
//! interval, `x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i` (constant `s_ddot` over a stage). The
//! backward pass computes the controllable sets `K_i = [0, h_i]` (`K_N = {0}`: the motion
//! ends at rest): the largest `x_i` from which some admissible `u_i` reaches `K_{i+1}`. The
//! set of feasible `x` at a stage is an interval containing 0 (`u = 0` is admissible at rest
//! and `0` is in every `K_{i+1}`), since it is the projection of a convex polygon. Each
//! constraint bounds `u` by a line in `x`, from below or from above, so some `u` exists iff
//! every lower line is at most every upper line: the upper end is the smallest crossing of a
//! lower line rising above an upper one ([`x_upper`]). The forward pass starts at rest and
//! takes the largest admissible `u_i` that stays in `K_{i+1}`: the greedy choice,
//! time-optimal on the grid (T-RO 2018, Thm. 3).
//!
//! The limits are imposed at the grid points; a grid point where the path's curvature jumps
//! (where a line meets an arc) carries the rows of both sides, and a corner without an arc
//! has `x = 0`.

use super::blend::BlendedPath;

/// The speed profile along the path: `s(t)` piecewise quadratic, `s_ddot` constant on each
/// grid interval.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// Grid, rad of arc length.
    s: Vec<f64>,
    /// `s_dot` at the grid points, rad/s.
    s_dot: Vec<f64>,
    /// `s_ddot` on each interval, rad/s^2.
    u: Vec<f64>,
    /// Time at the grid points, s.
    t: Vec<f64>,
    /// `integral of s dt` from the start to each grid point, rad s.
    s_integral: Vec<f64>,
}

impl Profile {
    pub fn duration_s(&self) -> f64 {
        self.t[self.t.len() - 1]
    }

    /// `(s, s_dot)` of the profile averaged over the window `[t_s - w_s / 2, t_s + w_s / 2]`
    /// (at rest at `s = 0` before the start and at the end after it). The average's
    /// acceleration is the window's mean `s_ddot`: continuous where the profile's steps
    /// between stages, so that an interpolation through samples of it (C2 pieces) does not
    /// overshoot them. It starts at rest at `t_s = -w_s / 2` and ends at rest at
    /// `t_s = duration + w_s / 2`.
    pub fn smoothed(&self, t_s: f64, w_s: f64) -> (f64, f64) {
        let (a, b) = (self.s_and_integral(t_s - 0.5 * w_s), self.s_and_integral(t_s + 0.5 * w_s));
        let s = (b.integral - a.integral) / w_s;
        let s_dot = (b.s - a.s) / w_s;
        (s.clamp(0.0, self.s[self.s.len() - 1]), s_dot.max(0.0))
    }

    /// `s(t_s)` and `integral of s(t) dt` from 0 to `t_s`, with `s` at rest at 0 before the
    /// profile and at its end after it.
    fn s_and_integral(&self, t_s: f64) -> Travel {
        let end = self.duration_s();
        let last = self.s.len() - 1;
        if t_s <= 0.0 {
            Travel { s: self.s[0], integral: 0.0 }
        } else if t_s >= end {
            Travel { s: self.s[last], integral: self.s_integral[last] + self.s[last] * (t_s - end) }
        } else {
            let i = self.stage(t_s);
            let tau = t_s - self.t[i];
            Travel {
                s: self.stage_s(i, tau),
                integral: self.s_integral[i] + stage_integral(self.s[i], self.s_dot[i], self.u[i], tau),
            }
        }
    }

    /// The stage that holds `t_s`, a time within the profile's span.
    fn stage(&self, t_s: f64) -> usize {
        self.t.partition_point(|&t| t <= t_s).saturating_sub(1).min(self.u.len() - 1)
    }

    /// `s` at `tau` into stage `i`.
    fn stage_s(&self, i: usize, tau: f64) -> f64 {
        (self.s[i] + self.s_dot[i] * tau + 0.5 * self.u[i] * tau * tau).clamp(self.s[i], self.s[i + 1])
    }

    /// `(s, s_dot, s_ddot)` at time `t_s`, clamped to the profile's span.
    pub fn at(&self, t_s: f64) -> (f64, f64, f64) {
        let t_s = t_s.clamp(0.0, self.duration_s());
        let i = self.stage(t_s);
        let tau = t_s - self.t[i];
        let u = self.u[i];
        (self.stage_s(i, tau), (self.s_dot[i] + u * tau).max(0.0), u)
    }
}

/// Where a profile is at a time: `s`, rad, and `integral of s dt` from the start, rad s.
struct Travel {
    s: f64,
    integral: f64,
}

/// `integral of s dt` over `tau` of a stage that starts at `s` with `s_dot` and keeps `s_ddot = u`.
fn stage_integral(s: f64, s_dot: f64, u: f64, tau: f64) -> f64 {
    s * tau + 0.5 * s_dot * tau * tau + u * tau * tau * tau / 6.0
}

/// One acceleration limit at a grid point, `|cu u + cx x| <= bound`, as the two bounds it
/// puts on `u`, lines in `x` of one slope: `lower + slope x <= u <= upper + slope x`.
#[derive(Debug, Clone, Copy)]
struct Row {
    lower: f64,
    upper: f64,
    slope: f64,
}

impl Row {
    fn new(cu: f64, cx: f64, bound: f64) -> Self {
        let (a, b) = (-bound / cu, bound / cu);
        Row { lower: a.min(b), upper: a.max(b), slope: -cx / cu }
    }
}

/// The time-optimal profile along `path` on a grid of spacing at most `ds` (rad, and at least
/// two intervals per piece), with per-joint `velocity` (rad/s) and `acceleration` (rad/s^2)
/// limits; `None` for an empty path or a profile that cannot move (a stage of zero speed at
/// both ends).
pub fn parametrize(path: &BlendedPath, velocity: &[f64], acceleration: &[f64], ds: f64) -> Option<Profile> {
    let dof = velocity.len();
    if path.pieces.is_empty() {
        return None;
    }
    let (mut d1, mut d2) = (vec![0.0; dof], vec![0.0; dof]);
    // The grid: each piece's own uniform subdivision; junctions are shared points, where the
    // limits of both pieces apply. Per grid point: the largest `x` and the acceleration rows
    // (`rows[starts[i]..starts[i + 1]]`).
    let intervals = |len: f64| ((len / ds).ceil() as usize).max(2);
    // Sized up front: grown push by push, the rows were copied over and over.
    let points = 1 + path.pieces.iter().map(|p| intervals(p.length())).sum::<usize>();
    let mut s = Vec::with_capacity(points);
    let mut xmax = Vec::with_capacity(points);
    let mut starts = Vec::with_capacity(points + 1);
    let mut rows = Vec::with_capacity((points + path.pieces.len()) * dof);
    s.push(0.0);
    xmax.push(f64::INFINITY);
    starts.push(0);
    let mut limits_at = |k: usize, local: f64, xmax: &mut f64, rows: &mut Vec<Row>| {
        path.pieces[k].eval(local, &mut [], &mut d1, &mut d2);
        for j in 0..dof {
            if d1[j].abs() > 1e-12 {
                *xmax = xmax.min((velocity[j] / d1[j]).powi(2));
                rows.push(Row::new(d1[j], d2[j], acceleration[j]));
            } else if d2[j].abs() > 1e-12 {
                *xmax = xmax.min(acceleration[j] / d2[j].abs());
            }
        }
    };
    limits_at(0, 0.0, &mut xmax[0], &mut rows);
    starts.push(rows.len());
    let mut offset = 0.0;
    for (k, piece) in path.pieces.iter().enumerate() {
        let len = piece.length();
        let n = intervals(len);
        for i in 1..=n {
            let local = len * i as f64 / n as f64;
            s.push(offset + local);
            let mut here = f64::INFINITY;
            limits_at(k, local, &mut here, &mut rows);
            if i == n && k + 1 < path.pieces.len() {
                limits_at(k + 1, 0.0, &mut here, &mut rows);
            }
            // A corner left sharp (two lines meeting without an arc) is passed at rest.
            xmax.push(if i == n && path.sharp_after(k) { 0.0 } else { here });
            starts.push(rows.len());
        }
        offset += len;
    }
    let n = s.len() - 1;
    let rows_at = |i: usize| &rows[starts[i]..starts[i + 1]];
    xmax[0] = 0.0;
    xmax[n] = 0.0;
    // Backward: the controllable sets' upper ends.
    let mut h = vec![0.0; n + 1];
    for i in (0..n).rev() {
        let step = s[i + 1] - s[i];
        h[i] = x_upper(rows_at(i), step, h[i + 1], xmax[i]);
    }
    // Forward: greedy, from rest.
    let mut x = vec![0.0; n + 1];
    let mut u = vec![0.0; n];
    for i in 0..n {
        let step = s[i + 1] - s[i];
        let (lo, hi) = u_range(rows_at(i), x[i], step, h[i + 1]);
        u[i] = hi.max(lo.min(0.0));
        x[i + 1] = (x[i] + 2.0 * step * u[i]).clamp(0.0, h[i + 1]);
        // The stage's s_ddot from its two ends, so that s(t) meets every grid point exactly
        // (a zero-length stage, between a piece of zero length's grid points, takes none).
        u[i] = if step > 0.0 { (x[i + 1] - x[i]) / (2.0 * step) } else { 0.0 };
    }
    let s_dot: Vec<f64> = x.iter().map(|v| v.sqrt()).collect();
    let mut t = vec![0.0; n + 1];
    for i in 0..n {
        let v = s_dot[i] + s_dot[i + 1];
        if v <= 0.0 {
            return None;
        }
        t[i + 1] = t[i] + 2.0 * (s[i + 1] - s[i]) / v;
    }
    let mut s_integral = vec![0.0; s.len()];
    for i in 0..u.len() {
        s_integral[i + 1] = s_integral[i] + stage_integral(s[i], s_dot[i], u[i], t[i + 1] - t[i]);
    }
    Some(Profile { s, s_dot, u, t, s_integral })
}

/// The largest `x` in `[0, xmax]` at which some `u` of a stage of length `step`, whose next
/// controllable set is `[0, next]`, meets the acceleration `rows` and `0 <= x + 2 step u <=
/// next`: where the first lower bound on `u` rises above an upper one. `x = 0` is feasible
/// (`u = 0`), so the feasible set is `[0, x_upper]`.
fn x_upper(rows: &[Row], step: f64, next: f64, xmax: f64) -> f64 {
    // A stage of zero length (inside a piece of zero length) leaves `u` free: only `x <= next`.
    if step <= 0.0 {
        return xmax.min(next);
    }
    // `0 <= x + 2 step u <= next` bounds `u` by two lines of one slope too, like a row.
    let reach = -1.0 / (2.0 * step);
    let reach = Row { lower: 0.0, upper: -next * reach, slope: reach };
    let mut x = xmax;
    for lo in rows.iter().chain([&reach]) {
        for hi in rows.iter().chain([&reach]) {
            let rise = lo.slope - hi.slope;
            if rise > 0.0 {
                x = x.min((hi.upper - lo.lower) / rise);
            }
        }
    }
    x.max(0.0)
}

/// The admissible `u` at `x` of a stage of length `step` whose next controllable set is
/// `[0, next]`: the acceleration rows, and `0 <= x + 2 step u <= next`.
fn u_range(rows: &[Row], x: f64, step: f64, next: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (-x / (2.0 * step), (next - x) / (2.0 * step));
    for r in rows {
        lo = lo.max(r.lower + r.slope * x);
        hi = hi.min(r.upper + r.slope * x);
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::blend::Piece;

    /// One straight line of length L at speed limit v and acceleration limit a: the
    /// time-optimal profile is the trapezoid (or triangle) `L / v + v / a` (`2 sqrt(L / a)`).
    #[test]
    fn a_line_gives_the_bang_bang_trapezoid_and_triangle() {
        for (len, v, a, want) in [(2.0, 0.5, 1.0, 2.0 / 0.5 + 0.5), (0.1, 0.5, 1.0, 2.0 * (0.1f64).sqrt())] {
            let path = BlendedPath { pieces: vec![Piece::Line { a: vec![0.0, 0.0], d: vec![0.6, 0.8], length: len }] };
            // Joint 2 moves 0.8 per unit s, so it binds: its limits per unit s are v / 0.8, a / 0.8.
            let p = parametrize(&path, &[1.0, v * 0.8], &[10.0, a * 0.8], 1e-4).unwrap();
            assert!((p.duration_s() - want).abs() < 1e-3 * want, "{len}: {} vs {want}", p.duration_s());
            let (s_end, v_end, _) = p.at(p.duration_s());
            assert!((s_end - len).abs() < 1e-12 && v_end.abs() < 1e-12);
        }
    }

    /// Two lines at a right angle without an arc: the motion stops at the corner, so it takes
    /// the two lines' trapezoids one after the other.
    #[test]
    fn a_sharp_corner_is_passed_at_rest() {
        let line = |a: Vec<f64>, d: Vec<f64>| Piece::Line { a, d, length: 2.0 };
        let path =
            BlendedPath { pieces: vec![line(vec![0.0, 0.0], vec![1.0, 0.0]), line(vec![2.0, 0.0], vec![0.0, 1.0])] };
        assert!(path.sharp_after(0));
        let p = parametrize(&path, &[0.5, 0.5], &[1.0, 1.0], 1e-4).unwrap();
        let want = 2.0 * (2.0 / 0.5 + 0.5);
        assert!((p.duration_s() - want).abs() < 1e-3 * want, "{} vs {want}", p.duration_s());
    }

    /// Seeded random stages (rows of random signs and sizes, random next sets): `x_upper` is
    /// feasible, and just above it no `u` is admissible unless it is the stage's `xmax`.
    #[test]
    fn the_upper_end_is_the_largest_feasible_x() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let feasible = |rows: &[Row], x: f64, step: f64, next: f64| {
            let (lo, hi) = u_range(rows, x, step, next);
            lo <= hi
        };
        let mut binding = 0;
        for case in 0..20_000 {
            let rows: Vec<Row> = (0..rng.random_range(0..12))
                .map(|_| {
                    let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                    Row::new(
                        sign * rng.random_range(0.05..1.0),
                        rng.random_range(-5.0..5.0),
                        rng.random_range(0.5..10.0),
                    )
                })
                .collect();
            let (step, next, xmax) =
                (rng.random_range(1e-4..1e-2), rng.random_range(0.0..4.0), rng.random_range(0.0..8.0));
            let x = x_upper(&rows, step, next, xmax);
            assert!((0.0..=xmax).contains(&x), "case {case}: {x}");
            assert!(feasible(&rows, x * (1.0 - 1e-9), step, next), "case {case}: {x} is not feasible");
            if x < xmax {
                binding += 1;
                assert!(!feasible(&rows, x * (1.0 + 1e-9) + 1e-300, step, next), "case {case}: {x} is not the end");
            }
        }
        assert!(binding > 5000, "{binding} stages bound below xmax");
    }

    /// The averaged profile starts and ends at rest half a window beyond the profile, never
    /// goes back, keeps its speed within the profile's, and ramps the bang-bang switches: its
    /// acceleration changes by at most `2 a dt / w` between samples `dt` apart, where the
    /// profile's jumps by `2 a`.
    #[test]
    fn the_averaged_profile_ramps_the_switches_and_rests_at_both_ends() {
        let (len, v, a, w) = (2.0, 0.5, 1.0, 0.004);
        let path = BlendedPath { pieces: vec![Piece::Line { a: vec![0.0], d: vec![1.0], length: len }] };
        let p = parametrize(&path, &[v], &[a], 1e-3).unwrap();
        assert_eq!(p.smoothed(-0.5 * w, w), (0.0, 0.0));
        let (s_end, v_end) = p.smoothed(p.duration_s() + 0.5 * w, w);
        assert!((s_end - len).abs() < 1e-12 && v_end.abs() < 1e-12, "{s_end} {v_end}");
        let dt = 1e-4;
        let n = ((p.duration_s() + w) / dt) as usize;
        let samples: Vec<(f64, f64)> = (0..=n).map(|k| p.smoothed(-0.5 * w + k as f64 * dt, w)).collect();
        let mut last_accel = 0.0;
        for pair in samples.windows(2) {
            let ((s0, v0), (s1, v1)) = (pair[0], pair[1]);
            assert!(s1 >= s0 - 1e-12 && v1 <= v + 1e-9, "{pair:?}");
            let accel = (v1 - v0) / dt;
            assert!(accel.abs() <= a * (1.0 + 1e-6), "{accel}");
            assert!((accel - last_accel).abs() <= 2.0 * a * dt / w * 1.01 + 1e-6, "a step: {last_accel} -> {accel}");
            last_accel = accel;
        }
    }
}
