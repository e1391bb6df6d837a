//! Writing the database's files, all atomically: PNG images, landmark shapes (`.asf`,
//! `.asf3d`), ground-truth JSON and the scheme file.
//!
//! # The `.asf3d` training shape
//! [`training_shape`] is *the* definition of the generator's `.asf3d` ground truth, and it
//! is the one `stereo-annotate` applies: the thesis's aspect-ratio step
//! ([`facecap_core::aspect::training_shape`]). The true 3D landmarks (mm, left camera
//! frame) are aligned by a similarity Procrustes fit onto the left-image annotation lifted
//! to `z = 0` (pixels); x and y of the result are the annotation's divided by the image
//! width and height, and z is the aligned depth, in pixels. For a face roughly parallel to
//! the image this is `z_px ≈ (Z_mm - mean Z) · f / mean Z` up to sign (z grows away from
//! the alignment's plane): the local pixels-per-millimetre scale at the face's depth.

use std::path::Path;

use facecap_core::shape::{Coordinates, PointInfo, PointType, Shape2, Shape3};
use nalgebra::{Vector2, Vector3};

use crate::SynthError;
use crate::raster::Frame;

/// Writes a frame as an 8-bit PNG (grey, or RGB when `colour`), atomically.
pub fn write_png(path: &Path, frame: &Frame, colour: bool) -> Result<(), SynthError> {
    let (w, h) = (frame.width, frame.height);
    let mut bytes: Vec<u8> = Vec::new();
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Default,
        image::codecs::png::FilterType::Adaptive,
    );
    use image::ImageEncoder;
    let res = if colour {
        enc.write_image(&frame.to_rgb8(), w, h, image::ExtendedColorType::Rgb8)
    } else {
        enc.write_image(&frame.to_gray8(), w, h, image::ExtendedColorType::L8)
    };
    res.map_err(|e| SynthError::Image {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    write_bytes(path, &bytes)
}

/// Writes bytes atomically, with the path in the error.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), SynthError> {
    facecap_core::fsutil::write_atomic(path, bytes).map_err(|source| SynthError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a value as pretty JSON (with a final newline), atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), SynthError> {
    let mut s =
        serde_json::to_string_pretty(value).map_err(|e| SynthError::Invalid(e.to_string()))?;
    s.push('\n');
    write_bytes(path, s.as_bytes())
}

/// AAM-API point info for a scheme's landmarks: one path per group among the brows, eyes,
/// outer and inner lips (brows open, the others closed; the inner lips a hole), in
/// group order; points in no group get a path of their own.
pub fn scheme_point_info(scheme: &facecap_core::scheme::Scheme) -> Vec<PointInfo> {
    let n = scheme.points();
    let mut info: Vec<Option<PointInfo>> = vec![None; n];
    let groups = [
        ("right_eyebrow", true, false),
        ("left_eyebrow", true, false),
        ("right_eye", false, false),
        ("left_eye", false, false),
        ("outer_lips", false, false),
        ("inner_lips", false, true),
    ];
    let mut path = 0u32;
    for (name, open, hole) in groups {
        let Some(idx) = scheme.group(name) else {
            continue;
        };
        let m = idx.len();
        for (k, &i) in idx.iter().enumerate() {
            if i >= n || info[i].is_some() {
                continue;
            }
            let mut t = 0;
            if open {
                t |= PointType::OPEN_PATH;
            }
            if hole {
                t |= PointType::HOLE;
            }
            let from = if open && k == 0 {
                i
            } else {
                idx[(k + m - 1) % m]
            };
            let to = if open && k + 1 == m {
                i
            } else {
                idx[(k + 1) % m]
            };
            info[i] = Some(PointInfo {
                path,
                point_type: PointType(t),
                connects_from: from,
                connects_to: to,
                user: None,
            });
        }
        path += 1;
    }
    info.into_iter()
        .enumerate()
        .map(|(i, p)| {
            p.unwrap_or_else(|| {
                path += 1;
                PointInfo {
                    path: path - 1,
                    point_type: PointType(PointType::OPEN_PATH),
                    connects_from: i,
                    connects_to: i,
                    user: None,
                }
            })
        })
        .collect()
}

/// The left-image annotation as a pixel shape with the scheme's paths.
pub fn annotation(pixels: &[[f64; 2]], info: &[PointInfo], host: Option<&str>) -> Shape2 {
    Shape2 {
        points: pixels.iter().map(|p| Vector2::new(p[0], p[1])).collect(),
        info: info.to_vec(),
        coordinates: Coordinates::Pixels,
        host_image: host.map(Into::into),
    }
}

/// Writes the annotation as an AAM-API `.asf` (relative coordinates).
pub fn write_asf(path: &Path, shape: &Shape2, width: u32, height: u32) -> Result<(), SynthError> {
    let rel = shape
        .to_relative(width, height)
        .map_err(|e| SynthError::Invalid(e.to_string()))?;
    let s3 = rel
        .lift(None)
        .map_err(|e| SynthError::Invalid(e.to_string()))?;
    facecap_core::formats::write_shape(path, &s3).map_err(|e| SynthError::Format(e.to_string()))
}

/// The `.asf3d` training shape of an annotation (pixels) and its true 3D points (mm):
/// the thesis's aspect-ratio step, exactly as `stereo-annotate` computes it (see the
/// module docs).
pub fn training_shape(
    annotation: &Shape2,
    points_mm: &[[f64; 3]],
    width: u32,
    height: u32,
) -> Result<Shape3, SynthError> {
    let pts: Vec<Vector3<f64>> = points_mm.iter().map(|p| Vector3::from(*p)).collect();
    facecap_core::aspect::training_shape(annotation, &pts, width, height)
        .map_err(|e| SynthError::Invalid(format!("aspect-ratio step: {e}")))
}

/// Writes a `.asf3d` training shape.
pub fn write_asf3d(path: &Path, shape: &Shape3) -> Result<(), SynthError> {
    facecap_core::formats::write_shape(path, shape).map_err(|e| SynthError::Format(e.to_string()))
}
