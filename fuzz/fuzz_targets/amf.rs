//! The `.amf` container and the model in it: never panics, on any bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = std::path::Path::new("fuzz.amf");
    if let Ok(c) = facecap_aam::amf::Container::from_bytes(data, "AAM", p) {
        let _ = facecap_aam::AamModel::from_container(&c, p);
    }
});
