//! Default topic names, ROS 2 schema names and frame ids per telemetry channel
//! (docs/design.md section 6), plus the MCAP identifiers every recording shares.
//!
//! Measured channels use the topics of the design table; a ground-truth channel uses
//! `/truth` followed by the measured topic (`/truth/spacecraft/odom`, ...). The object's
//! inertia is simulator-only, so its only expected topic is `/truth/object_inertia`
//! (the measured form, `/object_inertia`, exists for symmetry).

use serde::{Deserialize, Serialize};

use grapple_physics::telemetry::{Channel, Role};

/// MCAP header profile of a grapple recording.
pub const PROFILE: &str = "ros2";
/// MCAP message encoding of every channel (CDR, little-endian, 4-byte encapsulation).
pub const MESSAGE_ENCODING: &str = "cdr";
/// MCAP schema encoding of every schema (concatenated `.msg` text).
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// Name of the robot-model attachment.
pub const MODEL_ATTACHMENT_NAME: &str = "model.toml";
/// Media type of the robot-model attachment.
pub const MODEL_MEDIA_TYPE: &str = "application/toml";
/// Name of the MCAP metadata record holding the scenario.
pub const SCENARIO_METADATA_NAME: &str = "grapple.scenario";

/// ROS 2 type of the spacecraft odometry.
pub const ODOMETRY_SCHEMA: &str = "nav_msgs/msg/Odometry";
/// ROS 2 type of the joint states.
pub const JOINT_STATE_SCHEMA: &str = "sensor_msgs/msg/JointState";
/// ROS 2 type of the wrist and contact wrenches.
pub const WRENCH_STAMPED_SCHEMA: &str = "geometry_msgs/msg/WrenchStamped";
/// ROS 2 type of the object's inertial parameters.
pub const INERTIA_SCHEMA: &str = "geometry_msgs/msg/Inertia";

/// Every channel grapple knows, in a fixed order: measured sensors, then their truth
/// counterparts, then the object's true inertia.
pub const ALL_CHANNELS: [Channel; 9] = [
    Channel {
        role: Role::Base,
        truth: false,
    },
    Channel {
        role: Role::Joints,
        truth: false,
    },
    Channel {
        role: Role::Wrist,
        truth: false,
    },
    Channel {
        role: Role::Contact,
        truth: false,
    },
    Channel {
        role: Role::Base,
        truth: true,
    },
    Channel {
        role: Role::Joints,
        truth: true,
    },
    Channel {
        role: Role::Wrist,
        truth: true,
    },
    Channel {
        role: Role::Contact,
        truth: true,
    },
    Channel {
        role: Role::ObjectInertia,
        truth: true,
    },
];

/// The ROS 2 message type (`pkg/msg/Type`) that carries a role.
pub fn schema_name(role: Role) -> &'static str {
    match role {
        Role::Base => ODOMETRY_SCHEMA,
        Role::Joints => JOINT_STATE_SCHEMA,
        Role::Wrist | Role::Contact => WRENCH_STAMPED_SCHEMA,
        Role::ObjectInertia => INERTIA_SCHEMA,
    }
}

/// The default topic of a channel (measured topics from docs/design.md section 6; truth
/// channels get the `/truth` prefix).
pub fn default_topic(channel: Channel) -> &'static str {
    match (channel.role, channel.truth) {
        (Role::Base, false) => "/spacecraft/odom",
        (Role::Joints, false) => "/joint_states",
        (Role::Wrist, false) => "/wrist/wrench",
        (Role::Contact, false) => "/object/contact_wrench",
        (Role::ObjectInertia, false) => "/object_inertia",
        (Role::Base, true) => "/truth/spacecraft/odom",
        (Role::Joints, true) => "/truth/joint_states",
        (Role::Wrist, true) => "/truth/wrist/wrench",
        (Role::Contact, true) => "/truth/object/contact_wrench",
        (Role::ObjectInertia, true) => "/truth/object_inertia",
    }
}

/// The channel whose default topic is `topic`, if any (the inverse of [`default_topic`]).
pub fn channel_for_default_topic(topic: &str) -> Option<Channel> {
    let all = ALL_CHANNELS.into_iter();
    let measured_inertia = Channel {
        role: Role::ObjectInertia,
        truth: false,
    };
    all.chain(std::iter::once(measured_inertia))
        .find(|&c| default_topic(c) == topic)
}

/// Frame ids written into `header.frame_id` and `child_frame_id`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Frames {
    /// The inertial (world) frame: parent frame of the spacecraft odometry.
    pub world: String,
    /// The spacecraft body frame, origin at `p_0`: odometry child frame (twist frame).
    pub base: String,
    /// The link-n frame the wrist force/torque sensor reports in.
    pub wrist: String,
    /// The grasped object's frame the contact wrench and the inertia are given in.
    pub object: String,
}

impl Default for Frames {
    /// `world`, `base_link`, `wrist_link`, `object`.
    fn default() -> Self {
        Self {
            world: "world".into(),
            base: "base_link".into(),
            wrist: "wrist_link".into(),
            object: "object".into(),
        }
    }
}

impl Frames {
    /// `header.frame_id` for a role: world (odometry), empty (joint states, as ROS
    /// drivers do), wrist link (wrist wrench), object (contact wrench, inertia; the
    /// inertia message has no header, the frame is informational).
    pub fn header_frame(&self, role: Role) -> &str {
        match role {
            Role::Base => &self.world,
            Role::Joints => "",
            Role::Wrist => &self.wrist,
            Role::Contact | Role::ObjectInertia => &self.object,
        }
    }

    /// `child_frame_id` for a role: the base frame for odometry, none otherwise.
    pub fn child_frame(&self, role: Role) -> Option<&str> {
        match role {
            Role::Base => Some(&self.base),
            _ => None,
        }
    }
}

/// The role and ROS 2 message field behind a conditioning channel name
/// (`base.angular_velocity` -> `(Base, "twist.twist.angular")`), so a rejected sample can be
/// reported with the topic and field a Foxglove or ROS user would look at.
pub fn ros_field(channel: &str) -> Option<(Role, &'static str)> {
    Some(match channel {
        "base.attitude" => (Role::Base, "pose.pose.orientation"),
        "base.position" => (Role::Base, "pose.pose.position"),
        "base.linear_velocity" => (Role::Base, "twist.twist.linear"),
        "base.angular_velocity" => (Role::Base, "twist.twist.angular"),
        "wrist.force" => (Role::Wrist, "wrench.force"),
        "wrist.torque" => (Role::Wrist, "wrench.torque"),
        "contact.force" => (Role::Contact, "wrench.force"),
        "contact.torque" => (Role::Contact, "wrench.torque"),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_topics_prefix_measured_ones() {
        for role in Role::SENSORS {
            let measured = default_topic(Channel { role, truth: false });
            let truth = default_topic(Channel { role, truth: true });
            assert_eq!(truth, format!("/truth{measured}"));
        }
        let inertia = Channel {
            role: Role::ObjectInertia,
            truth: true,
        };
        assert_eq!(default_topic(inertia), "/truth/object_inertia");
    }

    #[test]
    fn topics_are_unique_and_invertible() {
        let mut seen = std::collections::BTreeSet::new();
        for c in ALL_CHANNELS {
            assert!(seen.insert(default_topic(c)));
            assert_eq!(channel_for_default_topic(default_topic(c)), Some(c));
        }
        assert_eq!(channel_for_default_topic("/nope"), None);
    }

    #[test]
    fn design_table_topics_and_types() {
        let base = Channel {
            role: Role::Base,
            truth: false,
        };
        assert_eq!(default_topic(base), "/spacecraft/odom");
        assert_eq!(schema_name(Role::Base), "nav_msgs/msg/Odometry");
        assert_eq!(schema_name(Role::Joints), "sensor_msgs/msg/JointState");
        assert_eq!(
            schema_name(Role::Contact),
            "geometry_msgs/msg/WrenchStamped"
        );
        assert_eq!(
            schema_name(Role::ObjectInertia),
            "geometry_msgs/msg/Inertia"
        );
        let f = Frames::default();
        assert_eq!(f.header_frame(Role::Base), "world");
        assert_eq!(f.child_frame(Role::Base), Some("base_link"));
        assert_eq!(f.child_frame(Role::Wrist), None);
    }
}
