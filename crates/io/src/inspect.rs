//! `grapple inspect`: what a recording holds, per channel, and which role each topic
//! would play. One streaming pass over the messages; serializable (JSON) and printable.

use crate::decode::{ChannelDecoder, FrameMessage, Message, MsgKind};
use crate::mapping::{BaseSpec, Mapping, guess_roles, resolve, resolve_base};
use crate::mcap_read::{
    AttachmentInfo, ChannelInfo, McapReader, MetadataInfo, ReadError, ReadMode, ReadOptions,
};
use crate::tf::TfTree;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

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

/// Reads `path` once and reports on it. Fails only if the file cannot be opened or is not
/// MCAP; damage met while reading is reported in `stopped`.
pub fn inspect(path: impl AsRef<Path>, opts: &InspectOptions) -> Result<InspectReport, ReadError> {
    let reader = McapReader::open(path.as_ref(), opts.read)?;
    let gap_periods = if opts.gap_periods > 0.0 {
        opts.gap_periods
    } else {
        5.0
    };
    let mut accs: BTreeMap<u16, Acc> = BTreeMap::new();
    let mut out = InspectReport {
        file: path.as_ref().display().to_string(),
        size_bytes: reader.file_len(),
        mode: match reader.mode() {
            ReadMode::Indexed => "indexed".into(),
            ReadMode::Linear => "linear".into(),
        },
        ..Default::default()
    };
    let mut messages = reader.messages()?;
    for m in messages.by_ref() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                out.stopped = Some(e.to_string());
                break;
            }
        };
        let a = accs.entry(m.channel.id).or_insert_with(|| Acc {
            report: ChannelReport {
                topic: m.channel.topic.clone(),
                schema: m.channel.schema_name.clone(),
                schema_encoding: m.channel.schema_encoding.clone(),
                message_encoding: m.channel.message_encoding.clone(),
                first_ns: m.log_time_ns,
                ..Default::default()
            },
            ..Default::default()
        });
        let r = &mut a.report;
        r.count += 1;
        r.first_ns = r.first_ns.min(m.log_time_ns);
        r.last_ns = r.last_ns.max(m.log_time_ns);
        if let Some(p) = a.prev {
            let dt = m.log_time_ns.abs_diff(p);
            r.max_spacing_s = r.max_spacing_s.max(dt as f64 * 1e-9);
            match a.period {
                None => {
                    a.spacings.push(dt);
                    if a.spacings.len() >= 64 {
                        a.spacings.sort_unstable();
                        a.period = Some(a.spacings[32]);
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
        a.prev = Some(m.log_time_ns);
        if a.decoder.is_none() {
            match ChannelDecoder::new(&m.channel) {
                Ok(d) => a.decoder = Some(d),
                Err(e) => {
                    r.decode_errors += 1;
                    r.first_decode_error.get_or_insert_with(|| e.to_string());
                    continue;
                }
            }
        }
        let Some(decoder) = a.decoder.as_ref() else {
            continue;
        };
        match decoder.decode(&m.data) {
            Ok(d) => {
                note_frames(r, &d, decoder.kind(), &mut out);
                if let Some(s) = stamp_of(&d) {
                    let off = (m.log_time_ns as i128 - s as i128) as f64 * 1e-9;
                    let so = r.stamp_offset.get_or_insert(StampOffset {
                        mean_s: 0.0,
                        min_s: off,
                        max_s: off,
                    });
                    so.min_s = so.min_s.min(off);
                    so.max_s = so.max_s.max(off);
                    a.off_sum += off;
                    a.off_n += 1;
                }
            }
            Err(e) => {
                r.decode_errors += 1;
                r.first_decode_error.get_or_insert_with(|| e.to_string());
            }
        }
    }
    out.stopped_at = messages.stopped_at();
    out.warnings = messages.warnings().to_vec();
    let mut channels: Vec<_> = messages.channels();
    if channels.is_empty() {
        channels = reader.summary_channels();
    }
    let refs: Vec<&ChannelInfo> = channels.iter().map(|c| c.as_ref()).collect();
    let roles = guess_roles(&refs, opts.mapping.as_ref(), opts.truth);
    out.role_error = resolve(&refs, opts.mapping.as_ref(), opts.truth)
        .err()
        .map(|e| e.to_string());
    out.base_source = resolve_base(&refs, opts.mapping.as_ref(), opts.truth).ok();
    for (_, mut a) in accs {
        if a.period.is_none() && !a.spacings.is_empty() {
            a.spacings.sort_unstable();
            a.period = Some(a.spacings[a.spacings.len() / 2]);
        }
        let r = &mut a.report;
        r.median_period_s = a.period.map(|p| p as f64 * 1e-9);
        r.span_s = (r.last_ns - r.first_ns) as f64 * 1e-9;
        r.rate_hz = if r.span_s > 0.0 {
            (r.count - 1) as f64 / r.span_s
        } else {
            0.0
        };
        if let Some(so) = &mut r.stamp_offset {
            so.mean_s = a.off_sum / a.off_n.max(1) as f64;
        }
        r.role = roles.get(&r.topic).map(|x| x.name().to_owned());
        out.channels.push(a.report);
    }
    out.channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    out.base_frame = body_frame(&out);
    if let (Some(b), Some(f)) = (&mut out.base_source, &out.base_frame) {
        b.base_frame = Some(f.frame.clone());
    }
    out.frame_checks = frame_checks(&out);
    out.warnings.extend(clock_warnings(&out));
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
