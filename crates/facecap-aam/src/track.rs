//! Tracking: frame sources and the tracker state.
//!
//! Frames come from `facecap-capture` ([`facecap_capture::Frame`], any
//! [`facecap_capture::FrameSource`]: image files, and cameras and video through the same
//! trait), in any channels: the tracker converts each to the model's.
//!
//! # The tracker
//! [`Tracker::track`] fits each frame from the previous frame's result and judges the
//! fit with the model's calibrated loss test ([`crate::quality`]): found on its score
//! alone, with a face detection that agrees with it, or against the track's own
//! residual level. Every `check_every` frames (and whenever the score alone does not
//! pass) the face detector ([`crate::detection`]) looks for the face in a region around
//! the fit (about a millisecond): a detection that agrees anchors the track's level.
//!
//! A frame with no previous fit (the first, and every frame after a loss) is *searched*:
//! the given start ([`Tracker::init`]) if any; then the detector, in the region around
//! the last known face first and else over the whole frame, each of the best three
//! boxes giving a start at the place the training faces had in their boxes; and when
//! the detector finds nothing, every `grid_every` searches, the grid search
//! ([`crate::init::auto_init`]). The best candidate that passes the loss test is taken.
//! A frame lost from the previous fit is searched again at once
//! ([`TrackSettings::reinit_on_loss`]), so a face that jumps is found in the frame where
//! it jumps, and a face that comes back is found in its first frame whenever the
//! detector sees it. Lost frames say why ([`LossReason`]).
//!
//! Detection runs only at the start, after a loss, and as the periodic check: a
//! tracked frame costs a fit and its score.
//!
//! # Output
//! `aam-track --stdout` writes the landmark stream of
//! [`facecap_core::formats::stream`] (`status` is `converged`, `not-converged` or `lost`;
//! `why` the [`LossReason`] of a lost frame); `puppet-render --stdin` reads it.

use facecap_core::shape::Shape3;

use std::collections::VecDeque;

use facecap_core::imageops::ImageF32;

use facecap_capture::Frame;

use crate::detection::{self, BoxCalibration, DetectorSettings, FaceBox, FaceDetector};
use crate::error::{AamError, Result};
use crate::fit::{FitResult, FitSettings, FitState, Fitter};
use crate::init::{AutoInitSettings, BoxSearchSettings, auto_init, box_search};
use std::sync::Arc;

use crate::model::{AamModel, Pose};
use crate::pyramid::ImagePyramid;
use crate::quality::{self, Evidence, LossCalibration};
use crate::view::{FitView, view_factor};
use facecap_core::frame_image::FrameImage;

/// The outcome of tracking one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameStatus {
    /// Found; the search stopped because nothing improved.
    Converged,
    /// Found; the search stopped at the iteration limit.
    NotConverged,
    /// Not found (see [`LossReason`]).
    Lost,
}

impl FrameStatus {
    /// The word used in CSV and stream output.
    pub fn as_str(self) -> &'static str {
        match self {
            FrameStatus::Converged => "converged",
            FrameStatus::NotConverged => "not-converged",
            FrameStatus::Lost => "lost",
        }
    }
}

/// Why a frame is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossReason {
    /// The face detector found no face and no other start gave an acceptable fit.
    NoFace,
    /// A fit was made (from the previous frame, a detection or the grid search) but its
    /// score is above every limit that applies ([`crate::quality`]).
    PoorFit,
}

impl LossReason {
    /// The word used in CSV and stream output.
    pub fn as_str(self) -> &'static str {
        match self {
            LossReason::NoFace => "no-face",
            LossReason::PoorFit => "poor-fit",
        }
    }
}

/// Where a frame's fit started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// From the previous frame's fit.
    Tracked,
    /// From a face detection.
    Detected,
    /// From the grid search ([`auto_init`]).
    Grid,
    /// From the given start ([`Tracker::init`]).
    Given,
    /// Nothing to start from (no detection, no grid search due): the shape where the
    /// face was last seen, or the mean shape in the middle of the frame, not fitted.
    Nothing,
}

impl Source {
    /// The word used in CSV output.
    pub fn as_str(self) -> &'static str {
        match self {
            Source::Tracked => "tracked",
            Source::Detected => "detected",
            Source::Grid => "grid",
            Source::Given => "given",
            Source::Nothing => "none",
        }
    }
}

facecap_core::with_defaults! {
    /// Settings of the tracker.
    #[derive(Debug, Clone, PartialEq)]
    pub struct TrackSettings {
        /// Search settings for every frame.
        pub fit: FitSettings = FitSettings::default(),
        /// The coarsest level used when starting from the previous frame (`None` = the
        /// model's coarsest). Default 1: on the franck video (IMM model) level 1 gives 0.0363
        /// of the eye distance to MediaPipe and 0.59 px jitter, the coarsest (3) 0.0374 and
        /// 0.74 px, level 0 0.0370 and 0.58 px. The pyramid is always built in full: the fit
        /// score reads every level.
        pub track_start_level: Option<usize> = Some(1),
        /// Grid-search settings (the fallback when the detector finds nothing).
        pub auto: AutoInitSettings = AutoInitSettings::default(),
        /// The search around each face detection.
        pub box_search: BoxSearchSettings = BoxSearchSettings::default(),
        /// The search around the face detection when a found tracked fit is looked at again
        /// (it scores well above the track's level): the face is where the fit says, so
        /// a 3 x 3 grid of starts at the box's own scale, the best one refined. Default
        /// scale 1, offsets ±0.1 of the box width, 6 coarse iterations, 1 kept. On
        /// franck's frames in 640x480 (IMM model) these searches cost 6.5 ms against 13 ms
        /// for the full [`Self::box_search`] and region of a search, with the same fits
        /// (0.0457 of the eye distance from MediaPipe on the 18 frames looked at again,
        /// both; 0.0669 without looking again).
        pub refresh_search: BoxSearchSettings = BoxSearchSettings {
            scales: vec![1.0],
            offsets: vec![-0.1, 0.0, 0.1],
            coarse_iterations: 6,
            keep: 1,
        },
        /// The face detector (`None`: none; starts come from [`Tracker::init`] or the grid
        /// search alone).
        pub detector: Option<DetectorSettings> = Some(DetectorSettings::default()),
        /// While a face is tracked, look for it with the detector in a region around the fit
        /// every this many frames (0: never), so that the track's residual level is anchored
        /// to detections. Default 25.
        pub check_every: usize = 25,
        /// Fit a face on a view scaled to the model's face size ([`crate::view`]) when its
        /// size differs from the model's by more than this factor. Default 1.6.
        pub rescale_beyond: f64 = 1.6,
        /// While searching and the detector finds no face of its minimum size, look again,
        /// with a finer pyramid, for faces of every size down to this one, pixels (the frame
        /// is enlarged for it: about five times the time of a normal detection). Default 24.
        pub search_min_face: f64 = 24.0,
        /// While searching and the detector finds nothing, run the grid search on every
        /// this many frames, the first included (0: never). Default 10.
        pub grid_every: usize = 10,
        /// A score threshold instead of the model's calibrated one (the other limits move
        /// with it).
        pub threshold: Option<f64> = None,
        /// When the fit from the previous frame is lost, search the same frame again at
        /// once (rather than only the next frame). Default true.
        pub reinit_on_loss: bool = true,
    }
}

/// One tracked frame.
#[derive(Debug, Clone)]
pub struct TrackedFrame {
    /// The fit (for a lost frame, the best attempt).
    pub fit: FitResult,
    /// Found or lost.
    pub status: FrameStatus,
    /// The fit score ([`crate::quality::fit_score`]; lower is better).
    pub score: f64,
    /// The limit the score was held against (the highest that applied).
    pub limit: f64,
    /// What made the frame found.
    pub evidence: Option<Evidence>,
    /// Where the fit started.
    pub source: Source,
    /// Why the frame is lost.
    pub reason: Option<LossReason>,
    /// The face detection the fit started from or was checked against.
    pub detection: Option<FaceBox>,
    /// Whether the detector ran on this frame.
    pub detector_ran: bool,
    /// Wall time of the whole frame (pyramid, fits, detection, scores).
    pub seconds: f64,
}

/// The anchored scores a track keeps for its reference level.
const REFERENCE_WINDOW: usize = 50;

/// A found tracked fit scoring more than this share of the margin above the track's level
/// is searched again around it ([`Tracker::track`]).
const REFRESH_SHARE: f64 = 0.5;

/// Where the detector looks when a tracked fit is looked at again: a region of this many
/// widths of the box the fit predicts, for faces of these multiples of its width (the
/// fit slipped into a neighbouring minimum; the face has not moved or changed size).
const REFRESH_REGION: (f64, f64, f64) = (2.0, 0.7, 1.4);

/// Fits frame after frame, each from the previous result, and decides which frames hold
/// the face (see the module documentation).
pub struct Tracker<'m> {
    fitter: Fitter<'m>,
    settings: TrackSettings,
    detector: Option<FaceDetector>,
    /// The detector of the second pass while searching (made when first needed).
    small_detector: Option<FaceDetector>,
    boxes: BoxCalibration,
    loss: LossCalibration,
    previous: Option<FitState>,
    /// The box the last found fit predicts (where to look first after a loss).
    last_box: Option<FaceBox>,
    /// Scores of the current track's frames found on their own or with a detection.
    reference: VecDeque<f64>,
    since_check: usize,
    searches: usize,
    /// The state to (re-)initialise from; `None` = the detector and the grid search.
    pub init: Option<FitState>,
}

impl std::fmt::Debug for Tracker<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tracker")
            .field("settings", &self.settings)
            .field("previous", &self.previous)
            .finish_non_exhaustive()
    }
}

fn median(v: &VecDeque<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s: Vec<f64> = v.iter().copied().collect();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}

/// The detector's pyramid step in the second pass while searching (the usual step is
/// 0.7): finds the clutter set's 40-pixel faces turned by up to 17° and a 600-pixel
/// squinting face that 0.7 misses, only while searching and when the first pass found
/// nothing (a 640x480 frame without a face: 183 ms in all, BENCHMARKS.md).
const SMALL_PYRAMID_FACTOR: f64 = 0.8;

/// A candidate fit of a frame with its judgement.
struct Attempt {
    fit: FitResult,
    score: f64,
    /// The highest limit that applied.
    limit: f64,
    evidence: Option<Evidence>,
    source: Source,
    detection: Option<FaceBox>,
}

impl<'m> Tracker<'m> {
    /// A tracker for a model. Fails only if the face detector cannot be made (a
    /// setting out of range).
    pub fn new(model: &'m AamModel, settings: TrackSettings) -> Result<Self> {
        let detector = match &settings.detector {
            Some(d) => {
                Some(FaceDetector::new(d.clone()).map_err(|e| AamError::Fit(e.to_string()))?)
            }
            None => None,
        };
        let mut loss = quality::calibration_of(model);
        if let Some(t) = settings.threshold {
            let shift = t - loss.threshold;
            loss.threshold = t;
            loss.right_median += shift;
        }
        Ok(Tracker {
            fitter: Fitter::new(model, settings.fit.clone()),
            boxes: detection::calibration_of(model),
            loss,
            settings,
            detector,
            small_detector: None,
            previous: None,
            last_box: None,
            reference: VecDeque::new(),
            since_check: 0,
            searches: 0,
            init: None,
        })
    }

    /// The fitter (for reading `--init` files).
    pub fn fitter(&self) -> &Fitter<'m> {
        &self.fitter
    }

    /// The loss test in use.
    pub fn loss(&self) -> &LossCalibration {
        &self.loss
    }

    /// Forgets the previous frame: the next frame is searched afresh, as the first one
    /// is.
    pub fn reset(&mut self) {
        self.previous = None;
        self.last_box = None;
        self.reference.clear();
        self.since_check = 0;
        self.searches = 0;
    }

    fn score(&mut self, pyramid: &ImagePyramid, r: &FitResult) -> Result<f64> {
        quality::fit_score(&mut self.fitter, pyramid, r)
    }

    /// The view to fit a face at `pose` on: the frame, or a region of it scaled to the
    /// model's face size ([`crate::view`]).
    fn view(&self, frame: &FrameData, pose: &Pose) -> Result<FitView> {
        let model = self.fitter.model();
        match view_factor(model, pose, self.settings.rescale_beyond) {
            Some(k) => FitView::around(&frame.frame.image, model, pose, k),
            None => Ok(FitView::whole(frame.full()?)),
        }
    }

    /// A fit from `start` (frame coordinates) on its view, and its score; the result in
    /// frame coordinates.
    fn fit_on_view(&mut self, frame: &FrameData, start: &FitState) -> Result<(FitResult, f64)> {
        let view = self.view(frame, &start.pose)?;
        let fit = self.fitter.fit(&view.pyramid, &view.state_in(start))?;
        let score = self.score(&view.pyramid, &fit)?;
        Ok((view.result_out(fit), score))
    }

    /// Faces in the whole frame, or in a region of `factor` box widths around `around`
    /// with sides `lo..=hi` times its width.
    fn detect(
        &mut self,
        grey: &ImageF32,
        around: Option<(&FaceBox, f64, f64, f64)>,
    ) -> Vec<FaceBox> {
        let Some(det) = self.detector.as_mut() else {
            return Vec::new();
        };
        match around {
            Some((b, factor, lo, hi)) => det.detect_region(
                grey,
                detection::region_around(b, factor),
                (lo * b.width).max(20.0),
                Some(hi * b.width),
            ),
            None => det.detect(grey),
        }
    }

    /// Fits from the best `boxes` detections (a small grid of starts around each,
    /// [`box_search`] with `search`, on the view the box's face size asks for) and judges
    /// each; the best found one, or the best attempt.
    fn fit_detections(
        &mut self,
        frame: &FrameData,
        faces: &[FaceBox],
        search: &BoxSearchSettings,
        boxes: usize,
    ) -> Result<Option<Attempt>> {
        let mut best: Option<Attempt> = None;
        for b in faces.iter().take(boxes) {
            self.fitter.settings.start_level = None;
            let model = self.fitter.model();
            let start = detection::start_from_box(model, &self.boxes, b, 1.0);
            let view = self.view(frame, &start.pose)?;
            // The box in the view: a view scaled by k sees the face k times larger.
            let fits = box_search(
                &mut self.fitter,
                &view.pyramid,
                &self.boxes,
                &view.box_in(b),
                search,
            )?;
            for fit in fits {
                let score = self.score(&view.pyramid, &fit)?;
                let fit = view.result_out(fit);
                let agrees =
                    detection::agreement(&self.boxes, &fit.state.pose, b) <= detection::AGREEMENT;
                let evidence = self.loss.verdict(score, agrees, None);
                let a = Attempt {
                    fit,
                    score,
                    limit: self.loss.limit(agrees, None),
                    evidence,
                    source: Source::Detected,
                    detection: Some(*b),
                };
                if better(&a, best.as_ref()) {
                    best = Some(a);
                }
            }
        }
        Ok(best)
    }

    /// Searches the frame for the face: the given start, else the detector (around the
    /// last known place first), else (every `grid_every` searches) the grid search.
    fn search(&mut self, frame: &FrameData, ran: &mut bool) -> Result<(Option<Attempt>, bool)> {
        self.fitter.settings.start_level = None;
        if let Some(init) = self.init.clone() {
            let (fit, score) = self.fit_on_view(frame, &init)?;
            let evidence = self.loss.verdict(score, false, None);
            if evidence.is_some() || self.detector.is_none() {
                return Ok((
                    Some(Attempt {
                        fit,
                        score,
                        limit: self.loss.threshold,
                        evidence,
                        source: Source::Given,
                        detection: None,
                    }),
                    true,
                ));
            }
        }
        let mut best: Option<Attempt> = None;
        let mut saw_face = false;
        if self.detector.is_some() {
            let grey = frame.grey();
            *ran = true;
            let last = self.last_box;
            // Where the face was, allowing for motion and a change of size.
            let mut faces = match &last {
                Some(b) => self.detect(&grey, Some((b, 3.0, 0.6, 1.7))),
                None => Vec::new(),
            };
            if faces.is_empty() {
                faces = self.detect(&grey, None);
            }
            // Nothing of the usual sizes: look again, for smaller faces too (the frame
            // enlarged), with a finer pyramid over every size: the cascade misses some
            // faces at one scale and finds them at a neighbouring one (on the clutter
            // set, 40-pixel faces turned by 17°, and a 600-pixel squinting face).
            let small = self.settings.search_min_face;
            if faces.is_empty()
                && let Some(det) = self.detector.as_ref()
                && small < det.settings().min_face
            {
                let top = det.settings().max_face;
                if self.small_detector.is_none() {
                    let s = DetectorSettings {
                        pyramid_factor: det.settings().pyramid_factor.max(SMALL_PYRAMID_FACTOR),
                        ..det.settings().clone()
                    };
                    self.small_detector =
                        Some(FaceDetector::new(s).map_err(|e| AamError::Fit(e.to_string()))?);
                }
                let whole = detection::Region {
                    x: 0.0,
                    y: 0.0,
                    width: grey.width() as f64,
                    height: grey.height() as f64,
                };
                if let Some(d) = self.small_detector.as_mut() {
                    faces = d.detect_region(&grey, whole, small.max(20.0), top);
                }
            }
            saw_face = !faces.is_empty();
            let search = self.settings.box_search.clone();
            if let Some(a) = self.fit_detections(frame, &faces, &search, 3)? {
                best = Some(a);
            }
        }
        let grid_due =
            self.settings.grid_every > 0 && self.searches.is_multiple_of(self.settings.grid_every);
        self.searches += 1;
        if best.as_ref().is_none_or(|a| a.evidence.is_none())
            && (grid_due || self.detector.is_none())
        {
            let full = frame.full()?;
            if let Ok(fit) = auto_init(&mut self.fitter, &full, &self.settings.auto) {
                let score = self.score(&full, &fit)?;
                // Where the detector looked and saw no face at all, the grid's best fit is
                // the weakest evidence there is: not a face where the detector sees this
                // model's faces ([`BoxCalibration::detector_sees_faces`]), else held to a
                // stricter limit (a frame without a face has grid fits that pass `T`, see
                // [`LossCalibration::unconfirmed_limit`]).
                let (evidence, limit) = if self.detector.is_some() && !saw_face {
                    if self.boxes.detector_sees_faces() {
                        (None, self.loss.unconfirmed_limit())
                    } else {
                        (
                            self.loss.unconfirmed_verdict(score),
                            self.loss.unconfirmed_limit(),
                        )
                    }
                } else {
                    (self.loss.verdict(score, false, None), self.loss.threshold)
                };
                let a = Attempt {
                    fit,
                    score,
                    limit,
                    evidence,
                    source: Source::Grid,
                    detection: None,
                };
                if better(&a, best.as_ref()) {
                    best = Some(a);
                }
            }
            saw_face |= best.as_ref().is_some_and(|a| a.evidence.is_some());
        }
        Ok((best, saw_face))
    }

    /// Tracks one frame.
    pub fn track(&mut self, frame: &Frame) -> Result<TrackedFrame> {
        let t0 = std::time::Instant::now();
        let model = self.fitter.model();
        let data = FrameData::new(frame, model);
        let mut ran = false;
        let mut attempt: Option<Attempt> = None;
        let mut saw_face = true;
        if let Some(prev) = self.previous.clone() {
            self.fitter.settings.start_level = self.settings.track_start_level;
            let (fit, score) = self.fit_on_view(&data, &prev)?;
            let reference = median(&self.reference);
            let mut evidence = self.loss.verdict(score, false, reference);
            let mut limit = self.loss.limit(false, reference);
            let mut detection = None;
            self.since_check += 1;
            let check_due =
                self.settings.check_every > 0 && self.since_check >= self.settings.check_every;
            if self.detector.is_some() && (check_due || evidence.is_none()) {
                // Look for the face where the fit says it is.
                let grey = data.grey();
                ran = true;
                self.since_check = 0;
                let predicted = detection::predicted_box(&self.boxes, &fit.state.pose);
                // Only the face the fit predicts: a small region, sizes near its own.
                let faces = self.detect(&grey, Some((&predicted, 2.0, 0.8, 1.25)));
                let agreeing = faces
                    .iter()
                    .map(|b| (detection::agreement(&self.boxes, &fit.state.pose, b), b))
                    .filter(|(d, _)| *d <= detection::AGREEMENT)
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                if let Some((_, b)) = agreeing {
                    detection = Some(*b);
                    limit = self.loss.limit(true, reference);
                    if let Some(e) = self.loss.verdict(score, true, reference) {
                        evidence = Some(match e {
                            Evidence::Score => Evidence::Score,
                            _ => Evidence::Detection,
                        });
                    }
                }
            }
            attempt = Some(Attempt {
                fit,
                score,
                limit,
                evidence,
                source: Source::Tracked,
                detection,
            });
        }
        // A tracked fit that is found but scores well above the track's level may have
        // slipped into a neighbouring minimum (a fast change of expression or pose): look
        // again around it, and keep whichever fit scores better.
        if let Some(a) = &attempt
            && a.evidence.is_some()
            && self.detector.is_some()
            && median(&self.reference)
                .is_some_and(|r| a.score > r + REFRESH_SHARE * self.loss.margin)
        {
            let grey = data.grey();
            ran = true;
            let predicted = detection::predicted_box(&self.boxes, &a.fit.state.pose);
            let (factor, lo, hi) = REFRESH_REGION;
            let faces = self.detect(&grey, Some((&predicted, factor, lo, hi)));
            let search = self.settings.refresh_search.clone();
            if let Some(b) = self.fit_detections(&data, &faces, &search, 1)?
                && b.evidence.is_some()
                && b.score < a.score
            {
                attempt = Some(b);
            }
        }
        let tracked_lost = attempt.as_ref().is_some_and(|a| a.evidence.is_none());
        if attempt.is_none() || (tracked_lost && self.settings.reinit_on_loss) {
            let (found, saw) = self.search(&data, &mut ran)?;
            // No face: the detector, where there is one, found none anywhere it looked
            // (without a detector a failed fit cannot tell an absent face from a poor fit).
            saw_face = saw
                || self.detector.is_none()
                || attempt.as_ref().is_some_and(|a| a.detection.is_some());
            if let Some(f) = found
                && (attempt.is_none() || f.evidence.is_some() || better(&f, attempt.as_ref()))
            {
                // A new start: the track's reference level starts again.
                if f.evidence.is_some() {
                    self.reference.clear();
                    self.since_check = 0;
                }
                attempt = Some(f);
            }
        }
        let a = match attempt {
            Some(a) => a,
            None => {
                // Nothing was tried (no detection, no grid search due): the shape where the
                // face was last (or the mean shape in the middle of the frame), unfitted.
                let model = self.fitter.model();
                let full = data.full()?;
                let state = match &self.last_box {
                    Some(b) => detection::start_from_box(model, &self.boxes, b, 1.0),
                    None => {
                        let (w, h) = full.size();
                        let mp = model.shape.mean_pose;
                        self.fitter.mean_state(Pose::new(
                            mp.scale(),
                            mp.angle(),
                            0.5 * w as f64,
                            0.5 * h as f64,
                        ))
                    }
                };
                let fit = self.fitter.result_at(&full, &state)?;
                Attempt {
                    score: f64::INFINITY,
                    limit: self.loss.threshold,
                    evidence: None,
                    source: Source::Nothing,
                    detection: None,
                    fit,
                }
            }
        };
        let status = match a.evidence {
            None => FrameStatus::Lost,
            Some(_) if a.fit.converged => FrameStatus::Converged,
            Some(_) => FrameStatus::NotConverged,
        };
        let reason = match a.evidence {
            Some(_) => None,
            None if !saw_face => Some(LossReason::NoFace),
            None => Some(LossReason::PoorFit),
        };
        if let Some(e) = a.evidence {
            if matches!(e, Evidence::Score | Evidence::Detection) {
                self.reference.push_back(a.score);
                while self.reference.len() > REFERENCE_WINDOW {
                    self.reference.pop_front();
                }
            }
            self.previous = Some(a.fit.state.clone());
            self.last_box = Some(detection::predicted_box(&self.boxes, &a.fit.state.pose));
            self.searches = 0;
        } else {
            self.previous = None;
            self.reference.clear();
        }
        Ok(TrackedFrame {
            status,
            score: a.score,
            limit: a.limit,
            evidence: a.evidence,
            source: a.source,
            reason,
            detection: a.detection,
            detector_ran: ran,
            fit: a.fit,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }
}

/// A frame being tracked, with its full pyramid and grey image made when first asked for.
struct FrameData<'a> {
    frame: &'a Frame,
    model: &'a AamModel,
    full: std::cell::OnceCell<Arc<ImagePyramid>>,
    grey: std::cell::OnceCell<Arc<ImageF32>>,
}

impl<'a> FrameData<'a> {
    fn new(frame: &'a Frame, model: &'a AamModel) -> Self {
        FrameData {
            frame,
            model,
            full: std::cell::OnceCell::new(),
            grey: std::cell::OnceCell::new(),
        }
    }

    /// The frame's pyramid in the model's channels, all levels.
    fn full(&self) -> Result<Arc<ImagePyramid>> {
        if let Some(p) = self.full.get() {
            return Ok(p.clone());
        }
        let p = Arc::new(ImagePyramid::with_channels(
            &self.frame.image,
            self.model.settings.channels,
            self.model.levels.len(),
        )?);
        Ok(self.full.get_or_init(|| p).clone())
    }

    /// The frame in grey, for the detector.
    fn grey(&self) -> Arc<ImageF32> {
        self.grey
            .get_or_init(|| Arc::new(self.frame.image.to_grey()))
            .clone()
    }
}

/// Whether attempt `a` beats `b`: found beats lost, then the lower score.
fn better(a: &Attempt, b: Option<&Attempt>) -> bool {
    match b {
        None => true,
        Some(b) => match (a.evidence.is_some(), b.evidence.is_some()) {
            (true, false) => true,
            (false, true) => false,
            _ => a.score < b.score,
        },
    }
}

/// The frame with the fitted mesh (triangles, green) and landmarks (red) drawn on it.
pub fn draw_overlay(
    image: &FrameImage,
    shape: &Shape3,
    triangulation: &facecap_core::triangulation::Triangulation,
) -> image::RgbImage {
    let mut out = image.to_rgb8();
    let (w, h) = (out.width(), out.height());
    let put = |x: i64, y: i64, c: [u8; 3], out: &mut image::RgbImage| {
        if x >= 0 && y >= 0 && (x as u32) < w && (y as u32) < h {
            out.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    };
    let pts: Vec<(f64, f64)> = shape.points.iter().map(|p| (p.x, p.y)).collect();
    for t in &triangulation.triangles {
        for k in 0..3 {
            let (Some(a), Some(b)) = (pts.get(t[k]), pts.get(t[(k + 1) % 3])) else {
                continue;
            };
            let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).clamp(1, 10_000);
            for i in 0..=n {
                let f = i as f64 / n as f64;
                let x = (a.0 + f * (b.0 - a.0)).round() as i64;
                let y = (a.1 + f * (b.1 - a.1)).round() as i64;
                put(x, y, [40, 200, 40], &mut out);
            }
        }
    }
    for p in &pts {
        if !(p.0.is_finite() && p.1.is_finite()) {
            continue;
        }
        let (x, y) = (p.0.round() as i64, p.1.round() as i64);
        for dy in -1..=1 {
            for dx in -1..=1 {
                put(x + dx, y + dy, [230, 30, 30], &mut out);
            }
        }
    }
    out
}
