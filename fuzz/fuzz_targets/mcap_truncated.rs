//! A file cut short, then read: the first two bytes give the cut as a fraction of the rest
//! (`u16` / 65536), the reader and file pipeline read the prefix in both modes (a
//! truncated file yields its complete messages, then one truncation error).
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "mcap_common.rs"]
mod mcap_common;

fuzz_target!(|data: &[u8]| {
    let Some((cut, file)) = data.split_first_chunk::<2>() else {
        return;
    };
    let keep = file.len() * usize::from(u16::from_le_bytes(*cut)) / 65536;
    for force_linear in [false, true] {
        mcap_common::run(&file[..keep], force_linear);
    }
});
