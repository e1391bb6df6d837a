//! Shape file formats: AAM-API `.asf`, the thesis's `.asf3d`, and iBUG `.pts`.
//!
//! One entry point reads and writes every format by extension ([`read_shape`],
//! [`write_shape`]), as menpo's `import_landmark_file` does; the per-format functions
//! ([`asf::parse_asf`], [`pts::parse_pts`], ...) are there for callers that hold text.
//!
//! | format | coordinates | columns |
//! |---|---|---|
//! | `.asf` | x, y relative to the host image | `<path#> <type> <x rel.> <y rel.> <point#> <connects from> <connects to> [<user1> <user2> <user3>]` |
//! | `.asf3d` | x, y relative; z un-normalised (pixel scale) | `<path#> <type> <x rel.> <y rel.> <z> <point#> <connects from> <connects to> [<user1> <user2> <user3>]` |
//! | `.pts` | pixels, 1-based (see [`pts`]) | `x y` |
//!
//! Readers never panic: every problem comes back as a [`FormatError`] that names the
//! file, the line (1-based) and what is wrong. Writers refuse NaN and infinite values and
//! write atomically (see [`crate::fsutil`]), so a failed write leaves no file behind.
//!
//! Numbers are written in Rust's shortest round-trip form, so write-then-read gives back
//! exactly the same `f64` values.

pub mod asf;
pub mod pts;
pub mod stream;
pub mod summary;

/// A text field for a CSV file (RFC 4180): as it is, or quoted (inner quotes doubled)
/// when it holds a comma, a quote or a line break, so a file or frame name with a comma
/// stays one field.
pub fn csv_field(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"")).into()
    } else {
        s.into()
    }
}

use std::fmt;
use std::path::{Path, PathBuf};

use crate::shape::{Shape2, Shape3};

/// What went wrong while reading or writing a shape file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FormatErrorKind {
    #[error("cannot read file: {0}")]
    Io(String),
    #[error("cannot write file: {0}")]
    Write(String),
    #[error("file is not valid UTF-8 text")]
    NotText,
    #[error("unknown shape file extension '{0}' (expected .asf, .asf3d or .pts)")]
    UnknownExtension(String),
    #[error("expected {expected} columns, found {found}")]
    ColumnCount { expected: String, found: usize },
    #[error("column {column}: '{text}' is not a number")]
    NotANumber { column: usize, text: String },
    #[error("column {column}: '{text}' is not a non-negative integer")]
    NotAnInteger { column: usize, text: String },
    #[error("column {column}: value {text} is not finite")]
    NonFinite { column: usize, text: String },
    #[error("{declared} points declared, {found} found")]
    PointCountMismatch { declared: usize, found: usize },
    #[error("missing point count (expected the number of model points)")]
    MissingPointCount,
    #[error("'{0}' is not a valid point count")]
    BadPointCount(String),
    #[error("column {column}: point index {index} is out of range for {count} points")]
    IndexOutOfRange {
        column: usize,
        index: usize,
        count: usize,
    },
    #[error("expected '{expected}', found '{found}'")]
    Expected { expected: String, found: String },
    #[error("unexpected end of file: {0}")]
    UnexpectedEof(String),
    #[error("unexpected content after the end of the shape: '{0}'")]
    TrailingContent(String),
    #[error("point {index} has a non-finite coordinate; refusing to write it")]
    NonFiniteOnWrite { index: usize },
    #[error(
        "host image name {0:?} cannot be written in an .asf/.asf3d line and read back (a line break, a leading '#' or space, or the look of a point line)"
    )]
    HostImageName(String),
    #[error(
        "shape is in pixels; .asf/.asf3d need relative coordinates (convert with Shape::to_relative)"
    )]
    NeedsRelative,
    #[error("shape is in relative coordinates; .pts needs pixels (convert with Shape::to_pixels)")]
    NeedsPixels,
    #[error("shape has {points} points but {infos} point records")]
    InconsistentShape { points: usize, infos: usize },
}

/// An error reading or writing a shape file, with the file and line where it happened.
#[derive(Debug, Clone, PartialEq)]
pub struct FormatError {
    /// The file, when the text came from one.
    pub path: Option<PathBuf>,
    /// The 1-based line number, when the error belongs to a line.
    pub line: Option<usize>,
    /// What is wrong.
    pub kind: FormatErrorKind,
}

impl FormatError {
    pub(crate) fn new(kind: FormatErrorKind) -> Self {
        FormatError {
            path: None,
            line: None,
            kind,
        }
    }

    pub(crate) fn at_line(line: usize, kind: FormatErrorKind) -> Self {
        FormatError {
            path: None,
            line: Some(line),
            kind,
        }
    }

    /// The same error, naming a file.
    pub fn in_file(mut self, path: &Path) -> Self {
        self.path = Some(path.to_path_buf());
        self
    }
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(p) = &self.path {
            write!(f, "{}: ", p.display())?;
        }
        if let Some(l) = self.line {
            write!(f, "line {l}: ")?;
        }
        write!(f, "{}", self.kind)
    }
}

impl std::error::Error for FormatError {}

/// The shape file formats facecap reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeFormat {
    /// AAM-API `.asf` (2D, relative coordinates).
    Asf,
    /// The thesis's `.asf3d` (`.asf` with a z column).
    Asf3d,
    /// iBUG `.pts` (2D, 1-based pixels).
    Pts,
}

impl ShapeFormat {
    /// The format of a file, from its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self, FormatError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "asf" => Ok(ShapeFormat::Asf),
            "asf3d" => Ok(ShapeFormat::Asf3d),
            "pts" => Ok(ShapeFormat::Pts),
            _ => Err(FormatError::new(FormatErrorKind::UnknownExtension(ext)).in_file(path)),
        }
    }

    /// Whether the format stores a z coordinate.
    pub fn has_depth(self) -> bool {
        self == ShapeFormat::Asf3d
    }
}

/// Reads a whole file as text, with errors naming it.
pub(crate) fn read_text(path: &Path) -> Result<String, FormatError> {
    let bytes = std::fs::read(path)
        .map_err(|e| FormatError::new(FormatErrorKind::Io(e.to_string())).in_file(path))?;
    String::from_utf8(bytes).map_err(|_| FormatError::new(FormatErrorKind::NotText).in_file(path))
}

pub(crate) fn write_text(path: &Path, text: &str) -> Result<(), FormatError> {
    crate::fsutil::write_atomic(path, text.as_bytes())
        .map_err(|e| FormatError::new(FormatErrorKind::Write(e.to_string())).in_file(path))
}

/// Reads any supported shape file as a 3D shape (z = 0 for the flat formats).
///
/// `.asf` and `.asf3d` give relative coordinates, `.pts` gives pixels (0-based, see
/// [`pts`]); check [`Shape::coordinates`](crate::shape::Shape::coordinates).
pub fn read_shape(path: &Path) -> Result<Shape3, FormatError> {
    match ShapeFormat::from_path(path)? {
        ShapeFormat::Asf => asf::read_asf(path)?
            .lift(None)
            .map_err(|e| FormatError::new(FormatErrorKind::Io(e.to_string())).in_file(path)),
        ShapeFormat::Asf3d => asf::read_asf3d(path),
        ShapeFormat::Pts => pts::read_pts(path)?
            .lift(None)
            .map_err(|e| FormatError::new(FormatErrorKind::Io(e.to_string())).in_file(path)),
    }
}

/// Reads any supported shape file as a flat shape (z dropped for `.asf3d`).
pub fn read_shape2(path: &Path) -> Result<Shape2, FormatError> {
    match ShapeFormat::from_path(path)? {
        ShapeFormat::Asf => asf::read_asf(path),
        ShapeFormat::Asf3d => Ok(asf::read_asf3d(path)?.xy()),
        ShapeFormat::Pts => pts::read_pts(path),
    }
}

/// The text of a shape file in the format its extension names (what [`write_shape`]
/// writes).
pub fn format_shape(path: &Path, shape: &Shape3) -> Result<String, FormatError> {
    match ShapeFormat::from_path(path)? {
        ShapeFormat::Asf => asf::format_asf(&shape.xy()),
        ShapeFormat::Asf3d => asf::format_asf3d(shape),
        ShapeFormat::Pts => pts::format_pts(&shape.xy()),
    }
    .map_err(|e| e.in_file(path))
}

/// Writes a shape in the format its extension names (atomically).
///
/// `.asf` and `.pts` drop z; `.asf` and `.asf3d` need relative coordinates and `.pts`
/// needs pixels (convert first with [`Shape::to_relative`](crate::shape::Shape::to_relative)
/// or [`Shape::to_pixels`](crate::shape::Shape::to_pixels)).
pub fn write_shape(path: &Path, shape: &Shape3) -> Result<(), FormatError> {
    match ShapeFormat::from_path(path)? {
        ShapeFormat::Asf => asf::write_asf(path, &shape.xy()),
        ShapeFormat::Asf3d => asf::write_asf3d(path, shape),
        ShapeFormat::Pts => pts::write_pts(path, &shape.xy()),
    }
}

/// The host image of a shape file, resolved relative to the file's folder.
///
/// Uses the host image line of `.asf`/`.asf3d` files; for shapes without one (`.pts`),
/// looks for an image with the same stem (`.png`, `.jpg`, `.jpeg`, `.bmp`, `.pgm`,
/// `.ppm`, in that order) beside the file. `None` when there is no such image.
pub fn host_image_path<const D: usize>(
    shape_path: &Path,
    shape: &crate::shape::Shape<D>,
) -> Option<PathBuf> {
    let dir = shape_path.parent().unwrap_or_else(|| Path::new(""));
    if let Some(h) = &shape.host_image {
        return Some(dir.join(h));
    }
    const EXTS: [&str; 6] = ["png", "jpg", "jpeg", "bmp", "pgm", "ppm"];
    EXTS.iter()
        .map(|e| shape_path.with_extension(e))
        .find(|p| p.is_file())
}

/// Parses a float column, refusing NaN and infinities.
pub(crate) fn parse_f64(text: &str, column: usize, line: usize) -> Result<f64, FormatError> {
    let v: f64 = text.parse().map_err(|_| {
        FormatError::at_line(
            line,
            FormatErrorKind::NotANumber {
                column,
                text: text.to_string(),
            },
        )
    })?;
    if !v.is_finite() {
        return Err(FormatError::at_line(
            line,
            FormatErrorKind::NonFinite {
                column,
                text: text.to_string(),
            },
        ));
    }
    Ok(v)
}

/// Parses a non-negative integer column.
pub(crate) fn parse_index(text: &str, column: usize, line: usize) -> Result<usize, FormatError> {
    text.parse().map_err(|_| {
        FormatError::at_line(
            line,
            FormatErrorKind::NotAnInteger {
                column,
                text: text.to_string(),
            },
        )
    })
}

/// Formats a float in the shortest form that reads back to the same value.
pub(crate) fn fmt_f64(v: f64) -> String {
    // Display for f64 is the shortest round-trip representation; keep a decimal point
    // on integral values so columns read as the numbers they are.
    let s = format!("{v}");
    if s.contains(['.', 'e', 'E']) || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_with_commas_and_quotes_are_quoted() {
        assert_eq!(csv_field("w040_001"), "w040_001");
        assert_eq!(
            csv_field("background x0.15 y0.15"),
            "background x0.15 y0.15"
        );
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_field("two\nlines"), "\"two\nlines\"");
    }

    #[test]
    fn extension_dispatch() {
        assert_eq!(
            ShapeFormat::from_path(Path::new("a/b.ASF")).unwrap(),
            ShapeFormat::Asf
        );
        assert_eq!(
            ShapeFormat::from_path(Path::new("b.asf3d")).unwrap(),
            ShapeFormat::Asf3d
        );
        let e = ShapeFormat::from_path(Path::new("b.txt")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "b.txt: unknown shape file extension 'txt' (expected .asf, .asf3d or .pts)"
        );
    }

    #[test]
    fn float_formatting_round_trips() {
        for v in [0.0, 1.0, -2.5, 0.31251052, 1e-300, 123456789.125, 0.1 + 0.2] {
            let s = fmt_f64(v);
            assert_eq!(s.parse::<f64>().unwrap(), v, "{s}");
        }
        assert_eq!(fmt_f64(3.0), "3.0");
    }
}
