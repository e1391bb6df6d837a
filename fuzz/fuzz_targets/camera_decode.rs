//! The camera buffer decoders (YUYV, MJPEG with or without Huffman tables, GREY): never
//! panic. The first three bytes choose the format and a frame size up to 64x64.
#![no_main]
use facecap_capture::decode::{PixelFormat, decode};
use facecap_core::frame_image::Channels;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let [f, w, h, rest @ ..] = data else {
        return;
    };
    let format = match f % 3 {
        0 => PixelFormat::Yuyv,
        1 => PixelFormat::Mjpeg,
        _ => PixelFormat::Grey,
    };
    let (w, h) = (1 + u32::from(w % 64), 1 + u32::from(h % 64));
    for channels in [Channels::Grey, Channels::Rgb] {
        let _ = decode(format, w, h, rest, channels);
    }
});
