//! Subpixel corner refinement by gradient orthogonality, as OpenCV's `cornerSubPix`.
//!
//! At the true corner `q`, the image gradient `g(p)` at every point `p` of a window is
//! orthogonal to `p - q` (it is zero in flat regions and normal to edges through `q`).
//! Minimising `Σ w(p) (g(p)ᵀ (p - q))²` gives `(Σ w g gᵀ) q = Σ w g gᵀ p`; the window is
//! re-centred on the new `q` and the step repeated until it moves less than `epsilon`.
//! The window, Gaussian weights, bilinear resampling and stopping rule are OpenCV's
//! ([`SubPixMethod::OpenCv`], the default), so reprojection errors are comparable with
//! OpenCV's. [`SubPixMethod::Direct`] uses the window's own pixels instead of a
//! resampled window: on face-synth's ray-traced boards its mean corner error is 0.008 px
//! against 0.029 px for the resampled window (whose bilinear interpolation blurs by an
//! amount that depends on the subpixel phase).

use nalgebra::Vector2;

use facecap_core::imageops::ImageF32;

facecap_core::with_defaults! {
    /// Options of [`corner_subpix`]; the defaults are OpenCV's usual `winSize(11, 11)`,
    /// 30 iterations, epsilon 0.01.
    #[derive(Debug, Clone, PartialEq)]
    pub struct SubPixOptions {
        /// Half the window side: the window is `2 * half_window + 1` pixels square.
        pub half_window: usize = 11,
        pub max_iters: usize = 30,
        /// Stop when the corner moves less than this (pixels).
        pub epsilon: f64 = 0.01,
        /// How the window is sampled.
        pub method: SubPixMethod = SubPixMethod::OpenCv,
        /// Half size of the dead zone in the middle of the window that is left out of the
        /// sums (OpenCV's `zeroZone`; 0 for none, OpenCV's `(-1, -1)`). The few pixels at
        /// the junction itself, where blur mixes the four squares, are what biases corners of
        /// sharp, axis-aligned boards; a dead zone of 1-2 px removes most of that bias.
        pub zero_zone: usize = 0,
    }
}

/// How [`corner_subpix`] samples its window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SubPixMethod {
    /// OpenCV's: the window is resampled (bilinear) centred on the current estimate.
    /// Resampling blurs by an amount that depends on the subpixel phase, which biases
    /// corners of sharp, axis-aligned edges by up to about 0.1-0.2 px.
    #[default]
    OpenCv,
    /// The window's pixels as they are, weighted by the mask centred on the current
    /// estimate: no resampling, so no phase-dependent bias.
    Direct,
}

/// Refines `corners` in place (see the module documentation). A corner that would move
/// by more than the half window keeps its initial position, as in OpenCV.
pub fn corner_subpix(img: &ImageF32, corners: &mut [Vector2<f64>], opts: &SubPixOptions) {
    let hw = opts.half_window as isize;
    let win = 2 * hw + 1;
    let mut mask = vec![0f64; (win * win) as usize];
    for i in 0..win {
        let y = (i - hw) as f64 / hw as f64;
        for j in 0..win {
            let x = (j - hw) as f64 / hw as f64;
            let z = opts.zero_zone as isize;
            let dead = z > 0 && (i - hw).abs() <= z && (j - hw).abs() <= z;
            mask[(i * win + j) as usize] = if dead {
                0.0
            } else {
                (-y * y).exp() * (-x * x).exp()
            };
        }
    }
    let buf_w = (win + 2) as usize;
    let mut buf = vec![0f32; buf_w * buf_w];
    let eps2 = opts.epsilon * opts.epsilon;
    for corner in corners.iter_mut() {
        let start = *corner;
        let mut c = start;
        for _ in 0..opts.max_iters {
            if opts.method == SubPixMethod::Direct {
                let Some(n) = direct_step(img, c, hw, opts.zero_zone as f64) else {
                    break;
                };
                let err = (n - c).norm_squared();
                c = n;
                if c.x < 0.0
                    || c.x >= img.width() as f64
                    || c.y < 0.0
                    || c.y >= img.height() as f64
                    || err <= eps2
                {
                    break;
                }
                continue;
            }
            // getRectSubPix: a (win+2)² patch centred on c, bilinear.
            let ox = c.x - (hw + 1) as f64;
            let oy = c.y - (hw + 1) as f64;
            for i in 0..buf_w {
                for j in 0..buf_w {
                    buf[i * buf_w + j] = img.sample(ox + j as f64, oy + i as f64);
                }
            }
            let mut sums = CornerSums::default();
            for i in 0..win as usize {
                let py = i as f64 - hw as f64;
                let row = (i + 1) * buf_w;
                for j in 0..win as usize {
                    let m = mask[i * win as usize + j];
                    let k = row + j + 1;
                    let gx = (buf[k + 1] - buf[k - 1]) as f64;
                    let gy = (buf[k + buf_w] - buf[k - buf_w]) as f64;
                    sums.add(gx, gy, m, j as f64 - hw as f64, py);
                }
            }
            let Some(n) = sums.solve(c) else {
                break;
            };
            let err = (n - c).norm_squared();
            c = n;
            if c.x < 0.0 || c.x >= img.width() as f64 || c.y < 0.0 || c.y >= img.height() as f64 {
                break;
            }
            if err <= eps2 {
                break;
            }
        }
        if (c.x - start.x).abs() > hw as f64 || (c.y - start.y).abs() > hw as f64 {
            c = start;
        }
        *corner = c;
    }
}

/// One step of the direct method: the window's own pixels, the mask centred on `c`.
fn direct_step(img: &ImageF32, c: Vector2<f64>, hw: isize, zero: f64) -> Option<Vector2<f64>> {
    let (x0, y0) = (c.x.round() as isize, c.y.round() as isize);
    let inv = 1.0 / (hw as f64 * hw as f64);
    let mut sums = CornerSums::default();
    for dy in -hw - 1..=hw + 1 {
        let y = y0 + dy;
        let py = y as f64 - c.y;
        let wy = (-py * py * inv).exp();
        for dx in -hw - 1..=hw + 1 {
            let x = x0 + dx;
            let px = x as f64 - c.x;
            if zero > 0.0 && px.abs() <= zero && py.abs() <= zero {
                continue;
            }
            if px.abs() > hw as f64 + 0.5 || py.abs() > hw as f64 + 0.5 {
                continue;
            }
            let m = wy * (-px * px * inv).exp();
            let gx = (img.get_clamped(x + 1, y) - img.get_clamped(x - 1, y)) as f64;
            let gy = (img.get_clamped(x, y + 1) - img.get_clamped(x, y - 1)) as f64;
            sums.add(gx, gy, m, px, py);
        }
    }
    sums.solve(c)
}

/// The normal equations of one refinement step: `Σ m g gᵀ` (`a b; b cc`) and
/// `Σ m g gᵀ p` (`bb1, bb2`) over the window, `g` the gradient at offset `p` from the
/// corner, `m` its weight.
#[derive(Clone, Copy, Default)]
struct CornerSums {
    a: f64,
    b: f64,
    cc: f64,
    bb1: f64,
    bb2: f64,
}

impl CornerSums {
    fn add(&mut self, gx: f64, gy: f64, m: f64, px: f64, py: f64) {
        let gxx = gx * gx * m;
        let gxy = gx * gy * m;
        let gyy = gy * gy * m;
        self.a += gxx;
        self.b += gxy;
        self.cc += gyy;
        self.bb1 += gxx * px + gxy * py;
        self.bb2 += gxy * px + gyy * py;
    }

    /// The refined corner: `c` plus the solution of the equations; `None` when they are
    /// singular.
    fn solve(&self, c: Vector2<f64>) -> Option<Vector2<f64>> {
        let CornerSums { a, b, cc, bb1, bb2 } = *self;
        let det = a * cc - b * b;
        if det.abs() <= f64::EPSILON * f64::EPSILON {
            return None;
        }
        let s = 1.0 / det;
        Some(Vector2::new(
            c.x + cc * s * bb1 - b * s * bb2,
            c.y - b * s * bb1 + a * s * bb2,
        ))
    }
}
