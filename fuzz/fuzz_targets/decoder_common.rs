// Shared by the decoder targets: a channel of a given encoding and type, and its decoder
// fed the rest of the input.

use grapple_io::decode::{ChannelDecoder, MsgKind};
use grapple_io::mcap_read::ChannelInfo;
use std::collections::BTreeMap;

/// A channel of `encoding` carrying `schema_name` (schema `schema_data`).
pub fn channel(encoding: &str, schema_name: &str, schema_data: &[u8]) -> ChannelInfo {
    ChannelInfo {
        id: 1,
        topic: "/fuzz".into(),
        message_encoding: encoding.into(),
        schema_name: schema_name.into(),
        schema_encoding: String::new(),
        schema_data: schema_data.into(),
        metadata: BTreeMap::new(),
    }
}

/// Decodes `data` (after its first byte, which picks one of `kinds`) as `encoding`.
pub fn decode_kind(encoding: &str, kinds: &[MsgKind], data: &[u8]) {
    let Some((&pick, body)) = data.split_first() else {
        return;
    };
    let kind = kinds[usize::from(pick) % kinds.len()];
    // Both spellings of the type name: `pkg/msg/Type` and the ROS 1 `pkg/Type`.
    let name = kind.ros_name();
    let name = if pick & 0x80 != 0 {
        name.replacen("/msg/", "/", 1)
    } else {
        name.to_string()
    };
    if let Ok(d) = ChannelDecoder::new(&channel(encoding, &name, &[])) {
        let _ = d.decode(body);
    }
}
