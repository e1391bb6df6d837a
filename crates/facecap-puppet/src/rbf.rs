//! A radial-basis-function deformer: the displacement field through the landmark vertices
//! that is smoothest in the sense of a polyharmonic spline.
//!
//! The displacement of a point `x` is
//! `d(x) = Σ_i w_i φ(r(x, x_i)) + A x + b`,
//! with the polyharmonic kernel `φ(r) = r` (the biharmonic spline of 3D; `r³` and the
//! thin-plate `r² log r` are options), an affine part `A x + b`, and the conditions
//! `Σ w_i = 0`, `Σ w_i x_iᵀ = 0` which make the system
//! `[Φ P; Pᵀ 0] [w; a] = [δ; 0]` (with `Φ_ij = φ(r(x_i, x_j))`, `P_i = [1 x_iᵀ]`) square.
//! See e.g. Carr et al., "Reconstruction and representation of 3D objects with radial
//! basis functions", SIGGRAPH 2001, and Botsch and Kobbelt, "Real-time shape editing using
//! radial basis functions", Eurographics 2005, for RBF deformation of meshes.
//!
//! The solution is linear in the landmark displacements `δ`, so it is solved once at bind
//! time for unit displacements: each vertex gets a row of coefficients `c_v` with
//! `d(v) = Σ_i c_vi δ_i`. A frame then costs one dot product per vertex and coordinate. The
//! interpolation is exact at the landmark vertices (`c` is the unit row there). Without the
//! static centres and pruning below, affine motions of the landmarks are reproduced
//! exactly everywhere (`Σ_i c_vi = 1`, `Σ_i c_vi x_i = v`).
//!
//! Three additions make it work on a face (each chosen by the ICT blendshape comparison,
//! see the crate docs):
//!
//! * **Static centres.** Vertices far from every landmark (more than
//!   [`RbfOptions::static_radius`] times the landmarks' bounding-box diagonal: the skull,
//!   the neck, the ears) do not move with expressions. A farthest-point sample of them
//!   joins the centres with displacement zero, so that the affine part cannot swing the
//!   back of the head.
//! * **Mouth split.** With [`RbfOptions::lip_split`] (and a [`LipSplit`]) two splines are
//!   solved, one without the lower lip's landmarks and one without the upper lip's: the
//!   upper lip follows the first, the lower lip the second, other vertices a blend by
//!   their edge distances to the two lips. This also keeps the coincident inner-lip
//!   landmarks of a closed mouth out of one system (which would be singular).
//! * **Pruning.** Coefficients below [`RbfOptions::prune`] are dropped (the row sum kept),
//!   leaving a few per vertex on the ICT mesh (68 landmarks), so a frame costs little more than the
//!   Shepard weights' 4.
//!
//! Distances are Euclidean by default. [`RbfMetric::Surface`] measures them along mesh
//! edges instead (parts not connected to the landmarks fall back on Euclidean distance);
//! on the ICT mesh it was clearly worse (the edge-path metric is not a Euclidean distance,
//! so the kernel matrix loses conditional positive definiteness and the spline
//! oscillates), which is why the lips are kept apart by the split instead.
//!
//! With [`RbfOptions::max_landmarks`] each vertex keeps only its largest coefficients, which
//! are then corrected by the least-norm change that restores `Σ c = 1` and `Σ c x_i = v`,
//! so that the truncated deformer still reproduces affine motion exactly (without static
//! centres). This option is experimental: with static centres or the mouth split it can
//! overshoot badly; pruning is the robust way to make frames cheap.

use crate::PuppetError;
use crate::weights::{IdwWeights, LipSide, LipSplit, add_weighted};
use facecap_mesh::Adjacency;
use nalgebra::{DMatrix, Matrix4, Vector3, Vector4};

/// The radial kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RbfKernel {
    /// `φ(r) = r` (biharmonic spline in 3D).
    #[default]
    Linear,
    /// `φ(r) = r³` (triharmonic).
    Cubic,
    /// `φ(r) = r² log r` (thin-plate spline).
    ThinPlate,
}

impl RbfKernel {
    /// The kernel's value at distance `r >= 0`.
    pub fn eval(self, r: f64) -> f64 {
        match self {
            RbfKernel::Linear => r,
            RbfKernel::Cubic => r * r * r,
            RbfKernel::ThinPlate => {
                if r > 0.0 {
                    r * r * r.ln()
                } else {
                    0.0
                }
            }
        }
    }
}

/// How distances between vertices and landmarks are measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RbfMetric {
    /// Shortest paths along mesh edges (an approximation of geodesic distance).
    Surface,
    /// Straight-line distance (the default).
    #[default]
    Euclidean,
}

facecap_core::with_defaults! {
    /// Options of the RBF deformer.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct RbfOptions {
        /// The kernel.
        pub kernel: RbfKernel = RbfKernel::Linear,
        /// The distance.
        pub metric: RbfMetric = RbfMetric::Euclidean,
        /// Keep at most this many coefficients per vertex (affine-corrected), for speed.
        /// `None` keeps all.
        pub max_landmarks: Option<usize> = None,
        /// Static region: vertices farther than this fraction of the landmarks' bounding-box
        /// diagonal from every landmark vertex (back of the head, neck) are candidates for
        /// zero-displacement centres. `None`: no static centres (pure landmark interpolation,
        /// which then reproduces any affine motion exactly).
        pub static_radius: Option<f64> = Some(0.3),
        /// How many static centres to place (farthest-point sampling over the static region).
        pub static_centres: usize = 64,
        /// Drop coefficients whose magnitude is below this (they move a vertex by less than
        /// this fraction of a landmark's translation), handing their sum to the others;
        /// `0` keeps the dense rows. Pruned rows are stored sparsely, which makes a frame
        /// several times cheaper.
        pub prune: f32 = 5e-2,
        /// Apply the mouth split (when the puppet has one): separate splines for the two lips
        /// (see the module docs).
        pub lip_split: bool = true,
    }
}

/// Bound RBF coefficients.
#[derive(Debug, Clone, PartialEq)]
pub enum RbfCoefficients {
    /// `n` coefficients per vertex, row-major, padded to a multiple of 8 with zeros.
    Dense {
        /// Number of landmarks.
        n: usize,
        /// Row stride (n rounded up to 8).
        stride: usize,
        /// Coefficients.
        rows: Vec<f32>,
    },
    /// The largest coefficients of each vertex, affine-corrected.
    Sparse(IdwWeights),
    /// Coefficients above the prune threshold, compressed rows.
    Pruned {
        /// Row offsets (`vertex_count + 1`).
        offsets: Vec<u32>,
        /// Landmark of each kept coefficient.
        landmarks: Vec<u16>,
        /// Kept coefficients.
        weights: Vec<f32>,
    },
}

/// The RBF deformer bound to a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfDeformer {
    /// Options used at bind time.
    pub options: RbfOptions,
    /// The metric actually used (Euclidean if the landmarks are not connected by edges).
    pub metric_used: RbfMetric,
    /// Per-vertex coefficients.
    pub coefficients: RbfCoefficients,
}

impl RbfDeformer {
    /// Solves the RBF system for the landmark vertices `landmark_vertices` of a mesh with
    /// `positions` and edge graph `adjacency`.
    pub fn bind(
        positions: &[Vector3<f64>],
        adjacency: &Adjacency,
        landmark_vertices: &[u32],
        split: Option<&LipSplit>,
        options: RbfOptions,
    ) -> Result<RbfDeformer, PuppetError> {
        let n = landmark_vertices.len();
        let nv = positions.len();
        if n < 4 {
            return Err(PuppetError::Invalid(format!(
                "the RBF deformer needs at least 4 landmarks, got {n}"
            )));
        }
        if let Some(&v) = landmark_vertices.iter().find(|&&v| v as usize >= nv) {
            return Err(PuppetError::Invalid(format!(
                "landmark vertex {v} is out of range ({nv} vertices)"
            )));
        }
        let lm_pos: Vec<Vector3<f64>> = landmark_vertices
            .iter()
            .map(|&v| positions[v as usize])
            .collect();
        // Centres: the landmark vertices, then the static centres.
        let mut centres: Vec<u32> = landmark_vertices.to_vec();
        if let Some(frac) = options.static_radius {
            centres.extend(static_centres(
                positions,
                adjacency,
                landmark_vertices,
                &lm_pos,
                frac,
                options.static_centres,
                options.metric,
            ));
        }
        let anchors: Vec<Vector3<f64>> = centres.iter().map(|&v| positions[v as usize]).collect();
        let nc = centres.len();
        // Conditioning: centre and scale coordinates for the affine part.
        let centre = lm_pos.iter().sum::<Vector3<f64>>() / n as f64;
        let scale = lm_pos
            .iter()
            .map(|a| (a - centre).norm())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let norm = |p: &Vector3<f64>| (p - centre) / scale;

        // Distances from every landmark to every vertex.
        let mut metric_used = options.metric;
        let surface: Option<Vec<Vec<f64>>> = match options.metric {
            RbfMetric::Euclidean => None,
            RbfMetric::Surface => {
                let d: Vec<Vec<f64>> = centres
                    .iter()
                    .map(|&a| adjacency.edge_path_distances(positions, &[a], None))
                    .collect();
                let connected = d
                    .iter()
                    .all(|row| centres.iter().all(|&b| row[b as usize].is_finite()));
                if connected {
                    Some(d)
                } else {
                    metric_used = RbfMetric::Euclidean;
                    None
                }
            }
        };
        let kernel = options.kernel;
        // Distances scaled like the coordinates (kernels are scale-covariant up to the
        // affine part for r and r³; scaling keeps the system well conditioned).
        let dist = |i: usize, v: usize| -> f64 {
            match &surface {
                Some(d) if d[i][v].is_finite() => d[i][v] / scale,
                _ => (positions[v] - anchors[i]).norm() / scale,
            }
        };
        let all_reached = |v: usize| {
            surface
                .as_ref()
                .is_none_or(|d| d.iter().all(|r| r[v].is_finite()))
        };

        let stride = n.div_ceil(8) * 8;
        // Solves the spline through the landmarks `active` (and the static centres) and
        // returns its coefficient rows (columns of inactive landmarks stay zero).
        let solve = |active: &[usize]| -> Result<Vec<f32>, PuppetError> {
            let cidx: Vec<usize> = active.iter().copied().chain(n..nc).collect();
            let k = cidx.len();
            let m = k + 4;
            let mut sys = DMatrix::<f64>::zeros(m, m);
            for (a, &i) in cidx.iter().enumerate() {
                for (b, &j) in cidx.iter().enumerate() {
                    let r = 0.5 * (dist(i, centres[j] as usize) + dist(j, centres[i] as usize));
                    sys[(a, b)] = kernel.eval(r);
                }
                let p = norm(&anchors[i]);
                let row = [1.0, p.x, p.y, p.z];
                for q in 0..4 {
                    sys[(a, k + q)] = row[q];
                    sys[(k + q, a)] = row[q];
                }
            }
            let inv = sys.try_inverse().ok_or_else(|| {
                PuppetError::Invalid(
                    "the RBF system is singular (landmarks repeated or coplanar; on a closed \
                     mouth, give a scheme with lip groups so that the lips are solved apart)"
                        .into(),
                )
            })?;
            if !inv.iter().all(|x| x.is_finite()) {
                return Err(PuppetError::Invalid(
                    "the RBF system is numerically singular".into(),
                ));
            }
            // Only the landmark columns: static centres always have zero displacement.
            let na = active.len();
            let b = inv.columns(0, na).into_owned(); // (k+4) x na
            let mut dense = vec![0f32; nv * stride];
            const BLOCK: usize = 2048;
            let mut start = 0;
            while start < nv {
                let end = (start + BLOCK).min(nv);
                let mut q = DMatrix::<f64>::zeros(end - start, m);
                for (r, pos) in positions[start..end].iter().enumerate() {
                    let v = start + r;
                    let reached = all_reached(v);
                    for (a, &i) in cidx.iter().enumerate() {
                        let d = if reached {
                            dist(i, v)
                        } else {
                            (pos - anchors[i]).norm() / scale
                        };
                        q[(r, a)] = kernel.eval(d);
                    }
                    let p = norm(pos);
                    q[(r, k)] = 1.0;
                    q[(r, k + 1)] = p.x;
                    q[(r, k + 2)] = p.y;
                    q[(r, k + 3)] = p.z;
                }
                let c = q * &b;
                for (r, row) in dense[start * stride..end * stride]
                    .chunks_exact_mut(stride)
                    .enumerate()
                {
                    for (a, &i) in active.iter().enumerate() {
                        row[i] = c[(r, a)] as f32;
                    }
                }
                start = end;
            }
            Ok(dense)
        };
        let all: Vec<usize> = (0..n).collect();
        let mut dense = match (options.lip_split, split) {
            (true, Some(split)) if split.side.len() == nv => combine_lips(
                positions,
                adjacency,
                landmark_vertices,
                split,
                stride,
                &solve,
            )?,
            _ => solve(&all)?,
        };
        // Exactly the unit row at the landmark vertices, zero at the static centres.
        for (i, &a) in landmark_vertices.iter().enumerate() {
            let row = &mut dense[a as usize * stride..a as usize * stride + stride];
            row.fill(0.0);
            row[i] = 1.0;
        }
        for &a in &centres[n..] {
            dense[a as usize * stride..a as usize * stride + stride].fill(0.0);
        }
        let coefficients = match options.max_landmarks {
            Some(k) if k < n => {
                if k < 4 {
                    return Err(PuppetError::Invalid(format!(
                        "max_landmarks must be at least 4 (the affine correction needs 4), got {k}"
                    )));
                }
                RbfCoefficients::Sparse(truncate(
                    &dense, stride, n, k, positions, &lm_pos, centre, scale,
                ))
            }
            _ if options.prune > 0.0 && n <= u16::MAX as usize => {
                let mut offsets = Vec::with_capacity(nv + 1);
                let mut landmarks = Vec::new();
                let mut weights = Vec::new();
                offsets.push(0u32);
                for row in dense.chunks_exact(stride) {
                    let start = weights.len();
                    let full: f64 = row[..n].iter().map(|&c| c as f64).sum();
                    for (i, &c) in row[..n].iter().enumerate() {
                        if c.abs() >= options.prune {
                            landmarks.push(i as u16);
                            weights.push(c);
                        }
                    }
                    // Keep the row sum (the share of a common translation the vertex
                    // follows): hand the dropped sum to the kept coefficients in proportion
                    // to their magnitude (bounded: the dropped sum is small).
                    let kept: f64 = weights[start..].iter().map(|&c| c as f64).sum();
                    let mag: f64 = weights[start..].iter().map(|&c| c.abs() as f64).sum();
                    if mag > 0.0 {
                        let dropped = full - kept;
                        weights[start..]
                            .iter_mut()
                            .for_each(|c| *c += (dropped * c.abs() as f64 / mag) as f32);
                    }
                    offsets.push(weights.len() as u32);
                }
                RbfCoefficients::Pruned {
                    offsets,
                    landmarks,
                    weights,
                }
            }
            _ => RbfCoefficients::Dense {
                n,
                stride,
                rows: dense,
            },
        };
        Ok(RbfDeformer {
            options,
            metric_used,
            coefficients,
        })
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        match &self.coefficients {
            RbfCoefficients::Dense { stride, rows, .. } => rows.len() / (*stride).max(1),
            RbfCoefficients::Sparse(w) => w.vertex_count(),
            RbfCoefficients::Pruned { offsets, .. } => offsets.len().saturating_sub(1),
        }
    }

    /// Number of stored coefficients (the per-frame work).
    pub fn stored_coefficients(&self) -> usize {
        match &self.coefficients {
            RbfCoefficients::Dense { rows, .. } => rows.len(),
            RbfCoefficients::Sparse(w) => w.weights.len(),
            RbfCoefficients::Pruned { weights, .. } => weights.len(),
        }
    }

    /// The coefficient of landmark `l` for vertex `v`.
    pub fn coefficient(&self, v: usize, l: usize) -> f32 {
        match &self.coefficients {
            RbfCoefficients::Dense { stride, rows, .. } => rows[v * stride + l],
            RbfCoefficients::Sparse(w) => w.weight(v, l),
            RbfCoefficients::Pruned {
                offsets,
                landmarks,
                weights,
            } => {
                let (a, b) = (offsets[v] as usize, offsets[v + 1] as usize);
                landmarks[a..b]
                    .iter()
                    .zip(&weights[a..b])
                    .filter(|(x, _)| **x as usize == l)
                    .map(|(_, w)| *w)
                    .sum()
            }
        }
    }

    /// Adds the interpolated displacement of the landmark translations to `out`.
    pub fn displace(&self, translations: &[Vector3<f32>], out: &mut [Vector3<f32>]) {
        match &self.coefficients {
            RbfCoefficients::Sparse(w) => w.displace(translations, out),
            RbfCoefficients::Pruned {
                offsets,
                landmarks,
                weights,
            } => {
                let t4: Vec<[f32; 4]> = translations.iter().map(|t| [t.x, t.y, t.z, 0.0]).collect();
                for (o, w) in out.iter_mut().zip(offsets.windows(2)) {
                    let (a, b) = (w[0] as usize, w[1] as usize);
                    let terms = landmarks[a..b].iter().map(|&l| l as usize);
                    add_weighted(o, &t4, terms.zip(weights[a..b].iter().copied()));
                }
            }
            RbfCoefficients::Dense { n, stride, rows } => {
                let mut tx = vec![0f32; *stride];
                let mut ty = vec![0f32; *stride];
                let mut tz = vec![0f32; *stride];
                for (i, t) in translations.iter().take(*n).enumerate() {
                    tx[i] = t.x;
                    ty[i] = t.y;
                    tz[i] = t.z;
                }
                for (o, row) in out.iter_mut().zip(rows.chunks_exact(*stride)) {
                    let mut ax = [0f32; 8];
                    let mut ay = [0f32; 8];
                    let mut az = [0f32; 8];
                    for (((r, x), y), z) in row
                        .chunks_exact(8)
                        .zip(tx.chunks_exact(8))
                        .zip(ty.chunks_exact(8))
                        .zip(tz.chunks_exact(8))
                    {
                        for l in 0..8 {
                            ax[l] += r[l] * x[l];
                            ay[l] += r[l] * y[l];
                            az[l] += r[l] * z[l];
                        }
                    }
                    o.x += ax.iter().sum::<f32>();
                    o.y += ay.iter().sum::<f32>();
                    o.z += az.iter().sum::<f32>();
                }
            }
        }
    }
}

/// Keeps the `k` largest coefficients of each row and restores affine reproduction by the
/// least-norm correction `c' = c + Aᵀ (A Aᵀ)⁻¹ (b − A c)` with `A = [1; x_i]` (4 x k) and
/// `b = [1; v]`.
#[allow(clippy::too_many_arguments)]
fn truncate(
    dense: &[f32],
    stride: usize,
    n: usize,
    k: usize,
    positions: &[Vector3<f64>],
    anchors: &[Vector3<f64>],
    centre: Vector3<f64>,
    scale: f64,
) -> IdwWeights {
    let nv = positions.len();
    let mut landmarks = Vec::with_capacity(nv * k);
    let mut weights = Vec::with_capacity(nv * k);
    let mut order: Vec<usize> = (0..n).collect();
    let an: Vec<Vector4<f64>> = anchors
        .iter()
        .map(|a| {
            let p = (a - centre) / scale;
            Vector4::new(1.0, p.x, p.y, p.z)
        })
        .collect();
    for (v, pos) in positions.iter().enumerate() {
        let row = &dense[v * stride..v * stride + n];
        order.sort_unstable_by(|&a, &b| row[b].abs().total_cmp(&row[a].abs()).then(a.cmp(&b)));
        let sel = &order[..k];
        let mut c: Vec<f64> = sel.iter().map(|&i| row[i] as f64).collect();
        let p = (pos - centre) / scale;
        let target = Vector4::new(1.0, p.x, p.y, p.z);
        let mut ac = Vector4::zeros();
        let mut aat = Matrix4::zeros();
        for (j, &i) in sel.iter().enumerate() {
            ac += an[i] * c[j];
            aat += an[i] * an[i].transpose();
        }
        if let Some(inv) = aat.try_inverse() {
            let lambda = inv * (target - ac);
            for (j, &i) in sel.iter().enumerate() {
                c[j] += an[i].dot(&lambda);
            }
        }
        for (j, &i) in sel.iter().enumerate() {
            landmarks.push(i as u32);
            weights.push(c[j] as f32);
        }
    }
    IdwWeights {
        k,
        landmarks,
        weights,
    }
}

/// Farthest-point sample of `count` vertices among those farther than `frac` times the
/// landmarks' bounding-box diagonal from every landmark (and, for the surface metric,
/// connected to the landmarks by edges).
fn static_centres(
    positions: &[Vector3<f64>],
    adjacency: &Adjacency,
    landmark_vertices: &[u32],
    lm_pos: &[Vector3<f64>],
    frac: f64,
    count: usize,
    metric: RbfMetric,
) -> Vec<u32> {
    let Some(bb) = facecap_mesh::Aabb::of_points(lm_pos) else {
        return Vec::new();
    };
    let radius = frac * bb.diagonal();
    let reach = match metric {
        RbfMetric::Surface => Some(adjacency.bfs_hops(landmark_vertices)),
        RbfMetric::Euclidean => None,
    };
    let mut cand: Vec<u32> = (0..positions.len() as u32)
        .filter(|&v| {
            let p = positions[v as usize];
            reach
                .as_ref()
                .is_none_or(|r| r[v as usize] != facecap_mesh::UNREACHED)
                && lm_pos.iter().all(|l| (l - p).norm() > radius)
        })
        .collect();
    if cand.is_empty() || count == 0 {
        return Vec::new();
    }
    // Farthest-point sampling, starting from the candidate farthest from the landmarks.
    let mut dmin: Vec<f64> = cand
        .iter()
        .map(|&v| {
            lm_pos
                .iter()
                .map(|l| (l - positions[v as usize]).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mut out = Vec::with_capacity(count);
    for _ in 0..count.min(cand.len()) {
        let (bi, _) = dmin
            .iter()
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |acc, (i, &d)| if d > acc.1 { (i, d) } else { acc },
            );
        if dmin[bi] <= 0.0 {
            break;
        }
        let v = cand[bi];
        out.push(v);
        let p = positions[v as usize];
        for (k, &c) in cand.iter().enumerate() {
            let d = (positions[c as usize] - p).norm();
            if d < dmin[k] {
                dmin[k] = d;
            }
        }
    }
    cand.clear();
    out
}

/// Solves the spline through a set of active landmarks (see [`RbfDeformer::bind`]).
type SolveFn<'a> = dyn Fn(&[usize]) -> Result<Vec<f32>, PuppetError> + 'a;

/// The mouth split for the spline: one spline through every landmark except the lower
/// lip's (the "upper" spline) and one through every landmark except the upper lip's (the
/// "lower" spline), so that coincident inner-lip landmarks of a closed mouth never meet in
/// one system. Upper-lip vertices take the upper spline, lower-lip vertices the lower one,
/// and all others a blend `α·lower + (1 − α)·upper` with `α = h_u² / (h_u² + h_l²)` from
/// their edge hop counts `h_u`, `h_l` to the two lips' landmark vertices (Euclidean
/// distances where no edges lead there). Both splines are linear in the translations, so
/// the blend is one coefficient row per vertex.
fn combine_lips(
    positions: &[Vector3<f64>],
    adjacency: &Adjacency,
    landmark_vertices: &[u32],
    split: &LipSplit,
    stride: usize,
    solve: &SolveFn<'_>,
) -> Result<Vec<f32>, PuppetError> {
    let n = landmark_vertices.len();
    let upper_set: Vec<usize> = (0..n).filter(|i| !split.lower_only.contains(i)).collect();
    let lower_set: Vec<usize> = (0..n).filter(|i| !split.upper_only.contains(i)).collect();
    let du = solve(&upper_set)?;
    let dl = solve(&lower_set)?;
    let seeds = |s: &[usize]| {
        s.iter()
            .map(|&i| landmark_vertices[i])
            .collect::<Vec<u32>>()
    };
    let (su, sl) = (seeds(&split.upper_only), seeds(&split.lower_only));
    let hu = adjacency.bfs_hops(&su);
    let hl = adjacency.bfs_hops(&sl);
    let near = |p: &Vector3<f64>, s: &[u32]| {
        s.iter()
            .map(|&v| (positions[v as usize] - p).norm())
            .fold(f64::INFINITY, f64::min)
    };
    let mut out = vec![0f32; du.len()];
    for (v, side) in split.side.iter().enumerate() {
        let alpha = match side {
            LipSide::Upper => 0.0,
            LipSide::Lower => 1.0,
            LipSide::Outside => {
                let (a, b) = if hu[v] != facecap_mesh::UNREACHED && hl[v] != facecap_mesh::UNREACHED
                {
                    (hu[v] as f64, hl[v] as f64)
                } else {
                    (near(&positions[v], &su), near(&positions[v], &sl))
                };
                let (a2, b2) = (a * a, b * b);
                if a2 + b2 > 0.0 { a2 / (a2 + b2) } else { 0.5 }
            }
        } as f32;
        let r = v * stride..(v + 1) * stride;
        for ((o, u), l) in out[r.clone()].iter_mut().zip(&du[r.clone()]).zip(&dl[r]) {
            *o = (1.0 - alpha) * u + alpha * l;
        }
    }
    Ok(out)
}
