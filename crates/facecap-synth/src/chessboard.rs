//! Chessboard scenes for the stereo tools: planar 9x6 boards in varied poses (for
//! calibration) and the thesis's precision target, a 7x9 chessboard of 27 mm squares
//! wrapped around a right-angle corner about 40 cm from the rig (thesis section 12.2).
//!
//! # Exact images
//! Boards are ray traced, not rasterized. Each sample's pixel position (centre of the
//! top-left pixel at (0, 0)) is *undistorted* through the camera's lens model (Newton's
//! inversion of the Brown-Conrady distortion) to a viewing ray, the ray meets the board
//! planes, and the sample takes the colour of the square it hits. A pixel is the tent-
//! weighted mean (`(1 - |dx|)(1 - |dy|)`, radius one pixel: a simple point-spread
//! function) of `2s × 2s` samples over the 2 × 2 pixel square around its centre, and of
//! `8s × 8s` samples where an edge passes. The image is thus the exact distorted
//! projection of the board under a known, point-symmetric blur, so each corner's true
//! image position is the projection of its 3D position through the same camera model.
//! (With a box filter, an edge is a one-pixel ramp whose linear reconstruction from pixel
//! samples is biased by up to 0.07 px depending on its sub-pixel phase; the tent filter's
//! two-pixel edges make sub-pixel detectors accurate to a few hundredths of a pixel; see the
//! tests.)
//!
//! # The corner target
//! The 7 × 9 squares (6 × 8 inner corners) are folded along the vertical grid line after
//! the fourth column: four columns lie on the left face, five on the right, and the
//! eight corners of that grid line lie on the edge. The edge is vertical, points at the
//! rig, and each face makes 45° with the viewing direction.

use std::path::Path;

use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;

use crate::SynthError;
use crate::camera::{Pose, StereoRig, rodrigues};
use crate::output::{write_json, write_png};
use crate::raster::{Frame, View};
use crate::scene::stereo_views;
use facecap_core::rng::Rng;

/// A rectangle of a board on a plane: `origin + u * u_axis + v * v_axis` for `u` in
/// `[u0, u1]`, `v` in `[v0, v1]` (mm, board coordinates).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoardFace {
    pub origin: [f64; 3],
    pub u_axis: [f64; 3],
    pub v_axis: [f64; 3],
    pub u_range: [f64; 2],
    pub v_range: [f64; 2],
}

/// A chessboard scene: the board's faces in the left camera frame, its pattern, and its
/// inner corners.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoardScene {
    pub name: String,
    /// `"planar"` or `"corner"`.
    pub kind: String,
    /// Squares along the board (columns) and across (rows).
    pub squares: [usize; 2],
    /// Inner corners (columns, rows), OpenCV's pattern size.
    pub inner_corners: [usize; 2],
    pub square_mm: f64,
    /// White margin around the squares (mm).
    pub margin_mm: f64,
    pub faces: Vec<BoardFace>,
    /// For planar boards: the board-to-left-camera pose (Rodrigues vector, translation
    /// mm); board coordinates (x along the columns, y along the rows, z = 0), origin at
    /// the first inner corner.
    pub board_rvec: Option<[f64; 3]>,
    pub board_tvec: Option<[f64; 3]>,
    /// Inner corners in the left camera frame (mm), row by row (OpenCV's order).
    pub corners_mm: Vec<[f64; 3]>,
}

impl BoardScene {
    /// Colour of board coordinates `(u, v)` (mm, origin at the outer corner of the
    /// squares): black or white square, white margin.
    fn shade(&self, u: f64, v: f64) -> f32 {
        let sq = self.square_mm;
        let (nu, nv) = (self.squares[0] as f64 * sq, self.squares[1] as f64 * sq);
        if u < 0.0 || v < 0.0 || u >= nu || v >= nv {
            return WHITE;
        }
        let (i, j) = ((u / sq).floor() as i64, (v / sq).floor() as i64);
        if (i + j) % 2 == 0 { BLACK } else { WHITE }
    }
}

/// Radius (pixels) of the tent point-spread function of the chessboard images.
pub const PSF_RADIUS: f64 = 1.5;

const BLACK: f32 = 0.08;
const WHITE: f32 = 0.9;
const WALL: f32 = 0.45;

/// The planar 9x6 scene for a board pose: 10 × 7 squares of `square_mm`, the board's
/// origin (first inner corner) and axes given by `pose` (board → left camera).
pub fn planar_scene(name: &str, square_mm: f64, pose: &Pose, rvec: Vector3<f64>) -> BoardScene {
    let (cols, rows) = (10usize, 7usize);
    let margin = square_mm * 0.8;
    // Board coordinates of the squares' outer corner: (-sq, -sq) from the first inner corner.
    let o = pose.transform(&Vector3::new(-square_mm, -square_mm, 0.0));
    let ux = pose.rotation * Vector3::x();
    let vy = pose.rotation * Vector3::y();
    let face = BoardFace {
        origin: o.into(),
        u_axis: ux.into(),
        v_axis: vy.into(),
        u_range: [-margin, cols as f64 * square_mm + margin],
        v_range: [-margin, rows as f64 * square_mm + margin],
    };
    let corner = |i: usize, j: usize| {
        pose.transform(&Vector3::new(
            (i - 1) as f64 * square_mm,
            (j - 1) as f64 * square_mm,
            0.0,
        ))
    };
    BoardScene {
        board_rvec: Some(rvec.into()),
        board_tvec: Some(pose.translation.into()),
        ..BoardScene::grid(
            name,
            "planar",
            [cols, rows],
            square_mm,
            margin,
            vec![face],
            corner,
        )
    }
}

/// A random planar 9x6 board (25 mm squares) 350-650 mm away, tilted up to about 35°,
/// with every inner corner at least 20 px inside both images of the unrectified and the
/// rectified Videre rigs.
pub fn random_planar_scene(rng: &mut Rng, name: &str) -> BoardScene {
    let sq = 25.0;
    let rigs = [
        crate::rig::videre_rectified(),
        crate::rig::videre_unrectified(),
    ];
    let mut last = None;
    for _ in 0..200 {
        let rvec = Vector3::new(
            rng.range(-0.6, 0.6),
            rng.range(-0.6, 0.6),
            rng.range(-0.35, 0.35),
        );
        let r = rodrigues(rvec);
        let dist = rng.range(350.0, 650.0);
        let centre = Vector3::new(rng.range(-60.0, 120.0), rng.range(-50.0, 50.0), dist);
        // Place the board's centre (4 squares, 2.5 squares from the first inner corner).
        let t = centre - r * Vector3::new(4.0 * sq, 2.5 * sq, 0.0);
        let pose = Pose {
            rotation: r,
            translation: t,
        };
        let s = planar_scene(name, sq, &pose, rvec);
        last = Some(s.clone());
        if rigs.iter().all(|rig| corners_inside(&s, rig, 20.0)) {
            return s;
        }
    }
    // Fall back to the last try (never reached in practice with these ranges).
    last.unwrap_or_else(|| planar_scene(name, sq, &Pose::identity(), Vector3::zeros()))
}

fn corners_inside(s: &BoardScene, rig: &StereoRig, margin: f64) -> bool {
    let (w, h) = (rig.image_size.width as f64, rig.image_size.height as f64);
    stereo_views(rig).iter().all(|v| {
        s.corners_mm.iter().all(
            |c| match v.camera.project(&v.pose.transform(&Vector3::from(*c))) {
                Some(p) => p.x > margin && p.y > margin && p.x < w - margin && p.y < h - margin,
                None => false,
            },
        )
    })
}

/// The right-angle corner target: 7 rows × 9 columns of 27 mm squares folded along the
/// grid line after column 4, the edge vertical at 400 mm in front of the middle of the
/// baseline.
pub fn corner_target_scene(name: &str) -> BoardScene {
    let sq = 27.0;
    let (cols, rows) = (9usize, 7usize);
    let fold = 4.0 * sq;
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    let edge_top = Vector3::new(crate::rig::VIDERE_BASELINE_MM * 0.5, -3.5 * sq, 400.0);
    let da = Vector3::new(-s2, 0.0, s2); // from the edge along the left face (board u decreasing)
    let db = Vector3::new(s2, 0.0, s2);
    let margin = sq * 0.6;
    // Left face: u in [-margin, fold], point = edge + da * (fold - u) + v * y.
    let left = BoardFace {
        origin: (edge_top + da * fold).into(),
        u_axis: (-da).into(),
        v_axis: Vector3::y().into(),
        u_range: [-margin, fold],
        v_range: [-margin, rows as f64 * sq + margin],
    };
    // Right face: point = edge + db * (u - fold) + v * y.
    let right = BoardFace {
        origin: (edge_top - db * fold).into(),
        u_axis: db.into(),
        v_axis: Vector3::y().into(),
        u_range: [fold, cols as f64 * sq + margin],
        v_range: [-margin, rows as f64 * sq + margin],
    };
    let corner = |i: usize, j: usize| {
        let u = i as f64 * sq;
        let v = j as f64 * sq;
        if u <= fold {
            edge_top + da * (fold - u) + Vector3::y() * v
        } else {
            edge_top + db * (u - fold) + Vector3::y() * v
        }
    };
    BoardScene::grid(
        name,
        "corner",
        [cols, rows],
        sq,
        margin,
        vec![left, right],
        corner,
    )
}

impl BoardScene {
    /// A board of `squares` (columns, rows) squares of `square_mm` with a `margin_mm` margin,
    /// whose inner corner `(i, j)` (from 1, row by row) lies at `corner(i, j)`; no board
    /// pose.
    fn grid(
        name: &str,
        kind: &str,
        squares: [usize; 2],
        square_mm: f64,
        margin_mm: f64,
        faces: Vec<BoardFace>,
        corner: impl Fn(usize, usize) -> Vector3<f64>,
    ) -> BoardScene {
        let [cols, rows] = squares;
        let mut corners = Vec::new();
        for j in 1..rows {
            for i in 1..cols {
                let p = corner(i, j);
                corners.push([p.x, p.y, p.z]);
            }
        }
        BoardScene {
            name: name.into(),
            kind: kind.into(),
            squares,
            inner_corners: [cols - 1, rows - 1],
            square_mm,
            margin_mm,
            faces,
            board_rvec: None,
            board_tvec: None,
            corners_mm: corners,
        }
    }
}

/// A board face prepared for ray casting: origin, u and v axes, normal, extents.
type FaceFrame = (
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
    BoardFace,
);

/// Ray traces a board scene in one view: tent-filtered pixels from `2s × 2s` samples, and
/// `8s × 8s` where an edge passes (grey values; see the module docs).
pub fn render_board(scene: &BoardScene, view: &View, s: u32) -> Frame {
    let s = s.max(1) as usize;
    let (w, h) = (view.width as usize, view.height as usize);
    let rt = view.pose.rotation.transpose();
    let origin = -(rt * view.pose.translation);
    let faces: Vec<FaceFrame> = scene
        .faces
        .iter()
        .map(|f| {
            let (o, u, v) = (
                Vector3::from(f.origin),
                Vector3::from(f.u_axis),
                Vector3::from(f.v_axis),
            );
            (o, u, v, u.cross(&v), *f)
        })
        .collect();
    // Pixels outside the board's image (bounding box of a grid of board points, plus the
    // filter's reach) see only the wall.
    let mut bb = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for (o, u, v, _, f) in &faces {
        for a in 0..=8 {
            for b in 0..=8 {
                let bu = f.u_range[0] + (f.u_range[1] - f.u_range[0]) * a as f64 / 8.0;
                let bv = f.v_range[0] + (f.v_range[1] - f.v_range[0]) * b as f64 / 8.0;
                let p = o + u * bu + v * bv;
                if let Some(q) = view.camera.project(&view.pose.transform(&p)) {
                    bb = [
                        bb[0].min(q.x),
                        bb[1].min(q.y),
                        bb[2].max(q.x),
                        bb[3].max(q.y),
                    ];
                } else {
                    bb = [
                        f64::NEG_INFINITY,
                        f64::NEG_INFINITY,
                        f64::INFINITY,
                        f64::INFINITY,
                    ];
                }
            }
        }
    }
    let reach = PSF_RADIUS + 4.0;
    let inside = |px: usize, py: usize| {
        let (x, y) = (px as f64, py as f64);
        x >= bb[0] - reach && x <= bb[2] + reach && y >= bb[1] - reach && y <= bb[3] + reach
    };
    let mut rgb = vec![[0.0f32; 3]; w * h];
    let mut depth = vec![f32::INFINITY; w * h];
    rgb.par_chunks_mut(w)
        .zip(depth.par_chunks_mut(w))
        .enumerate()
        .for_each(|(py, (row, drow))| {
            for px in 0..w {
                if !inside(px, py) {
                    row[px] = [WALL; 3];
                    continue;
                }
                let sample = |x: f64, y: f64| -> (f32, f64) {
                    let n = view.camera.undistort_point(Vector2::new(x, y));
                    let d = rt * Vector3::new(n.x, n.y, 1.0);
                    let mut best: Option<(f64, f32)> = None;
                    for (o, u, v, nrm, f) in &faces {
                        let den = nrm.dot(&d);
                        if den.abs() < 1e-12 {
                            continue;
                        }
                        let t = nrm.dot(&(o - origin)) / den;
                        if t <= 0.0 {
                            continue;
                        }
                        let p = origin + d * t - o;
                        let (bu, bv) = (p.dot(u), p.dot(v));
                        if bu < f.u_range[0]
                            || bu > f.u_range[1]
                            || bv < f.v_range[0]
                            || bv > f.v_range[1]
                        {
                            continue;
                        }
                        if best.is_none_or(|b| t < b.0) {
                            best = Some((t, scene.shade(bu, bv)));
                        }
                    }
                    match best {
                        Some((t, c)) => (c, t),
                        None => (WALL, f64::INFINITY),
                    }
                };
                // Tent-filtered pixel: samples on an n x n grid over the 2 x 2 pixel square
                // around the pixel centre, weighted (1 - |dx|)(1 - |dy|); one extra ring of
                // samples (weight 0) joins the uniformity test.
                let grid = |n: usize, ext: usize| -> (f32, f32, f32, f64) {
                    let (mut acc, mut wsum, mut lo, mut hi, mut near) =
                        (0.0f64, 0.0f64, f32::MAX, f32::MIN, f64::INFINITY);
                    let e = ext as i64;
                    for j in -e..n as i64 + e {
                        for i in -e..n as i64 + e {
                            let dx = PSF_RADIUS * (-1.0 + (i as f64 + 0.5) * 2.0 / n as f64);
                            let dy = PSF_RADIUS * (-1.0 + (j as f64 + 0.5) * 2.0 / n as f64);
                            let (c, t) = sample(px as f64 + dx, py as f64 + dy);
                            lo = lo.min(c);
                            hi = hi.max(c);
                            let w = (1.0 - dx.abs() / PSF_RADIUS).max(0.0)
                                * (1.0 - dy.abs() / PSF_RADIUS).max(0.0);
                            if w > 0.0 {
                                acc += w * c as f64;
                                wsum += w;
                                if dx.abs() <= 0.5 && dy.abs() <= 0.5 {
                                    near = near.min(t);
                                }
                            }
                        }
                    }
                    ((acc / wsum) as f32, lo, hi, near)
                };
                // Adaptive: where the samples are not all of one colour an edge passes (a
                // straight edge through the footprint always separates two of them), and the
                // footprint is sampled again 4x finer per axis.
                let (mut g, lo, hi, near) = grid(2 * s, 1);
                if hi > lo {
                    g = grid(8 * s, 0).0;
                }
                row[px] = [g, g, g];
                if near.is_finite() {
                    drow[px] = near as f32;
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

/// The pixel positions of a scene's inner corners in a view (through the lens).
pub fn corner_pixels(scene: &BoardScene, view: &View) -> Vec<[f64; 2]> {
    scene
        .corners_mm
        .iter()
        .map(|c| {
            match view
                .camera
                .project(&view.pose.transform(&Vector3::from(*c)))
            {
                Some(p) => [p.x, p.y],
                None => [f64::NAN, f64::NAN],
            }
        })
        .collect()
}

/// The ground-truth file of a chessboard pair (`*.gt.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoardTruthFile {
    pub format: String,
    pub conventions: String,
    pub scene: BoardScene,
    pub images: Vec<String>,
    /// Inner corners per view, pixels (OpenCV's order: row by row).
    pub corners_px: Vec<Vec<[f64; 2]>>,
}

/// Renders a scene with a stereo rig and writes `NAME.left.png`, `NAME.right.png` and
/// `NAME.gt.json` into `out/chessboards`.
pub fn write_scene(
    out: &Path,
    scene: &BoardScene,
    rig: &StereoRig,
    s: u32,
) -> Result<(), SynthError> {
    let base = out.join("chessboards");
    let views = stereo_views(rig);
    let mut images = Vec::new();
    let mut px = Vec::new();
    for (v, side) in views.iter().zip(["left", "right"]) {
        let f = render_board(scene, v, s);
        let name = format!("{}.{side}.png", scene.name);
        write_png(&base.join(&name), &f, false)?;
        images.push(name);
        px.push(corner_pixels(scene, v));
    }
    write_json(
        &base.join(format!("{}.gt.json", scene.name)),
        &BoardTruthFile {
            format: "facecap-synth chessboard ground truth 1".into(),
            conventions: "mm in the left camera frame; pixels through the lens, centre of the top-left pixel at (0, 0); corners row by row as OpenCV's findChessboardCorners".into(),
            scene: scene.clone(),
            images,
            corners_px: px,
        },
    )
}

/// Sub-pixel saddle-point refinement of a chessboard corner (the gradient-orthogonality
/// iteration of OpenCV's `cornerSubPix`): every gradient in a window around the corner is
/// orthogonal to the vector from the corner to its pixel. Grey image as `f32` rows;
/// returns the refined position, or `None` when the window leaves the image or the system
/// is singular.
pub fn refine_corner(
    img: &[f32],
    width: usize,
    height: usize,
    start: Vector2<f64>,
    half_window: i64,
    iterations: usize,
) -> Option<Vector2<f64>> {
    let at = |x: i64, y: i64| -> f64 { img[y as usize * width + x as usize] as f64 };
    let mut q = start;
    for _ in 0..iterations {
        let (cx, cy) = (q.x.round() as i64, q.y.round() as i64);
        if cx - half_window - 1 < 0
            || cy - half_window - 1 < 0
            || cx + half_window + 1 >= width as i64
            || cy + half_window + 1 >= height as i64
        {
            return None;
        }
        let mut a = nalgebra::Matrix2::<f64>::zeros();
        let mut b = Vector2::<f64>::zeros();
        for y in cy - half_window..=cy + half_window {
            for x in cx - half_window..=cx + half_window {
                let gx = (at(x + 1, y) - at(x - 1, y)) * 0.5;
                let gy = (at(x, y + 1) - at(x, y - 1)) * 0.5;
                let dx = x as f64 - q.x;
                let dy = y as f64 - q.y;
                let wgt =
                    libm::exp(-(dx * dx + dy * dy) / (half_window as f64 * half_window as f64));
                let g = Vector2::new(gx, gy);
                let ggt = g * g.transpose() * wgt;
                a += ggt;
                b += ggt * Vector2::new(x as f64, y as f64);
            }
        }
        let next = a.try_inverse()? * b;
        let step = (next - q).norm();
        q = next;
        if step < 1e-4 {
            break;
        }
    }
    Some(q)
}

/// Sub-pixel chessboard corner by point symmetry: a chessboard corner's neighbourhood is
/// point-symmetric about the corner (`I(q + d) = I(q - d)`), and stays so under the local
/// affine map of perspective and lens and under the pixel's box filter, so minimising
/// `Σ w(d) (I(q + d) - I(q - d))²` over `q` (Gauss-Newton, bilinear interpolation) finds the
/// corner without the bias that gradient-based refinement has on blurred corners.
pub fn refine_corner_symmetric(
    img: &[f32],
    width: usize,
    height: usize,
    start: Vector2<f64>,
    half_window: i64,
    iterations: usize,
) -> Option<Vector2<f64>> {
    let bil = |x: f64, y: f64| -> Option<(f64, f64, f64)> {
        let (x0, y0) = (x.floor(), y.floor());
        if x0 < 0.0 || y0 < 0.0 || x0 as usize + 1 >= width || y0 as usize + 1 >= height {
            return None;
        }
        let (ix, iy) = (x0 as usize, y0 as usize);
        let (tx, ty) = (x - x0, y - y0);
        let a = img[iy * width + ix] as f64;
        let b = img[iy * width + ix + 1] as f64;
        let c = img[(iy + 1) * width + ix] as f64;
        let d = img[(iy + 1) * width + ix + 1] as f64;
        let v =
            a * (1.0 - tx) * (1.0 - ty) + b * tx * (1.0 - ty) + c * (1.0 - tx) * ty + d * tx * ty;
        let gx = (b - a) * (1.0 - ty) + (d - c) * ty;
        let gy = (c - a) * (1.0 - tx) + (d - b) * tx;
        Some((v, gx, gy))
    };
    let mut q = start;
    let h = half_window;
    let sigma2 = (h as f64 * 0.6).powi(2);
    for _ in 0..iterations {
        let mut jtj = nalgebra::Matrix2::<f64>::zeros();
        let mut jtr = Vector2::<f64>::zeros();
        for dy in 0..=h {
            for dx in -h..=h {
                if dy == 0 && dx <= 0 {
                    continue;
                }
                let (fx, fy) = (dx as f64, dy as f64);
                let w = libm::exp(-(fx * fx + fy * fy) / (2.0 * sigma2));
                let (a, agx, agy) = bil(q.x + fx, q.y + fy)?;
                let (b, bgx, bgy) = bil(q.x - fx, q.y - fy)?;
                let r = a - b;
                let j = Vector2::new(agx - bgx, agy - bgy);
                jtj += j * j.transpose() * w;
                jtr += j * (r * w);
            }
        }
        let step = jtj.try_inverse()? * jtr;
        let step = if step.norm() > 1.0 {
            step / step.norm()
        } else {
            step
        };
        q -= step;
        if step.norm() < 1e-6 {
            break;
        }
    }
    Some(q)
}
