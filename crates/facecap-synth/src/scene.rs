//! Scenes: a posed head under a light in front of a background, seen by a stereo rig or
//! a single camera, and the landmark ground truth that goes with the pictures.
//!
//! # Ground truth
//! The landmarks are mesh vertices. Their 3D positions are the very positions the
//! rasterizer draws (the posed mesh in the reference frame = the left camera's frame), and
//! their 2D positions come from the same call the rasterizer makes per vertex,
//! `camera.project(pose.transform(X))` of [`facecap_camera::camera::Camera`]: the image
//! and the ground truth are one computation. Reprojecting the written 3D points through
//! the written calibration therefore reproduces the written 2D points to rounding
//! (the files hold shortest round-trip decimals, so in practice exactly).
//!
//! A landmark is *visible* in a view when it projects inside the image and the z-buffer's
//! nearest surface in its pixel is not more than [`VISIBILITY_TOLERANCE_MM`] in front of
//! it.

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::camera::{Camera, Pose, StereoRig, rotation_ypr_deg};
use crate::expression::Weights;
use crate::head::Head;
use crate::raster::{Background, Frame, Light, RenderOptions, View, render};
use facecap_core::rng::Rng;

/// Depth tolerance of the visibility test (mm).
pub const VISIBILITY_TOLERANCE_MM: f64 = 3.0;

/// Where the head is: the head frame's origin in the reference frame (mm) and its
/// rotation in degrees: yaw about the head's up axis (positive turns the face towards the
/// reference frame's +x, i.e. the image's right), pitch about its left axis (positive
/// tilts the face down), roll about the face axis (positive turns the head
/// counter-clockwise in the image).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeadPose {
    pub position_mm: [f64; 3],
    pub yaw_deg: f64,
    pub pitch_deg: f64,
    pub roll_deg: f64,
}

/// Distance from the head frame's origin (skull centre depth) to the face's front plane
/// at the eyes (mm), used to place faces at a given distance.
pub const FACE_DEPTH_MM: f64 = 88.0;

impl HeadPose {
    /// A head facing the reference camera with its eyes `distance` mm away, centred at
    /// (x, y) mm.
    pub fn facing(x: f64, y: f64, distance: f64) -> Self {
        HeadPose {
            position_mm: [x, y, distance + FACE_DEPTH_MM],
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
        }
    }

    /// The head-to-reference transform: `X_ref = R X_head + t` with
    /// `R = diag(1, -1, -1) · Rz(roll) Rx(pitch) Ry(yaw)`: the head's y up becomes the
    /// camera's y down and its z out of the face points at the camera.
    pub fn pose(&self) -> Pose {
        let flip = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        Pose {
            rotation: flip * rotation_ypr_deg(self.yaw_deg, self.pitch_deg, self.roll_deg),
            translation: Vector3::from(self.position_mm),
        }
    }
}

/// Landmark ground truth of one shot.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LandmarkTruth {
    /// Landmark names, in scheme order.
    pub names: Vec<String>,
    /// 3D positions in the reference (left camera) frame, mm.
    pub points_mm: Vec<[f64; 3]>,
    /// Pixel positions per view (through the lens), centre of the top-left pixel at (0, 0).
    pub pixels: Vec<Vec<[f64; 2]>>,
    /// Visibility per view.
    pub visible: Vec<Vec<bool>>,
}

/// One rendered shot: a frame per view and the landmark truth.
#[derive(Debug, Clone)]
pub struct Shot {
    pub frames: Vec<Frame>,
    pub truth: LandmarkTruth,
}

/// Everything about how a shot looks besides the head and its pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Look {
    pub light: Light,
    pub background: Background,
    pub options: RenderOptions,
}

/// The views of a stereo rig: the left camera at the reference frame, the right at
/// `X_right = R X_left + T`.
pub fn stereo_views(rig: &StereoRig) -> [View; 2] {
    let (w, h) = (rig.image_size.width, rig.image_size.height);
    [
        View {
            camera: rig.left,
            pose: Pose::identity(),
            width: w,
            height: h,
        },
        View {
            camera: rig.right,
            pose: rig.right_pose(),
            width: w,
            height: h,
        },
    ]
}

/// A single camera at the reference frame.
pub fn mono_view(camera: Camera, width: u32, height: u32) -> View {
    View {
        camera,
        pose: Pose::identity(),
        width,
        height,
    }
}

/// Renders a head seen by the given views, with the ground truth of the landmark
/// vertices `landmarks` (vertex indices; names for the record).
pub fn render_shot(
    head: &dyn Head,
    names: &[String],
    landmarks: &[u32],
    weights: &Weights,
    pose: &HeadPose,
    views: &[View],
    look: &Look,
) -> Shot {
    let mesh = head.render_mesh(weights, &pose.pose());
    let points: Vec<Vector3<f64>> = landmarks
        .iter()
        .map(|&i| {
            mesh.positions
                .get(i as usize)
                .copied()
                .unwrap_or_else(Vector3::zeros)
        })
        .collect();
    let mut frames = Vec::with_capacity(views.len());
    let mut pixels = Vec::with_capacity(views.len());
    let mut visible = Vec::with_capacity(views.len());
    for view in views {
        let f = render(
            &mesh,
            head.textures(),
            &look.light,
            &look.background,
            view,
            &look.options,
        );
        let mut px = Vec::with_capacity(points.len());
        let mut vis = Vec::with_capacity(points.len());
        for p in &points {
            let (q, v) = project_and_test(view, &f, p);
            px.push(q);
            vis.push(v);
        }
        frames.push(f);
        pixels.push(px);
        visible.push(vis);
    }
    Shot {
        frames,
        truth: LandmarkTruth {
            names: names.to_vec(),
            points_mm: points.iter().map(|p| [p.x, p.y, p.z]).collect(),
            pixels,
            visible,
        },
    }
}

/// The pixel of a reference-frame point in a view (the rasterizer's projection) and
/// whether it is visible in the rendered frame.
pub fn project_and_test(view: &View, frame: &Frame, p: &Vector3<f64>) -> ([f64; 2], bool) {
    let c = view.pose.transform(p);
    match view.camera.project(&c) {
        Some(q) => {
            let (ix, iy) = (q.x.round() as i64, q.y.round() as i64);
            let vis = match frame.depth_at(ix, iy) {
                Some(d) => c.z <= d as f64 + VISIBILITY_TOLERANCE_MM,
                None => false,
            };
            ([q.x, q.y], vis)
        }
        None => ([f64::NAN, f64::NAN], false),
    }
}

/// A random light: direction within about 40° of the camera's viewing axis, from above
/// more often than from below; diffuse intensity 0.6-0.95, ambient 0.15-0.3.
pub fn random_light(rng: &mut Rng) -> Light {
    let az = rng.range(0.0, 2.0 * std::f64::consts::PI);
    let el = rng.range(0.1, 0.7);
    let d = Vector3::new(
        libm::sin(el) * libm::cos(az),
        -libm::sin(el) * libm::sin(az).abs() * 0.8 + libm::sin(el) * libm::sin(az) * 0.2,
        -libm::cos(el),
    )
    .normalize();
    Light {
        direction: [d.x, d.y, d.z],
        intensity: rng.range(0.6, 0.95),
        ambient: rng.range(0.15, 0.3),
    }
}

/// A random head pose in front of a stereo rig: eyes 400-500 mm from the left camera,
/// facing the middle of the baseline (so the left view sees the face slightly from the
/// side), with a few degrees of yaw, pitch and roll.
pub fn random_stereo_pose(rng: &mut Rng, baseline_mm: f64) -> HeadPose {
    let mut p = HeadPose::facing(
        baseline_mm * 0.5 + rng.range(-10.0, 10.0),
        rng.range(-8.0, 8.0) + 15.0,
        rng.range(400.0, 500.0),
    );
    p.yaw_deg = rng.range(-6.0, 6.0);
    p.pitch_deg = rng.range(-5.0, 5.0);
    p.roll_deg = rng.range(-4.0, 4.0);
    p
}

/// Pixel distance between two pixel lists (max), for tests.
pub fn max_pixel_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (Vector2::from(*p) - Vector2::from(*q)).norm())
        .fold(0.0, f64::max)
}
