//! Strings: which puppet vertex each landmark pulls (thesis section 11.3).
//!
//! # The strings file (`.strings`)
//! A small line-based text file, easy to write from any tool:
//!
//! ```text
//! # facecap puppet strings        ('#' starts a comment, blank lines are ignored)
//! facecap-strings 1               # required first statement: format name and version
//! scheme ibug-68                  # required: the landmark scheme (built-in name or file)
//! landmarks 68                    # required: number of landmarks of the scheme
//! mesh-vertices 26719             # optional: vertex count of the mesh the strings are for
//! mesh generic_neutral_mesh.obj   # optional, informational: the mesh file
//! # then one line per landmark, in any order, each landmark exactly once:
//! #   landmark_index vertex_index [x y z]
//! 0 1225
//! 1 1888 -8.10 2.02 3.31
//! ...
//! ```
//!
//! Indices are 0-based: the landmark index is the scheme's, the vertex index is the `.obj`
//! file's (its `v` lines in order). The optional `x y z` give the landmark's position on the
//! neutral puppet (the shape L_base); where they are absent, the position of the vertex is
//! used. Two landmarks may not share a vertex (a vertex can only follow one string).
//! `mesh-vertices`, when given, must equal the vertex count of the mesh the strings are
//! used with.
//!
//! # Making strings
//! * [`Strings::from_vertices`]: from a landmark-to-vertex list (the ICT FaceKit map, the
//!   file face-synth writes).
//! * [`Strings::from_points`]: each landmark tied to the vertex nearest a 3D point.
//! * [`pick_vertex`] / [`click_ray`]: the GUI's picking: the ray through a click, the
//!   nearest polygon it hits, and the corner of that polygon nearest the ray.

use crate::PuppetError;
use facecap_core::fsutil::{self, FileError, LineError};
use facecap_mesh::{Ray, TriMesh};
use nalgebra::{Matrix4, Vector3, Vector4};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The format name on the first line of a strings file.
pub const STRINGS_MAGIC: &str = "facecap-strings";
/// The format version written and read.
pub const STRINGS_VERSION: u32 = 1;

/// Strings tying each landmark of a scheme to one puppet vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct Strings {
    /// The landmark scheme's name (or scheme file path).
    pub scheme: String,
    /// The vertex each landmark pulls, indexed by landmark.
    pub vertices: Vec<u32>,
    /// Explicit neutral landmark positions (L_base); `None` means "the vertex position".
    pub base: Vec<Option<Vector3<f64>>>,
    /// Vertex count of the mesh the strings were made for, if recorded.
    pub mesh_vertices: Option<usize>,
    /// The mesh file the strings were made for, if recorded (informational).
    pub mesh: Option<String>,
}

impl Strings {
    /// Strings from a landmark-to-vertex list (landmark `i` pulls `vertices[i]`).
    pub fn from_vertices(scheme: impl Into<String>, vertices: Vec<u32>) -> Strings {
        let n = vertices.len();
        Strings {
            scheme: scheme.into(),
            vertices,
            base: vec![None; n],
            mesh_vertices: None,
            mesh: None,
        }
    }

    /// Ties each landmark to the mesh vertex nearest its 3D point (the neutral positions
    /// become the vertex positions).
    pub fn from_points(
        scheme: impl Into<String>,
        mesh: &TriMesh,
        points: &[Vector3<f64>],
    ) -> Result<Strings, PuppetError> {
        if mesh.positions.is_empty() {
            return Err(PuppetError::Invalid("the mesh has no vertices".into()));
        }
        let mut v = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            if !p.iter().all(|c| c.is_finite()) {
                return Err(PuppetError::Invalid(format!(
                    "landmark {i} has a non-finite coordinate"
                )));
            }
            let best = mesh
                .positions
                .iter()
                .enumerate()
                .map(|(k, q)| (k, (q - p).norm_squared()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(k, _)| k as u32)
                .unwrap_or(0);
            v.push(best);
        }
        let mut s = Strings::from_vertices(scheme, v);
        s.mesh_vertices = Some(mesh.vertex_count());
        s.check_unique()?;
        Ok(s)
    }

    /// Number of landmarks.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Whether there are no strings.
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    fn check_unique(&self) -> Result<(), PuppetError> {
        let mut seen: Vec<(u32, usize)> = self
            .vertices
            .iter()
            .enumerate()
            .map(|(i, &v)| (v, i))
            .collect();
        seen.sort_unstable();
        for w in seen.windows(2) {
            if w[0].0 == w[1].0 {
                return Err(PuppetError::Invalid(format!(
                    "landmarks {} and {} are both tied to vertex {}",
                    w[0].1, w[1].1, w[0].0
                )));
            }
        }
        Ok(())
    }

    /// Checks the strings against a mesh: every vertex exists, none is shared, and the
    /// recorded vertex count (if any) matches.
    pub fn check_mesh(&self, mesh: &TriMesh) -> Result<(), PuppetError> {
        let nv = mesh.vertex_count();
        if let Some(m) = self.mesh_vertices
            && m != nv
        {
            return Err(PuppetError::Invalid(format!(
                "the strings were made for a mesh of {m} vertices, this one has {nv}"
            )));
        }
        for (i, &v) in self.vertices.iter().enumerate() {
            if v as usize >= nv {
                return Err(PuppetError::Invalid(format!(
                    "landmark {i} is tied to vertex {v} but the mesh has only {nv} vertices \
                     (0..{})",
                    nv.saturating_sub(1)
                )));
            }
        }
        self.check_unique()
    }

    /// The puppet's neutral landmark shape L_base: explicit positions where given, else
    /// the positions of the tied vertices.
    pub fn l_base(&self, mesh: &TriMesh) -> Result<Vec<Vector3<f64>>, PuppetError> {
        self.check_mesh(mesh)?;
        Ok(self
            .vertices
            .iter()
            .zip(&self.base)
            .map(|(&v, b)| b.unwrap_or(mesh.positions[v as usize]))
            .collect())
    }

    /// The strings file text (see the module docs).
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# facecap puppet strings: landmark_index vertex_index [x y z]"
        );
        let _ = writeln!(s, "{STRINGS_MAGIC} {STRINGS_VERSION}");
        let _ = writeln!(s, "scheme {}", self.scheme);
        let _ = writeln!(s, "landmarks {}", self.vertices.len());
        if let Some(m) = self.mesh_vertices {
            let _ = writeln!(s, "mesh-vertices {m}");
        }
        if let Some(m) = &self.mesh {
            let _ = writeln!(s, "mesh {m}");
        }
        for (i, (&v, b)) in self.vertices.iter().zip(&self.base).enumerate() {
            match b {
                Some(p) => {
                    let _ = writeln!(s, "{i} {v} {} {} {}", p.x, p.y, p.z);
                }
                None => {
                    let _ = writeln!(s, "{i} {v}");
                }
            }
        }
        s
    }

    /// Writes the strings file atomically.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), PuppetError> {
        let path = path.as_ref();
        fsutil::write_atomic(path, self.to_text().as_bytes()).map_err(FileError::at(path))?;
        Ok(())
    }

    /// Reads a strings file.
    pub fn read(path: impl AsRef<Path>) -> Result<Strings, PuppetError> {
        let path = path.as_ref();
        let text = fsutil::read_to_string(path)?;
        Self::parse(&text, path)
    }

    /// Parses strings file text; `path` names the file in errors.
    pub fn parse(text: &str, path: impl AsRef<Path>) -> Result<Strings, PuppetError> {
        let path: PathBuf = path.as_ref().to_path_buf();
        let err = |line: usize, message: String| {
            PuppetError::Parse(LineError {
                path: path.clone(),
                line,
                message,
            })
        };
        let mut header = false;
        let mut scheme: Option<String> = None;
        let mut count: Option<usize> = None;
        let mut mesh_vertices = None;
        let mut mesh = None;
        let mut entries: Vec<Option<Entry>> = Vec::new();
        let mut last_line = 0;
        for (ln0, raw) in text.lines().enumerate() {
            let ln = ln0 + 1;
            last_line = ln;
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split_whitespace().collect();
            if !header {
                if fields.first() != Some(&STRINGS_MAGIC) {
                    return Err(err(
                        ln,
                        format!(
                            "expected '{STRINGS_MAGIC} {STRINGS_VERSION}' first, found '{line}'"
                        ),
                    ));
                }
                match fields.get(1).and_then(|v| v.parse::<u32>().ok()) {
                    Some(STRINGS_VERSION) => {}
                    _ => {
                        return Err(err(
                            ln,
                            format!(
                                "unsupported version '{}' (this reader knows {STRINGS_VERSION})",
                                fields.get(1).unwrap_or(&"")
                            ),
                        ));
                    }
                }
                header = true;
                continue;
            }
            let parse_usize = |s: &str, what: &str| {
                s.parse::<usize>()
                    .map_err(|_| err(ln, format!("{what}: '{s}' is not a non-negative integer")))
            };
            match fields[0] {
                "scheme" => {
                    let name = fields[1..].join(" ");
                    if name.is_empty() {
                        return Err(err(ln, "scheme: missing name".into()));
                    }
                    scheme = Some(name);
                }
                "landmarks" => {
                    let n = parse_usize(fields.get(1).unwrap_or(&""), "landmarks")?;
                    if n == 0 {
                        return Err(err(ln, "landmarks: must be at least 1".into()));
                    }
                    // Every landmark needs a line of its own: a count the file cannot
                    // hold is refused before anything is allocated for it.
                    let lines = text.lines().count();
                    if n > lines {
                        return Err(err(
                            ln,
                            format!(
                                "landmarks: {n} declared, but the file has only {lines} lines \
                                 (one string a line)"
                            ),
                        ));
                    }
                    count = Some(n);
                    entries = vec![None; n];
                }
                "mesh-vertices" => {
                    mesh_vertices =
                        Some(parse_usize(fields.get(1).unwrap_or(&""), "mesh-vertices")?)
                }
                "mesh" => mesh = Some(fields[1..].join(" ")),
                first => {
                    let Some(n) = count else {
                        return Err(err(
                            ln,
                            format!(
                                "'{first}': expected 'scheme', 'landmarks' or 'mesh-vertices' \
                                     before the first string"
                            ),
                        ));
                    };
                    if fields.len() != 2 && fields.len() != 5 {
                        return Err(err(
                            ln,
                            format!(
                                "expected 'landmark vertex' or 'landmark vertex x y z', \
                                     found {} fields",
                                fields.len()
                            ),
                        ));
                    }
                    let l = parse_usize(fields[0], "landmark index")?;
                    let v = parse_usize(fields[1], "vertex index")?;
                    if l >= n {
                        return Err(err(
                            ln,
                            format!(
                                "landmark {l} is out of range (the file declares {n} landmarks)"
                            ),
                        ));
                    }
                    let v = u32::try_from(v)
                        .map_err(|_| err(ln, format!("vertex index {v} is too large")))?;
                    let base = if fields.len() == 5 {
                        let mut p = [0.0; 3];
                        for k in 0..3 {
                            p[k] = fields[2 + k]
                                .parse::<f64>()
                                .ok()
                                .filter(|x| x.is_finite())
                                .ok_or_else(|| {
                                    err(
                                        ln,
                                        format!(
                                            "coordinate '{}' is not a finite number",
                                            fields[2 + k]
                                        ),
                                    )
                                })?;
                        }
                        Some(Vector3::new(p[0], p[1], p[2]))
                    } else {
                        None
                    };
                    if let Some((_, _, first_ln)) = entries[l] {
                        return Err(err(
                            ln,
                            format!("landmark {l} is given twice (first on line {first_ln})"),
                        ));
                    }
                    entries[l] = Some((v, base, ln));
                }
            }
        }
        if !header {
            return Err(err(
                last_line.max(1),
                format!("empty file: no '{STRINGS_MAGIC}' line"),
            ));
        }
        let scheme = scheme.ok_or_else(|| err(last_line, "no 'scheme' line".into()))?;
        if count.is_none() {
            return Err(err(last_line, "no 'landmarks' line".into()));
        }
        let missing: Vec<usize> = entries
            .iter()
            .enumerate()
            .filter(|(_, e)| e.is_none())
            .map(|(i, _)| i)
            .collect();
        if !missing.is_empty() {
            let list: Vec<String> = missing.iter().take(10).map(|i| i.to_string()).collect();
            return Err(err(
                last_line,
                format!(
                    "{} landmark(s) have no string: {}{}",
                    missing.len(),
                    list.join(", "),
                    if missing.len() > 10 { ", ..." } else { "" }
                ),
            ));
        }
        let (vertices, base): (Vec<u32>, Vec<Option<Vector3<f64>>>) = entries
            .into_iter()
            .flatten()
            .map(|(v, b, _)| (v, b))
            .unzip();
        let s = Strings {
            scheme,
            vertices,
            base,
            mesh_vertices,
            mesh,
        };
        s.check_unique()
            .map_err(|e| err(last_line, e.to_string()))?;
        Ok(s)
    }
}

/// A parsed string line: vertex, explicit base position, line number.
type Entry = (u32, Option<Vector3<f64>>, usize);

/// The vertex a click picks (thesis section 11.3): the nearest triangle the ray hits, and
/// of its three corners the one nearest the ray. `None` if the ray misses the mesh.
pub fn pick_vertex(mesh: &TriMesh, ray: &Ray) -> Option<u32> {
    let hit = mesh.raycast(ray)?;
    let tri = mesh.triangles[hit.triangle];
    tri.iter().copied().min_by(|&a, &b| {
        ray.distance_to_point(&mesh.positions[a as usize])
            .total_cmp(&ray.distance_to_point(&mesh.positions[b as usize]))
    })
}

/// The ray through a click, from the inverse of the camera's view-projection matrix.
///
/// `ndc` is the click in normalised device coordinates (x right, y up, both in [-1, 1]);
/// the depth range is wgpu's [0, 1] (near plane at 0). Returns `None` if the matrix maps
/// the click to infinity (not invertible / degenerate).
pub fn click_ray(inverse_view_projection: &Matrix4<f64>, ndc_x: f64, ndc_y: f64) -> Option<Ray> {
    let unproject = |z: f64| {
        let h = inverse_view_projection * Vector4::new(ndc_x, ndc_y, z, 1.0);
        (h.w.abs() > 1e-300).then(|| h.xyz() / h.w)
    };
    let near = unproject(0.0)?;
    let far = unproject(1.0)?;
    let d = far - near;
    (d.norm() > 0.0 && d.iter().all(|c| c.is_finite())).then_some(Ray {
        origin: near,
        direction: d,
    })
}

/// [`click_ray`] for a click in pixels (`x` right, `y` down, origin at the top-left corner
/// of a `width` x `height` viewport).
pub fn click_ray_pixels(
    inverse_view_projection: &Matrix4<f64>,
    x: f64,
    y: f64,
    width: f64,
    height: f64,
) -> Option<Ray> {
    if width <= 0.0 || height <= 0.0 {
        return None;
    }
    click_ray(
        inverse_view_projection,
        2.0 * x / width - 1.0,
        1.0 - 2.0 * y / height,
    )
}
