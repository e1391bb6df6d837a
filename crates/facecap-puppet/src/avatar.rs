//! Avatars: a glTF 2.0 mesh (`.glb`, or `.gltf` with its buffers) whose morph targets
//! carry ARKit's blendshape names, driven by solved ARKit weights
//! ([`crate::arkit`]). This is how a tracked take moves a head made in another tool (a
//! VTuber model, a character exported from Blender, facecap's own `.glb` export).
//!
//! Reading ([`Avatar::read`], with the `gltf` crate): every triangle primitive of every
//! mesh in the default scene (else the first; else every node), with its node's world
//! transform applied to the positions and the targets' displacements (skinning is not
//! applied: a skinned model is read in its bind pose); vertices shared by primitives
//! (one position accessor) are read once. The target names come from
//! `mesh.extras.targetNames` (the convention of Blender, three.js and Unity's importers);
//! a mesh without them has unnamed targets, which nothing drives. Materials give their
//! base colour factor (textures are not read: the puppet renderer draws colours). Every
//! accessor's byte range is checked against its buffer before it is read.
//!
//! Driving ([`Avatar::drive`]): a target whose name is an ARKit name (compared without
//! case, so Live Link's `JawOpen` is `jawOpen`) follows that weight; targets of the same
//! name in several meshes move together.

use std::collections::BTreeMap;
use std::path::Path;

use ::gltf::mesh::Mode;
use facecap_mesh::{Material, Part, TriMesh};
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use crate::PuppetError;
use crate::arkit::ARKIT_NAMES;

/// The largest file read (bytes): an avatar is a few megabytes.
pub const MAX_AVATAR_BYTES: u64 = 1 << 30;

/// A glTF mesh with named morph targets.
#[derive(Debug, Clone)]
pub struct Avatar {
    /// Every triangle of the scene, one part per primitive, in the file's units (metres
    /// by glTF's convention) and axes (y up, +z towards the viewer: the puppet's).
    pub mesh: TriMesh,
    /// The morph targets by name (unnamed ones as `target N`): the vertices each moves
    /// and by how much, vertex indices increasing.
    pub targets: Vec<crate::gltf::MorphTarget>,
}

/// How an avatar's targets follow ARKit weights: per target, the ARKit index that drives
/// it.
#[derive(Debug, Clone, PartialEq)]
pub struct Retarget {
    /// `(target index, ARKit index)` for every driven target.
    pub driven: Vec<(usize, usize)>,
    /// Names of the targets no ARKit weight drives.
    pub undriven: Vec<String>,
    /// ARKit names with no target in the avatar.
    pub missing: Vec<&'static str>,
}

fn bad(path: &Path, what: impl std::fmt::Display) -> PuppetError {
    PuppetError::Invalid(format!("{}: {what}", path.display()))
}

/// Checks that an accessor's elements lie inside its buffer view and the view inside
/// its buffer (the `gltf` crate's readers slice without checking).
fn check_accessor(
    path: &Path,
    accessor: &::gltf::Accessor,
    buffers: &[::gltf::buffer::Data],
    what: &str,
) -> Result<(), PuppetError> {
    let elem = accessor.size();
    let count = accessor.count();
    let check_view =
        |view: &::gltf::buffer::View, offset: usize, stride: usize, n: usize, size: usize| {
            let data = buffers.get(view.buffer().index()).ok_or_else(|| {
                bad(
                    path,
                    format!("{what}: buffer {} missing", view.buffer().index()),
                )
            })?;
            let end_view = view.offset().checked_add(view.length());
            if end_view.is_none_or(|e| e > data.len()) {
                return Err(bad(
                    path,
                    format!("{what}: buffer view {} runs past its buffer", view.index()),
                ));
            }
            if n > 0 {
                let last = (n - 1)
                    .checked_mul(stride)
                    .and_then(|x| x.checked_add(offset))
                    .and_then(|x| x.checked_add(size));
                if last.is_none_or(|l| l > view.length()) {
                    return Err(bad(
                        path,
                        format!(
                            "{what}: accessor {} ({n} elements) runs past its buffer view",
                            accessor.index()
                        ),
                    ));
                }
            }
            Ok(())
        };
    if let Some(view) = accessor.view() {
        let stride = view.stride().unwrap_or(elem).max(elem);
        check_view(&view, accessor.offset(), stride, count, elem)?;
    }
    if let Some(sparse) = accessor.sparse() {
        let n = sparse.count();
        if n > count {
            return Err(bad(path, format!("{what}: sparse count {n} over {count}")));
        }
        let idx = sparse.indices();
        let isize = match idx.index_type() {
            ::gltf::accessor::sparse::IndexType::U8 => 1,
            ::gltf::accessor::sparse::IndexType::U16 => 2,
            ::gltf::accessor::sparse::IndexType::U32 => 4,
        };
        check_view(&idx.view(), idx.offset(), isize, n, isize)?;
        let vals = sparse.values();
        check_view(&vals.view(), vals.offset(), elem, n, elem)?;
    }
    Ok(())
}

impl Avatar {
    /// Reads a `.glb` or `.gltf` (buffers beside it, or embedded as data URIs).
    pub fn read(path: &Path) -> Result<Avatar, PuppetError> {
        let io = |e: std::io::Error| PuppetError::Io(facecap_core::fsutil::FileError::at(path)(e));
        let len = std::fs::metadata(path).map_err(io)?.len();
        if len > MAX_AVATAR_BYTES {
            return Err(bad(
                path,
                format!("{len} bytes, over the 1 GiB an avatar may have"),
            ));
        }
        let bytes = std::fs::read(path).map_err(io)?;
        let ::gltf::Gltf { document, blob } =
            ::gltf::Gltf::from_slice_without_validation(&bytes)
                .map_err(|e| bad(path, format!("not glTF 2.0: {e}")))?;
        // The `gltf` crate's validation, except that an accessor may have no buffer view
        // (the specification's all-zero accessor, which facecap writes for a target that
        // moves nothing).
        {
            use ::gltf::json::validation::Validate;
            let root = document.as_json();
            let mut errors = Vec::new();
            root.validate(root, ::gltf::json::Path::new, &mut |p, e| {
                let p = p();
                let zero = p.as_str().starts_with("accessors[")
                    && p.as_str().ends_with("].bufferView")
                    && matches!(e, ::gltf::json::validation::Error::Missing);
                if !zero {
                    errors.push(format!("{p}: {e}"));
                }
            });
            if !errors.is_empty() {
                return Err(bad(path, format!("invalid glTF: {}", errors.join("; "))));
            }
        }
        let buffers = ::gltf::import_buffers(&document, path.parent(), blob)
            .map_err(|e| bad(path, format!("its buffers: {e}")))?;
        // The `gltf` readers index their slices; a file that still gets past the checks
        // below with a bad range is reported, not a crash.
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            Self::from_document(path, &document, &buffers)
        }))
        .unwrap_or_else(|_| Err(bad(path, "malformed accessor data")))
    }

    fn from_document(
        path: &Path,
        document: &::gltf::Document,
        buffers: &[::gltf::buffer::Data],
    ) -> Result<Avatar, PuppetError> {
        // The nodes to draw, with their world transforms.
        let mut stack: Vec<(::gltf::Node, Matrix4<f64>)> = Vec::new();
        let roots: Vec<::gltf::Node> = match document
            .default_scene()
            .or_else(|| document.scenes().next())
        {
            Some(scene) => scene.nodes().collect(),
            None => document.nodes().collect(),
        };
        for n in roots {
            stack.push((n, Matrix4::identity()));
        }
        let mut positions: Vec<Vector3<f64>> = Vec::new();
        let mut triangles: Vec<[u32; 3]> = Vec::new();
        let mut parts: Vec<Part> = Vec::new();
        let mut materials: Vec<Material> = Vec::new();
        let mut material_of: BTreeMap<Option<usize>, usize> = BTreeMap::new();
        let mut targets: Vec<(String, BTreeMap<u32, [f32; 3]>)> = Vec::new();
        // (node, position accessor) -> first vertex, so shared vertices are read once.
        let mut placed: BTreeMap<(usize, usize), u32> = BTreeMap::new();
        let mut visited = 0usize;
        while let Some((node, parent)) = stack.pop() {
            visited += 1;
            if visited > 100_000 {
                return Err(bad(path, "more than 100000 nodes (a cycle?)"));
            }
            let m: [[f32; 4]; 4] = node.transform().matrix();
            let local = Matrix4::from_fn(|r, c| m[c][r] as f64);
            let world = parent * local;
            for child in node.children() {
                stack.push((child, world));
            }
            let Some(mesh) = node.mesh() else { continue };
            let linear: Matrix3<f64> = world.fixed_view::<3, 3>(0, 0).into_owned();
            let names: Vec<String> = mesh
                .extras()
                .as_ref()
                .and_then(|raw| serde_json::from_str::<serde_json::Value>(raw.get()).ok())
                .and_then(|v| {
                    v.get("targetNames").and_then(|t| t.as_array()).map(|a| {
                        a.iter()
                            .map(|s| s.as_str().unwrap_or("").to_string())
                            .collect()
                    })
                })
                .unwrap_or_default();
            for prim in mesh.primitives() {
                if prim.mode() != Mode::Triangles {
                    continue;
                }
                let Some(pos_acc) = prim.get(&::gltf::Semantic::Positions) else {
                    continue;
                };
                let what = format!("mesh {} primitive {}", mesh.index(), prim.index());
                check_accessor(path, &pos_acc, buffers, &what)?;
                if let Some(i) = prim.indices() {
                    check_accessor(path, &i, buffers, &what)?;
                }
                for t in prim.morph_targets() {
                    if let Some(a) = t.positions() {
                        check_accessor(path, &a, buffers, &what)?;
                        if a.count() != pos_acc.count() {
                            return Err(bad(
                                path,
                                format!(
                                    "{what}: a morph target has {} positions, the primitive {}",
                                    a.count(),
                                    pos_acc.count()
                                ),
                            ));
                        }
                    }
                }
                let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
                let key = (node.index(), pos_acc.index());
                let n = pos_acc.count();
                let fresh = !placed.contains_key(&key);
                let first = *placed.entry(key).or_insert(positions.len() as u32);
                if fresh {
                    let Some(read) = reader.read_positions() else {
                        return Err(bad(path, format!("{what}: unreadable positions")));
                    };
                    for p in read {
                        let q = world * Vector4::new(p[0] as f64, p[1] as f64, p[2] as f64, 1.0);
                        positions.push(Vector3::new(q.x, q.y, q.z) / q.w);
                    }
                    if positions.len() > u32::MAX as usize / 2 {
                        return Err(bad(path, "too many vertices"));
                    }
                    for (k, t) in reader.read_morph_targets().enumerate() {
                        let name = names
                            .get(k)
                            .filter(|s| !s.is_empty())
                            .cloned()
                            .unwrap_or_else(|| format!("target {k}"));
                        let slot = match targets.iter().position(|(n, _)| *n == name) {
                            Some(s) => s,
                            None => {
                                targets.push((name, BTreeMap::new()));
                                targets.len() - 1
                            }
                        };
                        if let Some(d) = t.0 {
                            for (v, d) in d.enumerate() {
                                if d == [0.0; 3] {
                                    continue;
                                }
                                let w =
                                    linear * Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64);
                                targets[slot]
                                    .1
                                    .insert(first + v as u32, [w.x as f32, w.y as f32, w.z as f32]);
                            }
                        }
                    }
                }
                let start = triangles.len();
                let idx: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..n as u32).collect(),
                };
                if let Some(&i) = idx.iter().find(|&&i| i as usize >= n) {
                    return Err(bad(path, format!("{what}: index {i} of {n} vertices")));
                }
                // glTF's front faces are counter-clockwise, as the puppet's; a mirroring
                // transform turns them.
                let mirrored = linear.determinant() < 0.0;
                for t in idx.chunks_exact(3) {
                    let [a, b, c] = [first + t[0], first + t[1], first + t[2]];
                    triangles.push(if mirrored { [a, c, b] } else { [a, b, c] });
                }
                let mat = prim.material();
                let slot = *material_of.entry(mat.index()).or_insert_with(|| {
                    let c = mat.pbr_metallic_roughness().base_color_factor();
                    let name = mat.name().map(str::to_string).unwrap_or_else(|| {
                        format!("material {}", mat.index().map_or(-1, |i| i as i64))
                    });
                    materials.push(Material {
                        name,
                        diffuse: [c[0], c[1], c[2]],
                        diffuse_texture: None,
                    });
                    materials.len() - 1
                });
                parts.push(Part {
                    name: mesh
                        .name()
                        .map(str::to_string)
                        .unwrap_or_else(|| what.clone()),
                    triangles: start..triangles.len(),
                    material: Some(slot),
                });
            }
        }
        if triangles.is_empty() {
            return Err(bad(path, "no triangle meshes"));
        }
        if let Some(i) = positions
            .iter()
            .position(|p| !p.iter().all(|v| v.is_finite()))
        {
            return Err(bad(path, format!("vertex {i} is not finite")));
        }
        let mut mesh = TriMesh::from_triangles(positions, triangles)?;
        mesh.parts = parts;
        mesh.materials = materials;
        Ok(Avatar {
            mesh,
            targets: targets
                .into_iter()
                .map(|(n, m)| (n, m.into_iter().collect()))
                .collect(),
        })
    }

    /// Which targets ARKit's weights drive, by name without case.
    pub fn retarget(&self) -> Retarget {
        let mut driven = Vec::new();
        let mut undriven = Vec::new();
        for (t, (name, _)) in self.targets.iter().enumerate() {
            match ARKIT_NAMES
                .iter()
                .position(|a| a.eq_ignore_ascii_case(name))
            {
                Some(k) => driven.push((t, k)),
                None => undriven.push(name.clone()),
            }
        }
        let missing = ARKIT_NAMES
            .iter()
            .enumerate()
            .filter(|(k, _)| !driven.iter().any(|(_, d)| d == k))
            .map(|(_, n)| *n)
            .collect();
        Retarget {
            driven,
            undriven,
            missing,
        }
    }

    /// The rest positions (single precision, for the renderer).
    pub fn rest(&self) -> Vec<[f32; 3]> {
        self.mesh
            .positions
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect()
    }

    /// The vertices at ARKit weights `weights` (one per [`ARKIT_NAMES`] entry) through
    /// `retarget`: rest `+ Σ w_k D_k`.
    pub fn drive(&self, retarget: &Retarget, weights: &[f64]) -> Vec<[f32; 3]> {
        let mut p = self.rest();
        for &(t, k) in &retarget.driven {
            let w = weights.get(k).copied().unwrap_or(0.0) as f32;
            if w == 0.0 {
                continue;
            }
            for &(v, d) in &self.targets[t].1 {
                let q = &mut p[v as usize];
                q[0] += w * d[0];
                q[1] += w * d[1];
                q[2] += w * d[2];
            }
        }
        p
    }
}
