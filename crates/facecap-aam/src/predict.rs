//! Parameter prediction: displacement experiments and the prediction matrix
//! (thesis sections 4.5.1 and 10.3).
//!
//! The fitter's update is linear: `δp = R r`, where `r = g_image − g_model` is the
//! texture residual and `δp = (δc, δa, δb, δt_x, δt_y)` the error of the current
//! parameters (see [`crate::model::Pose`] for the pose displacement). `R` is learnt on the
//! training images by *displacement experiments*: from each training example's true
//! parameters `(c_i, T_i)`, one parameter at a time is displaced by a known amount (each
//! combined parameter by the given multiples of its standard deviation; the pose by x and
//! y translations in fractions of the reference width and height, scale factors and
//! in-plane rotations, composed in reference units), the image texture is sampled under
//! the displaced shape, and the residual against the displaced model texture recorded.
//!
//! Two ways of turning the experiments into `R` ([`crate::settings::PredictionMethod`]):
//!
//! * **Jacobian** (default): for each parameter `j` the mean texture change per unit
//!   displacement is the average of the difference quotients `G_j = mean(r / δ_j)` over
//!   all its experiments (with symmetric displacements, an average of central
//!   differences over images and step sizes, each step size weighted alike, so the large
//!   displacements, where the texture response saturates, do not dominate), and
//!   `R = (GᵀG)⁻¹Gᵀ`.
//! * **Regression**: least squares of the displacement vectors on the residuals,
//!   `R = argmin Σ |δp − R r|²`. With tens of thousands of samples per residual and fewer
//!   experiments than samples, the problem is solved in the subspace spanned by `G`'s
//!   columns (orthonormal basis `U`): `z = Uᵀ r`, `R_z = P Zᵀ (Z Zᵀ)⁻¹`, `R = R_z Uᵀ`. This
//!   keeps the regression's optimal weighting of the experiments (including what one
//!   parameter's displacement does to the others' predictions) at the Jacobian's cost.
//!
//! After learning, the experiments of (up to ten) images are repeated to check the
//! prediction: for every displacement kind the mean error before and after one predicted
//! update is stored with the model (pose kinds: RMS landmark displacement in level-0
//! pixels; combined parameters: Mahalanobis distance in standard deviations)
//! ([`crate::model::PredictionCheck`]).

use nalgebra::{DMatrix, DVector};

use crate::error::{AamError, Result};
use crate::model::{
    LevelModel, Pose, PredictionCheck, ShapeFit, ShapeModel, Workspace, annotated_level_points,
};
use crate::settings::{BuildSettings, PredictionMethod};
use crate::training::TrainingExample;

/// One displacement experiment: which parameter, by how much.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Displacement {
    /// Index of the predicted parameter the experiment measures (`n_c + 0..4` for the pose).
    pub param: usize,
    /// The kind, for the checks: `0` combined, `1` x, `2` y, `3` scale, `4` rotation.
    pub kind: usize,
    /// Combined displacement (for kind 0).
    pub dc: f64,
    /// Pose displacement (kinds 1-4).
    pub dpose: [f64; 4],
}

/// Names of the displacement kinds.
pub const KIND_NAMES: [&str; 5] = ["combined", "x", "y", "scale", "rotation"];

/// The displacement experiments of one level.
pub fn displacements(
    settings: &BuildSettings,
    shape: &ShapeModel,
    level: &LevelModel,
) -> Vec<Displacement> {
    let d = &settings.displacements;
    let n_c = level.n_c();
    let mut out = Vec::new();
    for j in 0..n_c {
        for &k in &d.combined_sd {
            out.push(Displacement {
                param: j,
                kind: 0,
                dc: k * level.c_sd[j],
                dpose: [0.0; 4],
            });
        }
    }
    for &f in &d.x_fraction {
        out.push(Displacement {
            param: n_c + 2,
            kind: 1,
            dc: 0.0,
            dpose: [0.0, 0.0, f * shape.extent[0], 0.0],
        });
    }
    for &f in &d.y_fraction {
        out.push(Displacement {
            param: n_c + 3,
            kind: 2,
            dc: 0.0,
            dpose: [0.0, 0.0, 0.0, f * shape.extent[1]],
        });
    }
    for &s in &d.scale {
        out.push(Displacement {
            param: n_c,
            kind: 3,
            dc: 0.0,
            dpose: [s - 1.0, 0.0, 0.0, 0.0],
        });
    }
    for &r in &d.rotation_deg {
        let t = r.to_radians();
        out.push(Displacement {
            param: n_c + 1,
            kind: 4,
            dc: 0.0,
            dpose: [t.cos() - 1.0, t.sin(), 0.0, 0.0],
        });
    }
    out.retain(|x| x.dc != 0.0 || x.dpose.iter().any(|v| *v != 0.0));
    out
}

/// The full displacement vector of an experiment (`n_c + 4`).
fn delta_vector(d: &Displacement, n_c: usize) -> Vec<f64> {
    let mut v = vec![0.0; n_c + 4];
    if d.kind == 0 {
        v[d.param] = d.dc;
    } else {
        v[n_c..].copy_from_slice(&d.dpose);
    }
    v
}

/// The true parameters of a training example at a level.
pub(crate) struct Truth {
    c: Vec<f64>,
    pose: Pose,
}

pub(crate) fn truth(
    e: &TrainingExample,
    i: usize,
    level: &LevelModel,
    fit: &ShapeFit,
    settings: &BuildSettings,
    ws: &mut Workspace,
) -> Result<Truth> {
    let img = level_image(e, level.level)?;
    let pts = annotated_level_points(e, level.level);
    let mut g = vec![0.0f32; level.n_samples()];
    level.sample(&mut ws.warp, img, &pts, settings.normalisation, &mut g)?;
    let c = level.c_from(&fit.b_s[i], &g, 3.0);
    Ok(Truth {
        c,
        pose: fit.poses[i],
    })
}

fn level_image(e: &TrainingExample, l: usize) -> Result<crate::pyramid::LevelImage<'_>> {
    e.level(l).ok_or_else(|| {
        AamError::Training(format!(
            "{}: missing pyramid level {l}",
            e.image_path.display()
        ))
    })
}

/// Displaced parameters of an experiment.
fn displaced(t: &Truth, d: &Displacement) -> (Vec<f64>, Pose) {
    let mut c = t.c.clone();
    let mut pose = t.pose;
    if d.kind == 0 {
        c[d.param] += d.dc;
    } else {
        pose = t.pose.compose(&Pose::displacement(&d.dpose));
    }
    (c, pose)
}

/// Applies a predicted update `δp` with step `k` to `(c, pose)`:
/// `c ← c − k δc`, `T ← T ∘ D(k δpose)⁻¹`.
pub fn apply_update(c: &mut [f64], pose: &mut Pose, delta: &[f32], k: f64) -> bool {
    let n_c = c.len();
    for (v, d) in c.iter_mut().zip(delta) {
        *v -= k * *d as f64;
    }
    let dp = [
        k * delta[n_c] as f64,
        k * delta[n_c + 1] as f64,
        k * delta[n_c + 2] as f64,
        k * delta[n_c + 3] as f64,
    ];
    match Pose::displacement(&dp).inverse() {
        Some(inv) => {
            *pose = pose.compose(&inv);
            true
        }
        None => false,
    }
}

/// The images used for experiments (all, or `max` evenly spread).
fn experiment_images(n: usize, max: usize) -> Vec<usize> {
    if max == 0 || max >= n {
        return (0..n).collect();
    }
    (0..max).map(|k| k * n / max).collect()
}

/// Learns the prediction matrix of `level` and its checks.
pub(crate) fn learn_prediction(
    examples: &[&TrainingExample],
    settings: &BuildSettings,
    shape: &ShapeModel,
    fit: &ShapeFit,
    level: &mut LevelModel,
) -> Result<()> {
    let n_c = level.n_c();
    let n_p = n_c + 4;
    let ns = level.n_samples();
    let disps = displacements(settings, shape, level);
    let images = experiment_images(examples.len(), settings.max_experiment_images);
    let norm = settings.normalisation;

    // Pass 1: slopes (Jacobian columns) and the training error; one accumulator per
    // thread.
    let lvl: &LevelModel = level;
    type Sums = (Vec<f64>, Vec<f64>, f64);
    let partials: Vec<Result<Sums>> = par_chunks(&images, |part| {
        let mut num = vec![0.0f64; ns * n_p];
        let mut den = vec![0.0f64; n_p];
        let mut err = 0.0;
        let mut ws = Workspace::default();
        for &i in part {
            let e = examples[i];
            let t = truth(e, i, lvl, fit, settings, &mut ws)?;
            let img = level_image(e, lvl.level)?;
            err += lvl.evaluate(&mut ws, img, &t.c, &t.pose, norm)?;
            for d in &disps {
                let (c, pose) = displaced(&t, d);
                lvl.evaluate(&mut ws, img, &c, &pose, norm)?;
                // Each experiment contributes its difference quotient r / δ with equal
                // weight; with symmetric displacements the residual at the truth cancels,
                // so this is an average of central differences over step sizes.
                let dv = delta_vector(d, n_c)[d.param];
                let inv = 1.0 / dv;
                let col = &mut num[d.param * ns..(d.param + 1) * ns];
                for (a, &r) in col.iter_mut().zip(&ws.residual) {
                    *a += r as f64 * inv;
                }
                den[d.param] += 1.0;
            }
        }
        Ok((num, den, err))
    });
    let mut num = vec![0.0f64; ns * n_p];
    let mut den = vec![0.0f64; n_p];
    let mut err = 0.0;
    for p in partials {
        let (a, b, e0) = p?;
        for (x, y) in num.iter_mut().zip(&a) {
            *x += y;
        }
        for (x, y) in den.iter_mut().zip(&b) {
            *x += y;
        }
        err += e0;
    }
    level.training_error = err / images.len().max(1) as f64;
    if let Some(j) = den.iter().position(|&d| d.is_nan() || d <= 0.0) {
        return Err(AamError::Training(format!(
            "level {}: no displacement experiment for parameter {j}",
            level.level
        )));
    }
    let g = DMatrix::from_fn(ns, n_p, |i, j| num[j * ns + i] / den[j]);
    drop(num);
    let experiments = Experiments {
        examples,
        settings,
        fit,
        disps: &disps,
        images: &images,
    };
    let r = match settings.prediction {
        PredictionMethod::Jacobian => {
            let gtg = g.tr_mul(&g);
            let inv = gtg.try_inverse().ok_or_else(|| {
                AamError::Training(format!(
                    "level {}: the texture Jacobian is rank deficient (parameters with no visible effect)",
                    level.level
                ))
            })?;
            inv * g.transpose()
        }
        PredictionMethod::Regression => regression(&experiments, level, &g)?,
    };
    // nalgebra is column-major: r is n_p × ns; store row-major.
    level.predictor = (0..n_p)
        .flat_map(|p| (0..ns).map(move |s| (p, s)))
        .map(|(p, s)| r[(p, s)] as f32)
        .collect();
    level.checks = check_prediction(&experiments, level)?;
    Ok(())
}

/// The displacement experiments of a level: the training examples, the settings and shape
/// fit they are built with, the displacements, and the examples they are run on.
#[derive(Clone, Copy)]
struct Experiments<'a> {
    examples: &'a [&'a TrainingExample],
    settings: &'a BuildSettings,
    fit: &'a ShapeFit,
    disps: &'a [Displacement],
    images: &'a [usize],
}

fn regression(x: &Experiments, level: &LevelModel, g: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n_c = level.n_c();
    let n_p = n_c + 4;
    let u = g.clone().qr().q(); // ns × n_p, orthonormal columns
    let uf: Vec<f32> = (0..n_p)
        .flat_map(|j| u.column(j).iter().map(|&v| v as f32).collect::<Vec<_>>())
        .collect();
    let ns = level.n_samples();
    let norm = x.settings.normalisation;
    let partials: Vec<Result<(DMatrix<f64>, DMatrix<f64>)>> = par_chunks(x.images, |part| {
        let mut ws = Workspace::default();
        let mut zz = DMatrix::zeros(n_p, n_p);
        let mut pz = DMatrix::zeros(n_p, n_p);
        for &i in part {
            let e = x.examples[i];
            let t = truth(e, i, level, x.fit, x.settings, &mut ws)?;
            let img = level_image(e, level.level)?;
            for d in x.disps {
                let (c, pose) = displaced(&t, d);
                level.evaluate(&mut ws, img, &c, &pose, norm)?;
                let z = DVector::from_fn(n_p, |j, _| {
                    crate::linalg::dot(&uf[j * ns..(j + 1) * ns], &ws.residual) as f64
                });
                let p = DVector::from_vec(delta_vector(d, n_c));
                zz += &z * z.transpose();
                pz += p * z.transpose();
            }
        }
        Ok((zz, pz))
    });
    let mut zz = DMatrix::zeros(n_p, n_p);
    let mut pz = DMatrix::zeros(n_p, n_p);
    for p in partials {
        let (a, b) = p?;
        zz += a;
        pz += b;
    }
    let ridge = 1e-9 * zz.trace() / n_p as f64;
    let inv = (zz + DMatrix::identity(n_p, n_p) * ridge)
        .try_inverse()
        .ok_or_else(|| AamError::Training("regression matrix is singular".into()))?;
    Ok(pz * inv * u.transpose())
}

fn rms_px(model_shape: &[f64], a: &Pose, other: &[f64], b: &Pose) -> f64 {
    let n = model_shape.len() / 3;
    let mut s = 0.0;
    for k in 0..n {
        let p = a.apply(model_shape[3 * k], model_shape[3 * k + 1]);
        let q = b.apply(other[3 * k], other[3 * k + 1]);
        s += (p - q).norm_squared();
    }
    (s / n.max(1) as f64).sqrt()
}

fn check_prediction(x: &Experiments, level: &LevelModel) -> Result<Vec<PredictionCheck>> {
    let n_c = level.n_c();
    let n_p = n_c + 4;
    let some: Vec<usize> = experiment_images(x.images.len(), 10)
        .into_iter()
        .map(|k| x.images[k])
        .collect();
    let norm = x.settings.normalisation;
    let partials: Vec<Result<[(f64, f64, usize); 5]>> = par_map(&some, |&i| {
        let e = x.examples[i];
        let mut ws = Workspace::default();
        let t = truth(e, i, level, x.fit, x.settings, &mut ws)?;
        let img = level_image(e, level.level)?;
        let mut truth_shape = vec![0.0; 3 * fit_points(level)];
        level.shape_instance(&t.c, &mut truth_shape);
        let mut acc = [(0.0, 0.0, 0usize); 5];
        let mut delta = vec![0.0f32; n_p];
        let mut shp = vec![0.0; truth_shape.len()];
        for d in x.disps {
            let (mut c, mut pose) = displaced(&t, d);
            level.evaluate(&mut ws, img, &c, &pose, norm)?;
            let measure = |c: &[f64], pose: &Pose, shp: &mut Vec<f64>| -> f64 {
                if d.kind == 0 {
                    // Combined displacements: Mahalanobis distance in standard deviations.
                    c.iter()
                        .zip(&t.c)
                        .zip(&level.c_sd)
                        .map(|((a, b), s)| ((a - b) / s).powi(2))
                        .sum::<f64>()
                        .sqrt()
                } else {
                    level.shape_instance(c, shp);
                    rms_px(shp, pose, &truth_shape, &t.pose)
                }
            };
            let before = measure(&c, &pose, &mut shp);
            crate::linalg::matvec(&level.predictor, &ws.residual, &mut delta);
            apply_update(&mut c, &mut pose, &delta, 1.0);
            let after = measure(&c, &pose, &mut shp);
            let a = &mut acc[d.kind];
            a.0 += before;
            a.1 += after;
            a.2 += 1;
        }
        Ok(acc)
    });
    let mut acc = [(0.0, 0.0, 0usize); 5];
    for p in partials {
        for (a, b) in acc.iter_mut().zip(p?) {
            a.0 += b.0;
            a.1 += b.1;
            a.2 += b.2;
        }
    }
    Ok(acc
        .iter()
        .enumerate()
        .filter(|(_, a)| a.2 > 0)
        .map(|(k, a)| PredictionCheck {
            kind: KIND_NAMES[k].to_string(),
            before: a.0 / a.2 as f64,
            after: a.1 / a.2 as f64,
        })
        .collect())
}

fn fit_points(level: &LevelModel) -> usize {
    level.frame.shape().len()
}

/// Maps `f` over `items` on the available cores (scoped threads), keeping order.
pub(crate) fn par_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    par_chunks(items, |part| part.iter().map(&f).collect::<Vec<R>>())
        .into_iter()
        .flatten()
        .collect()
}

/// Runs `f` on up to one contiguous chunk of `items` per core, in order.
pub(crate) fn par_chunks<T: Sync, R: Send>(items: &[T], f: impl Fn(&[T]) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(items.len().max(1));
    if threads <= 1 {
        return vec![f(items)];
    }
    let chunk = items.len().div_ceil(threads);
    std::thread::scope(|s| {
        let handles: Vec<_> = items
            .chunks(chunk)
            .map(|part| {
                let f = &f;
                s.spawn(move || f(part))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}
