//! Initialisation of a fit: from a shape, from a box, or automatically.
//!
//! The automatic initialiser follows AAM-API's: a coarse grid search over position and
//! scale at the coarsest pyramid level, where each candidate (the mean shape at that
//! position and scale, at the mean training rotation) gets a few search iterations; the
//! best candidates by fit error are then refined with the full coarse-to-fine search and
//! the one with the lowest final error wins.

use std::path::Path;

use crate::pyramid::ImagePyramid;
use facecap_core::formats::read_shape2;
use facecap_core::shape::Coordinates;
use nalgebra::Vector2;

use crate::error::{AamError, Result};
use crate::fit::{FitResult, FitState, Fitter};
use crate::model::{AamModel, Pose};

/// The state that puts the mean shape's xy bounding box into a box (pixels).
pub fn state_from_box(model: &AamModel, x: f64, y: f64, w: f64, h: f64) -> Result<FitState> {
    if !(w > 0.0 && h > 0.0 && x.is_finite() && y.is_finite() && w.is_finite() && h.is_finite()) {
        return Err(AamError::Fit(format!("box {x},{y},{w},{h} is not usable")));
    }
    let mean = model.shape.mean_xy();
    let (lo, hi) = mean
        .iter()
        .fold((mean[0], mean[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let ext = hi - lo;
    let s = 0.5 * (w / ext.x + h / ext.y);
    let c_ref = (lo + hi) * 0.5;
    let pose = Pose::new(s, 0.0, x + 0.5 * w - s * c_ref.x, y + 0.5 * h - s * c_ref.y);
    Ok(FitState {
        b_s: nalgebra::DVector::zeros(model.shape.n_modes()),
        pose,
    })
}

/// An initial state from `--init`: a shape file (`.asf`, `.asf3d`, `.pts`; relative
/// coordinates are taken relative to an image of `width × height`) or a box `x,y,w,h` in
/// pixels.
pub fn read_init(arg: &str, fitter: &Fitter, width: usize, height: usize) -> Result<FitState> {
    let parts: Vec<&str> = arg.split(',').collect();
    if parts.len() == 4 && !Path::new(arg).exists() {
        let v: Vec<f64> = parts
            .iter()
            .map(|p| p.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| AamError::Fit(format!("--init '{arg}': a box is four numbers x,y,w,h")))?;
        return state_from_box(fitter.model(), v[0], v[1], v[2], v[3]);
    }
    if !Path::new(arg).is_file() {
        return Err(AamError::Fit(format!(
            "--init '{arg}': neither a box x,y,w,h nor an existing shape file"
        )));
    }
    let shape = read_shape2(Path::new(arg))?;
    let shape = match shape.coordinates {
        Coordinates::Relative => shape
            .to_pixels(width as u32, height as u32)
            .map_err(|e| AamError::Fit(format!("{arg}: {e}")))?,
        Coordinates::Pixels => shape,
    };
    fitter.state_from_xy(&shape.points).map_err(|e| match e {
        AamError::Fit(m) => AamError::Fit(format!("--init {arg}: {m}")),
        other => other,
    })
}

facecap_core::with_defaults! {
    /// Settings of the automatic initialiser.
    #[derive(Debug, Clone, PartialEq)]
    pub struct AutoInitSettings {
        /// Candidate scales, as multiples of the mean training scale. Default `[0.8, 1, 1.25]`.
        pub scales: Vec<f64> = vec![0.8, 1.0, 1.25],
        /// Grid step as a fraction of the face width at that scale. Default 0.25.
        pub step_fraction: f64 = 0.25,
        /// Search iterations per candidate at the coarsest level. Default 6: on IMM (leave
        /// one person out) 3 iterations left one face of 100 unfound (worst 14.2 px, mean
        /// 4.38) and 6 none (worst 7.3 px, mean 4.30) for 5% more time; in the end-to-end test
        /// 3 missed the unseen subject's first frame.
        pub coarse_iterations: usize = 6,
        /// How many of the best candidates are refined. Default 4.
        pub keep: usize = 4,
    }
}

/// Finds the face automatically and fits it; returns the best refined fit.
pub fn auto_init(
    fitter: &mut Fitter,
    pyramid: &ImagePyramid,
    settings: &AutoInitSettings,
) -> Result<FitResult> {
    let model = fitter.model();
    let img = pyramid
        .level(0)
        .ok_or_else(|| AamError::Fit("empty pyramid".into()))?;
    let (w, h) = img.size();
    let (w, h) = (w as f64, h as f64);
    let coarse = (model.levels.len() - 1).min(pyramid.len() - 1);
    let mp = model.shape.mean_pose;
    let mut candidates: Vec<(f64, FitState)> = Vec::new();
    for &k in &settings.scales {
        let s = mp.scale() * k;
        if s.is_nan() || s <= 0.0 {
            continue;
        }
        let fw = s * model.shape.extent[0];
        let fh = s * model.shape.extent[1];
        let step = (fw * settings.step_fraction).max(2.0);
        let xs = grid(fw / 2.0, w - fw / 2.0, step, w / 2.0);
        let ys = grid(fh / 2.0, h - fh / 2.0, step, h / 2.0);
        for &cy in &ys {
            for &cx in &xs {
                let pose = Pose::new(s, mp.angle(), cx, cy);
                let st = fitter.mean_state(pose);
                let (st, e, _, _) =
                    fitter.fit_level(pyramid, coarse, &st, settings.coarse_iterations)?;
                if e.is_finite() {
                    candidates.push((e, st));
                }
            }
        }
    }
    if candidates.is_empty() {
        return Err(AamError::Fit(
            "automatic initialisation found no candidate".into(),
        ));
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    candidates.truncate(settings.keep.max(1));
    let mut best: Option<FitResult> = None;
    for (_, st) in candidates {
        let r = fitter.fit(pyramid, &st)?;
        if best.as_ref().is_none_or(|b| r.error < b.error) {
            best = Some(r);
        }
    }
    best.ok_or_else(|| AamError::Fit("automatic initialisation failed".into()))
}

facecap_core::with_defaults! {
    /// Settings of the search around a face detection ([`box_search`]).
    #[derive(Debug, Clone, PartialEq)]
    pub struct BoxSearchSettings {
        /// Scales tried, as multiples of the box's expected face size. Default
        /// `[0.9, 1, 1.1]` (the box sizes of faces vary by about 5-10% between people).
        pub scales: Vec<f64> = vec![0.9, 1.0, 1.1],
        /// Positions tried: offsets of the start in fractions of the box width, in x and in
        /// y (a 5 × 5 grid for the default `[-0.2, -0.1, 0, 0.1, 0.2]`: the box of a face
        /// turned by 15° or more can sit a fifth of its width off the face's centre; on
        /// the clutter set the 3 × 3 grid of ±0.1 kept a fit one feature too low).
        pub offsets: Vec<f64> = vec![-0.2, -0.1, 0.0, 0.1, 0.2],
        /// Search iterations per candidate at the coarsest level. Default 6.
        pub coarse_iterations: usize = 6,
        /// How many of the best candidates are refined. Default 3.
        pub keep: usize = 3,
    }
}

/// The search around a face box: the starts of [`crate::detection::start_from_box`] on a
/// small grid of positions and scales, a few coarse iterations each, the `keep` best
/// refined; returns the refined fits (best coarse first).
pub fn box_search(
    fitter: &mut Fitter,
    pyramid: &ImagePyramid,
    cal: &crate::detection::BoxCalibration,
    face: &crate::detection::FaceBox,
    settings: &BoxSearchSettings,
) -> Result<Vec<FitResult>> {
    let model = fitter.model();
    let coarse = (model.levels.len() - 1).min(pyramid.len().saturating_sub(1));
    let mut candidates: Vec<(f64, FitState)> = Vec::new();
    for &k in &settings.scales {
        let base = crate::detection::start_from_box(model, cal, face, k);
        for &dy in &settings.offsets {
            for &dx in &settings.offsets {
                let mut st = base.clone();
                st.pose.tx += dx * face.width;
                st.pose.ty += dy * face.width;
                let Ok((st, e, _, _)) =
                    fitter.fit_level(pyramid, coarse, &st, settings.coarse_iterations)
                else {
                    continue;
                };
                if e.is_finite() {
                    candidates.push((e, st));
                }
            }
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    candidates.truncate(settings.keep.max(1));
    let mut out = Vec::with_capacity(candidates.len());
    for (_, st) in candidates {
        if let Ok(r) = fitter.fit(pyramid, &st) {
            out.push(r);
        }
    }
    Ok(out)
}

/// Grid positions from `lo` to `hi` by `step`, centred; `[mid]` when the range is empty.
fn grid(lo: f64, hi: f64, step: f64, mid: f64) -> Vec<f64> {
    if hi <= lo {
        return vec![mid];
    }
    let n = ((hi - lo) / step).floor() as usize;
    let start = mid - (n as f64 / 2.0) * step;
    (0..=n).map(|i| start + i as f64 * step).collect()
}

/// The xy of a shape as points.
pub fn xy_points(shape: &facecap_core::shape::Shape3) -> Vec<Vector2<f64>> {
    shape
        .points
        .iter()
        .map(|p| Vector2::new(p.x, p.y))
        .collect()
}
