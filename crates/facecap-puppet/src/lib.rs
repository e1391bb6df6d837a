//! Digital puppetry (thesis chapter 11): a polygon face, "the puppet", moved by strings
//! tied to captured landmarks.
//!
//! This crate owns everything between a stream of 3D control shapes (`.asf3d`, one per
//! frame) and the animated vertex positions of a puppet mesh:
//!
//! * [`strings`]: the strings file tying each landmark of a scheme to a puppet vertex,
//!   made from vertex lists, 3D points or ray picking ([`strings::pick_vertex`]);
//! * [`weights`]: Shepard inverse-distance weights over the 4 nearest landmarks and the
//!   mouth split that keeps the lips apart (sections 11.4, 11.6);
//! * [`rbf`]: a polyharmonic radial-basis-function deformer with an affine term and
//!   surface distances, solved once at bind time;
//! * [`animate`]: the runtime mapping from control shapes to landmark translations
//!   (Procrustes alignment to the puppet's neutral landmarks, width/height/depth ratios;
//!   section 11.5);
//! * [`pc2`]: Blender PC2 point-cache export;
//! * [`ict`]: readers for the ICT FaceKit test puppet (landmark map, blendshapes).
//!
//! [`Puppet`] binds a mesh, its strings and a [`Deformer`].
//!
//! The default deformer is [`DeformKind::Rbf`]: driving the ICT FaceKit neutral mesh with
//! the landmarks of its own 57 expression blendshapes, it reproduces the true blendshape
//! meshes with a lower mean and 95th-percentile vertex error than the thesis's Shepard
//! weights (mean 0.026 cm vs 0.040 cm, 95th percentile 0.134 vs 0.213 cm over the
//! full face area; see the crate README and the `ict_blendshapes` test).
//!
//! ```
//! use facecap_mesh::TriMesh;
//! use facecap_puppet::{DeformKind, Puppet, strings::Strings};
//! use nalgebra::Vector3;
//!
//! // A 5 x 5 grid; strings on its four corners and centre.
//! let mut pos = Vec::new();
//! for y in 0..5 { for x in 0..5 { pos.push(Vector3::new(x as f64, y as f64, 0.1 * (x * y) as f64)); } }
//! let mut tris = Vec::new();
//! for y in 0..4u32 { for x in 0..4u32 {
//!     let v = y * 5 + x;
//!     tris.push([v, v + 1, v + 6]);
//!     tris.push([v, v + 6, v + 5]);
//! } }
//! let mesh = TriMesh::from_triangles(pos, tris).unwrap();
//! let strings = Strings::from_vertices("grid", vec![0, 4, 20, 24, 12]);
//! let puppet = Puppet::bind(mesh, strings, None, DeformKind::Idw(Default::default())).unwrap();
//! // Move the centre landmark up by 1: its vertex follows exactly.
//! let mut t = vec![Vector3::zeros(); 5];
//! t[4] = Vector3::new(0.0, 0.0, 1.0);
//! let posed = puppet.pose(&t).unwrap();
//! assert!((posed[12] - puppet.mesh.positions[12] - t[4]).norm() < 1e-6);
//! ```

pub mod animate;
pub mod arkit;
pub mod avatar;
pub mod editor;
pub mod gltf;
pub mod ict;
pub mod live;
pub mod pc2;
pub mod rbf;
pub mod strings;
pub mod take;
pub mod vmc;
pub mod weights;

use facecap_core::fsutil::{FileError, LineError};
use facecap_core::scheme::Scheme;
use facecap_mesh::{Adjacency, TriMesh};
use nalgebra::Vector3;

pub use animate::{Animator, to_puppet_axes};
pub use rbf::{RbfDeformer, RbfKernel, RbfMetric, RbfOptions};
pub use strings::Strings;
pub use weights::{IdwOptions, IdwWeights, LipSide, LipSplit};

/// What can go wrong in the puppet crate.
#[derive(Debug, thiserror::Error)]
pub enum PuppetError {
    /// A file could not be read or written.
    #[error(transparent)]
    Io(#[from] FileError),
    /// A line of a file is malformed.
    #[error(transparent)]
    Parse(#[from] LineError),
    /// A control shape has the wrong number of landmarks.
    #[error("{what} has {found} landmarks, the puppet's strings have {expected}")]
    LandmarkCount {
        /// Which shape.
        what: String,
        /// Its landmark count.
        found: usize,
        /// The strings' landmark count.
        expected: usize,
    },
    /// Procrustes alignment failed.
    #[error("cannot align {0}")]
    Align(String),
    /// A mesh error.
    #[error(transparent)]
    Mesh(#[from] facecap_mesh::MeshError),
    /// Inconsistent input.
    #[error("{0}")]
    Invalid(String),
}

/// Which deformer a puppet uses, with its options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DeformKind {
    /// Shepard weights (the thesis); the mouth split applies when a scheme is given.
    Idw(IdwOptions),
    /// Radial basis functions.
    Rbf(RbfOptions),
}

impl Default for DeformKind {
    /// RBF with surface distances: the better of the two on the ICT blendshape comparison.
    fn default() -> Self {
        DeformKind::Rbf(RbfOptions::default())
    }
}

/// A bound deformer: landmark translations in, vertex displacements out.
#[derive(Debug, Clone, PartialEq)]
pub enum Deformer {
    /// Shepard weights.
    Idw(IdwWeights),
    /// Radial basis functions.
    Rbf(RbfDeformer),
}

impl Deformer {
    /// Adds the vertex displacements for `translations` (one per landmark) to `out`.
    pub fn displace(&self, translations: &[Vector3<f32>], out: &mut [Vector3<f32>]) {
        match self {
            Deformer::Idw(w) => w.displace(translations, out),
            Deformer::Rbf(r) => r.displace(translations, out),
        }
    }

    /// The coefficient (weight) vertex `v` gives landmark `l`.
    pub fn coefficient(&self, v: usize, l: usize) -> f32 {
        match self {
            Deformer::Idw(w) => w.weight(v, l),
            Deformer::Rbf(r) => r.coefficient(v, l),
        }
    }
}

/// A puppet: mesh, strings, neutral landmarks and a bound deformer.
#[derive(Debug, Clone)]
pub struct Puppet {
    /// The neutral mesh.
    pub mesh: TriMesh,
    /// The strings.
    pub strings: Strings,
    /// The neutral landmark shape L_base.
    pub l_base: Vec<Vector3<f64>>,
    /// The edge graph of the mesh.
    pub adjacency: Adjacency,
    /// The mouth split (when a scheme with lip groups was given and the deformer uses it).
    pub lip_split: Option<LipSplit>,
    /// The deformer.
    pub deformer: Deformer,
    /// Rest positions as f32 (the base the displacements are added to).
    rest_f32: Vec<Vector3<f32>>,
}

impl Puppet {
    /// Binds a deformer to a mesh and its strings. With a `scheme` (which must have as many
    /// points as there are strings) the IDW deformer applies the mouth split.
    pub fn bind(
        mesh: TriMesh,
        strings: Strings,
        scheme: Option<&Scheme>,
        kind: DeformKind,
    ) -> Result<Puppet, PuppetError> {
        let l_base = strings.l_base(&mesh)?;
        if let Some(s) = scheme
            && s.points() != strings.len()
        {
            return Err(PuppetError::Invalid(format!(
                "scheme '{}' has {} points but the strings have {}",
                s.name(),
                s.points(),
                strings.len()
            )));
        }
        let adjacency = Adjacency::from_mesh(&mesh);
        let anchors: Vec<Vector3<f64>> = strings
            .vertices
            .iter()
            .map(|&v| mesh.positions[v as usize])
            .collect();
        let mut lip_split = None;
        let wants_split = match kind {
            DeformKind::Idw(_) => true,
            DeformKind::Rbf(o) => o.lip_split,
        };
        if let (true, Some(s)) = (wants_split, scheme) {
            lip_split = Some(LipSplit::compute(
                &mesh,
                &adjacency,
                s,
                &strings.vertices,
                &anchors,
            )?);
        }
        let deformer = match kind {
            DeformKind::Idw(opt) => Deformer::Idw(IdwWeights::compute(
                &mesh.positions,
                &anchors,
                lip_split.as_ref(),
                opt,
            )?),
            DeformKind::Rbf(opt) => Deformer::Rbf(RbfDeformer::bind(
                &mesh.positions,
                &adjacency,
                &strings.vertices,
                lip_split.as_ref(),
                opt,
            )?),
        };
        let rest_f32 = mesh
            .positions
            .iter()
            .map(|p| Vector3::new(p.x as f32, p.y as f32, p.z as f32))
            .collect();
        Ok(Puppet {
            mesh,
            strings,
            l_base,
            adjacency,
            lip_split,
            deformer,
            rest_f32,
        })
    }

    /// Number of landmarks (strings).
    pub fn landmark_count(&self) -> usize {
        self.strings.len()
    }

    /// Writes the posed vertex positions for `translations` into `out` (resized to the
    /// vertex count), in f32 for rendering. The per-frame hot path.
    pub fn pose_into(
        &self,
        translations: &[Vector3<f64>],
        out: &mut Vec<Vector3<f32>>,
    ) -> Result<(), PuppetError> {
        if translations.len() != self.landmark_count() {
            return Err(PuppetError::LandmarkCount {
                what: "the translation list".into(),
                found: translations.len(),
                expected: self.landmark_count(),
            });
        }
        let t: Vec<Vector3<f32>> = translations
            .iter()
            .map(|t| Vector3::new(t.x as f32, t.y as f32, t.z as f32))
            .collect();
        if out.len() != self.rest_f32.len() {
            out.resize(self.rest_f32.len(), Vector3::zeros());
        }
        out.copy_from_slice(&self.rest_f32);
        self.deformer.displace(&t, out);
        Ok(())
    }

    /// The posed vertex positions for `translations`, in f64.
    pub fn pose(&self, translations: &[Vector3<f64>]) -> Result<Vec<Vector3<f64>>, PuppetError> {
        let mut out = Vec::new();
        self.pose_into(translations, &mut out)?;
        Ok(out
            .iter()
            .zip(&self.rest_f32)
            .zip(&self.mesh.positions)
            .map(|((o, r), p)| p + (o - r).cast::<f64>())
            .collect())
    }
}

/// Opens a mouth that the mesh closes with triangles (MediaPipe's canonical face): removes
/// every triangle whose three corners all lie on the inner lip loop `inner_lip_vertices`.
/// Vertex numbering is kept. Returns the number of triangles removed.
pub fn open_mouth(mesh: &mut TriMesh, inner_lip_vertices: &[u32]) -> usize {
    let set: std::collections::HashSet<u32> = inner_lip_vertices.iter().copied().collect();
    mesh.retain_triangles(|_, t| !t.iter().all(|v| set.contains(v)))
}
