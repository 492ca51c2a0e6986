//! The closest-pair query (Eq. 4) on the reference case: a 200 x 200 x 100 map with
//! 20,000 human cells and a 40-sphere robot. Target: at most 2 ms per query.
//!
//! `cargo bench -p hrc-core --bench distance`; criterion writes its JSON estimates under
//! `target/criterion/closest/*/new/estimates.json`.

use criterion::{Criterion, criterion_group, criterion_main};
use hrc_core::safety::{Capsule, Cell, CellState, DistanceQuery, GridGeometry, HumanSide, Label, RobotSide, VoxelGrid};
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

const HUMAN: Cell = Cell::new(CellState::Occupied, Label::Human);

fn empty_cell() -> VoxelGrid {
    let g = GridGeometry { origin_m: Point3::new(-2.0, -2.0, 0.0), resolution_m: 0.02, size: [200, 200, 100] };
    let mut grid = VoxelGrid::filled(0, "cell", g, Cell::FREE).unwrap();
    // A table and a machine: static cells the scan must walk past.
    grid.fill_box(
        &Point3::new(-1.0, 0.5, 0.0),
        &Point3::new(1.0, 1.5, 0.8),
        Cell::new(CellState::Occupied, Label::Static),
    );
    grid
}

/// A person standing 1 m from the robot base: a solid block of 25 x 20 x 40 = 20,000 cells.
fn person(grid: &mut VoxelGrid) {
    for z in 10..50 {
        for y in 40..60 {
            for x in 140..165 {
                grid.set([x, y, z], HUMAN);
            }
        }
    }
}

/// 20,000 human cells scattered at random over the whole map: the worst case for pruning.
fn scattered(grid: &mut VoxelGrid, rng: &mut ChaCha8Rng) {
    let mut n = 0;
    while n < 20_000 {
        let xyz = [rng.random_range(0..200), rng.random_range(0..200), rng.random_range(0..100)];
        if grid.get(xyz) == Some(Cell::FREE) {
            grid.set(xyz, HUMAN);
            n += 1;
        }
    }
}

/// 40 spheres along a bent arm reaching from the base towards the person.
fn arm() -> Vec<Capsule> {
    let base = Point3::new(0.0, -0.5, 0.2);
    (0..40)
        .map(|i| {
            let t = f64::from(i) / 39.0;
            let p = base + Vector3::new(0.9 * t, 0.3 * (t * 3.0).sin(), 0.6 * t);
            Capsule::sphere(p, 0.06 - 0.02 * t)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let spheres = arm();
    let mut q = DistanceQuery::new();
    let side = HumanSide::default();
    let mut group = c.benchmark_group("closest");

    let mut blob = empty_cell();
    person(&mut blob);
    group.bench_function("person_40_spheres", |b| {
        b.iter(|| black_box(q.closest(black_box(&blob), side, RobotSide::Geometry(&spheres))))
    });

    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut scatter = empty_cell();
    scattered(&mut scatter, &mut rng);
    group.bench_function("scattered_40_spheres", |b| {
        b.iter(|| black_box(q.closest(black_box(&scatter), side, RobotSide::Geometry(&spheres))))
    });

    // The RS4 way: robot cells from the map (the arm's spheres rasterised).
    let mut cells = blob.clone();
    for s in &spheres {
        let r = Vector3::repeat(s.radius_m);
        cells.fill_box(&(s.a_m - r), &(s.a_m + r), Cell::new(CellState::Occupied, Label::Robot));
    }
    group.bench_function("person_robot_cells", |b| {
        b.iter(|| black_box(q.closest(black_box(&cells), side, RobotSide::Cells)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
