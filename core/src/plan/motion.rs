//! Edges in joint space and how they are checked, so that no obstacle is skipped.
//!
//! An edge is the straight segment between two configurations, `q(t) = a + t (b - a)`. Along
//! it, the centre of sphere `s` travels at most `g_s = sum_j |b_j - a_j| rho_sj`, where
//! `rho_sj` bounds the distance from joint `j`'s axis to the sphere's centre (the lengths of
//! the chain between them added up, so the bound holds in every configuration; 1 per metre for
//! a prismatic joint).
//!
//! The check is certified, not sampled. Every probed configuration gives each sphere's
//! clearance slots `c_sk` (see [`CollisionChecker::probe_spheres`]) and its lever arms `D_sj`,
//! the distances to the joint axes. Over a sub-interval `[t0, t1]` of length `l` a lever arm
//! changes only through the joints after `j`, by at most `R_sj = sum_{k>j} |dq_k| rho_sk` per
//! unit of `t`, so it stays below `L_sj = min(rho_sj, (D_sj(t0) + D_sj(t1) + l R_sj) / 2)`, and
//! in the frame of any link that the first `k` joints move the sphere travels at most
//! `T_sk = l sum_{j>=k} |dq_j| L_sj` (`T_s0`: in the base frame). Every point of the sweep is
//! within `T_sk / 2` of one of the two ends along the path, so if `T_sk <= c_sk(t0) +
//! c_sk(t1)` for every sphere and level, the sweep touches nothing: slot 0 holds the gaps to
//! the scene and the human, which stand in the base frame, and slot `k` the gaps to the robot's
//! own spheres that exactly `k` joints move, which stand in such a link's frame. So a wrist
//! folding towards the forearm is certified by the wrist's joints alone, not by how fast the
//! whole arm swings.
//!
//! On a straight edge a second bound covers slot 0 too, which is tighter where the joints'
//! motions partly cancel and on short sub-intervals. For joints `i <= j` that move sphere `s`,
//! the second derivative of its centre `p` in `q_i`, `q_j` is `a_i x (a_j x (p - o_j))` (axes
//! `a`, origins `o`, base frame; by the Jacobi identity) when both are revolute, at most the
//! lever arm `D_sj`; a cross product of unit axes when `j` is prismatic; 0 when `i` is. So
//! along the edge `|p''| <= A_s = sum_j |dq_j| L_sj (|dq_j| + 2 sum_{i<j} |dq_i|)` per unit of
//! `t` squared, and over the sub-interval the centre strays at most `e = l^2 A_s / 8` from the
//! chord between its two ends, of length `d`. A point of the sweep at a fraction `u` of the
//! sub-interval is then within `u d + e` of the first end and `(1 - u) d + e` of the second, so
//! `d + 2 e <= c_s0(t0) + c_s0(t1)` covers it.
//!
//! The check starts from the two ends and splits every sub-interval where that fails, the
//! one whose ends come closest to the scene or the human first, so that a blocked edge is
//! usually found after a few probes; a sub-interval that would need splitting below
//! [`MIN_STEP_M`] of travel counts as blocked. A sub-interval is split into as many equal
//! pieces as its travel in the base frame exceeds its ends' clearances to the scene and the
//! human (`max_s T_s0 / (c_s0(t0) + c_s0(t1))`, rounded up), when that is at most
//! `MAX_PIECES` (8), and halved otherwise (or when only the other levels fail): in free space,
//! where every probe measures the cap, pieces that long are covered by their ends, where
//! halving would probe up to twice as often; a larger ratio means an obstacle near an end,
//! towards which only halving gathers the probes. Which sub-intervals are split, and how,
//! does not depend on that order, only how soon a failure is found, so the order changes
//! what an edge costs, never whether it is accepted.
//! Hence **an edge accepted here is collision-free along its whole length**, however thin the
//! obstacles, and in free space it costs a handful of probes, however long the edge; near an
//! obstacle the probes gather where they are needed.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::CollisionChecker;
use super::collision::LANES;
use super::joint_space::lerp_into;
use crate::robot::{JointKind, RobotModel};

/// The shortest sub-interval that may be certified, metres of sphere travel: an edge that
/// passes closer than about half of this to an obstacle counts as blocked. It bounds the work
/// of an edge that slides along a surface (at most one probe per `MIN_STEP_M` of travel).
pub const MIN_STEP_M: f64 = 1e-3;

/// An edge along which a sphere may travel more than this, m, is probed in its middle before
/// its ends. Measured by certified probes (deterministic) against ends first: at 0.2 m (where
/// full lever arms leave the ends unable to cover an edge) 8.3 % fewer on MotionBenchMaker
/// UR5 but 9 % more in `hrc bench replan`, whose free edges the ends cover far more often
/// than the bound says; at 0.6 m the same 8.3 % fewer on the first, and 0.2 % fewer on the
/// second.
const MIDDLE_FIRST_M: f64 = 0.6;

/// A sub-interval is split into at most this many equal pieces at once (see the module docs).
/// Measured on MotionBenchMaker UR5 (the first 15 problems of each family, instructions of
/// `Planner::plan`) against halving, both with a ratio taken over every level: 4 pieces 6.1 %
/// fewer, 8 pieces 7.5 %, 16 pieces 7.3 %. Taking it over every level cost 5 %, more than
/// slot 0 alone (one pass over the spheres, only when a sub-interval fails); as written here,
/// 3.3 % fewer than halving, in 8 % fewer probes.
const MAX_PIECES: usize = 8;

/// Clearances are measured up to this, m: more would only let longer free edges certify in one
/// step, at the cost of measuring more obstacles per probe.
const CAP_M: f64 = 0.1;

/// Checks edges of one model.
#[derive(Debug, Clone)]
pub struct EdgeChecker {
    /// Per joint and sphere (`[j * spheres + s]`), metres of sphere travel per unit of joint
    /// motion: `rho_sj` of the module docs.
    rho: Vec<f64>,
    spheres: usize,
    /// Per joint and sphere for the current edge, as `rho`: `R_sj` of the module docs.
    drift: Vec<f64>,
    /// Whether the current edge is straight in joint space, so that its spheres' chords bound
    /// their sweeps (see [`pieces`](Self::pieces)); a curve's own second derivative would
    /// add to theirs.
    straight: bool,
    /// Per sphere for the current straight edge, `A_s / 4` of the module docs with `L_sj`
    /// read as `rho_sj`, which holds over every sub-interval: the widening `2 e` of its chord
    /// is `l^2` times this.
    bend: Vec<f64>,
    /// Per sphere, a buffer for sums over the joints.
    travel: Vec<f64>,
    dq: Vec<f64>,
    scratch: Vec<f64>,
    /// Configurations of a sampled edge waiting to be checked together.
    batch: Vec<f64>,
    /// Clearance slots of the probed configurations of the current edge, one row per probe.
    rows: Vec<f32>,
    /// Lever arms of the probed configurations, one row of joints x spheres per probe.
    lever_rows: Vec<f64>,
    /// Sphere centres of the probed configurations, base frame, m: per probe, the x of every
    /// sphere, then the y, then the z.
    centre_rows: Vec<f64>,
    /// Per probe, its smallest slot-0 clearance (to the scene and the human).
    nearest_m: Vec<f32>,
    queue: BinaryHeap<Pending>,
    /// Sub-intervals queued for the current edge, so far.
    queued: u32,
}

/// A sub-interval `[t0, t1]` of the current edge, between probes `r0` and `r1`, still to cover.
#[derive(Debug, Clone, Copy)]
struct Pending {
    t0: f64,
    t1: f64,
    r0: usize,
    r1: usize,
    /// The smaller slot-0 clearance (to the scene and the human) of the two ends, m: the
    /// nearer an obstacle, the likelier the sub-interval holds it or needs splitting to
    /// [`MIN_STEP_M`].
    nearest_m: f32,
    /// Order of queueing, which breaks ties.
    seq: u32,
}

/// The greatest is popped first: the nearest, then the first queued.
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> Ordering {
        other.nearest_m.total_cmp(&self.nearest_m).then(other.seq.cmp(&self.seq))
    }
}

impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Pending {}

impl EdgeChecker {
    pub fn new(model: &RobotModel) -> Self {
        let by_sphere = travel_bounds(model);
        let (dof, spheres) = (model.dof(), by_sphere.len());
        Self {
            rho: (0..dof).flat_map(|j| by_sphere.iter().map(move |r| r[j])).collect(),
            spheres,
            drift: vec![0.0; spheres * dof],
            straight: false,
            bend: vec![0.0; spheres],
            travel: vec![0.0; spheres],
            dq: vec![0.0; dof],
            scratch: vec![0.0; dof],
            batch: Vec::with_capacity(LANES * dof),
            rows: Vec::new(),
            lever_rows: Vec::new(),
            centre_rows: Vec::new(),
            nearest_m: Vec::new(),
            queue: BinaryHeap::new(),
            queued: 0,
        }
    }

    /// Upper bound on the travel of any sphere centre along the edge `a`-`b`, metres.
    pub fn travel_m(&self, a: &[f64], b: &[f64]) -> f64 {
        (0..self.spheres).map(|s| self.sphere_travel_m(s, a, b)).fold(0.0, f64::max)
    }

    /// `rho_sj`, for sphere `s` and joint `j`.
    fn rho(&self, s: usize, j: usize) -> f64 {
        self.rho[j * self.spheres + s]
    }

    /// Upper bound on the travel of sphere `s`'s centre along the edge `a`-`b`, metres.
    fn sphere_travel_m(&self, s: usize, a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).enumerate().map(|(j, (x, y))| (y - x).abs() * self.rho(s, j)).sum()
    }

    /// Whether the whole edge `a`-`b` is collision-free (see the module docs); `dynamic`
    /// includes the human.
    pub fn is_free(&mut self, checker: &mut CollisionChecker, a: &[f64], b: &[f64], dynamic: bool) -> bool {
        for ((d, x), y) in self.dq.iter_mut().zip(a).zip(b) {
            *d = (y - x).abs();
        }
        bends(&self.rho, &self.dq, &mut self.bend);
        self.straight = true;
        self.certify(checker, dynamic, |t, q| lerp_into(q, a, b, t))
    }

    /// Whether the whole curve `eval(t)`, `t` in `[0, 1]`, is collision-free, given
    /// `speed[j] >= |dq_j/dt|` everywhere on it (rad, or m for a prismatic joint, per unit of
    /// `t`). The argument of the module docs holds unchanged with `|dq_j|` read as `speed[j]`:
    /// it only uses that joint `j` moves at most `speed[j] l` over a sub-interval of length
    /// `l`. A straight edge is the case `speed = |b - a|`; a blend through a waypoint is
    /// another (see [`blend`](super::blend)).
    pub fn curve_is_free(
        &mut self,
        checker: &mut CollisionChecker,
        speed: &[f64],
        dynamic: bool,
        eval: impl FnMut(f64, &mut [f64]),
    ) -> bool {
        self.dq.copy_from_slice(speed);
        self.straight = false;
        self.certify(checker, dynamic, eval)
    }

    /// The certified check of the module docs on the curve `eval` over `[0, 1]`, whose joint
    /// speeds are bounded by `self.dq`.
    fn certify(
        &mut self,
        checker: &mut CollisionChecker,
        dynamic: bool,
        mut eval: impl FnMut(f64, &mut [f64]),
    ) -> bool {
        let dof = self.dq.len();
        let n = self.spheres;
        for s in 0..n {
            let mut after = 0.0;
            for j in (0..dof).rev() {
                self.drift[j * n + s] = after;
                after += self.dq[j] * self.rho(s, j);
            }
        }
        let longest = (0..n).map(|s| (0..dof).map(|j| self.rho(s, j) * self.dq[j]).sum::<f64>()).fold(0.0, f64::max);
        let cap = (longest / 2.0).min(CAP_M);
        debug_assert_eq!(n, checker.sphere_count());
        self.rows.clear();
        self.lever_rows.clear();
        self.centre_rows.clear();
        self.nearest_m.clear();
        self.queue.clear();
        self.queued = 0;
        let mut q = std::mem::take(&mut self.scratch);
        // A long edge's ends seldom cover it alone, so its middle is probed anyway; probed
        // first, it finds most blocked edges with one probe instead of three. A covered
        // interval holds no collision, so this too leaves every decision as it was.
        let middle_first = longest > MIDDLE_FIRST_M;
        let mut free = true;
        for t in [0.5, 0.0, 1.0].into_iter().skip(usize::from(!middle_first)) {
            eval(t, &mut q);
            free = self.probe_row(checker, &q, dynamic, cap);
            if !free {
                break;
            }
        }
        // Rows: the middle (if first), then the two ends.
        let (r0, r1) = (usize::from(middle_first), usize::from(middle_first) + 1);
        if free && !middle_first {
            self.push(0.0, 1.0, r0, r1);
        } else if free && self.pieces(1.0, r0, r1) > 1 {
            self.push(0.0, 0.5, r0, 0);
            self.push(0.5, 1.0, 0, r1);
        }
        'pending: while let Some(Pending { t0, t1, r0, r1, .. }) = self.queue.pop() {
            let len = t1 - t0;
            let pieces = self.pieces(len, r0, r1);
            if pieces == 1 {
                continue;
            }
            if longest * len < MIN_STEP_M {
                free = false;
                break;
            }
            let (mut from_t, mut from_r) = (t0, r0);
            for i in 1..pieces {
                let t = t0 + len * i as f64 / pieces as f64;
                eval(t, &mut q);
                if !self.probe_row(checker, &q, dynamic, cap) {
                    free = false;
                    break 'pending;
                }
                let r = self.nearest_m.len() - 1;
                self.push(from_t, t, from_r, r);
                (from_t, from_r) = (t, r);
            }
            self.push(from_t, t1, from_r, r1);
        }
        self.scratch = q;
        free
    }

    /// Probes `q` with clearances capped at `cap_m` and keeps them as the next row; whether `q`
    /// is free.
    fn probe_row(&mut self, checker: &mut CollisionChecker, q: &[f64], dynamic: bool, cap_m: f64) -> bool {
        let free = checker.probe_spheres(q, dynamic, cap_m);
        let clearances = checker.sphere_clearances();
        self.rows.extend_from_slice(clearances);
        // Of slot 0 (the scene and the human), as integers: the same order for the
        // non-negative clearances of a free probe (a negative one still comes first), and a
        // minimum the compiler vectorises.
        let nearest = clearances[..checker.sphere_count()].iter().map(|c| c.to_bits() as i32).min().unwrap_or(0);
        self.nearest_m.push(f32::from_bits(nearest as u32));
        self.lever_rows.extend_from_slice(checker.sphere_levers());
        let (centres, n) = (checker.sphere_centres_m(), checker.sphere_count());
        for axis in [&centres.x_m, &centres.y_m, &centres.z_m] {
            self.centre_rows.extend_from_slice(&axis[..n]);
        }
        free
    }

    fn push(&mut self, t0: f64, t1: f64, r0: usize, r1: usize) {
        let nearest_m = self.nearest_m[r0].min(self.nearest_m[r1]);
        self.queue.push(Pending { t0, t1, r0, r1, nearest_m, seq: self.queued });
        self.queued += 1;
    }

    /// Into how many pieces the sub-interval of length `len` between probes `r0` and `r1` is
    /// split (see the module docs): 1 when their clearances cover every sphere's travel over
    /// it, for each level `k` its travel by joints `k..` against its clearance slot `k`. Joint
    /// by joint from the last, one sphere per lane.
    fn pieces(&mut self, len: f64, r0: usize, r1: usize) -> usize {
        let (n, dof) = (self.spheres, self.dq.len());
        let probe = n * dof;
        let (c0, c1) = (&self.rows[r0 * probe..(r0 + 1) * probe], &self.rows[r1 * probe..(r1 + 1) * probe]);
        let (l0, l1) = (&self.lever_rows[r0 * probe..(r0 + 1) * probe], &self.lever_rows[r1 * probe..(r1 + 1) * probe]);
        let travel = &mut self.travel[..n];
        travel.fill(0.0);
        let mut covered = 0usize;
        for j in (0..dof).rev() {
            let at = j * n..(j + 1) * n;
            let (rho, drift) = (&self.rho[at.clone()], &self.drift[at.clone()]);
            let (c0, c1, l0, l1) = (&c0[at.clone()], &c1[at.clone()], &l0[at.clone()], &l1[at]);
            let dq = self.dq[j];
            // A count of the spheres covered, not a flag, and `min` as a select (the same for
            // these finite values): the loop compiles to SIMD. A NaN covers nothing.
            for s in 0..n {
                let arm = 0.5 * (l0[s] + l1[s] + len * drift[s]);
                let lever = if arm < rho[s] { arm } else { rho[s] };
                travel[s] += dq * lever;
                covered += usize::from(travel[s] * len <= f64::from(c0[s] + c1[s]));
            }
        }
        if covered == n * dof {
            return 1;
        }
        // Slot 0, where most sub-intervals fail (on MotionBenchMaker UR5, four in five): on a
        // straight edge, the chord widened by the bend may cover what the travel does not.
        // Pieces by the ratio of the tighter sweep to the clearances. A NaN is dropped.
        let (c0, c1) = (&c0[..n], &c1[..n]);
        let (p0, p1) = (&self.centre_rows[r0 * 3 * n..][..3 * n], &self.centre_rows[r1 * 3 * n..][..3 * n]);
        let (mut rescued, mut worst) = (0usize, 0.0f64);
        for s in 0..n {
            let (along, clearance) = (travel[s] * len, f64::from(c0[s] + c1[s]));
            let sweep = if self.straight {
                let (dx, dy, dz) = (p1[s] - p0[s], p1[n + s] - p0[n + s], p1[2 * n + s] - p0[2 * n + s]);
                let chord = (dx * dx + dy * dy + dz * dz).sqrt() + len * len * self.bend[s];
                if chord < along { chord } else { along }
            } else {
                along
            };
            rescued += usize::from(sweep <= clearance && along > clearance);
            worst = worst.max(sweep / clearance);
        }
        if covered + rescued == n * dof {
            return 1;
        }
        if worst <= MAX_PIECES as f64 { (worst.ceil() as usize).max(2) } else { 2 }
    }

    /// Whether `a`-`b` passes [`samples_free`](Self::samples_free) at `sampled_m` if given (a
    /// cheap check that certifies nothing), else [`is_free`](Self::is_free). With sampled
    /// checks, an end `b` already found free (`end`) is not probed again.
    pub fn passes(
        &mut self,
        checker: &mut CollisionChecker,
        a: &[f64],
        b: &[f64],
        dynamic: bool,
        sampled_m: Option<f64>,
        end: EdgeEnd,
    ) -> bool {
        match sampled_m {
            Some(m) => self.sampled(checker, a, b, dynamic, m, end),
            None => self.is_free(checker, a, b, dynamic),
        }
    }

    /// Plain sampling: whether every configuration of `a`-`b` at most `resolution_m` of sphere
    /// travel apart is free, `b` included. No certification; for re-checking a path
    /// independently of [`is_free`](Self::is_free). Each configuration is decided as
    /// [`CollisionChecker::is_free`] decides it; all but the first, [`LANES`] at a time by
    /// [`CollisionChecker::all_free`].
    pub fn samples_free(
        &mut self,
        checker: &mut CollisionChecker,
        a: &[f64],
        b: &[f64],
        dynamic: bool,
        resolution_m: f64,
    ) -> bool {
        self.sampled(checker, a, b, dynamic, resolution_m, EdgeEnd::Unknown)
    }

    /// [`samples_free`](Self::samples_free), without probing `b` when `end` says it was found
    /// free already: the same answer, since every other sample is probed as before.
    fn sampled(
        &mut self,
        checker: &mut CollisionChecker,
        a: &[f64],
        b: &[f64],
        dynamic: bool,
        resolution_m: f64,
        end: EdgeEnd,
    ) -> bool {
        let n = ((self.travel_m(a, b) / resolution_m).ceil() as usize).max(1);
        let dof = a.len();
        let mut batch = std::mem::take(&mut self.batch);
        batch.clear();
        // The first sample (the end `b`) alone, by the scalar probe, which tests the last hit
        // first: a blocked edge is often found there, and a batch costs several probes' worth
        // of kinematics. The rest, coarse to fine still, LANES at a time. Measured on
        // MotionBenchMaker UR5 (the first 15 problems of each family, instructions of
        // `Planner::plan`): batches from the first sample on cost 9 % more than this.
        let mut first = true;
        let mut free = coarse_to_fine(n, |i| {
            if first && end == EdgeEnd::KnownFree {
                first = false;
                return true;
            }
            let at = batch.len();
            batch.resize(at + dof, 0.0);
            lerp_into(&mut batch[at..], a, b, i as f64 / n as f64);
            if !first && batch.len() < LANES * dof {
                return true;
            }
            let free = if first { checker.is_free(&batch, dynamic) } else { checker.all_free(&batch, dynamic) };
            first = false;
            batch.clear();
            free
        });
        if free && !batch.is_empty() {
            free = checker.all_free(&batch, dynamic);
        }
        self.batch = batch;
        free
    }
}

/// What is known of the end `b` of an edge `a`-`b` before it is checked by sampling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeEnd {
    /// Not probed yet.
    Unknown,
    /// Found free by the same check (the same scene, human and `dynamic`), e.g. a waypoint
    /// of the path being shortcut.
    KnownFree,
}

/// Visits `n`, then `1..n` coarse to fine, until `visit` returns false; returns whether all
/// visits returned true. Every `i` in `1..n` is an odd multiple of exactly one power of two, so
/// walking the odd multiples of each stride, largest first, visits each once.
fn coarse_to_fine(n: usize, mut visit: impl FnMut(usize) -> bool) -> bool {
    if !visit(n) {
        return false;
    }
    let mut stride = if n > 1 { 1usize << (usize::BITS - 1 - (n - 1).leading_zeros()) } else { 0 };
    while stride > 0 {
        let mut i = stride;
        while i < n {
            if !visit(i) {
                return false;
            }
            i += 2 * stride;
        }
        stride /= 2;
    }
    true
}

/// Per sphere `s`, into `out[s]`, `A_s / 4` of the module docs for joint steps `dq`, with
/// `rho` (`[j * spheres + s]`) for the lever arms `L_sj`: once per edge. The lever arms of
/// each sub-interval would be tighter, but the bend matters only on short sub-intervals,
/// where its square makes it small either way: on MotionBenchMaker UR5 (bookshelf_small, the
/// first 50) they saved 1.2 % of the probes and cost 2.2 % more instructions in all.
fn bends(rho: &[f64], dq: &[f64], out: &mut [f64]) {
    let n = out.len();
    out.fill(0.0);
    let mut before = 0.0;
    for (j, dq) in dq.iter().enumerate() {
        for (bend, rho) in out.iter_mut().zip(&rho[j * n..(j + 1) * n]) {
            *bend += 0.25 * dq * rho * (dq + 2.0 * before);
        }
        before += dq;
    }
}

/// `rho_sj` of the module docs, for every sphere (in [`RobotModel::spheres`] order) and joint.
fn travel_bounds(model: &RobotModel) -> Vec<Vec<f64>> {
    let dof = model.dof();
    // reach[link][j]: bound on the distance from joint j's axis origin to the link's frame
    // origin, for the joints that move the link.
    let mut reach: Vec<Vec<f64>> = Vec::with_capacity(model.links.len());
    let mut rho = Vec::new();
    for (i, link) in model.links.iter().enumerate() {
        let mut r = link.parent.map_or_else(|| vec![0.0; dof], |p| reach[p].clone());
        let travel = link.joint.map_or(0.0, |j| {
            let l = &model.joints[j].limits;
            if model.joints[j].kind == JointKind::Prismatic { l.lower.abs().max(l.upper.abs()) } else { 0.0 }
        });
        let pre = link.pre.translation.vector.norm();
        let post = link.post.translation.vector.norm();
        for v in r.iter_mut() {
            *v += pre + travel + post;
        }
        if let Some(j) = link.joint {
            r[j] = travel + post;
        }
        let moved = model.moved_by(i);
        for s in &link.spheres {
            let c = s.centre_m.coords.norm();
            rho.push(
                (0..dof)
                    .map(|j| match (j < moved, model.joints[j].kind) {
                        (false, _) => 0.0,
                        (true, JointKind::Prismatic) => 1.0,
                        (true, JointKind::Revolute) => r[j] + c,
                    })
                    .collect(),
            );
        }
        reach.push(r);
    }
    rho
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::robot::{Kinematics, UrModel};

    /// The UR10e and UR3e (DH) and the MotionBenchMaker UR5 (URDF, fixed links, a gripper).
    fn three_robots() -> [RobotModel; 3] {
        [UrModel::Ur10e.model(), UrModel::Ur3e.model(), crate::plan::mbm::bundled().1]
    }

    /// Per sphere of `model`, its link and its centre in the link's frame.
    fn sphere_centres(model: &RobotModel) -> Vec<(usize, nalgebra::Point3<f64>)> {
        model.spheres().map(|(l, s)| (l, s.centre_m)).collect()
    }

    /// The bounds the certified check rests on, on random edges of three robots: a sphere's
    /// path length is at most its travel bound `sum_j |dq_j| rho_sj`, and in the frame of a
    /// link that the first `k` joints move, at most the same sum over the joints `k..` alone
    /// (what self-collision gaps are booked by).
    #[test]
    fn the_travel_bounds_hold_on_random_edges() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for model in three_robots() {
            let (edges, mut k, spheres) = (EdgeChecker::new(&model), Kinematics::new(&model), sphere_centres(&model));
            // Per link, every sphere centre in that link's frame, at one configuration.
            let seen = |k: &mut Kinematics, q: &[f64]| -> Vec<Vec<nalgebra::Point3<f64>>> {
                k.update(&model, q);
                let world: Vec<_> = spheres.iter().map(|(l, c)| k.pose(*l) * c).collect();
                (0..model.links.len()).map(|f| world.iter().map(|p| k.pose(f).inverse() * p).collect()).collect()
            };
            let mut relative = 0;
            for _ in 0..60 {
                let a: Vec<f64> = (0..model.dof()).map(|_| rng.random_range(-3.0..3.0)).collect();
                let b: Vec<f64> = a.iter().map(|x| x + rng.random_range(-0.3..0.3)).collect();
                let bounds: Vec<f64> = (0..spheres.len()).map(|s| edges.sphere_travel_m(s, &a, &b)).collect();
                assert_eq!(edges.travel_m(&a, &b), bounds.iter().copied().fold(0.0, f64::max));
                // Path lengths, integrated finely.
                let mut prev = seen(&mut k, &a);
                let mut length = vec![vec![0.0; spheres.len()]; model.links.len()];
                for i in 1..=100 {
                    let q: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + i as f64 / 100.0 * (y - x)).collect();
                    let now = seen(&mut k, &q);
                    for (f, row) in length.iter_mut().enumerate() {
                        for (s, l) in row.iter_mut().enumerate() {
                            *l += (now[f][s] - prev[f][s]).norm();
                        }
                    }
                    prev = now;
                }
                for (f, row) in length.iter().enumerate() {
                    let level = model.moved_by(f);
                    for (s, l) in row.iter().enumerate().filter(|(s, _)| model.moved_by(spheres[*s].0) >= level) {
                        let bound: f64 = (level..model.dof()).map(|j| (b[j] - a[j]).abs() * edges.rho(s, j)).sum();
                        assert!(
                            *l <= bound + 1e-9,
                            "{}: sphere {s} in link {f}'s frame travels {l} > {bound}",
                            model.name
                        );
                        assert!(level > 0 || bound == bounds[s]);
                        relative += usize::from(level > 0 && *l > 0.0);
                    }
                }
            }
            assert!(relative > 1000, "{}: {relative}", model.name);
        }
    }

    /// The second bound of slot 0, on random straight edges of three robots and random
    /// sub-intervals of them: a sphere's centre strays from the chord between its ends by at
    /// most `l^2 A_s / 8`, sampled finely; and the chord widened by twice that is often the
    /// tighter bound (else it would cover nothing the travel does not).
    #[test]
    fn centres_stray_from_their_chords_at_most_by_their_bends() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xbe);
        for model in three_robots() {
            let (edges, mut k, spheres) = (EdgeChecker::new(&model), Kinematics::new(&model), sphere_centres(&model));
            let mut centres = |q: &[f64]| -> Vec<nalgebra::Point3<f64>> {
                k.update(&model, q);
                spheres.iter().map(|(l, c)| k.pose(*l) * c).collect()
            };
            let (mut tighter, mut sub_intervals) = (0, 0);
            let mut bend = vec![0.0; spheres.len()];
            for _ in 0..100 {
                let a: Vec<f64> = (0..model.dof()).map(|_| rng.random_range(-3.0..3.0)).collect();
                let step = rng.random_range(0.05..2.0);
                let b: Vec<f64> = a.iter().map(|x| x + rng.random_range(-step..step)).collect();
                let dq: Vec<f64> = a.iter().zip(&b).map(|(x, y)| (y - x).abs()).collect();
                bends(&edges.rho, &dq, &mut bend);
                let at = |t: f64| -> Vec<f64> { a.iter().zip(&b).map(|(x, y)| x + t * (y - x)).collect() };
                for _ in 0..4 {
                    let l = rng.random_range(0.001..1.0f64);
                    let t0 = rng.random_range(0.0..1.0 - l);
                    let (p0, p1) = (centres(&at(t0)), centres(&at(t0 + l)));
                    let mut stray = vec![0.0f64; spheres.len()];
                    for i in 1..64 {
                        let u = i as f64 / 64.0;
                        for (s, p) in centres(&at(t0 + u * l)).iter().enumerate() {
                            stray[s] = stray[s].max((p - (p0[s] + u * (p1[s] - p0[s]))).norm());
                        }
                    }
                    for s in 0..spheres.len() {
                        let e = 0.5 * l * l * bend[s];
                        assert!(stray[s] <= e + 1e-12, "{}: sphere {s} strays {} > {e}", model.name, stray[s]);
                        let chord = (p1[s] - p0[s]).norm() + 2.0 * e;
                        tighter += usize::from(chord < l * edges.sphere_travel_m(s, &a, &b));
                        sub_intervals += 1;
                    }
                }
            }
            assert!(tighter * 5 > sub_intervals, "{}: tighter in {tighter} of {sub_intervals}", model.name);
        }
    }

    /// A random scene of boxes, plates and balls around a UR10e.
    fn random_scene(rng: &mut rand_chacha::ChaCha8Rng) -> crate::plan::Scene {
        let mut scene = crate::plan::Scene::default();
        for k in 0..rng.random_range(1..6) {
            let pose = crate::plan::test_rng::pose(rng, 1.2, -0.3..1.5);
            // Some plates only 2 mm thick, which coarse sampling steps over.
            let thin = if rng.random_bool(0.5) { 0.002 } else { rng.random_range(0.05..0.4) };
            scene.push_box(format!("box{k}"), [rng.random_range(0.1..0.8), rng.random_range(0.1..0.8), thin], &pose);
        }
        scene
    }

    /// A checker of `model` in a [`random_scene`], and a random edge up to 1.5 rad per joint.
    fn random_edge(model: &RobotModel, rng: &mut rand_chacha::ChaCha8Rng) -> (CollisionChecker, Vec<f64>, Vec<f64>) {
        let checker = CollisionChecker::new(model.clone(), random_scene(rng), None);
        let a: Vec<f64> = (0..6).map(|_| rng.random_range(-3.0..3.0)).collect();
        let b: Vec<f64> = a.iter().map(|x| x + rng.random_range(-1.5..1.5)).collect();
        (checker, a, b)
    }

    #[test]
    fn accepted_edges_are_free_when_sampled_a_hundred_times_finer() {
        let model = UrModel::Ur10e.model();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut accepted, mut coarse_misses) = (0, 0);
        for _ in 0..400 {
            let (mut checker, a, b) = random_edge(&model, &mut rng);
            if !checker.is_free(&a, false) {
                continue;
            }
            let mut edges = EdgeChecker::new(&model);
            let certified = edges.is_free(&mut checker, &a, &b, false);
            let truly = edges.samples_free(&mut checker, &a, &b, false, 0.001);
            if certified {
                accepted += 1;
                assert!(truly, "a certified edge collides: {a:?} -> {b:?}");
            }
            // Sampling at 50 cm, more than a sphere's diameter, steps over the plates.
            coarse_misses += usize::from(!truly && edges.samples_free(&mut checker, &a, &b, false, 0.5));
        }
        assert!(accepted > 50, "{accepted} edges accepted");
        assert!(coarse_misses > 0, "the scenes should defeat plain coarse sampling sometimes");
    }

    /// Not probing an end known to be free changes no answer of the sampled check: on seeded
    /// random edges with a free end `b` (in random scenes, at 0.1 m as the planner samples),
    /// `passes` with [`EdgeEnd::KnownFree`] accepts exactly the edges `samples_free` accepts,
    /// and both outcomes occur.
    #[test]
    fn a_known_free_end_changes_no_sampled_answer() {
        let model = UrModel::Ur10e.model();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let mut edges = EdgeChecker::new(&model);
        let (mut accepted, mut refused) = (0, 0);
        for _ in 0..600 {
            let (mut checker, a, b) = random_edge(&model, &mut rng);
            if !checker.is_free(&b, false) {
                continue;
            }
            let expected = edges.samples_free(&mut checker, &a, &b, false, 0.1);
            assert_eq!(edges.passes(&mut checker, &a, &b, false, Some(0.1), EdgeEnd::KnownFree), expected, "{a:?}");
            accepted += usize::from(expected);
            refused += usize::from(!expected);
        }
        assert!(accepted > 100 && refused > 30, "{accepted} accepted, {refused} refused");
    }

    /// The MotionBenchMaker UR5 with its SRDF and no scene, so that only self-collision can
    /// block. Each case shifts a random blocked edge with free ends sideways until it is
    /// free, and bisects the shift towards the border: the last blocked edge cuts into
    /// self-collision only a little, often only in its middle, between free ends. The
    /// certified check rejects every such edge, though it covers self-collision only by the
    /// joints between two spheres, not by every sphere's whole travel; and it accepts many of
    /// the free edges beside them.
    #[test]
    fn edges_that_graze_self_collision_are_told_apart() {
        let (_, model, allowed) = crate::plan::mbm::bundled();
        let mut checker = CollisionChecker::new(model.clone(), crate::plan::Scene::default(), Some(&allowed));
        let mut edges = EdgeChecker::new(&model);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5e1f);
        let limits: Vec<(f64, f64)> = model.joints.iter().map(|j| (j.limits.lower, j.limits.upper)).collect();
        let (mut grazing, mut accepted) = (0, 0);
        for _ in 0..1000 {
            let a: Vec<f64> = limits.iter().map(|&(lo, hi)| rng.random_range(lo..hi)).collect();
            let c: Vec<f64> = a.iter().map(|x| x + rng.random_range(-1.0..1.0)).collect();
            let side: Vec<f64> = a.iter().map(|_| rng.random_range(-1.0..1.0)).collect();
            let shifted =
                |by: f64| -> [Vec<f64>; 2] { [&a, &c].map(|q| q.iter().zip(&side).map(|(x, s)| x + by * s).collect()) };
            let mut truly = |e: &[Vec<f64>; 2]| {
                checker.is_free(&e[0], false) && edges.samples_free(&mut checker, &e[0], &e[1], false, 0.0005)
            };
            let (mut free, mut blocked) = (1.0, 0.0);
            if truly(&shifted(blocked)) || !truly(&shifted(free)) {
                continue;
            }
            for _ in 0..8 {
                let by = 0.5 * (free + blocked);
                if truly(&shifted(by)) { free = by } else { blocked = by }
            }
            let [b0, b1] = shifted(blocked);
            grazing += usize::from(checker.is_free(&b0, false) && checker.is_free(&b1, false));
            assert!(
                !edges.is_free(&mut checker, &b0, &b1, false),
                "a certified edge collides with itself: {b0:?} -> {b1:?}"
            );
            let [f0, f1] = shifted(free);
            accepted += usize::from(edges.is_free(&mut checker, &f0, &f1, false));
        }
        assert!(grazing >= 5 && accepted > 50, "{grazing} blocked edges with free ends, {accepted} free ones accepted");
    }

    #[test]
    fn strides_visit_every_step_once() {
        for n in 1..70usize {
            let mut seen = vec![0; n + 1];
            let mut order = Vec::new();
            assert!(coarse_to_fine(n, |i| {
                seen[i] += 1;
                order.push(i);
                true
            }));
            assert_eq!(order[0], n);
            if n >= 4 {
                assert_eq!(
                    order[1],
                    1 << (usize::BITS - 1 - (n - 1).leading_zeros()),
                    "the midpoint stride comes next"
                );
            }
            assert!(!coarse_to_fine(n, |i| i != n), "stops at the first blocked step");
            assert!(seen[1..].iter().all(|&c| c == 1), "n = {n}: {seen:?}");
        }
    }
}
