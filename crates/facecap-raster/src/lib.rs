//! The deterministic CPU triangle rasterizer shared by face-synth (which renders the
//! synthetic stereo databases with it) and `facecap-render`'s CPU back end (which draws
//! puppets with it where no graphics adapter exists). No GPU, no window, no camera model:
//! callers project their vertices themselves (face-synth through a distorting lens,
//! the renderer through a view-projection matrix) and shade the pixels themselves; this
//! crate decides which triangle each sample sees and where on it.
//!
//! # Method
//! Each pixel holds samples on an `s × s` sub-grid ([`Sampling`]): all of them
//! ([`Pattern::Grid`], supersampling) or, for `s = 4`, one per row and column in the
//! standard 4x multisample pattern of Vulkan and Direct3D ([`Pattern::Msaa4`]: sample
//! positions (0.375, 0.125), (0.875, 0.375), (0.125, 0.625), (0.625, 0.875) of the pixel).
//! A triangle covers a sample when its three edge functions agree in sign at the sample
//! (Pineda, "A parallel algorithm for polygon rasterization", SIGGRAPH 1988); the edge
//! functions of an edge are evaluated from its endpoints in a canonical order, so the
//! two triangles sharing an edge compute exactly opposite values and a sample on the
//! edge is inside at least one of them (no cracks). Depth is interpolated as `1/z`
//! (affine in screen space) and the z-test keeps the largest (the nearest surface; the
//! first triangle drawn wins a tie); the barycentrics stored per sample are
//! perspective-correct (the screen-space ones weighted by `1/z_i` and renormalised).
//!
//! Shading is the caller's, once per pixel and triangle: [`rasterize`] hands each pixel's
//! [`Coverage`] (the triangles seen, the sum of their perspective-correct barycentrics
//! over the samples that see them and the sample counts, the samples that see nothing)
//! to a closure, the multisample anti-aliasing scheme.
//!
//! # Coordinates
//! Pixel coordinates put the centre of the top-left pixel at (0, 0), x to the right, y
//! down. [`GridVertex`] holds a vertex on the sample grid: `u = (x + 0.5) s - 0.5`
//! ([`Sampling::to_grid`]), so the sample `(i, j)` of pixel `(px, py)` lies at the
//! integer grid point `(px s + i, py s + j)`, the pixel-coordinate point
//! `(px - 0.5 + (i + 0.5)/s, py - 0.5 + (j + 0.5)/s)`.
//!
//! # Determinism
//! Images are rendered in bands of rows in parallel (rayon); every band reads only the
//! shared, immutable inputs and visits the triangles in index order, so each pixel's value
//! is the same whatever the number of threads or their scheduling. No floating-point sum
//! crosses a band.

mod texture;

pub use texture::Texture;

use rayon::prelude::*;

/// Which samples of the `s × s` sub-grid of a pixel are used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pattern {
    /// All `s × s` (regular supersampling).
    Grid,
    /// For `s = 4`: the standard 4x multisample pattern (one sample per sub-row and
    /// sub-column, columns 1, 3, 0, 2 in rows 0..4). Other `s` fall back to [`Pattern::Grid`].
    Msaa4,
}

/// The samples of a pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sampling {
    /// Sub-grid size along each axis (at least 1).
    pub per_axis: u32,
    /// Which sub-grid points are samples.
    pub pattern: Pattern,
}

/// The sub-column of the 4x multisample pattern's sample in each sub-row.
const MSAA4_COLUMNS: [usize; 4] = [1, 3, 0, 2];

impl Sampling {
    /// Regular `s × s` supersampling (`s = 1`: one sample at the pixel centre).
    pub fn grid(s: u32) -> Sampling {
        Sampling {
            per_axis: s.max(1),
            pattern: Pattern::Grid,
        }
    }

    /// The 4x multisample pattern of the GPU back end.
    pub fn msaa4() -> Sampling {
        Sampling {
            per_axis: 4,
            pattern: Pattern::Msaa4,
        }
    }

    fn s(&self) -> usize {
        self.per_axis.max(1) as usize
    }

    fn rooks(&self) -> bool {
        self.pattern == Pattern::Msaa4 && self.s() == 4
    }

    /// Samples stored per pixel and sub-row (the pattern has one per sub-row).
    fn cols(&self) -> usize {
        if self.rooks() { 1 } else { self.s() }
    }

    /// Samples per pixel.
    pub fn samples(&self) -> u32 {
        if self.rooks() {
            4
        } else {
            (self.s() * self.s()) as u32
        }
    }

    /// Whether sub-grid point `(i, j)` of a pixel is a sample.
    pub fn is_sample(&self, i: usize, j: usize) -> bool {
        !self.rooks() || MSAA4_COLUMNS[j % 4] == i % 4
    }

    /// The positions of a pixel's samples relative to its centre, in pixels.
    pub fn offsets(&self) -> Vec<[f64; 2]> {
        let s = self.s();
        let mut out = Vec::with_capacity(self.samples() as usize);
        for j in 0..s {
            for i in 0..s {
                if self.is_sample(i, j) {
                    out.push([
                        (i as f64 + 0.5) / s as f64 - 0.5,
                        (j as f64 + 0.5) / s as f64 - 0.5,
                    ]);
                }
            }
        }
        out
    }

    /// A pixel-coordinate point on the sample grid.
    pub fn to_grid(&self, x: f64, y: f64) -> (f64, f64) {
        let sf = self.s() as f64;
        ((x + 0.5) * sf - 0.5, (y + 0.5) * sf - 0.5)
    }
}

/// A projected vertex: its position on the sample grid ([`Sampling::to_grid`]) and
/// `1/z` (any depth that grows away from the viewer; the z-test keeps the largest `iz`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridVertex {
    pub u: f64,
    pub v: f64,
    pub iz: f64,
}

/// One triangle seen in a pixel: its index, the sum of its perspective-correct
/// barycentrics (of its first two corners) over the samples that see it, and their number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seen {
    pub triangle: u32,
    pub bary_sum: [f32; 2],
    pub samples: u32,
}

impl Seen {
    /// The mean barycentrics of the three corners over the samples that see it.
    pub fn mean_bary(&self) -> [f32; 3] {
        let n = self.samples as f32;
        let (b0, b1) = (self.bary_sum[0] / n, self.bary_sum[1] / n);
        [b0, b1, 1.0 - b0 - b1]
    }
}

/// What a pixel's samples see.
#[derive(Debug, Clone, Copy)]
pub struct Coverage<'a> {
    /// The triangles seen, in the order the samples first see them (row by row).
    pub seen: &'a [Seen],
    /// Samples that see no triangle.
    pub background: u32,
    /// The largest `1/z` among the samples (0: nothing seen).
    pub nearest_iz: f64,
    /// Each sample's `1/z` (0: nothing seen), in the order of [`Sampling::offsets`].
    pub sample_iz: &'a [f64],
    /// Samples per pixel.
    pub samples: u32,
}

/// Rasterizes `triangles` over `vertices` (`None`: a vertex that cannot be drawn, e.g.
/// behind the camera; its triangles are skipped) into a `width × height` image and calls
/// `pixel(px, py, coverage)` once per pixel, in parallel bands of `band_rows` rows,
/// returning the values row by row.
#[allow(clippy::too_many_arguments)]
pub fn rasterize<T, F>(
    width: u32,
    height: u32,
    sampling: Sampling,
    band_rows: u32,
    vertices: &[Option<GridVertex>],
    triangles: &[[u32; 3]],
    fill: T,
    pixel: F,
) -> Vec<T>
where
    T: Clone + Send + Sync,
    F: Fn(usize, usize, &Coverage) -> T + Sync,
{
    let s = sampling.s();
    let (w, h) = (width as usize, height as usize);
    let (sw, sh) = (w * s, h * s);
    let vert = |i: u32| vertices.get(i as usize).copied().flatten();

    // Bin triangles into bands of sample rows.
    let band_px = band_rows.max(1) as usize;
    let band_s = band_px * s;
    let nbands = h.div_ceil(band_px);
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); nbands];
    for (ti, t) in triangles.iter().enumerate() {
        let (Some(a), Some(b), Some(c)) = (vert(t[0]), vert(t[1]), vert(t[2])) else {
            continue;
        };
        let ymin = a.v.min(b.v).min(c.v).ceil().max(0.0);
        let ymax = a.v.max(b.v).max(c.v).floor().min(sh as f64 - 1.0);
        let xmin = a.u.min(b.u).min(c.u).ceil().max(0.0);
        let xmax = a.u.max(b.u).max(c.u).floor().min(sw as f64 - 1.0);
        if ymin > ymax || xmin > xmax || ymin.is_nan() || xmin.is_nan() {
            continue;
        }
        let b0 = ymin as usize / band_s;
        let b1 = (ymax as usize / band_s).min(nbands - 1);
        for bin in &mut bins[b0..=b1] {
            bin.push(ti as u32);
        }
    }

    let mut out = vec![fill; w * h];
    if w == 0 {
        return out;
    }
    out.par_chunks_mut(w * band_px)
        .enumerate()
        .for_each(|(band, out)| {
            let py0 = band * band_px;
            let rows_px = out.len() / w;
            let sy0 = py0 * s;
            let rows_s = rows_px * s;
            let stride = w * sampling.cols();
            let n = stride * rows_s;
            let mut buf = Samples {
                zbuf: vec![0.0f64; n], // 1/z; 0 = nothing
                tri: vec![u32::MAX; n],
                bary: vec![[0.0f32; 2]; n],
            };
            let target = Band {
                sw,
                stride,
                sy0,
                rows_s,
                sampling,
            };
            for &ti in &bins[band] {
                let t = triangles[ti as usize];
                let (Some(a), Some(b), Some(c)) = (vert(t[0]), vert(t[1]), vert(t[2])) else {
                    continue;
                };
                raster_triangle(a, b, c, ti, &target, &mut buf);
            }
            let mut seen: Vec<Seen> = Vec::with_capacity(s * s);
            let mut sample_iz: Vec<f64> = Vec::with_capacity(s * s);
            for row in 0..rows_px {
                let py = py0 + row;
                for px in 0..w {
                    seen.clear();
                    sample_iz.clear();
                    let mut nearest = 0.0f64;
                    let mut n_bg = 0u32;
                    for j in 0..s {
                        let base = (row * s + j) * stride + px * sampling.cols();
                        for i in 0..sampling.cols() {
                            let k = base + i;
                            let t = buf.tri[k];
                            sample_iz.push(buf.zbuf[k]);
                            if t == u32::MAX {
                                n_bg += 1;
                                continue;
                            }
                            nearest = nearest.max(buf.zbuf[k]);
                            match seen.iter_mut().find(|g| g.triangle == t) {
                                Some(g) => {
                                    g.bary_sum[0] += buf.bary[k][0];
                                    g.bary_sum[1] += buf.bary[k][1];
                                    g.samples += 1;
                                }
                                None => seen.push(Seen {
                                    triangle: t,
                                    bary_sum: buf.bary[k],
                                    samples: 1,
                                }),
                            }
                        }
                    }
                    let cov = Coverage {
                        seen: &seen,
                        background: n_bg,
                        nearest_iz: nearest,
                        sample_iz: &sample_iz,
                        samples: sampling.samples(),
                    };
                    out[row * w + px] = pixel(px, py, &cov);
                }
            }
        });
    out
}

/// The sample buffers of one band.
struct Samples {
    zbuf: Vec<f64>,
    tri: Vec<u32>,
    bary: Vec<[f32; 2]>,
}

/// The sample rows of one band.
struct Band {
    /// Sample columns of the whole grid.
    sw: usize,
    /// Stored samples per sample row (fewer than `sw` for the multisample pattern).
    stride: usize,
    sy0: usize,
    rows_s: usize,
    sampling: Sampling,
}

fn raster_triangle(
    a: GridVertex,
    b: GridVertex,
    c: GridVertex,
    ti: u32,
    band: &Band,
    buf: &mut Samples,
) {
    let (sw, sy0, rows_s) = (band.sw, band.sy0, band.rows_s);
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
    let edge = |p: GridVertex, q: GridVertex, x: f64, y: f64| -> f64 {
        let swap = (q.u, q.v) < (p.u, p.v);
        let (p, q) = if swap { (q, p) } else { (p, q) };
        let e = (q.u - p.u) * (y - p.v) - (q.v - p.v) * (x - p.u);
        if swap { -e } else { e }
    };
    let rooks = band.sampling.rooks();
    for y in ymin..=ymax {
        let yf = y as f64;
        let row = (y as usize - sy0) * band.stride;
        // The multisample pattern has one sample per sub-row and pixel: step by 4 from
        // the first sample column at or after xmin.
        let (x0, step) = if rooks {
            let col = MSAA4_COLUMNS[(y % 4) as usize] as i64;
            (xmin + (col - xmin).rem_euclid(4), 4)
        } else {
            (xmin, 1)
        };
        let mut x = x0;
        while x <= xmax {
            let xf = x as f64;
            let w0 = edge(b, c, xf, yf) * inv_area;
            let w1 = edge(c, a, xf, yf) * inv_area;
            let w2 = edge(a, b, xf, yf) * inv_area;
            if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                let iz = w0 * a.iz + w1 * b.iz + w2 * c.iz;
                let k = row + if rooks { x as usize / 4 } else { x as usize };
                if iz > buf.zbuf[k] {
                    buf.zbuf[k] = iz;
                    buf.tri[k] = ti;
                    buf.bary[k] = [(w0 * a.iz / iz) as f32, (w1 * b.iz / iz) as f32];
                }
            }
            x += step;
        }
    }
}

/// Rounds a linear value in [0, 1] to 8 bits.
pub fn quantize(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// The sRGB transfer function (IEC 61966-2-1) of a linear value in [0, 1].
pub fn srgb_encode(v: f32) -> f32 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// Encodes a linear value in [0, 1] with the sRGB transfer function, 8 bits (rounded),
/// as an `Rgba8UnormSrgb` render target stores it; NaN gives 0. Exact and without a
/// `powf` per call: a 65536-cell table gives the code at the cell's start, and one
/// comparison with the next code's threshold corrects it (a cell is narrower than the
/// gap between two thresholds).
pub fn linear_to_srgb8(v: f32) -> u8 {
    use std::sync::OnceLock;
    struct Tables {
        /// edges[k]: the smallest linear value whose code is k + 1.
        edges: [f32; 255],
        cells: Vec<u8>,
    }
    static TABLES: OnceLock<Tables> = OnceLock::new();
    const CELLS: usize = 1 << 16;
    let t = TABLES.get_or_init(|| {
        let code = |x: f32| (srgb_encode(x.clamp(0.0, 1.0)) * 255.0 + 0.5) as u32;
        let mut edges = [0.0f32; 255];
        for (k, slot) in edges.iter_mut().enumerate() {
            let (mut lo, mut hi) = (0.0f32, 1.0f32);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if code(mid) > k as u32 {
                    hi = mid
                } else {
                    lo = mid
                }
            }
            *slot = hi;
        }
        let cells = (0..CELLS)
            .map(|i| edges.partition_point(|&e| e <= i as f32 / CELLS as f32) as u8)
            .collect();
        Tables { edges, cells }
    });
    if v.is_nan() || v <= 0.0 {
        return 0;
    }
    if v >= 1.0 {
        return 255;
    }
    let c = t.cells[((v * CELLS as f32) as usize).min(CELLS - 1)];
    if c < 255 && v >= t.edges[c as usize] {
        c + 1
    } else {
        c
    }
}

#[cfg(test)]
mod tests;
