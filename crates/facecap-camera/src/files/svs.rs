//! Videre Small Vision System (SVS) stereo parameter files (`.ini`).
//!
//! ```text
//! # SVS Engine v 4.0 Stereo Camera Parameter File
//! [image]
//! have_rect 1
//! [stereo]
//! frame 1.0
//! [external]
//! Tx -89.0        (mm)
//! Ty 0.0
//! Tz 0.0
//! Rx 0.0          (radians)
//! Ry 0.0
//! Rz 0.0
//! [left camera]
//! pwidth 640
//! pheight 480
//! dpx 0.006
//! dpy 0.006
//! sx 1.0
//! Cx 320.0
//! Cy 240.0
//! f 700.0
//! fy 700.0
//! alpha 0.0
//! kappa1 0.0      kappa2 kappa3 tau1 tau2 likewise, one per line
//! proj            then 3 rows of 4 numbers
//! rect            then 3 rows of 3 numbers
//! [right camera]
//! ...
//! [global]
//! GTx 0.0 ...
//! ```
//!
//! # Conventions (facecap's reading; SVS's own documentation is thin here)
//! * Section names are matched case-insensitively, as are keys. `#` starts a comment.
//! * `[external]` is the motion from the left camera's frame to the right camera's, as
//!   OpenCV's and Bouguet's stereo calibration give it: `X_right = R X_left + T` with
//!   `T = (Tx, Ty, Tz)` in millimetres and `R` the rotation of the **Rodrigues vector**
//!   `(Rx, Ry, Rz)` (axis times angle, radians; SVS's calibration derives from Bouguet's
//!   toolbox, which uses Rodrigues vectors). For the usual rig `Tx` is minus the baseline.
//! * `f` is fx and `fy` fy in pixels (`fy` defaults to `f` when absent); `Cx Cy` the
//!   principal point; `alpha` the skew coefficient (`K[0][1] = alpha * f`, Bouguet's
//!   `alpha_c`); `kappa1 kappa2 kappa3` are k1 k2 k3 and `tau1 tau2` are p1 p2 of
//!   [`Distortion`]; absent distortion and skew keys are zero.
//! * `proj` and `rect` are the rectified projection P1/P2 and the rectifying rotation
//!   R1/R2 (from the camera frame to the rectified frame), read when `have_rect` is 1.
//!   The baseline is `-P2[0][3] / P2[0][0]`.
//! * `dpx dpy sx`, `[stereo]` and `[global]` are written with neutral values and ignored
//!   on reading.
//!
//! Writing then reading gives the same rig: every number is written in its shortest
//! round-trip form; only R passes through its Rodrigues vector (equal to about 1e-16).

use nalgebra::{Matrix3, Matrix3x4, Vector3};

use super::{CalibFileError, CalibrationFile, num};
use crate::camera::{Camera, Distortion, Intrinsics, rodrigues, rodrigues_inverse};
use crate::rectify::Rectification;
use crate::rig::{ImageSize, StereoRig};

#[derive(Debug)]
struct Entry {
    key: String,
    values: Vec<(String, usize)>,
    line: usize,
}

#[derive(Debug)]
struct Section {
    name: String,
    entries: Vec<Entry>,
}

/// The sections of an SVS file and the keys facecap reads or writes in each; anything
/// else (a misspelt key, a second `[left camera]`) is an error rather than a silent
/// default. `[stereo]` and `[global]` are written with neutral values and ignored, so any
/// key goes there.
const CAMERA_SECTION_KEYS: [&str; 17] = [
    "pwidth", "pheight", "dpx", "dpy", "sx", "Cx", "Cy", "f", "fy", "alpha", "kappa1", "kappa2",
    "kappa3", "tau1", "tau2", "proj", "rect",
];

fn known_keys(section: &str) -> Option<&'static [&'static str]> {
    match section {
        "image" => Some(&["have_rect"]),
        "external" => Some(&["Tx", "Ty", "Tz", "Rx", "Ry", "Rz"]),
        "left camera" | "right camera" => Some(&CAMERA_SECTION_KEYS),
        _ => None,
    }
}

/// Checks the sections and keys: each section once, each key once, and only the keys
/// of [`known_keys`] in the sections facecap reads.
fn check_layout(sections: &[(Section, usize)]) -> Result<(), CalibFileError> {
    for (i, (sec, line)) in sections.iter().enumerate() {
        if let Some((_, first)) = sections[..i].iter().find(|(s, _)| s.name == sec.name) {
            return Err(CalibFileError::Syntax {
                line: *line,
                message: format!(
                    "section [{}] appears twice (first on line {first})",
                    sec.name
                ),
            });
        }
        if !matches!(
            sec.name.as_str(),
            "image" | "stereo" | "external" | "left camera" | "right camera" | "global"
        ) {
            return Err(CalibFileError::Syntax {
                line: *line,
                message: format!(
                    "unknown section [{}] (an SVS file has [image], [stereo], [external], [left camera], [right camera], [global])",
                    sec.name
                ),
            });
        }
        for (k, e) in sec.entries.iter().enumerate() {
            if let Some(first) = sec.entries[..k]
                .iter()
                .find(|o| o.key.eq_ignore_ascii_case(&e.key))
            {
                return Err(CalibFileError::Syntax {
                    line: e.line,
                    message: format!(
                        "key '{}' appears twice in [{}] (first on line {})",
                        e.key, sec.name, first.line
                    ),
                });
            }
            if let Some(known) = known_keys(&sec.name)
                && !known.iter().any(|k| k.eq_ignore_ascii_case(&e.key))
            {
                return Err(CalibFileError::Syntax {
                    line: e.line,
                    message: format!(
                        "unknown key '{}' in [{}] (known: {})",
                        e.key,
                        sec.name,
                        known.join(", ")
                    ),
                });
            }
        }
    }
    Ok(())
}

fn normalise_name(s: &str) -> String {
    s.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_ascii_lowercase()
}

fn tokenize(text: &str) -> Result<Vec<Section>, CalibFileError> {
    let first = text
        .lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("")
        .trim_start();
    if !first.to_ascii_lowercase().starts_with("# svs engine v") {
        return Err(CalibFileError::NotSvs);
    }
    let mut sections: Vec<Section> = Vec::new();
    let mut header_lines: Vec<usize> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        if let Some(rest) = line.strip_prefix('[') {
            let Some(name) = rest.strip_suffix(']') else {
                return Err(CalibFileError::Syntax {
                    line: line_no,
                    message: format!("section header '{line}' has no closing ']'"),
                });
            };
            sections.push(Section {
                name: normalise_name(name),
                entries: Vec::new(),
            });
            header_lines.push(line_no);
            continue;
        }
        let Some(section) = sections.last_mut() else {
            return Err(CalibFileError::Syntax {
                line: line_no,
                message: format!("'{line}' before the first [section]"),
            });
        };
        let mut tokens = line.split_whitespace();
        let first = tokens.next().expect("non-empty line");
        let is_number = first.parse::<f64>().is_ok();
        if is_number {
            // A continuation row (of proj or rect).
            let Some(entry) = section.entries.last_mut() else {
                return Err(CalibFileError::Syntax {
                    line: line_no,
                    message: format!("numbers '{line}' without a key"),
                });
            };
            entry
                .values
                .extend(line.split_whitespace().map(|t| (t.to_string(), line_no)));
        } else {
            section.entries.push(Entry {
                key: first.to_string(),
                values: tokens.map(|t| (t.to_string(), line_no)).collect(),
                line: line_no,
            });
        }
    }
    let with_lines: Vec<(Section, usize)> = sections.into_iter().zip(header_lines).collect();
    check_layout(&with_lines)?;
    Ok(with_lines.into_iter().map(|(s, _)| s).collect())
}

struct Doc {
    sections: Vec<Section>,
}

impl Doc {
    fn section(&self, name: &str) -> Option<&Section> {
        self.sections.iter().find(|s| s.name == name)
    }

    fn entry(&self, section: &str, key: &str) -> Option<&Entry> {
        self.section(section)?
            .entries
            .iter()
            .find(|e| e.key.eq_ignore_ascii_case(key))
    }

    fn missing(section: &str, key: &str) -> CalibFileError {
        CalibFileError::MissingKey {
            key: key.to_string(),
            section: Some(section.to_string()),
        }
    }

    fn numbers(
        &self,
        section: &str,
        key: &str,
        count: usize,
    ) -> Result<Option<Vec<f64>>, CalibFileError> {
        let Some(e) = self.entry(section, key) else {
            return Ok(None);
        };
        if e.values.len() != count {
            return Err(if count == 1 {
                CalibFileError::Syntax {
                    line: e.line,
                    message: format!(
                        "key '{}' in section [{section}] needs one value, found {}",
                        e.key,
                        e.values.len()
                    ),
                }
            } else {
                CalibFileError::MatrixSize {
                    key: format!("[{section}] {}", e.key),
                    expected: format!("{count} numbers"),
                    found: format!("{} numbers", e.values.len()),
                }
            });
        }
        e.values
            .iter()
            .map(|(v, line)| {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| CalibFileError::NotANumber {
                        key: e.key.clone(),
                        section: Some(section.to_string()),
                        value: v.clone(),
                        line: *line,
                    })
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    fn num(&self, section: &str, key: &str) -> Result<f64, CalibFileError> {
        self.num_or(section, key, None)
    }

    fn num_or(
        &self,
        section: &str,
        key: &str,
        default: Option<f64>,
    ) -> Result<f64, CalibFileError> {
        match self.numbers(section, key, 1)? {
            Some(v) => Ok(v[0]),
            None => default.ok_or_else(|| Self::missing(section, key)),
        }
    }

    fn camera(&self, section: &str) -> Result<(Camera, ImageSize), CalibFileError> {
        if self.section(section).is_none() {
            return Err(CalibFileError::MissingKey {
                key: format!("[{section}]"),
                section: None,
            });
        }
        let size = |key: &str| -> Result<u32, CalibFileError> {
            let v = self.num(section, key)?;
            if v >= 1.0 && v.fract() == 0.0 && v <= u32::MAX as f64 {
                Ok(v as u32)
            } else {
                Err(CalibFileError::BadValue {
                    key: format!("[{section}] {key}"),
                    message: format!("{v} is not a positive whole number of pixels"),
                })
            }
        };
        let width = size("pwidth")?;
        let height = size("pheight")?;
        let f = self.num(section, "f")?;
        let fy = self.num_or(section, "fy", Some(f))?;
        let alpha = self.num_or(section, "alpha", Some(0.0))?;
        let intrinsics = Intrinsics {
            fx: f,
            fy,
            cx: self.num(section, "Cx")?,
            cy: self.num(section, "Cy")?,
            skew: alpha * f,
        };
        if !intrinsics.is_valid() {
            return Err(CalibFileError::BadValue {
                key: format!("[{section}] f"),
                message: "focal lengths must be positive".into(),
            });
        }
        let z = Some(0.0);
        let distortion = Distortion {
            k1: self.num_or(section, "kappa1", z)?,
            k2: self.num_or(section, "kappa2", z)?,
            k3: self.num_or(section, "kappa3", z)?,
            p1: self.num_or(section, "tau1", z)?,
            p2: self.num_or(section, "tau2", z)?,
        };
        Ok((
            Camera::new(intrinsics, distortion),
            ImageSize::new(width, height),
        ))
    }

    fn proj_rect(&self, section: &str) -> Result<(Matrix3x4<f64>, Matrix3<f64>), CalibFileError> {
        let p = self
            .numbers(section, "proj", 12)?
            .ok_or_else(|| Self::missing(section, "proj"))?;
        let r = self
            .numbers(section, "rect", 9)?
            .ok_or_else(|| Self::missing(section, "rect"))?;
        Ok((Matrix3x4::from_row_slice(&p), Matrix3::from_row_slice(&r)))
    }
}

/// Parses the text of an SVS parameter file.
pub fn parse(text: &str) -> Result<CalibrationFile, CalibFileError> {
    let doc = Doc {
        sections: tokenize(text)?,
    };
    let ext = "external";
    let t = Vector3::new(
        doc.num(ext, "Tx")?,
        doc.num(ext, "Ty")?,
        doc.num(ext, "Tz")?,
    );
    let om = Vector3::new(
        doc.num(ext, "Rx")?,
        doc.num(ext, "Ry")?,
        doc.num(ext, "Rz")?,
    );
    let (left, size_l) = doc.camera("left camera")?;
    let (right, size_r) = doc.camera("right camera")?;
    if size_l != size_r {
        return Err(CalibFileError::BadValue {
            key: "[right camera] pwidth/pheight".into(),
            message: format!(
                "the right image is {}x{}, the left {}x{}",
                size_r.width, size_r.height, size_l.width, size_l.height
            ),
        });
    }
    let rig = StereoRig {
        left,
        right,
        rotation: rodrigues(om),
        translation: t,
        image_size: size_l,
    };
    rig.validate()?;
    let have_rect = match doc.num_or("image", "have_rect", Some(0.0))? {
        0.0 => false,
        1.0 => true,
        v => {
            return Err(CalibFileError::BadValue {
                key: "[image] have_rect".into(),
                message: format!("{v} must be 0 or 1"),
            });
        }
    };
    let rectification = if have_rect {
        let (p1, r1) = doc.proj_rect("left camera")?;
        let (p2, r2) = doc.proj_rect("right camera")?;
        Some(
            Rectification::from_matrices(r1, r2, p1, p2, size_l).map_err(|e| {
                CalibFileError::BadValue {
                    key: "proj".into(),
                    message: e.to_string(),
                }
            })?,
        )
    } else {
        None
    };
    Ok(CalibrationFile { rig, rectification })
}

/// The keys of a camera section that [`to_string`] writes, in order.
const CAMERA_KEYS: [&str; 10] = [
    "Cx", "Cy", "f", "fy", "alpha", "kappa1", "kappa2", "kappa3", "tau1", "tau2",
];

/// `key value` lines, one for each key and its value.
fn write_keys(s: &mut String, keys: &[&str], values: &[f64]) {
    use std::fmt::Write;
    for (k, v) in keys.iter().zip(values) {
        let _ = writeln!(s, "{k} {}", num(*v));
    }
}

/// A `name` line, then the three rows of a matrix with `columns` columns, indented.
fn write_matrix(s: &mut String, name: &str, columns: usize, at: impl Fn(usize, usize) -> f64) {
    use std::fmt::Write;
    let _ = writeln!(s, "{name}");
    for row in 0..3 {
        let v: Vec<String> = (0..columns).map(|c| num(at(row, c))).collect();
        let _ = writeln!(s, "  {}", v.join(" "));
    }
}

/// The text of an SVS parameter file for a rig and (optionally) its rectification.
pub fn to_string(rig: &StereoRig, rect: Option<&Rectification>) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let om = rodrigues_inverse(&rig.rotation);
    let t = rig.translation;
    let _ = writeln!(s, "# SVS Engine v 4.0 Stereo Camera Parameter File");
    let _ = writeln!(
        s,
        "# written by facecap-stereo: [external] is X_right = R X_left + T, T in mm, R = Rodrigues(Rx, Ry, Rz)"
    );
    let _ = writeln!(s, "\n[image]\nhave_rect {}", u8::from(rect.is_some()));
    let _ = writeln!(s, "\n[stereo]\nframe 1.0");
    let _ = writeln!(s, "\n[external]");
    let external = [t.x, t.y, t.z, om.x, om.y, om.z];
    write_keys(&mut s, &["Tx", "Ty", "Tz", "Rx", "Ry", "Rz"], &external);
    for (name, cam, pr) in [
        ("left camera", &rig.left, rect.map(|r| (r.p1, r.r1))),
        ("right camera", &rig.right, rect.map(|r| (r.p2, r.r2))),
    ] {
        let i = &cam.intrinsics;
        let d = &cam.distortion;
        let _ = writeln!(s, "\n[{name}]");
        let _ = writeln!(
            s,
            "pwidth {}\npheight {}",
            rig.image_size.width, rig.image_size.height
        );
        let _ = writeln!(s, "dpx 0.006\ndpy 0.006\nsx 1.0");
        let values = [
            i.cx,
            i.cy,
            i.fx,
            i.fy,
            i.skew / i.fx,
            d.k1,
            d.k2,
            d.k3,
            d.p1,
            d.p2,
        ];
        write_keys(&mut s, &CAMERA_KEYS, &values);
        if let Some((p, r)) = pr {
            write_matrix(&mut s, "proj", 4, |row, c| p[(row, c)]);
            write_matrix(&mut s, "rect", 3, |row, c| r[(row, c)]);
        }
    }
    let _ = writeln!(s, "\n[global]");
    for k in ["GTx", "GTy", "GTz", "GRx", "GRy", "GRz"] {
        let _ = writeln!(s, "{k} 0.0");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = "# SVS Engine v 4.0 Stereo Camera Parameter File


[image]
have_rect 1

[stereo]
frame 1.0

[external]
Tx -89.306282
Ty 0.025221
Tz 0.431321
Rx -0.004633
Ry -0.009080
Rz 0.001122

[Left Camera]
pwidth 640
pheight 480
dpx 0.006000
dpy 0.006000
sx 1.000000
Cx 316.582870
Cy 238.498749
f 702.213623
fy 702.576355
alpha 0.000000
kappa1 -0.267010
kappa2 0.279863
kappa3 0.000000
tau1 0.000000
tau2 0.000000
proj
  7.150000e+02 0.000000e+00 3.224434e+02 0.000000e+00
  0.000000e+00 7.150000e+02 2.464839e+02 0.000000e+00
  0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00
rect
  1.000000e+00 0.000000e+00 0.000000e+00
  0.000000e+00 1.000000e+00 0.000000e+00
  0.000000e+00 0.000000e+00 1.000000e+00

[right camera]
pwidth 640
pheight 480
dpx 0.006000
dpy 0.006000
sx 1.000000
Cx 324.0
Cy 244.0
f 703.0
fy 703.5
alpha 0.000000
kappa1 -0.25
kappa2 0.2
kappa3 0.000000
tau1 0.001
tau2 -0.002
proj
  7.150000e+02 0.000000e+00 3.224434e+02 -6.386025e+04
  0.000000e+00 7.150000e+02 2.464839e+02 0.000000e+00
  0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00
rect
  1.000000e+00 0.000000e+00 0.000000e+00
  0.000000e+00 1.000000e+00 0.000000e+00
  0.000000e+00 0.000000e+00 1.000000e+00

[global]
GTx 0.000000
GTy 0.000000
GTz 0.000000
GRx 0.000000
GRy 0.000000
GRz 0.000000
";

    #[test]
    fn reads_an_svs_file() {
        let c = parse(EXAMPLE).unwrap();
        assert_eq!(
            c.rig.translation,
            Vector3::new(-89.306282, 0.025221, 0.431321)
        );
        assert_eq!(c.rig.left.intrinsics.fx, 702.213623);
        assert_eq!(c.rig.left.intrinsics.fy, 702.576355);
        assert_eq!(c.rig.right.distortion.p1, 0.001);
        assert_eq!(c.rig.right.distortion.p2, -0.002);
        assert_eq!(c.rig.image_size, ImageSize::new(640, 480));
        let r = c.rectification.unwrap();
        assert!((r.baseline() - 63860.25 / 715.0).abs() < 1e-9);
        let om = rodrigues_inverse(&c.rig.rotation);
        assert!((om - Vector3::new(-0.004633, -0.009080, 0.001122)).norm() < 1e-15);
    }

    #[test]
    fn errors_name_the_key() {
        let no_tx = EXAMPLE.replace("Tx -89.306282\n", "");
        let e = parse(&no_tx).unwrap_err().to_string();
        assert!(e.contains("'Tx'") && e.contains("[external]"), "{e}");

        let bad = EXAMPLE.replace("Cy 238.498749", "Cy 238.4x");
        let e = parse(&bad).unwrap_err().to_string();
        assert!(
            e.contains("'Cy'") && e.contains("238.4x") && e.contains("left camera"),
            "{e}"
        );

        let short = EXAMPLE.replacen(
            "  0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00\n",
            "",
            1,
        );
        let e = parse(&short).unwrap_err().to_string();
        assert!(e.contains("proj") && e.contains("12"), "{e}");

        let e = parse(&EXAMPLE.replace("# SVS Engine", "# Something")).unwrap_err();
        assert!(matches!(e, CalibFileError::NotSvs));

        let e = parse(&EXAMPLE.replace("[right camera]", "[rightcam]"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("right camera") || e.contains("rightcam"), "{e}");
    }

    /// What was accepted silently: misspelt keys, a section or key twice, `have_rect 7`,
    /// a focal length of 1e308, a rectification with a zero row.
    #[test]
    fn layout_and_sanity_errors_name_what_is_wrong() {
        let cases: [(String, &str); 7] = [
            (
                EXAMPLE.replacen("Cy ", "Cyy ", 1),
                "unknown key 'Cyy' in [left camera]",
            ),
            (
                EXAMPLE.replacen("Tx ", "Tz 0.0\nTx ", 1),
                "key 'Tz' appears twice in [external]",
            ),
            (
                format!("{EXAMPLE}\n[external]\nTx 1\n"),
                "section [external] appears twice",
            ),
            (
                EXAMPLE.replacen("[global]", "[globl]", 1),
                "unknown section [globl]",
            ),
            (
                EXAMPLE.replacen("have_rect 1", "have_rect 7", 1),
                "must be 0 or 1",
            ),
            (
                EXAMPLE.replacen("\nf ", "\nf 1e308\nfx_unused ", 1),
                "unknown key",
            ),
            (
                EXAMPLE.replacen("\nf ", "\nf 1e308\n#", 1),
                "over 1000 times the image",
            ),
        ];
        for (text, want) in &cases {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(want), "{want}: {e}");
        }
        // A rectifying rotation with a zero row.
        let i = EXAMPLE.find("rect\n").expect("a rect key");
        let row_end = i + 5 + EXAMPLE[i + 5..].find('\n').expect("a row");
        let zero = format!("{}rect\n 0 0 0{}", &EXAMPLE[..i], &EXAMPLE[row_end..]);
        let e = parse(&zero).unwrap_err().to_string();
        assert!(e.contains("not a rotation"), "{e}");
    }

    #[test]
    fn write_read_is_exact() {
        let c = parse(EXAMPLE).unwrap();
        let text = to_string(&c.rig, c.rectification.as_ref());
        let back = parse(&text).unwrap();
        assert_eq!(back.rig.left, c.rig.left);
        assert_eq!(back.rig.right, c.rig.right);
        assert_eq!(back.rig.translation, c.rig.translation);
        assert!((back.rig.rotation - c.rig.rotation).norm() < 1e-15);
        assert_eq!(back.rectification, c.rectification);
        // And a second round trip is bit-exact, rotation included.
        let again = parse(&to_string(&back.rig, back.rectification.as_ref())).unwrap();
        assert!((again.rig.rotation - back.rig.rotation).norm() < 1e-16);
    }
}
