//! Landmark schemes: what each index of a landmark set means.
//!
//! A [`Scheme`] names a set of landmarks (`imm-73`, `cootes-58`, ...), says how many
//! points it has, which two points normalise landmark errors, and which points make up
//! the eyes, brows, nose, lips and jaw. Tools that need to know "where the mouth is"
//! (the error measures, the puppet's mouth split, the synthetic face generator) ask the
//! scheme instead of hard-coding indices.
//!
//! # Left and right
//! Left and right are always the **subject's**: `right_eye` is the subject's right eye,
//! which in an unmirrored photograph of a face looking at the camera is on the image's
//! left (smaller x). This is the iBUG / 300-W naming (its points 36-41 are the "right
//! eye"). Pairs such as `mouth_corners` and `outer_eye_corners` are always written
//! `[right, left]`.
//!
//! # File format
//! A scheme is a TOML file:
//!
//! ```toml
//! # comments start with '#'
//! name = "my-scheme"            # required, non-empty
//! description = "what it is"    # optional
//! points = 6                    # required, > 0; every index is 0-based and < points
//! normalisation = [0, 3]        # required: two distinct points whose distance
//!                               # normalises errors (outer eye corners by convention)
//! names = ["right_eye_outer", "right_eye_top", "right_eye_inner",
//!          "left_eye_outer", "left_eye_top", "left_eye_inner"]
//!                               # optional: one unique, non-empty name per point
//!
//! [groups]                      # optional table of named index lists
//! right_eye = [0, 1, 2]
//! left_eye = [5, 4, 3]
//! outer_eye_corners = [0, 3]
//! ```
//!
//! Any other top-level key is an error (to catch typos). Group names are made of
//! lower-case ASCII letters, digits and `_`. Every group is non-empty, holds each index at
//! most once, and only indices below `points`. Closed outlines (eyes, lips) are listed in
//! order around the outline, starting anywhere, in either direction; open brow curves
//! and the jaw run from the subject's right to the subject's left.
//!
//! Groups with a meaning that facecap relies on (names in [`groups`]):
//!
//! | group | meaning | checked |
//! |---|---|---|
//! | `right_eye`, `left_eye` | eye outlines, in order | at least 3 points |
//! | `right_eyebrow`, `left_eyebrow` | brows (curve or outline) | |
//! | `nose` | nose points (outline, bridge, tip) | |
//! | `nose_tip` | the tip of the nose | |
//! | `outer_lips` | outer lip loop, in order ([`Scheme::mouth_polygon`]) | at least 3 points |
//! | `inner_lips` | inner lip loop, in order | at least 3 points |
//! | `upper_lip`, `lower_lip` | all points (outer and inner) of each lip, used to split the mouth | they share only mouth corners |
//! | `mouth_corners` | `[right, left]` outer mouth corners | 2 distinct points, on `outer_lips` |
//! | `inner_mouth_corners` | `[right, left]` inner mouth corners, where the set has them | 2 distinct points |
//! | `outer_eye_corners` | `[right, left]` outer eye corners | 2 distinct points, on the eyes |
//! | `jaw` | the jaw line, subject's right to left | |
//!
//! "They share only mouth corners": a point in both `upper_lip` and `lower_lip` must be
//! one of `mouth_corners` or `inner_mouth_corners`.
//!
//! Other groups (e.g. `right_pupil`) are allowed and reachable through [`Scheme::group`].
//!
//! # Built-in schemes
//! [`Scheme::builtin`] knows `imm-73` (IMM frontal face database), `cootes-58` (Tim
//! Cootes' 58-point set), `facecap-sparse` (facecap's own 36-point expression set),
//! `ibug-68` (iBUG / 300-W) and `facecap-expressive` (facecap-sparse plus the nose, cheek
//! and jaw points that the nose, cheek and jaw expressions need; 44 points). Their files live in the crate's `schemes/` folder and
//! document each index.
//!
//! ```
//! use facecap_core::scheme::Scheme;
//!
//! let s = Scheme::builtin("imm-73").unwrap();
//! assert_eq!(s.points(), 73);
//! assert_eq!(s.mouth_corners().unwrap(), [46, 52]);
//! assert_eq!(s.normalisation(), [16, 24]);
//!
//! let text = "name = \"tiny\"\npoints = 3\nnormalisation = [0, 1]\n[groups]\njaw = [2, 80]\n";
//! let e = Scheme::from_toml_str(text, "tiny.toml").unwrap_err();
//! assert_eq!(e.to_string(), "tiny.toml: group 'jaw': index 80 out of range for 3 points");
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::Deserialize;

use crate::fsutil::FileError;
use crate::shape::Shape;

/// Names of the groups with a meaning that facecap relies on.
pub mod groups {
    /// The subject's right eye outline, in order.
    pub const RIGHT_EYE: &str = "right_eye";
    /// The subject's left eye outline, in order.
    pub const LEFT_EYE: &str = "left_eye";
    /// The subject's right brow.
    pub const RIGHT_EYEBROW: &str = "right_eyebrow";
    /// The subject's left brow.
    pub const LEFT_EYEBROW: &str = "left_eyebrow";
    /// Nose points.
    pub const NOSE: &str = "nose";
    /// The tip of the nose.
    pub const NOSE_TIP: &str = "nose_tip";
    /// The outer lip loop, in order.
    pub const OUTER_LIPS: &str = "outer_lips";
    /// The inner lip loop, in order.
    pub const INNER_LIPS: &str = "inner_lips";
    /// All points of the upper lip (outer and inner).
    pub const UPPER_LIP: &str = "upper_lip";
    /// All points of the lower lip (outer and inner).
    pub const LOWER_LIP: &str = "lower_lip";
    /// `[right, left]` outer mouth corners.
    pub const MOUTH_CORNERS: &str = "mouth_corners";
    /// `[right, left]` inner mouth corners.
    pub const INNER_MOUTH_CORNERS: &str = "inner_mouth_corners";
    /// `[right, left]` outer eye corners.
    pub const OUTER_EYE_CORNERS: &str = "outer_eye_corners";
    /// The jaw line, subject's right to left.
    pub const JAW: &str = "jaw";

    /// Every group name above.
    pub const ALL: &[&str] = &[
        RIGHT_EYE,
        LEFT_EYE,
        RIGHT_EYEBROW,
        LEFT_EYEBROW,
        NOSE,
        NOSE_TIP,
        OUTER_LIPS,
        INNER_LIPS,
        UPPER_LIP,
        LOWER_LIP,
        MOUTH_CORNERS,
        INNER_MOUTH_CORNERS,
        OUTER_EYE_CORNERS,
        JAW,
    ];
}

/// The built-in schemes: name and file text.
const BUILTINS: &[(&str, &str)] = &[
    ("imm-73", include_str!("../schemes/imm-73.toml")),
    ("cootes-58", include_str!("../schemes/cootes-58.toml")),
    (
        "facecap-sparse",
        include_str!("../schemes/facecap-sparse.toml"),
    ),
    ("ibug-68", include_str!("../schemes/ibug-68.toml")),
    (
        "facecap-expressive",
        include_str!("../schemes/facecap-expressive.toml"),
    ),
];

/// Errors of reading, validating and using schemes.
///
/// `origin` is where the scheme came from: a file path, or `builtin scheme 'name'`.
#[derive(Debug, thiserror::Error)]
pub enum SchemeError {
    /// The scheme file could not be read. (Its cause is the I/O error itself, not the
    /// [`FileError`], whose text this message already holds: an error line that walks
    /// the causes then names the file once.)
    #[error("cannot read scheme file {0}")]
    Io(FileError),
    /// The text is not TOML, or not of the scheme's shape (missing key, wrong type,
    /// unknown key).
    #[error("{origin}: not a valid scheme file: {message}")]
    Parse {
        /// Where the scheme came from.
        origin: String,
        /// The TOML parser's message (with line and column).
        message: String,
    },
    /// A field has a value that breaks a rule of the format.
    #[error("{origin}: {field}: {problem}")]
    Invalid {
        /// Where the scheme came from.
        origin: String,
        /// The field, e.g. `points`, `normalisation`, `names[3]` or `group 'jaw'`.
        field: String,
        /// What is wrong, e.g. `index 80 out of range for 73 points`.
        problem: String,
    },
    /// [`Scheme::builtin`] was asked for a name it does not know.
    #[error("no built-in landmark scheme '{name}' (known: {known})")]
    UnknownBuiltin {
        /// The name asked for.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A tool needs a group that the scheme does not define.
    #[error("scheme '{scheme}' has no group '{group}'")]
    MissingGroup {
        /// The scheme's name.
        scheme: String,
        /// The group asked for.
        group: String,
    },
    /// A shape does not have the scheme's number of points.
    #[error("scheme '{scheme}' has {expected} points, the shape has {found}")]
    PointCount {
        /// The scheme's name.
        scheme: String,
        /// The scheme's number of points.
        expected: usize,
        /// The shape's number of points.
        found: usize,
    },
    /// The two normalisation points of a shape coincide (or are not finite).
    #[error(
        "scheme '{scheme}': normalisation points {a} and {b} of the shape are {distance} apart, cannot normalise"
    )]
    DegenerateNormalisation {
        /// The scheme's name.
        scheme: String,
        /// First normalisation point.
        a: usize,
        /// Second normalisation point.
        b: usize,
        /// Their distance in the shape.
        distance: f64,
    },
}

impl From<FileError> for SchemeError {
    fn from(e: FileError) -> Self {
        SchemeError::Io(e)
    }
}

/// The file's text as TOML sees it, before validation.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScheme {
    name: String,
    #[serde(default)]
    description: String,
    points: i64,
    normalisation: Vec<i64>,
    #[serde(default)]
    names: Option<Vec<String>>,
    #[serde(default)]
    groups: BTreeMap<String, Vec<i64>>,
}

/// A validated landmark scheme. See the [module documentation](self) for the format.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scheme {
    name: String,
    description: String,
    origin: String,
    points: usize,
    normalisation: [usize; 2],
    names: Option<Vec<String>>,
    groups: BTreeMap<String, Vec<usize>>,
}

impl Scheme {
    /// The names of the built-in schemes, for [`Scheme::builtin`].
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTINS.iter().map(|(name, _)| *name).collect()
    }

    /// The TOML text of a built-in scheme, e.g. to write it out as a starting point.
    pub fn builtin_text(name: &str) -> Option<&'static str> {
        BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }

    /// A built-in scheme by name (see [`Scheme::builtin_names`]).
    pub fn builtin(name: &str) -> Result<Scheme, SchemeError> {
        match Self::builtin_text(name) {
            Some(text) => Self::from_toml_str(text, &format!("builtin scheme '{name}'")),
            None => Err(SchemeError::UnknownBuiltin {
                name: name.to_string(),
                known: Self::builtin_names().join(", "),
            }),
        }
    }

    /// Reads and validates a scheme file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scheme, SchemeError> {
        let path = path.as_ref();
        let text = crate::fsutil::read_to_string(path)?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// A built-in scheme if `name_or_path` names one, otherwise the scheme file at that
    /// path (convenient for command-line options).
    pub fn builtin_or_file(name_or_path: &str) -> Result<Scheme, SchemeError> {
        if Self::builtin_text(name_or_path).is_some() {
            Self::builtin(name_or_path)
        } else {
            Self::from_file(name_or_path)
        }
    }

    /// Parses and validates scheme text; `origin` (a path, or any label) names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Scheme, SchemeError> {
        let raw: RawScheme = toml::from_str(text).map_err(|e| SchemeError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Self::validate(raw, origin)
    }

    fn validate(raw: RawScheme, origin: &str) -> Result<Scheme, SchemeError> {
        let invalid = |field: &str, problem: String| SchemeError::Invalid {
            origin: origin.to_string(),
            field: field.to_string(),
            problem,
        };

        if raw.name.trim().is_empty() {
            return Err(invalid("name", "must not be empty".into()));
        }
        if raw.points <= 0 {
            return Err(invalid(
                "points",
                format!("must be at least 1, found {}", raw.points),
            ));
        }
        let points = usize::try_from(raw.points)
            .map_err(|_| invalid("points", format!("{} is too large", raw.points)))?;

        // Index lists: in range, no repeats.
        let indices = |field: &str, list: &[i64]| -> Result<Vec<usize>, SchemeError> {
            let mut seen = BTreeSet::new();
            let mut out = Vec::with_capacity(list.len());
            for &i in list {
                let index = usize::try_from(i)
                    .ok()
                    .filter(|&u| u < points)
                    .ok_or_else(|| {
                        invalid(field, format!("index {i} out of range for {points} points"))
                    })?;
                if !seen.insert(index) {
                    return Err(invalid(field, format!("index {index} is listed twice")));
                }
                out.push(index);
            }
            Ok(out)
        };
        let pair = |field: &str, list: &[i64]| -> Result<[usize; 2], SchemeError> {
            if list.len() != 2 {
                return Err(invalid(
                    field,
                    format!("must list exactly 2 points, found {}", list.len()),
                ));
            }
            if list[0] == list[1] {
                return Err(invalid(
                    field,
                    format!("the two points must be distinct, both are {}", list[0]),
                ));
            }
            let v = indices(field, list)?;
            Ok([v[0], v[1]])
        };

        let normalisation = pair("normalisation", &raw.normalisation)?;

        if let Some(names) = &raw.names {
            if names.len() != points {
                return Err(invalid(
                    "names",
                    format!("has {} names for {points} points", names.len()),
                ));
            }
            let mut seen = BTreeMap::new();
            for (i, n) in names.iter().enumerate() {
                if n.trim().is_empty() {
                    return Err(invalid(&format!("names[{i}]"), "must not be empty".into()));
                }
                if let Some(first) = seen.insert(n.as_str(), i) {
                    return Err(invalid(
                        &format!("names[{i}]"),
                        format!("'{n}' is already the name of point {first}"),
                    ));
                }
            }
        }

        let mut groups = BTreeMap::new();
        for (gname, list) in &raw.groups {
            let field = format!("group '{gname}'");
            if gname.is_empty()
                || !gname
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
            {
                return Err(invalid(
                    &field,
                    "group names are made of a-z, 0-9 and '_'".into(),
                ));
            }
            if list.is_empty() {
                return Err(invalid(&field, "must not be empty".into()));
            }
            let v = match gname.as_str() {
                groups::MOUTH_CORNERS | groups::INNER_MOUTH_CORNERS | groups::OUTER_EYE_CORNERS => {
                    pair(&field, list)?.to_vec()
                }
                _ => indices(&field, list)?,
            };
            if matches!(
                gname.as_str(),
                groups::RIGHT_EYE | groups::LEFT_EYE | groups::OUTER_LIPS | groups::INNER_LIPS
            ) && v.len() < 3
            {
                return Err(invalid(
                    &field,
                    format!("an outline needs at least 3 points, found {}", v.len()),
                ));
            }
            groups.insert(gname.clone(), v);
        }

        // Consistency between groups.
        let get = |g: &str| groups.get(g).map(Vec::as_slice);
        if let (Some(corners), Some(outer)) = (get(groups::MOUTH_CORNERS), get(groups::OUTER_LIPS))
            && let Some(c) = corners.iter().find(|c| !outer.contains(c))
        {
            return Err(invalid(
                "group 'mouth_corners'",
                format!("point {c} is not on 'outer_lips'"),
            ));
        }
        if let Some(corners) = get(groups::OUTER_EYE_CORNERS) {
            for (c, eye) in corners.iter().zip([groups::RIGHT_EYE, groups::LEFT_EYE]) {
                if let Some(outline) = get(eye)
                    && !outline.contains(c)
                {
                    return Err(invalid(
                        "group 'outer_eye_corners'",
                        format!("point {c} is not on '{eye}'"),
                    ));
                }
            }
        }
        if let (Some(upper), Some(lower)) = (get(groups::UPPER_LIP), get(groups::LOWER_LIP)) {
            let corners: Vec<usize> = [groups::MOUTH_CORNERS, groups::INNER_MOUTH_CORNERS]
                .iter()
                .filter_map(|g| get(g))
                .flatten()
                .copied()
                .collect();
            if let Some(p) = upper
                .iter()
                .find(|p| lower.contains(p) && !corners.contains(p))
            {
                return Err(invalid(
                    "group 'lower_lip'",
                    format!(
                        "point {p} is also in 'upper_lip' but is not a mouth corner \
                         (only 'mouth_corners' and 'inner_mouth_corners' may be in both)"
                    ),
                ));
            }
        }

        Ok(Scheme {
            name: raw.name,
            description: raw.description,
            origin: origin.to_string(),
            points,
            normalisation,
            names: raw.names,
            groups,
        })
    }

    /// The scheme's name (e.g. `imm-73`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The scheme's description (empty if the file has none).
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Where the scheme came from: a file path or `builtin scheme 'name'`.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The number of landmarks.
    pub fn points(&self) -> usize {
        self.points
    }

    /// The two points whose distance normalises landmark errors.
    pub fn normalisation(&self) -> [usize; 2] {
        self.normalisation
    }

    /// The left-right correspondence by name: point `i`'s partner is the point whose
    /// name swaps the words `left` and `right` (`mouth_right_corner` ↔
    /// `mouth_left_corner`); a name with neither is its own partner. `None` when the
    /// scheme has no names or a swapped name is missing.
    pub fn mirror(&self) -> Option<Vec<usize>> {
        let names = self.names()?;
        let swap = |n: &str| -> String {
            n.split('_')
                .map(|w| match w {
                    "left" => "right",
                    "right" => "left",
                    w => w,
                })
                .collect::<Vec<_>>()
                .join("_")
        };
        names
            .iter()
            .map(|n| names.iter().position(|m| *m == swap(n)))
            .collect()
    }

    /// The per-point names, when the file has them.
    pub fn names(&self) -> Option<&[String]> {
        self.names.as_deref()
    }

    /// The name of point `index`, when the file names its points.
    pub fn point_name(&self, index: usize) -> Option<&str> {
        self.names.as_ref()?.get(index).map(String::as_str)
    }

    /// The index of the point called `name`, when the file names its points.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.as_ref()?.iter().position(|n| n == name)
    }

    /// A group's indices, in the file's order. `None` if the scheme has no such group.
    pub fn group(&self, name: &str) -> Option<&[usize]> {
        self.groups.get(name).map(Vec::as_slice)
    }

    /// All groups, by name (alphabetical).
    pub fn groups(&self) -> impl Iterator<Item = (&str, &[usize])> {
        self.groups.iter().map(|(k, v)| (k.as_str(), v.as_slice()))
    }

    /// A group that a tool needs: its indices, or [`SchemeError::MissingGroup`].
    pub fn require(&self, name: &str) -> Result<&[usize], SchemeError> {
        self.group(name).ok_or_else(|| SchemeError::MissingGroup {
            scheme: self.name.clone(),
            group: name.to_string(),
        })
    }

    /// Checks that the scheme has every group in `names` (the first missing one is the error).
    pub fn require_all(&self, names: &[&str]) -> Result<(), SchemeError> {
        names.iter().try_for_each(|n| self.require(n).map(|_| ()))
    }

    fn require_pair(&self, name: &str) -> Result<[usize; 2], SchemeError> {
        let g = self.require(name)?;
        // Validation guarantees exactly two points for the pair groups.
        match g {
            [a, b] => Ok([*a, *b]),
            _ => Err(SchemeError::MissingGroup {
                scheme: self.name.clone(),
                group: name.to_string(),
            }),
        }
    }

    /// The outer lip loop, in order around the mouth (group `outer_lips`).
    pub fn mouth_polygon(&self) -> Result<&[usize], SchemeError> {
        self.require(groups::OUTER_LIPS)
    }

    /// The inner lip loop, in order (group `inner_lips`).
    pub fn inner_mouth_polygon(&self) -> Result<&[usize], SchemeError> {
        self.require(groups::INNER_LIPS)
    }

    /// All points of the upper lip, outer and inner (group `upper_lip`).
    pub fn upper_lip(&self) -> Result<&[usize], SchemeError> {
        self.require(groups::UPPER_LIP)
    }

    /// All points of the lower lip, outer and inner (group `lower_lip`).
    pub fn lower_lip(&self) -> Result<&[usize], SchemeError> {
        self.require(groups::LOWER_LIP)
    }

    /// The outer mouth corners, `[right, left]` (group `mouth_corners`).
    pub fn mouth_corners(&self) -> Result<[usize; 2], SchemeError> {
        self.require_pair(groups::MOUTH_CORNERS)
    }

    /// The inner mouth corners, `[right, left]` (group `inner_mouth_corners`); schemes
    /// whose inner lips stop short of the corners (IMM) have none.
    pub fn inner_mouth_corners(&self) -> Result<[usize; 2], SchemeError> {
        self.require_pair(groups::INNER_MOUTH_CORNERS)
    }

    /// The outer eye corners, `[right, left]` (group `outer_eye_corners`).
    pub fn eye_corners_outer(&self) -> Result<[usize; 2], SchemeError> {
        self.require_pair(groups::OUTER_EYE_CORNERS)
    }

    /// Checks that a shape has the scheme's number of points.
    pub fn check_shape<const D: usize>(&self, shape: &Shape<D>) -> Result<(), SchemeError> {
        if shape.len() != self.points {
            return Err(SchemeError::PointCount {
                scheme: self.name.clone(),
                expected: self.points,
                found: shape.len(),
            });
        }
        Ok(())
    }

    /// The normalised-error denominator of a shape: the distance between its two
    /// normalisation points (in the shape's own units; for the iBUG convention, the
    /// outer-eye-corner distance of the ground-truth shape).
    ///
    /// Errors if the shape has the wrong number of points, or if the distance is zero or
    /// not finite (it could not divide anything).
    pub fn normalisation_distance<const D: usize>(
        &self,
        shape: &Shape<D>,
    ) -> Result<f64, SchemeError> {
        self.check_shape(shape)?;
        let [a, b] = self.normalisation;
        let distance = (shape.points[a] - shape.points[b]).norm();
        if !(distance.is_finite() && distance > 0.0) {
            return Err(SchemeError::DegenerateNormalisation {
                scheme: self.name.clone(),
                a,
                b,
                distance,
            });
        }
        Ok(distance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::{Coordinates, Shape2};
    use nalgebra::Vector2;

    const SMALL: &str = r#"
name = "small"
points = 4
normalisation = [0, 1]
names = ["a", "b", "c", "d"]
[groups]
right_eye = [0, 2, 3]
"#;

    #[test]
    fn builtins_parse() {
        for name in Scheme::builtin_names() {
            let s = Scheme::builtin(name).unwrap();
            assert_eq!(s.name(), name);
            assert!(s.origin().contains(name));
        }
        assert!(matches!(
            Scheme::builtin("nope"),
            Err(SchemeError::UnknownBuiltin { .. })
        ));
    }

    #[test]
    fn small_scheme_accessors() {
        let s = Scheme::from_toml_str(SMALL, "small.toml").unwrap();
        assert_eq!(s.points(), 4);
        assert_eq!(s.point_name(2), Some("c"));
        assert_eq!(s.index_of("d"), Some(3));
        assert_eq!(s.group("right_eye"), Some(&[0, 2, 3][..]));
        assert_eq!(s.description(), "");
        let e = s.mouth_polygon().unwrap_err().to_string();
        assert_eq!(e, "scheme 'small' has no group 'outer_lips'");
        assert!(s.require_all(&["right_eye", "jaw"]).is_err());
    }

    #[test]
    fn normalisation_distance() {
        let s = Scheme::from_toml_str(SMALL, "small.toml").unwrap();
        let mut shape = Shape2::from_points(
            vec![
                Vector2::new(0.0, 0.0),
                Vector2::new(3.0, 4.0),
                Vector2::zeros(),
                Vector2::zeros(),
            ],
            Coordinates::Pixels,
        );
        assert_eq!(s.normalisation_distance(&shape).unwrap(), 5.0);
        shape.points[1] = Vector2::zeros();
        assert!(matches!(
            s.normalisation_distance(&shape),
            Err(SchemeError::DegenerateNormalisation { .. })
        ));
        shape.points.pop();
        assert!(matches!(
            s.normalisation_distance(&shape),
            Err(SchemeError::PointCount { .. })
        ));
    }
}
