//! The project-out search: Gauss-Newton over the shape parameters and the pose with the
//! texture model's modes projected out of the residual, and the Jacobian measured at
//! every iteration.
//!
//! The combined search ([`crate::fit`]) predicts parameter updates from the texture
//! residual with one matrix learnt on the training faces, and its model shape comes from
//! the combined parameters, which tie shape to texture. The project-out cost of Matthews
//! and Baker (IJCV 2004, section 4.2, eq. 39) frees the texture to be anything the
//! texture model spans:
//!
//! `E(b, δ) = |P (g(b, T ∘ D(δ)) − ḡ)|² / n + w Σ_k b_k² / λ_k`,
//!
//! with `g` the normalised image texture under the shape `x̄ + Φ b`, `ḡ` the mean
//! texture, `P = I − U Uᵀ` the projection onto the complement of the texture modes `U`
//! and the second term a Gaussian prior on the shape parameters (eigenvalues `λ_k`,
//! weight `w` = [`crate::fit::FitSettings::shape_prior`] times the level's training
//! residual per sample over `n`: with weight 1 the MAP estimate for that residual as
//! independent pixel noise).
//!
//! Each iteration measures the Jacobian `J = ∂g/∂(b, δ)` by forward differences (one
//! texture sample per parameter, each moving the face by half a pixel of the level), so
//! the search follows this image's texture rather than a Jacobian precomputed on the
//! mean texture (the inverse-compositional form); the Gauss-Newton step solves
//! `(JᵀPJ / n + W) Δ = −(JᵀPr / n + W b)` (with `UᵀJ` computed once,
//! `JᵀPJ = JᵀJ − (UᵀJ)ᵀ(UᵀJ)`), and damped steps are tried as in the combined search.
//! Eliminating the texture parameters exactly in this way is also what the simultaneous
//! and Wiberg inverse-compositional fitters converge to (Papandreou and Maragos 2008;
//! Tzimiropoulos and Pantic 2013): their optimum is this cost's.
//!
//! Measured on IMM, leave one person out (BENCHMARKS.md), the combined search is the
//! better one: this cost's minimum lies further from the truth on unseen people (fits
//! started at the truth end 4.47 px off against 3.65 px), and starting it from the
//! combined search's result changes the mean little (3.57 against 3.65 px) at nine
//! times the time. It is here so that the two can be compared and chosen
//! (`aam-track --fitter`, `aam-build eval --fitter`).

use facecap_core::warp::PiecewiseAffine;
use nalgebra::{DMatrix, DVector, Vector2};

use crate::error::{AamError, Result};
use crate::model::{AamModel, LevelModel, Pose};
use crate::pyramid::LevelImage;
use crate::texture::TextureNormalisation;

/// How many times a step is solved again with more damping before a level stops.
const LM_TRIES: usize = 5;

/// What one level's project-out search ends with.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Shape parameters.
    pub b_s: DVector<f64>,
    /// Pose.
    pub pose: Pose,
    /// The project-out cost at the end (with the prior).
    pub cost: f64,
    /// Iterations.
    pub iterations: usize,
    /// Whether it stopped because nothing improved enough (not at the maximum).
    pub converged: bool,
}

/// The settings of one level's search (taken from the fit settings).
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Maximum iterations.
    pub max_iterations: usize,
    /// Damped step factors, tried in order.
    pub steps: Vec<f64>,
    /// Shape parameters are clamped to ± this many standard deviations.
    pub clamp_sd: f64,
    /// Stop when a step improves the cost by less than this fraction.
    pub tolerance: f64,
    /// Weight of the shape prior (1 = the MAP weight; 0 = none).
    pub shape_prior: f64,
}

/// Reusable buffers of the search (no allocation per iteration once sized).
#[derive(Debug, Clone, Default)]
pub struct ProjectOut {
    warp: PiecewiseAffine,
    shape: Vec<f64>,
    points: Vec<Vector2<f64>>,
    /// Normalised texture minus the mean at the current parameters.
    centred: Vec<f32>,
    /// Its projection onto the complement of the texture modes.
    residual: Vec<f32>,
    /// A perturbed texture.
    sample: Vec<f32>,
    /// Jacobian rows, one per parameter, `n` values each.
    jac: Vec<f32>,
    b: Vec<f64>,
    b_try: Vec<f64>,
}

/// The level's context of a search.
struct Level<'a> {
    model: &'a AamModel,
    lm: &'a LevelModel,
    image: LevelImage<'a>,
    norm: TextureNormalisation,
}

impl Level<'_> {
    /// Samples the normalised texture minus the mean under `(b, pose)` into `out`.
    fn centred(
        &self,
        po: &mut ProjectOut,
        b: &[f64],
        pose: &Pose,
        out_is_sample: bool,
    ) -> Result<()> {
        let sm = &self.model.shape;
        let n3 = 3 * sm.n_points;
        po.shape.resize(n3, 0.0);
        for (i, s) in po.shape.iter_mut().enumerate() {
            *s = sm.pca.mean[i]
                + b.iter()
                    .enumerate()
                    .map(|(k, bk)| sm.pca.components[(i, k)] * bk)
                    .sum::<f64>();
        }
        self.lm.image_points(&po.shape, pose, &mut po.points);
        let out = if out_is_sample {
            &mut po.sample
        } else {
            &mut po.centred
        };
        out.resize(self.lm.n_samples(), 0.0);
        self.lm
            .sample(&mut po.warp, self.image, &po.points, self.norm, out)?;
        for (v, m) in out.iter_mut().zip(&self.lm.po_mean) {
            *v -= m;
        }
        Ok(())
    }
}

/// Projects the texture modes out of `v` in place: `v − U (Uᵀ v)` (modified
/// Gram-Schmidt over the orthonormal columns).
fn project_out(v: &mut [f32], basis: &[f32]) {
    let n = v.len();
    if n == 0 {
        return;
    }
    for col in basis.chunks_exact(n) {
        let k = crate::linalg::dot(col, v);
        for (x, &u) in v.iter_mut().zip(col) {
            *x -= k * u;
        }
    }
}

impl ProjectOut {
    /// The project-out cost at `(b, pose)`: fills the centred texture and the residual.
    fn cost(&mut self, lv: &Level<'_>, b: &[f64], pose: &Pose, w: &[f64]) -> Result<f64> {
        lv.centred(self, b, pose, false)?;
        self.residual.clear();
        self.residual.extend_from_slice(&self.centred);
        project_out(&mut self.residual, &lv.lm.po_basis);
        let n = self.residual.len().max(1) as f64;
        let data: f64 = self
            .residual
            .iter()
            .map(|&r| (r as f64) * (r as f64))
            .sum::<f64>()
            / n;
        let prior: f64 = b.iter().zip(w).map(|(v, w)| w * v * v).sum();
        Ok(data + prior)
    }

    /// Searches one level from `(b_s, pose)`.
    pub fn fit_level(
        &mut self,
        model: &AamModel,
        level: usize,
        image: LevelImage<'_>,
        b_s: &DVector<f64>,
        pose: &Pose,
        settings: &Settings,
    ) -> Result<Outcome> {
        let lm = model
            .levels
            .get(level)
            .ok_or_else(|| AamError::Fit(format!("no model level {level}")))?;
        let lv = Level {
            model,
            lm,
            image,
            norm: model.settings.normalisation,
        };
        let sm = &model.shape;
        let n_s = sm.n_modes();
        let n_p = n_s + 4;
        let n = lm.n_samples();
        let sd: Vec<f64> = sm.pca.std_devs().iter().copied().collect();
        // Prior weights per shape parameter.
        let w0 = settings.shape_prior.max(0.0) * lm.training_error / n.max(1) as f64;
        let w: Vec<f64> = sm
            .pca
            .eigenvalues
            .iter()
            .map(|&l| if l > 0.0 { w0 / l } else { 0.0 })
            .collect();
        // Forward-difference steps: half a level pixel of movement (reference units).
        let h = 0.5 * (1u64 << level) as f64;
        let half_extent = 0.5 * sm.extent[0].max(sm.extent[1]).max(1e-9);
        let eps: Vec<f64> = (0..n_p)
            .map(|k| {
                if k < n_s {
                    let m = (0..sm.n_points)
                        .map(|i| {
                            sm.pca.components[(3 * i, k)].hypot(sm.pca.components[(3 * i + 1, k)])
                        })
                        .fold(0.0f64, f64::max);
                    if m > 1e-12 { h / m } else { 1.0 }
                } else if k < n_s + 2 {
                    h / half_extent
                } else {
                    h
                }
            })
            .collect();
        self.b.clear();
        self.b.extend(b_s.iter().copied());
        let mut pose = *pose;
        let mut cost = self.cost(&lv, &self.b.clone(), &pose, &w)?;
        let mut it = 0;
        let mut converged = false;
        self.jac.resize(n_p * n, 0.0);
        // The pose alone first, then pose and shape together: started off the face, the
        // joint search explains a displacement by deforming the shape to its limits.
        for pose_only in [true, false] {
            let first = if pose_only { n_s } else { 0 };
            let mut phase_it = 0;
            converged = false;
            while phase_it < settings.max_iterations {
                it += 1;
                phase_it += 1;
                // Jacobian of the centred texture by forward differences.
                self.jac[..first * n].fill(0.0);
                for k in first..n_p {
                    self.b_try.clear();
                    self.b_try.extend_from_slice(&self.b);
                    let mut p = pose;
                    if k < n_s {
                        self.b_try[k] += eps[k];
                    } else {
                        let mut d = [0.0; 4];
                        d[k - n_s] = eps[k];
                        p = pose.compose(&Pose::displacement(&d));
                    }
                    let bt = std::mem::take(&mut self.b_try);
                    let r = lv.centred(self, &bt, &p, true);
                    self.b_try = bt;
                    r?;
                    let inv = 1.0 / eps[k] as f32;
                    let row = &mut self.jac[k * n..(k + 1) * n];
                    for ((j, &s), &c) in row.iter_mut().zip(&self.sample).zip(&self.centred) {
                        *j = (s - c) * inv;
                    }
                }
                // Normal equations with the modes projected out.
                let n_t = lm.po_basis.len() / n.max(1);
                let mut utj = DMatrix::<f64>::zeros(n_t, n_p);
                for (t, col) in lm.po_basis.chunks_exact(n).enumerate() {
                    for k in 0..n_p {
                        utj[(t, k)] = crate::linalg::dot(col, &self.jac[k * n..(k + 1) * n]) as f64;
                    }
                }
                let mut hess = DMatrix::<f64>::zeros(n_p, n_p);
                let mut grad = DVector::<f64>::zeros(n_p);
                for i in 0..n_p {
                    let ri = &self.jac[i * n..(i + 1) * n];
                    grad[i] = crate::linalg::dot(ri, &self.residual) as f64;
                    for j in i..n_p {
                        let v = crate::linalg::dot(ri, &self.jac[j * n..(j + 1) * n]) as f64;
                        hess[(i, j)] = v;
                        hess[(j, i)] = v;
                    }
                }
                hess -= utj.tr_mul(&utj);
                hess /= n.max(1) as f64;
                grad /= n.max(1) as f64;
                for k in 0..n_s {
                    hess[(k, k)] += w[k];
                    grad[k] += w[k] * self.b[k];
                }
                // Levenberg-Marquardt: where no damped step of the Gauss-Newton solution
                // lowers the cost, the diagonal is raised (towards gradient descent) and the
                // solve repeated, a few times before the level counts as converged.
                if pose_only {
                    for k in 0..n_s {
                        grad[k] = 0.0;
                        hess[(k, k)] = 1.0;
                    }
                }
                let diag: Vec<f64> = (0..n_p).map(|k| hess[(k, k)].max(1e-12)).collect();
                let mut accepted = None;
                let mut mu = 0.0;
                for _ in 0..LM_TRIES {
                    let mut damped = hess.clone();
                    for (k, &d) in diag.iter().enumerate() {
                        damped[(k, k)] = d * (1.0 + mu + 1e-6);
                    }
                    let Some(chol) = damped.cholesky() else {
                        mu = (mu * 10.0).max(1e-3);
                        continue;
                    };
                    let step = chol.solve(&(-&grad));
                    for &k in &settings.steps {
                        self.b_try.clear();
                        self.b_try
                            .extend(self.b.iter().zip(step.iter()).map(|(b, d)| b + k * d));
                        for (v, s) in self.b_try.iter_mut().zip(&sd) {
                            let lim = settings.clamp_sd * s;
                            *v = v.clamp(-lim, lim);
                        }
                        let d = [
                            k * step[n_s],
                            k * step[n_s + 1],
                            k * step[n_s + 2],
                            k * step[n_s + 3],
                        ];
                        let p = pose.compose(&Pose::displacement(&d));
                        if !p.is_valid() {
                            continue;
                        }
                        let bt = std::mem::take(&mut self.b_try);
                        let c = self.cost(&lv, &bt, &p, &w);
                        self.b_try = bt;
                        let c = c?;
                        if c < cost {
                            accepted = Some((c, p));
                            break;
                        }
                    }
                    if accepted.is_some() {
                        break;
                    }
                    mu = (mu * 10.0).max(1e-3);
                }
                match accepted {
                    Some((c, p)) => {
                        std::mem::swap(&mut self.b, &mut self.b_try);
                        pose = p;
                        let gain = (cost - c) / cost.max(1e-300);
                        cost = c;
                        if gain < settings.tolerance {
                            converged = true;
                            break;
                        }
                    }
                    None => {
                        // The residual buffers hold the last try: restore the current ones.
                        let b = self.b.clone();
                        cost = self.cost(&lv, &b, &pose, &w)?;
                        converged = true;
                        break;
                    }
                }
            }
        }
        Ok(Outcome {
            b_s: DVector::from_column_slice(&self.b),
            pose,
            cost,
            iterations: it,
            converged,
        })
    }
}
