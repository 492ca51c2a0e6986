//! Writing logs: MCAP with the ROS 2 profile, chunked and zstd-compressed, with summary and
//! indexes, schemas carrying their full `ros2msg` definitions, written to a temporary file
//! ([`crate::output::TempFile`]) that is renamed over the target only when complete.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use super::BagError;
use super::msg::{RosMessage, definition};
use crate::output::TempFile;

/// A log being written. Call [`BagWriter::finish`]; a writer dropped unfinished leaves no
/// file behind (nor does a signal, through the registry of temporaries).
pub struct BagWriter {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
    tmp: Option<TempFile>,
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
        let (tmp, file) =
            TempFile::create(path).map_err(|source| BagError::Finish { path: path.display().to_string(), source })?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("hrc ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(settings.chunk_size))
            .create(BufWriter::new(file))
            .map_err(|source| BagError::Write { path: path.display().to_string(), source })?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            channels: HashMap::new(),
            sequence: HashMap::new(),
            tmp: Some(tmp),
        })
    }

    fn path(&self) -> String {
        self.path.display().to_string()
    }

    fn mcap(&self, source: mcap::McapError) -> BagError {
        BagError::Write { path: self.path(), source }
    }

    fn io(&self, source: std::io::Error) -> BagError {
        BagError::Finish { path: self.path(), source }
    }

    fn channel(&mut self, topic: &str, type_name: &str) -> Result<u16, BagError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let def = definition(type_name)
            .ok_or_else(|| BagError::UnknownType { path: self.path(), type_name: type_name.to_owned() })?;
        let path = self.path();
        let w = self.writer.as_mut().ok_or_else(|| BagError::Finished { path: path.clone() })?;
        let schema = w
            .add_schema(type_name, "ros2msg", def.as_bytes())
            .map_err(|source| BagError::Write { path: path.clone(), source })?;
        let id =
            w.add_channel(schema, topic, "cdr", &BTreeMap::new()).map_err(|source| BagError::Write { path, source })?;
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
        match self.writer.as_mut() {
            Some(w) => w.write_to_known_channel(&header, &data).map_err(|e| self.mcap(e)),
            None => Err(BagError::Finished { path: self.path() }),
        }
    }

    /// Writes the summary and moves the file into place.
    pub fn finish(mut self) -> Result<PathBuf, BagError> {
        let mut w = self.writer.take().ok_or_else(|| BagError::Finished { path: self.path() })?;
        w.finish().map_err(|e| self.mcap(e))?;
        let buf = w.into_inner();
        let file = buf.into_inner().map_err(|e| self.io(e.into_error()))?;
        file.sync_all().map_err(|e| self.io(e))?;
        let tmp = self.tmp.take().ok_or_else(|| BagError::Finished { path: self.path() })?;
        tmp.persist().map_err(|e| self.io(e))?;
        Ok(self.path.clone())
    }
}
