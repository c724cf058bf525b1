//! Reader -> decoder -> aligner over a file, as an iterator of aligned samples.
//! See docs/design.md section 17.

use super::sources::{SourceError, SourceTopics, Sources};
use super::{AlignConfig, AlignReport, AlignedSample, Aligner, EventKind, TopicClock};
use crate::decode::{ChannelDecoder, FrameMessage, Message, Transform};
use crate::mapping::{BaseKind, Mapping, MappingError, RoleMap, TimeSource, resolve};
use crate::mcap_read::{
    ChannelInfo, LostChunk, McapReader, Messages, RawMessage, ReadError, ReadOptions,
};
use grapple_physics::telemetry::{Payload, Role};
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
    /// Named fixed frames besides `/tf_static` (the model's, e.g. URDF fixed joints), as
    /// `parent <- child` transforms; wrench frames and the TF chain resolve through them.
    pub fixed_frames: Vec<Transform>,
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
        "{file}: topic `{topic}` has schema `{schema}` ({encoding}): {detail}; known types: {}; encodings: cdr, json, ros1, protobuf",
        crate::decode::MsgKind::ALL.map(|k| k.ros_name()).join(", ")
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
        /// Why it cannot be read.
        detail: String,
    },
    /// The base state or a sensor frame cannot be resolved (TF, frames, Imu).
    #[error("{file}: {source}")]
    Source {
        /// File.
        file: String,
        /// Cause.
        source: Box<SourceError>,
    },
}

/// What one channel's messages feed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feed {
    Role(Role),
    Pose,
    Twist,
    Tf,
    TfStatic,
    Imu,
}

/// Messages buffered before roles are resolved in a linear scan (channels appear as the
/// scan goes).
const RESOLVE_AFTER: usize = 256;
/// Decoded messages held while no header stamp has shown the file's clock; past this
/// many the file's clock is its log clock.
const MAX_WAITING: usize = 4096;

/// The header stamp that can show the file's clock: a header-time topic's own stamp, or
/// for TF (no header) its first transform's; never `/tf_static`'s.
fn clock_stamp(state: &ChannelState, d: &Message) -> Option<u64> {
    if state.timestamps != TimeSource::Header || state.feed == Feed::TfStatic {
        return None;
    }
    match d {
        Message::Frames {
            msg: FrameMessage::Transforms(ts),
            stamp_ns: None,
            ..
        } => ts.iter().find_map(|t| t.stamp_ns),
        _ => d.stamp_ns(),
    }
}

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
    feed: Feed,
    topic: String,
    decoder: ChannelDecoder,
    /// Wrenches: the link n or object frame the mapping names.
    want_frame: Option<String>,
    /// Odometry: the `child_frame_id` the mapping names.
    want_child: Option<String>,
    role: Role,
    timestamps: TimeSource,
    clock_offset_ns: i64,
    skew: SkewTracker,
    /// The channel's last telemetry message, done with: the next one is decoded in its
    /// allocations (frame ids and joint names interned per channel; docs/design.md
    /// section 6).
    spare: Option<Message>,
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
    /// Decoders and feeds per topic, built at resolution.
    plan: BTreeMap<String, (Feed, Role)>,
    sources: Option<Sources>,
    skew_all: SkewTracker,
    /// `max_stamp_skew_s` in ns.
    skew_limit_ns: u64,
    held: VecDeque<RawMessage>,
    /// The file's clock: `header stamp - log time`, ns, of the first header stamp seen
    /// (`None` until one is seen).
    file_clock: Option<i128>,
    /// Decoded messages (channel id, log time) waiting for `file_clock`.
    waiting: VecDeque<(u16, u64, Message)>,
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
    align_reader(&reader, options)
}

/// The iterator of the aligned samples of the recording `reader` already has open (its
/// summary is not read again); the reader's own options apply, `options.read` is not used.
pub fn align_reader(
    reader: &McapReader,
    options: FileAlignOptions,
) -> Result<AlignedFile, PipelineError> {
    let messages = reader.messages()?;
    let aligner = Aligner::new(options.align.clone(), options.joint_names.clone());
    let skew_limit_ns = (options.align.max_stamp_skew_s.max(0.0) * 1e9) as u64;
    let mut f = AlignedFile {
        file: reader.path().display().to_string(),
        messages,
        options,
        roles: None,
        channels: BTreeMap::new(),
        plan: BTreeMap::new(),
        sources: None,
        skew_all: SkewTracker::default(),
        skew_limit_ns,
        held: VecDeque::new(),
        file_clock: None,
        waiting: VecDeque::new(),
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
        let mut plan = BTreeMap::new();
        let sourced = rm.base.kind != BaseKind::Odometry;
        for (role, r) in &rm.roles {
            if *role == Role::Base && sourced {
                continue;
            }
            plan.insert(r.topic.clone(), (Feed::Role(*role), *role));
        }
        let b = &rm.base;
        for (t, f) in [
            (&b.pose, Feed::Pose),
            (&b.twist, Feed::Twist),
            (&b.tf, Feed::Tf),
            (&b.imu, Feed::Imu),
            (&rm.tf_static, Feed::TfStatic),
        ] {
            if let Some(t) = t {
                plan.insert(t.clone(), (f, Role::Base));
            }
        }
        for topic in plan.keys() {
            if let Some(c) = refs.iter().find(|c| c.topic == *topic)
                && let Err(e) = ChannelDecoder::new(c)
            {
                {
                    return Err(PipelineError::Schema {
                        file: self.file.clone(),
                        topic: c.topic.clone(),
                        schema: c.schema_name.clone(),
                        encoding: c.message_encoding.clone(),
                        detail: e.to_string(),
                    });
                }
            }
        }
        if sourced || rm.tf_static.is_some() || !self.options.fixed_frames.is_empty() {
            let tf: Vec<String> = [&b.tf, &rm.tf_static]
                .into_iter()
                .flatten()
                .cloned()
                .collect();
            let topics = SourceTopics {
                rate: b.twist.clone().or(b.imu.clone()).unwrap_or_default(),
                tf: tf.join(", "),
            };
            let src = Sources::new(b.clone(), topics, &self.options.fixed_frames);
            let diff = src.differentiated();
            if sourced && !diff.is_empty() {
                self.aligner.report_mut().notes.push(format!(
                    "base {} from differentiating the {} (no topic records it): 13-point finite differences on the stamps, exact on smooth noise-free motion, white position noise amplified 1.28/period",
                    diff.join(" and "),
                    if b.kind == BaseKind::Tf { "TF pose" } else { "pose" }
                ));
            }
            self.sources = Some(src);
        }
        if rm.roles.values().all(|r| r.timestamps == TimeSource::Log) {
            // Every topic reads log time: the file's clock is the log clock.
            self.file_clock = Some(0);
        }
        self.plan = plan;
        let topics = rm
            .roles
            .iter()
            .map(|(k, v)| (*k, v.topic.clone()))
            .collect();
        let names = rm.roles.values().find_map(|r| r.joint_names.clone());
        let mut config = self.options.align.clone();
        if self
            .sources
            .as_ref()
            .is_some_and(|s| sourced && !s.differentiated().is_empty())
        {
            // The differentiated base lags the other streams by the stencil's half-width:
            // widen the reorder window so its samples are not taken as late (in-order
            // data aligns the same whatever the window).
            config.reorder_window_s += super::sources::LAG_S;
        }
        let mut aligner =
            Aligner::new(config, self.options.joint_names.clone()).with_topics(topics);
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

    /// The id of `m`'s channel when a role reads it (its state built on first sight).
    fn channel_for(&mut self, m: &RawMessage) -> Option<u16> {
        let roles = self.roles.as_ref()?;
        let plan = &self.plan;
        let state = self.channels.entry(m.channel.id).or_insert_with(|| {
            let (feed, role) = *plan.get(&m.channel.topic)?;
            let r = roles.roles.get(&role)?;
            let decoder = ChannelDecoder::new(&m.channel).ok()?;
            let want_frame = matches!(role, Role::Wrist | Role::Contact)
                .then(|| r.frame.clone())
                .flatten();
            Some(ChannelState {
                feed,
                topic: m.channel.topic.clone(),
                decoder,
                want_frame,
                want_child: (feed == Feed::Role(Role::Base))
                    .then(|| r.child_frame.clone())
                    .flatten(),
                role,
                timestamps: r.timestamps,
                clock_offset_ns: r.clock_offset_ns,
                skew: SkewTracker::default(),
                spare: None,
            })
        });
        state.as_ref().map(|_| m.channel.id)
    }

    /// Decodes `m` and feeds it, or holds it while the file's clock is not known yet
    /// (docs/design.md section 17, "One clock per file").
    fn feed(&mut self, m: &RawMessage) -> Result<(), PipelineError> {
        let Some(id) = self.channel_for(m) else {
            return Ok(());
        };
        let Some(state) = self.channels.get_mut(&id).and_then(Option::as_mut) else {
            return Ok(());
        };
        let d = match state.decoder.decode_reusing(&m.data, state.spare.take()) {
            Ok(d) => d,
            Err(e) => {
                let (role, what) = (state.role, format!("topic `{}`: {e}", state.topic));
                self.aligner
                    .report_mut()
                    .record(EventKind::Undecodable, role, m.log_time_ns, what);
                return Ok(());
            }
        };
        if self.file_clock.is_none() {
            match clock_stamp(state, &d) {
                Some(stamp) => {
                    self.file_clock = Some(stamp as i128 - m.log_time_ns as i128);
                }
                None if self.waiting.len() < MAX_WAITING => {
                    self.waiting.push_back((id, m.log_time_ns, d));
                    return Ok(());
                }
                None => self.file_clock = Some(0),
            }
            self.flush_waiting()?;
        }
        self.apply(id, m.log_time_ns, d)
    }

    /// Feeds the messages held for the file's clock (the log clock when none was found).
    fn flush_waiting(&mut self) -> Result<(), PipelineError> {
        let clock = *self.file_clock.get_or_insert(0);
        self.aligner.report_mut().file_clock_s = Some(clock as f64 * 1e-9);
        while let Some((id, log, d)) = self.waiting.pop_front() {
            self.apply(id, log, d)?;
        }
        Ok(())
    }

    /// The message's time on the file's clock, ns: its header stamp, or (log time, or no
    /// stamp) its log time moved onto the file's clock; minus the topic's clock offset.
    fn time_of(&self, state: &ChannelState, stamp: Option<u64>, log: u64) -> u64 {
        let header = state.timestamps == TimeSource::Header;
        let raw = match stamp.filter(|_| header) {
            Some(s) => s as i128,
            None => log as i128 + self.file_clock.unwrap_or(0),
        };
        (raw - state.clock_offset_ns as i128).clamp(0, u64::MAX as i128) as u64
    }

    /// Checks a header stamp against its topic's usual offset to log time; false when it
    /// is an outlier (counted as dropped).
    fn stamp_in_line(&mut self, id: u16, stamp: u64, log: u64) -> bool {
        let Some(Some(state)) = self.channels.get_mut(&id) else {
            return true;
        };
        let offset = (stamp as i128 - log as i128).clamp(i64::MIN as i128, i64::MAX as i128) as i64;
        let reference = state.skew.reference().or_else(|| self.skew_all.reference());
        state.skew.observe(offset);
        match reference {
            Some(r) if offset.saturating_sub(r).unsigned_abs() > self.skew_limit_ns => {
                let role = state.role;
                self.aligner
                    .report_mut()
                    .dropped(EventKind::StampOutlier, role, log, || {
                        format!(
                            "header stamp {stamp} ns is {:+.3} s from log time, the topic's usual offset is {:+.3} s",
                            offset as f64 * 1e-9,
                            r as f64 * 1e-9
                        )
                    });
                false
            }
            _ => {
                self.skew_all.observe(offset);
                true
            }
        }
    }

    /// Feeds one decoded message of channel `id` logged at `log` (ns).
    fn apply(&mut self, id: u16, log: u64, d: Message) -> Result<(), PipelineError> {
        let Some(Some(state)) = self.channels.get(&id) else {
            return Ok(());
        };
        let header = state.timestamps == TimeSource::Header;
        let stamp = d.stamp_ns();
        let t = self.time_of(state, stamp, log);
        let feed = state.feed;
        if header && feed != Feed::TfStatic {
            if let Some(s) = stamp {
                if !self.stamp_in_line(id, s, log) {
                    return Ok(());
                }
            } else if let Some(s) = clock_stamp(state, &d) {
                // TF: the transforms' stamps, observed for the topic's clock only.
                let off = (s as i128 - log as i128).clamp(i64::MIN as i128, i64::MAX as i128);
                if let Some(Some(st)) = self.channels.get_mut(&id) {
                    st.skew.observe(off as i64);
                }
            }
        }
        match (feed, d) {
            (Feed::Role(role), Message::Telemetry(d)) => self.apply_role(id, role, t, log, d),
            (feed, Message::Frames { msg, frame_id, .. }) => {
                self.apply_frames(id, feed, t, &frame_id, msg)
            }
            _ => Ok(()),
        }
    }

    /// A telemetry message (Odometry, JointState, wrench): its frames checked or moved,
    /// then to the aligner.
    fn apply_role(
        &mut self,
        id: u16,
        role: Role,
        t: u64,
        log: u64,
        mut d: crate::ros2::Decoded,
    ) -> Result<(), PipelineError> {
        let Some(Some(state)) = self.channels.get(&id) else {
            return Ok(());
        };
        let fail = |source| PipelineError::Source {
            file: self.file.clone(),
            source: Box::new(source),
        };
        if let (Some(want), Some(have)) = (&state.want_child, &d.child_frame_id)
            && want != have
        {
            return Err(fail(SourceError::Topic {
                topic: state.topic.clone(),
                reason: format!(
                    "child_frame_id `{have}` (log time {log} ns), but the mapping's child_frame is `{want}`"
                ),
            }));
        }
        if let (Payload::Wrench(w), Some(src)) = (&d.payload, &self.sources) {
            let have = d.frame_id.as_deref().unwrap_or("");
            // The mapping's frame is binding once there are transforms; without it, a
            // frame with a static parent moves to the top of its chain.
            let want = match &state.want_frame {
                Some(f) => Some(f.as_str()),
                None if have.is_empty() => None,
                None => src.tree().static_top_ref(have),
            };
            if let Some(want) = want.filter(|w| !have.is_empty() && *w != have) {
                let moved = src.wrench_into(&state.topic, w, have, want).map_err(fail)?;
                d.payload = Payload::Wrench(moved);
            }
        }
        self.aligner.push(role, t, &d.payload);
        if let Some(Some(state)) = self.channels.get_mut(&id) {
            state.spare = Some(Message::Telemetry(d));
        }
        Ok(())
    }

    /// A frame message (pose, twist, TF, Imu) to the base-state source; its transforms
    /// put on the file's clock first.
    fn apply_frames(
        &mut self,
        id: u16,
        feed: Feed,
        t: u64,
        frame_id: &str,
        msg: FrameMessage,
    ) -> Result<(), PipelineError> {
        let Some(Some(state)) = self.channels.get(&id) else {
            return Ok(());
        };
        let Some(src) = self.sources.as_mut() else {
            return Ok(());
        };
        let file = &self.file;
        let fail = |source| PipelineError::Source {
            file: file.clone(),
            source: Box::new(source),
        };
        let topic = &state.topic;
        let header = state.timestamps == TimeSource::Header;
        match (feed, msg) {
            (Feed::TfStatic, FrameMessage::Transforms(ts)) => src.push_static(&ts),
            (Feed::Tf, FrameMessage::Transforms(mut ts)) => {
                for x in &mut ts {
                    x.stamp_ns = x.stamp_ns.filter(|_| header).map(|s| {
                        (s as i128 - state.clock_offset_ns as i128).clamp(0, u64::MAX as i128)
                            as u64
                    });
                }
                src.push_tf(&ts, t).map_err(fail)?
            }
            (Feed::Pose, FrameMessage::Pose(p)) => {
                src.push_pose(topic, t, frame_id, &p).map_err(fail)?
            }
            (Feed::Twist, FrameMessage::Twist(tw)) => {
                src.push_twist(topic, t, frame_id, &tw).map_err(fail)?
            }
            (Feed::Imu, FrameMessage::Imu(i)) => {
                src.push_imu(topic, t, frame_id, &i).map_err(fail)?
            }
            _ => {}
        }
        self.drain_sources();
        Ok(())
    }

    /// Moves the base states the source has made, and its drops, to the aligner.
    fn drain_sources(&mut self) {
        let Some(src) = self.sources.as_mut() else {
            return;
        };
        let rep = self.aligner.report_mut();
        for (kind, t) in src.take_drops() {
            rep.dropped(kind, Role::Base, t, || {
                format!("base pose at {t} ns: {}", kind.describe())
            });
        }
        while let Some((tb, b)) = src.pop() {
            self.aligner.push(Role::Base, tb, &Payload::Base(b));
        }
    }

    /// Records each read topic's header clock in the report.
    fn note_clocks(&mut self) {
        let clocks = self
            .channels
            .values()
            .flatten()
            .filter(|s| s.feed != Feed::TfStatic)
            .map(|s| TopicClock {
                role: s.role.name(),
                topic: s.topic.clone(),
                header_minus_log_s: s
                    .skew
                    .reference()
                    .filter(|_| s.timestamps == TimeSource::Header)
                    .map(|r| r as f64 * 1e-9),
                clock_offset_s: s.clock_offset_ns as f64 * 1e-9,
            })
            .collect();
        self.aligner.report_mut().clocks = clocks;
    }

    /// Ends the base-state source: emits its last samples (a TF chain that never
    /// connected fails here).
    fn finish_sources(&mut self) -> Result<(), PipelineError> {
        if let Some(src) = self.sources.as_mut() {
            src.finish().map_err(|source| PipelineError::Source {
                file: self.file.clone(),
                source: Box::new(source),
            })?;
            if let Some((f, Some(why))) = src.base_frame() {
                let note = format!("base frame `{f}` {why} (no base_frame in the mapping)");
                self.aligner.report_mut().notes.push(note);
            }
            self.drain_sources();
        }
        Ok(())
    }

    fn pull(&mut self) -> Result<bool, PipelineError> {
        let next = self.messages.next();
        if self.roles.is_some() {
            self.mark_holes();
        }
        match next {
            Some(Ok(m)) => {
                if self.roles.is_some() {
                    self.feed(&m)?;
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
            self.feed(&m)?;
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
                    if let Err(e) = self.resolve_held().and_then(|_| self.flush_waiting()) {
                        self.done = true;
                        return Some(Err(e));
                    }
                    self.note_clocks();
                    if let Err(e) = self.finish_sources() {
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
