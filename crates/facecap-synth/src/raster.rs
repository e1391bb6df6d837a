//! The CPU rasterizer: z-buffer, perspective-correct barycentrics, Lambertian shading and
//! supersampling anti-aliasing.
//!
//! # Method
//! Vertices are taken into the camera frame (`X_cam = R X_ref + t`) and projected
//! *through the lens* ([`facecap_camera::camera::Camera::project`], OpenCV's Brown-Conrady
//! model). Triangles are then filled with straight edges between the distorted vertex
//! images: lens distortion is applied per vertex, which for the few-pixel triangles of a
//! head mesh is exact to far below a pixel, and makes every mesh vertex (so every
//! landmark) appear exactly where the camera model projects it. Planar scenes that need
//! the image to be exact everywhere (chessboards) are ray traced instead (see
//! [`crate::chessboard`]).
//!
//! Coverage, depth and the barycentrics of each sample are `facecap-raster`'s (its crate
//! documentation gives the method, the pixel convention and why the output does not
//! depend on the number of threads): each pixel holds `s × s` samples on a regular grid
//! (`s` = [`RenderOptions::supersampling`]); shading is per pixel and triangle, at the
//! mean barycentrics of that triangle's samples, weighted by their number (the
//! multisample anti-aliasing scheme), so a pixel's colour is the coverage-weighted mean
//! of the surfaces and background it sees.

use crate::camera::{Camera, Pose};
use facecap_raster::{Coverage, GridVertex, Sampling};
use nalgebra::{Vector2, Vector3};

pub use facecap_raster::{Texture, quantize};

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
        self.normals = facecap_mesh::compute_vertex_normals(&self.positions, &self.triangles);
    }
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

facecap_core::with_defaults! {
    /// Rendering options.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct RenderOptions {
        /// Samples per pixel along each axis (1 = no anti-aliasing).
        pub supersampling: u32 = 2,
        /// Rows of pixels per parallel band.
        pub band_rows: u32 = 8,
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
    let sampling = Sampling::grid(opts.supersampling);

    // Vertices into the camera frame and through the lens.
    let cam_pos: Vec<Vector3<f64>> = mesh
        .positions
        .iter()
        .map(|p| view.pose.transform(p))
        .collect();
    let proj: Vec<Option<GridVertex>> = cam_pos
        .iter()
        .map(|x| {
            if x.z.is_nan() || x.z <= NEAR {
                return None;
            }
            let p = view.camera.project(x)?;
            if !p.x.is_finite() || !p.y.is_finite() {
                return None;
            }
            let (u, v) = sampling.to_grid(p.x, p.y);
            Some(GridVertex {
                u,
                v,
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
    let grey = Texture::constant([0.5, 0.5, 0.5]);

    // Shade once per pixel and triangle (at the mean barycentrics of the triangle's
    // samples in the pixel), weighted by its sample count.
    let pixel = |px: usize, py: usize, cov: &Coverage| -> ([f32; 3], f32) {
        let mut acc = [0.0f32; 3];
        for g in cov.seen {
            let nb = g.samples as f32;
            let c = shade(
                mesh,
                textures,
                &grey,
                &cam_pos,
                &cam_normals,
                &l,
                light,
                g.triangle as usize,
                [g.bary_sum[0] / nb, g.bary_sum[1] / nb],
            );
            for q in 0..3 {
                acc[q] += c[q] * nb;
            }
        }
        if cov.background > 0 {
            let c = background_colour(background, view, px as f64, py as f64);
            for q in 0..3 {
                acc[q] += c[q] * cov.background as f32;
            }
        }
        let inv = 1.0 / cov.samples as f32;
        let depth = if cov.nearest_iz > 0.0 {
            (1.0 / cov.nearest_iz) as f32
        } else {
            f32::INFINITY
        };
        ([acc[0] * inv, acc[1] * inv, acc[2] * inv], depth)
    };
    let pixels = facecap_raster::rasterize(
        view.width,
        view.height,
        sampling,
        opts.band_rows,
        &proj,
        &mesh.triangles,
        ([0.0f32; 3], f32::INFINITY),
        pixel,
    );
    let (rgb, depth) = pixels.into_iter().unzip();
    Frame {
        width: view.width,
        height: view.height,
        rgb,
        depth,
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
        let uv = [
            [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
            [[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        ];
        two_triangles(positions, uv, mat)
    }

    /// The quadrilateral `positions` as the triangles 0-1-2 and 0-2-3 with texture
    /// coordinates `uv`, of material `mat`.
    fn two_triangles(positions: Vec<Vector3<f64>>, uv: [[[f32; 2]; 3]; 2], mat: u16) -> RenderMesh {
        let mut m = RenderMesh {
            positions,
            normals: vec![],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            tri_uv: uv.to_vec(),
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

    /// `m` under ambient light only (each texture's own colour) in [`view`].
    fn render_unlit(m: &RenderMesh, tex: &[Texture], supersampling: u32, band_rows: u32) -> Frame {
        let light = Light {
            direction: [0.0, 0.0, -1.0],
            intensity: 0.0,
            ambient: 1.0,
        };
        let opts = RenderOptions {
            supersampling,
            band_rows,
        };
        render(m, tex, &light, &Background::default(), &view(), &opts)
    }

    #[test]
    fn nearer_surface_wins_and_coverage_is_antialiased() {
        // A far white quad covering everything and a near black square of exactly known
        // extent: x in [-1, 1] mm at z = 10 mm → pixels 31.5 ± 10.
        let mut m = quad(100.0, 1000.0, 0);
        m.append(&quad(10.0, 1.0, 1));
        let tex = vec![Texture::constant([1.0; 3]), Texture::constant([0.0; 3])];
        let f = render_unlit(&m, &tex, 4, 5);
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
        let f2 = render_unlit(&m, &tex, 4, 48);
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
        let f = render_unlit(&m, &tex, 4, 8);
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
        let uv = [
            [[0.0, 0.5], [1.0, 0.5], [1.0, 0.5]],
            [[0.0, 0.5], [1.0, 0.5], [0.0, 0.5]],
        ];
        let m = two_triangles(positions, uv, 0);
        // Texture: u < 0.5 white, else black (2 texels).
        let tex = vec![Texture {
            width: 2,
            height: 1,
            data: vec![[1.0; 3], [0.0; 3]],
        }];
        let f = render_unlit(&m, &tex, 1, 8);
        // 3D midpoint (0, 0, 100) projects to x = 31.5. Bilinear texture: value 0.5 at u=0.5.
        let row = 23;
        let vals: Vec<f32> = (20..44).map(|x| f.rgb[row * 64 + x][0]).collect();
        // The 0.5 crossing lies between pixels 31 and 32 (x = 31.5).
        assert!(vals[11] > 0.5 && vals[12] < 0.5, "{vals:?}");
    }
}
