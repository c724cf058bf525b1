//! The ROS 2 CDR decoders of all eight message types grapple reads (`MsgKind::ALL`:
//! Odometry, JointState, WrenchStamped, Inertia, PoseStamped, TwistStamped, TFMessage,
//! Imu), through the channel decoder; the first byte picks the type.
#![no_main]
use grapple_io::decode::MsgKind;
use libfuzzer_sys::fuzz_target;

#[path = "decoder_common.rs"]
mod decoder_common;

fuzz_target!(|data: &[u8]| decoder_common::decode_kind("cdr", &MsgKind::ALL, data));
