//! The URDF model parser and validation.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = grapple_physics::model::from_urdf_str(text) {
        let _ = m.validate();
        let _ = grapple_physics::model::to_urdf_string(&m);
    }
});
