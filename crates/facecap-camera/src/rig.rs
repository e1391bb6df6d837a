//! A calibrated stereo pair.

use nalgebra::{Matrix3, Matrix3x4, Vector2, Vector3};

use crate::camera::{Camera, Pose};

/// Image size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct ImageSize {
    pub width: u32,
    pub height: u32,
}

impl ImageSize {
    pub fn new(width: u32, height: u32) -> Self {
        ImageSize { width, height }
    }
}

/// Two calibrated cameras and the rigid motion between them (OpenCV's convention).
///
/// `rotation` (R) and `translation` (T, millimetres) take a point from the left camera's
/// frame to the right camera's: `X_right = R X_left + T`. For the usual rig with the
/// right camera to the right of the left one, `T.x` is negative (about minus the
/// baseline). The left camera's frame is the rig's reference frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StereoRig {
    pub left: Camera,
    pub right: Camera,
    /// R: left camera frame to right camera frame.
    pub rotation: Matrix3<f64>,
    /// T in millimetres: left camera frame to right camera frame.
    pub translation: Vector3<f64>,
    /// Size of the images of both cameras.
    pub image_size: ImageSize,
}

impl StereoRig {
    /// The pose of the right camera relative to the left (`X_right = R X_left + T`).
    pub fn right_pose(&self) -> Pose {
        Pose {
            rotation: self.rotation,
            translation: self.translation,
        }
    }

    /// The distance between the optical centres (|T|), in millimetres.
    pub fn baseline(&self) -> f64 {
        self.translation.norm()
    }

    /// The right camera's optical centre in the left camera's frame (`-Rᵀ T`).
    pub fn right_centre(&self) -> Vector3<f64> {
        -(self.rotation.transpose() * self.translation)
    }

    /// The left camera's projection matrix for distortion-free pixels, `K1 [I | 0]`.
    pub fn left_projection(&self) -> Matrix3x4<f64> {
        let mut rt = Matrix3x4::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        self.left.k() * rt
    }

    /// The right camera's projection matrix for distortion-free pixels, `K2 [R | T]`.
    pub fn right_projection(&self) -> Matrix3x4<f64> {
        let mut rt = Matrix3x4::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        rt.set_column(3, &self.translation);
        self.right.k() * rt
    }

    /// The essential matrix `E = [T]x R` (`x_rᵀ E x_l = 0` for normalised points).
    pub fn essential(&self) -> Matrix3<f64> {
        self.translation.cross_matrix() * self.rotation
    }

    /// The fundamental matrix `F = K2⁻ᵀ E K1⁻¹` (for undistorted pixels).
    pub fn fundamental(&self) -> Matrix3<f64> {
        let k1i = self.left.k().try_inverse().unwrap_or_else(Matrix3::zeros);
        let k2i = self.right.k().try_inverse().unwrap_or_else(Matrix3::zeros);
        k2i.transpose() * self.essential() * k1i
    }

    /// Pixels (through the lenses) of a point given in the left camera's frame, in the
    /// left and the right image. `None` for a camera the point is not in front of.
    pub fn project(&self, x: &Vector3<f64>) -> (Option<Vector2<f64>>, Option<Vector2<f64>>) {
        (
            self.left.project(x),
            self.right.project_from(&self.right_pose(), x),
        )
    }

    /// Checks that the rig's numbers are usable: valid intrinsics, finite distortion, an
    /// orthonormal R with determinant 1, a non-zero finite T and a non-empty image size.
    pub fn validate(&self) -> Result<(), RigInvalid> {
        if self.image_size.width == 0 || self.image_size.height == 0 {
            return Err(RigInvalid::ImageSize {
                width: self.image_size.width,
                height: self.image_size.height,
            });
        }
        let (w, h) = (self.image_size.width as f64, self.image_size.height as f64);
        for (name, c) in [("left", &self.left), ("right", &self.right)] {
            if !c.intrinsics.is_valid() {
                return Err(RigInvalid::Intrinsics {
                    camera: name,
                    intrinsics: format!("{:?}", c.intrinsics),
                });
            }
            // A camera's numbers that no lens gives: checked here once, rather than every
            // landmark failing on its own later.
            let k = &c.intrinsics;
            let longest = w.max(h);
            if k.fx > 1000.0 * longest || k.fy > 1000.0 * longest {
                return Err(RigInvalid::Implausible {
                    camera: name,
                    what: format!(
                        "focal length {} x {} pixels is over 1000 times the image's {longest} pixels",
                        k.fx, k.fy
                    ),
                });
            }
            if !(-w..=2.0 * w).contains(&k.cx) || !(-h..=2.0 * h).contains(&k.cy) {
                return Err(RigInvalid::Implausible {
                    camera: name,
                    what: format!(
                        "principal point ({}, {}) is more than an image size outside the {w}x{h} image",
                        k.cx, k.cy
                    ),
                });
            }
            if !c.distortion.to_array().iter().all(|v| v.is_finite()) {
                return Err(RigInvalid::Distortion { camera: name });
            }
        }
        let r = &self.rotation;
        if !r.iter().all(|v| v.is_finite())
            || (r.transpose() * r - Matrix3::identity()).norm() > 1e-6
            || (r.determinant() - 1.0).abs() > 1e-6
        {
            return Err(RigInvalid::Rotation(format!("{r}")));
        }
        if !self.translation.iter().all(|v| v.is_finite()) || self.translation.norm() == 0.0 {
            return Err(RigInvalid::Translation(format!("{}", self.translation)));
        }
        Ok(())
    }
}

/// Why a rig's numbers are not usable ([`StereoRig::validate`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RigInvalid {
    #[error("{camera} camera: invalid intrinsics {intrinsics}")]
    Intrinsics {
        camera: &'static str,
        intrinsics: String,
    },
    #[error("{camera} camera: {what}")]
    Implausible { camera: &'static str, what: String },
    #[error("{camera} camera: non-finite distortion")]
    Distortion { camera: &'static str },
    #[error("R is not a rotation: {0}")]
    Rotation(String),
    #[error("T is not usable: {0}")]
    Translation(String),
    #[error("image size {width}x{height} is empty")]
    ImageSize { width: u32, height: u32 },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::rodrigues;

    pub(crate) fn rig() -> StereoRig {
        StereoRig {
            left: Camera::pinhole(700.0, 700.0, 320.0, 240.0),
            right: Camera::pinhole(690.0, 692.0, 316.0, 244.0),
            rotation: rodrigues(Vector3::new(0.01, -0.03, 0.005)),
            translation: Vector3::new(-90.0, 1.0, 0.5),
            image_size: ImageSize::new(640, 480),
        }
    }

    #[test]
    fn projection_matrices_agree_with_project() {
        let r = rig();
        let x = Vector3::new(30.0, -20.0, 650.0);
        let (pl, pr) = r.project(&x);
        let h = x.push(1.0);
        let ql = r.left_projection() * h;
        let qr = r.right_projection() * h;
        assert!((pl.unwrap() - ql.xy() / ql.z).norm() < 1e-9);
        assert!((pr.unwrap() - qr.xy() / qr.z).norm() < 1e-9);
        // Epipolar constraint.
        let e = pr.unwrap().push(1.0).transpose() * r.fundamental() * pl.unwrap().push(1.0);
        assert!(e[0].abs() < 1e-9);
        assert!(r.validate().is_ok());
        assert!((r.right_centre() - Vector3::new(90.0, 0.0, 0.0)).norm() < 5.0);
    }
}
