//! Chessboard detection: the inner-corner grid of a board of known size, in a canonical
//! order, refined to subpixel accuracy.
//!
//! The detector works in four steps:
//! 1. **Saddle response.** An inner corner of a chessboard is an X-junction, a saddle of
//!    the intensity surface: the determinant of the Hessian is strongly negative there.
//!    The scale-normalised response `-σ⁴ det H` is computed at two Gaussian scales and
//!    the larger kept, which makes it insensitive to blur and to the board's size in the
//!    image; it depends on local contrast only through a relative threshold, so uneven
//!    light matters little.
//! 2. **Candidates.** Non-maximum suppression, a relative threshold, a quadratic peak fit.
//! 3. **Structure recovery.** From a seed candidate the smallest lattice cell formed by two
//!    of its neighbours is taken as a 3x3 grid, then the grid grows a row or column at a
//!    time (each new corner predicted from the last three on its line, so perspective is
//!    followed) while the board's size allows. The grid must reach the full size, must
//!    not be extendable any further (else the board is larger than stated) and must be
//!    straight (Geiger et al. 2012's structure energy).
//! 4. **Order and subpixel refinement.** Corners are ordered row by row, `cols` per row,
//!    with the row direction turning clockwise from the column direction in the image
//!    (the board's z axis points away from the camera), and the first corner the one
//!    nearest the image's top-left; then each is refined with [`corner_subpix`].
//!
//! A stereo pair resolves the remaining 180° ambiguity with [`Chessboard::aligned_to`].

use nalgebra::Vector2;

use crate::subpix::{SubPixOptions, corner_subpix};
pub use facecap_camera::board::{BoardSize, BoardSizeError};
use facecap_core::imageops::ImageF32;

facecap_core::with_defaults! {
    /// Options of [`find_chessboard`].
    #[derive(Debug, Clone, PartialEq)]
    pub struct DetectorOptions {
        /// Gaussian scales (pixels) of the saddle response.
        pub scales: Vec<f64> = vec![1.5, 3.0],
        /// Candidates must reach this fraction of the strongest response.
        pub min_response_ratio: f32 = 0.02,
        /// At most this many candidates (strongest first) are used.
        pub max_candidates: usize = 2000,
        /// Subpixel refinement; its half window is reduced where squares are small.
        pub subpix: SubPixOptions = SubPixOptions::default(),
        /// Skip the subpixel refinement (for tests of the coarse detector).
        pub refine: bool = true,
    }
}

/// Why an image gave no chessboard.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    #[error("image too small ({0}x{1})")]
    ImageTooSmall(usize, usize),
    #[error("no {wanted} chessboard found{}", partial_grid(*found_cols, *found_rows))]
    NotFound {
        wanted: BoardSize,
        found_cols: usize,
        found_rows: usize,
    },
    #[error("the chessboard has more inner corners than {wanted}: check --board")]
    BoardLarger { wanted: BoardSize },
}

fn partial_grid(cols: usize, rows: usize) -> String {
    if cols * rows == 0 {
        String::new()
    } else {
        format!(" (largest grid of corners found: {cols}x{rows})")
    }
}

/// A detected chessboard: `size.count()` corners in row-major order.
#[derive(Debug, Clone, PartialEq)]
pub struct Chessboard {
    pub size: BoardSize,
    pub corners: Vec<Vector2<f64>>,
}

impl Chessboard {
    /// The corner in row `r`, column `c`.
    pub fn corner(&self, r: usize, c: usize) -> Vector2<f64> {
        self.corners[r * self.size.cols + c]
    }

    /// The relabellings of the same grid that keep its handedness: the identity and the
    /// 180° rotation (and, for square boards, the two 90° rotations).
    pub fn orientations(&self) -> Vec<Chessboard> {
        let (r, c) = (self.size.rows, self.size.cols);
        let mut out = vec![self.clone()];
        let rot180: Vec<_> = self.corners.iter().rev().copied().collect();
        out.push(Chessboard {
            size: self.size,
            corners: rot180,
        });
        if r == c {
            // 90°: new(i, j) = old(n-1-j, i)
            let n = r;
            let mut a = Vec::with_capacity(n * n);
            let mut b = Vec::with_capacity(n * n);
            for i in 0..n {
                for j in 0..n {
                    a.push(self.corner(n - 1 - j, i));
                    b.push(self.corner(j, n - 1 - i));
                }
            }
            out.push(Chessboard {
                size: self.size,
                corners: a,
            });
            out.push(Chessboard {
                size: self.size,
                corners: b,
            });
        }
        out
    }

    /// The orientation of this board whose corners best correspond to `other`'s (the same
    /// physical board seen by the other camera of a stereo rig): the one whose
    /// displacements to `other`'s corners vary least.
    pub fn aligned_to(&self, other: &Chessboard) -> Chessboard {
        assert_eq!(self.size, other.size);
        let spread = |b: &Chessboard| {
            let n = b.corners.len() as f64;
            let d: Vec<Vector2<f64>> = b
                .corners
                .iter()
                .zip(&other.corners)
                .map(|(p, q)| p - q)
                .collect();
            let mean = d.iter().sum::<Vector2<f64>>() / n;
            d.iter().map(|v| (v - mean).norm_squared()).sum::<f64>()
        };
        self.orientations()
            .into_iter()
            .min_by(|a, b| spread(a).total_cmp(&spread(b)))
            .expect("at least one orientation")
    }
}

/// A corner candidate: position (pixels) and saddle response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub p: Vector2<f64>,
    pub score: f32,
}

/// Scale-normalised saddle response `max over σ of -σ⁴ det H_σ` (zero where not a saddle).
pub fn saddle_response(img: &ImageF32, scales: &[f64]) -> ImageF32 {
    let (w, h) = (img.width(), img.height());
    let mut out = ImageF32::new(w, h);
    for &s in scales {
        // A scale that is not positive (or not a number) leaves the image as it is.
        let b = img.gaussian_blur(s).unwrap_or_else(|_| img.clone());
        let norm = (s * s * s * s) as f32;
        for y in 1..h.saturating_sub(1) {
            let (up, row, down) = (
                &b.data()[(y - 1) * w..y * w],
                &b.data()[y * w..(y + 1) * w],
                &b.data()[(y + 1) * w..(y + 2) * w],
            );
            let o = &mut out.data_mut()[y * w..(y + 1) * w];
            for x in 1..w - 1 {
                let c = row[x];
                let ixx = row[x + 1] - 2.0 * c + row[x - 1];
                let iyy = down[x] - 2.0 * c + up[x];
                let ixy = 0.25 * (down[x + 1] - down[x - 1] - up[x + 1] + up[x - 1]);
                let r = -(ixx * iyy - ixy * ixy) * norm;
                if r > o[x] {
                    o[x] = r;
                }
            }
        }
    }
    out
}

/// Corner candidates: local maxima of the saddle response, strongest first.
pub fn find_candidates(img: &ImageF32, opts: &DetectorOptions) -> Vec<Candidate> {
    let resp = saddle_response(img, &opts.scales);
    let (w, h) = (resp.width(), resp.height());
    let max = resp.data().iter().copied().fold(0.0f32, f32::max);
    if max <= 0.0 {
        return Vec::new();
    }
    let thr = max * opts.min_response_ratio;
    let nr = 3usize;
    let margin = nr.max(3);
    let mut out = Vec::new();
    for y in margin..h.saturating_sub(margin) {
        for x in margin..w.saturating_sub(margin) {
            let v = resp.at(x, y);
            if v < thr {
                continue;
            }
            let mut is_max = true;
            'nb: for yy in y - nr..=y + nr {
                for xx in x - nr..=x + nr {
                    if (xx, yy) == (x, y) {
                        continue;
                    }
                    let u = resp.at(xx, yy);
                    // ties broken by raster order
                    if u > v || (u == v && (yy, xx) < (y, x)) {
                        is_max = false;
                        break 'nb;
                    }
                }
            }
            if !is_max {
                continue;
            }
            let fit = |a: f32, b: f32, c: f32| {
                let d = 2.0 * b - a - c;
                if d > 0.0 {
                    (0.5 * (c - a) / d).clamp(-0.5, 0.5)
                } else {
                    0.0
                }
            };
            let dx = fit(resp.at(x - 1, y), v, resp.at(x + 1, y));
            let dy = fit(resp.at(x, y - 1), v, resp.at(x, y + 1));
            out.push(Candidate {
                p: Vector2::new(x as f64 + dx as f64, y as f64 + dy as f64),
                score: v,
            });
        }
    }
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    out.truncate(opts.max_candidates);
    out
}

/// Uniform-bucket index of candidate positions for nearest-neighbour queries.
struct Index {
    cell: f64,
    nx: usize,
    ny: usize,
    buckets: Vec<Vec<usize>>,
    pts: Vec<Vector2<f64>>,
}

impl Index {
    fn new(pts: Vec<Vector2<f64>>, w: usize, h: usize, cell: f64) -> Self {
        let nx = (w as f64 / cell).ceil() as usize + 1;
        let ny = (h as f64 / cell).ceil() as usize + 1;
        let mut buckets = vec![Vec::new(); nx * ny];
        for (i, p) in pts.iter().enumerate() {
            let (bx, by) = Self::bucket_of(cell, nx, ny, p);
            buckets[by * nx + bx].push(i);
        }
        Index {
            cell,
            nx,
            ny,
            buckets,
            pts,
        }
    }
    fn bucket_of(cell: f64, nx: usize, ny: usize, p: &Vector2<f64>) -> (usize, usize) {
        let bx = (p.x / cell).floor().clamp(0.0, (nx - 1) as f64) as usize;
        let by = (p.y / cell).floor().clamp(0.0, (ny - 1) as f64) as usize;
        (bx, by)
    }
    /// The nearest point within `radius` of `q` for which `ok` holds.
    fn nearest(&self, q: &Vector2<f64>, radius: f64, ok: impl Fn(usize) -> bool) -> Option<usize> {
        let x0 = ((q.x - radius) / self.cell).floor().max(0.0) as usize;
        let y0 = ((q.y - radius) / self.cell).floor().max(0.0) as usize;
        let x1 = (((q.x + radius) / self.cell).floor().max(0.0) as usize).min(self.nx - 1);
        let y1 = (((q.y + radius) / self.cell).floor().max(0.0) as usize).min(self.ny - 1);
        let mut best = None;
        let mut bd = radius * radius;
        for by in y0..=y1 {
            for bx in x0..=x1 {
                for &i in &self.buckets[by * self.nx + bx] {
                    let d = (self.pts[i] - q).norm_squared();
                    if d <= bd && ok(i) {
                        bd = d;
                        best = Some(i);
                    }
                }
            }
        }
        best
    }
    /// The `k` nearest points to point `i` within `radius`, nearest first.
    fn knn(&self, i: usize, k: usize, radius: f64) -> Vec<usize> {
        let q = self.pts[i];
        let r = (radius / self.cell).ceil() as isize;
        let (bx, by) = Self::bucket_of(self.cell, self.nx, self.ny, &q);
        let mut v: Vec<(f64, usize)> = Vec::new();
        for yy in (by as isize - r).max(0)..=(by as isize + r).min(self.ny as isize - 1) {
            for xx in (bx as isize - r).max(0)..=(bx as isize + r).min(self.nx as isize - 1) {
                for &j in &self.buckets[yy as usize * self.nx + xx as usize] {
                    if j != i {
                        let d = (self.pts[j] - q).norm_squared();
                        if d <= radius * radius {
                            v.push((d, j));
                        }
                    }
                }
            }
        }
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v.truncate(k);
        v.into_iter().map(|(_, j)| j).collect()
    }
}

/// Whether the image around `p` looks like an X-junction at radius `r`: on a circle,
/// intensity alternates dark, bright, dark, bright (an L- or T-junction at the board's
/// outline, or an edge, gives two alternations).
pub fn is_x_junction(img: &ImageF32, p: &Vector2<f64>, r: f64) -> bool {
    const N: usize = 32;
    let mut v = [0f32; N];
    for (k, vk) in v.iter_mut().enumerate() {
        let a = k as f64 * std::f64::consts::TAU / N as f64;
        *vk = img.sample(p.x + r * a.cos(), p.y + r * a.sin());
    }
    let lo = v.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    // at least a little contrast (grey levels of 0..255)
    if hi - lo < 10.0 {
        return false;
    }
    // An X-junction is point-symmetric.
    let asym: f32 = (0..N / 2).map(|k| (v[k] - v[k + N / 2]).abs()).sum::<f32>() / (N / 2) as f32;
    if asym > 0.25 * (hi - lo) {
        return false;
    }
    let mid = 0.5 * (lo + hi);
    let band = 0.1 * (hi - lo);
    // hysteresis classification
    let mut state: Option<bool> = None;
    let mut changes = 0;
    for pass in 0..2 {
        for &x in &v {
            let s = if x > mid + band {
                Some(true)
            } else if x < mid - band {
                Some(false)
            } else {
                None
            };
            if let Some(s) = s {
                if let Some(st) = state
                    && st != s
                {
                    changes += 1;
                }
                state = Some(s);
            }
        }
        if pass == 0 {
            changes = 0; // the first pass only settles the starting state
        }
    }
    changes == 4
}

/// A grid of candidate indices, `g[r][c]`.
type Grid = Vec<Vec<usize>>;

#[derive(Clone, Copy, Debug)]
enum Side {
    Top,
    Bottom,
    Left,
    Right,
}

fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Predicts the next point after `p1, p2, p3` on a perspective-foreshortened line.
fn predict(p1: Vector2<f64>, p2: Vector2<f64>, p3: Vector2<f64>) -> Vector2<f64> {
    let v1 = p2 - p1;
    let v2 = p3 - p2;
    let ang = cross(&v1, &v2).atan2(v1.dot(&v2));
    let ratio = (v2.norm() / v1.norm().max(1e-9)).clamp(0.5, 2.0);
    let (s, c) = ang.sin_cos();
    let v3 = Vector2::new(c * v2.x - s * v2.y, s * v2.x + c * v2.y) * ratio;
    p3 + v3
}

/// The lines that end at `side`, each ordered towards that side.
fn lines_towards(g: &Grid, side: Side) -> Vec<Vec<usize>> {
    let nr = g.len();
    let nc = g[0].len();
    match side {
        Side::Right => g.clone(),
        Side::Left => g
            .iter()
            .map(|row| row.iter().rev().copied().collect())
            .collect(),
        Side::Bottom => (0..nc)
            .map(|c| (0..nr).map(|r| g[r][c]).collect())
            .collect(),
        Side::Top => (0..nc)
            .map(|c| (0..nr).rev().map(|r| g[r][c]).collect())
            .collect(),
    }
}

/// Tries to add a row or column at `side`; returns the new indices and their mean
/// normalised prediction error.
fn try_extend(
    g: &Grid,
    side: Side,
    pts: &[Vector2<f64>],
    index: &Index,
    img: &ImageF32,
) -> Option<(Vec<usize>, f64)> {
    let lines = lines_towards(g, side);
    let in_grid = |i: usize| g.iter().any(|row| row.contains(&i));
    let mut new = Vec::with_capacity(lines.len());
    let mut cost = 0.0;
    for line in &lines {
        let n = line.len();
        let p3 = pts[line[n - 1]];
        let p2 = pts[line[n - 2]];
        let pred = if n >= 3 {
            predict(pts[line[n - 3]], p2, p3)
        } else {
            2.0 * p3 - p2
        };
        let step = (p3 - p2).norm();
        let xr = (0.25 * step).max(2.5);
        let j = index.nearest(&pred, 0.35 * step, |i| {
            !in_grid(i) && !new.contains(&i) && is_x_junction(img, &pts[i], xr)
        })?;
        cost += (pts[j] - pred).norm() / step;
        new.push(j);
    }
    Some((new, cost / lines.len() as f64))
}

fn apply_extend(g: &mut Grid, side: Side, new: Vec<usize>) {
    match side {
        Side::Right => g.iter_mut().zip(new).for_each(|(row, j)| row.push(j)),
        Side::Left => g.iter_mut().zip(new).for_each(|(row, j)| row.insert(0, j)),
        Side::Bottom => g.push(new),
        Side::Top => g.insert(0, new),
    }
}

fn dims_allowed(nr: usize, nc: usize, size: BoardSize) -> bool {
    (nr <= size.rows && nc <= size.cols) || (nr <= size.cols && nc <= size.rows)
}

/// The smallest lattice cell around `seed`, as a 3x3 grid.
fn seed_grid(seed: usize, pts: &[Vector2<f64>], index: &Index, img: &ImageF32) -> Option<Grid> {
    let nb = index.knn(seed, 8, 200.0);
    let c = pts[seed];
    let mut best: Option<(f64, Grid)> = None;
    for (ia, &a) in nb.iter().enumerate() {
        for &b in &nb[ia + 1..] {
            let da = pts[a] - c;
            let db = pts[b] - c;
            let (la, lb) = (da.norm(), db.norm());
            let cosang = da.dot(&db) / (la * lb);
            if cosang.abs() > 0.85 || la / lb > 3.0 || lb / la > 3.0 {
                continue;
            }
            // The reduced basis (the two shortest independent vectors) is the board's.
            let area = la * la + lb * lb;
            if best.as_ref().is_some_and(|(ba, _)| area >= *ba) {
                continue;
            }
            // The four cells around the seed alternate dark and bright.
            let cell = |i: f64, j: f64| {
                img.sample(
                    c.x + 0.5 * (i * da.x + j * db.x),
                    c.y + 0.5 * (i * da.y + j * db.y),
                )
            };
            let (pp, mm, pm, mp) = (
                cell(1.0, 1.0),
                cell(-1.0, -1.0),
                cell(1.0, -1.0),
                cell(-1.0, 1.0),
            );
            let contrast = (pp.min(mm) - pm.max(mp)).max(pm.min(mp) - pp.max(mm));
            if contrast < 0.25 * (pp.max(mm).max(pm).max(mp) - pp.min(mm).min(pm).min(mp))
                || contrast < 5.0
            {
                continue;
            }
            let tol = 0.3 * la.min(lb);
            let xr = (0.25 * la.min(lb)).max(2.5);
            let mut g = vec![vec![0usize; 3]; 3];
            let mut used: Vec<usize> = Vec::with_capacity(9);
            let mut ok = true;
            'outer: for (r, i) in (-1i32..=1).enumerate() {
                for (col, j) in (-1i32..=1).enumerate() {
                    let q = c + db * i as f64 + da * j as f64;
                    match index.nearest(&q, tol, |k| {
                        !used.contains(&k) && is_x_junction(img, &pts[k], xr)
                    }) {
                        Some(k) => {
                            used.push(k);
                            g[r][col] = k;
                        }
                        None => {
                            ok = false;
                            break 'outer;
                        }
                    }
                }
            }
            if ok {
                best = Some((area, g));
            }
        }
    }
    best.map(|(_, g)| g)
}

/// Geiger et al.'s structure energy: the largest deviation from straightness of three
/// consecutive corners on a row or column, relative to their span.
fn structure_energy(g: &Grid, pts: &[Vector2<f64>]) -> f64 {
    let mut e: f64 = 0.0;
    let nr = g.len();
    let nc = g[0].len();
    for r in 0..nr {
        for c in 0..nc {
            if c + 2 < nc {
                let (a, b, d) = (pts[g[r][c]], pts[g[r][c + 1]], pts[g[r][c + 2]]);
                e = e.max((a + d - 2.0 * b).norm() / (d - a).norm());
            }
            if r + 2 < nr {
                let (a, b, d) = (pts[g[r][c]], pts[g[r + 1][c]], pts[g[r + 2][c]]);
                e = e.max((a + d - 2.0 * b).norm() / (d - a).norm());
            }
        }
    }
    e
}

/// Grows a grid from `seed`; `None` if no 3x3 cell starts there.
fn grow(
    seed: usize,
    pts: &[Vector2<f64>],
    index: &Index,
    size: BoardSize,
    img: &ImageF32,
) -> Option<Grid> {
    let mut g = seed_grid(seed, pts, index, img)?;
    loop {
        let nr = g.len();
        let nc = g[0].len();
        let mut best: Option<(Side, Vec<usize>, f64)> = None;
        for side in [Side::Top, Side::Bottom, Side::Left, Side::Right] {
            let (r2, c2) = match side {
                Side::Top | Side::Bottom => (nr + 1, nc),
                Side::Left | Side::Right => (nr, nc + 1),
            };
            if !dims_allowed(r2, c2, size) {
                continue;
            }
            if let Some((new, cost)) = try_extend(&g, side, pts, index, img)
                && best.as_ref().is_none_or(|b| cost < b.2)
            {
                best = Some((side, new, cost));
            }
        }
        match best {
            Some((side, new, _)) => apply_extend(&mut g, side, new),
            None => return Some(g),
        }
    }
}

/// Finds the `size` chessboard in `img`: corners in canonical order, refined to subpixel
/// accuracy (see the module documentation).
pub fn find_chessboard(
    img: &ImageF32,
    size: BoardSize,
    opts: &DetectorOptions,
) -> Result<Chessboard, DetectError> {
    if img.width() < 16 || img.height() < 16 {
        return Err(DetectError::ImageTooSmall(img.width(), img.height()));
    }
    let cands = find_candidates(img, opts);
    let pts: Vec<Vector2<f64>> = cands.iter().map(|c| c.p).collect();
    let index = Index::new(pts.clone(), img.width(), img.height(), 16.0);
    let mut tried = vec![false; pts.len()];
    let mut largest = (0usize, 0usize);
    let mut larger_board = false;
    let mut found: Option<Grid> = None;
    for seed in 0..pts.len() {
        if tried[seed] {
            continue;
        }
        let Some(g) = grow(seed, &pts, &index, size, img) else {
            continue;
        };
        for row in &g {
            for &i in row {
                tried[i] = true;
            }
        }
        let (nr, nc) = (g.len(), g[0].len());
        if nr * nc > largest.0 * largest.1 {
            largest = (nc, nr);
        }
        let full = (nr == size.rows && nc == size.cols) || (nr == size.cols && nc == size.rows);
        if !full || structure_energy(&g, &pts) > 0.15 {
            continue;
        }
        // A board larger than stated would let the grid grow further.
        let extendable = [Side::Top, Side::Bottom, Side::Left, Side::Right]
            .into_iter()
            .any(|s| try_extend(&g, s, &pts, &index, img).is_some_and(|(_, cost)| cost < 0.15));
        if extendable {
            larger_board = true;
            continue;
        }
        found = Some(g);
        break;
    }
    let Some(mut g) = found else {
        if larger_board {
            return Err(DetectError::BoardLarger { wanted: size });
        }
        return Err(DetectError::NotFound {
            wanted: size,
            found_cols: largest.0,
            found_rows: largest.1,
        });
    };
    // Rows of the board along the grid's rows.
    if g.len() != size.rows {
        g = (0..g[0].len())
            .map(|c| g.iter().map(|row| row[c]).collect())
            .collect();
    }
    let mut board = Chessboard {
        size,
        corners: g
            .iter()
            .flat_map(|row| row.iter().map(|&i| pts[i]))
            .collect(),
    };
    canonicalise(&mut board);
    if opts.refine {
        let mut spacing = f64::INFINITY;
        for r in 0..size.rows {
            for c in 0..size.cols {
                if c + 1 < size.cols {
                    spacing = spacing.min((board.corner(r, c + 1) - board.corner(r, c)).norm());
                }
                if r + 1 < size.rows {
                    spacing = spacing.min((board.corner(r + 1, c) - board.corner(r, c)).norm());
                }
            }
        }
        let mut so = opts.subpix.clone();
        so.half_window = so.half_window.min(((0.8 * spacing) as usize).max(2));
        corner_subpix(img, &mut board.corners, &so);
    }
    Ok(board)
}

/// Puts a board in canonical order: clockwise handedness, first corner nearest the
/// image's top-left.
fn canonicalise(b: &mut Chessboard) {
    let (nr, nc) = (b.size.rows, b.size.cols);
    let col_dir =
        b.corner(0, nc - 1) - b.corner(0, 0) + b.corner(nr - 1, nc - 1) - b.corner(nr - 1, 0);
    let row_dir =
        b.corner(nr - 1, 0) - b.corner(0, 0) + b.corner(nr - 1, nc - 1) - b.corner(0, nc - 1);
    if cross(&col_dir, &row_dir) < 0.0 {
        // mirror: reverse the order of the rows
        let mut c = Vec::with_capacity(b.corners.len());
        for r in (0..nr).rev() {
            c.extend_from_slice(&b.corners[r * nc..(r + 1) * nc]);
        }
        b.corners = c;
    }
    let best = b
        .orientations()
        .into_iter()
        .min_by(|x, y| {
            (x.corners[0].x + x.corners[0].y).total_cmp(&(y.corners[0].x + y.corners[0].y))
        })
        .expect("orientations");
    *b = best;
}
