//! Sphere covers of a link's collision surface: the robot side of every distance (Eq. 15) and
//! collision query, computed from the triangles of a mesh.
//!
//! A sphere is convex, so a sphere that holds a triangle's three corners holds the whole
//! triangle. The cover assigns every triangle, whole, to one sphere that holds its corners:
//! every point of the surface is inside the cover, exactly (up to rounding), with no sampling
//! tolerance. Long triangles are first cut (longest-edge bisection) so that no sphere has to
//! span one from end to end.
//!
//! Clustering is top-down: one sphere around everything, then the widest sphere is split in
//! two across the principal axis of its triangles' centres, while it is much wider than the
//! body it covers (radius above [`CoverOptions::slack`] times the half-width of its points
//! across that axis) and the link has fewer than [`CoverOptions::max_spheres`]. Deterministic:
//! no random choice.

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

use super::Sphere;

/// A triangle, three corners, metres, in the frame the cover is wanted in.
pub type Triangle = [Point3<f64>; 3];

/// How fine a cover is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverOptions {
    /// Longest triangle edge after cutting, m: the finest a sphere boundary can follow the body.
    pub edge_m: f64,
    /// The most spheres on one link.
    pub max_spheres: usize,
    /// A sphere is split while its radius exceeds this many times its body's half-width.
    pub slack: f64,
    /// A sphere this small is never split, m.
    pub min_radius_m: f64,
}

impl Default for CoverOptions {
    fn default() -> Self {
        Self { edge_m: 0.02, max_spheres: 12, slack: 1.25, min_radius_m: 0.01 }
    }
}

/// Spheres that hold every triangle. Empty input gives no sphere; non-finite corners are
/// the caller's to refuse.
pub fn cover_triangles(triangles: &[Triangle], options: &CoverOptions) -> Vec<Sphere> {
    let mut pieces = Vec::new();
    for t in triangles {
        cut(*t, options.edge_m, 0, &mut pieces);
    }
    if pieces.is_empty() {
        return Vec::new();
    }
    let mut clusters = vec![Cluster::new((0..pieces.len()).collect(), &pieces)];
    while clusters.len() < options.max_spheres {
        let Some(widest) = (0..clusters.len())
            .filter(|&k| clusters[k].splittable(options))
            .max_by(|&a, &b| clusters[a].sphere.radius_m.total_cmp(&clusters[b].sphere.radius_m))
        else {
            break;
        };
        match clusters[widest].split(&pieces) {
            Some((a, b)) => {
                clusters[widest] = a;
                clusters.push(b);
            }
            None => clusters[widest].frozen = true,
        }
    }
    clusters.into_iter().map(|c| c.sphere).collect()
}

/// How far `p` lies outside the cover, m; 0 inside.
#[cfg(test)]
pub(crate) fn outside_m(spheres: &[Sphere], p: &Point3<f64>) -> f64 {
    spheres.iter().map(|s| ((p - s.centre_m).norm() - s.radius_m).max(0.0)).fold(f64::INFINITY, f64::min)
}

/// Deep enough for an edge of 1000 m cut to 1 mm; bounds the work on hostile input.
const MAX_CUT_DEPTH: u32 = 40;

fn cut(t: Triangle, edge_m: f64, depth: u32, out: &mut Vec<Triangle>) {
    let edges = [(0, 1, 2), (1, 2, 0), (2, 0, 1)];
    let (i, j, k) = edges
        .into_iter()
        .max_by(|a, b| (t[a.0] - t[a.1]).norm().total_cmp(&(t[b.0] - t[b.1]).norm()))
        .unwrap_or((0, 1, 2));
    if (t[i] - t[j]).norm() <= edge_m || depth >= MAX_CUT_DEPTH {
        out.push(t);
        return;
    }
    let mid = nalgebra::center(&t[i], &t[j]);
    cut([t[i], mid, t[k]], edge_m, depth + 1, out);
    cut([mid, t[j], t[k]], edge_m, depth + 1, out);
}

struct Cluster {
    members: Vec<usize>,
    sphere: Sphere,
    /// Principal axis of the members' centres, and the points' half-width across it.
    axis: Vector3<f64>,
    half_width_m: f64,
    frozen: bool,
}

impl Cluster {
    fn new(members: Vec<usize>, pieces: &[Triangle]) -> Self {
        let corners: Vec<Point3<f64>> = members.iter().flat_map(|&m| pieces[m]).collect();
        let centres: Vec<Point3<f64>> = members.iter().map(|&m| centroid(&pieces[m])).collect();
        let (axis, second) = principal_axes(&centres);
        let half_width_m = half_extent(&corners, &second);
        Self { members, sphere: enclosing_sphere(&corners), axis, half_width_m, frozen: false }
    }

    fn splittable(&self, o: &CoverOptions) -> bool {
        !self.frozen
            && self.members.len() > 1
            && self.sphere.radius_m > o.min_radius_m
            && self.sphere.radius_m > o.slack * self.half_width_m
    }

    /// Two halves across the principal axis at the centres' mean, or `None` when one side
    /// would be empty (all centres at one point).
    fn split(&self, pieces: &[Triangle]) -> Option<(Self, Self)> {
        let at = |m: usize| centroid(&pieces[m]).coords.dot(&self.axis);
        let mean = self.members.iter().map(|&m| at(m)).sum::<f64>() / self.members.len() as f64;
        let (low, high): (Vec<usize>, Vec<usize>) = self.members.iter().partition(|&&m| at(m) < mean);
        if low.is_empty() || high.is_empty() {
            return None;
        }
        Some((Self::new(low, pieces), Self::new(high, pieces)))
    }
}

fn centroid(t: &Triangle) -> Point3<f64> {
    Point3::from((t[0].coords + t[1].coords + t[2].coords) / 3.0)
}

/// The largest and second-largest principal directions of `points` (unit vectors).
fn principal_axes(points: &[Point3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    let n = points.len().max(1) as f64;
    let mean = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let covariance = points.iter().fold(Matrix3::zeros(), |s, p| {
        let d = p.coords - mean;
        s + d * d.transpose()
    }) / n;
    let eigen = SymmetricEigen::new(covariance);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    (eigen.eigenvectors.column(order[0]).into(), eigen.eigenvectors.column(order[1]).into())
}

/// Half the extent of `points` along `direction`.
fn half_extent(points: &[Point3<f64>], direction: &Vector3<f64>) -> f64 {
    let (lo, hi) = points
        .iter()
        .map(|p| p.coords.dot(direction))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
    ((hi - lo) / 2.0).max(0.0)
}

/// Bădoiu-Clarkson iterations towards the smallest enclosing sphere.
const ENCLOSING_ITERATIONS: usize = 96;

/// A sphere that holds every point: the centre approaches the smallest enclosing sphere's
/// (Bădoiu and Clarkson: step towards the farthest point by 1/(i+1)), the best centre seen is
/// kept, and the radius is the exact largest distance from it, so containment never depends
/// on convergence.
fn enclosing_sphere(points: &[Point3<f64>]) -> Sphere {
    let farthest = |c: &Point3<f64>| {
        points
            .iter()
            .map(|p| (p, (p - c).norm_squared()))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map_or((*c, 0.0), |(p, d2)| (*p, d2))
    };
    let (lo, hi) =
        points.iter().fold((Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| {
            (lo.inf(&p.coords), hi.sup(&p.coords))
        });
    let mut centre = Point3::from((lo + hi) / 2.0);
    let mut best = (centre, f64::INFINITY);
    for i in 1..=ENCLOSING_ITERATIONS {
        let (far, d2) = farthest(&centre);
        if d2 < best.1 {
            best = (centre, d2);
        }
        centre += (far - centre) / (i as f64 + 1.0);
    }
    let last = farthest(&centre).1;
    let (centre, d2) = if last < best.1 { (centre, last) } else { best };
    Sphere { centre_m: centre, radius_m: d2.sqrt() * (1.0 + 1e-12) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A closed cylinder of radius `r` and length `l` along x, as triangles.
    fn cylinder(r: f64, l: f64, segments: usize) -> Vec<Triangle> {
        let ring = |x: f64| -> Vec<Point3<f64>> {
            (0..segments)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / segments as f64;
                    Point3::new(x, r * a.cos(), r * a.sin())
                })
                .collect()
        };
        let (a, b) = (ring(0.0), ring(l));
        let mut t = Vec::new();
        for k in 0..segments {
            let n = (k + 1) % segments;
            t.push([a[k], a[n], b[k]]);
            t.push([a[n], b[n], b[k]]);
            t.push([Point3::new(0.0, 0.0, 0.0), a[n], a[k]]);
            t.push([Point3::new(l, 0.0, 0.0), b[k], b[n]]);
        }
        t
    }

    #[test]
    fn every_point_of_every_triangle_is_inside() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for (r, l) in [(0.075, 0.8), (0.05, 0.1), (0.2, 0.05)] {
            let mesh = cylinder(r, l, 24);
            let cover = cover_triangles(&mesh, &CoverOptions::default());
            assert!(!cover.is_empty() && cover.len() <= CoverOptions::default().max_spheres);
            for t in &mesh {
                for _ in 0..50 {
                    let (u, v): (f64, f64) = (rng.random(), rng.random());
                    let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
                    let p = t[0] + (t[1] - t[0]) * u + (t[2] - t[0]) * v;
                    assert!(outside_m(&cover, &p) < 1e-9, "{p} outside the cover of a {r} x {l} cylinder");
                }
            }
        }
    }

    #[test]
    fn a_long_body_gets_tight_spheres_and_a_compact_one_few() {
        let long = cover_triangles(&cylinder(0.075, 0.8, 24), &CoverOptions::default());
        let widest = long.iter().map(|s| s.radius_m).fold(0.0, f64::max);
        assert!(long.len() >= 5, "{} spheres", long.len());
        assert!(widest < 0.075 * 1.6, "widest sphere {widest} m on a 0.075 m arm");
        let compact = cover_triangles(&cylinder(0.05, 0.05, 24), &CoverOptions::default());
        assert!(compact.len() <= 3, "{compact:?}");
    }

    #[test]
    fn degenerate_input_gives_a_cover_or_none() {
        assert!(cover_triangles(&[], &CoverOptions::default()).is_empty());
        let p = Point3::new(1.0, 2.0, 3.0);
        let point = cover_triangles(&[[p, p, p]; 4], &CoverOptions::default());
        assert_eq!(point.len(), 1);
        assert!(outside_m(&point, &p) == 0.0);
    }
}
