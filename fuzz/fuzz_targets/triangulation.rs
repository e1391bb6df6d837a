//! The triangulation file reader, with and without a point count: never panics.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let p = std::path::Path::new("tri.txt");
        let _ = facecap_core::triangulation::parse_triangulation(text, p, None);
        let _ = facecap_core::triangulation::parse_triangulation(text, p, Some(73));
    }
});
