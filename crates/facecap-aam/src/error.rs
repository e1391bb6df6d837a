//! The error type of the AAM crate.

use std::path::PathBuf;

/// Everything that can go wrong while building, storing, fitting or evaluating a model.
#[derive(Debug, thiserror::Error)]
pub enum AamError {
    /// A shape file could not be read or written.
    #[error(transparent)]
    Format(#[from] facecap_core::formats::FormatError),
    /// An image could not be read or written.
    #[error(transparent)]
    Image(#[from] facecap_core::imageops::ImageOpsError),
    /// An `.amf` container problem.
    #[error(transparent)]
    Amf(#[from] crate::amf::AmfError),
    /// A landmark scheme problem.
    #[error(transparent)]
    Scheme(#[from] facecap_core::scheme::SchemeError),
    /// A triangulation problem.
    #[error(transparent)]
    Triangulation(#[from] facecap_core::triangulation::TriangulationError),
    /// A warping problem.
    #[error("warp: {0}")]
    Warp(#[from] facecap_core::warp::WarpError),
    /// A Procrustes problem.
    #[error("Procrustes alignment: {0}")]
    Procrustes(#[from] facecap_core::procrustes::ProcrustesError),
    /// A PCA problem.
    #[error("PCA of the {what}: {source}")]
    Pca {
        /// Which model.
        what: &'static str,
        /// The PCA error.
        source: facecap_core::pca::PcaError,
    },
    /// Inputs (folders, files, patterns) that cannot be expanded.
    #[error(transparent)]
    Input(#[from] facecap_capture::InputError),
    /// A file-system error.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The system error.
        source: std::io::Error,
    },
    /// A problem with the training set (names the file).
    #[error("training set: {0}")]
    Training(String),
    /// A settings problem (names the field).
    #[error("settings: {0}")]
    Settings(String),
    /// A problem while fitting.
    #[error("fit: {0}")]
    Fit(String),
    /// A problem in an evaluation.
    #[error("evaluation: {0}")]
    Eval(String),
}

impl AamError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        AamError::Io {
            path: path.into(),
            source,
        }
    }
}

/// A result with [`AamError`].
pub type Result<T, E = AamError> = std::result::Result<T, E>;
