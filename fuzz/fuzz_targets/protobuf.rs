//! The protobuf decoder with the descriptor sets the official writer puts in a file
//! (`protobuf_schemas.bin`, from tests/interop/write_frames.py's protobuf.mcap: Foxglove
//! FrameTransforms, JointStates, PoseInFrame and the user-defined TwistInFrame and
//! WrenchInFrame). The first byte picks the schema; with its top bit set the rest of the
//! input is the descriptor set itself, else the message.
#![no_main]
use grapple_io::decode::ChannelDecoder;
use libfuzzer_sys::fuzz_target;

#[allow(dead_code)]
#[path = "decoder_common.rs"]
mod decoder_common;

/// `u8 name length, name, u32 LE data length, data` per schema.
const SCHEMAS: &[u8] = include_bytes!("../protobuf_schemas.bin");

/// The `(name, descriptor set)` pairs of [`SCHEMAS`].
fn schemas() -> Vec<(&'static str, &'static [u8])> {
    let mut out = Vec::new();
    let mut s = SCHEMAS;
    while let Some((&n, rest)) = s.split_first() {
        let (name, rest) = rest.split_at(usize::from(n));
        let (len, rest) = rest.split_at(4);
        let len = u32::from_le_bytes(len.try_into().unwrap()) as usize;
        let (data, rest) = rest.split_at(len);
        out.push((std::str::from_utf8(name).unwrap(), data));
        s = rest;
    }
    out
}

fuzz_target!(|data: &[u8]| {
    let Some((&pick, body)) = data.split_first() else {
        return;
    };
    let all = schemas();
    let (name, set) = all[usize::from(pick & 0x7f) % all.len()];
    let (set, message) = if pick & 0x80 != 0 {
        (body, &[][..])
    } else {
        (set, body)
    };
    if let Ok(d) = ChannelDecoder::new(&decoder_common::channel("protobuf", name, set)) {
        let _ = d.decode(message);
    }
});
