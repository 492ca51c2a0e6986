//! RRT-Connect (Kuffner & LaValle 2000) in joint space: two trees, one from the start and one
//! from the goal, grown towards uniform samples of the joint box; each new node of one tree
//! pulls the other tree towards it in steps of `range_rad` until it reaches it (a path) or is
//! blocked. The trees take turns, or with [`RrtConfig::balance`] the smaller grows, and samples
//! may be dropped by their distance to the tree ([`DynamicDomain`]), as in VAMP's RRT-Connect.
//!
//! Deterministic: samples come from a ChaCha8 generator seeded by [`RrtConfig::seed`], and the
//! nearest-neighbour search breaks ties by insertion order. Only the wall-clock limit can make
//! two runs differ, and only in whether a run that hits it has finished; with
//! [`Budget::Samples`] there is none.

use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::joint_space::{distance, lerp_into};
use super::{CollisionChecker, EdgeChecker, EdgeEnd};

/// The default resolution of the sampled checks ([`RrtConfig::sampled_m`]), m of sphere travel.
/// On MotionBenchMaker UR5 (`hrc bench planner`, seed 0, 689 valid problems, callgrind
/// instructions of `Planner::plan`) 0.1 m took 18.2 G against 18.8 G at 0.15 m and 20.2 G at
/// 0.2 m, where more paths fail certification and are shortcut or planned again by certified
/// checks; certifying every edge (`None`) takes 1.6-2x the median time. In an open cell
/// (`hrc bench replan`) plans cost more sampled, since the certified check steps by the
/// clearance there, and replans around the human less. The paths it returns are certified all
/// the same, so the sampled checks are the default of every caller: `hrc plan`, `hrc bench
/// planner` and the plans and replans of Alg. 2.
pub const SAMPLED_M: f64 = 0.1;

#[derive(Debug, Clone, PartialEq)]
pub struct RrtConfig {
    /// Longest edge a tree grows by, joint-space Euclidean norm, rad.
    pub range_rad: f64,
    /// Give up after this long, s.
    pub time_limit_s: f64,
    /// Give up after this many samples, dropped ones included (a limit that does not depend on
    /// the machine).
    pub max_samples: usize,
    pub seed: u64,
    /// `Some(m)`: edges are checked by plain sampling, configurations at most `m` of sphere
    /// travel apart (cheap probes: no clearances, no lever arms), so a path found is not
    /// certified; [`Planner`](super::Planner) certifies what it keeps of it. `None`: every
    /// edge is certified ([`EdgeChecker::is_free`]). Either way a returned path is certified.
    /// Default [`SAMPLED_M`].
    pub sampled_m: Option<f64>,
    /// Grow the smaller tree (VAMP's `balance`): the tree grown last keeps growing while the
    /// other is at least twice its size; otherwise the trees take turns. When the start or the
    /// goal is boxed in (a shelf, a cage), its tree is the one that must find the way out, and
    /// strict turns spend half the samples on the other tree, which keeps growing in the open.
    /// Of the gain of `hrc bench planner` with both this and [`DynamicDomain`] (its
    /// `--balance` and `--dynamic-domain` switch them), this is most.
    pub balance: bool,
    /// Dynamic-domain sampling; `None`: every sample is used.
    pub dynamic_domain: Option<DynamicDomain>,
}

/// Dynamic-domain sampling (Yershova, Jaillet, Simeon and LaValle, ICRA 2005), with the
/// adaptive radius of Jaillet et al. (IROS 2005) as VAMP's RRT-Connect updates it: a node
/// whose extension was blocked gets a radius, and a sample farther from its nearest node than
/// that radius is dropped before any check, so that nodes against obstacles stop drawing the
/// samples of the open space (the Voronoi bias of RRT) into blocked extensions. The radius
/// grows by `alpha` on each free extension from the node and shrinks by it on each blocked one,
/// down to `min_radius_rad`. Dropped samples count in [`RrtConfig::max_samples`].
///
/// Radii are joint-space Euclidean norms.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DynamicDomain {
    /// A node's radius after its first blocked extension; unbounded before.
    pub radius_rad: f64,
    /// Relative change of the radius per extension.
    pub alpha: f64,
    pub min_radius_rad: f64,
}

impl Default for DynamicDomain {
    /// VAMP's radii (4 and 1), with `alpha` 1e-3 (VAMP: 1e-4), chosen on MotionBenchMaker UR5
    /// with the planner's range of 1 rad. There `alpha` 1e-4 took as long on cage and 44 %
    /// longer over the other families (sums of planning times), 1e-2 left problems unsolved in
    /// 200000 samples, since shrunk radii dropped nearly every sample, and radius 3 was faster
    /// on cage but drew twice the samples over the set.
    fn default() -> Self {
        Self { radius_rad: 4.0, alpha: 1e-3, min_radius_rad: 1.0 }
    }
}

impl DynamicDomain {
    /// The radius of a node (`radius`, infinite while unbounded) after an extension from it.
    fn update(&self, radius: f64, blocked: bool) -> f64 {
        match (blocked, radius.is_finite()) {
            (true, false) => self.radius_rad,
            (true, true) => (radius * (1.0 - self.alpha)).max(self.min_radius_rad),
            (false, true) => radius * (1.0 + self.alpha),
            (false, false) => radius,
        }
    }
}

impl RrtConfig {
    /// [`sampled_m`](Self::sampled_m) from a flag or a cell setting, where 0 m asks for
    /// certified checks of every edge.
    pub fn sampled_m_or_certified(m: f64) -> Option<f64> {
        (m > 0.0).then_some(m)
    }
}

impl Default for RrtConfig {
    fn default() -> Self {
        Self {
            range_rad: 1.0,
            time_limit_s: 1.0,
            max_samples: usize::MAX,
            seed: 0,
            sampled_m: Some(SAMPLED_M),
            balance: true,
            dynamic_domain: Some(DynamicDomain::default()),
        }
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
    /// Per node, the dynamic-domain radius (infinite until an extension from it is blocked).
    radius_rad: Vec<f64>,
    /// Squared distances of the last search, per node.
    distances: Vec<f64>,
}

impl Tree {
    fn reset(&mut self, dof: usize, root: &[f64]) {
        self.columns.resize_with(dof, Vec::new);
        self.columns.iter_mut().for_each(Vec::clear);
        self.parent.clear();
        self.radius_rad.clear();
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
        self.radius_rad.push(f64::INFINITY);
        self.len() - 1
    }

    /// The node nearest `q` (joint-space Euclidean), the first of equals.
    fn nearest(&mut self, q: &[f64]) -> usize {
        self.nearest_squared(q).0
    }

    /// The nearest node and its squared distance.
    fn nearest_squared(&mut self, q: &[f64]) -> (usize, f64) {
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
        (best.1, best.0)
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
        if edges.passes(checker, start, goal, dynamic, config.sampled_m, EdgeEnd::Unknown) {
            return RrtOutcome::Solved { path: vec![start.to_vec(), goal.to_vec()], samples: 0 };
        }
        let dof = start.len();
        let limits: Vec<(f64, f64)> = checker.model().joints.iter().map(|j| (j.limits.lower, j.limits.upper)).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        self.trees[0].reset(dof, start);
        self.trees[1].reset(dof, goal);
        let mut sample = vec![0.0; dof];
        let mut scratch = vec![0.0; dof];
        // Whether the start's tree was grown by the last sample: none yet, so that the first
        // turn goes to the start's.
        let mut from_start = false;
        for samples in 1..=config.max_samples {
            // An infinite limit (a sample budget) never reads the clock: the run cannot depend on it.
            if config.time_limit_s.is_finite() && began.elapsed().as_secs_f64() > config.time_limit_s {
                return RrtOutcome::Failed { samples, timed_out: true };
            }
            for (s, (lo, hi)) in sample.iter_mut().zip(&limits) {
                *s = rng.random_range(*lo..=*hi);
            }
            let [a, b] = &mut self.trees;
            // Alternate, or with `balance` keep growing the tree grown last while the other is at
            // least twice its size.
            let (last, next) = if from_start { (a.len(), b.len()) } else { (b.len(), a.len()) };
            if !config.balance || next < 2 * last {
                from_start = !from_start;
            }
            let (grow, other) = if from_start { (a, b) } else { (b, a) };
            let (near, squared) = grow.nearest_squared(&sample);
            if config.dynamic_domain.is_some() && grow.radius_rad[near] * grow.radius_rad[near] < squared {
                continue;
            }
            let grown = step(grow, near, &sample, config, checker, edges, dynamic, &mut scratch);
            if let Some(domain) = &config.dynamic_domain {
                grow.radius_rad[near] = domain.update(grow.radius_rad[near], matches!(grown, Grow::Trapped));
            }
            let new = match grown {
                Grow::Trapped => continue,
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
        }
        RrtOutcome::Failed { samples: config.max_samples, timed_out: false }
    }
}

/// Grows `tree` from node `from` towards `target` by at most `config.range_rad`.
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
    let reached = d <= config.range_rad;
    lerp_into(scratch, &base, target, if reached { 1.0 } else { config.range_rad / d });
    if !edges.passes(checker, &base, scratch, dynamic, config.sampled_m, EdgeEnd::Unknown) {
        return Grow::Trapped;
    }
    let i = tree.push(scratch, from);
    if reached { Grow::Reached(i) } else { Grow::Advanced(i) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{Scene, mbm};

    #[test]
    fn a_dynamic_domain_radius_is_set_when_blocked_and_moves_by_alpha() {
        let domain = DynamicDomain { radius_rad: 4.0, alpha: 0.5, min_radius_rad: 1.5 };
        assert_eq!(domain.update(f64::INFINITY, false), f64::INFINITY);
        assert_eq!(domain.update(f64::INFINITY, true), 4.0);
        assert_eq!(domain.update(4.0, false), 6.0);
        assert_eq!(domain.update(4.0, true), 2.0);
        assert_eq!(domain.update(2.0, true), 1.5, "never below min_radius");
    }

    /// A seeded query on box_ur5's first scene (that of `tests/tests/plan.rs`): with both
    /// options off, the run RRT-Connect made before they came (37 samples, 17 waypoints,
    /// measured then); with the defaults, 201 samples and 9 waypoints.
    #[test]
    // The query's values as `hrc plan` is given them, not approximations of pi.
    #[allow(clippy::approx_constant)]
    fn with_both_options_off_a_seeded_run_is_the_strict_alternation_of_before() {
        let (dir, model, allowed) = mbm::bundled();
        let scene = Scene::load(&dir.join("problems/box_ur5/scene0001.yaml")).unwrap();
        let mut checker = CollisionChecker::new(model.clone(), scene, Some(&allowed));
        let mut edges = EdgeChecker::new(&model);
        let start = [1.57, -1.5707, 0.0, -1.5707, -1.57, 3.14];
        let goal = [
            -0.5967475061264721,
            -0.7665678720674942,
            1.373208815745217,
            -2.184912337240673,
            -1.563569777871108,
            0.1145459363691259,
        ];
        let defaults = RrtConfig { seed: 3, max_samples: 100_000, time_limit_s: f64::INFINITY, ..RrtConfig::default() };
        let off = RrtConfig { balance: false, dynamic_domain: None, ..defaults.clone() };
        for (config, expected) in [(off, (37, 17)), (defaults, (201, 9))] {
            match RrtConnect::new().plan(&config, &mut checker, &mut edges, &start, &goal, false) {
                RrtOutcome::Solved { path, samples } => assert_eq!((samples, path.len()), expected, "{config:?}"),
                failed => panic!("{failed:?}"),
            }
        }
    }

    /// Each way of choosing the tree and the samples solves the first cage problems of
    /// MotionBenchMaker UR5 on a sample budget, with edges that the certified check accepts.
    /// Each option changes the run, and each pays here, what they are for: balance draws
    /// fewer samples than strict alternation, and dynamic domain on top of it fewer still
    /// (15769, 18654 with dynamic domain alone, 7430 with balance alone, 1847 with both).
    #[test]
    fn balanced_and_dynamic_domain_growth_solve_the_cage() {
        let (dir, model, allowed) = mbm::bundled();
        let problems = mbm::load_problems(&dir, &model, Some("cage")).unwrap();
        let mut checker = CollisionChecker::new(model.clone(), Scene::default(), Some(&allowed));
        let mut edges = EdgeChecker::new(&model);
        let mut rrt = RrtConnect::new();
        let mut drawn = Vec::new();
        for balance in [false, true] {
            for dynamic_domain in [None, Some(DynamicDomain::default())] {
                let config = RrtConfig {
                    balance,
                    dynamic_domain,
                    // The trees' own edges are what this test checks as certified.
                    sampled_m: None,
                    max_samples: 50_000,
                    time_limit_s: f64::INFINITY,
                    ..RrtConfig::default()
                };
                let mut total = 0;
                for p in problems.iter().take(3) {
                    checker.set_scene(p.scene.clone());
                    let RrtOutcome::Solved { path, samples } =
                        rrt.plan(&config, &mut checker, &mut edges, &p.start, &p.goal, false)
                    else {
                        panic!("cage {} unsolved with balance {balance}, {dynamic_domain:?}", p.number)
                    };
                    assert_eq!((&path[0], &path[path.len() - 1]), (&p.start, &p.goal));
                    assert!(path.windows(2).all(|w| edges.is_free(&mut checker, &w[0], &w[1], false)));
                    total += samples;
                }
                drawn.push(total);
            }
        }
        let [neither, domain_only, balance_only, both] = drawn[..] else { unreachable!() };
        assert_ne!(domain_only, neither, "dynamic domain alone changes nothing: {drawn:?}");
        assert!(both < balance_only && balance_only < neither, "{drawn:?}");
    }
}
