//! Logs of recorded sessions: MCAP files and rosbag2 directories (`shared/spec/bag-format.md`),
//! read in log-time order with damaged parts skipped and reported, CDR messages decoded and
//! encoded, and new logs written with the ROS 2 profile.

pub mod cdr;
mod info;
pub mod msg;
mod read;
pub mod topics;
mod write;

pub use info::{BagInfo, TopicInfo, info};
pub use read::{Bag, ChannelInfo, Filter, Messages, Payload, Problem, RawMessage, Storage};
pub use write::{BagWriter, WriteSettings};

use thiserror::Error;

/// What stops a log from being opened or written. Damage inside a log is not an error: it is
/// a [`Problem`] reported while reading goes on.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BagError {
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("{path}: {message}")]
    Unsupported { path: String, message: String },
    #[error("{path}: writing failed: {message}")]
    Write { path: String, message: String },
}

/// Decodes a message of a known type after checking the channel: CDR encoding, the schema
/// name, and (once per channel, by the caller) a schema whose fields are the ones expected.
pub fn decode<M: msg::RosMessage>(m: &RawMessage) -> Result<M, String> {
    if m.channel.message_encoding != "cdr" {
        return Err(format!(
            "topic {}: message encoding {:?}, expected cdr",
            m.channel.topic, m.channel.message_encoding
        ));
    }
    if m.channel.schema_name != M::TYPE {
        return Err(format!("topic {}: type {:?}, expected {}", m.channel.topic, m.channel.schema_name, M::TYPE));
    }
    M::decode(&m.data).map_err(|e| {
        format!("topic {}: message at {} ns does not decode as {}: {e}", m.channel.topic, m.log_time_ns, M::TYPE)
    })
}

/// Checks a channel's schema: `ros2msg` text whose main fields are those hrc expects for the
/// type. `None` when fine (or the type is not one hrc knows), else what is wrong.
pub fn check_schema(c: &ChannelInfo) -> Option<String> {
    let expected = msg::expected_fields(&c.schema_name)?;
    if c.schema_encoding != "ros2msg" {
        return Some(format!("topic {}: schema encoding {:?}, expected ros2msg", c.topic, c.schema_encoding));
    }
    let text = match std::str::from_utf8(&c.schema_data) {
        Ok(t) => t,
        Err(_) => return Some(format!("topic {}: schema {} is not UTF-8 text", c.topic, c.schema_name)),
    };
    match msg::parse_fields(text) {
        Err(e) => Some(format!("topic {}: schema {} does not parse: {e}", c.topic, c.schema_name)),
        Ok(fields) if fields != expected => {
            Some(format!("topic {}: schema {} has fields {fields:?}, expected {expected:?}", c.topic, c.schema_name))
        }
        Ok(_) => None,
    }
}
