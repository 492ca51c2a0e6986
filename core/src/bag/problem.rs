//! Damage met while reading a log: a [`Problem`] of a [`ProblemKind`], never an error.

use serde::{Deserialize, Serialize};

/// What kind of damage a [`Problem`] is, so that a caller (`hrc check`, a report, a user's
/// script reading `--json`) can tell damage apart without parsing its text. In JSON: the
/// snake_case name (`"chunk_crc"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ProblemKind {
    /// The file does not start with the MCAP magic bytes.
    NotMcap,
    /// The file ends early: no footer, stray bytes, or a record longer than what is left.
    Truncated,
    /// A record outside chunks that does not parse (or a message record shorter than its header).
    MalformedRecord,
    /// A chunk whose header or records are damaged (its stated size, a record overrunning its
    /// contents, a record that does not parse): skipped whole.
    MalformedChunk,
    /// A chunk whose contents fail their CRC: skipped whole.
    ChunkCrc,
    /// A chunk that does not decompress to the size its header states: skipped whole.
    ChunkNotDecompressible,
    /// A chunk compressed with a compression this reader does not have: skipped whole.
    UnsupportedCompression,
    /// A channel naming a schema the file does not define.
    UnknownSchema,
    /// Messages on channels the file never defines: skipped.
    UnknownChannel,
    /// Messages of a topic out of log-time order (they are read in log-time order).
    OutOfOrder,
    /// A channel whose schema, type or encoding is not the one hrc expects for its topic.
    SchemaMismatch,
    /// A message whose bytes do not decode as its type.
    UndecodableMessage,
    /// A map (voxel grid or point cloud) that decodes but is not a valid map.
    MalformedMap,
    /// Sensor maps of one instant that cannot be fused.
    UnfusedMaps,
    /// A joint state that does not give every joint of the model.
    MalformedJointState,
    /// A task event that decodes but does not say a valid event.
    MalformedTaskEvent,
}

impl ProblemKind {
    /// The snake_case name, as in JSON.
    pub fn name(self) -> &'static str {
        match self {
            ProblemKind::NotMcap => "not_mcap",
            ProblemKind::Truncated => "truncated",
            ProblemKind::MalformedRecord => "malformed_record",
            ProblemKind::MalformedChunk => "malformed_chunk",
            ProblemKind::ChunkCrc => "chunk_crc",
            ProblemKind::ChunkNotDecompressible => "chunk_not_decompressible",
            ProblemKind::UnsupportedCompression => "unsupported_compression",
            ProblemKind::UnknownSchema => "unknown_schema",
            ProblemKind::UnknownChannel => "unknown_channel",
            ProblemKind::OutOfOrder => "out_of_order",
            ProblemKind::SchemaMismatch => "schema_mismatch",
            ProblemKind::UndecodableMessage => "undecodable_message",
            ProblemKind::MalformedMap => "malformed_map",
            ProblemKind::UnfusedMaps => "unfused_maps",
            ProblemKind::MalformedJointState => "malformed_joint_state",
            ProblemKind::MalformedTaskEvent => "malformed_task_event",
        }
    }

    /// A chunk skipped whole, with every message in it.
    pub fn skips_chunk(self) -> bool {
        matches!(
            self,
            ProblemKind::MalformedChunk
                | ProblemKind::ChunkCrc
                | ProblemKind::ChunkNotDecompressible
                | ProblemKind::UnsupportedCompression
        )
    }
}

impl std::fmt::Display for ProblemKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What went wrong while reading, and what was lost. Displayed as `file: detail`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Problem {
    pub file: String,
    pub kind: ProblemKind,
    /// What was found and where (byte offset, topic, time), as a sentence for a person.
    pub detail: String,
    /// Messages known to be lost (0 when unknown or none).
    pub lost: u64,
}

impl Problem {
    pub fn new(file: impl Into<String>, kind: ProblemKind, detail: impl Into<String>, lost: u64) -> Self {
        Self { file: file.into(), kind, detail: detail.into(), lost }
    }

    /// A problem whose detail is `error` with its sources, joined by `": "`.
    pub fn of_error(file: impl Into<String>, kind: ProblemKind, error: &dyn std::error::Error, lost: u64) -> Self {
        Self::new(file, kind, crate::error_chain(error), lost)
    }
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.file, self.detail)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_serialize_as_their_snake_case_names() {
        for kind in [
            ProblemKind::NotMcap,
            ProblemKind::Truncated,
            ProblemKind::MalformedRecord,
            ProblemKind::MalformedChunk,
            ProblemKind::ChunkCrc,
            ProblemKind::ChunkNotDecompressible,
            ProblemKind::UnsupportedCompression,
            ProblemKind::UnknownSchema,
            ProblemKind::UnknownChannel,
            ProblemKind::OutOfOrder,
            ProblemKind::SchemaMismatch,
            ProblemKind::UndecodableMessage,
            ProblemKind::MalformedMap,
            ProblemKind::UnfusedMaps,
            ProblemKind::MalformedJointState,
            ProblemKind::MalformedTaskEvent,
        ] {
            assert_eq!(serde_json::to_value(kind).unwrap(), serde_json::Value::from(kind.name()));
        }
        let p = Problem::new("a.mcap", ProblemKind::ChunkCrc, "chunk at byte 8 skipped", 0);
        assert_eq!(p.to_string(), "a.mcap: chunk at byte 8 skipped");
        assert_eq!(
            serde_json::to_value(&p).unwrap(),
            serde_json::json!({"file": "a.mcap", "kind": "chunk_crc", "detail": "chunk at byte 8 skipped", "lost": 0})
        );
    }
}
