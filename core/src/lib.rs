//! `hrc-core`: the control stack of Pupa et al. (IEEE T-ASE 2025) as a library.
//!
//! The modules follow the paper's blocks so that a reader finds an equation where the paper
//! puts it:
//!
//! - [`safety`]: the safety layer of Sec. V — voxel maps, sensor fusion, the closest
//!   human/robot pair (Eq. 4), the ISO/TS 15066 speed bound (Eq. 5-15), forbidden zones and the
//!   watchdog that turns stale or malformed data into a stop.
//! - [`robot`]: the arms — UR e-series from DH tables, any serial URDF — their kinematics, and
//!   the simulated 500 Hz velocity-controlled arm.
//! - [`scale`]: the trajectory scaler of Alg. 3, which solves Eq. 17 each tick.
//! - [`schedule`]: the scheduling layer of Sec. VI-A — the Eq. 16 level MILP, the dynamic
//!   scheduler of Alg. 1, the disjunctive baseline, and simulated executions under events.
//! - [`bag`]: logs (MCAP files, rosbag2 directories), CDR messages, damage reports, writing.
//! - [`replay`]: what needs all of the above together: the audit of a recorded session and
//!   synthetic sessions.
//! - [`bench`](mod@bench): the seeded workloads behind `hrc bench`.
//! - [`check`]: datasets with expected figures (`expect.toml`), compared with their replays.
//! - [`limits`]: the documented range of every number a user gives.
//! - [`output`]: files and directories written whole or not at all, never over data hrc did not write.
//! - [`sim`]: the simulated cell `hrc record` runs the loop in: an operator, depth cameras.
//!
//! The library never prints and never exits the process; time is always an argument, so that a
//! replay is deterministic and runs as fast as the CPU allows.
//!
//! Conventions: SI units everywhere, carried in names (`_m`, `_s`, `_mps`, `_ns`); positions are
//! in the cell frame (the frame of the voxel map) unless a doc comment says otherwise.

#![cfg_attr(not(test), warn(clippy::unwrap_used))]

pub mod bag;
pub mod bench;
pub mod check;
pub mod limits;
pub mod output;
pub mod plan;
pub mod replay;
pub mod robot;
pub mod safety;
pub mod scale;
pub mod schedule;
pub mod sim;

/// What kind of failure an error is. The binary's exit code follows from the kind alone
/// (`cli/src/exit.rs`, the README's table): [`ErrorKind::Input`] exits 2, every other kind 1.
/// Data gaps are not errors: a run that met them finishes and says so (exit 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A file, key, value or flag the user gave is wrong, or an input file cannot be read:
    /// theirs to fix, and the message names it.
    Input,
    /// An output cannot be written.
    Io,
    /// A solver failed on valid input: no feasible schedule, a numerical failure, a schedule
    /// refused once checked.
    Solver,
}

/// An error of this crate whose [`ErrorKind`] decides how the program ends.
pub trait Kind {
    fn kind(&self) -> ErrorKind;
}

/// A TOML file that does not parse or does not fit its schema: toml's own error (line, column,
/// the text at fault), shown without the line break toml ends it with.
#[derive(Debug)]
pub struct TomlError(pub Box<toml::de::Error>);

impl From<toml::de::Error> for TomlError {
    fn from(e: toml::de::Error) -> Self {
        TomlError(Box::new(e))
    }
}

impl std::fmt::Display for TomlError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0.to_string().trim_end())
    }
}

impl std::error::Error for TomlError {}

/// An error and its sources, joined by `": "` (as `anyhow` prints `{:#}`): the errors of this
/// crate keep their cause as a source, never in their own message.
pub fn error_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}
