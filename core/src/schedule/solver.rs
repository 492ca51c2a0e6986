//! The MILP backends behind `good_lp`: a model is written once as variables, an objective and
//! constraints, and handed to whichever backend is built in.

use good_lp::{
    Constraint, Expression, ProblemVariables, ResolutionError, Solution, SolverModel, Variable, WithTimeLimit,
};

use serde::Serialize;

use super::ScheduleError;

/// A MILP backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Backend {
    /// Pure Rust, always built in.
    Microlp,
    /// HiGHS (cargo feature `highs`).
    Highs,
    /// COIN-OR CBC, the paper's solver (cargo feature `cbc`).
    Cbc,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::Microlp => "microlp",
            Backend::Highs => "highs",
            Backend::Cbc => "cbc",
        }
    }

    pub fn from_name(name: &str) -> Option<Backend> {
        [Backend::Microlp, Backend::Highs, Backend::Cbc].into_iter().find(|b| b.name() == name)
    }

    /// The backends this build has, the default first.
    pub fn available() -> Vec<Backend> {
        let mut v = vec![Backend::Microlp];
        if cfg!(feature = "highs") {
            v.push(Backend::Highs);
        }
        if cfg!(feature = "cbc") {
            v.push(Backend::Cbc);
        }
        v
    }

    /// The fastest backend built in: HiGHS, else CBC, else microlp.
    pub fn best() -> Backend {
        let a = Backend::available();
        [Backend::Highs, Backend::Cbc].into_iter().find(|b| a.contains(b)).unwrap_or(Backend::Microlp)
    }
}

/// A MILP to minimise: what every backend receives.
pub(super) struct Milp {
    pub vars: ProblemVariables,
    pub objective: Expression,
    pub constraints: Vec<Constraint>,
}

/// The size of a MILP as handed to the solver (before any presolve): its columns, split into
/// binaries and continuous variables, and its rows (bounds on a single variable are not rows).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ModelSize {
    pub binaries: usize,
    pub continuous: usize,
    pub rows: usize,
}

impl Milp {
    pub fn size(&self) -> ModelSize {
        let binaries = self.vars.iter_variables_with_def().filter(|(_, d)| d.is_integer()).count();
        ModelSize { binaries, continuous: self.vars.len() - binaries, rows: self.constraints.len() }
    }
}

/// Solves and returns the values of `read`, in order. With `limit_s`, the solver stops after
/// that many seconds with the best schedule it has (not proven optimal).
pub(super) fn solve(
    milp: Milp,
    backend: Backend,
    read: &[Variable],
    limit_s: Option<f64>,
) -> Result<Vec<f64>, ScheduleError> {
    let result = match backend {
        Backend::Microlp => run(milp, good_lp::microlp, |m| time_limit(m, limit_s), read),
        #[cfg(feature = "highs")]
        Backend::Highs => run(
            milp,
            good_lp::highs,
            |mut m| {
                m.set_verbose(false);
                time_limit(m.set_threads(1), limit_s)
            },
            read,
        ),
        #[cfg(feature = "cbc")]
        Backend::Cbc => run(
            milp,
            good_lp::coin_cbc,
            |mut m| {
                m.set_parameter("log", "0");
                m.set_parameter("threads", "1");
                time_limit(m, limit_s)
            },
            read,
        ),
        #[allow(unreachable_patterns)]
        other => {
            let have: Vec<&str> = Backend::available().iter().map(|b| b.name()).collect();
            return Err(ScheduleError::Unavailable(other.name().into(), have.join(", ")));
        }
    };
    result.map_err(|e| match (e, limit_s) {
        (ResolutionError::Infeasible, _) => ScheduleError::Infeasible(
            "the MILP is infeasible (check quality_bounds against the tasks only the human can do)".into(),
        ),
        (ResolutionError::Other(reason), Some(limit_s)) if ran_out_of_time(backend, reason) => {
            ScheduleError::TimeLimit { solver: backend.name(), limit_s }
        }
        (source, _) => ScheduleError::Numerical { solver: backend.name(), source },
    })
}

/// Whether `reason` is how `backend` says it stopped at its time limit with no schedule yet.
/// good_lp passes these on as the backends' own words, so they are matched here, the one place
/// that knows each backend.
fn ran_out_of_time(backend: Backend, reason: &str) -> bool {
    match backend {
        Backend::Microlp => reason.starts_with("Time limit reached"),
        #[cfg(feature = "highs")]
        Backend::Highs => reason == "NoSolutionFound",
        #[cfg(feature = "cbc")]
        Backend::Cbc => reason == "Stopped",
        #[allow(unreachable_patterns)]
        _ => false,
    }
}

fn time_limit<M: WithTimeLimit>(m: M, limit_s: Option<f64>) -> M {
    match limit_s {
        Some(s) => m.with_time_limit(s),
        None => m,
    }
}

fn run<S, M>(
    milp: Milp,
    solver: S,
    configure: impl FnOnce(M) -> M,
    read: &[Variable],
) -> Result<Vec<f64>, ResolutionError>
where
    S: good_lp::Solver<Model = M>,
    M: SolverModel<Error = ResolutionError>,
{
    let mut model = configure(milp.vars.minimise(milp.objective).using(solver));
    for c in milp.constraints {
        model.add_constraint(c);
    }
    let solution = model.solve()?;
    Ok(read.iter().map(|&v| solution.value(v)).collect())
}

#[cfg(test)]
mod tests {
    use good_lp::{constraint, variable, variables};

    use super::*;

    /// x + y = 1.5 over binaries: no integer point, but a fractional one to branch on.
    fn no_integer_point() -> (Milp, Vec<Variable>) {
        let mut vars = variables!();
        let x = vars.add(variable().binary());
        let y = vars.add(variable().binary());
        let constraints = vec![constraint!(x + y == 1.5)];
        (Milp { vars, objective: x + y, constraints }, vec![x, y])
    }

    #[test]
    fn a_time_limit_before_any_schedule_is_its_own_error() {
        let (milp, read) = no_integer_point();
        match solve(milp, Backend::Microlp, &read, Some(0.0)) {
            Err(ScheduleError::TimeLimit { solver: "microlp", limit_s }) => assert_eq!(limit_s, 0.0),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn an_infeasible_milp_is_infeasible_and_other_failures_keep_the_backends_error() {
        let (milp, read) = no_integer_point();
        assert!(matches!(solve(milp, Backend::Microlp, &read, None), Err(ScheduleError::Infeasible(_))));

        let mut vars = variables!();
        let x = vars.add(variable().min(0.0));
        let unbounded = Milp { vars, objective: -x, constraints: vec![] };
        match solve(unbounded, Backend::Microlp, &[x], None) {
            Err(e @ ScheduleError::Numerical { solver: "microlp", .. }) => {
                assert_eq!(std::error::Error::source(&e).unwrap().to_string(), ResolutionError::Unbounded.to_string())
            }
            other => panic!("{other:?}"),
        }
    }
}
