//! One decoder per channel, over every encoding grapple reads: ROS 2 CDR (`cdr`), JSON
//! (`json`), ROS 1 (`ros1`, [`ros1`]) and protobuf (`protobuf`, [`protobuf`], from the
//! file's own `FileDescriptorSet`). Besides the four telemetry types of
//! [`crate::ros2::Decoded`] it decodes the messages real systems carry the base state
//! in: poses, twists, TF transforms and IMU samples ([`FrameMessage`]).
//!
//! A channel's [`MsgKind`] comes from its schema name (ROS types, `pkg/Type` or
//! `pkg/msg/Type`) or, for protobuf, from the Foxglove schema name or the message's field
//! names (see [`protobuf`]). See docs/design.md section 18.

pub mod protobuf;
pub mod ros1;
mod ros2x;

use crate::json::{MessageError, decode_any, normalize_schema_name};
use crate::mcap_read::ChannelInfo;
use crate::ros2::{Decoded, decode_message_reusing};
use nalgebra::{UnitQuaternion, Vector3};

/// What a channel's messages carry, whatever the encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MsgKind {
    /// `nav_msgs/Odometry`: pose in the header frame, twist in the child frame.
    Odometry,
    /// `sensor_msgs/JointState`.
    JointState,
    /// `geometry_msgs/WrenchStamped` (protobuf: a message with `force` and `torque`).
    Wrench,
    /// `geometry_msgs/Inertia`.
    Inertia,
    /// `geometry_msgs/PoseStamped` or `foxglove.PoseInFrame`.
    Pose,
    /// `geometry_msgs/TwistStamped` (protobuf: a message with `linear` and `angular`).
    Twist,
    /// `tf2_msgs/TFMessage` or `foxglove.FrameTransform(s)`.
    Tf,
    /// `sensor_msgs/Imu`.
    Imu,
}

impl MsgKind {
    /// The ROS type name (`pkg/msg/Type`) of the kind.
    pub fn ros_name(self) -> &'static str {
        match self {
            MsgKind::Odometry => "nav_msgs/msg/Odometry",
            MsgKind::JointState => "sensor_msgs/msg/JointState",
            MsgKind::Wrench => "geometry_msgs/msg/WrenchStamped",
            MsgKind::Inertia => "geometry_msgs/msg/Inertia",
            MsgKind::Pose => "geometry_msgs/msg/PoseStamped",
            MsgKind::Twist => "geometry_msgs/msg/TwistStamped",
            MsgKind::Tf => "tf2_msgs/msg/TFMessage",
            MsgKind::Imu => "sensor_msgs/msg/Imu",
        }
    }

    /// Every kind.
    pub const ALL: [MsgKind; 8] = [
        MsgKind::Odometry,
        MsgKind::JointState,
        MsgKind::Wrench,
        MsgKind::Inertia,
        MsgKind::Pose,
        MsgKind::Twist,
        MsgKind::Tf,
        MsgKind::Imu,
    ];

    /// The kind of a ROS type name (`pkg/Type` or `pkg/msg/Type`).
    pub fn from_ros_name(name: &str) -> Option<MsgKind> {
        let n = normalize_schema_name(name);
        MsgKind::ALL.into_iter().find(|k| k.ros_name() == n)
    }
}

/// The kind of a channel's messages, if grapple reads it (protobuf: from its schema's
/// descriptor; see [`protobuf::kind_of`]).
pub fn kind_of(channel: &ChannelInfo) -> Option<MsgKind> {
    match channel.message_encoding.as_str() {
        "protobuf" => protobuf::kind_of(&channel.schema_name, &channel.schema_data),
        "cdr" | "ros1" => MsgKind::from_ros_name(&channel.schema_name),
        "json" => MsgKind::from_ros_name(&channel.schema_name).filter(|k| {
            matches!(
                k,
                MsgKind::Odometry | MsgKind::JointState | MsgKind::Wrench | MsgKind::Inertia
            )
        }),
        _ => None,
    }
}

/// A rigid transform: the pose of `child` in `parent` (`p_parent = R p_child + t`).
#[derive(Debug, Clone, PartialEq)]
pub struct Transform {
    /// Header stamp, ns since the Unix epoch (`None`: zero, never set).
    pub stamp_ns: Option<u64>,
    /// Parent frame id.
    pub parent: String,
    /// Child frame id.
    pub child: String,
    /// Origin of the child in the parent frame, m.
    pub translation: Vector3<f64>,
    /// Rotation child -> parent.
    pub rotation: UnitQuaternion<f64>,
}

/// A stamped pose: the pose of a body in `frame_id`.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedPose {
    /// Position of the body's origin, `frame_id` frame, m.
    pub position: Vector3<f64>,
    /// Rotation body -> `frame_id`.
    pub orientation: UnitQuaternion<f64>,
}

/// A stamped twist: linear and angular velocity expressed in `frame_id`.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedTwist {
    /// Linear velocity, m/s.
    pub linear: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular: Vector3<f64>,
}

/// An IMU sample (`sensor_msgs/Imu`), in the IMU's frame (`frame_id`).
#[derive(Debug, Clone, PartialEq)]
pub struct ImuSample {
    /// Orientation of the IMU frame in a world-fixed frame; `None` when
    /// `orientation_covariance[0] = -1` (REP 145: not available).
    pub orientation: Option<UnitQuaternion<f64>>,
    /// Angular velocity, IMU frame, rad/s; `None` when `angular_velocity_covariance[0] = -1`.
    pub angular_velocity: Option<Vector3<f64>>,
}

/// The content of a frame-carrying message.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameMessage {
    /// A pose.
    Pose(StampedPose),
    /// A twist.
    Twist(StampedTwist),
    /// Transforms (each with its own stamp and frames).
    Transforms(Vec<Transform>),
    /// An IMU sample.
    Imu(ImuSample),
}

/// A decoded message: telemetry (the four types the aligner takes as they are) or a frame
/// message (the base-state sources and TF).
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// Odometry, joint state, wrench or inertia.
    Telemetry(Decoded),
    /// Pose, twist, TF or IMU, with the header's stamp and frame.
    Frames {
        /// Content.
        msg: FrameMessage,
        /// Header stamp, ns since the Unix epoch (`None`: no header, or zero).
        stamp_ns: Option<u64>,
        /// Header frame id (empty when absent).
        frame_id: String,
    },
}

impl Message {
    /// The header stamp, if any.
    pub fn stamp_ns(&self) -> Option<u64> {
        match self {
            Message::Telemetry(d) => d.stamp_ns,
            Message::Frames { stamp_ns, .. } => *stamp_ns,
        }
    }
}

/// Why a message (or a channel) could not be decoded: one line naming the field.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// CDR or JSON decoding failed.
    #[error(transparent)]
    Message(#[from] MessageError),
    /// ROS 1 decoding failed.
    #[error(transparent)]
    Ros1(#[from] ros1::Ros1Error),
    /// Protobuf decoding failed, or the schema lacks a field grapple needs.
    #[error(transparent)]
    Protobuf(#[from] protobuf::ProtoError),
    /// The channel's encoding or type is not one grapple reads.
    #[error("schema `{schema}` ({encoding}) is not a type grapple reads")]
    Unsupported {
        /// Schema name.
        schema: String,
        /// Message encoding.
        encoding: String,
    },
}

/// A channel's decoder: built once per channel (protobuf parses the descriptor set then),
/// used for every message.
#[derive(Debug)]
pub struct ChannelDecoder {
    kind: MsgKind,
    encoding: Encoding,
    schema_name: String,
}

#[derive(Debug)]
enum Encoding {
    Cdr,
    Json,
    Ros1,
    Protobuf(Box<protobuf::ProtoDecoder>),
}

impl ChannelDecoder {
    /// A decoder for `channel`; fails when the encoding or type is unknown, or when a
    /// protobuf schema lacks a field its kind needs (the error names the field).
    pub fn new(channel: &ChannelInfo) -> Result<Self, DecodeError> {
        let unsupported = || DecodeError::Unsupported {
            schema: channel.schema_name.clone(),
            encoding: channel.message_encoding.clone(),
        };
        let encoding = match channel.message_encoding.as_str() {
            "cdr" => Encoding::Cdr,
            "json" => Encoding::Json,
            "ros1" => Encoding::Ros1,
            "protobuf" => Encoding::Protobuf(Box::new(protobuf::ProtoDecoder::new(
                &channel.schema_name,
                &channel.schema_data,
            )?)),
            _ => return Err(unsupported()),
        };
        let kind = match &encoding {
            Encoding::Protobuf(p) => p.kind(),
            _ => kind_of(channel).ok_or_else(unsupported)?,
        };
        Ok(Self {
            kind,
            encoding,
            schema_name: channel.schema_name.clone(),
        })
    }

    /// The kind of message this channel carries.
    pub fn kind(&self) -> MsgKind {
        self.kind
    }

    /// Decodes one message.
    pub fn decode(&self, data: &[u8]) -> Result<Message, DecodeError> {
        self.decode_reusing(data, None)
    }

    /// Decodes one message as [`ChannelDecoder::decode`] does, in the allocations of
    /// `spare`, a message of this channel the caller is done with: a CDR Odometry,
    /// JointState or WrenchStamped keeps the spare's frame ids and joint names when they
    /// are unchanged, so a steady channel decodes without allocating (other encodings and
    /// types ignore it). See docs/design.md section 6.
    pub fn decode_reusing(
        &self,
        data: &[u8],
        spare: Option<Message>,
    ) -> Result<Message, DecodeError> {
        match &self.encoding {
            Encoding::Cdr => match self.kind {
                MsgKind::Pose | MsgKind::Twist | MsgKind::Tf | MsgKind::Imu => {
                    Ok(ros2x::decode(self.kind, data)?)
                }
                // The kind came from the schema name, so its ROS name is the schema.
                _ => {
                    let spare = match spare {
                        Some(Message::Telemetry(d)) => Some(d),
                        _ => None,
                    };
                    let d = decode_message_reusing(self.kind.ros_name(), data, spare)
                        .map_err(MessageError::from)?;
                    Ok(Message::Telemetry(d))
                }
            },
            Encoding::Json => Ok(Message::Telemetry(decode_any(
                "json",
                &self.schema_name,
                data,
            )?)),
            Encoding::Ros1 => Ok(ros1::decode(self.kind, data)?),
            Encoding::Protobuf(p) => Ok(p.decode(data)?),
        }
    }
}

/// Nanoseconds since the Unix epoch of a header stamp of `sec` s and `nanos` ns, or
/// `None` when it is not one: before the epoch, `nanos` outside [0, 1e9), or past what
/// u64 nanoseconds hold (the year 2554). See docs/design.md section 18.
pub fn epoch_ns(sec: i64, nanos: u64) -> Option<u64> {
    if nanos >= 1_000_000_000 {
        return None;
    }
    u64::try_from(sec)
        .ok()?
        .checked_mul(1_000_000_000)?
        .checked_add(nanos)
}

/// A unit quaternion from `(w, x, y, z)` as decoders read it: within 1e-6 of unit norm it
/// is kept as is (bit-exact with the writer), farther it is normalised; zero or non-finite
/// is `None`.
pub fn unit_quaternion(w: f64, x: f64, y: f64, z: f64) -> Option<UnitQuaternion<f64>> {
    let q = nalgebra::Quaternion::new(w, x, y, z);
    let n = q.norm();
    if !n.is_finite() || n < 1e-6 {
        None
    } else if (n - 1.0).abs() <= 1e-6 {
        Some(UnitQuaternion::new_unchecked(q))
    } else {
        Some(UnitQuaternion::from_quaternion(q))
    }
}

#[cfg(test)]
mod tests {
    use super::epoch_ns;

    #[test]
    fn epoch_ns_refuses_what_u64_nanoseconds_cannot_hold() {
        assert_eq!(epoch_ns(1, 5), Some(1_000_000_005));
        assert_eq!(epoch_ns(-1, 0), None);
        assert_eq!(epoch_ns(0, 1_000_000_000), None);
        assert_eq!(epoch_ns(18_446_744_073, 709_551_615), Some(u64::MAX));
        assert_eq!(epoch_ns(18_446_744_073, 709_551_616), None);
        assert_eq!(epoch_ns(i64::MAX, 0), None);
    }
}
