//! glTF 2.0 binary (`.glb`) export of a head with morph targets and a take that animates
//! them, for Blender, Unity, Unreal, three.js and VTuber tools.
//!
//! The file holds one mesh (positions, normals, and a primitive of triangles per
//! material; the vertices no triangle uses are left out), its morph targets as sparse accessors (only the vertices a shape moves),
//! `mesh.extras.targetNames` with the targets' names (ARKit's for an ARKit head: what
//! Blender and three.js name the shape keys by), one node, and, with a take, one
//! animation: a `weights` channel (one key a frame, linear) and, when the take has head
//! rotations, a `rotation` channel on the node. Positions are converted to metres
//! (`metres_per_unit`), glTF's unit; the axes are the puppet's (x right, y up, z towards
//! the viewer), which are glTF's.
//!
//! The JSON is written with `serde_json` and the binary container by hand (a 12-byte
//! header and two chunks, each padded to 4 bytes: the whole format, section 4.4 of the
//! specification). The Khronos glTF validator checks what this writes (`tests/gltf.rs`,
//! BENCHMARKS.md).

use nalgebra::{UnitQuaternion, Vector3};
use serde_json::{Value, json};

use crate::PuppetError;

/// A morph target: its name and the vertices it moves, as (vertex index, displacement in
/// the mesh's units), vertex indices increasing.
pub type MorphTarget = (String, Vec<(u32, [f32; 3])>);

/// Triangles of one material.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshPart {
    /// The material's name.
    pub name: String,
    /// Its base colour, linear RGB.
    pub colour: [f32; 3],
    /// Triangles, counter-clockwise seen from the front.
    pub triangles: Vec<[u32; 3]>,
}

/// A head to export.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphMesh {
    /// Vertex positions (the mesh's units).
    pub positions: Vec<Vector3<f64>>,
    /// Unit vertex normals, one a vertex.
    pub normals: Vec<Vector3<f64>>,
    /// The triangles by material: one glTF primitive each, sharing the vertices and the
    /// morph targets.
    pub parts: Vec<MeshPart>,
    /// Morph targets.
    pub targets: Vec<MorphTarget>,
    /// Metres per unit of the positions (0.01 for centimetres).
    pub metres_per_unit: f64,
    /// Names listed in `mesh.extras.unobserved` (targets the take cannot drive).
    pub unobserved: Vec<String>,
}

/// A take: one key a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphAnimation {
    /// Key times in seconds, increasing.
    pub times: Vec<f64>,
    /// Per key, one weight a target.
    pub weights: Vec<Vec<f64>>,
    /// Per key, the head's rotation (none: no rotation channel).
    pub rotations: Option<Vec<UnitQuaternion<f64>>>,
}

/// Appends `bytes` to the binary chunk as a buffer view (4-byte aligned); returns its
/// index.
fn view(bin: &mut Vec<u8>, views: &mut Vec<Value>, bytes: &[u8], target: Option<u32>) -> usize {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let mut v = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()});
    if let Some(t) = target {
        v["target"] = json!(t);
    }
    bin.extend_from_slice(bytes);
    views.push(v);
    views.len() - 1
}

fn f32_bytes(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}

fn u32_bytes(values: impl IntoIterator<Item = u32>) -> Vec<u8> {
    values.into_iter().flat_map(u32::to_le_bytes).collect()
}

/// Component-wise minimum and maximum of 3-vectors (zeros for none).
fn bounds(values: impl IntoIterator<Item = [f32; 3]>) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    let mut any = false;
    for v in values {
        any = true;
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    if any { (lo, hi) } else { ([0.0; 3], [0.0; 3]) }
}

const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// The `.glb` bytes of `mesh` and, if given, the take `animation`.
pub fn write_glb(
    mesh: &MorphMesh,
    animation: Option<&MorphAnimation>,
) -> Result<Vec<u8>, PuppetError> {
    let bad = |m: String| Err(PuppetError::Invalid(m));
    let n = mesh.positions.len();
    if mesh.normals.len() != n {
        return bad(format!("{} normals for {n} vertices", mesh.normals.len()));
    }
    if !(mesh.metres_per_unit.is_finite() && mesh.metres_per_unit > 0.0) {
        return bad(format!(
            "metres per unit {} must be positive",
            mesh.metres_per_unit
        ));
    }
    let all_triangles = || mesh.parts.iter().flat_map(|p| p.triangles.iter());
    if let Some(t) = all_triangles().find(|t| t.iter().any(|&v| v as usize >= n)) {
        return bad(format!("triangle {t:?} refers past the {n} vertices"));
    }
    // The vertices the triangles use, renumbered in order.
    let mut new_index = vec![u32::MAX; n];
    let mut kept = Vec::new();
    for t in all_triangles() {
        for &v in t {
            if new_index[v as usize] == u32::MAX {
                new_index[v as usize] = 0;
            }
        }
    }
    for (v, slot) in new_index.iter_mut().enumerate() {
        if *slot == 0 {
            *slot = kept.len() as u32;
            kept.push(v);
        }
    }
    if kept.is_empty() {
        return bad("the mesh has no triangles".into());
    }
    let s = mesh.metres_per_unit;
    let to_f32 = |p: &Vector3<f64>, scale: f64| {
        [
            (p.x * scale) as f32,
            (p.y * scale) as f32,
            (p.z * scale) as f32,
        ]
    };
    let positions: Vec<[f32; 3]> = kept
        .iter()
        .map(|&v| to_f32(&mesh.positions[v], s))
        .collect();
    if positions.iter().flatten().any(|v| !v.is_finite()) {
        return bad("a vertex position is not finite".into());
    }
    let normals: Vec<[f32; 3]> = kept
        .iter()
        .map(|&v| {
            let m = mesh.normals[v];
            let l = m.norm();
            if l.is_finite() && l > 0.0 {
                to_f32(&(m / l), 1.0)
            } else {
                [0.0, 0.0, 1.0]
            }
        })
        .collect();

    let mut bin = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let (lo, hi) = bounds(positions.iter().copied());
    let v = view(
        &mut bin,
        &mut views,
        &f32_bytes(positions.iter().flatten().copied()),
        Some(ARRAY_BUFFER),
    );
    accessors.push(json!({"bufferView": v, "componentType": FLOAT, "count": positions.len(), "type": "VEC3", "min": lo, "max": hi}));
    let v = view(
        &mut bin,
        &mut views,
        &f32_bytes(normals.iter().flatten().copied()),
        Some(ARRAY_BUFFER),
    );
    accessors.push(
        json!({"bufferView": v, "componentType": FLOAT, "count": normals.len(), "type": "VEC3"}),
    );
    // Morph targets: sparse over the zero displacement.
    let mut targets = Vec::new();
    for (name, moves) in &mesh.targets {
        let mut entries: Vec<(u32, [f32; 3])> = Vec::with_capacity(moves.len());
        for &(v, d) in moves {
            let Some(&k) = new_index.get(v as usize) else {
                return bad(format!(
                    "target {name}: vertex {v} is past the {n} vertices"
                ));
            };
            if k == u32::MAX || d == [0.0; 3] {
                continue;
            }
            if !d.iter().all(|x| x.is_finite()) {
                return bad(format!(
                    "target {name}: the displacement of vertex {v} is not finite"
                ));
            }
            entries.push((k, [d[0] * s as f32, d[1] * s as f32, d[2] * s as f32]));
        }
        entries.sort_by_key(|e| e.0);
        if let Some(w) = entries.windows(2).find(|w| w[0].0 == w[1].0) {
            return bad(format!(
                "target {name}: a vertex ({}) moves twice",
                kept[w[0].0 as usize]
            ));
        }
        // Zeros count towards the bounds wherever a vertex does not move.
        let (mut lo, mut hi) = bounds(entries.iter().map(|e| e.1));
        if entries.len() < positions.len() {
            for k in 0..3 {
                lo[k] = lo[k].min(0.0);
                hi[k] = hi[k].max(0.0);
            }
        }
        let mut a = json!({"componentType": FLOAT, "count": positions.len(), "type": "VEC3", "min": lo, "max": hi, "name": name});
        if !entries.is_empty() {
            let iv = view(
                &mut bin,
                &mut views,
                &u32_bytes(entries.iter().map(|e| e.0)),
                None,
            );
            let vv = view(
                &mut bin,
                &mut views,
                &f32_bytes(entries.iter().flat_map(|e| e.1)),
                None,
            );
            a["sparse"] = json!({
                "count": entries.len(),
                "indices": {"bufferView": iv, "componentType": UNSIGNED_INT},
                "values": {"bufferView": vv},
            });
        }
        accessors.push(a);
        targets.push(json!({"POSITION": accessors.len() - 1}));
    }
    let names: Vec<&str> = mesh.targets.iter().map(|t| t.0.as_str()).collect();
    let mut primitives = Vec::new();
    let mut materials = Vec::new();
    for part in mesh.parts.iter().filter(|p| !p.triangles.is_empty()) {
        let indices = part
            .triangles
            .iter()
            .flatten()
            .map(|&v| new_index[v as usize]);
        let v = view(
            &mut bin,
            &mut views,
            &u32_bytes(indices),
            Some(ELEMENT_ARRAY_BUFFER),
        );
        accessors.push(json!({"bufferView": v, "componentType": UNSIGNED_INT, "count": 3 * part.triangles.len(), "type": "SCALAR"}));
        let [r, g, b] = part.colour.map(|c| c.clamp(0.0, 1.0));
        materials.push(json!({
            "name": part.name,
            "pbrMetallicRoughness": {"baseColorFactor": [r, g, b, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.6},
        }));
        let mut primitive = json!({"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": accessors.len() - 1, "material": materials.len() - 1, "mode": 4});
        if !targets.is_empty() {
            primitive["targets"] = json!(targets);
        }
        primitives.push(primitive);
    }
    let mut gltf_mesh = json!({
        "name": "head",
        "primitives": primitives,
        "extras": {"targetNames": names, "unobserved": mesh.unobserved},
    });
    if !targets.is_empty() {
        gltf_mesh["weights"] = json!(vec![0.0; targets.len()]);
    }
    let mut root = json!({
        "asset": {"version": "2.0", "generator": "facecap"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "head", "mesh": 0}],
        "meshes": [gltf_mesh],
        "materials": materials,
    });

    if let Some(anim) = animation {
        let keys = anim.times.len();
        if keys == 0 {
            return bad("the take has no frames".into());
        }
        if anim.times.iter().any(|t| !t.is_finite() || *t < 0.0) {
            return bad("a frame time is negative or not finite".into());
        }
        if let Some(i) = anim.times.windows(2).position(|w| w[1] <= w[0]) {
            return bad(format!(
                "frame times must increase: {} then {}",
                anim.times[i],
                anim.times[i + 1]
            ));
        }
        if anim.weights.len() != keys {
            return bad(format!(
                "{} weight rows for {keys} frame times",
                anim.weights.len()
            ));
        }
        if let Some((i, r)) = anim
            .weights
            .iter()
            .enumerate()
            .find(|(_, r)| r.len() != mesh.targets.len())
        {
            return bad(format!(
                "frame {i} has {} weights for {} targets",
                r.len(),
                mesh.targets.len()
            ));
        }
        let times: Vec<f32> = anim.times.iter().map(|&t| t as f32).collect();
        let v = view(
            &mut bin,
            &mut views,
            &f32_bytes(times.iter().copied()),
            None,
        );
        accessors.push(json!({"bufferView": v, "componentType": FLOAT, "count": keys, "type": "SCALAR", "min": [times[0]], "max": [times[keys - 1]]}));
        let input = accessors.len() - 1;
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        if !mesh.targets.is_empty() {
            let w = anim
                .weights
                .iter()
                .flatten()
                .map(|&w| w.clamp(0.0, 1.0) as f32);
            let v = view(&mut bin, &mut views, &f32_bytes(w), None);
            accessors.push(json!({"bufferView": v, "componentType": FLOAT, "count": keys * mesh.targets.len(), "type": "SCALAR"}));
            samplers.push(
                json!({"input": input, "output": accessors.len() - 1, "interpolation": "LINEAR"}),
            );
            channels.push(
                json!({"sampler": samplers.len() - 1, "target": {"node": 0, "path": "weights"}}),
            );
        }
        if let Some(rot) = &anim.rotations {
            if rot.len() != keys {
                return bad(format!(
                    "{} head rotations for {keys} frame times",
                    rot.len()
                ));
            }
            let q = rot.iter().flat_map(|q| {
                let c = q.coords;
                [c.x as f32, c.y as f32, c.z as f32, c.w as f32]
            });
            let v = view(&mut bin, &mut views, &f32_bytes(q), None);
            accessors.push(
                json!({"bufferView": v, "componentType": FLOAT, "count": keys, "type": "VEC4"}),
            );
            samplers.push(
                json!({"input": input, "output": accessors.len() - 1, "interpolation": "LINEAR"}),
            );
            channels.push(
                json!({"sampler": samplers.len() - 1, "target": {"node": 0, "path": "rotation"}}),
            );
        }
        root["animations"] = json!([{"name": "take", "samplers": samplers, "channels": channels}]);
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    root["buffers"] = json!([{"byteLength": bin.len()}]);
    root["bufferViews"] = json!(views);
    root["accessors"] = json!(accessors);

    glb_container(&root, bin)
}

/// The `.glb` container of a glTF JSON document and its binary chunk: the 12-byte
/// header, the JSON chunk padded with spaces and the BIN chunk padded with zeros to 4
/// bytes (the specification's section 4.4).
pub fn glb_container(root: &Value, mut bin: Vec<u8>) -> Result<Vec<u8>, PuppetError> {
    let mut text = serde_json::to_vec(root).map_err(|e| PuppetError::Invalid(e.to_string()))?;
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let Ok(total32) = u32::try_from(total) else {
        return Err(PuppetError::Invalid(format!(
            "{total} bytes is more than a .glb can hold (4 GiB)"
        )));
    };
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
}

/// The two chunks of a `.glb`: its JSON and its binary chunk (empty if it has none);
/// an error names what is wrong with the container.
pub fn read_glb(bytes: &[u8]) -> Result<(Value, Vec<u8>), PuppetError> {
    let bad = |m: &str| PuppetError::Invalid(format!("not a glTF binary: {m}"));
    let u32_at = |i: usize| -> Result<u32, PuppetError> {
        bytes
            .get(i..i + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .ok_or_else(|| bad("truncated"))
    };
    if bytes.get(0..4) != Some(b"glTF") {
        return Err(bad("no glTF magic"));
    }
    if u32_at(4)? != 2 {
        return Err(bad("not version 2"));
    }
    if u32_at(8)? as usize != bytes.len() {
        return Err(bad("the header's length is not the file's"));
    }
    let json_len = u32_at(12)? as usize;
    if bytes.get(16..20) != Some(b"JSON") {
        return Err(bad("the first chunk is not JSON"));
    }
    let text = bytes
        .get(20..20 + json_len)
        .ok_or_else(|| bad("truncated JSON chunk"))?;
    let json: Value = serde_json::from_slice(text)
        .map_err(|e| PuppetError::Invalid(format!("glTF JSON: {e}")))?;
    let at = 20 + json_len;
    let bin = if at < bytes.len() {
        let len = u32_at(at)? as usize;
        if bytes.get(at + 4..at + 8) != Some(b"BIN\0") {
            return Err(bad("the second chunk is not BIN"));
        }
        bytes
            .get(at + 8..at + 8 + len)
            .ok_or_else(|| bad("truncated BIN chunk"))?
            .to_vec()
    } else {
        Vec::new()
    };
    Ok((json, bin))
}

/// The most frames [`keyframe_take`] makes morph targets of (a glTF viewer keeps every
/// target; longer takes go to the PC2 point cache).
pub const MAX_KEYFRAME_TARGETS: usize = 2000;

/// A take of posed meshes (a string-driven puppet) as a glTF head and animation: one
/// morph target per frame (its displacement from `mesh`'s rest positions, named after
/// the frame), keyed one at a time at `fps`, so that the linear interpolation between two
/// keys is the linear blend of the two frames' positions. Parts by material, with the
/// materials' colours; positions in metres with `metres_per_unit`.
pub fn keyframe_take(
    mesh: &facecap_mesh::TriMesh,
    frames: &[Vec<[f32; 3]>],
    names: &[String],
    fps: f64,
    metres_per_unit: f64,
) -> Result<(MorphMesh, MorphAnimation), PuppetError> {
    let bad = |m: String| Err(PuppetError::Invalid(m));
    if frames.is_empty() {
        return bad("the take has no frames".into());
    }
    if frames.len() > MAX_KEYFRAME_TARGETS {
        return bad(format!(
            "{} frames: at most {MAX_KEYFRAME_TARGETS} become morph targets (write a PC2 point cache for longer takes)",
            frames.len()
        ));
    }
    if !(fps.is_finite() && fps > 0.0) {
        return bad(format!("frame rate {fps} must be positive"));
    }
    let nv = mesh.positions.len();
    if let Some((k, f)) = frames.iter().enumerate().find(|(_, f)| f.len() != nv) {
        return bad(format!(
            "frame {k} has {} positions, the mesh {nv}",
            f.len()
        ));
    }
    let targets = frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let moves = f
                .iter()
                .zip(&mesh.positions)
                .enumerate()
                .filter_map(|(v, (p, r))| {
                    let d = [
                        (f64::from(p[0]) - r.x) as f32,
                        (f64::from(p[1]) - r.y) as f32,
                        (f64::from(p[2]) - r.z) as f32,
                    ];
                    d.iter().any(|c| c.abs() > 1e-6).then_some((v as u32, d))
                })
                .collect();
            let name = names.get(k).cloned().unwrap_or_else(|| format!("frame{k}"));
            (name, moves)
        })
        .collect::<Vec<MorphTarget>>();
    let parts = mesh
        .parts
        .iter()
        .map(|p| MeshPart {
            name: p
                .material
                .and_then(|i| mesh.materials.get(i))
                .map_or_else(|| p.name.clone(), |m| m.name.clone()),
            colour: mesh.part_colour(p),
            triangles: mesh.triangles[p.triangles.clone()].to_vec(),
        })
        .collect();
    let n = frames.len();
    let weights = (0..n)
        .map(|k| (0..n).map(|j| if j == k { 1.0 } else { 0.0 }).collect())
        .collect();
    Ok((
        MorphMesh {
            positions: mesh.positions.clone(),
            normals: mesh
                .normals
                .clone()
                .unwrap_or_else(|| vec![Vector3::z(); nv]),
            parts,
            targets,
            metres_per_unit,
            unobserved: Vec::new(),
        },
        MorphAnimation {
            times: (0..n).map(|k| k as f64 / fps).collect(),
            weights,
            rotations: None,
        },
    ))
}
