//! The camera model used to render and to write ground truth.
//!
//! The camera model is facecap-stereo's ([`Camera`], [`StereoRig`], re-exported here), so
//! that rendering, ground truth and reading the written calibration share one model; this
//! module adds rotations computed with `libm` (portable to the last bit).
//!
//! Conventions (as facecap-stereo): camera frame x right, y down, z forward, millimetres;
//! pixel centre of the top-left pixel at (0, 0); extrinsics `X_cam = R X_ref + t`; a
//! stereo rig's `X_right = R X_left + T`; distortion `k1 k2 p1 p2 k3` in OpenCV's
//! Brown-Conrady model applied to normalised coordinates `(x/z, y/z)`:
//! ```text
//! r² = x² + y²
//! x' = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
//! y' = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
//! u = fx x' + skew y' + cx,  v = fy y' + cy
//! ```

use nalgebra::{Matrix3, Vector3};

pub use facecap_camera::camera::{Camera, Distortion, Intrinsics, Pose};
pub use facecap_camera::rig::{ImageSize, StereoRig};

/// Rotation matrix of a Rodrigues vector (axis × angle, radians), computed with `libm`
/// so that the result is the same on every platform.
pub fn rodrigues(r: Vector3<f64>) -> Matrix3<f64> {
    let theta = r.norm();
    if theta < 1e-300 {
        return Matrix3::identity();
    }
    let k = r / theta;
    let (s, c) = (libm::sin(theta), libm::cos(theta));
    let kx = k.cross_matrix();
    Matrix3::identity() + kx * s + kx * kx * (1.0 - c)
}

/// Rotation from yaw (about y), pitch (about x) and roll (about z), in degrees, applied
/// as `R = Rz(roll) Rx(pitch) Ry(yaw)`.
pub fn rotation_ypr_deg(yaw: f64, pitch: f64, roll: f64) -> Matrix3<f64> {
    let d = std::f64::consts::PI / 180.0;
    rodrigues(Vector3::new(0.0, 0.0, roll * d))
        * rodrigues(Vector3::new(pitch * d, 0.0, 0.0))
        * rodrigues(Vector3::new(0.0, yaw * d, 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn undistort_inverts_distort_and_rodrigues_is_a_rotation() {
        let c = Camera::new(
            Intrinsics::new(700.0, 705.0, 320.0, 240.0),
            Distortion {
                k1: -0.25,
                k2: 0.1,
                p1: 0.001,
                p2: -0.0005,
                k3: 0.0,
            },
        );
        for &(x, y) in &[(0.0, 0.0), (10.0, 470.0), (639.0, 5.0), (320.5, 100.25)] {
            let p = Vector2::new(x, y);
            let back = c.project_normalised(c.undistort_point(p));
            assert!((back - p).norm() < 1e-9);
        }
        let r = rotation_ypr_deg(20.0, -5.0, 3.0);
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
        assert!((r.determinant() - 1.0).abs() < 1e-14);
        let q = rodrigues(Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0));
        assert!((q * Vector3::new(0.0, 0.0, 1.0) - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-15);
    }
}
