//! The TOML model file parser and validation, and the model's own checks.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = grapple_physics::model::from_toml_str(text) {
        let _ = m.validate();
        let _ = grapple_physics::model::to_toml_string(&m);
    }
});
