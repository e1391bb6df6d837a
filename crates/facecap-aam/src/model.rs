//! The appearance model: shape, texture and combined models per pyramid level, and its
//! `.amf` sections.
//!
//! # Shape model (thesis chapter 4.3-4.4)
//! Shapes are 3D: x and y in pixels of the host image, z from stereo in the same pixel
//! scale (z = 0 for 2D `.asf` input, which makes this an ordinary 2D AAM). They are
//! brought into a common frame by generalised Procrustes analysis with the similarity
//! group the fitter can undo: translation, scale and a rotation **about the viewing
//! axis** (the in-plane rotation). This is a 3D Procrustes alignment restricted to
//! in-plane rotation, computed as a 2D GPA of the xy coordinates whose scale is also
//! applied to z (and z centred). The restriction is deliberate: the fitter's pose is in
//! the image plane only (section 10.4), so any out-of-plane head rotation must be
//! captured by the shape modes, and the model's xy then project exactly onto the image
//! under the fitted pose. (A full 3D rotation alignment would remove out-of-plane rotation
//! from the shapes, and no in-plane pose could put it back.) The aligned shapes are
//! scaled into *reference units*, the pixels of the level-0 reference frame, and
//! modelled by PCA truncated by retained variance.
//!
//! # Texture model (4.4)
//! At pyramid level `l` the reference frame is the mean shape's xy scaled by `2^-l`; a
//! texture is the grey value (or the red, green and blue values, interleaved; see
//! [`crate::pyramid`]) at every frame pixel inside the triangulation, sampled from the
//! image pyramid level under the shape, photometrically normalised
//! ([`crate::texture`]) and modelled by PCA through the Gram matrix (Eckart-Young).
//!
//! # Combined model (4.4)
//! The shape and texture parameters of each training example are concatenated as
//! `b = [r·b_s; b_t]` and modelled once more by PCA: `b = μ + Q c`. The weight is a
//! scalar, `W_s = r I` with `r² = Σλ_t / Σλ_s` over the *retained* eigenvalues of the
//! texture and shape models (AAM-API's variant): one unit of shape parameter then carries
//! as much variance as one unit of texture parameter on average. It is simple, needs no
//! extra displacement experiment (Cootes's alternative estimates `r` by moving each
//! shape parameter and measuring the texture change) and is invariant to the number of
//! samples. Measured on IMM (leave one person out, perturbed starts), Cootes's
//! texture-change weight (about 1.9 times this `r` at level 0, equal at level 2) gave
//! the same accuracy: 4.71 / 4.30 px mean / median against 4.68 / 4.32 px.
//!
//! # Pose
//! [`Pose`] maps reference units to level-0 image pixels: `x' = a x - b y + t_x`,
//! `y' = b x + a y + t_y` (scale `√(a²+b²)`, angle `atan2(b, a)`). Level `l` image
//! positions follow by [`level_point`]: `p_l + 0.5 = (p_0 + 0.5) / 2^l`. A pose change is
//! a displacement `δ = (δa, δb, δt_x, δt_y)` **in reference units**, composed on the
//! right: `T' = T ∘ D(δ)` with `D(δ) = (1 + δa, δb, δt_x, δt_y)`, so parameter
//! prediction does not depend on how large the face is in the image.
//!
//! The model's `.amf` sections are read and written in [`crate::sections`].

use crate::pyramid::LevelImage;
use facecap_core::pca::Pca;
use facecap_core::procrustes::{FitKind, align_points};
use facecap_core::shape::{Coordinates, PointInfo, Shape3};
use facecap_core::triangulation::Triangulation;
use facecap_core::warp::{PiecewiseAffine, ReferenceFrame};
use nalgebra::{DMatrix, DVector, Vector2, Vector3};

use crate::calibration::{BoxCalibration, LossCalibration};
use crate::error::{AamError, Result};
use crate::settings::BuildSettings;
use crate::texture::normalise;
use crate::training::TrainingExample;

/// The `.amf` kind of an appearance model.
pub const AMF_KIND: &str = "AAM";

/// A similarity in the image plane, reference units to level-0 image pixels
/// (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// `s cos θ`.
    pub a: f64,
    /// `s sin θ`.
    pub b: f64,
    /// x translation.
    pub tx: f64,
    /// y translation.
    pub ty: f64,
}

impl Pose {
    /// The identity.
    pub fn identity() -> Self {
        Pose {
            a: 1.0,
            b: 0.0,
            tx: 0.0,
            ty: 0.0,
        }
    }
    /// From scale, angle (radians) and translation.
    pub fn new(scale: f64, angle: f64, tx: f64, ty: f64) -> Self {
        Pose {
            a: scale * angle.cos(),
            b: scale * angle.sin(),
            tx,
            ty,
        }
    }
    /// The displacement `D(δ) = (1 + δ0, δ1, δ2, δ3)`.
    pub fn displacement(d: &[f64; 4]) -> Self {
        Pose {
            a: 1.0 + d[0],
            b: d[1],
            tx: d[2],
            ty: d[3],
        }
    }
    /// The displacement vector of a pose, `(a - 1, b, tx, ty)`.
    pub fn to_delta(&self) -> [f64; 4] {
        [self.a - 1.0, self.b, self.tx, self.ty]
    }
    /// Scale.
    pub fn scale(&self) -> f64 {
        self.a.hypot(self.b)
    }
    /// Angle in radians.
    pub fn angle(&self) -> f64 {
        self.b.atan2(self.a)
    }
    /// Maps a point.
    #[inline]
    pub fn apply(&self, x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(
            self.a * x - self.b * y + self.tx,
            self.b * x + self.a * y + self.ty,
        )
    }
    /// `self ∘ first`: first `first`, then `self`.
    pub fn compose(&self, first: &Pose) -> Pose {
        let p = self.apply(first.tx, first.ty);
        Pose {
            a: self.a * first.a - self.b * first.b,
            b: self.a * first.b + self.b * first.a,
            tx: p.x,
            ty: p.y,
        }
    }
    /// The inverse, or `None` for a zero scale.
    pub fn inverse(&self) -> Option<Pose> {
        let n = self.a * self.a + self.b * self.b;
        if !(n > 0.0 && n.is_finite()) {
            return None;
        }
        let (a, b) = (self.a / n, -self.b / n);
        Some(Pose {
            a,
            b,
            tx: -(a * self.tx - b * self.ty),
            ty: -(b * self.tx + a * self.ty),
        })
    }
    /// True when all four numbers are finite and the scale is positive.
    pub fn is_valid(&self) -> bool {
        [self.a, self.b, self.tx, self.ty]
            .iter()
            .all(|v| v.is_finite())
            && self.scale() > 0.0
    }
}

/// Maps a level-0 pixel position to pyramid level `level`.
#[inline]
pub fn level_point(p: Vector2<f64>, level: usize) -> Vector2<f64> {
    let s = 1.0 / (1u64 << level) as f64;
    Vector2::new((p.x + 0.5) * s - 0.5, (p.y + 0.5) * s - 0.5)
}

/// The shape model, shared by all levels.
#[derive(Debug, Clone)]
pub struct ShapeModel {
    /// Number of landmarks.
    pub n_points: usize,
    /// Whether the training shapes had depth (any non-zero z).
    pub has_depth: bool,
    /// Per-point path, type and connectivity (of the first training shape).
    pub info: Vec<PointInfo>,
    /// The triangulation of the reference frame.
    pub triangulation: Triangulation,
    /// PCA of the aligned shapes `[x0, y0, z0, x1, …]` in reference units.
    pub pca: Pca,
    /// Mean of the training poses (used by the automatic initialiser).
    pub mean_pose: Pose,
    /// Width and height of the mean shape's xy bounding box in reference units.
    pub extent: [f64; 2],
}

impl ShapeModel {
    /// Number of shape modes.
    pub fn n_modes(&self) -> usize {
        self.pca.n_modes()
    }

    /// The mean shape's xy in reference units.
    pub fn mean_xy(&self) -> Vec<Vector2<f64>> {
        (0..self.n_points)
            .map(|i| Vector2::new(self.pca.mean[3 * i], self.pca.mean[3 * i + 1]))
            .collect()
    }

    /// The shape `x̄ + Φ b` (reference units, 3 values per point).
    pub fn instance(&self, b: &DVector<f64>) -> Result<DVector<f64>> {
        self.pca
            .reconstruct(b)
            .map_err(|e| AamError::Fit(format!("shape parameters: {e}")))
    }

    /// Pose and shape parameters that best explain a shape's xy (level-0 pixels): the
    /// mean is aligned to it, the shape parameters fitted by least squares on x and y,
    /// and the pose re-aligned, twice. Parameters are clamped to ±3 standard deviations.
    pub fn params_from_xy(&self, xy: &[Vector2<f64>]) -> Result<(DVector<f64>, Pose)> {
        if xy.len() != self.n_points {
            return Err(AamError::Fit(format!(
                "initial shape has {} points, the model {}",
                xy.len(),
                self.n_points
            )));
        }
        let m = self.n_modes();
        let mut b = DVector::zeros(m);
        let mut pose = Pose::identity();
        // Rows of Φ for x and y only.
        let rows: Vec<usize> = (0..self.n_points)
            .flat_map(|i| [3 * i, 3 * i + 1])
            .collect();
        let phi = DMatrix::from_fn(rows.len(), m, |r, c| self.pca.components[(rows[r], c)]);
        let normal = phi.tr_mul(&phi) + DMatrix::identity(m, m) * 1e-9;
        let chol = normal.cholesky();
        let sd = self.pca.std_devs();
        for _ in 0..3 {
            let inst = self.instance(&b)?;
            let src: Vec<Vector2<f64>> = (0..self.n_points)
                .map(|i| Vector2::new(inst[3 * i], inst[3 * i + 1]))
                .collect();
            let al = align_points(&src, xy, FitKind::Similarity)?;
            pose = Pose::new(
                al.transform.scale,
                al.transform.angle(),
                al.transform.translation.x,
                al.transform.translation.y,
            );
            let Some(inv) = pose.inverse() else { break };
            if m == 0 {
                break;
            }
            let resid = DVector::from_fn(rows.len(), |r, _| {
                let p = inv.apply(xy[r / 2].x, xy[r / 2].y);
                let v = if r % 2 == 0 { p.x } else { p.y };
                v - self.pca.mean[rows[r]]
            });
            if let Some(ch) = &chol {
                b = ch.solve(&phi.tr_mul(&resid));
                for (v, s) in b.iter_mut().zip(sd.iter()) {
                    *v = v.clamp(-3.0 * s, 3.0 * s);
                }
            }
        }
        Ok((b, pose))
    }
}

/// How well parameter prediction worked on one displacement kind in training.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionCheck {
    /// What was displaced (`c0`, `x`, `scale`, ...).
    pub kind: String,
    /// Mean error before the update (pose kinds: RMS landmark distance in level-0
    /// pixels; combined: distance in standard deviations).
    pub before: f64,
    /// Mean error left after one predicted update, same units.
    pub after: f64,
}

/// The model of one pyramid level.
#[derive(Debug, Clone)]
pub struct LevelModel {
    /// The pyramid level (0 = full resolution).
    pub level: usize,
    /// The reference frame.
    pub frame: ReferenceFrame,
    /// Offset of the frame: frame point = reference units · 2^-level + offset.
    pub frame_offset: Vector2<f64>,
    /// Texture values per frame pixel (1 grey, 3 RGB).
    pub channels: usize,
    /// Texture PCA (dimension = texture values: frame pixels × channels).
    pub texture: Pca,
    /// The mean texture as f32 (zero mean, unit variance).
    pub mean_texture: Vec<f32>,
    /// Combined PCA of `[r·b_s; b_t]`.
    pub combined: Pca,
    /// The shape weight `r`.
    pub weight: f64,
    /// The prediction matrix `R`, `(n_c + 4) × n_samples`, row-major.
    pub predictor: Vec<f32>,
    /// Mean fit error (mean squared texture residual) at the training shapes.
    pub training_error: f64,
    /// Per displacement kind: mean displacement before and after one prediction.
    pub checks: Vec<PredictionCheck>,
    // Derived (not stored):
    /// `c → shape`: `3k × n_c`, row-major.
    pub(crate) shape_from_c: Vec<f64>,
    /// Shape at `c = 0` (3k).
    pub(crate) shape_offset: Vec<f64>,
    /// `c → texture`: `n_samples × n_c`, column-major (one column per mode, so the
    /// instance is a sum of scaled columns).
    pub(crate) texture_from_c: Vec<f32>,
    /// Texture at `c = 0`.
    pub(crate) texture_offset: Vec<f32>,
    /// Standard deviations of the combined modes.
    pub c_sd: Vec<f64>,
    /// `c` from `r b_s`: `Q_sᵀ`, `n_c × n_s`, row-major.
    pub(crate) c_from_bs: Vec<f64>,
    /// `Aᵀ ḡ_t + Qᵀ μ` (with `A = Φ_t Q_t` = `texture_from_c`), subtracted in [`LevelModel::c_from`].
    pub(crate) c_offset: Vec<f64>,
    /// The texture modes `Φ_t` as f32, one column of `n_samples` per mode (the
    /// project-out search, [`crate::project_out`]).
    pub(crate) po_basis: Vec<f32>,
    /// The texture model's mean `ḡ_t` as f32.
    pub(crate) po_mean: Vec<f32>,
}

impl LevelModel {
    /// Number of combined modes.
    pub fn n_c(&self) -> usize {
        self.combined.n_modes()
    }
    /// Number of predicted parameters (`n_c + 4`).
    pub fn n_params(&self) -> usize {
        self.n_c() + 4
    }
    /// Number of texture values: frame pixels × channels.
    pub fn n_samples(&self) -> usize {
        self.frame.num_samples() * self.channels
    }

    /// Checks that an image has the channels of this model.
    pub(crate) fn check_channels(&self, image: &LevelImage) -> Result<()> {
        if image.channels().count() != self.channels {
            return Err(AamError::Fit(format!(
                "the model samples {} channel(s), the image has {} ({})",
                self.channels,
                image.channels().count(),
                image.channels().name()
            )));
        }
        Ok(())
    }

    pub(crate) fn derive(&mut self, shape: &ShapeModel) -> Result<()> {
        let n_s = shape.n_modes();
        let n_c = self.n_c();
        let q = &self.combined.components;
        let mu = &self.combined.mean;
        let r = self.weight;
        // b_s = (μ_s + Q_s c) / r; shape = x̄ + Φ_s b_s.
        let q_s = q.rows(0, n_s);
        let q_t = q.rows(n_s, q.nrows() - n_s);
        let a_s = &shape.pca.components * q_s / r;
        let off_s = &shape.pca.mean + &shape.pca.components * mu.rows(0, n_s) / r;
        let a_g = &self.texture.components * q_t;
        let off_g = &self.texture.mean + &self.texture.components * mu.rows(n_s, mu.len() - n_s);
        self.shape_from_c = (0..a_s.nrows())
            .flat_map(|i| (0..n_c).map(move |j| (i, j)))
            .map(|(i, j)| a_s[(i, j)])
            .collect();
        self.shape_offset = off_s.iter().copied().collect();
        self.texture_from_c = a_g.iter().map(|&v| v as f32).collect();
        self.texture_offset = off_g.iter().map(|&v| v as f32).collect();
        self.c_sd = self.combined.std_devs().iter().copied().collect();
        // c = Qᵀ([r b_s; Φ_tᵀ(g - ḡ_t)] - μ) = Q_sᵀ r b_s + Aᵀ g - (Aᵀ ḡ_t + Qᵀ μ).
        self.c_from_bs = (0..n_c)
            .flat_map(|j| (0..n_s).map(move |i| (i, j)))
            .map(|(i, j)| q_s[(i, j)])
            .collect();
        let qmu = q.tr_mul(mu);
        let at_mean = a_g.tr_mul(&self.texture.mean);
        self.c_offset = (0..n_c).map(|j| at_mean[j] + qmu[j]).collect();
        self.po_basis = self.texture.components.iter().map(|&v| v as f32).collect();
        self.po_mean = self.texture.mean.iter().map(|&v| v as f32).collect();
        Ok(())
    }

    /// The model shape for combined parameters `c` (reference units, 3 values a point).
    pub fn shape_instance(&self, c: &[f64], out: &mut [f64]) {
        let n_c = c.len();
        for (i, o) in out.iter_mut().enumerate() {
            let row = &self.shape_from_c[i * n_c..(i + 1) * n_c];
            *o = self.shape_offset[i] + row.iter().zip(c).map(|(a, b)| a * b).sum::<f64>();
        }
    }

    /// The model texture for combined parameters `c`: the offset plus the sum of the
    /// mode columns scaled by `c`.
    pub fn texture_instance(&self, c: &[f64], out: &mut [f32]) {
        facecap_core::cpu::fast(
            #[inline(always)]
            || {
                let ns = out.len();
                out.copy_from_slice(&self.texture_offset[..ns]);
                for (j, &cj) in c.iter().enumerate() {
                    let col = &self.texture_from_c[j * ns..(j + 1) * ns];
                    let k = cj as f32;
                    for (o, &a) in out.iter_mut().zip(col) {
                        *o += k * a;
                    }
                }
            },
        )
    }

    /// Level image positions of a reference-unit shape under `pose`.
    pub fn image_points(&self, shape: &[f64], pose: &Pose, out: &mut Vec<Vector2<f64>>) {
        out.clear();
        out.extend(
            shape
                .chunks_exact(3)
                .map(|p| level_point(pose.apply(p[0], p[1]), self.level)),
        );
    }

    /// Samples and normalises the image texture under level image points `pts`.
    /// Returns the number of samples outside the image.
    pub fn sample(
        &self,
        warp: &mut PiecewiseAffine,
        image: LevelImage,
        pts: &[Vector2<f64>],
        normalisation: crate::texture::TextureNormalisation,
        out: &mut [f32],
    ) -> Result<usize> {
        self.check_channels(&image)?;
        let outside = image.sample(warp, &self.frame, pts, out)?;
        normalise(out, normalisation, &self.mean_texture);
        Ok(outside)
    }

    /// Combined parameters from shape parameters and a normalised image texture:
    /// `b_t = Φ_tᵀ (g - ḡ)`, `c = Qᵀ ([r b_s; b_t] - μ)`, clamped to ±3 sd.
    pub fn c_from(&self, b_s: &DVector<f64>, texture: &[f32], clamp: f64) -> Vec<f64> {
        let n_c = self.n_c();
        let n_s = b_s.len();
        let ns = texture.len();
        (0..n_c)
            .map(|j| {
                let from_shape: f64 = self.c_from_bs[j * n_s..(j + 1) * n_s]
                    .iter()
                    .zip(b_s.iter())
                    .map(|(q, b)| q * b)
                    .sum::<f64>()
                    * self.weight;
                let col = &self.texture_from_c[j * ns..(j + 1) * ns];
                let v = from_shape + crate::linalg::dot(col, texture) as f64 - self.c_offset[j];
                let lim = clamp * self.c_sd[j];
                v.clamp(-lim, lim)
            })
            .collect()
    }

    /// Shape parameters of combined parameters `c`: `b_s = (μ + Q c)_s / r`.
    pub fn b_s_from(&self, c: &[f64], n_s: usize) -> DVector<f64> {
        let cv = DVector::from_column_slice(c);
        let b = &self.combined.mean + &self.combined.components * cv;
        DVector::from_fn(n_s, |i, _| b[i] / self.weight)
    }
}

/// One training image in the model's record of its training set.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingRecord {
    /// Shape file name.
    pub name: String,
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
}

/// A complete multi-resolution appearance model.
#[derive(Debug, Clone)]
pub struct AamModel {
    /// How it was built.
    pub settings: BuildSettings,
    /// The training images.
    pub training: Vec<TrainingRecord>,
    /// The shape model.
    pub shape: ShapeModel,
    /// One model per level, finest (0) first.
    pub levels: Vec<LevelModel>,
    /// How the face detector's boxes sit on the training faces (`None`: not measured;
    /// [`crate::detection::calibration_of`] gives a stand-in).
    pub boxes: Option<BoxCalibration>,
    /// The cross-validated lost/found test (`None`: not calibrated;
    /// [`crate::quality::calibration_of`] gives a stand-in).
    pub loss: Option<LossCalibration>,
    /// Mirrored training copies the build used (0 without mirroring).
    pub mirrored: usize,
}

/// Progress callback: (stage, done, total).
pub type Progress<'a> = &'a mut dyn FnMut(&str, usize, usize);

/// Aligned training data shared by the level builds.
pub(crate) struct ShapeFit {
    pub b_s: Vec<DVector<f64>>,
    pub poses: Vec<Pose>,
}

impl AamModel {
    /// How the face detector's boxes relate to this model's pose: the measured
    /// calibration, or for models built without one the stand-in measured on IMM.
    pub fn box_calibration(&self) -> BoxCalibration {
        match &self.boxes {
            Some(c) if c.is_measured() => c.clone(),
            _ => BoxCalibration::uncalibrated(self.shape.extent[0]),
        }
    }

    /// The lost/found test: the calibration made when the model was built, or for
    /// models built without one the values measured on IMM for its texture kind.
    pub fn loss_calibration(&self) -> LossCalibration {
        self.loss
            .clone()
            .unwrap_or_else(|| LossCalibration::uncalibrated(self.settings.channels))
    }

    /// The 3D output shape in level-0 pixels for reference-unit shape `x` under `pose`:
    /// x, y mapped by the pose, z scaled by the pose scale.
    pub fn output_points(&self, x: &[f64], pose: &Pose) -> Vec<Vector3<f64>> {
        let s = pose.scale();
        x.chunks_exact(3)
            .map(|p| {
                let q = pose.apply(p[0], p[1]);
                Vector3::new(q.x, q.y, s * p[2])
            })
            .collect()
    }

    /// A [`Shape3`] in pixels with the model's point info.
    pub fn output_shape(&self, points: Vec<Vector3<f64>>) -> Shape3 {
        Shape3 {
            points,
            info: self.shape.info.clone(),
            coordinates: Coordinates::Pixels,
            host_image: None,
        }
    }

    /// A readable summary (`aam-build describe`).
    pub fn describe(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let sh = &self.shape;
        let _ = writeln!(s, "Active appearance model ({} levels)", self.levels.len());
        let _ = writeln!(
            s,
            "training set: {} images{}",
            self.training.len(),
            match (self.training.first(), self.training.last()) {
                (Some(a), Some(b)) => format!(
                    " ({} .. {}, first {}x{})",
                    a.name, b.name, a.width, a.height
                ),
                _ => String::new(),
            }
        );
        if self.mirrored > 0 {
            let _ = writeln!(s, "  and {} mirror images of them", self.mirrored);
        }
        let _ = writeln!(
            s,
            "landmarks: {} ({}), {} triangles",
            sh.n_points,
            if sh.has_depth {
                "3D: x, y from the image, z from stereo"
            } else {
                "2D"
            },
            sh.triangulation.len()
        );
        let _ = writeln!(
            s,
            "shape model: {} modes, {:.1}% of variance (asked {:.0}%)",
            sh.n_modes(),
            100.0 * sh.pca.retained_fraction(),
            100.0 * self.settings.shape_variance
        );
        let _ = writeln!(s, "  eigenvalues: {}", list(sh.pca.eigenvalues.as_slice()));
        for l in &self.levels {
            let _ = writeln!(
                s,
                "level {}: frame {}x{}, {} texture samples ({} pixels, {})",
                l.level,
                l.frame.width(),
                l.frame.height(),
                l.n_samples(),
                l.frame.num_samples(),
                self.settings.channels.name()
            );
            let _ = writeln!(
                s,
                "  texture model: {} modes, {:.1}% of variance; eigenvalues: {}",
                l.texture.n_modes(),
                100.0 * l.texture.retained_fraction(),
                list(l.texture.eigenvalues.as_slice())
            );
            let _ = writeln!(
                s,
                "  combined model: {} modes, {:.1}% of variance, shape weight r = {:.4}; eigenvalues: {}",
                l.n_c(),
                100.0 * l.combined.retained_fraction(),
                l.weight,
                list(l.combined.eigenvalues.as_slice())
            );
            let _ = writeln!(s, "  mean training fit error {:.5}", l.training_error);
            let _ = writeln!(
                s,
                "  prediction (mean |displacement| before -> after one update):"
            );
            for ch in &l.checks {
                let _ = writeln!(s, "    {:>8}: {:.4} -> {:.4}", ch.kind, ch.before, ch.after);
            }
        }
        match &self.boxes {
            Some(b) if b.is_measured() => {
                let _ = writeln!(
                    s,
                    "face detector: found {} of {} training faces; pose scale / box width = {:.4} (spread {:.1}%), centre offset x {:+.3} y {:+.3} box widths (spread {:.3}, {:.3})",
                    b.found,
                    b.images,
                    b.log_scale[0].exp(),
                    100.0 * b.log_scale[1],
                    b.offset_x[0],
                    b.offset_y[0],
                    b.offset_x[1],
                    b.offset_y[1]
                );
                let _ = writeln!(
                    s,
                    "  {}",
                    if b.detector_sees_faces() {
                        "the detector sees this model's faces: a grid-search fit where it saw no face is not a face"
                    } else {
                        "the detector misses some of this model's faces: grid-search fits are judged by their score"
                    }
                );
            }
            Some(b) => {
                let _ = writeln!(
                    s,
                    "face detector: found none of {} training faces (starts from boxes use the stand-in relation)",
                    b.images
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "face detector: not calibrated (starts from boxes use the stand-in relation)"
                );
            }
        }
        let q = self.loss_calibration();
        if self.loss.is_some() {
            let _ = writeln!(
                s,
                "loss test: cross-validated {}, {} folds: {} right and {} wrong fits; score threshold {:.3}, with a detection {:.3}, margin {:.3}; at the threshold {:.1}% of right fits lost, {:.1}% of wrong fits kept",
                q.split,
                q.folds,
                q.right,
                q.wrong,
                q.threshold,
                q.confirmed_limit(),
                q.margin,
                100.0 * q.false_loss,
                100.0 * q.wrong_kept
            );
        } else {
            let _ = writeln!(
                s,
                "loss test: not calibrated; score threshold {:.3}, with a detection {:.3} ({})",
                q.threshold,
                q.confirmed_limit(),
                q.split
            );
        }
        let _ = writeln!(s, "build settings:");
        for line in self.settings.to_toml().lines() {
            let _ = writeln!(s, "  {line}");
        }
        s
    }
}

fn list(v: &[f64]) -> String {
    let shown: Vec<String> = v.iter().take(8).map(|x| format!("{x:.4e}")).collect();
    if v.len() > 8 {
        format!("{} … ({} in all)", shown.join(" "), v.len())
    } else {
        shown.join(" ")
    }
}
/// Level image points of training example `e`'s annotated shape.
pub(crate) fn annotated_level_points(e: &TrainingExample, level: usize) -> Vec<Vector2<f64>> {
    e.shape
        .points
        .iter()
        .map(|p| level_point(Vector2::new(p[0], p[1]), level))
        .collect()
}

/// Reusable buffers for evaluating a model instance against an image (no allocation per
/// evaluation once sized).
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    pub(crate) warp: PiecewiseAffine,
    pub(crate) shape: Vec<f64>,
    pub(crate) points: Vec<Vector2<f64>>,
    pub(crate) texture: Vec<f32>,
    pub(crate) model_texture: Vec<f32>,
    /// The residual `g_image - g_model` of the last evaluation.
    pub residual: Vec<f32>,
}

impl LevelModel {
    /// Evaluates parameters `(c, pose)` on a level image: fills the workspace's shape,
    /// points, textures and residual, and returns the fit error (mean squared residual).
    pub fn evaluate(
        &self,
        ws: &mut Workspace,
        image: LevelImage,
        c: &[f64],
        pose: &Pose,
        normalisation: crate::texture::TextureNormalisation,
    ) -> Result<f64> {
        let ns = self.n_samples();
        ws.shape.resize(self.shape_offset.len(), 0.0);
        ws.texture.resize(ns, 0.0);
        ws.model_texture.resize(ns, 0.0);
        ws.residual.resize(ns, 0.0);
        self.shape_instance(c, &mut ws.shape);
        self.image_points(&ws.shape, pose, &mut ws.points);
        self.check_channels(&image)?;
        image.sample(&mut ws.warp, &self.frame, &ws.points, &mut ws.texture)?;
        normalise(&mut ws.texture, normalisation, &self.mean_texture);
        self.texture_instance(c, &mut ws.model_texture);
        let mut e = 0.0f64;
        for ((r, &g), &m) in ws
            .residual
            .iter_mut()
            .zip(&ws.texture)
            .zip(&ws.model_texture)
        {
            *r = g - m;
            e += (*r as f64) * (*r as f64);
        }
        Ok(e / ns.max(1) as f64)
    }
}
