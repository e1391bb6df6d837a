//! Views of a frame at the model's face size.
//!
//! A texture model learns faces at the size they had in its training images. A face
//! much smaller or larger than that is fitted on a *view*: the region of the frame
//! around it scaled so that the face has the training size (enlarged by bilinear
//! interpolation, shrunk by averaging,
//! [`facecap_core::imageops::ImageF32::scaled_region`]); the fit's pose and shape are
//! mapped back to the frame. On face-synth faces over clutter a model built from
//! 220-pixel faces fits 80-pixel faces from their truth to under 0.05 of the eye-corner
//! distance in 90% of the frames on a view, against 55% in the frame itself
//! (BENCHMARKS.md).

use std::sync::Arc;

use facecap_core::imageops::scale_point;
use nalgebra::{Vector2, Vector3};

use crate::detection::FaceBox;
use crate::error::{AamError, Result};
use crate::fit::{FitResult, FitState};
use crate::model::{AamModel, Pose};
use crate::pyramid::ImagePyramid;
use facecap_core::frame_image::FrameImage;

/// A pyramid to fit on and where it sits in the frame: view position
/// `factor (p - origin) + (factor - 1) / 2` for frame position `p`.
#[derive(Debug, Clone)]
pub struct FitView {
    /// The pyramid of the view, in the model's channels.
    pub pyramid: Arc<ImagePyramid>,
    /// View pixels per frame pixel.
    pub factor: f64,
    /// The frame position of the view's region corner.
    pub origin: Vector2<f64>,
}

impl FitView {
    /// The frame itself.
    pub fn whole(pyramid: Arc<ImagePyramid>) -> Self {
        FitView {
            pyramid,
            factor: 1.0,
            origin: Vector2::zeros(),
        }
    }

    /// The region around a face at `pose` (three face sizes wide), scaled by `factor`.
    pub fn around(image: &FrameImage, model: &AamModel, pose: &Pose, factor: f64) -> Result<Self> {
        let s = pose.scale();
        let size = s * model.shape.extent[0].max(model.shape.extent[1]);
        if !(size.is_finite() && size > 0.0 && factor.is_finite() && factor > 0.0) {
            return Err(AamError::Fit(format!(
                "no view for a face of size {size} at factor {factor}"
            )));
        }
        let half = 1.5 * size;
        let origin = Vector2::new((pose.tx - half).floor(), (pose.ty - half).floor());
        let side = (2.0 * half).ceil();
        let img = image
            .scaled_region([origin.x, origin.y, side, side], factor)
            .ok_or_else(|| {
                AamError::Fit(format!("cannot scale a {side}-pixel region by {factor}"))
            })?;
        let pyramid =
            ImagePyramid::with_channels(&img, model.settings.channels, model.levels.len())?;
        Ok(FitView {
            pyramid: Arc::new(pyramid),
            factor,
            origin,
        })
    }

    fn offset(&self) -> f64 {
        0.5 * (self.factor - 1.0)
    }

    /// A frame pose in the view.
    pub fn pose_in(&self, p: &Pose) -> Pose {
        let t = scale_point(Vector2::new(p.tx, p.ty), self.origin, self.factor);
        Pose {
            a: p.a * self.factor,
            b: p.b * self.factor,
            tx: t.x,
            ty: t.y,
        }
    }

    /// A view pose in the frame.
    pub fn pose_out(&self, p: &Pose) -> Pose {
        let k = self.factor;
        Pose {
            a: p.a / k,
            b: p.b / k,
            tx: (p.tx - self.offset()) / k + self.origin.x,
            ty: (p.ty - self.offset()) / k + self.origin.y,
        }
    }

    /// A frame state in the view.
    pub fn state_in(&self, s: &FitState) -> FitState {
        FitState {
            b_s: s.b_s.clone(),
            pose: self.pose_in(&s.pose),
        }
    }

    /// A frame box in the view.
    pub fn box_in(&self, b: &FaceBox) -> FaceBox {
        let c = scale_point(Vector2::new(b.x, b.y), self.origin, self.factor);
        FaceBox {
            x: c.x,
            y: c.y,
            width: b.width * self.factor,
            height: b.height * self.factor,
            score: b.score,
        }
    }

    /// A fit on the view in frame pixels (pose and shape; z scales with x and y).
    pub fn result_out(&self, mut r: FitResult) -> FitResult {
        if self.factor == 1.0 && self.origin == Vector2::zeros() {
            return r;
        }
        let k = self.factor;
        r.state.pose = self.pose_out(&r.state.pose);
        for p in &mut r.shape.points {
            *p = Vector3::new(
                (p.x - self.offset()) / k + self.origin.x,
                (p.y - self.offset()) / k + self.origin.y,
                p.z / k,
            );
        }
        r
    }
}

/// The factor that brings a face at `pose` to the model's training face size (its mean
/// training pose scale), when the two differ by more than `beyond` times; `None` when
/// the frame itself will do.
pub fn view_factor(model: &AamModel, pose: &Pose, beyond: f64) -> Option<f64> {
    let k = model.shape.mean_pose.scale() / pose.scale();
    (k.is_finite() && k > 0.0 && (k > beyond || k * beyond < 1.0)).then_some(k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_and_boxes_map_in_and_out() {
        let v = FitView {
            pyramid: Arc::new(
                ImagePyramid::grey(facecap_core::imageops::ImageF32::new(8, 8), 1).unwrap(),
            ),
            factor: 2.5,
            origin: Vector2::new(30.0, 40.0),
        };
        let p = Pose::new(1.7, 0.2, 100.0, 80.0);
        let q = v.pose_out(&v.pose_in(&p));
        assert!(
            (q.a - p.a).abs() < 1e-12 && (q.tx - p.tx).abs() < 1e-9 && (q.ty - p.ty).abs() < 1e-9
        );
        // A reference point maps like an image point.
        let frame_pt = p.apply(3.0, -2.0);
        let view_pt = v.pose_in(&p).apply(3.0, -2.0);
        let want = scale_point(frame_pt, v.origin, v.factor);
        assert!((view_pt - want).norm() < 1e-9);
        let b = FaceBox {
            x: 50.0,
            y: 60.0,
            width: 20.0,
            height: 20.0,
            score: 1.0,
        };
        let bv = v.box_in(&b);
        let c = scale_point(Vector2::new(60.0, 70.0), v.origin, v.factor);
        assert!((bv.centre().0 - c.x).abs() < 1e-9 && (bv.centre().1 - c.y).abs() < 1e-9);
        assert!((bv.width - 50.0).abs() < 1e-12);
    }
}
