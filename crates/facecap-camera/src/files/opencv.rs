//! OpenCV FileStorage YAML (`%YAML:1.0`) stereo calibrations: `M1 D1 M2 D2` (the
//! intrinsics, as OpenCV's `stereo_calib` sample writes to `intrinsics.yml`), `R T` (the
//! extrinsics, `X_right = R X_left + T`) and `R1 R2 P1 P2 Q` (the rectification), each an
//! `!!opencv-matrix` with `rows`, `cols`, `dt` and `data`.
//!
//! This is a small reader of the part of FileStorage YAML that calibrations use: the
//! header, top-level `key: value` scalars, `!!opencv-matrix` maps (with `data` over
//! several lines), and block or flow sequences and nested maps, which are skipped. facecap
//! adds `image_width` and `image_height` (as OpenCV's `calibration` sample writes them);
//! `imageSize: [w, h]` is read too.

use nalgebra::{DMatrix, Matrix3, Matrix3x4, Matrix4, Vector3};

use super::{CalibFileError, CalibrationFile, num};
use crate::camera::{Camera, Distortion, Intrinsics};
use crate::rectify::Rectification;
use crate::rig::{ImageSize, StereoRig};

/// A value of a top-level key.
#[derive(Debug, Clone, PartialEq)]
pub enum YamlValue {
    /// An `!!opencv-matrix` (data in row-major order).
    Matrix {
        rows: usize,
        cols: usize,
        dt: String,
        data: Vec<f64>,
    },
    /// A plain scalar, as written.
    Scalar(String),
    /// A sequence of scalars (block `- item` lines or a flow `[a, b]`).
    Seq(Vec<String>),
    /// Anything else (a nested map), kept as raw text.
    Other(String),
}

/// A parsed FileStorage YAML document: its top-level keys in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct YamlDoc {
    pub entries: Vec<(String, YamlValue, usize)>,
}

fn indent_of(line: &str) -> usize {
    line.len() - line.trim_start().len()
}

fn strip_comment(line: &str) -> &str {
    // '#' starts a comment outside quotes; calibration files do not quote '#'.
    match line.find(" #") {
        Some(i) => &line[..i],
        None if line.trim_start().starts_with('#') => "",
        None => line,
    }
}

fn parse_number(s: &str) -> Option<f64> {
    let t = s.trim();
    match t {
        ".Nan" | ".nan" | ".NaN" => Some(f64::NAN),
        ".Inf" | ".inf" | "+.Inf" => Some(f64::INFINITY),
        "-.Inf" | "-.inf" => Some(f64::NEG_INFINITY),
        _ => t.parse::<f64>().ok(),
    }
}

impl YamlDoc {
    /// Parses the text of a FileStorage YAML file.
    pub fn parse(text: &str) -> Result<Self, CalibFileError> {
        let lines: Vec<&str> = text.lines().collect();
        let first = lines.iter().position(|l| !l.trim().is_empty());
        match first {
            Some(i) if lines[i].trim().starts_with("%YAML") => {}
            _ => return Err(CalibFileError::NotYaml),
        }
        let mut doc = YamlDoc::default();
        let mut i = first.unwrap() + 1;
        while i < lines.len() {
            let line_no = i + 1;
            let line = strip_comment(lines[i]);
            let t = line.trim();
            if t.is_empty() || t == "---" || t == "..." || t.starts_with('%') {
                i += 1;
                continue;
            }
            if indent_of(line) != 0 {
                return Err(CalibFileError::Syntax {
                    line: line_no,
                    message: format!("unexpected indented line '{t}'"),
                });
            }
            let Some((key, rest)) = t.split_once(':') else {
                return Err(CalibFileError::Syntax {
                    line: line_no,
                    message: format!("expected 'key: value', found '{t}'"),
                });
            };
            let key = key.trim().to_string();
            let rest = rest.trim();
            // The block under this key: following lines indented or starting with '-'.
            let mut j = i + 1;
            while j < lines.len() {
                let l = strip_comment(lines[j]);
                if l.trim().is_empty() {
                    j += 1;
                    continue;
                }
                if indent_of(l) > 0
                    || l.trim_start().starts_with('-') && !l.trim().starts_with("---")
                {
                    j += 1;
                } else {
                    break;
                }
            }
            let block: Vec<(usize, &str)> = (i + 1..j)
                .map(|k| (k + 1, strip_comment(lines[k])))
                .collect();
            let value = if rest.starts_with("!!opencv-matrix") {
                Self::parse_matrix(&key, line_no, &block)?
            } else if rest.is_empty() {
                let items: Vec<&str> = block
                    .iter()
                    .map(|(_, l)| l.trim())
                    .filter(|l| !l.is_empty())
                    .collect();
                if !items.is_empty() && items.iter().all(|l| l.starts_with('-')) {
                    YamlValue::Seq(
                        items
                            .iter()
                            .map(|l| l[1..].trim().trim_matches('"').to_string())
                            .collect(),
                    )
                } else {
                    YamlValue::Other(items.join("\n"))
                }
            } else if rest.starts_with('[') {
                let mut s = rest.to_string();
                for (_, l) in &block {
                    s.push(' ');
                    s.push_str(l.trim());
                }
                let inner = s.trim().trim_start_matches('[').trim_end_matches(']');
                YamlValue::Seq(
                    inner
                        .split(',')
                        .map(|v| v.trim().trim_matches('"').to_string())
                        .filter(|v| !v.is_empty())
                        .collect(),
                )
            } else if rest.starts_with('{') || rest.starts_with("!!") {
                YamlValue::Other(rest.to_string())
            } else {
                YamlValue::Scalar(rest.trim_matches('"').to_string())
            };
            if let Some((_, _, first)) = doc.entries.iter().find(|(k, _, _)| *k == key) {
                return Err(CalibFileError::Syntax {
                    line: line_no,
                    message: format!("key '{key}' appears twice (first on line {first})"),
                });
            }
            doc.entries.push((key, value, line_no));
            i = j;
        }
        Ok(doc)
    }

    fn parse_matrix(
        key: &str,
        line_no: usize,
        block: &[(usize, &str)],
    ) -> Result<YamlValue, CalibFileError> {
        let mut rows = None;
        let mut cols = None;
        let mut dt = None;
        let mut data: Option<Vec<f64>> = None;
        let mut seen: Vec<&str> = Vec::new();
        let mut k = 0;
        while k < block.len() {
            let (ln, l) = block[k];
            let t = l.trim();
            k += 1;
            if t.is_empty() {
                continue;
            }
            let Some((field, v)) = t.split_once(':') else {
                return Err(CalibFileError::Syntax {
                    line: ln,
                    message: format!(
                        "key '{key}': expected 'field: value' in the matrix, found '{t}'"
                    ),
                });
            };
            let v = v.trim();
            let field_name = field.trim();
            if seen.contains(&field_name) {
                return Err(CalibFileError::Syntax {
                    line: ln,
                    message: format!("key '{key}': field '{field_name}' appears twice"),
                });
            }
            seen.push(field_name);
            match field_name {
                "rows" | "cols" => {
                    let n = v.parse::<usize>().map_err(|_| CalibFileError::NotANumber {
                        key: format!("{key}.{}", field.trim()),
                        section: None,
                        value: v.to_string(),
                        line: ln,
                    })?;
                    if field.trim() == "rows" {
                        rows = Some(n)
                    } else {
                        cols = Some(n)
                    }
                }
                "dt" => {
                    // OpenCV's element type codes: u8, i8, u16, i16, i32, f32, f64.
                    let d = v.trim_matches('"');
                    if !matches!(d, "u" | "c" | "w" | "s" | "i" | "f" | "d") {
                        return Err(CalibFileError::Syntax {
                            line: ln,
                            message: format!(
                                "key '{key}': dt '{d}' is not an OpenCV element type (u, c, w, s, i, f or d)"
                            ),
                        });
                    }
                    dt = Some(d.to_string())
                }
                "data" => {
                    let mut s = v.to_string();
                    while !s.contains(']') && k < block.len() {
                        s.push(' ');
                        s.push_str(block[k].1.trim());
                        k += 1;
                    }
                    let inner = s.trim();
                    let Some(inner) = inner.strip_prefix('[').and_then(|x| x.strip_suffix(']'))
                    else {
                        return Err(CalibFileError::Syntax {
                            line: ln,
                            message: format!("key '{key}': data must be '[ ... ]'"),
                        });
                    };
                    let mut vals = Vec::new();
                    for tok in inner.split(',').map(str::trim).filter(|t| !t.is_empty()) {
                        vals.push(parse_number(tok).ok_or_else(|| CalibFileError::NotANumber {
                            key: key.to_string(),
                            section: None,
                            value: tok.to_string(),
                            line: ln,
                        })?);
                    }
                    data = Some(vals);
                }
                other => {
                    return Err(CalibFileError::Syntax {
                        line: ln,
                        message: format!(
                            "key '{key}': unknown matrix field '{other}' (an !!opencv-matrix has rows, cols, dt and data)"
                        ),
                    });
                }
            }
        }
        let missing = |f: &str| CalibFileError::MissingKey {
            key: format!("{key}.{f}"),
            section: None,
        };
        let rows = rows.ok_or_else(|| missing("rows"))?;
        let cols = cols.ok_or_else(|| missing("cols"))?;
        let dt = dt.ok_or_else(|| missing("dt"))?;
        let data = data.ok_or_else(|| missing("data"))?;
        if data.len() != rows * cols {
            return Err(CalibFileError::Syntax {
                line: line_no,
                message: format!(
                    "key '{key}': {rows}x{cols} matrix with {} numbers in data",
                    data.len()
                ),
            });
        }
        Ok(YamlValue::Matrix {
            rows,
            cols,
            dt,
            data,
        })
    }

    /// The value of a top-level key.
    pub fn get(&self, key: &str) -> Option<&YamlValue> {
        self.entries
            .iter()
            .find(|(k, _, _)| k == key)
            .map(|(_, v, _)| v)
    }

    fn line_of(&self, key: &str) -> usize {
        self.entries
            .iter()
            .find(|(k, _, _)| k == key)
            .map_or(0, |e| e.2)
    }

    /// The matrix of a key, checked to be `rows x cols`; `Ok(None)` if the key is absent.
    pub fn matrix_opt(
        &self,
        key: &str,
        rows: usize,
        cols: usize,
    ) -> Result<Option<DMatrix<f64>>, CalibFileError> {
        match self.get(key) {
            None => Ok(None),
            Some(YamlValue::Matrix {
                rows: r,
                cols: c,
                data,
                ..
            }) => {
                if (*r, *c) != (rows, cols) {
                    return Err(CalibFileError::MatrixSize {
                        key: key.into(),
                        expected: format!("{rows}x{cols}"),
                        found: format!("{r}x{c}"),
                    });
                }
                if let Some(v) = data.iter().find(|v| !v.is_finite()) {
                    return Err(CalibFileError::NotANumber {
                        key: key.into(),
                        section: None,
                        value: v.to_string(),
                        line: self.line_of(key),
                    });
                }
                Ok(Some(DMatrix::from_row_slice(rows, cols, data)))
            }
            Some(_) => Err(CalibFileError::BadValue {
                key: key.into(),
                message: "expected an !!opencv-matrix".into(),
            }),
        }
    }

    /// A required matrix (see [`YamlDoc::matrix_opt`]).
    pub fn matrix(
        &self,
        key: &str,
        rows: usize,
        cols: usize,
    ) -> Result<DMatrix<f64>, CalibFileError> {
        self.matrix_opt(key, rows, cols)?
            .ok_or_else(|| CalibFileError::MissingKey {
                key: key.into(),
                section: None,
            })
    }

    /// A distortion vector (1xN or Nx1 with N of 4, 5, 8, 12 or 14; coefficients past
    /// the fifth must be zero).
    pub fn distortion(&self, key: &str) -> Result<Distortion, CalibFileError> {
        let Some(v) = self.get(key) else {
            return Err(CalibFileError::MissingKey {
                key: key.into(),
                section: None,
            });
        };
        let YamlValue::Matrix { rows, cols, .. } = v else {
            return Err(CalibFileError::BadValue {
                key: key.into(),
                message: "expected an !!opencv-matrix".into(),
            });
        };
        let n = rows * cols;
        if rows.min(cols) != &1 || ![4, 5, 8, 12, 14].contains(&n) {
            return Err(CalibFileError::MatrixSize {
                key: key.into(),
                expected: "1x4, 1x5 (or 1x8, 1x12, 1x14 with zeros past the fifth)".into(),
                found: format!("{rows}x{cols}"),
            });
        }
        let m = self.matrix(key, *rows, *cols)?;
        let d: Vec<f64> = m.iter().copied().collect();
        if d.iter().skip(5).any(|&x| x != 0.0) {
            return Err(CalibFileError::BadValue {
                key: key.into(),
                message:
                    "rational or thin-prism distortion (coefficients past k3) is not supported"
                        .into(),
            });
        }
        Ok(Distortion::from_array([
            d[0],
            d[1],
            d[2],
            d[3],
            d.get(4).copied().unwrap_or(0.0),
        ]))
    }

    fn scalar_u32(&self, key: &str) -> Result<Option<u32>, CalibFileError> {
        match self.get(key) {
            None => Ok(None),
            Some(YamlValue::Scalar(s)) => {
                s.parse::<u32>()
                    .map(Some)
                    .map_err(|_| CalibFileError::NotANumber {
                        key: key.into(),
                        section: None,
                        value: s.clone(),
                        line: self.line_of(key),
                    })
            }
            Some(_) => Err(CalibFileError::BadValue {
                key: key.into(),
                message: "expected a whole number".into(),
            }),
        }
    }
}

/// An OpenCV stereo calibration: the intrinsics always, the rest where the file has it.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenCvCalibration {
    pub m1: Matrix3<f64>,
    pub d1: Distortion,
    pub m2: Matrix3<f64>,
    pub d2: Distortion,
    pub r: Option<Matrix3<f64>>,
    pub t: Option<Vector3<f64>>,
    pub r1: Option<Matrix3<f64>>,
    pub r2: Option<Matrix3<f64>>,
    pub p1: Option<Matrix3x4<f64>>,
    pub p2: Option<Matrix3x4<f64>>,
    pub q: Option<Matrix4<f64>>,
    pub image_size: Option<ImageSize>,
}

impl OpenCvCalibration {
    /// Parses the text of a FileStorage YAML calibration. `M1 D1 M2 D2` are required.
    pub fn parse(text: &str) -> Result<Self, CalibFileError> {
        let doc = YamlDoc::parse(text)?;
        let m3 = |k: &str| -> Result<Option<Matrix3<f64>>, CalibFileError> {
            Ok(doc
                .matrix_opt(k, 3, 3)?
                .map(|m| Matrix3::from_iterator(m.iter().copied())))
        };
        let req = |k: &str, m: Option<Matrix3<f64>>| {
            m.ok_or_else(|| CalibFileError::MissingKey {
                key: k.into(),
                section: None,
            })
        };
        let p = |k: &str| -> Result<Option<Matrix3x4<f64>>, CalibFileError> {
            Ok(doc
                .matrix_opt(k, 3, 4)?
                .map(|m| Matrix3x4::from_iterator(m.iter().copied())))
        };
        let t = match doc.get("T") {
            Some(YamlValue::Matrix { rows: 1, .. }) => doc.matrix_opt("T", 1, 3)?,
            _ => doc.matrix_opt("T", 3, 1)?,
        }
        .map(|m| Vector3::new(m[0], m[1], m[2]));
        let mut image_size = match (
            doc.scalar_u32("image_width")?,
            doc.scalar_u32("image_height")?,
        ) {
            (Some(w), Some(h)) => Some(ImageSize::new(w, h)),
            (Some(_), None) => {
                return Err(CalibFileError::MissingKey {
                    key: "image_height".into(),
                    section: None,
                });
            }
            (None, Some(_)) => {
                return Err(CalibFileError::MissingKey {
                    key: "image_width".into(),
                    section: None,
                });
            }
            (None, None) => None,
        };
        if image_size.is_none()
            && let Some(YamlValue::Seq(v)) = doc.get("imageSize")
        {
            let n: Vec<Option<u32>> = v.iter().map(|s| s.parse().ok()).collect();
            match n.as_slice() {
                [Some(w), Some(h)] => image_size = Some(ImageSize::new(*w, *h)),
                _ => {
                    return Err(CalibFileError::BadValue {
                        key: "imageSize".into(),
                        message: "expected [width, height]".into(),
                    });
                }
            }
        }
        let q = doc
            .matrix_opt("Q", 4, 4)?
            .map(|m| Matrix4::from_iterator(m.iter().copied()));
        Ok(OpenCvCalibration {
            m1: req("M1", m3("M1")?)?,
            d1: doc.distortion("D1")?,
            m2: req("M2", m3("M2")?)?,
            d2: doc.distortion("D2")?,
            r: m3("R")?,
            t,
            r1: m3("R1")?,
            r2: m3("R2")?,
            p1: p("P1")?,
            p2: p("P2")?,
            q,
            image_size,
        })
    }

    /// The left camera (M1, D1).
    pub fn left_camera(&self) -> Camera {
        Camera::new(Intrinsics::from_matrix(&self.m1), self.d1)
    }

    /// The right camera (M2, D2).
    pub fn right_camera(&self) -> Camera {
        Camera::new(Intrinsics::from_matrix(&self.m2), self.d2)
    }

    /// The rig; needs `R`, `T` and the image size.
    pub fn to_rig(&self) -> Result<StereoRig, CalibFileError> {
        let miss = |k: &str| CalibFileError::MissingKey {
            key: k.into(),
            section: None,
        };
        let rig = StereoRig {
            left: self.left_camera(),
            right: self.right_camera(),
            rotation: self.r.ok_or_else(|| miss("R"))?,
            translation: self.t.ok_or_else(|| miss("T"))?,
            image_size: self.image_size.ok_or_else(|| miss("image_width"))?,
        };
        rig.validate()?;
        Ok(rig)
    }

    /// The rig and, when `R1 R2 P1 P2` are all present, the rectification.
    pub fn to_calibration(&self) -> Result<CalibrationFile, CalibFileError> {
        let rig = self.to_rig()?;
        let rectification = match (self.r1, self.r2, self.p1, self.p2) {
            (Some(r1), Some(r2), Some(p1), Some(p2)) => Some(
                Rectification::from_matrices(r1, r2, p1, p2, rig.image_size).map_err(|e| {
                    CalibFileError::BadValue {
                        key: "P2".into(),
                        message: e.to_string(),
                    }
                })?,
            ),
            _ => None,
        };
        Ok(CalibrationFile { rig, rectification })
    }

    /// The calibration of a rig and (optionally) its rectification.
    pub fn from_rig(rig: &StereoRig, rect: Option<&Rectification>) -> Self {
        OpenCvCalibration {
            m1: rig.left.k(),
            d1: rig.left.distortion,
            m2: rig.right.k(),
            d2: rig.right.distortion,
            r: Some(rig.rotation),
            t: Some(rig.translation),
            r1: rect.map(|r| r.r1),
            r2: rect.map(|r| r.r2),
            p1: rect.map(|r| r.p1),
            p2: rect.map(|r| r.p2),
            q: rect.map(|r| r.q),
            image_size: Some(rig.image_size),
        }
    }
}

fn write_matrix(
    s: &mut String,
    key: &str,
    rows: usize,
    cols: usize,
    data: impl Iterator<Item = f64>,
) {
    use std::fmt::Write;
    let vals: Vec<String> = data.map(num).collect();
    let _ = writeln!(
        s,
        "{key}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d"
    );
    let mut line = String::from("   data: [ ");
    let mut out = String::new();
    for (i, v) in vals.iter().enumerate() {
        let piece = if i + 1 < vals.len() {
            format!("{v}, ")
        } else {
            format!("{v} ]")
        };
        if line.len() + piece.len() > 78 {
            out.push_str(line.trim_end());
            out.push('\n');
            line = String::from("       ");
        }
        line.push_str(&piece);
    }
    if vals.is_empty() {
        line.push(']');
    }
    out.push_str(&line);
    let _ = writeln!(s, "{out}");
}

fn row_major<const R: usize, const C: usize>(
    m: &nalgebra::SMatrix<f64, R, C>,
) -> impl Iterator<Item = f64> + '_ {
    (0..R).flat_map(move |r| (0..C).map(move |c| m[(r, c)]))
}

impl std::fmt::Display for OpenCvCalibration {
    /// The FileStorage YAML text (`%YAML:1.0`, sizes, then M1 D1 M2 D2 R T R1 R2 P1 P2 Q).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut s = String::from("%YAML:1.0\n---\n");
        if let Some(sz) = self.image_size {
            s.push_str(&format!(
                "image_width: {}\nimage_height: {}\n",
                sz.width, sz.height
            ));
        }
        write_matrix(&mut s, "M1", 3, 3, row_major(&self.m1));
        write_matrix(&mut s, "D1", 1, 5, self.d1.to_array().into_iter());
        write_matrix(&mut s, "M2", 3, 3, row_major(&self.m2));
        write_matrix(&mut s, "D2", 1, 5, self.d2.to_array().into_iter());
        if let Some(r) = &self.r {
            write_matrix(&mut s, "R", 3, 3, row_major(r));
        }
        if let Some(t) = &self.t {
            write_matrix(&mut s, "T", 3, 1, t.iter().copied());
        }
        for (k, m) in [("R1", &self.r1), ("R2", &self.r2)] {
            if let Some(m) = m {
                write_matrix(&mut s, k, 3, 3, row_major(m));
            }
        }
        for (k, m) in [("P1", &self.p1), ("P2", &self.p2)] {
            if let Some(m) = m {
                write_matrix(&mut s, k, 3, 4, row_major(m));
            }
        }
        if let Some(q) = &self.q {
            write_matrix(&mut s, "Q", 4, 4, row_major(q));
        }
        f.write_str(&s)
    }
}

#[cfg(test)]
#[allow(clippy::excessive_precision)] // the values exactly as the files write them
mod tests {
    use super::*;

    fn shared_data() -> std::path::PathBuf {
        facecap_core::shared::data_dir()
    }

    #[test]
    fn reads_opencv_sample_intrinsics() {
        let p = shared_data().join("opencv-stereo/intrinsics.yml");
        let Ok(text) = std::fs::read_to_string(&p) else {
            eprintln!(
                "skipping: {} is missing (set FACECAP_SHARED to the shared data folder)",
                p.display()
            );
            return;
        };
        let c = OpenCvCalibration::parse(&text).unwrap();
        assert_eq!(c.m1[(0, 0)], 5.3480326845051309e+02);
        assert_eq!(c.m1[(0, 2)], 3.3568643204394891e+02);
        assert_eq!(c.m1[(1, 2)], 2.4066183054066337e+02);
        assert_eq!(c.m2[(0, 2)], 3.3455744527912015e+02);
        assert_eq!(c.m1[(2, 2)], 1.0);
        assert_eq!(c.m1[(1, 0)], 0.0);
        assert_eq!(c.d1.k1, 2.9589439552724328e-01);
        assert_eq!(c.d1.k2, -1.0354662043042675e+00);
        assert_eq!(c.d2.k1, -1.6916358306948096e-01);
        assert!(c.r.is_none() && c.t.is_none());
        let e = c.to_rig().unwrap_err().to_string();
        assert!(e.contains("'R'"), "{e}");
        // calibration.yml is an image list: no intrinsics.
        if let Ok(t) = std::fs::read_to_string(shared_data().join("opencv-stereo/calibration.yml"))
        {
            let e = OpenCvCalibration::parse(&t).unwrap_err().to_string();
            assert!(e.contains("'M1'"), "{e}");
            let doc = YamlDoc::parse(&t).unwrap();
            assert!(matches!(doc.get("images"), Some(YamlValue::Seq(v)) if v.len() == 13));
        }
        // The single-camera file of OpenCV's calibration sample parses too.
        if let Ok(t) =
            std::fs::read_to_string(shared_data().join("opencv-stereo/left_intrinsics.yml"))
        {
            let doc = YamlDoc::parse(&t).unwrap();
            let k = doc.matrix("camera_matrix", 3, 3).unwrap();
            assert_eq!(k[(0, 0)], 5.3591573396163199e+02);
            assert_eq!(
                doc.distortion("distortion_coefficients").unwrap().k3,
                2.3839153080878486e-01
            );
            assert!(doc.matrix("extrinsic_parameters", 13, 6).is_ok());
        }
    }

    const SMALL: &str = "%YAML:1.0\n---\nM1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\nD1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\nM2: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\nD2: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ 0.1, 0., 0., 0. ]\n";

    /// What was accepted silently: an unknown element type, a field of a matrix twice or
    /// unknown, a key twice.
    #[test]
    fn layout_errors_name_what_is_wrong() {
        let cases = [
            (
                SMALL.replacen("dt: d", "dt: zz", 1),
                "dt 'zz' is not an OpenCV element type",
            ),
            (
                SMALL.replacen("dt: d", "dt: d\n   rows: 3", 1),
                "field 'rows' appears twice",
            ),
            (
                SMALL.replacen("dt: d", "dt: d\n   dtype: d", 1),
                "unknown matrix field 'dtype'",
            ),
            (format!("{SMALL}M1: 3\n"), "key 'M1' appears twice"),
        ];
        for (text, want) in &cases {
            let e = YamlDoc::parse(text).unwrap_err().to_string();
            assert!(e.contains(want), "{want}: {e}");
        }
        // Data of the wrong type where a matrix is needed.
        let doc = YamlDoc::parse(
            &SMALL
                .replacen("M2: !!opencv-matrix", "M3: !!opencv-matrix", 1)
                .replace("%YAML:1.0\n---\n", "%YAML:1.0\n---\nM2: 5\n"),
        )
        .unwrap();
        let e = doc.matrix("M2", 3, 3).unwrap_err().to_string();
        assert!(e.contains("expected an !!opencv-matrix"), "{e}");
    }

    #[test]
    fn errors_name_the_key() {
        assert!(OpenCvCalibration::parse(SMALL).is_ok());
        let e = OpenCvCalibration::parse(&SMALL.replace("M2:", "MM:"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("'M2'"), "{e}");
        let e = OpenCvCalibration::parse(&SMALL.replacen("rows: 3", "rows: 2", 1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("M1"), "{e}");
        let bad = SMALL.replacen(
            "data: [ 500., 0., 320., 0.,",
            "data: [ 500., 0., abc, 0.,",
            1,
        );
        let e = OpenCvCalibration::parse(&bad).unwrap_err().to_string();
        assert!(e.contains("'M1'") && e.contains("abc"), "{e}");
        let with_r = format!(
            "{SMALL}R: !!opencv-matrix\n   rows: 2\n   cols: 2\n   dt: d\n   data: [ 1., 0., 0., 1. ]\n"
        );
        let e = OpenCvCalibration::parse(&with_r).unwrap_err().to_string();
        assert!(
            e.contains("'R'") && e.contains("3x3") && e.contains("2x2"),
            "{e}"
        );
        assert!(matches!(
            OpenCvCalibration::parse("M1: 3"),
            Err(CalibFileError::NotYaml)
        ));
        let e = OpenCvCalibration::parse(
            &SMALL
                .replace("cols: 4", "cols: 3")
                .replace("[ 0.1, 0., 0., 0. ]", "[ 0.1, 0., 0. ]"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("'D2'"), "{e}");
    }

    #[test]
    fn write_read_is_exact() {
        let rig = crate::synthetic::unrectified_rig();
        let rect = Rectification::compute(&rig, &Default::default()).unwrap();
        let c = OpenCvCalibration::from_rig(&rig, Some(&rect));
        let text = c.to_string();
        assert!(text.starts_with("%YAML:1.0\n"));
        let back = OpenCvCalibration::parse(&text).unwrap();
        assert_eq!(back, c);
        let cal = back.to_calibration().unwrap();
        assert_eq!(cal.rig, rig);
        assert_eq!(cal.rectification.unwrap().p2, rect.p2);
    }
}
