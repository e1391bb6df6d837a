//! The project's own head: a procedural mesh with edge loops around the eyes and the
//! mouth, separate upper and lower lip vertices, eyeballs, teeth and a mouth cavity, and
//! its own expression controls (named as the ARKit/ICT blendshapes they imitate).
//!
//! # Construction
//! The skin is built on a 2D *chart* `(s, t)` in millimetres: `t` is the height in the
//! head frame and `s` the arc length around the head (`θ = s / R_x` is the azimuth). The
//! chart holds a lattice of points plus concentric loops around each eye and the mouth
//! and points along the eyebrows and the nose; a constrained Delaunay triangulation (the
//! loops are constraints) gives the triangles, and the triangles inside the innermost eye
//! loops (the palpebral fissures) and the innermost mouth loop (the lip line) are removed,
//! leaving the holes that the eyeballs and the mouth cavity are seen through.
//!
//! A chart point becomes a 3D point on a head-shaped surface of revolution with elliptic
//! cross-sections (half-widths `a(t)`, depths `c(t)`: skull, jaw, chin, neck), pushed
//! along depth by smooth facial relief functions of the frontal position (nose, brow ridge,
//! eye sockets, cheek bones, lips, chin). Eyelid vertices are kept in front of the eyeball
//! sphere so that the lids slide over it when the eye closes.
//!
//! # Head frame
//! Millimetres; origin between the eyes at the depth of the head's centre; x to the
//! subject's left (the viewer's right), y up, z forward (out of the face). "Left" in names
//! (`_L`) is the subject's left, as in ARKit.
//!
//! # Expressions
//! A control (e.g. `jawOpen`, `mouthSmile_L`) moves chart points (skin slides over the
//! head surface, then depth is re-evaluated) and adds depth offsets; weights are in
//! [0, 1] and combine additively before the surface is evaluated, so the deformation is
//! smooth but not linear. The texture coordinates stay attached to the vertices.

use std::collections::BTreeMap;

use nalgebra::{Vector2, Vector3};

use crate::raster::RenderMesh;

/// Materials of the procedural head (indices into the textures of [`crate::albedo`]).
pub const MAT_SKIN: u16 = 0;
/// Eyeballs (sclera, iris, pupil).
pub const MAT_EYE: u16 = 1;
/// Mouth cavity and teeth.
pub const MAT_MOUTH: u16 = 2;

/// The expression controls the procedural head implements (ARKit/ICT names).
pub const CONTROLS: &[&str] = &[
    "browDown_L",
    "browDown_R",
    "browInnerUp_L",
    "browInnerUp_R",
    "browOuterUp_L",
    "browOuterUp_R",
    "cheekSquint_L",
    "cheekSquint_R",
    "eyeBlink_L",
    "eyeBlink_R",
    "eyeSquint_L",
    "eyeSquint_R",
    "eyeWide_L",
    "eyeWide_R",
    "jawOpen",
    "jawLeft",
    "jawRight",
    "mouthFrown_L",
    "mouthFrown_R",
    "mouthSmile_L",
    "mouthSmile_R",
    "mouthStretch_L",
    "mouthStretch_R",
    "mouthPucker",
    "mouthFunnel",
    "mouthPress_L",
    "mouthPress_R",
    "mouthShrugUpper",
    "mouthShrugLower",
    "mouthUpperUp_L",
    "mouthUpperUp_R",
    "mouthLowerDown_L",
    "mouthLowerDown_R",
    "mouthLeft",
    "mouthRight",
    "noseSneer_L",
    "noseSneer_R",
];

facecap_core::with_defaults! {
    /// Overall proportions of a procedural head (the identity; see [`crate::head::Subject`]).
    #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
    pub struct HeadShape {
        /// Half-width of the skull (mm).
        pub half_width: f64 = 74.0,
        /// Front depth of the skull from the centre (mm).
        pub depth: f64 = 96.0,
        /// Half of the eye-centre distance (mm).
        pub eye_half_distance: f64 = 32.0,
        /// Height of the mouth centre below the eye line (mm).
        pub mouth_drop: f64 = 66.0,
        /// Height of the chin below the eye line (mm).
        pub chin_drop: f64 = 108.0,
        /// Half-width of the mouth (mm).
        pub mouth_half_width: f64 = 24.0,
        /// Nose length (eye line to tip, mm) and how far it stands out (mm).
        pub nose_length: f64 = 40.0,
        pub nose_height: f64 = 22.0,
        /// Width of the jaw relative to the skull.
        pub jaw_width: f64 = 0.72,
        /// Height of the brows above the eye line (mm).
        pub brow_height: f64 = 17.0,
        /// Lip fullness (mm of protrusion).
        pub lip_fullness: f64 = 4.0,
        /// Eye opening half-width and heights (upper, lower), mm.
        pub eye_half_width: f64 = 14.5,
        pub eye_upper: f64 = 5.5,
        pub eye_lower: f64 = 4.0,
        /// Low-frequency relief: amplitudes of a few smooth bumps (mm), from the subject seed.
        pub bumps: [f64; 6] = [0.0; 6],
    }
}

/// What a vertex is, for the deformation.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Skin,
    /// Eye loop `ring` (0 = lid margin) at angle `alpha` of eye `side` (+1 left, -1 right).
    EyeRing {
        side: f64,
        ring: usize,
        alpha: f64,
    },
    /// Mouth loop `ring` (0 = lip line) at angle `alpha`.
    MouthRing {
        ring: usize,
        alpha: f64,
    },
    /// A point of an eyeball: its direction from the ball's centre.
    Eyeball {
        side: f64,
        dir: Vector3<f64>,
    },
    /// Mouth cavity (`jaw` = how much it follows the jaw), local position.
    Mouth {
        jaw: f64,
        local: Vector3<f64>,
    },
    /// Back of an eye socket, position relative to the eyeball centre.
    Socket {
        side: f64,
        local: Vector3<f64>,
    },
}

#[derive(Debug, Clone, Copy)]
struct Vert {
    /// Chart coordinates (mm) at rest.
    st: Vector2<f64>,
    kind: Kind,
}

const EYE_RINGS: usize = 5;
const EYE_SEG: usize = 24;
const MOUTH_RINGS: usize = 5;
const MOUTH_SEG: usize = 32;
const EYEBALL_RADIUS: f64 = 12.0;
const SKULL_TOP: f64 = 118.0;

/// The procedural head: topology, texture coordinates, landmarks and deformation.
#[derive(Debug, Clone)]
pub struct ProceduralHead {
    pub shape: HeadShape,
    verts: Vec<Vert>,
    /// Triangles (counter-clockwise seen from outside).
    pub triangles: Vec<[u32; 3]>,
    /// Per-corner texture coordinates.
    pub tri_uv: Vec<[[f32; 2]; 3]>,
    /// Per-triangle material.
    pub tri_material: Vec<u16>,
    /// Named landmark vertices.
    pub landmarks: BTreeMap<String, u32>,
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn gauss(dx: f64, sx: f64, dy: f64, sy: f64) -> f64 {
    libm::exp(-(dx * dx / (sx * sx) + dy * dy / (sy * sy)))
}

/// The chart region used for skin texture coordinates: s and t ranges (mm).
pub const CHART_S: (f64, f64) = (-150.0, 150.0);
pub const CHART_T: (f64, f64) = (-280.0, 140.0);

/// Texture coordinate of a chart point (skin occupies the whole texture).
pub fn chart_uv(st: Vector2<f64>) -> [f32; 2] {
    [
        ((st.x - CHART_S.0) / (CHART_S.1 - CHART_S.0)) as f32,
        ((st.y - CHART_T.0) / (CHART_T.1 - CHART_T.0)) as f32,
    ]
}

impl HeadShape {
    fn eye_centre(&self, side: f64) -> Vector2<f64> {
        Vector2::new(side * self.eye_half_distance, 0.0)
    }
    fn mouth_centre(&self) -> Vector2<f64> {
        Vector2::new(0.0, -self.mouth_drop)
    }

    /// Half-width `a(t)` and front depth `c(t)` of the head's cross-section at height t.
    fn section(&self, t: f64) -> (f64, f64) {
        let top = SKULL_TOP;
        let centre = 10.0;
        let (rx, rz) = (self.half_width, self.depth);
        if t > centre {
            // A super-ellipse cap: rounder than an ellipse.
            let q = ((t - centre) / (top - centre)).min(1.0);
            let k = libm::pow((1.0 - libm::pow(q, 2.6)).max(0.0), 1.0 / 2.6);
            (rx * k.max(0.02), rz * k.max(0.02))
        } else {
            let chin = -self.chin_drop;
            let jaw = 1.0 - (1.0 - self.jaw_width) * smoothstep(-15.0, chin, t);
            let neck = smoothstep(chin + 2.0, chin - 22.0, t);
            let a = rx * (jaw * (1.0 - neck) + 0.62 * neck);
            let c = rz * ((1.0 - 0.1 * smoothstep(-20.0, chin, t)) * (1.0 - neck) + 0.5 * neck);
            (a, c)
        }
    }

    /// Frontal x of a chart point.
    fn frontal_x(&self, s: f64, t: f64) -> f64 {
        let (a, _) = self.section(t);
        a * libm::sin(s / self.half_width)
    }

    /// Chart s of a frontal x at height t (front half only).
    fn chart_s(&self, x: f64, t: f64) -> f64 {
        let (a, _) = self.section(t);
        self.half_width * libm::asin((x / a).clamp(-1.0, 1.0))
    }

    /// Facial relief along depth (mm) at frontal position (x, y).
    fn relief(&self, x: f64, y: f64) -> f64 {
        let ax = x.abs();
        let e = self.eye_half_distance;
        let m = self.mouth_centre();
        let mut dz = 0.0;
        // Eye sockets.
        dz -= 12.0 * gauss(ax - e, 19.0, y + 1.0, 13.0);
        // Brow ridge.
        dz += 4.0 * gauss(ax - e * 0.8, 30.0, y - self.brow_height, 8.0);
        // Forehead flattening at the front.
        dz -= 3.0 * gauss(x, 60.0, y - 60.0, 30.0);
        // Nose: a ridge growing from the bridge to the tip, then the tip and the wings.
        let l = self.nose_length;
        let h = self.nose_height;
        let tnose = ((5.0 - y) / (l + 5.0)).clamp(0.0, 1.0); // 0 at the bridge, 1 at the tip
        let ridge_h = 4.0 + (h - 8.0) * tnose * tnose;
        let width = 5.5 + 6.0 * tnose;
        let along = smoothstep(10.0, 0.0, y) * smoothstep(-l - 8.0, -l + 2.0, y);
        dz += ridge_h * along * gauss(x, width, 0.0, 1.0);
        dz += 6.0 * gauss(x, 9.0, y + l - 1.0, 6.5);
        dz += 5.0 * gauss(ax - 13.0, 6.0, y + l + 3.0, 5.0);
        // Cheek bones.
        dz += 6.0 * gauss(ax - 42.0, 18.0, y + 22.0, 14.0);
        // Muzzle and chin.
        dz += 9.0 * gauss(x, 34.0, y - m.y, 24.0);
        dz += 5.0 * gauss(x, 15.0, y + self.chin_drop - 10.0, 9.0);
        // Subject bumps: low-frequency relief (forehead, cheeks, chin, nose bridge).
        let b = &self.bumps;
        dz += b[0] * gauss(x, 40.0, y - 55.0, 25.0);
        dz += b[1] * gauss(ax - 45.0, 20.0, y + 35.0, 20.0);
        dz += b[2] * gauss(x, 20.0, y + self.chin_drop - 5.0, 15.0);
        dz += b[3] * gauss(x, 8.0, y + 10.0, 12.0);
        dz += b[4] * gauss(x - 30.0, 25.0, y + 60.0, 25.0);
        dz += b[5] * gauss(x + 30.0, 25.0, y + 60.0, 25.0);
        dz
    }

    /// The skin surface point of chart coordinates (s, t), without eyelid handling.
    fn surface(&self, s: f64, t: f64) -> Vector3<f64> {
        let t = t.min(SKULL_TOP);
        let (a, c) = self.section(t);
        let th = s / self.half_width;
        let x = a * libm::sin(th);
        let cz = libm::cos(th);
        let fade = smoothstep(0.0, 0.5, cz);
        let z = c * cz + self.relief(x, t) * fade;
        Vector3::new(x, t, z)
    }

    /// The eyeball centre of one eye.
    fn eyeball_centre(&self, side: f64) -> Vector3<f64> {
        let e = self.eye_centre(side);
        let s = self.chart_s(e.x, e.y);
        let front = self.surface(s, e.y);
        Vector3::new(e.x, e.y, front.z + 3.0 - EYEBALL_RADIUS)
    }
}

/// Welds each `(keep, drop)` vertex pair of a closed chart's seam: triangles of `drop`
/// use `keep`, and the dropped vertices leave the list (later indices move down).
fn weld(
    verts: &mut Vec<Vert>,
    triangles: &mut [[u32; 3]],
    landmarks: &mut BTreeMap<String, u32>,
    seam: &[(usize, usize)],
) {
    let mut target: Vec<u32> = (0..verts.len() as u32).collect();
    let mut dropped = vec![false; verts.len()];
    for &(keep, drop) in seam {
        target[drop] = keep as u32;
        dropped[drop] = true;
    }
    let mut new_index = vec![0u32; verts.len()];
    let mut next = 0u32;
    for (i, d) in dropped.iter().enumerate() {
        new_index[i] = next;
        if !d {
            next += 1;
        }
    }
    for t in triangles.iter_mut() {
        for v in t.iter_mut() {
            *v = new_index[target[*v as usize] as usize];
        }
    }
    for v in landmarks.values_mut() {
        *v = new_index[target[*v as usize] as usize];
    }
    let mut i = 0;
    verts.retain(|_| {
        i += 1;
        !dropped[i - 1]
    });
}

/// Appends a closed ring of `segments` vertices: vertex `j`, at angle
/// `alpha = 2π j / segments`, lies at `at(cos alpha, sin alpha)` (x, y) and is of kind
/// `kind(alpha)`, constrained to the next. Returns the index of the first.
fn push_ring(
    verts: &mut Vec<Vert>,
    constraints: &mut Vec<[usize; 2]>,
    shape: &HeadShape,
    segments: usize,
    at: impl Fn(f64, f64) -> (f64, f64),
    kind: impl Fn(f64) -> Kind,
) -> usize {
    let start = verts.len();
    for j in 0..segments {
        let alpha = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
        let (x, y) = at(libm::cos(alpha), libm::sin(alpha));
        verts.push(Vert {
            st: Vector2::new(shape.chart_s(x, y), y),
            kind: kind(alpha),
        });
        constraints.push([start + j, start + (j + 1) % segments]);
    }
    start
}

impl ProceduralHead {
    /// Builds the head for the given proportions: the skin covers the chart
    /// ([`CHART_S`] × [`CHART_T`]), which reaches about 116° around each side, enough for
    /// every view face-synth renders; the back of the head is open.
    pub fn new(shape: HeadShape) -> Self {
        Self::build(shape, false)
    }

    /// The same head with the skin wrapped all the way round, closed at the back (the
    /// chart's two edges at s = ±π·half-width welded into one seam, with shared
    /// vertices so that the normals are smooth across it): the sample puppet, which is
    /// seen from every side. The front, its landmarks and its deformation are those of
    /// [`ProceduralHead::new`]; only the vertex numbering differs. Skin texture
    /// coordinates beyond the chart fall outside 0..1.
    pub fn closed(shape: HeadShape) -> Self {
        Self::build(shape, true)
    }

    fn build(shape: HeadShape, closed: bool) -> Self {
        let mut verts: Vec<Vert> = Vec::new();
        let mut constraints: Vec<[usize; 2]> = Vec::new();
        let mut landmarks = BTreeMap::new();

        // Eye loops.
        let eye_ring_scale = |k: usize| -> (f64, f64, f64) {
            // (half width, upper height, lower height) of ring k
            let f = k as f64;
            (
                shape.eye_half_width + 2.6 * f,
                shape.eye_upper + 2.2 * f,
                shape.eye_lower + 2.0 * f,
            )
        };
        let mut eye_outer: Vec<(Vector2<f64>, f64, f64)> = Vec::new();
        for &side in &[1.0f64, -1.0] {
            let c = shape.eye_centre(side);
            let mut ring0 = 0;
            for k in 0..EYE_RINGS {
                let (hw, hu, hl) = eye_ring_scale(k);
                let at = |ca: f64, sa: f64| {
                    let hh = if sa >= 0.0 { hu } else { hl };
                    // Almond: the upper lid peaks a little towards the nose.
                    let skew = if sa > 0.0 { -side * 1.5 * sa * ca } else { 0.0 };
                    (c.x + side * hw * ca + skew, c.y + hh * sa)
                };
                let kind = |alpha| Kind::EyeRing {
                    side,
                    ring: k,
                    alpha,
                };
                let start = push_ring(&mut verts, &mut constraints, &shape, EYE_SEG, at, kind);
                if k == 0 {
                    ring0 = start;
                }
            }
            let (hw, hu, hl) = eye_ring_scale(EYE_RINGS - 1);
            eye_outer.push((c, hw + 2.0, hu.max(hl) + 2.0));
            let sfx = if side > 0.0 { "left" } else { "right" };
            // alpha = 0 is lateral (outer corner), pi medial (inner corner); the names are
            // those of the facecap-sparse scheme (subject's left and right).
            let at = |deg: usize| (ring0 + deg * EYE_SEG / 360) as u32;
            landmarks.insert(format!("{sfx}_eye_outer"), at(0));
            landmarks.insert(format!("{sfx}_eye_upper_outer"), at(60));
            landmarks.insert(format!("{sfx}_eye_top"), at(90));
            landmarks.insert(format!("{sfx}_eye_upper_inner"), at(120));
            landmarks.insert(format!("{sfx}_eye_inner"), at(180));
            landmarks.insert(format!("{sfx}_eye_lower_inner"), at(240));
            landmarks.insert(format!("{sfx}_eye_bottom"), at(270));
            landmarks.insert(format!("{sfx}_eye_lower_outer"), at(300));
        }

        // Mouth loops: (half width, upper height, lower height) per ring.
        let mw = shape.mouth_half_width;
        let mouth_ring = |k: usize| -> (f64, f64, f64) {
            match k {
                0 => (mw, 2.5, 2.5),
                1 => (mw + 1.5, 5.0, 6.0),
                2 => (mw + 3.5, 8.5, 10.5),
                3 => (mw + 8.0, 14.0, 16.0),
                _ => (mw + 14.0, 20.0, 23.0),
            }
        };
        let mc = shape.mouth_centre();
        let mut mouth_ring0 = 0;
        let mut mouth_ring2 = 0;
        for k in 0..MOUTH_RINGS {
            let (hw, hu, hl) = mouth_ring(k);
            let at = |ca: f64, sa: f64| {
                let hh = if sa >= 0.0 { hu } else { hl };
                // Cupid's bow on the upper vermilion border.
                let bow = if k == 2 && sa > 0.0 {
                    -1.5 * libm::exp(-(ca * ca) / 0.02) * sa
                } else {
                    0.0
                };
                (mc.x + hw * ca, mc.y + (hh + bow) * sa)
            };
            let kind = |alpha| Kind::MouthRing { ring: k, alpha };
            let start = push_ring(&mut verts, &mut constraints, &shape, MOUTH_SEG, at, kind);
            if k == 0 {
                mouth_ring0 = start;
            }
            if k == 2 {
                mouth_ring2 = start;
            }
        }
        let at0 = |deg: usize| (mouth_ring0 + deg * MOUTH_SEG / 360) as u32;
        let at2 = |deg: usize| (mouth_ring2 + deg * MOUTH_SEG / 360) as u32;
        for (name, idx) in [
            ("mouth_left_corner", at2(0)),
            ("upper_lip_outer_left", at2(45)),
            ("upper_lip_outer_centre", at2(90)),
            ("upper_lip_outer_right", at2(135)),
            ("mouth_right_corner", at2(180)),
            ("lower_lip_outer_right", at2(225)),
            ("lower_lip_outer_centre", at2(270)),
            ("lower_lip_outer_left", at2(315)),
            ("mouth_inner_left_corner", at0(0)),
            ("upper_lip_inner_left", at0(45)),
            ("upper_lip_inner_centre", at0(90)),
            ("upper_lip_inner_right", at0(135)),
            ("mouth_inner_right_corner", at0(180)),
            ("lower_lip_inner_right", at0(225)),
            ("lower_lip_inner_centre", at0(270)),
            ("lower_lip_inner_left", at0(315)),
        ] {
            landmarks.insert(name.to_string(), idx);
        }
        let (mhw, mhu, mhl) = mouth_ring(MOUTH_RINGS - 1);

        // Eyebrows: five points each, inner to outer, on an arch.
        let mut brow_pts: Vec<Vector2<f64>> = Vec::new();
        for &side in &[1.0f64, -1.0] {
            let sfx = if side > 0.0 { "left" } else { "right" };
            for (i, name) in ["inner", "inner_mid", "mid", "outer_mid", "outer"]
                .iter()
                .enumerate()
            {
                let p = brow_point(&shape, side, i as f64 / 4.0);
                brow_pts.push(p);
                let idx = verts.len() as u32;
                verts.push(Vert {
                    st: Vector2::new(shape.chart_s(p.x, p.y), p.y),
                    kind: Kind::Skin,
                });
                landmarks.insert(format!("{sfx}_brow_{name}"), idx);
            }
        }

        // Nose and face points.
        let l = shape.nose_length;
        for (name, p) in [
            ("nose_tip", Vector2::new(0.0, -l + 1.0)),
            ("nose_bridge", Vector2::new(0.0, 0.0)),
            ("left_nostril", Vector2::new(11.0, -l - 3.0)),
            ("right_nostril", Vector2::new(-11.0, -l - 3.0)),
            ("nose_base", Vector2::new(0.0, -l - 6.5)),
            ("chin", Vector2::new(0.0, -shape.chin_drop + 4.0)),
        ] {
            let idx = verts.len() as u32;
            verts.push(Vert {
                st: Vector2::new(shape.chart_s(p.x, p.y), p.y),
                kind: Kind::Skin,
            });
            landmarks.insert(name.to_string(), idx);
        }
        let special_end = verts.len();

        // Lattice: finer on the face.
        let specials: Vec<Vector2<f64>> = verts[special_end - 6..special_end]
            .iter()
            .map(|v| Vector2::new(shape.frontal_x(v.st.x, v.st.y), v.st.y))
            .collect();
        let near_feature = |x: f64, y: f64| -> bool {
            for &(c, hw, hh) in &eye_outer {
                let dx = (x - c.x) / (hw + 1.5);
                let dy = (y - c.y) / (hh + 1.5);
                if dx * dx + dy * dy < 1.0 {
                    return true;
                }
            }
            let dx = (x - mc.x) / (mhw + 2.0);
            let dy = (y - mc.y) / (if y > mc.y { mhu } else { mhl } + 2.0);
            if dx * dx + dy * dy < 1.0 {
                return true;
            }
            for p in &brow_pts {
                if (Vector2::new(x, y) - p).norm() < 2.0 {
                    return true;
                }
            }
            for q in &specials {
                if (Vector2::new(x, y) - q).norm() < 2.0 {
                    return true;
                }
            }
            false
        };
        // The closed head's chart edges, s = ±π·half-width, are one seam: every row has a
        // vertex on each edge; the right edge's is welded to the left's at the end.
        let (s0, s1) = if closed {
            let e = std::f64::consts::PI * shape.half_width;
            (-e, e)
        } else {
            CHART_S
        };
        let mut seam: Vec<(usize, usize)> = Vec::new();
        let mut t = CHART_T.0;
        let mut row = 0usize;
        while t <= CHART_T.1 + 1e-9 {
            let face_band = t > -shape.chin_drop - 10.0 && t < 60.0;
            let step = if face_band { 3.5 } else { 7.0 };
            let offset = if row % 2 == 1 { step * 0.5 } else { 0.0 };
            // The lattice's columns are the open chart's, continued round the back.
            let mut s = CHART_S.0 + offset;
            if closed {
                s -= step * ((s - s0) / step).floor();
                seam.push((verts.len(), 0));
                verts.push(Vert {
                    st: Vector2::new(s0, t),
                    kind: Kind::Skin,
                });
                if s < s0 + 0.25 * step {
                    s += step;
                }
            }
            while s <= s1 + 1e-9 {
                if closed && s > s1 - 0.25 * step {
                    break;
                }
                let fine = s.abs() < 85.0;
                let keep = if face_band && !fine {
                    // coarse outside the face: every other lattice point
                    ((s - CHART_S.0 - offset) / step).round() as i64 % 2 == 0
                } else {
                    true
                };
                if keep {
                    let x = shape.frontal_x(s, t);
                    let front = libm::cos(s / shape.half_width) > 0.3;
                    if !(front && near_feature(x, t)) {
                        verts.push(Vert {
                            st: Vector2::new(s, t),
                            kind: Kind::Skin,
                        });
                    }
                }
                s += step;
            }
            if closed {
                if let Some(last) = seam.last_mut() {
                    last.1 = verts.len();
                }
                verts.push(Vert {
                    st: Vector2::new(s1, t),
                    kind: Kind::Skin,
                });
            }
            t += step;
            row += 1;
        }

        // Triangulate the chart.
        let points: Vec<spade::Point2<f64>> = verts
            .iter()
            .map(|v| spade::Point2::new(v.st.x, v.st.y))
            .collect();
        let mut triangles: Vec<[u32; 3]> = Vec::new();
        if let Ok(cdt) =
            spade::ConstrainedDelaunayTriangulation::<spade::Point2<f64>>::try_bulk_load_cdt(
                points,
                constraints,
                |_| {},
            )
        {
            use spade::Triangulation;
            for f in cdt.inner_faces() {
                let vs = f.vertices();
                let ids = [
                    vs[0].fix().index() as u32,
                    vs[1].fix().index() as u32,
                    vs[2].fix().index() as u32,
                ];
                // Drop triangles inside the lid margins and the lip line (the holes).
                let hole = |ring_of: &dyn Fn(&Kind) -> Option<(usize, u8)>| {
                    let r: Vec<_> = ids
                        .iter()
                        .map(|&i| ring_of(&verts[i as usize].kind))
                        .collect();
                    r.iter().all(|x| matches!(x, Some((0, _))))
                        && r.windows(2).all(|w| w[0].map(|a| a.1) == w[1].map(|a| a.1))
                };
                let in_eye = hole(&|k: &Kind| match k {
                    Kind::EyeRing { side, ring, .. } => {
                        Some((*ring, if *side > 0.0 { 1 } else { 2 }))
                    }
                    _ => None,
                });
                let in_mouth = hole(&|k: &Kind| match k {
                    Kind::MouthRing { ring, .. } => Some((*ring, 0)),
                    _ => None,
                });
                if in_eye || in_mouth {
                    continue;
                }
                // Counter-clockwise in the chart (s right, t up) = outward-facing.
                let p = |i: u32| verts[i as usize].st;
                let (a, b, c) = (p(ids[0]), p(ids[1]), p(ids[2]));
                let cross = (b - a).perp(&(c - a));
                triangles.push(if cross >= 0.0 {
                    ids
                } else {
                    [ids[0], ids[2], ids[1]]
                });
            }
        }
        let mut tri_uv: Vec<[[f32; 2]; 3]> = triangles
            .iter()
            .map(|t| {
                [
                    chart_uv(verts[t[0] as usize].st),
                    chart_uv(verts[t[1] as usize].st),
                    chart_uv(verts[t[2] as usize].st),
                ]
            })
            .collect();
        let mut tri_material = vec![MAT_SKIN; triangles.len()];

        // Eyeballs: UV spheres around the forward axis; texture u = azimuth, v = polar angle.
        for &side in &[1.0f64, -1.0] {
            let (nr, ns) = (14usize, 24usize);
            let base = verts.len() as u32;
            verts.push(Vert {
                st: Vector2::zeros(),
                kind: Kind::Eyeball {
                    side,
                    dir: Vector3::new(0.0, 0.0, 1.0),
                },
            });
            for r in 1..=nr {
                let pol = std::f64::consts::PI * 0.75 * r as f64 / nr as f64;
                for j in 0..ns {
                    let az = 2.0 * std::f64::consts::PI * j as f64 / ns as f64;
                    let dir = Vector3::new(
                        libm::sin(pol) * libm::cos(az),
                        libm::sin(pol) * libm::sin(az),
                        libm::cos(pol),
                    );
                    verts.push(Vert {
                        st: Vector2::zeros(),
                        kind: Kind::Eyeball { side, dir },
                    });
                }
            }
            let uv_of = |r: usize, j: usize| -> [f32; 2] {
                [j as f32 / ns as f32, 1.0 - r as f32 / nr as f32]
            };
            let idx = |r: usize, j: usize| -> u32 {
                if r == 0 {
                    base
                } else {
                    base + 1 + ((r - 1) * ns + j % ns) as u32
                }
            };
            for r in 0..nr {
                for j in 0..ns {
                    if r == 0 {
                        triangles.push([idx(0, 0), idx(1, j), idx(1, j + 1)]);
                        tri_uv.push([[0.5, 1.0], uv_of(1, j), uv_of(1, j + 1)]);
                    } else {
                        triangles.push([idx(r, j), idx(r + 1, j), idx(r + 1, j + 1)]);
                        tri_uv.push([uv_of(r, j), uv_of(r + 1, j), uv_of(r + 1, j + 1)]);
                        triangles.push([idx(r, j), idx(r + 1, j + 1), idx(r, j + 1)]);
                        tri_uv.push([uv_of(r, j), uv_of(r + 1, j + 1), uv_of(r, j + 1)]);
                    }
                    tri_material.push(MAT_EYE);
                    if r > 0 {
                        tri_material.push(MAT_EYE);
                    }
                }
            }
        }

        // Mouth cavity (back wall), upper and lower teeth: grids in a local frame around
        // the mouth centre; texture v in [0, 1/3) cavity, [1/3, 2/3) upper teeth, [2/3, 1]
        // lower teeth (see `crate::albedo`).
        let mut grid = |x0: f64,
                        x1: f64,
                        y0: f64,
                        y1: f64,
                        z: &dyn Fn(f64, f64) -> f64,
                        mk: &dyn Fn(Vector3<f64>) -> Kind,
                        v0: f32| {
            let (nx, ny) = (16usize, 6usize);
            let base = verts.len() as u32;
            for j in 0..=ny {
                for i in 0..=nx {
                    let x = x0 + (x1 - x0) * i as f64 / nx as f64;
                    let y = y0 + (y1 - y0) * j as f64 / ny as f64;
                    verts.push(Vert {
                        st: Vector2::zeros(),
                        kind: mk(Vector3::new(x, y, z(x, y))),
                    });
                }
            }
            for j in 0..ny {
                for i in 0..nx {
                    let a = base + (j * (nx + 1) + i) as u32;
                    let b = a + 1;
                    let c = a + (nx + 1) as u32;
                    let d = c + 1;
                    let uv = |ii: usize, jj: usize| -> [f32; 2] {
                        [ii as f32 / nx as f32, v0 + (jj as f32 / ny as f32) * 0.333]
                    };
                    triangles.push([a, b, d]);
                    tri_uv.push([uv(i, j), uv(i + 1, j), uv(i + 1, j + 1)]);
                    triangles.push([a, d, c]);
                    tri_uv.push([uv(i, j), uv(i + 1, j + 1), uv(i, j + 1)]);
                    tri_material.push(MAT_MOUTH);
                    tri_material.push(MAT_MOUTH);
                }
            }
        };
        let w = mw + 6.0;
        let mouth = |jaw: f64| move |local: Vector3<f64>| Kind::Mouth { jaw, local };
        grid(
            -w,
            w,
            -18.0,
            10.0,
            &|x, _| -19.0 - 0.012 * x * x,
            &mouth(0.5),
            0.0,
        );
        grid(
            -mw * 0.8,
            mw * 0.8,
            -1.5,
            7.0,
            &|x, _| -5.5 - 0.014 * x * x,
            &mouth(0.0),
            0.3333,
        );
        grid(
            -mw * 0.75,
            mw * 0.75,
            -7.0,
            1.0,
            &|x, _| -6.5 - 0.014 * x * x,
            &mouth(1.0),
            0.6667,
        );
        // Eye sockets behind the eyeballs, so that the lid corners never show through.
        for side in [1.0f64, -1.0] {
            let hw = shape.eye_half_width + 5.0;
            grid(
                -hw,
                hw,
                -shape.eye_lower - 6.0,
                shape.eye_upper + 6.0,
                &|x, _| 5.0 - 0.02 * x * x,
                &|local| Kind::Socket { side, local },
                0.0,
            );
        }

        if closed {
            weld(&mut verts, &mut triangles, &mut landmarks, &seam);
        }

        // Cheeks and jaw corners (facecap-expressive): the front skin vertex nearest to
        // the point the scheme defines, so that the mesh itself is unchanged. Cheek:
        // halfway across from the outer eye corner to the mouth corner, 45% of the way
        // down from the eyes to the mouth; jaw: the jaw line (0.8 of the face's
        // half-width) 10 mm below the mouth line.
        let front = shape.half_width * std::f64::consts::FRAC_PI_2 * 0.9;
        let nearest_skin = |x: f64, t: f64| {
            let mut best = (f64::INFINITY, 0u32);
            for (i, v) in verts.iter().enumerate() {
                if !matches!(v.kind, Kind::Skin) || v.st.x.abs() > front {
                    continue;
                }
                let d = (shape.frontal_x(v.st.x, v.st.y) - x).powi(2) + (v.st.y - t).powi(2);
                if d < best.0 {
                    best = (d, i as u32);
                }
            }
            best.1
        };
        for side in [1.0f64, -1.0] {
            let sfx = if side > 0.0 { "left" } else { "right" };
            let eye_outer = shape.eye_half_distance + shape.eye_half_width;
            let cheek = (
                side * 0.5 * (eye_outer + shape.mouth_half_width),
                -0.45 * shape.mouth_drop,
            );
            landmarks.insert(format!("{sfx}_cheek"), nearest_skin(cheek.0, cheek.1));
            let t = -shape.mouth_drop - 10.0;
            let jaw = side * 0.8 * shape.section(t).0;
            landmarks.insert(format!("{sfx}_jaw"), nearest_skin(jaw, t));
        }

        ProceduralHead {
            shape,
            verts,
            triangles,
            tri_uv,
            tri_material,
            landmarks,
        }
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.verts.len()
    }

    /// Texture coordinates of the skin vertices at rest (chart coordinates), for painting.
    pub fn landmark_uv(&self, name: &str) -> Option<[f32; 2]> {
        let i = *self.landmarks.get(name)? as usize;
        Some(chart_uv(self.verts[i].st))
    }

    /// Rest chart position of the brow curve, for painting: `side` +1 left, -1 right,
    /// `u` from 0 (inner) to 1 (outer).
    pub fn brow_uv(&self, side: f64, u: f64) -> [f32; 2] {
        let p = brow_point(&self.shape, side, u);
        chart_uv(Vector2::new(self.shape.chart_s(p.x, p.y), p.y))
    }

    /// Rest chart outline of the lips (the vermilion border, ring 2) as texture
    /// coordinates, for painting.
    pub fn lip_outline_uv(&self) -> Vec<[f32; 2]> {
        self.ring_uv(|k| matches!(k, Kind::MouthRing { ring: 2, .. }))
    }

    /// Rest chart outline of the lip line (ring 0) as texture coordinates.
    pub fn lip_line_uv(&self) -> Vec<[f32; 2]> {
        self.ring_uv(|k| matches!(k, Kind::MouthRing { ring: 0, .. }))
    }

    /// Rest chart outline of an eye loop as texture coordinates.
    pub fn eye_ring_uv(&self, side: f64, ring: usize) -> Vec<[f32; 2]> {
        self.ring_uv(
            |k| matches!(k, Kind::EyeRing { side: s, ring: r, .. } if *s == side && *r == ring),
        )
    }

    fn ring_uv(&self, f: impl Fn(&Kind) -> bool) -> Vec<[f32; 2]> {
        self.verts
            .iter()
            .filter(|v| f(&v.kind))
            .map(|v| chart_uv(v.st))
            .collect()
    }

    /// Vertex positions (head frame, mm) for expression weights (`name -> weight`,
    /// unknown names ignored).
    pub fn positions(&self, weights: &BTreeMap<String, f64>) -> Vec<Vector3<f64>> {
        let w = |n: &str| weights.get(n).copied().unwrap_or(0.0);
        let sh = &self.shape;
        let mc = sh.mouth_centre();
        let jaw_open = w("jawOpen");
        let jaw_side = w("jawLeft") - w("jawRight");
        let eyeballs = [sh.eyeball_centre(1.0), sh.eyeball_centre(-1.0)];
        // The jaw moves the lower face down and back.
        let jaw_disp = Vector3::new(6.0 * jaw_side, -15.0 * jaw_open, -5.0 * jaw_open);
        // Lip-line centre drop with the jaw, used by the mouth cavity.
        self.verts
            .iter()
            .map(|v| match v.kind {
                Kind::Eyeball { side, dir } => {
                    let c = eyeballs[if side > 0.0 { 0 } else { 1 }];
                    c + dir * EYEBALL_RADIUS
                }
                Kind::Mouth { jaw, local } => {
                    let base = sh.surface(0.0, mc.y);
                    let j = jaw_disp * jaw;
                    Vector3::new(local.x, mc.y + local.y, base.z + local.z) + j
                }
                Kind::Socket { side, local } => eyeballs[if side > 0.0 { 0 } else { 1 }] + local,
                _ => self.skin_position(v, &w, jaw_disp, &eyeballs),
            })
            .collect()
    }

    fn skin_position(
        &self,
        v: &Vert,
        w: &dyn Fn(&str) -> f64,
        jaw_disp: Vector3<f64>,
        eyeballs: &[Vector3<f64>; 2],
    ) -> Vector3<f64> {
        let sh = &self.shape;
        let mc = sh.mouth_centre();
        let x = sh.frontal_x(v.st.x, v.st.y);
        let y = v.st.y;
        let front = libm::cos(v.st.x / sh.half_width);
        let fw = smoothstep(0.2, 0.6, front); // deformations act on the front only
        let mut d = Vector2::<f64>::zeros(); // chart displacement
        let mut dz = 0.0;

        // --- Rest shape of the loops: close the lip line.
        if let Kind::MouthRing { ring, alpha } = v.kind {
            let sa = libm::sin(alpha);
            let close = 2.5 * (1.0 - ring as f64 / 4.0);
            d.y -= close * sa;
            let ca = libm::cos(alpha);
            let lip = match ring {
                0 => 0.55,
                1 => 1.0,
                2 => 0.8,
                3 => 0.25,
                _ => 0.0,
            };
            let corner = 1.0 - 0.7 * ca.powi(4);
            let lower = if sa < 0.0 && ring > 0 { 1.1 } else { 1.0 };
            dz += sh.lip_fullness * lip * corner * lower;
        }

        // Side of the mouth the vertex moves with when the jaw opens.
        let lower_lip_w = match v.kind {
            Kind::MouthRing { alpha, ring } => {
                let sa = libm::sin(alpha);
                if sa < 0.0 {
                    libm::pow(-sa, 0.6) * (1.0 - 0.05 * ring as f64)
                } else {
                    0.0
                }
            }
            _ => {
                let below = smoothstep(mc.y + 2.0, mc.y - 22.0, y);
                let lateral = 1.0 - smoothstep(35.0, 70.0, x.abs());
                let neck = 1.0 - smoothstep(-sh.chin_drop - 4.0, -sh.chin_drop - 30.0, y);
                below * lateral * neck
            }
        };
        d.x += jaw_disp.x * lower_lip_w;
        d.y += jaw_disp.y * lower_lip_w;
        dz += jaw_disp.z * lower_lip_w;

        let is_upper_lip = matches!(v.kind, Kind::MouthRing { alpha, ring } if libm::sin(alpha) > 0.0 && ring <= 2);
        let is_lower_lip = matches!(v.kind, Kind::MouthRing { alpha, ring } if libm::sin(alpha) < 0.0 && ring <= 2);
        let is_lip = is_upper_lip || is_lower_lip;

        for &(side, sfx) in &[(1.0f64, "L"), (-1.0f64, "R")] {
            let corner = Vector2::new(side * sh.mouth_half_width, mc.y);
            let gc = gauss(x - corner.x, 16.0, y - corner.y, 14.0);
            // Smile: corners up and out, cheeks up.
            let smile = w(&format!("mouthSmile_{sfx}"));
            d += Vector2::new(side * 5.0, 6.0) * (smile * gc);
            let cheek = gauss(x - side * 40.0, 18.0, y + 28.0, 16.0);
            d.y += 2.5 * smile * cheek;
            dz += 2.0 * smile * cheek;
            // Frown: corners down.
            let frown = w(&format!("mouthFrown_{sfx}"));
            d.y -= 6.0 * frown * gc;
            // Stretch: corners out and a little down.
            let stretch = w(&format!("mouthStretch_{sfx}"));
            d += Vector2::new(side * 7.0, -2.0) * (stretch * gc);
            // Press: lips thinner towards the lip line.
            let press = w(&format!("mouthPress_{sfx}"));
            let half = if x * side > 0.0 { 1.0 } else { 0.5 };
            if is_upper_lip {
                d.y -= 1.8 * press * half;
            }
            if is_lower_lip {
                d.y += 1.8 * press * half;
            }
            // Upper lip up (AU11-ish) and lower lip down (AU16), one side each.
            let uu = w(&format!("mouthUpperUp_{sfx}"));
            let ld = w(&format!("mouthLowerDown_{sfx}"));
            let sidew = smoothstep(-12.0, 12.0, side * x);
            if is_upper_lip {
                d.y += 3.5 * uu * sidew;
            }
            if is_lower_lip {
                d.y -= 4.0 * ld * sidew;
            }
            // Cheek squint (AU6).
            let cs = w(&format!("cheekSquint_{sfx}"));
            let ch = gauss(x - side * 40.0, 16.0, y + 18.0, 12.0);
            d.y += 4.0 * cs * ch;
            dz += 1.5 * cs * ch;
            // Nose sneer (AU9): nose wing and upper lip up, inner brow down.
            let ns = w(&format!("noseSneer_{sfx}"));
            d.y += 3.0 * ns * gauss(x - side * 12.0, 9.0, y + sh.nose_length + 2.0, 9.0);
            d.y -= 2.5 * ns * gauss(x - side * 14.0, 12.0, y - sh.brow_height, 10.0);
            // Brows.
            let by = sh.brow_height;
            let inner = w(&format!("browInnerUp_{sfx}"));
            let outer = w(&format!("browOuterUp_{sfx}"));
            let down = w(&format!("browDown_{sfx}"));
            let eye_region_cut = if let Kind::EyeRing { ring, .. } = v.kind {
                if ring <= 1 { 0.0 } else { 0.5 }
            } else {
                1.0
            };
            let gin = gauss(x - side * 14.0, 14.0, y - by, 16.0) * eye_region_cut;
            let gout = gauss(x - side * 44.0, 15.0, y - by, 16.0) * eye_region_cut;
            let gall = gauss(x - side * 28.0, 24.0, y - by, 13.0) * eye_region_cut;
            d.y += 7.0 * inner * gin + 7.0 * outer * gout - 5.0 * down * gall;
            d.x -= side * 3.0 * down * gall;
        }
        // Mouth left/right, pucker, funnel, shrugs.
        let ml = w("mouthLeft") - w("mouthRight");
        let gm = gauss(x, 30.0, y - mc.y, 18.0);
        d.x += 5.0 * ml * gm;
        let pucker = w("mouthPucker") + 0.6 * w("mouthFunnel");
        for &side in &[1.0f64, -1.0] {
            let gc = gauss(x - side * sh.mouth_half_width, 14.0, y - mc.y, 12.0);
            d.x -= side * 8.0 * pucker * gc;
        }
        if is_lip {
            dz += 5.0 * pucker;
        }
        let funnel = w("mouthFunnel");
        if is_upper_lip {
            d.y += 2.0 * funnel;
        }
        if is_lower_lip {
            d.y -= 2.5 * funnel;
        }
        let su = w("mouthShrugUpper");
        if is_upper_lip {
            d.y += 3.0 * su;
        }
        d.y += 1.5 * su * gauss(x, 20.0, y - mc.y - 12.0, 8.0);
        let sl = w("mouthShrugLower");
        d.y += 2.5 * sl * gauss(x, 22.0, y - mc.y + 16.0, 12.0);
        if is_lower_lip {
            d.y += 1.5 * sl;
            dz += 1.5 * sl;
        }

        // --- Eyelids.
        let mut eye: Option<(usize, f64, usize, f64)> = None;
        if let Kind::EyeRing { side, ring, alpha } = v.kind {
            let i = if side > 0.0 { 0 } else { 1 };
            let sfx = if side > 0.0 { "L" } else { "R" };
            let sa = libm::sin(alpha);
            let fall = [1.0, 0.65, 0.3, 0.1, 0.0][ring.min(4)];
            let blink = w(&format!("eyeBlink_{sfx}"));
            let squint = w(&format!("eyeSquint_{sfx}"));
            let wide = w(&format!("eyeWide_{sfx}"));
            if sa > 0.0 {
                let close = (sh.eye_upper + 1.0 * sh.eye_lower) * sa;
                d.y -= close * fall * blink.min(1.0);
                d.y -= 1.0 * squint * fall * sa;
                d.y += 3.0 * wide * fall * sa;
            } else {
                d.y += 0.45 * sh.eye_lower * (-sa) * fall * squint;
                d.y += 0.1 * sh.eye_lower * (-sa) * fall * blink;
            }
            eye = Some((i, side, ring, alpha));
        }

        d *= fw;
        let st = v.st + d;
        let mut p = sh.surface(st.x, st.y);
        p.z += dz * fw;
        // Keep the lids in front of the eyeball.
        if let Some((i, _side, ring, _)) = eye {
            let c = eyeballs[i];
            let rr = EYEBALL_RADIUS + 1.5;
            let q2 = (p.x - c.x).powi(2) + (p.y - c.y).powi(2);
            let wk = [1.0, 1.0, 0.5, 0.15, 0.0][ring.min(4)];
            if q2 < rr * rr {
                let zs = c.z + libm::sqrt(rr * rr - q2);
                if zs > p.z {
                    p.z += (zs - p.z) * wk;
                }
            }
        }
        p
    }

    /// The head as a mesh to render, posed in the reference frame by `pose`
    /// (`X_ref = pose(X_head)`), for the given expression weights.
    pub fn render_mesh(
        &self,
        weights: &BTreeMap<String, f64>,
        pose: &crate::camera::Pose,
    ) -> RenderMesh {
        let pos: Vec<Vector3<f64>> = self
            .positions(weights)
            .iter()
            .map(|p| pose.transform(p))
            .collect();
        let mut m = RenderMesh {
            positions: pos,
            normals: Vec::new(),
            triangles: self.triangles.clone(),
            tri_uv: self.tri_uv.clone(),
            tri_material: self.tri_material.clone(),
        };
        m.recompute_normals();
        m
    }

    /// The head in the head frame as a [`facecap_mesh::TriMesh`] (for writing `.obj`).
    pub fn to_trimesh(
        &self,
        weights: &BTreeMap<String, f64>,
    ) -> Result<facecap_mesh::TriMesh, facecap_mesh::MeshError> {
        let mut m =
            facecap_mesh::TriMesh::from_triangles(self.positions(weights), self.triangles.clone())?;
        let mut tc = Vec::with_capacity(self.triangles.len() * 3);
        let mut ttc = Vec::with_capacity(self.triangles.len());
        for uv in &self.tri_uv {
            let b = tc.len() as u32;
            for c in uv {
                tc.push(Vector2::new(c[0] as f64, c[1] as f64));
            }
            ttc.push([b, b + 1, b + 2]);
        }
        m.texcoords = tc;
        m.triangle_texcoords = Some(ttc);
        Ok(m)
    }
}

/// A point of the eyebrow arch at `u` in [0, 1] (inner to outer), frontal coordinates.
fn brow_point(sh: &HeadShape, side: f64, u: f64) -> Vector2<f64> {
    let x = side * (sh.eye_half_distance - 18.0 + 38.0 * u);
    let arch = 4.0 * libm::sin(std::f64::consts::PI * (0.2 + 0.8 * u)) - 1.5 * u;
    Vector2::new(x, sh.brow_height - 1.0 + arch)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Edges used by exactly one triangle.
    fn open_edges(triangles: &[[u32; 3]]) -> Vec<[u32; 2]> {
        let mut count: BTreeMap<[u32; 2], usize> = BTreeMap::new();
        for t in triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry([a.min(b), a.max(b)]).or_default() += 1;
            }
        }
        count
            .into_iter()
            .filter(|(_, c)| *c == 1)
            .map(|(e, _)| e)
            .collect()
    }

    #[test]
    fn closed_head_has_no_opening_behind_the_face_and_the_same_front() {
        let shape = HeadShape::default();
        let open = ProceduralHead::new(shape);
        let closed = ProceduralHead::closed(shape);
        let w = BTreeMap::from([
            ("mouthSmile_L".to_string(), 0.8),
            ("jawOpen".to_string(), 0.4),
        ]);
        let (po, pc) = (open.positions(&w), closed.positions(&w));
        // The open head's skin ends about 116 degrees round each side: open edges behind
        // the ears. The closed head's only open edges are the neck's end, the crown's
        // pinpoint and the face's own openings (eyes, mouth), all in front or at the ends.
        let behind = |p: &[Vector3<f64>], tri: &[[u32; 3]]| {
            open_edges(tri)
                .iter()
                .filter(|e| {
                    let v = p[e[0] as usize];
                    v.z < 0.0 && v.y > CHART_T.0 + 1.0 && v.y < SKULL_TOP - 1.0
                })
                .count()
        };
        assert!(behind(&po, &open.triangles) > 20);
        assert_eq!(behind(&pc, &closed.triangles), 0);
        // No edge is shared by more than two triangles (the seam is welded, not doubled).
        let mut count: BTreeMap<[u32; 2], usize> = BTreeMap::new();
        for t in &closed.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry([a.min(b), a.max(b)]).or_default() += 1;
            }
        }
        assert!(count.values().all(|&c| c <= 2));
        // Same landmarks at the same places, posed the same.
        assert_eq!(open.landmarks.len(), closed.landmarks.len());
        for (name, &i) in &open.landmarks {
            let j = closed.landmarks[name] as usize;
            assert!((po[i as usize] - pc[j]).norm() < 1e-9, "{name}");
        }
    }

    #[test]
    fn expressive_landmarks_sit_on_the_cheeks_and_jaw() {
        let h = ProceduralHead::new(HeadShape::default());
        let p = h.positions(&BTreeMap::new());
        let at = |n: &str| p[h.landmarks[n] as usize];
        for (r, l) in [("right_cheek", "left_cheek"), ("right_jaw", "left_jaw")] {
            // Mirror images of each other (within the lattice's spacing).
            let (a, b) = (at(r), at(l));
            assert!(
                (a.x + b.x).abs() < 4.0 && (a.y - b.y).abs() < 4.0,
                "{r} {a} {l} {b}"
            );
            assert!(a.x < 0.0 && b.x > 0.0);
        }
        // Cheek below the eye, above the mouth corner, between them across.
        let (c, e, m) = (
            at("left_cheek"),
            at("left_eye_outer"),
            at("mouth_left_corner"),
        );
        assert!(c.y < e.y - 20.0 && c.y > m.y + 20.0, "{c} {e} {m}");
        assert!(c.x < e.x && c.x > m.x);
        // Jaw outside and below the mouth corner, above the chin.
        let (j, ch) = (at("left_jaw"), at("chin"));
        assert!(j.x > m.x + 20.0 && j.y < m.y && j.y > ch.y, "{j} {m} {ch}");
        // A smile lifts the cheek; opening the jaw lowers the jaw point and the chin.
        let smile = h.positions(&BTreeMap::from([("mouthSmile_L".to_string(), 1.0)]));
        assert!(smile[h.landmarks["left_cheek"] as usize].y > c.y + 1.0);
        let open = h.positions(&BTreeMap::from([("jawOpen".to_string(), 1.0)]));
        assert!(open[h.landmarks["chin"] as usize].y < ch.y - 10.0);
        assert!(open[h.landmarks["left_jaw"] as usize].y < j.y - 3.0);
    }

    #[test]
    fn head_has_holes_landmarks_and_a_closed_neutral_mouth() {
        let h = ProceduralHead::new(HeadShape::default());
        assert!(h.triangles.len() > 3000, "{} triangles", h.triangles.len());
        let p = h.positions(&BTreeMap::new());
        assert!(p.iter().all(|v| v.iter().all(|c| c.is_finite())));
        let up = h.landmarks["upper_lip_inner_centre"] as usize;
        let lo = h.landmarks["lower_lip_inner_centre"] as usize;
        assert_ne!(up, lo, "upper and lower inner lip are separate vertices");
        assert!((p[up] - p[lo]).norm() < 1e-9, "neutral mouth is closed");
        let mut w = BTreeMap::new();
        w.insert("jawOpen".to_string(), 1.0);
        let q = h.positions(&w);
        assert!((q[up] - q[lo]).norm() > 10.0, "jaw opens the mouth");
        // Blinking brings the upper lid down to the lower lid.
        let t = h.landmarks["left_eye_top"] as usize;
        let b = h.landmarks["left_eye_bottom"] as usize;
        let open = p[t].y - p[b].y;
        let mut w = BTreeMap::new();
        w.insert("eyeBlink_L".to_string(), 1.0);
        let q = h.positions(&w);
        assert!(
            open > 7.0 && q[t].y - q[b].y < 1.0,
            "{open} {}",
            q[t].y - q[b].y
        );
        // Left is +x (subject's left).
        assert!(p[h.landmarks["left_eye_outer"] as usize].x > 40.0);
        assert!(
            p[h.landmarks["nose_tip"] as usize].z
                > p[h.landmarks["left_eye_top"] as usize].z + 15.0
        );
    }
}
