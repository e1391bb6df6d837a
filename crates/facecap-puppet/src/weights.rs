//! Shepard (inverse-distance) weights and the mouth split (thesis sections 11.4 and 11.6).
//!
//! Every vertex `v` takes its displacement from its `k` nearest landmark vertices
//! (`k = 4` in the thesis), weighted by Shepard's inverse-distance rule (D. Shepard, "A
//! two-dimensional interpolation function for irregularly-spaced data", 1968):
//! `w_i = d_i^-p / Σ_j d_j^-p` with `d_i` the Euclidean distance from `v` to landmark
//! vertex `i` and power `p` (2 by default). A vertex that *is* a landmark vertex takes
//! weight exactly 1 from its landmark.
//!
//! Lips pose a problem for any rule based on Euclidean distance: a lower-lip vertex is as
//! close to the upper-lip landmarks as to its own, so it would move with both. The mouth
//! split assigns every vertex near the mouth to one lip: vertices whose (x, y) lie inside
//! the polygon of the outer lip landmarks (even-odd rule; grown by 10% about its centre so
//! that the outline itself is inside) and which are within one mouth
//! width of the mouth centre (so that the back of a full head, which also projects into
//! the polygon, is left alone) belong to the upper or the lower lip, whichever lip's
//! landmark vertices they reach in fewer mesh edges (breadth-first search). Parts not
//! connected to the lips by edges (teeth) fall back on Euclidean distance. Such vertices
//! then take weights only from their own lip's landmarks and the mouth corners.

use crate::PuppetError;
use facecap_core::scheme::Scheme;
use facecap_mesh::{Adjacency, TriMesh, UNREACHED};
use nalgebra::{Vector2, Vector3};

/// How much the mouth polygon is grown about its centre (as a fraction) before the
/// point-in-polygon test, so that vertices on the outline are inside.
pub const POLYGON_MARGIN: f64 = 0.1;

/// Which lip a vertex belongs to after the mouth split.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LipSide {
    /// Not in the mouth region: weights from any landmark.
    Outside,
    /// Upper lip: weights from upper-lip landmarks and mouth corners only.
    Upper,
    /// Lower lip: weights from lower-lip landmarks and mouth corners only.
    Lower,
}

/// The mouth split of a puppet: a lip side per vertex and the landmark sets allowed to
/// each side.
#[derive(Debug, Clone, PartialEq)]
pub struct LipSplit {
    /// Side of each vertex.
    pub side: Vec<LipSide>,
    /// Landmarks an upper-lip vertex may take weight from (upper lip and corners).
    pub upper_landmarks: Vec<usize>,
    /// Landmarks a lower-lip vertex may take weight from (lower lip and corners).
    pub lower_landmarks: Vec<usize>,
    /// Upper-lip landmarks that are not mouth corners.
    pub upper_only: Vec<usize>,
    /// Lower-lip landmarks that are not mouth corners.
    pub lower_only: Vec<usize>,
}

/// Even-odd point-in-polygon test.
pub fn point_in_polygon(p: Vector2<f64>, poly: &[Vector2<f64>]) -> bool {
    let mut inside = false;
    let n = poly.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

impl LipSplit {
    /// Splits the mouth region of `mesh` between the lips (see the module docs).
    ///
    /// `landmark_vertices[i]` is the vertex of landmark `i` and `l_base` the neutral
    /// landmark positions. The scheme must have `outer_lips`, `upper_lip`, `lower_lip` and
    /// `mouth_corners` groups (`inner_mouth_corners` is used where present).
    pub fn compute(
        mesh: &TriMesh,
        adjacency: &Adjacency,
        scheme: &Scheme,
        landmark_vertices: &[u32],
        l_base: &[Vector3<f64>],
    ) -> Result<LipSplit, PuppetError> {
        let n = landmark_vertices.len();
        if scheme.points() != n || l_base.len() != n {
            return Err(PuppetError::Invalid(format!(
                "scheme '{}' has {} points but there are {n} strings",
                scheme.name(),
                scheme.points()
            )));
        }
        let scheme_err = |e: facecap_core::scheme::SchemeError| {
            PuppetError::Invalid(format!(
                "the mouth split needs the lip groups of scheme '{}': {e}",
                scheme.name()
            ))
        };
        let outer = scheme.mouth_polygon().map_err(scheme_err)?.to_vec();
        let upper = scheme.upper_lip().map_err(scheme_err)?.to_vec();
        let lower = scheme.lower_lip().map_err(scheme_err)?.to_vec();
        let mut corners: Vec<usize> = scheme.mouth_corners().map_err(scheme_err)?.to_vec();
        if let Ok(c) = scheme.inner_mouth_corners() {
            corners.extend_from_slice(&c);
        }
        let upper_only: Vec<usize> = upper
            .iter()
            .copied()
            .filter(|i| !corners.contains(i))
            .collect();
        let lower_only: Vec<usize> = lower
            .iter()
            .copied()
            .filter(|i| !corners.contains(i))
            .collect();
        let mut upper_landmarks = upper_only.clone();
        upper_landmarks.extend(&corners);
        let mut lower_landmarks = lower_only.clone();
        lower_landmarks.extend(&corners);

        let centre = outer.iter().map(|&i| l_base[i]).sum::<Vector3<f64>>() / outer.len() as f64;
        // The polygon, grown by POLYGON_MARGIN about its centre so that vertices on the lip
        // outline itself (the outer landmarks among them) count as inside.
        let poly: Vec<Vector2<f64>> = outer
            .iter()
            .map(|&i| centre.xy() + (l_base[i].xy() - centre.xy()) * (1.0 + POLYGON_MARGIN))
            .collect();
        let [rc, lc] = scheme.mouth_corners().map_err(scheme_err)?;
        let width = (l_base[rc] - l_base[lc]).norm();

        let seeds = |set: &[usize]| {
            set.iter()
                .map(|&i| landmark_vertices[i])
                .collect::<Vec<_>>()
        };
        let up_seeds = seeds(&upper_only);
        let lo_seeds = seeds(&lower_only);
        let hu = adjacency.bfs_hops(&up_seeds);
        let hl = adjacency.bfs_hops(&lo_seeds);
        let nearest = |p: &Vector3<f64>, s: &[u32]| {
            s.iter()
                .map(|&v| (mesh.positions[v as usize] - p).norm())
                .fold(f64::INFINITY, f64::min)
        };
        let mut side: Vec<LipSide> = mesh
            .positions
            .iter()
            .enumerate()
            .map(|(v, p)| {
                if (p - centre).norm() > width || !point_in_polygon(p.xy(), &poly) {
                    return LipSide::Outside;
                }
                let (a, b) = (hu[v], hl[v]);
                if a == UNREACHED && b == UNREACHED || a == b {
                    if nearest(p, &up_seeds) <= nearest(p, &lo_seeds) {
                        LipSide::Upper
                    } else {
                        LipSide::Lower
                    }
                } else if a < b {
                    LipSide::Upper
                } else {
                    LipSide::Lower
                }
            })
            .collect();
        // The lip landmarks' own vertices belong to their lips whatever the geometry says.
        for &v in &up_seeds {
            side[v as usize] = LipSide::Upper;
        }
        for &v in &lo_seeds {
            side[v as usize] = LipSide::Lower;
        }
        Ok(LipSplit {
            side,
            upper_landmarks,
            lower_landmarks,
            upper_only,
            lower_only,
        })
    }
}

facecap_core::with_defaults! {
    /// Options of the Shepard weights.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct IdwOptions {
        /// Number of nearest landmarks each vertex follows (4 in the thesis).
        pub neighbours: usize = 4,
        /// Power of the inverse distance (2 by default).
        pub power: f64 = 2.0,
    }
}

/// Shepard weights: for each vertex, `k` (landmark, weight) pairs summing to 1.
#[derive(Debug, Clone, PartialEq)]
pub struct IdwWeights {
    /// Pairs per vertex.
    pub k: usize,
    /// Landmark indices, `k` per vertex (unused slots repeat a landmark with weight 0).
    pub landmarks: Vec<u32>,
    /// Weights, `k` per vertex.
    pub weights: Vec<f32>,
}

impl IdwWeights {
    /// Computes the weights of every vertex of `positions` from the landmark vertex
    /// positions `anchors` (see the module docs). With `split`, vertices of one lip only
    /// consider their own lip's landmarks and the corners.
    pub fn compute(
        positions: &[Vector3<f64>],
        anchors: &[Vector3<f64>],
        split: Option<&LipSplit>,
        options: IdwOptions,
    ) -> Result<IdwWeights, PuppetError> {
        if anchors.is_empty() {
            return Err(PuppetError::Invalid("no landmarks to weight".into()));
        }
        if options.neighbours == 0 || !(options.power.is_finite() && options.power > 0.0) {
            return Err(PuppetError::Invalid(format!(
                "IDW needs at least one neighbour and a positive power (got {} and {})",
                options.neighbours, options.power
            )));
        }
        let all: Vec<usize> = (0..anchors.len()).collect();
        let k = options.neighbours.min(anchors.len());
        let mut landmarks = Vec::with_capacity(positions.len() * k);
        let mut weights = Vec::with_capacity(positions.len() * k);
        let mut cand: Vec<(f64, usize)> = Vec::with_capacity(anchors.len());
        for (v, p) in positions.iter().enumerate() {
            let allowed: &[usize] = match split.map(|s| s.side[v]) {
                Some(LipSide::Upper) => split.map(|s| &s.upper_landmarks[..]).unwrap_or(&all),
                Some(LipSide::Lower) => split.map(|s| &s.lower_landmarks[..]).unwrap_or(&all),
                _ => &all,
            };
            cand.clear();
            cand.extend(allowed.iter().map(|&i| ((anchors[i] - p).norm(), i)));
            cand.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let kk = k.min(cand.len());
            if cand[0].0 == 0.0 {
                landmarks.push(cand[0].1 as u32);
                weights.push(1.0);
                for _ in 1..k {
                    landmarks.push(cand[0].1 as u32);
                    weights.push(0.0);
                }
                continue;
            }
            let inv: Vec<f64> = cand[..kk]
                .iter()
                .map(|c| c.0.powf(-options.power))
                .collect();
            let sum: f64 = inv.iter().sum();
            for j in 0..k {
                let (l, w) = if j < kk {
                    (cand[j].1, inv[j] / sum)
                } else {
                    (cand[0].1, 0.0)
                };
                landmarks.push(l as u32);
                weights.push(w as f32);
            }
        }
        Ok(IdwWeights {
            k,
            landmarks,
            weights,
        })
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.weights.len() / self.k.max(1)
    }

    /// The weight vertex `v` takes from landmark `l` (0 if none).
    pub fn weight(&self, v: usize, l: usize) -> f32 {
        (0..self.k)
            .filter(|&j| self.landmarks[v * self.k + j] as usize == l)
            .map(|j| self.weights[v * self.k + j])
            .sum()
    }

    /// Adds the weighted landmark translations to `out` (one entry per vertex).
    pub fn displace(&self, translations: &[Vector3<f32>], out: &mut [Vector3<f32>]) {
        let k = self.k.max(1);
        let t4: Vec<[f32; 4]> = translations.iter().map(|t| [t.x, t.y, t.z, 0.0]).collect();
        for ((o, ls), ws) in out
            .iter_mut()
            .zip(self.landmarks.chunks_exact(k))
            .zip(self.weights.chunks_exact(k))
        {
            let terms = ls.iter().map(|&l| l as usize);
            add_weighted(o, &t4, terms.zip(ws.iter().copied()));
        }
    }
}

/// Adds `Σ c · t[l]` over the `(l, c)` terms to `o`, summed in `[f32; 4]` lanes (a
/// landmark `l` out of range adds nothing).
#[inline]
pub(crate) fn add_weighted(
    o: &mut Vector3<f32>,
    t4: &[[f32; 4]],
    terms: impl Iterator<Item = (usize, f32)>,
) {
    let mut d = [0f32; 4];
    for (l, c) in terms {
        let t = t4.get(l).copied().unwrap_or_default();
        for k in 0..4 {
            d[k] += t[k] * c;
        }
    }
    o.x += d[0];
    o.y += d[1];
    o.z += d[2];
}
