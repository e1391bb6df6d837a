//! Correspondence (thesis section 9.2): for a landmark of the rectified left image, find
//! its conjugate on the same row of the rectified right image by comparing windows over a
//! disparity range, in the gradient domain by default.
//!
//! For each point the left window (21x21 by default) is sampled around the landmark's
//! subpixel position and, for every integer disparity `d` of the range, the right window
//! centred on `(x - d, y)`; both are turned into x and y gradient images (central
//! differences on the sampled grid), and the cost is the sum of squared differences of
//! both gradients ([`MatchCost::GradientSsd`]; [`MatchCost::GreySsd`] compares grey
//! values instead, [`MatchCost::GradientZncc`] uses one minus the zero-mean normalised
//! correlation of the gradients, which ignores a gain difference between the cameras).
//! The best integer disparity is refined by a parabola through its cost and its two
//! neighbours'.
//!
//! **Confidence** is `1 - (best + e) / (second + e)`, where `second` is the lowest local
//! minimum of the cost curve more than one disparity away from the best (the whole curve's
//! maximum if there is none) and `e` a noise floor (5% of the left window's energy for
//! SSD, 0.05 for ZNCC) that keeps near-zero costs from looking distinct: near 0 for an
//! ambiguous match (repeated texture, no texture), near 1 for a distinct one. A point is [`MatchStatus::Accepted`] when its confidence reaches
//! [`MatchParams::min_confidence`] and its best disparity is not at either end of the
//! range (where the true minimum may lie outside it); otherwise its status says why, and
//! callers report it rather than use it.
//!
//! Images are reached through [`View`], so matching can sample the original images
//! through the rectification directly ([`RectifiedView`]): only the pixels the windows need
//! are ever rectified.

use nalgebra::{Matrix3, Vector2, Vector3};

use facecap_camera::camera::{Camera, Intrinsics};
use facecap_core::imageops::{ImageF32, fast_floor};

use facecap_camera::rectify::Rectification;
use facecap_camera::rig::StereoRig;

/// The `w x h` sample positions `(x0 + i, y0 + j)`, `i < w`, `j < h`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub x0: f64,
    pub y0: f64,
    pub w: usize,
    pub h: usize,
}

/// Something that can be sampled at real positions (pixel centres at integers).
pub trait View: Sync {
    /// The grey value at `(x, y)`, or `None` outside the image.
    fn sample(&self, x: f64, y: f64) -> Option<f32>;

    /// Samples `grid` row by row into `out` (NaN outside), with `valid` telling which
    /// samples are inside. Views may override it with a faster version; it must give the
    /// same values as [`View::sample`].
    fn sample_grid(&self, grid: Grid, out: &mut Vec<f32>, valid: &mut Vec<bool>) {
        let Grid { x0, y0, w, h } = grid;
        out.clear();
        valid.clear();
        for j in 0..h {
            for i in 0..w {
                let v = self.sample(x0 + i as f64, y0 + j as f64);
                valid.push(v.is_some());
                out.push(v.unwrap_or(f32::NAN));
            }
        }
    }
}

impl View for ImageF32 {
    #[inline]
    fn sample(&self, x: f64, y: f64) -> Option<f32> {
        self.sample_inside(x, y)
    }

    /// Every sample of the grid has the same fractional offset, hence the same bilinear
    /// weights: one tight loop per row.
    fn sample_grid(&self, grid: Grid, out: &mut Vec<f32>, valid: &mut Vec<bool>) {
        let Grid { x0, y0, w, h } = grid;
        let (iw, ih) = (self.width() as i64, self.height() as i64);
        let fx0 = fast_floor(x0);
        let fy0 = fast_floor(y0);
        let (ax, ay) = ((x0 - fx0) as f32, (y0 - fy0) as f32);
        let (bx, by) = (fx0 as i64, fy0 as i64);
        // A sample at integer column c uses columns c and c + 1 (c + 1 only when ax > 0).
        let need_x1 = ax > 0.0;
        let need_y1 = ay > 0.0;
        let raw = self.data();
        out.clear();
        valid.clear();
        out.resize(w * h, f32::NAN);
        valid.resize(w * h, false);
        let col_ok = |c: i64| c >= 0 && c < iw && (!need_x1 || c + 1 < iw);
        let i_lo = (0..w).find(|&i| col_ok(bx + i as i64));
        let Some(i_lo) = i_lo else { return };
        let i_hi = (0..w)
            .rev()
            .find(|&i| col_ok(bx + i as i64))
            .unwrap_or(i_lo);
        for j in 0..h {
            let r = by + j as i64;
            if r < 0 || r >= ih || (need_y1 && r + 1 >= ih) {
                continue;
            }
            let r1 = if need_y1 { r + 1 } else { r };
            let row0 = &raw[(r * iw) as usize..((r + 1) * iw) as usize];
            let row1 = &raw[(r1 * iw) as usize..((r1 + 1) * iw) as usize];
            let o = &mut out[j * w..(j + 1) * w];
            let v = &mut valid[j * w..(j + 1) * w];
            let n = i_hi + 1 - i_lo;
            let c0 = (bx + i_lo as i64) as usize;
            let dx = usize::from(need_x1);
            let (a0, b0) = (&row0[c0..c0 + n], &row0[c0 + dx..c0 + dx + n]);
            let (a1, b1) = (&row1[c0..c0 + n], &row1[c0 + dx..c0 + dx + n]);
            for ((((o, &p), &q), &r), &t) in
                o[i_lo..=i_hi].iter_mut().zip(a0).zip(b0).zip(a1).zip(b1)
            {
                // The arithmetic of ImageF32::sample, so the values are the same.
                let top = p + ax * (q - p);
                let bot = r + ax * (t - r);
                *o = top + ay * (bot - top);
            }
            v[i_lo..=i_hi].fill(true);
        }
    }
}

/// An original (distorted, unrectified) image seen through the rectification: sampling
/// at a rectified pixel samples the original image where that pixel comes from.
#[derive(Debug, Clone, Copy)]
pub struct RectifiedView<'a> {
    image: &'a ImageF32,
    camera: Camera,
    /// Rectified-to-original rotation (R1ᵀ or R2ᵀ).
    back: Matrix3<f64>,
    k: Intrinsics,
}

impl<'a> RectifiedView<'a> {
    /// The rectified left view of `image` (the original left image).
    pub fn left(rig: &StereoRig, rect: &Rectification, image: &'a ImageF32) -> Self {
        RectifiedView {
            image,
            camera: rig.left,
            back: rect.r1.transpose(),
            k: rect.left_intrinsics(),
        }
    }

    /// The rectified right view of `image` (the original right image).
    pub fn right(rig: &StereoRig, rect: &Rectification, image: &'a ImageF32) -> Self {
        RectifiedView {
            image,
            camera: rig.right,
            back: rect.r2.transpose(),
            k: rect.right_intrinsics(),
        }
    }
}

impl View for RectifiedView<'_> {
    #[inline]
    fn sample(&self, x: f64, y: f64) -> Option<f32> {
        let n = self.k.to_normalised(Vector2::new(x, y));
        let r = self.back * Vector3::new(n.x, n.y, 1.0);
        if r.z.is_nan() || r.z <= 0.0 {
            return None;
        }
        let p = self
            .camera
            .project_normalised(Vector2::new(r.x / r.z, r.y / r.z));
        self.image.sample_inside(p.x, p.y)
    }
}

/// What windows are compared by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum MatchCost {
    /// Sum of squared differences of the x and y gradients (the thesis's choice).
    #[default]
    GradientSsd,
    /// Sum of squared differences of grey values (the thesis's baseline).
    GreySsd,
    /// `1 - ZNCC` of the gradients (insensitive to a gain difference).
    GradientZncc,
}

facecap_core::with_defaults! {
    /// Matching parameters.
    #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
    pub struct MatchParams {
        /// Window side in pixels (odd, at least 3; default 21).
        pub window: usize = 21,
        /// Smallest disparity searched (`x_left - x_right`, pixels).
        pub min_disparity: i32 = 0,
        /// Largest disparity searched.
        pub max_disparity: i32 = 64,
        /// Points below this confidence are not accepted (default 0.1).
        pub min_confidence: f64 = 0.1,
        /// The window comparison.
        pub cost: MatchCost = MatchCost::GradientSsd,
        /// Standard deviation (pixels) of a Gaussian weighting of the window, which favours
        /// the landmark over the window's rim (where a slanted surface deforms the window
        /// most); 0 weighs every pixel alike. Default 3 px (measured best on facecap-synth faces).
        pub weight_sigma: f64 = 3.0,
        /// Shiftable windows (Bobick and Intille): the cost at each disparity is the least
        /// of the centred window's and four windows shifted by a quarter window left, right,
        /// up and down, which helps next to occluding edges (the inner eye corners beside the
        /// nose). Five times the work; off by default.
        #[serde(default)]
        pub shifted_windows: bool = false,
    }
}

impl MatchParams {
    /// The disparity range that covers depths `z_near..z_far` (mm) of a rectified rig,
    /// widened by `margin` pixels on each side.
    pub fn with_depth_range(
        mut self,
        rect: &Rectification,
        z_near: f64,
        z_far: f64,
        margin: i32,
    ) -> Self {
        let a = rect.disparity_at_depth(z_near);
        let b = rect.disparity_at_depth(z_far);
        self.min_disparity = a.min(b).floor() as i32 - margin;
        self.max_disparity = a.max(b).ceil() as i32 + margin;
        self
    }
}

/// Why a point was or was not accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum MatchStatus {
    /// A distinct minimum inside the range.
    Accepted,
    /// The confidence is below [`MatchParams::min_confidence`].
    LowConfidence,
    /// The best disparity is at an end of the range.
    AtRangeLimit,
    /// The left window, or every right window, leaves the image.
    OutOfImage,
    /// The left window has no texture (all costs equal).
    NoTexture,
}

/// The match of one point.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PointMatch {
    /// The point in the rectified left image.
    pub left: Vector2<f64>,
    /// Subpixel disparity `x_left - x_right` (NaN when out of image).
    pub disparity: f64,
    /// The cost at the best integer disparity.
    pub cost: f64,
    /// The cost of the second-best distinct minimum.
    pub second_cost: f64,
    /// `1 - (cost + e) / (second_cost + e)` in 0..1 (see the module docs).
    pub confidence: f64,
    /// The best cost relative to the windows' energy (0 perfect; about 1 unrelated; for
    /// ZNCC, `1 - zncc`).
    pub normalised_cost: f64,
    pub status: MatchStatus,
}

impl PointMatch {
    /// The conjugate point in the rectified right image.
    pub fn right(&self) -> Vector2<f64> {
        Vector2::new(self.left.x - self.disparity, self.left.y)
    }

    /// True when the match was accepted.
    pub fn is_accepted(&self) -> bool {
        self.status == MatchStatus::Accepted
    }

    fn failed(left: Vector2<f64>, status: MatchStatus) -> Self {
        PointMatch {
            left,
            disparity: f64::NAN,
            cost: f64::NAN,
            second_cost: f64::NAN,
            confidence: 0.0,
            normalised_cost: f64::NAN,
            status,
        }
    }
}

/// Samples a `(w + 2) x (n + 2)` grid at `(x0 - 1 + i, y0 - 1 + j)` and returns the
/// features of its inner `w x n` samples as *feature rows* of `w` values: for each image
/// row, the grey values (one feature row), or the x then the y Sobel gradients (two).
#[allow(clippy::too_many_arguments)]
fn sample_features<V: View + ?Sized>(
    view: &V,
    x0: f64,
    y0: f64,
    w: usize,
    n: usize,
    cost: MatchCost,
    grid: &mut Vec<f32>,
    valid: &mut Vec<bool>,
    out: &mut Vec<f32>,
) {
    let (gw, gh) = (w + 2, n + 2);
    let positions = Grid {
        x0: x0 - 1.0,
        y0: y0 - 1.0,
        w: gw,
        h: gh,
    };
    view.sample_grid(positions, grid, valid);
    out.clear();
    match cost {
        MatchCost::GreySsd => {
            for j in 1..=n {
                out.extend_from_slice(&grid[j * gw + 1..j * gw + 1 + w]);
            }
        }
        MatchCost::GradientSsd | MatchCost::GradientZncc => {
            out.resize(2 * w * n, 0.0);
            for j in 1..=n {
                let up = &grid[(j - 1) * gw..j * gw];
                let mid = &grid[j * gw..(j + 1) * gw];
                let dn = &grid[(j + 1) * gw..(j + 2) * gw];
                let (gx, gy) = out[2 * w * (j - 1)..2 * w * j].split_at_mut(w);
                // Sobel: central difference, [1 2 1] / 4 smoothing across it.
                let (u0, u1, u2) = (&up[..w], &up[1..w + 1], &up[2..w + 2]);
                let (m0, m2) = (&mid[..w], &mid[2..w + 2]);
                let (d0, d1, d2) = (&dn[..w], &dn[1..w + 1], &dn[2..w + 2]);
                for i in 0..w {
                    gx[i] = 0.125 * ((u2[i] - u0[i]) + 2.0 * (m2[i] - m0[i]) + (d2[i] - d0[i]));
                    gy[i] = 0.125 * ((d0[i] - u0[i]) + 2.0 * (d1[i] - u1[i]) + (d2[i] - u2[i]));
                }
            }
        }
    }
}

/// True when the CPU has AVX2 and FMA (cached by the standard library).
#[inline]
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `Σ_rows tw · s` over `rows` rows of `tp` values (a multiple of 8; template rows packed,
/// strip rows `srow` apart), with eight accumulators so that it vectorises.
#[inline(always)]
fn dot_rows_generic(tw: &[f32], s: &[f32], rows: usize, tp: usize, srow: usize) -> f64 {
    let mut acc = [0f32; 8];
    for j in 0..rows {
        let tr = &tw[j * tp..(j + 1) * tp];
        let sr = &s[j * srow..j * srow + tp];
        for (tc, sc) in tr.chunks_exact(8).zip(sr.chunks_exact(8)) {
            let tc: &[f32; 8] = tc.try_into().expect("chunk of 8");
            let sc: &[f32; 8] = sc.try_into().expect("chunk of 8");
            for l in 0..8 {
                acc[l] += tc[l] * sc[l];
            }
        }
    }
    acc.iter().map(|&v| v as f64).sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dot_rows_avx2(tw: &[f32], s: &[f32], rows: usize, tp: usize, srow: usize) -> f64 {
    use std::arch::x86_64::*;
    assert!(tp.is_multiple_of(8) && tw.len() >= rows * tp && s.len() >= (rows - 1) * srow + tp);
    let mut acc = _mm256_setzero_ps();
    for j in 0..rows {
        let tr = &tw[j * tp..(j + 1) * tp];
        let sr = &s[j * srow..j * srow + tp];
        let mut c = 0;
        while c < tp {
            // SAFETY: c + 8 <= tp == tr.len() == sr.len() (asserted and sliced above).
            unsafe {
                let a = _mm256_loadu_ps(tr.as_ptr().add(c));
                let b = _mm256_loadu_ps(sr.as_ptr().add(c));
                acc = _mm256_fmadd_ps(a, b, acc);
            }
            c += 8;
        }
    }
    let mut out = [0f32; 8];
    // SAFETY: out has room for 8 floats.
    unsafe { _mm256_storeu_ps(out.as_mut_ptr(), acc) };
    out.iter().map(|&v| v as f64).sum()
}

#[inline]
fn dot_rows(tw: &[f32], s: &[f32], rows: usize, tp: usize, srow: usize, avx2: bool) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the CPU has AVX2 and FMA (checked by the caller with `has_avx2`).
        return unsafe { dot_rows_avx2(tw, s, rows, tp, srow) };
    }
    let _ = avx2;
    dot_rows_generic(tw, s, rows, tp, srow)
}

/// Reusable buffers for [`Matcher::match_point`].
#[derive(Debug, Default, Clone)]
struct Buffers {
    grid: Vec<f32>,
    valid: Vec<bool>,
    template: Vec<f32>,
    strip: Vec<f32>,
    costs: Vec<f64>,
    weights: Vec<f32>,
    /// The weighted template, rows padded to a multiple of 8 values.
    tw: Vec<f32>,
    /// Per strip column: Σ_j g(j) Σ_channels s².
    s2col: Vec<f64>,
}

/// Matches points between two rectified views.
pub struct Matcher<'a, L: View + ?Sized, R: View + ?Sized> {
    left: &'a L,
    right: &'a R,
    params: MatchParams,
}

impl<'a, L: View + ?Sized, R: View + ?Sized> Matcher<'a, L, R> {
    /// A matcher over rectified left and right views.
    ///
    /// # Panics
    /// If the window is even or smaller than 3, or the disparity range is empty.
    pub fn new(left: &'a L, right: &'a R, params: MatchParams) -> Self {
        assert!(
            params.window >= 3 && params.window % 2 == 1,
            "window must be odd and >= 3"
        );
        assert!(
            params.max_disparity >= params.min_disparity + 2,
            "disparity range too small"
        );
        Matcher {
            left,
            right,
            params,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &MatchParams {
        &self.params
    }

    /// Matches one point of the rectified left image.
    pub fn match_point(&self, p: Vector2<f64>) -> PointMatch {
        self.match_point_with(p, &mut Buffers::default())
    }

    /// Matches points; the result is in the same order.
    pub fn match_points(&self, points: &[Vector2<f64>]) -> Vec<PointMatch> {
        let mut b = Buffers::default();
        points
            .iter()
            .map(|&p| self.match_point_with(p, &mut b))
            .collect()
    }

    /// The cost curve of a point over the disparity range (index 0 is `min_disparity`;
    /// infinite where the right window leaves the image), for inspection and plots.
    pub fn cost_curve(&self, p: Vector2<f64>) -> Option<Vec<f64>> {
        let mut b = Buffers::default();
        self.costs(p, &mut b).then(|| b.costs.clone())
    }

    /// Fills `b.costs`; false when the left window leaves the image.
    fn costs(&self, p: Vector2<f64>, b: &mut Buffers) -> bool {
        let MatchParams {
            window,
            min_disparity,
            max_disparity,
            cost,
            ..
        } = self.params;
        let h = (window / 2) as f64;
        sample_features(
            self.left,
            p.x - h,
            p.y - h,
            window,
            window,
            cost,
            &mut b.grid,
            &mut b.valid,
            &mut b.template,
        );
        if b.valid.iter().any(|v| !v) {
            return false;
        }
        // The right strip: columns x - max_d - h ..= x - min_d + h.
        let nd = (max_disparity - min_disparity + 1) as usize;
        let sw = nd + window - 1;
        let x0 = p.x - max_disparity as f64 - h;
        sample_features(
            self.right,
            x0,
            p.y - h,
            sw,
            window,
            cost,
            &mut b.grid,
            &mut b.valid,
            &mut b.strip,
        );
        // Validity per strip column (any invalid sample in the 3-wide gradient stencil).
        let gw = sw + 2;
        // A grid column is good when all its samples are inside; a feature column i needs
        // grid columns i..i+2; `bad_before[k]` counts bad feature columns before k.
        let mut grid_col_ok = vec![true; gw];
        for row in b.valid.chunks_exact(gw) {
            for (ok, &v) in grid_col_ok.iter_mut().zip(row) {
                *ok &= v;
            }
        }
        let mut bad_before = Vec::with_capacity(sw + 1);
        bad_before.push(0u32);
        for i in 0..sw {
            let ok = grid_col_ok[i] && grid_col_ok[i + 1] && grid_col_ok[i + 2];
            bad_before.push(bad_before[i] + u32::from(!ok));
        }
        let ch = match cost {
            MatchCost::GreySsd => 1,
            _ => 2,
        };
        // Features come in rows of `window` values (template) or `sw` values (strip), `ch`
        // feature rows per image row; the window of strip column k starts at offset k.
        let rows = ch * window;
        let srow = sw;
        let tlen = b.template.len();
        debug_assert_eq!(tlen, rows * window);
        b.costs.clear();
        b.costs.resize(nd, f64::INFINITY);
        // The separable Gaussian g(i) g(j).
        let sigma = self.params.weight_sigma;
        let g: Vec<f64> = (0..window)
            .map(|i| {
                if sigma <= 0.0 {
                    1.0
                } else {
                    (-(i as f64 - h).powi(2) / (2.0 * sigma * sigma)).exp()
                }
            })
            .collect();
        if b.weights.len() != tlen {
            b.weights = (0..tlen)
                .map(|idx| (g[idx / window / ch] * g[idx % window]) as f32)
                .collect();
        }
        let wts = &b.weights;
        let t = &b.template;
        match cost {
            MatchCost::GradientSsd | MatchCost::GreySsd => {
                // Σ w (t - s)² = Σ w t² - 2 Σ (w t) s + Σ w s², the last one separable.
                let tp = window.div_ceil(8) * 8;
                let mut t2 = 0.0;
                b.tw.clear();
                b.tw.resize(tp * rows, 0.0);
                for r in 0..rows {
                    let tr = &t[r * window..(r + 1) * window];
                    let wr = &wts[r * window..(r + 1) * window];
                    let mut acc = 0f32;
                    for ((o, &v), &w) in b.tw[r * tp..r * tp + window].iter_mut().zip(tr).zip(wr) {
                        *o = w * v;
                        acc += w * v * v;
                    }
                    t2 += acc as f64;
                }
                b.s2col.clear();
                b.s2col.resize(sw, 0.0);
                for r in 0..rows {
                    let gj = g[r / ch];
                    for (v, &x) in b.s2col.iter_mut().zip(&b.strip[r * srow..(r + 1) * srow]) {
                        *v += gj * (x * x) as f64;
                    }
                }
                // Room for the padded reads of the last row.
                b.strip.resize(srow * rows + tp, 0.0);
                let avx2 = has_avx2();
                for k in 0..nd {
                    // Disparity max_d - k: the window starting at strip column k.
                    if bad_before[k + window] != bad_before[k] {
                        continue;
                    }
                    let cross = dot_rows(&b.tw, &b.strip[k..], rows, tp, srow, avx2);
                    let s2: f64 = g
                        .iter()
                        .zip(&b.s2col[k..k + window])
                        .map(|(gi, v)| gi * v)
                        .sum();
                    b.costs[nd - 1 - k] = (t2 - 2.0 * cross + s2).max(0.0);
                }
            }
            MatchCost::GradientZncc => {
                let wsum: f64 = wts.iter().map(|&w| w as f64).sum();
                let tmean = t
                    .iter()
                    .zip(wts)
                    .map(|(&v, &w)| (w * v) as f64)
                    .sum::<f64>()
                    / wsum;
                let tnorm = t
                    .iter()
                    .zip(wts)
                    .map(|(&v, &w)| w as f64 * (v as f64 - tmean).powi(2))
                    .sum::<f64>();
                for k in 0..nd {
                    if bad_before[k + window] != bad_before[k] {
                        continue;
                    }
                    let row = |r: usize| &b.strip[r * srow + k..r * srow + k + window];
                    let mut sm = 0.0;
                    for r in 0..rows {
                        sm += row(r)
                            .iter()
                            .zip(&wts[r * window..(r + 1) * window])
                            .map(|(&v, &w)| (w * v) as f64)
                            .sum::<f64>();
                    }
                    sm /= wsum;
                    let mut sab = 0.0;
                    let mut sbb = 0.0;
                    for r in 0..rows {
                        let tr = &t[r * window..(r + 1) * window];
                        let wr = &wts[r * window..(r + 1) * window];
                        for ((a, b), &w) in tr.iter().zip(row(r)).zip(wr) {
                            let (da, db) = (*a as f64 - tmean, *b as f64 - sm);
                            sab += w as f64 * da * db;
                            sbb += w as f64 * db * db;
                        }
                    }
                    let den = (tnorm * sbb).sqrt();
                    b.costs[nd - 1 - k] = if den > 0.0 { 1.0 - sab / den } else { 1.0 };
                }
            }
        }
        true
    }

    fn match_point_with(&self, p: Vector2<f64>, b: &mut Buffers) -> PointMatch {
        let mut shifted: Option<Vec<f64>> = None;
        if self.params.shifted_windows {
            let sh = (self.params.window / 4).max(1) as f64;
            for o in [
                Vector2::new(sh, 0.0),
                Vector2::new(-sh, 0.0),
                Vector2::new(0.0, sh),
                Vector2::new(0.0, -sh),
            ] {
                if self.costs(p + o, b) {
                    match &mut shifted {
                        None => shifted = Some(b.costs.clone()),
                        Some(m) => m.iter_mut().zip(&b.costs).for_each(|(a, &c)| *a = a.min(c)),
                    }
                }
            }
        }
        // The centred window last: its buffers give the normalised cost.
        if !self.costs(p, b) {
            return PointMatch::failed(p, MatchStatus::OutOfImage);
        }
        if let Some(m) = shifted {
            b.costs.iter_mut().zip(&m).for_each(|(a, &c)| *a = a.min(c));
        }
        let c = &b.costs;
        let nd = c.len();
        let Some((best, &cbest)) = c
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .min_by(|a, b| a.1.total_cmp(b.1))
        else {
            return PointMatch::failed(p, MatchStatus::OutOfImage);
        };
        let cmax = c
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(f64::NEG_INFINITY, f64::max);
        // The second-best distinct local minimum.
        let mut second = f64::INFINITY;
        for i in 0..nd {
            if (i as isize - best as isize).abs() <= 1 || !c[i].is_finite() {
                continue;
            }
            let l = if i > 0 { c[i - 1] } else { f64::INFINITY };
            let r = if i + 1 < nd { c[i + 1] } else { f64::INFINITY };
            if c[i] <= l && c[i] <= r {
                second = second.min(c[i]);
            }
        }
        if !second.is_finite() {
            second = cmax;
        }
        // A floor below which cost differences are noise: 5% of the template's energy for
        // SSD (2 is the cost of unrelated windows of equal energy), 0.05 for ZNCC.
        let floor = match self.params.cost {
            MatchCost::GradientZncc => 0.05,
            _ => {
                0.05 * b
                    .template
                    .iter()
                    .zip(&b.weights)
                    .map(|(&v, &w)| w as f64 * (v as f64).powi(2))
                    .sum::<f64>()
            }
        };
        let confidence = if second.is_finite() && second + floor > 0.0 {
            (1.0 - (cbest + floor) / (second + floor)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        // Subpixel refinement.
        let mut delta = 0.0;
        if best > 0 && best + 1 < nd && c[best - 1].is_finite() && c[best + 1].is_finite() {
            let (cm, cp) = (c[best - 1], c[best + 1]);
            let den = cm - 2.0 * cbest + cp;
            if den > 0.0 {
                delta = (0.5 * (cm - cp) / den).clamp(-0.5, 0.5);
            }
        }
        let disparity = self.params.min_disparity as f64 + best as f64 + delta;
        let normalised_cost = match self.params.cost {
            MatchCost::GradientZncc => cbest,
            _ => {
                let k = nd - 1 - best;
                let w = self.params.window;
                let ch = if self.params.cost == MatchCost::GreySsd {
                    1
                } else {
                    2
                };
                let srow = nd + w - 1;
                let mut e = 0.0;
                for r in 0..ch * w {
                    let sr = &b.strip[r * srow + k..r * srow + k + w];
                    let tr = &b.template[r * w..(r + 1) * w];
                    let wr = &b.weights[r * w..(r + 1) * w];
                    for ((&a, &s), &wt) in tr.iter().zip(sr).zip(wr) {
                        e += wt as f64 * ((a as f64).powi(2) + (s as f64).powi(2));
                    }
                }
                if e > 0.0 { cbest / e } else { f64::NAN }
            }
        };
        let status = if cmax <= cbest {
            MatchStatus::NoTexture
        } else if best == 0
            || best + 1 == nd
            || !c[best - 1].is_finite()
            || !c[best + 1].is_finite()
        {
            MatchStatus::AtRangeLimit
        } else if confidence < self.params.min_confidence {
            MatchStatus::LowConfidence
        } else {
            MatchStatus::Accepted
        };
        PointMatch {
            left: p,
            disparity,
            cost: cbest,
            second_cost: second,
            confidence,
            normalised_cost,
            status,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use facecap_camera::rectify::RectifyOptions;
    use facecap_camera::synthetic::{Scene, rectified_rig, unrectified_rig};

    fn check_scene(rig: &StereoRig, scene: &Scene, cost: MatchCost) -> (f64, f64, usize) {
        let rect = Rectification::compute(rig, &RectifyOptions::default()).unwrap();
        let (l, r) = scene.render_pair(rig);
        let lv = RectifiedView::left(rig, &rect, &l);
        let rv = RectifiedView::right(rig, &rect, &r);
        let params = MatchParams {
            cost,
            ..MatchParams::default()
        }
        .with_depth_range(&rect, 450.0, 900.0, 2);
        let m = Matcher::new(&lv, &rv, params);
        let mut errs = Vec::new();
        for y in (120..360).step_by(17) {
            for x in (200..440).step_by(19) {
                let q = Vector2::new(x as f64 + 0.3, y as f64 + 0.6);
                let orig = rect.unrectify_left_point(rig, q);
                let Some(xyz) = scene.point_at_left_pixel(rig, orig) else {
                    continue;
                };
                if !scene.visible_from_right(rig, &xyz) {
                    continue;
                }
                let (_, d) = rect.project(&(rect.r1 * xyz)).unwrap();
                let pm = m.match_point(q);
                if pm.is_accepted() {
                    errs.push((pm.disparity - d).abs());
                }
            }
        }
        let n = errs.len();
        let within = errs.iter().filter(|&&e| e < 0.5).count() as f64 / n as f64;
        let mean = errs.iter().sum::<f64>() / n as f64;
        (within, mean, n)
    }

    #[test]
    fn gradient_matching_finds_true_disparity_on_a_plane() {
        let rig = rectified_rig();
        let (within, mean, n) = check_scene(&rig, &Scene::plane(600.0), MatchCost::GradientSsd);
        assert!(n > 100);
        assert!(within > 0.99 && mean < 0.1, "within {within}, mean {mean}");
    }

    #[test]
    fn gradient_matching_on_a_sphere_through_an_unrectified_rig() {
        let rig = unrectified_rig();
        for cost in [
            MatchCost::GradientSsd,
            MatchCost::GradientZncc,
            MatchCost::GreySsd,
        ] {
            let (within, mean, n) = check_scene(&rig, &Scene::sphere_on_wall(550.0), cost);
            eprintln!("{cost:?}: {n} points, {within:.3} within 0.5 px, mean error {mean:.3} px");
            assert!(n > 100);
            assert!(within > 0.9, "{cost:?}: within {within}, mean {mean}");
        }
    }

    #[test]
    fn fast_grid_sampling_equals_sampling() {
        let img = ImageF32::from_fn(50, 40, |x, y| {
            ((x * 7 + y * 13) % 17) as f32 + 0.1 * x as f32
        });
        for (x0, y0) in [
            (3.25, 4.5),
            (-2.5, -1.25),
            (40.0, 30.0),
            (45.75, 35.5),
            (0.0, 0.0),
        ] {
            let (mut a, mut va) = (Vec::new(), Vec::new());
            let grid = Grid { x0, y0, w: 9, h: 7 };
            img.sample_grid(grid, &mut a, &mut va);
            for j in 0..7 {
                for i in 0..9 {
                    let s = View::sample(&img, x0 + i as f64, y0 + j as f64);
                    assert_eq!(s.is_some(), va[j * 9 + i], "({x0},{y0}) {i} {j}");
                    if let Some(s) = s {
                        assert!(
                            s == a[j * 9 + i],
                            "({x0},{y0}) {i} {j}: {s} vs {}",
                            a[j * 9 + i]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn flat_texture_is_reported_not_used() {
        let flat = ImageF32::filled(200, 100, 100.0);
        let m = Matcher::new(
            &flat,
            &flat,
            MatchParams {
                max_disparity: 40,
                ..Default::default()
            },
        );
        let pm = m.match_point(Vector2::new(120.0, 50.0));
        assert_eq!(pm.status, MatchStatus::NoTexture);
        let pm = m.match_point(Vector2::new(5.0, 50.0));
        assert_eq!(pm.status, MatchStatus::OutOfImage);
        // A periodic texture (period 10 px) is ambiguous: low confidence.
        let stripes =
            ImageF32::from_fn(300, 100, |x, _| 100.0 + 50.0 * ((x as f32) * 0.6283).sin());
        let m = Matcher::new(
            &stripes,
            &stripes,
            MatchParams {
                min_disparity: -15,
                max_disparity: 45,
                min_confidence: 0.1,
                ..Default::default()
            },
        );
        let pm = m.match_point(Vector2::new(200.0, 50.0));
        assert_eq!(pm.status, MatchStatus::LowConfidence, "{pm:?}");
        assert!(!pm.is_accepted());
    }
}
