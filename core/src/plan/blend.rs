//! A path through the waypoints that does not stop at them: the straight segments, with each
//! interior corner replaced by a circular arc tangent to both of its segments (Kunz & Stilman,
//! "Time-optimal trajectory generation for path following with bounded acceleration and
//! velocity", RSS 2012, Sec. III). The path is C1 in its arc length `s` (rad of joint-space
//! Euclidean length), its curvature is bounded (`1 / r` on an arc, 0 on a line), so a
//! time parametrization may pass every corner at a non-zero speed.
//!
//! Corner `i` with incoming and outgoing unit directions `y_in`, `y_out` turns by
//! `alpha = acos(y_in . y_out)`. With the allowed deviation `delta` (rad, distance from the
//! corner to the arc), the arc starts `l = min(|seg_in| / 2, |seg_out| / 2,
//! delta sin(alpha/2) / (1 - cos(alpha/2)))` before the corner, has radius
//! `r = l / tan(alpha/2)` and centre `c = q_i + (y_out - y_in) / |y_out - y_in| r / cos(alpha/2)`;
//! `q(theta) = c + r (x cos theta + y_in sin theta)`, `theta` in `[0, alpha]`, with `x` the unit
//! vector from `c` to the arc's start. The halves of the segments keep neighbouring arcs apart.
//!
//! The straight parts lie on the certified edges; the arcs leave them, so each arc is
//! certified with [`EdgeChecker::curve_is_free`]: on an arc, `|dq_j / dtheta| <= r
//! sqrt(x_j^2 + y_j^2)`. An arc also stays within the joint limits: it lies in the triangle of
//! its two ends and the corner, inside the limits' box. A corner whose arc is not free gets a
//! smaller `delta`, down to none: the path then stops there, as before.

use super::{CollisionChecker, EdgeChecker};

/// Deviations tried at a corner before it is left sharp, rad: each half the one before.
const DELTA_HALVINGS: usize = 4;

/// Turns smaller than this (rad) are treated as straight: no arc.
const STRAIGHT_RAD: f64 = 1e-9;

/// One piece of the path.
#[derive(Debug, Clone, PartialEq)]
pub enum Piece {
    /// `a + s d`, `s` in `[0, length]`, `d` a unit vector.
    Line { a: Vec<f64>, d: Vec<f64>, length: f64 },
    /// `c + r (x cos(s / r) + y sin(s / r))`, `s` in `[0, r alpha]`, `x`, `y` orthonormal.
    Arc { c: Vec<f64>, x: Vec<f64>, y: Vec<f64>, r: f64, alpha: f64 },
}

impl Piece {
    /// Arc length, rad.
    pub fn length(&self) -> f64 {
        match self {
            Piece::Line { length, .. } => *length,
            Piece::Arc { r, alpha, .. } => r * alpha,
        }
    }

    /// `q(s)`, `q'(s)` and `q''(s)` at arc length `s` along the piece; any output may be empty.
    pub fn eval(&self, s: f64, q: &mut [f64], d1: &mut [f64], d2: &mut [f64]) {
        match self {
            Piece::Line { a, d, .. } => {
                for j in 0..a.len() {
                    set(q, j, a[j] + s * d[j]);
                    set(d1, j, d[j]);
                    set(d2, j, 0.0);
                }
            }
            Piece::Arc { c, x, y, r, .. } => {
                let (sin, cos) = (s / r).sin_cos();
                for j in 0..c.len() {
                    set(q, j, c[j] + r * (x[j] * cos + y[j] * sin));
                    set(d1, j, -x[j] * sin + y[j] * cos);
                    set(d2, j, -(x[j] * cos + y[j] * sin) / r);
                }
            }
        }
    }
}

fn set(out: &mut [f64], j: usize, v: f64) {
    if let Some(o) = out.get_mut(j) {
        *o = v;
    }
}

/// The blended path: pieces in order, each starting where the one before ends. A corner left
/// sharp is where two lines meet without an arc; the path's speed must be zero there.
#[derive(Debug, Clone, PartialEq)]
pub struct BlendedPath {
    pub pieces: Vec<Piece>,
}

impl BlendedPath {
    /// Blends every interior corner of `path` with deviation at most `delta` (rad), certifying
    /// each arc against `checker`'s scene (`dynamic`: and its human) and halving the deviation
    /// of a corner whose arc is not free, [`DELTA_HALVINGS`] times, before leaving it sharp.
    /// Coinciding waypoints are merged. Returns the path and how many corners were left sharp.
    pub fn new(
        path: &[Vec<f64>],
        delta: f64,
        checker: &mut CollisionChecker,
        edges: &mut EdgeChecker,
        dynamic: bool,
    ) -> (Self, usize) {
        let mut points: Vec<&[f64]> = Vec::with_capacity(path.len());
        for q in path {
            if points.last().is_none_or(|p| super::joint_space::distance(p, q) > 0.0) {
                points.push(q);
            }
        }
        let mut pieces = Vec::new();
        let mut sharp = 0;
        // Where the line into the next corner starts.
        let mut from: Vec<f64> = points.first().map(|p| p.to_vec()).unwrap_or_default();
        for i in 1..points.len() {
            let arc = (i + 1 < points.len())
                .then(|| {
                    (0..=DELTA_HALVINGS).find_map(|k| {
                        let arc = corner_arc(points[i - 1], points[i], points[i + 1], delta / f64::from(1 << k))?;
                        arc_is_free(&arc, checker, edges, dynamic).then_some(arc)
                    })
                })
                .flatten();
            let to = match &arc {
                Some(a) => point(a, 0.0),
                None => points[i].to_vec(),
            };
            if i + 1 < points.len() && arc.is_none() && turn(points[i - 1], points[i], points[i + 1]) > STRAIGHT_RAD {
                sharp += 1;
            }
            push_line(&mut pieces, &from, &to);
            from = match arc {
                Some(a) => {
                    let end = point(&a, a.length());
                    pieces.push(a);
                    end
                }
                None => to,
            };
        }
        (Self { pieces }, sharp)
    }

    /// Total arc length, rad.
    pub fn length(&self) -> f64 {
        self.pieces.iter().map(Piece::length).sum()
    }

    /// Whether the path turns without an arc at the end of piece `k` (its speed must be zero
    /// there): two lines in a row that are not parallel.
    pub fn sharp_after(&self, k: usize) -> bool {
        match (self.pieces.get(k), self.pieces.get(k + 1)) {
            (Some(Piece::Line { d: a, .. }), Some(Piece::Line { d: b, .. })) => {
                a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() < 1.0 - STRAIGHT_RAD
            }
            _ => false,
        }
    }
}

fn point(piece: &Piece, s: f64) -> Vec<f64> {
    let mut q = vec![0.0; piece_dof(piece)];
    piece.eval(s, &mut q, &mut [], &mut []);
    q
}

fn piece_dof(piece: &Piece) -> usize {
    match piece {
        Piece::Line { a, .. } => a.len(),
        Piece::Arc { c, .. } => c.len(),
    }
}

fn push_line(pieces: &mut Vec<Piece>, a: &[f64], b: &[f64]) {
    let length = super::joint_space::distance(a, b);
    if length > 0.0 {
        let d = a.iter().zip(b).map(|(x, y)| (y - x) / length).collect();
        pieces.push(Piece::Line { a: a.to_vec(), d, length });
    }
}

fn unit(a: &[f64], b: &[f64]) -> (Vec<f64>, f64) {
    let n = super::joint_space::distance(a, b);
    (a.iter().zip(b).map(|(x, y)| (y - x) / n).collect(), n)
}

/// The turning angle at `q`, rad.
fn turn(p: &[f64], q: &[f64], r: &[f64]) -> f64 {
    let ((a, _), (b, _)) = (unit(p, q), unit(q, r));
    a.iter().zip(&b).map(|(x, y)| x * y).sum::<f64>().clamp(-1.0, 1.0).acos()
}

/// The arc of the module docs at corner `q` between `p` and `r`, or `None` when the corner is
/// straight or the deviation is zero.
fn corner_arc(p: &[f64], q: &[f64], r: &[f64], delta: f64) -> Option<Piece> {
    let ((y_in, n_in), (y_out, n_out)) = (unit(p, q), unit(q, r));
    let alpha = y_in.iter().zip(&y_out).map(|(a, b)| a * b).sum::<f64>().clamp(-1.0, 1.0).acos();
    // A full reversal has no tangent arc (zero radius): the path stops there.
    if alpha <= STRAIGHT_RAD || alpha >= std::f64::consts::PI - 1e-6 || delta <= 0.0 {
        return None;
    }
    let half = alpha / 2.0;
    let l = (n_in / 2.0).min(n_out / 2.0).min(delta * half.sin() / (1.0 - half.cos()));
    let radius = l / half.tan();
    let bisector: Vec<f64> = y_out.iter().zip(&y_in).map(|(o, i)| o - i).collect();
    let bn = bisector.iter().map(|v| v * v).sum::<f64>().sqrt();
    let c: Vec<f64> = q.iter().zip(&bisector).map(|(q, b)| q + b / bn * radius / half.cos()).collect();
    let x: Vec<f64> = q.iter().zip(&y_in).zip(&c).map(|((q, y), c)| (q - l * y - c) / radius).collect();
    Some(Piece::Arc { c, x, y: y_in, r: radius, alpha })
}

/// The certified check of an arc, parametrized by `t = theta / alpha`.
fn arc_is_free(arc: &Piece, checker: &mut CollisionChecker, edges: &mut EdgeChecker, dynamic: bool) -> bool {
    let Piece::Arc { x, y, r, alpha, .. } = arc else { return true };
    let speed: Vec<f64> = x.iter().zip(y).map(|(x, y)| r * alpha * x.hypot(*y)).collect();
    let length = arc.length();
    edges.curve_is_free(checker, &speed, dynamic, |t, q| arc.eval(t * length, q, &mut [], &mut []))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Scene;
    use crate::robot::UrModel;

    #[test]
    fn arcs_are_tangent_and_within_delta_of_their_corner() {
        let model = UrModel::Ur10e.model();
        let mut checker = CollisionChecker::new(model.clone(), Scene::default(), None);
        let mut edges = EdgeChecker::new(&model);
        let path = vec![
            vec![0.0; 6],
            vec![1.0, -0.5, 0.3, 0.0, 0.2, -2.0],
            vec![1.0, -0.5, 0.3, 0.0, 0.2, -2.0],
            vec![-0.5, 0.5, 0.0, 1.0, 0.0, 0.0],
            vec![-0.5, 0.5, 0.0, 1.0, 0.0, 1.0],
        ];
        let (blended, sharp) = BlendedPath::new(&path, 0.1, &mut checker, &mut edges, false);
        assert_eq!(sharp, 0);
        assert_eq!(blended.pieces.len(), 5, "line, arc, line, arc, line");
        let (mut q, mut d1, mut d2) = (vec![0.0; 6], vec![0.0; 6], vec![0.0; 6]);
        let (mut q_prev, mut d1_prev) = (path[0].clone(), blended.pieces[0].clone());
        for (k, piece) in blended.pieces.iter().enumerate() {
            piece.eval(0.0, &mut q, &mut d1, &mut d2);
            assert!(super::super::joint_space::distance(&q, &q_prev) < 1e-12, "piece {k} starts where the last ended");
            if k > 0 {
                let mut d_end = vec![0.0; 6];
                let prev = &d1_prev;
                prev.eval(prev.length(), &mut [], &mut d_end, &mut []);
                assert!(super::super::joint_space::distance(&d1, &d_end) < 1e-12, "tangent at piece {k}");
            }
            assert!((d1.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12, "unit speed");
            if let Piece::Arc { .. } = piece {
                // The deepest point of the arc is within delta of the nearest corner.
                piece.eval(piece.length() / 2.0, &mut q, &mut [], &mut []);
                let near = path.iter().map(|p| super::super::joint_space::distance(p, &q)).fold(f64::MAX, f64::min);
                assert!(near <= 0.1 + 1e-12, "arc {k} is {near} rad from its corner");
            }
            piece.eval(piece.length(), &mut q, &mut [], &mut []);
            q_prev = q.clone();
            d1_prev = piece.clone();
        }
        assert!(super::super::joint_space::distance(&q_prev, &path[4]) < 1e-12, "ends at the goal");
    }
}
