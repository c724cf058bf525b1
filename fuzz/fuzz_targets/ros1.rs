//! The ROS 1 decoders of all eight message types, through the channel decoder; the first
//! byte picks the type.
#![no_main]
use grapple_io::decode::MsgKind;
use libfuzzer_sys::fuzz_target;

#[path = "decoder_common.rs"]
mod decoder_common;

fuzz_target!(|data: &[u8]| decoder_common::decode_kind("ros1", &MsgKind::ALL, data));
