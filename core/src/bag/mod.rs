//! Logs of recorded sessions: MCAP files and rosbag2 directories (`docs/log-format.md`),
//! read in log-time order with damaged parts skipped and reported, CDR messages decoded and
//! encoded, and new logs written with the ROS 2 profile.

pub mod cdr;
mod info;
pub mod msg;
mod problem;
mod read;
pub mod topics;
mod write;

pub use info::{BagInfo, TopicInfo, info};
pub use problem::{Problem, ProblemKind};
#[cfg(test)]
pub(crate) use read::testing;
pub use read::{Bag, ChannelInfo, Filter, Messages, Payload, RawMessage, Storage};
pub use write::{BagWriter, WriteSettings};

use thiserror::Error;

/// What stops a log from being opened or written. Damage inside a log is not an error: it is
/// a [`Problem`] reported while reading goes on.
///
/// The cause (an I/O error, the MCAP writer's error) is kept as the
/// [`source`](std::error::Error::source), not in the message: print the chain (`anyhow`'s
/// `{:#}`, or [`error_chain`](crate::error_chain)) to see it.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BagError {
    /// A file or directory of the log that cannot be opened, mapped or listed.
    #[error("{path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A log stored in a way this reader does not read.
    #[error("{path}: {message}")]
    Unsupported { path: String, message: String },
    /// The MCAP writer failed.
    #[error("{path}: writing failed")]
    Write {
        path: String,
        #[source]
        source: mcap::McapError,
    },
    /// Creating, flushing, syncing or moving the file into place failed.
    #[error("{path}: writing failed")]
    Finish {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A message type with no `ros2msg` definition to write its schema with.
    #[error("{path}: writing failed: no definition for type {type_name}")]
    UnknownType { path: String, type_name: String },
    /// The writer was used after it finished.
    #[error("{path}: writing failed: writer finished")]
    Finished { path: String },
}

/// A log that cannot be read is an input to fix; one that cannot be written, an I/O failure.
impl crate::Kind for BagError {
    fn kind(&self) -> crate::ErrorKind {
        match self {
            Self::Io { .. } | Self::Unsupported { .. } => crate::ErrorKind::Input,
            Self::Write { .. } | Self::Finish { .. } | Self::UnknownType { .. } | Self::Finished { .. } => {
                crate::ErrorKind::Io
            }
        }
    }
}

/// Why a message cannot be decoded as the type its topic should carry.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum DecodeError {
    #[error("topic {topic}: message encoding {encoding:?}, expected cdr")]
    Encoding { topic: String, encoding: String },
    #[error("topic {topic}: type {found:?}, expected {expected}")]
    Type { topic: String, found: String, expected: &'static str },
    #[error("topic {topic}: message at {log_time_ns} ns does not decode as {type_name}")]
    Cdr {
        topic: String,
        log_time_ns: u64,
        type_name: &'static str,
        #[source]
        source: cdr::CdrError,
    },
}

impl DecodeError {
    /// The problem this is when met in a log: the wrong type or encoding is a
    /// [`ProblemKind::SchemaMismatch`], bytes that do not decode an
    /// [`ProblemKind::UndecodableMessage`].
    pub fn kind(&self) -> ProblemKind {
        match self {
            DecodeError::Encoding { .. } | DecodeError::Type { .. } => ProblemKind::SchemaMismatch,
            DecodeError::Cdr { .. } => ProblemKind::UndecodableMessage,
        }
    }
}

/// Decodes a message of a known type after checking the channel: CDR encoding, the schema
/// name, and (once per channel, by the caller) a schema whose fields are the ones expected.
pub fn decode<M: msg::RosMessage>(m: &RawMessage) -> Result<M, DecodeError> {
    if m.channel.message_encoding != "cdr" {
        return Err(DecodeError::Encoding {
            topic: m.channel.topic.clone(),
            encoding: m.channel.message_encoding.clone(),
        });
    }
    if m.channel.schema_name != M::TYPE {
        return Err(DecodeError::Type {
            topic: m.channel.topic.clone(),
            found: m.channel.schema_name.clone(),
            expected: M::TYPE,
        });
    }
    M::decode(&m.data).map_err(|source| DecodeError::Cdr {
        topic: m.channel.topic.clone(),
        log_time_ns: m.log_time_ns,
        type_name: M::TYPE,
        source,
    })
}

/// A channel whose schema is not the one hrc expects for its type (a
/// [`ProblemKind::SchemaMismatch`] when met in a log).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum SchemaError {
    #[error("topic {topic}: schema encoding {encoding:?}, expected ros2msg")]
    Encoding { topic: String, encoding: String },
    #[error("topic {topic}: schema {schema} is not UTF-8 text")]
    NotUtf8 { topic: String, schema: String },
    #[error("topic {topic}: schema {schema} does not parse")]
    Parse {
        topic: String,
        schema: String,
        #[source]
        source: msg::SchemaParseError,
    },
    #[error("topic {topic}: schema {schema} has fields {found:?}, expected {expected:?}")]
    Fields { topic: String, schema: String, found: Vec<String>, expected: Vec<String> },
}

/// Checks a channel's schema: `ros2msg` text whose main fields are those hrc expects for the
/// type. `Ok` when fine or when the type is not one hrc knows.
pub fn check_schema(c: &ChannelInfo) -> Result<(), SchemaError> {
    let Some(expected) = msg::expected_fields(&c.schema_name) else { return Ok(()) };
    if c.schema_encoding != "ros2msg" {
        return Err(SchemaError::Encoding { topic: c.topic.clone(), encoding: c.schema_encoding.clone() });
    }
    let schema = || c.schema_name.clone();
    let text = std::str::from_utf8(&c.schema_data)
        .map_err(|_| SchemaError::NotUtf8 { topic: c.topic.clone(), schema: schema() })?;
    let found = msg::parse_fields(text).map_err(|source| SchemaError::Parse {
        topic: c.topic.clone(),
        schema: schema(),
        source,
    })?;
    if found != expected {
        return Err(SchemaError::Fields { topic: c.topic.clone(), schema: schema(), found, expected });
    }
    Ok(())
}
