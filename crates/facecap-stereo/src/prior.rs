//! Completing stereo shapes from a 3D shape prior (batch annotation).
//!
//! A landmark that does not match (low confidence, at the range limit, off the image) fails
//! its whole pair, and one that matches the wrong place (a repeated or weak texture, a
//! half-occluded inner eye corner beside the nose) gives a depth far from what the rest of
//! its face implies. In a batch of pairs of the same kind of face both can be mended from
//! the pairs themselves:
//!
//! 1. **The prior** ([`ShapePrior::from_shapes`]): the 3D shapes (mm) of the pairs whose
//!    every landmark was accepted are aligned by generalised Procrustes (similarity) and
//!    their per-coordinate *median* starts the prior; then every pair with enough
//!    reliable landmarks (complete or not) is aligned to it by those, and each landmark's
//!    prior becomes the median of its reliable values over the whole batch, twice over.
//!    The batch counts a match as reliable when its confidence reaches
//!    [`RELIABLE_CONFIDENCE`]. A plain median of the complete pairs does not do: at a hard
//!    landmark (the inner eye corner beside the nose) half the accepted matches of the
//!    complete pairs can be wrong in the same direction, and the complete pairs are often
//!    exactly those whose hard landmarks matched, rightly or not.
//! 2. **Completion** ([`ShapePrior::complete`]): the prior is aligned (3D similarity) to a
//!    pair's accepted landmarks; accepted landmarks farther than `outlier_mm` from the
//!    aligned prior are dropped, worst first, and the alignment is repeated; every missing
//!    or dropped landmark is then put on its left-image ray at the point closest to the
//!    aligned prior point. Its x and y in the image stay exactly what was annotated; only
//!    its depth comes from the prior.
//!
//! The prior is a mean face, so it knows no expression: a landmark filled from it has the
//! depth of the mean face around the pair's other points. That is much closer than a
//! failed match (which fails the pair) or a wrong one (often tens of millimetres off), but
//! the threshold must stay above what expressions move a landmark in depth (a dropped jaw
//! moves the lower lip by 10-20 mm), hence the 25 mm default.

use facecap_core::procrustes::{FitKind, GpaOptions, align_points, generalized_procrustes};
use facecap_core::shape::{Coordinates, Shape3};
use nalgebra::Vector3;

/// Errors of the shape prior.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PriorError {
    #[error(
        "a shape prior needs at least {needed} completely matched pairs, the batch has {found}"
    )]
    TooFewShapes { needed: usize, found: usize },
    #[error("shape has {found} points, the prior {expected}")]
    PointCount { expected: usize, found: usize },
    #[error("only {known} of {total} landmarks matched; completing needs at least {needed}")]
    TooFewKnown {
        known: usize,
        total: usize,
        needed: usize,
    },
    #[error("alignment failed: {0}")]
    Procrustes(String),
    #[error("the outlier threshold {0} mm must be a positive number")]
    BadThreshold(f64),
}

/// A robust mean 3D face of a batch (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct ShapePrior {
    mean: Vec<Vector3<f64>>,
    /// Number of complete shapes it started from.
    pub shapes: usize,
}

/// One completed shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Completion {
    /// Every landmark (mm, the frame of the known points).
    pub points: Vec<Vector3<f64>>,
    /// Landmarks that had no point and were filled from the prior.
    pub filled: Vec<usize>,
    /// Accepted landmarks dropped as outliers and filled from the prior.
    pub dropped: Vec<usize>,
    /// RMS distance (mm) of the kept landmarks to the aligned prior.
    pub rms_mm: f64,
}

impl Completion {
    /// Whether landmark `i` comes from the prior.
    pub fn from_prior(&self, i: usize) -> bool {
        self.filled.contains(&i) || self.dropped.contains(&i)
    }
}

/// The fewest complete shapes a prior is made from.
pub const MIN_PRIOR_SHAPES: usize = 3;

/// Matches at or above this confidence count as reliable when the batch builds its prior
/// (on face-synth's faces the wrong but accepted matches of the inner eye corners have
/// confidences of 0.11-0.24, the right ones mostly 0.3-0.85).
pub const RELIABLE_CONFIDENCE: f64 = 0.3;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The per-coordinate median of points (`None` when there are none).
fn median_point(points: impl Iterator<Item = Vector3<f64>>) -> Option<Vector3<f64>> {
    let pts: Vec<Vector3<f64>> = points.collect();
    if pts.is_empty() {
        return None;
    }
    let c = |d: usize| {
        let mut v: Vec<f64> = pts.iter().map(|p| p[d]).collect();
        median(&mut v)
    };
    Some(Vector3::new(c(0), c(1), c(2)))
}

fn procrustes_err(e: impl std::fmt::Display) -> PriorError {
    PriorError::Procrustes(e.to_string())
}

impl ShapePrior {
    /// The prior of a batch's shapes (mm, all with the same landmarks; `None` where a
    /// landmark has no match); `reliable[s][i]` says whether landmark `i` of shape `s` is
    /// a reliable match (all are when `None`). The complete shapes (at least
    /// [`MIN_PRIOR_SHAPES`]) start it by generalised Procrustes; then every shape with
    /// at least four reliable landmarks is aligned to it by those, and each landmark's
    /// prior is the median of its reliable values in all shapes (of all its values when
    /// it has fewer than three reliable ones), twice over.
    pub fn from_shapes(
        shapes: &[Vec<Option<Vector3<f64>>>],
        reliable: Option<&[Vec<bool>]>,
    ) -> Result<Self, PriorError> {
        let k = shapes.first().map_or(0, Vec::len);
        if let Some(s) = shapes.iter().find(|s| s.len() != k) {
            return Err(PriorError::PointCount {
                expected: k,
                found: s.len(),
            });
        }
        let complete: Vec<Vec<Vector3<f64>>> = shapes
            .iter()
            .filter_map(|s| s.iter().copied().collect::<Option<Vec<_>>>())
            .collect();
        if complete.len() < MIN_PRIOR_SHAPES {
            return Err(PriorError::TooFewShapes {
                needed: MIN_PRIOR_SHAPES,
                found: complete.len(),
            });
        }
        let as_shapes: Vec<Shape3> = complete
            .iter()
            .map(|s| Shape3::from_points(s.clone(), Coordinates::Pixels))
            .collect();
        let gpa =
            generalized_procrustes(&as_shapes, &GpaOptions::default()).map_err(procrustes_err)?;
        // Bring the unit-size GPA frame back to millimetres: the mean centroid size.
        let size = complete
            .iter()
            .map(|s| {
                let c = s.iter().sum::<Vector3<f64>>() / k as f64;
                s.iter().map(|p| (p - c).norm_squared()).sum::<f64>().sqrt()
            })
            .sum::<f64>()
            / complete.len() as f64;
        let mut mean: Vec<Vector3<f64>> = (0..k)
            .map(|i| {
                median_point(gpa.aligned.iter().map(|s| s.points[i] * size)).unwrap_or_default()
            })
            .collect();
        let ok = |s: usize, i: usize| {
            shapes[s][i].is_some()
                && reliable.is_none_or(|r| r.get(s).and_then(|v| v.get(i)).copied().unwrap_or(true))
        };
        for _ in 0..2 {
            // Align every shape to the current prior by its reliable landmarks.
            let mut aligned: Vec<Vec<Option<Vector3<f64>>>> = Vec::with_capacity(shapes.len());
            for (si, s) in shapes.iter().enumerate() {
                let idx: Vec<usize> = (0..k).filter(|&i| ok(si, i)).collect();
                if idx.len() < 4 {
                    aligned.push(vec![None; k]);
                    continue;
                }
                let src: Vec<Vector3<f64>> = idx.iter().filter_map(|&i| s[i]).collect();
                let dst: Vec<Vector3<f64>> = idx.iter().map(|&i| mean[i]).collect();
                let al = align_points(&src, &dst, FitKind::Similarity).map_err(procrustes_err)?;
                aligned.push(
                    s.iter()
                        .map(|p| p.map(|p| al.transform.apply_point(&p)))
                        .collect(),
                );
            }
            for (i, m) in mean.iter_mut().enumerate() {
                let reliable_values: Vec<Vector3<f64>> = (0..shapes.len())
                    .filter(|&s| ok(s, i))
                    .filter_map(|s| aligned[s][i])
                    .collect();
                let values = if reliable_values.len() >= MIN_PRIOR_SHAPES {
                    reliable_values
                } else {
                    aligned.iter().filter_map(|s| s[i]).collect()
                };
                if let Some(p) = median_point(values.into_iter()) {
                    *m = p;
                }
            }
        }
        Ok(ShapePrior {
            mean,
            shapes: complete.len(),
        })
    }

    /// The prior shape (mm).
    pub fn mean(&self) -> &[Vector3<f64>] {
        &self.mean
    }

    /// The fewest known landmarks a shape of `n` needs to be completed: half, at least 4.
    pub fn min_known(n: usize) -> usize {
        n.div_ceil(2).max(4)
    }

    /// Completes a shape: `known[i]` is landmark `i`'s matched point (mm) or `None`;
    /// `rays[i]` the direction of its left-image ray from the camera centre (the origin of
    /// the points' frame). See the module documentation.
    pub fn complete(
        &self,
        known: &[Option<Vector3<f64>>],
        rays: &[Vector3<f64>],
        outlier_mm: f64,
    ) -> Result<Completion, PriorError> {
        if !(outlier_mm.is_finite() && outlier_mm > 0.0) {
            return Err(PriorError::BadThreshold(outlier_mm));
        }
        let n = self.mean.len();
        for len in [known.len(), rays.len()] {
            if len != n {
                return Err(PriorError::PointCount {
                    expected: n,
                    found: len,
                });
            }
        }
        let need = Self::min_known(n);
        let mut inliers: Vec<usize> = (0..n).filter(|&i| known[i].is_some()).collect();
        let filled: Vec<usize> = (0..n).filter(|&i| known[i].is_none()).collect();
        let mut dropped = Vec::new();
        if inliers.len() < need {
            return Err(PriorError::TooFewKnown {
                known: inliers.len(),
                total: n,
                needed: need,
            });
        }
        let point = |i: usize| known[i].unwrap_or_default();
        let (transform, rms) = loop {
            let src: Vec<Vector3<f64>> = inliers.iter().map(|&i| self.mean[i]).collect();
            let dst: Vec<Vector3<f64>> = inliers.iter().map(|&i| point(i)).collect();
            let al = align_points(&src, &dst, FitKind::Similarity).map_err(procrustes_err)?;
            let res: Vec<(usize, f64)> = inliers
                .iter()
                .map(|&i| {
                    (
                        i,
                        (al.transform.apply_point(&self.mean[i]) - point(i)).norm(),
                    )
                })
                .collect();
            let worst = res.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1));
            match worst {
                Some((i, r)) if r > outlier_mm && inliers.len() > need => {
                    inliers.retain(|&j| j != i);
                    dropped.push(i);
                }
                _ => {
                    let rms = (res.iter().map(|(_, r)| r * r).sum::<f64>()
                        / res.len().max(1) as f64)
                        .sqrt();
                    break (al.transform, rms);
                }
            }
        };
        let mut points: Vec<Vector3<f64>> = (0..n).map(point).collect();
        for &i in filled.iter().chain(&dropped) {
            let target = transform.apply_point(&self.mean[i]);
            let r = rays[i];
            let rr = r.norm_squared();
            let t = if rr > 0.0 { target.dot(&r) / rr } else { 0.0 };
            points[i] = if t > 0.0 { r * t } else { target };
        }
        dropped.sort_unstable();
        Ok(Completion {
            points,
            filled,
            dropped,
            rms_mm: rms,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn some(shapes: &[Vec<Vector3<f64>>]) -> Vec<Vec<Option<Vector3<f64>>>> {
        shapes
            .iter()
            .map(|s| s.iter().copied().map(Some).collect())
            .collect()
    }

    /// A face-like 3D point set at depth ~500 mm.
    fn face(jitter: f64, seed: u64) -> Vec<Vector3<f64>> {
        let mut rng = facecap_core::rng::Rng::new(seed);
        let mut rnd = || rng.uniform() - 0.5;
        (0..20)
            .map(|i| {
                let a = i as f64 * 0.7;
                Vector3::new(
                    60.0 * a.cos() + jitter * rnd(),
                    80.0 * (1.3 * a).sin() + jitter * rnd(),
                    500.0 - 30.0 * (a.cos() * a.sin()).abs() + jitter * rnd(),
                )
            })
            .collect()
    }

    #[test]
    fn median_prior_ignores_a_wrong_match_and_completion_recovers_depth() {
        let mut shapes: Vec<_> = (0..6).map(|k| face(1.0, k)).collect();
        // One complete shape has a wild depth at landmark 3.
        shapes[2][3].z += 300.0;
        let prior = ShapePrior::from_shapes(&some(&shapes), None).unwrap();
        let truth = face(0.0, 99);
        // The prior is the face up to a similarity: align and compare.
        let al = align_points(prior.mean(), &truth, FitKind::Similarity).unwrap();
        for (p, q) in prior.mean().iter().zip(&truth) {
            assert!((al.transform.apply_point(p) - q).norm() < 1.5);
        }
        // A pair with two missing landmarks and one wrong match.
        let mut known: Vec<Option<Vector3<f64>>> = truth.iter().copied().map(Some).collect();
        known[0] = None;
        known[7] = None;
        let wrong = truth[11] * 1.6; // the right ray, far too deep
        known[11] = Some(wrong);
        let rays: Vec<Vector3<f64>> = truth.iter().map(|p| p / p.z).collect();
        let c = prior.complete(&known, &rays, 25.0).unwrap();
        assert_eq!(c.filled, vec![0, 7]);
        assert_eq!(c.dropped, vec![11]);
        assert!(c.from_prior(11) && !c.from_prior(1));
        for i in [0, 7, 11] {
            let e = (c.points[i] - truth[i]).norm();
            assert!(e < 2.0, "landmark {i}: {e:.2} mm");
            // On the ray: x/z and y/z are the annotation's.
            assert!((c.points[i].x / c.points[i].z - rays[i].x).abs() < 1e-9);
        }
        assert_eq!(c.points[5], truth[5]);
        assert!(c.rms_mm < 1.5, "{}", c.rms_mm);
    }

    #[test]
    fn unreliable_matches_stay_out_of_the_prior() {
        // Half the complete shapes have landmark 4 far too near, with low confidence.
        let mut shapes: Vec<_> = (0..8).map(|k| face(1.0, k)).collect();
        let mut reliable = vec![vec![true; 20]; 8];
        for s in 0..4 {
            shapes[s][4] *= 0.8;
            reliable[s][4] = false;
        }
        let truth = face(0.0, 99);
        let err = |prior: &ShapePrior| {
            let al = align_points(prior.mean(), &truth, FitKind::Similarity).unwrap();
            (al.transform.apply_point(&prior.mean()[4]) - truth[4]).norm()
        };
        let plain = ShapePrior::from_shapes(&some(&shapes), None).unwrap();
        let marked = ShapePrior::from_shapes(&some(&shapes), Some(&reliable)).unwrap();
        assert!(
            err(&plain) > 20.0,
            "the median alone is dragged: {:.1}",
            err(&plain)
        );
        assert!(err(&marked) < 2.0, "{:.2} mm", err(&marked));
    }

    #[test]
    fn errors_name_what_is_wrong() {
        let shapes: Vec<_> = (0..2).map(|k| face(1.0, k)).collect();
        let e = ShapePrior::from_shapes(&some(&shapes), None).unwrap_err();
        assert!(e.to_string().contains("at least 3"), "{e}");
        let prior =
            ShapePrior::from_shapes(&some(&[face(1.0, 1), face(1.0, 2), face(1.0, 3)]), None)
                .unwrap();
        let known = vec![None; 20];
        let rays = vec![Vector3::z(); 20];
        let e = prior.complete(&known, &rays, 25.0).unwrap_err();
        assert!(e.to_string().contains("only 0 of 20"), "{e}");
        let e = prior.complete(&known[..5], &rays, 25.0).unwrap_err();
        assert!(matches!(e, PriorError::PointCount { .. }), "{e}");
        let e = prior.complete(&known, &rays, f64::NAN).unwrap_err();
        assert!(e.to_string().contains("outlier threshold NaN"), "{e}");
    }
}
