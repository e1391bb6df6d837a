//! The stereo annotation pipeline for one stereo pair (thesis chapter 9): left landmarks
//! (pixels of the original left image) -> rectified -> matched along their rows in the
//! rectified right image -> reprojected through Q (mm, rectified left camera frame) ->
//! the `.asf3d` training shape by the aspect-ratio step.
//!
//! ```
//! use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
//! use facecap_camera::synthetic::{Scene, unrectified_rig};
//! use nalgebra::Vector2;
//!
//! let rig = unrectified_rig();
//! let scene = Scene::plane(600.0);
//! let (left, right) = scene.render_pair(&rig);
//! let annotator = StereoAnnotator::new(rig, None, AnnotateOptions::for_depths(500.0, 800.0)).unwrap();
//! let result = annotator.annotate(&left, &right, &[Vector2::new(300.0, 250.0)]);
//! let p = result.points[0].point_mm.unwrap();
//! assert!((p.z - 600.0).abs() < 5.0);
//! ```

use facecap_core::shape::{Coordinates, Shape2, Shape3};
use nalgebra::{Vector2, Vector3};

use crate::matching::{MatchParams, MatchStatus, Matcher, PointMatch, RectifiedView};
use facecap_camera::rectify::{Rectification, RectifyError, RectifyOptions};
use facecap_camera::rig::StereoRig;
use facecap_core::aspect::{AspectError, training_shape};
use facecap_core::imageops::ImageF32;

/// Options of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AnnotateOptions {
    /// Matching parameters (window, disparity range, confidence threshold, cost).
    pub matching: MatchParams,
    /// When set, the disparity range is derived from this depth range (mm, near, far),
    /// overriding `matching.min_disparity` and `max_disparity`.
    pub depth_range: Option<(f64, f64)>,
    /// Rectification options (when the rectification is computed, not given).
    pub rectify: RectifyOptions,
    /// Use points whose only fault is a confidence below the threshold (they are still
    /// reported as [`MatchStatus::LowConfidence`], and the batch tool warns about each).
    pub use_low_confidence: bool,
}

impl AnnotateOptions {
    /// Default options searching the disparities of depths `near..far` (mm).
    pub fn for_depths(near: f64, far: f64) -> Self {
        AnnotateOptions {
            depth_range: Some((near, far)),
            ..Default::default()
        }
    }
}

/// The result for one landmark.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PointResult {
    /// The landmark in the original left image (pixels).
    pub left_pixel: Vector2<f64>,
    /// The match (its `left` is the landmark in the rectified left image).
    pub matched: PointMatch,
    /// The conjugate point in the original right image (pixels), when matched.
    pub right_pixel: Option<Vector2<f64>>,
    /// The reprojected point (mm, rectified left camera frame), when matched and in front.
    pub point_mm: Option<Vector3<f64>>,
    /// Whether the point is used: accepted, or low-confidence with
    /// [`AnnotateOptions::use_low_confidence`].
    pub used: bool,
}

impl PointResult {
    /// True when the point is used (see [`PointResult::used`]) and reprojected.
    pub fn is_usable(&self) -> bool {
        self.used && self.point_mm.is_some()
    }
}

/// The result for one stereo pair.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PairResult {
    pub points: Vec<PointResult>,
}

impl PairResult {
    /// Indices of the landmarks that are not usable, with their status.
    pub fn rejected(&self) -> Vec<(usize, MatchStatus)> {
        self.points
            .iter()
            .enumerate()
            .filter(|(_, p)| !p.is_usable())
            .map(|(i, p)| (i, p.matched.status))
            .collect()
    }

    /// The 3D points (mm), if every landmark is usable.
    pub fn points_mm(&self) -> Option<Vec<Vector3<f64>>> {
        self.points
            .iter()
            .map(|p| p.point_mm.filter(|_| p.is_usable()))
            .collect()
    }
}

/// Errors of the pipeline.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnnotateError {
    #[error(transparent)]
    Rectify(#[from] RectifyError),
    #[error("image is {found_w}x{found_h}, the calibration is for {w}x{h}")]
    ImageSize {
        w: u32,
        h: u32,
        found_w: u32,
        found_h: u32,
    },
    #[error("{} landmark(s) not matched: {}", .0.len(), describe(.0))]
    Rejected(Vec<(usize, MatchStatus)>),
    #[error(transparent)]
    Aspect(#[from] AspectError),
}

fn describe(r: &[(usize, MatchStatus)]) -> String {
    r.iter()
        .map(|(i, s)| format!("#{i} {s:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The pipeline for one rig: rectification computed once, pairs annotated many times.
#[derive(Debug, Clone)]
pub struct StereoAnnotator {
    pub rig: StereoRig,
    pub rectification: Rectification,
    pub options: AnnotateOptions,
}

impl StereoAnnotator {
    /// A pipeline for `rig`, with the given rectification (e.g. from the calibration
    /// file) or one computed by [`Rectification::compute`].
    pub fn new(
        rig: StereoRig,
        rectification: Option<Rectification>,
        mut options: AnnotateOptions,
    ) -> Result<Self, AnnotateError> {
        let rectification = match rectification {
            Some(r) => r,
            None => Rectification::compute(&rig, &options.rectify)?,
        };
        if let Some((near, far)) = options.depth_range {
            options.matching = options
                .matching
                .with_depth_range(&rectification, near, far, 2);
        }
        Ok(StereoAnnotator {
            rig,
            rectification,
            options,
        })
    }

    /// Checks that an image has the calibrated size.
    pub fn check_size(&self, img: &ImageF32) -> Result<(), AnnotateError> {
        let s = self.rig.image_size;
        if (img.width(), img.height()) != (s.width as usize, s.height as usize) {
            return Err(AnnotateError::ImageSize {
                w: s.width,
                h: s.height,
                found_w: img.width() as u32,
                found_h: img.height() as u32,
            });
        }
        Ok(())
    }

    /// Matches and reprojects left landmarks (pixels of the original left image). Only the
    /// pixels the matching windows need are rectified.
    pub fn annotate(
        &self,
        left: &ImageF32,
        right: &ImageF32,
        landmarks: &[Vector2<f64>],
    ) -> PairResult {
        let (rig, rect) = (&self.rig, &self.rectification);
        let lv = RectifiedView::left(rig, rect, left);
        let rv = RectifiedView::right(rig, rect, right);
        let matcher = Matcher::new(&lv, &rv, self.options.matching);
        let rectified: Vec<Vector2<f64>> = landmarks
            .iter()
            .map(|&p| rect.rectify_left_point(rig, p))
            .collect();
        let matches = matcher.match_points(&rectified);
        let points = landmarks
            .iter()
            .zip(matches)
            .map(|(&left_pixel, m)| {
                let ok = m.disparity.is_finite();
                let point_mm = if ok {
                    rect.reproject(m.left.x, m.left.y, m.disparity)
                        .filter(|p| p.z > 0.0)
                } else {
                    None
                };
                let used = m.is_accepted()
                    || (self.options.use_low_confidence && m.status == MatchStatus::LowConfidence);
                PointResult {
                    left_pixel,
                    matched: m,
                    right_pixel: ok.then(|| rect.unrectify_right_point(rig, m.right())),
                    point_mm,
                    used,
                }
            })
            .collect();
        PairResult { points }
    }

    /// The whole pair: annotation (any coordinates) -> `.asf3d` training shape, and the
    /// per-point results. Fails, naming the landmarks, when any is not usable.
    pub fn training_shape(
        &self,
        left: &ImageF32,
        right: &ImageF32,
        annotation: &Shape2,
    ) -> Result<(Shape3, PairResult), AnnotateError> {
        self.check_size(left)?;
        self.check_size(right)?;
        let s = self.rig.image_size;
        let px = annotation
            .to_pixels(s.width, s.height)
            .map_err(|e| AspectError::Shape(e.to_string()))?;
        let result = self.annotate(left, right, &px.points);
        let Some(pts) = result.points_mm() else {
            return Err(AnnotateError::Rejected(result.rejected()));
        };
        let shape = training_shape(&px, &pts, s.width, s.height)?;
        debug_assert_eq!(shape.coordinates, Coordinates::Relative);
        Ok((shape, result))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use facecap_camera::synthetic::{Scene, rectified_rig, unrectified_rig};

    #[test]
    fn sphere_landmarks_reproject_to_the_surface() {
        for (name, rig) in [
            ("rectified", rectified_rig()),
            ("unrectified", unrectified_rig()),
        ] {
            let scene = Scene::sphere_on_wall(550.0);
            let (l, r) = scene.render_pair(&rig);
            let a =
                StereoAnnotator::new(rig, None, AnnotateOptions::for_depths(450.0, 900.0)).unwrap();
            let mut pts = Vec::new();
            for k in 0..34 {
                let t = k as f64 * 0.9;
                pts.push(Vector2::new(
                    320.0 + 60.0 * t.sin(),
                    240.0 + 70.0 * (1.7 * t).cos(),
                ));
            }
            let res = a.annotate(&l, &r, &pts);
            let mut err = 0.0;
            let mut n = 0;
            for p in &res.points {
                if !p.is_usable() {
                    continue;
                }
                let truth = scene.point_at_left_pixel(&rig, p.left_pixel).unwrap();
                err += (a.rectification.r1.transpose() * p.point_mm.unwrap() - truth).norm();
                n += 1;
            }
            let mean = err / n as f64;
            eprintln!("{name}: {n}/34 usable, mean 3D error {mean:.3} mm");
            assert!(n >= 30, "{name}: {n}");
            assert!(mean < 2.0, "{name}: {mean}");
        }
    }

    #[test]
    fn training_shape_of_a_plane() {
        let rig = unrectified_rig();
        let (l, r) = Scene::plane(600.0).render_pair(&rig);
        let a = StereoAnnotator::new(rig, None, AnnotateOptions::for_depths(500.0, 800.0)).unwrap();
        let ann = Shape2::from_points(
            vec![
                Vector2::new(250.0, 200.0),
                Vector2::new(400.0, 210.0),
                Vector2::new(320.0, 320.0),
                Vector2::new(260.0, 300.0),
            ],
            Coordinates::Pixels,
        );
        let (s, res) = a.training_shape(&l, &r, &ann).unwrap();
        assert_eq!(res.points.len(), 4);
        assert!(s.z().iter().all(|z| z.abs() < 2.0), "{:?}", s.z());
        assert!((s.points[0].x - 250.0 / 640.0).abs() < 1e-12);
        let small = ImageF32::new(10, 10);
        assert!(matches!(
            a.training_shape(&small, &r, &ann),
            Err(AnnotateError::ImageSize { .. })
        ));
    }
}
