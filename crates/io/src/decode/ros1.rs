//! ROS 1 messages (`ros1` message encoding, `ros1msg` schemas): a hand-written
//! little-endian reader for the seven types grapple reads.
//!
//! ROS 1 serialization has no alignment and no field names: fields in `.msg` order,
//! little-endian; `string` is a `u32` byte length then the bytes (no NUL); `T[]` a `u32`
//! count then the elements; `T[N]` the elements only; `time` two `u32` (sec, nsec);
//! `std_msgs/Header` is `uint32 seq`, `time stamp`, `string frame_id`. The layouts are
//! fixed by the type names (ROS 1 Noetic `common_msgs`), so the schema text is not parsed.
//! Every length is checked against the bytes left, so a bad length cannot allocate.

use super::{
    FrameMessage, ImuSample, Message, MsgKind, StampedPose, StampedTwist, Transform,
    unit_quaternion,
};
use crate::ros2::Decoded;
use grapple_physics::telemetry::{BaseState, InertialParameters, JointState, Payload, Wrench};
use nalgebra::{DVector, Matrix3, UnitQuaternion, Vector3};

/// Why a ROS 1 message could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum Ros1Error {
    /// The message ends before a field.
    #[error("{schema} (ros1): message ends at byte {at} while reading `{field}`")]
    Short {
        /// Message type.
        schema: &'static str,
        /// Field being read.
        field: &'static str,
        /// Byte offset.
        at: usize,
    },
    /// A field has an unusable value.
    #[error("{schema} (ros1): field `{field}` {reason}")]
    Field {
        /// Message type.
        schema: &'static str,
        /// Field.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
}

struct Cursor<'a> {
    data: &'a [u8],
    at: usize,
    schema: &'static str,
}

impl Cursor<'_> {
    fn take(&mut self, n: usize, field: &'static str) -> Result<&[u8], Ros1Error> {
        let end = self.at.checked_add(n).filter(|e| *e <= self.data.len());
        let Some(end) = end else {
            return Err(Ros1Error::Short {
                schema: self.schema,
                field,
                at: self.at,
            });
        };
        let s = &self.data[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, Ros1Error> {
        let b = self.take(4, field)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, Ros1Error> {
        let b = self.take(8, field)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }

    fn vec3(&mut self, field: &'static str) -> Result<Vector3<f64>, Ros1Error> {
        Ok(Vector3::new(
            self.f64(field)?,
            self.f64(field)?,
            self.f64(field)?,
        ))
    }

    fn quat(&mut self, field: &'static str) -> Result<UnitQuaternion<f64>, Ros1Error> {
        let (x, y, z, w) = (
            self.f64(field)?,
            self.f64(field)?,
            self.f64(field)?,
            self.f64(field)?,
        );
        unit_quaternion(w, x, y, z).ok_or(Ros1Error::Field {
            schema: self.schema,
            field,
            reason: "is not a rotation (zero or not finite)".into(),
        })
    }

    fn string(&mut self, field: &'static str) -> Result<String, Ros1Error> {
        let n = self.u32(field)? as usize;
        let b = self.take(n, field)?;
        String::from_utf8(b.to_vec()).map_err(|_| Ros1Error::Field {
            schema: self.schema,
            field,
            reason: "is not UTF-8".into(),
        })
    }

    fn f64_seq(&mut self, field: &'static str) -> Result<Vec<f64>, Ros1Error> {
        let n = self.u32(field)? as usize;
        if n.saturating_mul(8) > self.data.len() - self.at {
            return Err(Ros1Error::Short {
                schema: self.schema,
                field,
                at: self.at,
            });
        }
        (0..n).map(|_| self.f64(field)).collect()
    }

    fn skip_f64s(&mut self, n: usize, field: &'static str) -> Result<(), Ros1Error> {
        self.take(n * 8, field).map(|_| ())
    }

    /// `std_msgs/Header`: (stamp, frame_id).
    fn header(&mut self) -> Result<(Option<u64>, String), Ros1Error> {
        self.u32("header.seq")?;
        let sec = self.u32("header.stamp.sec")?;
        let nsec = self.u32("header.stamp.nsec")?;
        if nsec >= 1_000_000_000 {
            return Err(Ros1Error::Field {
                schema: self.schema,
                field: "header.stamp.nsec",
                reason: format!("is {nsec} >= 1e9"),
            });
        }
        let stamp = u64::from(sec) * 1_000_000_000 + u64::from(nsec);
        Ok((
            Some(stamp).filter(|s| *s != 0),
            self.string("header.frame_id")?,
        ))
    }
}

/// Decodes ROS 1 bytes of a message of `kind`.
pub fn decode(kind: MsgKind, data: &[u8]) -> Result<Message, Ros1Error> {
    let mut c = Cursor {
        data,
        at: 0,
        schema: kind.ros_name(),
    };
    match kind {
        MsgKind::Odometry => odometry(&mut c),
        MsgKind::JointState => joint_state(&mut c),
        MsgKind::Wrench => wrench(&mut c),
        MsgKind::Inertia => inertia(&mut c),
        MsgKind::Pose => pose(&mut c),
        MsgKind::Twist => twist(&mut c),
        MsgKind::Tf => transforms(&mut c),
        MsgKind::Imu => imu(&mut c),
    }
}

/// A telemetry message with the header `(stamp, frame)` read before its payload.
fn telemetry(
    payload: Payload,
    (stamp_ns, frame): (Option<u64>, String),
    child: Option<String>,
) -> Message {
    Message::Telemetry(Decoded {
        payload,
        stamp_ns,
        frame_id: Some(frame),
        child_frame_id: child,
    })
}

/// A frame message with the header `(stamp, frame)` read before it.
fn frames(msg: FrameMessage, (stamp_ns, frame_id): (Option<u64>, String)) -> Message {
    Message::Frames {
        msg,
        stamp_ns,
        frame_id,
    }
}

/// `nav_msgs/Odometry`: pose in the header frame, twist in the child frame (covariances
/// skipped).
fn odometry(c: &mut Cursor<'_>) -> Result<Message, Ros1Error> {
    let h = c.header()?;
    let child = c.string("child_frame_id")?;
    let position = c.vec3("pose.pose.position")?;
    let orientation = c.quat("pose.pose.orientation")?;
    c.skip_f64s(36, "pose.covariance")?;
    let linear_velocity = c.vec3("twist.twist.linear")?;
    let angular_velocity = c.vec3("twist.twist.angular")?;
    c.skip_f64s(36, "twist.covariance")?;
    let b = BaseState {
        position,
        orientation,
        linear_velocity,
        angular_velocity,
    };
    Ok(telemetry(Payload::Base(b), h, Some(child)))
}

/// `sensor_msgs/JointState`: names, positions and velocities of as many joints (efforts
/// are not read).
fn joint_state(c: &mut Cursor<'_>) -> Result<Message, Ros1Error> {
    let h = c.header()?;
    let n = c.u32("name")? as usize;
    if n > c.data.len() / 4 {
        return Err(Ros1Error::Short {
            schema: c.schema,
            field: "name",
            at: c.at,
        });
    }
    let names = (0..n)
        .map(|_| c.string("name"))
        .collect::<Result<Vec<_>, _>>()?;
    let position = c.f64_seq("position")?;
    let velocity = c.f64_seq("velocity")?;
    for (field, len) in [("position", position.len()), ("velocity", velocity.len())] {
        if len != names.len() {
            return Err(Ros1Error::Field {
                schema: c.schema,
                field,
                reason: format!("has {len} entries for {} joint names", names.len()),
            });
        }
    }
    let j = JointState {
        names,
        position: DVector::from_vec(position),
        velocity: DVector::from_vec(velocity),
    };
    Ok(telemetry(Payload::Joints(j), h, None))
}

/// `geometry_msgs/WrenchStamped`.
fn wrench(c: &mut Cursor<'_>) -> Result<Message, Ros1Error> {
    let h = c.header()?;
    let w = Wrench {
        force: c.vec3("wrench.force")?,
        torque: c.vec3("wrench.torque")?,
    };
    Ok(telemetry(Payload::Wrench(w), h, None))
}

/// `geometry_msgs/Inertia` (no header): mass, centroid and the six inertia entries.
fn inertia(c: &mut Cursor<'_>) -> Result<Message, Ros1Error> {
    let m = c.f64("m")?;
    let com = c.vec3("com")?;
    let mut i = [0.0; 6];
    for v in &mut i {
        *v = c.f64("ixx..izz")?;
    }
    let [ixx, ixy, ixz, iyy, iyz, izz] = i;
    Ok(Message::Telemetry(Decoded {
        payload: Payload::Inertia(InertialParameters {
            mass: m,
            com,
            inertia: Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
        }),
        stamp_ns: None,
        frame_id: None,
        child_frame_id: None,
    }))
}

/// `geometry_msgs/PoseStamped`.
fn pose(c: &mut Cursor<'_>) -> Result<Message, Ros1Error> {
    let h = c.header()?;
    let p = StampedPose {
        position: c.vec3("pose.position")?,
        orientation: c.quat("pose.orientation")?,
    };
    Ok(frames(FrameMessage::Pose(p), h))
}

/// `geometry_msgs/TwistStamped`.
fn twist(c: &mut Cursor<'_>) -> Result<Message, Ros1Error> {
    let h = c.header()?;
    let t = StampedTwist {
        linear: c.vec3("twist.linear")?,
        angular: c.vec3("twist.angular")?,
    };
    Ok(frames(FrameMessage::Twist(t), h))
}

/// `tf2_msgs/TFMessage`: the transforms, stamped by the first one's stamp.
fn transforms(c: &mut Cursor<'_>) -> Result<Message, Ros1Error> {
    let n = c.u32("transforms")? as usize;
    if n > c.data.len() / 16 {
        return Err(Ros1Error::Short {
            schema: c.schema,
            field: "transforms",
            at: c.at,
        });
    }
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let (stamp_ns, parent) = c.header()?;
        out.push(Transform {
            stamp_ns,
            parent,
            child: c.string("transforms[].child_frame_id")?,
            translation: c.vec3("transforms[].transform.translation")?,
            rotation: c.quat("transforms[].transform.rotation")?,
        });
    }
    let first = out.first().and_then(|t| t.stamp_ns);
    Ok(Message::Frames {
        msg: FrameMessage::Transforms(out),
        stamp_ns: first,
        frame_id: String::new(),
    })
}

/// `sensor_msgs/Imu`: orientation and angular velocity, each absent when its covariance's
/// first entry is -1 (ROS's "not provided"); the linear acceleration is not read.
fn imu(c: &mut Cursor<'_>) -> Result<Message, Ros1Error> {
    let h = c.header()?;
    let (x, y, z, w) = (
        c.f64("orientation")?,
        c.f64("orientation")?,
        c.f64("orientation")?,
        c.f64("orientation")?,
    );
    let ocov = c.f64("orientation_covariance")?;
    c.skip_f64s(8, "orientation_covariance")?;
    let av = c.vec3("angular_velocity")?;
    let acov = c.f64("angular_velocity_covariance")?;
    let orientation = if ocov == -1.0 {
        None
    } else {
        Some(unit_quaternion(w, x, y, z).ok_or(Ros1Error::Field {
            schema: c.schema,
            field: "orientation",
            reason: "is not a rotation".into(),
        })?)
    };
    let s = ImuSample {
        orientation,
        angular_velocity: (acov != -1.0).then_some(av),
    };
    Ok(frames(FrameMessage::Imu(s), h))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wrench_bytes() -> Vec<u8> {
        let mut b = Vec::new();
        b.extend(7u32.to_le_bytes()); // seq
        b.extend(12u32.to_le_bytes()); // sec
        b.extend(5u32.to_le_bytes()); // nsec
        b.extend(9u32.to_le_bytes());
        b.extend(b"ft_sensor");
        for x in [1.0f64, 2.0, 3.0, -0.5, 0.25, 0.125] {
            b.extend(x.to_le_bytes());
        }
        b
    }

    #[test]
    fn wrench_reads_and_every_truncation_is_an_error_naming_the_field() {
        let b = wrench_bytes();
        let Message::Telemetry(d) = decode(MsgKind::Wrench, &b).unwrap() else {
            panic!()
        };
        assert_eq!(d.stamp_ns, Some(12_000_000_005));
        assert_eq!(d.frame_id.as_deref(), Some("ft_sensor"));
        let Payload::Wrench(w) = d.payload else {
            panic!()
        };
        assert_eq!(w.torque, Vector3::new(-0.5, 0.25, 0.125));
        for n in 0..b.len() {
            let e = decode(MsgKind::Wrench, &b[..n]).unwrap_err().to_string();
            assert!(
                e.contains("geometry_msgs/msg/WrenchStamped (ros1)") && e.contains('`'),
                "{e}"
            );
        }
        // A huge string length cannot allocate: it is checked against the bytes left.
        let mut bad = b.clone();
        bad[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode(MsgKind::Wrench, &bad).is_err());
        for kind in MsgKind::ALL {
            let _ = decode(kind, &b);
        }
    }
}
