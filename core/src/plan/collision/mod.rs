//! Collision checking of a configuration: the robot's spheres against the static scene
//! (`parry3d` point queries), against each other (the link pairs not disabled by the SRDF), and
//! against the human cells of the latest map with the clearance `d_adm` of Eq. 1.

use std::fmt;

use parry3d::math::Vector;

use crate::robot::RobotModel;

mod body_frames;
pub mod distance;
pub mod human;
pub mod primitive;
pub mod scene;
mod self_collision;

pub use self::body_frames::LANES;
use self::body_frames::{Anchored, AnchoredSet, BodyFrames, LaneFrames, Points};
use self::distance::Spheres;
use self::human::HumanObstacles;
use self::scene::{Scene, to_parry_points};
use self::self_collision::{BodyBoxes, SelfPairs, gap};
use super::AllowedPairs;

/// What a configuration collides with.
#[derive(Debug, Clone, PartialEq)]
pub enum Contact {
    Scene { link: String, object: String },
    SelfCollision { link_a: String, link_b: String },
    Human { link: String, cell_m: [f64; 3] },
}

impl fmt::Display for Contact {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Contact::Scene { link, object } => write!(f, "link {link} hits scene object {object:?}"),
            Contact::SelfCollision { link_a, link_b } => write!(f, "link {link_a} hits link {link_b}"),
            Contact::Human { link, cell_m: [x, y, z] } => {
                write!(f, "link {link} is closer than d_adm to the human cell at ({x:.3}, {y:.3}, {z:.3}) m")
            }
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Hit {
    Scene { sphere: usize, obstacle: usize },
    SelfCollision { a: usize, b: usize },
    Human { sphere: usize, cell: Vector },
}

#[derive(Debug, Clone, Copy)]
struct BodySphere {
    link: usize,
    radius_m: f32,
}

/// Checks configurations of one robot in one scene. Not shared between threads: it keeps the
/// kinematics and sphere buffers of the last query, so a check allocates nothing.
#[derive(Debug, Clone)]
pub struct CollisionChecker {
    model: RobotModel,
    frames: BodyFrames,
    scene: Scene,
    human: HumanObstacles,
    spheres: Vec<BodySphere>,
    /// Sphere centres of the last probe, base frame, as a structure of arrays (`f32`, as parry
    /// takes them), rounded from `centres_m`.
    soa: Spheres,
    /// The sphere centres in the frames that carry them, for placing them all at once.
    anchored: AnchoredSet,
    /// Per sphere, the number of joints that move it.
    moved: Vec<usize>,
    /// The sphere centres of the last probe, base frame, `f64`.
    centres_m: Points,
    /// Per sphere, a buffer for [`Scene::clearances`].
    scratch: Vec<f32>,
    /// What the last probe in collision hit: the likeliest to be hit by the next (probes
    /// follow each other along edges), so it is tested before anything else.
    last_hit: Option<Hit>,
    /// Sphere pairs checked for self-collision.
    self_pairs: SelfPairs,
    /// Ranges of `spheres` that move together (the links between two joints), each tested
    /// against the scene as one box first.
    bodies: Vec<std::ops::Range<usize>>,
    /// Per body, the bounding box of its spheres at the last probe, grown by its cap.
    body_boxes: Vec<([f32; 3], [f32; 3])>,
    /// Obstacles near the body being probed.
    candidates: Vec<u32>,
    /// The clearance slots of the last probe (see [`probe_spheres`](Self::probe_spheres)).
    clearances: Vec<f32>,
    /// Per sphere and joint, the lever arm (speed per unit joint speed) of the last probe
    /// that asked for them.
    levers: Vec<f64>,
    always_in_contact: Vec<(String, String)>,
    /// The sphere centres of the configurations of the last [`all_free`](Self::all_free),
    /// sphere by sphere, [`LANES`] configurations each (`[s * LANES + lane]`), radii repeated;
    /// when the scene refused them, only those of the bodies tested by then.
    lanes: Spheres,
    /// The joint frames of those configurations.
    lane_frames: LaneFrames,
    /// Per sphere and lane, buffers for [`Scene::clearances`].
    lane_scratch: Vec<f32>,
    lane_clearances: Vec<f32>,
}

/// Which sphere centres a check reads: those of one configuration (the last probe) or those
/// of up to [`LANES`] configurations (the last [`CollisionChecker::all_free`]).
#[derive(Debug, Clone, Copy)]
enum Centres {
    Probe,
    Lanes,
}

/// Random configurations that decide which link pairs are in contact by construction.
pub const ALWAYS_SAMPLES: usize = 1000;

/// Runs of spheres whose links the same joints move (in a chain, the links between two
/// joints): they stay close together, so one box around them prunes the scene well for all.
fn bodies(model: &RobotModel, spheres: &[BodySphere]) -> Vec<std::ops::Range<usize>> {
    let mut out: Vec<std::ops::Range<usize>> = Vec::new();
    for (i, s) in spheres.iter().enumerate() {
        match out.last_mut() {
            Some(r) if model.moved_by(spheres[r.start].link) == model.moved_by(s.link) => r.end = i + 1,
            _ => out.push(i..i + 1),
        }
    }
    out
}

fn link_pair(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

/// Link pairs (among `pairs` of spheres, whose centres are `anchors`) that overlap in every one
/// of `ALWAYS_SAMPLES` random configurations drawn uniformly in the joint limits from a fixed
/// seed.
fn links_always_in_contact(
    model: &RobotModel,
    frames: &mut BodyFrames,
    spheres: &[BodySphere],
    anchors: &[Anchored],
    pairs: &[(u32, u32)],
) -> Vec<(usize, usize)> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5e1f);
    let mut candidates: Option<std::collections::BTreeSet<(usize, usize)>> = None;
    let mut q = vec![0.0; model.dof()];
    for _ in 0..ALWAYS_SAMPLES {
        for (v, j) in q.iter_mut().zip(&model.joints) {
            *v = rng.random_range(j.limits.lower..=j.limits.upper);
        }
        frames.update(&q);
        let world: Vec<_> = anchors.iter().map(|a| frames.point(a)).collect();
        let touching: std::collections::BTreeSet<(usize, usize)> = pairs
            .iter()
            .filter(|&&(a, b)| {
                let (a, b) = (a as usize, b as usize);
                (world[a] - world[b]).norm() < f64::from(spheres[a].radius_m + spheres[b].radius_m)
            })
            .map(|&(a, b)| link_pair(spheres[a as usize].link, spheres[b as usize].link))
            .collect();
        let next = match candidates {
            None => touching,
            Some(c) => c.intersection(&touching).copied().collect(),
        };
        if next.is_empty() {
            return Vec::new();
        }
        candidates = Some(next);
    }
    candidates.unwrap_or_default().into_iter().collect()
}

impl CollisionChecker {
    /// A checker for `model` in `scene`. Self-collision is checked between the spheres of every
    /// pair of distinct links that `allowed` does not disable, except pairs whose spheres
    /// overlap in every one of [`ALWAYS_SAMPLES`] seeded random configurations: those touch by
    /// construction of the sphere cover (the spherized UR5's wrist_2_link and fts_robotside
    /// do), which is what MoveIt's setup assistant disables as "Always" for meshes; they are
    /// listed by [`always_in_contact`](Self::always_in_contact). With no SRDF (`None`)
    /// self-collision is not checked at all, since a generic model does not say which links may
    /// touch.
    pub fn new(model: RobotModel, scene: Scene, allowed: Option<&AllowedPairs>) -> Self {
        let mut frames = BodyFrames::new(&model);
        let spheres: Vec<BodySphere> =
            model.spheres().map(|(link, s)| BodySphere { link, radius_m: s.radius_m as f32 }).collect();
        let anchors: Vec<Anchored> = model.spheres().map(|(link, s)| frames.anchor(link, &s.centre_m)).collect();
        let mut self_pairs = Vec::new();
        let mut always = Vec::new();
        if let Some(allowed) = allowed {
            for (i, a) in spheres.iter().enumerate() {
                for (j, b) in spheres.iter().enumerate().skip(i + 1) {
                    if a.link != b.link && !allowed.contains(&model.links[a.link].name, &model.links[b.link].name) {
                        self_pairs.push((i as u32, j as u32));
                    }
                }
            }
            always = links_always_in_contact(&model, &mut frames, &spheres, &anchors, &self_pairs);
            self_pairs
                .retain(|&(a, b)| !always.contains(&link_pair(spheres[a as usize].link, spheres[b as usize].link)));
        }
        let always_in_contact =
            always.iter().map(|&(a, b)| (model.links[a].name.clone(), model.links[b].name.clone())).collect();
        let link_of: Vec<usize> = spheres.iter().map(|s| s.link).collect();
        let level_of: Vec<usize> = spheres.iter().map(|s| model.moved_by(s.link)).collect();
        let bodies = bodies(&model, &spheres);
        let lane_frames = frames.lane_frames();
        Self {
            frames,
            soa: Spheres::new(spheres.iter().map(|s| s.radius_m).collect()),
            anchored: AnchoredSet::new(&anchors),
            centres_m: Points::zeros(spheres.len()),
            scratch: vec![0.0; spheres.len()],
            last_hit: None,
            self_pairs: SelfPairs::new(self_pairs, &link_of, &level_of, &bodies),
            moved: level_of,
            body_boxes: vec![([0.0; 3], [0.0; 3]); bodies.len()],
            bodies,
            candidates: Vec::new(),
            clearances: vec![0.0; spheres.len() * model.dof().max(1)],
            levers: vec![0.0; spheres.len() * model.dof()],
            model,
            scene,
            human: HumanObstacles::empty(),
            lane_frames,
            lanes: Spheres::new(spheres.iter().flat_map(|s| [s.radius_m; LANES]).collect()),
            lane_scratch: vec![0.0; spheres.len() * LANES],
            lane_clearances: vec![0.0; spheres.len() * LANES],
            spheres,
            always_in_contact,
        }
    }

    /// Link pairs left out of self-collision because their spheres always overlap.
    pub fn always_in_contact(&self) -> &[(String, String)] {
        &self.always_in_contact
    }

    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Replaces the static scene (the self-collision pairs stay as they were derived).
    pub fn set_scene(&mut self, scene: Scene) {
        // The last hit names an obstacle of the old scene.
        self.last_hit = None;
        self.scene = scene;
    }

    /// Replaces the dynamic obstacles (the human of the latest map).
    pub fn set_human(&mut self, human: HumanObstacles) {
        self.human = human;
    }

    /// Whether `q` is collision-free (scene, self and, if `dynamic`, the human). Touching is
    /// not a collision. Compiled for AVX2 where the processor has it, as
    /// [`all_free`](Self::all_free) is: the same bits, twice as wide.
    #[allow(unsafe_code)]
    pub fn is_free(&mut self, q: &[f64], dynamic: bool) -> bool {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, checked just above.
            return unsafe { self.probe_avx2(q, dynamic, 0.0) }.is_ok();
        }
        self.probe(q, dynamic, 0.0).is_ok()
    }

    /// [`probe`](Self::probe) compiled for AVX2, the kernels it calls inlined (they are
    /// `#[inline(always)]` so that they take the wider instructions too).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn probe_avx2(&mut self, q: &[f64], dynamic: bool, cap_m: f32) -> Result<(), Hit> {
        self.probe(q, dynamic, cap_m)
    }

    /// [`probe_spheres_here`](Self::probe_spheres_here) compiled for AVX2, as
    /// [`probe_avx2`](Self::probe_avx2).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn probe_spheres_avx2(&mut self, q: &[f64], dynamic: bool, cap_m: f64) -> bool {
        self.probe_spheres_here(q, dynamic, cap_m)
    }

    /// What `q` collides with, if anything, named for a person.
    pub fn contact(&mut self, q: &[f64], dynamic: bool) -> Option<Contact> {
        // What is named must not depend on the queries before.
        self.last_hit = None;
        let hit = self.probe(q, dynamic, 0.0).err()?;
        let link = |s: usize| self.model.links[self.spheres[s].link].name.clone();
        Some(match hit {
            Hit::Scene { sphere, obstacle } => {
                Contact::Scene { link: link(sphere), object: self.scene.obstacles()[obstacle].id.clone() }
            }
            Hit::SelfCollision { a, b } => Contact::SelfCollision { link_a: link(a), link_b: link(b) },
            Hit::Human { sphere, cell } => {
                Contact::Human { link: link(sphere), cell_m: [f64::from(cell.x), f64::from(cell.y), f64::from(cell.z)] }
            }
        })
    }

    /// Whether every configuration of `qs` is free: at most [`LANES`] of them, one after the
    /// other (`qs.len()` a multiple of the dof). Each is decided as [`is_free`](Self::is_free)
    /// decides it (the same tests, term by term), but all at once: the scene's candidates are
    /// found once per body for all lanes, and each sphere-primitive and sphere-pair test runs
    /// over the lanes in one vector loop. Says nothing of which is in collision, so it costs
    /// the most when the first would have been.
    ///
    /// On an x86-64 processor with AVX2 the loops run four `f64` or eight `f32` lanes per
    /// instruction instead of the baseline's two or four (the build targets the baseline, so
    /// the wider code is chosen at run time). Both give the same bits: AVX2 adds width, and
    /// no fused multiply-add is enabled that could round differently.
    // The one unsafe call: the AVX2 code may only run where the processor has AVX2, which is
    // checked just before.
    #[allow(unsafe_code)]
    pub fn all_free(&mut self, qs: &[f64], dynamic: bool) -> bool {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, checked just above.
            return unsafe { self.all_free_avx2(qs, dynamic) };
        }
        self.all_free_here(qs, dynamic)
    }

    /// [`all_free_here`](Self::all_free_here) compiled for AVX2, the kernels it calls inlined
    /// (they are `#[inline(always)]` so that they take the wider instructions too).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn all_free_avx2(&mut self, qs: &[f64], dynamic: bool) -> bool {
        self.all_free_here(qs, dynamic)
    }

    /// [`all_free`](Self::all_free) for any processor.
    #[inline(always)]
    fn all_free_here(&mut self, qs: &[f64], dynamic: bool) -> bool {
        let dof = self.model.dof();
        let count = qs.len() / dof.max(1);
        assert!((1..=LANES).contains(&count) && qs.len() == count * dof, "1 to {LANES} configurations");
        self.frames.update_lanes(qs, &mut self.lane_frames);
        // Each body placed just before its scene test, the last of the chain first: a batch
        // that hits the scene is refused without placing the bodies not tested yet, and the
        // links far along the chain, which sweep the most space, hit the most.
        for b in (0..self.bodies.len()).rev() {
            self.frames.place_lanes(&self.anchored, &self.lane_frames, self.bodies[b].clone(), &mut self.lanes);
            if self.body_clearances(b, Centres::Lanes, 0.0).is_err() {
                return false;
            }
        }
        let boxes = BodyBoxes { boxes: &self.body_boxes, grown_m: 0.0 };
        if !self.self_pairs.is_empty() && self.self_pairs.any_overlap_in_lanes(&self.lanes, &boxes) {
            return false;
        }
        if dynamic && !self.human.is_empty() {
            // Body by body, by the boxes of their spheres found for the scene: most stand far
            // from the human, and each of their spheres would be found so one by one.
            for (own, &(lo, hi)) in self.bodies.iter().zip(&self.body_boxes) {
                if self.human.keeps_box_away(lo, hi) {
                    continue;
                }
                // A loop, not `any`: a closure would not take the caller's AVX2.
                for i in own.start * LANES..own.end * LANES {
                    if self.human.sphere_clearance(self.lanes.centre(i), self.lanes.radius_m[i], 0.0).is_err() {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// The clearance slots of the last probe that found no collision (see
    /// [`probe_spheres`](Self::probe_spheres)): one clearance per sphere for each level
    /// `k` in `0..dof`, slot after slot (`[k * sphere_count + s]`).
    pub fn sphere_clearances(&self) -> &[f32] {
        &self.clearances
    }

    /// Number of spheres (the length of one slot of
    /// [`sphere_clearances`](Self::sphere_clearances)).
    pub fn sphere_count(&self) -> usize {
        self.spheres.len()
    }

    /// Measures the clearances at `q`, capped at `cap_m`, into
    /// [`sphere_clearances`](Self::sphere_clearances). Slot `k` of sphere `s` bounds what
    /// may come closer to `s` when only joints `k..` move, in the frame of the links the
    /// first `k` joints move: slot 0 holds the gap to the nearest obstacle, to the human
    /// beyond `d_adm` if `dynamic`, and to the spheres of the links no joint moves that `s`
    /// may not touch; slot `k > 0` the gap to the spheres moved by exactly the first `k`
    /// joints that `s` may not touch, when more joints move `s` (a pair moved by the same
    /// joints keeps its gap and books none; see `self_collision`). Whether `q` is free.
    /// Compiled for AVX2 where the processor has it, as [`is_free`](Self::is_free) is.
    #[allow(unsafe_code)]
    pub fn probe_spheres(&mut self, q: &[f64], dynamic: bool, cap_m: f64) -> bool {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, checked just above.
            return unsafe { self.probe_spheres_avx2(q, dynamic, cap_m) };
        }
        self.probe_spheres_here(q, dynamic, cap_m)
    }

    /// [`probe_spheres`](Self::probe_spheres) for any processor.
    #[inline(always)]
    fn probe_spheres_here(&mut self, q: &[f64], dynamic: bool, cap_m: f64) -> bool {
        // The slots past the first hold self-collision gaps only, which only the pairs of
        // different levels lower: filled here, not on every probe of `is_free`, which reads
        // no clearances and is by far the most frequent.
        let n = self.spheres.len();
        self.clearances[n..].fill(cap_m as f32);
        let free = self.probe(q, dynamic, cap_m as f32).is_ok();
        if free {
            self.frames.levers(&self.centres_m, &self.moved, &mut self.levers);
        }
        free
    }

    /// Per joint (rows, `[j * sphere_count + s]`) and sphere, the speed of the sphere's centre
    /// per unit speed of the joint at the last configuration
    /// [`probe_spheres`](Self::probe_spheres) found free: its distance to the joint's axis (1
    /// for a prismatic joint).
    pub fn sphere_levers(&self) -> &[f64] {
        &self.levers
    }

    /// The sphere centres of the last probe, base frame, m (the `f64` values the clearances
    /// were measured from, before their rounding to `f32`).
    pub(crate) fn sphere_centres_m(&self) -> &Points {
        &self.centres_m
    }

    #[inline(always)]
    fn probe(&mut self, q: &[f64], dynamic: bool, cap_m: f32) -> Result<(), Hit> {
        self.frames.update(q);
        self.frames.place(&self.anchored, &mut self.centres_m);
        to_parry_points(&self.centres_m, &mut self.soa);
        if let Some(hit) = self.last_hit
            && self.hits_again(hit, dynamic)
        {
            return Err(hit);
        }
        let measured = self.measure(dynamic, cap_m);
        if let Err(hit) = measured {
            self.last_hit = Some(hit);
        }
        measured
    }

    /// Whether `hit`, found by an earlier probe, is a collision at the current centres too, by
    /// the same test [`measure`](Self::measure) makes.
    #[inline(always)]
    fn hits_again(&mut self, hit: Hit, dynamic: bool) -> bool {
        match hit {
            Hit::Scene { sphere, obstacle } => self
                .scene
                .clearances(
                    self.soa.view(sphere..sphere + 1),
                    0.0,
                    &[obstacle as u32],
                    &mut self.scratch[sphere..sphere + 1],
                    &mut self.clearances[sphere..sphere + 1],
                )
                .is_err(),
            Hit::SelfCollision { a, b } => gap(&self.soa, a, b) < 0.0,
            Hit::Human { sphere, .. } => {
                dynamic
                    && self.human.sphere_clearance(self.soa.centre(sphere), self.spheres[sphere].radius_m, 0.0).is_err()
            }
        }
    }

    /// The scene's part of a probe, for the centres of the last probe or of the last lanes:
    /// per body, the box of its spheres grown by `cap_m` (into `body_boxes`), then the
    /// clearances to the obstacles whose boxes overlap it, capped at `cap_m` (an obstacle
    /// outside cannot lower them below the cap). Or the first penetration, as (index into
    /// those centres, obstacle).
    #[inline(always)]
    fn scene_clearances(&mut self, centres: Centres, cap_m: f32) -> Result<(), (usize, usize)> {
        // A loop, not `try_for_each`: a closure would not take the caller's AVX2.
        for b in 0..self.bodies.len() {
            self.body_clearances(b, centres, cap_m)?;
        }
        Ok(())
    }

    /// [`scene_clearances`](Self::scene_clearances) of body `b` alone.
    #[inline(always)]
    fn body_clearances(&mut self, b: usize, centres: Centres, cap_m: f32) -> Result<(), (usize, usize)> {
        let (per, spheres, scratch, out) = match centres {
            Centres::Probe => (1, &self.soa, &mut self.scratch, &mut self.clearances),
            Centres::Lanes => (LANES, &self.lanes, &mut self.lane_scratch, &mut self.lane_clearances),
        };
        let own = self.bodies[b].start * per..self.bodies[b].end * per;
        let (lo, hi) = spheres.view(own.clone()).bounds(cap_m);
        self.body_boxes[b] = (lo, hi);
        self.candidates.clear();
        self.scene.overlapping(lo, hi, &mut self.candidates);
        self.scene
            .clearances(
                spheres.view(own.clone()),
                cap_m,
                &self.candidates,
                &mut scratch[own.clone()],
                &mut out[own.clone()],
            )
            .map_err(|(i, obstacle)| (own.start + i, obstacle))
    }

    /// The clearances of the current centres (see [`probe_spheres`](Self::probe_spheres)), or
    /// the first collision.
    #[inline(always)]
    fn measure(&mut self, dynamic: bool, cap_m: f32) -> Result<(), Hit> {
        self.scene_clearances(Centres::Probe, cap_m).map_err(|(sphere, obstacle)| Hit::Scene { sphere, obstacle })?;
        if !self.self_pairs.is_empty() {
            // With no clearances to measure (`cap_m` 0) only an overlap matters.
            let boxes = BodyBoxes { boxes: &self.body_boxes, grown_m: cap_m };
            let overlap = if cap_m > 0.0 {
                self.self_pairs.lower_clearances(&self.soa, &boxes, cap_m, &mut self.clearances).err()
            } else {
                self.self_pairs.first_overlap(&self.soa, &boxes)
            };
            if let Some((a, b)) = overlap {
                return Err(Hit::SelfCollision { a, b });
            }
        }
        if dynamic && !self.human.is_empty() {
            // As in `all_free`, body by body: a body kept away by its box, grown by the cap,
            // holds spheres whose clearances the human leaves as they are.
            for (own, &(lo, hi)) in self.bodies.iter().zip(&self.body_boxes) {
                if self.human.keeps_box_away(lo, hi) {
                    continue;
                }
                for i in own.clone() {
                    let c = self
                        .human
                        .sphere_clearance(self.soa.centre(i), self.spheres[i].radius_m, self.clearances[i])
                        .map_err(|cell| Hit::Human { sphere: i, cell })?;
                    self.clearances[i] = self.clearances[i].min(c);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use nalgebra::{Isometry3, Point3, Translation3};

    use super::*;
    use crate::robot::{Kinematics, UrModel};

    /// UR10e sphere positions at `q`, for placing obstacles by hand.
    pub(crate) fn sphere_world(model: &RobotModel, q: &[f64]) -> Vec<(String, Point3<f64>, f64)> {
        let mut k = Kinematics::new(model);
        k.update(model, q);
        model.spheres().map(|(l, s)| (model.links[l].name.clone(), k.pose(l) * s.centre_m, s.radius_m)).collect()
    }

    #[test]
    fn hand_placed_box_hit_miss_and_graze() {
        let model = UrModel::Ur10e.model();
        let q = [0.0, -1.2, 1.4, -0.5, 1.2, 0.0];
        // Find the sphere of largest x and put a box face just beyond it.
        let spheres = sphere_world(&model, &q);
        let (link, c, r) = spheres.iter().max_by(|a, b| (a.1.x + a.2).total_cmp(&(b.1.x + b.2))).unwrap().clone();
        let face_x = c.x + r;
        let place = |gap: f64| {
            let mut scene = Scene::default();
            scene.push_box(
                "wall",
                [0.2, 0.01, 0.01],
                &Isometry3::from_parts(Translation3::new(face_x + gap + 0.1, c.y, c.z), Default::default()),
            );
            CollisionChecker::new(model.clone(), scene, None)
        };
        assert!(place(0.001).is_free(&q, false), "1 mm gap");
        let mut hit = place(-0.001);
        assert_eq!(hit.contact(&q, false), Some(Contact::Scene { link, object: "wall".into() }));
        // Grazing: touching exactly (within f32) is not counted as a collision.
        assert!(place(1e-5).is_free(&q, false));
    }

    #[test]
    fn human_cells_are_kept_at_d_adm() {
        let model = UrModel::Ur10e.model();
        let q = [0.0, -1.2, 1.4, -0.5, 1.2, 0.0];
        let spheres = sphere_world(&model, &q);
        let (link, c, r) = spheres.iter().max_by(|a, b| (a.1.z + a.2).total_cmp(&(b.1.z + b.2))).unwrap().clone();
        let d_adm = 0.3;
        let res = 0.05;
        let mut checker = CollisionChecker::new(model, Scene::default(), None);
        // A cell whose lower face is at d_adm + 2 mm above the top of the highest sphere.
        let at = |gap: f64| vec![Point3::new(c.x, c.y, c.z + r + gap + res / 2.0)];
        checker.set_human(HumanObstacles::from_centres(&at(d_adm + 0.002), res, d_adm));
        assert!(checker.is_free(&q, true));
        checker.set_human(HumanObstacles::from_centres(&at(d_adm - 0.002), res, d_adm));
        assert!(!checker.is_free(&q, true));
        assert!(checker.is_free(&q, false), "the static check ignores the human");
        match checker.contact(&q, true) {
            Some(Contact::Human { link: l, .. }) => assert_eq!(l, link),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn srdf_pairs_are_left_out_of_self_collision() {
        let (_, model, allowed) = crate::plan::mbm::bundled();
        let mut with = CollisionChecker::new(model.clone(), Scene::default(), Some(&allowed));
        let everything = CollisionChecker::new(model, Scene::default(), Some(&AllowedPairs::default()));
        let home = [0.0, -1.57, 0.0, -1.57, 0.0, 0.0];
        assert!(with.is_free(&home, false), "{:?}", with.contact(&home, false));
        assert_eq!(with.always_in_contact(), [("wrist_2_link".to_owned(), "fts_robotside".to_owned())]);
        // With nothing disabled, the sampling finds the adjacent links, whose spheres overlap
        // at the joints.
        let found = everything.always_in_contact();
        assert!(found.contains(&("base_link".to_owned(), "shoulder_link".to_owned())) && found.len() > 3, "{found:?}");
        // Folding the elbow fully brings the forearm into the upper arm.
        let folded = [0.0, -1.57, 3.1, 0.0, 0.0, 0.0];
        assert!(
            matches!(with.contact(&folded, false), Some(Contact::SelfCollision { .. })),
            "{:?}",
            with.contact(&folded, false)
        );
    }

    /// Testing the last hit first is an early exit only: along seeded random walks on the
    /// MotionBenchMaker UR5 in one of its scenes, a checker with that history decides every
    /// configuration as a fresh checker does, and measures the same clearances.
    #[test]
    fn the_last_hit_first_changes_no_decision() {
        use rand::{RngExt, SeedableRng};
        let (dir, model, allowed) = crate::plan::mbm::bundled();
        let scene = Scene::load(&dir.join("problems/bookshelf_small_ur5/scene0001.yaml")).unwrap();
        // Never probed, so without history; cloned for each fresh check.
        let pristine = CollisionChecker::new(model, scene, Some(&allowed));
        let mut walked = pristine.clone();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut blocked, mut free) = (0, 0);
        for _ in 0..50 {
            let mut q: Vec<f64> = (0..6).map(|_| rng.random_range(-3.1..3.1)).collect();
            for _ in 0..40 {
                for v in q.iter_mut() {
                    *v = (*v + rng.random_range(-0.05..0.05)).clamp(-3.1, 3.1);
                }
                let mut fresh = pristine.clone();
                let cap = if rng.random_bool(0.5) { 0.0 } else { 0.1 };
                let expected = fresh.probe_spheres(&q, false, cap);
                assert_eq!(walked.probe_spheres(&q, false, cap), expected, "{q:?}");
                if expected {
                    assert_eq!(walked.sphere_clearances(), fresh.sphere_clearances());
                }
                blocked += usize::from(!expected);
                free += usize::from(expected);
            }
        }
        assert!(blocked > 200 && free > 200, "{blocked} blocked, {free} free");
    }

    /// Calls `check` with two copies of a checker in each of the MotionBenchMaker UR5 `scenes`
    /// (under `problems/`), first without human cells, then with 40 seeded random ones around
    /// the arm's reach (`dynamic`), then with 40 in a cluster of 0.4 m seen from a shifted and
    /// turned base (as a person beside the arm, whom most links keep away from).
    fn in_scenes(
        scenes: &[&str],
        rng: &mut rand_chacha::ChaCha8Rng,
        mut check: impl FnMut(&mut CollisionChecker, &mut CollisionChecker, bool, &mut rand_chacha::ChaCha8Rng),
    ) {
        use rand::RngExt;
        let (dir, model, allowed) = crate::plan::mbm::bundled();
        for scene in scenes {
            let scene = Scene::load(&dir.join("problems").join(scene)).unwrap();
            let mut a = CollisionChecker::new(model.clone(), scene, Some(&allowed));
            let mut b = a.clone();
            let cells: Vec<Point3<f64>> = (0..40)
                .map(|_| {
                    Point3::new(rng.random_range(-0.8..0.8), rng.random_range(-0.8..0.8), rng.random_range(0.0..1.2))
                })
                .collect();
            let at = Point3::new(rng.random_range(-0.8..0.8), rng.random_range(-0.8..0.8), rng.random_range(0.3..1.0));
            let cluster: Vec<Point3<f64>> =
                (0..40).map(|_| at + nalgebra::Vector3::from_fn(|_, _| rng.random_range(-0.2..0.2))).collect();
            let base_in_map = Isometry3::new(
                nalgebra::Vector3::new(0.3, -0.2, 0.1),
                nalgebra::Vector3::new(0.0, 0.0, rng.random_range(-3.0..3.0)),
            );
            for (dynamic, human) in [
                (false, HumanObstacles::empty()),
                (true, HumanObstacles::from_centres(&cells, 0.05, 0.05)),
                (true, HumanObstacles::from_centres(&cluster, 0.05, 0.1).seen_from(&base_in_map)),
            ] {
                a.set_human(human.clone());
                b.set_human(human);
                check(&mut a, &mut b, dynamic, rng);
            }
        }
    }

    /// The probe compiled for AVX2 (where the processor has it) measures as the portable one,
    /// bit for bit: in MotionBenchMaker UR5 scenes, with and without human cells, seeded
    /// random configurations give the same decisions, clearance slots and lever arms both
    /// ways.
    #[test]
    fn the_widest_probe_measures_as_the_portable_one() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let (mut blocked, mut free) = (0, 0);
        let scenes = ["bookshelf_tall_ur5/scene0004.yaml", "cage_ur5/scene0005.yaml"];
        in_scenes(&scenes, &mut rng, |widest, portable, dynamic, rng| {
            for _ in 0..500 {
                let q: Vec<f64> = (0..6).map(|_| rng.random_range(-3.1..3.1)).collect();
                let cap = if rng.random_bool(0.2) { 0.0 } else { rng.random_range(0.01..0.2) };
                let expected = portable.probe_spheres_here(&q, dynamic, cap);
                assert_eq!(widest.probe_spheres(&q, dynamic, cap), expected, "{q:?}");
                if expected {
                    assert_eq!(widest.sphere_clearances(), portable.sphere_clearances(), "{q:?}");
                    assert_eq!(widest.sphere_levers(), portable.sphere_levers(), "{q:?}");
                }
                assert_eq!(widest.is_free(&q, dynamic), portable.probe(&q, dynamic, 0.0).is_ok(), "{q:?}");
                blocked += usize::from(!expected);
                free += usize::from(expected);
            }
        });
        assert!(blocked > 300 && free > 300, "{blocked} blocked, {free} free");
    }

    /// Deciding configurations lanes at a time changes no decision: in MotionBenchMaker UR5
    /// scenes, with and without human cells, batches of 1 to `LANES` seeded random
    /// configurations (around the arm's reach, so that about half collide) are all free by
    /// `all_free` exactly when each is free by `is_free`, by the processor's widest path and
    /// by the portable one.
    #[test]
    fn lanes_decide_as_one_by_one() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let (mut blocked, mut free) = (0, 0);
        let scenes = ["bookshelf_small_ur5/scene0001.yaml", "cage_ur5/scene0002.yaml", "table_pick_ur5/scene0003.yaml"];
        in_scenes(&scenes, &mut rng, |lanes, one, dynamic, rng| {
            for _ in 0..400 {
                let count = rng.random_range(1..=LANES);
                // Near one configuration, as along an edge, so that some batches are free.
                let centre: Vec<f64> = (0..6).map(|_| rng.random_range(-3.1..3.1)).collect();
                let spread = rng.random_range(0.0..0.3);
                let qs: Vec<f64> = (0..count)
                    .flat_map(|_| centre.iter().map(|c| c + rng.random_range(-spread..=spread)).collect::<Vec<_>>())
                    .collect();
                let expected = qs.chunks(6).all(|q| one.is_free(q, dynamic));
                assert_eq!(lanes.all_free(&qs, dynamic), expected, "{qs:?}");
                assert_eq!(lanes.all_free_here(&qs, dynamic), expected, "{qs:?}");
                blocked += usize::from(!expected);
                free += usize::from(expected);
            }
        });
        assert!(blocked > 600 && free > 600, "{blocked} blocked, {free} free");
    }
}
