//! Runtime animation: from captured control shapes to landmark translations on the puppet
//! (thesis section 11.5).
//!
//! 1. A neutral *base control shape* `B` is chosen (the first frame of a take, or a file).
//!    It is aligned to the puppet's neutral landmark shape `L_base` by Procrustes analysis
//!    (similarity: scale, rotation, translation), giving `B'`.
//! 2. The actor's face and the puppet's differ in proportions: the width, height and depth
//!    ratios `ρ = extent(L_base) / extent(B')` (bounding-box extents along the puppet's x,
//!    y and z axes) scale the actor's motions to the puppet's face.
//! 3. Each frame `F` is aligned to `L_base` the same way (`F'`), which removes the head's
//!    rigid motion and the distance to the cameras; its landmark translations are
//!    `t_i = ρ ∘ (F'_i − B'_i)`.
//! 4. The deformer moves every vertex by its weighted translations.
//!
//! A ratio whose base extent is negligible (a flat control shape has no depth) is 1.

use crate::PuppetError;
use facecap_core::procrustes::{FitKind, align_points};
use facecap_core::shape::Shape3;
use nalgebra::Vector3;

/// Turns control shapes into landmark translations on the puppet.
#[derive(Debug, Clone, PartialEq)]
pub struct Animator {
    /// The puppet's neutral landmark shape.
    pub l_base: Vec<Vector3<f64>>,
    /// The base control shape aligned to `l_base`.
    pub base_aligned: Vec<Vector3<f64>>,
    /// Width, height and depth ratios.
    pub ratios: Vector3<f64>,
    /// The Procrustes fit used for the alignments (similarity by default).
    pub fit: FitKind,
    /// The landmarks the alignments are computed on (`None`: all). Aligning on landmarks
    /// that expressions hardly move (eye corners, nose) keeps a jaw drop from being
    /// partly "explained" as a head motion.
    pub align_on: Option<Vec<usize>>,
}

impl Animator {
    /// An animator for a puppet with neutral landmarks `l_base` and the neutral control
    /// shape `base`.
    pub fn new(l_base: &[Vector3<f64>], base: &Shape3) -> Result<Animator, PuppetError> {
        Self::with_fit(l_base, base, FitKind::Similarity)
    }

    /// [`Animator::new`] with a chosen Procrustes fit.
    pub fn with_fit(
        l_base: &[Vector3<f64>],
        base: &Shape3,
        fit: FitKind,
    ) -> Result<Animator, PuppetError> {
        Self::with_alignment(l_base, base, fit, None)
    }

    /// [`Animator::new`] with a chosen fit, computed on the landmarks `align_on` only (the
    /// transform found is applied to all landmarks).
    pub fn with_alignment(
        l_base: &[Vector3<f64>],
        base: &Shape3,
        fit: FitKind,
        align_on: Option<Vec<usize>>,
    ) -> Result<Animator, PuppetError> {
        check_count(base, l_base.len(), "the base control shape")?;
        if let Some(sub) = &align_on {
            if let Some(&bad) = sub.iter().find(|&&i| i >= l_base.len()) {
                return Err(PuppetError::Invalid(format!(
                    "alignment landmark {bad} is out of range ({} landmarks)",
                    l_base.len()
                )));
            }
            let mut seen = sub.clone();
            seen.sort_unstable();
            if let Some(w) = seen.windows(2).find(|w| w[0] == w[1]) {
                return Err(PuppetError::Invalid(format!(
                    "alignment landmark {} is given twice",
                    w[0]
                )));
            }
            if sub.len() < 3 {
                return Err(PuppetError::Invalid(format!(
                    "an alignment in 3D needs at least 3 landmarks, {} given",
                    sub.len()
                )));
            }
        }
        let a = align_subset(&base.points, l_base, fit, align_on.as_deref())
            .map_err(|e| PuppetError::Align(format!("the base control shape: {e}")))?;
        let base_aligned = a.transform.apply_points(&base.points);
        let extent = |p: &[Vector3<f64>]| {
            let mut lo = Vector3::repeat(f64::INFINITY);
            let mut hi = Vector3::repeat(f64::NEG_INFINITY);
            for q in p {
                lo = lo.inf(q);
                hi = hi.sup(q);
            }
            hi - lo
        };
        let el = extent(l_base);
        let eb = extent(&base_aligned);
        let size = el.norm();
        let ratios = Vector3::from_fn(|k, _| {
            if eb[k] > 1e-6 * size && el[k] > 1e-6 * size {
                el[k] / eb[k]
            } else {
                1.0
            }
        });
        Ok(Animator {
            l_base: l_base.to_vec(),
            base_aligned,
            ratios,
            fit,
            align_on,
        })
    }

    /// The landmark translations of one frame (see the module docs).
    pub fn translations(&self, frame: &Shape3) -> Result<Vec<Vector3<f64>>, PuppetError> {
        check_count(frame, self.l_base.len(), "the control shape")?;
        let a = align_subset(
            &frame.points,
            &self.l_base,
            self.fit,
            self.align_on.as_deref(),
        )
        .map_err(|e| PuppetError::Align(format!("the control shape: {e}")))?;
        Ok(frame
            .points
            .iter()
            .zip(&self.base_aligned)
            .map(|(p, b)| (a.transform.apply_point(p) - b).component_mul(&self.ratios))
            .collect())
    }
}

fn align_subset(
    src: &[Vector3<f64>],
    dst: &[Vector3<f64>],
    fit: FitKind,
    subset: Option<&[usize]>,
) -> Result<facecap_core::procrustes::Alignment<3>, facecap_core::procrustes::ProcrustesError> {
    match subset {
        None => align_points(src, dst, fit),
        Some(s) => {
            let a: Vec<Vector3<f64>> = s.iter().map(|&i| src[i]).collect();
            let b: Vec<Vector3<f64>> = s.iter().map(|&i| dst[i]).collect();
            align_points(&a, &b, fit)
        }
    }
}

/// The largest coordinate a control shape may have: squares of larger ones overflow the
/// alignment and the deformers, which then said "zero spread" or "singular" of 1e308.
pub const MAX_COORDINATE: f64 = 1e9;

fn check_count(s: &Shape3, n: usize, what: &str) -> Result<(), PuppetError> {
    if let Some((k, v)) = s
        .points
        .iter()
        .enumerate()
        .flat_map(|(k, p)| p.iter().map(move |v| (k, *v)))
        .find(|(_, v)| v.is_nan() || v.abs() > MAX_COORDINATE)
    {
        return Err(PuppetError::Invalid(format!(
            "{what}: point {k} has the coordinate {v:e}, beyond ±{MAX_COORDINATE:e}"
        )));
    }
    if s.points.len() != n {
        return Err(PuppetError::LandmarkCount {
            what: what.to_string(),
            found: s.points.len(),
            expected: n,
        });
    }
    Ok(())
}

/// Brings a control shape into the puppet's axes: `.asf3d` shapes have x and y relative to
/// the image (x right, y down; converted to pixels with `width` x `height`) and z in pixels
/// growing away from the camera, while puppets have x right, y up and z towards the viewer.
/// The result is `(x_px, -y_px, -z)`: a proper rotation of the camera frame, so Procrustes
/// alignment to `L_base` needs no reflection. Shapes already in pixels are only re-oriented.
pub fn to_puppet_axes(shape: &Shape3, width: f64, height: f64) -> Shape3 {
    let (sx, sy) = match shape.coordinates {
        facecap_core::shape::Coordinates::Relative => (width, height),
        facecap_core::shape::Coordinates::Pixels => (1.0, 1.0),
    };
    let mut s = shape.clone();
    for p in &mut s.points {
        *p = Vector3::new(p.x * sx, -p.y * sy, -p.z);
    }
    s.coordinates = facecap_core::shape::Coordinates::Pixels;
    s
}
