//! ARKit blendshape weights from tracked 3D landmarks.
//!
//! Face-capture tools downstream of facecap (Blender shape keys, Unity and Unreal morph
//! targets, VTuber apps over VMC, Unreal's Live Link Face) speak one language: the 52
//! blendshape coefficients of Apple's ARKit ([`ARKIT_NAMES`], in the order of Apple's
//! `ARFaceAnchor.BlendShapeLocation` documentation). This module turns a take's 3D
//! landmarks into those weights, using a head with morph targets as the basis: by default
//! the ICT-FaceKit head, whose 57 expression shapes are ARKit-style (see [`ict_sources`]
//! for how its names map).
//!
//! # The model
//! With `U` the actor's neutral landmarks and `D_k` the landmark displacements of shape
//! `k` at full weight (the head's morph targets at the strings' vertices), a frame `x` is
//! explained as a similarity transform of an expression:
//!
//! `x ≈ T(U + Σ_k w_k D_k)`,  `0 ≤ w_k ≤ 1`.
//!
//! [`Solver::new`] aligns the actor's neutral to the head's neutral landmarks (a
//! similarity: the actor's size, position and orientation), so displacements are measured
//! in the head's units and frame whatever the tracker's units. For each frame,
//! [`Solver::solve`] finds the pose and the weights together (so a jaw drop is not taken
//! for a nod): Gauss-Newton steps on a small pose change of the aligned frame and the
//! weights, each step a bounded least-squares problem with a small ridge, a temporal
//! prior towards the previous frame's weights and an L1 (sparsity) prior on the weights;
//! a convex quadratic with the weights in `[0, 1]`, solved exactly by an active-set
//! method.
//!
//! # What the landmarks cannot see
//! A shape whose motion happens away from the landmarks cannot be measured: the 36-point
//! facecap-sparse scheme has no point on the nose, cheeks or jaw corners.
//! [`ExpressionBasis::observed`] marks a shape as unobserved when its largest landmark
//! displacement is under [`OBSERVED_SHARE`] of its largest displacement anywhere on the
//! face, or under [`UNOBSERVED_FRACTION`] of the face's radius; such shapes are reported
//! as 0 and listed (never guessed). With the ICT head and facecap-sparse these are
//! `cheekSquintLeft/Right` (the landmarks see 36% of the motion) and `tongueOut` (no ICT
//! shape). Observed is not the same as separable: many mouth shapes move the 14 lip
//! points in nearly the same way, and the priors decide between them (measured in
//! BENCHMARKS.md, "ARKit weights").

use std::path::Path;

use facecap_core::procrustes::{FitKind, align_points};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use crate::PuppetError;
use crate::strings::Strings;

/// ARKit's 52 blendshape names, in the order of Apple's `ARFaceAnchor.BlendShapeLocation`
/// documentation (eyes, jaw, mouth, brows, cheeks, nose, tongue). `Left` and `Right` are
/// the subject's own sides.
pub const ARKIT_NAMES: [&str; 52] = [
    "eyeBlinkLeft",
    "eyeLookDownLeft",
    "eyeLookInLeft",
    "eyeLookOutLeft",
    "eyeLookUpLeft",
    "eyeSquintLeft",
    "eyeWideLeft",
    "eyeBlinkRight",
    "eyeLookDownRight",
    "eyeLookInRight",
    "eyeLookOutRight",
    "eyeLookUpRight",
    "eyeSquintRight",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawRight",
    "jawOpen",
    "mouthClose",
    "mouthFunnel",
    "mouthPucker",
    "mouthLeft",
    "mouthRight",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "noseSneerLeft",
    "noseSneerRight",
    "tongueOut",
];

/// The ICT-FaceKit shapes whose sum is ARKit shape `arkit`: `eyeBlinkLeft` is
/// `eyeBlink_L` (the kit's `_L` is the subject's left, as ARKit's `Left`: checked against
/// the mesh in the tests), ARKit's single `browInnerUp` and `cheekPuff` are the kit's two
/// halves together, `jawLeft`, `jawRight`, `mouthLeft` and `mouthRight` keep their names,
/// and `tongueOut` has no shape in the kit (empty). The kit's
/// `cheekRaiser_L/R` and `PupilDilate_L/R` have no ARKit name and are not used.
pub fn ict_sources(arkit: &str) -> Vec<String> {
    match arkit {
        "browInnerUp" => vec!["browInnerUp_L".into(), "browInnerUp_R".into()],
        "cheekPuff" => vec!["cheekPuff_L".into(), "cheekPuff_R".into()],
        "tongueOut" => Vec::new(),
        // Movements towards a side: one shape each, named as in ARKit.
        "jawLeft" | "jawRight" | "mouthLeft" | "mouthRight" => vec![arkit.to_string()],
        n => match (n.strip_suffix("Left"), n.strip_suffix("Right")) {
            (Some(stem), _) => vec![format!("{stem}_L")],
            (_, Some(stem)) => vec![format!("{stem}_R")],
            _ => vec![n.to_string()],
        },
    }
}

/// ICT-FaceKit weights by the kit's names (face-synth's recipes, `*.gt.json`) as the 52
/// ARKit weights in [`ARKIT_NAMES`] order: a shape made of two halves gets their mean
/// (equal halves give the whole shape that weight), names the kit lacks 0.
pub fn arkit_from_ict_weights(ict: &std::collections::BTreeMap<String, f64>) -> Vec<f64> {
    ARKIT_NAMES
        .iter()
        .map(|n| {
            let sources = ict_sources(n);
            if sources.is_empty() {
                return 0.0;
            }
            sources
                .iter()
                .map(|s| ict.get(s).copied().unwrap_or(0.0))
                .sum::<f64>()
                / sources.len() as f64
        })
        .collect()
}

/// A shape counts as unobserved when its largest landmark displacement is under this
/// share of its largest displacement over the face (the landmarks miss its main motion).
pub const OBSERVED_SHARE: f64 = 0.5;

/// A shape counts as unobserved when no landmark moves by more than this fraction of the
/// face's radius (the neutral landmarks' root-mean-square distance from their centroid)
/// at full weight. On the ICT head the radius is about 45 mm, so the limit is about
/// 0.9 mm; the observed shapes move a landmark by 2 mm or more.
pub const UNOBSERVED_FRACTION: f64 = 0.02;

/// A shape for [`ExpressionBasis::new`]: its name and, if the head has it, its landmark
/// positions at full weight and its largest vertex displacement over the face.
pub type NamedLandmarks = (String, Option<(Vec<Vector3<f64>>, f64)>);

/// The landmarks of a head's neutral and of its shapes at full weight.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpressionBasis {
    /// The shapes' names (ARKit's for [`ExpressionBasis::from_ict`]).
    pub names: Vec<String>,
    /// The neutral landmarks (the head's units and axes).
    pub neutral: Vec<Vector3<f64>>,
    /// Per shape, the displacement of every landmark at full weight.
    pub displacements: Vec<Vec<Vector3<f64>>>,
    /// Per shape: whether the landmarks see it ([`UNOBSERVED_FRACTION`]).
    pub observed: Vec<bool>,
}

impl ExpressionBasis {
    /// A basis from named shapes: each `(name, Some((landmark positions at full weight,
    /// the shape's largest displacement over the face)))`, or `None` for a shape the head
    /// does not have (unobserved).
    pub fn new(
        neutral: Vec<Vector3<f64>>,
        shapes: Vec<NamedLandmarks>,
    ) -> Result<ExpressionBasis, PuppetError> {
        if neutral.len() < 3 {
            return Err(PuppetError::Invalid(format!(
                "an expression basis needs at least 3 landmarks, {} given",
                neutral.len()
            )));
        }
        if let Some(i) = neutral
            .iter()
            .position(|p| !p.iter().all(|v| v.is_finite()))
        {
            return Err(PuppetError::Invalid(format!(
                "neutral landmark {i} is not finite"
            )));
        }
        let c = neutral.iter().sum::<Vector3<f64>>() / neutral.len() as f64;
        let radius = (neutral.iter().map(|p| (p - c).norm_squared()).sum::<f64>()
            / neutral.len() as f64)
            .sqrt();
        let limit = UNOBSERVED_FRACTION * radius;
        let mut names = Vec::new();
        let mut displacements = Vec::new();
        let mut observed = Vec::new();
        for (name, positions) in shapes {
            let (d, peak): (Vec<Vector3<f64>>, f64) = match positions {
                None => (vec![Vector3::zeros(); neutral.len()], 0.0),
                Some((p, peak)) => {
                    if p.len() != neutral.len() {
                        return Err(PuppetError::Invalid(format!(
                            "shape {name} has {} landmarks, the neutral {}",
                            p.len(),
                            neutral.len()
                        )));
                    }
                    (p.iter().zip(&neutral).map(|(p, n)| p - n).collect(), peak)
                }
            };
            if let Some(i) = d.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
                return Err(PuppetError::Invalid(format!(
                    "shape {name}: landmark {i} is not finite"
                )));
            }
            let seen = d.iter().map(|v| v.norm()).fold(0.0, f64::max);
            observed.push(seen > limit && seen >= OBSERVED_SHARE * peak);
            names.push(name);
            displacements.push(d);
        }
        Ok(ExpressionBasis {
            names,
            neutral,
            displacements,
            observed,
        })
    }

    /// The ICT-FaceKit head in `dir` (`generic_neutral_mesh.obj` and
    /// `blendshapes.tar.gz`) at the vertices of `strings`, as the 52 ARKit shapes
    /// ([`IctHead::load`], [`ExpressionBasis::from_ict_head`]). Units: the kit's
    /// centimetres.
    pub fn from_ict(dir: &Path, strings: &Strings) -> Result<ExpressionBasis, PuppetError> {
        ExpressionBasis::from_ict_head(&IctHead::load(dir)?, strings)
    }

    /// The basis of a loaded ICT head at the vertices of `strings`; a shape is observed
    /// by its largest displacement over the face's skin (the kit's eyelashes and eye
    /// shells move further).
    pub fn from_ict_head(
        head: &IctHead,
        strings: &Strings,
    ) -> Result<ExpressionBasis, PuppetError> {
        strings.check_mesh(&head.mesh)?;
        let neutral: Vec<Vector3<f64>> = strings
            .vertices
            .iter()
            .map(|&v| head.mesh.positions[v as usize])
            .collect();
        let face = 0..crate::ict::FULL_FACE_VERTICES
            .end
            .min(head.mesh.positions.len());
        let out = head
            .shapes
            .iter()
            .map(|(name, d)| {
                let lm = d.as_ref().map(|d| {
                    let at = strings
                        .vertices
                        .iter()
                        .zip(&neutral)
                        .map(|(&v, n)| {
                            let q = d[v as usize];
                            n + Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64)
                        })
                        .collect();
                    let peak = d[face.clone()]
                        .iter()
                        .map(|q| Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64).norm())
                        .fold(0.0, f64::max);
                    (at, peak)
                });
                (name.clone(), lm)
            })
            .collect();
        ExpressionBasis::new(neutral, out)
    }

    /// Number of shapes.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether there are no shapes.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The names of the unobserved shapes.
    pub fn unobserved(&self) -> Vec<&str> {
        self.names
            .iter()
            .zip(&self.observed)
            .filter(|(_, o)| !**o)
            .map(|(n, _)| n.as_str())
            .collect()
    }

    /// The landmarks of an expression: `neutral + Σ w_k D_k`.
    pub fn landmarks(&self, weights: &[f64]) -> Vec<Vector3<f64>> {
        let mut p = self.neutral.clone();
        for (d, &w) in self.displacements.iter().zip(weights) {
            if w != 0.0 {
                for (q, d) in p.iter_mut().zip(d) {
                    *q += d * w;
                }
            }
        }
        p
    }
}

/// The priors and iteration limits of [`Solver`].
#[derive(Debug, Clone, PartialEq)]
pub struct SolverSettings {
    /// Ridge weight, as a fraction of the mean diagonal of `DᵀD`. Default 0.001.
    pub ridge: f64,
    /// Temporal prior towards the previous frame's weights, same units. Default 0.01.
    pub temporal: f64,
    /// L1 (sparsity) prior, same units. Default 0.005.
    pub sparsity: f64,
    /// Gauss-Newton steps (pose and weights together) per frame. Default 3.
    pub alternations: usize,
    /// Active-set steps at most per weights solve. Default 100.
    pub sweeps: usize,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            ridge: 0.001,
            temporal: 0.01,
            sparsity: 0.005,
            alternations: 3,
            sweeps: 100,
        }
    }
}

/// One frame's solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// One weight per basis shape, in `[0, 1]` (0 for unobserved shapes), after the
    /// per-shape gains.
    pub weights: Vec<f64>,
    /// The head's rotation from the neutral frame's pose, in the control shapes' axes
    /// (puppet axes: x right, y up, z towards the viewer).
    pub head_rotation: Matrix3<f64>,
    /// Root-mean-square landmark residual after the fit, in the basis's units.
    pub rms: f64,
}

impl Solution {
    /// The head rotation as (yaw, pitch, roll) in degrees ([`yaw_pitch_roll`]).
    pub fn yaw_pitch_roll(&self) -> [f64; 3] {
        yaw_pitch_roll(&self.head_rotation)
    }
}

/// The rotation of (yaw, pitch, roll) in degrees, `R_y(yaw) R_x(pitch) R_z(roll)`: the
/// inverse of [`yaw_pitch_roll`].
pub fn rotation_from_yaw_pitch_roll([yaw, pitch, roll]: [f64; 3]) -> nalgebra::UnitQuaternion<f64> {
    use nalgebra::UnitQuaternion as Q;
    Q::from_axis_angle(&Vector3::y_axis(), yaw.to_radians())
        * Q::from_axis_angle(&Vector3::x_axis(), pitch.to_radians())
        * Q::from_axis_angle(&Vector3::z_axis(), roll.to_radians())
}

/// (yaw, pitch, roll) in degrees of `R = R_y(yaw) R_x(pitch) R_z(roll)` in puppet axes
/// (x right, y up, z towards the viewer): positive yaw turns the face towards +x, positive
/// pitch tips it down (+z towards -y: the chin goes back), positive roll tilts it
/// counter-clockwise as the viewer sees it.
pub fn yaw_pitch_roll(r: &Matrix3<f64>) -> [f64; 3] {
    // R_y(a) R_x(b) R_z(c): r[(1,2)] = -sin b, r[(0,2)] = sin a cos b, r[(2,2)] = cos a
    // cos b, r[(1,0)] = cos b sin c, r[(1,1)] = cos b cos c.
    let pitch = (-r[(1, 2)]).clamp(-1.0, 1.0).asin();
    let yaw = r[(0, 2)].atan2(r[(2, 2)]);
    let roll = r[(1, 0)].atan2(r[(1, 1)]);
    [yaw.to_degrees(), pitch.to_degrees(), roll.to_degrees()]
}

/// Solves ARKit weights frame by frame for one actor (see the module documentation).
#[derive(Debug, Clone)]
pub struct Solver {
    basis: ExpressionBasis,
    settings: SolverSettings,
    /// The actor's neutral, aligned to the basis's neutral.
    neutral: Vec<Vector3<f64>>,
    /// Its rotation into the basis frame (for the head rotation relative to it).
    neutral_rotation: Matrix3<f64>,
    /// Observed shapes (indices into the basis).
    active: Vec<usize>,
    /// `DᵀD` over the active shapes, with the ridge and temporal terms on its diagonal.
    gram: DMatrix<f64>,
    /// The active shapes' displacements as a `3L × K` matrix.
    d: DMatrix<f64>,
    /// Priors in the basis's units.
    temporal: f64,
    sparsity: f64,
    previous: DVector<f64>,
    /// Per-shape gains (basis order).
    pub gains: Vec<f64>,
}

impl Solver {
    /// A solver for the actor whose neutral face is `neutral` (landmarks in any units,
    /// puppet axes).
    pub fn new(
        basis: ExpressionBasis,
        neutral: &[Vector3<f64>],
        settings: SolverSettings,
    ) -> Result<Solver, PuppetError> {
        check_frame(neutral, basis.neutral.len(), "the neutral shape")?;
        let a = align_points(neutral, &basis.neutral, FitKind::Similarity)
            .map_err(|e| PuppetError::Align(format!("the neutral shape: {e}")))?;
        let aligned = a.transform.apply_points(neutral);
        let active: Vec<usize> = (0..basis.len()).filter(|&k| basis.observed[k]).collect();
        let l = basis.neutral.len();
        let d = DMatrix::from_fn(3 * l, active.len(), |r, c| {
            basis.displacements[active[c]][r / 3][r % 3]
        });
        let mut gram = d.transpose() * &d;
        let k = active.len().max(1) as f64;
        let scale = (0..active.len()).map(|i| gram[(i, i)]).sum::<f64>() / k;
        let scale = if scale > 0.0 { scale } else { 1.0 };
        for i in 0..active.len() {
            gram[(i, i)] += (settings.ridge + settings.temporal) * scale;
        }
        let n = basis.len();
        Ok(Solver {
            neutral: aligned,
            neutral_rotation: a.transform.rotation,
            previous: DVector::zeros(active.len()),
            temporal: settings.temporal * scale,
            sparsity: settings.sparsity * scale,
            active,
            gram,
            d,
            settings,
            basis,
            gains: vec![1.0; n],
        })
    }

    /// The basis.
    pub fn basis(&self) -> &ExpressionBasis {
        &self.basis
    }

    /// Forgets the previous frame (after a lost frame or a cut).
    pub fn reset(&mut self) {
        self.previous.fill(0.0);
    }

    /// The weights of one frame (landmarks in the neutral's units and axes).
    pub fn solve(&mut self, frame: &[Vector3<f64>]) -> Result<Solution, PuppetError> {
        check_frame(frame, self.neutral.len(), "the control shape")?;
        let l = self.neutral.len();
        let k = self.active.len();
        let align = |target: &[Vector3<f64>]| {
            align_points(frame, target, FitKind::Similarity)
                .map(|a| a.transform)
                .map_err(|e| PuppetError::Align(format!("the control shape: {e}")))
        };
        // Start: the frame aligned onto the previous frame's expression.
        let mut w = self.previous.clone();
        let mut target = self.expression(&w);
        let mut y = align(&target)?.apply_points(frame);
        // Gauss-Newton over the pose (a small rotation ω, log-scale σ and translation τ
        // of the aligned frame y about its centroid c) and the weights together:
        // minimise |D w - P δ - (y - U)|² + priors, δ = (ω, σ, τ), P the derivative of
        // y + ω × (y - c) + σ (y - c) + τ. Linear in w, so each step's weights are exact
        // for its linearised pose.
        let n = k + 7;
        let mut v = DVector::zeros(n);
        let mut p = DMatrix::zeros(3 * l, 7);
        let mut e = DVector::zeros(3 * l);
        for _ in 0..self.settings.alternations.max(1) {
            let c = y.iter().sum::<Vector3<f64>>() / l as f64;
            for (i, q) in y.iter().enumerate() {
                let r = q - c;
                // ∂(ω × r)/∂ω = -[r]×.
                let cross = [[0.0, r.z, -r.y], [-r.z, 0.0, r.x], [r.y, -r.x, 0.0]];
                for a in 0..3 {
                    for b in 0..3 {
                        p[(3 * i + a, b)] = cross[a][b];
                    }
                    p[(3 * i + a, 3)] = r[a];
                    p[(3 * i + a, 4 + a)] = 1.0;
                    e[3 * i + a] = q[a] - self.neutral[i][a];
                }
            }
            let dp = self.d.transpose() * &p;
            let mut g = DMatrix::zeros(n, n);
            g.view_mut((0, 0), (k, k)).copy_from(&self.gram);
            g.view_mut((0, k), (k, 7)).copy_from(&(-&dp));
            g.view_mut((k, 0), (7, k)).copy_from(&(-dp.transpose()));
            g.view_mut((k, k), (7, 7)).copy_from(&(p.transpose() * &p));
            let mut h = DVector::zeros(n);
            let mut hw = self.d.transpose() * &e;
            hw.axpy(self.temporal, &self.previous, 1.0);
            hw.add_scalar_mut(-0.5 * self.sparsity);
            h.rows_mut(0, k).copy_from(&hw);
            h.rows_mut(k, 7).copy_from(&(-(p.transpose() * &e)));
            v.rows_mut(0, k).copy_from(&w);
            v.rows_mut(k, 7).fill(0.0);
            box_qp(&g, &h, k, self.settings.sweeps, &mut v);
            w.copy_from(&v.rows(0, k));
            // Apply the pose step exactly: y ← c + e^σ R(ω) (y - c) + τ.
            let omega = Vector3::new(v[k], v[k + 1], v[k + 2]);
            let rot = nalgebra::Rotation3::new(omega);
            let scale = v[k + 3].clamp(-1.0, 1.0).exp();
            let tau = Vector3::new(v[k + 4], v[k + 5], v[k + 6]);
            for q in &mut y {
                *q = c + rot * (*q - c) * scale + tau;
            }
        }
        target = self.expression(&w);
        let transform = align(&y)?;
        let rms = (frame
            .iter()
            .zip(&target)
            .map(|(p, t)| (transform.apply_point(p) - t).norm_squared())
            .sum::<f64>()
            / l as f64)
            .sqrt();
        self.previous.copy_from(&w);
        let mut weights = vec![0.0; self.basis.len()];
        for (j, &k) in self.active.iter().enumerate() {
            weights[k] = (w[j] * self.gains[k]).clamp(0.0, 1.0);
        }
        // The frame's rotation into the basis is R_f, the neutral's R_n: the head turned by
        // R_f⁻¹ R_n from the neutral's pose (in the control shapes' axes).
        let head_rotation = transform.rotation.transpose() * self.neutral_rotation;
        Ok(Solution {
            weights,
            head_rotation,
            rms,
        })
    }

    /// The actor's neutral with the active shapes at weights `w`.
    fn expression(&self, w: &DVector<f64>) -> Vec<Vector3<f64>> {
        let mut t = self.neutral.clone();
        for (j, &k) in self.active.iter().enumerate() {
            if w[j] != 0.0 {
                for (t, dk) in t.iter_mut().zip(&self.basis.displacements[k]) {
                    *t += dk * w[j];
                }
            }
        }
        t
    }
}

/// Minimises `½ vᵀGv - hᵀv` with `0 ≤ v_i ≤ 1` for the first `bounded` variables (the
/// rest free) by a primal active-set method: the variables of the working set are held
/// at their bound and the others solved for exactly (Cholesky of `G` over them); a step
/// that would leave the box stops where the first variables reach a bound, and they join
/// the working set; at the working set's minimum, held variables whose gradient points
/// into the box are released. `G` must be positive definite. At most `steps` steps.
fn box_qp(g: &DMatrix<f64>, h: &DVector<f64>, bounded: usize, steps: usize, v: &mut DVector<f64>) {
    let n = v.len();
    for x in v.rows_mut(0, bounded).iter_mut() {
        *x = x.clamp(0.0, 1.0);
    }
    let mut held: Vec<bool> = (0..n)
        .map(|i| i < bounded && (v[i] <= 0.0 || v[i] >= 1.0))
        .collect();
    let mut free: Vec<usize> = Vec::with_capacity(n);
    for _ in 0..steps.max(1) {
        free.clear();
        free.extend((0..n).filter(|&i| !held[i]));
        let mut blocked = false;
        if !free.is_empty() {
            let m = free.len();
            let a = DMatrix::from_fn(m, m, |r, c| g[(free[r], free[c])]);
            let b = DVector::from_fn(m, |r, _| {
                let i = free[r];
                h[i] - (0..n)
                    .filter(|&j| held[j])
                    .map(|j| g[(i, j)] * v[j])
                    .sum::<f64>()
            });
            let Some(chol) = a.cholesky() else { break };
            let z = chol.solve(&b);
            let rooms: Vec<f64> = free
                .iter()
                .enumerate()
                .map(|(r, &i)| {
                    let d = z[r] - v[i];
                    if i >= bounded || d == 0.0 {
                        f64::INFINITY
                    } else if d < 0.0 {
                        -v[i] / d
                    } else {
                        (1.0 - v[i]) / d
                    }
                })
                .collect();
            let alpha = rooms.iter().copied().fold(1.0f64, f64::min).max(0.0);
            for (r, &i) in free.iter().enumerate() {
                if alpha < 1.0 && rooms[r] <= alpha {
                    v[i] = if z[r] < v[i] { 0.0 } else { 1.0 };
                    held[i] = true;
                    blocked = true;
                } else {
                    v[i] += alpha * (z[r] - v[i]);
                    if i < bounded {
                        v[i] = v[i].clamp(0.0, 1.0);
                    }
                }
            }
        }
        if blocked {
            continue;
        }
        let grad = g * &*v - h;
        let mut released = false;
        for i in 0..bounded {
            if held[i] && ((v[i] <= 0.0 && grad[i] < 0.0) || (v[i] >= 1.0 && grad[i] > 0.0)) {
                held[i] = false;
                released = true;
            }
        }
        if !released {
            break;
        }
    }
}

fn check_frame(p: &[Vector3<f64>], n: usize, what: &str) -> Result<(), PuppetError> {
    check_count(p, n, what, "the expression basis")
}

/// [`check_frame`] against `n` points of `whose`.
fn check_count(p: &[Vector3<f64>], n: usize, what: &str, whose: &str) -> Result<(), PuppetError> {
    if p.len() != n {
        return Err(PuppetError::Invalid(format!(
            "{what} has {} landmarks, {whose} {n}",
            p.len()
        )));
    }
    if let Some(i) = p.iter().position(|q| !q.iter().all(|v| v.is_finite())) {
        return Err(PuppetError::Invalid(format!(
            "{what}: landmark {i} is not finite"
        )));
    }
    Ok(())
}

/// The ICT-FaceKit head as ARKit shapes: the neutral mesh and, per ARKit name in
/// [`ARKIT_NAMES`] order, every vertex's displacement at full weight (the sum of the
/// kit's shapes for it, [`ict_sources`]; `None` for `tongueOut`). Centimetres.
#[derive(Debug, Clone)]
pub struct IctHead {
    /// The neutral mesh (`generic_neutral_mesh.obj`).
    pub mesh: facecap_mesh::TriMesh,
    /// (ARKit name, per-vertex displacement).
    pub shapes: Vec<(String, Option<Vec<[f32; 3]>>)>,
}

/// The kit's materials that are see-through shells over the eyes (tear film, the blend
/// and occlusion shells, the lashes): left out of an exported head, which has no
/// transparency.
pub const ICT_SHELL_MATERIALS: [&str; 4] = [
    "M_LacrimalFluid",
    "M_EyeBlend",
    "M_EyeOcclusion",
    "M_EyeLashes",
];

/// Removes what hides the ICT-FaceKit head's eyes from a renderer without transparency:
/// the see-through shells ([`ICT_SHELL_MATERIALS`]: dark rims and grey lids over the
/// eyeballs) and each sclera's cornea (its triangles within 38° of the eyeball's forward
/// axis, +z, which cover the iris; face-synth's ICT renderer leaves out the same). Meshes
/// without these materials are left as they are. Returns the number of triangles removed.
pub fn hide_ict_shells(mesh: &mut facecap_mesh::TriMesh) -> usize {
    let name_of = |part: &facecap_mesh::Part| {
        part.material
            .and_then(|i| mesh.materials.get(i))
            .map(|m| m.name.as_str())
    };
    let mut hide = vec![false; mesh.triangles.len()];
    let cos_max = 38.0f64.to_radians().cos();
    for part in &mesh.parts {
        let name = name_of(part);
        if name.is_some_and(|n| ICT_SHELL_MATERIALS.contains(&n)) {
            for t in part.triangles.clone() {
                hide[t] = true;
            }
        } else if name.is_some_and(|n| n.starts_with("M_Sclera")) && !part.triangles.is_empty() {
            let tris = &mesh.triangles[part.triangles.clone()];
            let c = tris
                .iter()
                .flatten()
                .map(|&v| mesh.positions[v as usize])
                .sum::<Vector3<f64>>()
                / (3 * tris.len()) as f64;
            for (t, tri) in part.triangles.clone().zip(tris) {
                hide[t] = tri.iter().all(|&v| {
                    let d = mesh.positions[v as usize] - c;
                    d.z / d.norm().max(1e-12) > cos_max
                });
            }
        }
    }
    if !hide.contains(&true) {
        return 0;
    }
    mesh.retain_triangles(|i, _| !hide.get(i).copied().unwrap_or(false))
}

impl IctHead {
    /// Reads the kit in `dir`; errors name the file and the shape.
    pub fn load(dir: &Path) -> Result<IctHead, PuppetError> {
        for f in ["generic_neutral_mesh.obj", "blendshapes.tar.gz"] {
            if !dir.join(f).is_file() {
                return Err(PuppetError::Invalid(format!(
                    "{} not found: the ICT-FaceKit head (github.com/ICT-VGL/ICT-FaceKit, MIT) is not there",
                    dir.join(f).display()
                )));
            }
        }
        let mesh = facecap_mesh::TriMesh::load_obj(dir.join("generic_neutral_mesh.obj"))?;
        let tgz = dir.join("blendshapes.tar.gz");
        let kit = crate::ict::read_blendshapes(&tgz)?;
        let nv = mesh.positions.len();
        let mut shapes = Vec::with_capacity(ARKIT_NAMES.len());
        for name in ARKIT_NAMES {
            let sources = ict_sources(name);
            let mut sum: Option<Vec<[f32; 3]>> = None;
            for src in &sources {
                let (_, p) = kit.iter().find(|(n, _)| n == src).ok_or_else(|| {
                    PuppetError::Invalid(format!(
                        "{}: has no shape {src} (for ARKit's {name})",
                        tgz.display()
                    ))
                })?;
                if p.len() != nv {
                    return Err(PuppetError::Invalid(format!(
                        "{}: {src} has {} vertices, the neutral mesh {nv}",
                        tgz.display(),
                        p.len()
                    )));
                }
                let acc = sum.get_or_insert_with(|| vec![[0.0; 3]; nv]);
                for ((a, q), n) in acc.iter_mut().zip(p).zip(&mesh.positions) {
                    let d = q - n;
                    a[0] += d.x as f32;
                    a[1] += d.y as f32;
                    a[2] += d.z as f32;
                }
            }
            shapes.push((name.to_string(), sum));
        }
        Ok(IctHead { mesh, shapes })
    }

    /// The neutral mesh's vertices with the shapes at `weights` (one per
    /// [`ARKIT_NAMES`] entry): `X_0 + Σ w_k D_k`.
    pub fn positions(&self, weights: &[f64]) -> Vec<[f32; 3]> {
        let mut p: Vec<[f32; 3]> = self
            .mesh
            .positions
            .iter()
            .map(|q| [q.x as f32, q.y as f32, q.z as f32])
            .collect();
        for ((_, d), &w) in self.shapes.iter().zip(weights) {
            let (Some(d), true) = (d, w != 0.0) else {
                continue;
            };
            let w = w as f32;
            for (q, d) in p.iter_mut().zip(d) {
                q[0] += w * d[0];
                q[1] += w * d[1];
                q[2] += w * d[2];
            }
        }
        p
    }

    /// The head for [`crate::gltf::write_glb`]: its triangles without what hides the eyes
    /// ([`hide_ict_shells`]), the 52 ARKit shapes as morph targets (the vertices each
    /// moves by more than a micrometre), in metres; `unobserved` is listed in the file.
    pub fn morph_mesh(&self, unobserved: &[&str]) -> crate::gltf::MorphMesh {
        let mut m = self.mesh.clone();
        hide_ict_shells(&mut m);
        // One part per material, in the mesh's order; the skin (textured in the kit, a
        // flat grey in its .mtl) gets a skin tone.
        let mut parts: Vec<crate::gltf::MeshPart> = Vec::new();
        for part in &m.parts {
            let name = part
                .material
                .and_then(|i| m.materials.get(i))
                .map_or_else(|| part.name.clone(), |x| x.name.clone());
            let colour = match name.as_str() {
                "M_Face" | "M_BackHead" => [0.8, 0.62, 0.52],
                _ => m.part_colour(part),
            };
            let tris = &m.triangles[part.triangles.clone()];
            match parts.iter_mut().find(|p| p.name == name) {
                Some(p) => p.triangles.extend_from_slice(tris),
                None => parts.push(crate::gltf::MeshPart {
                    name,
                    colour,
                    triangles: tris.to_vec(),
                }),
            }
        }
        let targets = self
            .shapes
            .iter()
            .map(|(name, d)| {
                let moves = d
                    .iter()
                    .flatten()
                    .enumerate()
                    .filter(|(_, q)| q.iter().any(|v| v.abs() > 1e-4))
                    .map(|(v, q)| (v as u32, *q))
                    .collect();
                (name.clone(), moves)
            })
            .collect();
        let normals = m
            .normals
            .clone()
            .unwrap_or_else(|| vec![Vector3::z(); m.positions.len()]);
        crate::gltf::MorphMesh {
            positions: m.positions.clone(),
            normals,
            parts,
            targets,
            metres_per_unit: 0.01,
            unobserved: unobserved.iter().map(|s| s.to_string()).collect(),
        }
    }
}

/// The ICT-FaceKit folder: `dir` if given, else `ict-facekit` in the shared data folder
/// (`../shared/data` or `$FACECAP_SHARED`).
pub fn ict_dir(dir: Option<&Path>) -> std::path::PathBuf {
    dir.map_or_else(
        || facecap_core::shared::data_dir().join("ict-facekit"),
        Path::to_path_buf,
    )
}

/// The facecap-sparse scheme's strings on the ICT-FaceKit head
/// (`data/puppet/ict-facekit.strings`: face-synth's landmark vertices of that head).
pub const ICT_SPARSE_STRINGS: &str = include_str!("../../../data/puppet/ict-facekit.strings");

/// The facecap-expressive scheme's strings on the ICT-FaceKit head
/// (`data/puppet/ict-facekit-expressive.strings`: the same landmark map, plus the nose,
/// cheek, jaw and chin vertices).
pub const ICT_EXPRESSIVE_STRINGS: &str =
    include_str!("../../../data/puppet/ict-facekit-expressive.strings");

/// The strings of scheme `scheme` on the ICT-FaceKit head in `dir`: facecap-sparse's and
/// facecap-expressive's built in ([`ICT_SPARSE_STRINGS`], [`ICT_EXPRESSIVE_STRINGS`]),
/// ibug-68's from the kit's `vertex_indices.json`. Other schemes need a strings file of
/// their own.
pub fn ict_strings(dir: &Path, scheme: &str) -> Result<Strings, PuppetError> {
    match scheme {
        "facecap-sparse" => Strings::parse(ICT_SPARSE_STRINGS, "data/puppet/ict-facekit.strings"),
        "facecap-expressive" => Strings::parse(
            ICT_EXPRESSIVE_STRINGS,
            "data/puppet/ict-facekit-expressive.strings",
        ),
        "ibug-68" => crate::ict::ibug68_strings(dir.join("vertex_indices.json")),
        other => Err(PuppetError::Invalid(format!(
            "no built-in strings of the scheme '{other}' on the ICT-FaceKit head (facecap-sparse, facecap-expressive and ibug-68 have them): give a strings file"
        ))),
    }
}

/// One frame of a solved take.
#[derive(Debug, Clone, PartialEq)]
pub struct TakeRow {
    /// The frame's name.
    pub name: String,
    /// Whether the tracker reported it lost (its weights are then held or at rest).
    pub lost: bool,
    /// The weights, one per basis shape.
    pub weights: Vec<f64>,
    /// Head yaw, pitch and roll in degrees ([`yaw_pitch_roll`]).
    pub head: [f64; 3],
    /// The fit's root-mean-square landmark residual (basis units; 0 for a frame not
    /// solved).
    pub rms: f64,
}

impl TakeRow {
    /// The rest pose: every weight 0, the head as in the neutral.
    pub fn rest(name: String, lost: bool, shapes: usize) -> TakeRow {
        TakeRow {
            name,
            lost,
            weights: vec![0.0; shapes],
            head: [0.0; 3],
            rms: 0.0,
        }
    }

    /// The head's rotation ([`rotation_from_yaw_pitch_roll`] of [`TakeRow::head`]).
    pub fn head_rotation(&self) -> nalgebra::UnitQuaternion<f64> {
        rotation_from_yaw_pitch_roll(self.head)
    }

    /// A solved frame.
    pub fn solved(name: String, lost: bool, s: &Solution) -> TakeRow {
        TakeRow {
            name,
            lost,
            weights: s.weights.clone(),
            head: s.yaw_pitch_roll(),
            rms: s.rms,
        }
    }
}

/// The columns after the weights in [`take_csv`].
pub const CSV_TAIL: [&str; 4] = ["headYaw", "headPitch", "headRoll", "rms"];

/// A take as CSV: `frame,status,` the shapes' names, then [`CSV_TAIL`]; one row a frame
/// (`status` is `found` or `lost`); weights with 4 decimals, angles in degrees.
pub fn take_csv(names: &[String], rows: &[TakeRow]) -> String {
    let mut out = String::from("frame,status");
    for n in names.iter().map(String::as_str).chain(CSV_TAIL) {
        out.push(',');
        out.push_str(n);
    }
    out.push('\n');
    for r in rows {
        out.push_str(&facecap_core::formats::csv_field(&r.name));
        out.push_str(if r.lost { ",lost" } else { ",found" });
        for w in &r.weights {
            out.push_str(&format!(",{w:.4}"));
        }
        out.push_str(&format!(
            ",{:.3},{:.3},{:.3},{:.5}\n",
            r.head[0], r.head[1], r.head[2], r.rms
        ));
    }
    out
}

/// A take as JSON: `{"format": "facecap-arkit-take 1", "shapes": [names], "unobserved":
/// [names], "frames": [{"frame", "lost", "weights": [...], "head_ypr_deg": [...],
/// "rms"}]}`.
pub fn take_json(basis: &ExpressionBasis, rows: &[TakeRow]) -> serde_json::Value {
    serde_json::json!({
        "format": "facecap-arkit-take 1",
        "shapes": basis.names,
        "unobserved": basis.unobserved(),
        "head_angles": "yaw, pitch, roll in degrees: R = Ry(yaw) Rx(pitch) Rz(roll), x right, y up, z towards the viewer",
        "frames": rows.iter().map(|r| serde_json::json!({
            "frame": r.name,
            "lost": r.lost,
            "weights": r.weights.iter().map(|w| (w * 1e4).round() / 1e4).collect::<Vec<_>>(),
            "head_ypr_deg": r.head,
            "rms": r.rms,
        })).collect::<Vec<_>>(),
    })
}

/// The columns of a Live Link Face CSV (the recording format of Epic's iPhone app, which
/// Unreal's importers read) after `Timecode,BlendShapeCount`: the 52 shapes in PascalCase
/// in the app's own order (which differs from [`ARKIT_NAMES`]: `JawRight` before
/// `JawLeft`, `MouthRight` before `MouthLeft`), then the head's and the eyes' rotations.
pub const LIVE_LINK_COLUMNS: [&str; 61] = [
    "EyeBlinkLeft",
    "EyeLookDownLeft",
    "EyeLookInLeft",
    "EyeLookOutLeft",
    "EyeLookUpLeft",
    "EyeSquintLeft",
    "EyeWideLeft",
    "EyeBlinkRight",
    "EyeLookDownRight",
    "EyeLookInRight",
    "EyeLookOutRight",
    "EyeLookUpRight",
    "EyeSquintRight",
    "EyeWideRight",
    "JawForward",
    "JawRight",
    "JawLeft",
    "JawOpen",
    "MouthClose",
    "MouthFunnel",
    "MouthPucker",
    "MouthRight",
    "MouthLeft",
    "MouthSmileLeft",
    "MouthSmileRight",
    "MouthFrownLeft",
    "MouthFrownRight",
    "MouthDimpleLeft",
    "MouthDimpleRight",
    "MouthStretchLeft",
    "MouthStretchRight",
    "MouthRollLower",
    "MouthRollUpper",
    "MouthShrugLower",
    "MouthShrugUpper",
    "MouthPressLeft",
    "MouthPressRight",
    "MouthLowerDownLeft",
    "MouthLowerDownRight",
    "MouthUpperUpLeft",
    "MouthUpperUpRight",
    "BrowDownLeft",
    "BrowDownRight",
    "BrowInnerUp",
    "BrowOuterUpLeft",
    "BrowOuterUpRight",
    "CheekPuff",
    "CheekSquintLeft",
    "CheekSquintRight",
    "NoseSneerLeft",
    "NoseSneerRight",
    "TongueOut",
    "HeadYaw",
    "HeadPitch",
    "HeadRoll",
    "LeftEyeYaw",
    "LeftEyePitch",
    "LeftEyeRoll",
    "RightEyeYaw",
    "RightEyePitch",
    "RightEyeRoll",
];

/// A Live Link Face timecode, `HH:MM:SS:FF.mmm` (frame within the second, then the
/// thousandths of a frame), of `seconds` at `fps` frames a second.
pub fn live_link_timecode(seconds: f64, fps: f64) -> String {
    let t = if seconds.is_finite() {
        seconds.max(0.0)
    } else {
        0.0
    };
    let fps = if fps.is_finite() && fps > 0.0 {
        fps
    } else {
        30.0
    };
    let per_second = fps.round().max(1.0) as u64;
    // Whole seconds from the clock, the frame within the second in thousandths of a
    // frame (rounded, so that i / fps gives frame i exactly).
    let mut secs = (t + 1e-9).floor() as u64;
    let mut milli = (((t - secs as f64).max(0.0) * fps) * 1000.0).round() as u64;
    if milli >= per_second * 1000 {
        secs += 1;
        milli = 0;
    }
    format!(
        "{:02}:{:02}:{:02}:{:02}.{:03}",
        secs / 3600,
        (secs / 60) % 60,
        secs % 60,
        milli / 1000,
        milli % 1000
    )
}

/// A take as a Live Link Face CSV: `Timecode,BlendShapeCount,` then
/// [`LIVE_LINK_COLUMNS`]; each row the frame's timecode (`times` in seconds, at `fps`),
/// the count 61, the weights of `names` (ARKit's names; a column whose shape is not in
/// `names` is 0), the head's yaw, pitch and roll in radians and the eyes' rotations (0:
/// the landmarks do not follow the gaze).
pub fn take_live_link_csv(names: &[String], rows: &[TakeRow], times: &[f64], fps: f64) -> String {
    let mut out = String::from("Timecode,BlendShapeCount");
    for c in LIVE_LINK_COLUMNS {
        out.push(',');
        out.push_str(c);
    }
    out.push('\n');
    // Each Live Link column's index in `names` (PascalCase of ARKit's camelCase).
    let index: Vec<Option<usize>> = LIVE_LINK_COLUMNS[..52]
        .iter()
        .map(|c| {
            names.iter().position(|n| {
                let mut chars = n.chars();
                chars.next().is_some_and(|f| {
                    c.starts_with(f.to_ascii_uppercase()) && c[1..] == *chars.as_str()
                })
            })
        })
        .collect();
    for (r, t) in rows.iter().zip(times) {
        out.push_str(&live_link_timecode(*t, fps));
        out.push_str(",61");
        for i in &index {
            let w = i.and_then(|i| r.weights.get(i)).copied().unwrap_or(0.0);
            out.push_str(&format!(",{w:.6}"));
        }
        for a in r.head {
            out.push_str(&format!(",{:.6}", a.to_radians()));
        }
        out.push_str(",0.000000,0.000000,0.000000,0.000000,0.000000,0.000000\n");
    }
    out
}

/// A neutral face from several frames of it (the first seconds of a take, where the actor
/// holds still): each frame aligned onto the first by a similarity, then the median of
/// every coordinate, which tracker jitter and a blink in one frame do not move. An error
/// names a frame of the wrong landmark count or one that cannot be aligned.
pub fn median_neutral(frames: &[Vec<Vector3<f64>>]) -> Result<Vec<Vector3<f64>>, PuppetError> {
    let Some(first) = frames.first() else {
        return Err(PuppetError::Invalid("no frames for the neutral".into()));
    };
    check_frame(first, first.len(), "neutral frame 0")?;
    let mut aligned = vec![first.clone()];
    for (k, f) in frames.iter().enumerate().skip(1) {
        check_count(
            f,
            first.len(),
            &format!("neutral frame {k}"),
            "neutral frame 0",
        )?;
        let t = align_points(f, first, FitKind::Similarity)
            .map_err(|e| PuppetError::Align(format!("neutral frame {k}: {e}")))?
            .transform;
        aligned.push(t.apply_points(f));
    }
    // The median (the lower of the two middle values for an even count).
    let median = |mut v: Vec<f64>| crate::ict::quantile(&mut v, 0.5);
    Ok((0..first.len())
        .map(|i| Vector3::from_fn(|c, _| median(aligned.iter().map(|f| f[i][c]).collect())))
        .collect())
}

/// A frame of a take for [`TakeSolver`].
#[derive(Debug, Clone, PartialEq)]
pub struct TakeFrame {
    /// The frame's name.
    pub name: String,
    /// Its landmarks (puppet axes).
    pub points: Vec<Vector3<f64>>,
    /// Whether the tracker reported it lost.
    pub lost: bool,
    /// Its time in seconds, if the source has a clock.
    pub time: Option<f64>,
}

/// A take's weights, frame by frame as the frames come: the actor's neutral (a given
/// one, or the median of the first `neutral_frames` found frames, [`median_neutral`]; the
/// frames before it is known wait), lost frames by a [`crate::take::LostPolicy`], and
/// the found frames after a lost run blended back ([`crate::take::EaseBack`]; weights and
/// head angles).
#[derive(Debug)]
pub struct TakeSolver {
    basis: ExpressionBasis,
    settings: SolverSettings,
    gains: Vec<f64>,
    policy: crate::take::LostPolicy,
    ease: crate::take::EaseBack,
    neutral_frames: usize,
    solver: Option<Solver>,
    pending: Vec<TakeFrame>,
    last_found: Option<TakeRow>,
}

impl TakeSolver {
    /// A take against `basis`; `neutral` is the actor's neutral if known, else it comes
    /// from the first `neutral_frames` (at least 1) found frames. `gains` has one factor
    /// per basis shape.
    pub fn new(
        basis: ExpressionBasis,
        settings: SolverSettings,
        gains: Vec<f64>,
        policy: crate::take::LostPolicy,
        ease_frames: usize,
        neutral_frames: usize,
        neutral: Option<&[Vector3<f64>]>,
    ) -> Result<TakeSolver, PuppetError> {
        if gains.len() != basis.len() {
            return Err(PuppetError::Invalid(format!(
                "{} gains for {} shapes",
                gains.len(),
                basis.len()
            )));
        }
        let mut t = TakeSolver {
            basis,
            settings,
            gains,
            policy,
            ease: crate::take::EaseBack::new(ease_frames),
            neutral_frames: neutral_frames.max(1),
            solver: None,
            pending: Vec::new(),
            last_found: None,
        };
        if let Some(n) = neutral {
            t.start(n)?;
        }
        Ok(t)
    }

    fn start(&mut self, neutral: &[Vector3<f64>]) -> Result<(), PuppetError> {
        let mut s = Solver::new(self.basis.clone(), neutral, self.settings.clone())?;
        s.gains = self.gains.clone();
        self.solver = Some(s);
        Ok(())
    }

    /// The basis.
    pub fn basis(&self) -> &ExpressionBasis {
        &self.basis
    }

    /// Takes one frame; returns the rows now ready, in order, with their times (none
    /// while the neutral frames are still being gathered, then all that waited).
    pub fn push(&mut self, frame: TakeFrame) -> Result<Vec<(TakeRow, Option<f64>)>, PuppetError> {
        if self.solver.is_some() {
            return Ok(vec![self.step(frame)?]);
        }
        self.pending.push(frame);
        if self.pending.iter().filter(|f| !f.lost).count() < self.neutral_frames {
            return Ok(Vec::new());
        }
        self.flush()
    }

    /// The end of the take: a take shorter than the neutral frames gets its neutral from
    /// the found frames it has. Fails if no frame was found and no neutral was given.
    pub fn finish(&mut self) -> Result<Vec<(TakeRow, Option<f64>)>, PuppetError> {
        if self.solver.is_none() && !self.pending.is_empty() {
            return self.flush();
        }
        if self.solver.is_none() {
            return Err(PuppetError::Invalid(
                "every frame is lost: there is no neutral".into(),
            ));
        }
        Ok(Vec::new())
    }

    fn flush(&mut self) -> Result<Vec<(TakeRow, Option<f64>)>, PuppetError> {
        let found: Vec<Vec<Vector3<f64>>> = self
            .pending
            .iter()
            .filter(|f| !f.lost)
            .map(|f| f.points.clone())
            .collect();
        if found.is_empty() {
            return Err(PuppetError::Invalid(
                "every frame is lost: there is no neutral".into(),
            ));
        }
        self.start(&median_neutral(&found)?)?;
        let pending = std::mem::take(&mut self.pending);
        pending.into_iter().map(|f| self.step(f)).collect()
    }

    fn step(&mut self, f: TakeFrame) -> Result<(TakeRow, Option<f64>), PuppetError> {
        use crate::take::LostPolicy;
        let shapes = self.basis.len();
        let Some(solver) = self.solver.as_mut() else {
            return Ok((TakeRow::rest(f.name, true, shapes), f.time));
        };
        let row = if !f.lost || self.policy == LostPolicy::Pose {
            let s = solver.solve(&f.points).map_err(|e| match e {
                PuppetError::Invalid(m) => PuppetError::Invalid(format!("frame {}: {m}", f.name)),
                PuppetError::Align(m) => PuppetError::Align(format!("frame {}: {m}", f.name)),
                e => e,
            })?;
            let mut row = TakeRow::solved(f.name, f.lost, &s);
            if !f.lost {
                let mut v: Vec<f64> = row.weights.iter().copied().chain(row.head).collect();
                self.ease.found(&mut v);
                row.head = [v[shapes], v[shapes + 1], v[shapes + 2]];
                v.truncate(shapes);
                row.weights = v;
                self.last_found = Some(row.clone());
            }
            row
        } else {
            solver.reset();
            let row = match (self.policy, &self.last_found) {
                (LostPolicy::Hold, Some(last)) => TakeRow {
                    name: f.name,
                    lost: true,
                    rms: 0.0,
                    ..last.clone()
                },
                _ => TakeRow::rest(f.name, true, shapes),
            };
            let v: Vec<f64> = row.weights.iter().copied().chain(row.head).collect();
            self.ease.lost(&v);
            row
        };
        Ok((row, f.time))
    }
}
