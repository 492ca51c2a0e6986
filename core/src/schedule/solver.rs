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
    result.map_err(|e| match e {
        ResolutionError::Infeasible => ScheduleError::Infeasible(
            "the MILP is infeasible (check quality_bounds against the tasks only the human can do)".into(),
        ),
        other => ScheduleError::Solver { solver: backend.name().into(), message: other.to_string() },
    })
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
