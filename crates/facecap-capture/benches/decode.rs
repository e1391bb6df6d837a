//! Camera frames to images: YUYV and MJPEG (with and without Huffman tables) of a
//! 640x480 frame, grey and RGB, as a webcam delivers them.
//!
//! The picture is franck's first frame (`../shared/data/franck/frames/00000.jpg`, or
//! `FACECAP_SHARED`) scaled to 640x480; without it a generated one with texture and noise.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_capture::{PixelFormat, decode};
use facecap_core::frame_image::Channels;

fn picture() -> (image::RgbImage, &'static str) {
    let p = facecap_core::shared::data_dir().join("franck/frames/00000.jpg");
    if let Ok(img) = image::open(&p) {
        let img = img.resize_exact(640, 480, image::imageops::FilterType::Triangle);
        return (img.to_rgb8(), "franck frame 0");
    }
    let mut state = 12345u32;
    let img = image::RgbImage::from_fn(640, 480, |x, y| {
        state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        let n = (state >> 27) as f32;
        let v =
            |k: f32| (128.0 + 90.0 * ((x as f32 * k).sin() * (y as f32 * 0.05).cos()) + n) as u8;
        image::Rgb([v(0.03), v(0.05), v(0.07)])
    });
    (img, "generated")
}

/// BT.601 studio-range YUYV of an RGB picture (chroma of each pair's first pixel).
fn yuyv(img: &image::RgbImage) -> Vec<u8> {
    let mut out = Vec::with_capacity(img.len() / 3 * 2);
    for row in img.rows() {
        let px: Vec<[f32; 3]> = row.map(|p| p.0.map(f32::from)).collect();
        for pair in px.chunks_exact(2) {
            let y = |c: [f32; 3]| (16.0 + 0.257 * c[0] + 0.504 * c[1] + 0.098 * c[2]).round() as u8;
            let c = pair[0];
            let cb = (128.0 - 0.148 * c[0] - 0.291 * c[1] + 0.439 * c[2]).round() as u8;
            let cr = (128.0 + 0.439 * c[0] - 0.368 * c[1] - 0.071 * c[2]).round() as u8;
            out.extend([y(pair[0]), cb, y(pair[1]), cr]);
        }
    }
    out
}

/// The JPEG without its DHT segments, as many webcams send MJPEG.
fn without_huffman_tables(jpeg: &[u8]) -> Vec<u8> {
    let mut out = jpeg[..2].to_vec();
    let mut i = 2;
    while i + 4 <= jpeg.len() {
        let marker = jpeg[i + 1];
        if marker == 0xDA {
            out.extend_from_slice(&jpeg[i..]);
            return out;
        }
        let len = usize::from(u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]));
        if marker != 0xC4 {
            out.extend_from_slice(&jpeg[i..i + 2 + len]);
        }
        i += 2 + len;
    }
    out
}

fn benches(c: &mut Criterion) {
    let (img, what) = picture();
    eprintln!("picture: {what}, 640x480");
    let raw = yuyv(&img);
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 85)
        .encode_image(&img)
        .unwrap();
    let bare = without_huffman_tables(&jpeg);
    assert!(bare.len() < jpeg.len());
    for (name, ch) in [("grey", Channels::Grey), ("rgb", Channels::Rgb)] {
        c.bench_function(&format!("decode/yuyv/640x480/{name}"), |b| {
            b.iter(|| decode(PixelFormat::Yuyv, 640, 480, black_box(&raw), ch).unwrap())
        });
        c.bench_function(&format!("decode/mjpeg/640x480/{name}"), |b| {
            b.iter(|| decode(PixelFormat::Mjpeg, 640, 480, black_box(&jpeg), ch).unwrap())
        });
        c.bench_function(&format!("decode/mjpeg-no-dht/640x480/{name}"), |b| {
            b.iter(|| decode(PixelFormat::Mjpeg, 640, 480, black_box(&bare), ch).unwrap())
        });
    }
}

criterion_group! {
    name = decode_benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = benches
}
criterion_main!(decode_benches);
