//! Seeded random jobs, for the tests and `hrc bench schedule`.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Capability, Job, Task};

/// A random job of `n` tasks: each earlier task precedes a later one with probability
/// `2 / n` (sparse DAGs with long chains and parallel branches); half the tasks can be done
/// by both actors, a quarter by each alone; whole-second times of 1-30 s and costs in tenths
/// (exact sums, so optima compare exactly).
pub fn random_job(n: usize, seed: u64) -> Job {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p = (2.0 / n as f64).min(1.0);
    let tasks = (0..n)
        .map(|j| {
            let cap = |rng: &mut ChaCha8Rng| Capability {
                time_s: f64::from(rng.random_range(1..=30u32)),
                cost: f64::from(rng.random_range(1..=10u32)) / 10.0,
            };
            let (human, robot) = match rng.random_range(0..4) {
                0 => (Some(cap(&mut rng)), None),
                1 => (None, Some(cap(&mut rng))),
                _ => (Some(cap(&mut rng)), Some(cap(&mut rng))),
            };
            let after = (0..j).filter(|_| rng.random_bool(p)).map(|i| format!("t{i}")).collect();
            Task { id: format!("t{j}"), name: String::new(), human, robot, after, quality: Default::default() }
        })
        .collect();
    Job { name: format!("random-{n}-{seed}"), tasks, quality_bounds: Default::default() }
}
