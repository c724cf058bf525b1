//! The MCAP reader through the summary's chunk index (when the input has a usable one),
//! then the file pipeline.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "mcap_common.rs"]
mod mcap_common;

fuzz_target!(|data: &[u8]| mcap_common::run(data, false));
