//! Rectification of a calibrated stereo pair: Bouguet's method as OpenCV's
//! `stereoRectify` implements it (with `CALIB_ZERO_DISPARITY` by default and no `alpha`
//! scaling).
//!
//! Each camera is turned by half the relative rotation so both look the same way, then
//! both by the rotation that lays the baseline along the x axis. Both rectified cameras
//! share one distortion-free intrinsic matrix (focal length `f`, principal point row
//! `cy`), so a scene point appears on the same row in both rectified images, at columns
//! `x_l` and `x_r = x_l - d` with disparity `d = f B / Z + (cx1 - cx2)`.
//!
//! The rectified left camera frame (the left camera turned by [`Rectification::r1`]) is
//! the frame in which triangulated points are given.

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Vector2, Vector3, Vector4};

use crate::camera::{Camera, Intrinsics, rodrigues, rodrigues_inverse};
use crate::rig::{ImageSize, StereoRig};
use facecap_core::imageops::ImageF32;

facecap_core::with_defaults! {
    /// Options of [`Rectification::compute`].
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct RectifyOptions {
        /// Give both rectified cameras the same principal point (OpenCV's
        /// `CALIB_ZERO_DISPARITY`, its default): then points at infinity have zero disparity.
        pub zero_disparity: bool = true,
    }
}

/// Errors of rectification.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RectifyError {
    #[error("invalid rig: {0}")]
    InvalidRig(#[from] crate::rig::RigInvalid),
    #[error("the baseline is mostly vertical (T = {0:?}); only horizontal rigs are supported")]
    VerticalRig([f64; 3]),
    #[error("invalid rectification: {0}")]
    Invalid(String),
}

/// The rectification of a stereo rig (OpenCV's `R1 R2 P1 P2 Q`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rectification {
    /// Rotation from the left camera frame to the rectified left camera frame.
    pub r1: Matrix3<f64>,
    /// Rotation from the right camera frame to the rectified right camera frame.
    pub r2: Matrix3<f64>,
    /// Projection of the rectified left camera, `[f 0 cx1 0; 0 f cy 0; 0 0 1 0]`.
    pub p1: Matrix3x4<f64>,
    /// Projection of the rectified right camera, `[f 0 cx2 f Tx; 0 f cy 0; 0 0 1 0]`
    /// (`Tx` = minus the baseline for a right camera on the right).
    pub p2: Matrix3x4<f64>,
    /// Reprojection matrix (thesis eq. 3.21): `Q (x, y, d, 1)ᵀ = (X, Y, Z, W)ᵀ` and the
    /// point is `(X, Y, Z) / W` in the rectified left camera frame:
    /// ```text
    /// [ 1  0   0       -cx1       ]
    /// [ 0  1   0       -cy        ]
    /// [ 0  0   0        f         ]
    /// [ 0  0  -1/Tx  (cx1-cx2)/Tx ]
    /// ```
    pub q: Matrix4<f64>,
    /// Size of the rectified images (the same as the original ones).
    pub image_size: ImageSize,
}

impl Rectification {
    /// Bouguet's rectification of `rig` (as OpenCV's `stereoRectify` with `alpha = -1`).
    pub fn compute(rig: &StereoRig, options: &RectifyOptions) -> Result<Self, RectifyError> {
        rig.validate()?;
        // Half the relative rotation for each camera.
        let om = rodrigues_inverse(&rig.rotation);
        let r_r = rodrigues(om * -0.5);
        let t = r_r * rig.translation;
        if t.x.abs() <= t.y.abs() {
            return Err(RectifyError::VerticalRig([
                rig.translation.x,
                rig.translation.y,
                rig.translation.z,
            ]));
        }
        // Turn the baseline onto the x axis.
        let c = t.x;
        let nt = t.norm();
        let uu = Vector3::new(if c > 0.0 { 1.0 } else { -1.0 }, 0.0, 0.0);
        let mut ww = t.cross(&uu);
        let nw = ww.norm();
        if nw > 0.0 {
            ww *= (c.abs() / nt).clamp(-1.0, 1.0).acos() / nw;
        }
        let w_r = rodrigues(ww);
        let r1 = w_r * r_r.transpose();
        let r2 = w_r * r_r;
        let t_rect = r2 * rig.translation;

        // New focal length: the smaller vertical focal length, shrunk for barrel distortion.
        let (nx, ny) = (rig.image_size.width as f64, rig.image_size.height as f64);
        let mut f_new = f64::INFINITY;
        for cam in [&rig.left, &rig.right] {
            let mut fc = cam.intrinsics.fy;
            let dk1 = cam.distortion.k1;
            if dk1 < 0.0 {
                fc *= 1.0 + dk1 * (nx * nx + ny * ny) / (4.0 * fc * fc);
            }
            f_new = f_new.min(fc);
        }
        // New principal points: centre the rectified image corners.
        let mut cc = [Vector2::zeros(); 2];
        for (k, (cam, rk)) in [(&rig.left, &r1), (&rig.right, &r2)]
            .into_iter()
            .enumerate()
        {
            let mut avg = Vector2::zeros();
            for (x, y) in [
                (0.0, 0.0),
                (nx - 1.0, 0.0),
                (0.0, ny - 1.0),
                (nx - 1.0, ny - 1.0),
            ] {
                let n = cam.undistort_point(Vector2::new(x, y));
                let r = rk * Vector3::new(n.x, n.y, 1.0);
                avg += Vector2::new(r.x / r.z, r.y / r.z) * f_new;
            }
            avg /= 4.0;
            cc[k] = Vector2::new((nx - 1.0) / 2.0, (ny - 1.0) / 2.0) - avg;
        }
        if options.zero_disparity {
            let m = (cc[0] + cc[1]) * 0.5;
            cc = [m, m];
        } else {
            let my = (cc[0].y + cc[1].y) * 0.5;
            cc[0].y = my;
            cc[1].y = my;
        }
        let p1 = Matrix3x4::new(
            f_new, 0.0, cc[0].x, 0.0, 0.0, f_new, cc[0].y, 0.0, 0.0, 0.0, 1.0, 0.0,
        );
        let p2 = Matrix3x4::new(
            f_new,
            0.0,
            cc[1].x,
            t_rect.x * f_new,
            0.0,
            f_new,
            cc[1].y,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
        );
        Self::from_matrices(r1, r2, p1, p2, rig.image_size)
    }

    /// A rectification from given `R1 R2 P1 P2` (e.g. read from a file); `Q` is computed.
    ///
    /// Fails unless P1 and P2 have the rectified form (same `f` and `cy`, P1 without
    /// translation, P2 with a horizontal one).
    pub fn from_matrices(
        r1: Matrix3<f64>,
        r2: Matrix3<f64>,
        p1: Matrix3x4<f64>,
        p2: Matrix3x4<f64>,
        image_size: ImageSize,
    ) -> Result<Self, RectifyError> {
        for (name, r) in [("R1", &r1), ("R2", &r2)] {
            if !r.iter().all(|v| v.is_finite())
                || (r.transpose() * r - Matrix3::identity()).norm() > 1e-6
                || (r.determinant() - 1.0).abs() > 1e-6
            {
                return Err(RectifyError::Invalid(format!(
                    "{name} is not a rotation (rows of unit length, at right angles):\n{name} = {r}"
                )));
            }
        }
        let f = p1[(0, 0)];
        let tol = 1e-9 * f.abs().max(1.0);
        if f.is_nan()
            || f <= 0.0
            || (p2[(0, 0)] - f).abs() > tol
            || (p1[(1, 1)] - f).abs() > tol
            || (p2[(1, 1)] - f).abs() > tol
            || (p1[(1, 2)] - p2[(1, 2)]).abs() > tol
            || p2[(0, 3)] == 0.0
        {
            return Err(RectifyError::Invalid(format!(
                "P1 and P2 are not a rectified pair:\nP1 = {p1}\nP2 = {p2}"
            )));
        }
        let tx = p2[(0, 3)] / p2[(0, 0)];
        let (cx1, cx2, cy) = (p1[(0, 2)], p2[(0, 2)], p1[(1, 2)]);
        let q = Matrix4::new(
            1.0,
            0.0,
            0.0,
            -cx1,
            0.0,
            1.0,
            0.0,
            -cy,
            0.0,
            0.0,
            0.0,
            f,
            0.0,
            0.0,
            -1.0 / tx,
            (cx1 - cx2) / tx,
        );
        Ok(Rectification {
            r1,
            r2,
            p1,
            p2,
            q,
            image_size,
        })
    }

    /// The rectified focal length `f` in pixels.
    pub fn focal(&self) -> f64 {
        self.p1[(0, 0)]
    }

    /// The baseline in millimetres, `-P2[0][3] / P2[0][0]` (positive for a right camera
    /// on the right).
    pub fn baseline(&self) -> f64 {
        -self.p2[(0, 3)] / self.p2[(0, 0)]
    }

    /// The intrinsics of the rectified left camera.
    pub fn left_intrinsics(&self) -> Intrinsics {
        Intrinsics::new(
            self.p1[(0, 0)],
            self.p1[(1, 1)],
            self.p1[(0, 2)],
            self.p1[(1, 2)],
        )
    }

    /// The intrinsics of the rectified right camera.
    pub fn right_intrinsics(&self) -> Intrinsics {
        Intrinsics::new(
            self.p2[(0, 0)],
            self.p2[(1, 1)],
            self.p2[(0, 2)],
            self.p2[(1, 2)],
        )
    }

    /// The disparity `x_l - x_r` of a point at depth `z` (mm) in the rectified frame.
    pub fn disparity_at_depth(&self, z: f64) -> f64 {
        self.focal() * self.baseline() / z + (self.p1[(0, 2)] - self.p2[(0, 2)])
    }

    /// The rectified pixel of a pixel of the (original, distorted) left image.
    pub fn rectify_left_point(&self, rig: &StereoRig, pixel: Vector2<f64>) -> Vector2<f64> {
        rectify_point(&rig.left, &self.r1, &self.left_intrinsics(), pixel)
    }

    /// The rectified pixel of a pixel of the (original, distorted) right image.
    pub fn rectify_right_point(&self, rig: &StereoRig, pixel: Vector2<f64>) -> Vector2<f64> {
        rectify_point(&rig.right, &self.r2, &self.right_intrinsics(), pixel)
    }

    /// The original left-image pixel of a rectified left pixel.
    pub fn unrectify_left_point(&self, rig: &StereoRig, pixel: Vector2<f64>) -> Vector2<f64> {
        unrectify_point(&rig.left, &self.r1, &self.left_intrinsics(), pixel)
    }

    /// The original right-image pixel of a rectified right pixel.
    pub fn unrectify_right_point(&self, rig: &StereoRig, pixel: Vector2<f64>) -> Vector2<f64> {
        unrectify_point(&rig.right, &self.r2, &self.right_intrinsics(), pixel)
    }

    /// The rectified left image (bilinear; `fill` outside the original).
    pub fn rectify_left_image(&self, rig: &StereoRig, img: &ImageF32, fill: f32) -> ImageF32 {
        self.rectify_left_rows(rig, img, 0..self.image_size.height, fill)
    }

    /// The rectified right image (bilinear; `fill` outside the original).
    pub fn rectify_right_image(&self, rig: &StereoRig, img: &ImageF32, fill: f32) -> ImageF32 {
        self.rectify_right_rows(rig, img, 0..self.image_size.height, fill)
    }

    /// Rows `rows` of the rectified left image (row 0 of the result is row `rows.start`).
    pub fn rectify_left_rows(
        &self,
        rig: &StereoRig,
        img: &ImageF32,
        rows: std::ops::Range<u32>,
        fill: f32,
    ) -> ImageF32 {
        let k = self.left_intrinsics();
        self.rows_of(img, rows, fill, |p| {
            unrectify_point(&rig.left, &self.r1, &k, p)
        })
    }

    /// Rows `rows` of the rectified right image (row 0 of the result is row `rows.start`).
    pub fn rectify_right_rows(
        &self,
        rig: &StereoRig,
        img: &ImageF32,
        rows: std::ops::Range<u32>,
        fill: f32,
    ) -> ImageF32 {
        let k = self.right_intrinsics();
        self.rows_of(img, rows, fill, |p| {
            unrectify_point(&rig.right, &self.r2, &k, p)
        })
    }

    /// Rows of a rectified image: each rectified pixel sampled in `img` where `back`
    /// puts it.
    fn rows_of(
        &self,
        img: &ImageF32,
        rows: std::ops::Range<u32>,
        fill: f32,
        back: impl Fn(Vector2<f64>) -> Vector2<f64>,
    ) -> ImageF32 {
        let rows = rows.start as usize..rows.end as usize;
        img.remap_rows(self.image_size.width as usize, rows, fill, |u, v| {
            back(Vector2::new(u, v))
        })
    }

    /// The 3D point (mm, rectified left camera frame) of rectified left pixel `(x, y)`
    /// with disparity `d`, through Q. `None` when `W` is zero (infinite depth).
    pub fn reproject(&self, x: f64, y: f64, d: f64) -> Option<Vector3<f64>> {
        crate::triangulate::reproject(&self.q, x, y, d)
    }

    /// The rectified left pixel and disparity of a point in the rectified left frame
    /// (the inverse of [`Rectification::reproject`]).
    pub fn project(&self, x: &Vector3<f64>) -> Option<(Vector2<f64>, f64)> {
        if x.z.is_nan() || x.z <= 0.0 {
            return None;
        }
        let h = Vector4::new(x.x, x.y, x.z, 1.0);
        let l = self.p1 * h;
        let r = self.p2 * h;
        Some((l.xy() / l.z, l.x / l.z - r.x / r.z))
    }
}

fn rectify_point(
    cam: &Camera,
    r: &Matrix3<f64>,
    k: &Intrinsics,
    pixel: Vector2<f64>,
) -> Vector2<f64> {
    let n = cam.undistort_point(pixel);
    let x = r * Vector3::new(n.x, n.y, 1.0);
    k.to_pixel(Vector2::new(x.x / x.z, x.y / x.z))
}

fn unrectify_point(
    cam: &Camera,
    r: &Matrix3<f64>,
    k: &Intrinsics,
    pixel: Vector2<f64>,
) -> Vector2<f64> {
    let n = k.to_normalised(pixel);
    let x = r.transpose() * Vector3::new(n.x, n.y, 1.0);
    if x.z.is_nan() || x.z <= 0.0 {
        return Vector2::new(f64::NAN, f64::NAN);
    }
    cam.project_normalised(Vector2::new(x.x / x.z, x.y / x.z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Distortion;
    use crate::synthetic::unrectified_rig;

    #[test]
    fn conjugate_points_share_a_row() {
        let rig = unrectified_rig();
        let rect = Rectification::compute(&rig, &RectifyOptions::default()).unwrap();
        let mut sum = 0.0;
        let mut n = 0;
        for i in 0..200 {
            let a = i as f64 * 0.37;
            let x = Vector3::new(
                120.0 * a.sin(),
                90.0 * (1.3 * a).cos(),
                500.0 + 150.0 * (0.7 * a).sin(),
            );
            let (Some(pl), Some(pr)) = rig.project(&x) else {
                continue;
            };
            let ql = rect.rectify_left_point(&rig, pl);
            let qr = rect.rectify_right_point(&rig, pr);
            sum += (ql.y - qr.y).abs();
            n += 1;
            // Round trip through the inverse.
            assert!((rect.unrectify_left_point(&rig, ql) - pl).norm() < 1e-7);
            // Q reprojects the pair into the rectified left frame.
            let xr = rect.reproject(ql.x, ql.y, ql.x - qr.x).unwrap();
            assert!(
                (xr - rect.r1 * x).norm() < 1e-6 * x.norm(),
                "{xr} vs {}",
                rect.r1 * x
            );
        }
        assert!(n > 150);
        let mean = sum / n as f64;
        assert!(mean < 1e-6, "mean |dy| = {mean}");
        assert!((rect.baseline() - rig.baseline()).abs() < 1e-9);
    }

    #[test]
    fn rectified_images_put_conjugates_on_one_row() {
        use crate::synthetic::render_plane_pair;
        let rig = unrectified_rig();
        let rect = Rectification::compute(&rig, &RectifyOptions::default()).unwrap();
        let (l, r) = render_plane_pair(&rig, 600.0);
        let rl = rect.rectify_left_image(&rig, &l, 0.0);
        let rr = rect.rectify_right_image(&rig, &r, 0.0);
        // Fronto-parallel plane in the rectified frame? Not exactly; instead check a
        // few points: the rectified right image at (x - d, y) equals the left at (x, y).
        let mut diff = 0.0;
        let mut n = 0;
        for y in (100..380).step_by(20) {
            for x in (200..440).step_by(20) {
                let ql = Vector2::new(x as f64, y as f64);
                let ol = rect.unrectify_left_point(&rig, ql);
                let ray = rig.left.ray(ol);
                let p = ray * (600.0 / ray.z);
                let (_, pr) = rig.project(&p);
                let qr = rect.rectify_right_point(&rig, pr.unwrap());
                assert!((qr.y - ql.y).abs() < 1e-6);
                let a = rl.sample_inside(ql.x, ql.y).unwrap();
                let b = rr.sample_inside(qr.x, qr.y).unwrap();
                diff += (a - b).abs() as f64;
                n += 1;
            }
        }
        assert!(
            diff / (n as f64) < 3.0,
            "mean grey difference {}",
            diff / n as f64
        );
    }

    #[test]
    fn identity_rig_rectifies_to_itself() {
        let mut rig = unrectified_rig();
        rig.right = rig.left;
        rig.left.distortion = Distortion::NONE;
        rig.right.distortion = Distortion::NONE;
        rig.left.intrinsics.fy = rig.left.intrinsics.fx;
        rig.right = rig.left;
        rig.rotation = Matrix3::identity();
        rig.translation = Vector3::new(-80.0, 0.0, 0.0);
        let rect = Rectification::compute(&rig, &RectifyOptions::default()).unwrap();
        assert!((rect.r1 - Matrix3::identity()).norm() < 1e-12);
        assert!((rect.focal() - rig.left.intrinsics.fy).abs() < 1e-12);
        assert!((rect.baseline() - 80.0).abs() < 1e-12);
    }
}
