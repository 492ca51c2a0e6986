//! The one-variable problem of Eq. 17: the largest scaling `alpha` of the path velocity that
//! keeps every speed point below the ISO/TS 15066 bound and the joints within their limits.
//!
//! Every constraint of Eq. 17 is linear in the one variable, `c alpha <= b`, so its feasible
//! set is an interval and the optimum its upper end: [`solve`] finds it exactly by interval
//! intersection in a few hundred nanoseconds. [`solve_reference`] states the same problem as
//! a linear program for the `clarabel` interior-point solver, the check that the fast path
//! solves what the paper writes.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// One constraint `c * alpha <= b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub c: f64,
    pub b: f64,
}

/// Eq. 17 for one tick.
///
/// `hard` holds the rows safety never gives up: the speed bound along `n_RH` of every speed
/// point (`J_ri q' s_dot alpha <= v_max`) and the joint speed limits; `accel` the joint
/// acceleration limits (`q_ddot_min <= (q' s_dot alpha - q_dot) / T <= q_ddot_max`), which are
/// given up when they conflict with the hard rows. `0 <= alpha <= delta_s` is implicit.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Problem {
    pub hard: Vec<Row>,
    pub accel: Vec<Row>,
    pub delta_s: f64,
}

/// The solution of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    pub alpha: f64,
    /// The acceleration rows could not hold together with the hard ones and `alpha <=
    /// delta_s`: safety asks for a slower speed than the arm can brake to in one tick, or the
    /// path brakes harder than the arm can. Then `alpha` is the smallest in
    /// `[0, 1]` that the acceleration rows allow, where they allow one: the command the arm
    /// can follow that brakes it hardest along its path (see [`solve`]). Where they allow
    /// none (the arm is off the path's tangent by more than a tick's acceleration, or the path
    /// itself brakes harder than the arm can), `alpha` is the hard-feasible value that exceeds
    /// the acceleration limits least.
    pub accel_relaxed: bool,
}

/// Intersects `[lo, hi]` with every row. NaN anywhere empties the interval.
#[inline]
fn intersect(rows: &[Row], mut lo: f64, mut hi: f64) -> (f64, f64) {
    for r in rows {
        // Tested first: `min` and `max` would pass over a NaN bound.
        if r.b.is_nan() {
            return (f64::INFINITY, f64::NEG_INFINITY);
        }
        if r.c > 0.0 {
            hi = hi.min(r.b / r.c);
        } else if r.c < 0.0 {
            lo = lo.max(r.b / r.c);
        } else if r.c.is_nan() || r.b < 0.0 {
            return (f64::INFINITY, f64::NEG_INFINITY);
        }
    }
    (lo, hi)
}

/// The exact solution by interval intersection.
///
/// With the hard rows alone, `alpha = 0` is always feasible (`v_max >= 0`, speed limits
/// around 0); should they still be empty (NaN input), the answer is 0: fail safe.
///
/// When safety asks for less than the arm can brake to (a stop, or a bound that falls faster
/// than the arm can slow down), no command keeps both, and the arm will overrun the bound
/// whatever is commanded. The command is then the hardest brake the arm can follow: the
/// smallest `alpha` the acceleration rows allow. Commanding the bound instead (what the hard
/// rows alone would give) asks for a change of speed beyond the limits, which the arm makes
/// only in part, scaled down as a whole: it slows down along the speed it had, a straight
/// line in joint space, and leaves a curved path, the one the collision check certified.
/// Braking within the limits, along `q'(s)`, keeps the arm on the path, as a
/// path-maintaining stop does; on a straight path the two brake the arm alike.
pub fn solve(p: &Problem) -> Solution {
    let delta_s = if p.delta_s.is_nan() { 0.0 } else { p.delta_s.clamp(0.0, 1.0) };
    let (lo, hi) = intersect(&p.hard, 0.0, delta_s);
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return Solution { alpha: 0.0, accel_relaxed: false };
    }
    // What the acceleration rows allow in `[0, 1]`; within the hard rows' `[lo, hi]`, which
    // lies in it, that is the intersection with all the rows.
    let (brake, fastest) = intersect(&p.accel, 0.0, 1.0);
    if brake.max(lo) <= fastest.min(hi) {
        return Solution { alpha: fastest.min(hi), accel_relaxed: false };
    }
    if brake <= fastest {
        return Solution { alpha: brake, accel_relaxed: true };
    }
    Solution { alpha: least_excess(&p.accel, lo, hi), accel_relaxed: true }
}

/// Preference for larger `alpha` among near-equal excesses, in excess per unit `alpha`:
/// a tie-break that keeps the fallback unique (a pure min-max is flat wherever one joint's
/// path speed is near zero) and is far below any physical speed.
const TILT: f64 = 1e-6;

/// The `alpha` in `[lo, hi]` that minimises `max_k (c_k alpha - b_k) - TILT alpha`, the
/// largest excess of the acceleration rows over their limits (with the tie-break). The
/// function is convex and piecewise linear, so its minimum lies at an end of the interval
/// or where two rows cross.
fn least_excess(rows: &[Row], lo: f64, hi: f64) -> f64 {
    let excess = |a: f64| rows.iter().fold(f64::NEG_INFINITY, |m, r| m.max(r.c * a - r.b)) - TILT * a;
    let mut best = (excess(hi), hi);
    let mut consider = |a: f64| {
        if a >= lo && a <= hi {
            let e = excess(a);
            if e < best.0 || (e == best.0 && a > best.1) {
                best = (e, a);
            }
        }
    };
    consider(lo);
    for (i, r) in rows.iter().enumerate() {
        for s in &rows[i + 1..] {
            if r.c != s.c {
                consider((r.b - s.b) / (r.c - s.c));
            }
        }
    }
    best.1
}

/// The reference: the same problem solved by `clarabel` as linear programs.
///
/// Stage 1: `max alpha` over all rows. When that is infeasible, stage 2 is `min alpha` over
/// the acceleration rows alone in `[0, 1]` (the hardest brake the arm can follow), and when
/// that is infeasible too, stage 3 minimises the acceleration excess `t` (with the same
/// tie-break as [`solve`]) over the hard rows. Rows that bound nothing (`c = 0`, or an
/// infinite `b`) are left out, as a modeller would.
pub fn solve_reference(p: &Problem) -> Solution {
    let delta_s = if p.delta_s.is_nan() { 0.0 } else { p.delta_s.clamp(0.0, 1.0) };
    let keep = |r: &&Row| r.c != 0.0 && r.b.is_finite();
    let hard: Vec<Row> = p.hard.iter().filter(keep).copied().collect();
    let accel: Vec<Row> = p.accel.iter().filter(keep).copied().collect();
    let accel_blocked = p.accel.iter().any(|r| (r.c == 0.0 && r.b < 0.0) || r.b.is_nan());
    if !accel_blocked {
        let rows: Vec<[f64; 2]> = hard.iter().chain(&accel).map(|r| [r.c, r.b]).collect();
        if let Some(x) = lp(&[-1.0], &rows, delta_s) {
            return Solution { alpha: x[0], accel_relaxed: false };
        }
        let (hard_rows, accel_rows): (Vec<[f64; 2]>, Vec<[f64; 2]>) =
            (hard.iter().map(|r| [r.c, r.b]).collect(), accel.iter().map(|r| [r.c, r.b]).collect());
        if lp(&[-1.0], &hard_rows, delta_s).is_some()
            && let Some(x) = lp(&[1.0], &accel_rows, 1.0)
        {
            return Solution { alpha: x[0], accel_relaxed: true };
        }
    }
    // Stage 3: variables (alpha, t), minimise t - TILT alpha subject to c alpha - t <= b on
    // the acceleration rows and the hard rows as they are.
    let mut rows2: Vec<[f64; 3]> = hard.iter().map(|r| [r.c, 0.0, r.b]).collect();
    rows2.extend(p.accel.iter().filter(|r| r.b.is_finite()).map(|r| [r.c, -1.0, r.b]));
    let alpha = lp2(&[-TILT, 1.0], &rows2, delta_s).map_or(0.0, |x| x[0]);
    Solution { alpha, accel_relaxed: true }
}

fn settings() -> clarabel::solver::DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-11)
        .tol_gap_rel(1e-11)
        .tol_feas(1e-11)
        .build()
        .unwrap_or_default()
}

/// `min q^T x` over x = [alpha] with rows `c alpha <= b` and `0 <= alpha <= delta_s`.
fn lp(q: &[f64], rows: &[[f64; 2]], delta_s: f64) -> Option<Vec<f64>> {
    let mut a: Vec<Vec<f64>> = rows.iter().map(|r| vec![r[0]]).collect();
    let mut b: Vec<f64> = rows.iter().map(|r| r[1]).collect();
    a.push(vec![-1.0]);
    b.push(0.0);
    a.push(vec![1.0]);
    b.push(delta_s);
    run(q, a, b)
}

/// `min q^T x` over x = [alpha, t] with rows `c0 alpha + c1 t <= b`, `0 <= alpha <= delta_s`.
fn lp2(q: &[f64], rows: &[[f64; 3]], delta_s: f64) -> Option<Vec<f64>> {
    let mut a: Vec<Vec<f64>> = rows.iter().map(|r| vec![r[0], r[1]]).collect();
    let mut b: Vec<f64> = rows.iter().map(|r| r[2]).collect();
    a.push(vec![-1.0, 0.0]);
    b.push(0.0);
    a.push(vec![1.0, 0.0]);
    b.push(delta_s);
    run(q, a, b)
}

fn run(q: &[f64], a: Vec<Vec<f64>>, b: Vec<f64>) -> Option<Vec<f64>> {
    let n = q.len();
    let m = b.len();
    let p = CscMatrix::zeros((n, n));
    let a = CscMatrix::from(&a);
    let cones = [SupportedConeT::NonnegativeConeT(m)];
    let mut solver = DefaultSolver::new(&p, q, &a, &b, &cones, settings()).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some(solver.solution.x.clone()),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn row(c: f64, b: f64) -> Row {
        Row { c, b }
    }

    #[test]
    fn by_hand() {
        let p = Problem {
            hard: vec![row(2.0, 1.0), row(-1.0, 0.0)],
            accel: vec![row(1.0, 0.8), row(-1.0, -0.1)],
            delta_s: 1.0,
        };
        assert_eq!(solve(&p), Solution { alpha: 0.5, accel_relaxed: false });
        let p = Problem { delta_s: 0.0, ..p };
        // Stop: the arm cannot brake below alpha 0.1 in a tick, so that is the command.
        assert_eq!(solve(&p), Solution { alpha: 0.1, accel_relaxed: true });
        let free = Problem { hard: vec![row(0.0, f64::INFINITY)], accel: vec![], delta_s: 1.0 };
        assert_eq!(solve(&free).alpha, 1.0);
        let nan = Problem { hard: vec![row(f64::NAN, 1.0)], accel: vec![], delta_s: 1.0 };
        assert_eq!(solve(&nan).alpha, 0.0, "fail safe");
        // A NaN speed of the arm (a malformed state) leaves no command the arm is known to
        // follow: the bound holds, and the rows that are known are exceeded least.
        let nan_state =
            Problem { hard: vec![row(1.0, 0.3)], accel: vec![row(1.0, f64::NAN), row(-1.0, -0.6)], delta_s: 1.0 };
        assert_eq!(solve(&nan_state), Solution { alpha: 0.3, accel_relaxed: true });
        let reference = solve_reference(&nan_state);
        assert!(reference.accel_relaxed && (reference.alpha - 0.3).abs() < 1e-7, "{reference:?}");
    }

    #[test]
    fn a_conflict_brakes_as_hard_as_the_arm_can_else_exceeds_acceleration_least() {
        // Safety allows alpha <= 0.3; braking limits want alpha >= 0.6: brake to 0.6.
        let p = Problem { hard: vec![row(1.0, 0.3)], accel: vec![row(-1.0, -0.6), row(1.0, 1.0)], delta_s: 1.0 };
        assert_eq!(solve(&p), Solution { alpha: 0.6, accel_relaxed: true });
        // Braking limits beyond the nominal speed (alpha >= 1.2): no command the arm can
        // follow, so the hard-feasible alpha nearest to them.
        let p = Problem { hard: vec![row(1.0, 0.3)], accel: vec![row(-1.0, -1.2), row(1.0, 1.5)], delta_s: 1.0 };
        assert_eq!(solve(&p), Solution { alpha: 0.3, accel_relaxed: true });
        // Two joints disagree (alpha >= 0.8 and alpha <= 0.4): the middle, excess 0.2 each.
        let p = Problem { hard: vec![], accel: vec![row(-1.0, -0.8), row(1.0, 0.4)], delta_s: 1.0 };
        let s = solve(&p);
        assert!(s.accel_relaxed && (s.alpha - 0.6).abs() < 1e-15);
    }

    /// A random tick of a 6-joint arm with 20 speed points, near or far from feasibility.
    fn random_problem(rng: &mut ChaCha8Rng) -> Problem {
        let t = 0.002;
        let v_max = if rng.random_bool(0.1) { f64::INFINITY } else { rng.random_range(0.0..2.0) };
        let q_prime: Vec<f64> = (0..6).map(|_| rng.random_range(-2.5..2.5)).collect();
        let alpha_prev = rng.random_range(0.0..1.0);
        let q_dot: Vec<f64> = q_prime
            .iter()
            .map(|v| v * alpha_prev + rng.random_range(-0.004..0.004) * if rng.random_bool(0.1) { 10.0 } else { 1.0 })
            .collect();
        let mut hard = Vec::new();
        for _ in 0..20 {
            let jr: f64 = (0..6).map(|j| rng.random_range(-1.0..1.0) * q_prime[j]).sum();
            hard.push(row(jr, v_max));
        }
        let mut accel = Vec::new();
        for j in 0..6 {
            let (vmax, amax) = (3.0, 5.0);
            hard.push(row(q_prime[j], vmax));
            hard.push(row(-q_prime[j], vmax));
            accel.push(row(q_prime[j], q_dot[j] + amax * t));
            accel.push(row(-q_prime[j], amax * t - q_dot[j]));
        }
        let delta_s = if rng.random_bool(0.05) { 0.0 } else { 1.0 };
        Problem { hard, accel, delta_s }
    }

    #[test]
    fn fast_path_agrees_with_clarabel_on_100k_seeded_cases() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let (mut relaxed, mut braked, mut worst) = (0, 0, 0.0f64);
        for case in 0..100_000 {
            let p = random_problem(&mut rng);
            let fast = solve(&p);
            let (brake, fastest) = intersect(&p.accel, 0.0, 1.0);
            braked += usize::from(fast.accel_relaxed && brake <= fastest);
            let reference = solve_reference(&p);
            let diff = (fast.alpha - reference.alpha).abs();
            worst = worst.max(diff);
            assert!(diff <= 1e-7, "case {case}: fast {fast:?} vs clarabel {reference:?}\n{p:?}");
            assert_eq!(fast.accel_relaxed, reference.accel_relaxed, "case {case}");
            relaxed += usize::from(fast.accel_relaxed);
        }
        // Every kind of tick must have been exercised: feasible, a brake the arm can follow,
        // and none.
        assert!(relaxed > 1_000 && relaxed < 99_000, "{relaxed} relaxed ticks");
        assert!(braked > 500 && relaxed - braked > 500, "{braked} brakes of {relaxed} relaxed ticks");
        eprintln!("worst |fast - clarabel| = {worst:e}, {relaxed} relaxed of 100000, {braked} of them brakes");
    }
}
