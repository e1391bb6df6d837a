//! The CPU back end: the same frames as the wgpu back end, drawn by `facecap-raster` on
//! the processor, for machines without any graphics adapter (no GPU, no Vulkan driver).
//!
//! It follows the wgpu pipeline step by step so that the two agree to a few levels of
//! 255: vertices through the same f32 view-projection matrix; triangles rasterized with
//! the standard 4x multisample pattern (or one sample at the pixel centre); the fragment
//! shader of `gpu.rs` (two-sided Lambert from two lights plus a Blinn highlight),
//! evaluated once per pixel and triangle and weighted by the samples the triangle
//! covers; linear colour written to sRGB 8-bit. Lines (wireframe, markers) are one pixel
//! wide rectangles sampled with the same pattern, the wireframe depth-tested against the
//! nearest surface of the pixel with the GPU path's depth offset, the overlay always
//! drawn. Known differences: a triangle with a vertex outside the depth range is dropped
//! whole (the GPU clips it), and coverage ties on shared edges are resolved by draw
//! order rather than the GPU's top-left rule; both only touch edge pixels.

use crate::{Camera, LineVertex, Overlay, RenderError, RenderOptions, line_lists};
use facecap_mesh::TriMesh;
use facecap_raster::{Coverage, GridVertex, Sampling, linear_to_srgb8};
use glam::{Vec3, Vec4};
use rayon::prelude::*;

struct CpuMesh {
    triangles: Vec<[u32; 3]>,
    edges: Vec<(u32, u32)>,
    colours: Vec<[f32; 3]>,
    current: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
}

pub(crate) struct CpuRenderer {
    width: u32,
    height: u32,
    samples: u32,
    mesh: Option<CpuMesh>,
}

/// Rows of pixels per parallel band.
const BAND_ROWS: u32 = 8;

/// A vertex through the view-projection: its clip coordinates and pixel position.
#[derive(Clone, Copy)]
struct Screen {
    x: f64,
    y: f64,
    /// Normalised device depth (0 near, 1 far).
    z: f32,
    /// 1 / clip w.
    iz: f64,
}

impl CpuRenderer {
    pub(crate) fn new(width: u32, height: u32, samples: u32) -> CpuRenderer {
        CpuRenderer {
            width,
            height,
            samples,
            mesh: None,
        }
    }

    pub(crate) fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    pub(crate) fn resize(&mut self, width: u32, height: u32) -> Result<(), RenderError> {
        crate::check_samples_and_size(self.samples, width, height)?;
        self.width = width;
        self.height = height;
        Ok(())
    }

    pub(crate) fn set_mesh(&mut self, mesh: &TriMesh) {
        self.mesh = Some(CpuMesh {
            triangles: mesh.triangles.clone(),
            edges: mesh.edges(),
            colours: crate::vertex_colours(mesh),
            current: mesh.positions_f32(),
            normals: mesh.normals_f32(),
        });
    }

    pub(crate) fn set_positions(&mut self, positions: &[[f32; 3]]) -> Result<(), RenderError> {
        let Some(m) = self.mesh.as_mut() else {
            return Err(RenderError::Invalid("set_positions before set_mesh".into()));
        };
        crate::check_vertex_count(positions.len(), m.current.len())?;
        m.current.copy_from_slice(positions);
        m.normals = crate::vertex_normals_f32(positions, &m.triangles);
        Ok(())
    }

    pub(crate) fn positions(&self) -> Option<&[[f32; 3]]> {
        self.mesh.as_ref().map(|m| &m.current[..])
    }

    fn sampling(&self) -> Sampling {
        if self.samples > 1 {
            Sampling::msaa4()
        } else {
            Sampling::grid(1)
        }
    }

    /// Renders one frame as an RGBA image (sRGB).
    pub(crate) fn render(
        &self,
        camera: &Camera,
        options: &RenderOptions,
        overlay: &Overlay,
    ) -> image::RgbaImage {
        let (w, h) = (self.width, self.height);
        let aspect = w as f64 / h as f64;
        let vp = camera.view_projection_f32(aspect);
        let eye = camera.eye_f32();
        let project = |p: [f32; 3]| -> Option<Screen> {
            let c = vp * Vec4::new(p[0], p[1], p[2], 1.0);
            if !c.is_finite() || c.w <= 0.0 || c.z < 0.0 || c.z > c.w {
                return None;
            }
            let (nx, ny) = (c.x / c.w, c.y / c.w);
            Some(Screen {
                x: ((nx as f64 * 0.5 + 0.5) * w as f64) - 0.5,
                y: ((0.5 - ny as f64 * 0.5) * h as f64) - 0.5,
                z: c.z / c.w,
                iz: 1.0 / c.w as f64,
            })
        };
        let sampling = self.sampling();
        let bg = options.background;
        let empty: Vec<[u32; 3]> = Vec::new();
        let (verts, tris): (Vec<Option<GridVertex>>, &[[u32; 3]]) = match &self.mesh {
            Some(m) => (
                m.current
                    .iter()
                    .map(|&p| {
                        project(p).map(|s| {
                            let (u, v) = sampling.to_grid(s.x, s.y);
                            GridVertex { u, v, iz: s.iz }
                        })
                    })
                    .collect(),
                &m.triangles,
            ),
            None => (Vec::new(), &empty),
        };
        // Normalised depth of 1/w: z_ndc = -P22 + P23 / w for the projection P (1: the
        // cleared depth where nothing is).
        let p = camera.projection(aspect);
        let (p22, p23) = (p[(2, 2)], p[(2, 3)]);
        let ndc_depth = |iz: f64| {
            if iz > 0.0 {
                (-p22 + p23 * iz) as f32
            } else {
                1.0
            }
        };
        let shade_pixel = |_: usize, _: usize, cov: &Coverage| -> ([f32; 4], [f32; 4]) {
            let mut acc = [0.0f32; 4];
            if let Some(m) = &self.mesh {
                for g in cov.seen {
                    let c = shade(m, g.triangle as usize, g.mean_bary(), eye);
                    let n = g.samples as f32;
                    for q in 0..3 {
                        acc[q] += c[q] * n;
                    }
                    acc[3] += n;
                }
            }
            let nb = cov.background as f32;
            for q in 0..4 {
                acc[q] += bg[q] * nb;
            }
            let inv = 1.0 / cov.samples as f32;
            let mut depth = [1.0f32; 4];
            for (d, &iz) in depth.iter_mut().zip(cov.sample_iz) {
                *d = ndc_depth(iz);
            }
            (acc.map(|v| v * inv), depth)
        };
        let pixels = facecap_raster::rasterize(
            w,
            h,
            sampling,
            BAND_ROWS,
            &verts,
            tris,
            ([0.0f32; 4], [1.0f32; 4]),
            shade_pixel,
        );
        let (mut colour, depth): (Vec<[f32; 4]>, Vec<[f32; 4]>) = pixels.into_iter().unzip();

        // Lines: the wireframe tested against the nearest surface's depth, the overlay
        // always drawn.
        let (wire, over) = line_lists(
            self.mesh.as_ref().map(|m| (&m.current[..], &m.edges[..])),
            camera,
            options,
            overlay,
        );
        if !wire.is_empty() {
            self.draw_lines(&mut colour, &wire, &project, Some((&depth, 2e-5)));
        }
        self.draw_lines(&mut colour, &over, &project, None);

        let mut bytes = vec![0u8; colour.len() * 4];
        bytes
            .par_chunks_mut(4 * w as usize)
            .zip(colour.par_chunks(w as usize))
            .for_each(|(out, row)| {
                for (o, c) in out.chunks_exact_mut(4).zip(row) {
                    o[0] = linear_to_srgb8(c[0]);
                    o[1] = linear_to_srgb8(c[1]);
                    o[2] = linear_to_srgb8(c[2]);
                    o[3] = facecap_raster::quantize(c[3]);
                }
            });
        image::RgbaImage::from_raw(w, h, bytes).unwrap_or_else(|| image::RgbaImage::new(w, h))
    }

    /// Draws line segments (pairs of vertices) one pixel wide into the linear colour
    /// buffer, each pixel blended by the share of its samples the line covers (and, with
    /// `depth`, that pass `z - offset <= depth` against the sample's own depth).
    fn draw_lines(
        &self,
        colour: &mut [[f32; 4]],
        verts: &[LineVertex],
        project: &impl Fn([f32; 3]) -> Option<Screen>,
        depth: Option<(&[[f32; 4]], f32)>,
    ) {
        let (w, h) = (self.width as i64, self.height as i64);
        let offsets = &self.sampling().offsets()[..];
        let ns = offsets.len() as f32;
        for seg in verts.chunks_exact(2) {
            let (Some(a), Some(b)) = (project(seg[0].pos), project(seg[1].pos)) else {
                continue;
            };
            let (dx, dy) = (b.x - a.x, b.y - a.y);
            let len2 = dx * dx + dy * dy;
            if len2.is_nan() || len2 <= 1e-12 {
                continue;
            }
            let len = len2.sqrt();
            let x0 = (a.x.min(b.x) - 1.0).floor().max(0.0) as i64;
            let x1 = (a.x.max(b.x) + 1.0).ceil().min(w as f64 - 1.0) as i64;
            let y0 = (a.y.min(b.y) - 1.0).floor().max(0.0) as i64;
            let y1 = (a.y.max(b.y) + 1.0).ceil().min(h as f64 - 1.0) as i64;
            let c = seg[0].colour;
            for py in y0..=y1 {
                for px in x0..=x1 {
                    let k = (py * w + px) as usize;
                    let mut n = 0u32;
                    for (si, o) in offsets.iter().enumerate() {
                        let (qx, qy) = (px as f64 + o[0] - a.x, py as f64 + o[1] - a.y);
                        let t = (qx * dx + qy * dy) / len2;
                        let perp = (qx * dy - qy * dx).abs() / len;
                        if !(0.0..=1.0).contains(&t) || perp > 0.5 {
                            continue;
                        }
                        if let Some((d, off)) = depth {
                            let z = a.z + (b.z - a.z) * t as f32;
                            if z - off > d[k][si] {
                                continue;
                            }
                        }
                        n += 1;
                    }
                    if n > 0 {
                        let f = n as f32 / ns;
                        let p = &mut colour[k];
                        for q in 0..3 {
                            p[q] += (c[q] - p[q]) * f;
                        }
                        p[3] += (1.0 - p[3]) * f;
                    }
                }
            }
        }
    }
}

/// The mesh fragment shader of the wgpu back end (`fs_mesh`), in f32.
fn shade(m: &CpuMesh, ti: usize, b: [f32; 3], eye: Vec3) -> [f32; 3] {
    let t = m.triangles[ti];
    let at = |a: &[[f32; 3]], k: usize| Vec3::from_array(a[t[k] as usize]);
    let mix = |a: &[[f32; 3]]| at(a, 0) * b[0] + at(a, 1) * b[1] + at(a, 2) * b[2];
    let world = mix(&m.current);
    let colour = mix(&m.colours);
    let mut n = mix(&m.normals).normalize_or_zero();
    let v = (eye - world).normalize_or_zero();
    if n.dot(v) < 0.0 {
        n = -n;
    }
    let l1 = (v + Vec3::new(0.3, 0.5, 0.0)).normalize_or_zero();
    let l2 = Vec3::new(-0.6, 0.2, 0.4).normalize();
    let d = 0.75 * n.dot(l1).max(0.0) + 0.25 * n.dot(l2).max(0.0);
    let hv = (l1 + v).normalize_or_zero();
    let s = 0.12 * n.dot(hv).max(0.0).powf(32.0);
    let c = colour * (0.18 + 0.82 * d) + Vec3::splat(s);
    c.to_array()
}
