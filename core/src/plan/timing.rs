//! Time parametrization of a joint-space path at the joint velocity and acceleration limits,
//! two ways ([`Timing`]).
//!
//! Blended ([`blended`]): the waypoints are joined by the certified straight segments with a
//! certified circular arc at each corner ([`BlendedPath`]), and the whole path is timed at
//! once by TOPP-RA ([`topp`](super::topp)), so the robot passes the corners without stopping.
//! TOPP-RA's `s(t)` is averaged over [`SMOOTHING_S`] (2 ms) first, which ramps its steps in
//! `s_ddot` (a bang-bang switch) and adds 2 ms to the duration. The trajectory is stored as
//! knots at [`KNOT_RATE_HZ`] with the exact `q(s(t))` and `q' s_dot` of that average, and the
//! mean acceleration over the half intervals around each knot, joined by the scaler's quintic
//! pieces. Continuity: the path is C1 in `s` and `s_dot(t)` is continuous and now has a
//! continuous derivative, so `q` and `q_dot` are continuous and `q_ddot` jumps only where a
//! line meets an arc (the centripetal term); between knots the quintic pieces smooth that. That is
//! what the scaler needs: it follows `q_des(s)` with `s_dot = alpha` (Eq. 2-3) and reads
//! `q'(s)` and `q''(s)` only as bounded quantities, and its own tracking is bounded by the
//! joint limits the trajectory respects. After building, the knots' trajectory is checked
//! against the limits at the exact peaks of its pieces ([`limit_use`]), and uniformly
//! slowed (time scaled by `k`, velocity by `1 / k`, acceleration by `1 / k^2`) if the
//! discretization overshot anywhere.
//!
//! Rest-to-rest ([`time_parametrize`], [`rest_knots`]): each segment is a rest-to-rest quintic (minimum-jerk) move along the straight line between
//! its waypoints, as long as the slowest joint needs: peak speed `15/8 |dq| / T`, peak
//! acceleration `10 / sqrt(3) |dq| / T^2`. The trajectory therefore stays exactly on the path
//! that was collision-checked, is C2 (it stops at every waypoint, so the pieces join at rest),
//! and never exceeds a limit. The cost is the stop at each waypoint, which shortcutting keeps
//! few; a blend through waypoints would leave the checked segments.

use super::blend::BlendedPath;
use super::{CollisionChecker, EdgeChecker, topp};
use crate::robot::RobotModel;
use crate::scale::{JointTrajectory, Knot};

/// How a path is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Timing {
    /// A stop at every waypoint, each segment a minimum-jerk move ([`time_parametrize`]).
    RestToRest,
    /// Through the waypoints without stopping ([`blended`]).
    #[default]
    Blended,
}

/// Largest distance of a blend from its corner, rad (joint-space Euclidean): the deviation
/// MoveIt's time-optimal parametrization uses by default (`path_tolerance` 0.1).
pub const BLEND_DEVIATION_RAD: f64 = 0.1;

/// TOPP-RA's grid spacing, rad of arc length.
pub const TOPP_GRID_RAD: f64 = 0.005;

/// The window over which TOPP-RA's profile is averaged before it is sampled into knots, s: its
/// steps in `s_ddot` become ramps, which the knots' C2 pieces follow without overshooting
/// them (a bang-bang switch of 8.5 rad/s^2 overshot by 1.5 rad/s^2, and the limit check then
/// slowed the whole trajectory). It adds this much to the duration.
pub const SMOOTHING_S: f64 = 2.0 / KNOT_RATE_HZ;

/// Knots per second of a blended trajectory: the control rate.
pub const KNOT_RATE_HZ: f64 = 500.0;

/// The share of the limits TOPP-RA is given (see [`blended`]).
pub const LIMIT_MARGIN: f64 = 0.98;

/// A blended trajectory and how it was made.
#[derive(Debug, Clone)]
pub struct Blended {
    pub trajectory: JointTrajectory,
    /// The knots `trajectory` interpolates, from `t = 0` (for a caller that appends them to
    /// a trajectory of its own, as Alg. 2 does).
    pub knots: Vec<Knot>,
    /// The geometric path the trajectory follows.
    pub path: BlendedPath,
    /// Corners whose arc was not free at any deviation tried: the trajectory stops there.
    pub sharp_corners: usize,
    /// The uniform time scale applied after the limit check (1 when none was needed).
    pub dilation: f64,
}

/// The model's limits per joint: velocity (rad/s) and acceleration (rad/s^2).
pub fn limits(model: &RobotModel) -> (Vec<f64>, Vec<f64>) {
    model.joints.iter().map(|j| (j.limits.velocity, j.limits.acceleration)).unzip()
}

/// `q_des(t)` through the waypoints of `path` (joined by free edges) without stopping at
/// them (see the module docs): arcs certified against `checker` (`dynamic`: with its human),
/// TOPP-RA at the model's limits. `None` when the path does not move.
pub fn blended(
    checker: &mut CollisionChecker,
    edges: &mut EdgeChecker,
    path: &[Vec<f64>],
    dynamic: bool,
) -> Option<Blended> {
    let (velocity, acceleration) = limits(checker.model());
    let (geometry, sharp_corners) = BlendedPath::new(path, BLEND_DEVIATION_RAD, checker, edges, dynamic);
    // TOPP-RA imposes the limits at its grid points only, and the knots' quintic pieces
    // smooth its acceleration steps: a margin keeps both within the limits almost always,
    // and the check below catches the rest.
    let margin = |l: &[f64]| l.iter().map(|x| x * LIMIT_MARGIN).collect::<Vec<f64>>();
    let profile = topp::parametrize(&geometry, &margin(&velocity), &margin(&acceleration), TOPP_GRID_RAD)?;
    let mut knots = sample_knots(&geometry, &profile, velocity.len());
    let mut trajectory = JointTrajectory::new(&knots).ok()?;
    // The peaks are exact; the margin covers the rounding of the scaled pieces.
    let dilation = match limit_use(&trajectory, &velocity, &acceleration) {
        worst if worst > 1.0 => worst * (1.0 + 1e-9),
        _ => 1.0,
    };
    if dilation > 1.0 {
        for k in &mut knots {
            k.t_s *= dilation;
            k.q_dot.iter_mut().for_each(|v| *v /= dilation);
            k.q_ddot.iter_mut().for_each(|v| *v /= dilation * dilation);
        }
        trajectory.dilate(dilation);
    }
    Some(Blended { trajectory, knots, path: geometry, sharp_corners, dilation })
}

/// The time-optimal duration along `path` at the model's limits, s: TOPP-RA on a grid eight
/// times finer than [`blended`]'s, without its limit check (the reference it is compared to).
pub fn time_optimal_s(model: &RobotModel, path: &BlendedPath) -> Option<f64> {
    let (velocity, acceleration) = limits(model);
    Some(topp::parametrize(path, &velocity, &acceleration, TOPP_GRID_RAD / 8.0)?.duration_s())
}

/// Knots at [`KNOT_RATE_HZ`] from `t = 0` and one at the end, with the exact position and
/// velocity of the path and the profile, and the mean acceleration over the half intervals
/// around each knot.
fn sample_knots(path: &BlendedPath, profile: &topp::Profile, dof: usize) -> Vec<Knot> {
    let duration = profile.duration_s() + SMOOTHING_S;
    let n = (duration * KNOT_RATE_HZ).floor() as usize;
    let mut times: Vec<f64> = (0..=n).map(|k| k as f64 / KNOT_RATE_HZ).collect();
    // The last knot is the end; one closer than a microsecond before it is dropped.
    while times.last().is_some_and(|&t| t > duration - 1e-6) {
        times.pop();
    }
    times.push(duration);
    let offsets: Vec<f64> = path
        .pieces
        .iter()
        .scan(0.0, |acc, p| {
            let at = *acc;
            *acc += p.length();
            Some(at)
        })
        .collect();
    let mut d1 = vec![0.0; dof];
    let mut eval = |t_s: f64, q: &mut [f64], q_dot: &mut [f64]| {
        let (s, s_dot) = profile.smoothed(t_s - 0.5 * SMOOTHING_S, SMOOTHING_S);
        let k = offsets.partition_point(|&o| o <= s).saturating_sub(1);
        path.pieces[k].eval((s - offsets[k]).min(path.pieces[k].length()), q, &mut d1, &mut []);
        for (v, d) in q_dot.iter_mut().zip(&d1) {
            *v = d * s_dot;
        }
    };
    // The half intervals' ends: the start, the midpoints between knots, the end. The exact
    // acceleration jumps between TOPP-RA's stages, and a one-sided value there would make the
    // quintic pieces overshoot it; a mean of values within the limits is within them.
    let bounds: Vec<f64> = std::iter::once(0.0)
        .chain(times.windows(2).map(|w| 0.5 * (w[0] + w[1])))
        .chain(std::iter::once(duration))
        .collect();
    // In one buffer: a vector per bound cost an allocation per knot.
    let mut bound_q_dot = vec![0.0; bounds.len() * dof];
    for (&t_s, q_dot) in bounds.iter().zip(bound_q_dot.chunks_exact_mut(dof.max(1))) {
        eval(t_s, &mut [], q_dot);
    }
    let bound = |k: usize| &bound_q_dot[k * dof..(k + 1) * dof];
    times
        .iter()
        .enumerate()
        .map(|(k, &t_s)| {
            let (mut q, mut q_dot) = (vec![0.0; dof], vec![0.0; dof]);
            eval(t_s, &mut q, &mut q_dot);
            let span = bounds[k + 1] - bounds[k];
            let q_ddot = bound(k).iter().zip(bound(k + 1)).map(|(a, b)| (b - a) / span).collect();
            Knot { t_s, q, q_dot, q_ddot }
        })
        .collect()
}

/// The largest of `|q_dot_j| / v_j` and `sqrt(|q_ddot_j| / a_j)` over `trajectory`, from the
/// exact peaks of each quintic piece ([`JointTrajectory::peak_abs_q_dot`],
/// [`JointTrajectory::peak_abs_q_ddot`]): the time scale that brings it within the limits.
///
/// A peak is found only where a cheap bound ([`JointTrajectory::q_ddot_bound`],
/// [`JointTrajectory::q_dot_bound`]) shows it could raise the result, so the result is the
/// same: on a trajectory at the limits in one joint at a time, most pieces are spared both.
pub fn limit_use(trajectory: &JointTrajectory, velocity: &[f64], acceleration: &[f64]) -> f64 {
    let mut worst: f64 = 0.0;
    for seg in 0..trajectory.segments() {
        for j in 0..velocity.len() {
            let bound = trajectory.q_ddot_bound(seg, j);
            // Division by a positive limit and the square root are monotone: a bound that
            // cannot raise `worst` means a peak below it cannot either.
            let a_peak = if (bound / acceleration[j]).sqrt() <= worst {
                bound
            } else {
                let peak = trajectory.peak_abs_q_ddot(seg, j);
                worst = worst.max((peak / acceleration[j]).sqrt());
                peak
            };
            if trajectory.q_dot_bound(seg, j, a_peak) > worst * velocity[j] {
                worst = worst.max(trajectory.peak_abs_q_dot(seg, j) / velocity[j]);
            }
        }
    }
    worst
}

/// Peak speed of a minimum-jerk move per unit of mean speed.
const PEAK_SPEED: f64 = 1.875;
/// Peak acceleration of a minimum-jerk move, in units of `|dq| / T^2`.
const PEAK_ACCELERATION: f64 = 5.773_502_691_896_258;

/// Shortest duration of a rest-to-rest quintic from `a` to `b` within the model's limits, s.
pub fn segment_duration_s(model: &RobotModel, a: &[f64], b: &[f64]) -> f64 {
    model
        .joints
        .iter()
        .zip(a.iter().zip(b))
        .map(|(j, (x, y))| {
            let d = (y - x).abs();
            (PEAK_SPEED * d / j.limits.velocity).max((PEAK_ACCELERATION * d / j.limits.acceleration).sqrt())
        })
        .fold(0.0, f64::max)
}

/// Knots at rest at every waypoint of `path`, the first at `t0_s`. Waypoints that coincide
/// (a zero-length segment) are merged.
pub fn rest_knots(model: &RobotModel, path: &[Vec<f64>], t0_s: f64) -> Vec<Knot> {
    let zero = vec![0.0; model.dof()];
    let mut knots: Vec<Knot> = Vec::with_capacity(path.len());
    let mut t = t0_s;
    for q in path {
        if let Some(last) = knots.last() {
            let dt = segment_duration_s(model, &last.q, q);
            if dt <= 0.0 {
                continue;
            }
            t += dt;
        }
        knots.push(Knot { t_s: t, q: q.clone(), q_dot: zero.clone(), q_ddot: zero.clone() });
    }
    knots
}

/// `q_des(t)` along `path` from `t = 0`, or `None` when the path does not move.
pub fn time_parametrize(model: &RobotModel, path: &[Vec<f64>]) -> Option<JointTrajectory> {
    let knots = rest_knots(model, path, 0.0);
    JointTrajectory::new(&knots).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::UrModel;

    /// Sparing pieces by their bounds changes nothing: on seeded random trajectories (random
    /// knots 2 ms apart, as the blended timing writes them, in three joints of different
    /// limits), `limit_use` is bit for bit the largest use found from every piece's exact
    /// peaks.
    #[test]
    fn limit_use_is_that_of_every_exact_peak() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        let (velocity, acceleration) = ([2.0, 3.0, 1.0], [10.0, 4.0, 20.0]);
        for case in 0..200 {
            let knots: Vec<Knot> = (0..rng.random_range(2..300))
                .map(|k| {
                    let mut draw = |scale: f64| (0..3).map(|_| rng.random_range(-scale..scale)).collect::<Vec<f64>>();
                    Knot { t_s: f64::from(k) / KNOT_RATE_HZ, q: draw(1.0), q_dot: draw(2.0), q_ddot: draw(15.0) }
                })
                .collect();
            let trajectory = JointTrajectory::new(&knots).unwrap();
            let exact = (0..trajectory.segments())
                .flat_map(|seg| (0..3).map(move |j| (seg, j)))
                .map(|(seg, j)| {
                    let a = (trajectory.peak_abs_q_ddot(seg, j) / acceleration[j]).sqrt();
                    a.max(trajectory.peak_abs_q_dot(seg, j) / velocity[j])
                })
                .fold(0.0, f64::max);
            assert_eq!(limit_use(&trajectory, &velocity, &acceleration).to_bits(), exact.to_bits(), "case {case}");
        }
    }

    #[test]
    fn limits_hold_and_the_path_is_followed() {
        let model = UrModel::Ur10e.model();
        let path = vec![
            vec![0.0; 6],
            vec![1.0, -0.5, 0.3, 0.0, 0.2, -2.0],
            vec![1.0, -0.5, 0.3, 0.0, 0.2, -2.0],
            vec![-0.5, 0.5, 0.0, 1.0, 0.0, 0.0],
        ];
        let traj = time_parametrize(&model, &path).unwrap();
        let knots = rest_knots(&model, &path, 0.0);
        assert_eq!(knots.len(), 3, "the repeated waypoint is merged");
        let (mut q, mut v, mut a) = (vec![0.0; 6], vec![0.0; 6], vec![0.0; 6]);
        let mut worst_v: f64 = 0.0;
        let mut worst_a: f64 = 0.0;
        let n = 20_000;
        for i in 0..=n {
            let t = traj.duration_s() * i as f64 / n as f64;
            traj.eval(t, &mut q, &mut v, &mut a);
            // On the segment between the knots around t.
            let seg = knots.windows(2).find(|w| t >= w[0].t_s && t <= w[1].t_s).unwrap();
            let (p0, p1) = (&seg[0].q, &seg[1].q);
            let lambda = (q[5] - p0[5]) / (p1[5] - p0[5]);
            for j in 0..6 {
                assert!((q[j] - (p0[j] + lambda * (p1[j] - p0[j]))).abs() < 1e-9, "off the straight segment");
                worst_v = worst_v.max(v[j].abs() / model.joints[j].limits.velocity);
                worst_a = worst_a.max(a[j].abs() / model.joints[j].limits.acceleration);
            }
        }
        assert!(worst_v <= 1.0 + 1e-9 && worst_a <= 1.0 + 1e-9, "speed use {worst_v}, acceleration use {worst_a}");
        // The slowest joint of each segment runs at one of its limits.
        assert!(worst_v.max(worst_a) > 0.999, "speed use {worst_v}, acceleration use {worst_a}");
    }

    /// Seeded random plans among random plates: every blended trajectory starts and ends at
    /// rest at the path's ends, respects the limits at every 500 Hz sample (and 8x finer), is
    /// free at configurations 1 mm of sphere travel apart, and is shorter than rest-to-rest.
    #[test]
    fn blended_trajectories_keep_the_limits_and_the_free_space() {
        use nalgebra::{Isometry3, Translation3, UnitQuaternion};
        use rand::{RngExt, SeedableRng};

        use crate::plan::{Planner, PlannerConfig, RrtConfig, Scene};
        let model = UrModel::Ur10e.model();
        let (velocity, acceleration) = limits(&model);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut timed, mut corners) = (0, 0);
        for case in 0..12 {
            let mut scene = Scene::default();
            for k in 0..8 {
                let (r, phi) = (rng.random_range(0.5..1.1), rng.random_range(-3.1..3.1f64));
                let at = Translation3::new(r * phi.cos(), r * phi.sin(), rng.random_range(-0.2..1.2));
                let rot =
                    UnitQuaternion::from_euler_angles(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0), 0.0);
                scene.push_box(format!("b{k}"), [0.4, 0.4, 0.01], &Isometry3::from_parts(at, rot));
            }
            let config = PlannerConfig {
                rrt: RrtConfig { seed: case, max_samples: 3000, time_limit_s: f64::INFINITY, ..RrtConfig::default() },
                ..PlannerConfig::default()
            };
            let mut planner = Planner::new(CollisionChecker::new(model.clone(), scene, None), config);
            let mut free_q = || loop {
                let q: Vec<f64> = (0..6).map(|_| rng.random_range(-3.0..3.0)).collect();
                if planner.checker.is_free(&q, false) {
                    break q;
                }
            };
            let (a, b) = (free_q(), free_q());
            let Some(path) = planner.plan(&a, &b, false).unwrap().path else { continue };
            let Some(blend) = blended(&mut planner.checker, &mut planner.edges, &path, false) else { continue };
            let rest = time_parametrize(&model, &path).unwrap();
            timed += 1;
            corners += path.len() - 2;
            let t = &blend.trajectory;
            assert!(t.duration_s() < rest.duration_s() || path.len() == 2, "case {case}");
            let (mut q, mut v, mut acc) = (vec![0.0; 6], vec![0.0; 6], vec![0.0; 6]);
            for (at, want) in [(0.0, &a), (t.duration_s(), &b)] {
                t.eval(at, &mut q, &mut v, &mut acc);
                assert!(super::super::joint_space::max_abs_diff(&q, want) < 1e-9, "case {case}: ends");
                assert!(v.iter().all(|x| x.abs() < 1e-9), "case {case}: at rest at {at} s: {v:?}");
            }
            let n = (t.duration_s() * KNOT_RATE_HZ * 8.0).ceil() as usize;
            for i in 0..=n {
                t.eval(t.duration_s() * i as f64 / n as f64, &mut q, &mut v, &mut acc);
                for j in 0..6 {
                    assert!(v[j].abs() <= velocity[j] * (1.0 + 1e-9), "case {case}: joint {j} speed {}", v[j]);
                    assert!(acc[j].abs() <= acceleration[j] * (1.0 + 1e-9), "case {case}: joint {j} acc {}", acc[j]);
                }
            }
            assert!(planner.trajectory_is_free(t, 1e-3, false), "case {case}: the blended trajectory collides");
        }
        assert!(timed >= 8 && corners >= 4, "{timed} timed, {corners} corners");
    }

    /// A box placed on the corner's inside, where the arc would cut: the arc is shrunk or the
    /// corner left sharp, and the trajectory stays free.
    #[test]
    fn an_arc_that_would_hit_an_obstacle_is_not_taken() {
        use nalgebra::{Isometry3, Translation3};

        use crate::plan::{Planner, PlannerConfig, Scene};
        let model = UrModel::Ur10e.model();
        // The arm stretched out and turned about the base, then raised about the shoulder: the
        // arc moves the wrist by several centimetres away from both segments' sweeps.
        let path = vec![
            vec![0.0, -0.5, 0.0, -1.57, -1.57, 0.0],
            vec![1.2, -0.5, 0.0, -1.57, -1.57, 0.0],
            vec![1.2, 0.4, 0.0, -1.57, -1.57, 0.0],
        ];
        let free_path = |planner: &mut Planner| {
            path.windows(2).all(|w| planner.edges.is_free(&mut planner.checker, &w[0], &w[1], false))
        };
        // The flange's position on the arc's deepest point, where the box goes.
        let mut probe =
            Planner::new(CollisionChecker::new(model.clone(), Scene::default(), None), PlannerConfig::default());
        let (open, _) = BlendedPath::new(&path, BLEND_DEVIATION_RAD, &mut probe.checker, &mut probe.edges, false);
        let arc = &open.pieces[1];
        let mut q = vec![0.0; 6];
        arc.eval(arc.length() / 2.0, &mut q, &mut [], &mut []);
        // A small box just inside a sphere's surface at its place on the arc, on the side away
        // from where it is at the corner (the inside of the turn), for the first sphere where
        // that leaves the corner's segments free.
        let at_arc = crate::plan::collision::tests::sphere_world(&model, &q);
        let at_corner = crate::plan::collision::tests::sphere_world(&model, &path[1]);
        let mut planner = at_arc
            .iter()
            .zip(&at_corner)
            .find_map(|((_, c, r), (_, c0, _))| {
                let inside = c + (c - c0).normalize() * (r - 0.003);
                let mut scene = Scene::default();
                let pose = Isometry3::from_parts(Translation3::from(inside.coords), Default::default());
                scene.push_box("in the arc", [0.005, 0.005, 0.005], &pose);
                let mut planner =
                    Planner::new(CollisionChecker::new(model.clone(), scene, None), PlannerConfig::default());
                free_path(&mut planner).then_some(planner)
            })
            .expect("a box on the arc off the segments");
        let blend = blended(&mut planner.checker, &mut planner.edges, &path, false).unwrap();
        assert_ne!(blend.path.pieces[1], *arc, "the open arc is not kept");
        assert!(planner.trajectory_is_free(&blend.trajectory, 1e-3, false));
    }
}
