//! The ROS 2 message structs, field for field in `.msg` order (CDR has no field names:
//! order and types are the layout), with the serde helpers CDR needs: NUL-terminated
//! strings read as byte sequences, and `float64[36]` as a fixed tuple.

use nalgebra::{UnitQuaternion, Vector3 as NaVector3};
use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the Unix epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, `[0, 1e9)`.
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`: stamp and coordinate frame.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data (sensor clock).
    pub stamp: Time,
    /// Frame the data is expressed in.
    #[serde(with = "cdr_string")]
    pub frame_id: String,
}

/// `geometry_msgs/msg/Point`: a position, m.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`: an orientation (x, y, z, w order on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// Vector part x.
    pub x: f64,
    /// Vector part y.
    pub y: f64,
    /// Vector part z.
    pub z: f64,
    /// Scalar part.
    pub w: f64,
}

/// `geometry_msgs/msg/Pose`: position and orientation of a child frame in a parent frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Origin of the child frame, parent frame, m.
    pub position: Point,
    /// Rotation child -> parent.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseWithCovariance`: pose and its 6x6 row-major covariance
/// (x, y, z, rotation about X, Y, Z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6x6 covariance (m^2, rad^2).
    #[serde(with = "array36")]
    pub covariance: [f64; 36],
}

/// `geometry_msgs/msg/Vector3`: a free vector (unit per use).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Twist`: linear (m/s) and angular (rad/s) velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

/// `geometry_msgs/msg/TwistWithCovariance`: twist and its 6x6 row-major covariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Row-major 6x6 covariance ((m/s)^2, (rad/s)^2).
    #[serde(with = "array36")]
    pub covariance: [f64; 36],
}

/// `geometry_msgs/msg/Wrench`: force (N) and torque (N m).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3,
    /// Torque, N m.
    pub torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`: a wrench in `header.frame_id`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct WrenchStamped {
    /// Stamp and sensor frame.
    pub header: Header,
    /// The wrench.
    pub wrench: Wrench,
}

/// `geometry_msgs/msg/Inertia`: mass, centre of mass and inertia tensor about the centre
/// of mass.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Inertia {
    /// Mass, kg.
    pub m: f64,
    /// Centre of mass, m.
    pub com: Vector3,
    /// I_xx, kg m^2.
    pub ixx: f64,
    /// I_xy, kg m^2.
    pub ixy: f64,
    /// I_xz, kg m^2.
    pub ixz: f64,
    /// I_yy, kg m^2.
    pub iyy: f64,
    /// I_yz, kg m^2.
    pub iyz: f64,
    /// I_zz, kg m^2.
    pub izz: f64,
}

/// `nav_msgs/msg/Odometry`: pose in `header.frame_id`, twist in `child_frame_id`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp and parent (world) frame.
    pub header: Header,
    /// The body frame; the twist is expressed in it.
    #[serde(with = "cdr_string")]
    pub child_frame_id: String,
    /// Pose of the body in the parent frame.
    pub pose: PoseWithCovariance,
    /// Velocity of the body, child frame.
    pub twist: TwistWithCovariance,
}

/// `sensor_msgs/msg/JointState`: per-joint name, position, velocity, effort (each array
/// empty or as long as `name`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp (frame unused).
    pub header: Header,
    /// Joint names.
    #[serde(with = "cdr_string_seq")]
    pub name: Vec<String>,
    /// Positions, rad (revolute) or m.
    pub position: Vec<f64>,
    /// Velocities, rad/s or m/s.
    pub velocity: Vec<f64>,
    /// Efforts, N m or N.
    pub effort: Vec<f64>,
}

impl From<&NaVector3<f64>> for Point {
    fn from(v: &NaVector3<f64>) -> Self {
        Self {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<Point> for NaVector3<f64> {
    fn from(p: Point) -> Self {
        NaVector3::new(p.x, p.y, p.z)
    }
}

impl From<&NaVector3<f64>> for Vector3 {
    fn from(v: &NaVector3<f64>) -> Self {
        Self {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<Vector3> for NaVector3<f64> {
    fn from(p: Vector3) -> Self {
        NaVector3::new(p.x, p.y, p.z)
    }
}

impl From<&UnitQuaternion<f64>> for Quaternion {
    fn from(q: &UnitQuaternion<f64>) -> Self {
        Self {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }
    }
}

/// A CDR string: `u32` length including the NUL, bytes, NUL. Read as a byte sequence so
/// the length is never pre-allocated beyond what serde's cautious size hint allows.
pub(crate) mod cdr_string {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(s: &str, ser: S) -> Result<S::Ok, S::Error> {
        ser.serialize_str(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<String, D::Error> {
        let mut bytes = Vec::<u8>::deserialize(de)?;
        if bytes.last() == Some(&0) {
            bytes.pop();
        }
        String::from_utf8(bytes).map_err(|e| D::Error::custom(format!("string is not UTF-8: {e}")))
    }
}

/// A sequence of CDR strings (`string[]`).
mod cdr_string_seq {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    struct Item(String);

    impl<'de> Deserialize<'de> for Item {
        fn deserialize<D: Deserializer<'de>>(de: D) -> Result<Self, D::Error> {
            super::cdr_string::deserialize(de).map(Item)
        }
    }

    pub fn serialize<S: Serializer>(v: &[String], ser: S) -> Result<S::Ok, S::Error> {
        v.serialize(ser)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<Vec<String>, D::Error> {
        let items = Vec::<Item>::deserialize(de)?;
        Ok(items.into_iter().map(|i| i.0).collect())
    }
}

/// `float64[36]`: a fixed array, no length on the wire.
mod array36 {
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(a: &[f64; 36], ser: S) -> Result<S::Ok, S::Error> {
        let mut t = ser.serialize_tuple(36)?;
        for x in a {
            t.serialize_element(x)?;
        }
        t.end()
    }

    struct Array36;

    impl<'de> Visitor<'de> for Array36 {
        type Value = [f64; 36];

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("36 float64")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = [0.0; 36];
            for (i, slot) in out.iter_mut().enumerate() {
                *slot = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(i, &self))?;
            }
            Ok(out)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<[f64; 36], D::Error> {
        de.deserialize_tuple(36, Array36)
    }
}
