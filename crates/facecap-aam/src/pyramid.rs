//! Images in the channels a texture model samples: grey or RGB, as single images
//! ([`FrameImage`]) and as Gaussian pyramids ([`ImagePyramid`]).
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

use std::path::Path;

use facecap_core::imageops::{ImageF32, LUMA_B, LUMA_G, LUMA_R, Pyramid, load_dynamic};
use facecap_core::warp::{PiecewiseAffine, ReferenceFrame};
use image::{DynamicImage, ImageBuffer, Rgb};
use serde::{Deserialize, Serialize};

use crate::error::{AamError, Result};

/// An RGB image of floats on the 8-bit scale, channels interleaved.
pub type RgbF32 = ImageBuffer<Rgb<f32>, Vec<f32>>;

/// Which channels a texture model samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TextureChannels {
    /// One grey (Rec. 601 luma) value per pixel.
    #[default]
    Grey,
    /// Red, green and blue per pixel.
    Rgb,
}

impl TextureChannels {
    /// Values per pixel (1 or 3).
    pub fn count(self) -> usize {
        match self {
            TextureChannels::Grey => 1,
            TextureChannels::Rgb => 3,
        }
    }

    /// The name used in settings files and reports (`grey`, `rgb`).
    pub fn name(self) -> &'static str {
        match self {
            TextureChannels::Grey => "grey",
            TextureChannels::Rgb => "rgb",
        }
    }
}

/// One image, grey or RGB.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameImage {
    /// Grey values.
    Grey(ImageF32),
    /// RGB values.
    Rgb(RgbF32),
}

impl FrameImage {
    /// Converts a decoded image to the given channels (colour images become luma for
    /// grey; grey images are repeated into the three channels for RGB).
    pub fn from_dynamic(img: &DynamicImage, channels: TextureChannels) -> Self {
        match channels {
            TextureChannels::Grey => FrameImage::Grey(ImageF32::from_dynamic(img)),
            TextureChannels::Rgb => {
                let mut c = img.to_rgb32f();
                for v in c.iter_mut() {
                    *v *= 255.0;
                }
                FrameImage::Rgb(c)
            }
        }
    }

    /// Loads an image file in the given channels; errors name the file.
    pub fn load(path: &Path, channels: TextureChannels) -> Result<Self> {
        Ok(Self::from_dynamic(&load_dynamic(path)?, channels))
    }

    /// The channels held.
    pub fn channels(&self) -> TextureChannels {
        match self {
            FrameImage::Grey(_) => TextureChannels::Grey,
            FrameImage::Rgb(_) => TextureChannels::Rgb,
        }
    }

    /// Width and height in pixels.
    pub fn size(&self) -> (usize, usize) {
        match self {
            FrameImage::Grey(g) => (g.width(), g.height()),
            FrameImage::Rgb(c) => (c.width() as usize, c.height() as usize),
        }
    }

    /// The image in the given channels (a copy when it already has them).
    pub fn to_channels(&self, channels: TextureChannels) -> FrameImage {
        match (self, channels) {
            (FrameImage::Grey(_), TextureChannels::Grey)
            | (FrameImage::Rgb(_), TextureChannels::Rgb) => self.clone(),
            (FrameImage::Rgb(c), TextureChannels::Grey) => FrameImage::Grey(luma(c)),
            (FrameImage::Grey(g), TextureChannels::Rgb) => {
                let (w, h) = (g.width() as u32, g.height() as u32);
                let raw: Vec<f32> = g.data().iter().flat_map(|&v| [v, v, v]).collect();
                FrameImage::Rgb(RgbF32::from_raw(w, h, raw).unwrap_or_else(|| RgbF32::new(w, h)))
            }
        }
    }

    /// The grey version (luma of an RGB image).
    pub fn to_grey(&self) -> ImageF32 {
        match self {
            FrameImage::Grey(g) => g.clone(),
            FrameImage::Rgb(c) => luma(c),
        }
    }

    /// As 8-bit RGB (for drawing overlays on the frame).
    pub fn to_rgb8(&self) -> image::RgbImage {
        match self {
            FrameImage::Grey(g) => {
                let grey = g.to_gray();
                DynamicImage::ImageLuma8(grey).into_rgb8()
            }
            FrameImage::Rgb(c) => {
                let (w, h) = (c.width(), c.height());
                let raw: Vec<u8> = c
                    .as_raw()
                    .iter()
                    .map(|&v| {
                        if v.is_nan() {
                            0
                        } else {
                            v.round().clamp(0.0, 255.0) as u8
                        }
                    })
                    .collect();
                image::RgbImage::from_raw(w, h, raw).unwrap_or_else(|| image::RgbImage::new(w, h))
            }
        }
    }
}

fn luma(c: &RgbF32) -> ImageF32 {
    let (w, h) = (c.width() as usize, c.height() as usize);
    let data: Vec<f32> = c
        .as_raw()
        .chunks_exact(3)
        .map(|p| LUMA_R * p[0] + LUMA_G * p[1] + LUMA_B * p[2])
        .collect();
    ImageF32::from_vec(w, h, data).unwrap_or_else(|_| ImageF32::new(w, h))
}

/// One pyramid level, grey or RGB.
#[derive(Debug, Clone, Copy)]
pub enum LevelImage<'a> {
    /// Grey values.
    Grey(&'a ImageF32),
    /// RGB values.
    Rgb(&'a RgbF32),
}

impl LevelImage<'_> {
    /// The channels held.
    pub fn channels(&self) -> TextureChannels {
        match self {
            LevelImage::Grey(_) => TextureChannels::Grey,
            LevelImage::Rgb(_) => TextureChannels::Rgb,
        }
    }

    /// Width and height in pixels.
    pub fn size(&self) -> (usize, usize) {
        match self {
            LevelImage::Grey(g) => (g.width(), g.height()),
            LevelImage::Rgb(c) => (c.width() as usize, c.height() as usize),
        }
    }

    /// Samples the texture under `warp` (`frame samples × channels` values); returns the
    /// number of samples that fell outside the image.
    pub fn sample(
        &self,
        warp: &PiecewiseAffine,
        frame: &ReferenceFrame,
        out: &mut [f32],
    ) -> Result<usize> {
        Ok(match self {
            LevelImage::Grey(g) => warp.sample(frame, *g, out)?,
            LevelImage::Rgb(c) => warp.sample(frame, *c, out)?,
        })
    }
}

/// A Gaussian image pyramid in the channels of a model.
#[derive(Debug, Clone, PartialEq)]
pub enum ImagePyramid {
    /// Grey levels.
    Grey(Pyramid),
    /// RGB levels, finest first.
    Rgb(Vec<RgbF32>),
}

impl ImagePyramid {
    /// A pyramid of `levels` levels (at least 1) of an image in its own channels.
    pub fn new(image: FrameImage, levels: usize) -> Result<Self> {
        match image {
            FrameImage::Grey(g) => Ok(ImagePyramid::Grey(Pyramid::new(g, levels)?)),
            FrameImage::Rgb(c) => {
                let (w, h) = (c.width() as usize, c.height() as usize);
                if levels <= 1 {
                    if w == 0 || h == 0 {
                        return Err(AamError::Fit(
                            "an image pyramid needs a non-empty image".into(),
                        ));
                    }
                    return Ok(ImagePyramid::Rgb(vec![c]));
                }
                let planes: Vec<Pyramid> = (0..3)
                    .map(|k| {
                        let data: Vec<f32> =
                            c.as_raw().iter().skip(k).step_by(3).copied().collect();
                        let plane = ImageF32::from_vec(w, h, data)?;
                        Pyramid::new(plane, levels)
                    })
                    .collect::<std::result::Result<_, _>>()?;
                let mut out = Vec::with_capacity(levels);
                out.push(c);
                for l in 1..planes[0].len() {
                    let (Some(r), Some(g), Some(b)) =
                        (planes[0].level(l), planes[1].level(l), planes[2].level(l))
                    else {
                        return Err(AamError::Fit(format!("RGB pyramid: level {l} missing")));
                    };
                    let raw: Vec<f32> = r
                        .data()
                        .iter()
                        .zip(g.data())
                        .zip(b.data())
                        .flat_map(|((&r, &g), &b)| [r, g, b])
                        .collect();
                    let img = RgbF32::from_raw(r.width() as u32, r.height() as u32, raw)
                        .ok_or_else(|| AamError::Fit(format!("RGB pyramid: level {l} size")))?;
                    out.push(img);
                }
                Ok(ImagePyramid::Rgb(out))
            }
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
        }
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        match self {
            ImagePyramid::Grey(p) => p.len(),
            ImagePyramid::Rgb(v) => v.len(),
        }
    }

    /// Always false: a pyramid has at least one level.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Level `l` (0 is the full-resolution image).
    pub fn level(&self, l: usize) -> Option<LevelImage<'_>> {
        match self {
            ImagePyramid::Grey(p) => p.level(l).map(LevelImage::Grey),
            ImagePyramid::Rgb(v) => v.get(l).map(LevelImage::Rgb),
        }
    }

    /// Width and height of level 0.
    pub fn size(&self) -> (usize, usize) {
        self.level(0).map_or((0, 0), |l| l.size())
    }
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
        let dynamic = DynamicImage::ImageRgb8(rgb.clone());
        let p =
            ImagePyramid::new(FrameImage::from_dynamic(&dynamic, TextureChannels::Rgb), 3).unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(p.channels(), TextureChannels::Rgb);
        for k in 0..3 {
            let plane = ImageF32::from_fn(w as usize, h as usize, |x, y| {
                rgb.get_pixel(x as u32, y as u32).0[k] as f32
            });
            let grey = Pyramid::new(plane, 3).unwrap();
            for l in 0..3 {
                let Some(LevelImage::Rgb(c)) = p.level(l) else {
                    panic!("level {l} is not RGB")
                };
                let g = grey.level(l).unwrap();
                assert_eq!(
                    (c.width() as usize, c.height() as usize),
                    (g.width(), g.height())
                );
                for (i, &v) in g.data().iter().enumerate() {
                    assert!(
                        (c.as_raw()[3 * i + k] - v).abs() < 1e-3,
                        "level {l} channel {k}"
                    );
                }
            }
        }
        // Luma of the RGB frame equals the grey frame of the same file.
        let grey = FrameImage::from_dynamic(&dynamic, TextureChannels::Grey);
        let from_rgb = FrameImage::from_dynamic(&dynamic, TextureChannels::Rgb).to_grey();
        let FrameImage::Grey(g) = grey else { panic!() };
        for (a, b) in g.data().iter().zip(from_rgb.data()) {
            assert!((a - b).abs() < 1e-2, "{a} {b}");
        }
        // Round trip to 8 bits.
        let back = FrameImage::from_dynamic(&dynamic, TextureChannels::Rgb).to_rgb8();
        assert_eq!(back, rgb);
    }

    #[test]
    fn grey_to_rgb_repeats_the_value() {
        let g = ImageF32::from_fn(3, 2, |x, y| (x + 10 * y) as f32);
        let FrameImage::Rgb(c) = FrameImage::Grey(g).to_channels(TextureChannels::Rgb) else {
            panic!()
        };
        assert_eq!(c.get_pixel(2, 1).0, [12.0, 12.0, 12.0]);
    }
}
