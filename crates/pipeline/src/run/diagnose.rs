//! Why a run formed no identification window: one cause per missing thing, each naming
//! the role, its topic and the numbers (aligned samples and stamp range per role, drop
//! reasons with counts, the clocks, the first role that never reached the window length).
//! See docs/design.md section 17 ("No empty result without a reason").

use grapple_io::align::{AlignReport, RoleCounts, TopicClock};
use grapple_physics::telemetry::Role;
use serde::Serialize;
use std::collections::BTreeMap;

/// Two topics whose header clocks differ by more than this are on different clocks, s
/// (the aligner's `max_stamp_skew_s` default).
const CLOCK_SPLIT_S: f64 = 1.0;

/// One role as the aligner saw it, for the no-window report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoleStatus {
    /// Role name.
    pub role: &'static str,
    /// Its topic (`None`: not resolved).
    pub topic: Option<String>,
    /// Samples accepted by the aligner.
    pub aligned: u64,
    /// First and last accepted time, s after the file's first accepted time (the file's
    /// clock, offset-corrected).
    pub range_s: Option<(f64, f64)>,
    /// Longest stretch without a gap, s.
    pub longest_run_s: f64,
    /// Samples dropped, by reason (the aligner's words).
    pub dropped: BTreeMap<&'static str, u64>,
    /// `header stamp - log time`, s (median), after `clock_offset_s`.
    pub clock_s: Option<f64>,
}

/// Every role's status and the causes, one line each (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoWindowReport {
    /// Per role, in the order base, joints, wrist, contact.
    pub roles: Vec<RoleStatus>,
    /// One cause per line, each naming a role, its topic and numbers.
    pub causes: Vec<String>,
}

/// The status of every role and the causes for `report`; `window_s` is the window length.
pub fn diagnose(
    report: &AlignReport,
    topics: &BTreeMap<String, String>,
    window_s: f64,
) -> NoWindowReport {
    let origin = report.roles.values().filter_map(|c| c.first_ns).min();
    let roles: Vec<RoleStatus> = Role::SENSORS
        .iter()
        .map(|r| status(*r, report, topics, origin))
        .collect();
    // A role on another clock is one cause, whatever else follows from it.
    let (mut causes, off_clock) = clock_causes(&roles);
    for s in roles.iter().filter(|s| !off_clock.contains(&s.role)) {
        if s.aligned == 0 {
            causes.push(format!("{}: no sample aligned{}", head(s), drops(s)));
        }
    }
    if causes.is_empty() {
        causes.extend(short_cause(&roles, window_s));
    }
    if causes.is_empty() {
        causes.push(format!(
            "{} aligned samples in {} segments, none of the {} s windows complete{}",
            report.emitted,
            report.segments,
            window_s,
            roles.iter().map(drops).collect::<String>()
        ));
    }
    NoWindowReport { roles, causes }
}

fn status(
    role: Role,
    report: &AlignReport,
    topics: &BTreeMap<String, String>,
    origin: Option<u64>,
) -> RoleStatus {
    let c = report.roles.get(role.name()).cloned().unwrap_or_default();
    let topic = topics.get(role.name()).cloned();
    let rel = |t: u64| (t as i128 - origin.unwrap_or(t) as i128) as f64 * 1e-9;
    RoleStatus {
        role: role.name(),
        clock_s: clock_of(&report.clocks, role, topic.as_deref()),
        topic,
        aligned: c.accepted,
        range_s: c.first_ns.zip(c.last_ns).map(|(a, b)| (rel(a), rel(b))),
        longest_run_s: c.longest_run_s,
        dropped: dropped(&c),
    }
}

fn dropped(c: &RoleCounts) -> BTreeMap<&'static str, u64> {
    c.decisions
        .iter()
        .filter(|(k, n)| k.drops() && **n > 0)
        .map(|(k, n)| (k.describe(), *n))
        .collect()
}

/// The clock of the role's topic (corrected by its `clock_offset_s`), s.
fn clock_of(clocks: &[TopicClock], role: Role, topic: Option<&str>) -> Option<f64> {
    clocks
        .iter()
        .filter(|c| c.role == role.name())
        .find(|c| Some(c.topic.as_str()) == topic)
        .or_else(|| clocks.iter().find(|c| c.role == role.name()))
        .and_then(|c| Some(c.header_minus_log_s? - c.clock_offset_s))
}

fn head(s: &RoleStatus) -> String {
    format!(
        "role {} ({})",
        s.role,
        s.topic.as_deref().unwrap_or("no topic")
    )
}

fn range(s: &RoleStatus) -> String {
    match s.range_s {
        Some((a, b)) => format!("{} samples at {a:.3} .. {b:.3} s", s.aligned),
        None => "no samples".into(),
    }
}

fn drops(s: &RoleStatus) -> String {
    s.dropped
        .iter()
        .map(|(why, n)| format!(", {} {n} dropped: {why}", s.role))
        .collect()
}

/// One cause per role whose header clock is more than [`CLOCK_SPLIT_S`] from the
/// base's, and those roles.
fn clock_causes(roles: &[RoleStatus]) -> (Vec<String>, Vec<&'static str>) {
    let Some(base) = roles.first().and_then(|b| Some((b, b.clock_s?))) else {
        return (Vec::new(), Vec::new());
    };
    let off: Vec<(&RoleStatus, f64)> = roles[1..]
        .iter()
        .filter_map(|s| Some((s, s.clock_s?)))
        .filter(|(_, c)| (c - base.1).abs() > CLOCK_SPLIT_S)
        .collect();
    let causes = off
        .iter()
        .map(|(s, c)| {
            format!(
                "{}: header stamps on another clock than the base's ({}): stamp - log {c:+.6} s against {:+.6} s, {:+.6} s apart ({}, base {}); one clock per file: set clock_offset_s = {:.6} for it in the mapping{}",
                head(s),
                base.0.topic.as_deref().unwrap_or("?"),
                base.1,
                c - base.1,
                range(s),
                range(base.0),
                c - base.1,
                drops(s)
            )
        })
        .collect();
    (causes, off.iter().map(|(s, _)| s.role).collect())
}

/// The first role (base, joints, wrist, contact) whose stretch shared with the others
/// never reached the window length.
fn short_cause(roles: &[RoleStatus], window_s: f64) -> Option<String> {
    let start = roles
        .iter()
        .filter_map(|s| s.range_s.map(|r| r.0))
        .fold(f64::MIN, f64::max);
    let end = roles
        .iter()
        .filter_map(|s| s.range_s.map(|r| r.1))
        .fold(f64::MAX, f64::min);
    let s = roles
        .iter()
        .find(|s| s.longest_run_s < window_s)
        .or_else(|| {
            roles.iter().find(|s| {
                s.range_s
                    .is_some_and(|(a, b)| a.max(start) + window_s > b.min(end))
            })
        })?;
    Some(format!(
        "{}: never reached the window length {window_s} s: {}, longest stretch without a gap {:.3} s, all roles together cover {:.3} s{}",
        head(s),
        range(s),
        s.longest_run_s,
        (end - start).max(0.0),
        drops(s)
    ))
}
