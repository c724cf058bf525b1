//! JSON message decoding (`json` message encoding, `jsonschema` schemas), and the decoder
//! dispatch over both encodings grapple reads.
//!
//! JSON messages use the ROS 2 field names (as Foxglove does for ROS data):
//!
//! * every stamped type: `header.stamp.sec` plus `header.stamp.nanosec` or `header.stamp.nsec`
//!   (integers), `header.frame_id` (optional);
//! * `nav_msgs/msg/Odometry`: `child_frame_id` (optional), `pose.pose.position.{x,y,z}` (m,
//!   world), `pose.pose.orientation.{x,y,z,w}` (base -> world; normalised, must be finite
//!   and non-zero),
//!   `twist.twist.linear.{x,y,z}` (m/s, base frame), `twist.twist.angular.{x,y,z}` (rad/s);
//! * `sensor_msgs/msg/JointState`: `name`, `position` (rad), `velocity` (rad/s), arrays of
//!   equal length (`effort` ignored);
//! * `geometry_msgs/msg/WrenchStamped`: `wrench.force.{x,y,z}` (N), `wrench.torque.{x,y,z}` (N m);
//! * `geometry_msgs/msg/Inertia`: `m`, `com.{x,y,z}`, `ixx ixy ixz iyy iyz izz`.
//!
//! Schema names may be given as `pkg/msg/Type` or `pkg/Type`. Missing vector components
//! are errors (not zeros); numbers may be integers or floats. See docs/design.md section 6.

use crate::ros2::{self, Decoded, KNOWN_SCHEMAS};
use crate::topics;
use grapple_physics::telemetry::{BaseState, InertialParameters, JointState, Payload, Wrench};
use nalgebra::{DVector, Matrix3, Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;

/// Why a JSON message could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum JsonError {
    /// The schema is not one grapple reads.
    #[error("unknown schema `{schema}`; known schemas: {}", KNOWN_SCHEMAS.join(", "))]
    UnknownSchema {
        /// The schema name as found.
        schema: String,
    },
    /// Not valid JSON.
    #[error("{schema}: invalid JSON: {source}")]
    Syntax {
        /// Message type.
        schema: String,
        /// Parser error.
        source: serde_json::Error,
    },
    /// A field is missing or has the wrong type.
    #[error("{schema}: field `{field}` {reason}")]
    Field {
        /// Message type.
        schema: String,
        /// Field path.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

/// A message that could not be decoded, either encoding.
#[derive(Debug, thiserror::Error)]
pub enum MessageError {
    /// CDR decoding failed.
    #[error(transparent)]
    Cdr(#[from] ros2::DecodeError),
    /// JSON decoding failed.
    #[error(transparent)]
    Json(#[from] JsonError),
    /// An encoding grapple does not read.
    #[error("unknown message encoding `{0}`; known: cdr (ros2msg schemas), json (jsonschema)")]
    Encoding(String),
}

/// `pkg/Type` -> `pkg/msg/Type`; other names unchanged (borrowed, no allocation).
pub fn normalize_schema_name(name: &str) -> std::borrow::Cow<'_, str> {
    match name.split_once('/') {
        Some((pkg, ty)) if !ty.contains('/') => format!("{pkg}/msg/{ty}").into(),
        _ => name.into(),
    }
}

/// Decodes a message by its channel's message encoding (`cdr` or `json`).
pub fn decode_any(encoding: &str, schema_name: &str, data: &[u8]) -> Result<Decoded, MessageError> {
    match encoding {
        "cdr" => Ok(ros2::decode_message(
            &normalize_schema_name(schema_name),
            data,
        )?),
        "json" => Ok(decode_json(schema_name, data)?),
        other => Err(MessageError::Encoding(other.to_owned())),
    }
}

struct Ctx<'a> {
    schema: &'a str,
}

impl Ctx<'_> {
    fn err(&self, field: &str, reason: &str) -> JsonError {
        JsonError::Field {
            schema: self.schema.into(),
            field: field.into(),
            reason: reason.into(),
        }
    }

    fn get<'v>(&self, v: &'v Value, path: &str) -> Result<&'v Value, JsonError> {
        path.split('.')
            .try_fold(v, |v, k| v.get(k))
            .ok_or_else(|| self.err(path, "is missing"))
    }

    fn num(&self, v: &Value, path: &str) -> Result<f64, JsonError> {
        self.get(v, path)?
            .as_f64()
            .ok_or_else(|| self.err(path, "is not a number"))
    }

    fn vec3(&self, v: &Value, path: &str) -> Result<Vector3<f64>, JsonError> {
        let o = self.get(v, path)?;
        let c = |k: &str| {
            self.num(o, k)
                .map_err(|_| self.err(&format!("{path}.{k}"), "is missing or not a number"))
        };
        Ok(Vector3::new(c("x")?, c("y")?, c("z")?))
    }

    fn array(&self, v: &Value, path: &str) -> Result<Vec<f64>, JsonError> {
        let a = self
            .get(v, path)?
            .as_array()
            .ok_or_else(|| self.err(path, "is not an array"))?;
        a.iter()
            .map(|x| {
                x.as_f64()
                    .ok_or_else(|| self.err(path, "has a non-number entry"))
            })
            .collect()
    }

    fn stamp(&self, v: &Value) -> Result<u64, JsonError> {
        let s = self.get(v, "header.stamp")?;
        let sec = s
            .get("sec")
            .and_then(Value::as_i64)
            .ok_or_else(|| self.err("header.stamp.sec", "is missing or not an integer"))?;
        let nsec = s
            .get("nanosec")
            .or_else(|| s.get("nsec"))
            .and_then(Value::as_u64)
            .ok_or_else(|| {
                self.err(
                    "header.stamp.nanosec",
                    "is missing or not an unsigned integer (also accepted: nsec)",
                )
            })?;
        crate::decode::epoch_ns(sec, nsec).ok_or_else(|| {
            self.err(
                "header.stamp",
                "is before the epoch, after 2554, or has nanosec >= 1e9",
            )
        })
    }

    fn string(&self, v: &Value, path: &str) -> Option<String> {
        self.get(v, path)
            .ok()
            .and_then(Value::as_str)
            .map(str::to_owned)
    }
}

/// Decodes a JSON message of `schema_name` (see the module docs for the accepted fields).
pub fn decode_json(schema_name: &str, data: &[u8]) -> Result<Decoded, JsonError> {
    let name = normalize_schema_name(schema_name);
    let Some(&schema) = KNOWN_SCHEMAS.iter().find(|s| **s == name) else {
        return Err(JsonError::UnknownSchema {
            schema: schema_name.into(),
        });
    };
    let v: Value = serde_json::from_slice(data).map_err(|source| JsonError::Syntax {
        schema: schema.into(),
        source,
    })?;
    let c = Ctx { schema };
    let header = |payload| -> Result<Decoded, JsonError> {
        Ok(Decoded {
            payload,
            stamp_ns: Some(c.stamp(&v)?).filter(|s| *s != 0),
            frame_id: c.string(&v, "header.frame_id"),
            child_frame_id: c.string(&v, "child_frame_id"),
        })
    };
    match schema {
        topics::ODOMETRY_SCHEMA => {
            let o = c.get(&v, "pose.pose.orientation")?;
            let q = |k: &str| {
                c.num(o, k).map_err(|_| {
                    c.err(
                        &format!("pose.pose.orientation.{k}"),
                        "is missing or not a number",
                    )
                })
            };
            let quat = Quaternion::new(q("w")?, q("x")?, q("y")?, q("z")?);
            let n = quat.norm();
            if !n.is_finite() || n < 1e-9 {
                return Err(c.err("pose.pose.orientation", "is zero or not finite"));
            }
            if (n - 1.0).abs() > crate::ros2::UNIT_TOLERANCE {
                return Err(c.err(
                    "pose.pose.orientation",
                    &format!("is not a unit quaternion (norm {n})"),
                ));
            }
            header(Payload::Base(BaseState {
                position: c.vec3(&v, "pose.pose.position")?,
                orientation: UnitQuaternion::from_quaternion(quat),
                linear_velocity: c.vec3(&v, "twist.twist.linear")?,
                angular_velocity: c.vec3(&v, "twist.twist.angular")?,
            }))
        }
        topics::JOINT_STATE_SCHEMA => {
            let names = c
                .get(&v, "name")?
                .as_array()
                .ok_or_else(|| c.err("name", "is not an array"))?;
            let names: Vec<String> = names
                .iter()
                .map(|n| {
                    n.as_str()
                        .map(str::to_owned)
                        .ok_or_else(|| c.err("name", "has a non-string entry"))
                })
                .collect::<Result<_, _>>()?;
            let position = c.array(&v, "position")?;
            let velocity = c.array(&v, "velocity")?;
            if position.len() != names.len() || velocity.len() != names.len() {
                return Err(c.err(
                    "position/velocity",
                    &format!(
                        "lengths {}/{} differ from {} names",
                        position.len(),
                        velocity.len(),
                        names.len()
                    ),
                ));
            }
            header(Payload::Joints(JointState {
                names,
                position: DVector::from_vec(position),
                velocity: DVector::from_vec(velocity),
            }))
        }
        topics::WRENCH_STAMPED_SCHEMA => header(Payload::Wrench(Wrench {
            force: c.vec3(&v, "wrench.force")?,
            torque: c.vec3(&v, "wrench.torque")?,
        })),
        _ => {
            let k = |f: &str| c.num(&v, f);
            let (ixx, ixy, ixz, iyy, iyz, izz) = (
                k("ixx")?,
                k("ixy")?,
                k("ixz")?,
                k("iyy")?,
                k("iyz")?,
                k("izz")?,
            );
            Ok(Decoded {
                payload: Payload::Inertia(InertialParameters {
                    mass: k("m")?,
                    com: c.vec3(&v, "com")?,
                    inertia: Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
                }),
                stamp_ns: None,
                frame_id: None,
                child_frame_id: None,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrench_nsec_and_nanosec() {
        let a = br#"{"header":{"stamp":{"sec":2,"nsec":5},"frame_id":"w"},"wrench":{"force":{"x":1,"y":2,"z":3},"torque":{"x":0,"y":0,"z":0.5}}}"#;
        let d = decode_json("geometry_msgs/WrenchStamped", a).expect("decodes");
        assert_eq!(d.stamp_ns, Some(2_000_000_005));
        let Payload::Wrench(w) = d.payload else {
            panic!("not a wrench")
        };
        assert_eq!(w.force, Vector3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn unknown_schema_lists_known() {
        let e = decode_json("foo/msg/Bar", b"{}").expect_err("unknown");
        assert!(e.to_string().contains("nav_msgs/msg/Odometry"), "{e}");
        let e = decode_any("protobuf", "x", b"").expect_err("unknown encoding");
        assert!(e.to_string().contains("json"));
    }

    #[test]
    fn missing_field_named() {
        let a = br#"{"header":{"stamp":{"sec":2,"nanosec":5}},"wrench":{"force":{"x":1,"y":2}}}"#;
        let e = decode_json("geometry_msgs/msg/WrenchStamped", a).expect_err("missing z");
        assert!(e.to_string().contains("wrench.force.z"), "{e}");
    }
}
