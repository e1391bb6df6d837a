//! Evaluation: error measures, their statistics, the cumulative error distribution and
//! cross-validation of model building and fitting.
//!
//! # Measures (as in AAM-API's evaluation and the facial-landmark literature)
//! * **point to point**: the mean Euclidean distance between corresponding landmarks of
//!   the fit and the ground truth, in pixels ([`point_to_point`]);
//! * **point to curve**: the mean distance from each fitted landmark to the ground-truth
//!   *curve* of its path, the polyline through the path's points following their
//!   `connects_to` links ([`point_to_curve`]); it forgives sliding along an outline;
//! * **normalised**: point-to-point divided by the ground truth's distance between the
//!   scheme's normalisation points, the outer eye corners ([`normalised_error`]).
//!
//! # Cross-validation
//! [`evaluate`] splits a training set into folds (leave one out, or leave groups out
//! where the group is the part of the file name before a separator, e.g. the person
//! `01` of IMM's `01_05`), builds a model on the rest and fits every held-out image
//! from perturbed starts: the mean shape aligned to the truth and then displaced as in
//! AAM-API's evaluation (x and y by ±10% of the shape's width and height, rotation ±5°,
//! scale 0.95 and 1.05, one displacement per start), and optionally from the automatic
//! start (what the tracker does with a new frame: the face detector, a small grid around
//! each box, the grid search as the fallback).
//!
//! # The loss test
//! With [`EvalOptions::loss_test`] each fold model cross-validates its own loss test on
//! its training persons ([`crate::quality`]), the held-out images are also fitted from
//! deliberately wrong starts ([`Start::wrong_set`]), and every fit gets the test's
//! verdict (confirmed by a face detection where one agrees with it).
//! [`EvalReport::loss_table`] says how many of the fits the test keeps are right (under
//! 0.05 of the eye-corner distance) and how many of the wrong ones (over 0.1) it flags.

use std::fmt::Write as _;
use std::time::Instant;

use facecap_core::formats::csv_field;
use facecap_core::scheme::Scheme;
use facecap_core::shape::Shape2;
use nalgebra::Vector2;

pub use crate::measures::*;
pub use crate::starts::*;

use crate::error::{AamError, Result};
use crate::fit::{FitSettings, Fitter};
use crate::init::AutoInitSettings;
use crate::model::AamModel;
use crate::settings::BuildSettings;
use crate::training::{TrainingExample, TrainingSet};
/// How to split a set into folds.
#[derive(Debug, Clone, PartialEq)]
pub enum Folds {
    /// Every image is its own fold.
    LeaveOneOut,
    /// Group by the part of the file stem before the first occurrence of this string.
    GroupsBefore(String),
}

/// One fit of an evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct FitRecord {
    /// The held-out image (shape file stem).
    pub image: String,
    /// The fold.
    pub fold: String,
    /// The start.
    pub start: String,
    /// Point-to-point error at the start, pixels.
    pub initial_pt_pt: f64,
    /// Point-to-point error, pixels.
    pub pt_pt: f64,
    /// Point-to-curve error, pixels.
    pub pt_crv: f64,
    /// Normalised point-to-point error (NaN without a scheme).
    pub normalised: f64,
    /// Iterations.
    pub iterations: usize,
    /// Fit time, seconds.
    pub seconds: f64,
    /// Whether the search converged.
    pub converged: bool,
    /// The fit score ([`crate::quality::fit_score`]; NaN when not computed).
    pub score: f64,
    /// The loss test's verdict (with [`EvalOptions::loss_test`]): found or lost.
    pub found: Option<bool>,
    /// `perturbed`, `auto` or `wrong`.
    pub kind: String,
}

/// Options of [`evaluate`].
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// Fold split.
    pub folds: Folds,
    /// Starts per held-out image.
    pub starts: Vec<Start>,
    /// Build settings for every fold.
    pub build: BuildSettings,
    /// Search settings.
    pub fit: FitSettings,
    /// Automatic initialiser settings (for [`Start::Automatic`]).
    pub auto: AutoInitSettings,
    /// The landmark scheme for the normalised error.
    pub scheme: Option<Scheme>,
    /// Judge every fit with the loss test of its fold model (each fold model then
    /// cross-validates its own loss test on its training persons).
    pub loss_test: bool,
    /// The tracker's settings (the automatic start, the detector for the loss test).
    pub track: crate::track::TrackSettings,
}

/// The result of an evaluation.
#[derive(Debug, Clone, Default)]
pub struct EvalReport {
    /// Every fit.
    pub records: Vec<FitRecord>,
    /// Model build time per fold, seconds.
    pub build_seconds: Vec<f64>,
    /// Per held-out image: the point-to-point error (px) of the truth's own projection
    /// onto the fold's shape model (pose and clamped shape parameters fitted to it by
    /// least squares): an approximate floor, the part of the error the truncated shape
    /// model cannot represent (a fit could beat it a little on the mean point-to-point
    /// error, which least squares does not minimise).
    pub shape_floor: Vec<f64>,
}

/// The fold key of an example.
pub fn fold_key(e: &TrainingExample, folds: &Folds) -> String {
    let stem = e.stem();
    match folds {
        Folds::LeaveOneOut => stem,
        Folds::GroupsBefore(sep) => stem.split(sep.as_str()).next().unwrap_or(&stem).to_string(),
    }
}

/// Runs a cross-validation (see the module documentation). `progress` gets
/// (message, done, total) per fold.
pub fn evaluate(
    set: &TrainingSet,
    options: &EvalOptions,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<EvalReport> {
    let mut keys: Vec<String> = set
        .examples
        .iter()
        .map(|e| fold_key(e, &options.folds))
        .collect();
    keys.sort();
    keys.dedup();
    if keys.len() < 2 {
        return Err(AamError::Eval(format!(
            "the split gives {} fold(s); cross-validation needs at least 2",
            keys.len()
        )));
    }
    if options.starts.is_empty() {
        return Err(AamError::Eval("no start kinds given".into()));
    }
    let mut report = EvalReport::default();
    for (k, key) in keys.iter().enumerate() {
        progress(&format!("fold {key}"), k, keys.len());
        let (test, train): (Vec<&TrainingExample>, Vec<&TrainingExample>) = set
            .examples
            .iter()
            .partition(|e| &fold_key(e, &options.folds) == key);
        let t0 = Instant::now();
        // The calibrations cost time: only what the evaluation uses.
        let needs_boxes = options.loss_test || options.starts.contains(&Start::Automatic);
        let build = BuildSettings {
            loss_folds: if options.loss_test {
                options.build.loss_folds
            } else {
                0
            },
            detector_calibration: options.build.detector_calibration && needs_boxes,
            ..options.build.clone()
        };
        let model = AamModel::build_from(&train, &build, &mut |_, _, _| {})?;
        report.build_seconds.push(t0.elapsed().as_secs_f64());
        report
            .records
            .extend(evaluate_model(&model, &test, key, options)?);
        for e in &test {
            report
                .shape_floor
                .push(shape_model_floor(&model, &e.shape.xy())? / e.scale);
        }
    }
    progress("done", keys.len(), keys.len());
    Ok(report)
}

/// The point-to-point error (px) of the best shape-model explanation of `truth`: the
/// pose and (±3 sd clamped) shape parameters fitted to its xy by least squares.
pub fn shape_model_floor(model: &AamModel, truth: &Shape2) -> Result<f64> {
    let (b, pose) = model.shape.params_from_xy(&truth.points)?;
    let inst = model.shape.instance(&b)?;
    let pts: Vec<Vector2<f64>> = inst
        .as_slice()
        .chunks_exact(3)
        .map(|p| pose.apply(p[0], p[1]))
        .collect();
    let shape = truth
        .with_points(pts)
        .map_err(|e| AamError::Eval(e.to_string()))?;
    point_to_point(&shape, truth)
}

/// Fits held-out examples with a model from every start of `options`.
pub fn evaluate_model(
    model: &AamModel,
    test: &[&TrainingExample],
    fold: &str,
    options: &EvalOptions,
) -> Result<Vec<FitRecord>> {
    let mut out = Vec::new();
    let mut fitter = Fitter::new(model, options.fit.clone());
    let loss = crate::quality::calibration_of(model);
    let boxes = crate::detection::calibration_of(model);
    let mut detector = match (&options.track.detector, options.loss_test) {
        (Some(d), true) => Some(
            crate::detection::FaceDetector::new(d.clone())
                .map_err(|e| AamError::Eval(e.to_string()))?,
        ),
        _ => None,
    };
    let mut tracker = if options.starts.contains(&Start::Automatic) {
        let track = crate::track::TrackSettings {
            fit: options.fit.clone(),
            auto: options.auto.clone(),
            ..options.track.clone()
        };
        Some(crate::track::Tracker::new(model, track)?)
    } else {
        None
    };
    for e in test {
        let truth = e.shape.xy();
        // The faces the detector sees in this image (for the loss test's confirmation).
        let faces = match detector.as_mut() {
            Some(d) => {
                let grey = e
                    .frame()
                    .map_err(|err| AamError::Eval(format!("{}: {err}", e.image_path.display())))?
                    .to_grey();
                d.detect(&grey)
            }
            None => Vec::new(),
        };
        for start in &options.starts {
            let t0 = Instant::now();
            let (result, initial, verdict) = match start {
                Start::Automatic => {
                    let t = tracker
                        .as_mut()
                        .ok_or_else(|| AamError::Eval("no tracker".into()))?;
                    t.reset();
                    let mut frame = facecap_capture::Frame::new(e.frame()?, 0);
                    frame.name = e.stem();
                    let r = t.track(&frame)?;
                    let found = r.status != crate::track::FrameStatus::Lost;
                    (r.fit, f64::NAN, Some((r.score, found)))
                }
                _ => {
                    let st = start_state(&fitter, &truth, start, e.size())?;
                    let inst = model.shape.instance(&st.b_s)?;
                    let init_pts: Vec<Vector2<f64>> = inst
                        .as_slice()
                        .chunks_exact(3)
                        .map(|p| st.pose.apply(p[0], p[1]))
                        .collect();
                    let init_shape = truth
                        .with_points(init_pts)
                        .map_err(|e| AamError::Eval(e.to_string()))?;
                    let initial = point_to_point(&init_shape, &truth)? / e.scale;
                    let r = fitter.fit(&e.pyramid, &st)?;
                    let verdict = if options.loss_test {
                        let score = crate::quality::fit_score(&mut fitter, &e.pyramid, &r)?;
                        let agrees = faces.iter().any(|b| {
                            crate::detection::agreement(&boxes, &r.state.pose, b)
                                <= crate::detection::AGREEMENT
                        });
                        Some((score, loss.verdict(score, agrees, None).is_some()))
                    } else {
                        None
                    };
                    (r, initial, verdict)
                }
            };
            let seconds = t0.elapsed().as_secs_f64();
            let fit = truth
                .with_points(result.shape.xy().points)
                .map_err(|e| AamError::Eval(e.to_string()))?;
            let normalised = match &options.scheme {
                Some(s) => normalised_error(&fit, &truth, s)?,
                None => f64::NAN,
            };
            let kind = match start {
                Start::Automatic => "auto",
                s if s.is_wrong() => "wrong",
                _ => "perturbed",
            };
            out.push(FitRecord {
                image: e.stem(),
                fold: fold.to_string(),
                start: start.label(),
                initial_pt_pt: initial,
                // In pixels of the image file (the example may be rescaled).
                pt_pt: point_to_point(&fit, &truth)? / e.scale,
                pt_crv: point_to_curve(&fit, &truth)? / e.scale,
                normalised,
                iterations: result.iterations,
                seconds,
                converged: result.converged,
                score: verdict.map_or(f64::NAN, |v| v.0),
                found: verdict.map(|v| v.1),
                kind: kind.into(),
            });
        }
    }
    Ok(out)
}

/// The loss test's record on a set of fits (see [`EvalReport::loss_table`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LossTally {
    /// Fits judged.
    pub fits: usize,
    /// Right fits (under 0.05 of the eye-corner distance).
    pub right: usize,
    /// Wrong fits (over 0.1).
    pub wrong: usize,
    /// Fits the test keeps.
    pub kept: usize,
    /// Kept fits that are right.
    pub kept_right: usize,
    /// Wrong fits the test flags.
    pub wrong_flagged: usize,
    /// Right fits the test flags.
    pub right_lost: usize,
}

impl LossTally {
    /// The tally of some records (those without a verdict are skipped).
    pub fn of<'a>(records: impl IntoIterator<Item = &'a FitRecord>) -> Self {
        let mut t = LossTally::default();
        for r in records {
            let Some(found) = r.found else {
                continue;
            };
            let right = r.normalised < crate::quality::RIGHT_BELOW;
            let wrong = r.normalised > crate::quality::WRONG_ABOVE;
            t.fits += 1;
            t.right += usize::from(right);
            t.wrong += usize::from(wrong);
            t.kept += usize::from(found);
            t.kept_right += usize::from(found && right);
            t.wrong_flagged += usize::from(!found && wrong);
            t.right_lost += usize::from(!found && right);
        }
        t
    }

    /// Kept fits that are right, as a fraction of the kept ones.
    pub fn precision(&self) -> f64 {
        self.kept_right as f64 / self.kept.max(1) as f64
    }

    /// Wrong fits flagged, as a fraction of the wrong ones.
    pub fn recall(&self) -> f64 {
        self.wrong_flagged as f64 / self.wrong.max(1) as f64
    }
}

impl EvalReport {
    /// A markdown table of the statistics, one row per start kind ("perturbed" pools the
    /// perturbed starts) and measure.
    pub fn table(&self, title: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "| {title} | fits | mean | median | sd | max |");
        let _ = writeln!(s, "|---|---|---|---|---|---|");
        for (group, recs) in self.groups() {
            let col =
                |f: &dyn Fn(&FitRecord) -> f64| -> Vec<f64> { recs.iter().map(|r| f(r)).collect() };
            let rows: [(&str, Vec<f64>); 5] = [
                ("initial pt-pt (px)", col(&|r| r.initial_pt_pt)),
                ("pt-pt (px)", col(&|r| r.pt_pt)),
                ("pt-crv (px)", col(&|r| r.pt_crv)),
                ("normalised pt-pt", col(&|r| r.normalised)),
                ("iterations", col(&|r| r.iterations as f64)),
            ];
            for (name, v) in rows {
                let st = stats(&v);
                if st.n == 0 {
                    continue;
                }
                let _ = writeln!(
                    s,
                    "| {group}: {name} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
                    st.n, st.mean, st.median, st.sd, st.max
                );
            }
            let norm = col(&|r| r.normalised);
            if norm.iter().any(|v| v.is_finite()) {
                let _ = writeln!(
                    s,
                    "| {group}: fraction under 0.05 / 0.08 normalised | {} | {:.3} / {:.3} | | | |",
                    norm.len(),
                    fraction_below(&norm, 0.05),
                    fraction_below(&norm, 0.08)
                );
            }
            let t = stats(&col(&|r| r.seconds * 1000.0));
            let _ = writeln!(
                s,
                "| {group}: time per fit (ms) | {} | {:.2} | {:.2} | {:.2} | {:.2} |",
                t.n, t.mean, t.median, t.sd, t.max
            );
        }
        let f = stats(&self.shape_floor);
        if f.n > 0 {
            let _ = writeln!(
                s,
                "| shape-model floor: truth projected on the model, pt-pt (px) | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
                f.n, f.mean, f.median, f.sd, f.max
            );
        }
        let b = stats(&self.build_seconds);
        if b.n > 0 {
            let _ = writeln!(
                s,
                "| model build per fold (s) | {} | {:.2} | {:.2} | {:.2} | {:.2} |",
                b.n, b.mean, b.median, b.sd, b.max
            );
        }
        s
    }

    /// Records grouped as "perturbed", "auto" and "wrong" (the deliberately wrong starts).
    pub fn groups(&self) -> Vec<(String, Vec<&FitRecord>)> {
        let mut out = Vec::new();
        for kind in ["perturbed", "auto", "wrong"] {
            let v: Vec<&FitRecord> = self.records.iter().filter(|r| r.kind == kind).collect();
            if !v.is_empty() {
                out.push((kind.to_string(), v));
            }
        }
        out
    }

    /// The loss test's table (markdown): per start kind and in all, the fits, how many
    /// are right (< 0.05 of the eye-corner distance) and wrong (> 0.1), how many the test
    /// keeps, the share of kept fits that are right, of wrong fits flagged and of right
    /// fits lost. Empty when no fit was judged.
    pub fn loss_table(&self) -> String {
        let mut rows: Vec<(String, LossTally)> = self
            .groups()
            .into_iter()
            .map(|(g, recs)| (g, LossTally::of(recs)))
            .collect();
        rows.push(("all".into(), LossTally::of(&self.records)));
        if rows.iter().all(|(_, t)| t.fits == 0) {
            return String::new();
        }
        let mut s = String::from(
            "| starts | fits | right | wrong | kept | kept that are right | wrong flagged | right lost |\n|---|---|---|---|---|---|---|---|\n",
        );
        for (g, t) in rows.iter().filter(|(_, t)| t.fits > 0) {
            let _ = writeln!(
                s,
                "| {g} | {} | {} | {} | {} | {:.3} | {:.3} ({} of {}) | {:.3} |",
                t.fits,
                t.right,
                t.wrong,
                t.kept,
                t.precision(),
                t.recall(),
                t.wrong_flagged,
                t.wrong,
                t.right_lost as f64 / t.right.max(1) as f64
            );
        }
        s
    }

    /// The records as CSV.
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "image,fold,start,kind,initial_pt_pt,pt_pt,pt_crv,normalised,iterations,seconds,converged,score,found\n",
        );
        for r in &self.records {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                csv_field(&r.image),
                csv_field(&r.fold),
                csv_field(&r.start),
                r.kind,
                r.initial_pt_pt,
                r.pt_pt,
                r.pt_crv,
                r.normalised,
                r.iterations,
                r.seconds,
                r.converged,
                r.score,
                r.found.map_or("-", |f| if f { "found" } else { "lost" })
            );
        }
        s
    }

    /// The cumulative error distribution of the point-to-point error per group, as SVG.
    pub fn ced_svg(&self, normalised: bool) -> String {
        let groups = self.groups();
        let data: Vec<(String, Vec<f64>)> = groups
            .iter()
            .map(|(g, recs)| {
                (
                    g.clone(),
                    recs.iter()
                        .map(|r| if normalised { r.normalised } else { r.pt_pt })
                        .collect(),
                )
            })
            .collect();
        let series: Vec<(&str, &[f64])> = data
            .iter()
            .map(|(g, v)| (g.as_str(), v.as_slice()))
            .collect();
        if normalised {
            ced_svg(
                &series,
                "point-to-point error / outer eye corner distance",
                0.15,
            )
        } else {
            ced_svg(&series, "point-to-point error (pixels)", 20.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use facecap_core::shape::Coordinates;

    fn square(offset: f64) -> Shape2 {
        Shape2::from_points(
            vec![
                Vector2::new(0.0 + offset, 0.0),
                Vector2::new(10.0 + offset, 0.0),
                Vector2::new(10.0 + offset, 10.0),
                Vector2::new(0.0 + offset, 10.0),
            ],
            Coordinates::Pixels,
        )
    }

    #[test]
    fn point_errors() {
        let t = square(0.0);
        assert_eq!(point_to_point(&square(3.0), &t).unwrap(), 3.0);
        // Sliding along the outline costs nothing point-to-curve: shift every point 2 px
        // along its edge direction.
        let slid = t
            .with_points(vec![
                Vector2::new(2.0, 0.0),
                Vector2::new(10.0, 2.0),
                Vector2::new(8.0, 10.0),
                Vector2::new(0.0, 8.0),
            ])
            .unwrap();
        assert!((point_to_point(&slid, &t).unwrap() - 2.0).abs() < 1e-12);
        assert!(point_to_curve(&slid, &t).unwrap().abs() < 1e-12);
        // Moving off the curve counts.
        let out = t
            .with_points(vec![
                Vector2::new(5.0, -1.0),
                Vector2::new(11.0, 5.0),
                Vector2::new(5.0, 11.0),
                Vector2::new(-1.0, 5.0),
            ])
            .unwrap();
        assert!((point_to_curve(&out, &t).unwrap() - 1.0).abs() < 1e-12);
        assert!(
            point_to_point(
                &square(0.0),
                &Shape2::from_points(vec![], Coordinates::Pixels)
            )
            .is_err()
        );
    }

    #[test]
    fn statistics_and_ced() {
        let s = stats(&[1.0, 2.0, 3.0, 10.0, f64::NAN]);
        assert_eq!(s.n, 4);
        assert_eq!(s.median, 2.5);
        assert_eq!(s.mean, 4.0);
        assert_eq!(fraction_below(&[0.01, 0.06, 0.09], 0.08), 2.0 / 3.0);
        let svg = ced_svg(&[("a", &[1.0, 2.0]), ("b<", &[3.0])], "err", 5.0);
        assert!(
            svg.starts_with("<svg")
                && svg.contains("b&lt;")
                && svg.matches("<polyline").count() == 2
        );
    }
}
