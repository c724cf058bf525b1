//! `grapple inspect --suggest-mapping`: a mapping file (TOML, [`Mapping`]) for a recording,
//! written from what inspect found: the topic of each role, the frames the messages name,
//! the joint order, the base-state source with its topics and frames. Every frame it
//! writes appears in the file (no default names). Passed back with `--mapping` it makes
//! the same choices as the automatic resolution (docs/design.md section 18).

use crate::inspect::InspectReport;
use crate::mapping::{BaseKind, BaseSource, Mapping, TopicEntry};

/// The mapping for `report` (see the module docs). `joint_order`: the model's joint names
/// in chain order, used to order the recorded names when every one of them is recorded.
pub fn suggest_mapping(report: &InspectReport, joint_order: Option<&[String]>) -> Mapping {
    let by_role = |role: &str| {
        report
            .channels
            .iter()
            .find(|c| c.role.as_deref() == Some(role))
    };
    let entry = |topic: &str| TopicEntry {
        topic: topic.to_owned(),
        ..Default::default()
    };
    let mut m = Mapping::default();
    let tree = &report.static_tree;
    let base = report.base_source.clone().unwrap_or_default();
    if base.kind == BaseKind::Odometry {
        if let Some(c) = by_role("base") {
            let mut e = entry(&c.topic);
            if let Some((f, child)) = c.frames.first().and_then(|f| f.split_once("->")) {
                e.frame = Some(f.to_owned());
                e.child_frame = Some(child.to_owned());
            }
            m.base = Some(e);
        }
    } else {
        let world = base.world_frame.clone().or_else(|| match base.kind {
            BaseKind::Tf => base.base_frame.as_deref().map(|f| tf_root(report, f)),
            _ => base
                .pose
                .as_ref()
                .and_then(|p| report.channels.iter().find(|c| c.topic == *p))
                .and_then(|c| c.frames.first().cloned()),
        });
        m.base_source = Some(BaseSource {
            kind: base.kind,
            pose: base.pose.clone(),
            twist: base.twist.clone(),
            tf: base.tf.clone(),
            imu: base.imu.clone(),
            world_frame: world,
            // Only a frame the file names (inspect's choice), never a default.
            base_frame: base.base_frame.clone(),
            attitude: (base.kind == BaseKind::Tf).then_some(base.attitude),
            ..Default::default()
        });
    }
    if let Some(c) = by_role("joints") {
        let mut e = entry(&c.topic);
        e.names = c.joint_names.clone().map(|names| match joint_order {
            Some(order) if order.iter().all(|n| names.contains(n)) => order.to_vec(),
            _ => names,
        });
        m.joints = Some(e);
    }
    for role in ["wrist", "contact"] {
        if let Some(c) = by_role(role) {
            let mut e = entry(&c.topic);
            // The frame the wrench ends up in: the top of its static chain, else its own.
            e.frame = c
                .frames
                .first()
                .map(|f| tree.static_top(f).unwrap_or_else(|| f.clone()));
            match role {
                "wrist" => m.wrist = Some(e),
                _ => m.contact = Some(e),
            }
        }
    }
    m.tf_static = report
        .channels
        .iter()
        .find(|c| c.topic.contains("static") && c.frames.iter().any(|f| f.contains("->")))
        .map(|c| c.topic.clone());
    m
}

/// The root of `frame` through the recorded transforms (`parent->child` frames of every
/// TF topic).
fn tf_root(report: &InspectReport, frame: &str) -> String {
    let edges: Vec<(&str, &str)> = report
        .channels
        .iter()
        .flat_map(|c| c.frames.iter())
        .filter_map(|f| f.split_once("->"))
        .collect();
    let mut cur = frame.to_owned();
    for _ in 0..64 {
        match edges.iter().find(|(_, c)| *c == cur) {
            Some((p, _)) => cur = (*p).to_owned(),
            _ => break,
        }
    }
    cur
}

/// The mapping as TOML, with a header comment.
pub fn to_toml(file: &str, m: &Mapping) -> String {
    format!(
        "# grapple topic mapping suggested for {file}\n# (edit, then pass back with --mapping; format: schemas/README.md)\n{}",
        toml::to_string(m).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    )
}
