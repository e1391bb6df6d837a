//! Textures addressed by OBJ-style texture coordinates.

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
