//! Topic mapping: which topic plays which role, in which frame, with which joint names,
//! clock offset and time source. Read from TOML (documented by
//! `schemas/mapping.schema.json` and `schemas/README.md`), or found by message type.
//!
//! Automatic resolution (for roles the mapping does not name): candidates are the channels
//! whose schema carries the role (`topics::schema_name`), ignoring `/truth/` topics unless
//! truth is asked for (then only `/truth/` topics). One candidate is taken as is; among
//! several, the role's default topic wins, else the one topic whose name contains the
//! role's hint (`odom`, `joint`, `wrist`, `contact`); otherwise the role is ambiguous.
//! See docs/design.md section 17.

use crate::decode::{MsgKind, kind_of};
use crate::mcap_read::ChannelInfo;
use crate::topics;
use grapple_physics::telemetry::{Channel, Role};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Which clock a topic's times come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeSource {
    /// `header.stamp` (log time for types without a header, or a zero stamp).
    #[default]
    Header,
    /// MCAP log time.
    Log,
}

/// One role's entry in the mapping file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicEntry {
    /// Topic name.
    pub topic: String,
    /// Expected `header.frame_id`. Wrist and contact, when the recording has transforms:
    /// the frame the wrench is moved into (`align::sources`); otherwise informational.
    #[serde(default)]
    pub frame: Option<String>,
    /// Expected `child_frame_id` (odometry only): a message with another child frame is
    /// an error naming the topic and both frames.
    #[serde(default)]
    pub child_frame: Option<String>,
    /// This topic's clock minus the common clock, s: corrected time = time - offset.
    #[serde(default)]
    pub clock_offset_s: f64,
    /// Time source for this topic (default: the file-level `timestamps`).
    #[serde(default)]
    pub timestamps: Option<TimeSource>,
    /// Joints only: the recording's joint names in model chain order.
    #[serde(default)]
    pub names: Option<Vec<String>>,
}

/// A topic mapping file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mapping {
    /// Default time source for every topic (default `header`).
    #[serde(default)]
    pub timestamps: TimeSource,
    /// Use the `/truth/` topics instead of the measured ones (simulator recordings).
    #[serde(default)]
    pub truth: bool,
    /// Spacecraft odometry (`nav_msgs/msg/Odometry`).
    #[serde(default)]
    pub base: Option<TopicEntry>,
    /// Joint states (`sensor_msgs/msg/JointState`).
    #[serde(default)]
    pub joints: Option<TopicEntry>,
    /// Wrist wrench (`geometry_msgs/msg/WrenchStamped`, link n frame).
    #[serde(default)]
    pub wrist: Option<TopicEntry>,
    /// Contact wrench (`geometry_msgs/msg/WrenchStamped`, object frame).
    #[serde(default)]
    pub contact: Option<TopicEntry>,
    /// Where the base state comes from when it is not one Odometry topic.
    #[serde(default)]
    pub base_source: Option<BaseSource>,
    /// Static transforms topic (`tf2_msgs/TFMessage`) that ties sensor frames to the
    /// link and object frames (default: a TF topic whose name contains `static`).
    #[serde(default)]
    pub tf_static: Option<String>,
}

/// Which messages make up the base state (docs/design.md section 18).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseKind {
    /// One `nav_msgs/Odometry` topic: pose in the world, twist in the child (base) frame.
    #[default]
    Odometry,
    /// A `PoseStamped` topic plus a `TwistStamped` topic (twist in the base frame, REP
    /// 105, or in the world frame: rotated); without a twist topic, both rates come from
    /// differentiating the pose.
    PoseTwist,
    /// The TF chain from the world frame to the base frame (`/tf` and `/tf_static`),
    /// composed per sample; body rate from an Imu, linear velocity differentiated.
    Tf,
}

/// Where the attitude comes from (TF source only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AttitudeSource {
    /// The TF chain's rotation.
    #[default]
    Tf,
    /// The Imu's orientation (must be available: `orientation_covariance[0] != -1`).
    Imu,
}

/// The `[base_source]` table of a mapping file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseSource {
    /// Which messages.
    pub kind: BaseKind,
    /// Pose topic (pose_twist).
    #[serde(default)]
    pub pose: Option<String>,
    /// Twist topic (pose_twist; absent: differentiate the pose).
    #[serde(default)]
    pub twist: Option<String>,
    /// Dynamic transforms topic (tf; default `/tf`).
    #[serde(default)]
    pub tf: Option<String>,
    /// Imu topic (tf: body angular rate; absent: differentiate the attitude).
    #[serde(default)]
    pub imu: Option<String>,
    /// The world (inertial) frame: root of the TF chain (default: the base frame's root).
    #[serde(default)]
    pub world_frame: Option<String>,
    /// The base (body) frame. Default: what the file says (the twist's `frame_id` when it
    /// is not the pose's frame, the lowest child of the dynamic TF edges), see
    /// docs/design.md section 18.
    #[serde(default)]
    pub base_frame: Option<String>,
    /// Attitude source (tf only; default the TF chain).
    #[serde(default)]
    pub attitude: Option<AttitudeSource>,
    /// The source topics' clock (pose, twist, TF with the stamps inside its transforms,
    /// Imu) minus the common clock, s: corrected time = time - offset.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub clock_offset_s: f64,
    /// Time source of the source topics, TF transforms included (default: the file-level
    /// `timestamps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timestamps: Option<TimeSource>,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Errors of mapping files and role resolution.
#[derive(Debug, thiserror::Error)]
pub enum MappingError {
    /// The mapping file cannot be read.
    #[error("{file}: {source}")]
    Io {
        /// File.
        file: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The mapping file is not valid TOML for [`Mapping`].
    #[error("{file}: invalid mapping: {source}")]
    Parse {
        /// File.
        file: String,
        /// Cause.
        source: toml::de::Error,
    },
    /// The mapping names a topic the recording does not have.
    #[error("role {role}: topic `{topic}` is not in the recording; topics: {available}")]
    NoSuchTopic {
        /// Role name.
        role: &'static str,
        /// The topic named.
        topic: String,
        /// The recording's topics with their types.
        available: String,
    },
    /// No topic can play the role.
    #[error("role {role}: no topic of type {schema}; topics: {available}")]
    Missing {
        /// Role name.
        role: &'static str,
        /// Schema the role needs.
        schema: &'static str,
        /// The recording's topics with their types.
        available: String,
    },
    /// Every topic that could play the role already plays another one.
    #[error(
        "role {role}: no topic of type {schema} is left for it ({taken}: taken by other roles); topics: {available}"
    )]
    Taken {
        /// Role name.
        role: &'static str,
        /// Schema the role needs.
        schema: &'static str,
        /// The candidate topics, all taken by other roles.
        taken: String,
        /// The recording's topics with their types.
        available: String,
    },
    /// Several topics could play the role.
    #[error("role {role}: ambiguous, candidates: {candidates}; name one in a mapping file")]
    Ambiguous {
        /// Role name.
        role: &'static str,
        /// Candidate topics.
        candidates: String,
    },
}

impl Mapping {
    /// Reads a mapping file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, MappingError> {
        let file = path.as_ref().display().to_string();
        let text = std::fs::read_to_string(path.as_ref()).map_err(|source| MappingError::Io {
            file: file.clone(),
            source,
        })?;
        toml::from_str(&text).map_err(|source| MappingError::Parse { file, source })
    }

    /// The entry for a sensor role.
    pub fn entry(&self, role: Role) -> Option<&TopicEntry> {
        match role {
            Role::Base => self.base.as_ref(),
            Role::Joints => self.joints.as_ref(),
            Role::Wrist => self.wrist.as_ref(),
            Role::Contact => self.contact.as_ref(),
            Role::ObjectInertia => None,
        }
    }
}

/// A resolved role: the topic and how to read its times.
#[derive(Debug, Clone, PartialEq)]
pub struct RoleTopic {
    /// Which role, and whether it is a truth channel.
    pub channel: Channel,
    /// Topic name.
    pub topic: String,
    /// Clock offset, ns (corrected time = time - offset).
    pub clock_offset_ns: i64,
    /// Time source.
    pub timestamps: TimeSource,
    /// Joint names in model order (joints role, from the mapping), if given.
    pub joint_names: Option<Vec<String>>,
    /// Expected frame id, if given.
    pub frame: Option<String>,
    /// Expected `child_frame_id` (Odometry), if given: checked per message.
    pub child_frame: Option<String>,
}

/// The base-state source as resolved: which topics, which frames.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct BaseSpec {
    /// Which messages.
    pub kind: BaseKind,
    /// Pose topic (pose_twist).
    pub pose: Option<String>,
    /// Twist topic (pose_twist).
    pub twist: Option<String>,
    /// Dynamic TF topic (tf).
    pub tf: Option<String>,
    /// Imu topic (tf).
    pub imu: Option<String>,
    /// World frame (`None`: the root of the base frame's chain).
    pub world_frame: Option<String>,
    /// Base (body) frame; `None`: taken from the file (docs/design.md section 18).
    pub base_frame: Option<String>,
    /// Attitude source.
    pub attitude: AttitudeSource,
}

/// The four sensor roles resolved to topics.
#[derive(Debug, Clone, PartialEq)]
pub struct RoleMap {
    /// Base, joints, wrist, contact entries (base: the odometry, pose or TF topic).
    pub roles: BTreeMap<Role, RoleTopic>,
    /// The base-state source.
    pub base: BaseSpec,
    /// The static transforms topic, if any.
    pub tf_static: Option<String>,
}

impl RoleMap {
    /// The role a topic plays, if any.
    pub fn role_of(&self, topic: &str) -> Option<&RoleTopic> {
        self.roles.values().find(|r| r.topic == topic)
    }
}

fn hint(role: Role) -> &'static str {
    match role {
        Role::Base => "odom",
        Role::Joints => "joint",
        Role::Wrist => "wrist",
        Role::Contact => "contact",
        Role::ObjectInertia => "inertia",
    }
}

fn listing(channels: &[&ChannelInfo]) -> String {
    let v: Vec<String> = channels
        .iter()
        .map(|c| format!("{} ({})", c.topic, c.schema_name))
        .collect();
    if v.is_empty() {
        "(none)".into()
    } else {
        v.join(", ")
    }
}

/// Candidate topics for a role by message type (see the module docs for the rule).
pub fn candidates<'a>(
    channels: &[&'a ChannelInfo],
    role: Role,
    truth: bool,
) -> Vec<&'a ChannelInfo> {
    let kind = match role {
        Role::Base => MsgKind::Odometry,
        Role::Joints => MsgKind::JointState,
        Role::Wrist | Role::Contact => MsgKind::Wrench,
        Role::ObjectInertia => MsgKind::Inertia,
    };
    of_kind(channels, kind, truth)
}

/// The channels whose messages are of `kind` (`/truth/` ones only when `truth`).
pub fn of_kind<'a>(
    channels: &[&'a ChannelInfo],
    kind: MsgKind,
    truth: bool,
) -> Vec<&'a ChannelInfo> {
    channels
        .iter()
        .copied()
        .filter(|c| kind_of(c) == Some(kind))
        .filter(|c| c.topic.starts_with("/truth/") == truth)
        .collect()
}

/// Picks one topic of `kind`: the only one, else the one whose name contains `hint`.
fn pick_kind(
    channels: &[&ChannelInfo],
    kind: MsgKind,
    truth: bool,
    hint: &str,
    avoid: &str,
) -> Result<Option<String>, MappingError> {
    let c: Vec<_> = of_kind(channels, kind, truth)
        .into_iter()
        .filter(|c| avoid.is_empty() || !c.topic.contains(avoid))
        .collect();
    if let [one] = c.as_slice() {
        return Ok(Some(one.topic.clone()));
    }
    let hinted: Vec<_> = c.iter().filter(|c| c.topic.contains(hint)).collect();
    match hinted.as_slice() {
        _ if c.is_empty() => Ok(None),
        [one] => Ok(Some(one.topic.clone())),
        _ => Err(MappingError::Ambiguous {
            role: "base",
            candidates: listing(&c),
        }),
    }
}

fn check_topic(
    channels: &[&ChannelInfo],
    role: &'static str,
    topic: &str,
) -> Result<(), MappingError> {
    if channels.iter().any(|c| c.topic == topic) {
        Ok(())
    } else {
        Err(MappingError::NoSuchTopic {
            role,
            topic: topic.into(),
            available: listing(channels),
        })
    }
}

/// Resolves the base-state source: the mapping's `[base_source]`, else Odometry when the
/// recording has it (or the mapping names a `[base]` topic), else a pose topic (with a
/// twist topic if there is one), else TF (with an Imu if there is one).
pub fn resolve_base(
    channels: &[&ChannelInfo],
    mapping: Option<&Mapping>,
    truth: bool,
) -> Result<BaseSpec, MappingError> {
    let src = mapping.and_then(|m| m.base_source.clone());
    let kind = match &src {
        Some(s) => s.kind,
        None if mapping.is_some_and(|m| m.base.is_some())
            || !candidates(channels, Role::Base, truth).is_empty() =>
        {
            BaseKind::Odometry
        }
        None if !of_kind(channels, MsgKind::Pose, truth).is_empty() => BaseKind::PoseTwist,
        None if !of_kind(channels, MsgKind::Tf, truth).is_empty() => BaseKind::Tf,
        None => BaseKind::Odometry,
    };
    let src = src.unwrap_or_default();
    let mut spec = BaseSpec {
        kind,
        world_frame: src.world_frame.clone(),
        base_frame: src.base_frame.clone(),
        attitude: src.attitude.unwrap_or_default(),
        ..Default::default()
    };
    let given = |t: &Option<String>, role| -> Result<Option<String>, MappingError> {
        match t {
            Some(t) => check_topic(channels, role, t).map(|_| Some(t.clone())),
            None => Ok(None),
        }
    };
    match kind {
        BaseKind::Odometry => {}
        BaseKind::PoseTwist => {
            spec.pose = match given(&src.pose, "base_source.pose")? {
                Some(t) => Some(t),
                None => pick_kind(channels, MsgKind::Pose, truth, "pose", "")?,
            };
            if spec.pose.is_none() {
                return Err(MappingError::Missing {
                    role: "base_source.pose",
                    schema: MsgKind::Pose.ros_name(),
                    available: listing(channels),
                });
            }
            spec.twist = match given(&src.twist, "base_source.twist")? {
                Some(t) => Some(t),
                None => pick_kind(channels, MsgKind::Twist, truth, "twist", "")?,
            };
        }
        BaseKind::Tf => {
            spec.tf = match given(&src.tf, "base_source.tf")? {
                Some(t) => Some(t),
                None => pick_kind(channels, MsgKind::Tf, truth, "/tf", "static")?,
            };
            if spec.tf.is_none() {
                return Err(MappingError::Missing {
                    role: "base_source.tf",
                    schema: MsgKind::Tf.ros_name(),
                    available: listing(channels),
                });
            }
            spec.imu = match given(&src.imu, "base_source.imu")? {
                Some(t) => Some(t),
                None => pick_kind(channels, MsgKind::Imu, truth, "imu", "")?,
            };
        }
    }
    Ok(spec)
}

/// The static transforms topic: the mapping's `tf_static`, else the one TF topic whose
/// name contains `static`.
pub fn resolve_tf_static(
    channels: &[&ChannelInfo],
    mapping: Option<&Mapping>,
    truth: bool,
) -> Result<Option<String>, MappingError> {
    if let Some(t) = mapping.and_then(|m| m.tf_static.clone()) {
        check_topic(channels, "tf_static", &t)?;
        return Ok(Some(t));
    }
    let c: Vec<_> = of_kind(channels, MsgKind::Tf, truth)
        .into_iter()
        .filter(|c| c.topic.contains("static"))
        .collect();
    Ok(match c.as_slice() {
        [one] => Some(one.topic.clone()),
        _ => None,
    })
}

/// Picks the role's topic among candidates, or says why not.
pub fn pick<'a>(
    cands: &[&'a ChannelInfo],
    role: Role,
    truth: bool,
) -> Result<&'a ChannelInfo, Vec<&'a ChannelInfo>> {
    if let [one] = cands {
        return Ok(one);
    }
    let default = topics::default_topic(Channel { role, truth });
    if let Some(c) = cands.iter().find(|c| c.topic == default) {
        return Ok(c);
    }
    let hinted: Vec<_> = cands
        .iter()
        .filter(|c| c.topic.to_lowercase().contains(hint(role)))
        .collect();
    match hinted.as_slice() {
        [one] => Ok(one),
        _ => Err(cands.to_vec()),
    }
}

/// Resolves the four sensor roles over a recording's channels. Roles the mapping names
/// must exist; the others are found by type. `truth` (or the mapping's `truth`) selects
/// the `/truth/` topics.
pub fn resolve(
    channels: &[&ChannelInfo],
    mapping: Option<&Mapping>,
    truth: bool,
) -> Result<RoleMap, MappingError> {
    let truth = truth || mapping.is_some_and(|m| m.truth);
    let default_ts = mapping.map(|m| m.timestamps).unwrap_or_default();
    let base = resolve_base(channels, mapping, truth)?;
    let tf_static = resolve_tf_static(channels, mapping, truth)?;
    let mut roles = BTreeMap::new();
    for role in Role::SENSORS {
        let entry = mapping.and_then(|m| m.entry(role));
        let source_topic = match base.kind {
            _ if role != Role::Base => None,
            BaseKind::Odometry => None,
            BaseKind::PoseTwist => base.pose.clone(),
            BaseKind::Tf => base.tf.clone(),
        };
        let topic = match entry {
            _ if source_topic.is_some() => source_topic.clone().unwrap_or_default(),
            Some(e) => {
                if !channels.iter().any(|c| c.topic == e.topic) {
                    return Err(MappingError::NoSuchTopic {
                        role: role.name(),
                        topic: e.topic.clone(),
                        available: listing(channels),
                    });
                }
                e.topic.clone()
            }
            None => {
                let cands = candidates(channels, role, truth);
                if cands.is_empty() {
                    return Err(MappingError::Missing {
                        role: role.name(),
                        schema: topics::schema_name(role),
                        available: listing(channels),
                    });
                }
                // Topics already taken by mapped roles are not candidates.
                let free: Vec<_> = cands
                    .iter()
                    .copied()
                    .filter(|c| !roles.values().any(|r: &RoleTopic| r.topic == c.topic))
                    .collect();
                if free.is_empty() {
                    return Err(MappingError::Taken {
                        role: role.name(),
                        schema: topics::schema_name(role),
                        taken: listing(&cands),
                        available: listing(channels),
                    });
                }
                pick(&free, role, truth)
                    .map_err(|c| MappingError::Ambiguous {
                        role: role.name(),
                        candidates: listing(&c),
                    })?
                    .topic
                    .clone()
            }
        };
        // A sourced base (pose, TF) takes its clock from `[base_source]`.
        let source = mapping
            .and_then(|m| m.base_source.as_ref())
            .filter(|_| source_topic.is_some());
        let offset_s = match source {
            Some(b) => b.clock_offset_s,
            None => entry.map_or(0.0, |e| e.clock_offset_s),
        };
        let timestamps = match source {
            Some(b) => b.timestamps,
            None => entry.and_then(|e| e.timestamps),
        };
        roles.insert(
            role,
            RoleTopic {
                channel: Channel { role, truth },
                topic,
                clock_offset_ns: (offset_s * 1e9).round() as i64,
                timestamps: timestamps.unwrap_or(default_ts),
                joint_names: entry.and_then(|e| e.names.clone()),
                frame: entry.and_then(|e| e.frame.clone()),
                child_frame: entry.and_then(|e| e.child_frame.clone()),
            },
        );
    }
    Ok(RoleMap {
        roles,
        base,
        tf_static,
    })
}

/// The role each topic would play (without failing): for inspect.
pub fn guess_roles(
    channels: &[&ChannelInfo],
    mapping: Option<&Mapping>,
    truth: bool,
) -> BTreeMap<String, Role> {
    let mut out = BTreeMap::new();
    if let Ok(rm) = resolve(channels, mapping, truth) {
        for (role, t) in rm.roles {
            out.insert(t.topic, role);
        }
        return out;
    }
    for role in Role::SENSORS {
        if let Some(e) = mapping.and_then(|m| m.entry(role)) {
            out.insert(e.topic.clone(), role);
        } else if let Ok(c) = pick(&candidates(channels, role, truth), role, truth) {
            out.entry(c.topic.clone()).or_insert(role);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{MappingError, resolve};
    use crate::mcap_read::ChannelInfo;

    fn channel(id: u16, topic: &str, schema: &str) -> ChannelInfo {
        ChannelInfo {
            id,
            topic: topic.into(),
            message_encoding: "cdr".into(),
            schema_name: schema.into(),
            schema_encoding: "ros2msg".into(),
            schema_data: Vec::new().into(),
            metadata: Default::default(),
        }
    }

    /// A recording without the contact topic: its one wrench topic is the wrist's, so the
    /// contact role is missing (named with the topic taken), not "ambiguous".
    #[test]
    fn a_role_whose_only_candidate_is_taken_is_missing_not_ambiguous() {
        let chans = [
            channel(1, "/spacecraft/odom", "nav_msgs/msg/Odometry"),
            channel(2, "/joint_states", "sensor_msgs/msg/JointState"),
            channel(3, "/wrist/wrench", "geometry_msgs/msg/WrenchStamped"),
        ];
        let refs: Vec<&ChannelInfo> = chans.iter().collect();
        let e = resolve(&refs, None, false).expect_err("the contact role is missing");
        let text = e.to_string();
        let MappingError::Taken { role, .. } = e else {
            panic!("expected a taken role, got: {text}");
        };
        assert_eq!(role, "contact");
        assert!(text.contains("/wrist/wrench"), "{text}");
        assert!(!text.contains("ambiguous"), "{text}");
    }
}
