//! Recording I/O: ROS 2 messages in CDR and JSON, MCAP writing and reading, topic mapping.
//! Knows the telemetry types, not the physics. See docs/design.md section 6.

pub mod decode;
pub mod inspect;
pub mod json;
pub mod mapping;
pub mod mcap_read;
pub mod mcap_write;
pub mod ros2;
pub mod suggest;
pub mod tf;
pub mod topics;
