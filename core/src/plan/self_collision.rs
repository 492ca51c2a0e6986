//! Self-collision of the robot's spheres, and the clearance each sphere keeps from the spheres
//! it may not touch.
//!
//! A sphere is tested against every sphere of a later link it may not touch, in one
//! branch-free loop over a contiguous span of the structure of arrays (a mask leaves out the
//! pairs the SRDF allows), so the loop compiles to SIMD. With about 400 pairs on the
//! MotionBenchMaker UR5 this is cheaper than pruning them by link bounding spheres first,
//! whose branches the processor cannot predict.
//!
//! Which pair is named when several overlap does not depend on the loop: it is the first in
//! the canonical order (by link pair, then by sphere), found again by the exact test
//! [`half_gap`] `< 0` among the pairs of the first link with an overlap.

use super::distance::Spheres;

/// Half the gap between spheres `a` and `b`: the clearance each may keep so that they cannot
/// meet (negative: they overlap). The loops below compute it the same way, term by term.
pub(crate) fn half_gap(spheres: &Spheres, a: usize, b: usize) -> f32 {
    let (dx, dy, dz) = (spheres.x[a] - spheres.x[b], spheres.y[a] - spheres.y[b], spheres.z[a] - spheres.z[b]);
    0.5 * ((dx * dx + dy * dy + dz * dz).sqrt() - (spheres.radius_m[a] + spheres.radius_m[b]))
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

/// The sphere pairs tested for self-collision.
#[derive(Debug, Clone, Default)]
pub(crate) struct SelfPairs {
    /// Canonical order: by link pair, then by sphere.
    pairs: Vec<(u32, u32)>,
    rows: Vec<Row>,
    mask: Vec<bool>,
}

impl SelfPairs {
    /// The pairs `(a, b)`, `a < b`, of spheres whose links are `link_of[a] <= link_of[b]`
    /// (spheres in model order, links contiguous).
    pub fn new(mut pairs: Vec<(u32, u32)>, link_of: &[usize]) -> Self {
        let link_pair = |&(a, b): &(u32, u32)| (link_of[a as usize], link_of[b as usize]);
        pairs.sort_by_key(|p| (link_pair(p), *p));
        let mut by_a = pairs.clone();
        by_a.sort_unstable();
        let (mut rows, mut mask) = (Vec::new(), Vec::new());
        for run in by_a.chunk_by(|x, y| x.0 == y.0) {
            let (a, start, end) = (run[0].0, run[0].1, run[run.len() - 1].1 + 1);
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
        Self { pairs, rows, mask }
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

    /// Lowers each sphere's clearance to half its gap to any partner closer than twice the
    /// clearance of either, so that two spheres that each keep within their clearance cannot
    /// meet; or the first overlapping pair.
    /// `scratch` is as long as `clearances_m`.
    pub fn lower_clearances(
        &self,
        spheres: &Spheres,
        clearances_m: &mut [f32],
        scratch: &mut [f32],
    ) -> Result<(), (usize, usize)> {
        for row in &self.rows {
            let (a, span) = (row.a as usize, row.start as usize..row.end as usize);
            let (ax, ay, az, ra) = (spheres.x[a], spheres.y[a], spheres.z[a], spheres.radius_m[a]);
            let (xs, ys, zs, rs) = (
                &spheres.x[span.clone()],
                &spheres.y[span.clone()],
                &spheres.z[span.clone()],
                &spheres.radius_m[span.clone()],
            );
            let mask = &self.mask[row.mask_at as usize..][..xs.len()];
            // `a` comes before its partners, so its clearance is not among theirs.
            let (head, tail) = clearances_m.split_at_mut(row.start as usize);
            let cs = &mut tail[..xs.len()];
            let gaps = &mut scratch[..xs.len()];
            let ca = head[a];
            let mut overlaps = 0u32;
            for k in 0..xs.len() {
                let (dx, dy, dz) = (ax - xs[k], ay - ys[k], az - zs[k]);
                let d2 = dx * dx + dy * dy + dz * dz;
                let r = ra + rs[k];
                let cb = cs[k];
                let reach = r + 2.0 * if ca > cb { ca } else { cb };
                let gap = 0.5 * (d2.sqrt() - r);
                overlaps += u32::from(mask[k] & (gap < 0.0));
                // Pairs farther apart than `reach` cannot lower either clearance.
                let gap = if mask[k] & (d2 < reach * reach) { gap } else { f32::INFINITY };
                cs[k] = if gap < cb { gap } else { cb };
                gaps[k] = gap;
            }
            if overlaps > 0
                && let Some(hit) = self.first_of_link(spheres, row)
            {
                return Err(hit);
            }
            // Apart from the loop: a floating-point minimum would keep it from vectorising.
            head[a] = gaps.iter().fold(ca, |c, &g| if g < c { g } else { c });
        }
        Ok(())
    }

    /// The first pair in canonical order of `row`'s link that overlaps by the exact test.
    fn first_of_link(&self, spheres: &Spheres, row: &Row) -> Option<(usize, usize)> {
        self.pairs[row.link_pairs.0 as usize..row.link_pairs.1 as usize].iter().find_map(|&(a, b)| {
            let (a, b) = (a as usize, b as usize);
            (half_gap(spheres, a, b) < 0.0).then_some((a, b))
        })
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;

    /// The first overlapping pair by the canonical order and the clearances lowered by every
    /// pair, pair by pair: what the loops above must give.
    fn reference(spheres: &Spheres, pairs: &[(u32, u32)], link_of: &[usize], c: &mut [f32]) -> Option<(usize, usize)> {
        let mut canonical = pairs.to_vec();
        canonical.sort_by_key(|&(a, b)| ((link_of[a as usize], link_of[b as usize]), (a, b)));
        if let Some(&(a, b)) = canonical.iter().find(|&&(a, b)| half_gap(spheres, a as usize, b as usize) < 0.0) {
            return Some((a as usize, b as usize));
        }
        for &(a, b) in pairs {
            let gap = half_gap(spheres, a as usize, b as usize);
            c[a as usize] = c[a as usize].min(gap);
            c[b as usize] = c[b as usize].min(gap);
        }
        None
    }

    /// Seeded random spheres on random links with random pairs left out: the same hit, named
    /// the same, and bit for bit the same clearances as the reference, with and without
    /// clearances to measure.
    #[test]
    fn the_vectorised_loops_agree_with_the_pair_by_pair_reference() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5e1f);
        let (mut hits, mut free) = (0, 0);
        for _ in 0..20_000 {
            let n = rng.random_range(2..48);
            let mut link_of: Vec<usize> = (0..n).map(|_| rng.random_range(0..12)).collect();
            link_of.sort_unstable();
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
            let start: Vec<f32> = (0..n).map(|_| rng.random_range(0.0..=cap)).collect();
            let mut expected = start.clone();
            let hit = reference(&spheres, &pairs, &link_of, &mut expected);
            let self_pairs = SelfPairs::new(pairs.clone(), &link_of);
            assert_eq!(self_pairs.first_overlap(&spheres), hit, "{n} spheres, {pairs:?}");
            let (mut got, mut scratch) = (start, vec![0.0; n]);
            assert_eq!(self_pairs.lower_clearances(&spheres, &mut got, &mut scratch).err(), hit);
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
