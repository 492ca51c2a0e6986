//! `hrc info`: what a log holds, like `ros2 bag info`.

use std::collections::BTreeMap;

use super::{Bag, Filter, Problem, Storage};

#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    pub name: String,
    /// Schema name; empty when the channel has no schema.
    pub type_name: String,
    pub encoding: String,
    pub count: u64,
    /// Mean rate over the topic's own span, Hz (0 with fewer than two messages).
    pub hz: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct BagInfo {
    pub storage: Storage,
    pub files: Vec<String>,
    pub size_bytes: u64,
    pub start_ns: u64,
    pub end_ns: u64,
    pub message_count: u64,
    pub topics: Vec<TopicInfo>,
    pub problems: Vec<Problem>,
}

impl BagInfo {
    pub fn duration_s(&self) -> f64 {
        self.end_ns.saturating_sub(self.start_ns) as f64 * 1e-9
    }
}

/// Reads every message (without decoding) and counts: the figures are those of what can be
/// read, damage included, not what a summary section claims.
pub fn info(bag: &Bag) -> BagInfo {
    let mut topics: BTreeMap<String, (String, String, u64, u64, u64)> = BTreeMap::new();
    let (mut start, mut end, mut count) = (u64::MAX, 0u64, 0u64);
    let mut messages = bag.messages(Filter::default());
    for m in messages.by_ref() {
        count += 1;
        start = start.min(m.log_time_ns);
        end = end.max(m.log_time_ns);
        let e = topics
            .entry(m.channel.topic.clone())
            .or_insert_with(|| (m.channel.schema_name.clone(), m.channel.message_encoding.clone(), 0, u64::MAX, 0));
        e.2 += 1;
        e.3 = e.3.min(m.log_time_ns);
        e.4 = e.4.max(m.log_time_ns);
    }
    let topics = topics
        .into_iter()
        .map(|(name, (type_name, encoding, count, first, last))| {
            let span = last.saturating_sub(first) as f64 * 1e-9;
            TopicInfo {
                name,
                type_name,
                encoding,
                count,
                hz: if count > 1 && span > 0.0 { (count - 1) as f64 / span } else { 0.0 },
            }
        })
        .collect();
    if count == 0 {
        start = 0;
    }
    BagInfo {
        storage: bag.storage,
        files: bag.files.iter().map(|f| f.display().to_string()).collect(),
        size_bytes: bag.size_bytes(),
        start_ns: start,
        end_ns: end,
        message_count: count,
        topics,
        problems: messages.problems(),
    }
}
