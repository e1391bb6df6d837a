//! Synthetic stereo scenes with exact ground truth, for tests and benchmarks.
//!
//! Images are ray-cast per pixel (with 2x2 supersampling) through each camera's lens model
//! into a scene of planes and spheres carrying a procedural solid texture, so the true
//! disparity and 3D position of every pixel are known.

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::camera::{Camera, Distortion, Intrinsics, rodrigues};
use crate::rig::{ImageSize, StereoRig};
use facecap_core::imageops::ImageF32;

/// A deliberately unrectified rig: a few degrees of relative rotation, different focal
/// lengths and principal points, radial and tangential distortion, 90 mm baseline.
pub fn unrectified_rig() -> StereoRig {
    StereoRig {
        left: Camera::new(
            Intrinsics {
                fx: 705.0,
                fy: 702.0,
                cx: 322.5,
                cy: 241.0,
                skew: 0.0,
            },
            Distortion {
                k1: -0.12,
                k2: 0.08,
                p1: 0.0008,
                p2: -0.0005,
                k3: 0.0,
            },
        ),
        right: Camera::new(
            Intrinsics {
                fx: 690.0,
                fy: 688.0,
                cx: 315.0,
                cy: 236.5,
                skew: 0.0,
            },
            Distortion {
                k1: -0.10,
                k2: 0.05,
                p1: -0.0006,
                p2: 0.0004,
                k3: 0.0,
            },
        ),
        rotation: rodrigues(Vector3::new(0.012, -0.06, 0.008)),
        translation: Vector3::new(-90.0, 1.2, -2.0),
        image_size: ImageSize::new(640, 480),
    }
}

/// An ideal rectified rig: identical distortion-free cameras, 90 mm horizontal baseline.
pub fn rectified_rig() -> StereoRig {
    StereoRig {
        left: Camera::pinhole(700.0, 700.0, 319.5, 239.5),
        right: Camera::pinhole(700.0, 700.0, 319.5, 239.5),
        rotation: Matrix3::identity(),
        translation: Vector3::new(-90.0, 0.0, 0.0),
        image_size: ImageSize::new(640, 480),
    }
}

/// A surface of the scene.
#[derive(Debug, Clone, Copy)]
pub enum Surface {
    /// The plane through `point` with normal `normal`.
    Plane {
        point: Vector3<f64>,
        normal: Vector3<f64>,
    },
    /// A sphere.
    Sphere { centre: Vector3<f64>, radius: f64 },
}

impl Surface {
    /// Distance along the ray `origin + s dir` (dir of unit length) to the nearest hit.
    pub fn intersect(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<f64> {
        match *self {
            Surface::Plane { point, normal } => {
                let den = normal.dot(dir);
                if den.abs() < 1e-12 {
                    return None;
                }
                let s = normal.dot(&(point - origin)) / den;
                (s > 0.0).then_some(s)
            }
            Surface::Sphere { centre, radius } => {
                let oc = origin - centre;
                let b = oc.dot(dir);
                let c = oc.norm_squared() - radius * radius;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let s = -b - disc.sqrt();
                (s > 0.0).then_some(s)
            }
        }
    }
}

/// Surfaces (in the left camera's frame, mm) and a procedural solid texture.
#[derive(Debug, Clone)]
pub struct Scene {
    pub surfaces: Vec<Surface>,
    /// Texture scale: features are about this many millimetres large.
    pub feature_mm: f64,
}

impl Scene {
    /// A fronto-parallel plane at depth `z`.
    pub fn plane(z: f64) -> Self {
        Scene {
            surfaces: vec![Surface::Plane {
                point: Vector3::new(0.0, 0.0, z),
                normal: Vector3::new(0.0, 0.0, -1.0),
            }],
            feature_mm: 3.0,
        }
    }

    /// A face-sized sphere (radius 90 mm) at depth `z` in front of a tilted wall.
    pub fn sphere_on_wall(z: f64) -> Self {
        Scene {
            surfaces: vec![
                Surface::Sphere {
                    centre: Vector3::new(0.0, 0.0, z + 90.0),
                    radius: 90.0,
                },
                Surface::Plane {
                    point: Vector3::new(0.0, 0.0, z + 250.0),
                    normal: Vector3::new(0.15, 0.05, -1.0).normalize(),
                },
            ],
            feature_mm: 6.0,
        }
    }

    /// The nearest point hit by a ray, if any.
    pub fn hit(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<Vector3<f64>> {
        let s = self
            .surfaces
            .iter()
            .filter_map(|s| s.intersect(origin, dir))
            .min_by(|a, b| a.total_cmp(b))?;
        Some(origin + dir * s)
    }

    /// The grey value (0..255) of the solid texture at a point.
    pub fn texture(&self, p: &Vector3<f64>) -> f32 {
        let q = p / self.feature_mm;
        let mut v = 0.0;
        let mut amp = 1.0;
        let mut scale = 1.0;
        let mut total = 0.0;
        for octave in 0..4 {
            v += amp * value_noise(q * scale, octave);
            total += amp;
            amp *= 0.55;
            scale *= 2.0;
        }
        (40.0 + 175.0 * v / total) as f32
    }

    /// Renders what `cam`, at `pose` (reference to camera: `X_cam = R X + t`), sees.
    pub fn render(
        &self,
        cam: &Camera,
        rotation: &Matrix3<f64>,
        t: &Vector3<f64>,
        size: ImageSize,
    ) -> ImageF32 {
        let rt = rotation.transpose();
        let origin = -(rt * t);
        ImageF32::from_fn(size.width as usize, size.height as usize, |u, v| {
            let mut acc = 0.0;
            for (du, dv) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                let ray = cam.ray(Vector2::new(u as f64 + du, v as f64 + dv));
                let dir = rt * ray;
                acc += self.hit(&origin, &dir).map_or(0.0, |p| self.texture(&p));
            }
            acc / 4.0
        })
    }

    /// Renders the left and right images of the rig.
    pub fn render_pair(&self, rig: &StereoRig) -> (ImageF32, ImageF32) {
        let l = self.render(
            &rig.left,
            &Matrix3::identity(),
            &Vector3::zeros(),
            rig.image_size,
        );
        let r = self.render(&rig.right, &rig.rotation, &rig.translation, rig.image_size);
        (l, r)
    }

    /// The 3D point (left camera frame) seen at a pixel of the left image.
    pub fn point_at_left_pixel(
        &self,
        rig: &StereoRig,
        pixel: Vector2<f64>,
    ) -> Option<Vector3<f64>> {
        self.hit(&Vector3::zeros(), &rig.left.ray(pixel))
    }

    /// True when `x` (left frame) is visible from the right camera (not occluded).
    pub fn visible_from_right(&self, rig: &StereoRig, x: &Vector3<f64>) -> bool {
        let c = rig.right_centre();
        let d = x - c;
        let dist = d.norm();
        match self.hit(&c, &(d / dist)) {
            Some(h) => ((h - c).norm() - dist).abs() < 1e-6 * dist.max(1.0),
            None => false,
        }
    }
}

/// A fronto-parallel plane pair (shortcut for tests).
pub fn render_plane_pair(rig: &StereoRig, z: f64) -> (ImageF32, ImageF32) {
    Scene::plane(z).render_pair(rig)
}

fn hash3(x: i64, y: i64, z: i64, seed: u64) -> f64 {
    let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (z as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
        ^ seed.wrapping_mul(0x27D4_EB2F_1656_67C5);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth (trilinear with smoothstep) value noise in 0..1.
fn value_noise(p: Vector3<f64>, seed: u64) -> f64 {
    let f = p.map(f64::floor);
    let t = p - f;
    let s = t.map(|v| v * v * (3.0 - 2.0 * v));
    let (x, y, z) = (f.x as i64, f.y as i64, f.z as i64);
    let mut acc = 0.0;
    for dz in 0..2 {
        for dy in 0..2 {
            for dx in 0..2 {
                let w = (if dx == 1 { s.x } else { 1.0 - s.x })
                    * (if dy == 1 { s.y } else { 1.0 - s.y })
                    * (if dz == 1 { s.z } else { 1.0 - s.z });
                acc += w * hash3(x + dx, y + dy, z + dz, seed);
            }
        }
    }
    acc
}
