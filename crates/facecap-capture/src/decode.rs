//! Camera pixel formats to frame images: packed YUYV 4:2:2, Motion-JPEG (MJPG) and 8-bit
//! grey (GREY), as V4L2 webcams deliver them.
//!
//! # YUYV
//! Two pixels in four bytes, `Y0 Cb Y1 Cr`, studio range (Y in 16..=235, Cb and Cr in
//! 16..=240 around 128) with the ITU-R BT.601 matrix, the convention of webcams' YUYV:
//!
//! ```text
//! R = 1.164 (Y - 16)                 + 1.596 (Cr - 128)
//! G = 1.164 (Y - 16) - 0.392 (Cb - 128) - 0.813 (Cr - 128)
//! B = 1.164 (Y - 16) + 2.017 (Cb - 128)
//! ```
//!
//! clamped to 0..=255. Grey is `(Y - 16) · 255 / 219`, clamped: the Rec. 601 luma of those
//! colours before clamping (facecap's grey rule), without computing them.
//!
//! # MJPG
//! Each frame is a JPEG. Many webcams leave out the Huffman tables (a DHT segment) and
//! rely on the standard ones of the JPEG specification (ITU-T T.81, Annex K.3), which
//! decoders of still images do not assume: [`insert_standard_huffman_tables`] puts them in
//! before the first scan when a frame has none, as the Motion-JPEG AVI format (and every
//! capture library) does. The decoded size must be the negotiated one.
//!
//! A buffer must be cut to the bytes the driver filled (V4L2's `bytesused`) before it
//! reaches these functions: a YUYV buffer of the wrong length is an error, and a JPEG
//! with trailing garbage after its end marker is decoded up to that marker.

use facecap_core::frame_image::{Channels, FrameImage, RgbF32};
use facecap_core::imageops::ImageF32;

/// A camera pixel format (V4L2's four-character codes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    /// `YUYV`: packed 4:2:2, `Y0 Cb Y1 Cr`.
    Yuyv,
    /// `MJPG`: one JPEG per frame.
    Mjpeg,
    /// `GREY`: 8-bit luma.
    Grey,
}

impl PixelFormat {
    /// The four-character code (`YUYV`, `MJPG`, `GREY`).
    pub fn fourcc(self) -> &'static str {
        match self {
            PixelFormat::Yuyv => "YUYV",
            PixelFormat::Mjpeg => "MJPG",
            PixelFormat::Grey => "GREY",
        }
    }

    /// The format of a four-character code (case-insensitive; `MJPEG` and `GRAY` too).
    pub fn from_fourcc(code: &str) -> Option<Self> {
        match code.to_ascii_uppercase().as_str() {
            "YUYV" | "YUY2" => Some(PixelFormat::Yuyv),
            "MJPG" | "MJPEG" => Some(PixelFormat::Mjpeg),
            "GREY" | "GRAY" | "Y800" => Some(PixelFormat::Grey),
            _ => None,
        }
    }
}

/// Why a camera buffer cannot be decoded.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// A raw buffer's length does not match the frame size.
    #[error("{format} {width}x{height} needs {expected} bytes, the buffer has {found}")]
    Length {
        /// The format's code.
        format: &'static str,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Bytes the size needs.
        expected: usize,
        /// Bytes given.
        found: usize,
    },
    /// YUYV needs an even width (two pixels share their colour).
    #[error("YUYV frames need an even width, got {0}")]
    OddWidth(u32),
    /// A size with a zero side.
    #[error("frame size {0}x{1} has a zero side")]
    EmptySize(u32, u32),
    /// Not a JPEG, or a JPEG the decoder refuses.
    #[error("MJPG frame: {0}")]
    Jpeg(String),
    /// A JPEG of another size than the negotiated one.
    #[error("MJPG frame is {found_w}x{found_h}, the camera was set to {width}x{height}")]
    JpegSize {
        /// Negotiated width.
        width: u32,
        /// Negotiated height.
        height: u32,
        /// The JPEG's width.
        found_w: u32,
        /// The JPEG's height.
        found_h: u32,
    },
}

/// Decodes one camera buffer of a `width × height` frame into `channels`.
pub fn decode(
    format: PixelFormat,
    width: u32,
    height: u32,
    bytes: &[u8],
    channels: Channels,
) -> Result<FrameImage, DecodeError> {
    if width == 0 || height == 0 {
        return Err(DecodeError::EmptySize(width, height));
    }
    let (w, h) = (width as usize, height as usize);
    let check = |per_pixel: usize| {
        let expected = w * h * per_pixel;
        if bytes.len() == expected {
            Ok(())
        } else {
            Err(DecodeError::Length {
                format: format.fourcc(),
                width,
                height,
                expected,
                found: bytes.len(),
            })
        }
    };
    match format {
        PixelFormat::Grey => {
            check(1)?;
            // The length is checked: the buffer fills the image exactly.
            let data = bytes.iter().map(|&v| f32::from(v)).collect();
            let g = ImageF32::from_vec(w, h, data).unwrap_or_else(|_| ImageF32::new(w, h));
            Ok(FrameImage::Grey(g).into_channels(channels))
        }
        PixelFormat::Yuyv => {
            if width % 2 == 1 {
                return Err(DecodeError::OddWidth(width));
            }
            check(2)?;
            Ok(yuyv(w, h, bytes, channels))
        }
        PixelFormat::Mjpeg => {
            // A frame cut short decodes with its missing part grey, without a word.
            if let Some(what) = facecap_core::imageops::jpeg_damage(bytes) {
                return Err(DecodeError::Jpeg(
                    what.replace("the file ends", "the frame ends"),
                ));
            }
            let jpeg = insert_standard_huffman_tables(bytes)?;
            let img = image::load_from_memory_with_format(&jpeg, image::ImageFormat::Jpeg)
                .map_err(|e| DecodeError::Jpeg(e.to_string()))?;
            if (img.width(), img.height()) != (width, height) {
                return Err(DecodeError::JpegSize {
                    width,
                    height,
                    found_w: img.width(),
                    found_h: img.height(),
                });
            }
            Ok(FrameImage::from_dynamic(&img, channels))
        }
    }
}

fn yuyv(w: usize, h: usize, bytes: &[u8], channels: Channels) -> FrameImage {
    let luma = |y: u8| ((f32::from(y) - 16.0) * (255.0 / 219.0)).clamp(0.0, 255.0);
    match channels {
        Channels::Grey => {
            let data = bytes.chunks_exact(2).map(|p| luma(p[0])).collect();
            FrameImage::Grey(ImageF32::from_vec(w, h, data).unwrap_or_else(|_| ImageF32::new(w, h)))
        }
        Channels::Rgb => {
            // Written in place, two pixels (six values) per four bytes.
            let mut raw = vec![0.0f32; w * h * 3];
            for (q, out) in bytes.chunks_exact(4).zip(raw.chunks_exact_mut(6)) {
                let (cb, cr) = (f32::from(q[1]) - 128.0, f32::from(q[3]) - 128.0);
                let (dr, dg, db) = (1.596 * cr, -0.392 * cb - 0.813 * cr, 2.017 * cb);
                for (k, y) in [q[0], q[2]].into_iter().enumerate() {
                    let c = 1.164 * (f32::from(y) - 16.0);
                    out[3 * k] = (c + dr).clamp(0.0, 255.0);
                    out[3 * k + 1] = (c + dg).clamp(0.0, 255.0);
                    out[3 * k + 2] = (c + db).clamp(0.0, 255.0);
                }
            }
            let (wu, hu) = (w as u32, h as u32);
            FrameImage::Rgb(RgbF32::from_raw(wu, hu, raw).unwrap_or_else(|| RgbF32::new(wu, hu)))
        }
    }
}

/// The standard Huffman tables (ITU-T T.81, Annex K.3) as one DHT segment: luminance DC
/// (class 0, id 0), luminance AC (1, 0), chrominance DC (0, 1), chrominance AC (1, 1).
fn standard_dht() -> Vec<u8> {
    const DC_LUMA_BITS: [u8; 16] = [0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0];
    const DC_CHROMA_BITS: [u8; 16] = [0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0];
    const DC_VALUES: [u8; 12] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11];
    const AC_LUMA_BITS: [u8; 16] = [0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7d];
    const AC_LUMA_VALUES: [u8; 162] = [
        0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51, 0x61,
        0x07, 0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xa1, 0x08, 0x23, 0x42, 0xb1, 0xc1, 0x15, 0x52,
        0xd1, 0xf0, 0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0a, 0x16, 0x17, 0x18, 0x19, 0x1a, 0x25,
        0x26, 0x27, 0x28, 0x29, 0x2a, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44, 0x45,
        0x46, 0x47, 0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63, 0x64,
        0x65, 0x66, 0x67, 0x68, 0x69, 0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a, 0x83,
        0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99,
        0x9a, 0xa2, 0xa3, 0xa4, 0xa5, 0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4, 0xb5, 0xb6,
        0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3, 0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca, 0xd2, 0xd3,
        0xd4, 0xd5, 0xd6, 0xd7, 0xd8, 0xd9, 0xda, 0xe1, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7, 0xe8,
        0xe9, 0xea, 0xf1, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8, 0xf9, 0xfa,
    ];
    const AC_CHROMA_BITS: [u8; 16] = [0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77];
    const AC_CHROMA_VALUES: [u8; 162] = [
        0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07, 0x61,
        0x71, 0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xa1, 0xb1, 0xc1, 0x09, 0x23, 0x33,
        0x52, 0xf0, 0x15, 0x62, 0x72, 0xd1, 0x0a, 0x16, 0x24, 0x34, 0xe1, 0x25, 0xf1, 0x17, 0x18,
        0x19, 0x1a, 0x26, 0x27, 0x28, 0x29, 0x2a, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44,
        0x45, 0x46, 0x47, 0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63,
        0x64, 0x65, 0x66, 0x67, 0x68, 0x69, 0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a,
        0x82, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97,
        0x98, 0x99, 0x9a, 0xa2, 0xa3, 0xa4, 0xa5, 0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4,
        0xb5, 0xb6, 0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3, 0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca,
        0xd2, 0xd3, 0xd4, 0xd5, 0xd6, 0xd7, 0xd8, 0xd9, 0xda, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7,
        0xe8, 0xe9, 0xea, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8, 0xf9, 0xfa,
    ];
    let tables: [(u8, &[u8; 16], &[u8]); 4] = [
        (0x00, &DC_LUMA_BITS, &DC_VALUES),
        (0x10, &AC_LUMA_BITS, &AC_LUMA_VALUES),
        (0x01, &DC_CHROMA_BITS, &DC_VALUES),
        (0x11, &AC_CHROMA_BITS, &AC_CHROMA_VALUES),
    ];
    let mut body = Vec::new();
    for (class_id, bits, values) in tables {
        body.push(class_id);
        body.extend_from_slice(bits);
        body.extend_from_slice(values);
    }
    let len = (body.len() + 2) as u16;
    let mut seg = vec![0xFF, 0xC4];
    seg.extend_from_slice(&len.to_be_bytes());
    seg.extend_from_slice(&body);
    seg
}

/// The JPEG with the standard Huffman tables inserted before its first scan when it has
/// no DHT segment there (webcam MJPEG); unchanged otherwise. Errors for data that is not
/// a JPEG (no start marker, or a segment running past the end before the first scan).
pub fn insert_standard_huffman_tables(
    jpeg: &[u8],
) -> Result<std::borrow::Cow<'_, [u8]>, DecodeError> {
    if jpeg.len() < 4 || jpeg[0] != 0xFF || jpeg[1] != 0xD8 {
        return Err(DecodeError::Jpeg("no JPEG start marker (FF D8)".into()));
    }
    let mut i = 2;
    loop {
        // Fill bytes (FF FF ...) may precede a marker.
        while jpeg.get(i) == Some(&0xFF) && jpeg.get(i + 1) == Some(&0xFF) {
            i += 1;
        }
        let (Some(&0xFF), Some(&marker)) = (jpeg.get(i), jpeg.get(i + 1)) else {
            return Err(DecodeError::Jpeg(format!(
                "no marker at byte {i} before the first scan"
            )));
        };
        match marker {
            0xC4 => return Ok(std::borrow::Cow::Borrowed(jpeg)),
            0xDA => {
                let mut out = Vec::with_capacity(jpeg.len() + 432);
                out.extend_from_slice(&jpeg[..i]);
                out.extend_from_slice(&standard_dht());
                out.extend_from_slice(&jpeg[i..]);
                return Ok(std::borrow::Cow::Owned(out));
            }
            0xD8 | 0x01 | 0xD0..=0xD7 => i += 2,
            _ => {
                let len = jpeg
                    .get(i + 2..i + 4)
                    .map(|b| usize::from(u16::from_be_bytes([b[0], b[1]])))
                    .filter(|&n| n >= 2 && i + 2 + n <= jpeg.len())
                    .ok_or_else(|| {
                        DecodeError::Jpeg(format!(
                            "segment FF {marker:02X} at byte {i} runs past the end"
                        ))
                    })?;
                i += 2 + len;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rgb_of(f: &FrameImage) -> Vec<f32> {
        match f {
            FrameImage::Rgb(c) => c.as_raw().clone(),
            FrameImage::Grey(_) => panic!("not RGB"),
        }
    }

    #[test]
    fn yuyv_black_white_and_colours_follow_bt601() {
        // Two macro-pixels: black and white (no colour), then pure red's YCbCr.
        let bytes = [16, 128, 235, 128, 81, 90, 81, 240];
        let f = decode(PixelFormat::Yuyv, 4, 1, &bytes, Channels::Rgb).unwrap();
        let v = rgb_of(&f);
        assert_eq!(&v[0..3], &[0.0, 0.0, 0.0]);
        for c in &v[3..6] {
            assert!((c - 255.0).abs() < 0.6, "{v:?}");
        }
        // BT.601 red (Y 81, Cb 90, Cr 240) is (255, 0, 0) within rounding.
        assert!(v[6] > 253.0 && v[7] < 1.5 && v[8] < 1.5, "{:?}", &v[6..9]);
        // Grey is the luma of the unclamped colours: 0, 255, and red's luma 0.299 * 255
        // within the rounding of its Y (81 for 81.48: 0.5 * 255 / 219 = 0.58).
        let g = decode(PixelFormat::Yuyv, 4, 1, &bytes, Channels::Grey)
            .unwrap()
            .into_grey();
        assert_eq!((g.data()[0], g.data()[1]), (0.0, 255.0));
        assert!((g.data()[2] - 0.299 * 255.0).abs() < 0.6, "{}", g.data()[2]);
    }

    #[test]
    fn raw_buffers_of_the_wrong_size_are_errors() {
        let e = decode(PixelFormat::Yuyv, 4, 2, &[0; 15], Channels::Grey).unwrap_err();
        assert_eq!(e.to_string(), "YUYV 4x2 needs 16 bytes, the buffer has 15");
        assert!(matches!(
            decode(PixelFormat::Yuyv, 3, 2, &[0; 12], Channels::Grey),
            Err(DecodeError::OddWidth(3))
        ));
        assert!(decode(PixelFormat::Grey, 0, 2, &[], Channels::Grey).is_err());
        let g = decode(PixelFormat::Grey, 2, 1, &[7, 200], Channels::Rgb).unwrap();
        assert_eq!(rgb_of(&g), [7.0, 7.0, 7.0, 200.0, 200.0, 200.0]);
        for (code, f) in [
            ("yuyv", PixelFormat::Yuyv),
            ("MJPEG", PixelFormat::Mjpeg),
            ("GREY", PixelFormat::Grey),
        ] {
            assert_eq!(PixelFormat::from_fourcc(code), Some(f));
        }
        assert_eq!(PixelFormat::from_fourcc("H264"), None);
    }

    /// A JPEG made by the image crate, and the same stream with its DHT segments cut out,
    /// as webcams send it.
    fn jpeg_pair() -> (image::RgbImage, Vec<u8>, Vec<u8>) {
        let img = image::RgbImage::from_fn(48, 32, |x, y| {
            image::Rgb([(x * 5) as u8, (y * 7) as u8, ((x + y) * 3) as u8])
        });
        let mut full = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut full, 90)
            .encode_image(&img)
            .unwrap();
        let (mut cut, mut i) = (full[..2].to_vec(), 2);
        while full[i + 1] != 0xDA {
            let len = usize::from(u16::from_be_bytes([full[i + 2], full[i + 3]]));
            if full[i + 1] != 0xC4 {
                cut.extend_from_slice(&full[i..i + 2 + len]);
            }
            i += 2 + len;
        }
        cut.extend_from_slice(&full[i..]);
        (img, full, cut)
    }

    #[test]
    fn mjpeg_without_huffman_tables_decodes_like_the_full_jpeg() {
        let (img, full, cut) = jpeg_pair();
        assert!(cut.len() < full.len(), "the encoder wrote DHT segments");
        // The still-image decoder refuses the cut stream on its own.
        assert!(image::load_from_memory_with_format(&cut, image::ImageFormat::Jpeg).is_err());
        let a = decode(PixelFormat::Mjpeg, 48, 32, &full, Channels::Rgb).unwrap();
        let b = decode(PixelFormat::Mjpeg, 48, 32, &cut, Channels::Rgb).unwrap();
        // The encoder uses the standard tables: inserting them gives the same pixels.
        assert_eq!(rgb_of(&a), rgb_of(&b));
        // And the pixels are the picture (JPEG quality 90).
        let err: f32 = rgb_of(&a)
            .iter()
            .zip(img.as_raw())
            .map(|(a, &b)| (a - f32::from(b)).abs())
            .sum::<f32>()
            / (48.0 * 32.0 * 3.0);
        assert!(err < 3.0, "mean error {err}");
        // A full JPEG is passed through untouched.
        assert!(matches!(
            insert_standard_huffman_tables(&full).unwrap(),
            std::borrow::Cow::Borrowed(_)
        ));
    }

    #[test]
    fn bad_jpegs_and_wrong_sizes_are_errors() {
        let (_, full, _) = jpeg_pair();
        let e = decode(PixelFormat::Mjpeg, 64, 48, &full, Channels::Grey).unwrap_err();
        assert_eq!(
            e.to_string(),
            "MJPG frame is 48x32, the camera was set to 64x48"
        );
        for bad in [
            &b"not a jpeg"[..],
            &full[..3],
            &full[..40],
            &[0xFF, 0xD8, 0xFF, 0xE0, 0xFF, 0xFF],
        ] {
            assert!(
                matches!(
                    decode(PixelFormat::Mjpeg, 48, 32, bad, Channels::Grey),
                    Err(DecodeError::Jpeg(_))
                ),
                "{bad:?}"
            );
        }
    }

    proptest::proptest! {
        /// Any bytes, any size, any format: a frame or an error, never a panic.
        #[test]
        fn random_buffers_never_panic(
            bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..600),
            w in 0u32..40,
            h in 0u32..20,
            jpeg_start in proptest::bool::ANY,
        ) {
            let mut b = bytes;
            if jpeg_start && b.len() >= 2 {
                b[0] = 0xFF;
                b[1] = 0xD8;
            }
            for f in [PixelFormat::Yuyv, PixelFormat::Mjpeg, PixelFormat::Grey] {
                for c in [Channels::Grey, Channels::Rgb] {
                    let _ = decode(f, w, h, &b, c);
                }
            }
            let _ = insert_standard_huffman_tables(&b);
        }
    }
}
