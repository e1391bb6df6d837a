//! AAM-API `.asf` shape files and the thesis's `.asf3d` extension of them.
//!
//! The layout, as Stegmann's AAM-API writes it:
//!
//! ```text
//! # comment lines start with '#'; blank lines are skipped
//! 73                                  <- the number of model points
//! 0  0  0.3125  0.3709  0  7  1       <- one line per point
//! ...
//! 01_01.jpg                           <- the host image, relative to this file's folder
//! ```
//!
//! `.asf` point lines have the seven columns `<path#> <type> <x rel.> <y rel.> <point#>
//! <connects from> <connects to>`, optionally followed by `<user1> <user2> <user3>`.
//! `.asf3d` lines insert an un-normalised `<z>` after `<y rel.>` (eight or eleven
//! columns). `type` is the bit field of [`PointType`](crate::shape::PointType).
//!
//! The host image line is the last non-comment line; it is optional. It is told apart
//! from a point line by its shape: the last line is the host image unless it has several
//! columns and the first is an integer (then it is a point line, perhaps a malformed one).

use std::path::Path;

use nalgebra::SVector;

use super::{FormatError, FormatErrorKind, fmt_f64, parse_f64, parse_index, read_text, write_text};
use crate::shape::{Coordinates, PointInfo, PointType, Shape, Shape2, Shape3};

/// Reads an `.asf` file.
pub fn read_asf(path: &Path) -> Result<Shape2, FormatError> {
    parse_asf(&read_text(path)?).map_err(|e| e.in_file(path))
}

/// Reads an `.asf3d` file.
pub fn read_asf3d(path: &Path) -> Result<Shape3, FormatError> {
    parse_asf3d(&read_text(path)?).map_err(|e| e.in_file(path))
}

/// Parses the text of an `.asf` file.
pub fn parse_asf(text: &str) -> Result<Shape2, FormatError> {
    parse_generic::<2>(text)
}

/// Parses the text of an `.asf3d` file.
pub fn parse_asf3d(text: &str) -> Result<Shape3, FormatError> {
    parse_generic::<3>(text)
}

/// Writes an `.asf` file (atomically). The shape must be in relative coordinates.
pub fn write_asf(path: &Path, shape: &Shape2) -> Result<(), FormatError> {
    let text = format_asf(shape)?;
    write_text(path, &text)
}

/// Writes an `.asf3d` file (atomically). The shape must be in relative coordinates.
pub fn write_asf3d(path: &Path, shape: &Shape3) -> Result<(), FormatError> {
    let text = format_asf3d(shape)?;
    write_text(path, &text)
}

/// The text of an `.asf` file for a shape.
pub fn format_asf(shape: &Shape2) -> Result<String, FormatError> {
    format_generic(shape)
}

/// The text of an `.asf3d` file for a shape.
pub fn format_asf3d(shape: &Shape3) -> Result<String, FormatError> {
    format_generic(shape)
}

/// The content lines of a file: (1-based line number, trimmed text).
fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// Column counts of a point line for dimension `D`: mandatory, and with user columns.
fn column_counts(d: usize) -> (usize, usize) {
    (5 + d, 8 + d)
}

/// Whether a line is meant as a point line (possibly a malformed one): several columns,
/// the first an integer. Anything else at the end of a file is the host image.
fn looks_like_point_line(line: &str) -> bool {
    let mut tokens = line.split_whitespace();
    let first_is_int = tokens.next().is_some_and(|t| t.parse::<i64>().is_ok());
    first_is_int && tokens.next().is_some()
}

fn parse_generic<const D: usize>(text: &str) -> Result<Shape<D>, FormatError> {
    let lines: Vec<(usize, &str)> = content_lines(text).collect();
    let Some(&(count_line, count_text)) = lines.first() else {
        return Err(FormatError::new(FormatErrorKind::MissingPointCount));
    };
    let declared: usize = count_text.parse().map_err(|_| {
        FormatError::at_line(
            count_line,
            FormatErrorKind::BadPointCount(count_text.to_string()),
        )
    })?;
    let rest = &lines[1..];

    // The host image is the last content line when it is not a point line.
    let (point_lines, host_image) = match rest.last() {
        Some(&(_, last)) if !looks_like_point_line(last) => (&rest[..rest.len() - 1], Some(last)),
        _ => (rest, None),
    };
    if point_lines.len() != declared {
        let line = point_lines
            .get(declared)
            .map(|&(l, _)| l)
            .or(point_lines.last().map(|&(l, _)| l))
            .unwrap_or(count_line);
        return Err(FormatError::at_line(
            line,
            FormatErrorKind::PointCountMismatch {
                declared,
                found: point_lines.len(),
            },
        ));
    }

    let (short, long) = column_counts(D);
    let mut points = Vec::with_capacity(declared);
    let mut info = Vec::with_capacity(declared);
    for &(line_no, line) in point_lines {
        let cols: Vec<&str> = line.split_whitespace().collect();
        if cols.len() != short && cols.len() != long {
            return Err(FormatError::at_line(
                line_no,
                FormatErrorKind::ColumnCount {
                    expected: format!("{short} or {long}"),
                    found: cols.len(),
                },
            ));
        }
        let path = parse_index(cols[0], 1, line_no)?;
        let point_type = parse_index(cols[1], 2, line_no)?;
        let mut p = SVector::<f64, D>::zeros();
        for k in 0..D {
            p[k] = parse_f64(cols[2 + k], 3 + k, line_no)?;
        }
        let _point_no = parse_index(cols[2 + D], 3 + D, line_no)?;
        let link = |c: usize| -> Result<usize, FormatError> {
            let idx = parse_index(cols[c], c + 1, line_no)?;
            if idx >= declared {
                return Err(FormatError::at_line(
                    line_no,
                    FormatErrorKind::IndexOutOfRange {
                        column: c + 1,
                        index: idx,
                        count: declared,
                    },
                ));
            }
            Ok(idx)
        };
        let connects_from = link(3 + D)?;
        let connects_to = link(4 + D)?;
        let user = if cols.len() == long {
            let mut u = [0.0; 3];
            for (k, slot) in u.iter_mut().enumerate() {
                *slot = parse_f64(cols[5 + D + k], 6 + D + k, line_no)?;
            }
            Some(u)
        } else {
            None
        };
        let to_u32 = |v: usize, column: usize| {
            u32::try_from(v).map_err(|_| {
                FormatError::at_line(
                    line_no,
                    FormatErrorKind::NotAnInteger {
                        column,
                        text: v.to_string(),
                    },
                )
            })
        };
        points.push(p);
        info.push(PointInfo {
            path: to_u32(path, 1)?,
            point_type: PointType(to_u32(point_type, 2)?),
            connects_from,
            connects_to,
            user,
        });
    }

    Ok(Shape {
        points,
        info,
        coordinates: Coordinates::Relative,
        host_image: host_image.map(Into::into),
    })
}

fn format_generic<const D: usize>(shape: &Shape<D>) -> Result<String, FormatError> {
    use std::fmt::Write;
    if shape.coordinates != Coordinates::Relative {
        return Err(FormatError::new(FormatErrorKind::NeedsRelative));
    }
    if shape.info.len() != shape.points.len() {
        return Err(FormatError::new(FormatErrorKind::InconsistentShape {
            points: shape.points.len(),
            infos: shape.info.len(),
        }));
    }
    if let Err(crate::shape::ShapeError::NonFinite { index }) = shape.check_finite() {
        return Err(FormatError::new(FormatErrorKind::NonFiniteOnWrite {
            index,
        }));
    }
    let with_user = shape.info.iter().any(|i| i.user.is_some());
    let z_col = if D == 3 { " <z>" } else { "" };
    let user_cols = if with_user {
        " <user1> <user2> <user3>"
    } else {
        ""
    };
    let kind = if D == 3 { "3D " } else { "" };
    let mut s = String::new();
    let rule = "#".repeat(70);
    // Writing into a String cannot fail.
    let _ = write!(
        s,
        "{rule}\n#\n#    AAM {kind}Shape File  -  written by facecap\n#\n{rule}\n\n\
         #\n# number of model points\n#\n{}\n\n#\n# model points\n#\n\
         # format: <path#> <type> <x rel.> <y rel.>{z_col} <point#> <connects from> <connects to>{user_cols}\n#\n",
        shape.points.len()
    );
    for (i, (p, inf)) in shape.points.iter().zip(&shape.info).enumerate() {
        let _ = write!(s, "{}\t{}", inf.path, inf.point_type.0);
        for v in p.iter() {
            let _ = write!(s, "\t{}", fmt_f64(*v));
        }
        let _ = write!(s, "\t{i}\t{}\t{}", inf.connects_from, inf.connects_to);
        if with_user {
            let u = inf.user.unwrap_or([0.0; 3]);
            for v in u {
                let _ = write!(s, "\t{}", fmt_f64(v));
            }
        }
        s.push('\n');
    }
    if let Some(h) = &shape.host_image {
        // The reader takes the last content line, trimmed, as the host image when it is
        // not a point line: only a name that comes back the same can be written.
        let name = h.display().to_string();
        if name.is_empty()
            || name.contains(['\n', '\r'])
            || name.trim() != name
            || name.starts_with('#')
            || looks_like_point_line(&name)
            || h.to_str().is_none()
        {
            return Err(FormatError::new(FormatErrorKind::HostImageName(name)));
        }
        let _ = write!(s, "\n#\n# host image\n#\n{name}\n");
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_image_names_that_would_not_read_back_are_refused() {
        let shape = |host: &str| {
            let mut s = parse_asf(SMALL).unwrap();
            s.host_image = Some(host.into());
            s
        };
        for ok in ["face.png", "a b.png", "dir/x#1.png", "0.png"] {
            let text = format_asf(&shape(ok)).unwrap();
            assert_eq!(
                parse_asf(&text).unwrap().host_image.as_deref(),
                Some(Path::new(ok))
            );
        }
        for bad in [
            "a\nb.png",
            "a\rb.png",
            " lead.png",
            "#x.png",
            "0 4 0.5 0.6 2 1 0",
        ] {
            let e = format_asf(&shape(bad)).unwrap_err().to_string();
            assert!(e.contains("host image name"), "{bad:?}: {e}");
        }
    }

    const SMALL: &str = "# test\n#\n# number of model points\n#\n3\n\n# points\n\
        0 0 0.1 0.2 0 2 1\n0 0 0.3 0.4 1 0 2\n0 4 0.5 0.6 2 1 0\n\n# host image\nface.png\n";

    fn err(text: &str) -> String {
        parse_asf(text).unwrap_err().to_string()
    }

    #[test]
    fn parses_small_file() {
        let s = parse_asf(SMALL).unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!(s.points[2], nalgebra::Vector2::new(0.5, 0.6));
        assert!(s.info[2].point_type.is_open_path());
        assert_eq!(s.info[0].connects_from, 2);
        assert_eq!(s.host_image.as_deref(), Some(Path::new("face.png")));
    }

    #[test]
    fn round_trip_exact() {
        let s = parse_asf(SMALL).unwrap();
        let text = format_asf(&s).unwrap();
        assert_eq!(parse_asf(&text).unwrap(), s);
        let s3 = s.lift(Some(&[1.5, -2.25, 1e-7])).unwrap();
        let t3 = format_asf3d(&s3).unwrap();
        assert_eq!(parse_asf3d(&t3).unwrap(), s3);
    }

    #[test]
    fn error_messages_name_line_and_problem() {
        assert_eq!(
            err("2\n0 0 0.1 0.2 0 1 1\n0 0 0.1 0.2 1 0\nimg.png\n"),
            "line 3: expected 7 or 10 columns, found 6"
        );
        assert_eq!(
            err("3\n0 0 0.1 0.2 0 1 1\n0 0 0.1 0.2 1 0 0\nimg.png\n"),
            "line 3: 3 points declared, 2 found"
        );
        assert_eq!(
            err("1\n0 0 abc 0.2 0 0 0\n"),
            "line 2: column 3: 'abc' is not a number"
        );
        assert_eq!(
            err("1\n0 0 NaN 0.2 0 0 0\n"),
            "line 2: column 3: value NaN is not finite"
        );
        assert_eq!(
            err("1\n0 0 0.1 inf 0 0 0\n"),
            "line 2: column 4: value inf is not finite"
        );
        assert_eq!(
            err("1\n0 0 0.1 0.2 0 0 5\n"),
            "line 2: column 7: point index 5 is out of range for 1 points"
        );
        assert_eq!(
            err("# only comments\n"),
            "missing point count (expected the number of model points)"
        );
        assert_eq!(err("x\n"), "line 1: 'x' is not a valid point count");
        assert!(
            parse_asf3d(SMALL)
                .unwrap_err()
                .to_string()
                .contains("expected 8 or 11 columns")
        );
    }

    #[test]
    fn writer_refuses_bad_shapes() {
        let mut s = parse_asf(SMALL).unwrap();
        s.points[1][0] = f64::NAN;
        assert!(matches!(
            format_asf(&s).unwrap_err().kind,
            FormatErrorKind::NonFiniteOnWrite { index: 1 }
        ));
        let px = parse_asf(SMALL).unwrap().to_pixels(10, 10).unwrap();
        assert_eq!(
            format_asf(&px).unwrap_err().kind,
            FormatErrorKind::NeedsRelative
        );
    }

    #[test]
    fn user_columns_and_crlf() {
        let text = "1\r\n0\t0\t0.25\t0.5\t0\t0\t0\t1.0\t2.0\t3.0\r\nimg.jpg\r\n";
        let s = parse_asf(text).unwrap();
        assert_eq!(s.info[0].user, Some([1.0, 2.0, 3.0]));
        assert_eq!(s.host_image.as_deref(), Some(Path::new("img.jpg")));
        assert_eq!(parse_asf(&format_asf(&s).unwrap()).unwrap(), s);
    }
}
