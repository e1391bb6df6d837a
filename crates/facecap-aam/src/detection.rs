//! Face detection for the AAM: how the face detector's boxes relate to the model's pose,
//! starts from a box, and whether a fit agrees with a detection.
//!
//! The detector ([`facecap_detect`], SeetaFace) gives square boxes; where a box sits
//! relative to the landmarks is a property of the detector and the landmark scheme, so
//! it is measured when the model is built: on every training image the face is
//! detected and the model's training pose (the similarity that maps the reference shape
//! onto the annotated shape) is compared with the box: the log of `pose scale / box
//! width` and the offset of the pose's origin (the mean shape's centroid) from the box
//! centre in box widths, each as a robust mean and spread ([`BoxCalibration`], stored in
//! the `.amf`). On IMM (100 of 100 faces found) the spread is about 5% in scale and 2%
//! in position, four times tighter than AAM-API's evaluation starts.
//!
//! From a box, [`start_from_box`] puts the mean shape where the training faces were; a
//! fit agrees with a box ([`agreement`]) when the box it predicts
//! ([`predicted_box`]) is within three spreads of the detection in scale and position.

pub use crate::calibration::BoxCalibration;
use facecap_core::imageops::ImageF32;
pub use facecap_detect::{DetectError, DetectorSettings, FaceBox, FaceDetector, Region};
use nalgebra::DVector;

use crate::fit::FitState;
use crate::model::{AamModel, Pose};
use crate::training::TrainingExample;

/// The grey level-0 image of a training example, for the detector (`None` if its image
/// file cannot be read again, for edge-feature sets).
pub fn example_grey(e: &TrainingExample) -> Option<ImageF32> {
    e.frame().ok().map(|f| f.to_grey())
}

/// Measures the box calibration on training examples (originals, not mirrored copies)
/// and their training poses.
pub fn calibrate_boxes(
    examples: &[&TrainingExample],
    poses: &[Pose],
    settings: &DetectorSettings,
) -> Result<BoxCalibration, DetectError> {
    let mut samples: Vec<[f64; 3]> = Vec::new();
    let mut images = 0;
    type Part = Result<(usize, Vec<[f64; 3]>), DetectError>;
    let parts: Vec<Part> =
        crate::predict::par_chunks(&(0..examples.len()).collect::<Vec<_>>(), |part| {
            let mut det = FaceDetector::new(settings.clone())?;
            let mut n = 0;
            let mut out = Vec::new();
            for &i in part {
                let (e, pose) = (examples[i], &poses[i]);
                if e.mirrored {
                    continue;
                }
                let Some(grey) = example_grey(e) else {
                    continue;
                };
                n += 1;
                if let Some(s) = box_sample(&mut det, &grey, e, pose, settings) {
                    out.push(s);
                }
            }
            Ok((n, out))
        });
    for p in parts {
        let (n, s) = p?;
        images += n;
        samples.extend(s);
    }
    if samples.is_empty() {
        return Ok(BoxCalibration {
            images,
            found: 0,
            log_scale: [0.0, 0.0],
            offset_x: [0.0, 0.0],
            offset_y: [0.0, 0.0],
        });
    }
    let col = |k: usize| -> [f64; 2] {
        let v: Vec<f64> = samples.iter().map(|s| s[k]).collect();
        robust_mean_spread(&v)
    };
    Ok(BoxCalibration {
        images,
        found: samples.len(),
        log_scale: col(0),
        offset_x: col(1),
        offset_y: col(2),
    })
}

/// One training image's `(ln(scale / w), dx / w, dy / w)`, from the detection that best
/// overlaps the annotated face.
fn box_sample(
    det: &mut FaceDetector,
    grey: &ImageF32,
    e: &TrainingExample,
    pose: &Pose,
    settings: &DetectorSettings,
) -> Option<[f64; 3]> {
    let (lo, hi) = e.shape.xy().bounds()?;
    let size = (hi.x - lo.x).max(hi.y - lo.y);
    if size.is_nan() || size <= 0.0 {
        return None;
    }
    let face = FaceBox {
        x: 0.5 * (lo.x + hi.x) - 0.5 * size,
        y: 0.5 * (lo.y + hi.y) - 0.5 * size,
        width: size,
        height: size,
        score: 0.0,
    };
    let whole = Region {
        x: 0.0,
        y: 0.0,
        width: grey.width() as f64,
        height: grey.height() as f64,
    };
    let min_face = (0.4 * size).max(settings.min_face.min(size)).max(20.0);
    let best = det
        .detect_region(grey, whole, min_face, Some(2.5 * size))
        .into_iter()
        .map(|b| (b.iou(&face), b))
        .filter(|(iou, _)| *iou > 0.3)
        .max_by(|a, b| a.0.total_cmp(&b.0))?
        .1;
    let (cx, cy) = best.centre();
    Some([
        (pose.scale() / best.width).ln(),
        (pose.tx - cx) / best.width,
        (pose.ty - cy) / best.width,
    ])
}

/// Median and 1.4826 × the median absolute deviation (the standard deviation of a
/// normal sample, unmoved by a few odd detections).
fn robust_mean_spread(v: &[f64]) -> [f64; 2] {
    let med = median(v);
    let dev: Vec<f64> = v.iter().map(|x| (x - med).abs()).collect();
    [med, 1.4826 * median(&dev)]
}

fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// The model's calibration, or the stand-in ([`AamModel::box_calibration`]).
pub fn calibration_of(model: &AamModel) -> BoxCalibration {
    model.box_calibration()
}

/// The start a box gives: the mean shape at the training faces' place in the box, at
/// `scale` times the expected size, at the mean training rotation.
pub fn start_from_box(model: &AamModel, cal: &BoxCalibration, b: &FaceBox, scale: f64) -> FitState {
    let (cx, cy) = b.centre();
    let w = b.width;
    let s = w * cal.log_scale[0].exp() * scale;
    FitState {
        b_s: DVector::zeros(model.shape.n_modes()),
        pose: Pose::new(
            s,
            model.shape.mean_pose.angle(),
            cx + cal.offset_x[0] * w,
            cy + cal.offset_y[0] * w,
        ),
    }
}

/// The box the detector would give for a fit with this pose.
pub fn predicted_box(cal: &BoxCalibration, pose: &Pose) -> FaceBox {
    let w = pose.scale() / cal.log_scale[0].exp();
    let (cx, cy) = (pose.tx - cal.offset_x[0] * w, pose.ty - cal.offset_y[0] * w);
    FaceBox {
        x: cx - 0.5 * w,
        y: cy - 0.5 * w,
        width: w,
        height: w,
        score: 0.0,
    }
}

/// How far a detection is from the box a fit predicts, in spreads: the largest of the
/// scale and the two position differences, each divided by its calibrated spread. A
/// fit agrees with a detection at 3 or less ([`AGREEMENT`]).
pub fn agreement(cal: &BoxCalibration, pose: &Pose, b: &FaceBox) -> f64 {
    let p = predicted_box(cal, pose);
    let [ss, sx, sy] = cal.spread();
    let (pcx, pcy) = p.centre();
    let (bcx, bcy) = b.centre();
    let ds = (b.width / p.width).ln().abs() / ss;
    let dx = ((bcx - pcx) / p.width).abs() / sx;
    let dy = ((bcy - pcy) / p.width).abs() / sy;
    let d = ds.max(dx).max(dy);
    if d.is_nan() { f64::INFINITY } else { d }
}

/// The agreement limit of [`agreement`], in spreads.
pub const AGREEMENT: f64 = 3.0;

/// The region to search for the face a fit predicts: `factor` box widths around it.
pub fn region_around(b: &FaceBox, factor: f64) -> Region {
    let (cx, cy) = b.centre();
    let r = 0.5 * factor * b.width;
    Region {
        x: cx - r,
        y: cy - r,
        width: 2.0 * r,
        height: 2.0 * r,
    }
}
