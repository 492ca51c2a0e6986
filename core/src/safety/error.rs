use thiserror::Error;

use crate::limits::OutOfRange;

/// Everything that can be wrong with the safety layer's inputs.
///
/// Each variant names the field and what was expected, so that a caller can print it as it is
/// after naming the file or topic it came from.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SafetyError {
    /// The cell array does not match the grid's size.
    #[error("cells: expected size_x*size_y*size_z = {expected} bytes, got {actual}")]
    CellCount { expected: usize, actual: usize },
    /// A grid dimension is zero or the grid is too large to index.
    #[error("size: {0}")]
    Size(String),
    /// A cell byte has an undefined state or label bits.
    #[error("cells[{index}]: byte {byte:#04x} is not state | (label << 2) with state 0-2 and label 0-3")]
    CellByte { index: usize, byte: u8 },
    /// Resolution or origin not usable.
    #[error("{field}: expected {expected}, got {value}")]
    Geometry { field: &'static str, expected: &'static str, value: f64 },
    /// A parameter outside its documented range (`crate::limits`).
    #[error("{field}: {range}")]
    OutOfRange { field: &'static str, range: OutOfRange },
    /// Maps to fuse differ in geometry or frame.
    #[error("map {index}: {field} differs from map 0 ({detail}); only maps over the same grid can be fused")]
    FusionMismatch { index: usize, field: &'static str, detail: String },
    /// Maps to fuse were not acquired together.
    #[error(
        "map {index}: stamp {stamp_ns} ns is {skew_ns} ns from map 0, more than the tolerance of {tolerance_ns} ns; unsynchronized maps are not fused"
    )]
    Unsynchronized { index: usize, stamp_ns: i64, skew_ns: i64, tolerance_ns: i64 },
    /// Nothing to fuse.
    #[error("no maps to fuse")]
    NoMaps,
    /// A forbidden zone whose corners are not ordered.
    #[error("zone {name:?}: min corner must be <= max corner on every axis")]
    ZoneCorners { name: String },
}

/// The safety layer refuses parameters and maps it is given.
impl crate::Kind for SafetyError {
    fn kind(&self) -> crate::ErrorKind {
        crate::ErrorKind::Input
    }
}
