//! iBUG `.pts` landmark files (the 300-W / Multi-PIE format).
//!
//! ```text
//! version: 1
//! n_points:  68
//! {
//! 123.5 201.25
//! ...
//! }
//! ```
//!
//! # Pixel origin
//! `.pts` coordinates are pixels in the MATLAB convention used by the iBUG annotations:
//! the centre of the top-left pixel is (1, 1). facecap's pixel coordinates put that
//! centre at (0, 0) (see [`crate::shape`]), so the reader subtracts 1 from both
//! coordinates and the writer adds 1 back; menpo applies the same shift. A `.pts` file
//! written by facecap and read by menpo or the 300-W evaluation code therefore lands on
//! the same pixels.

use std::path::Path;

use nalgebra::Vector2;

use super::{FormatError, FormatErrorKind, fmt_f64, parse_f64, read_text, write_text};
use crate::shape::{Coordinates, Shape2};

/// The offset between `.pts` coordinates and facecap's 0-based pixel coordinates.
pub const PTS_ORIGIN: f64 = 1.0;

/// Reads a `.pts` file into a shape in (0-based) pixel coordinates.
pub fn read_pts(path: &Path) -> Result<Shape2, FormatError> {
    parse_pts(&read_text(path)?).map_err(|e| e.in_file(path))
}

/// Writes a shape in pixel coordinates as a `.pts` file (atomically).
pub fn write_pts(path: &Path, shape: &Shape2) -> Result<(), FormatError> {
    write_text(path, &format_pts(shape)?)
}

fn expect_header<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    key: &str,
    last_line: usize,
) -> Result<(usize, &'a str), FormatError> {
    let Some((n, line)) = lines.next() else {
        return Err(FormatError::at_line(
            last_line,
            FormatErrorKind::UnexpectedEof(format!("expected '{key}'")),
        ));
    };
    match line.strip_prefix(key) {
        Some(rest) => Ok((n, rest.trim())),
        None => Err(FormatError::at_line(
            n,
            FormatErrorKind::Expected {
                expected: key.to_string(),
                found: line.to_string(),
            },
        )),
    }
}

/// Parses the text of a `.pts` file into a shape in (0-based) pixel coordinates.
pub fn parse_pts(text: &str) -> Result<Shape2, FormatError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let (n, version) = expect_header(&mut lines, "version:", 1)?;
    if version != "1" {
        return Err(FormatError::at_line(
            n,
            FormatErrorKind::Expected {
                expected: "version: 1".into(),
                found: format!("version: {version}"),
            },
        ));
    }
    let (n, count_text) = expect_header(&mut lines, "n_points:", n)?;
    let declared: usize = count_text.parse().map_err(|_| {
        FormatError::at_line(n, FormatErrorKind::BadPointCount(count_text.to_string()))
    })?;
    let (mut last, rest) = expect_header(&mut lines, "{", n)?;
    if !rest.is_empty() {
        return Err(FormatError::at_line(
            last,
            FormatErrorKind::Expected {
                expected: "{".into(),
                found: format!("{{{rest}"),
            },
        ));
    }
    let mut points = Vec::with_capacity(declared.min(1 << 16));
    let mut closed = false;
    for (n, line) in lines.by_ref() {
        last = n;
        if line == "}" {
            closed = true;
            break;
        }
        let cols: Vec<&str> = line.split_whitespace().collect();
        if cols.len() != 2 {
            return Err(FormatError::at_line(
                n,
                FormatErrorKind::ColumnCount {
                    expected: "2".into(),
                    found: cols.len(),
                },
            ));
        }
        let x = parse_f64(cols[0], 1, n)?;
        let y = parse_f64(cols[1], 2, n)?;
        points.push(Vector2::new(x - PTS_ORIGIN, y - PTS_ORIGIN));
    }
    if !closed {
        return Err(FormatError::at_line(
            last,
            FormatErrorKind::UnexpectedEof("expected '}'".into()),
        ));
    }
    if points.len() != declared {
        return Err(FormatError::at_line(
            last,
            FormatErrorKind::PointCountMismatch {
                declared,
                found: points.len(),
            },
        ));
    }
    if let Some((n, line)) = lines.next() {
        return Err(FormatError::at_line(
            n,
            FormatErrorKind::TrailingContent(line.to_string()),
        ));
    }
    Ok(Shape2::from_points(points, Coordinates::Pixels))
}

/// The text of a `.pts` file for a shape in pixel coordinates.
pub fn format_pts(shape: &Shape2) -> Result<String, FormatError> {
    if shape.coordinates != Coordinates::Pixels {
        return Err(FormatError::new(FormatErrorKind::NeedsPixels));
    }
    if let Err(crate::shape::ShapeError::NonFinite { index }) = shape.check_finite() {
        return Err(FormatError::new(FormatErrorKind::NonFiniteOnWrite {
            index,
        }));
    }
    let mut s = format!("version: 1\nn_points:  {}\n{{\n", shape.len());
    for p in &shape.points {
        s.push_str(&fmt_f64(p[0] + PTS_ORIGIN));
        s.push(' ');
        s.push_str(&fmt_f64(p[1] + PTS_ORIGIN));
        s.push('\n');
    }
    s.push_str("}\n");
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_shifts_origin() {
        let s = parse_pts("version: 1\nn_points:  2\n{\n1 1\n10.5 20.25\n}\n").unwrap();
        assert_eq!(s.coordinates, Coordinates::Pixels);
        assert_eq!(s.points[0], Vector2::new(0.0, 0.0));
        assert_eq!(s.points[1], Vector2::new(9.5, 19.25));
        let text = format_pts(&s).unwrap();
        assert_eq!(
            text,
            "version: 1\nn_points:  2\n{\n1.0 1.0\n10.5 20.25\n}\n"
        );
        assert_eq!(parse_pts(&text).unwrap(), s);
    }

    #[test]
    fn errors() {
        let e = |t: &str| parse_pts(t).unwrap_err().to_string();
        assert_eq!(e(""), "line 1: unexpected end of file: expected 'version:'");
        assert_eq!(
            e("version: 2\n"),
            "line 1: expected 'version: 1', found 'version: 2'"
        );
        assert_eq!(
            e("version: 1\nn_points: 3\n{\n1 2\n3 4\n}\n"),
            "line 6: 3 points declared, 2 found"
        );
        assert_eq!(
            e("version: 1\nn_points: 1\n{\n1 2 3\n}\n"),
            "line 4: expected 2 columns, found 3"
        );
        assert_eq!(
            e("version: 1\nn_points: 1\n{\n1 x\n}\n"),
            "line 4: column 2: 'x' is not a number"
        );
        assert_eq!(
            e("version: 1\nn_points: 1\n{\n1 2\n"),
            "line 4: unexpected end of file: expected '}'"
        );
        assert_eq!(
            e("version: 1\nn_points: 1\n{\n1 2\n}\nextra\n"),
            "line 6: unexpected content after the end of the shape: 'extra'"
        );
    }
}
