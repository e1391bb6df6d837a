//! Image helpers: a float grey image, bilinear sampling, gradients, Gaussian blur and
//! image pyramids, and loading and saving with errors that name the file.
//!
//! # Conventions
//! * Pixel coordinates are those of [`crate::shape`]: the centre of the top-left pixel is
//!   at (0, 0), x to the right, y down; pixel `(x, y)` is stored at `data[y * width + x]`.
//! * Intensities keep the 8-bit scale: an [`ImageF32`] made from an 8-bit image holds
//!   values in 0..=255 (16-bit images are divided by 257, float images multiplied by 255).
//! * Colour is turned into grey with the Rec. 601 luma weights
//!   `Y = 0.299 R + 0.587 G + 0.114 B` (the weights of classic video and of most AAM
//!   literature; note that the `image` crate's own `to_luma8` uses Rec. 709 weights).
//! * One bilinear sampler, whose border is a parameter ([`ImageF32::sample_with`],
//!   [`Border`]): [`ImageF32::sample`] clamps to the edge (a position outside the image
//!   takes the value at the nearest point of the rectangle spanned by the pixel centres,
//!   `[0, width - 1] × [0, height - 1]`; the AAM's warps and calibration's corner
//!   windows), [`ImageF32::sample_inside`] has no value outside that rectangle (the
//!   stereo matcher, which must not match against invented pixels). Inside, both give
//!   the same number. [`ImageF32::remap`] resamples a whole image through a map.
//!
//! # Gradients
//! [`ImageF32::gradients`] offers central differences, Sobel and Scharr. All three are
//! normalised to intensity units per pixel, so the gradient of a linear ramp
//! `I = a x + b y + c` is `(a, b)` exactly, borders included: across the derivative
//! direction the image is extended linearly beyond the border (so a central difference
//! there becomes the one-sided difference), along the smoothing direction it is extended
//! by repeating the edge pixel.
//!
//! # Blur and pyramids
//! [`ImageF32::gaussian_blur`] is a separable convolution with a sampled, normalised
//! Gaussian of radius `ceil(3 σ)`; beyond the border the image is mirrored about the edge
//! of the outermost pixel (`… c b a | a b c …`), which keeps the mean of the image exactly.
//!
//! [`ImageF32::downsample2`] averages 2×2 blocks: output pixel `(x, y)` is the mean of
//! input pixels `(2x, 2y)`, `(2x+1, 2y)`, `(2x, 2y+1)`, `(2x+1, 2y+1)` (an odd last row
//! or column is dropped). Its centre lies at input position `(2x + 0.5, 2y + 0.5)`, so
//! coordinates map between levels as
//!
//! ```text
//! x_{l+1} = (x_l - 0.5) / 2        x_l = 2 x_{l+1} + 0.5
//! ```
//!
//! and in general `x_l + 0.5 = (x_0 + 0.5) / 2^l` ([`Pyramid::map_point`]). A
//! [`Pyramid`] level is the previous level blurred (σ = 1 pixel by default) and then
//! downsampled this way.

use std::path::{Path, PathBuf};

use image::{DynamicImage, GrayImage, RgbImage};
use nalgebra::Vector2;

/// Rec. 601 luma weight of red.
pub const LUMA_R: f32 = 0.299;
/// Rec. 601 luma weight of green.
pub const LUMA_G: f32 = 0.587;
/// Rec. 601 luma weight of blue.
pub const LUMA_B: f32 = 0.114;

/// Errors of the image helpers.
#[derive(Debug, thiserror::Error)]
pub enum ImageOpsError {
    /// The pixel buffer does not match the image size.
    #[error("image {width}x{height} needs {expected} values, got {found}")]
    BufferSize {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// `width * height`.
        expected: usize,
        /// The buffer's length.
        found: usize,
    },
    /// The image is too small for the operation.
    #[error("image {width}x{height} is too small: {what}")]
    TooSmall {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// The operation and what it needs.
        what: String,
    },
    /// A parameter is out of range (e.g. a negative or NaN blur σ).
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// An image file could not be opened or decoded.
    #[error("cannot load image {}: {source}", path.display())]
    Load {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: image::ImageError,
    },
    /// An image file decodes to more pixels than the decoding limit.
    #[error(
        "image {} is {width}x{height} ({:.1} megapixels), over the limit of {limit} megapixels (raise it with {MAX_MEGAPIXELS_ENV}=N)",
        path.display(),
        *width as f64 * *height as f64 / 1e6
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// The limit, megapixels.
        limit: f64,
    },
    /// An image file is damaged (e.g. a JPEG cut short), though a decoder might make a
    /// picture of it.
    #[error("image {} is damaged: {what}", path.display())]
    Damaged {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// An image file could not be encoded or written.
    #[error("cannot save image {}: {message}", path.display())]
    Save {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// The derivative filter of [`ImageF32::gradients`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GradientKernel {
    /// `(I(x+1) - I(x-1)) / 2`.
    #[default]
    Central,
    /// Sobel, `[1 2 1]ᵀ [-1 0 1] / 8`.
    Sobel,
    /// Scharr, `[3 10 3]ᵀ [-1 0 1] / 32`.
    Scharr,
}

/// What a sampler gives outside the image ([`ImageF32::sample_with`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Border {
    /// The value at the nearest point of `[0, width - 1] × [0, height - 1]`.
    #[default]
    Clamp,
    /// No value outside that rectangle.
    Nothing,
}

/// `x.floor()` without a libm call (baseline x86-64 has no rounding instruction); exact
/// for |x| < 2⁵², which every pixel coordinate is.
#[inline]
pub fn fast_floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// An owned single-channel float image, row-major (see the module documentation).
///
/// The buffer always holds exactly `width * height` values.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImageF32 {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

/// Mirror index for `i` in `0..n` (half-sample symmetric, period `2n`). `n` must be > 0.
#[inline]
fn reflect(i: isize, n: usize) -> usize {
    let period = 2 * n as isize;
    let m = i.rem_euclid(period);
    if m >= n as isize {
        (period - 1 - m) as usize
    } else {
        m as usize
    }
}

/// [`ImageF32::blur_downsample2`] of an image of `channels` interleaved values a pixel
/// (`width × height × channels` values, row by row): each channel is blurred and halved
/// as a grey image would be, in one pass over the interleaved data. Returns the
/// `width / 2 × height / 2` result, interleaved the same way.
pub fn blur_downsample2_interleaved(
    data: &[f32],
    width: usize,
    height: usize,
    channels: usize,
    sigma: f64,
) -> Result<Vec<f32>, ImageOpsError> {
    crate::cpu::fast(
        #[inline(always)]
        || {
            if !(sigma.is_finite() && sigma >= 0.0) {
                return Err(ImageOpsError::InvalidParameter(format!(
                    "blur sigma must be finite and non-negative, got {sigma}"
                )));
            }
            halvable(width, height)?;
            if channels == 0 || data.len() != width * height * channels {
                return Err(ImageOpsError::InvalidParameter(format!(
                    "{} values for a {width}x{height} image of {channels} channel(s)",
                    data.len()
                )));
            }
            let (c, r) = halving_kernel(sigma);
            Ok(blur_halve(data, width, height, channels, &c, r))
        },
    )
}

/// The kernel of [`ImageF32::blur_downsample2`]: `c_k = (g_k + g_{k-1}) / 2` for
/// `k = 0 ..= 2r + 1` (the Gaussian `g` of radius `r` convolved with the 2-pixel
/// average), and `r`.
fn halving_kernel(sigma: f64) -> (Vec<f32>, usize) {
    let g = if sigma == 0.0 {
        vec![1.0f32]
    } else {
        gaussian_kernel(sigma)
    };
    let c = (0..g.len() + 1)
        .map(|k| {
            let a = g.get(k).copied().unwrap_or(0.0);
            let b = if k > 0 { g[k - 1] } else { 0.0 };
            0.5 * (a + b)
        })
        .collect();
    (c, g.len() / 2)
}

/// Blurs with the halving kernel `c` (radius `r`) and keeps every other row and column:
/// `w × h` pixels of `ch` interleaved values to `w/2 × h/2`. Mirrored borders.
#[inline(always)]
fn blur_halve(data: &[f32], w: usize, h: usize, ch: usize, c: &[f32], r: usize) -> Vec<f32> {
    let (ow, oh) = (w / 2, h / 2);
    let (rw, orw) = (w * ch, ow * ch);
    let ri = r as isize;
    // Vertical pass first, at every other row (half the rows for the horizontal pass
    // to decimate): each output row is a sum of whole source rows. The kernel is
    // symmetric (c_k = c_{n-1-k}, n = c.len() even): each weight multiplies the sum of
    // its two rows, one pass over the output row per pair.
    // The first pair writes the row (no zeroed buffer to add to: 0 + x is x).
    let n = c.len();
    let mut tmp: Vec<f32> = Vec::with_capacity(rw * oh);
    for y in 0..oh {
        let row = |k: usize| {
            let sy = reflect(2 * y as isize + k as isize - ri, h);
            &data[sy * rw..(sy + 1) * rw]
        };
        tmp.extend(row(0).iter().zip(row(n - 1)).map(|(a, b)| c[0] * (a + b)));
        let dst = &mut tmp[y * rw..(y + 1) * rw];
        for (k, &ck) in c.iter().enumerate().take(n / 2).skip(1) {
            for ((d, a), b) in dst.iter_mut().zip(row(k)).zip(row(n - 1 - k)) {
                *d += ck * (a + b);
            }
        }
    }
    // Horizontal pass at every other pixel, through a mirrored, padded row split into
    // its even and odd pixels, so each kernel tap is one contiguous slice.
    let np = (w + 2 * r + 2).next_multiple_of(2);
    let mut padded = vec![0.0f32; np * ch];
    let (mut even, mut odd) = (vec![0.0f32; np / 2 * ch], vec![0.0f32; np / 2 * ch]);
    let mut out: Vec<f32> = Vec::with_capacity(orw * oh);
    for y in 0..oh {
        let row = &tmp[y * rw..(y + 1) * rw];
        for i in (0..r).chain(r + w..np) {
            let j = reflect(i as isize - ri, w);
            padded[i * ch..(i + 1) * ch].copy_from_slice(&row[j * ch..(j + 1) * ch]);
        }
        padded[r * ch..(r + w) * ch].copy_from_slice(row);
        if ch == 1 {
            for ((e, o), pair) in even
                .iter_mut()
                .zip(odd.iter_mut())
                .zip(padded.chunks_exact(2))
            {
                *e = pair[0];
                *o = pair[1];
            }
        } else {
            for ((e, o), pair) in even
                .chunks_exact_mut(ch)
                .zip(odd.chunks_exact_mut(ch))
                .zip(padded.chunks_exact(2 * ch))
            {
                e.copy_from_slice(&pair[..ch]);
                o.copy_from_slice(&pair[ch..]);
            }
        }
        // padded[2x + k]: even[x + k/2] for even k, odd[x + k/2] for odd k.
        let tap = |k: usize| {
            let src = if k.is_multiple_of(2) { &even } else { &odd };
            &src[k / 2 * ch..k / 2 * ch + orw]
        };
        out.extend(tap(0).iter().zip(tap(n - 1)).map(|(a, b)| c[0] * (a + b)));
        let dst = &mut out[y * orw..(y + 1) * orw];
        for (k, &ck) in c.iter().enumerate().take(n / 2).skip(1) {
            for ((d, a), b) in dst.iter_mut().zip(tap(k)).zip(tap(n - 1 - k)) {
                *d += ck * (a + b);
            }
        }
    }
    out
}

/// Clamp index for `i` in `0..n`. `n` must be > 0.
#[inline]
fn clamp_index(i: isize, n: usize) -> usize {
    i.clamp(0, n as isize - 1) as usize
}

impl ImageF32 {
    /// A black (all zero) image.
    pub fn new(width: usize, height: usize) -> Self {
        Self::filled(width, height, 0.0)
    }

    /// An image with every pixel set to `value`.
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        ImageF32 {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// An image from a row-major buffer of exactly `width * height` values.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Result<Self, ImageOpsError> {
        if data.len() != width * height {
            return Err(ImageOpsError::BufferSize {
                width,
                height,
                expected: width * height,
                found: data.len(),
            });
        }
        Ok(ImageF32 {
            width,
            height,
            data,
        })
    }

    /// An image with pixel `(x, y)` set to `f(x, y)`.
    pub fn from_fn<F>(width: usize, height: usize, mut f: F) -> Self
    where
        F: FnMut(usize, usize) -> f32,
    {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        ImageF32 {
            width,
            height,
            data,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// True when the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The row-major pixel values.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The row-major pixel values, mutable (the length cannot change).
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// The pixel buffer.
    pub fn into_vec(self) -> Vec<f32> {
        self.data
    }

    /// Pixel `(x, y)`, or `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        if x < self.width && y < self.height {
            self.data.get(y * self.width + x).copied()
        } else {
            None
        }
    }

    /// Mutable pixel `(x, y)`, or `None` outside the image.
    pub fn get_mut(&mut self, x: usize, y: usize) -> Option<&mut f32> {
        if x < self.width && y < self.height {
            self.data.get_mut(y * self.width + x)
        } else {
            None
        }
    }

    /// Pixel `(x, y)` with the coordinates clamped into the image; 0 for an empty image.
    pub fn get_clamped(&self, x: isize, y: isize) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let x = clamp_index(x, self.width);
        let y = clamp_index(y, self.height);
        self.data[y * self.width + x]
    }

    /// Bilinear interpolation at `(x, y)`, clamped to the edge (see the module
    /// documentation); 0 for an empty image, and NaN for a NaN coordinate.
    pub fn sample(&self, x: f64, y: f64) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        if x.is_nan() || y.is_nan() {
            return f32::NAN;
        }
        let xc = x.clamp(0.0, (self.width - 1) as f64);
        let yc = y.clamp(0.0, (self.height - 1) as f64);
        let x0 = xc as usize; // xc >= 0: truncation is floor
        let y0 = yc as usize;
        let fx = (xc - x0 as f64) as f32;
        let fy = (yc - y0 as f64) as f32;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let r0 = y0 * self.width;
        let r1 = y1 * self.width;
        let top = self.data[r0 + x0] + fx * (self.data[r0 + x1] - self.data[r0 + x0]);
        let bottom = self.data[r1 + x0] + fx * (self.data[r1 + x1] - self.data[r1 + x0]);
        top + fy * (bottom - top)
    }

    /// Bilinear interpolation at `(x, y)` with the given border; `None` only for
    /// [`Border::Nothing`] outside `[0, width - 1] × [0, height - 1]` (and for an empty
    /// image or a NaN coordinate).
    #[inline]
    pub fn sample_with(&self, x: f64, y: f64, border: Border) -> Option<f32> {
        match border {
            Border::Clamp => Some(self.sample(x, y)),
            Border::Nothing => self.sample_inside(x, y),
        }
    }

    /// Bilinear interpolation at `(x, y)`, `None` outside `[0, width - 1] × [0, height -
    /// 1]` ([`Border::Nothing`]); inside, the value of [`ImageF32::sample`].
    #[inline]
    pub fn sample_inside(&self, x: f64, y: f64) -> Option<f32> {
        let inside =
            x >= 0.0 && y >= 0.0 && x <= self.width as f64 - 1.0 && y <= self.height as f64 - 1.0;
        inside.then(|| self.sample(x, y))
    }

    /// Pixel `(x, y)`, for loops that stay inside the image.
    ///
    /// # Panics
    /// Outside the image (a bug of the caller, never a user's input).
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        assert!(x < self.width, "x {x} outside an image {} wide", self.width);
        self.data[y * self.width + x]
    }

    /// A `width × height` image whose pixel `(u, v)` is this image sampled
    /// ([`ImageF32::sample_inside`]) at `map(u, v)`; `fill` where that falls outside.
    pub fn remap<F>(&self, width: usize, height: usize, fill: f32, map: F) -> ImageF32
    where
        F: Fn(f64, f64) -> Vector2<f64>,
    {
        self.remap_rows(width, 0..height, fill, map)
    }

    /// Like [`ImageF32::remap`] for the destination rows `rows` only: the result has
    /// `rows.len()` rows, its row 0 being destination row `rows.start`.
    pub fn remap_rows<F>(
        &self,
        width: usize,
        rows: std::ops::Range<usize>,
        fill: f32,
        map: F,
    ) -> ImageF32
    where
        F: Fn(f64, f64) -> Vector2<f64>,
    {
        let h = rows.end.saturating_sub(rows.start);
        let mut out = ImageF32::new(width, h);
        for (j, v) in rows.enumerate() {
            for u in 0..width {
                let p = map(u as f64, v as f64);
                out.data[j * width + u] = self.sample_inside(p.x, p.y).unwrap_or(fill);
            }
        }
        out
    }

    /// The mean intensity (0 for an empty image).
    pub fn mean(&self) -> f64 {
        if self.data.is_empty() {
            return 0.0;
        }
        self.data.iter().map(|&v| v as f64).sum::<f64>() / self.data.len() as f64
    }

    /// An 8-bit grey image as floats in 0..=255.
    pub fn from_gray(img: &GrayImage) -> Self {
        let (w, h) = (img.width() as usize, img.height() as usize);
        let data = img.as_raw()[..w * h].iter().map(|&v| v as f32).collect();
        ImageF32 {
            width: w,
            height: h,
            data,
        }
    }

    /// The Rec. 601 luma of an 8-bit colour image, in 0..=255 (not rounded).
    pub fn from_rgb(img: &RgbImage) -> Self {
        let (w, h) = (img.width() as usize, img.height() as usize);
        let data = img.as_raw()[..w * h * 3]
            .chunks_exact(3)
            .map(|p| LUMA_R * p[0] as f32 + LUMA_G * p[1] as f32 + LUMA_B * p[2] as f32)
            .collect();
        ImageF32 {
            width: w,
            height: h,
            data,
        }
    }

    /// The grey (Rec. 601 luma) version of any decoded image, on the 8-bit scale
    /// (alpha is ignored).
    pub fn from_dynamic(img: &DynamicImage) -> Self {
        match img {
            DynamicImage::ImageLuma8(g) => Self::from_gray(g),
            DynamicImage::ImageRgb8(c) => Self::from_rgb(c),
            DynamicImage::ImageLumaA8(g) => {
                let (w, h) = (g.width() as usize, g.height() as usize);
                let data = g.as_raw()[..w * h * 2]
                    .chunks_exact(2)
                    .map(|p| p[0] as f32)
                    .collect();
                ImageF32 {
                    width: w,
                    height: h,
                    data,
                }
            }
            other => {
                let c = other.to_rgb32f();
                let (w, h) = (c.width() as usize, c.height() as usize);
                let data = c.as_raw()[..w * h * 3]
                    .chunks_exact(3)
                    .map(|p| 255.0 * (LUMA_R * p[0] + LUMA_G * p[1] + LUMA_B * p[2]))
                    .collect();
                ImageF32 {
                    width: w,
                    height: h,
                    data,
                }
            }
        }
    }

    /// The image as 8 bits: values rounded and clamped to 0..=255 (NaN becomes 0).
    pub fn to_gray(&self) -> GrayImage {
        let raw: Vec<u8> = self.data.iter().map(|&v| to_u8(v)).collect();
        GrayImage::from_raw(self.width as u32, self.height as u32, raw)
            .unwrap_or_else(|| GrayImage::new(self.width as u32, self.height as u32))
    }

    /// The image as 8-bit grey after a linear stretch of `[lo, hi]` to `[0, 255]`
    /// (for looking at gradients or model textures with arbitrary range).
    pub fn to_gray_stretched(&self, lo: f32, hi: f32) -> GrayImage {
        let scale = if hi > lo { 255.0 / (hi - lo) } else { 0.0 };
        let raw: Vec<u8> = self.data.iter().map(|&v| to_u8((v - lo) * scale)).collect();
        GrayImage::from_raw(self.width as u32, self.height as u32, raw)
            .unwrap_or_else(|| GrayImage::new(self.width as u32, self.height as u32))
    }

    /// The x and y derivatives, in intensity units per pixel (see the module
    /// documentation for normalisation and borders).
    pub fn gradients(&self, kernel: GradientKernel) -> (ImageF32, ImageF32) {
        (self.gradient_x(kernel), self.gradient_y(kernel))
    }

    /// The x derivative (see [`ImageF32::gradients`]).
    pub fn gradient_x(&self, kernel: GradientKernel) -> ImageF32 {
        let (w, h) = (self.width, self.height);
        let mut out = ImageF32::new(w, h);
        if w < 2 {
            return out;
        }
        // Derivative along x with linear extrapolation at the borders.
        let mut d = vec![0.0f32; w * h];
        for y in 0..h {
            let row = &self.data[y * w..(y + 1) * w];
            let dr = &mut d[y * w..(y + 1) * w];
            dr[0] = row[1] - row[0];
            dr[w - 1] = row[w - 1] - row[w - 2];
            for x in 1..w - 1 {
                dr[x] = 0.5 * (row[x + 1] - row[x - 1]);
            }
        }
        smooth_y(&d, w, h, kernel, &mut out.data);
        out
    }

    /// The y derivative (see [`ImageF32::gradients`]).
    pub fn gradient_y(&self, kernel: GradientKernel) -> ImageF32 {
        let (w, h) = (self.width, self.height);
        let mut out = ImageF32::new(w, h);
        if h < 2 {
            return out;
        }
        let mut d = vec![0.0f32; w * h];
        for y in 0..h {
            let (up, down, scale) = if y == 0 {
                (0, 1, 1.0)
            } else if y == h - 1 {
                (h - 2, h - 1, 1.0)
            } else {
                (y - 1, y + 1, 0.5)
            };
            for x in 0..w {
                d[y * w + x] = scale * (self.data[down * w + x] - self.data[up * w + x]);
            }
        }
        smooth_x(&d, w, h, kernel, &mut out.data);
        out
    }

    /// Separable Gaussian blur with standard deviation `sigma` pixels (mirrored borders,
    /// see the module documentation). `sigma == 0` copies the image; a negative or
    /// non-finite `sigma` is an error.
    pub fn gaussian_blur(&self, sigma: f64) -> Result<ImageF32, ImageOpsError> {
        if !(sigma.is_finite() && sigma >= 0.0) {
            return Err(ImageOpsError::InvalidParameter(format!(
                "blur sigma must be finite and non-negative, got {sigma}"
            )));
        }
        if sigma == 0.0 || self.is_empty() {
            return Ok(self.clone());
        }
        let kernel = gaussian_kernel(sigma);
        let r = (kernel.len() / 2) as isize;
        let (w, h) = (self.width, self.height);
        // Horizontal pass through a mirrored, padded row.
        let mut tmp = vec![0.0f32; w * h];
        let mut padded = vec![0.0f32; w + 2 * r as usize];
        for y in 0..h {
            let row = &self.data[y * w..(y + 1) * w];
            for (i, p) in padded.iter_mut().enumerate() {
                *p = row[reflect(i as isize - r, w)];
            }
            for x in 0..w {
                let window = &padded[x..x + kernel.len()];
                tmp[y * w + x] = window.iter().zip(&kernel).map(|(a, k)| a * k).sum();
            }
        }
        // Vertical pass, row by row.
        let mut out = ImageF32::new(w, h);
        for y in 0..h {
            let dst = &mut out.data[y * w..(y + 1) * w];
            for (k, &wk) in kernel.iter().enumerate() {
                let sy = reflect(y as isize + k as isize - r, h);
                let src = &tmp[sy * w..(sy + 1) * w];
                for (d, s) in dst.iter_mut().zip(src) {
                    *d += wk * s;
                }
            }
        }
        Ok(out)
    }

    /// [`ImageF32::gaussian_blur`] followed by [`ImageF32::downsample2`], in one pass
    /// and about three times faster: the separable kernel `g ⊛ [½ ½]` (the Gaussian
    /// convolved with the 2-pixel average) evaluated at every other pixel, with the
    /// same mirrored borders, so the result equals the two steps up to rounding.
    pub fn blur_downsample2(&self, sigma: f64) -> Result<ImageF32, ImageOpsError> {
        crate::cpu::fast(
            #[inline(always)]
            || self.blur_downsample2_impl(sigma),
        )
    }

    #[inline(always)]
    fn blur_downsample2_impl(&self, sigma: f64) -> Result<ImageF32, ImageOpsError> {
        if !(sigma.is_finite() && sigma >= 0.0) {
            return Err(ImageOpsError::InvalidParameter(format!(
                "blur sigma must be finite and non-negative, got {sigma}"
            )));
        }
        let (w, h) = (self.width, self.height);
        halvable(w, h)?;
        let (c, r) = halving_kernel(sigma);
        let data = blur_halve(&self.data, w, h, 1, &c, r);
        ImageF32::from_vec(w / 2, h / 2, data)
    }

    /// The rectangle `[x, y, w, h]` (pixels; beyond the image its edge repeats) scaled by `factor`:
    /// an output pixel `(i, j)` shows the image around `(x + (i + ½) / factor - ½,
    /// y + (j + ½) / factor - ½)`, so a position `p` of the image is
    /// `factor (p - (x, y)) + ½ (factor - 1)` in the result ([`scale_point`]). Shrinking
    /// averages the image
    /// over each output pixel's footprint (a box filter: no aliasing); enlarging
    /// interpolates bilinearly. `None` for a non-positive or non-finite factor or an
    /// empty result.
    pub fn scaled_region(&self, rect: [f64; 4], factor: f64) -> Option<ImageF32> {
        let [x, y, w, h] = rect;
        if !(factor.is_finite() && factor > 0.0 && [x, y, w, h].iter().all(|v| v.is_finite())) {
            return None;
        }
        let ow = (w * factor).round();
        let oh = (h * factor).round();
        if !(ow >= 1.0 && oh >= 1.0 && ow * oh <= 1e8) {
            return None;
        }
        let (ow, oh) = (ow as usize, oh as usize);
        let inv = 1.0 / factor;
        let mut out = ImageF32::new(ow, oh);
        if factor >= 1.0 {
            for j in 0..oh {
                let sy = y + (j as f64 + 0.5) * inv - 0.5;
                for i in 0..ow {
                    let sx = x + (i as f64 + 0.5) * inv - 0.5;
                    out.data[j * ow + i] = self.sample(sx, sy);
                }
            }
        } else if !self.is_empty() {
            // Box filter: the mean of the bilinear image over a grid of n × n points
            // covering the footprint (at most 1 input pixel apart). Bilinear sampling on
            // a grid is a product of two linear interpolations, so the mean is taken in
            // two passes: along each needed row at the output columns' points, then down
            // those row means at the output rows' points (the same sum, in 2n instead of
            // 4n² reads per output pixel).
            let n = inv.ceil() as usize;
            let step = inv / n as f64;
            let norm = 1.0 / n as f32;
            let (w, h) = (self.width, self.height);
            // One linear-interpolation tap: the two indices and the weight of the second,
            // the coordinate clamped to the image as `sample` does.
            let tap = |c: f64, len: usize| -> (usize, usize, f32) {
                let c = c.clamp(0.0, (len - 1) as f64);
                let c0 = c as usize;
                (c0, (c0 + 1).min(len - 1), (c - c0 as f64) as f32)
            };
            let xs: Vec<(usize, usize, f32)> = (0..ow)
                .flat_map(|i| {
                    let x0 = x + i as f64 * inv + 0.5 * step - 0.5;
                    (0..n).map(move |a| x0 + a as f64 * step)
                })
                .map(|c| tap(c, w))
                .collect();
            let ys: Vec<(usize, usize, f32)> = (0..oh)
                .flat_map(|j| {
                    let y0 = y + j as f64 * inv + 0.5 * step - 0.5;
                    (0..n).map(move |b| y0 + b as f64 * step)
                })
                .map(|c| tap(c, h))
                .collect();
            let lo = ys.iter().map(|t| t.0).min().unwrap_or(0);
            let hi = ys.iter().map(|t| t.1).max().unwrap_or(0);
            // Row means at the output columns, for the rows lo..=hi.
            let mut rows = vec![0.0f32; (hi - lo + 1) * ow];
            for r in lo..=hi {
                let src = &self.data[r * w..(r + 1) * w];
                let dst = &mut rows[(r - lo) * ow..(r - lo + 1) * ow];
                for (i, d) in dst.iter_mut().enumerate() {
                    let mut acc = 0.0f32;
                    for &(x0, x1, fx) in &xs[i * n..(i + 1) * n] {
                        acc += src[x0] + fx * (src[x1] - src[x0]);
                    }
                    *d = acc * norm;
                }
            }
            for j in 0..oh {
                let dst = &mut out.data[j * ow..(j + 1) * ow];
                for &(y0, y1, fy) in &ys[j * n..(j + 1) * n] {
                    let top = &rows[(y0 - lo) * ow..(y0 - lo + 1) * ow];
                    let bottom = &rows[(y1 - lo) * ow..(y1 - lo + 1) * ow];
                    for ((d, t), b) in dst.iter_mut().zip(top).zip(bottom) {
                        *d += t + fy * (b - t);
                    }
                }
                for d in dst.iter_mut() {
                    *d *= norm;
                }
            }
        }
        Some(out)
    }

    /// Halves the image by averaging 2×2 blocks (see the module documentation for the
    /// coordinate mapping). Needs at least 2×2 pixels.
    pub fn downsample2(&self) -> Result<ImageF32, ImageOpsError> {
        let (w, h) = (self.width, self.height);
        halvable(w, h)?;
        let (ow, oh) = (w / 2, h / 2);
        let out = ImageF32::from_fn(ow, oh, |x, y| {
            let i = 2 * y * w + 2 * x;
            0.25 * (self.data[i] + self.data[i + 1] + self.data[i + w] + self.data[i + w + 1])
        });
        Ok(out)
    }
}

/// Rounds and clamps to 0..=255 (NaN to 0).
fn to_u8(v: f32) -> u8 {
    if v.is_nan() {
        0
    } else {
        v.round().clamp(0.0, 255.0) as u8
    }
}

/// A sampled Gaussian of radius `ceil(3 sigma)`, normalised to sum 1.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let r = (3.0 * sigma).ceil().max(1.0) as isize;
    let w: Vec<f64> = (-r..=r)
        .map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = w.iter().sum();
    w.iter().map(|v| (v / sum) as f32).collect()
}

/// The 3-tap smoothing weights of a gradient kernel (perpendicular to the derivative).
fn smoothing(kernel: GradientKernel) -> Option<[f32; 3]> {
    match kernel {
        GradientKernel::Central => None,
        GradientKernel::Sobel => Some([0.25, 0.5, 0.25]),
        GradientKernel::Scharr => Some([3.0 / 16.0, 10.0 / 16.0, 3.0 / 16.0]),
    }
}

/// Smooths `src` along y with the kernel's smoothing weights (edge repeated).
fn smooth_y(src: &[f32], w: usize, h: usize, kernel: GradientKernel, dst: &mut [f32]) {
    let Some(k) = smoothing(kernel) else {
        dst.copy_from_slice(src);
        return;
    };
    for y in 0..h {
        let up = clamp_index(y as isize - 1, h);
        let down = clamp_index(y as isize + 1, h);
        for x in 0..w {
            dst[y * w + x] =
                k[0] * src[up * w + x] + k[1] * src[y * w + x] + k[2] * src[down * w + x];
        }
    }
}

/// Smooths `src` along x with the kernel's smoothing weights (edge repeated).
fn smooth_x(src: &[f32], w: usize, h: usize, kernel: GradientKernel, dst: &mut [f32]) {
    let Some(k) = smoothing(kernel) else {
        dst.copy_from_slice(src);
        return;
    };
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        for x in 0..w {
            let l = row[clamp_index(x as isize - 1, w)];
            let r = row[clamp_index(x as isize + 1, w)];
            dst[y * w + x] = k[0] * l + k[1] * row[x] + k[2] * r;
        }
    }
}

/// A Gaussian image pyramid: level 0 is the image itself, each further level is the one
/// before blurred and halved (see the module documentation for the coordinate mapping).
#[derive(Debug, Clone, PartialEq)]
pub struct Pyramid {
    levels: Vec<ImageF32>,
}

impl Pyramid {
    /// The blur applied before each halving, in pixels of the finer level.
    pub const DEFAULT_SIGMA: f64 = 1.0;

    /// A pyramid of `levels` levels (at least 1) with the default blur.
    ///
    /// Fails if a level would be smaller than 1×1 pixel.
    pub fn new(image: ImageF32, levels: usize) -> Result<Self, ImageOpsError> {
        Self::with_sigma(image, levels, Self::DEFAULT_SIGMA)
    }

    /// A pyramid with blur `sigma` (pixels of the finer level) before each halving.
    pub fn with_sigma(image: ImageF32, levels: usize, sigma: f64) -> Result<Self, ImageOpsError> {
        if levels == 0 {
            return Err(ImageOpsError::InvalidParameter(
                "a pyramid needs at least one level".into(),
            ));
        }
        if image.is_empty() {
            return Err(ImageOpsError::TooSmall {
                width: image.width,
                height: image.height,
                what: "a pyramid needs a non-empty image".into(),
            });
        }
        let mut out = Vec::with_capacity(levels);
        out.push(image);
        while out.len() < levels {
            let prev = &out[out.len() - 1];
            if prev.width < 2 || prev.height < 2 {
                return Err(ImageOpsError::TooSmall {
                    width: out[0].width,
                    height: out[0].height,
                    what: format!("cannot build {levels} pyramid levels"),
                });
            }
            let next = prev.blur_downsample2(sigma)?;
            out.push(next);
        }
        Ok(Pyramid { levels: out })
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// Always false: a pyramid has at least one level.
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }

    /// Level `l` (0 is the full-resolution image).
    pub fn level(&self, l: usize) -> Option<&ImageF32> {
        self.levels.get(l)
    }

    /// All levels, finest first.
    pub fn levels(&self) -> &[ImageF32] {
        &self.levels
    }

    /// Maps a pixel position from level `from` to level `to`:
    /// `p_to + 0.5 = (p_from + 0.5) · 2^(from - to)`.
    pub fn map_point(p: Vector2<f64>, from: usize, to: usize) -> Vector2<f64> {
        let s = 2f64.powi(from as i32 - to as i32);
        p.map(|v| (v + 0.5) * s - 0.5)
    }
}

/// Where image position `p` lands in [`ImageF32::scaled_region`]'s result for a region
/// starting at `origin` and `factor`.
pub fn scale_point(p: Vector2<f64>, origin: Vector2<f64>, factor: f64) -> Vector2<f64> {
    (p - origin) * factor + Vector2::repeat(0.5 * (factor - 1.0))
}

/// The environment variable that sets the decoding limit in megapixels.
pub const MAX_MEGAPIXELS_ENV: &str = "FACECAP_MAX_IMAGE_MEGAPIXELS";
/// The default decoding limit: 64 megapixels (an 8000x8000 picture; a 389 KB PNG can
/// claim 20000x20000 and would take gigabytes as floats).
pub const DEFAULT_MAX_MEGAPIXELS: f64 = 64.0;

/// The decoding limit in megapixels: `$FACECAP_MAX_IMAGE_MEGAPIXELS` if it is a positive
/// number, else [`DEFAULT_MAX_MEGAPIXELS`]. The decoder may also allocate at most 16
/// bytes a pixel of it (1 GiB at the default).
pub fn max_megapixels() -> f64 {
    std::env::var(MAX_MEGAPIXELS_ENV)
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(DEFAULT_MAX_MEGAPIXELS)
}

/// Reads an image file's bytes and checks them before decoding: its size against the
/// decoding limit ([`max_megapixels`]) from the header alone, and that a JPEG is whole.
fn read_checked(path: &Path) -> Result<(Vec<u8>, image::ImageFormat), ImageOpsError> {
    let load = |source| ImageOpsError::Load {
        path: path.to_path_buf(),
        source,
    };
    let bytes = std::fs::read(path).map_err(|e| load(image::ImageError::IoError(e)))?;
    let format = image::guess_format(&bytes)
        .or_else(|e| image::ImageFormat::from_path(path).map_err(|_| e))
        .map_err(load)?;
    let (width, height) = image::ImageReader::with_format(std::io::Cursor::new(&bytes), format)
        .into_dimensions()
        .map_err(load)?;
    let limit = max_megapixels();
    if width as f64 * height as f64 > limit * 1e6 {
        return Err(ImageOpsError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
            limit,
        });
    }
    if format == image::ImageFormat::Jpeg
        && let Some(what) = jpeg_damage(&bytes)
    {
        return Err(ImageOpsError::Damaged {
            path: path.to_path_buf(),
            what,
        });
    }
    Ok((bytes, format))
}

/// Why a JPEG is not whole, if it is not: its last scan must be followed by the
/// end-of-image marker (`FF D9`). Inside a scan's coded data every `FF` byte is followed
/// by `00` or a restart marker, so neither marker can occur there by chance; a file cut
/// short (the decoders fill the missing part with grey without a word) has no end marker
/// after its last scan.
pub fn jpeg_damage(bytes: &[u8]) -> Option<String> {
    let last = |m: u8| bytes.windows(2).rposition(|w| w == [0xFF, m]);
    let Some(sos) = last(0xDA) else {
        return Some("no image data (no start-of-scan marker)".into());
    };
    match last(0xD9) {
        Some(eoi) if eoi > sos => None,
        _ => Some(format!(
            "the file ends inside its image data ({} bytes; a JPEG cut short)",
            bytes.len()
        )),
    }
}

/// Loads and decodes an image file, within the decoding limit ([`max_megapixels`]); a
/// JPEG cut short is an error ([`ImageOpsError::Damaged`]).
pub fn load_dynamic(path: &Path) -> Result<DynamicImage, ImageOpsError> {
    let (bytes, format) = read_checked(path)?;
    decode(path, &bytes, format)
}

fn decode(
    path: &Path,
    bytes: &[u8],
    format: image::ImageFormat,
) -> Result<DynamicImage, ImageOpsError> {
    let mut reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
    let mut limits = image::Limits::default();
    limits.max_alloc = Some((16.0 * max_megapixels() * 1e6) as u64);
    reader.limits(limits);
    reader.decode().map_err(|source| ImageOpsError::Load {
        path: path.to_path_buf(),
        source,
    })
}

/// Loads an image file as grey floats (Rec. 601 luma, 8-bit scale). A JPEG file is
/// decoded straight to its luma channel (the Y of its YCbCr, which the format defines as
/// the Rec. 601 luma of the colours), skipping the colour conversion: about twice as
/// fast, and within rounding of the luma of the decoded colours. Other files, and JPEGs
/// that are not YCbCr or grey, go through the colour image.
pub fn load_gray(path: &Path) -> Result<ImageF32, ImageOpsError> {
    let (bytes, format) = read_checked(path)?;
    if format == image::ImageFormat::Jpeg
        && let Some(img) = jpeg_luma(&bytes)
    {
        return Ok(img);
    }
    Ok(ImageF32::from_dynamic(&decode(path, &bytes, format)?))
}

/// The luma of a YCbCr or grey JPEG, `None` for anything else (or a broken file: the
/// colour path then reports the error).
fn jpeg_luma(bytes: &[u8]) -> Option<ImageF32> {
    use zune_jpeg::zune_core::bytestream::ZCursor;
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let options = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::Luma);
    let mut d = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    d.decode_headers().ok()?;
    if !matches!(d.input_colorspace()?, ColorSpace::YCbCr | ColorSpace::Luma) {
        return None;
    }
    let pixels = d.decode().ok()?;
    let info = d.info()?;
    let (w, h) = (usize::from(info.width), usize::from(info.height));
    if pixels.len() != w * h {
        return None;
    }
    ImageF32::from_vec(w, h, pixels.iter().map(|&v| f32::from(v)).collect()).ok()
}

/// Loads an image file as 8-bit grey (Rec. 601 luma, rounded).
pub fn load_gray8(path: &Path) -> Result<GrayImage, ImageOpsError> {
    let img = load_dynamic(path)?;
    match img {
        DynamicImage::ImageLuma8(g) => Ok(g),
        other => Ok(ImageF32::from_dynamic(&other).to_gray()),
    }
}

/// Loads an image file as 8-bit RGB (alpha dropped).
pub fn load_rgb(path: &Path) -> Result<RgbImage, ImageOpsError> {
    Ok(load_dynamic(path)?.into_rgb8())
}

/// Saves an image atomically; the format follows the file extension.
pub fn save_dynamic(img: &DynamicImage, path: &Path) -> Result<(), ImageOpsError> {
    let err = |message: String| ImageOpsError::Save {
        path: path.to_path_buf(),
        message,
    };
    let format = image::ImageFormat::from_path(path).map_err(|e| err(e.to_string()))?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, format)
        .map_err(|e| err(e.to_string()))?;
    crate::fsutil::write_atomic(path, bytes.get_ref()).map_err(|e| err(e.to_string()))
}

/// Saves a float grey image as 8 bits (rounded and clamped, see [`ImageF32::to_gray`]).
pub fn save_gray(img: &ImageF32, path: &Path) -> Result<(), ImageOpsError> {
    save_dynamic(&DynamicImage::ImageLuma8(img.to_gray()), path)
}

/// Whether an image of `w × h` pixels can be halved (at least 2×2).
fn halvable(w: usize, h: usize) -> Result<(), ImageOpsError> {
    if w < 2 || h < 2 {
        return Err(ImageOpsError::TooSmall {
            width: w,
            height: h,
            what: "downsampling by 2 needs at least 2x2 pixels".into(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize, a: f32, b: f32, c: f32) -> ImageF32 {
        ImageF32::from_fn(w, h, |x, y| a * x as f32 + b * y as f32 + c)
    }

    #[test]
    fn buffer_size_checked() {
        assert!(ImageF32::from_vec(3, 2, vec![0.0; 6]).is_ok());
        assert!(matches!(
            ImageF32::from_vec(3, 2, vec![0.0; 5]),
            Err(ImageOpsError::BufferSize { expected: 6, .. })
        ));
    }

    #[test]
    fn get_and_sample() {
        let img = ramp(4, 3, 2.0, 10.0, 1.0);
        assert_eq!(img.get(3, 2), Some(27.0));
        assert_eq!(img.get(4, 0), None);
        assert_eq!(img.get_clamped(-5, 7), img.get(0, 2).unwrap());
        // Bilinear is exact on a linear ramp inside the pixel-centre rectangle.
        assert!((img.sample(1.25, 0.5) - (2.0 * 1.25 + 5.0 + 1.0)).abs() < 1e-5);
        assert_eq!(img.sample(2.0, 1.0), img.get(2, 1).unwrap());
        // Clamped outside.
        assert_eq!(img.sample(-3.0, -1.0), img.get(0, 0).unwrap());
        assert_eq!(img.sample(100.0, 1.0), img.get(3, 1).unwrap());
        assert!((img.sample(1.5, 9.0) - (2.0 * 1.5 + 20.0 + 1.0)).abs() < 1e-5);
        assert_eq!(ImageF32::new(0, 0).sample(1.0, 1.0), 0.0);
        assert!(img.sample(f64::NAN, 0.0).is_nan());
        let one = ImageF32::filled(1, 1, 7.0);
        assert_eq!(one.sample(0.3, -2.0), 7.0);
    }

    #[test]
    fn the_border_is_a_parameter_of_one_sampler() {
        let img = ramp(4, 3, 2.0, 10.0, 1.0);
        // Inside (corners included) both borders give the clamped sampler's value.
        for (x, y) in [(0.0, 0.0), (3.0, 2.0), (1.25, 0.5), (2.999, 1.001)] {
            let v = img.sample(x, y);
            assert_eq!(img.sample_inside(x, y), Some(v));
            assert_eq!(img.sample_with(x, y, Border::Nothing), Some(v));
            assert_eq!(img.sample_with(x, y, Border::Clamp), Some(v));
        }
        // Outside: nothing, or the nearest edge value.
        for (x, y) in [
            (-0.01, 1.0),
            (3.01, 1.0),
            (1.0, -0.5),
            (1.0, 2.5),
            (f64::NAN, 1.0),
        ] {
            assert_eq!(img.sample_inside(x, y), None, "({x}, {y})");
        }
        assert_eq!(img.sample_with(-1.0, 1.0, Border::Clamp), img.get(0, 1));
        assert_eq!(ImageF32::new(0, 0).sample_inside(0.0, 0.0), None);
        assert_eq!(img.at(3, 2), 27.0);
        assert_eq!(fast_floor(-2.5), -3.0);
        assert_eq!(fast_floor(2.0), 2.0);
        assert_eq!(fast_floor(-0.0), 0.0);
    }

    #[test]
    fn remap_samples_through_the_map_and_fills_outside() {
        let img = ramp(6, 5, 2.0, 10.0, 1.0);
        // Shift by (+0.5, +1): the ramp's value at the mapped point, exactly where the
        // map stays inside; the fill value where it leaves.
        let out = img.remap(6, 5, -1.0, |u, v| Vector2::new(u + 0.5, v + 1.0));
        for v in 0..5 {
            for u in 0..6 {
                let want = if u < 5 && v < 4 {
                    2.0 * (u as f32 + 0.5) + 10.0 * (v as f32 + 1.0) + 1.0
                } else {
                    -1.0
                };
                assert!((out.at(u, v) - want).abs() < 1e-4, "({u}, {v})");
            }
        }
        // Rows 2..4 only: the same values as the whole remap's rows 2 and 3.
        let rows = img.remap_rows(6, 2..4, -1.0, |u, v| Vector2::new(u + 0.5, v + 1.0));
        assert_eq!((rows.width(), rows.height()), (6, 2));
        assert_eq!(rows.data(), &out.data()[12..24]);
    }

    #[test]
    fn gradient_of_ramp_is_slope() {
        let img = ramp(7, 5, 1.5, -2.25, 40.0);
        for k in [
            GradientKernel::Central,
            GradientKernel::Sobel,
            GradientKernel::Scharr,
        ] {
            let (gx, gy) = img.gradients(k);
            for v in gx.data() {
                assert!((v - 1.5).abs() < 1e-4, "{k:?} gx {v}");
            }
            for v in gy.data() {
                assert!((v + 2.25).abs() < 1e-4, "{k:?} gy {v}");
            }
        }
    }

    #[test]
    fn gradient_of_quadratic_centre() {
        // Central difference is exact for a quadratic at interior pixels: d/dx x^2 = 2x.
        let img = ImageF32::from_fn(6, 3, |x, _| (x * x) as f32);
        let gx = img.gradient_x(GradientKernel::Central);
        assert_eq!(gx.get(3, 1), Some(6.0));
        assert_eq!(gx.get(0, 1), Some(1.0)); // one-sided at the border
    }

    #[test]
    fn blur_preserves_mean_and_constants() {
        let img = ImageF32::from_fn(23, 17, |x, y| ((x * 7 + y * 13) % 11) as f32 * 20.0);
        for sigma in [0.5, 1.0, 2.5, 9.0] {
            let b = img.gaussian_blur(sigma).unwrap();
            assert!(
                (b.mean() - img.mean()).abs() < 1e-3 * img.mean(),
                "sigma {sigma}: {} vs {}",
                b.mean(),
                img.mean()
            );
        }
        let c = ImageF32::filled(5, 4, 3.0).gaussian_blur(2.0).unwrap();
        assert!(c.data().iter().all(|v| (v - 3.0).abs() < 1e-5));
        // Blur reduces variance of noise-like content.
        let b = img.gaussian_blur(1.0).unwrap();
        let var = |i: &ImageF32| {
            let m = i.mean();
            i.data()
                .iter()
                .map(|&v| (v as f64 - m).powi(2))
                .sum::<f64>()
        };
        assert!(var(&b) < 0.5 * var(&img));
        assert!(img.gaussian_blur(-1.0).is_err());
        assert!(img.gaussian_blur(f64::NAN).is_err());
        assert_eq!(img.gaussian_blur(0.0).unwrap(), img);
    }

    #[test]
    fn scaled_regions_keep_positions_and_means() {
        // A linear ramp scaled by any factor is the same ramp at the mapped positions.
        let img = ImageF32::from_fn(40, 30, |x, y| 2.0 * x as f32 + 3.0 * y as f32);
        for factor in [0.25, 0.5, 0.8, 1.0, 1.5, 3.0] {
            let origin = Vector2::new(5.0, 4.0);
            let s = img.scaled_region([5.0, 4.0, 20.0, 16.0], factor).unwrap();
            assert_eq!(s.width(), (20.0 * factor).round() as usize);
            for (j, i) in [(0usize, 0usize), (s.height() / 2, s.width() / 2)] {
                // The output pixel's centre, back in the image.
                let p = Vector2::new(
                    origin.x + (i as f64 + 0.5) / factor - 0.5,
                    origin.y + (j as f64 + 0.5) / factor - 0.5,
                );
                let q = scale_point(p, origin, factor);
                assert!((q.x - i as f64).abs() < 1e-9 && (q.y - j as f64).abs() < 1e-9);
                let want = 2.0 * p.x.clamp(0.0, 39.0) + 3.0 * p.y.clamp(0.0, 29.0);
                let got = s.get(i, j).unwrap() as f64;
                assert!(
                    (got - want).abs() < 1e-3,
                    "factor {factor} ({i}, {j}): {got} vs {want}"
                );
            }
        }
        // Shrinking is the mean of the bilinear image over each footprint's n × n grid,
        // as sampled point by point (within float rounding), at the edges too.
        let noise = ImageF32::from_fn(53, 41, |x, y| ((x * 7919 + y * 104729) % 251) as f32);
        for (rect, factor) in [
            ([3.0, 2.0, 40.0, 30.0], 0.42),
            ([-6.5, -4.0, 70.0, 50.0], 0.3),
            ([10.0, 7.0, 30.0, 20.0], 0.77),
            ([0.0, 0.0, 53.0, 41.0], 0.5),
        ] {
            let s = noise.scaled_region(rect, factor).unwrap();
            let inv = 1.0 / factor;
            let n = inv.ceil() as usize;
            let step = inv / n as f64;
            for j in 0..s.height() {
                for i in 0..s.width() {
                    let x0 = rect[0] + i as f64 * inv + 0.5 * step - 0.5;
                    let y0 = rect[1] + j as f64 * inv + 0.5 * step - 0.5;
                    let mut acc = 0.0f64;
                    for b in 0..n {
                        for a in 0..n {
                            acc += noise.sample(x0 + a as f64 * step, y0 + b as f64 * step) as f64;
                        }
                    }
                    let want = acc / (n * n) as f64;
                    let got = s.get(i, j).unwrap() as f64;
                    assert!(
                        (got - want).abs() < 1e-3,
                        "factor {factor} ({i}, {j}): {got} vs {want}"
                    );
                }
            }
        }
        // Shrinking a stripe pattern averages it (no aliasing).
        let stripes = ImageF32::from_fn(64, 8, |x, _| if x % 2 == 0 { 0.0 } else { 200.0 });
        let s = stripes.scaled_region([0.0, 0.0, 64.0, 8.0], 0.25).unwrap();
        assert!(
            s.data().iter().all(|&v| (v - 100.0).abs() < 1.0),
            "{:?}",
            s.data()
        );
        assert!(img.scaled_region([0.0, 0.0, 10.0, 10.0], 0.0).is_none());
        assert!(
            img.scaled_region([0.0, 0.0, 10.0, 10.0], f64::NAN)
                .is_none()
        );
    }

    #[test]
    fn fused_blur_downsample_equals_the_two_steps() {
        for (w, h) in [(37, 22), (2, 2), (8, 3), (64, 48)] {
            let img = ImageF32::from_fn(w, h, |x, y| ((x * 37 + y * y * 11) % 97) as f32 * 2.5);
            for sigma in [0.0, 0.6, 1.0, 2.0] {
                let a = img.gaussian_blur(sigma).unwrap().downsample2().unwrap();
                let b = img.blur_downsample2(sigma).unwrap();
                assert_eq!((a.width(), a.height()), (b.width(), b.height()));
                for (p, q) in a.data().iter().zip(b.data()) {
                    assert!((p - q).abs() < 1e-3, "{w}x{h} sigma {sigma}: {p} {q}");
                }
            }
        }
        assert!(ImageF32::new(1, 5).blur_downsample2(1.0).is_err());
        assert!(ImageF32::new(4, 4).blur_downsample2(f64::NAN).is_err());
        // Interleaved channels: each channel exactly as its own grey image.
        for (w, h) in [(37, 22), (2, 2), (9, 5)] {
            let planes: Vec<ImageF32> = (0..3)
                .map(|k| ImageF32::from_fn(w, h, |x, y| ((x * 13 + y * 7 + k * 29) % 89) as f32))
                .collect();
            let raw: Vec<f32> = (0..w * h)
                .flat_map(|i| planes.iter().map(move |p| p.data()[i]))
                .collect();
            let out = blur_downsample2_interleaved(&raw, w, h, 3, 1.0).unwrap();
            for (k, p) in planes.iter().enumerate() {
                let grey = p.blur_downsample2(1.0).unwrap();
                let mine: Vec<f32> = out.iter().skip(k).step_by(3).copied().collect();
                assert_eq!(mine, grey.data(), "{w}x{h} channel {k}");
            }
        }
        assert!(blur_downsample2_interleaved(&[0.0; 11], 2, 2, 3, 1.0).is_err());
        assert!(blur_downsample2_interleaved(&[], 2, 2, 0, 1.0).is_err());
        assert!(blur_downsample2_interleaved(&[0.0; 3], 1, 1, 3, 1.0).is_err());
    }

    #[test]
    fn downsample_and_pyramid_sizes() {
        let img = ramp(9, 6, 1.0, 0.0, 0.0);
        let d = img.downsample2().unwrap();
        assert_eq!((d.width(), d.height()), (4, 3));
        // A ramp in x: output x holds the mean of input 2x and 2x+1 = 2x + 0.5.
        assert_eq!(d.get(1, 0), Some(2.5));
        let p = Pyramid::new(ImageF32::new(64, 48), 4).unwrap();
        let sizes: Vec<_> = p.levels().iter().map(|l| (l.width(), l.height())).collect();
        assert_eq!(sizes, vec![(64, 48), (32, 24), (16, 12), (8, 6)]);
        assert!(Pyramid::new(ImageF32::new(4, 4), 4).is_err());
        assert!(Pyramid::new(ImageF32::new(4, 4), 0).is_err());
        assert!(ImageF32::new(1, 5).downsample2().is_err());
    }

    #[test]
    fn pyramid_coordinate_mapping() {
        // A Gaussian blob at a known sub-pixel position in level 0 ...
        let (cx, cy) = (27.3, 19.8);
        let img = ImageF32::from_fn(64, 48, |x, y| {
            let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
            (200.0 * (-d2 / (2.0 * 3.0f64.powi(2))).exp()) as f32
        });
        let p = Pyramid::new(img, 3).unwrap();
        for l in 1..3 {
            let lev = p.level(l).unwrap();
            let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
            for y in 0..lev.height() {
                for x in 0..lev.width() {
                    let v = lev.get(x, y).unwrap() as f64;
                    sx += v * x as f64;
                    sy += v * y as f64;
                    sw += v;
                }
            }
            let found = Vector2::new(sx / sw, sy / sw);
            // ... appears where x_{l} + 0.5 = (x_0 + 0.5) / 2^l predicts.
            let predicted = Pyramid::map_point(Vector2::new(cx, cy), 0, l);
            assert!(
                (found - predicted).norm() < 0.02,
                "level {l}: found {found:?}, predicted {predicted:?}"
            );
            let back = Pyramid::map_point(predicted, l, 0);
            assert!((back - Vector2::new(cx, cy)).norm() < 1e-12);
        }
        let one = Pyramid::map_point(Vector2::new(10.0, 4.0), 0, 1);
        assert_eq!(one, Vector2::new(4.75, 1.75));
    }

    #[test]
    fn conversions() {
        let rgb = RgbImage::from_fn(3, 2, |x, y| {
            image::Rgb([(x * 100) as u8, (y * 200) as u8, 50])
        });
        let g = ImageF32::from_rgb(&rgb);
        let expect = LUMA_R * 200.0 + LUMA_G * 200.0 + LUMA_B * 50.0;
        assert!((g.get(2, 1).unwrap() - expect).abs() < 1e-4);
        let dynamic = DynamicImage::ImageRgb8(rgb.clone());
        assert_eq!(ImageF32::from_dynamic(&dynamic), g);
        let d16 = DynamicImage::ImageRgb8(rgb).to_rgba16();
        let g16 = ImageF32::from_dynamic(&DynamicImage::ImageRgba16(d16));
        for (a, b) in g16.data().iter().zip(g.data()) {
            assert!((a - b).abs() < 1e-3);
        }
        let gray = GrayImage::from_fn(4, 2, |x, y| image::Luma([(x + 10 * y) as u8]));
        let f = ImageF32::from_gray(&gray);
        assert_eq!(f.get(3, 1), Some(13.0));
        assert_eq!(f.to_gray(), gray);
        let odd = ImageF32::from_vec(2, 1, vec![-4.0, 300.0])
            .unwrap()
            .to_gray();
        assert_eq!(odd.as_raw(), &vec![0u8, 255]);
    }

    #[test]
    fn load_save_round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.png");
        let img = ImageF32::from_fn(5, 4, |x, y| (x * 40 + y) as f32);
        save_gray(&img, &path).unwrap();
        assert_eq!(load_gray(&path).unwrap(), img);
        assert_eq!(load_gray8(&path).unwrap(), img.to_gray());
        let rgb = load_rgb(&path).unwrap();
        assert_eq!(rgb.get_pixel(4, 3).0, [163, 163, 163]);
        let missing = dir.path().join("missing.png");
        let e = load_gray(&missing).unwrap_err();
        assert!(e.to_string().contains("missing.png"), "{e}");
        let e = save_gray(&img, &dir.path().join("x.unknownext")).unwrap_err();
        assert!(e.to_string().contains("x.unknownext"));
    }

    /// A PNG whose header says `width` x `height` (grey, 8 bits), with a token of data.
    fn png_claiming(width: u32, height: u32) -> Vec<u8> {
        fn crc32(bytes: &[u8]) -> u32 {
            let mut c = !0u32;
            for &b in bytes {
                c ^= b as u32;
                for _ in 0..8 {
                    c = if c & 1 != 0 {
                        0xEDB8_8320 ^ (c >> 1)
                    } else {
                        c >> 1
                    };
                }
            }
            !c
        }
        let chunk = |out: &mut Vec<u8>, kind: &[u8], data: &[u8]| {
            out.extend_from_slice(&(data.len() as u32).to_be_bytes());
            let body = [kind, data].concat();
            out.extend_from_slice(&body);
            out.extend_from_slice(&crc32(&body).to_be_bytes());
        };
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        let ihdr = [
            &width.to_be_bytes()[..],
            &height.to_be_bytes()[..],
            &[8, 0, 0, 0, 0],
        ]
        .concat();
        chunk(&mut png, b"IHDR", &ihdr);
        chunk(
            &mut png,
            b"IDAT",
            &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
        );
        chunk(&mut png, b"IEND", &[]);
        png
    }

    #[test]
    fn an_image_over_the_decoding_limit_is_refused_from_its_header() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bomb.png");
        std::fs::write(&p, png_claiming(20000, 20000)).unwrap();
        let t0 = std::time::Instant::now();
        for e in [
            load_gray(&p).unwrap_err(),
            load_dynamic(&p).unwrap_err(),
            load_rgb(&p).unwrap_err(),
        ] {
            assert!(matches!(e, ImageOpsError::TooLarge { .. }), "{e}");
            let m = e.to_string();
            assert!(
                m.contains("bomb.png")
                    && m.contains("20000x20000 (400.0 megapixels)")
                    && m.contains(MAX_MEGAPIXELS_ENV),
                "{m}"
            );
        }
        // Refused from the header, before any decoding (the real decode took over 30 s).
        assert!(t0.elapsed().as_secs_f64() < 5.0);
        // At the limit's edge: 8000x8000 is 64 megapixels, allowed (then the token data
        // fails to decode, a load error, not the limit).
        std::fs::write(&p, png_claiming(8000, 8000)).unwrap();
        let e = load_gray(&p).unwrap_err();
        assert!(matches!(e, ImageOpsError::Load { .. }), "{e}");
    }

    #[test]
    fn a_jpeg_cut_short_is_damaged_and_a_whole_one_loads() {
        let dir = tempfile::tempdir().unwrap();
        let img = image::RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([(x * 4) as u8, (y * 5) as u8, 90])
        });
        let mut bytes = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 90)
            .encode_image(&img)
            .unwrap();
        let whole = dir.path().join("whole.jpg");
        std::fs::write(&whole, &bytes).unwrap();
        assert_eq!(load_gray(&whole).unwrap().width(), 64);
        assert_eq!(load_rgb(&whole).unwrap().dimensions(), (64, 48));
        for keep in [0.3, 0.6, 0.9, 0.99] {
            let cut = dir.path().join(format!("cut{keep}.jpg"));
            std::fs::write(&cut, &bytes[..(bytes.len() as f64 * keep) as usize]).unwrap();
            for e in [load_gray(&cut).unwrap_err(), load_rgb(&cut).unwrap_err()] {
                // Cut inside its headers (this small file's first 30%), the decoder
                // refuses it itself; cut in its image data, the decoders would fill the
                // rest with grey: refused as damaged.
                if keep > 0.5 {
                    assert!(matches!(e, ImageOpsError::Damaged { .. }), "{keep}: {e}");
                    assert!(e.to_string().contains("cut short"), "{e}");
                }
            }
        }
        // Bytes after the end marker (some cameras pad their files) are no damage.
        let padded = dir.path().join("padded.jpg");
        std::fs::write(&padded, [&bytes[..], &[0u8; 100]].concat()).unwrap();
        assert!(load_gray(&padded).is_ok());
    }
}
