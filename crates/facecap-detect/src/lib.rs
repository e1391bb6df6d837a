//! Face detection: where the faces of a frame are, as square boxes with a score.
//!
//! The detector is SeetaFace's frontal face detector (Wu et al., "Funnel-structured
//! cascade for multi-view face detection with alignment awareness", Neurocomputing 2017)
//! through the pure-Rust [`rustface`] port, with its model file
//! (`data/models/seeta_fd_frontal_v1.0.bin`, BSD-2-Clause) embedded at build time, so
//! nothing has to be found at run time. It slides a 40-pixel window over an image
//! pyramid; a box is the window mapped back to the input image.
//!
//! facecap uses it to seed the AAM search (the first frame, frames after a loss, and a
//! periodic check of a track), never per frame: a whole-frame detection costs tens of
//! milliseconds, a region around a known face about a millisecond
//! ([`FaceDetector::detect_region`]).
//!
//! Face sizes: [`DetectorSettings::min_face`] is honoured by shrinking the image so that
//! the smallest face wanted fills the 40-pixel window (rustface itself always starts at
//! full resolution, so faces of 40 pixels and more are searched whatever its own minimum
//! says); faces smaller than 40 pixels are found by enlarging the image.
//!
//! Architecture invariant: depends only on `facecap-core` (images) and `rustface`; knows
//! nothing of AAMs, landmarks or tracking.

use std::sync::OnceLock;

use facecap_core::imageops::ImageF32;
use serde::{Deserialize, Serialize};

/// The SeetaFace frontal model (BSD-2-Clause, see `data/models/`).
static MODEL_BYTES: &[u8] = include_bytes!("../../../data/models/seeta_fd_frontal_v1.0.bin");

/// The sliding window of the SeetaFace cascade, in pixels.
pub const WINDOW: f64 = 40.0;

/// Errors of the detector.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// The embedded model could not be read (a corrupt build).
    #[error("the embedded face detector model is unreadable: {0}")]
    Model(String),
    /// A setting is out of range.
    #[error("face detector setting {field}: {message}")]
    Setting {
        /// The field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// One detected face: a box in pixels of the image given to the detector (the top-left
/// corner and the side; SeetaFace's boxes are square) and the cascade's score (higher is
/// more certain; the default threshold is 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaceBox {
    /// Left edge, pixels.
    pub x: f64,
    /// Top edge, pixels.
    pub y: f64,
    /// Width, pixels.
    pub width: f64,
    /// Height, pixels.
    pub height: f64,
    /// Detector score.
    pub score: f64,
}

impl FaceBox {
    /// The centre of the box.
    pub fn centre(&self) -> (f64, f64) {
        (self.x + 0.5 * self.width, self.y + 0.5 * self.height)
    }

    /// Intersection over union with another box (0 when they do not overlap).
    pub fn iou(&self, other: &FaceBox) -> f64 {
        let ix = (self.x + self.width).min(other.x + other.width) - self.x.max(other.x);
        let iy = (self.y + self.height).min(other.y + other.height) - self.y.max(other.y);
        if ix <= 0.0 || iy <= 0.0 {
            return 0.0;
        }
        let inter = ix * iy;
        inter / (self.width * self.height + other.width * other.height - inter)
    }
}

/// A rectangle of an image, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// Left edge.
    pub x: f64,
    /// Top edge.
    pub y: f64,
    /// Width.
    pub width: f64,
    /// Height.
    pub height: f64,
}

facecap_core::with_defaults! {
    /// Settings of the detector.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    pub struct DetectorSettings {
        /// The smallest face side to find, pixels (at least 20). Default 40.
        pub min_face: f64 = 40.0,
        /// The largest face side to find, pixels (`None`: the image's shorter side).
        pub max_face: Option<f64> = None,
        /// Scale factor between pyramid levels, in (0.1, 0.99). Default 0.7: at 640x480
        /// about two thirds of the time of rustface's 0.8 (see BENCHMARKS.md), and every face
        /// of the test sets still found.
        pub pyramid_factor: f64 = 0.7,
        /// Window step in pixels of each pyramid level. Default 4.
        pub step: u32 = 4,
        /// Score threshold (rustface's typical values: 0.95, 2.8, 4.5). Default 2.
        pub threshold: f64 = 2.0,
    }
}

impl DetectorSettings {
    /// Checks the ranges rustface accepts (it panics outside them).
    pub fn validate(&self) -> Result<(), DetectError> {
        let bad = |field, message: String| Err(DetectError::Setting { field, message });
        if !(self.min_face.is_finite() && self.min_face >= 20.0) {
            return bad(
                "min_face",
                format!("{} must be at least 20 pixels", self.min_face),
            );
        }
        if let Some(m) = self.max_face
            && !(m.is_finite() && m >= self.min_face)
        {
            return bad(
                "max_face",
                format!("{m} must be at least min_face ({})", self.min_face),
            );
        }
        if !(self.pyramid_factor > 0.1 && self.pyramid_factor < 0.99) {
            return bad(
                "pyramid_factor",
                format!("{} must lie in (0.1, 0.99)", self.pyramid_factor),
            );
        }
        if !(1..=64).contains(&self.step) {
            return bad("step", format!("{} must be 1..=64 pixels", self.step));
        }
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            return bad("threshold", format!("{} must be positive", self.threshold));
        }
        Ok(())
    }
}

fn model() -> Result<rustface::Model, DetectError> {
    static MODEL: OnceLock<Result<rustface::Model, String>> = OnceLock::new();
    MODEL
        .get_or_init(|| rustface::read_model(MODEL_BYTES).map_err(|e| e.to_string()))
        .clone()
        .map_err(DetectError::Model)
}

/// The SeetaFace detector with facecap's settings and buffers.
pub struct FaceDetector {
    inner: Box<dyn rustface::Detector>,
    settings: DetectorSettings,
    buf: Vec<u8>,
}

impl std::fmt::Debug for FaceDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FaceDetector")
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

impl FaceDetector {
    /// A detector with these settings.
    pub fn new(settings: DetectorSettings) -> Result<Self, DetectError> {
        settings.validate()?;
        let mut inner = rustface::create_detector_with_model(model()?);
        inner.set_score_thresh(settings.threshold);
        inner.set_pyramid_scale_factor(settings.pyramid_factor as f32);
        inner.set_slide_window_step(settings.step, settings.step);
        // Only a lower bound for rustface's own bookkeeping; the image scale below
        // decides the smallest face.
        inner.set_min_face_size(20);
        Ok(FaceDetector {
            inner,
            settings,
            buf: Vec::new(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &DetectorSettings {
        &self.settings
    }

    /// Faces in the whole image (grey, 8-bit scale), best score first.
    ///
    /// On two or more cores the work is split in two and run in parallel: the frame at
    /// full resolution for the smallest faces (up to 1.4 times the minimum size: the
    /// first level of the detector's image pyramid, half of all its work), and the frame
    /// shrunk for the larger ones; duplicates are merged.
    pub fn detect(&mut self, image: &ImageF32) -> Vec<FaceBox> {
        let whole = Region {
            x: 0.0,
            y: 0.0,
            width: image.width() as f64,
            height: image.height() as f64,
        };
        let (lo, hi) = (self.settings.min_face.max(20.0), self.settings.max_face);
        // Just under the second pyramid level's face size: the first pass has one level.
        let split = lo / self.settings.pyramid_factor * 0.97;
        let parallel = std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2);
        if !parallel
            || hi.is_some_and(|m| m <= split)
            || whole.width.min(whole.height) < 2.0 * split
        {
            return self.detect_region(image, whole, lo, hi);
        }
        let settings = self.settings.clone();
        let small = std::thread::scope(|s| {
            let t = s.spawn(move || match FaceDetector::new(settings) {
                Ok(mut d) => d.detect_region(image, whole, lo, Some(split)),
                Err(_) => Vec::new(),
            });
            let large = self.detect_region(image, whole, split, hi);
            (t.join().unwrap_or_default(), large)
        });
        merge(small.0.into_iter().chain(small.1).collect())
    }

    /// Faces of side `min_face..=max_face` pixels inside `region` of the image (clipped to
    /// it), best score first; boxes in pixels of the whole image. The region is cut out
    /// and scaled so that `min_face` fills the detector's window, so a small region
    /// around a known face costs far less than the whole frame.
    pub fn detect_region(
        &mut self,
        image: &ImageF32,
        region: Region,
        min_face: f64,
        max_face: Option<f64>,
    ) -> Vec<FaceBox> {
        let (w, h) = (image.width() as f64, image.height() as f64);
        let x0 = region.x.max(0.0).floor();
        let y0 = region.y.max(0.0).floor();
        let x1 = (region.x + region.width).min(w).ceil();
        let y1 = (region.y + region.height).min(h).ceil();
        if !(x1 - x0 >= 1.0 && y1 - y0 >= 1.0 && min_face.is_finite() && min_face > 0.0) {
            return Vec::new();
        }
        // Scale so that `min_face` maps onto the window (never below 20 pixels).
        let min_face = min_face.max(20.0);
        let scale = WINDOW / min_face;
        let (cw, ch) = (x1 - x0, y1 - y0);
        let (sw, sh) = ((cw * scale).round(), (ch * scale).round());
        // rustface needs at least one window; guard its unsigned arithmetic.
        if sw < WINDOW || sh < WINDOW || sw * sh > 64.0e6 {
            return Vec::new();
        }
        let (sw, sh) = (sw as usize, sh as usize);
        resample(image, [x0, y0, cw, ch], sw, sh, &mut self.buf);
        let max_scaled = max_face.map(|m| (m * scale).round().max(WINDOW) as u32);
        self.inner.set_max_face_size(max_scaled.unwrap_or(0));
        let data = rustface::ImageData::new(&self.buf, sw as u32, sh as u32);
        let faces = self.inner.detect(&data);
        let sx = cw / sw as f64;
        let sy = ch / sh as f64;
        let mut out: Vec<FaceBox> = faces
            .iter()
            .map(|f| {
                let b = f.bbox();
                FaceBox {
                    x: x0 + b.x() as f64 * sx,
                    y: y0 + b.y() as f64 * sy,
                    width: b.width() as f64 * sx,
                    height: b.height() as f64 * sy,
                    score: f.score(),
                }
            })
            .filter(|b| max_face.is_none_or(|m| b.width <= m * 1.25) && b.width >= min_face * 0.8)
            .collect();
        out.sort_by(|a, b| b.score.total_cmp(&a.score));
        out
    }
}

/// Non-maximum suppression across passes: best score first, a box dropped when it
/// overlaps a kept one by an intersection over union above 0.4.
fn merge(mut boxes: Vec<FaceBox>) -> Vec<FaceBox> {
    boxes.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<FaceBox> = Vec::new();
    for b in boxes {
        if kept.iter().all(|k| k.iou(&b) <= 0.4) {
            kept.push(b);
        }
    }
    kept
}

/// Resamples the rectangle `[x, y, w, h]` of `image` to `ow × oh` 8-bit pixels: an area
/// average when shrinking (each output pixel the mean of the input pixels it covers),
/// bilinear when enlarging.
fn resample(image: &ImageF32, rect: [f64; 4], ow: usize, oh: usize, out: &mut Vec<u8>) {
    let [x0, y0, cw, ch] = rect;
    let (sx, sy) = (cw / ow as f64, ch / oh as f64);
    out.clear();
    out.resize(ow * oh, 0);
    let (iw, ih) = (image.width(), image.height());
    let data = image.data();
    let q = |v: f32| -> u8 {
        if v.is_nan() {
            0
        } else {
            (v.clamp(0.0, 255.0) + 0.5) as u8
        }
    };
    // The same size: a copy (the common whole-frame case).
    if ow as f64 == cw && oh as f64 == ch && x0.fract() == 0.0 && y0.fract() == 0.0 {
        let (xs, ys) = (x0 as usize, y0 as usize);
        for oy in 0..oh {
            let src = &data[(ys + oy) * iw + xs..(ys + oy) * iw + xs + ow];
            for (o, &v) in out[oy * ow..(oy + 1) * ow].iter_mut().zip(src) {
                *o = q(v);
            }
        }
        return;
    }
    if sx >= 1.0 && sy >= 1.0 {
        // Area average over the input pixels each output pixel covers.
        let span = |o: usize, start: f64, step: f64, n: usize| {
            let a = ((start + o as f64 * step).floor().max(0.0) as usize).min(n - 1);
            let b = ((start + (o + 1) as f64 * step).floor() as usize).clamp(a + 1, n);
            (a, b)
        };
        for oy in 0..oh {
            let (ya, yb) = span(oy, y0, sy, ih);
            for ox in 0..ow {
                let (xa, xb) = span(ox, x0, sx, iw);
                let mut acc = 0.0f32;
                for yy in ya..yb {
                    acc += data[yy * iw + xa..yy * iw + xb].iter().sum::<f32>();
                }
                out[oy * ow + ox] = q(acc / ((yb - ya) * (xb - xa)) as f32);
            }
        }
    } else {
        for oy in 0..oh {
            let y = y0 + (oy as f64 + 0.5) * sy - 0.5;
            for ox in 0..ow {
                let x = x0 + (ox as f64 + 0.5) * sx - 0.5;
                out[oy * ow + ox] = q(image.sample(x, y));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_are_checked() {
        assert!(DetectorSettings::default().validate().is_ok());
        let bad = DetectorSettings {
            min_face: 10.0,
            ..DetectorSettings::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("min_face"));
        let bad = DetectorSettings {
            pyramid_factor: 1.0,
            ..DetectorSettings::default()
        };
        assert!(FaceDetector::new(bad).is_err());
    }

    #[test]
    fn iou_of_known_boxes() {
        let a = FaceBox {
            x: 0.0,
            y: 0.0,
            width: 10.0,
            height: 10.0,
            score: 1.0,
        };
        let b = FaceBox { x: 5.0, ..a };
        assert!((a.iou(&b) - 50.0 / 150.0).abs() < 1e-12);
        assert_eq!(a.iou(&FaceBox { x: 20.0, ..a }), 0.0);
        assert!((a.iou(&a) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn tiny_empty_and_flat_images_give_no_face_and_no_panic() {
        let mut d = FaceDetector::new(DetectorSettings::default()).unwrap();
        assert!(d.detect(&ImageF32::new(0, 0)).is_empty());
        assert!(d.detect(&ImageF32::filled(30, 30, 128.0)).is_empty());
        assert!(d.detect(&ImageF32::filled(200, 150, 128.0)).is_empty());
        let nan = ImageF32::filled(120, 90, f32::NAN);
        assert!(d.detect(&nan).is_empty());
        let r = Region {
            x: -50.0,
            y: 1e9,
            width: 10.0,
            height: 10.0,
        };
        assert!(d.detect_region(&nan, r, 40.0, None).is_empty());
    }

    #[test]
    fn resampling_averages_blocks_and_interpolates() {
        let img = ImageF32::from_fn(4, 2, |x, _| (x * 10) as f32);
        let mut out = Vec::new();
        resample(&img, [0.0, 0.0, 4.0, 2.0], 2, 1, &mut out);
        assert_eq!(out, vec![5, 25]);
        resample(&img, [0.0, 0.0, 4.0, 2.0], 8, 4, &mut out);
        assert_eq!(out[0], 0);
        assert_eq!(out[7], 30);
        assert_eq!(out[3], 13); // x = 1.25 between 10 and 20
    }
}
