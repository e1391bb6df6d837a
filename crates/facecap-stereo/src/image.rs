//! Grey-level `f32` images and the few operations stereo needs: conversion, bilinear
//! sampling, remapping and gradients.

use image::{DynamicImage, ImageBuffer, Luma};

/// A grey-level image with `f32` samples (0..255 when converted from 8-bit images).
pub type GrayF32 = ImageBuffer<Luma<f32>, Vec<f32>>;

/// Converts any image to grey `f32` by facecap's one grey rule (0..255, Rec. 601 luma,
/// not rounded: [`facecap_core::frame_image`]).
pub fn to_gray_f32(img: &DynamicImage) -> GrayF32 {
    from_core(facecap_core::imageops::ImageF32::from_dynamic(img))
}

/// A core grey image as this crate's image type (the same values, no copy).
pub fn from_core(img: facecap_core::imageops::ImageF32) -> GrayF32 {
    let (w, h) = (img.width() as u32, img.height() as u32);
    GrayF32::from_raw(w, h, img.into_vec()).unwrap_or_else(|| GrayF32::new(w, h))
}

/// Converts a grey `f32` image back to 8 bits (rounded, clamped to 0..255).
pub fn to_gray_u8(img: &GrayF32) -> image::GrayImage {
    let (w, h) = img.dimensions();
    image::GrayImage::from_raw(
        w,
        h,
        img.as_raw()
            .iter()
            .map(|&v| v.round().clamp(0.0, 255.0) as u8)
            .collect(),
    )
    .expect("buffer size matches")
}

/// `x.floor()` without a libm call (baseline x86-64 has no rounding instruction); exact
/// for |x| < 2⁵², which every pixel coordinate is.
#[inline]
pub fn fast_floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// Bilinear sample at a real position (pixel centres at integers); `None` outside
/// `[0, w-1] x [0, h-1]`.
#[inline]
pub fn sample_bilinear(img: &GrayF32, x: f64, y: f64) -> Option<f32> {
    let (w, h) = img.dimensions();
    if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (h - 1) as f64) {
        return None;
    }
    let x0 = (fast_floor(x) as u32).min(w.saturating_sub(2));
    let y0 = (fast_floor(y) as u32).min(h.saturating_sub(2));
    let fx = (x - x0 as f64) as f32;
    let fy = (y - y0 as f64) as f32;
    let raw = img.as_raw();
    let i = (y0 * w + x0) as usize;
    let x1 = if w > 1 { 1 } else { 0 };
    let y1 = if h > 1 { w as usize } else { 0 };
    let a = raw[i];
    let b = raw[i + x1];
    let c = raw[i + y1];
    let d = raw[i + y1 + x1];
    Some((a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy)
}

/// Builds a `width x height` image whose pixel `(u, v)` is `src` sampled (bilinearly) at
/// `map(u, v)`; `fill` where that falls outside `src`.
pub fn remap<F>(src: &GrayF32, width: u32, height: u32, fill: f32, map: F) -> GrayF32
where
    F: Fn(f64, f64) -> nalgebra::Vector2<f64>,
{
    remap_rows(src, width, 0..height, fill, map)
}

/// Like [`remap`] but only for the rows `rows` of the destination: the result has
/// `rows.len()` rows, its row 0 being destination row `rows.start`.
pub fn remap_rows<F>(
    src: &GrayF32,
    width: u32,
    rows: std::ops::Range<u32>,
    fill: f32,
    map: F,
) -> GrayF32
where
    F: Fn(f64, f64) -> nalgebra::Vector2<f64>,
{
    let h = rows.end.saturating_sub(rows.start);
    let mut out = GrayF32::new(width, h);
    for (j, v) in rows.enumerate() {
        for u in 0..width {
            let p = map(u as f64, v as f64);
            let s = sample_bilinear(src, p.x, p.y).unwrap_or(fill);
            out.put_pixel(u, j as u32, Luma([s]));
        }
    }
    out
}

/// Horizontal and vertical gradients by central differences (`(I[x+1] - I[x-1]) / 2`),
/// one-sided at the borders.
pub fn gradients(img: &GrayF32) -> (GrayF32, GrayF32) {
    let (w, h) = img.dimensions();
    let raw = img.as_raw();
    let (wu, hu) = (w as usize, h as usize);
    let mut gx = vec![0f32; wu * hu];
    let mut gy = vec![0f32; wu * hu];
    for y in 0..hu {
        for x in 0..wu {
            let i = y * wu + x;
            let (xl, xr) = (x.saturating_sub(1), (x + 1).min(wu - 1));
            let (yu, yd) = (y.saturating_sub(1), (y + 1).min(hu - 1));
            if xr > xl {
                gx[i] = (raw[y * wu + xr] - raw[y * wu + xl]) / (xr - xl) as f32;
            }
            if yd > yu {
                gy[i] = (raw[yd * wu + x] - raw[yu * wu + x]) / (yd - yu) as f32;
            }
        }
    }
    (
        GrayF32::from_raw(w, h, gx).expect("size"),
        GrayF32::from_raw(w, h, gy).expect("size"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_is_exact_on_a_ramp() {
        let img = GrayF32::from_fn(8, 6, |x, y| Luma([2.0 * x as f32 + 3.0 * y as f32]));
        let v = sample_bilinear(&img, 3.25, 2.5).unwrap();
        assert!((v - (6.5 + 7.5)).abs() < 1e-5);
        assert_eq!(sample_bilinear(&img, 7.0, 5.0), Some(14.0 + 15.0));
        assert!(sample_bilinear(&img, 7.01, 1.0).is_none());
        let (gx, gy) = gradients(&img);
        assert_eq!(gx.get_pixel(0, 0)[0], 2.0);
        assert_eq!(gx.get_pixel(4, 3)[0], 2.0);
        assert_eq!(gy.get_pixel(4, 5)[0], 3.0);
    }
}
