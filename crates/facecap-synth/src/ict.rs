//! The ICT-FaceKit head: the generic neutral mesh and its ARKit-style expression
//! blendshapes, read from the kit's folder (default `../shared/data/ict-facekit`).
//!
//! An expression is the neutral mesh plus the weighted sum of blendshape offsets,
//! `X = X_0 + Σ w_i (X_i - X_0)`, over the 53 expression shapes of `blendshapes.tar.gz`
//! (same topology as the neutral mesh; the archive is read in place by
//! `facecap_mesh::archive`, never unpacked into the repository). The kit is in centimetres; the head is
//! converted to millimetres and moved so that its origin lies between the eyes at
//! [`crate::scene::FACE_DEPTH_MM`] behind the eye corners (the procedural head's frame:
//! x to the subject's left, y up, z out of the face).
//!
//! Only the visible parts are drawn: face, back of the head, mouth socket, gums, tongue
//! and teeth, scleras and irises (not the lacrimal fluid, eye blend and occlusion
//! shells, nor the eyelash strips). Landmarks come from `data/ict-landmarks.json` (the
//! facecap-sparse scheme) and the kit's `vertex_indices.json` (the 68-point set, named
//! `ibug68_NN`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Vector2, Vector3};

use crate::SynthError;
use crate::albedo::{FeatureLayout, SkinParams, paint_skin};
use crate::camera::Pose;
use crate::expression::Weights;
use crate::head::{Head, Subject};
use crate::raster::{RenderMesh, Texture};

/// The landmark map of the ICT head (committed in the repository).
pub const ICT_LANDMARKS_JSON: &str = include_str!("../data/ict-landmarks.json");

/// Materials drawn, in texture-slot order.
const KEEP: [&str; 8] = [
    "M_Face",
    "M_BackHead",
    "M_GumsTongue",
    "M_Teeth",
    "M_ScleraLeft",
    "M_IrisLeft",
    "M_ScleraRight",
    "M_IrisRight",
];

/// The loaded kit: neutral mesh (mm, head frame), blendshape offsets and landmarks.
#[derive(Debug, Clone)]
pub struct IctModel {
    pub dir: PathBuf,
    pub neutral: Vec<Vector3<f64>>,
    pub triangles: Vec<[u32; 3]>,
    pub tri_uv: Vec<[[f32; 2]; 3]>,
    /// Texture slot per triangle: face, back of the head, gums and tongue, teeth, left
    /// sclera, left iris, right sclera, right iris.
    pub tri_material: Vec<u16>,
    /// Blendshape offsets (mm) by name.
    pub blendshapes: BTreeMap<String, Vec<[f32; 3]>>,
    pub landmarks: BTreeMap<String, u32>,
    /// Face texture coordinates of each landmark (for painting).
    pub landmark_uv: BTreeMap<String, [f32; 2]>,
    /// Millimetres per unit of face texture coordinate.
    pub face_mm_per_uv: f64,
}

fn missing(path: &Path, what: &str) -> SynthError {
    SynthError::MissingData {
        path: path.to_path_buf(),
        what: what.to_string(),
    }
}

impl IctModel {
    /// Loads the kit from its folder.
    pub fn load(dir: &Path) -> Result<IctModel, SynthError> {
        let obj = dir.join("generic_neutral_mesh.obj");
        let tgz = dir.join("blendshapes.tar.gz");
        if !obj.is_file() {
            return Err(missing(&obj, "the ICT-FaceKit neutral mesh (--ict-dir)"));
        }
        if !tgz.is_file() {
            return Err(missing(&tgz, "the ICT-FaceKit blendshapes"));
        }
        let mesh =
            facecap_mesh::TriMesh::load_obj(&obj).map_err(|e| SynthError::Format(e.to_string()))?;
        let nv = mesh.positions.len();

        // Landmarks: the committed sparse map and the kit's 68-point list.
        let map: serde_json::Value = serde_json::from_str(ICT_LANDMARKS_JSON)
            .map_err(|e| SynthError::Format(format!("data/ict-landmarks.json: {e}")))?;
        let mut landmarks = BTreeMap::new();
        for key in ["facecap_sparse", "extra"] {
            if let Some(m) = map.get(key).and_then(|v| v.as_object()) {
                for (k, v) in m {
                    if let Some(i) = v.as_u64() {
                        landmarks.insert(k.clone(), i as u32);
                    }
                }
            }
        }
        let vi = dir.join("vertex_indices.json");
        if let Ok(text) = std::fs::read_to_string(&vi) {
            let v: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| SynthError::Format(format!("{}: {e}", vi.display())))?;
            if let Some(list) = v.get("idx_to_landmark_verts").and_then(|l| l.as_array()) {
                // The 68-point set under its index names and under the names of the
                // ibug-68 scheme (so that `--scheme ibug-68` works with this head).
                let ibug = facecap_core::scheme::Scheme::builtin("ibug-68").ok();
                for (k, i) in list.iter().enumerate() {
                    if let Some(i) = i.as_u64() {
                        landmarks.insert(format!("ibug68_{k:02}"), i as u32);
                        if let Some(name) = ibug.as_ref().and_then(|s| s.point_name(k)) {
                            landmarks.entry(name.to_string()).or_insert(i as u32);
                        }
                    }
                }
            }
        }
        if let Some((name, &i)) = landmarks.iter().find(|(_, i)| **i as usize >= nv) {
            return Err(SynthError::Format(format!(
                "landmark {name} is vertex {i}, but {} has {nv} vertices",
                obj.display()
            )));
        }

        // Frame: cm -> mm, origin between the eyes at FACE_DEPTH_MM behind the corners.
        let corners = [
            "right_eye_outer",
            "right_eye_inner",
            "left_eye_inner",
            "left_eye_outer",
        ];
        let mut c = Vector3::zeros();
        for n in corners {
            let i = *landmarks
                .get(n)
                .ok_or_else(|| SynthError::Format(format!("landmark map lacks {n}")))?;
            c += mesh.positions[i as usize] * 10.0;
        }
        c /= 4.0;
        let shift = Vector3::new(0.0, -c.y, crate::scene::FACE_DEPTH_MM - c.z);
        let neutral: Vec<Vector3<f64>> = mesh.positions.iter().map(|p| p * 10.0 + shift).collect();

        // Triangles of the kept materials, with per-corner UVs folded into [0, 1].
        let mut triangles = Vec::new();
        let mut tri_uv = Vec::new();
        let mut tri_material = Vec::new();
        let ttc = mesh.triangle_texcoords.as_ref();
        let mut landmark_uv = BTreeMap::new();
        let lm_of_vertex: BTreeMap<u32, Vec<String>> =
            landmarks.iter().fold(BTreeMap::new(), |mut m, (k, &v)| {
                m.entry(v).or_insert_with(Vec::new).push(k.clone());
                m
            });
        for part in &mesh.parts {
            let mname = part
                .material
                .and_then(|m| mesh.materials.get(m))
                .map(|m| m.name.as_str())
                .unwrap_or(part.name.as_str());
            let Some(slot) = KEEP.iter().position(|k| *k == mname) else {
                continue;
            };
            for t in part.triangles.clone() {
                let tri = mesh.triangles[t];
                let uv = match ttc {
                    Some(ttc) => {
                        let c = ttc[t];
                        let f = |k: usize| -> [f32; 2] {
                            let q = mesh
                                .texcoords
                                .get(c[k] as usize)
                                .copied()
                                .unwrap_or_else(Vector2::zeros);
                            [(q.x - q.x.floor()) as f32, q.y as f32]
                        };
                        [f(0), f(1), f(2)]
                    }
                    None => [[0.0; 2]; 3],
                };
                if slot == 0 {
                    for k in 0..3 {
                        if let Some(names) = lm_of_vertex.get(&tri[k]) {
                            for n in names {
                                landmark_uv.entry(n.clone()).or_insert(uv[k]);
                            }
                        }
                    }
                }
                triangles.push(tri);
                tri_uv.push(uv);
                tri_material.push(slot as u16);
            }
        }
        // The sclera meshes include the cornea, which would hide the iris (it is meant to
        // be transparent): drop the sclera triangles within 38° of the eye's forward axis.
        for slot in [4u16, 6] {
            let mut c = Vector3::zeros();
            let mut n = 0.0;
            for (t, _) in triangles
                .iter()
                .zip(&tri_material)
                .filter(|(_, m)| **m == slot)
            {
                for &v in t {
                    c += neutral[v as usize];
                    n += 1.0;
                }
            }
            if n == 0.0 {
                continue;
            }
            c /= n;
            let cos_max = libm::cos(38.0f64.to_radians());
            let keep: Vec<bool> = triangles
                .iter()
                .zip(&tri_material)
                .map(|(t, &m)| {
                    m != slot
                        || !t.iter().all(|&v| {
                            let d = neutral[v as usize] - c;
                            d.z / d.norm().max(1e-12) > cos_max
                        })
                })
                .collect();
            let mut k = keep.iter();
            triangles.retain(|_| *k.next().unwrap_or(&true));
            let mut k = keep.iter();
            tri_uv.retain(|_| *k.next().unwrap_or(&true));
            let mut k = keep.iter();
            tri_material.retain(|_| *k.next().unwrap_or(&true));
        }
        // Millimetres per face UV unit: median edge length ratio.
        let mut ratios: Vec<f64> = Vec::new();
        for (t, uv) in triangles
            .iter()
            .zip(&tri_uv)
            .zip(&tri_material)
            .filter(|(_, m)| **m == 0)
            .map(|(x, _)| x)
            .step_by(7)
        {
            let d3 = (neutral[t[0] as usize] - neutral[t[1] as usize]).norm();
            let d2 = (Vector2::new(uv[0][0] as f64, uv[0][1] as f64)
                - Vector2::new(uv[1][0] as f64, uv[1][1] as f64))
            .norm();
            if d2 > 1e-9 {
                ratios.push(d3 / d2);
            }
        }
        ratios.sort_by(|a, b| a.total_cmp(b));
        let face_mm_per_uv = ratios.get(ratios.len() / 2).copied().unwrap_or(250.0);

        // Blendshapes.
        let blendshapes = read_blendshapes(&tgz, &mesh.positions)?;
        Ok(IctModel {
            dir: dir.to_path_buf(),
            neutral,
            triangles,
            tri_uv,
            tri_material,
            blendshapes,
            landmarks,
            landmark_uv,
            face_mm_per_uv,
        })
    }

    /// Vertex positions for expression weights (unknown names ignored).
    pub fn positions(&self, weights: &Weights) -> Vec<Vector3<f64>> {
        let mut p = self.neutral.clone();
        for (name, &w) in weights {
            if w == 0.0 {
                continue;
            }
            if let Some(d) = self.blendshapes.get(name) {
                for (q, d) in p.iter_mut().zip(d) {
                    *q += Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64) * w;
                }
            }
        }
        p
    }
}

/// Reads every `blendshapes/NAME.obj` in the archive (`facecap_mesh::archive`) as offsets
/// from the neutral positions (mm).
fn read_blendshapes(
    tgz: &Path,
    neutral_cm: &[Vector3<f64>],
) -> Result<BTreeMap<String, Vec<[f32; 3]>>, SynthError> {
    let shapes = facecap_mesh::archive::read_obj_archive(tgz)
        .map_err(|e| SynthError::Format(e.to_string()))?;
    let mut out = BTreeMap::new();
    for (stem, positions) in shapes {
        if positions.len() != neutral_cm.len() {
            return Err(SynthError::Format(format!(
                "{}: {stem}.obj has {} vertices, the neutral mesh {}",
                tgz.display(),
                positions.len(),
                neutral_cm.len()
            )));
        }
        let d = positions
            .iter()
            .zip(neutral_cm)
            .map(|(p, n)| {
                [
                    ((p.x - n.x) * 10.0) as f32,
                    ((p.y - n.y) * 10.0) as f32,
                    ((p.z - n.z) * 10.0) as f32,
                ]
            })
            .collect();
        out.insert(stem, d);
    }
    if out.is_empty() {
        return Err(SynthError::Format(format!(
            "{}: no blendshapes found",
            tgz.display()
        )));
    }
    Ok(out)
}

/// The ICT head of one subject: the shared kit, the subject's identity warp and textures.
pub struct IctFace {
    pub model: Arc<IctModel>,
    pub subject: Subject,
    pub textures: Vec<Texture>,
}

impl IctFace {
    /// Paints the subject's textures on the kit's UV layout.
    pub fn new(model: Arc<IctModel>, subject: &Subject) -> Self {
        let textures = ict_textures(&model, &subject.skin);
        IctFace {
            model,
            subject: subject.clone(),
            textures,
        }
    }
}

fn ict_textures(m: &IctModel, p: &SkinParams) -> Vec<Texture> {
    let s = m.face_mm_per_uv;
    let mid = match (
        m.landmark_uv.get("right_eye_inner"),
        m.landmark_uv.get("left_eye_inner"),
    ) {
        (Some(a), Some(b)) => [(a[0] + b[0]) * 0.5, (a[1] + b[1]) * 0.5],
        _ => [0.5, 0.6],
    };
    let mut l = FeatureLayout {
        origin: [-(mid[0] as f64) * s, -(mid[1] as f64) * s],
        size: [s, s],
        ..Default::default()
    };
    let base = l.clone();
    let pts = |names: &[String]| -> Vec<Vector2<f64>> {
        names
            .iter()
            .filter_map(|n| m.landmark_uv.get(n).map(|q| base.to_mm(*q)))
            .collect()
    };
    let ib = |r: std::ops::Range<usize>| -> Vec<String> {
        r.map(|k| format!("ibug68_{k:02}")).collect()
    };
    l.lips = pts(&ib(48..60));
    l.lip_line = pts(&ib(60..68));
    l.eyes = vec![pts(&ib(36..42)), pts(&ib(42..48))];
    l.brows = vec![
        pts(&ib(17..22)).into_iter().rev().collect(),
        pts(&ib(22..27)),
    ];
    l.nostrils = pts(&["right_nostril".to_string(), "left_nostril".to_string()]);
    let face = paint_skin(&l, p, 1024, 1024);
    let back = paint_skin(
        &FeatureLayout {
            origin: [0.0, 0.0],
            size: [s, s],
            ..Default::default()
        },
        p,
        256,
        256,
    );
    let iris = p.iris;
    let iris_tex = Texture::from_fn(128, 128, move |u, v| {
        let r = ((u - 0.5).powi(2) + (v - 0.5).powi(2)).sqrt();
        if r < 0.12 {
            [0.02, 0.02, 0.02]
        } else {
            let k = (0.8 + 0.4 * crate::rng::value_noise2(u * 50.0, v * 50.0, 7)) as f32;
            [iris[0] * k, iris[1] * k, iris[2] * k]
        }
    });
    vec![
        face,
        back,
        Texture::constant([0.45, 0.16, 0.16]),
        Texture::constant([0.85, 0.83, 0.76]),
        Texture::constant([0.88, 0.85, 0.8]),
        iris_tex.clone(),
        Texture::constant([0.88, 0.85, 0.8]),
        iris_tex,
    ]
}

impl Head for IctFace {
    fn kind(&self) -> &'static str {
        "ict"
    }
    fn positions(&self, weights: &Weights) -> Vec<Vector3<f64>> {
        self.model
            .positions(weights)
            .iter()
            .map(|p| self.subject.warp.apply(p))
            .collect()
    }
    fn render_mesh(&self, weights: &Weights, pose: &Pose) -> RenderMesh {
        let positions = self
            .positions(weights)
            .iter()
            .map(|p| pose.transform(p))
            .collect();
        let mut m = RenderMesh {
            positions,
            normals: Vec::new(),
            triangles: self.model.triangles.clone(),
            tri_uv: self.model.tri_uv.clone(),
            tri_material: self.model.tri_material.clone(),
        };
        m.recompute_normals();
        m
    }
    fn landmark(&self, name: &str) -> Option<u32> {
        self.model.landmarks.get(name).copied()
    }
    fn textures(&self) -> &[Texture] {
        &self.textures
    }
    fn controls(&self) -> Vec<String> {
        self.model.blendshapes.keys().cloned().collect()
    }
}
