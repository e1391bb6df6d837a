//! What the tracker's decisions are calibrated to, as stored in an `.amf`: how the face
//! detector's boxes relate to the model's pose ([`BoxCalibration`], measured in
//! [`crate::detection`]) and the lost/found test ([`LossCalibration`], measured in
//! [`crate::quality`]). Plain data and the rules that read it; nothing here needs a
//! model, so the model can hold both without importing the modules that measure them.

use crate::pyramid::TextureChannels;

/// Spreads are never taken tighter than these (a detector on new faces and cameras
/// varies more than on the training set): log scale, offset in box widths.
const MIN_SPREAD: [f64; 2] = [0.05, 0.03];

/// How the detector's boxes relate to the model's pose (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxCalibration {
    /// Training images the detector was run on.
    pub images: usize,
    /// Images where a box matched the annotated face.
    pub found: usize,
    /// `ln(pose scale / box width)`: robust mean and spread.
    pub log_scale: [f64; 2],
    /// `(pose x - box centre x) / box width`: robust mean and spread.
    pub offset_x: [f64; 2],
    /// `(pose y - box centre y) / box width`: robust mean and spread.
    pub offset_y: [f64; 2],
}

impl BoxCalibration {
    /// A stand-in for models without a measured calibration: the relation measured on
    /// IMM (imm-73: shape width 0.84 box widths, centroid 0.06 box widths below the box
    /// centre), expressed through the model's mean shape width, with doubled spreads.
    pub fn uncalibrated(shape_width: f64) -> Self {
        let extent = shape_width.max(1e-9);
        BoxCalibration {
            images: 0,
            found: 0,
            log_scale: [(0.84 / extent).ln(), 0.1],
            offset_x: [0.0, 0.04],
            offset_y: [0.06, 0.05],
        }
    }

    /// Whether it was measured on training images.
    pub fn is_measured(&self) -> bool {
        self.found > 0
    }

    /// Whether the detector sees this model's faces: it found the annotated face in at
    /// least [`DETECTOR_SEES_FACES`] of at least 10 training images. For such a model a
    /// fit that only the grid search found, in a frame where the detector looked and saw
    /// no face at all, is not taken as a face (a frame without a face has grid fits that
    /// pass every score limit a right fit of an unseen person can need; BENCHMARKS.md).
    /// For a model of faces the detector does not see (drawings, synthetic patterns) the
    /// grid stays the search and its fits are judged by their score.
    pub fn detector_sees_faces(&self) -> bool {
        self.images >= 10 && self.found as f64 >= DETECTOR_SEES_FACES * self.images as f64
    }

    pub(crate) fn spread(&self) -> [f64; 3] {
        [
            self.log_scale[1].max(MIN_SPREAD[0]),
            self.offset_x[1].max(MIN_SPREAD[1]),
            self.offset_y[1].max(MIN_SPREAD[1]),
        ]
    }
}

/// The share of the training images in which the detector must find the face for
/// [`BoxCalibration::detector_sees_faces`].
pub const DETECTOR_SEES_FACES: f64 = 0.95;

/// The share of the margin added to a limit by a confirming detection or a track.
pub const MARGIN_SHARE: f64 = 0.6;

/// The calibrated lost/found test (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct LossCalibration {
    /// How the folds were made, in words.
    pub split: String,
    /// Number of folds.
    pub folds: usize,
    /// Right fits (under 0.05 of the eye-corner distance).
    pub right: usize,
    /// Wrong fits (over 0.1).
    pub wrong: usize,
    /// Median score of the right fits.
    pub right_median: f64,
    /// 99.5th percentile of the right fits' scores.
    pub right_high: f64,
    /// 0.5th percentile of the wrong fits' scores.
    pub wrong_low: f64,
    /// The threshold `T`.
    pub threshold: f64,
    /// The margin `Δ` (at least 0.1).
    pub margin: f64,
    /// Right fits scoring above `T`, as a fraction.
    pub false_loss: f64,
    /// Wrong fits scoring at or below `T`, as a fraction.
    pub wrong_kept: f64,
}

/// What decided a verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Evidence {
    /// The score alone.
    Score,
    /// The score with a face detection that agrees with the fit.
    Detection,
    /// The score against the track's own level.
    Track,
}

impl LossCalibration {
    /// The stand-in for models built without calibration: the values measured on IMM
    /// leave-one-person-out at the defaults of their texture kind (grey and RGB:
    /// `T` = 2.63, `Δ` = 0.80; edge features: `T` = 2.07, `Δ` = 0.64).
    pub fn uncalibrated(channels: TextureChannels) -> Self {
        let (t, d) = match channels {
            TextureChannels::Edge => (2.07, 0.64),
            _ => (2.63, 0.80),
        };
        LossCalibration {
            split: "none (values measured on IMM)".into(),
            folds: 0,
            right: 0,
            wrong: 0,
            right_median: t - 0.6 * d,
            right_high: t,
            wrong_low: t,
            threshold: t,
            margin: d,
            false_loss: f64::NAN,
            wrong_kept: f64::NAN,
        }
    }

    /// The limit for a fit that only the grid search found in a frame where the face
    /// detector looked and saw no face: the right fits' 99.5th percentile
    /// (`right_high`) where that is below `T`. The grid keeps the best of many fits, so on
    /// a frame without a face its best score lies lower than the calibration's single
    /// wrong starts do (measured on generated empty scenes with the IMM model: down to
    /// 2.856 against `T` = 2.890, `right_high` = 2.667; BENCHMARKS.md).
    pub fn unconfirmed_limit(&self) -> f64 {
        self.threshold.min(self.right_high)
    }

    /// Whether a fit that only the grid search found, with no face detected anywhere in
    /// the frame, is found ([`Self::unconfirmed_limit`]).
    pub fn unconfirmed_verdict(&self, score: f64) -> Option<Evidence> {
        (score <= self.unconfirmed_limit()).then_some(Evidence::Score)
    }

    /// The limit with a confirming detection.
    pub fn confirmed_limit(&self) -> f64 {
        self.threshold + MARGIN_SHARE * self.margin
    }

    /// The limit in a track whose recent right frames score `reference` (median).
    pub fn track_limit(&self, reference: f64) -> f64 {
        (reference + MARGIN_SHARE * self.margin).clamp(self.threshold, self.confirmed_limit())
    }

    /// The highest limit that applies: with a detection that agrees (`detected`), in a
    /// track with `reference`.
    pub fn limit(&self, detected: bool, reference: Option<f64>) -> f64 {
        let mut l = self.threshold;
        if detected {
            l = l.max(self.confirmed_limit());
        }
        if let Some(r) = reference {
            l = l.max(self.track_limit(r));
        }
        l
    }

    /// Whether a fit with `score` is found: on its own, with a detection that agrees
    /// (`detected`), or in a track whose reference score is `reference`.
    pub fn verdict(&self, score: f64, detected: bool, reference: Option<f64>) -> Option<Evidence> {
        if score <= self.threshold {
            Some(Evidence::Score)
        } else if detected && score <= self.confirmed_limit() {
            Some(Evidence::Detection)
        } else if reference.is_some_and(|r| score <= self.track_limit(r)) {
            Some(Evidence::Track)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_detector_sees_a_models_faces_when_it_found_95_percent_of_ten_or_more() {
        let with = |images, found| BoxCalibration {
            images,
            found,
            ..BoxCalibration::uncalibrated(1.0)
        };
        assert!(with(100, 100).detector_sees_faces());
        assert!(with(35, 34).detector_sees_faces()); // the clutter set's model
        assert!(!with(20, 18).detector_sees_faces());
        assert!(!with(9, 9).detector_sees_faces()); // too few to tell
        assert!(!with(0, 0).detector_sees_faces()); // not measured
    }
}
