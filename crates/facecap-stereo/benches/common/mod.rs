//! The workload of issue 4's benchmarks, shared by `benches/stereo.rs` and the
//! `stereo_timing` example: 34 landmarks on a synthetic pair (a sphere before a wall, seen
//! by the unrectified test rig), matched with 21x21 windows over a 64-pixel disparity range
//! around the true disparities.

use facecap_camera::synthetic::{Scene, unrectified_rig};
use facecap_camera::{Rectification, RectifyOptions, StereoRig};
use facecap_core::imageops::ImageF32;
use facecap_core::shape::{Coordinates, Shape2};
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_stereo::matching::{MatchParams, RectifiedView};
use nalgebra::Vector2;

pub struct Workload {
    pub rig: StereoRig,
    /// The original pair.
    pub left: ImageF32,
    pub right: ImageF32,
    pub rect: Rectification,
    /// The landmarks in the original left image.
    pub landmarks: Vec<Vector2<f64>>,
    /// The whole rectified pair, and the landmarks in it.
    pub rectified_left: ImageF32,
    pub rectified_right: ImageF32,
    pub rectified_landmarks: Vec<Vector2<f64>>,
    pub params: MatchParams,
}

impl Workload {
    pub fn new() -> Workload {
        let rig = unrectified_rig();
        let (left, right) = Scene::sphere_on_wall(550.0).render_pair(&rig);
        let rect = Rectification::compute(&rig, &RectifyOptions::default()).unwrap();
        let landmarks: Vec<Vector2<f64>> = (0..34)
            .map(|k| {
                let t = k as f64 * 0.9;
                Vector2::new(320.0 + 60.0 * t.sin(), 240.0 + 70.0 * (1.7 * t).cos())
            })
            .collect();
        let (rectified_left, rectified_right) = rect_pair(&rig, &rect, &left, &right);
        let rectified_landmarks = landmarks
            .iter()
            .map(|&p| rect.rectify_left_point(&rig, p))
            .collect();
        let params = MatchParams {
            window: 21,
            min_disparity: 70,
            max_disparity: 134,
            ..Default::default()
        };
        Workload {
            rig,
            left,
            right,
            rect,
            landmarks,
            rectified_left,
            rectified_right,
            rectified_landmarks,
            params,
        }
    }

    /// The original pair seen through the rectification (sampled lazily).
    pub fn views(&self) -> (RectifiedView<'_>, RectifiedView<'_>) {
        (
            RectifiedView::left(&self.rig, &self.rect, &self.left),
            RectifiedView::right(&self.rig, &self.rect, &self.right),
        )
    }

    /// The annotator of a whole pair as the batch runs it, with the workload's matching.
    pub fn annotator(&self) -> StereoAnnotator {
        let opts = AnnotateOptions {
            matching: self.params,
            ..Default::default()
        };
        StereoAnnotator::new(self.rig, Some(self.rect), opts).unwrap()
    }

    /// The landmarks as a left shape.
    pub fn shape(&self) -> Shape2 {
        Shape2::from_points(self.landmarks.clone(), Coordinates::Pixels)
    }

    /// Both images rectified whole.
    pub fn rectify_both(&self) -> (ImageF32, ImageF32) {
        rect_pair(&self.rig, &self.rect, &self.left, &self.right)
    }
}

fn rect_pair(
    rig: &StereoRig,
    rect: &Rectification,
    left: &ImageF32,
    right: &ImageF32,
) -> (ImageF32, ImageF32) {
    (
        rect.rectify_left_image(rig, left, 0.0),
        rect.rectify_right_image(rig, right, 0.0),
    )
}
