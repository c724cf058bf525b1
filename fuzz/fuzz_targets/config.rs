//! The identification configuration file (TOML) and its validation; a parsed config
//! must write back to TOML that parses.
#![no_main]
use grapple_physics::identify::IdentifyConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = IdentifyConfig::from_toml_str(text) {
        let back = c.to_toml();
        if let Err(e) = IdentifyConfig::from_toml_str(&back) {
            panic!("a valid config does not read back from its own TOML: {e}\n{back}");
        }
    }
});
