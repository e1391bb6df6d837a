//! Procedural albedo: skin with low-contrast multi-scale noise (enough fine texture for
//! stereo matching and AAM texture models), darker eyebrows and hairline, lips, lid
//! margins, nostrils, a few marks (moles), and eyeballs with sclera, iris and pupil.
//!
//! Colours are linear RGB in [0, 1]. Everything is a pure function of the parameters and
//! the seed, so a subject's textures are the same on every run.

use nalgebra::Vector2;

use crate::procedural::{self, ProceduralHead};
use crate::raster::Texture;
use crate::rng::{fbm2, value_noise2};
use facecap_core::rng::Rng;

facecap_core::with_defaults! {
    /// The colours and marks of one subject's skin, eyes and mouth.
    #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
    pub struct SkinParams {
        pub skin: [f32; 3] = [0.78, 0.58, 0.47],
        pub lips: [f32; 3] = [0.62, 0.30, 0.30],
        pub brows: [f32; 3] = [0.16, 0.11, 0.08],
        pub hair: [f32; 3] = [0.12, 0.08, 0.06],
        pub iris: [f32; 3] = [0.30, 0.20, 0.10],
        /// Contrast of the fine skin noise (fraction of the skin value).
        pub fine_contrast: f32 = 0.07,
        /// Moles: chart position (mm) and radius (mm).
        pub marks: Vec<[f64; 3]> = vec![[22.0, -30.0, 1.2], [-40.0, 35.0, 0.9], [35.0, -75.0, 1.0]],
        /// Hairline height above the eye line (mm).
        pub hairline: f64 = 78.0,
        pub seed: u64 = 1,
    }
}

impl SkinParams {
    /// Random but plausible colours and marks.
    pub fn random(rng: &mut Rng) -> Self {
        let tone = rng.range(0.0, 1.0) as f32; // light .. dark
        let skin = lerp3([0.86, 0.67, 0.56], [0.45, 0.30, 0.22], tone);
        let skin = [
            skin[0] * (1.0 + 0.04 * rng.normal() as f32),
            skin[1] * (1.0 + 0.04 * rng.normal() as f32),
            skin[2] * (1.0 + 0.04 * rng.normal() as f32),
        ];
        let lips = [skin[0] * 0.82, skin[1] * 0.55, skin[2] * 0.62];
        let hair_dark = rng.range(0.03, 0.35) as f32;
        let hair = [hair_dark * 1.3, hair_dark, hair_dark * 0.75];
        let irises = [
            [0.28, 0.17, 0.08],
            [0.20, 0.35, 0.50],
            [0.30, 0.38, 0.20],
            [0.15, 0.10, 0.06],
        ];
        let iris = irises[rng.below(irises.len() as u64) as usize];
        let nm = 2 + rng.below(4) as usize;
        let marks = (0..nm)
            .map(|_| {
                [
                    rng.range(-55.0, 55.0),
                    rng.range(-95.0, 50.0),
                    rng.range(0.6, 1.6),
                ]
            })
            .collect();
        SkinParams {
            skin,
            lips,
            brows: [hair[0] * 0.9, hair[1] * 0.9, hair[2] * 0.9],
            hair,
            iris,
            fine_contrast: rng.range(0.05, 0.09) as f32,
            marks,
            hairline: rng.range(68.0, 85.0),
            seed: rng.next_u64(),
        }
    }
}

fn lerp3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Signed distance to a closed polygon (negative inside).
pub fn polygon_signed_distance(p: Vector2<f64>, poly: &[Vector2<f64>]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return f64::INFINITY;
    }
    let mut d = f64::INFINITY;
    let mut inside = false;
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        d = d.min(segment_distance(p, a, b));
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    if inside { -d } else { d }
}

fn segment_distance(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).norm()
}

/// Texture resolution of the procedural skin (texels along u and v).
pub const SKIN_TEXTURE: (usize, usize) = (900, 1260);

/// The three textures of the procedural head, in material order (skin, eye, mouth).
pub fn procedural_textures(head: &ProceduralHead, p: &SkinParams) -> Vec<Texture> {
    vec![skin_texture(head, p), eye_texture(p), mouth_texture(p)]
}

/// Where the facial features are on a skin texture, in a 2D millimetre layout that maps
/// linearly to texture coordinates: `mm = origin + uv * size`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FeatureLayout {
    /// Millimetres of the texture's (u, v) = (0, 0) corner and of its whole extent.
    pub origin: [f64; 2],
    pub size: [f64; 2],
    /// Vermilion border (outer lip outline), closed.
    pub lips: Vec<Vector2<f64>>,
    /// Lip line (inner lip outline), closed.
    pub lip_line: Vec<Vector2<f64>>,
    /// Lid margins, closed, one per eye.
    pub eyes: Vec<Vec<Vector2<f64>>>,
    /// Eyebrow centre lines, inner to outer, one per brow.
    pub brows: Vec<Vec<Vector2<f64>>>,
    pub nostrils: Vec<Vector2<f64>>,
    /// Hair above this layout y (mm) when set, and beyond |x| of the second value.
    pub hairline: Option<(f64, f64)>,
}

impl FeatureLayout {
    /// Layout position of a texture coordinate.
    pub fn to_mm(&self, uv: [f32; 2]) -> Vector2<f64> {
        Vector2::new(
            self.origin[0] + uv[0] as f64 * self.size[0],
            self.origin[1] + uv[1] as f64 * self.size[1],
        )
    }

    /// The procedural head's layout: its chart.
    pub fn procedural(head: &ProceduralHead) -> Self {
        let (s0, s1) = procedural::CHART_S;
        let (t0, t1) = procedural::CHART_T;
        let mut l = FeatureLayout {
            origin: [s0, t0],
            size: [s1 - s0, t1 - t0],
            ..Default::default()
        };
        l.lips = head
            .lip_outline_uv()
            .into_iter()
            .map(|q| l.to_mm(q))
            .collect();
        l.lip_line = head.lip_line_uv().into_iter().map(|q| l.to_mm(q)).collect();
        l.eyes = [1.0, -1.0]
            .iter()
            .map(|&s| {
                head.eye_ring_uv(s, 0)
                    .into_iter()
                    .map(|q| l.to_mm(q))
                    .collect()
            })
            .collect();
        l.brows = [1.0, -1.0]
            .iter()
            .map(|&s| {
                (0..=16)
                    .map(|i| l.to_mm(head.brow_uv(s, i as f64 / 16.0)))
                    .collect()
            })
            .collect();
        l.nostrils = ["left_nostril", "right_nostril"]
            .iter()
            .filter_map(|n| head.landmark_uv(n).map(|q| l.to_mm(q)))
            .collect();
        l.hairline = Some((0.0, 95.0));
        l
    }
}

/// The skin texture of the procedural head.
pub fn skin_texture(head: &ProceduralHead, p: &SkinParams) -> Texture {
    let (w, h) = SKIN_TEXTURE;
    paint_skin(&FeatureLayout::procedural(head), p, w, h)
}

/// Paints a skin texture of `w × h` texels for a feature layout.
pub fn paint_skin(layout: &FeatureLayout, p: &SkinParams, w: usize, h: usize) -> Texture {
    let seed = p.seed;
    let lips = &layout.lips;
    let lip_line = &layout.lip_line;
    // Bounding boxes (grown by the features' reach) to skip distance computations.
    let bbox = |pts: &[Vector2<f64>], grow: f64| -> [f64; 4] {
        pts.iter().fold(
            [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
            |b, q| {
                [
                    b[0].min(q.x - grow),
                    b[1].min(q.y - grow),
                    b[2].max(q.x + grow),
                    b[3].max(q.y + grow),
                ]
            },
        )
    };
    let inside =
        |b: &[f64; 4], q: Vector2<f64>| q.x >= b[0] && q.x <= b[2] && q.y >= b[1] && q.y <= b[3];
    let lips_box = bbox(lips, 2.0);
    let brow_boxes: Vec<[f64; 4]> = layout.brows.iter().map(|b| bbox(b, 5.0)).collect();
    let eye_boxes: Vec<[f64; 4]> = layout.eyes.iter().map(|e| bbox(e, 3.0)).collect();
    Texture::from_fn(w, h, |u, v| {
        let c = layout.to_mm([u as f32, v as f32]);
        let (s, t) = (c.x, c.y);
        // Skin: large blotches, medium mottling, fine pores.
        let low = fbm2(s / 30.0, t / 30.0, 3, seed) as f32;
        let mid = fbm2(s / 6.0, t / 6.0, 3, seed ^ 0x55) as f32;
        let fine = (value_noise2(s / 0.7, t / 0.7, seed ^ 0xAA) - 0.5) as f32;
        let k = 1.0 + 0.10 * low + 0.06 * mid + 2.0 * p.fine_contrast * fine;
        let mut col = [p.skin[0] * k, p.skin[1] * k, p.skin[2] * k];
        // Cheek redness.
        for side in [1.0, -1.0] {
            let g = libm::exp(-(((s - side * 42.0) / 20.0).powi(2) + ((t + 28.0) / 15.0).powi(2)))
                as f32;
            col[0] *= 1.0 + 0.06 * g;
            col[1] *= 1.0 - 0.04 * g;
        }
        // Hair above the hairline (irregular edge) and at the sides.
        if let Some((_, side_x)) = layout.hairline {
            let edge = p.hairline + 6.0 * fbm2(s / 15.0, 0.0, 2, seed ^ 0x77);
            let side_hair = smoothstep(side_x, side_x + 15.0, s.abs()) * smoothstep(-20.0, 10.0, t);
            let hair_w = smoothstep(edge - 1.0, edge + 3.0, t).max(side_hair) as f32;
            if hair_w > 0.0 {
                let strands = (0.7 + 0.6 * value_noise2(s / 0.5, t / 6.0, seed ^ 0x99)) as f32;
                let hc = [
                    p.hair[0] * strands,
                    p.hair[1] * strands,
                    p.hair[2] * strands,
                ];
                col = lerp3(col, hc, hair_w);
            }
        }
        // Eyebrows: thicker at the inner end, hair-like strokes.
        for (b, bb) in layout.brows.iter().zip(&brow_boxes) {
            if !inside(bb, c) {
                continue;
            }
            let mut best = (f64::INFINITY, 0.0);
            for i in 0..b.len().saturating_sub(1) {
                let d = segment_distance(c, b[i], b[i + 1]);
                if d < best.0 {
                    best = (d, i as f64 / (b.len() - 1) as f64);
                }
            }
            let half = 3.2 - 1.8 * best.1;
            let wb = (1.0 - smoothstep(half - 0.8, half + 0.6, best.0)) as f32;
            if wb > 0.0 {
                let strokes = (0.55 + 0.9 * value_noise2(s / 0.4, t / 2.5, seed ^ 0x33)) as f32;
                let a = (wb * strokes.min(1.0)).min(1.0) * 0.9;
                col = lerp3(col, p.brows, a);
            }
        }
        // Lips: inside the vermilion border, with fine vertical lines; darker lip line.
        if lips.len() >= 3 && inside(&lips_box, c) {
            let dl = polygon_signed_distance(c, lips);
            let wl = (1.0 - smoothstep(-0.6, 0.6, dl)) as f32;
            if wl > 0.0 {
                let lines =
                    (1.0 + 0.08 * (value_noise2(s / 0.5, t / 4.0, seed ^ 0x11) - 0.5)) as f32;
                let lc = [p.lips[0] * lines, p.lips[1] * lines, p.lips[2] * lines];
                col = lerp3(col, lc, wl);
            }
        }
        if lip_line.len() >= 3 && inside(&lips_box, c) {
            let dll = polygon_signed_distance(c, lip_line).abs();
            let wll = (1.0 - smoothstep(0.3, 1.5, dll)) as f32;
            col = lerp3(
                col,
                [p.lips[0] * 0.45, p.lips[1] * 0.35, p.lips[2] * 0.35],
                wll * 0.8,
            );
        }
        // Lid margins: dark lash line, stronger on the upper lid.
        for (e, eb) in layout.eyes.iter().zip(&eye_boxes) {
            if !inside(eb, c) {
                continue;
            }
            let d = polygon_signed_distance(c, e);
            if d > -0.5 && d < 2.5 {
                let cy = e.iter().map(|q| q.y).sum::<f64>() / e.len() as f64;
                let upper = if t > cy { 1.0 } else { 0.45 };
                let a = ((1.0 - smoothstep(0.0, 1.8, d.max(0.0))) * upper) as f32 * 0.85;
                col = lerp3(col, [0.05, 0.04, 0.035], a);
            }
        }
        // Nostrils.
        for n in &layout.nostrils {
            let d = ((s - n.x) / 3.5).powi(2) + ((t - n.y + 0.5) / 2.0).powi(2);
            let a = (1.0 - smoothstep(0.5, 1.2, d)) as f32 * 0.8;
            col = lerp3(col, [0.12, 0.06, 0.05], a);
        }
        // Marks.
        for m in &p.marks {
            let d = ((s - m[0]).powi(2) + (t - m[1]).powi(2)).sqrt();
            let a = (1.0 - smoothstep(m[2] * 0.6, m[2], d)) as f32 * 0.7;
            col = lerp3(
                col,
                [p.skin[0] * 0.45, p.skin[1] * 0.35, p.skin[2] * 0.3],
                a,
            );
        }
        [
            col[0].clamp(0.0, 1.0),
            col[1].clamp(0.0, 1.0),
            col[2].clamp(0.0, 1.0),
        ]
    })
}

/// The eyeball texture: u = azimuth around the gaze axis, v = 1 at the front (pole)
/// falling to 0 at 135° from it.
pub fn eye_texture(p: &SkinParams) -> Texture {
    let seed = p.seed ^ 0xE7E;
    Texture::from_fn(128, 128, |u, v| {
        let polar = 0.75 * std::f64::consts::PI * (1.0 - v); // angle from the gaze axis
        let iris_r = libm::asin(6.0f64 / 12.0);
        let pupil_r = 0.2;
        if polar < pupil_r {
            return [0.02, 0.02, 0.02];
        }
        if polar < iris_r {
            let streak = (0.75 + 0.5 * value_noise2(u * 60.0, polar * 8.0, seed)) as f32;
            let limbus = smoothstep(iris_r * 0.8, iris_r, polar) as f32;
            let k = streak * (1.0 - 0.6 * limbus);
            return [p.iris[0] * k, p.iris[1] * k, p.iris[2] * k];
        }
        let vessels = (value_noise2(u * 40.0, polar * 10.0, seed ^ 3) * 0.08) as f32;
        [0.88 - vessels * 0.3, 0.84 - vessels, 0.80 - vessels]
    })
}

/// Mouth cavity and teeth: v in [0, 1/3) the cavity, [1/3, 2/3) the upper teeth,
/// [2/3, 1] the lower teeth (see [`crate::procedural`]).
pub fn mouth_texture(_p: &SkinParams) -> Texture {
    Texture::from_fn(128, 96, |u, v| {
        if v < 1.0 / 3.0 {
            let c = 1.0 - (2.0 * u - 1.0).abs() as f32;
            [0.22 - 0.1 * c, 0.05, 0.05]
        } else {
            let n = 10.0;
            let f = (u * n).fract();
            let gap = (1.0 - smoothstep(0.0, 0.08, f.min(1.0 - f))) as f32;
            let k = 1.0 - 0.6 * gap;
            [0.86 * k, 0.84 * k, 0.76 * k]
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_distance_sign() {
        let sq = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(2.0, 0.0),
            Vector2::new(2.0, 2.0),
            Vector2::new(0.0, 2.0),
        ];
        assert!((polygon_signed_distance(Vector2::new(1.0, 1.0), &sq) + 1.0).abs() < 1e-12);
        assert!((polygon_signed_distance(Vector2::new(3.0, 1.0), &sq) - 1.0).abs() < 1e-12);
    }
}
