//! The camera model as a flat parameter vector, for the optimisers.
//!
//! The model is the stereo crate's ([`facecap_camera::Camera`]: pinhole, `K` with skew,
//! Brown-Conrady distortion `k1 k2 p1 p2 k3`, OpenCV's formulas); here its ten numbers
//! are laid out as `[fx, fy, cx, cy, skew, k1, k2, p1, p2, k3]` so that a solver can
//! free or fix each one.

use facecap_camera::{Camera, Distortion, Intrinsics, Pose};
use nalgebra::{Rotation3, Vector2, Vector3};

/// Number of camera parameters.
pub const NCAM: usize = 10;
pub const FX: usize = 0;
pub const FY: usize = 1;
pub const CX: usize = 2;
pub const CY: usize = 3;
pub const SKEW: usize = 4;
pub const K1: usize = 5;
pub const K2: usize = 6;
pub const P1: usize = 7;
pub const P2: usize = 8;
pub const K3: usize = 9;

/// The ten parameters of a camera.
pub fn camera_to_params(c: &Camera) -> [f64; NCAM] {
    let i = &c.intrinsics;
    let d = &c.distortion;
    [i.fx, i.fy, i.cx, i.cy, i.skew, d.k1, d.k2, d.p1, d.p2, d.k3]
}

/// The camera of ten parameters.
pub fn params_to_camera(p: &[f64]) -> Camera {
    Camera::new(
        Intrinsics {
            fx: p[FX],
            fy: p[FY],
            cx: p[CX],
            cy: p[CY],
            skew: p[SKEW],
        },
        Distortion {
            k1: p[K1],
            k2: p[K2],
            p1: p[P1],
            p2: p[P2],
            k3: p[K3],
        },
    )
}

/// Pixel of a point in the camera frame (no check that it is in front of the camera).
#[inline]
pub fn project_cam(c: &[f64], x: &Vector3<f64>) -> Vector2<f64> {
    let iz = 1.0 / x.z;
    let (xn, yn) = (x.x * iz, x.y * iz);
    let r2 = xn * xn + yn * yn;
    let radial = 1.0 + r2 * (c[K1] + r2 * (c[K2] + r2 * c[K3]));
    let xd = xn * radial + 2.0 * c[P1] * xn * yn + c[P2] * (r2 + 2.0 * xn * xn);
    let yd = yn * radial + c[P1] * (r2 + 2.0 * yn * yn) + 2.0 * c[P2] * xn * yn;
    Vector2::new(c[FX] * xd + c[SKEW] * yd + c[CX], c[FY] * yd + c[CY])
}

/// A pose as six numbers: Rodrigues vector then translation.
pub fn pose_to_params(p: &Pose) -> [f64; 6] {
    let r = Rotation3::from_matrix(&p.rotation).scaled_axis();
    [
        r.x,
        r.y,
        r.z,
        p.translation.x,
        p.translation.y,
        p.translation.z,
    ]
}

/// The pose of six numbers.
pub fn params_to_pose(p: &[f64]) -> Pose {
    Pose::from_rodrigues(
        Vector3::new(p[0], p[1], p[2]),
        Vector3::new(p[3], p[4], p[5]),
    )
}

/// Which camera parameters an optimiser may change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FreeMask(pub [bool; NCAM]);

impl FreeMask {
    /// Indices of the free parameters.
    pub fn indices(&self) -> Vec<usize> {
        (0..NCAM).filter(|&i| self.0[i]).collect()
    }
}
