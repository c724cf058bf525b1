//! CDR bytes to [`Decoded`]: Odometry, JointState and WrenchStamped through the borrowed
//! reader (`reader`), the rare `geometry_msgs/Inertia` through serde. A spare [`Decoded`]
//! of the same channel, one the caller is done with, lends its allocations: frame ids and
//! joint names equal to the spare's are kept as they are, so a channel's names are
//! allocated once, not per message (docs/design.md section 6).

use nalgebra::{DVector, Matrix3, Quaternion as NaQuaternion, UnitQuaternion};

use super::reader::{
    F64s, HeaderRef, JointStateRef, Names, OdometryRef, Reader, Text, WrenchStampedRef,
};
use super::{
    DecodeError, Decoded, Inertia, Quaternion, UNIT_TOLERANCE, known_schema, ns_from_time,
};
use crate::topics;
use grapple_physics::telemetry::{self, BaseState, InertialParameters, Payload};

/// Decodes CDR bytes of `schema_name` (`pkg/msg/Type`, or the short `pkg/Type`) into a
/// payload; see [`decode_message`] for the header stamp and frame ids (docs/design.md
/// section 6).
pub fn decode(schema_name: &str, data: &[u8]) -> Result<Payload, DecodeError> {
    decode_message(schema_name, data).map(|d| d.payload)
}

/// Decodes CDR bytes of `schema_name` into a payload plus header stamp and frame ids.
/// Odometry: pose of the base in `header.frame_id`, twist in `child_frame_id`; a quaternion
/// within 1e-6 of unit norm is kept as is, a farther one is normalised, a zero or
/// non-finite one is an error. Joint states need as many positions and velocities as
/// names (effort is ignored). Inertia: the symmetric tensor from its six entries. See
/// docs/design.md section 6.
pub fn decode_message(schema_name: &str, data: &[u8]) -> Result<Decoded, DecodeError> {
    decode_message_reusing(schema_name, data, None)
}

/// [`decode_message`], built in the allocations of `spare`, a message of the same channel
/// the caller no longer needs: its frame ids, joint names and joint arrays are reused (left
/// untouched where they equal the new message's), so a steady channel decodes without
/// allocating. The result is the same as [`decode_message`]'s (docs/design.md section 6).
pub fn decode_message_reusing(
    schema_name: &str,
    data: &[u8],
    spare: Option<Decoded>,
) -> Result<Decoded, DecodeError> {
    let schema = known_schema(schema_name).ok_or_else(|| DecodeError::UnknownSchema {
        schema: schema_name.to_owned(),
    })?;
    let spare = Spare::from(spare);
    match schema {
        topics::ODOMETRY_SCHEMA => odometry(schema, OdometryRef::read(schema, data)?, spare),
        topics::JOINT_STATE_SCHEMA => {
            joint_state(schema, JointStateRef::read(schema, data)?, spare)
        }
        topics::WRENCH_STAMPED_SCHEMA => {
            wrench(schema, WrenchStampedRef::read(schema, data)?, spare)
        }
        _ => inertia(schema, data),
    }
}

/// The allocations a spare message lends.
#[derive(Default)]
struct Spare {
    frame: Option<String>,
    child: Option<String>,
    joints: Option<telemetry::JointState>,
}

impl From<Option<Decoded>> for Spare {
    fn from(d: Option<Decoded>) -> Self {
        let Some(d) = d else {
            return Self::default();
        };
        Self {
            frame: d.frame_id,
            child: d.child_frame_id,
            joints: match d.payload {
                Payload::Joints(j) => Some(j),
                _ => None,
            },
        }
    }
}

/// `text` owned, in `spare`'s allocation when there is one.
fn owned(spare: Option<String>, text: Text<'_>) -> Result<String, DecodeError> {
    match spare {
        Some(mut s) => {
            set(&mut s, text)?;
            Ok(s)
        }
        None => Ok(text.to_str()?.to_owned()),
    }
}

/// `s` made equal to `text`: untouched when it is (equal bytes are the same string, so
/// UTF-8 needs no check), else rewritten in place.
fn set(s: &mut String, text: Text<'_>) -> Result<(), DecodeError> {
    if s.as_bytes() != text.bytes() {
        let t = text.to_str()?;
        s.clear();
        s.push_str(t);
    }
    Ok(())
}

fn stamp(schema: &'static str, h: &HeaderRef<'_>) -> Result<Option<u64>, DecodeError> {
    Ok(Some(ns_from_time(schema, h.stamp)?).filter(|s| *s != 0))
}

fn odometry(
    schema: &'static str,
    m: OdometryRef<'_>,
    spare: Spare,
) -> Result<Decoded, DecodeError> {
    let base = BaseState {
        position: m.position.into(),
        orientation: unit_quaternion(schema, &m.orientation)?,
        linear_velocity: m.linear.into(),
        angular_velocity: m.angular.into(),
    };
    Ok(Decoded {
        payload: Payload::Base(base),
        stamp_ns: stamp(schema, &m.header)?,
        frame_id: Some(owned(spare.frame, m.header.frame_id)?),
        child_frame_id: Some(owned(spare.child, m.child_frame_id)?),
    })
}

fn joint_state(
    schema: &'static str,
    m: JointStateRef<'_>,
    spare: Spare,
) -> Result<Decoded, DecodeError> {
    let n = m.names.len();
    for (field, len) in [
        ("position", m.position.len()),
        ("velocity", m.velocity.len()),
    ] {
        if len != n {
            return Err(DecodeError::Field {
                schema,
                field,
                reason: format!("has {len} entries for {n} joint names"),
            });
        }
    }
    let stamp_ns = stamp(schema, &m.header)?;
    let mut j = spare.joints.unwrap_or_else(|| telemetry::JointState {
        names: Vec::with_capacity(n),
        position: DVector::zeros(0),
        velocity: DVector::zeros(0),
    });
    let frame_id = Some(owned(spare.frame, m.header.frame_id)?);
    fill_names(&mut j.names, &m.names)?;
    fill(&mut j.position, m.position);
    fill(&mut j.velocity, m.velocity);
    Ok(Decoded {
        payload: Payload::Joints(j),
        stamp_ns,
        frame_id,
        child_frame_id: None,
    })
}

/// `names` made equal to `from`, keeping the strings that already are.
fn fill_names(names: &mut Vec<String>, from: &Names<'_>) -> Result<(), DecodeError> {
    let mut k = 0;
    for name in from.iter() {
        match names.get_mut(k) {
            Some(s) => set(s, name)?,
            None => names.push(name.to_str()?.to_owned()),
        }
        k += 1;
    }
    names.truncate(k);
    Ok(())
}

/// `v` made equal to `from`, in place when the lengths match.
fn fill(v: &mut DVector<f64>, from: F64s<'_>) {
    if v.len() == from.len() {
        v.iter_mut().zip(from.iter()).for_each(|(d, x)| *d = x);
    } else {
        *v = DVector::from_vec(from.iter().collect());
    }
}

fn wrench(
    schema: &'static str,
    m: WrenchStampedRef<'_>,
    spare: Spare,
) -> Result<Decoded, DecodeError> {
    let wrench = telemetry::Wrench {
        force: m.force.into(),
        torque: m.torque.into(),
    };
    Ok(Decoded {
        payload: Payload::Wrench(wrench),
        stamp_ns: stamp(schema, &m.header)?,
        frame_id: Some(owned(spare.frame, m.header.frame_id)?),
        child_frame_id: None,
    })
}

/// `geometry_msgs/Inertia` (no header), through serde: rare, one message per recording.
fn inertia(schema: &'static str, data: &[u8]) -> Result<Decoded, DecodeError> {
    Reader::new(schema, data)?;
    let m: Inertia = cdr::deserialize_from(data, cdr::Bounded(data.len() as u64))
        .map_err(|source| DecodeError::Cdr { schema, source })?;
    #[rustfmt::skip]
    let inertia = Matrix3::new(
        m.ixx, m.ixy, m.ixz,
        m.ixy, m.iyy, m.iyz,
        m.ixz, m.iyz, m.izz,
    );
    let params = InertialParameters {
        mass: m.m,
        com: m.com.into(),
        inertia,
    };
    Ok(Decoded {
        payload: Payload::Inertia(params),
        stamp_ns: None,
        frame_id: None,
        child_frame_id: None,
    })
}

/// The orientation of an Odometry message: refused when its norm is further than
/// [`UNIT_TOLERANCE`] from 1, then kept or normalised by the decoders' common rule
/// ([`crate::decode::unit_quaternion`]; docs/design.md section 6).
pub(super) fn unit_quaternion(
    schema: &'static str,
    q: &Quaternion,
) -> Result<UnitQuaternion<f64>, DecodeError> {
    let refused = |what: &str, norm: f64| DecodeError::Field {
        schema,
        field: "pose.pose.orientation",
        reason: format!("is not a {what} (norm {norm})"),
    };
    let norm = NaQuaternion::new(q.w, q.x, q.y, q.z).norm();
    if norm.is_finite() && norm >= 1e-6 && (norm - 1.0).abs() > UNIT_TOLERANCE {
        return Err(refused("unit quaternion", norm));
    }
    crate::decode::unit_quaternion(q.w, q.x, q.y, q.z).ok_or_else(|| refused("rotation", norm))
}
