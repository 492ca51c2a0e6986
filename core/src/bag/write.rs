//! Writing logs: MCAP with the ROS 2 profile, chunked and zstd-compressed, with summary and
//! indexes, schemas carrying their full `ros2msg` definitions, written to a temporary file
//! that is renamed over the target only when complete.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use super::BagError;
use super::msg::{RosMessage, definition};

/// A log being written. Call [`BagWriter::finish`]; a writer dropped unfinished leaves no
/// file behind.
pub struct BagWriter {
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
}

impl std::fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter").field("path", &self.path).field("channels", &self.channels).finish()
    }
}

/// How a log is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriteSettings {
    /// Uncompressed chunk size, bytes.
    pub chunk_size: u64,
}

impl Default for WriteSettings {
    fn default() -> Self {
        Self { chunk_size: 1 << 20 }
    }
}

impl BagWriter {
    pub fn create(path: &Path, settings: WriteSettings) -> Result<Self, BagError> {
        let io = |e: std::io::Error| BagError::Io { path: path.display().to_string(), message: e.to_string() };
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out.mcap".into());
        let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
        let file = File::create(&tmp).map_err(io)?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("hrc ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(settings.chunk_size))
            .create(BufWriter::new(file))
            .map_err(|e| BagError::Write { path: path.display().to_string(), message: e.to_string() })?;
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            writer: Some(writer),
            channels: HashMap::new(),
            sequence: HashMap::new(),
        })
    }

    fn err(&self, e: impl std::fmt::Display) -> BagError {
        BagError::Write { path: self.path.display().to_string(), message: e.to_string() }
    }

    fn channel(&mut self, topic: &str, type_name: &str) -> Result<u16, BagError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let def = definition(type_name).ok_or_else(|| self.err(format!("no definition for type {type_name}")))?;
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| BagError::Write { path: String::new(), message: "writer finished".into() })?;
        let schema = w
            .add_schema(type_name, "ros2msg", def.as_bytes())
            .map_err(|e| BagError::Write { path: String::new(), message: e.to_string() })?;
        let id = w
            .add_channel(schema, topic, "cdr", &BTreeMap::new())
            .map_err(|e| BagError::Write { path: String::new(), message: e.to_string() })?;
        self.channels.insert(topic.to_owned(), id);
        Ok(id)
    }

    /// Writes `msg` on `topic` at log time `log_time_ns` (also its publish time).
    pub fn write<M: RosMessage>(&mut self, topic: &str, log_time_ns: u64, msg: &M) -> Result<(), BagError> {
        let id = self.channel(topic, M::TYPE)?;
        let seq = self.sequence.entry(id).or_insert(0);
        *seq += 1;
        let header = MessageHeader { channel_id: id, sequence: *seq, log_time: log_time_ns, publish_time: log_time_ns };
        let data = msg.encode();
        let result = match self.writer.as_mut() {
            Some(w) => w.write_to_known_channel(&header, &data).map_err(|e| e.to_string()),
            None => Err("writer finished".into()),
        };
        result.map_err(|e| self.err(e))
    }

    /// Writes the summary and moves the file into place.
    pub fn finish(mut self) -> Result<PathBuf, BagError> {
        let mut w = self.writer.take().ok_or_else(|| self.err("writer finished"))?;
        w.finish().map_err(|e| self.err(e))?;
        let buf = w.into_inner();
        let file = buf.into_inner().map_err(|e| self.err(e.error()))?;
        file.sync_all().map_err(|e| self.err(e))?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| self.err(e))?;
        Ok(self.path.clone())
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if self.writer.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}
