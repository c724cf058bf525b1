//! Reader -> decoder -> aligner over a file, as an iterator of aligned samples.
//! See docs/design.md section 17.

use super::{AlignConfig, AlignReport, AlignedSample, Aligner, EventKind};
use crate::io::json::{decode_any, normalize_schema_name};
use crate::io::mapping::{Mapping, MappingError, RoleMap, TimeSource, resolve};
use crate::io::mcap_read::{
    ChannelInfo, LostChunk, McapReader, Messages, RawMessage, ReadError, ReadOptions,
};
use crate::io::ros2::KNOWN_SCHEMAS;
use crate::telemetry::Role;
use std::collections::{BTreeMap, VecDeque};
use std::path::Path;

/// Options of [`align_file`].
#[derive(Debug, Clone, Default)]
pub struct FileAlignOptions {
    /// Reader options (strict stop at the first damaged chunk, forced linear scan).
    pub read: ReadOptions,
    /// Topic mapping (`None`: roles by message type).
    pub mapping: Option<Mapping>,
    /// Use the `/truth/` topics.
    pub truth: bool,
    /// Aligner settings.
    pub align: AlignConfig,
    /// The model's joint names in chain order (empty: the recording's order).
    pub joint_names: Vec<String>,
}

/// Errors of the file pipeline.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The reader failed.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// Roles could not be resolved.
    #[error("{file}: {source}")]
    Mapping {
        /// File.
        file: String,
        /// Cause.
        source: Box<MappingError>,
    },
    /// A role's topic has a schema or encoding grapple does not read.
    #[error(
        "{file}: topic `{topic}` has schema `{schema}` ({encoding}); known schemas: {}; encodings: cdr, json",
        KNOWN_SCHEMAS.join(", ")
    )]
    Schema {
        /// File.
        file: String,
        /// Topic.
        topic: String,
        /// Schema found.
        schema: String,
        /// Message encoding found.
        encoding: String,
    },
}

/// Messages buffered before roles are resolved in a linear scan (channels appear as the
/// scan goes).
const RESOLVE_AFTER: usize = 256;

/// Recent `header stamp - log time` offsets of one topic (or of all), ns, and their
/// median, refreshed every few samples (a clock offset drifts slowly; sorting per message
/// would cost more than the decode).
#[derive(Debug, Default)]
struct SkewTracker {
    recent: VecDeque<i64>,
    median: Option<i64>,
    since_refresh: usize,
}

impl SkewTracker {
    /// Offsets kept for the reference.
    const KEEP: usize = 15;
    /// Observations between two refreshes of the median.
    const REFRESH: usize = 8;

    /// The median of the recent offsets, once there are three.
    fn reference(&self) -> Option<i64> {
        self.median
    }

    /// Remembers an offset (outliers included, so a lasting clock change is followed
    /// after about `KEEP / 2` samples).
    fn observe(&mut self, offset: i64) {
        if self.recent.len() == Self::KEEP {
            self.recent.pop_front();
        }
        self.recent.push_back(offset);
        self.since_refresh += 1;
        if self.recent.len() >= 3 && (self.median.is_none() || self.since_refresh >= Self::REFRESH)
        {
            let mut v = [0i64; Self::KEEP];
            let n = self.recent.len();
            for (slot, x) in v.iter_mut().zip(&self.recent) {
                *slot = *x;
            }
            v[..n].sort_unstable();
            self.median = Some(v[n / 2]);
            self.since_refresh = 0;
        }
    }
}

/// How one channel's messages are read.
#[derive(Debug)]
struct ChannelState {
    role: Role,
    timestamps: TimeSource,
    clock_offset_ns: i64,
    skew: SkewTracker,
}

/// The aligned samples of a file, streamed.
#[derive(Debug)]
pub struct AlignedFile {
    file: String,
    messages: Messages,
    options: FileAlignOptions,
    roles: Option<RoleMap>,
    /// Per channel id: its role and clock, or `None` for a channel no role reads.
    /// Per channel id (a `BTreeMap`: a handful of small keys, found faster than by SipHash).
    channels: BTreeMap<u16, Option<ChannelState>>,
    skew_all: SkewTracker,
    /// `max_stamp_skew_s` in ns.
    skew_limit_ns: u64,
    held: VecDeque<RawMessage>,
    aligner: Aligner,
    stopped_at: Option<u64>,
    /// Lost chunks already marked as holes in the aligner.
    holes: usize,
    done: bool,
}

/// Opens `path` and returns the iterator of its aligned samples.
pub fn align_file(
    path: impl AsRef<Path>,
    options: FileAlignOptions,
) -> Result<AlignedFile, PipelineError> {
    let reader = McapReader::open(path.as_ref(), options.read)?;
    let messages = reader.messages()?;
    let aligner = Aligner::new(options.align.clone(), options.joint_names.clone());
    let skew_limit_ns = (options.align.max_stamp_skew_s.max(0.0) * 1e9) as u64;
    let mut f = AlignedFile {
        file: path.as_ref().display().to_string(),
        messages,
        options,
        roles: None,
        channels: BTreeMap::new(),
        skew_all: SkewTracker::default(),
        skew_limit_ns,
        held: VecDeque::new(),
        aligner,
        stopped_at: None,
        holes: 0,
        done: false,
    };
    let channels = reader.summary_channels();
    if !channels.is_empty() {
        f.resolve(&channels)?;
    }
    Ok(f)
}

impl AlignedFile {
    /// The aligner's report (complete once the iterator has ended).
    pub fn report(&self) -> &AlignReport {
        self.aligner.report()
    }

    /// The resolved roles, once known.
    pub fn roles(&self) -> Option<&RoleMap> {
        self.roles.as_ref()
    }

    /// Byte offset where reading of a truncated file stopped.
    pub fn stopped_at(&self) -> Option<u64> {
        self.stopped_at
    }

    /// The chunks the reader skipped (damaged), so far; complete once the iterator ended.
    pub fn lost(&self) -> &[LostChunk] {
        self.messages.lost()
    }

    /// Marks the chunks lost since the last call as holes in the aligner.
    fn mark_holes(&mut self) {
        let lost = self.messages.lost();
        if lost.len() > self.holes {
            for l in &lost[self.holes..] {
                let what = format!("chunk at byte {} lost", l.offset);
                self.aligner.mark_hole(&what);
            }
            self.holes = lost.len();
        }
    }

    fn resolve(&mut self, channels: &[std::sync::Arc<ChannelInfo>]) -> Result<(), PipelineError> {
        let refs: Vec<&ChannelInfo> = channels.iter().map(|c| c.as_ref()).collect();
        let rm = resolve(&refs, self.options.mapping.as_ref(), self.options.truth).map_err(
            |source| PipelineError::Mapping {
                file: self.file.clone(),
                source: Box::new(source),
            },
        )?;
        for r in rm.roles.values() {
            if let Some(c) = refs.iter().find(|c| c.topic == r.topic) {
                let known = KNOWN_SCHEMAS.contains(&normalize_schema_name(&c.schema_name).as_ref());
                if !known || !matches!(c.message_encoding.as_str(), "cdr" | "json") {
                    return Err(PipelineError::Schema {
                        file: self.file.clone(),
                        topic: c.topic.clone(),
                        schema: c.schema_name.clone(),
                        encoding: c.message_encoding.clone(),
                    });
                }
            }
        }
        let topics = rm
            .roles
            .iter()
            .map(|(k, v)| (*k, v.topic.clone()))
            .collect();
        let names = rm.roles.values().find_map(|r| r.joint_names.clone());
        let mut aligner =
            Aligner::new(self.options.align.clone(), self.options.joint_names.clone())
                .with_topics(topics);
        if let Some(n) = names {
            aligner = aligner.with_recording_joint_names(n);
        }
        aligner
            .report_mut()
            .notes
            .append(&mut self.aligner.report_mut().notes);
        self.aligner = aligner;
        self.roles = Some(rm);
        Ok(())
    }

    fn feed(&mut self, m: &RawMessage) {
        let Some(roles) = &self.roles else { return };
        let state = self.channels.entry(m.channel.id).or_insert_with(|| {
            roles.role_of(&m.channel.topic).map(|r| ChannelState {
                role: r.channel.role,
                timestamps: r.timestamps,
                clock_offset_ns: r.clock_offset_ns,
                skew: SkewTracker::default(),
            })
        });
        let Some(state) = state else { return };
        let role = state.role;
        match decode_any(&m.channel.message_encoding, &m.channel.schema_name, &m.data) {
            Ok(d) => {
                let header = state.timestamps == TimeSource::Header;
                // A missing (or never set) header stamp falls back to log time.
                let raw = d.stamp_ns.filter(|_| header).unwrap_or(m.log_time_ns);
                let t =
                    (raw as i128 - state.clock_offset_ns as i128).clamp(0, u64::MAX as i128) as u64;
                if header && d.stamp_ns.is_some() {
                    let offset = (raw as i128 - m.log_time_ns as i128)
                        .clamp(i64::MIN as i128, i64::MAX as i128)
                        as i64;
                    let reference = state.skew.reference().or_else(|| self.skew_all.reference());
                    state.skew.observe(offset);
                    match reference {
                        Some(r) if offset.saturating_sub(r).unsigned_abs() > self.skew_limit_ns => {
                            self.aligner.report_mut().dropped(
                                EventKind::StampOutlier,
                                role,
                                m.log_time_ns,
                                || {
                                    format!(
                                        "header stamp {raw} ns is {:+.3} s from log time, the topic's usual offset is {:+.3} s",
                                        offset as f64 * 1e-9,
                                        r as f64 * 1e-9
                                    )
                                },
                            );
                            return;
                        }
                        _ => self.skew_all.observe(offset),
                    }
                }
                self.aligner.push(role, t, &d.payload);
            }
            Err(e) => self.aligner.report_mut().record(
                EventKind::Undecodable,
                role,
                m.log_time_ns,
                e.to_string(),
            ),
        }
    }

    fn pull(&mut self) -> Result<bool, PipelineError> {
        let next = self.messages.next();
        if self.roles.is_some() {
            self.mark_holes();
        }
        match next {
            Some(Ok(m)) => {
                if self.roles.is_some() {
                    self.feed(&m);
                } else {
                    self.held.push_back(m);
                    if self.held.len() >= RESOLVE_AFTER {
                        self.resolve_held()?;
                    }
                }
                Ok(true)
            }
            Some(Err(e)) if e.is_truncation() => {
                self.stopped_at = self.messages.stopped_at();
                self.aligner.report_mut().notes.push(e.to_string());
                Ok(false)
            }
            Some(Err(e)) => Err(e.into()),
            None => Ok(false),
        }
    }

    fn resolve_held(&mut self) -> Result<(), PipelineError> {
        if self.roles.is_none() {
            let channels = self.messages.channels();
            self.resolve(&channels)?;
        }
        while let Some(m) = self.held.pop_front() {
            self.feed(&m);
        }
        self.mark_holes();
        Ok(())
    }
}

impl Iterator for AlignedFile {
    type Item = Result<AlignedSample, PipelineError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(s) = self.aligner.pop() {
                return Some(Ok(s));
            }
            if self.done {
                return None;
            }
            match self.pull() {
                Ok(true) => {}
                Ok(false) => {
                    if let Err(e) = self.resolve_held() {
                        self.done = true;
                        return Some(Err(e));
                    }
                    for w in self.messages.warnings() {
                        self.aligner.report_mut().notes.push(w.clone());
                    }
                    for l in self.messages.lost() {
                        self.aligner.report_mut().notes.push(l.to_string());
                    }
                    self.aligner.finish();
                    self.done = true;
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
    }
}
