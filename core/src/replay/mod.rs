//! Replays of recorded sessions: the one module that knows the bag format, the safety layer
//! and the robot models together.
//!
//! - [`audit`]: open-loop analysis of a recording — was the recorded robot within the ISO/TS
//!   15066 bound that the safety layer computes from the recorded maps?
//! - [`synth`]: synthetic sessions with known geometry, for tests, benchmarks and trying the
//!   tools without a cell.

mod audit;
pub mod synth;

pub use audit::{AuditConfig, AuditRow, AuditSummary, RecordedSafety, RobotGeometry, Violations, audit};
