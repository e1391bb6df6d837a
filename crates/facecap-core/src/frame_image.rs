//! A frame's pixels as the trackers and matchers see them: grey or RGB floats on the
//! 8-bit scale (0..=255), one type for every source (files, cameras, video) and every
//! consumer (the AAM, the stereo matcher, calibration).
//!
//! Grey is the one colour-to-grey rule of facecap: Rec. 601 luma in `f32`, not rounded
//! ([`ImageF32::from_dynamic`], [`LUMA_R`], [`LUMA_G`], [`LUMA_B`]). A JPEG file loaded
//! as grey is decoded straight to its luma channel ([`crate::imageops::load_gray`]),
//! which the format defines as the same luma.

use std::path::Path;

use image::{DynamicImage, ImageBuffer, Rgb};

use crate::imageops::{ImageF32, ImageOpsError, LUMA_B, LUMA_G, LUMA_R, load_dynamic, load_gray};

/// An RGB image of floats on the 8-bit scale, channels interleaved.
pub type RgbF32 = ImageBuffer<Rgb<f32>, Vec<f32>>;

/// The channels a frame is decoded into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Channels {
    /// One grey (Rec. 601 luma) value per pixel.
    #[default]
    Grey,
    /// Red, green and blue per pixel.
    Rgb,
}

impl Channels {
    /// Values per pixel (1 or 3).
    pub fn count(self) -> usize {
        match self {
            Channels::Grey => 1,
            Channels::Rgb => 3,
        }
    }

    /// The name used in reports (`grey`, `rgb`).
    pub fn name(self) -> &'static str {
        match self {
            Channels::Grey => "grey",
            Channels::Rgb => "rgb",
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
    pub fn from_dynamic(img: &DynamicImage, channels: Channels) -> Self {
        match channels {
            Channels::Grey => FrameImage::Grey(ImageF32::from_dynamic(img)),
            Channels::Rgb => {
                let mut c = img.to_rgb32f();
                for v in c.iter_mut() {
                    *v *= 255.0;
                }
                FrameImage::Rgb(c)
            }
        }
    }

    /// Loads an image file in the given channels; errors name the file.
    pub fn load(path: &Path, channels: Channels) -> Result<Self, ImageOpsError> {
        match channels {
            // Grey straight from the file (JPEG luma without the colour conversion).
            Channels::Grey => Ok(FrameImage::Grey(load_gray(path)?)),
            Channels::Rgb => Ok(Self::from_dynamic(&load_dynamic(path)?, channels)),
        }
    }

    /// The channels held.
    pub fn channels(&self) -> Channels {
        match self {
            FrameImage::Grey(_) => Channels::Grey,
            FrameImage::Rgb(_) => Channels::Rgb,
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
    pub fn to_channels(&self, channels: Channels) -> FrameImage {
        match (self, channels) {
            (FrameImage::Grey(_), Channels::Grey) | (FrameImage::Rgb(_), Channels::Rgb) => {
                self.clone()
            }
            (FrameImage::Rgb(c), Channels::Grey) => FrameImage::Grey(luma(c)),
            (FrameImage::Grey(g), Channels::Rgb) => {
                let (w, h) = (g.width() as u32, g.height() as u32);
                let raw: Vec<f32> = g.data().iter().flat_map(|&v| [v, v, v]).collect();
                FrameImage::Rgb(RgbF32::from_raw(w, h, raw).unwrap_or_else(|| RgbF32::new(w, h)))
            }
        }
    }

    /// Into the given channels (no copy when it already has them).
    pub fn into_channels(self, channels: Channels) -> FrameImage {
        if self.channels() == channels {
            self
        } else {
            self.to_channels(channels)
        }
    }

    /// The rectangle `[x, y, w, h]` scaled by `factor` ([`ImageF32::scaled_region`],
    /// channel by channel).
    pub fn scaled_region(&self, rect: [f64; 4], factor: f64) -> Option<FrameImage> {
        match self {
            FrameImage::Grey(g) => g.scaled_region(rect, factor).map(FrameImage::Grey),
            FrameImage::Rgb(c) => {
                let (w, h) = (c.width() as usize, c.height() as usize);
                let planes: Vec<ImageF32> = (0..3)
                    .map(|k| {
                        let data: Vec<f32> =
                            c.as_raw().iter().skip(k).step_by(3).copied().collect();
                        ImageF32::from_vec(w, h, data)
                            .ok()
                            .and_then(|p| p.scaled_region(rect, factor))
                    })
                    .collect::<Option<_>>()?;
                let (ow, oh) = (planes[0].width(), planes[0].height());
                let raw: Vec<f32> = (0..ow * oh)
                    .flat_map(|i| {
                        [
                            planes[0].data()[i],
                            planes[1].data()[i],
                            planes[2].data()[i],
                        ]
                    })
                    .collect();
                RgbF32::from_raw(ow as u32, oh as u32, raw).map(FrameImage::Rgb)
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

    /// Into the grey version (no copy for a grey image).
    pub fn into_grey(self) -> ImageF32 {
        match self {
            FrameImage::Grey(g) => g,
            FrameImage::Rgb(c) => luma(&c),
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

/// The Rec. 601 luma of an RGB float image (the grey rule of the module documentation).
pub fn luma(c: &RgbF32) -> ImageF32 {
    let (w, h) = (c.width() as usize, c.height() as usize);
    let data: Vec<f32> = c
        .as_raw()
        .chunks_exact(3)
        .map(|p| LUMA_R * p[0] + LUMA_G * p[1] + LUMA_B * p[2])
        .collect();
    ImageF32::from_vec(w, h, data).unwrap_or_else(|_| ImageF32::new(w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_is_rec601_luma_in_every_path() {
        // One colour pixel: the luma of the decoded image, of the RGB float image and of
        // the conversion are the same number.
        let rgb = image::RgbImage::from_raw(2, 1, vec![200, 100, 50, 0, 0, 255]).unwrap();
        let dy = DynamicImage::ImageRgb8(rgb);
        let want = [0.299 * 200.0 + 0.587 * 100.0 + 0.114 * 50.0, 0.114 * 255.0];
        let grey = FrameImage::from_dynamic(&dy, Channels::Grey).into_grey();
        let via_rgb = FrameImage::from_dynamic(&dy, Channels::Rgb).to_grey();
        for (i, w) in want.iter().enumerate() {
            assert!(
                (grey.data()[i] - w).abs() < 1e-3,
                "{} vs {w}",
                grey.data()[i]
            );
            assert!((via_rgb.data()[i] - w).abs() < 1e-3);
        }
        // Grey to RGB repeats the value; back to grey gives it again.
        let g = FrameImage::Grey(ImageF32::from_vec(1, 1, vec![77.0]).unwrap());
        let c = g.to_channels(Channels::Rgb);
        assert_eq!(c.channels(), Channels::Rgb);
        assert_eq!(c.size(), (1, 1));
        assert!((c.to_grey().data()[0] - 77.0).abs() < 1e-3);
        assert_eq!(c.to_rgb8().as_raw(), &vec![77, 77, 77]);
    }
}
