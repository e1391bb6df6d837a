//! Fitting a model to an image: the AAM search of thesis section 10.4, coarse to fine.
//!
//! At each pyramid level, from the current parameters `(c, T)`:
//! 1. make the model shape (3D, reference units) and texture from `c`;
//! 2. project the shape's xy to the image by the pose `T` and sample the image texture
//!    under it; normalise it photometrically;
//! 3. the residual `r = g_image − g_model` and the error `E = |r|² / n`;
//! 4. predict the parameter error `δp = R r`;
//! 5. try the damped steps `k = 1, 0.5, 0.25` (configurable): `c' = c − k δc` (clamped to
//!    ±3 standard deviations), `T' = T ∘ D(k δpose)⁻¹`; accept the first step that lowers
//!    `E`;
//! 6. stop when no step lowers the error (converged), when the relative improvement is
//!    below a tolerance (converged), or after a maximum of iterations.
//!
//! Optionally ([`FitSettings::robust`]) the error is Huber's M-estimator of the residual
//! (Huber 1964: quadratic up to a threshold `k σ`, linear beyond, `σ` the RMS residual of
//! the level's model at the training shapes) and the residual fed to the prediction is
//! clipped to `±k σ`, so that texture the model cannot explain (hair, a hand, a
//! highlight, an unseen person's features) pulls less. On IMM (leave one person out,
//! perturbed starts) `k = 1.5` removes the 2.6% of fits that fail (worst 24.6 px to
//! 7.1 px) and lowers the mean error (4.68 to 4.27 px); the median stays (4.32).
//!
//! The level-independent state between levels is `(b_s, T)`: shape parameters and pose.
//! On entering a level its combined parameters are estimated from `b_s` and the image
//! texture under the current shape ([`crate::model::LevelModel::c_from`]); on leaving, `b_s`
//! is read back from `c`.
//!
//! The inner loop allocates nothing: a [`Fitter`] keeps its buffers between fits (the
//! project-out search, [`FitterKind::ProjectOut`], allocates its small normal equations
//! each iteration).
//!
//! Beside this search, [`FitSettings::fitter`] can run the project-out search of
//! [`crate::project_out`] instead or after it at every level; BENCHMARKS.md compares
//! them (the combined search is the default: best on IMM's and franck's unseen people
//! among the fast ones).

use std::time::Instant;

use crate::pyramid::ImagePyramid;
use facecap_core::frame_image::FrameImage;
use facecap_core::shape::Shape3;
use nalgebra::{DVector, Vector2};

use crate::error::{AamError, Result};
use crate::model::{AamModel, Pose, Workspace};
use crate::predict::apply_update;

facecap_core::with_defaults! {
    /// Settings of the search.
    #[derive(Debug, Clone, PartialEq)]
    pub struct FitSettings {
        /// Maximum iterations per level. Default 30.
        pub max_iterations: usize = 30,
        /// Damped step factors, tried in order. Default `[1, 0.5, 0.25]`.
        pub steps: Vec<f64> = vec![1.0, 0.5, 0.25],
        /// Combined parameters are clamped to ± this many standard deviations. Default 3.
        pub clamp_sd: f64 = 3.0,
        /// Stop when an accepted step improves the error by less than this fraction.
        /// Default 1e-3 (on IMM, 1e-4 gives the same accuracy with 15% more iterations).
        pub tolerance: f64 = 1e-3,
        /// The coarsest level to fit (`None` = the model's coarsest). Tracking from the
        /// previous frame can start finer.
        pub start_level: Option<usize> = None,
        /// Huber threshold `k` in units of the level's training residual RMS (`None`: the
        /// plain mean squared residual, as in the thesis). See the module documentation.
        pub robust: Option<f64> = None,
        /// The search algorithm. Default [`FitterKind::Combined`].
        pub fitter: FitterKind = FitterKind::Combined,
        /// Weight of the project-out search's shape prior ([`crate::project_out`]; 1 =
        /// the MAP weight with the training residual as independent pixel noise, 0 =
        /// none). Default 100 (the best of 1 to 10⁵ on IMM: neighbouring pixels' residuals
        /// are far from independent).
        pub shape_prior: f64 = 100.0,
    }
}

/// Which search algorithm a fit runs (`aam-track --fitter NAME`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FitterKind {
    /// The combined-model search with the learnt predictor (thesis section 10.4).
    #[default]
    Combined,
    /// The project-out Gauss-Newton search over shape and pose ([`crate::project_out`]).
    ProjectOut,
    /// The combined search at every level, then the project-out search from its result
    /// at the same level.
    CombinedProjectOut,
}

impl FitterKind {
    /// Every kind, in the order they are listed.
    pub const ALL: [FitterKind; 3] = [
        FitterKind::Combined,
        FitterKind::ProjectOut,
        FitterKind::CombinedProjectOut,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            FitterKind::Combined => "combined",
            FitterKind::ProjectOut => "project-out",
            FitterKind::CombinedProjectOut => "combined+project-out",
        }
    }

    /// The kind of a command-line name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The kind of a command-line name, or an error listing the names (for argument
    /// parsers).
    pub fn parse(name: &str) -> std::result::Result<Self, String> {
        Self::from_name(name).ok_or_else(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|k| k.name()).collect();
            format!("unknown fitter `{name}`: one of {}", names.join(", "))
        })
    }

    /// Whether the final shape comes from the shape parameters (the project-out search)
    /// rather than from the combined parameters.
    fn shape_from_b_s(self) -> bool {
        !matches!(self, FitterKind::Combined)
    }
}

/// The level-independent fit state: shape parameters and pose.
#[derive(Debug, Clone, PartialEq)]
pub struct FitState {
    /// Shape parameters (one per shape mode).
    pub b_s: DVector<f64>,
    /// Pose (reference units to level-0 pixels).
    pub pose: Pose,
}

/// The result of one fit.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// The fitted 3D shape in level-0 pixels (z in the same scale, see
    /// [`AamModel::output_points`]).
    pub shape: Shape3,
    /// The final state (start of the next frame in tracking).
    pub state: FitState,
    /// The combined parameters at level 0.
    pub c: Vec<f64>,
    /// Final fit error at level 0 (mean squared normalised texture residual, also with
    /// [`FitSettings::robust`]).
    pub error: f64,
    /// Iterations, all levels together.
    pub iterations: usize,
    /// Whether the finest level stopped because nothing improved (not at the maximum).
    pub converged: bool,
    /// Wall time of the fit.
    pub seconds: f64,
    /// The error the search minimised at level 0: [`FitResult::error`] for the plain
    /// search, Huber's mean loss with [`FitSettings::robust`] (the tracker judges a lost
    /// frame by it, so that an occluder the robust search ignores does not lose it).
    pub search_error: f64,
}

/// A fitter bound to a model, with reusable buffers.
#[derive(Debug, Clone)]
pub struct Fitter<'m> {
    model: &'m AamModel,
    /// The search settings.
    pub settings: FitSettings,
    ws: Workspace,
    delta: Vec<f32>,
    c: Vec<f64>,
    c_try: Vec<f64>,
    texture: Vec<f32>,
    /// The searched error of the last level fitted.
    search_error: f64,
    po: crate::project_out::ProjectOut,
}

impl<'m> Fitter<'m> {
    /// A fitter with the given settings.
    pub fn new(model: &'m AamModel, settings: FitSettings) -> Self {
        Fitter {
            model,
            settings,
            ws: Workspace::default(),
            delta: Vec::new(),
            c: Vec::new(),
            c_try: Vec::new(),
            texture: Vec::new(),
            search_error: f64::NAN,
            po: crate::project_out::ProjectOut::default(),
        }
    }

    /// The model.
    pub fn model(&self) -> &'m AamModel {
        self.model
    }

    /// The state that puts the mean shape at `pose`.
    pub fn mean_state(&self, pose: Pose) -> FitState {
        FitState {
            b_s: DVector::zeros(self.model.shape.n_modes()),
            pose,
        }
    }

    /// The state that best explains a shape's xy (level-0 pixels).
    pub fn state_from_xy(&self, xy: &[Vector2<f64>]) -> Result<FitState> {
        let (b_s, pose) = self.model.shape.params_from_xy(xy)?;
        Ok(FitState { b_s, pose })
    }

    /// Builds the image pyramid a fit needs from a level-0 image, converted to the
    /// model's channels.
    pub fn pyramid(&self, image: &FrameImage) -> Result<ImagePyramid> {
        ImagePyramid::with_channels(image, self.model.settings.channels, self.model.levels.len())
    }

    fn check_pyramid(&self, pyramid: &ImagePyramid, from: usize) -> Result<()> {
        if pyramid.len() <= from {
            return Err(AamError::Fit(format!(
                "the image pyramid has {} levels, the fit starts at level {from}",
                pyramid.len()
            )));
        }
        Ok(())
    }

    /// Fits from `start`, coarse to fine.
    pub fn fit(&mut self, pyramid: &ImagePyramid, start: &FitState) -> Result<FitResult> {
        let t0 = Instant::now();
        let n_levels = self.model.levels.len();
        let from = self
            .settings
            .start_level
            .unwrap_or(n_levels - 1)
            .min(n_levels - 1);
        self.check_pyramid(pyramid, from)?;
        if !start.pose.is_valid() {
            return Err(AamError::Fit(
                "initial pose is not a valid similarity".into(),
            ));
        }
        let mut state = start.clone();
        let mut iterations = 0;
        let mut error = f64::INFINITY;
        let mut converged = false;
        let kind = self.settings.fitter;
        for l in (0..=from).rev() {
            if kind != FitterKind::ProjectOut {
                let (s, e, it, conv) =
                    self.fit_level(pyramid, l, &state, self.settings.max_iterations)?;
                state = s;
                error = e;
                iterations += it;
                converged = conv;
            }
            if kind.shape_from_b_s() {
                let (s, it, conv) = self.project_out_level(pyramid, l, &state)?;
                state = s;
                iterations += it;
                converged = conv;
            }
        }
        let model = self.model;
        let x: Vec<f64> = if kind.shape_from_b_s() {
            // The combined parameters and the error the loss test judges, at the
            // project-out state.
            error = self.error_at(pyramid, 0, &state)?;
            self.search_error = error;
            model.shape.instance(&state.b_s)?.iter().copied().collect()
        } else {
            let mut x = vec![0.0; 3 * model.shape.n_points];
            model.levels[0].shape_instance(&self.c, &mut x);
            x
        };
        let shape = model.output_shape(model.output_points(&x, &state.pose));
        Ok(FitResult {
            shape,
            state,
            c: self.c.clone(),
            error,
            iterations,
            converged,
            seconds: t0.elapsed().as_secs_f64(),
            search_error: self.search_error,
        })
    }

    /// A result at `state` without searching: the level-0 error of the state and the
    /// shape it gives (zero iterations, not converged).
    pub fn result_at(&mut self, pyramid: &ImagePyramid, state: &FitState) -> Result<FitResult> {
        let t0 = Instant::now();
        let error = self.error_at(pyramid, 0, state)?;
        let model = self.model;
        let mut x = vec![0.0; 3 * model.shape.n_points];
        model.levels[0].shape_instance(&self.c, &mut x);
        let shape = model.output_shape(model.output_points(&x, &state.pose));
        Ok(FitResult {
            shape,
            state: state.clone(),
            c: self.c.clone(),
            error,
            iterations: 0,
            converged: false,
            seconds: t0.elapsed().as_secs_f64(),
            search_error: error,
        })
    }

    /// The error of a state at a level without searching (the combined parameters are
    /// estimated as on entering a level).
    pub fn error_at(
        &mut self,
        pyramid: &ImagePyramid,
        level: usize,
        state: &FitState,
    ) -> Result<f64> {
        self.check_pyramid(pyramid, level)?;
        self.enter_level(pyramid, level, state)?;
        let lm = &self.model.levels[level];
        let img = pyramid
            .level(level)
            .ok_or_else(|| AamError::Fit("missing level".into()))?;
        lm.evaluate(
            &mut self.ws,
            img,
            &self.c,
            &state.pose,
            self.model.settings.normalisation,
        )
    }

    fn enter_level(&mut self, pyramid: &ImagePyramid, l: usize, state: &FitState) -> Result<()> {
        let model = self.model;
        let lm = model
            .levels
            .get(l)
            .ok_or_else(|| AamError::Fit(format!("no model level {l}")))?;
        let img = pyramid
            .level(l)
            .ok_or_else(|| AamError::Fit(format!("no image level {l}")))?;
        // Shape from b_s, texture sampled under it, then c.
        let inst = model.shape.instance(&state.b_s)?;
        lm.image_points(inst.as_slice(), &state.pose, &mut self.ws.points);
        self.texture.resize(lm.n_samples(), 0.0);
        let pts = std::mem::take(&mut self.ws.points);
        let r = lm.sample(
            &mut self.ws.warp,
            img,
            &pts,
            model.settings.normalisation,
            &mut self.texture,
        );
        self.ws.points = pts;
        r?;
        self.c = lm.c_from(&state.b_s, &self.texture, self.settings.clamp_sd);
        Ok(())
    }

    /// The project-out search at one level from `state`: the new state, the iterations
    /// and whether it converged.
    fn project_out_level(
        &mut self,
        pyramid: &ImagePyramid,
        l: usize,
        state: &FitState,
    ) -> Result<(FitState, usize, bool)> {
        let img = pyramid
            .level(l)
            .ok_or_else(|| AamError::Fit(format!("no image level {l}")))?;
        let settings = crate::project_out::Settings {
            max_iterations: self.settings.max_iterations,
            steps: self.settings.steps.clone(),
            clamp_sd: self.settings.clamp_sd,
            tolerance: self.settings.tolerance,
            shape_prior: self.settings.shape_prior,
        };
        let o = self
            .po
            .fit_level(self.model, l, img, &state.b_s, &state.pose, &settings)?;
        Ok((
            FitState {
                b_s: o.b_s,
                pose: o.pose,
            },
            o.iterations,
            o.converged,
        ))
    }

    /// Searches at one level from `state` for at most `max_iterations`; returns the new
    /// state, its error, the iterations and whether it converged.
    pub fn fit_level(
        &mut self,
        pyramid: &ImagePyramid,
        l: usize,
        state: &FitState,
        max_iterations: usize,
    ) -> Result<(FitState, f64, usize, bool)> {
        self.check_pyramid(pyramid, l)?;
        self.enter_level(pyramid, l, state)?;
        let model = self.model;
        let lm = &model.levels[l];
        let img = pyramid
            .level(l)
            .ok_or_else(|| AamError::Fit(format!("no image level {l}")))?;
        let norm = model.settings.normalisation;
        let n_c = lm.n_c();
        let mut pose = state.pose;
        let huber = self
            .settings
            .robust
            .filter(|k| k.is_finite() && *k > 0.0)
            .map(|k| (k * lm.training_error.max(1e-12).sqrt()) as f32);
        // `e` steers the search (robust or plain); `plain` is reported.
        let mut plain = lm.evaluate(&mut self.ws, img, &self.c, &pose, norm)?;
        let mut e = robust_error(&mut self.ws.residual, huber, plain);
        self.delta.resize(n_c + 4, 0.0);
        self.c_try.resize(n_c, 0.0);
        let mut it = 0;
        let mut converged = false;
        while it < max_iterations {
            it += 1;
            crate::linalg::matvec(&lm.predictor, &self.ws.residual, &mut self.delta);
            let mut accepted = None;
            for &k in &self.settings.steps {
                self.c_try.copy_from_slice(&self.c);
                let mut p = pose;
                if !apply_update(&mut self.c_try, &mut p, &self.delta, k) || !p.is_valid() {
                    continue;
                }
                for (v, s) in self.c_try.iter_mut().zip(&lm.c_sd) {
                    let lim = self.settings.clamp_sd * s;
                    *v = v.clamp(-lim, lim);
                }
                let plain_try = lm.evaluate(&mut self.ws, img, &self.c_try, &p, norm)?;
                let e_try = robust_error(&mut self.ws.residual, huber, plain_try);
                if e_try < e {
                    accepted = Some((e_try, plain_try, p));
                    break;
                }
            }
            match accepted {
                Some((e_new, plain_new, p)) => {
                    std::mem::swap(&mut self.c, &mut self.c_try);
                    pose = p;
                    plain = plain_new;
                    let gain = (e - e_new) / e.max(1e-300);
                    e = e_new;
                    if gain < self.settings.tolerance {
                        converged = true;
                        break;
                    }
                }
                None => {
                    converged = true;
                    break;
                }
            }
        }
        let b_s = lm.b_s_from(&self.c, model.shape.n_modes());
        self.search_error = e;
        Ok((FitState { b_s, pose }, plain, it, converged))
    }
}

/// With a Huber threshold `c`: clips `residual` to `±c` in place and returns Huber's
/// mean loss (`r²` up to `c`, `2c|r| - c²` beyond); without one, `plain`.
fn robust_error(residual: &mut [f32], c: Option<f32>, plain: f64) -> f64 {
    let Some(c) = c else {
        return plain;
    };
    let cd = c as f64;
    let mut acc = 0.0f64;
    for r in residual.iter_mut() {
        let a = r.abs();
        if a <= c {
            acc += (a as f64) * (a as f64);
        } else {
            acc += 2.0 * cd * a as f64 - cd * cd;
            *r = c.copysign(*r);
        }
    }
    acc / residual.len().max(1) as f64
}
