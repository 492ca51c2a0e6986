//! Distances from many sphere centres to one scene primitive at once, `f32`, written for the
//! robot's spheres as a structure of arrays (`x`, `y`, `z` apart) so that the loop over them
//! compiles to SIMD on stable Rust without intrinsics: straight-line arithmetic, no branches
//! (comparisons written as selects), no calls into `parry3d`. This is the data layout of VAMP
//! (Thomason, Kingston & Kavraki, "Motions in Microseconds via Vectorized Sampling-Based
//! Planning", ICRA 2024), which vectorises the sphere-versus-primitive tests.
//!
//! Each primitive keeps its pose as the rotation matrix from the base frame to its own frame
//! and its position, base frame, metres. The distance is that of the solid (0 inside), as
//! `parry3d`'s `distance_to_point(.., solid = true)` gives it; the two differ by rounding only,
//! at most [`FAST_ERROR_M`] (what the scene's callers account for; see [`Scene::clearances`]).
//!
//! [`Scene::clearances`]: crate::plan::Scene

use parry3d::math::{Matrix, Pose};

use super::primitive::Primitive;

/// Bound on the difference between a distance here and `parry3d`'s for the same point and
/// primitive, m: rounding of `f32` over a few metres (about 1e-7 per operation on
/// coordinates up to 4 m), with a margin; the tests measure it on random points.
pub const FAST_ERROR_M: f32 = 4e-6;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Half extents along the local axes.
    Box,
    /// `[radius, half height]`, axis along the local y axis (`parry3d`'s convention).
    Cylinder,
    /// `[radius]`.
    Sphere,
}

/// One primitive, ready for [`distances`](Self::distances).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placed {
    kind: Kind,
    /// Rows of the rotation from the base frame to the primitive's frame.
    rows: [[f32; 3]; 3],
    /// The primitive's origin, base frame, m.
    origin_m: [f32; 3],
    /// Sizes, m, as [`Kind`] says.
    dims_m: [f32; 3],
}

/// Spheres as a structure of arrays: centres (base frame, m) and radii (m), one index per
/// sphere.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SphereSoa<'a> {
    pub x: &'a [f32],
    pub y: &'a [f32],
    pub z: &'a [f32],
    pub radius_m: &'a [f32],
}

impl SphereSoa<'_> {
    pub fn len(&self) -> usize {
        self.radius_m.len()
    }
}

/// The storage behind [`SphereSoa`].
#[derive(Debug, Clone, Default)]
pub(crate) struct Spheres {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
    pub radius_m: Vec<f32>,
}

impl Spheres {
    /// `n` spheres of the given radii, centres at the origin.
    pub fn new(radius_m: Vec<f32>) -> Self {
        let n = radius_m.len();
        Self { x: vec![0.0; n], y: vec![0.0; n], z: vec![0.0; n], radius_m }
    }

    /// Sphere `i`'s centre, base frame, m.
    pub fn centre(&self, i: usize) -> parry3d::math::Vector {
        parry3d::math::Vector::new(self.x[i], self.y[i], self.z[i])
    }

    /// Sets sphere `i`'s centre, base frame, m.
    #[cfg(test)]
    pub fn set(&mut self, i: usize, centre_m: parry3d::math::Vector) {
        (self.x[i], self.y[i], self.z[i]) = (centre_m.x, centre_m.y, centre_m.z);
    }

    pub fn view(&self, range: std::ops::Range<usize>) -> SphereSoa<'_> {
        SphereSoa {
            x: &self.x[range.clone()],
            y: &self.y[range.clone()],
            z: &self.z[range.clone()],
            radius_m: &self.radius_m[range],
        }
    }
}

impl Placed {
    pub fn new(primitive: &Primitive, pose: &Pose) -> Self {
        // The columns of the primitive's rotation are the rows of its inverse.
        let m = Matrix::from_quat(pose.rotation);
        let rows = [m.x_axis.to_array(), m.y_axis.to_array(), m.z_axis.to_array()];
        let (kind, dims_m) = match primitive {
            Primitive::Box(c) => (Kind::Box, c.half_extents.to_array()),
            Primitive::Cylinder(c) => (Kind::Cylinder, [c.radius, c.half_height, 0.0]),
            Primitive::Sphere(b) => (Kind::Sphere, [b.radius, 0.0, 0.0]),
        };
        Self { kind, rows, origin_m: pose.translation.to_array(), dims_m }
    }

    /// Per sphere, its clearance to this primitive: the distance from its centre to the solid
    /// minus its radius (negative: it penetrates), into `out` (as long as `spheres`).
    #[inline(always)]
    pub fn clearances(&self, spheres: SphereSoa<'_>, out: &mut [f32]) {
        let [r0, r1, r2] = self.rows;
        let [ox, oy, oz] = self.origin_m;
        let [d0, d1, d2] = self.dims_m;
        let n = spheres.len();
        let (xs, ys, zs, rs, out) =
            (&spheres.x[..n], &spheres.y[..n], &spheres.z[..n], &spheres.radius_m[..n], &mut out[..n]);
        // One loop per kind, so that the body the compiler vectorises has no branch on it.
        macro_rules! each {
            (|$lx:ident, $ly:ident, $lz:ident| $dist:expr) => {
                for i in 0..n {
                    let (px, py, pz) = (xs[i] - ox, ys[i] - oy, zs[i] - oz);
                    let $lx = r0[0] * px + r0[1] * py + r0[2] * pz;
                    let $ly = r1[0] * px + r1[1] * py + r1[2] * pz;
                    let $lz = r2[0] * px + r2[1] * py + r2[2] * pz;
                    out[i] = $dist - rs[i];
                }
            };
        }
        match self.kind {
            Kind::Box => each!(|lx, ly, lz| {
                let (ex, ey, ez) = (pos(lx.abs() - d0), pos(ly.abs() - d1), pos(lz.abs() - d2));
                (ex * ex + ey * ey + ez * ez).sqrt()
            }),
            Kind::Cylinder => each!(|lx, ly, lz| {
                let radial = pos((lx * lx + lz * lz).sqrt() - d0);
                let axial = pos(ly.abs() - d1);
                (radial * radial + axial * axial).sqrt()
            }),
            Kind::Sphere => each!(|lx, ly, lz| pos((lx * lx + ly * ly + lz * lz).sqrt() - d0)),
        }
    }
}

/// Axis-aligned bounding boxes (base frame, m) as a structure of arrays, for the first, cheap
/// test of every obstacle against a ball. The arrays are padded to whole blocks of
/// [`BLOCK`] with empty boxes (`lo` above `hi`), which overlap nothing.
#[derive(Debug, Clone, Default)]
pub(crate) struct Boxes {
    len: usize,
    lo: [Vec<f32>; 3],
    hi: [Vec<f32>; 3],
}

/// Boxes tested per pass of [`Boxes::overlapping`]: a fixed-size block the compiler
/// vectorises.
const BLOCK: usize = 8;

impl Boxes {
    pub fn push(&mut self, b: &parry3d::bounding_volume::Aabb) {
        if self.len.is_multiple_of(BLOCK) {
            for (lo, hi) in self.lo.iter_mut().zip(self.hi.iter_mut()) {
                lo.resize(self.len + BLOCK, f32::INFINITY);
                hi.resize(self.len + BLOCK, f32::NEG_INFINITY);
            }
        }
        for (k, (lo, hi)) in self.lo.iter_mut().zip(self.hi.iter_mut()).enumerate() {
            (lo[self.len], hi[self.len]) = (b.mins[k], b.maxs[k]);
        }
        self.len += 1;
    }

    /// The squared distance from `p` to box `i`.
    pub fn distance2(&self, i: usize, p: parry3d::math::Vector) -> f32 {
        let g = |k: usize, c: f32| pos(gap(self.lo[k][i], self.hi[k][i], c));
        let (x, y, z) = (g(0, p.x), g(1, p.y), g(2, p.z));
        x * x + y * y + z * z
    }

    /// Appends to `out` the boxes that overlap the box `[lo, hi]` (base frame, m), in order:
    /// the only obstacles any ball inside it can touch.
    #[inline(always)]
    pub fn overlapping(&self, lo: [f32; 3], hi: [f32; 3], out: &mut Vec<u32>) {
        for start in (0..self.lo[0].len()).step_by(BLOCK) {
            let mut apart = [false; BLOCK];
            for k in 0..3 {
                let los: &[f32; BLOCK] = self.lo[k][start..][..BLOCK].try_into().expect("whole blocks");
                let his: &[f32; BLOCK] = self.hi[k][start..][..BLOCK].try_into().expect("whole blocks");
                for j in 0..BLOCK {
                    apart[j] |= (los[j] > hi[k]) | (his[j] < lo[k]);
                }
            }
            let mut near = (0..BLOCK).fold(0u32, |m, j| m | (u32::from(!apart[j]) << j));
            while near != 0 {
                out.push((start + near.trailing_zeros() as usize) as u32);
                near &= near - 1;
            }
        }
    }
}

impl SphereSoa<'_> {
    /// The bounding box of the spheres, each grown by `margin_m` (base frame, m).
    ///
    /// Over [`BOUNDS_WIDTH`] running bounds at once, joined at the end: one running bound
    /// made each sphere wait for the last one's comparison, and did not vectorise. A box is
    /// the same whatever the order of its spheres (its ends are among their values; a zero
    /// may come out of the other sign, which no comparison tells apart).
    #[inline(always)]
    pub fn bounds(&self, margin_m: f32) -> ([f32; 3], [f32; 3]) {
        const W: usize = BOUNDS_WIDTH;
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for (k, c) in [self.x, self.y, self.z].into_iter().enumerate() {
            let (mut lo_w, mut hi_w) = ([f32::INFINITY; W], [f32::NEG_INFINITY; W]);
            let mut widen = |l: usize, c: f32, r: f32| {
                let r = r + margin_m;
                lo_w[l] = if c - r < lo_w[l] { c - r } else { lo_w[l] };
                hi_w[l] = if c + r > hi_w[l] { c + r } else { hi_w[l] };
            };
            let (cs, rs) = (c.chunks_exact(W), self.radius_m.chunks_exact(W));
            let (c_rest, r_rest) = (cs.remainder(), rs.remainder());
            for (c, r) in cs.zip(rs) {
                for l in 0..W {
                    widen(l, c[l], r[l]);
                }
            }
            for (&c, &r) in c_rest.iter().zip(r_rest) {
                widen(0, c, r);
            }
            lo[k] = halve(lo_w, |a, b| if b < a { b } else { a });
            hi[k] = halve(hi_w, |a, b| if b > a { b } else { a });
        }
        (lo, hi)
    }
}

/// The one of `x` that `pick` keeps, by halves (a pairwise fold, which vectorises).
#[inline(always)]
fn halve(x: [f32; BOUNDS_WIDTH], pick: impl Fn(f32, f32) -> f32) -> f32 {
    let x: [f32; 4] = std::array::from_fn(|l| pick(x[l], x[l + 4]));
    let x: [f32; 2] = std::array::from_fn(|l| pick(x[l], x[l + 2]));
    pick(x[0], x[1])
}

/// Running bounds that [`SphereSoa::bounds`] keeps at once: one AVX2 register of `f32`, and
/// as many as the lanes of `all_free`, whose bodies hold a whole multiple of them (a sphere
/// per lane), so that those take no remainder.
const BOUNDS_WIDTH: usize = 8;

/// How far `c` lies outside `[lo, hi]` (negative inside), as `glam`'s `(lo - c).max(c - hi)`.
#[inline(always)]
fn gap(lo: f32, hi: f32, c: f32) -> f32 {
    let (below, above) = (lo - c, c - hi);
    if below > above { below } else { above }
}

/// `max(x, 0)` as a select, which vectorises (`f32::max` must also handle NaN).
#[inline(always)]
fn pos(x: f32) -> f32 {
    if x > 0.0 { x } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use parry3d::math::Vector;
    use parry3d::shape::{Ball, Cuboid, Cylinder};
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::plan::Scene;

    /// A scene of a few boxes, cylinders and balls of random sizes and poses.
    fn random_scene(rng: &mut rand_chacha::ChaCha8Rng) -> Scene {
        let mut scene = Scene::default();
        for k in 0..rng.random_range(1..6) {
            let pose = crate::plan::test_rng::pose(rng, 1.5, -0.5..2.0);
            let mut size = || rng.random_range(0.002..0.6f32);
            let primitive = match k % 3 {
                0 => Primitive::Box(Cuboid::new(Vector::new(size(), size(), size()))),
                1 => Primitive::Cylinder(Cylinder::new(size(), size())),
                _ => Primitive::Sphere(Ball::new(size())),
            };
            scene.push(format!("o{k}"), primitive, &pose);
        }
        scene
    }

    /// Seeded random spheres, 0 to 70 of them: the box is that of one running bound per axis,
    /// sphere after sphere.
    #[test]
    fn bounds_are_those_of_one_sphere_after_another() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
        for case in 0..2000 {
            let n = rng.random_range(0..70);
            let mut draw = |lo: f32, hi: f32| (0..n).map(|_| rng.random_range(lo..hi)).collect::<Vec<f32>>();
            let (x, y, z, r) = (draw(-2.0, 2.0), draw(-2.0, 2.0), draw(-2.0, 2.0), draw(0.0, 0.2));
            let margin_m = [0.0, 0.05][case % 2];
            let soa = SphereSoa { x: &x, y: &y, z: &z, radius_m: &r };
            let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
            for (k, c) in [&x, &y, &z].into_iter().enumerate() {
                for (&c, &r) in c.iter().zip(&r) {
                    lo[k] = lo[k].min(c - (r + margin_m));
                    hi[k] = hi[k].max(c + (r + margin_m));
                }
            }
            assert_eq!(soa.bounds(margin_m), (lo, hi), "case {case}: {n} spheres");
        }
    }

    /// Ruckig-style: many seeded random cases. Centres anywhere near the obstacles, and radii
    /// set to the reference distance give or take a few FAST_ERROR_M, so that the band where
    /// rounding could decide is exercised as much as the clear cases.
    #[test]
    fn fast_clearances_agree_with_the_parry_reference_on_random_spheres() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x50a);
        let (mut cases, mut hits, mut in_band, mut worst) = (0, 0, 0, 0.0f32);
        while cases < 100_000 {
            let scene = random_scene(&mut rng);
            let all: Vec<u32> = (0..scene.obstacles().len() as u32).collect();
            for _ in 0..500 {
                let o = rng.random_range(0..scene.obstacles().len());
                let obstacle = &scene.obstacles()[o];
                let p = obstacle.pose.translation
                    + Vector::new(
                        rng.random_range(-0.8..0.8),
                        rng.random_range(-0.8..0.8),
                        rng.random_range(-0.8..0.8),
                    );
                let reference_m = obstacle.primitive.distance_to_point(&obstacle.pose, p);
                let mut fast = [0.0];
                let one = SphereSoa { x: &[p.x], y: &[p.y], z: &[p.z], radius_m: &[0.0] };
                Placed::new(&obstacle.primitive, &obstacle.pose).clearances(one, &mut fast);
                worst = worst.max((fast[0] - reference_m).abs());
                let radius = if rng.random_bool(0.5) {
                    (reference_m + rng.random_range(-3.0..3.0) * FAST_ERROR_M).max(1e-4)
                } else {
                    rng.random_range(0.01..0.1)
                };
                let cap = if rng.random_bool(0.5) { 0.0 } else { 0.1 };
                let reference = scene.sphere_clearance(p, radius, cap, &all);
                let (mut scratch, mut got) = ([0.0], [0.0]);
                let soa = SphereSoa { x: &[p.x], y: &[p.y], z: &[p.z], radius_m: &[radius] };
                let fast = scene.clearances(soa, cap, &all, &mut scratch, &mut got).map(|()| got[0]);
                match (reference, fast) {
                    (Err(a), Err((0, b))) => {
                        assert_eq!(a, b, "case {cases}: a different obstacle first");
                        hits += 1;
                    }
                    (Ok(r), Ok(f)) => {
                        assert!(f <= r && f >= r - 2.0 * FAST_ERROR_M, "case {cases}: clearance {f} against {r}");
                    }
                    other => panic!("case {cases}: decisions differ: {other:?} ({p:?}, radius {radius})"),
                }
                in_band += usize::from((reference_m - radius).abs() <= FAST_ERROR_M);
                cases += 1;
            }
        }
        assert!(worst <= FAST_ERROR_M / 4.0, "rounding reaches {worst} m, the bound is {FAST_ERROR_M}");
        assert!(hits > 20_000 && in_band > 10_000, "{hits} collisions, {in_band} within the band");
    }
}
