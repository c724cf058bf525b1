//! The topic mapping file, parsed and resolved against the topics of the paper recordings.
#![no_main]
use grapple_io::mapping::{Mapping, resolve};
use grapple_io::mcap_read::ChannelInfo;
use libfuzzer_sys::fuzz_target;
use std::collections::BTreeMap;

fn channel(id: u16, topic: &str, schema: &str) -> ChannelInfo {
    ChannelInfo {
        id,
        topic: topic.into(),
        message_encoding: "cdr".into(),
        schema_name: schema.into(),
        schema_encoding: "ros2msg".into(),
        schema_data: Vec::new().into(),
        metadata: BTreeMap::new(),
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(m) = toml::from_str::<Mapping>(text) else {
        return;
    };
    let chans = [
        channel(1, "/spacecraft/odom", "nav_msgs/msg/Odometry"),
        channel(2, "/joint_states", "sensor_msgs/msg/JointState"),
        channel(3, "/wrist/wrench", "geometry_msgs/msg/WrenchStamped"),
        channel(
            4,
            "/object/contact_wrench",
            "geometry_msgs/msg/WrenchStamped",
        ),
        channel(5, "/truth/spacecraft/odom", "nav_msgs/msg/Odometry"),
        channel(6, "/truth/joint_states", "sensor_msgs/msg/JointState"),
    ];
    let refs: Vec<&ChannelInfo> = chans.iter().collect();
    if let Ok(rm) = resolve(&refs, Some(&m), false) {
        for c in &chans {
            let _ = rm.role_of(&c.topic);
        }
    }
});
