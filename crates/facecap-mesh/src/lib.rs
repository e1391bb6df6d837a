//! Triangle meshes for facecap.
//!
//! This crate owns the polygon-mesh side of the toolchain: the [`TriMesh`] type (positions,
//! triangles, per-vertex normals, texture coordinates, named parts with materials), reading
//! and writing Wavefront `.obj` files ([`TriMesh::load_obj`], [`TriMesh::write_obj`]), the
//! vertex adjacency of the edge graph in compressed-sparse-row form ([`Adjacency`]) with
//! breadth-first and shortest-path distances along mesh edges, bounding boxes and ray
//! casting ([`TriMesh::raycast`]). The puppet (`facecap-puppet`), the synthetic faces
//! (`facecap-synth`) and the renderer (`facecap-render`) all stand on it.
//!
//! Geometry is kept in `f64` so that deformation and picking are exact to the file's
//! precision; [`TriMesh::positions_f32`], [`TriMesh::normals_f32`] and
//! [`TriMesh::indices_flat`] give the flat `f32`/`u32` arrays a GPU wants.
//!
//! **Vertex numbering is the file's.** Vertex `i` of a loaded mesh is the `i`-th `v` line
//! of the `.obj`, whatever objects, groups or materials the faces are split into, because
//! landmark-to-vertex maps (puppet strings, the ICT FaceKit landmark list) refer to that
//! numbering. `tobj` re-numbers vertices per object, so faces and vertices are read by
//! this crate's own small parser and `tobj` reads the `.mtl` material libraries.
//!
//! ```
//! use facecap_mesh::{Adjacency, TriMesh};
//! use nalgebra::Vector3;
//!
//! // A unit square made of two triangles.
//! let mesh = TriMesh::from_triangles(
//!     vec![
//!         Vector3::new(0.0, 0.0, 0.0),
//!         Vector3::new(1.0, 0.0, 0.0),
//!         Vector3::new(1.0, 1.0, 0.0),
//!         Vector3::new(0.0, 1.0, 0.0),
//!     ],
//!     vec![[0, 1, 2], [0, 2, 3]],
//! )
//! .unwrap();
//! let normals = mesh.vertex_normals();
//! assert!((normals[0].z - 1.0).abs() < 1e-12);
//! let adj = Adjacency::from_mesh(&mesh);
//! assert_eq!(adj.neighbours(0), &[1, 2, 3]);
//! assert_eq!(adj.bfs_hops(&[1]), vec![1, 0, 1, 2]);
//! ```

pub mod archive;
mod graph;
mod obj;
mod ray;

pub use graph::{Adjacency, UNREACHED};
pub use ray::{Bvh, Ray, RayHit};

use facecap_core::fsutil::{FileError, LineError};
use nalgebra::{Vector2, Vector3};
use std::ops::Range;
use std::path::PathBuf;

/// What can go wrong building, reading or writing a mesh.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read or written.
    #[error(transparent)]
    Io(#[from] FileError),
    /// A line of an `.obj` file is malformed.
    #[error(transparent)]
    Parse(#[from] LineError),
    /// The `.obj` file has vertices but no faces (a point cloud is not a puppet).
    #[error("{path}: no faces (the file has {vertices} vertices but no 'f' lines)")]
    NoFaces {
        /// The file.
        path: PathBuf,
        /// How many vertices the file has.
        vertices: usize,
    },
    /// A material library could not be parsed.
    #[error("{path}: material library: {message}")]
    Material {
        /// The `.mtl` file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The mesh data are inconsistent (built in memory).
    #[error("invalid mesh: {0}")]
    Invalid(String),
}

/// A material of a mesh: its name and diffuse colour (from the `.mtl` file, grey if the
/// library is missing or the material has no `Kd`).
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// Name used by `usemtl`.
    pub name: String,
    /// Diffuse colour, linear RGB in [0, 1].
    pub diffuse: [f32; 3],
    /// Diffuse texture map file name (`map_Kd`), if any, as written in the `.mtl`.
    pub diffuse_texture: Option<String>,
}

impl Material {
    /// The colour used when a material has no `Kd`.
    pub const DEFAULT_DIFFUSE: [f32; 3] = [0.7, 0.7, 0.7];

    /// A material with the default grey colour.
    pub fn named(name: impl Into<String>) -> Self {
        Material {
            name: name.into(),
            diffuse: Self::DEFAULT_DIFFUSE,
            diffuse_texture: None,
        }
    }
}

/// A named part of a mesh: a contiguous range of triangles drawn with one material
/// (an OBJ object/group, split further at each `usemtl`).
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// Object or group name (`o`/`g`), else the material name, else `"default"`.
    pub name: String,
    /// The triangles of the part, as a range into [`TriMesh::triangles`].
    pub triangles: Range<usize>,
    /// Index into [`TriMesh::materials`], if the part has a material.
    pub material: Option<usize>,
}

/// An axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Smallest coordinates.
    pub min: Vector3<f64>,
    /// Largest coordinates.
    pub max: Vector3<f64>,
}

impl Aabb {
    /// The box of a set of points; `None` if there are none.
    pub fn of_points<'a>(points: impl IntoIterator<Item = &'a Vector3<f64>>) -> Option<Aabb> {
        let mut it = points.into_iter();
        let first = *it.next()?;
        let mut b = Aabb {
            min: first,
            max: first,
        };
        for p in it {
            b.min = b.min.inf(p);
            b.max = b.max.sup(p);
        }
        Some(b)
    }
    /// Edge lengths.
    pub fn size(&self) -> Vector3<f64> {
        self.max - self.min
    }
    /// Centre point.
    pub fn center(&self) -> Vector3<f64> {
        (self.min + self.max) * 0.5
    }
    /// Length of the diagonal.
    pub fn diagonal(&self) -> f64 {
        self.size().norm()
    }
}

/// A triangle mesh.
///
/// Invariants (checked by [`TriMesh::validate`], kept by every constructor): every
/// triangle index is below `positions.len()`; `normals`, when present, has one entry per
/// vertex; `triangle_texcoords`, when present, has one entry per triangle and indexes
/// `texcoords`; the parts' ranges tile `0..triangles.len()` in order.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    /// Vertex positions, numbered as in the source file.
    pub positions: Vec<Vector3<f64>>,
    /// Triangles as vertex indices, counter-clockwise seen from the front.
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex unit normals: read from the file (averaged over the corners of each
    /// vertex) or computed, area-weighted, from the triangles.
    pub normals: Option<Vec<Vector3<f64>>>,
    /// Texture coordinates (OBJ `vt`), indexed per triangle corner by `triangle_texcoords`.
    pub texcoords: Vec<Vector2<f64>>,
    /// For each triangle, the indices into `texcoords` of its three corners.
    pub triangle_texcoords: Option<Vec<[u32; 3]>>,
    /// Named parts (objects/groups/material runs) in triangle order.
    pub parts: Vec<Part>,
    /// Materials referenced by the parts.
    pub materials: Vec<Material>,
}

impl TriMesh {
    /// A mesh from positions and triangles, in one part named `"default"`, with
    /// area-weighted normals computed.
    pub fn from_triangles(
        positions: Vec<Vector3<f64>>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<TriMesh, MeshError> {
        let n = triangles.len();
        let mut m = TriMesh {
            positions,
            triangles,
            normals: None,
            texcoords: Vec::new(),
            triangle_texcoords: None,
            parts: vec![Part {
                name: "default".into(),
                triangles: 0..n,
                material: None,
            }],
            materials: Vec::new(),
        };
        m.validate()?;
        m.normals = Some(m.vertex_normals());
        Ok(m)
    }

    /// Checks the invariants listed on the type and that all positions are finite.
    pub fn validate(&self) -> Result<(), MeshError> {
        let nv = self.positions.len();
        if let Some(i) = self
            .positions
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(MeshError::Invalid(format!("vertex {i} is not finite")));
        }
        for (t, tri) in self.triangles.iter().enumerate() {
            if let Some(&v) = tri.iter().find(|&&v| v as usize >= nv) {
                return Err(MeshError::Invalid(format!(
                    "triangle {t} names vertex {v} but the mesh has {nv} vertices"
                )));
            }
        }
        if let Some(n) = &self.normals
            && n.len() != nv
        {
            return Err(MeshError::Invalid(format!(
                "{} normals for {nv} vertices",
                n.len()
            )));
        }
        if let Some(tt) = &self.triangle_texcoords {
            if tt.len() != self.triangles.len() {
                return Err(MeshError::Invalid(format!(
                    "{} texture-coordinate triples for {} triangles",
                    tt.len(),
                    self.triangles.len()
                )));
            }
            let nt = self.texcoords.len();
            if tt.iter().flatten().any(|&i| i as usize >= nt) {
                return Err(MeshError::Invalid(format!(
                    "a texture-coordinate index is out of range ({nt} texture coordinates)"
                )));
            }
        }
        let mut next = 0;
        for p in &self.parts {
            if p.triangles.start != next || p.triangles.end < p.triangles.start {
                return Err(MeshError::Invalid(format!(
                    "part '{}' covers triangles {:?}, expected to start at {next}",
                    p.name, p.triangles
                )));
            }
            if let Some(m) = p.material
                && m >= self.materials.len()
            {
                return Err(MeshError::Invalid(format!(
                    "part '{}' names material {m} of {}",
                    p.name,
                    self.materials.len()
                )));
            }
            next = p.triangles.end;
        }
        if next != self.triangles.len() {
            return Err(MeshError::Invalid(format!(
                "parts cover {next} of {} triangles",
                self.triangles.len()
            )));
        }
        Ok(())
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The three corner positions of triangle `t`.
    pub fn triangle_points(&self, t: usize) -> [Vector3<f64>; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Area-weighted vertex normals of the current positions: each vertex gets the sum of
    /// the (unnormalised) cross products of its triangles, which weights each face by its
    /// area, normalised. Vertices in no triangle (or only in degenerate ones) get +z.
    pub fn vertex_normals(&self) -> Vec<Vector3<f64>> {
        compute_vertex_normals(&self.positions, &self.triangles)
    }

    /// Recomputes [`TriMesh::normals`] from the current positions (after deformation).
    pub fn recompute_normals(&mut self) {
        self.normals = Some(self.vertex_normals());
    }

    /// The per-vertex normals, computed if the mesh has none stored.
    pub fn normals_or_computed(&self) -> Vec<Vector3<f64>> {
        match &self.normals {
            Some(n) => n.clone(),
            None => self.vertex_normals(),
        }
    }

    /// The bounding box of the vertices (`None` for a mesh without vertices).
    pub fn bounding_box(&self) -> Option<Aabb> {
        Aabb::of_points(&self.positions)
    }

    /// Positions as `f32` triples for a GPU vertex buffer.
    pub fn positions_f32(&self) -> Vec<[f32; 3]> {
        self.positions
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect()
    }

    /// Normals as `f32` triples (computed if absent).
    pub fn normals_f32(&self) -> Vec<[f32; 3]> {
        self.normals_or_computed()
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect()
    }

    /// Triangle indices as one flat `u32` list for a GPU index buffer.
    pub fn indices_flat(&self) -> Vec<u32> {
        self.triangles.iter().flatten().copied().collect()
    }

    /// The diffuse colour of a part (its material's, else [`Material::DEFAULT_DIFFUSE`]).
    pub fn part_colour(&self, part: &Part) -> [f32; 3] {
        part.material
            .and_then(|m| self.materials.get(m))
            .map(|m| m.diffuse)
            .unwrap_or(Material::DEFAULT_DIFFUSE)
    }

    /// For each vertex, the index of the first part whose triangles use it (`None` for
    /// vertices in no triangle).
    pub fn vertex_parts(&self) -> Vec<Option<usize>> {
        let mut out = vec![None; self.positions.len()];
        for (pi, p) in self.parts.iter().enumerate() {
            for t in p.triangles.clone() {
                for &v in &self.triangles[t] {
                    let slot = &mut out[v as usize];
                    if slot.is_none() {
                        *slot = Some(pi);
                    }
                }
            }
        }
        out
    }

    /// Keeps only the triangles for which `keep(triangle_index, triangle)` is true, in
    /// order; vertices are kept (their numbering must not change), parts shrink (empty
    /// parts are dropped) and texture-coordinate triples follow. Normals are recomputed
    /// if they were present. Returns how many triangles were removed.
    ///
    /// This is how a closed mouth (MediaPipe's canonical face) is opened.
    pub fn retain_triangles(&mut self, mut keep: impl FnMut(usize, [u32; 3]) -> bool) -> usize {
        let mut new_tris = Vec::with_capacity(self.triangles.len());
        let mut new_tt = self.triangle_texcoords.as_ref().map(|_| Vec::new());
        let mut new_parts = Vec::with_capacity(self.parts.len());
        for p in &self.parts {
            let start = new_tris.len();
            for t in p.triangles.clone() {
                let tri = self.triangles[t];
                if keep(t, tri) {
                    new_tris.push(tri);
                    if let (Some(dst), Some(src)) = (&mut new_tt, &self.triangle_texcoords) {
                        dst.push(src[t]);
                    }
                }
            }
            if new_tris.len() > start {
                new_parts.push(Part {
                    name: p.name.clone(),
                    triangles: start..new_tris.len(),
                    material: p.material,
                });
            }
        }
        let removed = self.triangles.len() - new_tris.len();
        self.triangles = new_tris;
        self.triangle_texcoords = new_tt;
        self.parts = new_parts;
        if self.normals.is_some() {
            self.recompute_normals();
        }
        removed
    }

    /// The undirected edges of the mesh, each once as `(low, high)`, sorted.
    pub fn edges(&self) -> Vec<(u32, u32)> {
        let mut e = self.triangle_edges();
        e.dedup();
        e
    }

    /// The edges of every triangle as `(low, high)`, sorted, an edge once for each triangle
    /// that has it (degenerate edges left out).
    fn triangle_edges(&self) -> Vec<(u32, u32)> {
        let mut e: Vec<(u32, u32)> = self
            .triangles
            .iter()
            .flat_map(|&[a, b, c]| [(a, b), (b, c), (c, a)])
            .map(|(a, b)| if a < b { (a, b) } else { (b, a) })
            .filter(|(a, b)| a != b)
            .collect();
        e.sort_unstable();
        e
    }

    /// The edges used by exactly one triangle (the borders of holes and of open meshes),
    /// each as `(low, high)`, sorted.
    pub fn boundary_edges(&self) -> Vec<(u32, u32)> {
        let e = self.triangle_edges();
        let mut out = Vec::new();
        let mut i = 0;
        while i < e.len() {
            let mut j = i + 1;
            while j < e.len() && e[j] == e[i] {
                j += 1;
            }
            if j - i == 1 {
                out.push(e[i]);
            }
            i = j;
        }
        out
    }
}

/// Area-weighted per-vertex normals of `positions` under `triangles` (see
/// [`TriMesh::vertex_normals`]); indices must be in range.
pub fn compute_vertex_normals(
    positions: &[Vector3<f64>],
    triangles: &[[u32; 3]],
) -> Vec<Vector3<f64>> {
    let mut acc = vec![Vector3::zeros(); positions.len()];
    for &[a, b, c] in triangles {
        let (a, b, c) = (a as usize, b as usize, c as usize);
        if a >= positions.len() || b >= positions.len() || c >= positions.len() {
            continue;
        }
        let n = (positions[b] - positions[a]).cross(&(positions[c] - positions[a]));
        acc[a] += n;
        acc[b] += n;
        acc[c] += n;
    }
    acc.into_iter()
        .map(|n| {
            let l = n.norm();
            if l > 0.0 && l.is_finite() {
                n / l
            } else {
                Vector3::z()
            }
        })
        .collect()
}
