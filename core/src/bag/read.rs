//! Reading logs: one `.mcap` file or a rosbag2 directory of them, memory-mapped, messages in
//! log-time order across files, damaged parts skipped and reported.
//!
//! The records of each file are walked here (opcode, length, body; `mcap::read::parse_record`
//! parses each body), so that every problem can name its byte offset, and a chunk that does
//! not decompress or fails its CRC is skipped whole while the rest of the file is still read.
//! A chunk's messages are collected before any is used: a bad CRC found at the chunk's end
//! must not let its first messages through.

use std::collections::{HashMap, VecDeque};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::Record;
use memmap2::Mmap;

use super::{BagError, Problem, ProblemKind};

/// The largest chunk (uncompressed) a reader accepts: far above any writer's chunk size.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// How the log is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    Mcap,
    Rosbag2,
}

impl Storage {
    pub fn name(self) -> &'static str {
        match self {
            Storage::Mcap => "mcap",
            Storage::Rosbag2 => "rosbag2",
        }
    }
}

/// A channel of a file with its schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub topic: String,
    /// The schema name (`pkg/msg/Type`), empty when the channel has no schema.
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema_data: Vec<u8>,
    pub message_encoding: String,
}

/// A message's bytes: a slice of the decompressed chunk it came from, shared, so that
/// reading a message copies nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Payload {
    buf: Arc<Vec<u8>>,
    start: usize,
    end: usize,
}

impl Payload {
    fn copy_of(b: &[u8]) -> Self {
        Self { buf: Arc::new(b.to_vec()), start: 0, end: b.len() }
    }
}

impl std::ops::Deref for Payload {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        &self.buf[self.start..self.end]
    }
}

/// One message as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMessage {
    pub channel: Arc<ChannelInfo>,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub sequence: u32,
    pub data: Payload,
    /// Index of the file in [`Bag::files`].
    pub file: usize,
}

/// Which messages to read.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Filter {
    /// Only these topics (all when `None`).
    pub topics: Option<Vec<String>>,
    /// Log time window, ns: `start <= t < end`.
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
}

impl Filter {
    fn keeps(&self, topic: &str, t: u64) -> bool {
        self.topics.as_ref().is_none_or(|ts| ts.iter().any(|x| x == topic))
            && self.start_ns.is_none_or(|s| t >= s)
            && self.end_ns.is_none_or(|e| t < e)
    }
}

/// An opened log.
///
/// # Example
///
/// A log written with [`BagWriter`](crate::bag::BagWriter), read back in log-time order with a
/// filter, each message decoded as its type; the same log cut in half still gives the
/// messages before the cut, and says what happened as a [`Problem`] of a [`ProblemKind`].
///
/// ```
/// use hrc_core::bag::msg::{Header, JointState, Time};
/// use hrc_core::bag::{Bag, BagWriter, Filter, ProblemKind, WriteSettings, decode};
///
/// let dir = std::env::temp_dir().join(format!("hrc-doc-bag-{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let path = dir.join("arm.mcap");
/// let mut w = BagWriter::create(&path, WriteSettings { chunk_size: 4096 })?;
/// for k in 0..100u64 {
///     let js = JointState {
///         header: Header { stamp: Time::from_ns(k as i64 * 2_000_000), frame_id: String::new() },
///         name: vec!["shoulder".into()],
///         position: vec![k as f64 * 0.01],
///         velocity: vec![0.5],
///         effort: vec![],
///     };
///     w.write("/joint_states", k * 2_000_000, &js)?;
/// }
/// w.finish()?;
///
/// let bag = Bag::open(&path)?;
/// let window = Filter { start_ns: Some(100_000_000), end_ns: Some(120_000_000), ..Filter::default() };
/// let mut messages = bag.messages(window);
/// let positions: Vec<f64> =
///     messages.by_ref().map(|m| decode::<JointState>(&m).map(|js| js.position[0])).collect::<Result<_, _>>()?;
/// assert_eq!(positions.len(), 10); // 100 ms to 120 ms at 500 Hz
/// assert!((positions[0] - 0.5).abs() < 1e-12);
/// assert!(messages.problems().is_empty());
///
/// // Cut in half: what comes before the cut is read, and the damage is a problem, not an error.
/// let bytes = std::fs::read(&path)?;
/// std::fs::write(&path, &bytes[..bytes.len() / 2])?;
/// let bag = Bag::open(&path)?;
/// let mut messages = bag.messages(Filter::default());
/// let read = messages.by_ref().count();
/// assert!(read > 0 && read < 100);
/// let problems = messages.problems();
/// assert_eq!(problems.len(), 1);
/// assert_eq!(problems[0].kind, ProblemKind::Truncated);
/// std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Bag {
    pub storage: Storage,
    pub files: Vec<PathBuf>,
    maps: Vec<Mmap>,
}

impl Bag {
    /// Opens a `.mcap` file or a rosbag2 directory (its `metadata.yaml` lists the files; a
    /// directory without one is read as every `.mcap` file in it, in name order).
    pub fn open(path: &Path) -> Result<Bag, BagError> {
        let (storage, files) = if path.is_dir() {
            (Storage::Rosbag2, rosbag2_files(path)?)
        } else {
            (Storage::Mcap, vec![path.to_path_buf()])
        };
        let mut maps = Vec::with_capacity(files.len());
        for f in &files {
            let io = |source| BagError::Io { path: f.display().to_string(), source };
            let file = File::open(f).map_err(io)?;
            let map = map_file(&file).map_err(io)?;
            maps.push(map);
        }
        Ok(Bag { storage, files, maps })
    }

    /// Total size of the files, bytes.
    pub fn size_bytes(&self) -> u64 {
        self.maps.iter().map(|m| m.len() as u64).sum()
    }

    /// The topics of the log, and the problems met finding them: from the files' summary
    /// sections where they have one (nothing is met then), else by reading the file, whose
    /// damage may be why a topic is missing.
    pub fn topics(&self) -> (std::collections::BTreeSet<String>, Vec<Problem>) {
        let mut topics = std::collections::BTreeSet::new();
        let mut problems = Vec::new();
        for (i, map) in self.maps.iter().enumerate() {
            match mcap::Summary::read(&map[..]) {
                Ok(Some(s)) if !s.channels.is_empty() => topics.extend(s.channels.values().map(|c| c.topic.clone())),
                _ => {
                    let name = self.files[i].display().to_string();
                    let mut c = FileCursor::new(&map[..], i, name, Filter::default());
                    while let Some(m) = c.next_message() {
                        topics.insert(m.channel.topic.clone());
                    }
                    problems.append(&mut c.problems);
                }
            }
        }
        (topics, problems)
    }

    /// Messages in log-time order (ties: file order, then the order in the file).
    pub fn messages(&self, filter: Filter) -> Messages<'_> {
        let cursors = self
            .maps
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let mut c = FileCursor::new(&m[..], i, self.files[i].display().to_string(), filter.clone());
                c.map = Some(m);
                c
            })
            .collect();
        Messages { cursors, heads: Vec::new(), started: false }
    }
}

/// Read data is released in steps of this many bytes.
const RELEASE_BYTES: usize = 8 << 20;

/// Tells the kernel that the pages of `range` will not be read again, so that reading a long
/// log keeps a flat footprint instead of keeping every page it has touched resident.
#[allow(unsafe_code)]
fn release(map: &Mmap, range: std::ops::Range<usize>) {
    let page = 4096;
    let start = range.start.next_multiple_of(page);
    let end = range.end / page * page;
    if end > start {
        // SAFETY: the map is a private read-only file mapping; after MADV_DONTNEED a later
        // access reads the pages from the file again, so no data the reader holds changes
        // (payloads are copies or decompressed buffers, never borrowed from the map).
        let _ = unsafe { map.unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, start, end - start) };
    }
}

#[allow(unsafe_code)]
fn map_file(file: &File) -> std::io::Result<Mmap> {
    // SAFETY: the map is read-only and lives as long as the `Bag`; the file is a log that is
    // not written while it is read (a concurrent writer could only change what is read, and
    // every read is bounds-checked against the map's length taken here).
    unsafe { Mmap::map(file) }
}

/// The `.mcap` files of a rosbag2 directory, from `metadata.yaml`'s `relative_file_paths`.
fn rosbag2_files(dir: &Path) -> Result<Vec<PathBuf>, BagError> {
    let meta = dir.join("metadata.yaml");
    let mut files = Vec::new();
    if let Ok(text) = std::fs::read_to_string(&meta) {
        let mut in_list = false;
        for line in text.lines() {
            let t = line.trim();
            if t.starts_with("relative_file_paths:") {
                in_list = true;
                let inline = t.trim_start_matches("relative_file_paths:").trim();
                if let Some(items) = inline.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
                    files.extend(
                        items
                            .split(',')
                            .map(|s| s.trim().trim_matches(['"', '\'']).to_owned())
                            .filter(|s| !s.is_empty()),
                    );
                    in_list = false;
                }
                continue;
            }
            if in_list {
                match t.strip_prefix("- ") {
                    Some(item) => files.push(item.trim().trim_matches(['"', '\'']).to_owned()),
                    None if t.is_empty() => {}
                    None => in_list = false,
                }
            }
        }
        if text.contains("storage_identifier")
            && !text.contains("storage_identifier: mcap")
            && !text.contains("storage_identifier: 'mcap'")
        {
            return Err(BagError::Unsupported {
                path: meta.display().to_string(),
                message: "storage_identifier is not mcap (only the MCAP storage plugin is read)".into(),
            });
        }
    }
    if files.is_empty() {
        let mut found: Vec<String> = std::fs::read_dir(dir)
            .map_err(|source| BagError::Io { path: dir.display().to_string(), source })?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".mcap"))
            .collect();
        found.sort();
        files = found;
    }
    if files.is_empty() {
        return Err(BagError::Unsupported {
            path: dir.display().to_string(),
            message: "a directory with no metadata.yaml file list and no .mcap files".into(),
        });
    }
    Ok(files.into_iter().map(|f| dir.join(f)).collect())
}

/// The merged message stream of a bag (see the example of [`Bag`]). Problems are collected,
/// never fatal: see [`Messages::problems`].
#[derive(Debug)]
pub struct Messages<'a> {
    cursors: Vec<FileCursor<'a>>,
    heads: Vec<Option<RawMessage>>,
    started: bool,
}

impl Messages<'_> {
    /// Every problem met so far, file by file.
    pub fn problems(&self) -> Vec<Problem> {
        self.cursors.iter().flat_map(|c| c.problems.iter().cloned()).collect()
    }
}

impl Iterator for Messages<'_> {
    type Item = RawMessage;

    fn next(&mut self) -> Option<RawMessage> {
        if !self.started {
            self.started = true;
            self.heads = self.cursors.iter_mut().map(FileCursor::next_message).collect();
        }
        let best = (0..self.heads.len())
            .filter(|&i| self.heads[i].is_some())
            .min_by_key(|&i| self.heads[i].as_ref().map(|m| m.log_time_ns))?;
        let next = self.cursors[best].next_message();
        std::mem::replace(&mut self.heads[best], next)
    }
}

/// One file's records, walked with their offsets.
#[derive(Debug)]
struct FileCursor<'a> {
    buf: &'a [u8],
    /// The map `buf` is, when it is one: read pages are released from it.
    map: Option<&'a Mmap>,
    released: usize,
    pos: usize,
    index: usize,
    name: String,
    filter: Filter,
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    /// Channels by id (ids are `u16`: a table beats hashing on the hot path).
    channels: Vec<Option<Arc<ChannelInfo>>>,
    pending: VecDeque<(u16, RawMessage)>,
    done: bool,
    /// Latest log time read per channel id.
    last_time: Vec<u64>,
    problems: Vec<Problem>,
    unknown_channels: u64,
    /// Offsets of the records read as chunks, or found damaged, in file order.
    chunks_met: Vec<usize>,
    /// The chunks the summary's chunk index lists: offset, first and last message time.
    chunks_indexed: Vec<(u64, u64, u64)>,
}

impl<'a> FileCursor<'a> {
    fn new(buf: &'a [u8], index: usize, name: String, filter: Filter) -> Self {
        let mut c = Self {
            buf,
            map: None,
            released: 0,
            pos: 0,
            index,
            name,
            filter,
            schemas: HashMap::new(),
            channels: Vec::new(),
            pending: VecDeque::new(),
            done: false,
            last_time: Vec::new(),
            problems: Vec::new(),
            unknown_channels: 0,
            chunks_met: Vec::new(),
            chunks_indexed: Vec::new(),
        };
        if buf.len() < mcap::MAGIC.len() || &buf[..mcap::MAGIC.len()] != mcap::MAGIC {
            c.problem(ProblemKind::NotMcap, "does not start with the MCAP magic bytes: not an MCAP file".into(), 0);
            c.done = true;
        } else {
            c.pos = mcap::MAGIC.len();
        }
        c
    }

    fn problem(&mut self, kind: ProblemKind, detail: String, lost: u64) {
        self.problems.push(Problem::new(self.name.clone(), kind, detail, lost));
    }

    fn next_message(&mut self) -> Option<RawMessage> {
        loop {
            if let Some((id, m)) = self.pending.pop_front() {
                let last = &mut self.last_time[usize::from(id)];
                if m.log_time_ns < *last {
                    let what = format!(
                        "topic {}: message at {} ns after one at {} ns (out of time order)",
                        m.channel.topic, m.log_time_ns, *last
                    );
                    self.problem(ProblemKind::OutOfOrder, what, 0);
                } else {
                    *last = m.log_time_ns;
                }
                return Some(m);
            }
            if self.done {
                if self.unknown_channels > 0 {
                    let n = self.unknown_channels;
                    self.unknown_channels = 0;
                    self.problem(
                        ProblemKind::UnknownChannel,
                        format!("{n} messages on channels never defined were skipped"),
                        n,
                    );
                }
                return None;
            }
            self.step();
        }
    }

    /// Reads one record (a chunk: all its messages).
    fn step(&mut self) {
        let rest = &self.buf[self.pos..];
        if rest.is_empty() {
            self.problem(ProblemKind::Truncated, format!("ends at byte {} without a footer (truncated?)", self.pos), 0);
            self.done = true;
            return;
        }
        if rest.len() < 9 {
            self.problem(
                ProblemKind::Truncated,
                format!("truncated: {} stray bytes at byte {}", rest.len(), self.pos),
                0,
            );
            self.done = true;
            return;
        }
        let op = rest[0];
        let len = u64::from_le_bytes(rest[1..9].try_into().unwrap_or_default());
        let at = self.pos;
        let Some(body) = usize::try_from(len).ok().and_then(|l| rest.get(9..9usize.checked_add(l)?)) else {
            self.problem(
                ProblemKind::Truncated,
                format!(
                    "truncated: the record at byte {at} (opcode {op:#04x}) claims {len} bytes, the file has {} left",
                    rest.len() - 9
                ),
                0,
            );
            self.done = true;
            return;
        };
        self.pos += 9 + body.len();
        if let Some(map) = self.map.filter(|_| self.pos - self.released >= RELEASE_BYTES) {
            release(map, self.released..at);
            self.released = at;
        }
        if op == mcap::records::op::MESSAGE {
            if !self.message(body, |r| Payload::copy_of(&body[r])) {
                self.problem(
                    ProblemKind::MalformedRecord,
                    format!("message record at byte {at} is shorter than its header"),
                    1,
                );
            }
            return;
        }
        let parsed = mcap::read::parse_record(op, body);
        if op == mcap::records::op::CHUNK || parsed.is_err() {
            self.chunks_met.push(at);
        }
        match parsed {
            Ok(Record::Chunk { header, data }) => self.chunk(at, header, &data),
            // The magic that ends a whole file follows the footer.
            Ok(Record::Footer(_)) if &self.buf[self.pos..] == mcap::MAGIC => {
                self.done = true;
                self.check_chunk_index();
            }
            // A flipped bit can make any record a footer: what follows is still read.
            Ok(Record::Footer(_)) => {
                self.chunks_met.push(at);
                self.problem(
                    ProblemKind::MalformedRecord,
                    format!("record at byte {at} is a footer, but not at the end of the file: read on past it"),
                    0,
                );
            }
            Ok(Record::DataEnd(_)) => {}
            Ok(r) => self.record(r, at),
            Err(e) => self.problem(
                ProblemKind::MalformedRecord,
                format!("record at byte {at} (opcode {op:#04x}) does not parse: {e}"),
                u64::from(op == mcap::records::op::MESSAGE),
            ),
        }
    }

    /// A chunk whose opcode is damaged reads as another record, or one of no known kind, which
    /// is skipped without a word: the summary's chunk index says that one was expected there.
    fn check_chunk_index(&mut self) {
        for (offset, start, end) in std::mem::take(&mut self.chunks_indexed) {
            let met = usize::try_from(offset).is_ok_and(|at| self.chunks_met.binary_search(&at).is_ok());
            if !met {
                let what = format!(
                    "the summary lists a chunk at byte {offset} (messages from {start} to {end} ns) that is not there: its messages are lost, or the index is damaged"
                );
                self.problem(ProblemKind::MalformedChunk, what, 0);
            }
        }
    }

    /// A message record's body: channel id, sequence, log and publish time, data. Parsed here
    /// rather than by `parse_record`, which copies the data: this is the reader's hot path.
    fn message(&mut self, body: &[u8], payload: impl FnOnce(std::ops::Range<usize>) -> Payload) -> bool {
        if body.len() < 22 {
            return false;
        }
        let channel_id = u16::from_le_bytes([body[0], body[1]]);
        let le64 = |i: usize| u64::from_le_bytes(body[i..i + 8].try_into().unwrap_or_default());
        let (sequence, log_time, publish_time) =
            (u32::from_le_bytes(body[2..6].try_into().unwrap_or_default()), le64(6), le64(14));
        let Some(channel) = self.channels.get(usize::from(channel_id)).and_then(Option::clone) else {
            self.unknown_channels += 1;
            return true;
        };
        if self.filter.keeps(&channel.topic, log_time) {
            let data = payload(22..body.len());
            self.pending.push_back((
                channel_id,
                RawMessage {
                    channel,
                    log_time_ns: log_time,
                    publish_time_ns: publish_time,
                    sequence,
                    data,
                    file: self.index,
                },
            ));
        }
        true
    }

    fn record(&mut self, r: Record<'_>, at: usize) {
        match r {
            Record::Schema { header, data } => {
                self.schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding, schema_data) = if c.schema_id == 0 {
                    (String::new(), String::new(), Vec::new())
                } else {
                    match self.schemas.get(&c.schema_id) {
                        Some(s) => s.clone(),
                        None => {
                            self.problem(
                                ProblemKind::UnknownSchema,
                                format!(
                                    "channel {} ({}) at byte {at} names schema {} which is not defined",
                                    c.id, c.topic, c.schema_id
                                ),
                                0,
                            );
                            (String::new(), String::new(), Vec::new())
                        }
                    }
                };
                let info = ChannelInfo {
                    topic: c.topic,
                    schema_name,
                    schema_encoding,
                    schema_data,
                    message_encoding: c.message_encoding,
                };
                let id = usize::from(c.id);
                if self.channels.len() <= id {
                    self.channels.resize(id + 1, None);
                    self.last_time.resize(id + 1, 0);
                }
                // A channel repeated in the summary is the same channel: keep the first.
                if self.channels[id].is_none() {
                    self.channels[id] = Some(Arc::new(info));
                }
            }
            Record::ChunkIndex(c) => {
                self.chunks_indexed.push((c.chunk_start_offset, c.message_start_time, c.message_end_time));
            }
            _ => {}
        }
    }

    fn chunk(&mut self, at: usize, header: mcap::records::ChunkHeader, data: &[u8]) {
        // Chunks outside the time window are still read: they may define channels and schemas
        // that later messages use.
        let span = (header.message_start_time, header.message_end_time);
        // The chunk header says how much to allocate for its contents; a damaged one must not
        // make the reader ask for terabytes.
        let plausible = if header.compression.is_empty() {
            header.uncompressed_size == data.len() as u64
        } else {
            header.uncompressed_size <= MAX_CHUNK_BYTES
        };
        if !plausible {
            let what = format!(
                "chunk at byte {at} (messages from {} to {} ns) skipped: it claims {} bytes uncompressed from {} stored",
                span.0,
                span.1,
                header.uncompressed_size,
                data.len()
            );
            self.problem(ProblemKind::MalformedChunk, what, 0);
            return;
        }
        let content = match decompress(&header, data) {
            Ok(c) => c,
            Err(e) => {
                let what = format!("chunk at byte {at} (messages from {} to {} ns) skipped: {e}", span.0, span.1);
                self.problem(e.kind(), what, 0);
                return;
            }
        };
        // Every record of the chunk is framed and parsed before any is used.
        let content = Arc::new(content);
        let mut records = Vec::new();
        let mut messages = Vec::new();
        let mut pos = 0;
        while pos < content.len() {
            let rest = &content[pos..];
            let body = (rest.len() >= 9)
                .then(|| u64::from_le_bytes(rest[1..9].try_into().unwrap_or_default()))
                .and_then(|l| usize::try_from(l).ok())
                .and_then(|l| rest.get(9..9usize.checked_add(l)?));
            let Some(body) = body else {
                self.problem(
                    ProblemKind::MalformedChunk,
                    format!("chunk at byte {at} skipped: a record at byte {pos} of its contents overruns them"),
                    0,
                );
                return;
            };
            if rest[0] == mcap::records::op::MESSAGE {
                if body.len() < 22 {
                    self.problem(ProblemKind::MalformedChunk, format!("chunk at byte {at} skipped: a message record at byte {pos} of its contents is shorter than its header"), 0);
                    return;
                }
                messages.push((records.len(), pos + 9..pos + 9 + body.len()));
                pos += 9 + body.len();
                continue;
            }
            match mcap::read::parse_record(rest[0], body) {
                Ok(r) => records.push(r),
                Err(e) => {
                    self.problem(
                        ProblemKind::MalformedChunk,
                        format!("chunk at byte {at} skipped: record at byte {pos} of its contents does not parse: {e}"),
                        0,
                    );
                    return;
                }
            }
            pos += 9 + body.len();
        }
        let first = self.pending.len();
        // Schemas and channels come before the messages that use them, in stored order.
        let mut next = messages.into_iter().peekable();
        for (k, r) in records.into_iter().enumerate() {
            while let Some((_, body)) = next.next_if(|(before, _)| *before <= k) {
                let buf = Arc::clone(&content);
                self.message(&content[body.clone()], |r| Payload {
                    buf,
                    start: body.start + r.start,
                    end: body.start + r.end,
                });
            }
            self.record(r, at);
        }
        for (_, body) in next {
            let buf = Arc::clone(&content);
            self.message(&content[body.clone()], |r| Payload {
                buf,
                start: body.start + r.start,
                end: body.start + r.end,
            });
        }
        // A chunk's messages need not be stored in time order; they are read in it, and a
        // disorder within one topic is reported (it usually means a clock went backwards).
        let mut last = vec![0u64; self.channels.len()];
        let mut disordered: std::collections::BTreeMap<String, u64> = std::collections::BTreeMap::new();
        for (id, m) in self.pending.range(first..) {
            let l = &mut last[usize::from(*id)];
            if m.log_time_ns < *l {
                *disordered.entry(m.channel.topic.clone()).or_insert(0) += 1;
            }
            *l = (*l).max(m.log_time_ns);
        }
        for (topic, n) in disordered {
            self.problem(ProblemKind::OutOfOrder, format!("topic {topic}: {n} messages stored out of time order in the chunk at byte {at} (read in log-time order)"), 0);
        }
        self.pending.make_contiguous()[first..].sort_by_key(|(_, m)| m.log_time_ns);
    }
}

/// A chunk's contents, decompressed into exactly the size its header states (never more) and
/// checked against its CRC when it has one.
///
/// Done here rather than through `mcap::read::ChunkReader`, which sizes its buffers from record
/// lengths inside the decompressed stream: in a damaged chunk those are garbage, and one can ask
/// for more memory than the machine has.
fn decompress(header: &mcap::records::ChunkHeader, data: &[u8]) -> Result<Vec<u8>, ChunkError> {
    let size = usize::try_from(header.uncompressed_size)
        .map_err(|_| ChunkError::Decompress("uncompressed size does not fit in memory".to_owned()))?;
    let content = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| ChunkError::Decompress(format!("zstd: {e}")))?,
        "lz4" => {
            use std::io::Read;
            let lz4 = |e: std::io::Error| ChunkError::Decompress(format!("lz4: {e}"));
            let mut out = Vec::with_capacity(size);
            let decoder = lz4::Decoder::new(data).map_err(lz4)?;
            decoder.take(size as u64 + 1).read_to_end(&mut out).map_err(lz4)?;
            out
        }
        other => return Err(ChunkError::Compression(other.to_owned())),
    };
    if content.len() != size {
        return Err(ChunkError::Decompress(format!("decompresses to {} bytes, its header says {size}", content.len())));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&content);
        if crc != header.uncompressed_crc {
            return Err(ChunkError::Crc { found: crc, stored: header.uncompressed_crc });
        }
    }
    Ok(content)
}

/// Why a chunk's contents cannot be used. Private: it becomes the detail of a [`Problem`] of
/// its [`kind`](Self::kind), and the decompressors' errors are only text to that problem.
#[derive(Debug)]
enum ChunkError {
    Decompress(String),
    Compression(String),
    Crc { found: u32, stored: u32 },
}

impl ChunkError {
    fn kind(&self) -> ProblemKind {
        match self {
            ChunkError::Decompress(_) => ProblemKind::ChunkNotDecompressible,
            ChunkError::Compression(_) => ProblemKind::UnsupportedCompression,
            ChunkError::Crc { .. } => ProblemKind::ChunkCrc,
        }
    }
}

impl std::fmt::Display for ChunkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ChunkError::Decompress(what) => f.write_str(what),
            ChunkError::Compression(c) => write!(f, "compression {c:?} is not supported (zstd, lz4 or none)"),
            ChunkError::Crc { found, stored } => {
                write!(f, "CRC {found:#010x} of its contents differs from the stored {stored:#010x}")
            }
        }
    }
}

/// Logs, and damage made to them on purpose, for the tests of this reader and of those built
/// on it.
#[cfg(test)]
pub(crate) mod testing {
    use crate::bag::msg::{Header, Time, VoxelGridMsg};
    use crate::bag::{BagWriter, topics};

    /// A free map of `side` x 2 x 2 cells of 10 cm in the cell frame, stamped `t_ns`.
    pub(crate) fn tiny_map(t_ns: i64, side: u32) -> VoxelGridMsg {
        VoxelGridMsg {
            header: Header { stamp: Time::from_ns(t_ns), frame_id: "cell".into() },
            resolution: 0.1,
            size: [side, 2, 2],
            cells: vec![0; 4 * side as usize],
            ..VoxelGridMsg::default()
        }
    }

    /// 100 fused maps, 10 ms apart from 0.
    pub(crate) fn write_maps(w: &mut BagWriter) {
        for k in 0..100u64 {
            let t = 10_000_000 * k;
            w.write(topics::FUSED_MAP, t, &tiny_map(t as i64, 2)).unwrap();
        }
    }

    /// The offsets of the top-level chunk records of an MCAP file.
    pub(crate) fn chunk_offsets(buf: &[u8]) -> Vec<usize> {
        let mut out = Vec::new();
        let mut pos = mcap::MAGIC.len();
        while pos + 9 <= buf.len() {
            let len = u64::from_le_bytes(buf[pos + 1..pos + 9].try_into().unwrap()) as usize;
            if buf[pos] == mcap::records::op::CHUNK {
                out.push(pos);
            }
            if buf[pos] == mcap::records::op::FOOTER {
                break;
            }
            pos += 9 + len;
        }
        out
    }

    /// Garbles the last compressed bytes of the chunk record at `at`, so that it does not
    /// decompress and is skipped.
    pub(crate) fn spoil_chunk(buf: &mut [u8], at: usize) {
        let len = u64::from_le_bytes(buf[at + 1..at + 9].try_into().unwrap()) as usize;
        for x in &mut buf[at + 9 + len - 16..at + 9 + len] {
            *x ^= 0xa5;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::{chunk_offsets, spoil_chunk};
    use super::*;
    use crate::bag::msg::{Header, JointState, RosMessage, Time, VoxelGridMsg};
    use crate::bag::{BagWriter, WriteSettings, check_schema};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn sample_bag() -> Vec<u8> {
        static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("hrc-read-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.mcap");
        let mut w = BagWriter::create(&path, WriteSettings { chunk_size: 2048 }).unwrap();
        for k in 0..200u64 {
            let t = 1_000_000 * k;
            let js = JointState {
                header: Header { stamp: Time::from_ns(t as i64), frame_id: String::new() },
                name: vec!["a".into()],
                position: vec![k as f64],
                velocity: vec![1.0],
                effort: vec![],
            };
            w.write("/joint_states", t, &js).unwrap();
            if k % 10 == 0 {
                let v = VoxelGridMsg {
                    header: Header::default(),
                    size: [2, 2, 2],
                    resolution: 0.1,
                    cells: vec![k as u8 & 3; 8],
                    ..VoxelGridMsg::default()
                };
                w.write("/rs4/voxels", t, &v).unwrap();
            }
        }
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        bytes
    }

    fn read_all(buf: &[u8]) -> (Vec<RawMessage>, Vec<Problem>) {
        let mut c = FileCursor::new(buf, 0, "x.mcap".into(), Filter::default());
        let mut out = Vec::new();
        while let Some(m) = c.next_message() {
            out.push(m);
        }
        (out, c.problems)
    }

    #[test]
    fn reads_back_what_was_written_in_order() {
        let bytes = sample_bag();
        let (msgs, problems) = read_all(&bytes);
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(msgs.len(), 220);
        assert!(msgs.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns));
        let js: Vec<_> = msgs.iter().filter(|m| m.channel.topic == "/joint_states").collect();
        assert_eq!(JointState::decode(&js[7].data).unwrap().position, vec![7.0]);
        let mut c = FileCursor::new(
            &bytes,
            0,
            "x".into(),
            Filter { topics: Some(vec!["/rs4/voxels".into()]), start_ns: Some(50_000_000), end_ns: Some(100_000_000) },
        );
        let mut n = 0;
        while let Some(m) = c.next_message() {
            assert_eq!(m.channel.topic, "/rs4/voxels");
            assert!((50_000_000..100_000_000).contains(&m.log_time_ns));
            n += 1;
        }
        assert_eq!(n, 5);
    }

    /// Without a summary section the topics are found by reading, and the damage that hides
    /// them is said: a cut log whose first chunk, the one that defines the channels, is spoiled.
    #[test]
    fn topics_read_from_a_damaged_file_come_with_its_problems() {
        let mut bytes = sample_bag();
        let first = chunk_offsets(&bytes)[0];
        spoil_chunk(&mut bytes, first);
        bytes.truncate(bytes.len() / 2);
        let dir = std::env::temp_dir().join(format!("hrc-read-topics-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cut.mcap");
        std::fs::write(&path, &bytes).unwrap();
        let (topics, problems) = Bag::open(&path).unwrap().topics();
        assert!(topics.is_empty(), "{topics:?}");
        let kinds: Vec<_> = problems.iter().map(|p| p.kind).collect();
        assert_eq!(
            kinds,
            [ProblemKind::ChunkNotDecompressible, ProblemKind::Truncated, ProblemKind::UnknownChannel],
            "{problems:?}"
        );
        assert!(problems.iter().all(|p| p.file == path.display().to_string()), "{problems:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_log_keeps_its_io_error() {
        let e = Bag::open(Path::new("/nonexistent/hrc.mcap")).unwrap_err();
        let BagError::Io { path, source } = &e else { panic!("{e:?}") };
        assert_eq!(path, "/nonexistent/hrc.mcap");
        assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        let source = std::error::Error::source(&e).and_then(|s| s.downcast_ref::<std::io::Error>());
        assert_eq!(source.map(std::io::Error::kind), Some(std::io::ErrorKind::NotFound));
        let BagError::Io { source, .. } = &e else { unreachable!() };
        assert_eq!(e.to_string(), "/nonexistent/hrc.mcap", "the cause is a source, not in the message");
        assert_eq!(crate::error_chain(&e), format!("/nonexistent/hrc.mcap: {source}"));
    }

    #[test]
    fn damage_is_reported_by_kind() {
        let bytes = sample_bag();
        let kinds = |b: &[u8]| read_all(b).1.iter().map(|p| p.kind).collect::<Vec<_>>();
        assert_eq!(kinds(b"not an mcap file"), [ProblemKind::NotMcap]);

        let (msgs, problems) = read_all(&bytes[..bytes.len() / 2]);
        assert_eq!(problems.iter().map(|p| p.kind).collect::<Vec<_>>(), [ProblemKind::Truncated], "{problems:?}");
        assert!(!msgs.is_empty() && msgs.len() < 220);

        // The stored CRC of the second chunk (after start, end and uncompressed size).
        let chunks = chunk_offsets(&bytes);
        assert!(chunks.len() > 2);
        let mut b = bytes.clone();
        b[chunks[1] + 9 + 24] ^= 0x01;
        let (msgs, problems) = read_all(&b);
        assert_eq!(problems.len(), 1, "{problems:?}");
        assert_eq!(problems[0].kind, ProblemKind::ChunkCrc);
        assert!(problems[0].detail.starts_with(&format!("chunk at byte {} ", chunks[1])), "{}", problems[0]);
        assert!(msgs.len() < 220, "the chunk's messages are skipped");

        // Compressed bytes that zstd refuses.
        let mut b = bytes.clone();
        spoil_chunk(&mut b, chunks[1]);
        assert_eq!(kinds(&b), [ProblemKind::ChunkNotDecompressible]);

        // A chunk's opcode flipped: a record of no known kind, or a footer, skipped as such; the
        // summary's chunk index says a chunk was lost, the false footer that it is not the end.
        for (op, kind, what) in [
            (0x46, ProblemKind::MalformedChunk, format!("the summary lists a chunk at byte {} ", chunks[1])),
            (
                0x02,
                ProblemKind::MalformedRecord,
                format!("record at byte {} is a footer, but not at the end", chunks[1]),
            ),
        ] {
            let mut b = bytes.clone();
            b[chunks[1]] = op;
            let (msgs, problems) = read_all(&b);
            assert_eq!(problems.len(), 1, "{problems:?}");
            assert_eq!(problems[0].kind, kind);
            assert!(problems[0].detail.starts_with(&what), "{}", problems[0]);
            assert!(msgs.len() < 220 && msgs.len() > 180, "only that chunk's messages are lost: {}", msgs.len());
        }
    }

    /// A bounded fuzz: seeded mutations of a valid log (flipped bytes, truncations, inserted
    /// and deleted runs) must never panic the reader, the decoders or the schema check.
    #[test]
    fn mutated_logs_never_panic() {
        let bytes = sample_bag();
        let mut rng = ChaCha8Rng::seed_from_u64(0xbad);
        let cases = 20_000;
        let mut with_problems = 0;
        for _ in 0..cases {
            let mut b = bytes.clone();
            for _ in 0..rng.random_range(1..6) {
                match rng.random_range(0..4) {
                    0 => {
                        let i = rng.random_range(0..b.len());
                        b[i] ^= 1 << rng.random_range(0..8);
                    }
                    1 => b.truncate(rng.random_range(0..b.len())),
                    2 => {
                        let i = rng.random_range(0..=b.len());
                        let run: Vec<u8> = (0..rng.random_range(1..64)).map(|_| rng.random()).collect();
                        b.splice(i..i, run);
                    }
                    _ => {
                        if b.len() > 2 {
                            let i = rng.random_range(0..b.len() - 1);
                            let j = (i + rng.random_range(1..64)).min(b.len());
                            b.drain(i..j);
                        }
                    }
                }
                if b.is_empty() {
                    break;
                }
            }
            let (msgs, problems) = read_all(&b);
            with_problems += usize::from(!problems.is_empty());
            for m in &msgs {
                let _ = check_schema(&m.channel);
                let _ = JointState::decode(&m.data);
                let _ = VoxelGridMsg::decode(&m.data);
            }
        }
        assert!(with_problems > cases / 2, "mutations must mostly be noticed: {with_problems}");
        eprintln!("fuzz: {cases} mutated logs read, {with_problems} reported problems");
    }
}
