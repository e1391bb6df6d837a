//! Synthetic training sets with known shape and texture modes, for tests and benchmarks.
//!
//! A face-like planar pattern is painted (piecewise-affine, through
//! [`facecap_core::warp::paint_texture`]) onto a textured background under a shape made
//! from a base shape and two known shape modes, at a known pose, with two known texture
//! modes and a random gain and offset. The base shape is an outline of 12 points around
//! five interior points (two eyes, nose tip, two mouth corners); it has depth (a dome),
//! and the first shape mode moves the jaw forward as it opens, so 3D models can be
//! checked too.

use facecap_core::imageops::ImageF32;

use crate::pyramid::ImagePyramid;
use facecap_core::rng::Rng;
use facecap_core::shape::{Coordinates, PointInfo, PointType, Shape2, Shape3};
use facecap_core::triangulation::delaunay;
use facecap_core::warp::{ReferenceFrame, paint_texture};
use nalgebra::{Vector2, Vector3};

use crate::error::{AamError, Result};
use crate::training::{TrainingExample, TrainingSet};

facecap_core::with_defaults! {
    /// What to generate.
    #[derive(Debug, Clone, PartialEq)]
    pub struct SyntheticSpec {
        /// Number of images.
        pub images: usize = 12,
        /// Image width.
        pub width: usize = 160,
        /// Image height.
        pub height: usize = 120,
        /// Width of the base face, pixels.
        pub face_width: f64 = 60.0,
        /// Standard deviations of the two shape modes (in units of the mode fields, about a
        /// pixel per unit at face width 60).
        pub shape_sd: [f64; 2] = [4.0, 2.5],
        /// Standard deviations of the two texture modes.
        pub texture_sd: [f64; 2] = [1.0, 1.0],
        /// Random pose jitter (translation ±6 px, scale 0.9-1.1, rotation ±6°).
        pub pose_jitter: bool = true,
        /// Random gain (0.8-1.2) and offset (±15).
        pub photometric_jitter: bool = true,
        /// Give the shapes depth.
        pub depth: bool = false,
        /// Pyramid levels to build per image.
        pub levels: usize = 1,
        /// Random seed.
        pub seed: u64 = 7,
    }
}

/// The ground truth of one synthetic image.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticTruth {
    /// Shape mode amplitudes.
    pub b: [f64; 2],
    /// Texture mode amplitudes.
    pub t: [f64; 2],
    /// Scale, angle (radians), translation of the face.
    pub pose: (f64, f64, f64, f64),
}

/// The base shape in units of the face width (centred, x in [-0.5, 0.5]).
fn base_unit() -> Vec<Vector3<f64>> {
    let mut p = Vec::new();
    for i in 0..12 {
        let a = 2.0 * std::f64::consts::PI * i as f64 / 12.0;
        let (x, y) = (0.5 * a.cos(), 0.62 * a.sin());
        p.push(Vector3::new(x, y, 0.0));
    }
    p.push(Vector3::new(-0.2, -0.15, 0.0)); // 12 right eye (image left)
    p.push(Vector3::new(0.2, -0.15, 0.0)); // 13 left eye
    p.push(Vector3::new(0.0, 0.08, 0.0)); // 14 nose tip
    p.push(Vector3::new(-0.17, 0.3, 0.0)); // 15 mouth corner
    p.push(Vector3::new(0.17, 0.3, 0.0)); // 16 mouth corner
    for q in &mut p {
        let r2 = (q.x / 0.5).powi(2) + (q.y / 0.62).powi(2);
        q.z = 0.35 * (1.0 - r2).max(0.0)
            + if q.x.abs() < 1e-9 && q.y > 0.0 {
                0.1
            } else {
                0.0
            };
    }
    p
}

/// The two shape mode fields in units of the face width per unit amplitude / 60.
fn mode_fields() -> [Vec<Vector3<f64>>; 2] {
    let base = base_unit();
    let u = 1.0 / 60.0;
    // Mode 0: the lower face stretches down and forward ("jaw open").
    let m0: Vec<Vector3<f64>> = base
        .iter()
        .map(|p| {
            let w = (p.y + 0.1).max(0.0);
            Vector3::new(0.0, 1.6 * w * u * 2.0, 0.8 * w * u * 2.0)
        })
        .collect();
    // Mode 1: mouth corners and eyes move apart (a smile), outline unchanged.
    let mut m1 = vec![Vector3::zeros(); base.len()];
    m1[15] = Vector3::new(-u, -0.5 * u, 0.0);
    m1[16] = Vector3::new(u, -0.5 * u, 0.0);
    m1[12] = Vector3::new(-0.4 * u, 0.0, 0.0);
    m1[13] = Vector3::new(0.4 * u, 0.0, 0.0);
    [m0, m1]
}

/// The point records: outline closed path 0, each interior point its own path.
fn point_info() -> Vec<PointInfo> {
    let mut info = Vec::new();
    for i in 0..12 {
        info.push(PointInfo {
            path: 0,
            point_type: PointType(0),
            connects_from: (i + 11) % 12,
            connects_to: (i + 1) % 12,
            user: None,
        });
    }
    for i in 12..17 {
        info.push(PointInfo {
            path: (i - 11) as u32,
            point_type: PointType(PointType::INTERIOR),
            connects_from: i,
            connects_to: i,
            user: None,
        });
    }
    info
}

/// A synthetic landmark scheme for the set (17 points, eyes 12 and 13 normalise).
pub const SCHEME_TOML: &str = r#"
name = "synthetic-17"
description = "facecap-aam synthetic face: 12 outline points, eyes, nose tip, mouth corners"
points = 17
normalisation = [12, 13]
[groups]
outer_eye_corners = [12, 13]
"#;

/// The texture of the face at normalised position `(u, v)` in `[0, 1]²` of the base
/// shape's bounding box, with texture mode amplitudes `t`.
pub fn texture_value(u: f64, v: f64, t: [f64; 2]) -> f64 {
    let tau = 2.0 * std::f64::consts::PI;
    let blob = |cu: f64, cv: f64, r: f64| (-((u - cu).powi(2) + (v - cv).powi(2)) / (r * r)).exp();
    let base = 130.0 + 30.0 * (tau * 0.8 * u).sin() * (tau * 0.9 * v).cos()
        - 70.0 * blob(0.3, 0.38, 0.07)
        - 70.0 * blob(0.7, 0.38, 0.07)
        - 50.0 * blob(0.5, 0.75, 0.1)
        + 30.0 * blob(0.5, 0.55, 0.06);
    base + 25.0 * t[0] * (tau * u).cos() + 25.0 * t[1] * (2.0 * v - 1.0)
}

/// The texture modes as functions (for tests): the derivatives of [`texture_value`].
pub fn texture_mode(k: usize, u: f64, v: f64) -> f64 {
    let tau = 2.0 * std::f64::consts::PI;
    match k {
        0 => (tau * u).cos(),
        _ => 2.0 * v - 1.0,
    }
}

fn background(x: f64, y: f64) -> f64 {
    90.0 + 40.0 * (x * 0.11).sin() * (y * 0.07).cos() + 25.0 * ((x + 2.0 * y) * 0.05).sin()
}

/// The base shape and mode fields in pixels for a spec (centred at the origin).
pub fn base_and_modes(spec: &SyntheticSpec) -> (Vec<Vector3<f64>>, [Vec<Vector3<f64>>; 2]) {
    let f = spec.face_width;
    let zf = if spec.depth { 1.0 } else { 0.0 };
    let scale = |v: &Vec<Vector3<f64>>| -> Vec<Vector3<f64>> {
        v.iter()
            .map(|p| Vector3::new(p.x * f, p.y * f, p.z * f * zf))
            .collect()
    };
    let [m0, m1] = mode_fields();
    (scale(&base_unit()), [scale(&m0), scale(&m1)])
}

/// Renders one image and its shape (pixels).
pub fn render(
    spec: &SyntheticSpec,
    truth: &SyntheticTruth,
    gain: f64,
    offset: f64,
) -> Result<(ImageF32, Shape3)> {
    let (base, modes) = base_and_modes(spec);
    let (s, a, tx, ty) = truth.pose;
    let (ca, sa) = (a.cos(), a.sin());
    let centre = Vector2::new(spec.width as f64 / 2.0, spec.height as f64 / 2.0);
    let pts: Vec<Vector3<f64>> = base
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let q = p + modes[0][i] * truth.b[0] + modes[1][i] * truth.b[1];
            Vector3::new(
                s * (ca * q.x - sa * q.y) + tx + centre.x,
                s * (sa * q.x + ca * q.y) + ty + centre.y,
                s * q.z,
            )
        })
        .collect();
    // The pattern frame: the base shape moved to positive coordinates.
    let lo = base.iter().fold(Vector2::new(f64::MAX, f64::MAX), |m, p| {
        Vector2::new(m.x.min(p.x), m.y.min(p.y))
    });
    let hi = base.iter().fold(Vector2::new(f64::MIN, f64::MIN), |m, p| {
        Vector2::new(m.x.max(p.x), m.y.max(p.y))
    });
    let fpts: Vec<Vector2<f64>> = base
        .iter()
        .map(|p| Vector2::new(p.x - lo.x + 1.0, p.y - lo.y + 1.0))
        .collect();
    let tri = delaunay(&fpts)?;
    let frame = ReferenceFrame::new(&Shape2::from_points(fpts, Coordinates::Pixels), tri)?;
    let (w, h) = (hi.x - lo.x, hi.y - lo.y);
    let tex: Vec<f32> = frame
        .pixels()
        .iter()
        .map(|px| {
            let u = (px.x as f64 - 1.0) / w;
            let v = (px.y as f64 - 1.0) / h;
            (gain * texture_value(u, v, truth.t) + offset) as f32
        })
        .collect();
    let mut img = ImageF32::from_fn(spec.width, spec.height, |x, y| {
        (gain * background(x as f64, y as f64) + offset) as f32
    });
    let target = Shape2::from_points(
        pts.iter().map(|p| Vector2::new(p.x, p.y)).collect(),
        Coordinates::Pixels,
    );
    paint_texture(&frame, &target, &tex, &mut img)?;
    let shape = Shape3 {
        points: pts,
        info: point_info(),
        coordinates: Coordinates::Pixels,
        host_image: None,
    };
    Ok((img, shape))
}

/// Random truths for a spec.
pub fn truths(spec: &SyntheticSpec) -> Vec<(SyntheticTruth, f64, f64)> {
    let mut rng = Rng::new(spec.seed);
    (0..spec.images)
        .map(|_| {
            let b = [
                rng.normal() * spec.shape_sd[0],
                rng.normal() * spec.shape_sd[1],
            ];
            let t = [
                rng.normal() * spec.texture_sd[0],
                rng.normal() * spec.texture_sd[1],
            ];
            let pose = if spec.pose_jitter {
                (
                    rng.range(0.9, 1.1),
                    rng.range(-6.0, 6.0).to_radians(),
                    rng.range(-6.0, 6.0),
                    rng.range(-6.0, 6.0),
                )
            } else {
                (1.0, 0.0, 0.0, 0.0)
            };
            let (gain, offset) = if spec.photometric_jitter {
                (rng.range(0.8, 1.2), rng.range(-15.0, 15.0))
            } else {
                (1.0, 0.0)
            };
            (SyntheticTruth { b, t, pose }, gain, offset)
        })
        .collect()
}

/// A training set (and its truths) for a spec.
pub fn make_training_set_with_truth(
    spec: &SyntheticSpec,
) -> Result<(TrainingSet, Vec<SyntheticTruth>)> {
    if spec.images < 2 {
        return Err(AamError::Training(
            "a synthetic set needs at least 2 images".into(),
        ));
    }
    let mut examples = Vec::new();
    let mut out = Vec::new();
    for (i, (t, gain, offset)) in truths(spec).into_iter().enumerate() {
        let (img, shape) = render(spec, &t, gain, offset)?;
        let pyramid = ImagePyramid::grey(img, spec.levels.max(1))?;
        examples.push(TrainingExample {
            shape_path: format!("synthetic/{i:03}.asf3d").into(),
            image_path: format!("synthetic/{i:03}.png").into(),
            shape,
            pyramid,
            mirrored: false,
            scale: 1.0,
            origin: nalgebra::Vector2::zeros(),
        });
        out.push(t);
    }
    Ok((TrainingSet { examples }, out))
}

/// A training set for a spec.
pub fn make_training_set(spec: &SyntheticSpec) -> Result<TrainingSet> {
    Ok(make_training_set_with_truth(spec)?.0)
}

/// Writes a synthetic set into a folder as `NNN.png` (grey) and `NNN.asf3d` (or `.asf`
/// with `flat`) naming its host image; returns the shape files.
pub fn write_training_folder(
    spec: &SyntheticSpec,
    dir: &std::path::Path,
    flat: bool,
) -> Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| AamError::Io {
        path: dir.to_path_buf(),
        source: e,
    })?;
    let mut out = Vec::new();
    for (i, (t, gain, offset)) in truths(spec).into_iter().enumerate() {
        let (img, shape) = render(spec, &t, gain, offset)?;
        let png = dir.join(format!("{i:03}.png"));
        facecap_core::imageops::save_gray(&img, &png)?;
        let mut rel = shape
            .to_relative(spec.width as u32, spec.height as u32)
            .map_err(|e| AamError::Training(e.to_string()))?;
        rel.host_image = Some(format!("{i:03}.png").into());
        let p = dir.join(format!("{i:03}.{}", if flat { "asf" } else { "asf3d" }));
        facecap_core::formats::write_shape(&p, &rel)?;
        out.push(p);
    }
    Ok(out)
}
