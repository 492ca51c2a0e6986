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
//! and `0` is in every `K_{i+1}`), since it is the projection of a convex polygon; its upper
//! end is found by bisection. The forward pass starts at rest and takes the largest
//! admissible `u_i` that stays in `K_{i+1}`: the greedy choice, time-optimal on the grid
//! (T-RO 2018, Thm. 3).
//!
//! The limits are imposed at the grid points; a grid point where the path's curvature jumps
//! (where a line meets an arc) carries the rows of both sides, and a corner without an arc
//! has `x = 0`.

use super::blend::BlendedPath;

/// Bisection steps for the upper end of a feasible interval: `2^-60` of its bound.
const BISECTIONS: usize = 60;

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
        let (a, b) = (t_s - 0.5 * w_s, t_s + 0.5 * w_s);
        let s = (self.integral(b) - self.integral(a)) / w_s;
        let s_dot = (self.at(b).0 - self.at(a).0) / w_s;
        (s.clamp(0.0, self.s[self.s.len() - 1]), s_dot.max(0.0))
    }

    /// `integral of s(t) dt` from 0 to `t_s`, with `s` at rest at the end after the profile.
    fn integral(&self, t_s: f64) -> f64 {
        let end = self.duration_s();
        let last = self.s.len() - 1;
        if t_s <= 0.0 {
            0.0
        } else if t_s >= end {
            self.s_integral[last] + self.s[last] * (t_s - end)
        } else {
            let i = self.t.partition_point(|&t| t <= t_s).saturating_sub(1).min(self.u.len() - 1);
            self.s_integral[i] + stage_integral(self.s[i], self.s_dot[i], self.u[i], t_s - self.t[i])
        }
    }

    /// `(s, s_dot, s_ddot)` at time `t_s`, clamped to the profile's span.
    pub fn at(&self, t_s: f64) -> (f64, f64, f64) {
        let t_s = t_s.clamp(0.0, self.duration_s());
        let i = self.t.partition_point(|&t| t <= t_s).saturating_sub(1).min(self.u.len() - 1);
        let tau = t_s - self.t[i];
        let u = self.u[i];
        let s = (self.s[i] + self.s_dot[i] * tau + 0.5 * u * tau * tau).clamp(self.s[i], self.s[i + 1]);
        (s, (self.s_dot[i] + u * tau).max(0.0), u)
    }
}

/// `integral of s dt` over `tau` of a stage that starts at `s` with `s_dot` and keeps `s_ddot = u`.
fn stage_integral(s: f64, s_dot: f64, u: f64, tau: f64) -> f64 {
    s * tau + 0.5 * s_dot * tau * tau + u * tau * tau * tau / 6.0
}

/// Acceleration rows at one grid point: `|cu u + cx x| <= bound` for each.
#[derive(Debug, Clone, Copy)]
struct Row {
    cu: f64,
    cx: f64,
    bound: f64,
}

/// The time-optimal profile along `path` on a grid of spacing at most `ds` (rad, and at least
/// two intervals per piece), with per-joint `velocity` (rad/s) and `acceleration` (rad/s^2)
/// limits; `None` for an empty path or a profile that cannot move (a stage of zero speed at
/// both ends).
pub fn parametrize(path: &BlendedPath, velocity: &[f64], acceleration: &[f64], ds: f64) -> Option<Profile> {
    let dof = velocity.len();
    // The grid: each piece's own uniform subdivision; junctions are shared points.
    let mut s = vec![0.0];
    // Per grid point, the pieces whose limits apply there (and the local s on each).
    let mut sides: Vec<Vec<(usize, f64)>> = vec![vec![(0, 0.0)]];
    let mut sharp = vec![false];
    let mut offset = 0.0;
    for (k, piece) in path.pieces.iter().enumerate() {
        let len = piece.length();
        let n = ((len / ds).ceil() as usize).max(2);
        for i in 1..=n {
            let local = len * i as f64 / n as f64;
            s.push(offset + local);
            let mut here = vec![(k, local)];
            if i == n && k + 1 < path.pieces.len() {
                here.push((k + 1, 0.0));
            }
            sides.push(here);
            sharp.push(path.sharp_after(k));
        }
        offset += len;
    }
    let n = s.len() - 1;
    if n == 0 || path.pieces.is_empty() {
        return None;
    }
    let (mut d1, mut d2) = (vec![0.0; dof], vec![0.0; dof]);
    let mut xmax = vec![f64::INFINITY; n + 1];
    let mut rows: Vec<Vec<Row>> = Vec::with_capacity(n + 1);
    for (i, here) in sides.iter().enumerate() {
        let mut r = Vec::with_capacity(dof * here.len());
        for &(k, local) in here {
            path.pieces[k].eval(local, &mut [], &mut d1, &mut d2);
            for j in 0..dof {
                if d1[j].abs() > 1e-12 {
                    xmax[i] = xmax[i].min((velocity[j] / d1[j]).powi(2));
                }
                if d1[j].abs() > 1e-12 {
                    r.push(Row { cu: d1[j], cx: d2[j], bound: acceleration[j] });
                } else if d2[j].abs() > 1e-12 {
                    xmax[i] = xmax[i].min(acceleration[j] / d2[j].abs());
                }
            }
        }
        if sharp[i] {
            xmax[i] = 0.0;
        }
        rows.push(r);
    }
    xmax[0] = 0.0;
    xmax[n] = 0.0;
    // Backward: the controllable sets' upper ends.
    let mut h = vec![0.0; n + 1];
    for i in (0..n).rev() {
        let step = s[i + 1] - s[i];
        let feasible = |x: f64| {
            let (lo, hi) = u_range(&rows[i], x, step, h[i + 1]);
            lo <= hi
        };
        h[i] = if feasible(xmax[i]) {
            xmax[i]
        } else {
            let (mut lo, mut hi) = (0.0, xmax[i]);
            for _ in 0..BISECTIONS {
                let mid = 0.5 * (lo + hi);
                if feasible(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
    }
    // Forward: greedy, from rest.
    let mut x = vec![0.0; n + 1];
    let mut u = vec![0.0; n];
    for i in 0..n {
        let step = s[i + 1] - s[i];
        let (lo, hi) = u_range(&rows[i], x[i], step, h[i + 1]);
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

/// The admissible `u` at `x` of a stage of length `step` whose next controllable set is
/// `[0, next]`: the acceleration rows, and `0 <= x + 2 step u <= next`.
fn u_range(rows: &[Row], x: f64, step: f64, next: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (-x / (2.0 * step), (next - x) / (2.0 * step));
    for r in rows {
        let (a, b) = ((-r.bound - r.cx * x) / r.cu, (r.bound - r.cx * x) / r.cu);
        lo = lo.max(a.min(b));
        hi = hi.min(a.max(b));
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
