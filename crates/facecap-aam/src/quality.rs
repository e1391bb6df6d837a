//! Is the fit on the face? The fit score and the lost/found test, calibrated by
//! cross-validation when the model is built.
//!
//! # The score
//! A fit's score is the mean over the pyramid levels of `ln(E_l / Ē_l)`: the fit error
//! at level `l` (the mean squared normalised texture residual at the final shape and
//! pose, with the level's combined parameters re-estimated as on entering the level)
//! over the level's mean error at the training shapes ([`fit_score`]). Lower is better;
//! it is a log ratio, so it does not depend on the texture kind's scale, and using every
//! level catches fits that match fine detail but not the coarse face (a model shrunk
//! onto the inner face has a low level-0 residual and a high coarse one).
//!
//! # Calibration ([`calibrate_loss`])
//! What score a right fit of an *unseen* person has is measured, not assumed: the
//! training set is split into folds by person (the file-name prefix before
//! [`crate::settings::BuildSettings::person_separator`], or by image when there is no such
//! prefix), a model is built without each fold, and the fold's images are fitted from
//! starts near the face (x and y displaced by 10%) and from deliberately wrong ones
//! (shifted by half a face, at 0.6 and 1.6 times the scale, on the background). Fits
//! within 0.05 of the eye-corner distance of the truth are *right*, beyond 0.1 *wrong*
//! (in between: ignored). From their scores: the threshold `T` halfway between the right
//! fits' 99.5th percentile and the wrong fits' 0.5th (or, where they overlap, the
//! value with the fewest errors), and the margin `Δ` from the right fits' median to the
//! wrong fits' 0.5th percentile ([`LossCalibration`]).
//!
//! # The test ([`LossCalibration::verdict`])
//! A fit is found when its score is at most
//! * `T` on its own;
//! * `T + 0.6 Δ` when a face detection agrees with it ([`crate::detection::agreement`]);
//! * in a track, `S + 0.6 Δ` (between the two limits above), `S` the median score of the
//!   track's recent frames that passed on their own or with a detection: the residual
//!   level of this person, camera and light, learnt from the frames that are known to be
//!   right, so a person whose texture the model explains less well than the training
//!   faces is not lost for that alone;
//! * the right fits' 99.5th percentile, where that is below `T`, for a fit that only the
//!   grid search found in a frame where the face detector looked and saw no face
//!   ([`LossCalibration::unconfirmed_limit`]): the grid keeps the best of many fits, so
//!   on a frame without a face its best lies lower than a single wrong start's. Where
//!   the detector sees this model's faces (it found at least 95% of the training faces,
//!   [`crate::detection::BoxCalibration::detector_sees_faces`]) such a fit is not found
//!   at all, whatever its score: a flat dark rectangle on a noisy wall scores 1.28
//!   against a limit of 1.91 with a face-synth model, better than most right fits.
//!
//! Measured on IMM (BENCHMARKS.md): in leave-one-person-out, right and wrong fits
//! separate completely; on a real video of a person outside the set the right fits
//! score about 0.35 higher than IMM's held-out ones, which the track's own level covers.

pub use crate::calibration::{Evidence, LossCalibration, MARGIN_SHARE};
use facecap_core::scheme::Scheme;
use facecap_core::shape::Shape2;
use nalgebra::Vector2;

use crate::error::{AamError, Result};
use crate::fit::{FitResult, FitState, Fitter};
use crate::measures::point_to_point;
use crate::model::AamModel;
use crate::pyramid::ImagePyramid;
use crate::settings::BuildSettings;
use crate::starts::{Start, start_state};
use crate::training::TrainingExample;

/// The score of a fit (see the module documentation): the mean over levels of
/// `ln(E_l / Ē_l)`. `result` must come from a fit on `pyramid`; levels the pyramid lacks
/// are left out.
pub fn fit_score(fitter: &mut Fitter, pyramid: &ImagePyramid, result: &FitResult) -> Result<f64> {
    let model = fitter.model();
    let levels = model.levels.len().min(pyramid.len());
    let mut sum = log_ratio(result.error, model.levels[0].training_error);
    for l in 1..levels {
        let e = fitter.error_at(pyramid, l, &result.state)?;
        sum += log_ratio(e, model.levels[l].training_error);
    }
    let s = sum / levels.max(1) as f64;
    Ok(if s.is_nan() { f64::INFINITY } else { s })
}

fn log_ratio(e: f64, training: f64) -> f64 {
    if e.is_nan() {
        return f64::INFINITY;
    }
    (e.max(1e-12) / training.max(1e-12)).ln()
}

/// The model's calibration, or the stand-in ([`AamModel::loss_calibration`]).
pub fn calibration_of(model: &AamModel) -> LossCalibration {
    model.loss_calibration()
}

/// The person of a training example: its file stem up to `separator` (the whole stem
/// without one).
pub fn person_of(e: &TrainingExample, separator: &str) -> String {
    let stem = e.stem();
    if separator.is_empty() {
        return stem;
    }
    stem.split(separator).next().unwrap_or(&stem).to_string()
}

/// One calibration fit: its score and its normalised error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationFit {
    /// The fit score.
    pub score: f64,
    /// Point-to-point error over the eye-corner distance (or its stand-in).
    pub normalised: f64,
    /// Whether the start was a deliberately wrong one.
    pub wrong_start: bool,
}

/// The starts of the calibration fits: near the face (good: x and y displaced by 10%)
/// and deliberately wrong ([`Start::wrong_set`], the evaluation's loss-test starts).
fn calibration_starts() -> (Vec<Start>, Vec<Start>) {
    let p = |dx, dy| Start::Perturbed {
        dx,
        dy,
        rot_deg: 0.0,
        scale: 1.0,
    };
    (
        vec![p(0.1, 0.0), p(-0.1, 0.0), p(0.0, 0.1), p(0.0, -0.1)],
        Start::wrong_set(),
    )
}

/// The error normaliser of a truth shape: the scheme's eye-corner distance, or without
/// a scheme 0.45 times the square root of the shape's bounding-box area (the ratio of
/// the two on IMM).
fn normaliser(truth: &Shape2, scheme: Option<&Scheme>) -> Result<f64> {
    if let Some(s) = scheme {
        return Ok(s.normalisation_distance(truth)?);
    }
    let (lo, hi) = truth
        .bounds()
        .ok_or_else(|| AamError::Training("empty shape".into()))?;
    Ok(0.45 * ((hi.x - lo.x) * (hi.y - lo.y)).abs().sqrt())
}

/// Fits held-out examples with `model` from good and wrong starts (see the module
/// documentation) and returns every fit's score and error.
pub fn calibration_fits(
    model: &AamModel,
    test: &[&TrainingExample],
    scheme: Option<&Scheme>,
) -> Result<Vec<CalibrationFit>> {
    let (good, wrong) = calibration_starts();
    let mut fitter = Fitter::new(model, crate::fit::FitSettings::default());
    let mut out = Vec::new();
    for e in test {
        let truth = e.shape.xy();
        let norm = normaliser(&truth, scheme)?;
        if norm.is_nan() || norm <= 0.0 {
            continue;
        }
        let mut starts: Vec<(FitState, bool)> = Vec::new();
        for (list, is_wrong) in [(&good, false), (&wrong, true)] {
            for s in list {
                starts.push((start_state(&fitter, &truth, s, e.size())?, is_wrong));
            }
        }
        for (st, wrong_start) in starts {
            let Ok(r) = fitter.fit(&e.pyramid, &st) else {
                continue;
            };
            let score = fit_score(&mut fitter, &e.pyramid, &r)?;
            let pts: Vec<Vector2<f64>> = r.shape.xy().points;
            let fit = truth
                .with_points(pts)
                .map_err(|e| AamError::Eval(e.to_string()))?;
            out.push(CalibrationFit {
                score,
                normalised: point_to_point(&fit, &truth)? / norm,
                wrong_start,
            });
        }
    }
    Ok(out)
}

/// Right and wrong by normalised error.
pub const RIGHT_BELOW: f64 = 0.05;
/// See [`RIGHT_BELOW`].
pub const WRONG_ABOVE: f64 = 0.1;

/// The calibration from calibration fits (see the module documentation). `None` when
/// there are fewer than 5 right or 5 wrong fits.
pub fn calibration_from_fits(
    fits: &[CalibrationFit],
    split: &str,
    folds: usize,
) -> Option<LossCalibration> {
    let mut right: Vec<f64> = fits
        .iter()
        .filter(|f| f.normalised < RIGHT_BELOW && f.score.is_finite())
        .map(|f| f.score)
        .collect();
    let mut wrong: Vec<f64> = fits
        .iter()
        .filter(|f| f.normalised > WRONG_ABOVE)
        .map(|f| f.score)
        .collect();
    if right.len() < 5 || wrong.len() < 5 {
        return None;
    }
    right.sort_by(f64::total_cmp);
    wrong.sort_by(f64::total_cmp);
    let q = |v: &[f64], p: f64| -> f64 {
        let x = p * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x - x.floor());
        let hi = v[(i + 1).min(v.len() - 1)];
        if hi.is_finite() {
            v[i] + f * (hi - v[i])
        } else {
            v[i]
        }
    };
    let right_high = q(&right, 0.995);
    let wrong_low = q(&wrong, 0.005);
    let right_median = q(&right, 0.5);
    let errors = |t: f64| {
        let fl = right.iter().filter(|&&s| s > t).count() as f64 / right.len() as f64;
        let wk = wrong.iter().filter(|&&s| s <= t).count() as f64 / wrong.len() as f64;
        (fl, wk)
    };
    let threshold = if right_high < wrong_low {
        0.5 * (right_high + wrong_low)
    } else {
        // Overlap: the candidate with the fewest errors (each class weighted alike).
        right
            .iter()
            .chain(&wrong)
            .copied()
            .filter(|s| s.is_finite())
            .min_by(|&a, &b| {
                let (fa, wa) = errors(a);
                let (fb, wb) = errors(b);
                (fa + wa).total_cmp(&(fb + wb))
            })
            .unwrap_or(right_high)
    };
    let (false_loss, wrong_kept) = errors(threshold);
    Some(LossCalibration {
        split: split.to_string(),
        folds,
        right: right.len(),
        wrong: wrong.len(),
        right_median,
        right_high,
        wrong_low,
        threshold,
        margin: (wrong_low - right_median).max(0.1),
        false_loss,
        wrong_kept,
    })
}

/// Cross-validates the loss test on the training examples (originals): folds by person
/// (at most `settings.loss_folds`), a model built without each fold with `settings`
/// (calibrations off), the fold's images fitted from good and wrong starts. `None` when
/// the set is too small for it (fewer than 2 folds, or too few right or wrong fits).
pub fn calibrate_loss(
    examples: &[&TrainingExample],
    settings: &BuildSettings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Option<LossCalibration>> {
    let originals: Vec<&TrainingExample> =
        examples.iter().copied().filter(|e| !e.mirrored).collect();
    let mut persons: Vec<String> = originals
        .iter()
        .map(|e| person_of(e, &settings.person_separator))
        .collect();
    persons.sort();
    persons.dedup();
    let (keys, split): (Vec<String>, String) = if persons.len() >= 2 {
        let sep = &settings.person_separator;
        (
            originals.iter().map(|e| person_of(e, sep)).collect(),
            format!("by person (file names up to '{sep}')"),
        )
    } else {
        (
            originals.iter().map(|e| e.stem()).collect(),
            "by image (one person: no file-name prefix before the separator)".into(),
        )
    };
    let mut distinct = keys.clone();
    distinct.sort();
    distinct.dedup();
    let folds = settings.loss_folds.min(distinct.len());
    if folds < 2 || originals.len() < 3 {
        return Ok(None);
    }
    // Persons (or images) dealt round-robin into the folds.
    let fold_of = |k: &str| distinct.iter().position(|d| d == k).unwrap_or(0) % folds;
    let scheme = settings
        .scheme
        .as_deref()
        .and_then(|s| Scheme::builtin_or_file(s).ok());
    let fold_settings = BuildSettings {
        loss_folds: 0,
        detector_calibration: false,
        ..settings.clone()
    };
    let mut fits = Vec::new();
    for f in 0..folds {
        progress(
            &format!("loss calibration: fold {} of {folds}", f + 1),
            f,
            folds,
        );
        let mut test: Vec<&TrainingExample> = Vec::new();
        let mut train: Vec<&TrainingExample> = Vec::new();
        for (e, k) in originals.iter().zip(&keys) {
            if fold_of(k) == f {
                test.push(e);
            } else {
                train.push(e);
            }
        }
        if train.len() < 2 || test.is_empty() {
            continue;
        }
        let model = AamModel::build_from(&train, &fold_settings, &mut |_, _, _| {})?;
        fits.extend(calibration_fits(&model, &test, scheme.as_ref())?);
    }
    Ok(calibration_from_fits(&fits, &split, folds))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fit(score: f64, normalised: f64) -> CalibrationFit {
        CalibrationFit {
            score,
            normalised,
            wrong_start: false,
        }
    }

    #[test]
    fn separated_scores_give_the_midpoint_and_the_margin() {
        let mut fits: Vec<CalibrationFit> = (0..200)
            .map(|i| fit(1.0 + 0.002 * i as f64, 0.02))
            .collect();
        fits.extend((0..200).map(|i| fit(2.0 + 0.01 * i as f64, 0.3)));
        fits.push(fit(9.0, 0.07)); // neither right nor wrong: ignored
        let c = calibration_from_fits(&fits, "test", 2).unwrap();
        assert_eq!((c.right, c.wrong), (200, 200));
        assert!((c.right_median - 1.2).abs() < 0.01, "{c:?}");
        assert!(
            c.right_high < 1.4 && c.wrong_low > 2.0 && c.wrong_low < 2.02,
            "{c:?}"
        );
        assert!((c.threshold - 0.5 * (c.right_high + c.wrong_low)).abs() < 1e-12);
        assert_eq!((c.false_loss, c.wrong_kept), (0.0, 0.0));
        assert!((c.margin - (c.wrong_low - c.right_median)).abs() < 1e-12);
        // The three limits in order, and the verdicts.
        assert!(c.threshold < c.confirmed_limit());
        assert_eq!(c.verdict(c.threshold, false, None), Some(Evidence::Score));
        let between = c.threshold + 0.3 * c.margin;
        assert_eq!(c.verdict(between, false, None), None);
        assert_eq!(c.verdict(between, true, None), Some(Evidence::Detection));
        assert_eq!(c.verdict(between, false, Some(c.right_median)), None);
        assert_eq!(
            c.verdict(between, false, Some(c.threshold)),
            Some(Evidence::Track)
        );
        assert_eq!(c.verdict(c.confirmed_limit() + 0.01, true, Some(9.0)), None);
        assert_eq!(c.verdict(f64::INFINITY, true, Some(0.0)), None);
    }

    #[test]
    fn overlapping_scores_take_the_fewest_errors() {
        let mut fits: Vec<CalibrationFit> = (0..100).map(|i| fit(i as f64 / 100.0, 0.01)).collect();
        fits.extend((0..100).map(|i| fit(0.9 + i as f64 / 100.0, 0.5)));
        let c = calibration_from_fits(&fits, "test", 3).unwrap();
        assert!(c.threshold >= 0.89 && c.threshold <= 1.0, "{c:?}");
        assert!(c.false_loss + c.wrong_kept <= 0.11, "{c:?}");
        // Too few fits: no calibration.
        assert!(calibration_from_fits(&fits[..4], "t", 2).is_none());
    }
}
