//! Path shortcutting: fewer and shorter segments.
//!
//! The input's own edges may be certified already or not (RRT-Connect with sampled checks,
//! [`RrtConfig::sampled_m`](super::RrtConfig::sampled_m)), and the shortcuts tried may be
//! accepted by the certified check or by the same cheap sampled one
//! ([`ShortcutConfig::sampled_m`]). The result says which of its edges are not certified, so
//! that the caller certifies only those ([`Shortcut::certify`]): most edges accepted while
//! shortcutting are cut away again by later shortcuts, so certifying what is left costs far
//! less than certifying every edge as it is accepted. [`shortcut_lazily`] does both and
//! mends what certification refuses.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::joint_space::{distance, lerp};
use super::{CollisionChecker, EdgeChecker, EdgeEnd};

/// Rounds of [`shortcut_lazily`]: each refuses the sampled shortcut that certification refused.
/// On MotionBenchMaker UR5 (689 problems, a sample budget) the problems left to shortcut by
/// certified checks were 219 after one round, 141 after 3 and 135 after 8, and 8 rounds took
/// no less time than 3.
const LAZY_ROUNDS: usize = 3;

/// What is known of an edge of a [`Shortcut`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeStatus {
    /// Certified free ([`EdgeChecker::is_free`]).
    Certified,
    /// An edge of the input, or part of one, that was not claimed certified.
    FromInput,
    /// A shortcut that passed a sampled check only.
    Sampled,
}

/// A shortened path.
#[derive(Debug, Clone, PartialEq)]
pub struct Shortcut {
    /// Waypoints, start to goal.
    pub path: Vec<Vec<f64>>,
    /// Per edge of `path`, what is known of it.
    pub status: Vec<EdgeStatus>,
}

impl Shortcut {
    /// Certifies every edge not certified yet, in order, marking each that passes; the index of
    /// the first that fails, if one does.
    pub fn certify(
        &mut self,
        checker: &mut CollisionChecker,
        edges: &mut EdgeChecker,
        dynamic: bool,
    ) -> Result<(), usize> {
        for (k, (w, status)) in self.path.windows(2).zip(&mut self.status).enumerate() {
            if *status != EdgeStatus::Certified {
                if !edges.is_free(checker, &w[0], &w[1], dynamic) {
                    return Err(k);
                }
                *status = EdgeStatus::Certified;
            }
        }
        Ok(())
    }
}

/// How [`shortcut`] tries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShortcutConfig {
    /// Random shortcuts tried between the two greedy passes.
    pub attempts: usize,
    /// Seeds the random shortcuts.
    pub seed: u64,
    /// Accept a shortcut by [`EdgeChecker::samples_free`] at this resolution, m of sphere
    /// travel, leaving it to certify; `None`: only by the certified check.
    pub sampled_m: Option<f64>,
}

/// Shortens `path` (free waypoints joined by free edges, certified ones if `certified`; its
/// waypoints are not probed again when edges to them are sampled): first each
/// waypoint is joined to the farthest later one it sees directly, then `config.attempts`
/// random shortcuts between two points anywhere on the path replace what lies between them
/// when the straight edge passes the check `config.sampled_m` says and is shorter, and a last
/// pass drops waypoints again.
pub fn shortcut(
    path: &[Vec<f64>],
    certified: bool,
    config: &ShortcutConfig,
    checker: &mut CollisionChecker,
    edges: &mut EdgeChecker,
    dynamic: bool,
) -> Shortcut {
    Shortening::new(config, &mut Vec::new(), checker, edges, dynamic).run(path, certified)
}

/// [`shortcut`] by sampled checks (`config.sampled_m`), then [`Shortcut::certify`]: when a
/// sampled shortcut fails certification, it is refused from then on and the path shortcut
/// again from the start, for at most [`LAZY_ROUNDS`] rounds. Every edge tried is remembered,
/// so a round repeats the decisions before the refused edge without checking anything again,
/// and certifies only edges it has not certified before. `None` when an edge from the input
/// fails, or the rounds run out: the caller shortcuts by certified checks instead.
pub fn shortcut_lazily(
    path: &[Vec<f64>],
    config: &ShortcutConfig,
    checker: &mut CollisionChecker,
    edges: &mut EdgeChecker,
    dynamic: bool,
) -> Option<Shortcut> {
    let mut tried = Vec::new();
    for _ in 0..LAZY_ROUNDS {
        let mut short = Shortening::new(config, &mut tried, checker, edges, dynamic).run(path, false);
        let failed = short.certify(checker, edges, dynamic);
        for (w, status) in short.path.windows(2).zip(&short.status) {
            if *status == EdgeStatus::Certified {
                remember(&mut tried, &w[0], &w[1], Some(EdgeStatus::Certified));
            }
        }
        match failed {
            Ok(()) => return Some(short),
            Err(k) if short.status[k] == EdgeStatus::Sampled => {
                remember(&mut tried, &short.path[k], &short.path[k + 1], None);
            }
            Err(_) => return None,
        }
    }
    None
}

/// An edge tried, by its two ends, and what was found of it: `None` when it is blocked (not
/// free, or not certified).
#[derive(Debug, Clone)]
struct Tried {
    a: Vec<f64>,
    b: Vec<f64>,
    status: Option<EdgeStatus>,
}

/// What `tried` says of the edge `a`-`b`, if it was tried.
fn recall(tried: &[Tried], a: &[f64], b: &[f64]) -> Option<Option<EdgeStatus>> {
    tried.iter().find(|t| t.a == a && t.b == b).map(|t| t.status)
}

fn remember(tried: &mut Vec<Tried>, a: &[f64], b: &[f64], status: Option<EdgeStatus>) {
    match tried.iter_mut().find(|t| t.a == a && t.b == b) {
        Some(t) => t.status = status,
        None => tried.push(Tried { a: a.to_vec(), b: b.to_vec(), status }),
    }
}

/// One run of [`shortcut`]. With sampled checks, the edges of `tried` are not checked again.
struct Shortening<'a> {
    config: &'a ShortcutConfig,
    tried: &'a mut Vec<Tried>,
    checker: &'a mut CollisionChecker,
    edges: &'a mut EdgeChecker,
    dynamic: bool,
    /// The starts of the random shortcuts taken: the only waypoints not known to be free
    /// (the input's are, and a sampled check that accepts an edge probes its end).
    unprobed: Vec<Vec<f64>>,
}

impl<'a> Shortening<'a> {
    fn new(
        config: &'a ShortcutConfig,
        tried: &'a mut Vec<Tried>,
        checker: &'a mut CollisionChecker,
        edges: &'a mut EdgeChecker,
        dynamic: bool,
    ) -> Self {
        Self { config, tried, checker, edges, dynamic, unprobed: Vec::new() }
    }

    fn run(&mut self, path: &[Vec<f64>], certified: bool) -> Shortcut {
        let from_input = if certified { EdgeStatus::Certified } else { EdgeStatus::FromInput };
        let input = Shortcut { path: path.to_vec(), status: vec![from_input; path.len().saturating_sub(1)] };
        let Shortcut { mut path, mut status } = self.reduce(input);
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        for _ in 0..self.config.attempts {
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
            if distance(&a, &b) >= old - 1e-9 {
                continue;
            }
            let Some(accepted) = self.passes(&a, &b, EdgeEnd::Unknown) else { continue };
            self.unprobed.push(a.clone());
            // path[i]-a lies on edge i and b-path[j + 1] on edge j: they inherit its status.
            let mut next = Vec::with_capacity(path.len());
            next.extend_from_slice(&path[..=i]);
            next.push(a);
            next.push(b);
            next.extend_from_slice(&path[j + 1..]);
            let mut flags = Vec::with_capacity(next.len() - 1);
            flags.extend_from_slice(&status[..=i]);
            flags.push(accepted);
            flags.extend_from_slice(&status[j..]);
            path = next;
            status = flags;
        }
        self.reduce(Shortcut { path, status })
    }

    /// Greedy: from each kept waypoint, the farthest later waypoint joined by an edge that
    /// [`passes`](Self::passes), or else the next one by the edge already there.
    fn reduce(&mut self, path: Shortcut) -> Shortcut {
        let Shortcut { path, status } = path;
        if path.len() < 3 {
            return Shortcut { path, status };
        }
        let mut out = Shortcut { path: vec![path[0].clone()], status: Vec::new() };
        let mut i = 0;
        while i < path.len() - 1 {
            let (j, edge) = (i + 2..path.len())
                .rev()
                .find_map(|j| {
                    let end = if self.unprobed.contains(&path[j]) { EdgeEnd::Unknown } else { EdgeEnd::KnownFree };
                    self.passes(&path[i], &path[j], end).map(|edge| (j, edge))
                })
                .unwrap_or((i + 1, status[i]));
            out.path.push(path[j].clone());
            out.status.push(edge);
            i = j;
        }
        out
    }

    /// What is known of the shortcut `a`-`b` if it is accepted, `None` if it is not: what
    /// `tried` says of it, or else the check `config.sampled_m` says (which probes `b` unless
    /// `end` says it is free).
    fn passes(&mut self, a: &[f64], b: &[f64], end: EdgeEnd) -> Option<EdgeStatus> {
        if let Some(status) = recall(self.tried, a, b) {
            return status;
        }
        let sampled_m = self.config.sampled_m;
        let accepted = if sampled_m.is_some() { EdgeStatus::Sampled } else { EdgeStatus::Certified };
        let status = self.edges.passes(self.checker, a, b, self.dynamic, sampled_m, end).then_some(accepted);
        if sampled_m.is_some() {
            // Not recalled, so not there yet.
            self.tried.push(Tried { a: a.to_vec(), b: b.to_vec(), status });
        }
        status
    }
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

    /// A free configuration of `checker`'s UR10e, joints uniform in +-3 rad, if one of a
    /// thousand is (a box may hold the base).
    fn free_q(rng: &mut ChaCha8Rng, checker: &mut CollisionChecker) -> Option<Vec<f64>> {
        (0..1000)
            .map(|_| (0..6).map(|_| rng.random_range(-3.0..3.0)).collect())
            .find(|q: &Vec<f64>| checker.is_free(q, false))
    }

    /// A raw path RRT-Connect grew by sampled checks at 0.1 m among five random boxes of
    /// thickness in `thickness_m`, with its checkers; `None` when it found no free start and
    /// goal, or no path.
    fn raw_path(
        rng: &mut ChaCha8Rng,
        case: u64,
        thickness_m: std::ops::Range<f64>,
    ) -> Option<(Vec<Vec<f64>>, CollisionChecker, EdgeChecker)> {
        let model = UrModel::Ur10e.model();
        let mut scene = Scene::default();
        for k in 0..5 {
            let pose = crate::plan::test_rng::pose(rng, 1.1, 0.0..1.2);
            scene.push_box(format!("b{k}"), [0.3, 0.3, rng.random_range(thickness_m.clone())], &pose);
        }
        let mut checker = CollisionChecker::new(model.clone(), scene, None);
        let mut edges = EdgeChecker::new(&model);
        let (a, b) = (free_q(rng, &mut checker)?, free_q(rng, &mut checker)?);
        let config = RrtConfig { seed: case, max_samples: 2000, sampled_m: Some(0.1), ..RrtConfig::default() };
        match RrtConnect::new().plan(&config, &mut checker, &mut edges, &a, &b, false) {
            RrtOutcome::Solved { path, .. } => Some((path, checker, edges)),
            RrtOutcome::Failed { .. } => None,
        }
    }

    /// Raw paths that RRT-Connect grew by sampled checks among random boxes, shortened by
    /// certified checks as uncertified input: every edge the result marks as from the input
    /// lies on an edge of the input, and every edge marked certified is; with certified input,
    /// nothing is left to certify and the path is the same.
    #[test]
    fn only_what_the_input_left_uncertified_is_marked() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let (mut marked, mut cut) = (0, 0);
        for case in 0..20 {
            let Some((path, mut checker, mut edges)) = raw_path(&mut rng, case, 0.01..0.3) else { continue };
            let config = ShortcutConfig { attempts: 20, seed: case, sampled_m: None };
            let short = shortcut(&path, false, &config, &mut checker, &mut edges, false);
            assert_eq!((short.path.first(), short.path.last()), (path.first(), path.last()));
            assert_eq!(short.status.len() + 1, short.path.len());
            for (w, status) in short.path.windows(2).zip(&short.status) {
                match status {
                    EdgeStatus::FromInput => {
                        marked += 1;
                        assert!(path.windows(2).any(|e| on_edge(&w[0], &w[1], &e[0], &e[1])), "case {case}");
                    }
                    EdgeStatus::Certified => {
                        cut += 1;
                        assert!(edges.is_free(&mut checker, &w[0], &w[1], false), "case {case}");
                    }
                    EdgeStatus::Sampled => panic!("case {case}: a sampled edge without sampled checks"),
                }
            }
            let trusted = shortcut(&path, true, &config, &mut checker, &mut edges, false);
            assert!(trusted.status.iter().all(|&s| s == EdgeStatus::Certified));
            assert_eq!(trusted.path, short.path);
        }
        assert!(marked > 5 && cut > 5, "{marked} edges marked, {cut} shortcut");
    }

    /// Lazy shortening among thin plates, where sampled checks at 0.1 m miss collisions: what
    /// it returns is certified edge by edge; when the plain sampled shortcut passes
    /// certification, it is that path; when it does not, the path returned, if any, differs,
    /// for a shortcut refused by certification is never accepted again.
    #[test]
    fn lazy_shortcuts_are_certified_and_mended_when_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (mut passed, mut mended, mut given_up) = (0, 0, 0);
        for case in 0..400 {
            let Some((path, mut checker, mut edges)) = raw_path(&mut rng, case, 0.002..0.01) else { continue };
            let config = ShortcutConfig { attempts: 20, seed: case, sampled_m: Some(0.1) };
            let mut plain = shortcut(&path, false, &config, &mut checker, &mut edges, false);
            let plain_passes = plain.certify(&mut checker, &mut edges, false).is_ok();
            let Some(lazy) = shortcut_lazily(&path, &config, &mut checker, &mut edges, false) else {
                assert!(!plain_passes, "case {case}");
                given_up += 1;
                continue;
            };
            assert_eq!((lazy.path.first(), lazy.path.last()), (path.first(), path.last()));
            assert!(lazy.status.iter().all(|&s| s == EdgeStatus::Certified), "case {case}");
            for w in lazy.path.windows(2) {
                assert!(edges.is_free(&mut checker, &w[0], &w[1], false), "case {case}");
            }
            if plain_passes {
                assert_eq!(lazy, plain, "case {case}");
                passed += 1;
            } else {
                assert_ne!(lazy.path, plain.path, "case {case}");
                mended += 1;
            }
        }
        assert!(passed > 100 && mended > 2 && given_up > 0, "{passed} passed, {mended} mended, {given_up} given up");
    }
}
