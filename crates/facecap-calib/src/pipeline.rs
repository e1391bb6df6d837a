//! The whole stereo calibration of `stereo-calibrate`: chessboards in every pair (in
//! parallel), each camera calibrated on the pairs found in both images, the rig refined
//! jointly, rectified, and a report a person can check.

use facecap_camera::{ImageSize, Rectification, RectifyOptions, StereoRig};
use nalgebra::Vector2;
use rayon::prelude::*;

use crate::calibrate::{CalibError, MonoCalibration, calibrate_camera};
use crate::chessboard::{BoardSize, Chessboard, DetectError, DetectorOptions, find_chessboard};
use crate::stereo::{StereoCalibration, StereoOptions, stereo_calibrate};
use facecap_core::imageops::ImageF32;

/// One stereo pair of chessboard images.
#[derive(Debug, Clone)]
pub struct ImagePair {
    pub left_name: String,
    pub right_name: String,
    pub left: ImageF32,
    pub right: ImageF32,
}

/// The chessboards found in one pair (the right one oriented as the left one).
#[derive(Debug, Clone, PartialEq)]
pub struct PairDetection {
    pub left_name: String,
    pub right_name: String,
    pub left: Result<Chessboard, DetectError>,
    pub right: Result<Chessboard, DetectError>,
}

impl PairDetection {
    /// Both boards, if both were found.
    pub fn both(&self) -> Option<(&Chessboard, &Chessboard)> {
        match (&self.left, &self.right) {
            (Ok(l), Ok(r)) => Some((l, r)),
            _ => None,
        }
    }
}

/// Options of [`calibrate_rig`].
#[derive(Debug, Clone, PartialEq)]
pub struct RigOptions {
    pub board: BoardSize,
    /// Side of a square, in the rig's unit (millimetres in facecap).
    pub square: f64,
    pub detector: DetectorOptions,
    pub stereo: StereoOptions,
    pub rectify: RectifyOptions,
}

impl RigOptions {
    pub fn new(board: BoardSize, square: f64) -> Self {
        RigOptions {
            board,
            square,
            detector: DetectorOptions::default(),
            stereo: StereoOptions::default(),
            rectify: RectifyOptions::default(),
        }
    }
}

/// Errors of the whole calibration; user mistakes named as such.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RigError {
    #[error("no image pairs given")]
    NoPairs,
    #[error(
        "`{name}` is {width}x{height} but `{first}` is {fw}x{fh}: all images must have the same size"
    )]
    ImageSize {
        name: String,
        width: usize,
        height: usize,
        first: String,
        fw: usize,
        fh: usize,
    },
    #[error(
        "only {found} pair(s) with the {board} chessboard found in both images; at least 3 are needed{hint}"
    )]
    TooFewPairs {
        found: usize,
        board: BoardSize,
        hint: String,
    },
    #[error("square size must be positive (got {0})")]
    Square(f64),
    #[error("{camera} camera: {source}")]
    Calibration {
        camera: &'static str,
        source: CalibError,
    },
    #[error("rectification: {0}")]
    Rectify(#[from] facecap_camera::rectify::RectifyError),
}

/// Detects the chessboard in every image of every pair (in parallel); the right board
/// of each pair is oriented to correspond to the left one.
///
/// `progress` is called once per pair done (from any thread).
pub fn detect_pairs(
    pairs: &[ImagePair],
    board: BoardSize,
    opts: &DetectorOptions,
    progress: &(dyn Fn() + Sync),
) -> Vec<PairDetection> {
    pairs
        .par_iter()
        .map(|p| {
            let (l, r) = rayon::join(
                || find_chessboard(&p.left, board, opts),
                || find_chessboard(&p.right, board, opts),
            );
            let r = match (&l, r) {
                (Ok(lb), Ok(rb)) => Ok(rb.aligned_to(lb)),
                (_, r) => r,
            };
            progress();
            PairDetection {
                left_name: p.left_name.clone(),
                right_name: p.right_name.clone(),
                left: l,
                right: r,
            }
        })
        .collect()
}

/// The result of [`calibrate_rig`].
#[derive(Debug, Clone)]
pub struct RigCalibration {
    pub detections: Vec<PairDetection>,
    /// Indices into `detections` of the pairs used (found in both images).
    pub used: Vec<usize>,
    pub left: MonoCalibration,
    pub right: MonoCalibration,
    pub stereo: StereoCalibration,
    pub rectification: Rectification,
    pub options: RigOptions,
}

/// Checks that all images of all pairs have the size of the first.
pub fn check_sizes(pairs: &[ImagePair]) -> Result<ImageSize, RigError> {
    let first = pairs.first().ok_or(RigError::NoPairs)?;
    let (fw, fh) = (first.left.width(), first.left.height());
    for p in pairs {
        for (name, img) in [(&p.left_name, &p.left), (&p.right_name, &p.right)] {
            if (img.width(), img.height()) != (fw, fh) {
                return Err(RigError::ImageSize {
                    name: name.clone(),
                    width: img.width(),
                    height: img.height(),
                    first: first.left_name.clone(),
                    fw,
                    fh,
                });
            }
        }
    }
    Ok(ImageSize::new(fw as u32, fh as u32))
}

/// Calibrates a stereo rig from chessboard pairs: detection, each camera on the pairs
/// found in both images, the joint refinement and the rectification.
pub fn calibrate_rig(pairs: &[ImagePair], opts: &RigOptions) -> Result<RigCalibration, RigError> {
    let size = check_sizes(pairs)?;
    let detections = detect_pairs(pairs, opts.board, &opts.detector, &|| {});
    calibrate_detections(detections, size, opts)
}

/// [`calibrate_rig`] from detections already made.
pub fn calibrate_detections(
    detections: Vec<PairDetection>,
    size: ImageSize,
    opts: &RigOptions,
) -> Result<RigCalibration, RigError> {
    if !(opts.square > 0.0 && opts.square.is_finite()) {
        return Err(RigError::Square(opts.square));
    }
    let used: Vec<usize> = (0..detections.len())
        .filter(|&i| detections[i].both().is_some())
        .collect();
    if used.len() < 3 {
        let larger = detections.iter().any(|d| {
            [&d.left, &d.right]
                .iter()
                .any(|r| matches!(r, Err(DetectError::BoardLarger { .. })))
        });
        let hint = if larger {
            "; the board has more inner corners than stated: check --board".to_string()
        } else if detections
            .iter()
            .all(|d| d.left.is_err() && d.right.is_err())
        {
            "; no image showed the board: check --board (inner corners, e.g. 9x6 for a board of 10x7 squares)"
                .to_string()
        } else {
            String::new()
        };
        return Err(RigError::TooFewPairs {
            found: used.len(),
            board: opts.board,
            hint,
        });
    }
    let object = opts.board.object_points(opts.square);
    let lv: Vec<Vec<Vector2<f64>>> = used
        .iter()
        .map(|&i| detections[i].both().unwrap().0.corners.clone())
        .collect();
    let rv: Vec<Vec<Vector2<f64>>> = used
        .iter()
        .map(|&i| detections[i].both().unwrap().1.corners.clone())
        .collect();
    let (left, right) = rayon::join(
        || calibrate_camera(&object, &lv, size, &opts.stereo.mono),
        || calibrate_camera(&object, &rv, size, &opts.stereo.mono),
    );
    let left = left.map_err(|source| RigError::Calibration {
        camera: "left",
        source,
    })?;
    let right = right.map_err(|source| RigError::Calibration {
        camera: "right",
        source,
    })?;
    let stereo = stereo_calibrate(&object, &lv, &rv, &left, &right, size, &opts.stereo).map_err(
        |source| RigError::Calibration {
            camera: "stereo",
            source,
        },
    )?;
    let rectification = Rectification::compute(&stereo.rig, &opts.rectify)?;
    Ok(RigCalibration {
        detections,
        used,
        left,
        right,
        stereo,
        rectification,
        options: opts.clone(),
    })
}

/// One camera's figures in the report.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraReport {
    pub rms: f64,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub skew: f64,
    /// `[k1, k2, p1, p2, k3]`.
    pub distortion: [f64; 5],
}

/// One pair's figures in the report.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ViewReport {
    pub left: String,
    pub right: String,
    pub used: bool,
    /// Why the pair was not used.
    pub rejected: Option<String>,
    pub left_rms: Option<f64>,
    pub right_rms: Option<f64>,
    pub stereo_rms: Option<f64>,
}

/// The JSON report of `stereo-calibrate --json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Report {
    pub board: String,
    pub square: f64,
    pub image_width: u32,
    pub image_height: u32,
    pub pairs_given: usize,
    pub pairs_used: usize,
    pub stereo_rms: f64,
    pub left: CameraReport,
    pub right: CameraReport,
    /// R, row-major: left camera frame to right camera frame.
    pub rotation: [[f64; 3]; 3],
    /// T (square units, e.g. millimetres): left camera frame to right camera frame.
    pub translation: [f64; 3],
    pub baseline: f64,
    pub fix_intrinsics: bool,
    pub views: Vec<ViewReport>,
    pub r1: [[f64; 3]; 3],
    pub r2: [[f64; 3]; 3],
    pub p1: [[f64; 4]; 3],
    pub p2: [[f64; 4]; 3],
    pub q: [[f64; 4]; 4],
}

fn rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> [[f64; C]; R] {
    let mut a = [[0.0; C]; R];
    for (r, row) in a.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    a
}

fn camera_report(m: &MonoCalibration, cam: &facecap_camera::Camera) -> CameraReport {
    let i = &cam.intrinsics;
    CameraReport {
        rms: m.rms,
        fx: i.fx,
        fy: i.fy,
        cx: i.cx,
        cy: i.cy,
        skew: i.skew,
        distortion: cam.distortion.to_array(),
    }
}

impl RigCalibration {
    /// The rig.
    pub fn rig(&self) -> &StereoRig {
        &self.stereo.rig
    }

    /// The report (JSON with serde).
    pub fn report(&self) -> Report {
        let rig = &self.stereo.rig;
        let mut views = Vec::new();
        for (i, d) in self.detections.iter().enumerate() {
            let k = self.used.iter().position(|&u| u == i);
            let rejected = match (&d.left, &d.right) {
                (Ok(_), Ok(_)) => None,
                (Err(e), Ok(_)) => Some(format!("left: {e}")),
                (Ok(_), Err(e)) => Some(format!("right: {e}")),
                (Err(a), Err(b)) => Some(format!("left: {a}; right: {b}")),
            };
            views.push(ViewReport {
                left: d.left_name.clone(),
                right: d.right_name.clone(),
                used: k.is_some(),
                rejected,
                left_rms: k.map(|k| self.left.per_view_rms[k]),
                right_rms: k.map(|k| self.right.per_view_rms[k]),
                stereo_rms: k.map(|k| self.stereo.per_view_rms[k]),
            });
        }
        let rect = &self.rectification;
        Report {
            board: self.options.board.to_string(),
            square: self.options.square,
            image_width: rig.image_size.width,
            image_height: rig.image_size.height,
            pairs_given: self.detections.len(),
            pairs_used: self.used.len(),
            stereo_rms: self.stereo.rms,
            // The intrinsics reported are the rig's (refined jointly or not); the RMS is
            // each camera's own calibration's.
            left: camera_report(&self.left, &rig.left),
            right: camera_report(&self.right, &rig.right),
            rotation: rows(&rig.rotation),
            translation: [rig.translation.x, rig.translation.y, rig.translation.z],
            baseline: rig.baseline(),
            fix_intrinsics: self.options.stereo.fix_intrinsics,
            views,
            r1: rows(&rect.r1),
            r2: rows(&rect.r2),
            p1: rows(&rect.p1),
            p2: rows(&rect.p2),
            q: rows(&rect.q),
        }
    }

    /// The text report a person reads: per-view RMS, rejected views, the parameters.
    pub fn text_report(&self) -> String {
        use std::fmt::Write;
        let r = self.report();
        let mut s = String::new();
        let _ = writeln!(s, "board {} inner corners, square {}", r.board, r.square);
        let _ = writeln!(
            s,
            "pairs used {} of {} ({}x{} images)",
            r.pairs_used, r.pairs_given, r.image_width, r.image_height
        );
        let _ = writeln!(
            s,
            "\n{:<24} {:<24} {:>8} {:>8} {:>8}",
            "left", "right", "left px", "right px", "stereo"
        );
        for v in &r.views {
            match (&v.rejected, v.left_rms, v.right_rms, v.stereo_rms) {
                (None, Some(a), Some(b), Some(c)) => {
                    let _ = writeln!(
                        s,
                        "{:<24} {:<24} {a:>8.4} {b:>8.4} {c:>8.4}",
                        v.left, v.right
                    );
                }
                (Some(e), ..) => {
                    let _ = writeln!(s, "{:<24} {:<24} rejected: {e}", v.left, v.right);
                }
                _ => {}
            }
        }
        let _ = writeln!(
            s,
            "\nRMS reprojection error (px): left {:.4}  right {:.4}  stereo {:.4} (intrinsics {})",
            r.left.rms,
            r.right.rms,
            r.stereo_rms,
            if r.fix_intrinsics { "fixed" } else { "refined" }
        );
        for (name, c) in [("left", &r.left), ("right", &r.right)] {
            let _ = writeln!(
                s,
                "{name}: fx {:.4} fy {:.4} cx {:.4} cy {:.4} skew {:.4}",
                c.fx, c.fy, c.cx, c.cy, c.skew
            );
            let d = c.distortion;
            let _ = writeln!(
                s,
                "{:w$}  k1 {:.6} k2 {:.6} p1 {:.6} p2 {:.6} k3 {:.6}",
                "",
                d[0],
                d[1],
                d[2],
                d[3],
                d[4],
                w = name.len()
            );
        }
        let _ = writeln!(s, "R:");
        for row in r.rotation {
            let _ = writeln!(s, "  {:>12.8} {:>12.8} {:>12.8}", row[0], row[1], row[2]);
        }
        let t = r.translation;
        let _ = writeln!(
            s,
            "T: {:.5} {:.5} {:.5}   baseline {:.5} ({:.4} squares)",
            t[0],
            t[1],
            t[2],
            r.baseline,
            r.baseline / r.square
        );
        let ang = nalgebra::Rotation3::from_matrix(&self.stereo.rig.rotation)
            .angle()
            .to_degrees();
        let _ = writeln!(s, "rotation between the cameras: {ang:.4} degrees");
        let _ = writeln!(
            s,
            "rectified focal length {:.4}, baseline {:.5}",
            self.rectification.focal(),
            self.rectification.baseline()
        );
        s
    }
}

/// A rectified pair side by side (left | right) with a horizontal line every
/// `line_every` rows, so that a person can check that rows correspond.
pub fn rectified_pair_image(
    calib: &RigCalibration,
    left: &ImageF32,
    right: &ImageF32,
    line_every: usize,
) -> image::RgbImage {
    let rig = calib.rig();
    let rect = &calib.rectification;
    let l = rect.rectify_left_image(rig, left, 0.0).to_gray();
    let r = rect.rectify_right_image(rig, right, 0.0).to_gray();
    let (w, h) = l.dimensions();
    let mut out = image::RgbImage::new(2 * w, h);
    for y in 0..h {
        for x in 0..w {
            let a = l.get_pixel(x, y).0[0];
            let b = r.get_pixel(x, y).0[0];
            out.put_pixel(x, y, image::Rgb([a, a, a]));
            out.put_pixel(w + x, y, image::Rgb([b, b, b]));
        }
    }
    let step = line_every.max(2) as u32;
    for y in (step / 2..h).step_by(step as usize) {
        let colour = if (y / step).is_multiple_of(2) {
            image::Rgb([0, 255, 0])
        } else {
            image::Rgb([255, 0, 255])
        };
        for x in 0..2 * w {
            out.put_pixel(x, y, colour);
        }
    }
    out
}
