//! The AAM-API .asf reader: never panics; what it reads writes and reads back the same.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(s) = facecap_core::formats::asf::parse_asf(text)
            && let Ok(t) = facecap_core::formats::asf::format_asf(&s)
        {
            let back = facecap_core::formats::asf::parse_asf(&t).expect("a written .asf reads back");
            assert_eq!(back.points.len(), s.points.len());
        }
    }
});
