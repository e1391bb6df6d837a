//! Virtual cameras: a Videre-like stereo rig (rectified or realistic unrectified) and a
//! single webcam.
//!
//! The thesis's camera is a Videre stereo head: 640x480 images, a baseline of about
//! 89 mm, faces 40-50 cm away. The values below are plausible for it, not measured.

use nalgebra::{Matrix3, Vector3};

use crate::camera::{Camera, Distortion, ImageSize, Intrinsics, StereoRig, rodrigues};

/// Baseline of the Videre-like rig (mm).
pub const VIDERE_BASELINE_MM: f64 = 89.0;

/// Which stereo rig to render with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RigKind {
    /// Already rectified: identical distortion-free cameras, pure x baseline.
    Rectified,
    /// A realistic unrectified rig: small relative rotation, different focal lengths and
    /// principal points, radial and tangential distortion.
    Unrectified,
}

impl RigKind {
    /// The rig itself.
    pub fn rig(self) -> StereoRig {
        match self {
            RigKind::Rectified => videre_rectified(),
            RigKind::Unrectified => videre_unrectified(),
        }
    }
}

/// The rectified Videre-like rig: f = 700 px, principal point at the image centre,
/// `X_right = X_left - (89 mm, 0, 0)`.
pub fn videre_rectified() -> StereoRig {
    let cam = Camera::pinhole(700.0, 700.0, 319.5, 239.5);
    StereoRig {
        left: cam,
        right: cam,
        rotation: Matrix3::identity(),
        translation: Vector3::new(-VIDERE_BASELINE_MM, 0.0, 0.0),
        image_size: ImageSize::new(640, 480),
    }
}

/// The unrectified Videre-like rig (about 1.5° of relative rotation, focal lengths 2 %
/// apart, k1 around -0.1).
pub fn videre_unrectified() -> StereoRig {
    StereoRig {
        left: Camera::new(
            Intrinsics {
                fx: 706.0,
                fy: 703.5,
                cx: 323.2,
                cy: 236.8,
                skew: 0.0,
            },
            Distortion {
                k1: -0.11,
                k2: 0.07,
                p1: 0.0007,
                p2: -0.0004,
                k3: 0.0,
            },
        ),
        right: Camera::new(
            Intrinsics {
                fx: 692.0,
                fy: 690.5,
                cx: 314.6,
                cy: 243.1,
                skew: 0.0,
            },
            Distortion {
                k1: -0.095,
                k2: 0.05,
                p1: -0.0005,
                p2: 0.0006,
                k3: 0.0,
            },
        ),
        rotation: rodrigues(Vector3::new(0.008, -0.022, 0.006)),
        translation: Vector3::new(-VIDERE_BASELINE_MM, 0.9, -1.4),
        image_size: ImageSize::new(640, 480),
    }
}

/// The single webcam for tracking sequences: 640x480, f = 620 px, mild barrel distortion.
pub fn webcam() -> Camera {
    Camera::new(
        Intrinsics::new(620.0, 620.0, 319.5, 239.5),
        Distortion {
            k1: -0.04,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        },
    )
}
