//! `grapple inspect`: what a recording holds, per channel, and which role each topic
//! would play. One streaming pass over the messages; serializable (JSON) and printable.

use crate::decode::{ChannelDecoder, FrameMessage, Message, MsgKind};
use crate::mapping::{BaseSpec, Mapping, guess_roles, resolve, resolve_base};
use crate::mcap_read::{
    AttachmentInfo, ChannelInfo, McapReader, MetadataInfo, RawMessage, ReadError, ReadMode,
    ReadOptions,
};
use crate::tf::TfTree;
use grapple_physics::telemetry::Role;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// Options of [`inspect`].
#[derive(Debug, Clone, Default)]
pub struct InspectOptions {
    /// Reader options.
    pub read: ReadOptions,
    /// Topic mapping to apply when naming roles.
    pub mapping: Option<Mapping>,
    /// Report roles for the `/truth/` topics.
    pub truth: bool,
    /// A spacing longer than this many median periods counts as a gap (default 5 if 0).
    pub gap_periods: f64,
}

/// Header stamp versus log time on one channel: `log - stamp`, s.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StampOffset {
    /// Mean, s.
    pub mean_s: f64,
    /// Minimum, s.
    pub min_s: f64,
    /// Maximum, s.
    pub max_s: f64,
}

/// One channel's statistics.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ChannelReport {
    /// Topic.
    pub topic: String,
    /// Schema name (message type).
    pub schema: String,
    /// Schema encoding.
    pub schema_encoding: String,
    /// Message encoding.
    pub message_encoding: String,
    /// Messages read.
    pub count: u64,
    /// First log time, ns.
    pub first_ns: u64,
    /// Last log time, ns.
    pub last_ns: u64,
    /// Last minus first log time, s.
    pub span_s: f64,
    /// Mean rate, Hz ((count - 1) / span).
    pub rate_hz: f64,
    /// Median log-time spacing of the first 64 messages, s.
    pub median_period_s: Option<f64>,
    /// Spacings longer than the gap limit.
    pub gaps: u64,
    /// Longest spacing, s.
    pub max_spacing_s: f64,
    /// Log time of the first few gaps (start), ns.
    pub first_gaps_ns: Vec<u64>,
    /// Header stamp vs log time (`None`: no header or nothing decodable).
    pub stamp_offset: Option<StampOffset>,
    /// Messages that failed to decode.
    pub decode_errors: u64,
    /// The first decode error.
    pub first_decode_error: Option<String>,
    /// The role this topic would play (`base`, `joints`, `wrist`, `contact`).
    pub role: Option<String>,
    /// Frames the messages name: `header.frame_id` (and `-> child_frame_id` for Odometry
    /// and TF), each distinct value once, at most 16.
    pub frames: Vec<String>,
    /// Joint names of the first joint-state message, in recorded order.
    pub joint_names: Option<Vec<String>>,
}

/// Everything [`inspect`] found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct InspectReport {
    /// File.
    pub file: String,
    /// Size, bytes.
    pub size_bytes: u64,
    /// `indexed` or `linear`.
    pub mode: String,
    /// Channels, by topic.
    pub channels: Vec<ChannelReport>,
    /// Attachments.
    pub attachments: Vec<AttachmentInfo>,
    /// Metadata records.
    pub metadata: Vec<MetadataInfo>,
    /// Why the four roles cannot all be resolved (`None`: they can).
    pub role_error: Option<String>,
    /// Set when reading stopped early (truncation or a fatal error), with the reason.
    pub stopped: Option<String>,
    /// Byte offset where reading of a truncated file stopped.
    pub stopped_at: Option<u64>,
    /// Reader warnings (skipped chunks, unknown channels).
    pub warnings: Vec<String>,
    /// The base-state source the run would use (`None`: cannot be resolved).
    pub base_source: Option<BaseSpec>,
    /// Frame conventions checked: what each base-source topic's frames say (REP 105).
    pub frame_checks: Vec<String>,
    /// The base (body) frame the run takes, and why (`None`: nothing in the file names it,
    /// e.g. a pose alone). See docs/design.md section 18.
    pub base_frame: Option<BodyFrame>,
    /// Static transforms seen (`parent -> child`).
    #[serde(skip)]
    pub static_tree: TfTree,
    /// Every transform seen (`/tf` dynamic, `/tf_static` static), for the body frame.
    #[serde(skip)]
    pub tf_tree: TfTree,
}

/// The base (body) frame and where it comes from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BodyFrame {
    /// Frame id.
    pub frame: String,
    /// Why this frame (the mapping, the Odometry child, the twist's frame, the TF tree).
    pub reason: String,
}

/// What one channel has shown so far: its report, decoder and timing statistics.
#[derive(Default)]
struct Acc {
    report: ChannelReport,
    decoder: Option<ChannelDecoder>,
    prev: Option<u64>,
    spacings: Vec<u64>,
    period: Option<u64>,
    off_sum: f64,
    off_n: u64,
}

/// Spacings (log time) collected before a channel's period is taken as their median.
const PERIOD_SAMPLES: usize = 64;

impl Acc {
    /// A channel first seen at `first_ns` (log time, ns).
    fn new(channel: &ChannelInfo, first_ns: u64) -> Self {
        Acc {
            report: ChannelReport {
                topic: channel.topic.clone(),
                schema: channel.schema_name.clone(),
                schema_encoding: channel.schema_encoding.clone(),
                message_encoding: channel.message_encoding.clone(),
                first_ns,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    /// Counts a message logged at `log_ns` (ns): span, spacing, period and gaps (a
    /// spacing over `gap_periods` periods).
    fn note_time(&mut self, log_ns: u64, gap_periods: f64) {
        let r = &mut self.report;
        r.count += 1;
        r.first_ns = r.first_ns.min(log_ns);
        r.last_ns = r.last_ns.max(log_ns);
        if let Some(p) = self.prev {
            let dt = log_ns.abs_diff(p);
            r.max_spacing_s = r.max_spacing_s.max(dt as f64 * 1e-9);
            match self.period {
                None => {
                    self.spacings.push(dt);
                    if self.spacings.len() >= PERIOD_SAMPLES {
                        self.spacings.sort_unstable();
                        self.period = Some(self.spacings[PERIOD_SAMPLES / 2]);
                    }
                }
                Some(per) if dt as f64 > gap_periods * per as f64 => {
                    r.gaps += 1;
                    if r.first_gaps_ns.len() < 5 {
                        r.first_gaps_ns.push(p);
                    }
                }
                Some(_) => {}
            }
        }
        self.prev = Some(log_ns);
    }

    /// Decodes `m` (its channel's decoder made on first use): its frames go to the report
    /// and `out`, its header stamp to the stamp-to-log offset; a failure is counted.
    fn decode(&mut self, m: &RawMessage, out: &mut InspectReport) {
        if self.decoder.is_none() {
            match ChannelDecoder::new(&m.channel) {
                Ok(d) => self.decoder = Some(d),
                Err(e) => return self.decode_failed(e),
            }
        }
        let Some(decoder) = self.decoder.as_ref() else {
            return;
        };
        match decoder.decode(&m.data) {
            Ok(d) => {
                note_frames(&mut self.report, &d, decoder.kind(), out);
                if let Some(stamp) = stamp_of(&d) {
                    self.note_stamp_offset((m.log_time_ns as i128 - stamp as i128) as f64 * 1e-9);
                }
            }
            Err(e) => self.decode_failed(e),
        }
    }

    /// Counts a decode failure, keeping the first one's text.
    fn decode_failed(&mut self, error: impl std::fmt::Display) {
        self.report.decode_errors += 1;
        self.report
            .first_decode_error
            .get_or_insert_with(|| error.to_string());
    }

    /// Adds one log-minus-header-stamp offset (s).
    fn note_stamp_offset(&mut self, off: f64) {
        let so = self.report.stamp_offset.get_or_insert(StampOffset {
            mean_s: 0.0,
            min_s: off,
            max_s: off,
        });
        so.min_s = so.min_s.min(off);
        so.max_s = so.max_s.max(off);
        self.off_sum += off;
        self.off_n += 1;
    }

    /// The finished report: period, span, rate, mean stamp offset and the role `roles`
    /// gives the topic.
    fn finish(mut self, roles: &BTreeMap<String, Role>) -> ChannelReport {
        if self.period.is_none() && !self.spacings.is_empty() {
            self.spacings.sort_unstable();
            self.period = Some(self.spacings[self.spacings.len() / 2]);
        }
        let r = &mut self.report;
        r.median_period_s = self.period.map(|p| p as f64 * 1e-9);
        r.span_s = (r.last_ns - r.first_ns) as f64 * 1e-9;
        r.rate_hz = if r.span_s > 0.0 {
            (r.count - 1) as f64 / r.span_s
        } else {
            0.0
        };
        if let Some(so) = &mut r.stamp_offset {
            so.mean_s = self.off_sum / self.off_n.max(1) as f64;
        }
        r.role = roles.get(&r.topic).map(|x| x.name().to_owned());
        self.report
    }
}

/// Reads `path` once and reports on it. Fails only if the file cannot be opened or is not
/// MCAP; damage met while reading is reported in `stopped`.
pub fn inspect(path: impl AsRef<Path>, opts: &InspectOptions) -> Result<InspectReport, ReadError> {
    let reader = McapReader::open(path.as_ref(), opts.read)?;
    let gap_periods = if opts.gap_periods > 0.0 {
        opts.gap_periods
    } else {
        5.0
    };
    let mut out = InspectReport {
        file: path.as_ref().display().to_string(),
        size_bytes: reader.file_len(),
        mode: match reader.mode() {
            ReadMode::Indexed => "indexed".into(),
            ReadMode::Linear => "linear".into(),
        },
        ..Default::default()
    };
    let mut accs: BTreeMap<u16, Acc> = BTreeMap::new();
    let mut messages = reader.messages()?;
    for m in messages.by_ref() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                out.stopped = Some(e.to_string());
                break;
            }
        };
        let acc = accs
            .entry(m.channel.id)
            .or_insert_with(|| Acc::new(&m.channel, m.log_time_ns));
        acc.note_time(m.log_time_ns, gap_periods);
        acc.decode(&m, &mut out);
    }
    out.stopped_at = messages.stopped_at();
    out.warnings = messages.warnings().to_vec();
    let mut channels: Vec<_> = messages.channels();
    if channels.is_empty() {
        channels = reader.summary_channels();
    }
    let roles = resolve_roles(&mut out, &channels, opts);
    out.channels = accs.into_values().map(|a| a.finish(&roles)).collect();
    out.channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    check_frames(&mut out);
    out.attachments = reader.summary_attachments();
    out.metadata = reader.summary_metadata();
    if out.attachments.is_empty() {
        out.attachments = messages.attachments().to_vec();
    }
    if out.metadata.is_empty() {
        out.metadata = messages.metadata().to_vec();
    }
    Ok(out)
}

/// The role of each topic in `channels` (by `opts`' mapping and truth choice), with the
/// role error and the base source noted in `out`.
fn resolve_roles(
    out: &mut InspectReport,
    channels: &[Arc<ChannelInfo>],
    opts: &InspectOptions,
) -> BTreeMap<String, Role> {
    let refs: Vec<&ChannelInfo> = channels.iter().map(|c| c.as_ref()).collect();
    out.role_error = resolve(&refs, opts.mapping.as_ref(), opts.truth)
        .err()
        .map(|e| e.to_string());
    out.base_source = resolve_base(&refs, opts.mapping.as_ref(), opts.truth).ok();
    guess_roles(&refs, opts.mapping.as_ref(), opts.truth)
}

/// The body frame, the frame-convention checks and the clock warnings of the finished
/// channel reports in `out` (docs/design.md section 18).
fn check_frames(out: &mut InspectReport) {
    out.base_frame = body_frame(out);
    if let (Some(b), Some(f)) = (&mut out.base_source, &out.base_frame) {
        b.base_frame = Some(f.frame.clone());
    }
    out.frame_checks = frame_checks(out);
    let clock = clock_warnings(out);
    out.warnings.extend(clock);
}

impl InspectReport {
    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// Human-readable text.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "{} ({} bytes, {} read)\n",
            self.file, self.size_bytes, self.mode
        );
        for c in &self.channels {
            s += &format!(
                "  {} [{}] {} ({}/{}): {} msgs, {:.3} s, {:.1} Hz, gaps {} (max spacing {:.4} s)",
                c.topic,
                c.role.as_deref().unwrap_or("-"),
                c.schema,
                c.message_encoding,
                c.schema_encoding,
                c.count,
                c.span_s,
                c.rate_hz,
                c.gaps,
                c.max_spacing_s
            );
            if let Some(o) = &c.stamp_offset {
                s += &format!(
                    ", log-stamp {:+.6} s [{:+.6}, {:+.6}]",
                    o.mean_s, o.min_s, o.max_s
                );
            }
            if !c.frames.is_empty() {
                s += &format!(", frames {}", c.frames.join(" "));
            }
            if c.decode_errors > 0 {
                s += &format!(
                    ", {} undecodable: {}",
                    c.decode_errors,
                    c.first_decode_error.as_deref().unwrap_or("")
                );
            }
            s += "\n";
        }
        for a in &self.attachments {
            s += &format!(
                "  attachment {} ({}, {} bytes)\n",
                a.name, a.media_type, a.size
            );
        }
        for m in &self.metadata {
            s += &format!("  metadata {}: {} entries\n", m.name, m.entries.len());
            for (k, v) in &m.entries {
                // Long or multi-line values (the scenario JSON, the true model) are in
                // `--json`; the text view keeps one line per entry.
                let lines = v.lines().count();
                if lines > 1 || v.len() > 100 {
                    s += &format!("    {k} = ({} bytes, {lines} lines; see --json)\n", v.len());
                } else {
                    s += &format!("    {k} = {v}\n");
                }
            }
        }
        if let Some(b) = &self.base_source {
            s += &format!(
                "  base source: {}\n",
                serde_json::to_string(b).unwrap_or_default()
            );
        }
        match &self.base_frame {
            Some(f) => s += &format!("  base frame: `{}` ({})\n", f.frame, f.reason),
            None if self.base_source.is_some() => {
                s += "  base frame: none named in the file (not needed: nothing is given in it)\n"
            }
            None => {}
        }
        for c in &self.frame_checks {
            s += &format!("  frames: {c}\n");
        }
        if let Some(e) = &self.role_error {
            s += &format!("  roles: {e}\n");
        }
        for w in &self.warnings {
            s += &format!("  warning: {w}\n");
        }
        if let Some(e) = &self.stopped {
            s += &format!("  stopped: {e}\n");
        }
        s
    }
}

/// The header stamp of a message: its header's, or for TF its first transform's.
fn stamp_of(d: &Message) -> Option<u64> {
    match d {
        Message::Frames {
            msg: FrameMessage::Transforms(ts),
            stamp_ns: None,
            ..
        } => ts.iter().find_map(|t| t.stamp_ns),
        _ => d.stamp_ns(),
    }
}

/// The channel of `topic`, if read.
fn channel<'a>(r: &'a InspectReport, topic: Option<&String>) -> Option<&'a ChannelReport> {
    topic.and_then(|t| r.channels.iter().find(|c| c.topic == *t))
}

/// The base (body) frame the run takes (docs/design.md section 18): the mapping's, the
/// Odometry's child frame, the twist's frame when it is not the pose's, the TF tree's
/// ([`crate::tf::body_frame`]); `None` when nothing in the file names it.
fn body_frame(r: &InspectReport) -> Option<BodyFrame> {
    use crate::mapping::BaseKind;
    let b = r.base_source.as_ref()?;
    let found = |frame: &str, reason: String| {
        Some(BodyFrame {
            frame: frame.to_owned(),
            reason,
        })
    };
    if let Some(f) = &b.base_frame {
        return found(f, "base_frame in the mapping".into());
    }
    match b.kind {
        BaseKind::Odometry => {
            let c = r
                .channels
                .iter()
                .find(|c| c.role.as_deref() == Some("base"))?;
            let (_, child) = c.frames.iter().find_map(|f| f.split_once("->"))?;
            found(
                child,
                format!("the child_frame_id of the Odometry on {}", c.topic),
            )
        }
        BaseKind::PoseTwist => {
            let world = channel(r, b.pose.as_ref()).and_then(|c| c.frames.first());
            let c = channel(r, b.twist.as_ref())?;
            let f = c.frames.iter().find(|f| Some(*f) != world)?;
            found(
                f,
                format!(
                    "the frame_id of the twist on {}, not the pose's frame",
                    c.topic
                ),
            )
        }
        BaseKind::Tf => {
            let imu = channel(r, b.imu.as_ref()).and_then(|c| c.frames.first());
            let (f, why) = crate::tf::body_frame(&r.tf_tree, imu.map(String::as_str)).ok()?;
            found(&f, format!("from the TF tree: {why}"))
        }
    }
}

/// One warning per role topic whose header clock is more than 1 s from the base's (the
/// base-source topics included): one clock per file (docs/design.md section 17).
fn clock_warnings(r: &InspectReport) -> Vec<String> {
    let b = r.base_source.clone().unwrap_or_default();
    let sourced = [&b.pose, &b.twist, &b.tf, &b.imu];
    let timed: Vec<(&ChannelReport, f64)> = r
        .channels
        .iter()
        .filter(|c| c.role.is_some() || sourced.iter().any(|t| t.as_ref() == Some(&c.topic)))
        .filter_map(|c| Some((c, c.stamp_offset.as_ref()?.mean_s)))
        .collect();
    let reference = timed
        .iter()
        .find(|(c, _)| c.role.as_deref() == Some("base"))
        .or_else(|| timed.first());
    let Some((base, off)) = reference else {
        return Vec::new();
    };
    timed
        .iter()
        .filter(|(_, o)| (o - off).abs() > 1.0)
        .map(|(c, o)| {
            format!(
                "{}: header stamps on another clock than {}'s: log - stamp {:+.6} s against {:+.6} s ({:+.6} s apart); grapple uses one clock per file: set clock_offset_s = {:.6} for it in the mapping",
                c.topic,
                base.topic,
                o,
                off,
                o - off,
                off - o
            )
        })
        .collect()
}

/// Records the frames a decoded message names (and static transforms into `tree`).
fn note_frames(r: &mut ChannelReport, d: &Message, kind: MsgKind, out: &mut InspectReport) {
    let mut add = |f: String| {
        if !f.is_empty() && r.frames.len() < 16 && !r.frames.contains(&f) {
            r.frames.push(f);
        }
    };
    match d {
        Message::Telemetry(t) => {
            if let grapple_physics::telemetry::Payload::Joints(j) = &t.payload
                && r.joint_names.is_none()
            {
                r.joint_names = Some(j.names.clone());
            }
            match (&t.frame_id, &t.child_frame_id) {
                (Some(f), Some(c)) => add(format!("{f}->{c}")),
                (Some(f), None) => add(f.clone()),
                _ => {}
            }
        }
        Message::Frames { msg, frame_id, .. } => match msg {
            FrameMessage::Transforms(ts) => {
                for t in ts {
                    add(format!("{}->{}", t.parent, t.child));
                    if r.topic.contains("static") && kind == MsgKind::Tf {
                        out.static_tree.add_static(t);
                        out.tf_tree.add_static(t);
                    } else if !out.tf_tree.is_dynamic_edge(&t.child) {
                        out.tf_tree.add_dynamic(t, 0);
                    }
                }
            }
            _ => add(frame_id.clone()),
        },
    }
}

/// What the base source's frames say: the Odometry's `frame -> child` against REP 105
/// (twist in the child frame), a twist's frame against the base frame, the TF chain.
fn frame_checks(r: &InspectReport) -> Vec<String> {
    let Some(b) = &r.base_source else {
        return Vec::new();
    };
    let ch = |t: &Option<String>| {
        t.as_ref()
            .and_then(|t| r.channels.iter().find(|c| c.topic == *t))
    };
    let mut out = Vec::new();
    match b.kind {
        crate::mapping::BaseKind::Odometry => {
            if let Some(c) = r
                .channels
                .iter()
                .find(|c| c.role.as_deref() == Some("base"))
            {
                out.push(format!(
                    "{}: pose and twist frames {} (REP 105: pose in the parent frame, twist in the child frame)",
                    c.topic,
                    c.frames.join(" ")
                ));
            }
        }
        crate::mapping::BaseKind::PoseTwist => {
            if let Some(c) = ch(&b.pose) {
                out.push(format!(
                    "{}: pose in {} (the world frame)",
                    c.topic,
                    c.frames.join(" ")
                ));
            }
            match ch(&b.twist) {
                Some(c) => {
                    let base = b.base_frame.as_deref().unwrap_or("?");
                    let ok = c.frames.iter().all(|f| *f == base);
                    out.push(format!(
                        "{}: twist in {} ({})",
                        c.topic,
                        c.frames.join(" "),
                        if ok {
                            format!("the base frame `{base}`, REP 105")
                        } else {
                            format!("not the base frame `{base}`: rotated if it is the world frame, else refused")
                        }
                    ));
                }
                None => out.push("no twist topic: velocities differentiated from the pose".into()),
            }
        }
        crate::mapping::BaseKind::Tf => {
            if let Some(c) = ch(&b.tf) {
                out.push(format!("{}: dynamic {}", c.topic, c.frames.join(" ")));
            }
            match ch(&b.imu) {
                Some(c) => out.push(format!("{}: body rate in {}", c.topic, c.frames.join(" "))),
                None => out.push("no Imu: body rate differentiated from the TF attitude".into()),
            }
            out.push("linear velocity differentiated from the TF position".into());
        }
    }
    out
}
