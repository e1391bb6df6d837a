//! The pinhole camera with Brown-Conrady lens distortion (OpenCV's and Bouguet's model).
//!
//! # Conventions
//! * Camera frame: x right, y down, z forward (out of the lens); units are whatever the
//!   rig uses (millimetres throughout facecap).
//! * Pixels: the centre of the top-left pixel is (0, 0), x to the right, y down (the same
//!   as `facecap_core::Shape` in pixel coordinates and as OpenCV).
//! * *Normalised* coordinates are `(x / z, y / z)` of a point in the camera frame. The
//!   *distorted* normalised point is what the lens makes of it; the intrinsic matrix takes
//!   a distorted normalised point to a pixel.
//! * Extrinsics ([`Pose`]) map a point from a reference frame into the camera frame:
//!   `X_cam = R X_ref + t`.

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};

/// The intrinsic parameters: focal lengths and principal point in pixels, and skew.
///
/// The intrinsic matrix is
/// ```text
/// [ fx  skew  cx ]
/// [  0   fy   cy ]
/// [  0    0    1 ]
/// ```
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// `K[0][1]`, in pixels (OpenCV's `K(0,1)`; Bouguet's and SVS's `alpha * fx`).
    pub skew: f64,
}

impl Intrinsics {
    /// Intrinsics without skew.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Intrinsics {
            fx,
            fy,
            cx,
            cy,
            skew: 0.0,
        }
    }

    /// The 3x3 intrinsic matrix `K`.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0,
        )
    }

    /// Intrinsics read off a 3x3 matrix (`K[0][0]`, `K[1][1]`, `K[0][2]`, `K[1][2]`, `K[0][1]`).
    ///
    /// The matrix is divided by `K[2][2]` first; the entries below the diagonal are ignored.
    pub fn from_matrix(k: &Matrix3<f64>) -> Self {
        let s = if k[(2, 2)] != 0.0 { k[(2, 2)] } else { 1.0 };
        Intrinsics {
            fx: k[(0, 0)] / s,
            fy: k[(1, 1)] / s,
            cx: k[(0, 2)] / s,
            cy: k[(1, 2)] / s,
            skew: k[(0, 1)] / s,
        }
    }

    /// Pixel of a (distorted) normalised point.
    pub fn to_pixel(&self, n: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.fx * n.x + self.skew * n.y + self.cx,
            self.fy * n.y + self.cy,
        )
    }

    /// (Distorted) normalised point of a pixel: the inverse of [`Intrinsics::to_pixel`].
    pub fn to_normalised(&self, p: Vector2<f64>) -> Vector2<f64> {
        let y = (p.y - self.cy) / self.fy;
        let x = (p.x - self.cx - self.skew * y) / self.fx;
        Vector2::new(x, y)
    }

    /// True when all values are finite and both focal lengths are positive.
    pub fn is_valid(&self) -> bool {
        [self.fx, self.fy, self.cx, self.cy, self.skew]
            .iter()
            .all(|v| v.is_finite())
            && self.fx > 0.0
            && self.fy > 0.0
    }
}

/// Brown-Conrady lens distortion: radial `k1 k2 k3`, tangential `p1 p2` (OpenCV's order
/// `k1 k2 p1 p2 k3`).
///
/// SVS's `kappa1 kappa2 kappa3` are `k1 k2 k3` and its `tau1 tau2` are `p1 p2`.
/// With `r² = x² + y²` of the undistorted normalised point `(x, y)`:
/// ```text
/// x' = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
/// y' = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    pub k3: f64,
}

impl Distortion {
    /// No distortion.
    pub const NONE: Distortion = Distortion {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };

    /// From OpenCV's order `[k1, k2, p1, p2, k3]`.
    pub fn from_array(d: [f64; 5]) -> Self {
        Distortion {
            k1: d[0],
            k2: d[1],
            p1: d[2],
            p2: d[3],
            k3: d[4],
        }
    }

    /// In OpenCV's order `[k1, k2, p1, p2, k3]`.
    pub fn to_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// True when every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.to_array().iter().all(|&v| v == 0.0)
    }

    /// The distorted normalised point of an undistorted one.
    pub fn distort(&self, n: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// The distorted point and the 2x2 Jacobian of [`Distortion::distort`] at `n`.
    fn distort_with_jacobian(&self, n: Vector2<f64>) -> (Vector2<f64>, nalgebra::Matrix2<f64>) {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d radial / d r2
        let dr = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let (drx, dry) = (2.0 * x * dr, 2.0 * y * dr);
        let j = nalgebra::Matrix2::new(
            radial + x * drx + 2.0 * self.p1 * y + 6.0 * self.p2 * x,
            x * dry + 2.0 * self.p1 * x + 2.0 * self.p2 * y,
            y * drx + 2.0 * self.p1 * x + 2.0 * self.p2 * y,
            radial + y * dry + 6.0 * self.p1 * y + 2.0 * self.p2 * x,
        );
        (self.distort(n), j)
    }

    /// The undistorted normalised point whose distortion is `d`.
    ///
    /// Newton's method from `d` (the inverse has no closed form); converges to machine
    /// precision within the field of view of any sane lens. Where Newton's step fails (a
    /// singular Jacobian far outside the image) the best iterate so far is returned.
    pub fn undistort(&self, d: Vector2<f64>) -> Vector2<f64> {
        if self.is_zero() {
            return d;
        }
        let mut n = d;
        let mut best = (f64::INFINITY, n);
        for _ in 0..30 {
            let (f, j) = self.distort_with_jacobian(n);
            let r = f - d;
            let e = r.norm_squared();
            if e < best.0 {
                best = (e, n);
            }
            if e < 1e-30 {
                break;
            }
            match j.try_inverse() {
                Some(ji) => n -= ji * r,
                None => break,
            }
            if !n.x.is_finite() || !n.y.is_finite() {
                break;
            }
        }
        best.1
    }
}

/// A rigid transformation into a camera frame: `X_cam = rotation * X_ref + translation`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Pose {
    /// The identity pose.
    pub fn identity() -> Self {
        Pose {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// A pose from a Rodrigues rotation vector and a translation.
    pub fn from_rodrigues(rvec: Vector3<f64>, translation: Vector3<f64>) -> Self {
        Pose {
            rotation: rodrigues(rvec),
            translation,
        }
    }

    /// Applies the pose to a point.
    pub fn transform(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * x + self.translation
    }

    /// The inverse pose (from the camera frame back to the reference frame).
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.transpose();
        Pose {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// `self` after `first`: the pose taking `X` to `self(first(X))`.
    pub fn compose(&self, first: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * first.rotation,
            translation: self.rotation * first.translation + self.translation,
        }
    }
}

/// Rotation matrix of a Rodrigues vector (axis times angle in radians), as OpenCV's
/// `Rodrigues`.
pub fn rodrigues(rvec: Vector3<f64>) -> Matrix3<f64> {
    Rotation3::from_scaled_axis(rvec).into_inner()
}

/// Rodrigues vector of a rotation matrix (the inverse of [`rodrigues`]).
///
/// The matrix is first projected onto the nearest rotation, so slightly non-orthogonal
/// input (e.g. from a text file with few digits) is accepted.
pub fn rodrigues_inverse(r: &Matrix3<f64>) -> Vector3<f64> {
    let mut r = *r;
    if (r.transpose() * r - Matrix3::identity()).norm() > 1e-12 {
        r = Rotation3::from_matrix(&r).into_inner();
    }
    // sin(theta) * axis from the antisymmetric part, cos(theta) from the trace.
    let v = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let s = v.norm();
    let c = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    if s < 1e-5 && c > 0.0 {
        // Small angle: theta / sin(theta) ~ 1 + s^2 / 6.
        return v * (1.0 + s * s / 6.0);
    }
    let theta = s.atan2(c);
    if c > -0.99 {
        return v * (theta / s);
    }
    // Near pi: the axis from the symmetric part, (R + Rᵀ)/2 - c I = (1 - c) a aᵀ.
    let m = (r + r.transpose()) * 0.5 - Matrix3::identity() * c;
    let k = (0..3)
        .max_by(|&i, &j| m[(i, i)].total_cmp(&m[(j, j)]))
        .unwrap_or(0);
    let mut axis: Vector3<f64> = m.column(k).into_owned();
    if axis.dot(&v) < 0.0 {
        axis = -axis;
    }
    axis.normalize() * theta
}

/// A calibrated camera: intrinsics and lens distortion.
///
/// Its position in a rig is held by the rig ([`crate::StereoRig`]), not the camera.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Camera {
    pub intrinsics: Intrinsics,
    pub distortion: Distortion,
}

impl Camera {
    /// A camera with the given intrinsics and distortion.
    pub fn new(intrinsics: Intrinsics, distortion: Distortion) -> Self {
        Camera {
            intrinsics,
            distortion,
        }
    }

    /// A distortion-free pinhole camera.
    pub fn pinhole(fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Camera::new(Intrinsics::new(fx, fy, cx, cy), Distortion::NONE)
    }

    /// The intrinsic matrix `K`.
    pub fn k(&self) -> Matrix3<f64> {
        self.intrinsics.matrix()
    }

    /// Pixel of a point in the camera frame, through the lens; `None` when the point is
    /// not in front of the camera (z <= 0).
    pub fn project(&self, x: &Vector3<f64>) -> Option<Vector2<f64>> {
        if x.z.is_nan() || x.z <= 0.0 {
            return None;
        }
        Some(self.project_normalised(Vector2::new(x.x / x.z, x.y / x.z)))
    }

    /// Pixel of an undistorted normalised point (distortion, then intrinsics).
    pub fn project_normalised(&self, n: Vector2<f64>) -> Vector2<f64> {
        self.intrinsics.to_pixel(self.distortion.distort(n))
    }

    /// Pixel of a point given in a reference frame, with the camera at `pose`.
    pub fn project_from(&self, pose: &Pose, x: &Vector3<f64>) -> Option<Vector2<f64>> {
        self.project(&pose.transform(x))
    }

    /// The undistorted normalised point (`x/z, y/z` of the ray) of a pixel.
    pub fn undistort_point(&self, pixel: Vector2<f64>) -> Vector2<f64> {
        self.distortion
            .undistort(self.intrinsics.to_normalised(pixel))
    }

    /// The pixel a distortion-free camera with the same intrinsics would have seen.
    pub fn undistort_pixel(&self, pixel: Vector2<f64>) -> Vector2<f64> {
        self.intrinsics.to_pixel(self.undistort_point(pixel))
    }

    /// The unit viewing ray through a pixel, in the camera frame.
    pub fn ray(&self, pixel: Vector2<f64>) -> Vector3<f64> {
        let n = self.undistort_point(pixel);
        Vector3::new(n.x, n.y, 1.0).normalize()
    }

    /// Remaps an image into the view of a distortion-free camera with intrinsics `new_k`
    /// (or the same intrinsics when `None`), with bilinear interpolation. Pixels that
    /// come from outside the source image are `fill`.
    pub fn undistort_image(
        &self,
        src: &facecap_core::imageops::ImageF32,
        new_k: Option<&Intrinsics>,
        fill: f32,
    ) -> facecap_core::imageops::ImageF32 {
        let nk = *new_k.unwrap_or(&self.intrinsics);
        src.remap(src.width(), src.height(), fill, |u, v| {
            let n = nk.to_normalised(Vector2::new(u, v));
            self.project_normalised(n)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera::new(
            Intrinsics {
                fx: 710.0,
                fy: 705.0,
                cx: 321.5,
                cy: 238.25,
                skew: 0.3,
            },
            Distortion {
                k1: -0.28,
                k2: 0.11,
                p1: 0.0012,
                p2: -0.0007,
                k3: -0.02,
            },
        )
    }

    #[test]
    fn intrinsics_round_trip() {
        let c = cam();
        let p = Vector2::new(100.25, 400.5);
        let back = c.intrinsics.to_pixel(c.intrinsics.to_normalised(p));
        assert!((back - p).norm() < 1e-12);
        assert_eq!(Intrinsics::from_matrix(&c.k()), c.intrinsics);
    }

    #[test]
    fn undistort_inverts_distort_over_the_image() {
        let c = cam();
        let mut worst: f64 = 0.0;
        for y in (0..480).step_by(40) {
            for x in (0..640).step_by(40) {
                let p = Vector2::new(x as f64, y as f64);
                let n = c.undistort_point(p);
                let back = c.project_normalised(n);
                worst = worst.max((back - p).norm());
            }
        }
        assert!(worst < 1e-9, "worst round trip {worst} px");
    }

    #[test]
    fn project_and_ray_agree() {
        let c = cam();
        let x = Vector3::new(40.0, -25.0, 600.0);
        let p = c.project(&x).unwrap();
        let r = c.ray(p);
        assert!((r - x.normalize()).norm() < 1e-12);
        assert!(c.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn rodrigues_round_trips_at_all_angles() {
        for v in [
            Vector3::new(1e-9, -2e-9, 0.0),
            Vector3::new(0.01, -0.2, 0.05),
            Vector3::new(1.0, 2.0, -0.5),
            Vector3::new(0.0, 3.1, 0.0),
            Vector3::new(2.0, -2.0, 1.0).normalize() * (std::f64::consts::PI - 1e-4),
        ] {
            let back = rodrigues_inverse(&rodrigues(v));
            assert!((back - v).norm() < 1e-9, "{v} -> {back}");
        }
        assert_eq!(rodrigues_inverse(&Matrix3::identity()), Vector3::zeros());
    }

    #[test]
    fn pose_inverse_and_rodrigues() {
        let v = Vector3::new(0.01, -0.2, 0.05);
        let r = rodrigues(v);
        assert!((rodrigues_inverse(&r) - v).norm() < 1e-14);
        let pose = Pose::from_rodrigues(v, Vector3::new(-90.0, 1.0, 2.0));
        let x = Vector3::new(3.0, 4.0, 500.0);
        let back = pose.inverse().transform(&pose.transform(&x));
        assert!((back - x).norm() < 1e-12);
        let id = pose.inverse().compose(&pose);
        assert!((id.rotation - Matrix3::identity()).norm() < 1e-14);
        assert!(id.translation.norm() < 1e-12);
    }
}
