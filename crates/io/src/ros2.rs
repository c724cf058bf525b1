//! ROS 2 messages in CDR: the message structs grapple writes and reads, conversion from
//! and to [`Payload`], and the `ros2msg` schema text of each type.
//!
//! Messages are plain CDR, little-endian, with the 4-byte encapsulation header
//! `00 01 00 00` (what rmw implementations and rosbag2 store); alignment is relative to the
//! end of that header. Strings carry a `u32` length that includes the terminating NUL;
//! sequences a `u32` element count; fixed arrays (`float64[36]`) no length at all.
//! Decoding never panics: every length is checked against the bytes left before it is
//! used (so a garbage length cannot trigger a huge allocation) and strings are checked for
//! UTF-8. Odometry, JointState and WrenchStamped are read by a hand-written reader
//! (`reader`) as borrowed views and only then made owned, in the allocations of a spare
//! message when the caller lends one (`decoding`); Inertia goes through serde (`wire`).
//!
//! # Schemas
//! The `.msg` definitions (ROS 2 Humble/Jazzy `common_interfaces` and `rcl_interfaces`,
//! comments trimmed) live in `schemas/ros2msg/<pkg>/<Type>.msg` and are compiled in with
//! `include_str!`. [`schema_text`] builds the `ros2msg` schema rosbag2 writes: the
//! top-level definition, then for each dependency (depth first, each once) a line of 80
//! `=`, a line `MSG: pkg/Type` and its definition. To add a type: add its `.msg` file and a
//! `def!` line in `DEFS` naming its direct dependencies (a unit test checks them).
//! See docs/design.md section 6.

use serde::Serialize;
use thiserror::Error;

use crate::topics::{self, Frames};
use grapple_physics::telemetry::{Payload, Role, Sample};

mod decoding;
mod reader;
mod wire;
pub use decoding::{decode, decode_message, decode_message_reusing};
pub use wire::*;

/// The top-level schemas [`decode`] understands (`pkg/msg/Type`).
pub const KNOWN_SCHEMAS: [&str; 4] = [
    topics::ODOMETRY_SCHEMA,
    topics::JOINT_STATE_SCHEMA,
    topics::WRENCH_STAMPED_SCHEMA,
    topics::INERTIA_SCHEMA,
];

/// Why a sample could not be encoded.
#[derive(Debug, Error)]
pub enum EncodeError {
    /// The payload does not belong on the channel's role.
    #[error("cannot encode a {payload} payload on a `{role}` channel")]
    PayloadMismatch {
        /// Role name of the channel.
        role: &'static str,
        /// Payload kind.
        payload: &'static str,
    },
    /// The header stamp does not fit `builtin_interfaces/Time` (int32 seconds).
    #[error("header stamp {stamp_ns} ns is beyond builtin_interfaces/Time (int32 seconds)")]
    StampOutOfRange {
        /// The stamp, ns since the Unix epoch.
        stamp_ns: u64,
    },
    /// The CDR serializer failed.
    #[error("cannot serialize {schema} as CDR: {source}")]
    Cdr {
        /// The message type.
        schema: &'static str,
        /// The serializer's error.
        source: cdr::Error,
    },
}

/// Why a message could not be decoded.
#[derive(Debug, Error)]
pub enum DecodeError {
    /// The schema is not one grapple reads.
    #[error("unknown schema `{schema}`; known schemas: {}", KNOWN_SCHEMAS.join(", "))]
    UnknownSchema {
        /// The schema name as found.
        schema: String,
    },
    /// The encapsulation header is missing or not plain CDR.
    #[error("{schema}: not plain CDR (encapsulation header {header:02x?})")]
    Encapsulation {
        /// The message type.
        schema: &'static str,
        /// The first bytes of the message (up to 4).
        header: Vec<u8>,
    },
    /// The bytes do not deserialize as the schema (truncated, bad string, ...): the serde
    /// path, for Inertia and the frame-carrying types (`decode::ros2x`).
    #[error("{schema}: invalid CDR: {source}")]
    Cdr {
        /// The message type.
        schema: &'static str,
        /// The deserializer's error.
        source: cdr::Error,
    },
    /// The message ends before a field, or a length or count claims more bytes than are
    /// left: the hand-written reader of Odometry, JointState and WrenchStamped
    /// (`ros2/reader.rs`, docs/design.md section 6).
    #[error("{schema}: invalid CDR: `{field}` at byte {at} needs {need} bytes, {left} left")]
    Truncated {
        /// The message type.
        schema: &'static str,
        /// The field being read.
        field: &'static str,
        /// Byte offset in the message (encapsulation header included).
        at: usize,
        /// Bytes the field needs (a string's or sequence's claimed length).
        need: usize,
        /// Bytes left in the message.
        left: usize,
    },
    /// The message deserialized but a field is unusable (a string not UTF-8, a stamp or
    /// quaternion out of range, arrays of unequal lengths).
    #[error("{schema}: field `{field}` {reason}")]
    Field {
        /// The message type.
        schema: &'static str,
        /// The field path.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

/// A decoded message: the payload plus the header information it carried.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    /// The content.
    pub payload: Payload,
    /// `header.stamp`, ns since the Unix epoch (`None`: the type has no header, or the
    /// publisher left the stamp at zero, i.e. never set it).
    pub stamp_ns: Option<u64>,
    /// `header.frame_id` (`None`: the type has no header).
    pub frame_id: Option<String>,
    /// `child_frame_id` (odometry only).
    pub child_frame_id: Option<String>,
}

/// `builtin_interfaces/Time` from ns since the Unix epoch.
pub fn time_from_ns(stamp_ns: u64) -> Result<Time, EncodeError> {
    let sec = i32::try_from(stamp_ns / 1_000_000_000)
        .map_err(|_| EncodeError::StampOutOfRange { stamp_ns })?;
    // The remainder is below 1e9, so it fits u32.
    let nanosec = (stamp_ns % 1_000_000_000) as u32;
    Ok(Time { sec, nanosec })
}

/// ns since the Unix epoch from `builtin_interfaces/Time` (`schema` names the message in
/// errors); negative seconds and `nanosec >= 1e9` are rejected.
pub fn ns_from_time(schema: &'static str, t: Time) -> Result<u64, DecodeError> {
    let field = |reason: String| DecodeError::Field {
        schema,
        field: "header.stamp",
        reason,
    };
    if t.sec < 0 {
        return Err(field(format!("is before the Unix epoch (sec = {})", t.sec)));
    }
    if t.nanosec >= 1_000_000_000 {
        return Err(field(format!("has nanosec = {} >= 1e9", t.nanosec)));
    }
    Ok(u64::from(t.sec.unsigned_abs()) * 1_000_000_000 + u64::from(t.nanosec))
}

/// Encodes a sample as the CDR bytes of its channel's ROS 2 message
/// ([`topics::schema_name`]); header stamp from `stamp_ns`, frame ids from `frames`.
pub fn encode(sample: &Sample, frames: &Frames) -> Result<Vec<u8>, EncodeError> {
    let role = sample.channel.role;
    let header = || -> Result<Header, EncodeError> {
        Ok(Header {
            stamp: time_from_ns(sample.stamp_ns)?,
            frame_id: frames.header_frame(role).to_owned(),
        })
    };
    match (role, &sample.payload) {
        (Role::Base, Payload::Base(b)) => {
            let msg = Odometry {
                header: header()?,
                child_frame_id: frames.child_frame(role).unwrap_or_default().to_owned(),
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Point::from(&b.position),
                        orientation: Quaternion::from(&b.orientation),
                    },
                    covariance: [0.0; 36],
                },
                twist: TwistWithCovariance {
                    twist: Twist {
                        linear: Vector3::from(&b.linear_velocity),
                        angular: Vector3::from(&b.angular_velocity),
                    },
                    covariance: [0.0; 36],
                },
            };
            to_cdr(topics::ODOMETRY_SCHEMA, &msg)
        }
        (Role::Joints, Payload::Joints(j)) => {
            let msg = JointState {
                header: header()?,
                name: j.names.clone(),
                position: j.position.iter().copied().collect(),
                velocity: j.velocity.iter().copied().collect(),
                effort: Vec::new(),
            };
            to_cdr(topics::JOINT_STATE_SCHEMA, &msg)
        }
        (Role::Wrist | Role::Contact, Payload::Wrench(w)) => {
            let msg = WrenchStamped {
                header: header()?,
                wrench: Wrench {
                    force: Vector3::from(&w.force),
                    torque: Vector3::from(&w.torque),
                },
            };
            to_cdr(topics::WRENCH_STAMPED_SCHEMA, &msg)
        }
        (Role::ObjectInertia, Payload::Inertia(p)) => {
            let i = &p.inertia;
            let msg = Inertia {
                m: p.mass,
                com: Vector3::from(&p.com),
                ixx: i[(0, 0)],
                ixy: i[(0, 1)],
                ixz: i[(0, 2)],
                iyy: i[(1, 1)],
                iyz: i[(1, 2)],
                izz: i[(2, 2)],
            };
            to_cdr(topics::INERTIA_SCHEMA, &msg)
        }
        (role, payload) => Err(EncodeError::PayloadMismatch {
            role: role.name(),
            payload: payload_kind(payload),
        }),
    }
}

/// The full `ros2msg` schema text of a type (`pkg/msg/Type` or `pkg/Type`): its definition
/// followed by every dependency's, as rosbag2 writes it. `None` for a type not in `DEFS`.
pub fn schema_text(schema_name: &str) -> Option<String> {
    let root = find_def(&short_name(schema_name))?;
    let mut out = format!("{}\n", root.text.trim_end());
    let mut seen = vec![root.name];
    let mut stack: Vec<&str> = root.deps.iter().rev().copied().collect();
    while let Some(name) = stack.pop() {
        if seen.contains(&name) {
            continue;
        }
        seen.push(name);
        let def = find_def(name)?;
        out.push_str(&"=".repeat(80));
        out.push_str(&format!("\nMSG: {name}\n{}\n", def.text.trim_end()));
        stack.extend(def.deps.iter().rev());
    }
    Some(out)
}

/// One `.msg` definition: `pkg/Type`, its text, its direct dependencies.
struct MsgDef {
    name: &'static str,
    text: &'static str,
    deps: &'static [&'static str],
}

macro_rules! def {
    ($pkg:literal, $ty:literal, [$($dep:literal),*]) => {
        MsgDef {
            name: concat!($pkg, "/", $ty),
            text: include_str!(concat!("../../../schemas/ros2msg/", $pkg, "/", $ty, ".msg")),
            deps: &[$($dep),*],
        }
    };
}

const DEFS: &[MsgDef] = &[
    def!("builtin_interfaces", "Time", []),
    def!("std_msgs", "Header", ["builtin_interfaces/Time"]),
    def!("geometry_msgs", "Point", []),
    def!("geometry_msgs", "Quaternion", []),
    def!(
        "geometry_msgs",
        "Pose",
        ["geometry_msgs/Point", "geometry_msgs/Quaternion"]
    ),
    def!(
        "geometry_msgs",
        "PoseWithCovariance",
        ["geometry_msgs/Pose"]
    ),
    def!("geometry_msgs", "Vector3", []),
    def!("geometry_msgs", "Twist", ["geometry_msgs/Vector3"]),
    def!(
        "geometry_msgs",
        "TwistWithCovariance",
        ["geometry_msgs/Twist"]
    ),
    def!("geometry_msgs", "Wrench", ["geometry_msgs/Vector3"]),
    def!(
        "geometry_msgs",
        "WrenchStamped",
        ["std_msgs/Header", "geometry_msgs/Wrench"]
    ),
    def!("geometry_msgs", "Inertia", ["geometry_msgs/Vector3"]),
    def!(
        "nav_msgs",
        "Odometry",
        [
            "std_msgs/Header",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/TwistWithCovariance"
        ]
    ),
    def!("sensor_msgs", "JointState", ["std_msgs/Header"]),
];

fn find_def(short: &str) -> Option<&'static MsgDef> {
    DEFS.iter().find(|d| d.name == short)
}

/// The `pkg/msg/Type` of a known top-level schema named `pkg/msg/Type` or `pkg/Type`.
fn known_schema(name: &str) -> Option<&'static str> {
    // Fast path, no allocation: the usual full name (called for every message).
    if let Some(k) = KNOWN_SCHEMAS.iter().copied().find(|k| *k == name) {
        return Some(k);
    }
    let short = short_name(name);
    KNOWN_SCHEMAS
        .iter()
        .copied()
        .find(|k| short_name(k) == short)
}

fn short_name(name: &str) -> String {
    match name.split('/').collect::<Vec<_>>()[..] {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_owned(),
    }
}

fn to_cdr<T: Serialize>(schema: &'static str, msg: &T) -> Result<Vec<u8>, EncodeError> {
    cdr::serialize::<_, _, cdr::CdrLe>(msg, cdr::Infinite)
        .map_err(|source| EncodeError::Cdr { schema, source })
}

/// How far from 1 an orientation quaternion's norm may be: closer is rounding (it is
/// normalised), further is not an orientation (the message is refused and counted).
pub const UNIT_TOLERANCE: f64 = 1e-3;

fn payload_kind(p: &Payload) -> &'static str {
    match p {
        Payload::Base(_) => "base",
        Payload::Joints(_) => "joints",
        Payload::Wrench(_) => "wrench",
        Payload::Inertia(_) => "inertia",
    }
}

#[cfg(test)]
mod reader_tests;
#[cfg(test)]
pub(crate) mod tests;
