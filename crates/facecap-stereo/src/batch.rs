//! Batch stereo annotation of files: finding each left landmark file's images, running
//! [`StereoAnnotator`] on the pair, writing the `.asf3d` training shape. The
//! `stereo-annotate batch` command is this module plus argument parsing and printing.
//!
//! # Finding the images
//! The left image is the landmark file's host image (the `.asf` host image line, or an
//! image with the same stem beside a `.pts` file; see
//! `facecap_core::formats::host_image_path`). The right image's name is the left's with
//! the left token of a [`NamingRule`] replaced by the right token (the last occurrence in
//! the file name, never in the folders): `face-L.png` -> `face-R.png`,
//! `left_007.jpg` -> `right_007.jpg`. With several rules, the first whose left token
//! occurs in the name and whose right image exists is used.
//!
//! # Completing pairs from a shape prior
//! [`complete_from_prior`] is an optional second pass over a batch's reports
//! (`stereo-annotate batch --fill-from-prior`): the batch's matches make a robust mean 3D
//! face ([`crate::prior`]), and every pair is completed against it: missing landmarks,
//! and accepted ones far from the aligned prior, get their depth from it (flagged
//! `from_prior` in the report, with a warning each), so that one bad landmark no longer
//! fails or spoils its pair. On face-synth's faces (3 subjects x 7 expressions) it takes
//! the batch from 6 of 21 pairs written (strict) or 21 with a mean 3D landmark error of
//! 3.48 mm and a worst of 424 mm (low-confidence matches used) to 21 written with a mean
//! of 1.56 mm and a worst of 12.8 mm.

use std::path::{Path, PathBuf};

use facecap_core::formats::{host_image_path, read_shape2, write_shape};
use facecap_core::imageops::load_gray;
use nalgebra::Vector3;

use crate::annotate::{AnnotateError, PairResult, StereoAnnotator};
use crate::matching::MatchStatus;
use crate::prior::{RELIABLE_CONFIDENCE, ShapePrior};
use facecap_capture::{NamingRule, find_right_file};
use facecap_core::aspect::training_shape;

/// What goes wrong with one pair of a batch (or with the batch's options).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error(transparent)]
    Pairing(#[from] facecap_capture::CaptureError),
    #[error("{}: no host image (and no image with the same name beside it)", .0.display())]
    NoHostImage(PathBuf),
    #[error(transparent)]
    Image(#[from] facecap_core::imageops::ImageOpsError),
    #[error("{}: {source}", path.display())]
    Shape {
        path: PathBuf,
        source: facecap_core::shape::ShapeError,
    },
    #[error(transparent)]
    Format(#[from] facecap_core::formats::FormatError),
    #[error(transparent)]
    Annotate(#[from] AnnotateError),
    #[error(transparent)]
    Aspect(#[from] facecap_core::aspect::AspectError),
    #[error(transparent)]
    Prior(#[from] crate::prior::PriorError),
}

/// One stereo pair's job and result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PairReport {
    pub landmarks: PathBuf,
    pub left_image: Option<PathBuf>,
    pub right_image: Option<PathBuf>,
    /// The `.asf3d` written, if the pair succeeded.
    pub output: Option<PathBuf>,
    /// Why the pair failed.
    pub error: Option<String>,
    /// Landmarks used despite a low confidence (with `use_low_confidence`).
    pub warnings: Vec<String>,
    pub points: Vec<PointReport>,
}

/// One landmark of a pair, for printing or JSON.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PointReport {
    pub index: usize,
    pub left: [f64; 2],
    pub rectified_left: [f64; 2],
    pub disparity: f64,
    pub confidence: f64,
    pub status: MatchStatus,
    pub right: Option<[f64; 2]>,
    pub xyz_mm: Option<[f64; 3]>,
    /// The depth comes from the shape prior ([`complete_from_prior`]), not from this
    /// match.
    #[serde(default)]
    pub from_prior: bool,
}

impl PairReport {
    /// True when the pair succeeded.
    pub fn ok(&self) -> bool {
        self.error.is_none()
    }

    /// The 3D points (mm, rectified left frame), when every landmark was matched.
    pub fn points_mm(&self) -> Option<Vec<Vector3<f64>>> {
        if self.points.is_empty() {
            return None;
        }
        self.points
            .iter()
            .map(|p| p.xyz_mm.map(Vector3::from))
            .collect()
    }
}

fn point_reports(r: &PairResult) -> Vec<PointReport> {
    r.points
        .iter()
        .enumerate()
        .map(|(index, p)| PointReport {
            index,
            left: [p.left_pixel.x, p.left_pixel.y],
            rectified_left: [p.matched.left.x, p.matched.left.y],
            disparity: p.matched.disparity,
            confidence: p.matched.confidence,
            status: p.matched.status,
            right: p.right_pixel.map(|v| [v.x, v.y]),
            xyz_mm: p
                .point_mm
                .filter(|_| p.is_usable())
                .map(|v| [v.x, v.y, v.z]),
            from_prior: false,
        })
        .collect()
}

/// Where the `.asf3d` of a landmark file goes: `out_dir` (or the landmark file's folder)
/// / the landmark file's stem + `.asf3d`.
pub fn output_path(landmarks: &Path, out_dir: Option<&Path>) -> PathBuf {
    let stem = landmarks.file_stem().unwrap_or_default();
    let dir = out_dir
        .map(Path::to_path_buf)
        .unwrap_or_else(|| landmarks.parent().unwrap_or(Path::new("")).to_path_buf());
    dir.join(stem).with_extension("asf3d")
}

/// Runs one pair: reads the landmarks and both images, annotates, and (when `write`)
/// writes the `.asf3d` atomically. Never panics on bad input; failures are in the report.
pub fn run_pair(
    annotator: &StereoAnnotator,
    landmarks: &Path,
    rules: &[NamingRule],
    out_dir: Option<&Path>,
    write: bool,
) -> PairReport {
    let mut report = PairReport {
        landmarks: landmarks.to_path_buf(),
        left_image: None,
        right_image: None,
        output: None,
        error: None,
        warnings: Vec::new(),
        points: Vec::new(),
    };
    let result = (|| -> Result<(), BatchError> {
        let shape = read_shape2(landmarks)?;
        let left = host_image_path(landmarks, &shape)
            .ok_or_else(|| BatchError::NoHostImage(landmarks.to_path_buf()))?;
        report.left_image = Some(left.clone());
        let right = find_right_file(&left, rules)?;
        report.right_image = Some(right.clone());
        let l = load_gray(&left)?;
        let r = load_gray(&right)?;
        match annotator.training_shape(&l, &r, &shape) {
            Ok((mut s3, res)) => {
                report.points = point_reports(&res);
                for (i, p) in res.points.iter().enumerate() {
                    if p.used && !p.matched.is_accepted() {
                        report.warnings.push(format!(
                            "landmark #{i} used with low confidence {:.3} (disparity {:.2})",
                            p.matched.confidence, p.matched.disparity
                        ));
                    }
                }
                if write {
                    let out = output_path(landmarks, out_dir);
                    let out_parent = out.parent().unwrap_or(Path::new(""));
                    s3.host_image = Some(host_image_relative_to(out_parent, &left));
                    write_shape(&out, &s3)?;
                    report.output = Some(out);
                }
                Ok(())
            }
            Err(AnnotateError::Rejected(rej)) => {
                // Report the per-point results too.
                let s = annotator.rig.image_size;
                if let Ok(px) = shape.to_pixels(s.width, s.height) {
                    report.points = point_reports(&annotator.annotate(&l, &r, &px.points));
                }
                Err(AnnotateError::Rejected(rej).into())
            }
            Err(e) => Err(e.into()),
        }
    })();
    report.error = result.err().map(|e| e.to_string());
    report
}

/// What [`complete_from_prior`] did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PriorSummary {
    /// Completely matched pairs the prior was made from.
    pub prior_shapes: usize,
    /// Pairs written (or, without writing, that would be).
    pub completed: usize,
    /// Landmarks without a match that got their depth from the prior.
    pub filled: usize,
    /// Accepted landmarks dropped as outliers (farther than the threshold from the aligned
    /// prior) that got their depth from the prior.
    pub dropped: usize,
}

/// The second pass of a batch with a shape prior (see the module documentation): builds
/// the prior from the reports of completely accepted pairs and completes every pair that
/// reached matching, writing its `.asf3d` (when `write`) and rewriting its report. Only
/// [`MatchStatus::Accepted`] landmarks count as matched. Fails when the batch has fewer
/// complete pairs than [`crate::prior::MIN_PRIOR_SHAPES`].
pub fn complete_from_prior(
    annotator: &StereoAnnotator,
    reports: &mut [PairReport],
    out_dir: Option<&Path>,
    write: bool,
    outlier_mm: f64,
) -> Result<PriorSummary, BatchError> {
    if !(outlier_mm.is_finite() && outlier_mm > 0.0) {
        return Err(crate::prior::PriorError::BadThreshold(outlier_mm).into());
    }
    let known = |r: &PairReport| -> Vec<Option<Vector3<f64>>> {
        r.points
            .iter()
            .map(|p| {
                p.xyz_mm
                    .filter(|_| p.status == MatchStatus::Accepted)
                    .map(Vector3::from)
            })
            .collect()
    };
    let matched: Vec<&PairReport> = reports.iter().filter(|r| !r.points.is_empty()).collect();
    let shapes: Vec<Vec<Option<Vector3<f64>>>> = matched.iter().map(|r| known(r)).collect();
    let reliable: Vec<Vec<bool>> = matched
        .iter()
        .map(|r| {
            r.points
                .iter()
                .map(|p| p.confidence >= RELIABLE_CONFIDENCE)
                .collect()
        })
        .collect();
    let prior = ShapePrior::from_shapes(&shapes, Some(&reliable))?;
    let mut summary = PriorSummary {
        prior_shapes: prior.shapes,
        completed: 0,
        filled: 0,
        dropped: 0,
    };
    let k = annotator.rectification.left_intrinsics();
    let size = annotator.rig.image_size;
    for report in reports.iter_mut() {
        if report.points.is_empty() {
            continue; // it failed before matching (files, sizes): nothing to complete
        }
        let rays: Vec<Vector3<f64>> = report
            .points
            .iter()
            .map(|p| {
                let n = k.to_normalised(nalgebra::Vector2::new(
                    p.rectified_left[0],
                    p.rectified_left[1],
                ));
                Vector3::new(n.x, n.y, 1.0)
            })
            .collect();
        let completion = match prior.complete(&known(report), &rays, outlier_mm) {
            Ok(c) => c,
            Err(e) => {
                report.error = Some(format!("shape prior: {e}"));
                report.output = None;
                continue;
            }
        };
        let result = (|| -> Result<Option<PathBuf>, BatchError> {
            let shape = read_shape2(&report.landmarks)?;
            let px =
                shape
                    .to_pixels(size.width, size.height)
                    .map_err(|source| BatchError::Shape {
                        path: report.landmarks.clone(),
                        source,
                    })?;
            let mut s3 = training_shape(&px, &completion.points, size.width, size.height)?;
            if !write {
                return Ok(None);
            }
            let out = output_path(&report.landmarks, out_dir);
            if let Some(left) = &report.left_image {
                let out_parent = out.parent().unwrap_or(Path::new(""));
                s3.host_image = Some(host_image_relative_to(out_parent, left));
            }
            write_shape(&out, &s3)?;
            Ok(Some(out))
        })();
        match result {
            Ok(out) => {
                report.output = out;
                report.error = None;
                report.warnings.clear();
                for (i, p) in report.points.iter_mut().enumerate() {
                    let q = completion.points[i];
                    if completion.filled.contains(&i) {
                        report.warnings.push(format!(
                            "landmark #{i} ({:?}, confidence {:.3}): depth {:.1} mm from the shape prior",
                            p.status, p.confidence, q.z
                        ));
                    } else if completion.dropped.contains(&i) {
                        report.warnings.push(format!(
                            "landmark #{i}: matched depth {:.1} mm disagrees with the shape prior (over {outlier_mm} mm); depth {:.1} mm from the prior",
                            p.xyz_mm.map_or(f64::NAN, |v| v[2]),
                            q.z
                        ));
                    }
                    p.from_prior = completion.from_prior(i);
                    p.xyz_mm = Some([q.x, q.y, q.z]);
                }
                summary.completed += 1;
                summary.filled += completion.filled.len();
                summary.dropped += completion.dropped.len();
            }
            Err(e) => {
                report.error = Some(e.to_string());
                report.output = None;
            }
        }
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_paths() {
        assert_eq!(
            output_path(Path::new("d/face-L.asf"), None),
            PathBuf::from("d/face-L.asf3d")
        );
        assert_eq!(
            output_path(Path::new("d/face-L.pts"), Some(Path::new("o"))),
            PathBuf::from("o/face-L.asf3d")
        );
    }
}

/// The host image path to write into a shape file in `dir`: relative to `dir` (as
/// AAM-API resolves host images), or absolute when no relative path exists (e.g. on
/// another drive).
pub fn host_image_relative_to(dir: &Path, image: &Path) -> PathBuf {
    let canon = |p: &Path| {
        std::fs::canonicalize(if p.as_os_str().is_empty() {
            Path::new(".")
        } else {
            p
        })
    };
    let (Ok(dir), Ok(image)) = (canon(dir), canon(image)) else {
        return image.to_path_buf();
    };
    let d: Vec<_> = dir.components().collect();
    let i: Vec<_> = image.components().collect();
    let common = d.iter().zip(&i).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return image;
    }
    let mut rel = PathBuf::new();
    for _ in common..d.len() {
        rel.push("..");
    }
    for c in &i[common..] {
        rel.push(c);
    }
    rel
}

#[cfg(test)]
mod host_image_tests {
    use super::*;

    #[test]
    fn host_image_paths_are_relative_to_the_shape_folder() {
        let t = tempfile::tempdir().unwrap();
        let faces = t.path().join("db/faces");
        let shapes = t.path().join("shapes");
        std::fs::create_dir_all(&faces).unwrap();
        std::fs::create_dir_all(&shapes).unwrap();
        let img = faces.join("a.left.png");
        std::fs::write(&img, b"x").unwrap();
        assert_eq!(
            host_image_relative_to(&shapes, &img),
            PathBuf::from("../db/faces/a.left.png")
        );
        assert_eq!(
            host_image_relative_to(&faces, &img),
            PathBuf::from("a.left.png")
        );
        // The relative path resolves to the image from the shape folder.
        let back = shapes.join(host_image_relative_to(&shapes, &img));
        assert_eq!(
            std::fs::canonicalize(back).unwrap(),
            std::fs::canonicalize(&img).unwrap()
        );
    }
}
