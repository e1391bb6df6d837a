//! Where an evaluation fit starts: AAM-API's perturbed starts about the truth, the
//! loss test's deliberately wrong ones, the background, and the state each gives;
//! re-exported by [`crate::eval`]. Shared by the evaluation and the loss test's
//! calibration ([`crate::quality`]).

use facecap_core::shape::Shape2;

use crate::error::{AamError, Result};
use crate::fit::{FitState, Fitter};
use crate::model::Pose;

/// Where a fit starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// The mean shape aligned to the truth, then displaced: `(dx, dy)` as fractions of
    /// the truth's width and height, rotation in degrees, scale factor.
    Perturbed {
        /// x displacement, fraction of the shape width.
        dx: f64,
        /// y displacement, fraction of the shape height.
        dy: f64,
        /// Rotation, degrees.
        rot_deg: f64,
        /// Scale factor.
        scale: f64,
    },
    /// The automatic start: the tracker's search of a new frame (face detector, a small
    /// grid around each box, the grid search as the fallback; [`crate::track`]).
    Automatic,
    /// A deliberately wrong start on the background: the mean shape at 0.6 times the
    /// mean training scale with its centre at `(x w, y h)` of the image.
    Background {
        /// Centre x, fraction of the image width.
        x: f64,
        /// Centre y, fraction of the image height.
        y: f64,
    },
}

impl Start {
    /// AAM-API's evaluation displacements: x ±10%, y ±10%, rotation ±5°, scale 0.95, 1.05.
    pub fn aam_api_set() -> Vec<Start> {
        let p = |dx, dy, rot_deg, scale| Start::Perturbed {
            dx,
            dy,
            rot_deg,
            scale,
        };
        vec![
            p(0.1, 0.0, 0.0, 1.0),
            p(-0.1, 0.0, 0.0, 1.0),
            p(0.0, 0.1, 0.0, 1.0),
            p(0.0, -0.1, 0.0, 1.0),
            p(0.0, 0.0, 5.0, 1.0),
            p(0.0, 0.0, -5.0, 1.0),
            p(0.0, 0.0, 0.0, 0.95),
            p(0.0, 0.0, 0.0, 1.05),
        ]
    }

    /// Deliberately wrong starts, for the loss test: the mean shape aligned to the truth
    /// then shifted by half a face in x or y, at 0.6 or 1.6 times the scale, and on the
    /// background in two corners.
    pub fn wrong_set() -> Vec<Start> {
        let p = |dx, dy, scale| Start::Perturbed {
            dx,
            dy,
            rot_deg: 0.0,
            scale,
        };
        vec![
            p(0.5, 0.0, 1.0),
            p(-0.5, 0.0, 1.0),
            p(0.0, 0.5, 1.0),
            p(0.0, -0.5, 1.0),
            p(0.0, 0.0, 0.6),
            p(0.0, 0.0, 1.6),
            Start::Background { x: 0.15, y: 0.15 },
            Start::Background { x: 0.85, y: 0.85 },
        ]
    }

    /// Whether the start is one of [`Start::wrong_set`] (or on the background).
    pub fn is_wrong(&self) -> bool {
        match self {
            Start::Automatic => false,
            Start::Background { .. } => true,
            Start::Perturbed { dx, dy, scale, .. } => {
                dx.abs() >= 0.3 || dy.abs() >= 0.3 || (scale.ln()).abs() >= 0.3
            }
        }
    }

    /// A short label.
    pub fn label(&self) -> String {
        match self {
            Start::Automatic => "auto".into(),
            Start::Background { x, y } => format!("background x{x} y{y}"),
            Start::Perturbed {
                dx,
                dy,
                rot_deg,
                scale,
            } => format!("dx{dx:+} dy{dy:+} r{rot_deg:+} s{scale}"),
        }
    }
}

/// The start state for a perturbed start: the mean shape aligned to the truth (or, with
/// `from_mean = false`, the model's best fit to the truth shape), then displaced in the
/// image about the truth's centroid.
pub fn perturbed_state(
    fitter: &Fitter,
    truth: &Shape2,
    start: &Start,
    from_mean: bool,
) -> Result<FitState> {
    let Start::Perturbed {
        dx,
        dy,
        rot_deg,
        scale,
    } = *start
    else {
        return Err(AamError::Eval("not a perturbed start".into()));
    };
    let aligned = fitter.state_from_xy(&truth.points)?;
    let mut st = if from_mean {
        fitter.mean_state(aligned.pose)
    } else {
        aligned
    };
    let (lo, hi) = truth
        .bounds()
        .ok_or_else(|| AamError::Eval("empty truth shape".into()))?;
    let c = truth
        .centroid()
        .ok_or_else(|| AamError::Eval("empty truth shape".into()))?;
    // P(x) = c + s R (x - c) + (dx w, dy h)
    let r = Pose::new(scale, rot_deg.to_radians(), 0.0, 0.0);
    let rc = r.apply(c.x, c.y);
    let p = Pose {
        a: r.a,
        b: r.b,
        tx: c.x - rc.x + dx * (hi.x - lo.x),
        ty: c.y - rc.y + dy * (hi.y - lo.y),
    };
    st.pose = p.compose(&st.pose);
    Ok(st)
}

/// The start state of a perturbed or background start in an image of `size` (width,
/// height): [`perturbed_state`] from the mean shape, or the mean shape at 0.6 times the
/// model's mean scale centred at the background start's place.
pub fn start_state(
    fitter: &Fitter,
    truth: &Shape2,
    start: &Start,
    size: (usize, usize),
) -> Result<FitState> {
    match *start {
        Start::Background { x, y } => {
            let mp = fitter.model().shape.mean_pose;
            Ok(fitter.mean_state(Pose::new(
                0.6 * mp.scale(),
                mp.angle(),
                x * size.0 as f64,
                y * size.1 as f64,
            )))
        }
        _ => perturbed_state(fitter, truth, start, true),
    }
}
