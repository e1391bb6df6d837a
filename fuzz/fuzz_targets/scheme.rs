//! The landmark scheme TOML reader: never panics.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = facecap_core::scheme::Scheme::from_toml_str(text, "fuzz.toml");
    }
});
