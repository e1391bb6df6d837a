//! The interactive annotation of one stereo pair (thesis chapter 9's program), without a
//! GUI: the landmarks placed so far, their matches, the user's corrections and the undo
//! history, on top of the matcher and the pipeline the batch tool uses
//! ([`StereoAnnotator`]). A window turns clicks into these calls.
//!
//! - [`PairSession::place`]: a click in the left image places landmark `i` (original left
//!   pixels) and matches it along its epipolar row at once, as the batch tool does;
//! - [`PairSession::move_right`]: a drag of the right point; it stays on the left point's
//!   epipolar row (the rectified row), only the disparity, so the depth, changes, and the
//!   point counts as set by hand;
//! - [`PairSession::rematch`], [`PairSession::rematch_all`], [`PairSession::delete`];
//! - every edit undoes and redoes ([`PairSession::undo`], [`PairSession::redo`]);
//! - [`PairSession::training_shape`] is the `.asf3d` of the placed points: with no
//!   correction it is exactly what `stereo-annotate batch` (without `--fill-from-prior`)
//!   writes from the same left points; [`PairSession::save`] writes the `.asf`, the
//!   `.asf3d` and the matches (`.matches.json`) atomically;
//! - [`PairSession::autosave_json`] / [`PairSession::restore`]: the points and the
//!   history as JSON, for an autosave file offered back after a crash.

use std::borrow::Cow;
use std::path::Path;

use facecap_core::imageops::ImageF32;
use facecap_core::shape::{Coordinates, Shape2, Shape3};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::annotate::{AnnotateError, StereoAnnotator};
use crate::matching::{MatchStatus, Matcher, PointMatch, RectifiedView};

/// A placed landmark.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placed {
    /// Where it was placed in the original left image (pixels).
    pub left_pixel: Vector2<f64>,
    /// Its match (rectified left point, disparity, confidence, status).
    pub matched: PointMatch,
    /// Whether the right point was set by hand ([`PairSession::move_right`]).
    pub manual: bool,
}

/// One edit: per landmark changed, before and after.
type Edit = Vec<(usize, Option<Placed>, Option<Placed>)>;

/// What an autosave holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Saved {
    format: String,
    points: Vec<Option<Placed>>,
    undo: Vec<Edit>,
    redo: Vec<Edit>,
}

const AUTOSAVE_FORMAT: &str = "facecap-annotation-session 1";
const MATCHES_FORMAT: &str = "facecap-stereo-matches 1";

/// Errors of a session.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Annotate(#[from] AnnotateError),
    #[error("landmark {0} out of range ({1} landmarks)")]
    Landmark(usize, usize),
    #[error("landmark {0} is not placed")]
    NotPlaced(usize),
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Io(#[from] facecap_core::fsutil::FileError),
    #[error(transparent)]
    Shape(#[from] facecap_core::formats::FormatError),
}

impl<'a> From<&'a StereoAnnotator> for Cow<'a, StereoAnnotator> {
    fn from(a: &'a StereoAnnotator) -> Self {
        Cow::Borrowed(a)
    }
}

impl From<StereoAnnotator> for Cow<'_, StereoAnnotator> {
    fn from(a: StereoAnnotator) -> Self {
        Cow::Owned(a)
    }
}

/// The annotation of one pair.
#[derive(Debug, Clone)]
pub struct PairSession<'a> {
    /// Borrowed (a batch of sessions on one rig) or owned (a window's session).
    annotator: Cow<'a, StereoAnnotator>,
    left: ImageF32,
    right: ImageF32,
    points: Vec<Option<Placed>>,
    undo: Vec<Edit>,
    redo: Vec<Edit>,
    /// Per-point path, type and connectivity written into the files (the scheme's
    /// outline, or an existing annotation's); default: one path in index order.
    info: Option<Vec<facecap_core::shape::PointInfo>>,
}

impl<'a> PairSession<'a> {
    /// A session for `landmarks` points on a pair of the annotator's rig (sizes checked).
    pub fn new(
        annotator: impl Into<Cow<'a, StereoAnnotator>>,
        left: ImageF32,
        right: ImageF32,
        landmarks: usize,
    ) -> Result<Self, SessionError> {
        let annotator = annotator.into();
        annotator.check_size(&left)?;
        annotator.check_size(&right)?;
        Ok(PairSession {
            annotator,
            left,
            right,
            points: vec![None; landmarks],
            undo: Vec::new(),
            redo: Vec::new(),
            info: None,
        })
    }

    /// Writes `template`'s per-point path, type and connectivity into the files (as the
    /// batch tool keeps those of the annotation it reads).
    pub fn set_outline(&mut self, template: &Shape2) -> Result<(), SessionError> {
        if template.info.len() != self.points.len() {
            return Err(SessionError::Invalid(format!(
                "the outline has {} points, the session {}",
                template.info.len(),
                self.points.len()
            )));
        }
        self.info = Some(template.info.clone());
        Ok(())
    }

    /// Per landmark, its placement.
    pub fn points(&self) -> &[Option<Placed>] {
        &self.points
    }

    fn check(&self, i: usize) -> Result<(), SessionError> {
        if i >= self.points.len() {
            return Err(SessionError::Landmark(i, self.points.len()));
        }
        Ok(())
    }

    /// The left and right images (original, grey).
    pub fn images(&self) -> (&ImageF32, &ImageF32) {
        (&self.left, &self.right)
    }

    /// The placements of landmarks at left pixels (original image), each matched along
    /// its row by one matcher, as the edit that makes them (positions checked first).
    fn placements(&self, points: &[(usize, Vector2<f64>)]) -> Result<Edit, SessionError> {
        for &(i, p) in points {
            self.check(i)?;
            if !p.iter().all(|c| c.is_finite()) {
                return Err(SessionError::Invalid(format!(
                    "landmark {i}: position {p:?} is not finite"
                )));
            }
        }
        let (rig, rect) = (&self.annotator.rig, &self.annotator.rectification);
        let lv = RectifiedView::left(rig, rect, &self.left);
        let rv = RectifiedView::right(rig, rect, &self.right);
        let matcher = Matcher::new(&lv, &rv, self.annotator.options.matching);
        Ok(points
            .iter()
            .map(|&(i, p)| {
                let placed = Placed {
                    left_pixel: p,
                    matched: matcher.match_point(rect.rectify_left_point(rig, p)),
                    manual: false,
                };
                (i, self.points[i], Some(placed))
            })
            .collect())
    }

    fn apply(&mut self, edit: Edit) {
        for &(i, _, after) in &edit {
            self.points[i] = after;
        }
        self.undo.push(edit);
        self.redo.clear();
    }

    /// Places landmark `i` at `left_pixel` (original left image) and matches it.
    pub fn place(&mut self, i: usize, left_pixel: Vector2<f64>) -> Result<Placed, SessionError> {
        let edit = self.placements(&[(i, left_pixel)])?;
        let placed = edit[0].2.ok_or(SessionError::NotPlaced(i))?;
        self.apply(edit);
        Ok(placed)
    }

    /// Places several landmarks (original left pixels) and matches them, as one edit (a
    /// group moved together, a pair started from another's points).
    pub fn place_many(&mut self, points: &[(usize, Vector2<f64>)]) -> Result<(), SessionError> {
        let edit = self.placements(points)?;
        if !edit.is_empty() {
            self.apply(edit);
        }
        Ok(())
    }

    /// Sets landmark `i`'s right point by hand from a point of the original right image:
    /// it is put on the left point's epipolar row, and only its disparity (so its depth)
    /// changes.
    pub fn move_right(
        &mut self,
        i: usize,
        right_pixel: Vector2<f64>,
    ) -> Result<Placed, SessionError> {
        self.check(i)?;
        let before = self.points[i].ok_or(SessionError::NotPlaced(i))?;
        let (rig, rect) = (&self.annotator.rig, &self.annotator.rectification);
        let r = rect.rectify_right_point(rig, right_pixel);
        let disparity = before.matched.left.x - r.x;
        if !disparity.is_finite() {
            return Err(SessionError::Invalid(format!(
                "landmark {i}: right position {right_pixel:?} is not finite"
            )));
        }
        let mut m = before.matched;
        m.disparity = disparity;
        m.status = MatchStatus::Accepted;
        let p = Placed {
            manual: true,
            matched: m,
            ..before
        };
        self.apply(vec![(i, Some(before), Some(p))]);
        Ok(p)
    }

    /// Matches landmark `i` again (a hand-set right point is dropped).
    pub fn rematch(&mut self, i: usize) -> Result<Placed, SessionError> {
        self.check(i)?;
        let before = self.points[i].ok_or(SessionError::NotPlaced(i))?;
        self.place(i, before.left_pixel)
    }

    /// Matches every placed landmark again, as one edit.
    pub fn rematch_all(&mut self) {
        let placed: Vec<(usize, Vector2<f64>)> = self
            .points
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.map(|p| (i, p.left_pixel)))
            .collect();
        // Placed points are in range and finite, so this cannot fail.
        if let Ok(edit) = self.placements(&placed)
            && !edit.is_empty()
        {
            self.apply(edit);
        }
    }

    /// Removes landmark `i`.
    pub fn delete(&mut self, i: usize) -> Result<(), SessionError> {
        self.check(i)?;
        if self.points[i].is_some() {
            self.apply(vec![(i, self.points[i], None)]);
        }
        Ok(())
    }

    /// Undoes the last edit; false when there is none.
    pub fn undo(&mut self) -> bool {
        let Some(e) = self.undo.pop() else {
            return false;
        };
        for &(i, before, _) in &e {
            self.points[i] = before;
        }
        self.redo.push(e);
        true
    }

    /// Redoes the last undone edit; false when there is none.
    pub fn redo(&mut self) -> bool {
        let Some(e) = self.redo.pop() else {
            return false;
        };
        for &(i, _, after) in &e {
            self.points[i] = after;
        }
        self.undo.push(e);
        true
    }

    /// Whether landmark `i`'s point goes into the shape: accepted, set by hand, or
    /// low-confidence where the options use those (the batch tool's rule).
    pub fn is_usable(&self, i: usize) -> bool {
        self.points.get(i).copied().flatten().is_some_and(|p| {
            p.manual
                || p.matched.is_accepted()
                || (self.annotator.options.use_low_confidence
                    && p.matched.status == MatchStatus::LowConfidence)
        }) && self.point_mm(i).is_some()
    }

    /// Landmark `i`'s 3D point (mm, rectified left camera frame), when matched and in
    /// front of the rig.
    pub fn point_mm(&self, i: usize) -> Option<Vector3<f64>> {
        let p = self.points.get(i).copied().flatten()?;
        let m = p.matched;
        if !m.disparity.is_finite() {
            return None;
        }
        self.annotator
            .rectification
            .reproject(m.left.x, m.left.y, m.disparity)
            .filter(|q| q.z > 0.0)
    }

    /// Landmark `i`'s point in the original right image, when matched.
    pub fn right_pixel(&self, i: usize) -> Option<Vector2<f64>> {
        let p = self.points.get(i).copied().flatten()?;
        p.matched.disparity.is_finite().then(|| {
            self.annotator
                .rectification
                .unrectify_right_point(&self.annotator.rig, p.matched.right())
        })
    }

    /// The left landmarks (pixels), once every one is placed.
    pub fn left_shape(&self) -> Result<Shape2, SessionError> {
        let pts: Vec<Vector2<f64>> = self
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| p.map(|p| p.left_pixel).ok_or(SessionError::NotPlaced(i)))
            .collect::<Result<_, _>>()?;
        let mut s = Shape2::from_points(pts, Coordinates::Pixels);
        if let Some(info) = &self.info {
            s.info = info.clone();
        }
        Ok(s)
    }

    /// The `.asf3d` training shape (the aspect-ratio step on the placed points), once
    /// every landmark is placed and usable.
    pub fn training_shape(&self) -> Result<Shape3, SessionError> {
        let px = self.left_shape()?;
        let mut pts = Vec::with_capacity(self.points.len());
        let mut bad = Vec::new();
        for i in 0..self.points.len() {
            match (self.is_usable(i), self.point_mm(i)) {
                (true, Some(p)) => pts.push(p),
                _ => bad.push((
                    i,
                    self.points[i].map_or(MatchStatus::OutOfImage, |p| p.matched.status),
                )),
            }
        }
        if !bad.is_empty() {
            return Err(AnnotateError::Rejected(bad).into());
        }
        let s = self.annotator.rig.image_size;
        Ok(
            facecap_core::aspect::training_shape(&px, &pts, s.width, s.height)
                .map_err(AnnotateError::from)?,
        )
    }

    /// Writes `<stem>.asf` (the left landmarks, relative, host image `left_image`),
    /// `<stem>.asf3d` (the training shape, host image relative to its folder, as the batch
    /// tool writes it) and `<stem>.matches.json` (per landmark its match, confidence and
    /// whether it was set by hand) into `dir`, all three or none.
    pub fn save(&self, dir: &Path, stem: &str, left_image: &Path) -> Result<(), SessionError> {
        let mut s3 = self.training_shape()?;
        let s = self.annotator.rig.image_size;
        let mut s2 = self
            .left_shape()?
            .to_relative(s.width, s.height)
            .map_err(|e| SessionError::Invalid(e.to_string()))?;
        s2.host_image = Some(crate::batch::host_image_relative_to(dir, left_image));
        s3.host_image = Some(crate::batch::host_image_relative_to(dir, left_image));
        let matches = serde_json::json!({
            "format": MATCHES_FORMAT,
            "points": self.points,
        });
        let s2 = s2
            .lift(None)
            .map_err(|e| SessionError::Invalid(e.to_string()))?;
        // Every text made before any file is written, and the three written as one
        // (`write_atomic_all`): a shape that cannot be made or a file that cannot be
        // written leaves all three as they were.
        let files = [
            (
                dir.join(format!("{stem}.asf3d")),
                facecap_core::formats::format_shape(&dir.join(format!("{stem}.asf3d")), &s3)?,
            ),
            (
                dir.join(format!("{stem}.asf")),
                facecap_core::formats::format_shape(&dir.join(format!("{stem}.asf")), &s2)?,
            ),
            (
                dir.join(format!("{stem}.matches.json")),
                format!("{matches:#}\n"),
            ),
        ];
        let all: Vec<(&Path, &[u8])> = files
            .iter()
            .map(|(p, t)| (p.as_path(), t.as_bytes()))
            .collect();
        facecap_core::fsutil::write_atomic_all(&all)
            .map_err(facecap_core::fsutil::FileError::at(dir))?;
        Ok(())
    }

    /// The placements a `.matches.json` ([`PairSession::save`]) holds.
    pub fn read_matches(json: &str, landmarks: usize) -> Result<Vec<Option<Placed>>, SessionError> {
        #[derive(Deserialize)]
        struct Matches {
            format: String,
            points: Vec<Option<Placed>>,
        }
        let m: Matches = serde_json::from_str(json)
            .map_err(|e| SessionError::Invalid(format!("not a matches file: {e}")))?;
        if m.format != MATCHES_FORMAT {
            return Err(SessionError::Invalid(format!(
                "matches format '{}', expected '{MATCHES_FORMAT}'",
                m.format
            )));
        }
        if m.points.len() != landmarks {
            return Err(SessionError::Invalid(format!(
                "{} points, the scheme has {landmarks}",
                m.points.len()
            )));
        }
        let finite = |p: &Placed| {
            p.left_pixel.iter().all(|c| c.is_finite())
                && p.matched.left.iter().all(|c| c.is_finite())
        };
        if !m.points.iter().flatten().all(finite) {
            return Err(SessionError::Invalid("a point is not finite".into()));
        }
        Ok(m.points)
    }

    /// Sets every placement at once without history (a saved pair reopened).
    pub fn with_points(mut self, points: Vec<Option<Placed>>) -> Result<Self, SessionError> {
        if points.len() != self.points.len() {
            return Err(SessionError::Invalid(format!(
                "{} points, the session has {}",
                points.len(),
                self.points.len()
            )));
        }
        self.points = points;
        self.undo.clear();
        self.redo.clear();
        Ok(self)
    }

    /// The points and the undo history as JSON (an autosave).
    pub fn autosave_json(&self) -> String {
        serde_json::to_string(&Saved {
            format: AUTOSAVE_FORMAT.into(),
            points: self.points.clone(),
            undo: self.undo.clone(),
            redo: self.redo.clone(),
        })
        .unwrap_or_default()
    }

    /// A session restored from [`PairSession::autosave_json`]'s text (for the same pair;
    /// the outline, [`PairSession::set_outline`], is set again by the caller).
    pub fn restore(
        annotator: impl Into<Cow<'a, StereoAnnotator>>,
        left: ImageF32,
        right: ImageF32,
        json: &str,
    ) -> Result<Self, SessionError> {
        let saved: Saved = serde_json::from_str(json)
            .map_err(|e| SessionError::Invalid(format!("not an annotation autosave: {e}")))?;
        if saved.format != AUTOSAVE_FORMAT {
            return Err(SessionError::Invalid(format!(
                "autosave format '{}', expected '{AUTOSAVE_FORMAT}'",
                saved.format
            )));
        }
        let n = saved.points.len();
        let in_range = |e: &Edit| e.iter().all(|(i, _, _)| *i < n);
        if !saved.undo.iter().all(in_range) || !saved.redo.iter().all(in_range) {
            return Err(SessionError::Invalid(
                "autosave history names a landmark out of range".into(),
            ));
        }
        let mut s = PairSession::new(annotator, left, right, n)?;
        s.points = saved.points;
        s.undo = saved.undo;
        s.redo = saved.redo;
        Ok(s)
    }
}
