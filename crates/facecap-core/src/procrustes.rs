//! Procrustes analysis: least-squares similarity alignment of two landmark shapes, and
//! generalised Procrustes analysis (GPA) of a training set.
//!
//! # Aligning two shapes
//! [`align`] finds the similarity transform `y = s R x + t` (scale `s > 0`, proper rotation
//! `R`, translation `t`) that minimises the sum of squared distances between the mapped
//! source points and the target points. The solution follows Umeyama (1991), "Least-squares
//! estimation of transformation parameters between two point patterns" (IEEE PAMI 13(4)),
//! which completes the rotation-only method of Kabsch (1976, Acta Cryst. A32): after both
//! point sets are centred on their centroids, the cross-covariance `C = Σ yᵢ xᵢᵀ` is
//! decomposed as `C = U S Vᵀ`; the rotation is `R = U diag(1, …, 1, d) Vᵀ` with
//! `d = sign(det U · det V)`, where the correction `d` keeps `R` a rotation instead of letting
//! the fit reach a better residual through a reflection. The scale is
//! `s = tr(S diag(1, …, d)) / Σ |xᵢ|²` and the translation `t = μ_y − s R μ_x`.
//!
//! In 2D the same optimum has a closed form without any decomposition: with
//! `a = Σ xᵢ·yᵢ` and `b = Σ xᵢ × yᵢ` (centred points) the rotation angle is `atan2(b, a)` and
//! `tr(S diag(1, d)) = √(a² + b²)`. In 3D a fixed-size 3×3 singular value decomposition is
//! used; other dimensions fall back on a dynamically sized one.
//!
//! The fit can be restricted with [`FitKind`]: rigid (rotation and translation, `s = 1`, as
//! needed when comparing stereo reconstructions in one metric frame), translation and scale,
//! or translation alone.
//!
//! Degenerate input is reported as an error rather than turned into NaN: shapes of different
//! sizes, fewer than three points, non-finite coordinates, shapes whose points all coincide,
//! and shapes for which the rotation is not determined (in 3D: collinear points, which leave
//! a free spin about their common line).
//!
//! # Generalised Procrustes analysis
//! [`generalized_procrustes`] brings a whole training set into a common frame, as in
//! Cootes, Taylor, Cooper and Graham (1995), "Active shape models — their training and
//! application" (CVIU 61(1)), and Stegmann's AAM-API, which the facecap thesis (section 4.3)
//! follows:
//!
//! 1. every shape is translated to put its centroid at the origin and scaled to unit centroid
//!    size (the Frobenius norm of its centred coordinates);
//! 2. the first shape is the initial estimate of the mean, and also the *reference* that fixes
//!    the orientation of every later estimate;
//! 3. every shape is aligned to the current mean (by the chosen [`FitKind`]), optionally
//!    projected into the tangent space of the mean;
//! 4. the new mean is the average of the aligned shapes, re-centred, rotated to best match the
//!    reference (so the frame does not drift) and scaled to unit size;
//! 5. steps 3–4 repeat until the mean moves by less than [`GpaOptions::tolerance`] (Frobenius
//!    norm of the change) or [`GpaOptions::max_iterations`] is reached.
//!
//! Finally every shape is aligned once more to the returned mean, so that the returned aligned
//! shapes and transforms belong to exactly that mean.
//!
//! Tangent-space projection (Cootes et al. 1995; Dryden and Mardia 1998, "Statistical Shape
//! Analysis") scales each aligned shape `x` by `1 / (x · x̄)`, which moves it along its own ray
//! onto the hyperplane tangent to the unit sphere at the mean `x̄`: afterwards `x · x̄ = 1`.
//! The projected shapes then vary linearly, which suits the principal component analysis that
//! follows ([`crate::pca`]).
//!
//! # Example
//! ```
//! use facecap_core::procrustes::{align, generalized_procrustes, GpaOptions, Similarity};
//! use facecap_core::shape::{Coordinates, Shape2};
//! use nalgebra::Vector2;
//!
//! let source = Shape2::from_points(
//!     vec![Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0), Vector2::new(0.0, 2.0)],
//!     Coordinates::Pixels,
//! );
//! let truth = Similarity::from_angle(2.0, 0.3, Vector2::new(5.0, -1.0));
//! let target = truth.apply(&source);
//! let found = align(&source, &target).unwrap();
//! assert!((found.scale - 2.0).abs() < 1e-12);
//! assert!((found.angle() - 0.3).abs() < 1e-12);
//!
//! let gpa = generalized_procrustes(&[source, target], &GpaOptions::default()).unwrap();
//! assert!(gpa.converged);
//! ```

use nalgebra::allocator::Allocator;
use nalgebra::{
    DMatrix, DefaultAllocator, DimDiff, DimSub, Matrix2, Matrix3, Matrix4, OMatrix, SMatrix,
    SVector, U1, Vector2,
};

use crate::shape::Shape;

/// Relative size below which a shape's spread (or a singular value) counts as zero.
///
/// A shape has zero spread when its centroid size is at most this fraction of the norm of
/// its uncentred coordinates.
pub const ZERO_SPREAD_TOLERANCE: f64 = 1e-12;

/// Eigenvalue ratio below which a shape counts as rank deficient (collinear in 3D).
///
/// The ratio is that of the `(D-1)`-th largest eigenvalue of the centred scatter matrix to the
/// largest one; `1e-12` corresponds to a singular value ratio of `1e-6`.
pub const RANK_TOLERANCE: f64 = 1e-12;

/// Relative size below which a singular value of the cross-covariance counts as zero (the
/// rotation is then undetermined). Relative to `|X| |Y|`, the product of the centroid sizes.
pub const ROTATION_TOLERANCE: f64 = 1e-10;

/// Iteration limit passed to nalgebra's decompositions.
const MAX_DECOMPOSITION_ITERATIONS: usize = 10_000;

/// A similarity transform `p ↦ s R p + t` in `D` dimensions.
///
/// Every transform returned by this module has a finite scale `s > 0` and a proper rotation
/// `R` (orthonormal, determinant `+1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity<const D: usize> {
    /// Isotropic scale `s`.
    pub scale: f64,
    /// Rotation `R` (orthonormal, determinant `+1`).
    pub rotation: SMatrix<f64, D, D>,
    /// Translation `t`, applied after scaling and rotating.
    pub translation: SVector<f64, D>,
}

impl<const D: usize> Default for Similarity<D> {
    fn default() -> Self {
        Self::identity()
    }
}

impl<const D: usize> Similarity<D> {
    /// The identity transform.
    pub fn identity() -> Self {
        Similarity {
            scale: 1.0,
            rotation: SMatrix::identity(),
            translation: SVector::zeros(),
        }
    }

    /// A transform from its parts (not checked: `rotation` should be a proper rotation and
    /// `scale` positive).
    pub fn new(scale: f64, rotation: SMatrix<f64, D, D>, translation: SVector<f64, D>) -> Self {
        Similarity {
            scale,
            rotation,
            translation,
        }
    }

    /// A pure translation.
    pub fn from_translation(translation: SVector<f64, D>) -> Self {
        Similarity {
            translation,
            ..Self::identity()
        }
    }

    /// A pure scaling about the origin.
    pub fn from_scale(scale: f64) -> Self {
        Similarity {
            scale,
            ..Self::identity()
        }
    }

    /// The linear part `s R`.
    pub fn linear(&self) -> SMatrix<f64, D, D> {
        self.rotation * self.scale
    }

    /// Maps one point: `s R p + t`.
    pub fn apply_point(&self, p: &SVector<f64, D>) -> SVector<f64, D> {
        self.rotation * p * self.scale + self.translation
    }

    /// Maps a list of points.
    pub fn apply_points(&self, points: &[SVector<f64, D>]) -> Vec<SVector<f64, D>> {
        points.iter().map(|p| self.apply_point(p)).collect()
    }

    /// Maps a shape's points; info, coordinates and host image are kept.
    pub fn apply(&self, shape: &Shape<D>) -> Shape<D> {
        let mut out = shape.clone();
        for p in &mut out.points {
            *p = self.apply_point(p);
        }
        out
    }

    /// The inverse transform `q ↦ (1/s) Rᵀ (q − t)`.
    ///
    /// The scale must be non-zero (it always is for transforms returned by this module);
    /// a zero scale gives infinite entries.
    pub fn inverse(&self) -> Self {
        let inv_scale = 1.0 / self.scale;
        let rt = self.rotation.transpose();
        Similarity {
            scale: inv_scale,
            rotation: rt,
            translation: -(rt * self.translation) * inv_scale,
        }
    }

    /// The composition `self ∘ first`: applies `first`, then `self`.
    pub fn compose(&self, first: &Self) -> Self {
        Similarity {
            scale: self.scale * first.scale,
            rotation: self.rotation * first.rotation,
            translation: self.rotation * first.translation * self.scale + self.translation,
        }
    }

    /// The composition `next ∘ self`: applies `self`, then `next`.
    pub fn then(&self, next: &Self) -> Self {
        next.compose(self)
    }

    /// The `(D+1)×(D+1)` homogeneous matrix `[[s R, t], [0, 1]]` as a dynamic matrix.
    ///
    /// For `D = 2` and `D = 3`, `to_matrix` gives the same as a fixed-size matrix.
    pub fn to_homogeneous(&self) -> DMatrix<f64> {
        let mut m = DMatrix::<f64>::identity(D + 1, D + 1);
        let l = self.linear();
        for i in 0..D {
            for j in 0..D {
                m[(i, j)] = l[(i, j)];
            }
            m[(i, D)] = self.translation[i];
        }
        m
    }
}

impl Similarity<2> {
    /// A 2D transform from scale, rotation angle (radians, counter-clockwise for x right and
    /// y up) and translation.
    pub fn from_angle(scale: f64, angle: f64, translation: Vector2<f64>) -> Self {
        let (s, c) = angle.sin_cos();
        Similarity {
            scale,
            rotation: Matrix2::new(c, -s, s, c),
            translation,
        }
    }

    /// The rotation angle in radians, in `(-π, π]`.
    pub fn angle(&self) -> f64 {
        self.rotation[(1, 0)].atan2(self.rotation[(0, 0)])
    }

    /// The homogeneous 3×3 matrix `[[s R, t], [0, 1]]`.
    pub fn to_matrix(&self) -> Matrix3<f64> {
        let l = self.linear();
        let t = self.translation;
        Matrix3::new(
            l[(0, 0)],
            l[(0, 1)],
            t[0],
            l[(1, 0)],
            l[(1, 1)],
            t[1],
            0.0,
            0.0,
            1.0,
        )
    }
}

impl Similarity<3> {
    /// The homogeneous 4×4 matrix `[[s R, t], [0, 1]]`.
    pub fn to_matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        let l = self.linear();
        for i in 0..3 {
            for j in 0..3 {
                m[(i, j)] = l[(i, j)];
            }
            m[(i, 3)] = self.translation[i];
        }
        m
    }
}

/// Which parameters of the similarity a fit may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FitKind {
    /// Scale, rotation and translation (Umeyama 1991).
    #[default]
    Similarity,
    /// Rotation and translation only; the scale is fixed at 1 (Kabsch 1976).
    Rigid,
    /// Scale and translation only; the rotation is fixed at the identity.
    TranslationScale,
    /// Translation only.
    Translation,
}

impl FitKind {
    /// Whether the fit estimates a rotation.
    pub fn rotates(self) -> bool {
        matches!(self, FitKind::Similarity | FitKind::Rigid)
    }

    /// Whether the fit estimates a scale.
    pub fn scales(self) -> bool {
        matches!(self, FitKind::Similarity | FitKind::TranslationScale)
    }
}

/// The result of aligning a source shape onto a target: the transform and its residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment<const D: usize> {
    /// The least-squares transform mapping the source onto the target.
    pub transform: Similarity<D>,
    /// Sum of squared distances `Σ |T(xᵢ) − yᵢ|²`.
    pub sum_squared_error: f64,
    /// Root mean square point distance `√(sum_squared_error / n)`.
    pub rms: f64,
    /// The residual relative to the target's centroid size: `√(sum_squared_error) / |Y|`.
    ///
    /// For [`FitKind::Similarity`] this is the full Procrustes distance of Dryden and Mardia,
    /// `√(1 − (Σ dᵢσᵢ)² / (|X|²|Y|²))`: symmetric in source and target, between 0 (same shape)
    /// and 1.
    pub procrustes_distance: f64,
}

/// Errors of Procrustes alignment.
///
/// Where an error names a `shape`, it is the index into the input set for
/// [`generalized_procrustes`], and 0 for the source or 1 for the target of [`align`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProcrustesError {
    /// Two shapes have different numbers of points.
    #[error("shape {shape} has {found} points, expected {expected}")]
    PointCountMismatch {
        /// Index of the offending shape.
        shape: usize,
        /// The point count of the first shape (the source).
        expected: usize,
        /// The point count of the offending shape.
        found: usize,
    },
    /// Fewer points than a fit needs.
    #[error("shapes have {found} points, at least {required} are needed")]
    TooFewPoints {
        /// The number of points given.
        found: usize,
        /// The number needed.
        required: usize,
    },
    /// A NaN or infinite coordinate.
    #[error("shape {shape}, point {point} has a non-finite coordinate")]
    NonFinite {
        /// Index of the offending shape.
        shape: usize,
        /// Index of the point.
        point: usize,
    },
    /// All points of a shape coincide.
    #[error("shape {shape} has zero spread: all its points coincide")]
    ZeroSpread {
        /// Index of the offending shape.
        shape: usize,
    },
    /// A shape lies in a subspace of dimension below `D − 1` (collinear points in 3D), so a
    /// rotation onto or from it is not determined.
    #[error("shape {shape} is rank deficient (collinear in 3D): the rotation is undetermined")]
    Collinear {
        /// Index of the offending shape.
        shape: usize,
    },
    /// The cross-covariance of the two shapes has rank below `D − 1`: the rotation is not
    /// determined.
    #[error("the rotation is undetermined: the cross-covariance is rank deficient")]
    RotationUndetermined,
    /// A translation-and-scale fit found a non-positive (or non-finite) least-squares scale.
    #[error("the least-squares scale {0} is not positive")]
    NonPositiveScale(f64),
    /// [`generalized_procrustes`] got no shapes.
    #[error("no shapes to align")]
    NoShapes,
    /// The mean shape of a GPA iteration collapsed to a point.
    #[error("the mean shape has zero spread")]
    DegenerateMean,
    /// Tangent projection needs `x · x̄ > 0`.
    #[error("tangent projection of shape {shape} failed: x · mean = {dot}")]
    TangentProjection {
        /// Index of the offending shape.
        shape: usize,
        /// The inner product with the mean.
        dot: f64,
    },
    /// An option is out of range.
    #[error("invalid option: {0}")]
    InvalidOptions(String),
    /// A singular value or eigenvalue decomposition did not converge.
    #[error("a matrix decomposition did not converge")]
    DecompositionFailed,
}

/// The centroid size of a shape: the Frobenius norm of its centred coordinates,
/// `√(Σ |pᵢ − μ|²)`. Zero for an empty shape.
pub fn centroid_size<const D: usize>(shape: &Shape<D>) -> f64 {
    let c = centroid(&shape.points);
    shape
        .points
        .iter()
        .map(|p| (p - c).norm_squared())
        .sum::<f64>()
        .sqrt()
}

/// `v` is finite and strictly above `limit` (false for NaN).
fn finite_above(v: f64, limit: f64) -> bool {
    v.is_finite() && v > limit
}

fn centroid<const D: usize>(points: &[SVector<f64, D>]) -> SVector<f64, D> {
    if points.is_empty() {
        return SVector::zeros();
    }
    points.iter().fold(SVector::zeros(), |acc, p| acc + p) / points.len() as f64
}

fn check_finite<const D: usize>(
    points: &[SVector<f64, D>],
    shape: usize,
) -> Result<(), ProcrustesError> {
    match points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        Some(point) => Err(ProcrustesError::NonFinite { shape, point }),
        None => Ok(()),
    }
}

/// Centroid and sum of squared centred coordinates; error on zero spread.
fn spread<const D: usize>(
    points: &[SVector<f64, D>],
    shape: usize,
) -> Result<(SVector<f64, D>, f64), ProcrustesError> {
    let c = centroid(points);
    let raw: f64 = points.iter().map(|p| p.norm_squared()).sum();
    let centred: f64 = points.iter().map(|p| (p - c).norm_squared()).sum();
    let tol = ZERO_SPREAD_TOLERANCE * ZERO_SPREAD_TOLERANCE * raw;
    if !finite_above(centred, tol) {
        return Err(ProcrustesError::ZeroSpread { shape });
    }
    Ok((c, centred))
}

/// The eigenvalues of a symmetric matrix.
fn symmetric_eigenvalues<D>(m: OMatrix<f64, D, D>) -> Result<Vec<f64>, ProcrustesError>
where
    D: DimSub<U1>,
    DefaultAllocator: Allocator<D, D> + Allocator<D> + Allocator<DimDiff<D, U1>>,
{
    Ok(
        nalgebra::SymmetricEigen::try_new(m, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS)
            .ok_or(ProcrustesError::DecompositionFailed)?
            .eigenvalues
            .iter()
            .copied()
            .collect(),
    )
}

/// Errors if the centred points span fewer than `D − 1` dimensions (a rotation to or from
/// them is undetermined). Only meaningful for `D ≥ 3`.
fn check_rank<const D: usize>(
    points: &[SVector<f64, D>],
    c: &SVector<f64, D>,
    shape: usize,
) -> Result<(), ProcrustesError> {
    if D < 3 {
        return Ok(());
    }
    let scatter = points.iter().fold(SMatrix::<f64, D, D>::zeros(), |acc, p| {
        let q = p - c;
        acc + q * q.transpose()
    });
    let mut eig = if D == 3 {
        symmetric_eigenvalues(Matrix3::from_fn(|i, j| scatter[(i, j)]))?
    } else {
        symmetric_eigenvalues(DMatrix::from_fn(D, D, |i, j| scatter[(i, j)]))?
    };
    eig.sort_by(|a, b| b.total_cmp(a));
    if !finite_above(eig[D - 2], RANK_TOLERANCE * eig[0]) {
        return Err(ProcrustesError::Collinear { shape });
    }
    Ok(())
}

/// The rotation maximising `tr(Rᵀ C)` for the cross-covariance `C = Σ yᵢ xᵢᵀ` of centred
/// points, and the maximum (the determinant-corrected sum of singular values).
///
/// `norm_xy` is `|X| |Y|`, used to judge singular values as zero.
fn fit_rotation<const D: usize>(
    cov: &SMatrix<f64, D, D>,
    norm_xy: f64,
) -> Result<(SMatrix<f64, D, D>, f64), ProcrustesError> {
    let zero = ROTATION_TOLERANCE * norm_xy;
    if D == 1 {
        // The only rotation of a line is the identity.
        return Ok((SMatrix::identity(), cov[(0, 0)]));
    }
    if D == 2 {
        // Closed form: maximise a cos θ + b sin θ.
        let a = cov[(0, 0)] + cov[(1, 1)];
        let b = cov[(1, 0)] - cov[(0, 1)];
        let h = a.hypot(b);
        if !finite_above(h, zero) {
            return Err(ProcrustesError::RotationUndetermined);
        }
        let (c, s) = (a / h, b / h);
        let r = SMatrix::<f64, D, D>::from_fn(|i, j| match (i, j) {
            (0, 0) | (1, 1) => c,
            (1, 0) => s,
            _ => -s,
        });
        return Ok((r, h));
    }
    if D == 3 {
        let m = Matrix3::from_fn(|i, j| cov[(i, j)]);
        let svd = nalgebra::SVD::try_new_unordered(
            m,
            true,
            true,
            f64::EPSILON,
            MAX_DECOMPOSITION_ITERATIONS,
        )
        .ok_or(ProcrustesError::DecompositionFailed)?;
        let (mut u, v_t) = match (svd.u, svd.v_t) {
            (Some(u), Some(v_t)) => (u, v_t),
            _ => return Err(ProcrustesError::DecompositionFailed),
        };
        let sv = [
            svd.singular_values[0],
            svd.singular_values[1],
            svd.singular_values[2],
        ];
        let trace = correct_reflection(&sv, u.determinant() * v_t.determinant(), zero, |k| {
            u.column_mut(k).neg_mut()
        })?;
        let r = u * v_t;
        return Ok((SMatrix::from_fn(|i, j| r[(i, j)]), trace));
    }
    let m = DMatrix::from_fn(D, D, |i, j| cov[(i, j)]);
    let svd =
        nalgebra::SVD::try_new_unordered(m, true, true, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS)
            .ok_or(ProcrustesError::DecompositionFailed)?;
    let (mut u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(ProcrustesError::DecompositionFailed),
    };
    let sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    let det = u.clone().determinant() * v_t.clone().determinant();
    let trace = correct_reflection(&sv, det, zero, |k| u.column_mut(k).neg_mut())?;
    let r = &u * &v_t;
    Ok((SMatrix::from_fn(|i, j| r[(i, j)]), trace))
}

/// Checks the singular values `sv` (unordered) for rank `≥ D − 1`, flips the left singular
/// vector of the smallest one when `det(U) det(V) < 0`, and returns `Σ dᵢ σᵢ`.
fn correct_reflection(
    sv: &[f64],
    det_uv: f64,
    zero: f64,
    mut flip_column: impl FnMut(usize),
) -> Result<f64, ProcrustesError> {
    let d = sv.len();
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| sv[b].total_cmp(&sv[a]));
    if !finite_above(sv[order[d - 2]], zero) {
        return Err(ProcrustesError::RotationUndetermined);
    }
    let sum: f64 = sv.iter().sum();
    if det_uv < 0.0 {
        let k = order[d - 1];
        flip_column(k);
        Ok(sum - 2.0 * sv[k])
    } else {
        Ok(sum)
    }
}

/// Statistics of one point set needed by a fit.
#[derive(Clone, Copy)]
struct Stats<const D: usize> {
    centroid: SVector<f64, D>,
    /// `Σ |pᵢ − μ|²`.
    sum_sq: f64,
}

fn stats_of<const D: usize>(points: &[SVector<f64, D>]) -> Stats<D> {
    let c = centroid(points);
    Stats {
        centroid: c,
        sum_sq: points.iter().map(|p| (p - c).norm_squared()).sum(),
    }
}

/// The least-squares transform of `fit` kind from `src` onto `tgt` (same length, validated).
fn fit_transform<const D: usize>(
    src: &[SVector<f64, D>],
    tgt: &[SVector<f64, D>],
    sx: &Stats<D>,
    sy: &Stats<D>,
    fit: FitKind,
) -> Result<Similarity<D>, ProcrustesError> {
    match fit {
        FitKind::Translation => Ok(Similarity::from_translation(sy.centroid - sx.centroid)),
        FitKind::TranslationScale => {
            let dot: f64 = src
                .iter()
                .zip(tgt)
                .map(|(x, y)| (x - sx.centroid).dot(&(y - sy.centroid)))
                .sum();
            let s = dot / sx.sum_sq;
            if !finite_above(s, 0.0) {
                return Err(ProcrustesError::NonPositiveScale(s));
            }
            Ok(Similarity {
                scale: s,
                rotation: SMatrix::identity(),
                translation: sy.centroid - sx.centroid * s,
            })
        }
        FitKind::Similarity | FitKind::Rigid => {
            let cov = src
                .iter()
                .zip(tgt)
                .fold(SMatrix::<f64, D, D>::zeros(), |acc, (x, y)| {
                    acc + (y - sy.centroid) * (x - sx.centroid).transpose()
                });
            let (r, trace) = fit_rotation(&cov, (sx.sum_sq * sy.sum_sq).sqrt())?;
            let s = if fit == FitKind::Similarity {
                trace / sx.sum_sq
            } else {
                1.0
            };
            if !finite_above(s, 0.0) {
                return Err(ProcrustesError::NonPositiveScale(s));
            }
            Ok(Similarity {
                scale: s,
                rotation: r,
                translation: sy.centroid - r * sx.centroid * s,
            })
        }
    }
}

/// Validates one point set: point count, finiteness, spread and (for rotating fits) rank.
fn validate<const D: usize>(
    points: &[SVector<f64, D>],
    expected: usize,
    shape: usize,
    fit: FitKind,
) -> Result<Stats<D>, ProcrustesError> {
    if points.len() != expected {
        return Err(ProcrustesError::PointCountMismatch {
            shape,
            expected,
            found: points.len(),
        });
    }
    if points.len() < 3 {
        return Err(ProcrustesError::TooFewPoints {
            found: points.len(),
            required: 3,
        });
    }
    check_finite(points, shape)?;
    let (c, sum_sq) = spread(points, shape)?;
    if fit.rotates() {
        check_rank(points, &c, shape)?;
    }
    Ok(Stats {
        centroid: c,
        sum_sq,
    })
}

/// The least-squares similarity transform mapping `source` onto `target`
/// (Umeyama 1991; no reflections).
///
/// Point `i` of the source corresponds to point `i` of the target. See [`align_with`] for
/// restricted fits and the residual.
pub fn align<const D: usize>(
    source: &Shape<D>,
    target: &Shape<D>,
) -> Result<Similarity<D>, ProcrustesError> {
    align_with(source, target, FitKind::Similarity).map(|a| a.transform)
}

/// The least-squares transform of the given kind mapping `source` onto `target`, with its
/// residual.
pub fn align_with<const D: usize>(
    source: &Shape<D>,
    target: &Shape<D>,
    fit: FitKind,
) -> Result<Alignment<D>, ProcrustesError> {
    align_points(&source.points, &target.points, fit)
}

/// [`align_with`] on bare point lists.
///
/// Errors: different lengths, fewer than 3 points, non-finite coordinates, zero spread of
/// either set, rank-deficient sets for rotating fits (collinear in 3D), an undetermined
/// rotation, or a non-positive scale.
pub fn align_points<const D: usize>(
    source: &[SVector<f64, D>],
    target: &[SVector<f64, D>],
    fit: FitKind,
) -> Result<Alignment<D>, ProcrustesError> {
    let sx = validate(source, source.len(), 0, fit)?;
    let sy = validate(target, source.len(), 1, fit)?;
    let transform = fit_transform(source, target, &sx, &sy, fit)?;
    let sse: f64 = source
        .iter()
        .zip(target)
        .map(|(x, y)| (transform.apply_point(x) - y).norm_squared())
        .sum();
    Ok(Alignment {
        transform,
        sum_squared_error: sse,
        rms: (sse / source.len() as f64).sqrt(),
        procrustes_distance: (sse / sy.sum_sq).sqrt(),
    })
}

/// The full Procrustes distance between two shapes (see [`Alignment::procrustes_distance`]).
pub fn procrustes_distance<const D: usize>(
    a: &Shape<D>,
    b: &Shape<D>,
) -> Result<f64, ProcrustesError> {
    align_with(a, b, FitKind::Similarity).map(|r| r.procrustes_distance)
}

/// Options of [`generalized_procrustes`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpaOptions {
    /// How each shape is aligned to the mean. Default: [`FitKind::Similarity`].
    pub fit: FitKind,
    /// Convergence threshold on the Frobenius norm of the change of the (unit-size) mean
    /// between two iterations. Default `1e-10`. Must be finite and non-negative.
    pub tolerance: f64,
    /// Iteration limit (at least 1). Default 100.
    pub max_iterations: usize,
    /// Project every aligned shape into the tangent space of the mean (`x ↦ x / (x · x̄)`).
    /// Default `false`.
    pub tangent_projection: bool,
}

impl Default for GpaOptions {
    fn default() -> Self {
        GpaOptions {
            fit: FitKind::Similarity,
            tolerance: 1e-10,
            max_iterations: 100,
            tangent_projection: false,
        }
    }
}

/// The result of [`generalized_procrustes`].
#[derive(Debug, Clone, PartialEq)]
pub struct GpaResult<const D: usize> {
    /// The mean shape: centroid at the origin, unit centroid size, oriented like the first
    /// input shape. Info and coordinates are those of the first input; no host image.
    pub mean: Shape<D>,
    /// Each input aligned to the mean (same info, coordinates and host image as the input).
    pub aligned: Vec<Shape<D>>,
    /// For each input, the transform mapping it onto its aligned version
    /// (`aligned[i] = transforms[i].apply(&shapes[i])`); invert it to go back.
    pub transforms: Vec<Similarity<D>>,
    /// Number of mean updates performed.
    pub iterations: usize,
    /// Whether the mean moved less than the tolerance before the iteration limit.
    pub converged: bool,
}

/// Generalised Procrustes analysis of a set of shapes (Cootes et al. 1995; thesis 4.3).
///
/// All shapes must have the same number of points (at least 3), finite coordinates and
/// non-zero spread; for rotating fits in 3D no shape may be collinear. Reaching the
/// iteration limit is not an error: see [`GpaResult::converged`].
pub fn generalized_procrustes<const D: usize>(
    shapes: &[Shape<D>],
    options: &GpaOptions,
) -> Result<GpaResult<D>, ProcrustesError> {
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(ProcrustesError::InvalidOptions(format!(
            "tolerance {} must be finite and non-negative",
            options.tolerance
        )));
    }
    if options.max_iterations == 0 {
        return Err(ProcrustesError::InvalidOptions(
            "max_iterations must be at least 1".into(),
        ));
    }
    let first = shapes.first().ok_or(ProcrustesError::NoShapes)?;
    let k = first.len();
    let fit = options.fit;

    // 1. Centre and scale every shape to unit centroid size.
    let mut normalised: Vec<Vec<SVector<f64, D>>> = Vec::with_capacity(shapes.len());
    let mut stats: Vec<Stats<D>> = Vec::with_capacity(shapes.len());
    let mut pre: Vec<Similarity<D>> = Vec::with_capacity(shapes.len());
    for (i, s) in shapes.iter().enumerate() {
        let st = validate(&s.points, k, i, fit)?;
        let size = st.sum_sq.sqrt();
        let t = Similarity {
            scale: 1.0 / size,
            rotation: SMatrix::identity(),
            translation: -st.centroid / size,
        };
        let pts: Vec<SVector<f64, D>> = s.points.iter().map(|p| t.apply_point(p)).collect();
        stats.push(stats_of(&pts));
        normalised.push(pts);
        pre.push(t);
    }

    // 2. The first shape is the initial mean and the orientation reference.
    let reference = normalised[0].clone();
    let mut mean = reference.clone();
    let mut next = vec![SVector::<f64, D>::zeros(); k];
    let mut aligned = normalised.clone();
    let mut fitted = vec![Similarity::<D>::identity(); shapes.len()];
    let align_to = |mean: &[SVector<f64, D>],
                    aligned: &mut [Vec<SVector<f64, D>>],
                    fitted: &mut [Similarity<D>]| {
        align_all(
            &normalised,
            &stats,
            mean,
            fit,
            options.tangent_projection,
            aligned,
            fitted,
        )
    };

    let mut iterations = 0;
    let mut converged = false;
    while iterations < options.max_iterations {
        iterations += 1;
        // 3. Align all shapes to the mean.
        align_to(&mean, &mut aligned, &mut fitted)?;
        // 4. Re-estimate the mean and constrain it.
        for p in next.iter_mut() {
            *p = SVector::zeros();
        }
        for a in &aligned {
            for (m, p) in next.iter_mut().zip(a) {
                *m += p;
            }
        }
        normalise_mean(&mut next, &reference, fit)?;
        let change: f64 = next
            .iter()
            .zip(&mean)
            .map(|(a, b)| (a - b).norm_squared())
            .sum::<f64>()
            .sqrt();
        std::mem::swap(&mut mean, &mut next);
        if change <= options.tolerance {
            converged = true;
            break;
        }
    }
    // Final alignment to the returned mean.
    align_to(&mean, &mut aligned, &mut fitted)?;

    let transforms: Vec<Similarity<D>> =
        fitted.iter().zip(&pre).map(|(f, p)| f.compose(p)).collect();
    let aligned_shapes = shapes
        .iter()
        .zip(aligned)
        .map(|(s, pts)| Shape {
            points: pts,
            info: s.info.clone(),
            coordinates: s.coordinates,
            host_image: s.host_image.clone(),
        })
        .collect();
    let mean_shape = Shape {
        points: mean,
        info: first.info.clone(),
        coordinates: first.coordinates,
        host_image: None,
    };
    Ok(GpaResult {
        mean: mean_shape,
        aligned: aligned_shapes,
        transforms,
        iterations,
        converged,
    })
}

/// Aligns every normalised shape to `mean`, writing the aligned points and transforms.
fn align_all<const D: usize>(
    normalised: &[Vec<SVector<f64, D>>],
    stats: &[Stats<D>],
    mean: &[SVector<f64, D>],
    fit: FitKind,
    tangent: bool,
    aligned: &mut [Vec<SVector<f64, D>>],
    fitted: &mut [Similarity<D>],
) -> Result<(), ProcrustesError> {
    let sm = stats_of(mean);
    for (i, (((x, sx), out), f)) in normalised
        .iter()
        .zip(stats)
        .zip(aligned.iter_mut())
        .zip(fitted.iter_mut())
        .enumerate()
    {
        let mut t = fit_transform(x, mean, sx, &sm, fit)?;
        for (o, p) in out.iter_mut().zip(x) {
            *o = t.apply_point(p);
        }
        if tangent {
            let dot: f64 = out.iter().zip(mean).map(|(a, b)| a.dot(b)).sum();
            if !finite_above(dot, ZERO_SPREAD_TOLERANCE) {
                return Err(ProcrustesError::TangentProjection { shape: i, dot });
            }
            let inv = 1.0 / dot;
            for o in out.iter_mut() {
                *o *= inv;
            }
            t = Similarity::from_scale(inv).compose(&t);
        }
        *f = t;
    }
    Ok(())
}

/// Centres the summed/averaged mean, rotates it onto the reference (rotating fits only) and
/// scales it to unit centroid size.
fn normalise_mean<const D: usize>(
    mean: &mut [SVector<f64, D>],
    reference: &[SVector<f64, D>],
    fit: FitKind,
) -> Result<(), ProcrustesError> {
    let c = centroid(mean);
    let mut raw = 0.0;
    let mut sum_sq = 0.0;
    for p in mean.iter_mut() {
        raw += p.norm_squared();
        *p -= c;
        sum_sq += p.norm_squared();
    }
    if !finite_above(sum_sq, ZERO_SPREAD_TOLERANCE * ZERO_SPREAD_TOLERANCE * raw) {
        return Err(ProcrustesError::DegenerateMean);
    }
    let inv = 1.0 / sum_sq.sqrt();
    let r = if fit.rotates() {
        let cov = mean
            .iter()
            .zip(reference)
            .fold(SMatrix::<f64, D, D>::zeros(), |acc, (x, y)| {
                acc + y * x.transpose()
            });
        // Both are centred; the reference has unit size.
        fit_rotation(&cov, sum_sq.sqrt())
            .map_err(|_| ProcrustesError::DegenerateMean)?
            .0
    } else {
        SMatrix::identity()
    };
    for p in mean.iter_mut() {
        *p = r * *p * inv;
    }
    Ok(())
}
