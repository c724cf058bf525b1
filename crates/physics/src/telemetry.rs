//! Telemetry samples as they flow between stages: what the simulator produces, what the
//! recording writer stores, what the reader decodes and the aligner consumes. Knows no
//! physics and no file format.
//!
//! Times are nanoseconds (u64, Unix epoch as in MCAP); vectors are in the frame each field
//! names, SI units. See docs/design.md section 7.

use nalgebra::{DVector, Matrix3, UnitQuaternion, Vector3};

/// Pose and twist of the spacecraft, as telemetry gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseState {
    /// `p_0`: the spacecraft's reference point, world, m.
    pub position: Vector3<f64>,
    /// `R_0` as a unit quaternion, base -> world.
    pub orientation: UnitQuaternion<f64>,
    /// Velocity of `p_0`, base frame, m/s (REP 105: twist in the child frame).
    pub linear_velocity: Vector3<f64>,
    /// Angular velocity `w_0`, base frame, rad/s.
    pub angular_velocity: Vector3<f64>,
}

impl BaseState {
    /// The base at rest at the world origin, aligned with the world.
    pub fn at_rest() -> Self {
        Self {
            position: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
            linear_velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
        }
    }
}

/// Joint angles and rates in chain order.
#[derive(Debug, Clone, PartialEq)]
pub struct JointState {
    /// Joint names, chain order.
    pub names: Vec<String>,
    /// Joint angles theta, rad.
    pub position: DVector<f64>,
    /// Joint rates thetadot, rad/s.
    pub velocity: DVector<f64>,
}

/// A force and a torque in the frame of the sensor that measured them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3<f64>,
    /// Torque, N m (about the point the channel names).
    pub torque: Vector3<f64>,
}

/// The object's inertial parameters (ground truth, simulator only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertialParameters {
    /// Mass, kg.
    pub mass: f64,
    /// `^U a_U`: grasp point to centre of mass, object frame, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, object frame, kg m^2.
    pub inertia: Matrix3<f64>,
}

/// What a channel carries, independent of its topic name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// Spacecraft pose (world -> base) and twist (base frame): `nav_msgs/Odometry`.
    Base,
    /// Joint angles and rates: `sensor_msgs/JointState`.
    Joints,
    /// Wrist force/torque at joint n, link n frame, torque about `p_n`: `WrenchStamped`.
    Wrist,
    /// Contact force on the object, object frame (torque: about `p_U`): `WrenchStamped`.
    Contact,
    /// The object's true inertial parameters: `geometry_msgs/Inertia`.
    ObjectInertia,
}

impl Role {
    /// The four sensor roles the identifiers consume.
    pub const SENSORS: [Role; 4] = [Role::Base, Role::Joints, Role::Wrist, Role::Contact];

    /// Short lowercase name (`base`, `joints`, `wrist`, `contact`, `object_inertia`).
    pub fn name(self) -> &'static str {
        match self {
            Role::Base => "base",
            Role::Joints => "joints",
            Role::Wrist => "wrist",
            Role::Contact => "contact",
            Role::ObjectInertia => "object_inertia",
        }
    }
}

/// A channel: a role, measured (noisy) or ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Channel {
    /// What the channel carries.
    pub role: Role,
    /// True for the simulator's noise-free `/truth/...` channels.
    pub truth: bool,
}

/// The content of one message.
#[derive(Debug, Clone, PartialEq)]
pub enum Payload {
    /// Spacecraft state.
    Base(BaseState),
    /// Joint state.
    Joints(JointState),
    /// A wrench (wrist or contact).
    Wrench(Wrench),
    /// Object inertial parameters.
    Inertia(InertialParameters),
}

/// One message: channel, the time it was logged, the sensor's own header stamp, content.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Which channel.
    pub channel: Channel,
    /// Log (receive) time, ns since the Unix epoch.
    pub log_time_ns: u64,
    /// Header stamp (sensor clock), ns since the Unix epoch.
    pub stamp_ns: u64,
    /// Content.
    pub payload: Payload,
}

/// A raw wrench sample (the aligner's output, docs/design.md section 17), time in seconds on the aligned timeline (offset-corrected).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedWrench {
    /// Time, s since the timeline origin.
    pub t: f64,
    /// The wrench, sensor frame.
    pub wrench: Wrench,
}

/// One step of the common timeline: every role interpolated to `t`, plus the raw force
/// samples that arrived since the previous step, for the identifiers' integrals.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignedSample {
    /// Time, s since the timeline origin (the first aligned stamp).
    pub t: f64,
    /// Absolute time of `t`, ns since the Unix epoch.
    pub time_ns: u64,
    /// Segment index: increments after each gap the aligner would not bridge.
    pub segment: usize,
    /// Spacecraft state (orientation by slerp, rates linear), as [`BaseState`].
    pub base: BaseState,
    /// Joint angles, rad, model chain order.
    pub joint_position: DVector<f64>,
    /// Joint rates, rad/s, model chain order.
    pub joint_velocity: DVector<f64>,
    /// Wrist wrench at `t`, link n frame, torque about `p_n`.
    pub wrist: Wrench,
    /// Contact wrench at `t`, object frame.
    pub contact: Wrench,
    /// Raw wrist samples with time in `(previous t, t]`.
    pub raw_wrist: Vec<TimedWrench>,
    /// Raw contact samples with time in `(previous t, t]`.
    pub raw_contact: Vec<TimedWrench>,
}
