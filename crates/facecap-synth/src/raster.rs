//! The CPU rasterizer: z-buffer, perspective-correct barycentrics, Lambertian shading and
//! supersampling anti-aliasing.
//!
//! # Method
//! Vertices are taken into the camera frame (`X_cam = R X_ref + t`) and projected
//! *through the lens* ([`facecap_stereo::camera::Camera::project`], OpenCV's Brown-Conrady
//! model). Triangles are then filled with straight edges between the distorted vertex
//! images: lens distortion is applied per vertex, which for the few-pixel triangles of a
//! head mesh is exact to far below a pixel, and makes every mesh vertex (so every
//! landmark) appear exactly where the camera model projects it. Planar scenes that need
//! the image to be exact everywhere (chessboards) are ray traced instead (see
//! [`crate::chessboard`]).
//!
//! Each pixel holds `s × s` samples on a regular grid (`s` = [`RenderOptions::supersampling`]);
//! a triangle covers a sample when its three edge functions agree in sign at the sample
//! (Pineda, "A parallel algorithm for polygon rasterization", SIGGRAPH 1988). Depth and the
//! attributes are interpolated perspective-correctly: the screen-space barycentrics `b_i`
//! are weighted by `1/z_i` and renormalised, and the z-test keeps the largest `1/z` (the
//! nearest surface). Coverage and depth are per sample; shading is per pixel and triangle,
//! at the mean barycentrics of that triangle's samples, weighted by their number (the
//! multisample anti-aliasing scheme), so a pixel's colour is the coverage-weighted mean of
//! the surfaces and background it sees.
//!
//! # Pixel convention
//! Pixel coordinates put the centre of the top-left pixel at (0, 0), x to the right, y
//! down (as [`facecap_core::Shape`] and OpenCV). Pixel `(px, py)` covers
//! `[px - 0.5, px + 0.5] × [py - 0.5, py + 0.5]`; its sample `(i, j)` (`0 <= i, j < s`) is at
//! `(px - 0.5 + (i + 0.5)/s, py - 0.5 + (j + 0.5)/s)`.
//!
//! # Determinism
//! Images are rendered in bands of rows in parallel (rayon); every band reads only the
//! shared, immutable inputs and visits the triangles in index order, so each pixel's value
//! is the same whatever the number of threads or their scheduling. No floating-point sum
//! crosses a band.

use crate::camera::{Camera, Pose};
use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;

/// An RGB texture in linear [0, 1] values, addressed by OBJ-style texture coordinates
/// (u to the right, v up).
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    pub width: usize,
    pub height: usize,
    /// Row-major texels, top row first.
    pub data: Vec<[f32; 3]>,
}

impl Texture {
    /// A texture of one colour.
    pub fn constant(rgb: [f32; 3]) -> Self {
        Texture {
            width: 1,
            height: 1,
            data: vec![rgb],
        }
    }

    /// A texture filled by `f(u, v)` evaluated at each texel centre.
    pub fn from_fn(width: usize, height: usize, f: impl Fn(f64, f64) -> [f32; 3] + Sync) -> Self {
        let mut data = vec![[0.0f32; 3]; width * height];
        data.par_chunks_mut(width.max(1))
            .enumerate()
            .for_each(|(row, out)| {
                let v = 1.0 - (row as f64 + 0.5) / height as f64;
                for (col, t) in out.iter_mut().enumerate() {
                    let u = (col as f64 + 0.5) / width as f64;
                    *t = f(u, v);
                }
            });
        Texture {
            width,
            height,
            data,
        }
    }

    /// Bilinear lookup at texture coordinates (clamped to the edge).
    pub fn sample(&self, u: f32, v: f32) -> [f32; 3] {
        if self.width <= 1 && self.height <= 1 {
            return self.data.first().copied().unwrap_or([0.0; 3]);
        }
        let x = (u * self.width as f32 - 0.5).clamp(0.0, (self.width - 1) as f32);
        let y = ((1.0 - v) * self.height as f32 - 0.5).clamp(0.0, (self.height - 1) as f32);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let (tx, ty) = (x - x0 as f32, y - y0 as f32);
        let at = |xx: usize, yy: usize| self.data[yy * self.width + xx];
        let (a, b, c, d) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
        let mut out = [0.0f32; 3];
        for k in 0..3 {
            let top = a[k] + (b[k] - a[k]) * tx;
            let bot = c[k] + (d[k] - c[k]) * tx;
            out[k] = top + (bot - top) * ty;
        }
        out
    }
}

/// A mesh ready to draw: positions and normals in the scene's reference frame (the left
/// camera's frame, millimetres), triangles with per-corner texture coordinates and a
/// material (an index into the textures given to [`render`]).
#[derive(Debug, Clone, Default)]
pub struct RenderMesh {
    pub positions: Vec<Vector3<f64>>,
    pub normals: Vec<Vector3<f64>>,
    pub triangles: Vec<[u32; 3]>,
    pub tri_uv: Vec<[[f32; 2]; 3]>,
    pub tri_material: Vec<u16>,
}

impl RenderMesh {
    /// Appends another mesh (indices shifted, materials kept).
    pub fn append(&mut self, other: &RenderMesh) {
        let off = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.normals.extend_from_slice(&other.normals);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + off, t[1] + off, t[2] + off]),
        );
        self.tri_uv.extend_from_slice(&other.tri_uv);
        self.tri_material.extend_from_slice(&other.tri_material);
    }

    /// Recomputes area-weighted vertex normals from the triangles.
    pub fn recompute_normals(&mut self) {
        self.normals = vertex_normals(&self.positions, &self.triangles);
    }
}

/// Area-weighted vertex normals (the cross product of two edges, summed per vertex).
pub fn vertex_normals(positions: &[Vector3<f64>], triangles: &[[u32; 3]]) -> Vec<Vector3<f64>> {
    let mut n = vec![Vector3::zeros(); positions.len()];
    for t in triangles {
        let (a, b, c) = (
            positions[t[0] as usize],
            positions[t[1] as usize],
            positions[t[2] as usize],
        );
        let f = (b - a).cross(&(c - a));
        for &v in t {
            n[v as usize] += f;
        }
    }
    for v in &mut n {
        let l = v.norm();
        if l > 0.0 {
            *v /= l;
        }
    }
    n
}

/// A directional light with an ambient term (Lambert's law).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Light {
    /// Unit direction from the surface towards the light, in the reference frame.
    pub direction: [f64; 3],
    /// Diffuse intensity.
    pub intensity: f64,
    /// Ambient intensity.
    pub ambient: f64,
}

impl Default for Light {
    fn default() -> Self {
        // From the upper left of the camera, towards the scene.
        let d = Vector3::new(-0.3, -0.4, -1.0).normalize();
        Light {
            direction: [d.x, d.y, d.z],
            intensity: 0.8,
            ambient: 0.25,
        }
    }
}

/// What is seen where no triangle is.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Background {
    /// One colour.
    Plain { rgb: [f32; 3] },
    /// A wall with a procedural texture (fractal value noise), facing the cameras: the
    /// plane `z = distance` of the reference frame. The texture is a function of the point
    /// on the wall (so both views see the same wall): `seed` and `scale_mm` choose a noise
    /// pattern (computed once and cached, 2 mm texels over 2 m × 2 m), `offset_mm` shifts
    /// it, `rgb` and `contrast` colour it.
    Textured {
        distance: f64,
        rgb: [f32; 3],
        contrast: f32,
        scale_mm: f64,
        seed: u64,
        #[serde(default)]
        offset_mm: [f64; 2],
    },
    /// A picture behind everything, in the view's pixels (stretched over the frame): the
    /// backgrounds of clutter sets ([`crate::clutter`]). Only its name is written to
    /// files.
    Picture {
        name: String,
        #[serde(skip)]
        texture: Option<std::sync::Arc<Texture>>,
    },
}

/// The cached wall pattern of a seed and scale: fractal noise in [-0.5, 0.5] stored in the
/// red channel, 1024 × 1024 texels over [-1024, 1024] mm.
fn wall_pattern(seed: u64, scale_mm: f64) -> std::sync::Arc<Texture> {
    use std::sync::{Arc, Mutex, OnceLock};
    type Cache = Mutex<Vec<((u64, u64), Arc<Texture>)>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let key = (seed, scale_mm.to_bits());
    let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
    if let Some(t) = cache
        .lock()
        .ok()
        .and_then(|c| c.iter().find(|(k, _)| *k == key).map(|(_, t)| t.clone()))
    {
        return t;
    }
    let sc = scale_mm.max(1e-6);
    let t = Arc::new(Texture::from_fn(1024, 1024, |u, v| {
        let (x, y) = (-1024.0 + 2048.0 * u, -1024.0 + 2048.0 * v);
        [crate::rng::fbm2(x / sc, y / sc, 5, seed) as f32, 0.0, 0.0]
    }));
    if let Ok(mut c) = cache.lock() {
        if c.len() > 16 {
            c.clear();
        }
        c.push((key, t.clone()));
    }
    t
}

impl Default for Background {
    fn default() -> Self {
        Background::Plain {
            rgb: [0.35, 0.37, 0.4],
        }
    }
}

/// One camera looking at the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub camera: Camera,
    /// Reference frame to camera frame.
    pub pose: Pose,
    pub width: u32,
    pub height: u32,
}

/// Rendering options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Samples per pixel along each axis (1 = no anti-aliasing).
    pub supersampling: u32,
    /// Rows of pixels per parallel band.
    pub band_rows: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            supersampling: 2,
            band_rows: 8,
        }
    }
}

/// A rendered image: linear RGB per pixel and the depth (camera z, mm) of the nearest
/// surface sample in each pixel (`f32::INFINITY` where only background is seen).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<[f32; 3]>,
    pub depth: Vec<f32>,
}

impl Frame {
    /// Grey values (Rec. 601 luma), 8 bits, clamped.
    pub fn to_gray8(&self) -> Vec<u8> {
        self.rgb
            .iter()
            .map(|c| quantize(0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]))
            .collect()
    }

    /// RGB, 8 bits per channel, clamped.
    pub fn to_rgb8(&self) -> Vec<u8> {
        self.rgb
            .iter()
            .flat_map(|c| [quantize(c[0]), quantize(c[1]), quantize(c[2])])
            .collect()
    }

    /// Depth of the nearest surface at a pixel, if any surface is there.
    pub fn depth_at(&self, x: i64, y: i64) -> Option<f32> {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return None;
        }
        let d = self.depth[y as usize * self.width as usize + x as usize];
        d.is_finite().then_some(d)
    }
}

/// Rounds a linear value in [0, 1] to 8 bits.
pub fn quantize(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// A vertex after projection: sample-grid coordinates and 1/z, or `None` behind the camera.
#[derive(Clone, Copy)]
struct Projected {
    u: f64,
    v: f64,
    iz: f64,
}

const NEAR: f64 = 1.0;

/// Renders a mesh seen by one camera.
///
/// `textures[m]` is the albedo of material `m`; a triangle whose material has no texture
/// is drawn mid-grey. The background is computed per pixel (one ray through the pixel
/// centre) and fills the samples no triangle covers.
pub fn render(
    mesh: &RenderMesh,
    textures: &[Texture],
    light: &Light,
    background: &Background,
    view: &View,
    opts: &RenderOptions,
) -> Frame {
    let s = opts.supersampling.max(1) as usize;
    let (w, h) = (view.width as usize, view.height as usize);
    let (sw, sh) = (w * s, h * s);
    let sf = s as f64;

    // Vertices into the camera frame and through the lens.
    let cam_pos: Vec<Vector3<f64>> = mesh
        .positions
        .iter()
        .map(|p| view.pose.transform(p))
        .collect();
    let proj: Vec<Option<Projected>> = cam_pos
        .iter()
        .map(|x| {
            if x.z.is_nan() || x.z <= NEAR {
                return None;
            }
            let p = view.camera.project(x)?;
            if !p.x.is_finite() || !p.y.is_finite() {
                return None;
            }
            Some(Projected {
                u: (p.x + 0.5) * sf - 0.5,
                v: (p.y + 0.5) * sf - 0.5,
                iz: 1.0 / x.z,
            })
        })
        .collect();
    let cam_normals: Vec<Vector3<f64>> = mesh
        .normals
        .iter()
        .map(|n| view.pose.rotation * n)
        .collect();
    let l = view.pose.rotation * Vector3::from(light.direction);
    let l = if l.norm() > 0.0 { l.normalize() } else { l };

    // Bin triangles into bands of sample rows.
    let band_px = opts.band_rows.max(1) as usize;
    let band_s = band_px * s;
    let nbands = h.div_ceil(band_px);
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); nbands];
    for (ti, t) in mesh.triangles.iter().enumerate() {
        let (Some(a), Some(b), Some(c)) = (
            proj[t[0] as usize],
            proj[t[1] as usize],
            proj[t[2] as usize],
        ) else {
            continue;
        };
        let ymin = a.v.min(b.v).min(c.v).ceil().max(0.0);
        let ymax = a.v.max(b.v).max(c.v).floor().min(sh as f64 - 1.0);
        let xmin = a.u.min(b.u).min(c.u).ceil().max(0.0);
        let xmax = a.u.max(b.u).max(c.u).floor().min(sw as f64 - 1.0);
        if ymin > ymax || xmin > xmax {
            continue;
        }
        let b0 = ymin as usize / band_s;
        let b1 = (ymax as usize / band_s).min(nbands - 1);
        for bin in &mut bins[b0..=b1] {
            bin.push(ti as u32);
        }
    }

    let mut rgb = vec![[0.0f32; 3]; w * h];
    let mut depth = vec![f32::INFINITY; w * h];
    let grey = Texture::constant([0.5, 0.5, 0.5]);

    rgb.par_chunks_mut(w * band_px)
        .zip(depth.par_chunks_mut(w * band_px))
        .enumerate()
        .for_each(|(band, (rgb_out, depth_out))| {
            let py0 = band * band_px;
            let rows_px = rgb_out.len() / w;
            let sy0 = py0 * s;
            let rows_s = rows_px * s;
            let n = sw * rows_s;
            let mut zbuf = vec![0.0f64; n]; // 1/z; 0 = nothing
            let mut tri = vec![u32::MAX; n];
            let mut bary = vec![[0.0f32; 2]; n];
            for &ti in &bins[band] {
                let t = mesh.triangles[ti as usize];
                let (Some(a), Some(b), Some(c)) = (
                    proj[t[0] as usize],
                    proj[t[1] as usize],
                    proj[t[2] as usize],
                ) else {
                    continue;
                };
                raster_triangle(a, b, c, ti, sw, sy0, rows_s, &mut zbuf, &mut tri, &mut bary);
            }
            // Shade: once per pixel and triangle (at the mean barycentrics of the
            // triangle's samples in the pixel), weighted by its sample count; coverage and
            // visibility stay per sample (as multisample anti-aliasing does).
            let mut groups: Vec<(u32, [f32; 2], u32)> = Vec::with_capacity(s * s);
            for row in 0..rows_px {
                let py = py0 + row;
                for px in 0..w {
                    groups.clear();
                    let mut nearest = 0.0f64;
                    let mut n_bg = 0u32;
                    for j in 0..s {
                        let base = (row * s + j) * sw + px * s;
                        for i in 0..s {
                            let k = base + i;
                            let t = tri[k];
                            if t == u32::MAX {
                                n_bg += 1;
                                continue;
                            }
                            nearest = nearest.max(zbuf[k]);
                            match groups.iter_mut().find(|g| g.0 == t) {
                                Some(g) => {
                                    g.1[0] += bary[k][0];
                                    g.1[1] += bary[k][1];
                                    g.2 += 1;
                                }
                                None => groups.push((t, bary[k], 1)),
                            }
                        }
                    }
                    let mut acc = [0.0f32; 3];
                    for &(t, b, n) in &groups {
                        let nb = n as f32;
                        let c = shade(
                            mesh,
                            textures,
                            &grey,
                            &cam_pos,
                            &cam_normals,
                            &l,
                            light,
                            t as usize,
                            [b[0] / nb, b[1] / nb],
                        );
                        for q in 0..3 {
                            acc[q] += c[q] * nb;
                        }
                    }
                    if n_bg > 0 {
                        let c = background_colour(background, view, px as f64, py as f64);
                        for q in 0..3 {
                            acc[q] += c[q] * n_bg as f32;
                        }
                    }
                    let inv = 1.0 / (s * s) as f32;
                    rgb_out[row * w + px] = [acc[0] * inv, acc[1] * inv, acc[2] * inv];
                    if nearest > 0.0 {
                        depth_out[row * w + px] = (1.0 / nearest) as f32;
                    }
                }
            }
        });

    Frame {
        width: view.width,
        height: view.height,
        rgb,
        depth,
    }
}

#[allow(clippy::too_many_arguments)]
fn raster_triangle(
    a: Projected,
    b: Projected,
    c: Projected,
    ti: u32,
    sw: usize,
    sy0: usize,
    rows_s: usize,
    zbuf: &mut [f64],
    tri: &mut [u32],
    bary: &mut [[f32; 2]],
) {
    let area = (b.u - a.u) * (c.v - a.v) - (b.v - a.v) * (c.u - a.u);
    if area.is_nan() || area.abs() <= 1e-12 {
        return;
    }
    let inv_area = 1.0 / area;
    let ymin = (a.v.min(b.v).min(c.v).ceil().max(sy0 as f64)) as i64;
    let ymax =
        (a.v.max(b.v)
            .max(c.v)
            .floor()
            .min((sy0 + rows_s) as f64 - 1.0)) as i64;
    let xmin = (a.u.min(b.u).min(c.u).ceil().max(0.0)) as i64;
    let xmax = (a.u.max(b.u).max(c.u).floor().min(sw as f64 - 1.0)) as i64;
    if ymin > ymax || xmin > xmax {
        return;
    }
    // Edge functions are evaluated from the edge's endpoints in a canonical order (by
    // position), so that the two triangles sharing an edge compute exactly opposite values:
    // a sample on the edge is then inside at least one of them (no cracks).
    let (va, vb, vc) = (a, b, c);
    let edge = |p: Projected, q: Projected, x: f64, y: f64| -> f64 {
        let swap = (q.u, q.v) < (p.u, p.v);
        let (p, q) = if swap { (q, p) } else { (p, q) };
        let e = (q.u - p.u) * (y - p.v) - (q.v - p.v) * (x - p.u);
        if swap { -e } else { e }
    };
    for y in ymin..=ymax {
        let yf = y as f64;
        let row = (y as usize - sy0) * sw;
        for x in xmin..=xmax {
            let xf = x as f64;
            let w0 = edge(vb, vc, xf, yf) * inv_area;
            let w1 = edge(vc, va, xf, yf) * inv_area;
            let w2 = edge(va, vb, xf, yf) * inv_area;
            if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                let iz = w0 * a.iz + w1 * b.iz + w2 * c.iz;
                let k = row + x as usize;
                if iz > zbuf[k] {
                    zbuf[k] = iz;
                    tri[k] = ti;
                    bary[k] = [(w0 * a.iz / iz) as f32, (w1 * b.iz / iz) as f32];
                }
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn shade(
    mesh: &RenderMesh,
    textures: &[Texture],
    grey: &Texture,
    cam_pos: &[Vector3<f64>],
    cam_normals: &[Vector3<f64>],
    l: &Vector3<f64>,
    light: &Light,
    ti: usize,
    b: [f32; 2],
) -> [f32; 3] {
    let t = mesh.triangles[ti];
    let (b0, b1) = (b[0], b[1]);
    let b2 = 1.0 - b0 - b1;
    let uv = mesh.tri_uv[ti];
    let u = b0 * uv[0][0] + b1 * uv[1][0] + b2 * uv[2][0];
    let v = b0 * uv[0][1] + b1 * uv[1][1] + b2 * uv[2][1];
    let tex = textures.get(mesh.tri_material[ti] as usize).unwrap_or(grey);
    let albedo = tex.sample(u, v);
    let (i0, i1, i2) = (t[0] as usize, t[1] as usize, t[2] as usize);
    let (fb0, fb1, fb2) = (b0 as f64, b1 as f64, b2 as f64);
    let mut n = cam_normals[i0] * fb0 + cam_normals[i1] * fb1 + cam_normals[i2] * fb2;
    let p = cam_pos[i0] * fb0 + cam_pos[i1] * fb1 + cam_pos[i2] * fb2;
    if n.dot(&p) > 0.0 {
        n = -n; // two-sided: the side facing the camera
    }
    let nl = n.norm();
    let lambert = if nl > 0.0 {
        (n.dot(l) / nl).max(0.0)
    } else {
        0.0
    };
    let k = (light.ambient + light.intensity * lambert) as f32;
    [albedo[0] * k, albedo[1] * k, albedo[2] * k]
}

/// The background colour seen through the centre of pixel `(px, py)`.
pub fn background_colour(bg: &Background, view: &View, px: f64, py: f64) -> [f32; 3] {
    match bg {
        Background::Plain { rgb } => *rgb,
        Background::Textured {
            distance,
            rgb,
            contrast,
            scale_mm,
            seed,
            offset_mm,
        } => {
            // Ray in the camera frame, into the reference frame; meet z = distance.
            let n = view.camera.undistort_point(Vector2::new(px, py));
            let d_cam = Vector3::new(n.x, n.y, 1.0);
            let rt = view.pose.rotation.transpose();
            let origin = -(rt * view.pose.translation);
            let d = rt * d_cam;
            if d.z.abs() < 1e-12 {
                return *rgb;
            }
            let t = (distance - origin.z) / d.z;
            let hit = origin + d * t;
            let pat = wall_pattern(*seed, *scale_mm);
            let u = ((hit.x + offset_mm[0] + 1024.0) / 2048.0) as f32;
            let v = ((hit.y + offset_mm[1] + 1024.0) / 2048.0) as f32;
            let f = pat.sample(u, v)[0];
            let k = 1.0 + 2.0 * contrast * f;
            [rgb[0] * k, rgb[1] * k, rgb[2] * k]
        }
        Background::Picture { texture, .. } => match texture {
            Some(t) => t.sample(
                ((px + 0.5) / view.width.max(1) as f64) as f32,
                (1.0 - (py + 0.5) / view.height.max(1) as f64) as f32,
            ),
            None => [0.5; 3],
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;

    fn quad(z: f64, half: f64, mat: u16) -> RenderMesh {
        let positions = vec![
            Vector3::new(-half, -half, z),
            Vector3::new(half, -half, z),
            Vector3::new(half, half, z),
            Vector3::new(-half, half, z),
        ];
        let mut m = RenderMesh {
            positions,
            normals: vec![],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            tri_uv: vec![
                [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
                [[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            ],
            tri_material: vec![mat, mat],
        };
        m.recompute_normals();
        m
    }

    fn view() -> View {
        View {
            camera: Camera::pinhole(100.0, 100.0, 31.5, 23.5),
            pose: Pose::identity(),
            width: 64,
            height: 48,
        }
    }

    #[test]
    fn nearer_surface_wins_and_coverage_is_antialiased() {
        // A far white quad covering everything and a near black square of exactly known
        // extent: x in [-1, 1] mm at z = 10 mm → pixels 31.5 ± 10.
        let mut m = quad(100.0, 1000.0, 0);
        m.append(&quad(10.0, 1.0, 1));
        let tex = vec![Texture::constant([1.0; 3]), Texture::constant([0.0; 3])];
        let light = Light {
            direction: [0.0, 0.0, -1.0],
            intensity: 0.0,
            ambient: 1.0,
        };
        let opts = RenderOptions {
            supersampling: 4,
            band_rows: 5,
        };
        let f = render(&m, &tex, &light, &Background::default(), &view(), &opts);
        let at = |x: usize, y: usize| f.rgb[y * 64 + x][0];
        assert_eq!(at(31, 23), 0.0); // inside the near square
        assert_eq!(at(5, 5), 1.0); // far quad
        // Edge at x = 21.5 (between pixels 21 and 22): pixel 21 covers [21, 22)… half.
        assert!((at(21, 23) - 1.0).abs() < 1e-6);
        assert!((at(22, 23) - 0.0).abs() < 1e-6);
        // Depth buffer holds the nearest surface.
        assert!((f.depth_at(31, 23).unwrap() - 10.0).abs() < 1e-4);
        assert!((f.depth_at(2, 2).unwrap() - 100.0).abs() < 1e-3);
        // Band size and thread count do not change the result.
        let f2 = render(
            &m,
            &tex,
            &light,
            &Background::default(),
            &view(),
            &RenderOptions {
                supersampling: 4,
                band_rows: 48,
            },
        );
        assert_eq!(f, f2);
    }

    #[test]
    fn partial_pixel_coverage_is_the_covered_fraction() {
        // Square edge at x = 0.25 mm at z = 10 → pixel 31.5 + 2.5 = 34.0: half of pixel 34.
        let mut m = quad(100.0, 1000.0, 0);
        let mut near = quad(10.0, 1.0, 1);
        for p in &mut near.positions {
            if p.x > 0.0 {
                p.x = 0.25;
            }
        }
        m.append(&near);
        let tex = vec![Texture::constant([1.0; 3]), Texture::constant([0.0; 3])];
        let light = Light {
            direction: [0.0, 0.0, -1.0],
            intensity: 0.0,
            ambient: 1.0,
        };
        let opts = RenderOptions {
            supersampling: 4,
            band_rows: 8,
        };
        let f = render(&m, &tex, &light, &Background::default(), &view(), &opts);
        let v = f.rgb[23 * 64 + 34][0];
        assert!((v - 0.5).abs() < 1e-6, "{v}");
    }

    #[test]
    fn perspective_correct_texture() {
        // A plane tilted in depth, textured with u: the midpoint in 3D (u = 0.5) must be
        // where the 3D midpoint projects, not at the screen-space midpoint.
        let positions = vec![
            Vector3::new(-10.0, -10.0, 50.0),
            Vector3::new(10.0, -10.0, 150.0),
            Vector3::new(10.0, 10.0, 150.0),
            Vector3::new(-10.0, 10.0, 50.0),
        ];
        let mut m = RenderMesh {
            positions,
            normals: vec![],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            tri_uv: vec![
                [[0.0, 0.5], [1.0, 0.5], [1.0, 0.5]],
                [[0.0, 0.5], [1.0, 0.5], [0.0, 0.5]],
            ],
            tri_material: vec![0, 0],
        };
        m.recompute_normals();
        // Texture: u < 0.5 white, else black (2 texels).
        let tex = vec![Texture {
            width: 2,
            height: 1,
            data: vec![[1.0; 3], [0.0; 3]],
        }];
        let light = Light {
            direction: [0.0, 0.0, -1.0],
            intensity: 0.0,
            ambient: 1.0,
        };
        let f = render(
            &m,
            &tex,
            &light,
            &Background::default(),
            &view(),
            &RenderOptions {
                supersampling: 1,
                band_rows: 8,
            },
        );
        // 3D midpoint (0, 0, 100) projects to x = 31.5. Bilinear texture: value 0.5 at u=0.5.
        let row = 23;
        let vals: Vec<f32> = (20..44).map(|x| f.rgb[row * 64 + x][0]).collect();
        // The 0.5 crossing lies between pixels 31 and 32 (x = 31.5).
        assert!(vals[11] > 0.5 && vals[12] < 0.5, "{vals:?}");
    }
}
