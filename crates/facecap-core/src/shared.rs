//! Where the shared third-party evaluation data lives (IMM faces, OpenCV's chessboards,
//! the ICT-FaceKit head, ...): the folder `$FACECAP_SHARED`, or else `../shared/data`
//! beside this workspace. Tests, benchmarks and examples that read it skip with a
//! message naming what is missing ([`shared_path`]); nothing of it is part of the
//! repository.

use std::path::PathBuf;

/// The environment variable that names the shared data folder.
pub const SHARED_ENV: &str = "FACECAP_SHARED";

/// The shared data folder: `$FACECAP_SHARED`, or `../shared/data` beside the workspace.
pub fn data_dir() -> PathBuf {
    std::env::var_os(SHARED_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

/// `rel` inside the shared data folder if it exists; otherwise `None`, after printing a
/// line that says what is missing and how to point at it.
pub fn shared_path(rel: &str) -> Option<PathBuf> {
    let p = data_dir().join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {} is missing (set {SHARED_ENV} to the shared data folder)",
            p.display()
        );
        None
    }
}

/// The folder `dir` inside the shared data folder if it holds each of `files`; otherwise
/// `None`, after [`shared_path`]'s line for the first one missing.
pub fn shared_folder(dir: &str, files: &[&str]) -> Option<PathBuf> {
    for f in files {
        shared_path(&format!("{dir}/{f}"))?;
    }
    Some(data_dir().join(dir))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_path_is_none_and_the_folder_ends_in_shared_data_or_the_variable() {
        assert!(shared_path("no-such-folder-here/x").is_none());
        let d = data_dir();
        match std::env::var_os(SHARED_ENV) {
            Some(v) => assert_eq!(d, PathBuf::from(v)),
            None => assert!(d.ends_with("shared/data"), "{}", d.display()),
        }
    }
}
