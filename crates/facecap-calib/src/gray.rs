//! A floating-point grey image: the one image type the detector and the subpixel
//! refinement work on.
//!
//! Pixel coordinates put the centre of the top-left pixel at (0, 0), x to the right and y
//! down (the same convention as `facecap-core` and OpenCV).

/// A grey image with `f32` intensities (0..255 when made from 8-bit data).
#[derive(Debug, Clone, PartialEq)]
pub struct GrayF32 {
    pub width: usize,
    pub height: usize,
    /// Row-major intensities, `width * height` of them.
    pub data: Vec<f32>,
}

impl GrayF32 {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        GrayF32 {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// From 8-bit grey pixels.
    pub fn from_luma8(img: &image::GrayImage) -> Self {
        GrayF32 {
            width: img.width() as usize,
            height: img.height() as usize,
            data: img.as_raw().iter().map(|&v| v as f32).collect(),
        }
    }

    /// From any decoded image, by facecap's one grey rule (Rec. 601 luma, not rounded:
    /// [`facecap_core::frame_image`]).
    pub fn from_dynamic(img: &image::DynamicImage) -> Self {
        Self::from_core(facecap_core::imageops::ImageF32::from_dynamic(img))
    }

    /// From a core grey image (the same values, no copy).
    pub fn from_core(img: facecap_core::imageops::ImageF32) -> Self {
        let (width, height) = (img.width(), img.height());
        GrayF32 {
            width,
            height,
            data: img.into_vec(),
        }
    }

    /// To 8-bit grey pixels (rounded, clamped).
    pub fn to_luma8(&self) -> image::GrayImage {
        let raw = self
            .data
            .iter()
            .map(|&v| v.round().clamp(0.0, 255.0) as u8)
            .collect();
        image::GrayImage::from_raw(self.width as u32, self.height as u32, raw)
            .expect("buffer size matches")
    }

    /// As the stereo crate's image type.
    pub fn to_stereo(&self) -> facecap_stereo::image::GrayF32 {
        facecap_stereo::image::GrayF32::from_raw(
            self.width as u32,
            self.height as u32,
            self.data.clone(),
        )
        .expect("buffer size matches")
    }

    /// From the stereo crate's image type.
    pub fn from_stereo(img: &facecap_stereo::image::GrayF32) -> Self {
        let (w, h) = img.dimensions();
        GrayF32 {
            width: w as usize,
            height: h as usize,
            data: img.as_raw().clone(),
        }
    }

    #[inline]
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// The pixel at (x, y) with the border replicated outside the image.
    #[inline]
    pub fn get_clamped(&self, x: isize, y: isize) -> f32 {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        self.data[y * self.width + x]
    }

    /// Bilinear interpolation at (x, y), border replicated.
    #[inline]
    pub fn bilinear(&self, x: f64, y: f64) -> f32 {
        let x0 = x.floor();
        let y0 = y.floor();
        let ax = (x - x0) as f32;
        let ay = (y - y0) as f32;
        let (xi, yi) = (x0 as isize, y0 as isize);
        let p00 = self.get_clamped(xi, yi);
        let p10 = self.get_clamped(xi + 1, yi);
        let p01 = self.get_clamped(xi, yi + 1);
        let p11 = self.get_clamped(xi + 1, yi + 1);
        (p00 * (1.0 - ax) + p10 * ax) * (1.0 - ay) + (p01 * (1.0 - ax) + p11 * ax) * ay
    }

    /// Separable Gaussian blur with standard deviation `sigma` (border replicated).
    pub fn gaussian_blur(&self, sigma: f64) -> GrayF32 {
        if sigma <= 0.0 {
            return self.clone();
        }
        let r = (3.0 * sigma).ceil() as isize;
        let mut k: Vec<f32> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
            .collect();
        let s: f32 = k.iter().sum();
        k.iter_mut().for_each(|v| *v /= s);
        let (w, h) = (self.width, self.height);
        let r = r as usize;
        let mut tmp = vec![0.0f32; w * h];
        let mut padded = vec![0.0f32; w + 2 * r];
        for y in 0..h {
            let row = &self.data[y * w..(y + 1) * w];
            for (i, p) in padded.iter_mut().enumerate() {
                *p = row[(i as isize - r as isize).clamp(0, w as isize - 1) as usize];
            }
            let dst = &mut tmp[y * w..(y + 1) * w];
            for (i, kv) in k.iter().enumerate() {
                for (d, s) in dst.iter_mut().zip(&padded[i..i + w]) {
                    *d += kv * s;
                }
            }
        }
        let mut out = vec![0.0f32; w * h];
        for y in 0..h {
            let dst = &mut out[y * w..(y + 1) * w];
            for (i, kv) in k.iter().enumerate() {
                let yy = (y as isize + i as isize - r as isize).clamp(0, h as isize - 1) as usize;
                let src = &tmp[yy * w..(yy + 1) * w];
                for (d, s) in dst.iter_mut().zip(src) {
                    *d += kv * s;
                }
            }
        }
        GrayF32 {
            width: w,
            height: h,
            data: out,
        }
    }
}
