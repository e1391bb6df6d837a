//! The puppet strings reader: never panics, and allocates no more than the text can hold.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = facecap_puppet::strings::Strings::parse(text, "fuzz.strings");
    }
});
