//! Path shortcutting: fewer and shorter segments, every new edge certified like the planner's.
//!
//! The input's own edges may be certified already or not (RRT-Connect with sampled checks,
//! [`RrtConfig::sampled_m`](super::RrtConfig::sampled_m)): the result says which of its edges
//! are, or lie on, input edges that were not, so that the caller certifies only those. Most
//! edges of a raw path are cut away, so certifying what is left costs far less than
//! certifying the raw path, and the decisions are those of shortcutting a certified path.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::joint_space::{distance, lerp};
use super::{CollisionChecker, EdgeChecker};

/// A shortened path.
#[derive(Debug, Clone, PartialEq)]
pub struct Shortcut {
    /// Waypoints, start to goal.
    pub path: Vec<Vec<f64>>,
    /// Per edge of `path`: whether it is an edge of the input, or part of one, that the input
    /// did not claim certified, so that it still needs [`EdgeChecker::is_free`].
    pub uncertified: Vec<bool>,
}

impl Shortcut {
    /// Whether every edge still to certify passes [`EdgeChecker::is_free`].
    pub fn certify(&self, checker: &mut CollisionChecker, edges: &mut EdgeChecker, dynamic: bool) -> bool {
        self.path
            .windows(2)
            .zip(&self.uncertified)
            .all(|(w, &todo)| !todo || edges.is_free(checker, &w[0], &w[1], dynamic))
    }
}

/// Shortens `path` (waypoints joined by free edges, certified ones if `certified`): first each
/// waypoint is joined to the farthest later one it sees directly, then `attempts` random
/// shortcuts between two points anywhere on the path (seeded by `seed`) replace what lies
/// between them when the straight edge is certified free and shorter, and a last pass drops
/// waypoints again.
pub fn shortcut(
    path: &[Vec<f64>],
    certified: bool,
    checker: &mut CollisionChecker,
    edges: &mut EdgeChecker,
    dynamic: bool,
    attempts: usize,
    seed: u64,
) -> Shortcut {
    let input = Shortcut { path: path.to_vec(), uncertified: vec![!certified; path.len().saturating_sub(1)] };
    let Shortcut { mut path, mut uncertified } = reduce(input, checker, edges, dynamic);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..attempts {
        if path.len() < 3 {
            break;
        }
        let segments = path.len() - 1;
        let (mut i, mut j) = (rng.random_range(0..segments), rng.random_range(0..segments));
        if i == j {
            continue;
        }
        if i > j {
            std::mem::swap(&mut i, &mut j);
        }
        let (ti, tj): (f64, f64) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
        let a = lerp(&path[i], &path[i + 1], ti);
        let b = lerp(&path[j], &path[j + 1], tj);
        let old: f64 = distance(&a, &path[i + 1])
            + path[i + 1..=j].windows(2).map(|w| distance(&w[0], &w[1])).sum::<f64>()
            + distance(&path[j], &b);
        if distance(&a, &b) >= old - 1e-9 || !edges.is_free(checker, &a, &b, dynamic) {
            continue;
        }
        // path[i]-a lies on edge i and b-path[j + 1] on edge j: they inherit its status.
        let mut next = Vec::with_capacity(path.len());
        next.extend_from_slice(&path[..=i]);
        next.push(a);
        next.push(b);
        next.extend_from_slice(&path[j + 1..]);
        let mut flags = Vec::with_capacity(next.len() - 1);
        flags.extend_from_slice(&uncertified[..=i]);
        flags.push(false);
        flags.extend_from_slice(&uncertified[j..]);
        path = next;
        uncertified = flags;
    }
    reduce(Shortcut { path, uncertified }, checker, edges, dynamic)
}

/// Greedy: from each kept waypoint, the farthest later waypoint joined by a certified free
/// edge, or else the next one by the edge already there.
fn reduce(path: Shortcut, checker: &mut CollisionChecker, edges: &mut EdgeChecker, dynamic: bool) -> Shortcut {
    let Shortcut { path, uncertified } = path;
    if path.len() < 3 {
        return Shortcut { path, uncertified };
    }
    let mut out = Shortcut { path: vec![path[0].clone()], uncertified: Vec::new() };
    let mut i = 0;
    while i < path.len() - 1 {
        let mut j = path.len() - 1;
        while j > i + 1 && !edges.is_free(checker, &path[i], &path[j], dynamic) {
            j -= 1;
        }
        out.path.push(path[j].clone());
        out.uncertified.push(j == i + 1 && uncertified[i]);
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::plan::joint_space::distance_squared;
    use crate::plan::{RrtConfig, RrtConnect, RrtOutcome, Scene};
    use crate::robot::UrModel;

    /// Whether `p`-`q` lies on the edge `a`-`b`.
    fn on_edge(p: &[f64], q: &[f64], a: &[f64], b: &[f64]) -> bool {
        let ab = distance_squared(a, b).sqrt();
        let along = |x: &[f64]| distance_squared(a, x).sqrt() + distance_squared(x, b).sqrt() - ab;
        along(p).abs() < 1e-9 && along(q).abs() < 1e-9
    }

    /// Raw paths that RRT-Connect grew by sampled checks among random boxes, shortened as
    /// uncertified input: every edge the result marks as still to certify lies on an edge of
    /// the input, and every other edge is certified free; with certified input, nothing is
    /// left to certify and the path is the same.
    #[test]
    fn only_what_the_input_left_uncertified_is_marked() {
        let model = UrModel::Ur10e.model();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let (mut marked, mut cut) = (0, 0);
        for case in 0..20 {
            let mut scene = Scene::default();
            for k in 0..5 {
                let pose = crate::plan::test_rng::pose(&mut rng, 1.1, 0.0..1.2);
                scene.push_box(format!("b{k}"), [0.3, 0.3, rng.random_range(0.01..0.3)], &pose);
            }
            let mut checker = CollisionChecker::new(model.clone(), scene, None);
            let mut edges = EdgeChecker::new(&model);
            let mut free_q = || loop {
                let q: Vec<f64> = (0..6).map(|_| rng.random_range(-3.0..3.0)).collect();
                if checker.is_free(&q, false) {
                    break q;
                }
            };
            let (a, b) = (free_q(), free_q());
            let config = RrtConfig { seed: case, max_samples: 2000, sampled_m: Some(0.1), ..RrtConfig::default() };
            let RrtOutcome::Solved { path, .. } =
                RrtConnect::new().plan(&config, &mut checker, &mut edges, &a, &b, false)
            else {
                continue;
            };
            let short = shortcut(&path, false, &mut checker, &mut edges, false, 20, case);
            assert_eq!((short.path.first(), short.path.last()), (Some(&a), Some(&b)));
            assert_eq!(short.uncertified.len() + 1, short.path.len());
            for (w, &todo) in short.path.windows(2).zip(&short.uncertified) {
                if todo {
                    marked += 1;
                    assert!(path.windows(2).any(|e| on_edge(&w[0], &w[1], &e[0], &e[1])), "case {case}");
                } else {
                    cut += 1;
                    assert!(edges.is_free(&mut checker, &w[0], &w[1], false), "case {case}");
                }
            }
            let trusted = shortcut(&path, true, &mut checker, &mut edges, false, 20, case);
            assert!(trusted.uncertified.iter().all(|&todo| !todo));
            assert_eq!(trusted.path, short.path);
        }
        assert!(marked > 5 && cut > 5, "{marked} edges marked, {cut} shortcut");
    }
}
