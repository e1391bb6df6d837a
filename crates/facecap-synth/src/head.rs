//! Heads as the scene sees them: a mesh for expression weights, named landmark vertices
//! and the subject's textures; and the subjects (synthetic identities).

use nalgebra::Vector3;

use crate::albedo::{SkinParams, procedural_textures};
use crate::camera::Pose;
use crate::expression::Weights;
use crate::procedural::{HeadShape, ProceduralHead};
use crate::raster::{RenderMesh, Texture};
use facecap_core::rng::Rng;

/// A head that can be rendered: the procedural head or the ICT-FaceKit head, with one
/// subject's identity and textures applied.
pub trait Head: Send + Sync {
    /// `"procedural"` or `"ict"`.
    fn kind(&self) -> &'static str;
    /// Vertex positions in the head frame (mm; x to the subject's left, y up, z out of
    /// the face; origin between the eyes at the skull's centre depth).
    fn positions(&self, weights: &Weights) -> Vec<Vector3<f64>>;
    /// The mesh posed in the reference frame (`X_ref = pose(X_head)`).
    fn render_mesh(&self, weights: &Weights, pose: &Pose) -> RenderMesh;
    /// The vertex of a named landmark (facecap-sparse names and the head's extras).
    fn landmark(&self, name: &str) -> Option<u32>;
    /// Textures, indexed by the mesh's materials.
    fn textures(&self) -> &[Texture];
    /// The blendshape / control names the head responds to.
    fn controls(&self) -> Vec<String>;
}

/// One synthetic identity: head proportions, skin colours and marks, and (for the ICT
/// head) a smooth low-frequency deformation.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Subject {
    pub index: usize,
    pub shape: HeadShape,
    pub skin: SkinParams,
    pub warp: IdentityWarp,
}

/// A smooth identity deformation of a head in the head frame: per-axis scale, then a sum
/// of Gaussian displacement bumps (`centre`, `radius`, `displacement`, all mm).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct IdentityWarp {
    pub scale: [f64; 3],
    pub bumps: Vec<([f64; 3], f64, [f64; 3])>,
}

impl IdentityWarp {
    /// The identity (no deformation).
    pub fn none() -> Self {
        IdentityWarp {
            scale: [1.0; 3],
            bumps: Vec::new(),
        }
    }

    /// Applies the warp to a point.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let mut q = Vector3::new(
            p.x * self.scale[0],
            p.y * self.scale[1],
            p.z * self.scale[2],
        );
        for (c, r, d) in &self.bumps {
            let dd = (p - Vector3::from(*c)).norm_squared() / (r * r);
            let g = libm::exp(-dd);
            q += Vector3::from(*d) * g;
        }
        q
    }
}

impl Subject {
    /// Subject `index` of the database with master seed `seed`. Subject 0 of any seed has
    /// the default proportions and colours, so that the sample head is the same everywhere.
    pub fn generate(seed: u64, index: usize) -> Subject {
        if index == 0 {
            return Subject {
                index,
                shape: HeadShape::default(),
                skin: SkinParams::default(),
                warp: IdentityWarp::none(),
            };
        }
        let mut rng = Rng::derive(seed, "subject", index as u64);
        let d = HeadShape::default();
        let mut n = |sd: f64| rng.normal().clamp(-2.5, 2.5) * sd;
        let shape = HeadShape {
            half_width: d.half_width + n(3.0),
            depth: d.depth + n(3.0),
            eye_half_distance: d.eye_half_distance + n(1.5),
            mouth_drop: d.mouth_drop + n(3.0),
            chin_drop: d.chin_drop + n(4.0),
            mouth_half_width: d.mouth_half_width + n(1.5),
            nose_length: d.nose_length + n(2.5),
            nose_height: d.nose_height + n(2.0),
            jaw_width: (d.jaw_width + n(0.04)).clamp(0.6, 0.85),
            brow_height: d.brow_height + n(1.5),
            lip_fullness: (d.lip_fullness + n(0.8)).max(1.5),
            eye_half_width: d.eye_half_width + n(0.8),
            eye_upper: (d.eye_upper + n(0.5)).max(3.5),
            eye_lower: (d.eye_lower + n(0.4)).max(2.5),
            bumps: [n(2.0), n(2.0), n(1.5), n(1.0), n(1.5), n(1.5)],
        };
        let skin = SkinParams::random(&mut rng);
        let mut warp = IdentityWarp {
            scale: [
                1.0 + rng.normal().clamp(-2.5, 2.5) * 0.03,
                1.0 + rng.normal().clamp(-2.5, 2.5) * 0.03,
                1.0 + rng.normal().clamp(-2.5, 2.5) * 0.03,
            ],
            bumps: Vec::new(),
        };
        // Low-frequency bumps on face regions: forehead, cheeks, nose, chin, jaw.
        let regions = [
            [0.0, 50.0, 80.0],
            [40.0, -25.0, 75.0],
            [-40.0, -25.0, 75.0],
            [0.0, -25.0, 105.0],
            [0.0, -100.0, 85.0],
            [55.0, -70.0, 40.0],
            [-55.0, -70.0, 40.0],
        ];
        for c in regions {
            let r = rng.range(18.0, 30.0);
            let d = [
                rng.normal().clamp(-2.5, 2.5) * 1.5,
                rng.normal().clamp(-2.5, 2.5) * 1.5,
                rng.normal().clamp(-2.5, 2.5) * 2.5,
            ];
            warp.bumps.push((c, r, d));
        }
        Subject {
            index,
            shape,
            skin,
            warp,
        }
    }
}

/// The procedural head of one subject, with its textures.
pub struct ProceduralFace {
    pub head: ProceduralHead,
    pub textures: Vec<Texture>,
}

impl ProceduralFace {
    /// Builds the head and paints its textures for a subject.
    pub fn new(subject: &Subject) -> Self {
        let head = ProceduralHead::new(subject.shape);
        let textures = procedural_textures(&head, &subject.skin);
        ProceduralFace { head, textures }
    }
}

impl Head for ProceduralFace {
    fn kind(&self) -> &'static str {
        "procedural"
    }
    fn positions(&self, weights: &Weights) -> Vec<Vector3<f64>> {
        self.head.positions(weights)
    }
    fn render_mesh(&self, weights: &Weights, pose: &Pose) -> RenderMesh {
        self.head.render_mesh(weights, pose)
    }
    fn landmark(&self, name: &str) -> Option<u32> {
        self.head.landmarks.get(name).copied()
    }
    fn textures(&self) -> &[Texture] {
        &self.textures
    }
    fn controls(&self) -> Vec<String> {
        crate::procedural::CONTROLS
            .iter()
            .map(|s| s.to_string())
            .collect()
    }
}

/// Landmark names of a head that a scheme needs and the head lacks.
pub fn missing_landmarks(head: &dyn Head, names: &[String]) -> Vec<String> {
    names
        .iter()
        .filter(|n| head.landmark(n).is_none())
        .cloned()
        .collect()
}
