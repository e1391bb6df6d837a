//! Principal component analysis of sample vectors (shapes, textures, combined parameters).
//!
//! # Model
//! Given `n` samples `x₁ … xₙ` of dimension `d`, stored **one sample per column** of a
//! `d × n` matrix, the model is the mean `x̄` and the leading eigenvectors `Φ` (orthonormal
//! columns, decreasing eigenvalue) of the sample covariance
//!
//! ```text
//! C = 1/(n−1) · Σ (xᵢ − x̄)(xᵢ − x̄)ᵀ = 1/(n−1) · X Xᵀ,    X = [x₁ − x̄, …, xₙ − x̄].
//! ```
//!
//! The eigenvalues are the variances of the samples along the modes. The normalisation is the
//! unbiased `1/(n−1)` by default; [`CovarianceNorm::Population`] gives `1/n` instead. Either
//! way it is applied consistently to the eigenvalues, [`Pca::total_variance`] and
//! [`Pca::std_devs`]. A sample is described by its parameters `b = Φᵀ (x − x̄)` and
//! approximated by `x ≈ x̄ + Φ b` (Cootes, Taylor, Cooper and Graham 1995, "Active shape
//! models — their training and application", CVIU 61(1)).
//!
//! # Two routes to the same eigenvectors
//! * **Direct**: the `d × d` covariance is formed and decomposed with a symmetric
//!   eigensolver. Used when `d ≤ n`.
//! * **Gram** (Eckart–Young; the "small matrix" trick of Sirovich and Kirby 1987 and Turk and
//!   Pentland 1991, thesis eq. 4.10): when `d > n`, the `n × n` matrix `XᵀX/(n−1)` has the
//!   same non-zero eigenvalues as `C`; if `XᵀX v = λ' v`, then `X v` is an eigenvector of
//!   `X Xᵀ` with the same eigenvalue, because `X Xᵀ (X v) = X (XᵀX v) = λ' X v`. The
//!   eigenvectors of the small matrix are mapped back by `X` and renormalised. With texture
//!   vectors of tens of thousands of pixels and a hundred training images this replaces a
//!   huge decomposition by a tiny one.
//!
//! The route is chosen automatically ([`PcaMethod::Auto`]) but can be forced.
//!
//! Numerically zero eigenvalues (at most `min(d, n−1)` can be non-zero, since centring costs
//! one degree of freedom) are always dropped: a mode is kept only when its eigenvalue exceeds
//! [`EIGENVALUE_TOLERANCE`] times the largest one.
//!
//! # Truncation
//! A model can keep a chosen number of modes or the smallest number whose cumulative
//! variance reaches a fraction of the total ([`Truncation`]); [`Pca::total_variance`] always
//! remembers the total over *all* modes, so [`Pca::retained_fraction`] stays meaningful after
//! truncation.
//!
//! Each component's sign is fixed so that its entry of largest magnitude is positive, which
//! makes models reproducible (the eigenproblem itself leaves the sign free).
//!
//! # Example
//! ```
//! use facecap_core::pca::Pca;
//! use nalgebra::{DMatrix, DVector};
//!
//! // Four samples of dimension 3 (one per column), varying along x only.
//! let x = DMatrix::from_column_slice(3, 4, &[
//!     1.0, 5.0, 2.0,
//!     3.0, 5.0, 2.0,
//!     -1.0, 5.0, 2.0,
//!     1.0, 5.0, 2.0,
//! ]);
//! let pca = Pca::from_columns(&x).unwrap();
//! assert_eq!(pca.n_modes(), 1);
//! assert!((pca.eigenvalues[0] - 8.0 / 3.0).abs() < 1e-12); // 1/(n-1) normalisation
//! let b = pca.project(&DVector::from_vec(vec![2.0, 5.0, 2.0])).unwrap();
//! assert!((b[0] - 1.0).abs() < 1e-12);
//! ```

use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// Eigenvalues at most this fraction of the largest one count as zero and are dropped.
pub const EIGENVALUE_TOLERANCE: f64 = 1e-12;

/// Slack (relative to the total variance) when comparing a cumulative variance with a
/// requested fraction, so that round-off does not add a mode.
const FRACTION_SLACK: f64 = 1e-12;

const MAX_EIGEN_ITERATIONS: usize = 100_000;

/// Errors of principal component analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PcaError {
    /// No samples were given.
    #[error("no samples")]
    NoSamples,
    /// Fewer than two samples: no variance can be estimated.
    #[error("{found} sample(s); at least 2 are needed")]
    TooFewSamples {
        /// The number of samples given.
        found: usize,
    },
    /// The samples have dimension zero.
    #[error("samples have dimension 0")]
    ZeroDimension,
    /// A vector has the wrong length.
    #[error("vector {index} has length {found}, expected {expected}")]
    DimensionMismatch {
        /// Index of the vector (sample index; 0 for a single argument).
        index: usize,
        /// The expected length.
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// A NaN or infinite value.
    #[error("sample {sample}, element {element} is not finite")]
    NonFinite {
        /// Index of the sample (column).
        sample: usize,
        /// Index within the sample.
        element: usize,
    },
    /// A variance fraction outside `(0, 1]`.
    #[error("variance fraction {0} is not in (0, 1]")]
    InvalidFraction(f64),
    /// The eigensolver did not converge.
    #[error("the eigendecomposition did not converge")]
    EigenFailed,
}

/// How the eigenvectors are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PcaMethod {
    /// [`PcaMethod::Direct`] when `d ≤ n`, otherwise [`PcaMethod::Gram`].
    #[default]
    Auto,
    /// Eigen-decomposition of the `d × d` covariance (needs `d²` memory: forcing it for
    /// texture-sized `d` is impractical).
    Direct,
    /// Eigen-decomposition of the `n × n` Gram matrix, mapped back (thesis eq. 4.10).
    Gram,
}

/// The normalisation of the covariance (and so of the eigenvalues).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CovarianceNorm {
    /// `1/(n−1)`: the unbiased sample covariance.
    #[default]
    Unbiased,
    /// `1/n`: the covariance of the samples as a population.
    Population,
}

/// Which modes to keep.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Truncation {
    /// Every mode with a non-zero eigenvalue.
    #[default]
    All,
    /// The smallest number of leading modes whose variances sum to at least this fraction
    /// (in `(0, 1]`) of the total variance.
    Fraction(f64),
    /// At most this many leading modes.
    Count(usize),
}

/// Options of [`Pca::from_columns_with`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PcaOptions {
    /// Eigenvector route. Default [`PcaMethod::Auto`].
    pub method: PcaMethod,
    /// Covariance normalisation. Default [`CovarianceNorm::Unbiased`].
    pub normalisation: CovarianceNorm,
    /// Truncation. Default [`Truncation::All`].
    pub truncation: Truncation,
}

/// A principal component model.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca {
    /// The sample mean (length `d`).
    pub mean: DVector<f64>,
    /// `d × m` matrix whose columns are the unit eigenvectors (modes), by decreasing
    /// eigenvalue.
    pub components: DMatrix<f64>,
    /// The `m` eigenvalues (variances along the modes), decreasing.
    pub eigenvalues: DVector<f64>,
    /// The sum of all eigenvalues before truncation (the trace of the covariance).
    pub total_variance: f64,
}

/// The one argument of a method has `found` values where `expected` are needed.
fn check_length(expected: usize, found: usize) -> Result<(), PcaError> {
    if found != expected {
        return Err(PcaError::DimensionMismatch {
            index: 0,
            expected,
            found,
        });
    }
    Ok(())
}

impl Pca {
    /// PCA of a `d × n` matrix holding one sample per column, with default options.
    pub fn from_columns(samples: &DMatrix<f64>) -> Result<Self, PcaError> {
        Self::from_columns_with(samples, &PcaOptions::default())
    }

    /// PCA of a `d × n` matrix holding one sample per column.
    pub fn from_columns_with(
        samples: &DMatrix<f64>,
        options: &PcaOptions,
    ) -> Result<Self, PcaError> {
        validate(samples)?;
        check_truncation(&options.truncation)?;
        build(samples.clone(), options)
    }

    /// As [`Pca::from_columns_with`], taking the matrix by value (centred in place, so no
    /// copy of the samples is made).
    pub fn from_owned_columns(
        samples: DMatrix<f64>,
        options: &PcaOptions,
    ) -> Result<Self, PcaError> {
        validate(&samples)?;
        check_truncation(&options.truncation)?;
        build(samples, options)
    }

    /// PCA of a list of samples of equal length.
    pub fn from_samples(samples: &[DVector<f64>], options: &PcaOptions) -> Result<Self, PcaError> {
        let first = samples.first().ok_or(PcaError::NoSamples)?;
        let d = first.len();
        if let Some((index, s)) = samples.iter().enumerate().find(|(_, s)| s.len() != d) {
            return Err(PcaError::DimensionMismatch {
                index,
                expected: d,
                found: s.len(),
            });
        }
        let m = DMatrix::from_fn(d, samples.len(), |i, j| samples[j][i]);
        Self::from_owned_columns(m, options)
    }

    /// The sample dimension `d`.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The number of modes kept.
    pub fn n_modes(&self) -> usize {
        self.eigenvalues.len()
    }

    /// The standard deviations along the modes (square roots of the eigenvalues).
    pub fn std_devs(&self) -> DVector<f64> {
        self.eigenvalues.map(|v| v.max(0.0).sqrt())
    }

    /// The sum of the kept eigenvalues.
    pub fn retained_variance(&self) -> f64 {
        self.eigenvalues.sum()
    }

    /// The fraction of the total variance that the kept modes explain (1 when the total is
    /// zero).
    pub fn retained_fraction(&self) -> f64 {
        if self.total_variance > 0.0 {
            self.retained_variance() / self.total_variance
        } else {
            1.0
        }
    }

    /// The smallest number of leading modes whose variances reach `fraction` of the total
    /// (all kept modes if they do not). `fraction` must be in `(0, 1]`.
    pub fn modes_for_fraction(&self, fraction: f64) -> Result<usize, PcaError> {
        check_fraction(fraction)?;
        Ok(count_for_fraction(
            self.eigenvalues.as_slice(),
            self.total_variance,
            fraction,
        ))
    }

    /// The model with only its first `count` modes (all of them if `count` is larger).
    pub fn truncated(&self, count: usize) -> Pca {
        let m = count.min(self.n_modes());
        Pca {
            mean: self.mean.clone(),
            components: self.components.columns(0, m).into_owned(),
            eigenvalues: self.eigenvalues.rows(0, m).into_owned(),
            total_variance: self.total_variance,
        }
    }

    /// The model truncated to [`Pca::modes_for_fraction`] modes.
    pub fn truncated_to_fraction(&self, fraction: f64) -> Result<Pca, PcaError> {
        Ok(self.truncated(self.modes_for_fraction(fraction)?))
    }

    /// The parameters of a sample: `b = Φᵀ (x − x̄)`.
    pub fn project(&self, x: &DVector<f64>) -> Result<DVector<f64>, PcaError> {
        check_length(self.dim(), x.len())?;
        Ok(self.components.tr_mul(&(x - &self.mean)))
    }

    /// The sample for given parameters: `x = x̄ + Φ b`.
    pub fn reconstruct(&self, b: &DVector<f64>) -> Result<DVector<f64>, PcaError> {
        check_length(self.n_modes(), b.len())?;
        Ok(&self.mean + &self.components * b)
    }

    /// The parameters of many samples (one per column): an `m × n` matrix.
    pub fn project_columns(&self, samples: &DMatrix<f64>) -> Result<DMatrix<f64>, PcaError> {
        check_length(self.dim(), samples.nrows())?;
        let mut centred = samples.clone();
        for mut c in centred.column_iter_mut() {
            c -= &self.mean;
        }
        Ok(self.components.tr_mul(&centred))
    }
}

fn validate(samples: &DMatrix<f64>) -> Result<(), PcaError> {
    match samples.ncols() {
        0 => return Err(PcaError::NoSamples),
        1 => return Err(PcaError::TooFewSamples { found: 1 }),
        _ => {}
    }
    if samples.nrows() == 0 {
        return Err(PcaError::ZeroDimension);
    }
    for (sample, col) in samples.column_iter().enumerate() {
        if let Some(element) = col.iter().position(|v| !v.is_finite()) {
            return Err(PcaError::NonFinite { sample, element });
        }
    }
    Ok(())
}

fn check_fraction(fraction: f64) -> Result<(), PcaError> {
    if fraction > 0.0 && fraction <= 1.0 {
        Ok(())
    } else {
        Err(PcaError::InvalidFraction(fraction))
    }
}

fn check_truncation(t: &Truncation) -> Result<(), PcaError> {
    match *t {
        Truncation::Fraction(f) => check_fraction(f),
        _ => Ok(()),
    }
}

fn count_for_fraction(eigenvalues: &[f64], total: f64, fraction: f64) -> usize {
    let goal = fraction * total - FRACTION_SLACK * total;
    let mut cum = 0.0;
    for (i, v) in eigenvalues.iter().enumerate() {
        cum += v;
        if cum >= goal {
            return i + 1;
        }
    }
    eigenvalues.len()
}

/// Eigenpairs of a symmetric matrix, by decreasing eigenvalue, keeping only those above
/// [`EIGENVALUE_TOLERANCE`] times the largest.
fn sorted_eigen(m: DMatrix<f64>) -> Result<(Vec<f64>, DMatrix<f64>), PcaError> {
    let eig = SymmetricEigen::try_new(m, f64::EPSILON, MAX_EIGEN_ITERATIONS)
        .ok_or(PcaError::EigenFailed)?;
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let largest = order.first().map_or(0.0, |&i| eig.eigenvalues[i]);
    let keep: Vec<usize> = order
        .into_iter()
        .filter(|&i| largest > 0.0 && eig.eigenvalues[i] > EIGENVALUE_TOLERANCE * largest)
        .collect();
    let values = keep.iter().map(|&i| eig.eigenvalues[i]).collect();
    let vectors = DMatrix::from_fn(eig.eigenvectors.nrows(), keep.len(), |r, c| {
        eig.eigenvectors[(r, keep[c])]
    });
    Ok((values, vectors))
}

fn build(mut x: DMatrix<f64>, options: &PcaOptions) -> Result<Pca, PcaError> {
    let (d, n) = x.shape();
    let mean = x.column_mean();
    for mut c in x.column_iter_mut() {
        c -= &mean;
    }
    let k = match options.normalisation {
        CovarianceNorm::Unbiased => (n - 1) as f64,
        CovarianceNorm::Population => n as f64,
    };
    let total_variance = x.norm_squared() / k;
    let method = match options.method {
        PcaMethod::Auto if d <= n => PcaMethod::Direct,
        PcaMethod::Auto => PcaMethod::Gram,
        m => m,
    };
    // Limit the number of mapped modes early when a count is requested.
    let limit = match options.truncation {
        Truncation::Count(c) => c,
        _ => usize::MAX,
    };

    let (mut values, mut components) = match method {
        PcaMethod::Gram => {
            let mut gram = gram_matrix(&x);
            gram /= k;
            let (mut values, v) = sorted_eigen(gram)?;
            let m = values.len().min(limit);
            values.truncate(m);
            let mut u = &x * v.columns(0, m);
            for mut col in u.column_iter_mut() {
                let norm = col.norm();
                if norm > 0.0 {
                    col /= norm;
                }
            }
            (values, u)
        }
        _ => {
            let xt = x.transpose();
            let mut cov = xt.tr_mul(&xt);
            cov /= k;
            let (mut values, v) = sorted_eigen(cov)?;
            let m = values.len().min(limit);
            values.truncate(m);
            (values, v.columns(0, m).into_owned())
        }
    };

    // Fix signs: largest-magnitude entry positive.
    for mut col in components.column_iter_mut() {
        let mut best = 0.0_f64;
        for v in col.iter() {
            if v.abs() > best.abs() {
                best = *v;
            }
        }
        if best < 0.0 {
            col.neg_mut();
        }
    }

    if let Truncation::Fraction(f) = options.truncation {
        let m = count_for_fraction(&values, total_variance, f);
        values.truncate(m);
        components = components.columns(0, m).into_owned();
    }

    Ok(Pca {
        mean,
        eigenvalues: DVector::from_vec(values),
        components,
        total_variance,
    })
}

/// `XᵀX` using its symmetry (one dot product per pair of columns).
fn gram_matrix(x: &DMatrix<f64>) -> DMatrix<f64> {
    let n = x.ncols();
    let mut g = DMatrix::zeros(n, n);
    for i in 0..n {
        let ci = x.column(i);
        for j in i..n {
            let v = ci.dot(&x.column(j));
            g[(i, j)] = v;
            g[(j, i)] = v;
        }
    }
    g
}
