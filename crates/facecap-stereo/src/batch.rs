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

use std::path::{Path, PathBuf};

use facecap_core::formats::{host_image_path, read_shape2, write_shape};
use nalgebra::Vector3;

use crate::annotate::{AnnotateError, PairResult, StereoAnnotator};
use crate::image::{GrayF32, to_gray_f32};
use crate::matching::MatchStatus;

/// A left/right file-name token pair.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NamingRule {
    pub left: String,
    pub right: String,
}

impl NamingRule {
    /// Parses `LEFT:RIGHT` (e.g. `-L:-R`, `left:right`).
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.split_once(':') {
            Some((l, r)) if !l.is_empty() && !r.is_empty() && l != r => Ok(NamingRule {
                left: l.to_string(),
                right: r.to_string(),
            }),
            _ => Err(format!(
                "naming rule '{s}' must be LEFT:RIGHT with two different non-empty tokens, e.g. -L:-R"
            )),
        }
    }

    /// The rules tried by default: `-L:-R`, `_L:_R`, `-l:-r`, `_l:_r`, `.left:.right`
    /// (facecap-synth's `NAME.left.png`), `left:right`, `Left:Right`, `LEFT:RIGHT`.
    pub fn defaults() -> Vec<NamingRule> {
        [
            "-L:-R",
            "_L:_R",
            "-l:-r",
            "_l:_r",
            ".left:.right",
            "left:right",
            "Left:Right",
            "LEFT:RIGHT",
        ]
        .iter()
        .map(|s| NamingRule::parse(s).expect("valid"))
        .collect()
    }

    /// The right file's path for a left one, if the left token is in its file name.
    pub fn right_of(&self, left: &Path) -> Option<PathBuf> {
        let name = left.file_name()?.to_str()?;
        let i = name.rfind(&self.left)?;
        let new = format!(
            "{}{}{}",
            &name[..i],
            self.right,
            &name[i + self.left.len()..]
        );
        Some(left.with_file_name(new))
    }
}

/// The right image of a left one by the first matching rule whose file exists.
pub fn find_right_image(left: &Path, rules: &[NamingRule]) -> Result<PathBuf, String> {
    let mut tried = Vec::new();
    for r in rules {
        if let Some(p) = r.right_of(left) {
            if p.is_file() {
                return Ok(p);
            }
            tried.push(p.display().to_string());
        }
    }
    if tried.is_empty() {
        let toks: Vec<&str> = rules.iter().map(|r| r.left.as_str()).collect();
        Err(format!(
            "{}: the file name has none of the left tokens {toks:?} (set the naming rule)",
            left.display()
        ))
    } else {
        Err(format!("no right image: tried {}", tried.join(", ")))
    }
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
        })
        .collect()
}

/// Loads an image as grey `f32`.
pub fn load_gray(path: &Path) -> Result<GrayF32, String> {
    image::open(path)
        .map(|i| to_gray_f32(&i))
        .map_err(|e| format!("{}: {e}", path.display()))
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
    let result = (|| -> Result<(), String> {
        let shape = read_shape2(landmarks).map_err(|e| e.to_string())?;
        let left = host_image_path(landmarks, &shape).ok_or_else(|| {
            format!(
                "{}: no host image (and no image with the same name beside it)",
                landmarks.display()
            )
        })?;
        report.left_image = Some(left.clone());
        let right = find_right_image(&left, rules)?;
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
                    write_shape(&out, &s3).map_err(|e| e.to_string())?;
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
                Err(AnnotateError::Rejected(rej).to_string())
            }
            Err(e) => Err(e.to_string()),
        }
    })();
    report.error = result.err();
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn naming_rules() {
        let r = NamingRule::parse("-L:-R").unwrap();
        assert_eq!(
            r.right_of(Path::new("a-L/face-L.png")),
            Some(PathBuf::from("a-L/face-R.png"))
        );
        assert_eq!(r.right_of(Path::new("face.png")), None);
        let r = NamingRule::parse("left:right").unwrap();
        assert_eq!(
            r.right_of(Path::new("x/left_007.jpg")),
            Some(PathBuf::from("x/right_007.jpg"))
        );
        assert!(NamingRule::parse("L").is_err());
        assert!(NamingRule::parse("L:L").is_err());
        let e = find_right_image(Path::new("/nonexistent/face.png"), &NamingRule::defaults())
            .unwrap_err();
        assert!(e.contains("left tokens"), "{e}");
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
