//! Readers for the ICT FaceKit test puppet (USC ICT, MIT licence): its 68 landmark
//! vertices (`vertex_indices.json`, iBUG-68 order) and its expression blendshapes
//! (`blendshapes.tar.gz`, one `.obj` per expression on the neutral mesh's topology).
//!
//! Nothing of the FaceKit is part of facecap; these functions read a copy at run time.

use crate::PuppetError;
use crate::strings::Strings;
use facecap_mesh::TriMesh;
use nalgebra::Vector3;
use std::path::Path;

/// ICT vertex ranges of the README's "Full face area" (vertices 0..9409) and "Narrow face
/// area" (0..6706), the regions where expression blendshapes move the skin.
pub const FULL_FACE_VERTICES: std::ops::Range<usize> = 0..9409;
/// See [`FULL_FACE_VERTICES`].
pub const NARROW_FACE_VERTICES: std::ops::Range<usize> = 0..6706;

/// The 68 landmark vertices of `vertex_indices.json` (`idx_to_landmark_verts`), in
/// iBUG-68 order.
pub fn read_landmark_vertices(path: impl AsRef<Path>) -> Result<Vec<u32>, PuppetError> {
    let path = path.as_ref();
    let text = facecap_core::fsutil::read_to_string(path)?;
    let bad = |m: String| PuppetError::Invalid(format!("{}: {m}", path.display()));
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let list = v
        .get("idx_to_landmark_verts")
        .and_then(|x| x.as_array())
        .ok_or_else(|| bad("no 'idx_to_landmark_verts' list".into()))?;
    list.iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_u64()
                .and_then(|x| u32::try_from(x).ok())
                .ok_or_else(|| bad(format!("idx_to_landmark_verts[{i}] is not a vertex index")))
        })
        .collect()
}

/// iBUG-68 strings for the ICT neutral mesh from `vertex_indices.json`.
pub fn ibug68_strings(path: impl AsRef<Path>) -> Result<Strings, PuppetError> {
    let v = read_landmark_vertices(path)?;
    if v.len() != 68 {
        return Err(PuppetError::Invalid(format!(
            "idx_to_landmark_verts has {} entries, iBUG-68 needs 68",
            v.len()
        )));
    }
    let mut s = Strings::from_vertices("ibug-68", v);
    s.mesh = Some("generic_neutral_mesh.obj".into());
    Ok(s)
}

/// The neutral mesh of the FaceKit in `dir` (`generic_neutral_mesh.obj`) and its iBUG-68
/// strings (`vertex_indices.json`, [`ibug68_strings`]).
pub fn read_neutral(dir: &Path) -> Result<(TriMesh, Strings), PuppetError> {
    let mesh = TriMesh::load_obj(dir.join("generic_neutral_mesh.obj"))?;
    let strings = ibug68_strings(dir.join("vertex_indices.json"))?;
    Ok((mesh, strings))
}

/// A named set of vertex positions (one blendshape).
pub type NamedShape = facecap_mesh::archive::NamedPositions;

/// What [`evaluate_blendshapes`] returns: one row per blendshape, then the pooled vertex
/// errors of the deformed meshes and of the neutral mesh.
pub type Evaluation = (Vec<BlendshapeError>, Vec<f64>, Vec<f64>);

/// The blendshapes of `blendshapes.tar.gz`: (expression name, vertex positions), sorted by
/// name (`facecap_mesh::archive::read_obj_archive`).
pub fn read_blendshapes(path: impl AsRef<Path>) -> Result<Vec<NamedShape>, PuppetError> {
    Ok(facecap_mesh::archive::read_obj_archive(path.as_ref())?)
}

/// The vertex errors of one deformed blendshape against the true one.
#[derive(Debug, Clone, PartialEq)]
pub struct BlendshapeError {
    /// Expression name.
    pub name: String,
    /// Mean vertex error (mesh units) over the evaluated vertices.
    pub mean: f64,
    /// 95th-percentile vertex error.
    pub p95: f64,
    /// Largest vertex error.
    pub max: f64,
    /// The same three for the undeformed neutral mesh (how far the expression moves).
    pub neutral_mean: f64,
    /// 95th percentile of the neutral mesh's error.
    pub neutral_p95: f64,
}

/// The `q`-quantile (0..=1) of `values` (sorted in place; nearest rank).
pub fn quantile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_unstable_by(f64::total_cmp);
    let i = ((q * values.len() as f64).ceil() as usize).clamp(1, values.len()) - 1;
    values[i]
}

/// Drives `puppet` (bound to the neutral mesh) with the landmark positions of each
/// blendshape (translations `B[v_i] − N[v_i]` of the string vertices, no alignment) and
/// measures the deformed mesh against the true blendshape over `vertices`. Returns one
/// row per blendshape and the pooled errors of all rows (deformed, neutral).
pub fn evaluate_blendshapes(
    puppet: &crate::Puppet,
    blendshapes: &[NamedShape],
    vertices: std::ops::Range<usize>,
) -> Result<Evaluation, PuppetError> {
    let nv = puppet.mesh.vertex_count();
    if vertices.end > nv {
        return Err(PuppetError::Invalid(format!(
            "evaluation range {vertices:?} exceeds the mesh's {nv} vertices"
        )));
    }
    let mut rows = Vec::new();
    let mut pooled = Vec::new();
    let mut pooled_neutral = Vec::new();
    for (name, target) in blendshapes {
        if target.len() != nv {
            return Err(PuppetError::Invalid(format!(
                "blendshape {name} has {} vertices, the puppet {nv}",
                target.len()
            )));
        }
        let t: Vec<Vector3<f64>> = puppet
            .strings
            .vertices
            .iter()
            .map(|&v| target[v as usize] - puppet.mesh.positions[v as usize])
            .collect();
        let posed = puppet.pose(&t)?;
        let mut e: Vec<f64> = vertices
            .clone()
            .map(|v| (posed[v] - target[v]).norm())
            .collect();
        let mut e0: Vec<f64> = vertices
            .clone()
            .map(|v| (puppet.mesh.positions[v] - target[v]).norm())
            .collect();
        pooled.extend_from_slice(&e);
        pooled_neutral.extend_from_slice(&e0);
        let mean = e.iter().sum::<f64>() / e.len().max(1) as f64;
        let neutral_mean = e0.iter().sum::<f64>() / e0.len().max(1) as f64;
        let max = e.iter().copied().fold(0.0, f64::max);
        rows.push(BlendshapeError {
            name: name.clone(),
            mean,
            p95: quantile(&mut e, 0.95),
            max,
            neutral_mean,
            neutral_p95: quantile(&mut e0, 0.95),
        });
    }
    Ok((rows, pooled, pooled_neutral))
}
