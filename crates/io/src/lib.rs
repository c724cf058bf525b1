//! grapple's recording I/O: ROS 2, ROS 1 and protobuf messages, JSON, MCAP writing and
//! reading, TF, topic mapping ([`mcap_read`], [`decode`], [`tf`], [`mapping`]) and the
//! aligner that puts every role on one timeline ([`align`]). Knows the telemetry types of
//! `grapple-physics`, not its methods; no Arrow, Parquet or Rerun. See docs/design.md
//! sections 6 and 17.

pub mod align;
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
