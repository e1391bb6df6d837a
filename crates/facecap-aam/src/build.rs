//! Building an appearance model from a training set (thesis chapter 4): the shape model
//! (generalised Procrustes alignment and PCA, with mirrored copies where the settings
//! ask for them), per pyramid level the texture and combined models and the parameter
//! prediction ([`crate::predict`]), then the detector's and the loss test's calibrations
//! ([`crate::detection`], [`crate::quality`]). What a model *is* (its parts, its `.amf`
//! sections, evaluating an instance) lives in [`crate::model`]; this module only makes
//! one, so `model` imports none of the modules that need a model.

use facecap_core::pca::{Pca, PcaOptions, Truncation};
use facecap_core::procrustes::{GpaOptions, generalized_procrustes};
use facecap_core::shape::{Coordinates, Shape2};
use facecap_core::triangulation::{delaunay, delaunay_shape, read_triangulation};
use facecap_core::warp::{PiecewiseAffine, ReferenceFrame};
use nalgebra::{DMatrix, DVector, Vector2};

use crate::error::{AamError, Result};
use crate::model::{
    AamModel, LevelModel, Pose, Progress, ShapeFit, ShapeModel, TrainingRecord,
    annotated_level_points,
};
use crate::settings::{BuildSettings, TextureRegion};
use crate::texture::align_training_textures;
use crate::training::{TrainingExample, TrainingSet};

impl AamModel {
    /// Builds a model from all examples of a training set.
    pub fn build(set: &TrainingSet, settings: &BuildSettings, progress: Progress) -> Result<Self> {
        let all: Vec<&TrainingExample> = set.examples.iter().collect();
        Self::build_from(&all, settings, progress)
    }

    /// Builds a model from the given examples (e.g. one fold of an evaluation).
    pub fn build_from(
        examples: &[&TrainingExample],
        settings: &BuildSettings,
        progress: Progress,
    ) -> Result<Self> {
        settings.validate()?;
        if examples.len() < 2 {
            return Err(AamError::Training(format!(
                "{} training example(s); a model needs at least 2",
                examples.len()
            )));
        }
        for e in examples {
            if e.pyramid.len() < settings.levels {
                return Err(AamError::Training(format!(
                    "{}: image pyramid has {} levels, the build needs {}",
                    e.image_path.display(),
                    e.pyramid.len(),
                    settings.levels
                )));
            }
        }
        let mirrored = match settings.mirror {
            crate::settings::Mirror::Never => Vec::new(),
            m => {
                let by_name = settings
                    .scheme
                    .as_deref()
                    .and_then(|s| facecap_core::scheme::Scheme::builtin_or_file(s).ok())
                    .filter(|s| s.points() == examples[0].shape.len())
                    .and_then(|s| s.mirror());
                match mirrored_copies(examples, by_name) {
                    Ok(v) => v,
                    Err(e) if m == crate::settings::Mirror::Always => return Err(e),
                    Err(_) => Vec::new(),
                }
            }
        };
        let originals = examples;
        let all: Vec<&TrainingExample> = examples.iter().copied().chain(&mirrored).collect();
        let examples = &all[..];
        let (shape, fit) = build_shape_model(examples, settings)?;
        let mut levels = Vec::with_capacity(settings.levels);
        for l in 0..settings.levels {
            progress(&format!("level {l}: texture model"), l, settings.levels);
            let mut level = build_level(examples, settings, &shape, &fit, l)?;
            progress(
                &format!("level {l}: parameter prediction"),
                l,
                settings.levels,
            );
            crate::predict::learn_prediction(examples, settings, &shape, &fit, &mut level)?;
            levels.push(level);
        }
        let boxes = if settings.detector_calibration {
            progress(
                "face detector calibration",
                settings.levels,
                settings.levels,
            );
            let n = originals.len();
            Some(
                crate::detection::calibrate_boxes(
                    originals,
                    &fit.poses[..n],
                    &crate::detection::DetectorSettings::default(),
                )
                .map_err(|e| AamError::Training(e.to_string()))?,
            )
        } else {
            None
        };
        let loss = if settings.loss_folds > 0 {
            crate::quality::calibrate_loss(originals, settings, progress)?
        } else {
            None
        };
        progress("done", settings.levels, settings.levels);
        Ok(AamModel {
            settings: settings.clone(),
            training: originals
                .iter()
                .map(|e| {
                    let (w, h) = e.size();
                    TrainingRecord {
                        name: e
                            .shape_path
                            .file_name()
                            .map(|n| n.to_string_lossy().into_owned())
                            .unwrap_or_default(),
                        width: w,
                        height: h,
                    }
                })
                .collect(),
            shape,
            levels,
            boxes,
            loss,
            mirrored: mirrored.len(),
        })
    }
}

fn pca_err(what: &'static str) -> impl Fn(facecap_core::pca::PcaError) -> AamError {
    move |source| AamError::Pca { what, source }
}

/// The PCA of the columns of `cols` keeping `fraction` of the variance; `what` the columns
/// are names them in the error.
fn pca_keeping(cols: DMatrix<f64>, fraction: f64, what: &'static str) -> Result<Pca> {
    Pca::from_owned_columns(
        cols,
        &PcaOptions {
            truncation: Truncation::Fraction(fraction),
            ..PcaOptions::default()
        },
    )
    .map_err(pca_err(what))
}

/// The mirrored copies of the examples, through the left-right correspondence given (the
/// scheme's, by point names) or else that of their mean shape (scale and position
/// normalised, faces as they stand in the images).
fn mirrored_copies(
    examples: &[&TrainingExample],
    by_name: Option<Vec<usize>>,
) -> Result<Vec<TrainingExample>> {
    if let Some(m) = by_name {
        return examples.iter().map(|e| e.mirrored_copy(&m)).collect();
    }
    let k = examples[0].shape.len();
    let mut mean = vec![Vector2::zeros(); k];
    for e in examples {
        let xy: Vec<Vector2<f64>> = e
            .shape
            .points
            .iter()
            .map(|p| Vector2::new(p.x, p.y))
            .collect();
        let c = xy.iter().sum::<Vector2<f64>>() / k as f64;
        let size = (xy.iter().map(|p| (p - c).norm_squared()).sum::<f64>() / k as f64).sqrt();
        if size.is_nan() || size <= 0.0 {
            return Err(AamError::Training(format!(
                "{}: degenerate shape",
                e.shape_path.display()
            )));
        }
        for (m, p) in mean.iter_mut().zip(&xy) {
            *m += (p - c) / size;
        }
    }
    let mirror = facecap_core::shape::mirror_correspondence(&mean, 0.1).map_err(|e| {
        AamError::Training(format!(
            "mirror: the training shapes cannot be mirrored: {e}"
        ))
    })?;
    examples.iter().map(|e| e.mirrored_copy(&mirror)).collect()
}

/// Shape model and the training shapes' parameters and poses.
pub(crate) fn build_shape_model(
    examples: &[&TrainingExample],
    settings: &BuildSettings,
) -> Result<(ShapeModel, ShapeFit)> {
    let flat: Vec<Shape2> = examples.iter().map(|e| e.shape.xy()).collect();
    let gpa = generalized_procrustes(
        &flat,
        &GpaOptions {
            max_iterations: settings.gpa_iterations,
            ..GpaOptions::default()
        },
    )?;
    let k = flat[0].len();
    // Reference units: the mean scaled to fit the level-0 frame width with a margin,
    // centred at the origin.
    let margin = 1.0;
    let (lo, hi) = gpa
        .mean
        .bounds()
        .ok_or_else(|| AamError::Training("empty mean shape".into()))?;
    let width = hi.x - lo.x;
    if width.is_nan() || width <= 0.0 {
        return Err(AamError::Training("mean shape has zero width".into()));
    }
    let k_ref = (settings.reference_width as f64 - 1.0 - 2.0 * margin) / width;
    let has_depth = examples
        .iter()
        .any(|e| e.shape.points.iter().any(|p| p[2] != 0.0));
    let mut cols = DMatrix::zeros(3 * k, examples.len());
    let mut poses = Vec::with_capacity(examples.len());
    for (i, (e, t)) in examples.iter().zip(&gpa.transforms).enumerate() {
        let zmean = e.shape.points.iter().map(|p| p[2]).sum::<f64>() / k as f64;
        for (j, p) in e.shape.points.iter().enumerate() {
            let q = t.apply_point(&Vector2::new(p[0], p[1])) * k_ref;
            cols[(3 * j, i)] = q.x;
            cols[(3 * j + 1, i)] = q.y;
            cols[(3 * j + 2, i)] = k_ref * t.scale * (p[2] - zmean);
        }
        // Pose: reference units -> image = t⁻¹ ∘ scale(1 / k_ref).
        let inv = t.inverse();
        let s = inv.scale / k_ref;
        poses.push(Pose::new(
            s,
            inv.angle(),
            inv.translation.x,
            inv.translation.y,
        ));
    }
    let pca = pca_keeping(cols.clone(), settings.shape_variance, "shapes")?;
    let b_s: Vec<DVector<f64>> = (0..examples.len())
        .map(|i| pca.project(&cols.column(i).into_owned()))
        .collect::<std::result::Result<_, _>>()
        .map_err(pca_err("shapes"))?;
    let mean_xy: Vec<Vector2<f64>> = (0..k)
        .map(|j| Vector2::new(pca.mean[3 * j], pca.mean[3 * j + 1]))
        .collect();
    let mean_shape = Shape2 {
        points: mean_xy.clone(),
        info: examples[0].shape.info.clone(),
        coordinates: Coordinates::Pixels,
        host_image: None,
    };
    let triangulation = match &settings.triangulation {
        Some(p) => read_triangulation(p, Some(k))?,
        None => match settings.region {
            TextureRegion::Shape => delaunay_shape(&mean_shape)?,
            TextureRegion::ConvexHull => delaunay(&mean_xy)?,
        },
    };
    let (mlo, mhi) = mean_xy
        .iter()
        .fold((mean_xy[0], mean_xy[0]), |(lo, hi), p| {
            (lo.inf(p), hi.sup(p))
        });
    let n = poses.len() as f64;
    let mean_pose = Pose {
        a: poses.iter().map(|p| p.a).sum::<f64>() / n,
        b: poses.iter().map(|p| p.b).sum::<f64>() / n,
        tx: poses.iter().map(|p| p.tx).sum::<f64>() / n,
        ty: poses.iter().map(|p| p.ty).sum::<f64>() / n,
    };
    Ok((
        ShapeModel {
            n_points: k,
            has_depth,
            info: examples[0].shape.info.clone(),
            triangulation,
            pca,
            mean_pose,
            extent: [mhi.x - mlo.x, mhi.y - mlo.y],
        },
        ShapeFit { b_s, poses },
    ))
}

fn build_level(
    examples: &[&TrainingExample],
    settings: &BuildSettings,
    shape: &ShapeModel,
    fit: &ShapeFit,
    l: usize,
) -> Result<LevelModel> {
    let s = 1.0 / (1u64 << l) as f64;
    let margin = 1.0;
    let mean_xy = shape.mean_xy();
    let lo = mean_xy.iter().fold(mean_xy[0], |lo, p| lo.inf(p));
    let offset = Vector2::new(margin, margin) - lo * s;
    let pts: Vec<Vector2<f64>> = mean_xy.iter().map(|p| p * s + offset).collect();
    let hi = pts.iter().fold(pts[0], |hi, p| hi.sup(p));
    let (fw, fh) = (
        (hi.x + margin).ceil() as usize + 1,
        (hi.y + margin).ceil() as usize + 1,
    );
    let fshape = Shape2::from_points(pts, Coordinates::Pixels);
    let frame = ReferenceFrame::with_size(&fshape, shape.triangulation.clone(), fw, fh)?;
    let channels = settings.channels.count();
    let ns = frame.num_samples() * channels;
    let mut warp = PiecewiseAffine::default();
    let mut textures = Vec::with_capacity(examples.len());
    for e in examples {
        let img = e.level(l).ok_or_else(|| {
            AamError::Training(format!(
                "{}: missing pyramid level {l}",
                e.image_path.display()
            ))
        })?;
        if img.channels() != settings.channels {
            return Err(AamError::Training(format!(
                "{}: image loaded as {}, the build wants {} textures",
                e.image_path.display(),
                img.channels().name(),
                settings.channels.name()
            )));
        }
        let pts = annotated_level_points(e, l);
        let mut g = vec![0.0f32; ns];
        img.sample(&mut warp, &frame, &pts, &mut g)?;
        textures.push(g);
    }
    let mean_texture = align_training_textures(&mut textures, settings.normalisation, 30);
    let tex_cols = DMatrix::from_fn(ns, textures.len(), |i, j| textures[j][i] as f64);
    let texture = pca_keeping(tex_cols.clone(), settings.texture_variance, "textures")?;
    let b_t = texture
        .project_columns(&tex_cols)
        .map_err(pca_err("textures"))?;
    let sum_s = shape.pca.retained_variance();
    let sum_t = texture.retained_variance();
    let weight = if sum_s > 0.0 && sum_t > 0.0 {
        (sum_t / sum_s).sqrt()
    } else {
        1.0
    };
    let n_s = shape.n_modes();
    let n_t = texture.n_modes();
    let comb = DMatrix::from_fn(n_s + n_t, examples.len(), |i, j| {
        if i < n_s {
            weight * fit.b_s[j][i]
        } else {
            b_t[(i - n_s, j)]
        }
    });
    let combined = pca_keeping(comb, settings.combined_variance, "combined parameters")?;
    let mut level = LevelModel {
        level: l,
        frame,
        frame_offset: offset,
        channels,
        texture,
        mean_texture,
        combined,
        weight,
        predictor: Vec::new(),
        training_error: 0.0,
        checks: Vec::new(),
        shape_from_c: Vec::new(),
        shape_offset: Vec::new(),
        texture_from_c: Vec::new(),
        texture_offset: Vec::new(),
        c_sd: Vec::new(),
        c_from_bs: Vec::new(),
        c_offset: Vec::new(),
        po_basis: Vec::new(),
        po_mean: Vec::new(),
    };
    level.derive(shape)?;
    Ok(level)
}
