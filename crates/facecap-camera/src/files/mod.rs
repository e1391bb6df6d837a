//! Calibration files: Videre SVS `.ini` ([`svs`]) and OpenCV FileStorage YAML
//! ([`opencv`]), behind one [`read_calibration`] / [`write_calibration`] pair that picks
//! the format by extension (`.ini` SVS; `.yml`, `.yaml` OpenCV) or, for other names, by
//! the file's first line.
//!
//! Both formats carry the same [`CalibrationFile`]: a [`StereoRig`] and, where the file
//! has one, its [`Rectification`]. Writing is atomic (temporary file, then rename).

pub mod opencv;
pub mod svs;

use std::path::{Path, PathBuf};

use crate::rectify::Rectification;
use crate::rig::StereoRig;

/// The content of a calibration file.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationFile {
    /// The calibrated rig.
    pub rig: StereoRig,
    /// The rectification stored in the file, if it has one (SVS `proj`/`rect` with
    /// `have_rect 1`; OpenCV `R1 R2 P1 P2`).
    pub rectification: Option<Rectification>,
}

/// The two calibration file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibFormat {
    /// Videre Small Vision System parameter file (`.ini`).
    Svs,
    /// OpenCV FileStorage YAML (`.yml`, `.yaml`).
    OpenCvYaml,
}

impl CalibFormat {
    /// The format of a file name by its extension, if it tells.
    pub fn from_path(path: &Path) -> Option<Self> {
        match path
            .extension()?
            .to_string_lossy()
            .to_ascii_lowercase()
            .as_str()
        {
            "ini" => Some(CalibFormat::Svs),
            "yml" | "yaml" => Some(CalibFormat::OpenCvYaml),
            _ => None,
        }
    }

    /// The format of a file's text by its first line, if it tells.
    pub fn sniff(text: &str) -> Option<Self> {
        let first = text.lines().find(|l| !l.trim().is_empty())?.trim_start();
        if first.starts_with("%YAML") {
            Some(CalibFormat::OpenCvYaml)
        } else if first.starts_with("# SVS Engine") {
            Some(CalibFormat::Svs)
        } else {
            None
        }
    }
}

/// Errors of reading and writing calibration files. Every error about content names the
/// key (and the section for SVS) and, where it helps, the line.
#[derive(Debug, thiserror::Error)]
pub enum CalibFileError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: cannot tell the calibration format (use .ini for SVS, .yml/.yaml for OpenCV)", .0.display())]
    UnknownFormat(PathBuf),
    #[error("not an SVS parameter file: the first line must start with '# SVS Engine v'")]
    NotSvs,
    #[error("not an OpenCV FileStorage YAML file: the first line must be '%YAML:1.0'")]
    NotYaml,
    #[error("missing key '{key}'{}", section_suffix(.section))]
    MissingKey {
        key: String,
        section: Option<String>,
    },
    #[error("line {line}: key '{key}'{}: '{value}' is not a number", section_suffix(.section))]
    NotANumber {
        key: String,
        section: Option<String>,
        value: String,
        line: usize,
    },
    #[error("key '{key}': matrix is {found}, expected {expected}")]
    MatrixSize {
        key: String,
        expected: String,
        found: String,
    },
    #[error("line {line}: {message}")]
    Syntax { line: usize, message: String },
    #[error("key '{key}': {message}")]
    BadValue { key: String, message: String },
    #[error("the calibration is not usable: {0}")]
    Invalid(#[from] crate::rig::RigInvalid),
}

fn section_suffix(section: &Option<String>) -> String {
    match section {
        Some(s) => format!(" in section [{s}]"),
        None => String::new(),
    }
}

/// Reads a calibration file, SVS or OpenCV YAML (see the module docs for how the format
/// is chosen).
pub fn read_calibration(path: &Path) -> Result<CalibrationFile, CalibFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| CalibFileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let format = CalibFormat::from_path(path)
        .or_else(|| CalibFormat::sniff(&text))
        .ok_or_else(|| CalibFileError::UnknownFormat(path.to_path_buf()))?;
    match format {
        CalibFormat::Svs => svs::parse(&text),
        CalibFormat::OpenCvYaml => opencv::OpenCvCalibration::parse(&text)?.to_calibration(),
    }
}

/// Reads the rig of a calibration file (see [`read_calibration`]).
pub fn read_rig(path: &Path) -> Result<StereoRig, CalibFileError> {
    Ok(read_calibration(path)?.rig)
}

/// Writes a calibration file atomically in the format its extension names (`.ini` SVS,
/// `.yml`/`.yaml` OpenCV).
///
/// A file without a rectification gets the one [`Rectification::compute`] makes of the rig
/// (if the rig can be rectified), so the files are complete for other tools.
pub fn write_calibration(path: &Path, calib: &CalibrationFile) -> Result<(), CalibFileError> {
    let format = CalibFormat::from_path(path)
        .ok_or_else(|| CalibFileError::UnknownFormat(path.to_path_buf()))?;
    let text = to_string(calib, format)?;
    facecap_core::fsutil::write_atomic(path, text.as_bytes()).map_err(|source| CalibFileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a rig (and its computed rectification) to a calibration file.
pub fn write_rig(path: &Path, rig: &StereoRig) -> Result<(), CalibFileError> {
    write_calibration(
        path,
        &CalibrationFile {
            rig: *rig,
            rectification: None,
        },
    )
}

/// The text of a calibration file in the given format (see [`write_calibration`]).
pub fn to_string(calib: &CalibrationFile, format: CalibFormat) -> Result<String, CalibFileError> {
    calib.rig.validate()?;
    let rect = calib.rectification.or_else(|| {
        Rectification::compute(&calib.rig, &crate::rectify::RectifyOptions::default()).ok()
    });
    Ok(match format {
        CalibFormat::Svs => svs::to_string(&calib.rig, rect.as_ref()),
        CalibFormat::OpenCvYaml => {
            opencv::OpenCvCalibration::from_rig(&calib.rig, rect.as_ref()).to_string()
        }
    })
}

/// Formats a number so that parsing it gives the same `f64` back (shortest round-trip
/// form; `1.0`, `-89.25`, `1e-7`).
pub(crate) fn num(x: f64) -> String {
    format!("{x:?}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::unrectified_rig;

    #[test]
    fn both_formats_round_trip_through_files() {
        let dir = tempfile::tempdir().unwrap();
        let rig = unrectified_rig();
        for name in ["rig.ini", "rig.yml"] {
            let p = dir.path().join(name);
            write_rig(&p, &rig).unwrap();
            let back = read_calibration(&p).unwrap();
            assert_eq!(back.rig.left, rig.left, "{name}");
            assert_eq!(back.rig.right, rig.right, "{name}");
            assert_eq!(back.rig.translation, rig.translation, "{name}");
            assert_eq!(back.rig.image_size, rig.image_size, "{name}");
            assert!((back.rig.rotation - rig.rotation).norm() < 1e-15, "{name}");
            let rect = Rectification::compute(&rig, &Default::default()).unwrap();
            let r = back.rectification.unwrap();
            assert_eq!(r.p1, rect.p1, "{name}");
            assert_eq!(r.p2, rect.p2, "{name}");
            assert_eq!(r.r1, rect.r1, "{name}");
            assert!((r.q - rect.q).norm() < 1e-12, "{name}");
        }
        assert!(matches!(
            write_rig(&dir.path().join("rig.txt"), &rig),
            Err(CalibFileError::UnknownFormat(_))
        ));
    }
}
