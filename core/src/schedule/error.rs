use thiserror::Error;

/// What can be wrong with a job, an events file, or a solve.
#[derive(Debug, Error)]
pub enum ScheduleError {
    /// A job or events file that cannot be read.
    #[error("{file}: cannot read")]
    Read {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// The file does not parse or does not fit the schema; toml's error says where.
    #[error("{file}")]
    Parse {
        file: String,
        #[source]
        source: crate::TomlError,
    },
    /// The job's data are inconsistent; the message names the task and the field.
    #[error("{0}")]
    Invalid(String),
    /// The precedences form a cycle (printed as a path that returns to its start).
    #[error("tasks form a cycle: {0}")]
    Cycle(String),
    /// The solver found no schedule (infeasible job-quality bounds, usually).
    #[error("no schedule satisfies the job: {0}")]
    Infeasible(String),
    /// The backend is not built into this binary.
    #[error("solver {0} is not built in (this build has: {1}); rebuild with --features {0}")]
    Unavailable(String, String),
    /// The time limit ran out before the solver had any schedule.
    #[error("solver {solver} reached its time limit of {limit_s} s before finding a schedule")]
    TimeLimit { solver: &'static str, limit_s: f64 },
    /// The solver failed for another reason (unbounded, a numerical failure): its own error.
    #[error("solver {solver} failed")]
    Numerical {
        solver: &'static str,
        #[source]
        source: good_lp::ResolutionError,
    },
    /// The solver returned a schedule that does not hold once checked (tasks overlapping on an
    /// actor, a precedence broken, binaries rounded to an inconsistent order): it is refused
    /// rather than used. The message names the tasks and the amount.
    #[error("schedule rejected: {0}")]
    Rejected(String),
}

impl crate::Kind for ScheduleError {
    fn kind(&self) -> crate::ErrorKind {
        use crate::ErrorKind::{Input, Solver};
        match self {
            Self::Read { .. } | Self::Parse { .. } | Self::Invalid(_) | Self::Cycle(_) | Self::Unavailable(..) => Input,
            Self::Infeasible(_) | Self::TimeLimit { .. } | Self::Numerical { .. } | Self::Rejected(_) => Solver,
        }
    }
}
