//! `hrc bench planner`: RRT-Connect on the MotionBenchMaker UR5 problems.

use serde::Serialize;

use super::Percentiles;
use crate::plan::mbm::{self, Problem};
use crate::plan::{CollisionChecker, Fallback, Planner, PlannerConfig, timing};

/// Figures of one family, or of all problems together.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyBench {
    pub family: String,
    pub problems: usize,
    /// Problems whose start and goal are within the limits and collision-free with the
    /// benchmark's own robot (`ur5_spherized.urdf`, `ur5.srdf`) and scene.
    pub valid: usize,
    /// Problems valid by the rules VAMP counted its published figures with
    /// ([`mbm::VampRules`]: its reading of the scene, the spheres and self-collision pairs of
    /// its UR5 code of the time); 608 of the 700 there.
    pub valid_vamp_rules: usize,
    pub solved: usize,
    /// Solved paths that failed the re-check by plain sampling.
    pub invalid_paths: usize,
    /// Planning (RRT-Connect) time of the valid problems, us; unsolved ones count at the time
    /// they gave up. With sampled checks while growing, the path it ends with is not yet
    /// certified (see [`Planner::plan`](crate::plan::Planner::plan)).
    pub planning_us: Percentiles,
    /// Shortcutting time of the solved problems, with the certification of the shortcut path,
    /// us.
    pub simplify_us: Percentiles,
    /// Planning and shortcutting together, the time to a certified shortened path, of the
    /// valid problems, us (unsolved ones: planning alone).
    pub total_us: Percentiles,
    /// Waypoints after shortcutting, median.
    pub waypoints_median: f64,
    /// Valid problems whose sampled shortcuts failed certification, so that the path found
    /// was shortcut again by certified checks ([`Fallback::Reshortcut`], and
    /// [`Fallback::Replanned`] too).
    pub reshortcut: usize,
    /// Valid problems planned again by certified checks because what the shortcut path kept
    /// of the trees failed certification ([`Fallback::Replanned`]).
    pub replanned: usize,
    /// Numbers of the valid problems left unsolved.
    pub unsolved: Vec<u32>,
    /// Total duration of the solved problems' trajectories, s, each way of timing them.
    pub duration_s_total: Durations,
    /// Blended trajectories that failed the re-check by plain sampling.
    pub invalid_trajectories: usize,
    /// Corners left without an arc (their arcs were not free): the trajectory stops there.
    pub sharp_corners: usize,
    /// Solved paths that blended timing could not time (none that move); their blended
    /// duration counts as 0 in `duration_s_total`.
    pub untimed: usize,
    /// Valid problems whose repeated runs (`repeat` of [`planner_mbm`]) did not all give the
    /// first run's path: only the time limit can make a seeded plan differ. Their times are
    /// those of the runs that agreed.
    pub repeat_mismatches: usize,
}

/// Durations of the same paths timed three ways, s.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Durations {
    /// A stop at every waypoint ([`timing::time_parametrize`]).
    pub rest_to_rest: f64,
    /// Through the waypoints ([`timing::blended`]), what the planner delivers.
    pub blended: f64,
    /// The time-optimal duration along the blended path at the same limits
    /// ([`timing::time_optimal_s`]).
    pub time_optimal: f64,
}

/// What `hrc bench planner` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlannerBench {
    pub all: FamilyBench,
    pub families: Vec<FamilyBench>,
}

#[derive(Default)]
struct Tally {
    problems: usize,
    valid: usize,
    valid_vamp_rules: usize,
    solved: usize,
    invalid_paths: usize,
    planning_us: Vec<f64>,
    simplify_us: Vec<f64>,
    total_us: Vec<f64>,
    waypoints: Vec<f64>,
    reshortcut: usize,
    replanned: usize,
    unsolved: Vec<u32>,
    durations: Durations,
    invalid_trajectories: usize,
    sharp_corners: usize,
    untimed: usize,
    repeat_mismatches: usize,
}

impl Tally {
    fn finish(mut self, family: String) -> FamilyBench {
        FamilyBench {
            family,
            problems: self.problems,
            valid: self.valid,
            valid_vamp_rules: self.valid_vamp_rules,
            solved: self.solved,
            invalid_paths: self.invalid_paths,
            planning_us: Percentiles::of(&mut self.planning_us),
            simplify_us: Percentiles::of(&mut self.simplify_us),
            total_us: Percentiles::of(&mut self.total_us),
            waypoints_median: Percentiles::of(&mut self.waypoints).median,
            reshortcut: self.reshortcut,
            replanned: self.replanned,
            unsolved: self.unsolved,
            duration_s_total: self.durations,
            invalid_trajectories: self.invalid_trajectories,
            sharp_corners: self.sharp_corners,
            untimed: self.untimed,
            repeat_mismatches: self.repeat_mismatches,
        }
    }
}

/// Plans every problem with `checker`'s robot (its scene replaced by each problem's), one
/// seed for all, counts the problems valid by `vamp`'s rules too, and re-checks every solved
/// path by plain sampling, configurations at most `recheck_m` of sphere travel apart. Each solved path is timed rest-to-rest and blended, the
/// blended trajectory re-checked the same way, and compared with the time-optimal duration
/// along its path. Each problem is planned `repeat` times (at least once), each from the same
/// state, and its wall times are those of the fastest run (the seeded plan is the same every
/// time, so the other figures are the first run's): on a machine that other work shares, a
/// single run's time measures that work as much as the planner. `progress` is called after
/// each family.
pub fn planner_mbm(
    problems: Vec<Problem>,
    checker: CollisionChecker,
    mut vamp: mbm::VampRules,
    config: PlannerConfig,
    recheck_m: f64,
    repeat: usize,
    mut progress: impl FnMut(&FamilyBench),
) -> PlannerBench {
    let mut planner = Planner::new(checker, config);
    let mut all = Tally::default();
    let mut families = Vec::new();
    let mut current: Option<(String, Tally)> = None;
    for p in problems {
        if current.as_ref().is_none_or(|(f, _)| *f != p.family) {
            if let Some((f, t)) = current.take() {
                families.push(t.finish(f));
                progress(&families[families.len() - 1]);
            }
            current = Some((p.family.clone(), Tally::default()));
        }
        let Some((_, tally)) = current.as_mut() else { continue };
        let vamp_valid = vamp.is_valid(&p);
        for t in [&mut *tally, &mut all] {
            t.problems += 1;
            t.valid_vamp_rules += usize::from(vamp_valid);
        }
        let mut runs = (0..repeat.max(1)).map(|_| {
            // The scene set afresh forgets what the last run left (the last hit).
            planner.checker.set_scene(p.scene.clone());
            planner.plan(&p.start, &p.goal, false)
        });
        // An invalid problem is an error of the query, which the benchmark counts, not fails on.
        let Some(Ok(mut planned)) = runs.next() else { continue };
        let mut mismatch = false;
        for again in runs {
            match again {
                Ok(a) if a.path == planned.path && a.fallback == planned.fallback => {
                    if a.planning_us + a.simplify_us < planned.planning_us + planned.simplify_us {
                        (planned.planning_us, planned.simplify_us) = (a.planning_us, a.simplify_us);
                    }
                }
                _ => mismatch = true,
            }
        }
        for t in [&mut *tally, &mut all] {
            t.repeat_mismatches += usize::from(mismatch);
            t.valid += 1;
            t.planning_us.push(planned.planning_us);
            t.total_us.push(planned.planning_us + planned.simplify_us);
            t.reshortcut += usize::from(planned.fallback != Fallback::Unneeded);
            t.replanned += usize::from(planned.fallback == Fallback::Replanned);
        }
        match &planned.path {
            None => {
                tally.unsolved.push(p.number);
                all.unsolved.push(p.number);
            }
            Some(path) => {
                let ok = planner.path_is_free(path, recheck_m, false);
                let model = planner.checker.model().clone();
                let rest = timing::time_parametrize(&model, path).map_or(0.0, |t| t.duration_s());
                let blended = planner.time_blended(path, false);
                let (duration, optimal, sharp, traj_ok) = match &blended {
                    None => (0.0, 0.0, 0, true),
                    Some(b) => (
                        b.trajectory.duration_s(),
                        timing::time_optimal_s(&model, &b.path).unwrap_or(0.0),
                        b.sharp_corners,
                        planner.trajectory_is_free(&b.trajectory, recheck_m, false),
                    ),
                };
                for t in [&mut *tally, &mut all] {
                    t.durations.rest_to_rest += rest;
                    t.durations.blended += duration;
                    t.durations.time_optimal += optimal;
                    t.sharp_corners += sharp;
                    t.untimed += usize::from(blended.is_none());
                    t.invalid_trajectories += usize::from(!traj_ok);
                    t.solved += 1;
                    t.invalid_paths += usize::from(!ok);
                    t.simplify_us.push(planned.simplify_us);
                    t.waypoints.push(path.len() as f64);
                }
            }
        }
    }
    if let Some((f, t)) = current.take() {
        families.push(t.finish(f));
        progress(&families[families.len() - 1]);
    }
    PlannerBench { all: all.finish("all".into()), families }
}
