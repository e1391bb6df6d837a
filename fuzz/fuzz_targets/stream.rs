//! The landmark stream reader (`aam-track --stdout`): never panics, on any bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let reader = facecap_core::formats::stream::StreamReader::new(data);
    for frame in reader.take(10_000) {
        if frame.is_err() {
            break;
        }
    }
});
