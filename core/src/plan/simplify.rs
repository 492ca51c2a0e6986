//! Path shortcutting: fewer and shorter segments, every new edge checked like the planner's,
//! so the result is as collision-free as the input.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::joint_space::{distance, lerp};
use super::{CollisionChecker, EdgeChecker};

/// Shortens `path` (waypoints joined by free edges): first each waypoint is joined to the
/// farthest later one it sees directly, then `attempts` random shortcuts between two points
/// anywhere on the path (seeded by `seed`) replace what lies between them when the straight
/// edge is free and shorter, and a last pass drops waypoints again.
pub fn shortcut(
    path: &[Vec<f64>],
    checker: &mut CollisionChecker,
    edges: &mut EdgeChecker,
    dynamic: bool,
    attempts: usize,
    seed: u64,
) -> Vec<Vec<f64>> {
    let mut path = reduce(path.to_vec(), checker, edges, dynamic);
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
        let mut next = Vec::with_capacity(path.len());
        next.extend_from_slice(&path[..=i]);
        next.push(a);
        next.push(b);
        next.extend_from_slice(&path[j + 1..]);
        path = next;
    }
    reduce(path, checker, edges, dynamic)
}

/// Greedy: from each kept waypoint, the farthest later waypoint joined by a free edge.
fn reduce(
    path: Vec<Vec<f64>>,
    checker: &mut CollisionChecker,
    edges: &mut EdgeChecker,
    dynamic: bool,
) -> Vec<Vec<f64>> {
    if path.len() < 3 {
        return path;
    }
    let mut out = vec![path[0].clone()];
    let mut i = 0;
    while i < path.len() - 1 {
        let mut j = path.len() - 1;
        while j > i + 1 && !edges.is_free(checker, &path[i], &path[j], dynamic) {
            j -= 1;
        }
        out.push(path[j].clone());
        i = j;
    }
    out
}
