//! What the aligner decided, counted per role, with the first few instances.
//! See docs/design.md section 17.

use grapple_physics::telemetry::Role;
use serde::Serialize;
use std::collections::BTreeMap;

/// A kind of decision the aligner takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A sample arrived earlier than one already seen and was re-sorted.
    Reordered,
    /// A sample arrived too late for the reorder window and was dropped.
    Late,
    /// A second sample at the same time was dropped.
    Duplicate,
    /// A sample with NaN or Inf was dropped.
    NonFinite,
    /// A joint state whose names do not cover the model's joints was dropped.
    JointNames,
    /// Two consecutive samples further apart than the gap limit: not bridged.
    Gap,
    /// A timeline point a role could not cover without extrapolating: skipped.
    Skipped,
    /// A raw wrench sample beyond the raw buffer cap was dropped.
    RawOverflow,
    /// A message of a sensor role that could not be decoded (pipeline only).
    Undecodable,
    /// A header stamp far from its topic's usual offset to log time was dropped
    /// (pipeline only).
    StampOutlier,
    /// A pose with no twist or Imu sample around its time (base source).
    NoRate,
    /// A TF stamp before the chain's first data (base source).
    BeforeTf,
    /// A pose alone between gaps: too few neighbours to differentiate (base source).
    Isolated,
}

impl EventKind {
    /// True for the decisions that drop a sample (as opposed to re-sorting it, marking a
    /// gap or skipping a timeline point).
    pub fn drops(self) -> bool {
        !matches!(self, Self::Reordered | Self::Gap | Self::Skipped)
    }

    /// What the decision means, for one line of output.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Reordered => "re-sorted (arrived out of order)",
            Self::Late => "too late for the reorder window",
            Self::Duplicate => "duplicate time stamp",
            Self::NonFinite => "NaN or infinite value",
            Self::JointNames => "joint names missing or repeated",
            Self::Gap => "gap not bridged",
            Self::Skipped => "timeline point not covered",
            Self::RawOverflow => "raw wrench buffer full",
            Self::Undecodable => "message could not be decoded",
            Self::StampOutlier => "header stamp far from its topic's offset to log time",
            Self::NoRate => "no twist or Imu sample around the pose's time",
            Self::BeforeTf => "before the TF chain's first data",
            Self::Isolated => "a pose alone between gaps, nothing to differentiate",
        }
    }
}

/// The samples of one role dropped for one reason: how many, and the first instance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DroppedGroup {
    /// Role name.
    pub role: &'static str,
    /// Topic, when known.
    pub topic: Option<String>,
    /// Why.
    pub kind: EventKind,
    /// Samples dropped.
    pub count: u64,
    /// Time of the first instance kept, ns since the Unix epoch.
    pub first_time_ns: Option<u64>,
    /// Its details.
    pub first_detail: Option<String>,
}

/// One instance of a decision.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    /// What was decided.
    pub kind: EventKind,
    /// Role name.
    pub role: &'static str,
    /// Topic, when known.
    pub topic: Option<String>,
    /// Time concerned, ns since the Unix epoch (offset-corrected).
    pub time_ns: u64,
    /// Details (gap length, missing joint, error text).
    pub detail: String,
}

/// Counts for one role.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RoleCounts {
    /// Samples pushed.
    pub received: u64,
    /// Samples kept after every check.
    pub accepted: u64,
    /// Estimated nominal period, s.
    pub period_s: Option<f64>,
    /// Decisions by kind.
    pub decisions: BTreeMap<EventKind, u64>,
    /// Time of the first accepted sample, ns on the file's clock (offset-corrected).
    pub first_ns: Option<u64>,
    /// Time of the last accepted sample, ns on the file's clock.
    pub last_ns: Option<u64>,
    /// Longest stretch of accepted samples without a gap, s.
    pub longest_run_s: f64,
    #[serde(skip)]
    run_start: Option<u64>,
}

impl RoleCounts {
    /// Counts an accepted sample at `t` (ns); `gap`: a gap precedes it (a new stretch).
    pub(crate) fn accept(&mut self, t: u64, gap: bool) {
        self.accepted += 1;
        self.first_ns.get_or_insert(t);
        self.last_ns = Some(t);
        if gap || self.run_start.is_none() {
            self.run_start = Some(t);
        }
        let start = self.run_start.unwrap_or(t);
        self.longest_run_s = self
            .longest_run_s
            .max(t.saturating_sub(start) as f64 * 1e-9);
    }
}

/// One topic's header clock: its header stamps against the MCAP log times
/// (docs/design.md section 17, "One clock per file").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicClock {
    /// Role name.
    pub role: &'static str,
    /// Topic.
    pub topic: String,
    /// Median `header stamp - log time` of the topic's recent messages, s (`None`: no
    /// header stamps, or the topic's times are its log times).
    pub header_minus_log_s: Option<f64>,
    /// The topic's `clock_offset_s` from the mapping, s.
    pub clock_offset_s: f64,
}

/// Everything the aligner decided.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct AlignReport {
    /// Per-role counts, by role name.
    pub roles: BTreeMap<&'static str, RoleCounts>,
    /// Aligned samples emitted.
    pub emitted: u64,
    /// Segments emitted.
    pub segments: u64,
    /// The first few instances of each kind.
    pub events: Vec<Event>,
    /// Reader or pipeline notes (truncation, skipped chunks).
    pub notes: Vec<String>,
    /// The file's clock: `header stamp - log time`, s, applied to messages without a
    /// stamp (`None`: no header stamp seen, times are log times).
    pub file_clock_s: Option<f64>,
    /// Each read topic's header clock (pipeline only).
    pub clocks: Vec<TopicClock>,
    #[serde(skip)]
    pub(crate) max_events: usize,
    #[serde(skip)]
    pub(crate) topics: BTreeMap<Role, String>,
}

impl AlignReport {
    /// Counts one decision, keeping the instance if fewer than `max_events` of its kind.
    pub fn record(&mut self, kind: EventKind, role: Role, time_ns: u64, detail: impl Into<String>) {
        self.record_with(kind, role, time_ns, || detail.into());
    }

    /// As [`AlignReport::record`], building the detail text only if the instance is kept.
    pub fn record_with(
        &mut self,
        kind: EventKind,
        role: Role,
        time_ns: u64,
        detail: impl FnOnce() -> String,
    ) {
        *self
            .roles
            .entry(role.name())
            .or_default()
            .decisions
            .entry(kind)
            .or_default() += 1;
        let same = self.events.iter().filter(|e| e.kind == kind).count();
        if same < self.max_events {
            self.events.push(Event {
                kind,
                role: role.name(),
                topic: self.topics.get(&role).cloned(),
                time_ns,
                detail: detail(),
            });
        }
    }

    /// Counts a sample of `role` that was received and dropped before reaching the role's
    /// buffers (the file pipeline's checks), and records why.
    pub(crate) fn dropped(
        &mut self,
        kind: EventKind,
        role: Role,
        time_ns: u64,
        detail: impl FnOnce() -> String,
    ) {
        self.role_mut(role).received += 1;
        self.record_with(kind, role, time_ns, detail);
    }

    /// How many decisions of `kind` were taken for `role`.
    pub fn count(&self, role: Role, kind: EventKind) -> u64 {
        self.roles
            .get(role.name())
            .and_then(|r| r.decisions.get(&kind))
            .copied()
            .unwrap_or(0)
    }

    /// Total decisions of `kind` over all roles.
    pub fn total(&self, kind: EventKind) -> u64 {
        self.roles
            .values()
            .filter_map(|r| r.decisions.get(&kind))
            .sum()
    }

    pub(crate) fn role_mut(&mut self, role: Role) -> &mut RoleCounts {
        self.roles.entry(role.name()).or_default()
    }

    /// Every role x reason with dropped samples, with the first instance of each.
    pub fn dropped_groups(&self) -> Vec<DroppedGroup> {
        let mut out = Vec::new();
        for (role, c) in &self.roles {
            for (kind, n) in &c.decisions {
                if !kind.drops() || *n == 0 {
                    continue;
                }
                let first = self
                    .events
                    .iter()
                    .find(|e| e.kind == *kind && e.role == *role);
                out.push(DroppedGroup {
                    role,
                    topic: first.and_then(|e| e.topic.clone()).or_else(|| {
                        self.topics
                            .iter()
                            .find(|(r, _)| r.name() == *role)
                            .map(|(_, t)| t.clone())
                    }),
                    kind: *kind,
                    count: *n,
                    first_time_ns: first.map(|e| e.time_ns),
                    first_detail: first.map(|e| e.detail.clone()),
                });
            }
        }
        out
    }

    /// A human summary, one line per role plus notes and instances.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "aligned samples: {}, segments: {}\n",
            self.emitted, self.segments
        );
        for (role, c) in &self.roles {
            s += &format!("  {role}: received {}, accepted {}", c.received, c.accepted);
            if let Some(p) = c.period_s {
                s += &format!(", period {:.4} s", p);
            }
            for (k, n) in &c.decisions {
                s += &format!(", {k:?} {n}");
            }
            s += "\n";
        }
        for e in &self.events {
            s += &format!(
                "  {:?} {} {} at {} ns: {}\n",
                e.kind,
                e.role,
                e.topic.as_deref().unwrap_or("-"),
                e.time_ns,
                e.detail
            );
        }
        for n in &self.notes {
            s += &format!("  note: {n}\n");
        }
        s
    }
}
