//! The CDR decoders of the known ROS 2 schemas; the first byte picks the schema.
#![no_main]
use grapple_io::json::decode_any;
use grapple_io::ros2::KNOWN_SCHEMAS;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, body)) = data.split_first() else {
        return;
    };
    let schema = KNOWN_SCHEMAS[usize::from(pick) % KNOWN_SCHEMAS.len()];
    let _ = decode_any("cdr", schema, body);
});
