//! The JSON decoders of the four types grapple reads as JSON (Odometry, JointState,
//! WrenchStamped, Inertia), through the channel decoder; the first byte picks the type.
#![no_main]
use grapple_io::decode::MsgKind;
use libfuzzer_sys::fuzz_target;

#[path = "decoder_common.rs"]
mod decoder_common;

const JSON_KINDS: [MsgKind; 4] = [
    MsgKind::Odometry,
    MsgKind::JointState,
    MsgKind::Wrench,
    MsgKind::Inertia,
];

fuzz_target!(|data: &[u8]| decoder_common::decode_kind("json", &JSON_KINDS, data));
