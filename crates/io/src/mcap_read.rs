//! MCAP reader: indexed reading through the summary when the file has one, a linear scan
//! when it has none or is truncated (a logger that died mid-chunk).
//!
//! Streaming: messages come out chunk by chunk; the reader holds the decompressed records
//! of the chunks that overlap in time (usually one), never the whole file. A message's
//! data is a slice of its chunk's records, not a copy (a chunk's buffer lives while any of
//! its messages does; docs/design.md section 6). Chunk CRCs are checked. By default a
//! chunk that fails its CRC or its decompression is skipped and described by a
//! [`LostChunk`] (file, byte offset, log-time range, messages lost, from the message
//! index) in [`Messages::lost`]; reading goes on with the next chunk (indexed:
//! through the chunk index; linear: by the record length, or by resynchronising on the
//! next valid record when the length itself is damaged, see `loss.rs`). With
//! [`ReadOptions::strict`] the first damaged chunk is an error naming its offset and time
//! range. A summary whose CRC does not match is not trusted (linear scan instead), and is
//! reported in [`McapReader::damaged`]; so is a damaged record outside chunks, found at
//! open when the data section fails its DataEnd CRC (see `integrity.rs`). A
//! truncated file yields every complete message before the cut, then one
//! [`ReadError::Truncated`] naming the byte offset where reading stopped.
//!
//! Ordering: in indexed mode messages come in log-time order (a merge over overlapping
//! chunks); in linear mode each chunk's messages are sorted by log time and chunks come in
//! file order (the aligner re-sorts within a bounded window). See docs/design.md section 6.

mod attach;
mod chunk;
mod flip;
mod indexed;
mod integrity;
mod loss;
mod record;
mod scan;
mod sparse;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use indexed::IndexedMessages;
pub use loss::LostChunk;
pub use scan::LinearMessages;
pub use sparse::{ChunkSkip, Fetch, FetchFn};

/// The 8-byte MCAP magic that opens and closes a file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// How the reader behaves on damaged input.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Stop at the first chunk that fails its CRC or decompression (an error) instead of
    /// skipping it (the default, which reports it in [`Messages::lost`]).
    pub strict: bool,
    /// Ignore the summary and scan linearly even when the file has an index.
    pub force_linear: bool,
}

/// A schema as the file declares it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    /// Schema id in the file.
    pub id: u16,
    /// Schema name, e.g. `nav_msgs/msg/Odometry`.
    pub name: String,
    /// Schema encoding, e.g. `ros2msg` or `jsonschema`.
    pub encoding: String,
    /// Schema content (`ros2msg` text, a protobuf `FileDescriptorSet`, ...).
    pub data: Arc<[u8]>,
}

/// A channel with its schema resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Channel id in the file.
    pub id: u16,
    /// Topic name.
    pub topic: String,
    /// Message encoding, e.g. `cdr` or `json`.
    pub message_encoding: String,
    /// Schema name (empty when the channel has no schema).
    pub schema_name: String,
    /// Schema encoding (empty when the channel has no schema).
    pub schema_encoding: String,
    /// Schema content (empty when the channel has no schema): protobuf decodes with it.
    pub schema_data: Arc<[u8]>,
    /// Channel metadata.
    pub metadata: BTreeMap<String, String>,
}

/// One message, undecoded.
///
/// Its `data` shares the buffer of the chunk it came in (no copy per message; docs/design.md
/// section 6): a message keeps that chunk's decompressed records alive until it is dropped,
/// so hold decoded payloads, not messages, for long.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMessage {
    /// The channel it was published on.
    pub channel: Arc<ChannelInfo>,
    /// Publisher's sequence number.
    pub sequence: u32,
    /// Log time, ns since the Unix epoch.
    pub log_time_ns: u64,
    /// Publish time, ns since the Unix epoch.
    pub publish_time_ns: u64,
    /// Serialized message, as the channel's `message_encoding` says: a slice of its chunk's
    /// decompressed records (`&m.data` is a `&[u8]`; `to_vec` for bytes of its own).
    pub data: bytes::Bytes,
}

/// An attachment as listed in the file (content not loaded).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct AttachmentInfo {
    /// Attachment name.
    pub name: String,
    /// Media type.
    pub media_type: String,
    /// Size of the content, bytes.
    pub size: u64,
    /// Log time, ns.
    pub log_time_ns: u64,
    /// Byte offset of the attachment record.
    pub offset: u64,
}

/// A metadata record.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct MetadataInfo {
    /// Record name.
    pub name: String,
    /// Key-value pairs (empty when only the index was read and the record is unreachable).
    pub entries: BTreeMap<String, String>,
}

/// A chunk's place in the file, for error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkLoc {
    /// Byte offset of the chunk record.
    pub offset: u64,
    /// First message log time, ns.
    pub start_ns: u64,
    /// Last message log time, ns.
    pub end_ns: u64,
}

/// Errors of the reader. Each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("{file}: {source}")]
    Io {
        /// File.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic.
    #[error("{file}: not an MCAP file (bad magic at offset 0)")]
    NotMcap {
        /// File.
        file: PathBuf,
    },
    /// The file ends early; every complete message before `offset` was delivered.
    #[error("{file}: truncated: reading stopped at byte {offset} of {file_len} ({detail})")]
    Truncated {
        /// File.
        file: PathBuf,
        /// Byte offset where reading stopped (end of the last complete record).
        offset: u64,
        /// File size, bytes.
        file_len: u64,
        /// What was cut.
        detail: String,
    },
    /// A chunk's CRC does not match its content.
    #[error(
        "{file}: chunk at byte {} (log time {} .. {} ns): CRC mismatch (stored {saved:08x}, computed {calculated:08x})",
        chunk.offset, chunk.start_ns, chunk.end_ns
    )]
    ChunkCrc {
        /// File.
        file: PathBuf,
        /// Which chunk.
        chunk: ChunkLoc,
        /// CRC stored in the chunk.
        saved: u32,
        /// CRC of the decompressed content.
        calculated: u32,
    },
    /// A record that cannot be parsed.
    #[error("{file}: corrupt record at byte {offset}: {detail}")]
    Corrupt {
        /// File.
        file: PathBuf,
        /// Byte offset of the record.
        offset: u64,
        /// What is wrong.
        detail: String,
    },
}

impl ReadError {
    /// True for [`ReadError::Truncated`]: the messages before it are valid.
    pub fn is_truncation(&self) -> bool {
        matches!(self, ReadError::Truncated { .. })
    }
}

/// Which path the reader took.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum ReadMode {
    /// Through the summary's chunk index.
    Indexed,
    /// A linear scan of the data section.
    Linear,
}

/// An open MCAP file: its summary (when present) and what a scan found.
#[derive(Debug)]
pub struct McapReader {
    /// The name errors give: the file's path, or the URL of a sparse copy.
    path: PathBuf,
    /// The file read: `path`, or the sparse copy.
    local: PathBuf,
    /// The fetch of a sparse copy ([`McapReader::open_sparse`]).
    fetch: Option<Fetch>,
    /// Chunks the message iterators skip ([`McapReader::chunk_skip`]).
    skip: ChunkSkip,
    file_len: u64,
    options: ReadOptions,
    summary: Option<indexed::SummaryData>,
    /// Why the summary was not used, when it fails its CRC.
    summary_note: Option<indexed::SummaryNote>,
    /// Damaged records outside chunks, found at open (see [`McapReader::damaged`]).
    damaged: Vec<LostChunk>,
}

thread_local! {
    /// [`McapReader::open`] calls on this thread, for [`opens_on_this_thread`].
    static OPENS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// How many times [`McapReader::open`] has run on the calling thread. Each open reads the
/// footer and summary again (over object storage, another round of fetches), so a caller
/// can check, e.g. in a test, that it opens a recording once and reads everything from it.
pub fn opens_on_this_thread() -> u64 {
    OPENS.with(std::cell::Cell::get)
}

impl McapReader {
    /// Opens `path`, checks the magic and reads the summary if the file has a valid one.
    pub fn open(path: impl AsRef<Path>, options: ReadOptions) -> Result<Self, ReadError> {
        let path = path.as_ref().to_path_buf();
        Self::open_with(path.clone(), path, None, options)
    }

    /// Opens `local`, a sparse copy of the object `name` (a URL) whose bytes `fetch`
    /// brings as they are needed: the magic, the footer, the summary and DataEnd now, the
    /// rest as it is read. The data section's CRC is not checked (it covers every byte);
    /// each chunk's CRC still is. Errors name `name`. See docs/design.md section 19.
    pub fn open_sparse(
        local: impl AsRef<Path>,
        name: impl AsRef<Path>,
        fetch: Fetch,
        options: ReadOptions,
    ) -> Result<Self, ReadError> {
        let (local, name) = (local.as_ref().to_path_buf(), name.as_ref().to_path_buf());
        Self::open_with(local, name, Some(fetch), options)
    }

    /// Opens the whole local file `local` as the recording `name` (a URL whose object was
    /// copied whole): errors name `name`.
    pub fn open_named(
        local: impl AsRef<Path>,
        name: impl AsRef<Path>,
        options: ReadOptions,
    ) -> Result<Self, ReadError> {
        let (local, name) = (local.as_ref().to_path_buf(), name.as_ref().to_path_buf());
        Self::open_with(local, name, None, options)
    }

    fn open_with(
        local: PathBuf,
        path: PathBuf,
        fetch: Option<Fetch>,
        options: ReadOptions,
    ) -> Result<Self, ReadError> {
        OPENS.with(|n| n.set(n.get() + 1));
        let io = |source| ReadError::Io {
            file: path.clone(),
            source,
        };
        let mut file = File::open(&local).map_err(io)?;
        let file_len = file.metadata().map_err(io)?.len();
        if let Some(f) = &fetch {
            indexed::fetch_head_and_summary(&mut file, file_len, f).map_err(io)?;
        }
        let mut magic = [0u8; 8];
        let n = read_up_to(&mut file, &mut magic).map_err(io)?;
        if n < 8 {
            if magic[..n] != MAGIC[..n] {
                return Err(ReadError::NotMcap { file: path });
            }
        } else if &magic != MAGIC {
            return Err(ReadError::NotMcap { file: path });
        }
        let mut summary_note = None;
        let summary = if options.force_linear {
            None
        } else {
            indexed::read_summary(&mut file, file_len, &mut summary_note, fetch.as_ref())
                .ok()
                .flatten()
        };
        let mut reader = Self {
            path,
            local,
            fetch,
            skip: ChunkSkip::default(),
            file_len,
            options,
            summary,
            summary_note,
            damaged: Vec::new(),
        };
        reader.check_outside_chunks(&mut file)?;
        Ok(reader)
    }

    /// The mark before which the message iterators skip whole chunks (none until set):
    /// for a sparse copy, what is skipped is never fetched.
    pub fn chunk_skip(&self) -> ChunkSkip {
        self.skip.clone()
    }

    /// Finds the damaged records outside chunks (the summary when it fails its CRC, the
    /// data section's records when it fails its DataEnd CRC) and drops the entries of a
    /// damaged metadata record. Strict: the first one is an error.
    fn check_outside_chunks(&mut self, file: &mut File) -> Result<(), ReadError> {
        if let Some(n) = &self.summary_note {
            self.damaged.push(LostChunk {
                file: self.path.clone(),
                record: "summary section".into(),
                offset: n.offset,
                length: n.length,
                start_ns: 0,
                end_ns: 0,
                messages: Some(0),
                reason: n.text.clone(),
            });
        }
        let chunks: Vec<(u64, u64)> = self.summary.as_ref().map_or_else(Vec::new, |s| {
            s.chunks
                .iter()
                .zip(&s.chunk_lengths)
                .map(|(c, l)| (c.offset, *l))
                .collect()
        });
        // An I/O error here leaves the check undone; reading reports it where it matters.
        // A sparse copy has no data-section CRC to check: it would fetch every byte.
        if self.fetch.is_none() {
            let found = integrity::damaged_records(file, &self.path, self.file_len, &chunks);
            self.damaged.extend(found.unwrap_or_default());
        }
        if let Some(s) = &mut self.summary {
            for (m, at) in s.metadata.iter_mut().zip(&s.metadata_offsets) {
                if self.damaged.iter().any(|d| d.offset == *at) {
                    m.entries.clear();
                }
            }
        }
        match self.damaged.first() {
            Some(d) if self.options.strict => Err(ReadError::Corrupt {
                file: self.path.clone(),
                offset: d.offset,
                detail: format!("{}: {}", d.record, d.reason),
            }),
            _ => Ok(()),
        }
    }

    /// Damaged records outside chunks, each reported like a lost chunk (`messages` 0): a
    /// summary section that fails its CRC, and, when the data section fails its DataEnd
    /// CRC with every chunk CRC good, the record that holds the damage (by its own CRC, by
    /// re-parsing, else the records with no check of their own). A damaged metadata
    /// record's entries are not used (empty in [`McapReader::summary_metadata`] and
    /// [`Messages::metadata`]).
    pub fn damaged(&self) -> &[LostChunk] {
        &self.damaged
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// File size, bytes.
    pub fn file_len(&self) -> u64 {
        self.file_len
    }

    /// Indexed when the file has a usable summary with a chunk index, else linear.
    pub fn mode(&self) -> ReadMode {
        match &self.summary {
            Some(s) if !s.chunks.is_empty() => ReadMode::Indexed,
            _ => ReadMode::Linear,
        }
    }

    /// Channels known from the summary (empty in linear mode until a scan has run).
    pub fn summary_channels(&self) -> Vec<Arc<ChannelInfo>> {
        self.summary
            .as_ref()
            .map(|s| s.channels.values().cloned().collect())
            .unwrap_or_default()
    }

    /// Attachments listed in the summary (linear mode: see [`Messages::attachments`]).
    pub fn summary_attachments(&self) -> Vec<AttachmentInfo> {
        self.summary
            .as_ref()
            .map(|s| s.attachments.clone())
            .unwrap_or_default()
    }

    /// Metadata records listed in the summary, with their entries.
    pub fn summary_metadata(&self) -> Vec<MetadataInfo> {
        self.summary
            .as_ref()
            .map(|s| s.metadata.clone())
            .unwrap_or_default()
    }

    /// Log time of the first and last message, ns since the Unix epoch, from the summary
    /// (its statistics record, else the chunk index); `None` without a summary.
    pub fn message_span_ns(&self) -> Option<(u64, u64)> {
        let s = self.summary.as_ref()?;
        s.message_span_ns.or_else(|| {
            let start = s.chunks.iter().map(|c| c.start_ns).min()?;
            let end = s.chunks.iter().map(|c| c.end_ns).max()?;
            Some((start, end))
        })
    }

    /// Reads one attachment's content by name (the first with that name), by a scan of the
    /// summary's attachment index or, without one, of the file.
    pub fn attachment(&self, name: &str) -> Result<Option<Vec<u8>>, ReadError> {
        attach::find_attachment(
            &self.local,
            &self.path,
            self.summary.as_ref(),
            name,
            self.fetch.as_ref(),
        )
    }

    /// Iterates the messages: indexed in log-time order when possible, else linear.
    pub fn messages(&self) -> Result<Messages, ReadError> {
        let io = |source| ReadError::Io {
            file: self.path.clone(),
            source,
        };
        let file = File::open(&self.local).map_err(io)?;
        let mut messages = match &self.summary {
            Some(s) if !s.chunks.is_empty() => Messages::Indexed(IndexedMessages::new(
                file,
                self.path.clone(),
                s,
                self.options,
                (self.fetch.clone(), self.skip.clone()),
            )),
            _ => Messages::Linear(LinearMessages::new(
                file,
                self.path.clone(),
                self.file_len,
                self.options,
            )),
        };
        if let Messages::Linear(m) = &mut messages {
            m.damaged_offsets = self.damaged.iter().map(|d| d.offset).collect();
            if let Some(note) = &self.summary_note {
                m.warnings
                    .push(format!("{}: {}", self.path.display(), note.text));
            }
        }
        Ok(messages)
    }
}

/// Message iterator of either mode. Yields `Err` for a fatal problem (then stops); a
/// [`ReadError::Truncated`] comes last, after every recoverable message.
#[derive(Debug)]
pub enum Messages {
    /// Through the chunk index.
    Indexed(IndexedMessages),
    /// Linear scan.
    Linear(LinearMessages),
}

impl Messages {
    /// Warnings so far (unknown channels, an untrusted summary, damaged index records).
    pub fn warnings(&self) -> &[String] {
        match self {
            Messages::Indexed(m) => &m.warnings,
            Messages::Linear(m) => &m.warnings,
        }
    }

    /// The chunks (or damaged stretches) skipped so far, in the order met.
    pub fn lost(&self) -> &[LostChunk] {
        match self {
            Messages::Indexed(m) => &m.lost,
            Messages::Linear(m) => &m.lost,
        }
    }

    /// Attachments seen so far by a linear scan (empty in indexed mode: use the summary).
    pub fn attachments(&self) -> &[AttachmentInfo] {
        match self {
            Messages::Indexed(_) => &[],
            Messages::Linear(m) => &m.attachments,
        }
    }

    /// Metadata seen so far by a linear scan (empty in indexed mode: use the summary).
    pub fn metadata(&self) -> &[MetadataInfo] {
        match self {
            Messages::Indexed(_) => &[],
            Messages::Linear(m) => &m.metadata,
        }
    }

    /// Channels seen so far.
    pub fn channels(&self) -> Vec<Arc<ChannelInfo>> {
        match self {
            Messages::Indexed(m) => m.channels.values().cloned().collect(),
            Messages::Linear(m) => m.channels.values().cloned().collect(),
        }
    }

    /// Byte offset where a truncated file's reading stopped, once reached.
    pub fn stopped_at(&self) -> Option<u64> {
        match self {
            Messages::Indexed(_) => None,
            Messages::Linear(m) => m.stopped_at,
        }
    }
}

impl Iterator for Messages {
    type Item = Result<RawMessage, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        match self {
            Messages::Indexed(m) => m.next(),
            Messages::Linear(m) => m.next(),
        }
    }
}

/// Reads as many bytes as available up to `buf.len()`; returns the count.
pub(crate) fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Reads `len` bytes at `offset`.
pub(crate) fn read_at(file: &mut File, offset: u64, len: u64) -> std::io::Result<Vec<u8>> {
    file.seek(SeekFrom::Start(offset))?;
    let len = usize::try_from(len).map_err(|_| std::io::ErrorKind::InvalidData)?;
    let mut buf = Vec::new();
    buf.try_reserve_exact(len)
        .map_err(|_| std::io::ErrorKind::OutOfMemory)?;
    buf.resize(len, 0);
    file.read_exact(&mut buf)?;
    Ok(buf)
}
