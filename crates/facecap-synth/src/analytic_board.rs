//! Analytic chessboard images with known truth, for the calibration tests and
//! benchmarks: a planar board seen through a camera with lens distortion, each pixel the
//! board blurred by a Gaussian point-spread function and integrated over the pixel in
//! closed form (no sampling, so no aliasing bias on the corners). The ray-traced boards
//! of [`crate::chessboard`] are face-synth's database scenes; these are the calibration
//! crate's test images, kept beside them so that all synthetic data lives here.
//!
//! Each pixel is split into `n x n` samples; each sample's ray is the camera's
//! undistorted ray at that sample (the undistortion, by Newton's method, is computed once
//! per camera at the pixel corners and interpolated inside each pixel), intersected with
//! the board plane, and coloured by the square it hits. The true inner corners are the
//! board points projected through the same model ([`true_corners`]).

use facecap_camera::{Camera, ImageSize, Pose, StereoRig};
use nalgebra::{Rotation3, Vector2, Vector3};
use rayon::prelude::*;

use facecap_camera::BoardSize;
use facecap_core::imageops::ImageF32;

/// A printed chessboard: `size` inner corners, squares of side `square`, a white margin
/// of `margin` squares, on a grey background.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardModel {
    pub size: BoardSize,
    pub square: f64,
    pub margin: f64,
    pub black: f32,
    pub white: f32,
    pub background: f32,
}

impl BoardModel {
    pub fn new(size: BoardSize, square: f64) -> Self {
        BoardModel {
            size,
            square,
            margin: 0.6,
            black: 25.0,
            white: 225.0,
            background: 110.0,
        }
    }

    /// Intensity at board point `(x, y)` (board units).
    pub fn intensity(&self, x: f64, y: f64) -> f32 {
        let s = self.square;
        let (u, v) = (x / s, y / s);
        // squares span [-1, cols] x [-1, rows] in square units
        let (c, r) = (self.size.cols as f64, self.size.rows as f64);
        if u >= -1.0 && u < c && v >= -1.0 && v < r {
            let i = (u.floor() as i64) + (v.floor() as i64);
            if i.rem_euclid(2) == 0 {
                self.black
            } else {
                self.white
            }
        } else if u >= -1.0 - self.margin
            && u < c + self.margin
            && v >= -1.0 - self.margin
            && v < r + self.margin
        {
            self.white
        } else {
            // a faint texture so the background is not flat
            self.background + 20.0 * ((0.13 * x).sin() * (0.11 * y).cos()) as f32
        }
    }
}

/// The undistorted rays of one camera at the pixel corners of an image.
pub struct RayMap {
    width: usize,
    height: usize,
    /// Normalised undistorted coordinates at `(x - 0.5, y - 0.5)` for `x in 0..=w`,
    /// `y in 0..=h`.
    grid: Vec<Vector2<f64>>,
}

impl RayMap {
    pub fn new(cam: &Camera, size: ImageSize) -> Self {
        let (w, h) = (size.width as usize, size.height as usize);
        let grid = (0..(w + 1) * (h + 1))
            .into_par_iter()
            .map(|k| {
                let (x, y) = (k % (w + 1), k / (w + 1));
                cam.undistort_point(Vector2::new(x as f64 - 0.5, y as f64 - 0.5))
            })
            .collect();
        RayMap {
            width: w,
            height: h,
            grid,
        }
    }

    /// The normalised undistorted point at `(px + fx - 0.5, py + fy - 0.5)`, `fx, fy` in `[0, 1]`.
    #[inline]
    fn at(&self, px: usize, py: usize, fx: f64, fy: f64) -> Vector2<f64> {
        let w1 = self.width + 1;
        let g = |x: usize, y: usize| self.grid[y * w1 + x];
        let a = g(px, py) * (1.0 - fx) + g(px + 1, py) * fx;
        let b = g(px, py + 1) * (1.0 - fx) + g(px + 1, py + 1) * fx;
        a * (1.0 - fy) + b * fy
    }
}

/// Renders `board` seen by a camera (its [`RayMap`]) at `pose` (board to camera).
///
/// Each pixel is the board blurred by the lens's Gaussian point-spread function of
/// `psf_sigma` pixels and integrated over the pixel (the box approximated by a Gaussian
/// of variance 1/12), evaluated analytically at the pixel centre: the pixel's footprint
/// is carried onto the board by the local Jacobian of the projection and the square wave
/// of the squares is smoothed by it (an error function at the nearest edge). The image
/// is thus free of aliasing, and edges of any orientation are placed exactly.
pub fn render(rays: &RayMap, pose: &Pose, board: &BoardModel, psf_sigma: f64) -> ImageF32 {
    let (w, h) = (rays.width, rays.height);
    let normal = pose.rotation.column(2).clone_owned();
    let nt = normal.dot(&pose.translation);
    let rt = pose.rotation.transpose();
    let s2 = psf_sigma * psf_sigma + 1.0 / 12.0;
    let hit = |q: Vector2<f64>| -> Option<Vector2<f64>> {
        let d = Vector3::new(q.x, q.y, 1.0);
        let den = normal.dot(&d);
        if den.abs() < 1e-12 || nt / den <= 0.0 {
            return None;
        }
        let xb = rt * (d * (nt / den) - pose.translation);
        Some(Vector2::new(xb.x, xb.y))
    };
    let data: Vec<f32> = (0..w * h)
        .into_par_iter()
        .map(|k| {
            let (px, py) = (k % w, k / w);
            // pixel centre and its neighbours half a pixel away
            let c = rays.at(px, py, 0.5, 0.5);
            let xp = rays.at(px, py, 1.0, 0.5);
            let xm = rays.at(px, py, 0.0, 0.5);
            let yp = rays.at(px, py, 0.5, 1.0);
            let ym = rays.at(px, py, 0.5, 0.0);
            match (hit(c), hit(xp), hit(xm), hit(yp), hit(ym)) {
                (Some(b), Some(bxp), Some(bxm), Some(byp), Some(bym)) => {
                    let dx = bxp - bxm; // board units per pixel along x
                    let dy = byp - bym;
                    let su = (s2 * (dx.x * dx.x + dy.x * dy.x)).sqrt();
                    let sv = (s2 * (dx.y * dx.y + dy.y * dy.y)).sqrt();
                    board.blurred_intensity(b.x, b.y, su, sv)
                }
                _ => board.background,
            }
        })
        .collect();
    ImageF32::from_vec(w, h, data).expect("one value per ray")
}

/// The error function (Abramowitz and Stegun 7.1.26, |error| < 1.5e-7).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.3275911 * x.abs());
    let y = 1.0
        - (((((1.061405429 * t - 1.453152027) * t) + 1.421413741) * t - 0.284496736) * t
            + 0.254829592)
            * t
            * (-x * x).exp();
    if x >= 0.0 { y } else { -y }
}

/// A unit step at 0 smoothed by a Gaussian of standard deviation `s`.
fn smooth_step(x: f64, s: f64) -> f64 {
    0.5 * (1.0 + erf(x / (std::f64::consts::SQRT_2 * s.max(1e-9))))
}

/// The square wave `(-1)^floor(u)` smoothed by a Gaussian of standard deviation `s`
/// (nearest edge only: `s` is small against a square).
fn smooth_square(u: f64, s: f64) -> f64 {
    let k = u.round();
    let sign = if (k as i64).rem_euclid(2) == 0 {
        1.0
    } else {
        -1.0
    };
    sign * (2.0 * smooth_step(u - k, s) - 1.0)
}

impl BoardModel {
    /// Intensity at board point `(x, y)` blurred by a Gaussian of standard deviations
    /// `(su, sv)` (board units) along the board's axes.
    pub fn blurred_intensity(&self, x: f64, y: f64, su: f64, sv: f64) -> f32 {
        let q = self.square;
        let (u, v, su, sv) = (x / q, y / q, su / q, sv / q);
        let (c, r) = (self.size.cols as f64, self.size.rows as f64);
        let (b, wh, bg) = (self.black as f64, self.white as f64, self.background as f64);
        let mid = 0.5 * (wh + b);
        let half = 0.5 * (wh - b);
        let checker = mid - half * smooth_square(u, su) * smooth_square(v, sv);
        let inside =
            |lo: f64, hi: f64, t: f64, s: f64| smooth_step(t - lo, s) - smooth_step(t - hi, s);
        let squares = inside(-1.0, c, u, su) * inside(-1.0, r, v, sv);
        let on_board = wh + (checker - wh) * squares;
        let m = self.margin;
        let paper = inside(-1.0 - m, c + m, u, su) * inside(-1.0 - m, r + m, v, sv);
        let back = bg + 20.0 * ((0.13 * x).sin() * (0.11 * y).cos());
        (back + (on_board - back) * paper) as f32
    }
}

/// The true pixel positions of the board's inner corners (detection order).
pub fn true_corners(cam: &Camera, pose: &Pose, board: &BoardModel) -> Vec<Vector2<f64>> {
    board
        .size
        .object_points(board.square)
        .iter()
        .map(|x| {
            cam.project_from(pose, x)
                .expect("corner in front of the camera")
        })
        .collect()
}

/// Adds deterministic Gaussian noise of standard deviation `sigma` grey levels (clamped
/// to 0..=255), from facecap's one seeded generator.
pub fn add_noise(img: &mut ImageF32, sigma: f32, seed: u64) {
    let mut rng = facecap_core::rng::Rng::new(seed);
    for v in img.data_mut().iter_mut() {
        *v = (*v + sigma * rng.normal() as f32).clamp(0.0, 255.0);
    }
}

/// A stereo rig with distortion and a small rotation, for tests: 640x480, baseline 60 mm.
pub fn test_rig() -> StereoRig {
    use facecap_camera::{Distortion, Intrinsics};
    let left = Camera::new(
        Intrinsics::new(820.0, 815.0, 322.5, 241.0),
        Distortion {
            k1: -0.21,
            k2: 0.09,
            p1: 0.0008,
            p2: -0.0006,
            k3: 0.0,
        },
    );
    let right = Camera::new(
        Intrinsics::new(805.0, 803.0, 316.0, 236.5),
        Distortion {
            k1: -0.18,
            k2: 0.05,
            p1: -0.0005,
            p2: 0.0004,
            k3: 0.0,
        },
    );
    let rotation = Rotation3::from_euler_angles(0.004, -0.02, 0.006).into_inner();
    StereoRig {
        left,
        right,
        rotation,
        translation: Vector3::new(-60.0, 0.6, 1.2),
        image_size: ImageSize::new(640, 480),
    }
}

/// Board poses (board to left camera) that a calibration session might take: the board
/// centred about 450-650 mm away, tilted up to about 35 degrees in various directions.
pub fn test_poses(board: &BoardModel, count: usize) -> Vec<Pose> {
    let cx = 0.5 * (board.size.cols as f64 - 1.0) * board.square;
    let cy = 0.5 * (board.size.rows as f64 - 1.0) * board.square;
    (0..count)
        .map(|i| {
            let a = i as f64 * 2.399963; // golden angle: directions spread evenly
            let tilt = 0.25 + 0.35 * ((i % 3) as f64 / 2.0);
            let (ax, ay) = (tilt * a.cos(), tilt * a.sin());
            let roll = 0.3 * ((i as f64) * 1.7).sin();
            let rot = Rotation3::from_euler_angles(ax, ay, roll).into_inner();
            let z = 480.0 + 140.0 * ((i * 7 % 5) as f64 / 4.0);
            let centre = Vector3::new(
                30.0 + 12.0 * ((i * 3 % 5) as f64 - 2.0),
                8.0 * ((i * 2 % 5) as f64 - 2.0),
                z,
            );
            // board centre at `centre`
            let t = centre - rot * Vector3::new(cx, cy, 0.0);
            Pose {
                rotation: rot,
                translation: t,
            }
        })
        .collect()
}
