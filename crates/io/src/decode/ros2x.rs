//! ROS 2 CDR for the frame-carrying types: `geometry_msgs/PoseStamped`, `TwistStamped`,
//! `tf2_msgs/TFMessage` and `sensor_msgs/Imu` (field order as in ROS 2 Humble/Jazzy).

use super::{FrameMessage, ImuSample, Message, MsgKind, StampedPose, StampedTwist, Transform};
use crate::json::MessageError;
use crate::ros2::{DecodeError, Header, Point, Quaternion, Vector3, ns_from_time};
use serde::Deserialize;

#[derive(Deserialize)]
struct PoseStamped {
    header: Header,
    position: Point,
    orientation: Quaternion,
}

#[derive(Deserialize)]
struct TwistStamped {
    header: Header,
    linear: Vector3,
    angular: Vector3,
}

#[derive(Deserialize)]
struct TransformStamped {
    header: Header,
    #[serde(with = "crate::ros2::cdr_string")]
    child_frame_id: String,
    translation: Vector3,
    rotation: Quaternion,
}

#[derive(Deserialize)]
struct TfMessage {
    transforms: Vec<TransformStamped>,
}

#[derive(Deserialize)]
struct Imu {
    header: Header,
    orientation: Quaternion,
    orientation_covariance: [f64; 9],
    angular_velocity: Vector3,
    angular_velocity_covariance: [f64; 9],
}

fn cdr<T: for<'de> Deserialize<'de>>(schema: &'static str, data: &[u8]) -> Result<T, DecodeError> {
    match data {
        [0, 0 | 1, _, _, ..] => {}
        _ => {
            return Err(DecodeError::Encapsulation {
                schema,
                header: data.iter().take(4).copied().collect(),
            });
        }
    }
    cdr::deserialize_from(data, cdr::Bounded(data.len() as u64))
        .map_err(|source| DecodeError::Cdr { schema, source })
}

fn quat(
    schema: &'static str,
    field: &'static str,
    q: &Quaternion,
) -> Result<nalgebra::UnitQuaternion<f64>, DecodeError> {
    super::unit_quaternion(q.w, q.x, q.y, q.z).ok_or(DecodeError::Field {
        schema,
        field,
        reason: "is not a rotation (zero or not finite)".into(),
    })
}

fn stamp(schema: &'static str, h: &Header) -> Result<Option<u64>, DecodeError> {
    Ok(Some(ns_from_time(schema, h.stamp)?).filter(|s| *s != 0))
}

/// Decodes CDR bytes of a frame-carrying kind.
pub(super) fn decode(kind: MsgKind, data: &[u8]) -> Result<Message, MessageError> {
    let schema = kind.ros_name();
    let frames = |msg, h: Header| -> Result<Message, MessageError> {
        Ok(Message::Frames {
            msg,
            stamp_ns: stamp(schema, &h)?,
            frame_id: h.frame_id,
        })
    };
    match kind {
        MsgKind::Pose => {
            let m: PoseStamped = cdr(schema, data)?;
            let p = StampedPose {
                position: m.position.into(),
                orientation: quat(schema, "pose.orientation", &m.orientation)?,
            };
            frames(FrameMessage::Pose(p), m.header)
        }
        MsgKind::Twist => {
            let m: TwistStamped = cdr(schema, data)?;
            let t = StampedTwist {
                linear: m.linear.into(),
                angular: m.angular.into(),
            };
            frames(FrameMessage::Twist(t), m.header)
        }
        MsgKind::Tf => {
            let m: TfMessage = cdr(schema, data)?;
            let mut out = Vec::with_capacity(m.transforms.len());
            for t in m.transforms {
                out.push(Transform {
                    stamp_ns: stamp(schema, &t.header)?,
                    parent: t.header.frame_id,
                    child: t.child_frame_id,
                    translation: t.translation.into(),
                    rotation: quat(schema, "transforms[].transform.rotation", &t.rotation)?,
                });
            }
            let first = out.first().and_then(|t| t.stamp_ns);
            Ok(Message::Frames {
                msg: FrameMessage::Transforms(out),
                stamp_ns: first,
                frame_id: String::new(),
            })
        }
        _ => {
            let m: Imu = cdr(schema, data)?;
            let s = ImuSample {
                orientation: if m.orientation_covariance[0] == -1.0 {
                    None
                } else {
                    Some(quat(schema, "orientation", &m.orientation)?)
                },
                angular_velocity: (m.angular_velocity_covariance[0] != -1.0)
                    .then(|| m.angular_velocity.into()),
            };
            frames(FrameMessage::Imu(s), m.header)
        }
    }
}
