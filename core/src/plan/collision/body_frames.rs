//! Forward kinematics for collision checking: the frames of the rigid bodies the joints move,
//! and the points fixed to them (sphere centres), base frame, metres.
//!
//! [`Kinematics`](crate::robot::Kinematics) poses every link with a quaternion chain, which
//! the scaler and the safety layer need. A collision probe needs much less: where the spheres
//! are and, for the certified edge check, how fast each joint moves them. Every link is rigidly
//! attached to the frame of the last joint that moves it (or to the base), so here a point of
//! a link is stored once in that joint's frame, fixed links folded in, and a probe computes
//! one rotation matrix per joint and one matrix-vector product per point. The results are
//! those of `Kinematics` up to rounding (the tests compare them). The same computation runs
//! for up to [`LANES`] configurations at once, one per vector lane, bit for bit the same
//! ([`BodyFrames::update_lanes`], [`BodyFrames::place_lanes`]).

use std::ops::Range;

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

use super::distance::Spheres;
use crate::plan::sin_cos::sin_cos;
use crate::robot::{JointKind, RobotModel};

/// Configurations decided at once by [`CollisionChecker::all_free`](super::CollisionChecker::all_free): one per vector lane, 8
/// as in VAMP (Thomason, Kingston & Kavraki, ICRA 2024), which checks a motion several
/// configurations at a time.
pub const LANES: usize = 8;

/// A point fixed to a link, stored in the frame it moves with.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Anchored {
    /// The joint whose frame carries the point, `None` for the base (then `local_m` is the
    /// point in the base frame).
    body: Option<usize>,
    local_m: Vector3<f64>,
}

/// Points fixed to the links as a structure of arrays, in runs carried by the same body, for
/// placing many at once ([`BodyFrames::place`]).
#[derive(Debug, Clone, Default)]
pub(crate) struct AnchoredSet {
    /// Consecutive points carried by the same joint frame (`None`: the base).
    runs: Vec<(Option<usize>, Range<usize>)>,
    /// The points in the frames that carry them, m, per axis.
    local_m: [Vec<f64>; 3],
}

impl AnchoredSet {
    pub fn new(points: &[Anchored]) -> Self {
        let mut runs: Vec<(Option<usize>, Range<usize>)> = Vec::new();
        for (i, p) in points.iter().enumerate() {
            match runs.last_mut() {
                Some((body, r)) if *body == p.body => r.end = i + 1,
                _ => runs.push((p.body, i..i + 1)),
            }
        }
        let axis = |k: usize| points.iter().map(|p| p.local_m[k]).collect();
        Self { runs, local_m: [axis(0), axis(1), axis(2)] }
    }
}

#[derive(Debug, Clone, Copy)]
struct JointStep {
    /// The joint frame that carries this joint's origin, `None` for the base.
    parent: Option<usize>,
    /// The joint's frame before its motion, in `parent`'s frame.
    rotation: Matrix3<f64>,
    translation_m: Vector3<f64>,
    axis: Vector3<f64>,
    kind: JointKind,
}

/// Frames of the bodies the joints move, as of the last [`update`](Self::update).
#[derive(Debug, Clone)]
pub(crate) struct BodyFrames {
    steps: Vec<JointStep>,
    /// Per link, where it is attached: its frame's origin and rotation in a body frame.
    links: Vec<(Option<usize>, Isometry3<f64>)>,
    rotation: Vec<Matrix3<f64>>,
    translation_m: Vec<Vector3<f64>>,
    /// Per joint, its axis and origin in the base frame, as structures of arrays for
    /// [`levers`](Self::levers).
    axis: [Vec<f64>; 3],
    origin_m: [Vec<f64>; 3],
    /// Per joint, 1 if it is revolute.
    revolute: Vec<bool>,
}

impl BodyFrames {
    pub fn new(model: &RobotModel) -> Self {
        let mut links: Vec<(Option<usize>, Isometry3<f64>)> = Vec::with_capacity(model.links.len());
        let mut steps = Vec::with_capacity(model.dof());
        for link in &model.links {
            let (parent, at_parent) = link.parent.map_or((None, Isometry3::identity()), |p| links[p]);
            links.push(match link.joint {
                None => (parent, at_parent * link.pre * link.post),
                Some(j) => {
                    let before = at_parent * link.pre;
                    debug_assert_eq!(j, steps.len(), "joints along the chain, in order");
                    steps.push(JointStep {
                        parent,
                        rotation: before.rotation.to_rotation_matrix().into_inner(),
                        translation_m: before.translation.vector,
                        axis: model.joints[j].axis.into_inner(),
                        kind: model.joints[j].kind,
                    });
                    (Some(j), link.post)
                }
            });
        }
        let dof = steps.len();
        Self {
            links,
            rotation: vec![Matrix3::identity(); dof],
            translation_m: vec![Vector3::zeros(); dof],
            axis: [vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]],
            origin_m: [vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]],
            revolute: model.joints.iter().map(|j| j.kind == JointKind::Revolute).collect(),
            steps,
        }
    }

    /// The point `p_m` of `link` (link frame).
    pub fn anchor(&self, link: usize, p_m: &Point3<f64>) -> Anchored {
        let (body, at) = &self.links[link];
        Anchored { body: *body, local_m: (at * p_m).coords }
    }

    /// Computes the joint frames at `q` (`q.len()` must be the model's dof).
    #[inline(always)]
    pub fn update(&mut self, q: &[f64]) {
        for (j, step) in self.steps.iter().enumerate() {
            let (rotation, translation_m) = match step.parent {
                Some(p) => {
                    (self.rotation[p] * step.rotation, self.rotation[p] * step.translation_m + self.translation_m[p])
                }
                None => (step.rotation, step.translation_m),
            };
            let axis = rotation * step.axis;
            // The joint's origin is its frame's: a rotation about the axis leaves it in place.
            for k in 0..3 {
                (self.axis[k][j], self.origin_m[k][j]) = (axis[k], translation_m[k]);
            }
            (self.rotation[j], self.translation_m[j]) = match step.kind {
                JointKind::Revolute => {
                    let (sin, cos) = sin_cos(q[j]);
                    (rotation * Matrix3::from_row_slice(&axis_rotation(&step.axis, sin, cos)), translation_m)
                }
                JointKind::Prismatic => (rotation, translation_m + axis * q[j]),
            };
        }
    }

    /// Where `point` is, base frame.
    #[inline]
    pub fn point(&self, point: &Anchored) -> Point3<f64> {
        Point3::from(match point.body {
            Some(j) => self.rotation[j] * point.local_m + self.translation_m[j],
            None => point.local_m,
        })
    }

    /// Where the points of `set` are, base frame, into `out`: bit for bit what
    /// [`point`](Self::point) gives one by one (the terms summed in the order of nalgebra's
    /// matrix-vector product), but a run of points of one body at a time, in loops the
    /// compiler vectorises.
    #[inline(always)]
    pub fn place(&self, set: &AnchoredSet, out: &mut Points) {
        let [lx, ly, lz] = &set.local_m;
        for (body, run) in &set.runs {
            let (lx, ly, lz) = (&lx[run.clone()], &ly[run.clone()], &lz[run.clone()]);
            let axes = [&mut out.x_m[run.clone()], &mut out.y_m[run.clone()], &mut out.z_m[run.clone()]];
            for (k, out) in axes.into_iter().enumerate() {
                let out = &mut out[..lx.len()];
                match body {
                    Some(j) => {
                        let (r, t) = (&self.rotation[*j], self.translation_m[*j][k]);
                        let (r0, r1, r2) = (r[(k, 0)], r[(k, 1)], r[(k, 2)]);
                        for i in 0..out.len() {
                            out[i] = r0 * lx[i] + r1 * ly[i] + r2 * lz[i] + t;
                        }
                    }
                    None => out.copy_from_slice([lx, ly, lz][k]),
                }
            }
        }
    }

    /// Per joint `j` and point `i` of `points` (base frame), the speed of the point per unit
    /// speed of the joint, into `out[j * n + i]` (`n` points): its distance to the joint's
    /// axis, 1 for a prismatic joint, 0 for the joints from `moved[i]` on, which do not move
    /// it. Joint by joint, one point per lane.
    #[inline(always)]
    pub fn levers(&self, points: &Points, moved: &[usize], out: &mut [f64]) {
        let n = moved.len();
        if n == 0 {
            return;
        }
        let (px, py, pz) = (&points.x_m[..n], &points.y_m[..n], &points.z_m[..n]);
        let ([ax, ay, az], [ox, oy, oz]) = (&self.axis, &self.origin_m);
        for (j, out) in out.chunks_exact_mut(n).take(self.revolute.len()).enumerate() {
            let (ax, ay, az, ox, oy, oz, revolute) = (ax[j], ay[j], az[j], ox[j], oy[j], oz[j], self.revolute[j]);
            // Term by term as nalgebra's `cross` and `norm`.
            for i in 0..n {
                let (rx, ry, rz) = (px[i] - ox, py[i] - oy, pz[i] - oz);
                let (cx, cy, cz) = (ay * rz - az * ry, az * rx - ax * rz, ax * ry - ay * rx);
                let lever = if revolute { (cx * cx + cy * cy + cz * cz).sqrt() } else { 1.0 };
                out[i] = if j < moved[i] { lever } else { 0.0 };
            }
        }
    }
}

/// The joint frames of [`LANES`] configurations, one per vector lane, as of the last
/// [`BodyFrames::update_lanes`]: per joint, the entries of its rotation (row by row) and of its
/// translation, base frame, m.
#[derive(Debug, Clone)]
pub(crate) struct LaneFrames {
    rotation: Vec<[[f64; LANES]; 9]>,
    translation_m: Vec<[[f64; LANES]; 3]>,
}

impl BodyFrames {
    /// Storage for [`update_lanes`](Self::update_lanes).
    pub fn lane_frames(&self) -> LaneFrames {
        let dof = self.steps.len();
        LaneFrames { rotation: vec![[[0.0; LANES]; 9]; dof], translation_m: vec![[[0.0; LANES]; 3]; dof] }
    }

    /// [`update`](Self::update) for up to [`LANES`] configurations at once, one after the other
    /// in `qs` (lanes past them repeat the first): bit for bit what `update` gives each, the
    /// same products summed in the same order as nalgebra's, but one entry for all lanes at a
    /// time, in loops the compiler vectorises.
    #[inline(always)]
    pub fn update_lanes(&self, qs: &[f64], out: &mut LaneFrames) {
        let dof = self.steps.len();
        let count = qs.len() / dof.max(1);
        debug_assert!((1..=LANES).contains(&count));
        for (j, step) in self.steps.iter().enumerate() {
            let (s, t) = (&step.rotation, &step.translation_m);
            let (mut r, mut tr) = ([[0.0; LANES]; 9], [[0.0; LANES]; 3]);
            match step.parent {
                Some(p) => {
                    let (rp, tp) = (&out.rotation[p], &out.translation_m[p]);
                    for i in 0..3 {
                        for k in 0..3 {
                            let (s0, s1, s2) = (s[(0, k)], s[(1, k)], s[(2, k)]);
                            for l in 0..LANES {
                                r[3 * i + k][l] = rp[3 * i][l] * s0 + rp[3 * i + 1][l] * s1 + rp[3 * i + 2][l] * s2;
                            }
                        }
                        for l in 0..LANES {
                            tr[i][l] =
                                rp[3 * i][l] * t[0] + rp[3 * i + 1][l] * t[1] + rp[3 * i + 2][l] * t[2] + tp[i][l];
                        }
                    }
                }
                None => {
                    for (e, r) in r.iter_mut().enumerate() {
                        r.fill(s[(e / 3, e % 3)]);
                    }
                    for (i, tr) in tr.iter_mut().enumerate() {
                        tr.fill(t[i]);
                    }
                }
            }
            match step.kind {
                JointKind::Revolute => {
                    // The angles gathered first, and their sines and cosines in a loop of their
                    // own: with no index to check and only the polynomial in it, it vectorises,
                    // which it did not beside the gather and the rotation's scattered stores.
                    let angle: [f64; LANES] = std::array::from_fn(|l| qs[if l < count { l * dof + j } else { j }]);
                    let (mut sin, mut cos) = ([0.0; LANES], [0.0; LANES]);
                    for l in 0..LANES {
                        (sin[l], cos[l]) = sin_cos(angle[l]);
                    }
                    let mut a = [[0.0; LANES]; 9];
                    for l in 0..LANES {
                        for (a, m) in a.iter_mut().zip(axis_rotation(&step.axis, sin[l], cos[l])) {
                            a[l] = m;
                        }
                    }
                    let rj = &mut out.rotation[j];
                    for i in 0..3 {
                        for k in 0..3 {
                            for l in 0..LANES {
                                rj[3 * i + k][l] = r[3 * i][l] * a[k][l]
                                    + r[3 * i + 1][l] * a[3 + k][l]
                                    + r[3 * i + 2][l] * a[6 + k][l];
                            }
                        }
                    }
                    out.translation_m[j] = tr;
                }
                JointKind::Prismatic => {
                    let x = &step.axis;
                    for (i, tr) in tr.iter_mut().enumerate() {
                        for l in 0..LANES {
                            let axis = r[3 * i][l] * x[0] + r[3 * i + 1][l] * x[1] + r[3 * i + 2][l] * x[2];
                            tr[l] += axis * qs[if l < count { l * dof + j } else { j }];
                        }
                    }
                    (out.rotation[j], out.translation_m[j]) = (r, tr);
                }
            }
        }
    }

    /// Where the points `only` of `set` are in each lane of `frames`, base frame, into `out`,
    /// point `i` of lane `l` at `[i * LANES + l]`: [`place`](Self::place) for every lane, and
    /// the rounding to `f32` of `to_parry_points`, bit for bit.
    #[inline(always)]
    pub fn place_lanes(&self, set: &AnchoredSet, frames: &LaneFrames, only: Range<usize>, out: &mut Spheres) {
        let [lx, ly, lz] = &set.local_m;
        for (body, run) in &set.runs {
            for i in run.start.max(only.start)..run.end.min(only.end) {
                let (px, py, pz) = (lx[i], ly[i], lz[i]);
                for (k, axis) in [&mut out.x, &mut out.y, &mut out.z].into_iter().enumerate() {
                    let to: &mut [f32; LANES] = (&mut axis[i * LANES..][..LANES]).try_into().expect("whole lanes");
                    match body {
                        Some(j) => {
                            let (r, t) = (&frames.rotation[*j], &frames.translation_m[*j][k]);
                            let (r0, r1, r2) = (&r[3 * k], &r[3 * k + 1], &r[3 * k + 2]);
                            for l in 0..LANES {
                                to[l] = (r0[l] * px + r1[l] * py + r2[l] * pz + t[l]) as f32;
                            }
                        }
                        None => to.fill([px, py, pz][k] as f32),
                    }
                }
            }
        }
    }
}

/// Points in the base frame, m, as a structure of arrays.
#[derive(Debug, Clone, Default)]
pub(crate) struct Points {
    pub x_m: Vec<f64>,
    pub y_m: Vec<f64>,
    pub z_m: Vec<f64>,
}

impl Points {
    pub fn zeros(n: usize) -> Self {
        Self { x_m: vec![0.0; n], y_m: vec![0.0; n], z_m: vec![0.0; n] }
    }
}

/// The rotation about the unit `axis` by the angle of sine `s` and cosine `c` (Rodrigues),
/// row by row.
#[inline(always)]
fn axis_rotation(axis: &Vector3<f64>, s: f64, c: f64) -> [f64; 9] {
    let k = 1.0 - c;
    let (x, y, z) = (axis.x, axis.y, axis.z);
    [
        c + x * x * k,
        x * y * k - z * s,
        x * z * k + y * s,
        y * x * k + z * s,
        c + y * y * k,
        y * z * k - x * s,
        z * x * k - y * s,
        z * y * k + x * s,
        c + z * z * k,
    ]
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::robot::{Kinematics, UrModel};

    /// Sphere centres and lever arms agree with `Kinematics` and its point Jacobian on random
    /// configurations, for a DH model (the UR10e) and a URDF one with fixed links (the MBM UR5
    /// with its gripper); points placed in runs are those placed one by one, bit for bit.
    #[test]
    fn points_and_levers_agree_with_the_kinematics() {
        let (_, ur5, _) = crate::plan::mbm::bundled();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for model in [UrModel::Ur10e.model(), ur5] {
            let (mut frames, mut kinematics) = (BodyFrames::new(&model), Kinematics::new(&model));
            let points: Vec<(usize, Point3<f64>)> = model
                .spheres()
                .map(|(link, s)| (link, s.centre_m))
                .chain((0..model.links.len()).map(|l| (l, Point3::new(0.1, -0.2, 0.3))))
                .collect();
            let set = AnchoredSet::new(&points.iter().map(|(link, p)| frames.anchor(*link, p)).collect::<Vec<_>>());
            let moved: Vec<usize> = points.iter().map(|&(link, _)| model.moved_by(link)).collect();
            let (mut placed, mut levers) = (Points::zeros(points.len()), vec![0.0; model.dof() * points.len()]);
            let mut jacobian = vec![Vector3::zeros(); model.dof()];
            for _ in 0..500 {
                let q: Vec<f64> =
                    model.joints.iter().map(|j| rng.random_range(j.limits.lower..=j.limits.upper)).collect();
                frames.update(&q);
                kinematics.update(&model, &q);
                frames.place(&set, &mut placed);
                frames.levers(&placed, &moved, &mut levers);
                for (i, &(link, p)) in points.iter().enumerate() {
                    let here = frames.point(&frames.anchor(link, &p));
                    let run = [placed.x_m[i], placed.y_m[i], placed.z_m[i]];
                    assert_eq!(run.map(f64::to_bits), [here.x, here.y, here.z].map(f64::to_bits), "{i}");
                    let there = kinematics.pose(link) * p;
                    assert!((here - there).norm() < 1e-12, "{}: {here} vs {there}", model.links[link].name);
                    kinematics.point_jacobian(&model, link, &there, &mut jacobian);
                    for (j, column) in jacobian.iter().enumerate() {
                        let lever = levers[j * points.len() + i];
                        assert!((lever - column.norm()).abs() < 1e-12, "joint {j}: {lever} vs {}", column.norm());
                    }
                }
            }
        }
    }

    /// A revolute and a prismatic joint, each carrying a link, to reach both branches.
    const SLIDER: &str = r#"<robot name="s">
        <link name="a"/>
        <link name="b"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision></link>
        <link name="c"><collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.05"/></geometry></collision></link>
        <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.1" rpy="0.2 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
        <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/><origin xyz="0 0 0.4" rpy="0 0.3 0"/><axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" velocity="0.3" effort="1"/></joint>
    </robot>"#;

    /// The lane kinematics give, in every lane, bit for bit the sphere centres that `update`,
    /// `place` and `to_parry_points` give one configuration at a time, for 1 to `LANES`
    /// configurations (the lanes past them repeat the first), on the UR10e, the MBM UR5 and a
    /// model with a prismatic joint.
    #[test]
    fn lanes_place_every_configuration_as_one_by_one() {
        let (_, ur5, _) = crate::plan::mbm::bundled();
        let slider = crate::robot::parse_urdf(SLIDER, "s.urdf", &Default::default()).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        for model in [UrModel::Ur10e.model(), ur5, slider] {
            let mut frames = BodyFrames::new(&model);
            let points: Vec<Anchored> = model
                .spheres()
                .map(|(link, s)| frames.anchor(link, &s.centre_m))
                .chain((0..model.links.len()).map(|l| frames.anchor(l, &Point3::new(0.1, -0.2, 0.3))))
                .collect();
            let set = AnchoredSet::new(&points);
            let n = points.len();
            let (mut one, mut soa) = (Points::zeros(n), Spheres::new(vec![0.0; n]));
            let (mut lanes, mut out) = (frames.lane_frames(), Spheres::new(vec![0.0; n * LANES]));
            for _ in 0..300 {
                let count = rng.random_range(1..=LANES);
                let qs: Vec<f64> = (0..count)
                    .flat_map(|_| {
                        model
                            .joints
                            .iter()
                            .map(|j| rng.random_range(j.limits.lower..=j.limits.upper))
                            .collect::<Vec<_>>()
                    })
                    .collect();
                frames.update_lanes(&qs, &mut lanes);
                // In two parts, which place as one.
                let cut = rng.random_range(0..=n);
                frames.place_lanes(&set, &lanes, cut..n, &mut out);
                frames.place_lanes(&set, &lanes, 0..cut, &mut out);
                for lane in 0..LANES {
                    let from = if lane < count { lane } else { 0 };
                    frames.update(&qs[from * model.dof()..][..model.dof()]);
                    frames.place(&set, &mut one);
                    crate::plan::collision::scene::to_parry_points(&one, &mut soa);
                    for i in 0..n {
                        let got = [out.x[i * LANES + lane], out.y[i * LANES + lane], out.z[i * LANES + lane]];
                        assert_eq!(
                            got.map(f32::to_bits),
                            [soa.x[i], soa.y[i], soa.z[i]].map(f32::to_bits),
                            "{} point {i} lane {lane} of {count}",
                            model.name
                        );
                    }
                }
            }
        }
    }
}
