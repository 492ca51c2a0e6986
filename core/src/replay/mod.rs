//! Replays of recorded sessions: the one module that knows every layer.
//!
//! - [`session`]: one reader of logs for every command (maps, joint states, task events and
//!   recorded safety on one time base).
//! - [`frames`]: the one place where the cell frame (maps) and the robot's base frame meet.
//! - [`cell`]: `cell.toml`, the cell a session happens in.
//! - [`engine`]: the closed loop: one clock drives the whole stack through a session
//!   ([`world`] feeds it, [`record`] writes what it did, [`summary`] holds the figures).
//! - [`audit`](audit()): open-loop analysis of a recording: was the recorded robot within the
//!   ISO/TS 15066 bound that the safety layer computes from the recorded maps?
//! - [`synth`]: synthetic sessions with known geometry, for tests, benchmarks and trying the
//!   tools without a cell.

mod audit;
pub mod cell;
pub mod engine;
mod error;
pub mod files;
pub mod frames;
pub mod record;
mod robot_task;
pub mod run_dir;
pub mod session;
pub mod summary;
pub mod synth;
pub mod world;

pub use audit::{AuditConfig, AuditRow, AuditSummary, RecordedSafety, RobotGeometry, Violations, audit};
pub use cell::{Cell, Override, OverrideError};
pub use engine::{Engine, ReplayConfig, ReplayInputs, TICK_NS, Tick, run};
pub use error::ReplayError;
pub use files::{LoadedSession, SessionFiles};
pub use frames::CellFrame;
pub use record::{BagRecorder, NullRecorder, Recorder};
pub use session::{
    MapError, MapSource, SessionError, SessionItem, SessionReader, TaskEvent, TaskEventError, TaskEventFault,
    TaskEventKind,
};
pub use summary::{ReplayOutput, Summary, Timings};
pub use world::{AfterLog, LoggedWorld, World, WorldInput, logged_task_events};
