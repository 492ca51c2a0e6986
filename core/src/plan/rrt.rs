//! RRT-Connect (Kuffner & LaValle 2000) in joint space: two trees, one from the start and one
//! from the goal, grown alternately towards uniform samples of the joint box; each new node of
//! one tree pulls the other tree towards it in steps of `range` until it reaches it (a path) or
//! is blocked.
//!
//! Deterministic: samples come from a ChaCha8 generator seeded by [`RrtConfig::seed`], and the
//! nearest-neighbour search breaks ties by insertion order. Only the wall-clock limit can make
//! two runs differ, and only in whether a run that hits it has finished; with
//! [`Budget::Samples`] there is none.

use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::joint_space::{distance, lerp_into};
use super::{CollisionChecker, EdgeChecker};

#[derive(Debug, Clone, PartialEq)]
pub struct RrtConfig {
    /// Longest edge a tree grows by, joint-space Euclidean norm, rad.
    pub range: f64,
    /// Give up after this long, s.
    pub time_limit_s: f64,
    /// Give up after this many samples (a limit that does not depend on the machine).
    pub max_samples: usize,
    pub seed: u64,
    /// `Some(m)`: edges are checked by plain sampling, configurations at most `m` of sphere
    /// travel apart (cheap probes: no clearances, no lever arms), so a path found is not
    /// certified; [`Planner`](super::Planner) certifies what it keeps of it. `None`: every
    /// edge is certified ([`EdgeChecker::is_free`]).
    pub sampled_m: Option<f64>,
}

impl Default for RrtConfig {
    fn default() -> Self {
        Self { range: 1.0, time_limit_s: 1.0, max_samples: usize::MAX, seed: 0, sampled_m: None }
    }
}

/// What a planning query may spend.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Budget {
    /// At most this many samples, without a time limit: the same result on any machine, under
    /// any load (what replays use).
    Samples(usize),
    /// At most this long, s, wall clock: what a live cell can afford.
    Seconds(f64),
}

impl Budget {
    /// Sets the limits of `rrt` to this budget.
    pub fn apply(self, rrt: &mut RrtConfig) {
        match self {
            Budget::Samples(n) => {
                rrt.max_samples = n;
                rrt.time_limit_s = f64::INFINITY;
            }
            Budget::Seconds(s) => {
                rrt.max_samples = usize::MAX;
                rrt.time_limit_s = s;
            }
        }
    }
}

/// What a run gave.
#[derive(Debug, Clone, PartialEq)]
pub enum RrtOutcome {
    /// Waypoints from start to goal, joined by edges that passed the checks of
    /// [`RrtConfig::sampled_m`].
    Solved { path: Vec<Vec<f64>>, samples: usize },
    /// No path within the limits.
    Failed { samples: usize, timed_out: bool },
}

#[derive(Debug, Clone, Default)]
struct Tree {
    /// The nodes, joint after joint (`columns[j][i]`), so that the nearest-neighbour search
    /// runs across nodes, which the compiler vectorises.
    columns: Vec<Vec<f64>>,
    parent: Vec<u32>,
    /// Squared distances of the last search, per node.
    distances: Vec<f64>,
}

impl Tree {
    fn reset(&mut self, dof: usize, root: &[f64]) {
        self.columns.resize_with(dof, Vec::new);
        self.columns.iter_mut().for_each(Vec::clear);
        self.parent.clear();
        self.push(root, u32::MAX as usize);
    }

    fn len(&self) -> usize {
        self.parent.len()
    }

    fn node(&self, i: usize) -> Vec<f64> {
        self.columns.iter().map(|column| column[i]).collect()
    }

    fn push(&mut self, q: &[f64], parent: usize) -> usize {
        for (column, x) in self.columns.iter_mut().zip(q) {
            column.push(*x);
        }
        self.parent.push(parent as u32);
        self.len() - 1
    }

    /// The node nearest `q` (joint-space Euclidean), the first of equals.
    fn nearest(&mut self, q: &[f64]) -> usize {
        let d = &mut self.distances;
        d.clear();
        d.resize(self.parent.len(), 0.0);
        // Joint by joint, in the order `distance_squared` sums, so the sums are the same.
        for (column, x) in self.columns.iter().zip(q) {
            for (d, c) in d.iter_mut().zip(column) {
                *d += (c - x) * (c - x);
            }
        }
        let mut best = (f64::INFINITY, 0);
        for (i, &d) in d.iter().enumerate() {
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    /// Root first.
    fn branch(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        loop {
            out.push(self.node(i));
            if self.parent[i] == u32::MAX {
                break;
            }
            i = self.parent[i] as usize;
        }
        out.reverse();
        out
    }
}

/// The planner with its trees, reused across queries so that a query allocates little.
#[derive(Debug, Clone, Default)]
pub struct RrtConnect {
    trees: [Tree; 2],
}

enum Grow {
    Reached(usize),
    Advanced(usize),
    Trapped,
}

impl RrtConnect {
    pub fn new() -> Self {
        Self::default()
    }

    /// Plans from `start` to `goal`, both within the joint limits and free (the caller checks:
    /// a colliding start or goal is a usage problem, not a planning failure), with the edge
    /// checks `config.sampled_m` says. `dynamic` includes the human of the checker.
    pub fn plan(
        &mut self,
        config: &RrtConfig,
        checker: &mut CollisionChecker,
        edges: &mut EdgeChecker,
        start: &[f64],
        goal: &[f64],
        dynamic: bool,
    ) -> RrtOutcome {
        let began = Instant::now();
        if edges.passes(checker, start, goal, dynamic, config.sampled_m) {
            return RrtOutcome::Solved { path: vec![start.to_vec(), goal.to_vec()], samples: 0 };
        }
        let dof = start.len();
        let limits: Vec<(f64, f64)> = checker.model().joints.iter().map(|j| (j.limits.lower, j.limits.upper)).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        self.trees[0].reset(dof, start);
        self.trees[1].reset(dof, goal);
        let mut sample = vec![0.0; dof];
        let mut scratch = vec![0.0; dof];
        let mut from_start = true;
        for samples in 1..=config.max_samples {
            // An infinite limit (a sample budget) never reads the clock: the run cannot depend on it.
            if config.time_limit_s.is_finite() && began.elapsed().as_secs_f64() > config.time_limit_s {
                return RrtOutcome::Failed { samples, timed_out: true };
            }
            for (s, (lo, hi)) in sample.iter_mut().zip(&limits) {
                *s = rng.random_range(*lo..=*hi);
            }
            let [a, b] = &mut self.trees;
            let (grow, other) = if from_start { (a, b) } else { (b, a) };
            let near = grow.nearest(&sample);
            let new = match step(grow, near, &sample, config, checker, edges, dynamic, &mut scratch) {
                Grow::Trapped => {
                    from_start = !from_start;
                    continue;
                }
                Grow::Reached(i) | Grow::Advanced(i) => i,
            };
            let target = grow.node(new);
            let mut at = other.nearest(&target);
            loop {
                match step(other, at, &target, config, checker, edges, dynamic, &mut scratch) {
                    Grow::Reached(i) => {
                        let (s_tree, s_node, g_tree, g_node) =
                            if from_start { (&*grow, new, &*other, i) } else { (&*other, i, &*grow, new) };
                        let mut path = s_tree.branch(s_node);
                        let mut back = g_tree.branch(g_node);
                        back.reverse();
                        // The meeting node is in both branches: keep one.
                        path.extend(back.into_iter().skip(1));
                        return RrtOutcome::Solved { path, samples };
                    }
                    Grow::Advanced(i) => at = i,
                    Grow::Trapped => break,
                }
            }
            from_start = !from_start;
        }
        RrtOutcome::Failed { samples: config.max_samples, timed_out: false }
    }
}

/// Grows `tree` from node `from` towards `target` by at most `config.range`.
#[allow(clippy::too_many_arguments)]
fn step(
    tree: &mut Tree,
    from: usize,
    target: &[f64],
    config: &RrtConfig,
    checker: &mut CollisionChecker,
    edges: &mut EdgeChecker,
    dynamic: bool,
    scratch: &mut [f64],
) -> Grow {
    let base = tree.node(from);
    let d = distance(&base, target);
    let reached = d <= config.range;
    lerp_into(scratch, &base, target, if reached { 1.0 } else { config.range / d });
    if !edges.passes(checker, &base, scratch, dynamic, config.sampled_m) {
        return Grow::Trapped;
    }
    let i = tree.push(scratch, from);
    if reached { Grow::Reached(i) } else { Grow::Advanced(i) }
}
