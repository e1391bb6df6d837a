//! What the examples share.

use std::path::PathBuf;

/// The ICT FaceKit folder: the first command-line argument, else `ict-facekit` in the
/// shared data folder.
pub fn ict_dir() -> PathBuf {
    std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| facecap_core::shared::data_dir().join("ict-facekit"))
}
