//! The simulated cell that `hrc record` runs the closed loop in (`datasets/README.md`,
//! simulated sessions): an operator's body that walks, works and gets in the robot's way ([`human`],
//! [`body`]), depth cameras that ray-cast the cell into maps with occlusion ([`camera`],
//! [`rays`]), all behind the replay's [`World`](crate::replay::World) ([`world`]), as a
//! scenario file describes it ([`scenario`]). [`record`] runs it and writes the session's log.

pub mod body;
pub mod camera;
pub mod human;
pub mod rays;
pub mod record;
pub mod scenario;
pub mod world;

pub use record::{RecordReport, record};
pub use scenario::Scenario;
pub use world::SimulatedWorld;
