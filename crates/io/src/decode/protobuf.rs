//! Protobuf messages (`protobuf` message encoding), decoded by reflection with
//! `prost-reflect` from the `FileDescriptorSet` the file itself carries as the schema: no
//! code generated per schema, so any Foxglove or user schema with the right fields reads.
//!
//! Kinds, by schema name first, then by field names (`Message` is the schema's top type):
//!
//! * `foxglove.PoseInFrame`: `timestamp`, `frame_id`, `pose.position.{x,y,z}`,
//!   `pose.orientation.{x,y,z,w}` -> a pose;
//! * `foxglove.FrameTransform` (`timestamp`, `parent_frame_id`, `child_frame_id`,
//!   `translation`, `rotation`) and `foxglove.FrameTransforms` (`transforms`) -> TF;
//! * a message named `*Wrench*` or with a `force` field -> a wrench: `timestamp`,
//!   `frame_id`, `force`, `torque` (vectors with `x y z`);
//! * `foxglove.JointStates` (`timestamp`, `joints[]` of `foxglove.JointState`: `name`,
//!   `position`, `velocity`), or a message named `*JointState*` or with `name` and
//!   `velocity` -> joint state: `timestamp`, `name` (repeated string), `position`,
//!   `velocity` (repeated double);
//! * named `*Twist*` or with `linear` and `angular` -> a twist in `frame_id`.
//!
//! `timestamp` is a `google.protobuf.Timestamp` (`seconds`, `nanos`); without one the log
//! time is used. A schema of a known kind that lacks a needed field is an error naming the
//! schema, the field and the fields it has.

use super::{
    FrameMessage, Message, MsgKind, StampedPose, StampedTwist, Transform, unit_quaternion,
};
use crate::ros2::Decoded;
use grapple_physics::telemetry::{JointState, Payload, Wrench};
use nalgebra::{DVector, UnitQuaternion, Vector3};
use prost_reflect::prost::Message as _;
use prost_reflect::prost_types::FileDescriptorSet;
use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, Value};

/// Why a protobuf schema or message cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ProtoError {
    /// The schema data is not a `FileDescriptorSet`, or lacks the named type.
    #[error("protobuf schema `{schema}`: {reason}")]
    Schema {
        /// Schema name.
        schema: String,
        /// What is wrong.
        reason: String,
    },
    /// The schema lacks a field its kind needs.
    #[error("protobuf schema `{schema}` ({kind}): no field `{field}`; fields: {fields}")]
    MissingField {
        /// Schema name.
        schema: String,
        /// What grapple reads it as.
        kind: &'static str,
        /// The missing field's path.
        field: String,
        /// The fields the message has.
        fields: String,
    },
    /// The bytes do not decode as the schema.
    #[error("protobuf `{schema}`: {reason}")]
    Decode {
        /// Schema name.
        schema: String,
        /// Decoder error.
        reason: String,
    },
}

fn descriptor(schema: &str, data: &[u8]) -> Result<MessageDescriptor, ProtoError> {
    let err = |reason: String| ProtoError::Schema {
        schema: schema.into(),
        reason,
    };
    let set = FileDescriptorSet::decode(data)
        .map_err(|e| err(format!("not a FileDescriptorSet: {e}")))?;
    // prost-reflect 0.16 indexes a file it has not stored yet when it reports an unknown
    // `syntax`, and panics: refuse such a file here, as it would.
    if let Some(file) = set.file.iter().find(|f| !known_syntax(f.syntax.as_deref())) {
        return Err(err(format!(
            "file `{}` declares syntax `{}`, not proto2 or proto3",
            file.name(),
            file.syntax()
        )));
    }
    let pool = DescriptorPool::from_file_descriptor_set(set)
        .map_err(|e| err(format!("not a FileDescriptorSet: {e}")))?;
    pool.get_message_by_name(schema)
        .ok_or_else(|| err("the descriptor set does not define this message".into()))
}

/// The `syntax` values of a file descriptor prost-reflect reads (absent means proto2).
fn known_syntax(syntax: Option<&str>) -> bool {
    matches!(syntax, None | Some("proto2") | Some("proto3"))
}

fn has(d: &MessageDescriptor, f: &str) -> bool {
    d.get_field_by_name(f).is_some()
}

/// The kind of the protobuf message `schema` described by `data` (see the module docs).
pub fn kind_of(schema: &str, data: &[u8]) -> Option<MsgKind> {
    let d = descriptor(schema, data).ok()?;
    guess(&d)
}

fn guess(d: &MessageDescriptor) -> Option<MsgKind> {
    let name = d.full_name();
    let short = d.name();
    Some(match name {
        "foxglove.PoseInFrame" => MsgKind::Pose,
        "foxglove.FrameTransform" | "foxglove.FrameTransforms" => MsgKind::Tf,
        "foxglove.JointStates" => MsgKind::JointState,
        _ if short.contains("Wrench") || has(d, "force") => MsgKind::Wrench,
        _ if short.contains("JointState") || (has(d, "name") && has(d, "velocity")) => {
            MsgKind::JointState
        }
        _ if short.contains("Twist") || (has(d, "linear") && has(d, "angular")) => MsgKind::Twist,
        _ => return None,
    })
}

/// The fields a kind needs (paths; vectors need `x y z`, rotations also `w`).
fn needed(d: &MessageDescriptor, kind: MsgKind) -> Vec<&'static str> {
    match kind {
        MsgKind::Pose => vec![
            "pose.position.x",
            "pose.position.y",
            "pose.position.z",
            "pose.orientation.x",
            "pose.orientation.y",
            "pose.orientation.z",
            "pose.orientation.w",
        ],
        MsgKind::Tf if d.name() == "FrameTransforms" || has(d, "transforms") => vec!["transforms"],
        MsgKind::Tf => vec![
            "parent_frame_id",
            "child_frame_id",
            "translation.x",
            "translation.y",
            "translation.z",
            "rotation.x",
            "rotation.y",
            "rotation.z",
            "rotation.w",
        ],
        MsgKind::Wrench => vec![
            "force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z",
        ],
        MsgKind::JointState if has(d, "joints") => {
            vec!["joints.name", "joints.position", "joints.velocity"]
        }
        MsgKind::JointState => vec!["name", "position", "velocity"],
        MsgKind::Twist => vec![
            "linear.x",
            "linear.y",
            "linear.z",
            "angular.x",
            "angular.y",
            "angular.z",
        ],
        _ => vec![],
    }
}

fn check(d: &MessageDescriptor, kind: MsgKind) -> Result<(), ProtoError> {
    for path in needed(d, kind) {
        let mut cur = d.clone();
        let parts: Vec<&str> = path.split('.').collect();
        let mut missing = None;
        for (i, p) in parts.iter().enumerate() {
            match cur.get_field_by_name(p) {
                Some(f) if i + 1 < parts.len() => match f.kind().as_message() {
                    Some(m) => cur = m.clone(),
                    None => {
                        missing = Some((parts[..=i].join("."), cur.clone(), " (not a message)"));
                        break;
                    }
                },
                Some(_) => {}
                None => {
                    missing = Some((parts[..=i].join("."), cur.clone(), ""));
                    break;
                }
            }
        }
        if let Some((field, at, why)) = missing {
            let fields: Vec<String> = at.fields().map(|f| f.name().to_owned()).collect();
            return Err(ProtoError::MissingField {
                schema: d.full_name().into(),
                kind: kind.ros_name(),
                field: format!("{field}{why}"),
                fields: format!("{} has {}", at.full_name(), fields.join(", ")),
            });
        }
    }
    Ok(())
}

/// A decoder for one protobuf channel: the message descriptor, resolved once.
#[derive(Debug)]
pub struct ProtoDecoder {
    desc: MessageDescriptor,
    kind: MsgKind,
}

impl ProtoDecoder {
    /// Reads the channel's `FileDescriptorSet`, finds `schema` in it, tells its kind and
    /// checks that it has every field the kind needs.
    pub fn new(schema: &str, data: &[u8]) -> Result<Self, ProtoError> {
        let desc = descriptor(schema, data)?;
        let kind = guess(&desc).ok_or_else(|| ProtoError::Schema {
            schema: schema.into(),
            reason: format!(
                "not a type grapple reads (fields: {}); known: foxglove.PoseInFrame, foxglove.FrameTransform(s), a wrench (force, torque), a joint state (name, position, velocity), a twist (linear, angular)",
                desc.fields().map(|f| f.name().to_owned()).collect::<Vec<_>>().join(", ")
            ),
        })?;
        check(&desc, kind)?;
        Ok(Self { desc, kind })
    }

    /// The kind of message the channel carries.
    pub fn kind(&self) -> MsgKind {
        self.kind
    }

    /// Decodes one message.
    pub fn decode(&self, data: &[u8]) -> Result<Message, ProtoError> {
        let schema = self.desc.full_name();
        let m =
            DynamicMessage::decode(self.desc.clone(), data).map_err(|e| ProtoError::Decode {
                schema: schema.into(),
                reason: e.to_string(),
            })?;
        let r = Reader { schema };
        let stamp = r.stamp(&m)?;
        let frame_id = r.string(&m, "frame_id");
        let frames = |msg, frame_id| Message::Frames {
            msg,
            stamp_ns: stamp,
            frame_id,
        };
        Ok(match self.kind {
            MsgKind::Pose => {
                let pose = r.msg(&m, "pose")?;
                frames(
                    FrameMessage::Pose(StampedPose {
                        position: r.vec3(&pose, "position")?,
                        orientation: r.quat(&pose, "orientation")?,
                    }),
                    frame_id,
                )
            }
            MsgKind::Twist => frames(
                FrameMessage::Twist(StampedTwist {
                    linear: r.vec3(&m, "linear")?,
                    angular: r.vec3(&m, "angular")?,
                }),
                frame_id,
            ),
            MsgKind::Tf => self.transforms(&r, &m)?,
            kind => {
                let payload = match kind {
                    MsgKind::Wrench => Payload::Wrench(Wrench {
                        force: r.vec3(&m, "force")?,
                        torque: r.vec3(&m, "torque")?,
                    }),
                    _ => Payload::Joints(self.joint_state(&r, &m)?),
                };
                Message::Telemetry(Decoded {
                    payload,
                    stamp_ns: stamp,
                    frame_id: Some(frame_id),
                    child_frame_id: None,
                })
            }
        })
    }

    /// The transforms of a `foxglove.FrameTransforms` (its `transforms`) or of one
    /// `foxglove.FrameTransform`, stamped by the first one's stamp.
    fn transforms(&self, r: &Reader<'_>, m: &DynamicMessage) -> Result<Message, ProtoError> {
        let one = |t: &DynamicMessage| -> Result<Transform, ProtoError> {
            Ok(Transform {
                stamp_ns: r.stamp(t)?,
                parent: r.string(t, "parent_frame_id"),
                child: r.string(t, "child_frame_id"),
                translation: r.vec3(t, "translation")?,
                rotation: r.quat(t, "rotation")?,
            })
        };
        let list = if self.desc.get_field_by_name("transforms").is_some() {
            let v = m.get_field_by_name("transforms");
            let items = v.as_deref().and_then(Value::as_list).unwrap_or(&[]);
            items
                .iter()
                .filter_map(Value::as_message)
                .map(one)
                .collect::<Result<Vec<_>, _>>()?
        } else {
            vec![one(m)?]
        };
        let first = list.first().and_then(|t| t.stamp_ns);
        Ok(Message::Frames {
            msg: FrameMessage::Transforms(list),
            stamp_ns: first,
            frame_id: String::new(),
        })
    }

    /// The joint state of a `foxglove.JointStates` (one message per joint) or of a message
    /// with `name`, `position` and `velocity` arrays.
    fn joint_state(&self, r: &Reader<'_>, m: &DynamicMessage) -> Result<JointState, ProtoError> {
        let (names, position, velocity) = if self.desc.get_field_by_name("joints").is_some() {
            r.joints_per_message(m)?
        } else {
            r.joints_as_arrays(m)?
        };
        Ok(JointState {
            names,
            position: DVector::from_vec(position),
            velocity: DVector::from_vec(velocity),
        })
    }
}

/// Joint names, positions and velocities, in the same order.
type Joints = (Vec<String>, Vec<f64>, Vec<f64>);

struct Reader<'a> {
    schema: &'a str,
}

fn num(v: &Value) -> Option<f64> {
    match v {
        Value::F64(x) => Some(*x),
        Value::F32(x) => Some(f64::from(*x)),
        Value::I32(x) => Some(f64::from(*x)),
        Value::I64(x) => Some(*x as f64),
        Value::U32(x) => Some(f64::from(*x)),
        Value::U64(x) => Some(*x as f64),
        _ => None,
    }
}

impl Reader<'_> {
    fn err(&self, field: &str, reason: &str) -> ProtoError {
        ProtoError::Decode {
            schema: self.schema.into(),
            reason: format!("field `{field}` {reason}"),
        }
    }

    fn msg(&self, m: &DynamicMessage, f: &str) -> Result<DynamicMessage, ProtoError> {
        m.get_field_by_name(f)
            .as_deref()
            .and_then(Value::as_message)
            .cloned()
            .ok_or_else(|| self.err(f, "is missing or not a message"))
    }

    fn f64(&self, m: &DynamicMessage, f: &str) -> Result<f64, ProtoError> {
        m.get_field_by_name(f)
            .as_deref()
            .and_then(num)
            .ok_or_else(|| self.err(f, "is missing or not a number"))
    }

    fn f64s(&self, m: &DynamicMessage, f: &str) -> Result<Vec<f64>, ProtoError> {
        let v = m.get_field_by_name(f);
        let l = v
            .as_deref()
            .and_then(Value::as_list)
            .ok_or_else(|| self.err(f, "is missing or not repeated"))?;
        l.iter()
            .map(|x| num(x).ok_or_else(|| self.err(f, "has a non-number entry")))
            .collect()
    }

    fn vec3(&self, m: &DynamicMessage, f: &str) -> Result<Vector3<f64>, ProtoError> {
        let v = self.msg(m, f)?;
        Ok(Vector3::new(
            self.f64(&v, "x")?,
            self.f64(&v, "y")?,
            self.f64(&v, "z")?,
        ))
    }

    fn quat(&self, m: &DynamicMessage, f: &str) -> Result<UnitQuaternion<f64>, ProtoError> {
        let q = self.msg(m, f)?;
        let (x, y, z, w) = (
            self.f64(&q, "x")?,
            self.f64(&q, "y")?,
            self.f64(&q, "z")?,
            self.f64(&q, "w")?,
        );
        unit_quaternion(w, x, y, z).ok_or_else(|| self.err(f, "is not a rotation"))
    }

    fn string(&self, m: &DynamicMessage, f: &str) -> String {
        m.get_field_by_name(f)
            .as_deref()
            .and_then(Value::as_str)
            .unwrap_or_default()
            .to_owned()
    }

    /// `joints[]`, each with `name`, `position` and `velocity` (`foxglove.JointStates`).
    fn joints_per_message(&self, m: &DynamicMessage) -> Result<Joints, ProtoError> {
        let v = m.get_field_by_name("joints");
        let items = v.as_deref().and_then(Value::as_list).unwrap_or(&[]);
        let (mut names, mut position, mut velocity) = (Vec::new(), Vec::new(), Vec::new());
        for j in items.iter().filter_map(Value::as_message) {
            names.push(self.string(j, "name"));
            position.push(self.f64(j, "position")?);
            velocity.push(self.f64(j, "velocity")?);
        }
        Ok((names, position, velocity))
    }

    /// The arrays `name`, `position` and `velocity`, which must have one entry per name.
    fn joints_as_arrays(&self, m: &DynamicMessage) -> Result<Joints, ProtoError> {
        let names: Vec<String> = m
            .get_field_by_name("name")
            .as_deref()
            .and_then(Value::as_list)
            .unwrap_or(&[])
            .iter()
            .map(|v| v.as_str().unwrap_or_default().to_owned())
            .collect();
        let position = self.f64s(m, "position")?;
        let velocity = self.f64s(m, "velocity")?;
        if position.len() != names.len() || velocity.len() != names.len() {
            return Err(ProtoError::Decode {
                schema: self.schema.into(),
                reason: format!(
                    "field `position`/`velocity` has {}/{} entries for {} names",
                    position.len(),
                    velocity.len(),
                    names.len()
                ),
            });
        }
        Ok((names, position, velocity))
    }

    /// `timestamp` (`google.protobuf.Timestamp`), `None` when absent or zero.
    fn stamp(&self, m: &DynamicMessage) -> Result<Option<u64>, ProtoError> {
        if !m.has_field_by_name("timestamp") {
            return Ok(None);
        }
        let t = self.msg(m, "timestamp")?;
        let s = t
            .get_field_by_name("seconds")
            .as_deref()
            .and_then(Value::as_i64)
            .unwrap_or(0);
        let n = t
            .get_field_by_name("nanos")
            .as_deref()
            .and_then(Value::as_i32)
            .unwrap_or(0);
        let ns = u64::try_from(n).ok().and_then(|n| super::epoch_ns(s, n));
        let ns = ns.ok_or_else(|| {
            self.err(
                "timestamp",
                "is before the epoch, after 2554, or has nanos outside [0, 1e9)",
            )
        })?;
        Ok(Some(ns).filter(|x| *x != 0))
    }
}
