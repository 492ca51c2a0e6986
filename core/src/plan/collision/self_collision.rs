//! Self-collision of the robot's spheres, and the gaps between the spheres that may not touch.
//!
//! Two spheres moved by the same joints keep their gap; otherwise only the joints between
//! them change it. So a pair's gap is booked to its outer sphere (the one more joints move),
//! in the slot of the inner one's level (the number of joints that move it): the edge check
//! covers it by the outer sphere's travel relative to the inner one's body, from the joints
//! past that level only (see [`motion`](crate::plan::motion)).
//!
//! The spheres fall into bodies, runs of consecutive spheres of one level (in a chain, the
//! links between two joints, which move rigidly together). The pairs are tested body pair by
//! body pair: a block is skipped whole when the bounding boxes of its two bodies stand apart
//! by more than what could matter; otherwise each inner sphere is tested against the outer
//! body's spheres in one branch-free loop over a contiguous span of the structure of arrays
//! (a mask leaves out the pairs the SRDF allows), which compiles to SIMD. On the
//! MotionBenchMaker UR5 the 397 pairs fall into 16 blocks of 7 bodies, one box test each (the
//! boxes are those of the scene's broadphase), which cut the instructions of self-collision by
//! about 38 %; pruning by link bounding spheres (17 links, 63 link pairs) was measured before
//! to cost more than it saved, in branches the processor cannot predict.
//!
//! Which pair is named when several overlap does not depend on the loops: it is the first in
//! the canonical order (by link pair, then by sphere), found by the exact test [`gap`] `< 0`.

use std::ops::Range;

use super::body_frames::LANES;
use super::distance::Spheres;

/// How much farther apart than needed two bodies' boxes must stand to skip their pairs, m: it
/// covers the `f32` rounding of the boxes and of the pairs' gaps (a few ulps of coordinates
/// within 4 m of the base, under 3e-6 m in all).
const APART_MARGIN_M: f32 = 1e-5;

/// The gap between the surfaces of spheres `a` and `b` (negative: they overlap). The loops
/// below compute it the same way, term by term.
pub(crate) fn gap(spheres: &Spheres, a: usize, b: usize) -> f32 {
    let (dx, dy, dz) = (spheres.x[a] - spheres.x[b], spheres.y[a] - spheres.y[b], spheres.z[a] - spheres.z[b]);
    gap_of([dx, dy, dz], spheres.radius_m[a], spheres.radius_m[b])
}

/// The gap of two spheres whose centres are `d` apart (m), of radii `ra` and `rb`.
#[inline(always)]
fn gap_of([dx, dy, dz]: [f32; 3], ra: f32, rb: f32) -> f32 {
    (dx * dx + dy * dy + dz * dz).sqrt() - (ra + rb)
}

/// The pairs between two bodies: those of `rows` (a range of [`SelfPairs::rows`]), each an
/// inner sphere against the outer body's spheres.
#[derive(Debug, Clone)]
struct Block {
    inner: usize,
    outer: usize,
    rows: Range<usize>,
    /// The slot the gaps go to (the inner body's level), if the two levels differ: a pair of
    /// one level keeps its gap, so it is only tested for overlap.
    books: Option<usize>,
}

/// One inner sphere's partners in its block's outer body: those with `mask[mask_at + k]` set.
#[derive(Debug, Clone, Copy)]
struct Row {
    inner: u32,
    mask_at: u32,
}

/// The sphere pairs tested for self-collision.
#[derive(Debug, Clone, Default)]
pub(crate) struct SelfPairs {
    /// Canonical order: by link pair, then by sphere; each with its block.
    pairs: Vec<((u32, u32), u32)>,
    bodies: Vec<Range<usize>>,
    blocks: Vec<Block>,
    rows: Vec<Row>,
    mask: Vec<bool>,
    /// Of the last probe: per block, whether its bodies stand apart.
    apart: Vec<bool>,
}

impl SelfPairs {
    /// The pairs `(a, b)`, `a < b`, of spheres whose links are `link_of[a] <= link_of[b]`
    /// (spheres in model order, links contiguous); `level_of[s]` is the number of joints that
    /// move sphere `s`; `bodies` cover the spheres with runs of one level each.
    pub fn new(pairs: Vec<(u32, u32)>, link_of: &[usize], level_of: &[usize], bodies: &[Range<usize>]) -> Self {
        debug_assert!(bodies.iter().all(|r| level_of[r.clone()].iter().all(|&l| l == level_of[r.start])));
        let body_of = |s: u32| bodies.iter().position(|r| r.contains(&(s as usize))).expect("every sphere in a body");
        // Inner: the lower level (ties by index), which in a chain listed base first is the
        // first of the pair anyway.
        let oriented = |&(a, b): &(u32, u32)| {
            let key = |s: u32| (level_of[s as usize], s);
            if key(b) < key(a) { (b, a) } else { (a, b) }
        };
        let mut by_block: Vec<((usize, usize), (u32, u32))> = pairs
            .iter()
            .map(|p| {
                let (inner, outer) = oriented(p);
                ((body_of(inner), body_of(outer)), (inner, outer))
            })
            .collect();
        by_block.sort_unstable();
        let (mut blocks, mut rows, mut mask): (Vec<Block>, Vec<Row>, Vec<bool>) = Default::default();
        for run in by_block.chunk_by(|x, y| x.0 == y.0) {
            let ((inner, outer), _) = run[0];
            let (level_in, level_out) = (level_of[bodies[inner].start], level_of[bodies[outer].start]);
            let start = rows.len();
            for partners in run.chunk_by(|x, y| x.1.0 == y.1.0) {
                let at = mask.len();
                rows.push(Row { inner: partners[0].1.0, mask_at: at as u32 });
                mask.resize(at + bodies[outer].len(), false);
                for &(_, (_, b)) in partners {
                    mask[at + b as usize - bodies[outer].start] = true;
                }
            }
            let books = (level_in != level_out).then_some(level_in);
            blocks.push(Block { inner, outer, rows: start..rows.len(), books });
        }
        let block_of = |p: &(u32, u32)| {
            let (inner, outer) = oriented(p);
            blocks.iter().position(|b| (b.inner, b.outer) == (body_of(inner), body_of(outer))).expect("a block") as u32
        };
        let mut pairs: Vec<((u32, u32), u32)> = pairs.iter().map(|p| (*p, block_of(p))).collect();
        pairs.sort_by_key(|&((a, b), _)| ((link_of[a as usize], link_of[b as usize]), (a, b)));
        Self { pairs, apart: vec![false; blocks.len()], bodies: bodies.to_vec(), blocks, rows, mask }
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Marks the blocks whose bodies' boxes stand more than `gap_m` apart (plus the margin),
    /// so that every pair of theirs has a gap of at least `gap_m`.
    #[inline(always)]
    fn mark_apart(&mut self, boxes: &BodyBoxes<'_>, gap_m: f32) {
        debug_assert!(boxes.grown_m >= 0.0);
        let gap_m = gap_m + APART_MARGIN_M - 2.0 * boxes.grown_m;
        for (apart, block) in self.apart.iter_mut().zip(&self.blocks) {
            let ((lo_a, hi_a), (lo_b, hi_b)) = (boxes.boxes[block.inner], boxes.boxes[block.outer]);
            *apart = (0..3).any(|k| lo_b[k] - hi_a[k] >= gap_m || lo_a[k] - hi_b[k] >= gap_m);
        }
    }

    /// The spans of one row: the inner sphere's centre and radius, and the outer body's
    /// spheres with the row's mask.
    #[inline(always)]
    fn row<'a>(&'a self, spheres: &'a Spheres, block: &Block, row: &Row) -> RowView<'a> {
        let (a, span) = (row.inner as usize, self.bodies[block.outer].clone());
        let n = span.len();
        RowView {
            centre: [spheres.x[a], spheres.y[a], spheres.z[a]],
            radius_m: spheres.radius_m[a],
            xs: &spheres.x[span.clone()],
            ys: &spheres.y[span.clone()],
            zs: &spheres.z[span.clone()],
            rs: &spheres.radius_m[span.clone()],
            mask: &self.mask[row.mask_at as usize..][..n],
            span,
        }
    }

    /// The first overlapping pair (see the module docs), if any.
    #[inline(always)]
    pub fn first_overlap(&mut self, spheres: &Spheres, boxes: &BodyBoxes<'_>) -> Option<(usize, usize)> {
        self.mark_apart(boxes, 0.0);
        for (block, _) in self.blocks.iter().zip(&self.apart).filter(|(_, apart)| !**apart) {
            // A count, not a flag: the compiler vectorises an integer sum.
            let mut near = 0u32;
            for row in &self.rows[block.rows.clone()] {
                let v = self.row(spheres, block, row);
                let [ax, ay, az] = v.centre;
                for k in 0..v.xs.len() {
                    let (dx, dy, dz) = (ax - v.xs[k], ay - v.ys[k], az - v.zs[k]);
                    let r = v.radius_m + v.rs[k];
                    near += u32::from(v.mask[k] & (dx * dx + dy * dy + dz * dz < r * r));
                }
            }
            // `d^2 < r^2` whenever the exact test holds; the converse fails only at rounding,
            // and then the canonical search finds no overlap, as the exact test says.
            if near > 0 {
                return self.first_canonical(spheres);
            }
        }
        None
    }

    /// Whether any pair overlaps (by the exact test [`gap`] `< 0`) in any of the
    /// [`LANES`] configurations of `lanes`, whose sphere `s` in lane `l` is `lanes[s * LANES +
    /// l]`; `boxes` bound each body over all lanes. Pair by pair, one configuration per
    /// vector lane: the decision [`first_overlap`](Self::first_overlap) makes lane by lane.
    #[inline(always)]
    pub fn any_overlap_in_lanes(&mut self, lanes: &Spheres, boxes: &BodyBoxes<'_>) -> bool {
        self.mark_apart(boxes, 0.0);
        let at = |v: &[f32], s: usize| -> [f32; LANES] { v[s * LANES..][..LANES].try_into().expect("whole lanes") };
        for (block, _) in self.blocks.iter().zip(&self.apart).filter(|(_, apart)| !**apart) {
            let outer = self.bodies[block.outer].clone();
            // A count, not a flag: the compiler vectorises an integer sum.
            let mut overlaps = 0u32;
            for row in &self.rows[block.rows.clone()] {
                let a = row.inner as usize;
                let (ax, ay, az, ar) = (at(&lanes.x, a), at(&lanes.y, a), at(&lanes.z, a), at(&lanes.radius_m, a));
                let mask = &self.mask[row.mask_at as usize..][..outer.len()];
                for (b, _) in outer.clone().zip(mask).filter(|(_, m)| **m) {
                    let (bx, by, bz, br) = (at(&lanes.x, b), at(&lanes.y, b), at(&lanes.z, b), at(&lanes.radius_m, b));
                    for l in 0..LANES {
                        let d = [ax[l] - bx[l], ay[l] - by[l], az[l] - bz[l]];
                        overlaps += u32::from(gap_of(d, ar[l], br[l]) < 0.0);
                    }
                }
            }
            if overlaps > 0 {
                return true;
            }
        }
        false
    }

    /// Lowers, for every pair of different levels, the outer sphere's clearance in the slot
    /// of the inner one's level to their gap (see the module docs); or the first overlapping
    /// pair, named as [`first_overlap`](Self::first_overlap) names it. `slots_m` holds one
    /// clearance per sphere for each level but the last, slot after slot, none above `cap_m`.
    #[inline(always)]
    pub fn lower_clearances(
        &mut self,
        spheres: &Spheres,
        boxes: &BodyBoxes<'_>,
        cap_m: f32,
        slots_m: &mut [f32],
    ) -> Result<(), (usize, usize)> {
        // A block whose pairs stand `cap_m` apart lowers no slot.
        self.mark_apart(boxes, cap_m);
        let n = spheres.x.len();
        let mut overlaps = 0u32;
        for (block, _) in self.blocks.iter().zip(&self.apart).filter(|(_, apart)| !**apart) {
            for row in &self.rows[block.rows.clone()] {
                let v = self.row(spheres, block, row);
                let [ax, ay, az] = v.centre;
                let gap_at = |k: usize| {
                    let (dx, dy, dz) = (ax - v.xs[k], ay - v.ys[k], az - v.zs[k]);
                    (dx * dx + dy * dy + dz * dz).sqrt() - (v.radius_m + v.rs[k])
                };
                match block.books {
                    Some(level) => {
                        let cs = &mut slots_m[level * n..][v.span.clone()];
                        for k in 0..v.xs.len() {
                            let gap = gap_at(k);
                            overlaps += u32::from(v.mask[k] & (gap < 0.0));
                            let c = cs[k];
                            cs[k] = if v.mask[k] & (gap < c) { gap } else { c };
                        }
                    }
                    None => {
                        for k in 0..v.xs.len() {
                            overlaps += u32::from(v.mask[k] & (gap_at(k) < 0.0));
                        }
                    }
                }
            }
        }
        match overlaps {
            0 => Ok(()),
            _ => self.first_canonical(spheres).map_or(Ok(()), Err),
        }
    }

    /// The first pair in canonical order that overlaps by the exact test, among the blocks
    /// not marked apart (whose pairs cannot overlap).
    fn first_canonical(&self, spheres: &Spheres) -> Option<(usize, usize)> {
        self.pairs.iter().find_map(|&((a, b), block)| {
            let (a, b) = (a as usize, b as usize);
            (!self.apart[block as usize] && gap(spheres, a, b) < 0.0).then_some((a, b))
        })
    }
}

/// Per body (of the ranges given to [`SelfPairs::new`]), the bounding box of its spheres, each
/// grown by `grown_m`, as [`bounds`](super::distance::SphereSoa::bounds) gives them (base
/// frame, m).
#[derive(Debug, Clone, Copy)]
pub(crate) struct BodyBoxes<'a> {
    pub boxes: &'a [([f32; 3], [f32; 3])],
    pub grown_m: f32,
}

/// One row's spheres, as [`SelfPairs::row`] gives them.
struct RowView<'a> {
    centre: [f32; 3],
    radius_m: f32,
    xs: &'a [f32],
    ys: &'a [f32],
    zs: &'a [f32],
    rs: &'a [f32],
    mask: &'a [bool],
    /// The outer body's spheres.
    span: Range<usize>,
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;

    /// The first overlapping pair by the canonical order and the clearance slots lowered by
    /// every pair, pair by pair: what the loops above must give.
    fn reference(
        spheres: &Spheres,
        pairs: &[(u32, u32)],
        link_of: &[usize],
        level_of: &[usize],
        slots: &mut [f32],
    ) -> Option<(usize, usize)> {
        let mut canonical = pairs.to_vec();
        canonical.sort_by_key(|&(a, b)| ((link_of[a as usize], link_of[b as usize]), (a, b)));
        if let Some(&(a, b)) = canonical.iter().find(|&&(a, b)| gap(spheres, a as usize, b as usize) < 0.0) {
            return Some((a as usize, b as usize));
        }
        let n = link_of.len();
        for &(a, b) in pairs {
            let (a, b) = (a as usize, b as usize);
            let (inner, outer) = if level_of[a] <= level_of[b] { (a, b) } else { (b, a) };
            if level_of[inner] != level_of[outer] {
                let c = &mut slots[level_of[inner] * n + outer];
                *c = c.min(gap(spheres, a, b));
            }
        }
        None
    }

    /// Seeded random spheres on random links of random levels (not always increasing along
    /// the spheres, as in a branched robot) with random pairs left out: the same hit, named
    /// the same, and bit for bit the same clearance slots as the reference, with and without
    /// clearances to measure.
    #[test]
    fn the_vectorised_loops_agree_with_the_pair_by_pair_reference() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5e1f);
        let (mut hits, mut free) = (0, 0);
        for _ in 0..20_000 {
            let n = rng.random_range(2..48);
            let mut link_of: Vec<usize> = (0..n).map(|_| rng.random_range(0..12)).collect();
            link_of.sort_unstable();
            let levels = rng.random_range(1..8);
            let link_level: Vec<usize> = (0..12).map(|_| rng.random_range(0..levels)).collect();
            let level_of: Vec<usize> = link_of.iter().map(|&l| link_level[l]).collect();
            let pairs: Vec<(u32, u32)> = (0..n)
                .flat_map(|a| (a + 1..n).map(move |b| (a as u32, b as u32)))
                .filter(|&(a, b)| link_of[a as usize] != link_of[b as usize] && rng.random_bool(0.7))
                .collect();
            let mut spheres = Spheres::new((0..n).map(|_| rng.random_range(0.01..0.1)).collect());
            let spread = rng.random_range(0.2..2.0);
            for i in 0..n {
                let mut at = || rng.random_range(-spread..spread);
                spheres.set(i, parry3d::math::Vector::new(at(), at(), at()));
            }
            let cap = if rng.random_bool(0.5) { 0.0 } else { rng.random_range(0.0..0.2) };
            let start: Vec<f32> = (0..n * levels).map(|_| rng.random_range(0.0..=cap)).collect();
            let mut expected = start.clone();
            let hit = reference(&spheres, &pairs, &link_of, &level_of, &mut expected);
            let mut bodies: Vec<Range<usize>> = Vec::new();
            for (s, &level) in level_of.iter().enumerate() {
                match bodies.last_mut() {
                    Some(r) if level_of[r.start] == level => r.end = s + 1,
                    _ => bodies.push(s..s + 1),
                }
            }
            // Boxes grown as the checker grows them for the scene: by nothing or the cap.
            let grown_m = if rng.random_bool(0.5) { 0.0 } else { cap };
            let boxes: Vec<_> = bodies.iter().map(|r| spheres.view(r.clone()).bounds(grown_m)).collect();
            let boxes = BodyBoxes { boxes: &boxes, grown_m };
            let mut self_pairs = SelfPairs::new(pairs.clone(), &link_of, &level_of, &bodies);
            assert_eq!(self_pairs.first_overlap(&spheres, &boxes), hit, "{n} spheres, {pairs:?}");
            let mut got = start;
            assert_eq!(self_pairs.lower_clearances(&spheres, &boxes, cap, &mut got).err(), hit);
            if hit.is_none() {
                assert_eq!(got, expected);
                free += 1;
            } else {
                hits += 1;
            }
        }
        assert!(hits > 2_000 && free > 2_000, "{hits} hits, {free} free");
    }
}
