//! Self-collision of the robot's spheres, and the gaps between the spheres that may not touch.
//!
//! Two spheres moved by the same joints keep their gap; otherwise only the joints between
//! them change it. So a pair's gap is booked to its outer sphere (the one more joints move),
//! in the slot of the inner one's level (the number of joints that move it): the edge check
//! covers it by the outer sphere's travel relative to the inner one's body, from the joints
//! past that level only (see [`motion`](super::motion)).
//!
//! A sphere is tested against every sphere of a later link it may not touch, in one
//! branch-free loop over a contiguous span of the structure of arrays (a mask leaves out the
//! pairs the SRDF allows), so the loop compiles to SIMD. With about 400 pairs on the
//! MotionBenchMaker UR5 this is cheaper than pruning them by link bounding spheres first,
//! whose branches the processor cannot predict.
//!
//! Which pair is named when several overlap does not depend on the loop: it is the first in
//! the canonical order (by link pair, then by sphere), found again by the exact test
//! [`gap`] `< 0` among the pairs of the first link with an overlap.

use super::distance::Spheres;

/// The gap between the surfaces of spheres `a` and `b` (negative: they overlap). The loops
/// below compute it the same way, term by term.
pub(crate) fn gap(spheres: &Spheres, a: usize, b: usize) -> f32 {
    let (dx, dy, dz) = (spheres.x[a] - spheres.x[b], spheres.y[a] - spheres.y[b], spheres.z[a] - spheres.z[b]);
    (dx * dx + dy * dy + dz * dz).sqrt() - (spheres.radius_m[a] + spheres.radius_m[b])
}

/// One sphere's partners: spheres `start..end`, those with `mask[mask_at + k]` set.
#[derive(Debug, Clone, Copy)]
struct Row {
    a: u32,
    start: u32,
    end: u32,
    mask_at: u32,
    /// The pairs of `a`'s link, a range of [`SelfPairs::pairs`].
    link_pairs: (u32, u32),
}

/// One inner sphere's outer partners: spheres `start..end`, those with `books[books_at + k]`
/// set, whose gaps go to the slot `level` (the inner sphere's level).
#[derive(Debug, Clone, Copy)]
struct GapRow {
    inner: u32,
    start: u32,
    end: u32,
    books_at: u32,
    level: u32,
}

/// The sphere pairs tested for self-collision.
#[derive(Debug, Clone, Default)]
pub(crate) struct SelfPairs {
    /// Canonical order: by link pair, then by sphere.
    pairs: Vec<(u32, u32)>,
    rows: Vec<Row>,
    mask: Vec<bool>,
    gap_rows: Vec<GapRow>,
    /// Per pair of a gap row: whether it is one (of a different level) whose gap is booked;
    /// the others are only tested for overlap.
    books: Vec<bool>,
    /// Per gap-row pair: whether it is tested at all.
    tested: Vec<bool>,
}

/// Rows of contiguous partner spans, one per first sphere of `pairs` (sorted): `(a, start,
/// end, partners)`.
fn spans(pairs: &[(u32, u32)]) -> impl Iterator<Item = (u32, u32, u32, &[(u32, u32)])> {
    pairs.chunk_by(|x, y| x.0 == y.0).map(|run| (run[0].0, run[0].1, run[run.len() - 1].1 + 1, run))
}

impl SelfPairs {
    /// The pairs `(a, b)`, `a < b`, of spheres whose links are `link_of[a] <= link_of[b]`
    /// (spheres in model order, links contiguous); `level_of[s]` is the number of joints that
    /// move sphere `s`.
    pub fn new(mut pairs: Vec<(u32, u32)>, link_of: &[usize], level_of: &[usize]) -> Self {
        let link_pair = |&(a, b): &(u32, u32)| (link_of[a as usize], link_of[b as usize]);
        pairs.sort_by_key(|p| (link_pair(p), *p));
        let mut by_a = pairs.clone();
        by_a.sort_unstable();
        let (mut rows, mut mask) = (Vec::new(), Vec::new());
        for (a, start, end, run) in spans(&by_a) {
            let link = link_of[a as usize];
            let first = pairs.partition_point(|p| link_of[p.0 as usize] < link) as u32;
            let last = pairs.partition_point(|p| link_of[p.0 as usize] <= link) as u32;
            rows.push(Row { a, start, end, mask_at: mask.len() as u32, link_pairs: (first, last) });
            let at = mask.len();
            mask.resize(at + (end - start) as usize, false);
            for &(_, b) in run {
                mask[at + (b - start) as usize] = true;
            }
        }
        // Keyed by the inner sphere (ties by index), which in a chain listed base first is
        // the first of the pair anyway.
        let level = |s: u32| level_of[s as usize];
        let mut by_inner: Vec<(u32, u32)> =
            by_a.iter().map(|&(a, b)| if (level(b), b) < (level(a), a) { (b, a) } else { (a, b) }).collect();
        by_inner.sort_unstable();
        let (mut gap_rows, mut books, mut tested) = (Vec::new(), Vec::new(), Vec::new());
        for (inner, start, end, run) in spans(&by_inner) {
            let at = books.len();
            gap_rows.push(GapRow { inner, start, end, books_at: at as u32, level: level(inner) as u32 });
            books.resize(at + (end - start) as usize, false);
            tested.resize(at + (end - start) as usize, false);
            for &(_, outer) in run {
                let k = at + (outer - start) as usize;
                tested[k] = true;
                books[k] = level(outer) != level(inner);
            }
        }
        Self { pairs, rows, mask, gap_rows, books, tested }
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The first overlapping pair (see the module docs), if any.
    pub fn first_overlap(&self, spheres: &Spheres) -> Option<(usize, usize)> {
        for row in &self.rows {
            let (a, span) = (row.a as usize, row.start as usize..row.end as usize);
            let (ax, ay, az, ra) = (spheres.x[a], spheres.y[a], spheres.z[a], spheres.radius_m[a]);
            let (xs, ys, zs, rs) =
                (&spheres.x[span.clone()], &spheres.y[span.clone()], &spheres.z[span.clone()], &spheres.radius_m[span]);
            let mask = &self.mask[row.mask_at as usize..][..xs.len()];
            // A count, not a flag: the compiler vectorises an integer sum.
            let mut near = 0u32;
            for k in 0..xs.len() {
                let (dx, dy, dz) = (ax - xs[k], ay - ys[k], az - zs[k]);
                let r = ra + rs[k];
                near += u32::from(mask[k] & (dx * dx + dy * dy + dz * dz < r * r));
            }
            // `d^2 < r^2` whenever the exact test holds; the converse fails only at rounding.
            if near > 0
                && let Some(hit) = self.first_of_link(spheres, row)
            {
                return Some(hit);
            }
        }
        None
    }

    /// Lowers, for every pair of different levels, the outer sphere's clearance in the slot
    /// of the inner one's level to their gap (see the module docs); or the first overlapping
    /// pair, named as [`first_overlap`](Self::first_overlap) names it. `slots_m` holds one
    /// clearance per sphere for each level but the last, slot after slot.
    pub fn lower_clearances(&self, spheres: &Spheres, slots_m: &mut [f32]) -> Result<(), (usize, usize)> {
        let n = spheres.x.len();
        let levels = slots_m.len() / n;
        let mut overlaps = 0u32;
        for row in &self.gap_rows {
            let (a, span) = (row.inner as usize, row.start as usize..row.end as usize);
            let (ax, ay, az, ra) = (spheres.x[a], spheres.y[a], spheres.z[a], spheres.radius_m[a]);
            let (xs, ys, zs, rs) = (
                &spheres.x[span.clone()],
                &spheres.y[span.clone()],
                &spheres.z[span.clone()],
                &spheres.radius_m[span.clone()],
            );
            let at = row.books_at as usize..row.books_at as usize + xs.len();
            let (books, tested) = (&self.books[at.clone()], &self.tested[at]);
            // The spheres every joint moves have no slot of their own: their rows book nothing.
            let cs = &mut slots_m[(row.level as usize).min(levels - 1) * n..][span];
            for k in 0..xs.len() {
                let (dx, dy, dz) = (ax - xs[k], ay - ys[k], az - zs[k]);
                let gap = (dx * dx + dy * dy + dz * dz).sqrt() - (ra + rs[k]);
                overlaps += u32::from(tested[k] & (gap < 0.0));
                let c = cs[k];
                cs[k] = if books[k] & (gap < c) { gap } else { c };
            }
        }
        match overlaps {
            0 => Ok(()),
            // Rounding may make the exact test disagree: then the pair is not an overlap.
            _ => self.first_overlap(spheres).map_or(Ok(()), Err),
        }
    }

    /// The first pair in canonical order of `row`'s link that overlaps by the exact test.
    fn first_of_link(&self, spheres: &Spheres, row: &Row) -> Option<(usize, usize)> {
        self.pairs[row.link_pairs.0 as usize..row.link_pairs.1 as usize].iter().find_map(|&(a, b)| {
            let (a, b) = (a as usize, b as usize);
            (gap(spheres, a, b) < 0.0).then_some((a, b))
        })
    }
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
            let self_pairs = SelfPairs::new(pairs.clone(), &link_of, &level_of);
            assert_eq!(self_pairs.first_overlap(&spheres), hit, "{n} spheres, {pairs:?}");
            let mut got = start;
            assert_eq!(self_pairs.lower_clearances(&spheres, &mut got).err(), hit);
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
