//! Images in the channels a texture model samples: grey, RGB or edge features, as
//! single images ([`FrameImage`]) and as Gaussian pyramids ([`ImagePyramid`]).
//!
//! Both keep the 8-bit intensity scale (0..=255). Grey is Rec. 601 luma
//! ([`facecap_core::imageops::ImageF32::from_dynamic`]). An RGB pyramid is built channel by
//! channel with the same blur and halving as the grey one
//! ([`facecap_core::imageops::Pyramid`]), so a level's pixel `(x, y)` maps to the same
//! level-0 position in both.
//!
//! A texture sampled from an RGB level holds the three channels interleaved per
//! reference-frame pixel (`r0 g0 b0 r1 g1 b1 …`); photometric normalisation
//! ([`crate::texture`]) treats the whole vector as one, as AAM-API does for colour
//! models, so the relative colour of skin, lips and eyes is kept.
//!
//! Edge features ([`TextureChannels::Edge`]) are not a colour space: frames stay grey,
//! and each level of an edge pyramid is [`edge_features`] of the same level of the grey
//! pyramid (the normalised gradient, `x y` interleaved per pixel), so the features of a
//! level see the blur of that level. They are the default for new models: on IMM and on
//! a real video of a person outside the training set they fit better than grey or RGB
//! textures (BENCHMARKS.md).

use std::sync::Arc;

use facecap_core::frame_image::Channels;
use facecap_core::frame_image::{FrameImage, RgbF32};
use facecap_core::imageops::{ImageF32, Pyramid};
use facecap_core::warp::{PiecewiseAffine, ReferenceFrame};
use image::{ImageBuffer, LumaA};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::error::{AamError, Result};

/// A two-channel float image: the normalised x and y gradient of a grey level
/// ([`edge_features`]).
pub type EdgeF32 = ImageBuffer<LumaA<f32>, Vec<f32>>;

/// Which channels a texture model samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TextureChannels {
    /// One grey (Rec. 601 luma) value per pixel.
    #[default]
    Grey,
    /// Red, green and blue per pixel.
    Rgb,
    /// Edge features: the grey image's gradient, normalised per pyramid level (two
    /// values per pixel, see [`edge_features`]).
    Edge,
}

impl TextureChannels {
    /// Values per pixel (1 or 3).
    pub fn count(self) -> usize {
        match self {
            TextureChannels::Grey => 1,
            TextureChannels::Rgb => 3,
            TextureChannels::Edge => 2,
        }
    }

    /// The channels frames are decoded into for this texture: grey for grey and edge
    /// textures, RGB for RGB ones.
    pub fn frame_channels(self) -> Channels {
        match self {
            TextureChannels::Grey | TextureChannels::Edge => Channels::Grey,
            TextureChannels::Rgb => Channels::Rgb,
        }
    }

    /// The name used in settings files and reports (`grey`, `rgb`).
    pub fn name(self) -> &'static str {
        match self {
            TextureChannels::Grey => "grey",
            TextureChannels::Rgb => "rgb",
            TextureChannels::Edge => "edge",
        }
    }
}

/// The pixels of one pyramid level.
#[derive(Debug, Clone, Copy)]
pub enum LevelPixels<'a> {
    /// Grey values.
    Grey(&'a ImageF32),
    /// RGB values.
    Rgb(&'a RgbF32),
    /// Edge features.
    Edge(&'a EdgeF32),
}

/// One pyramid level as a model samples it: its pixels, seen as they are or mirrored left
/// to right (the mirrored training copies of [`crate::settings::BuildSettings::mirror`]
/// share the pixels of their originals).
#[derive(Debug, Clone, Copy)]
pub struct LevelImage<'a> {
    pixels: LevelPixels<'a>,
    /// Seen mirrored: the view's `x` is the pixels' `axis - x`.
    axis: Option<f64>,
}

impl<'a> LevelImage<'a> {
    /// A level seen as it is.
    pub fn new(pixels: LevelPixels<'a>) -> Self {
        LevelImage { pixels, axis: None }
    }

    /// The pixels.
    pub fn pixels(&self) -> LevelPixels<'a> {
        self.pixels
    }

    /// The same level mirrored left to right: position `x` of the view is position
    /// `axis - x` of the pixels (for a whole image, `axis = width - 1`). Mirroring twice
    /// about the same axis gives the level back.
    pub fn mirrored(self, axis: f64) -> Self {
        LevelImage {
            axis: match self.axis {
                Some(a) if a == axis => None,
                _ => Some(axis),
            },
            ..self
        }
    }

    /// Whether the view is mirrored.
    pub fn is_mirrored(&self) -> bool {
        self.axis.is_some()
    }

    /// The channels held.
    pub fn channels(&self) -> TextureChannels {
        match self.pixels {
            LevelPixels::Grey(_) => TextureChannels::Grey,
            LevelPixels::Rgb(_) => TextureChannels::Rgb,
            LevelPixels::Edge(_) => TextureChannels::Edge,
        }
    }

    /// Width and height in pixels.
    pub fn size(&self) -> (usize, usize) {
        match self.pixels {
            LevelPixels::Grey(g) => (g.width(), g.height()),
            LevelPixels::Rgb(c) => (c.width() as usize, c.height() as usize),
            LevelPixels::Edge(c) => (c.width() as usize, c.height() as usize),
        }
    }

    /// Samples the texture of the reference frame warped onto `points` (positions in
    /// this view, one per frame point) with `warp` (reused, no allocation for an
    /// unmirrored view): `frame samples × channels` values into `out`. Returns the number
    /// of samples that fell outside the image.
    pub fn sample(
        &self,
        warp: &mut PiecewiseAffine,
        frame: &ReferenceFrame,
        points: &[Vector2<f64>],
        out: &mut [f32],
    ) -> Result<usize> {
        match self.axis {
            None => warp.set_target(frame, points)?,
            Some(a) => {
                let flipped: Vec<Vector2<f64>> =
                    points.iter().map(|p| Vector2::new(a - p.x, p.y)).collect();
                warp.set_target(frame, &flipped)?;
            }
        }
        let outside = match self.pixels {
            LevelPixels::Grey(g) => warp.sample(frame, g, out)?,
            LevelPixels::Rgb(c) => warp.sample(frame, c, out)?,
            LevelPixels::Edge(c) => warp.sample(frame, c, out)?,
        };
        // A mirrored gradient points the other way along x.
        if self.axis.is_some() && matches!(self.pixels, LevelPixels::Edge(_)) {
            for v in out.iter_mut().step_by(2) {
                *v = -*v;
            }
        }
        Ok(outside)
    }
}

/// A Gaussian image pyramid in the channels of a model. The levels are shared: a clone
/// is cheap.
#[derive(Debug, Clone, PartialEq)]
pub enum ImagePyramid {
    /// Grey levels.
    Grey(Arc<Pyramid>),
    /// RGB levels, finest first.
    Rgb(Arc<Vec<RgbF32>>),
    /// Edge features of each level of the grey pyramid, finest first.
    Edge(Arc<Vec<EdgeF32>>),
}

impl ImagePyramid {
    /// A pyramid of `levels` levels (at least 1) of an image in its own channels.
    pub fn new(image: FrameImage, levels: usize) -> Result<Self> {
        match image {
            FrameImage::Grey(g) => Ok(ImagePyramid::Grey(Arc::new(Pyramid::new(g, levels)?))),
            FrameImage::Rgb(c) => {
                let (w, h) = (c.width() as usize, c.height() as usize);
                if levels <= 1 {
                    if w == 0 || h == 0 {
                        return Err(AamError::Fit(
                            "an image pyramid needs a non-empty image".into(),
                        ));
                    }
                    return Ok(ImagePyramid::Rgb(Arc::new(vec![c])));
                }
                // Each level blurred and halved in its interleaved form, each channel as
                // a grey pyramid's level would be.
                let mut out: Vec<RgbF32> = Vec::with_capacity(levels);
                out.push(c);
                while out.len() < levels {
                    let prev = &out[out.len() - 1];
                    let (pw, ph) = (prev.width() as usize, prev.height() as usize);
                    if pw < 2 || ph < 2 {
                        return Err(AamError::Fit(format!(
                            "a {w}x{h} image is too small for {levels} pyramid levels"
                        )));
                    }
                    let raw = facecap_core::imageops::blur_downsample2_interleaved(
                        prev.as_raw(),
                        pw,
                        ph,
                        3,
                        Pyramid::DEFAULT_SIGMA,
                    )?;
                    let img = RgbF32::from_raw((pw / 2) as u32, (ph / 2) as u32, raw)
                        .ok_or_else(|| AamError::Fit("RGB pyramid: level size".into()))?;
                    out.push(img);
                }
                Ok(ImagePyramid::Rgb(Arc::new(out)))
            }
        }
    }

    /// A pyramid in `channels`: the image converted, and for edge features the
    /// features of each level of its grey pyramid.
    pub fn with_channels(
        image: &FrameImage,
        channels: TextureChannels,
        levels: usize,
    ) -> Result<Self> {
        match channels {
            TextureChannels::Edge => {
                let ImagePyramid::Grey(p) =
                    ImagePyramid::new(image.to_channels(Channels::Grey), levels)?
                else {
                    return Err(AamError::Fit("edge features need a grey pyramid".into()));
                };
                Ok(ImagePyramid::Edge(Arc::new(
                    p.levels().iter().map(edge_features).collect(),
                )))
            }
            c => ImagePyramid::new(image.to_channels(c.frame_channels()), levels),
        }
    }

    /// A grey pyramid.
    pub fn grey(image: ImageF32, levels: usize) -> Result<Self> {
        Self::new(FrameImage::Grey(image), levels)
    }

    /// The channels held.
    pub fn channels(&self) -> TextureChannels {
        match self {
            ImagePyramid::Grey(_) => TextureChannels::Grey,
            ImagePyramid::Rgb(_) => TextureChannels::Rgb,
            ImagePyramid::Edge(_) => TextureChannels::Edge,
        }
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        match self {
            ImagePyramid::Grey(p) => p.len(),
            ImagePyramid::Rgb(v) => v.len(),
            ImagePyramid::Edge(v) => v.len(),
        }
    }

    /// Always false: a pyramid has at least one level.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Level `l` (0 is the full-resolution image).
    pub fn level(&self, l: usize) -> Option<LevelImage<'_>> {
        let pixels = match self {
            ImagePyramid::Grey(p) => p.level(l).map(LevelPixels::Grey),
            ImagePyramid::Rgb(v) => v.get(l).map(LevelPixels::Rgb),
            ImagePyramid::Edge(v) => v.get(l).map(LevelPixels::Edge),
        };
        pixels.map(LevelImage::new)
    }

    /// Level `l` of the image mirrored left to right. Level positions follow level 0's
    /// mirror `x0' = w0 - 1 - x0` through [`facecap_core::imageops::Pyramid::map_point`]:
    /// `x_l' = w0 / 2^l - 1 - x_l`.
    pub fn mirrored_level(&self, l: usize) -> Option<LevelImage<'_>> {
        let w0 = self.size().0 as f64;
        let axis = w0 / (1u64 << l.min(62)) as f64 - 1.0;
        self.level(l).map(|v| v.mirrored(axis))
    }

    /// Width and height of level 0.
    pub fn size(&self) -> (usize, usize) {
        self.level(0).map_or((0, 0), |l| l.size())
    }
}

/// How soft the edge normalisation is: `k` in [`edge_features`]. Measured with the IMM
/// model on the franck video (mean distance to MediaPipe / eye-corner distance, 3 levels):
/// k = 1: 0.0403, 2: 0.0392, 4: 0.0384, 8: 0.0382; on IMM leave one person out (4
/// levels, perturbed starts) k = 1: 3.91 px, 2: 3.93 px mean. Larger `k` keeps more of
/// the gradient's magnitude and narrows the search's capture range (3 levels: 2.4%, 3.4%
/// and 4.6% failed fits for k = 1, 2, 4).
pub const EDGE_SOFTNESS: f32 = 2.0;

/// Edge features of a grey image, after Cootes and Taylor ("On representing edge
/// structure for model matching", CVPR 2001): the gradient `g` (central differences)
/// divided by `|g| + k m`, with `m` the mean gradient magnitude over the image and `k`
/// [`EDGE_SOFTNESS`]. Weak gradients stay nearly linear, strong ones saturate towards
/// unit length, and the result does not change with the image's contrast or brightness:
/// what the texture model learns is the shape of the edges (eyes, brows, lips, nostrils)
/// rather than skin tone and lighting, which is what lets a model generalise to people
/// it was not built from (Tzimiropoulos et al., "Generic active appearance models
/// revisited", ACCV 2012, make the same case for gradient orientations).
///
/// Two values per pixel, `(x, y)` interleaved.
pub fn edge_features(img: &ImageF32) -> EdgeF32 {
    facecap_core::cpu::fast(
        #[inline(always)]
        || edge_features_impl(img),
    )
}

#[inline(always)]
fn edge_features_impl(img: &ImageF32) -> EdgeF32 {
    let (w, h) = (img.width(), img.height());
    let d = img.data();
    // Central differences of row `y` (one-sided at the borders, as
    // `ImageF32::gradients(GradientKernel::Central)`) into `gx`, `gy`.
    #[inline(always)]
    fn row_of(d: &[f32], w: usize, h: usize, y: usize, gx: &mut [f32], gy: &mut [f32]) {
        let (up, down, sy) = match (y, h) {
            (_, 1) => (0, 0, 0.0),
            (0, _) => (0, 1, 1.0),
            (y, h) if y == h - 1 => (h - 2, h - 1, 1.0),
            (y, _) => (y - 1, y + 1, 0.5),
        };
        let row = &d[y * w..(y + 1) * w];
        let (ru, rd) = (&d[up * w..(up + 1) * w], &d[down * w..(down + 1) * w]);
        if w >= 2 {
            gx[0] = row[1] - row[0];
            gx[w - 1] = row[w - 1] - row[w - 2];
            for x in 1..w - 1 {
                gx[x] = 0.5 * (row[x + 1] - row[x - 1]);
            }
        } else {
            gx[0] = 0.0;
        }
        for x in 0..w {
            gy[x] = sy * (rd[x] - ru[x]);
        }
    }
    let gradient_row = |y: usize, gx: &mut [f32], gy: &mut [f32]| row_of(d, w, h, y, gx, gy);
    // Two passes over the image, each computing the gradient a row at a time (the rows
    // stay in the first-level cache; a 640x480 image's features do not): the mean
    // magnitude, then the normalised gradient. Every row loop is branch-free so that it
    // compiles to vector instructions.
    let (mut gx, mut gy, mut scale) = (vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]);
    // Pass 1: the mean magnitude.
    let mut sum = 0.0f64;
    for y in 0..h {
        gradient_row(y, &mut gx, &mut gy);
        // Eight partial sums, pixel x into sum x mod 8.
        let mut acc = [0.0f32; 8];
        let (cx, cy) = (gx.chunks_exact(8), gy.chunks_exact(8));
        let (rx, ry) = (cx.remainder(), cy.remainder());
        for (a, b) in cx.zip(cy) {
            for k in 0..8 {
                acc[k] += (a[k] * a[k] + b[k] * b[k]).sqrt();
            }
        }
        for (k, (a, b)) in rx.iter().zip(ry).enumerate() {
            acc[k] += (a * a + b * b).sqrt();
        }
        sum += acc.iter().map(|&v| f64::from(v)).sum::<f64>();
    }
    let mean = sum / (w * h).max(1) as f64;
    let soft = EDGE_SOFTNESS
        * if mean.is_finite() {
            (mean as f32).max(1e-3)
        } else {
            1e-3
        };
    // Pass 2: the normalised gradient, interleaved. A pixel whose magnitude is not
    // finite (NaN in the image, or overflow) gets no edge.
    let mut raw = vec![0.0f32; 2 * w * h];
    for y in 0..h {
        gradient_row(y, &mut gx, &mut gy);
        for ((k, a), b) in scale.iter_mut().zip(gx.iter_mut()).zip(gy.iter_mut()) {
            let m = (*a * *a + *b * *b).sqrt();
            // All bits where the magnitude is finite, none elsewhere (a mask, not a
            // branch or a conditional store, so the loop stays vectorised).
            let keep = 0u32.wrapping_sub(m.is_finite() as u32);
            *k = f32::from_bits((1.0 / (m + soft)).to_bits() & keep);
            *a = f32::from_bits(a.to_bits() & keep);
            *b = f32::from_bits(b.to_bits() & keep);
        }
        for (p, ((&a, &b), &k)) in raw[2 * y * w..2 * (y + 1) * w]
            .chunks_exact_mut(2)
            .zip(gx.iter().zip(&gy).zip(&scale))
        {
            p[0] = a * k;
            p[1] = b * k;
        }
    }
    EdgeF32::from_raw(w as u32, h as u32, raw).unwrap_or_else(|| EdgeF32::new(w as u32, h as u32))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_pyramid_levels_match_the_grey_pyramid_of_each_channel() {
        let (w, h) = (37u32, 22u32);
        let rgb = image::RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([
                (x * 7 % 256) as u8,
                (y * 11 % 256) as u8,
                ((x * y) % 256) as u8,
            ])
        });
        let dynamic = image::DynamicImage::ImageRgb8(rgb.clone());
        let p = ImagePyramid::new(FrameImage::from_dynamic(&dynamic, Channels::Rgb), 3).unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(p.channels(), TextureChannels::Rgb);
        for k in 0..3 {
            let plane = ImageF32::from_fn(w as usize, h as usize, |x, y| {
                rgb.get_pixel(x as u32, y as u32).0[k] as f32
            });
            let grey = Pyramid::new(plane, 3).unwrap();
            for l in 0..3 {
                let Some(LevelPixels::Rgb(c)) = p.level(l).map(|v| v.pixels()) else {
                    panic!("level {l} is not RGB")
                };
                let g = grey.level(l).unwrap();
                assert_eq!(
                    (c.width() as usize, c.height() as usize),
                    (g.width(), g.height())
                );
                // Exactly: the interleaved pass does each channel's arithmetic in the
                // grey pass's order.
                for (i, &v) in g.data().iter().enumerate() {
                    assert_eq!(c.as_raw()[3 * i + k], v, "level {l} channel {k} value {i}");
                }
            }
        }
        // Luma of the RGB frame equals the grey frame of the same file.
        let grey = FrameImage::from_dynamic(&dynamic, Channels::Grey);
        let from_rgb = FrameImage::from_dynamic(&dynamic, Channels::Rgb).to_grey();
        let FrameImage::Grey(g) = grey else { panic!() };
        for (a, b) in g.data().iter().zip(from_rgb.data()) {
            assert!((a - b).abs() < 1e-2, "{a} {b}");
        }
        // Round trip to 8 bits.
        let back = FrameImage::from_dynamic(&dynamic, Channels::Rgb).to_rgb8();
        assert_eq!(back, rgb);
    }

    #[test]
    fn edge_features_of_a_ramp_are_its_direction_and_ignore_contrast() {
        // I = 3x - 4y + 10: gradient (3, -4), |g| = 5 everywhere, mean 5, so the feature
        // is (3, -4) / (5 + k 5).
        let ramp = ImageF32::from_fn(9, 7, |x, y| 3.0 * x as f32 - 4.0 * y as f32 + 10.0);
        let e = edge_features(&ramp);
        let d = 5.0 * (1.0 + EDGE_SOFTNESS);
        for p in e.pixels() {
            assert!((p.0[0] - 3.0 / d).abs() < 1e-5 && (p.0[1] + 4.0 / d).abs() < 1e-5);
        }
        // Brighter and with more contrast: the same features.
        let img = ImageF32::from_fn(20, 16, |x, y| ((x * 7 + y * y * 3) % 23) as f32);
        let bright = ImageF32::from_fn(20, 16, |x, y| 2.5 * img.get(x, y).unwrap() + 40.0);
        let (a, b) = (edge_features(&img), edge_features(&bright));
        for (p, q) in a.as_raw().iter().zip(b.as_raw()) {
            assert!((p - q).abs() < 1e-5);
        }
        // A flat image has no edges (and no NaN).
        let flat = edge_features(&ImageF32::filled(5, 5, 77.0));
        assert!(flat.as_raw().iter().all(|&v| v == 0.0));
    }

    #[test]
    fn edge_features_use_the_central_gradient() {
        let img = ImageF32::from_fn(13, 9, |x, y| ((x * x * 3 + y * 7 + x * y) % 41) as f32);
        let (gx, gy) = img.gradients(facecap_core::imageops::GradientKernel::Central);
        let mean = gx
            .data()
            .iter()
            .zip(gy.data())
            .map(|(a, b)| f64::from((a * a + b * b).sqrt()))
            .sum::<f64>()
            / gx.data().len() as f64;
        let soft = EDGE_SOFTNESS * mean as f32;
        let e = edge_features(&img);
        for (i, p) in e.as_raw().chunks_exact(2).enumerate() {
            let (a, b) = (gx.data()[i], gy.data()[i]);
            let d = (a * a + b * b).sqrt() + soft;
            assert!(
                (p[0] - a / d).abs() < 1e-5 && (p[1] - b / d).abs() < 1e-5,
                "pixel {i}"
            );
        }
    }

    #[test]
    fn edge_pyramid_levels_are_the_features_of_the_grey_levels() {
        let img = ImageF32::from_fn(64, 48, |x, y| (x as f32 * 0.3).sin() * 40.0 + y as f32);
        let frame = FrameImage::Grey(img.clone());
        let p = ImagePyramid::with_channels(&frame, TextureChannels::Edge, 3).unwrap();
        assert_eq!(p.channels(), TextureChannels::Edge);
        let grey = Pyramid::new(img, 3).unwrap();
        for l in 0..3 {
            let Some(LevelPixels::Edge(e)) = p.level(l).map(|v| v.pixels()) else {
                panic!("level {l} is not edge features")
            };
            assert_eq!(e.as_raw(), edge_features(grey.level(l).unwrap()).as_raw());
        }
        // An RGB frame gives the features of its luma.
        let rgb = FrameImage::Grey(grey.level(0).unwrap().clone()).to_channels(Channels::Rgb);
        let q = ImagePyramid::with_channels(&rgb, TextureChannels::Edge, 1).unwrap();
        let (Some(LevelPixels::Edge(a)), Some(LevelPixels::Edge(b))) = (
            p.level(0).map(|v| v.pixels()),
            q.level(0).map(|v| v.pixels()),
        ) else {
            panic!()
        };
        for (x, y) in a.as_raw().iter().zip(b.as_raw()) {
            assert!((x - y).abs() < 1e-4);
        }
    }

    #[test]
    fn grey_to_rgb_repeats_the_value() {
        let g = ImageF32::from_fn(3, 2, |x, y| (x + 10 * y) as f32);
        let FrameImage::Rgb(c) = FrameImage::Grey(g).to_channels(Channels::Rgb) else {
            panic!()
        };
        assert_eq!(c.get_pixel(2, 1).0, [12.0, 12.0, 12.0]);
    }
}
