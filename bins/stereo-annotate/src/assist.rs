//! Assisted annotation: starting a pair from points that already exist, so that the user
//! only corrects (the stereo crate stays free of AAMs; this crate may see both).
//!
//! - [`Template`]: the folder's saved pairs make a face template: the batch tool's
//!   robust shape prior ([`ShapePrior`]) of their 3D points once three are saved, the
//!   one saved shape before that; [`Template::predict`] places every unplaced landmark
//!   by the 2D similarity that maps the template's front view onto the landmarks placed
//!   so far (two clicks, e.g. the outer eye corners, are enough);
//! - [`aam_start`]: an AAM (`--model`) fitted to the left image from its face detector,
//!   as `aam-track` starts a video;
//! - the previous pair's left points are taken as they are (the window does that).

use std::path::Path;

use anyhow::{Context, Result, bail};
use facecap_aam::AamModel;
use facecap_aam::track::{FrameStatus, TrackSettings, Tracker};
use facecap_capture::Frame;
use facecap_core::frame_image::FrameImage;
use facecap_stereo::annotate::StereoAnnotator;
use facecap_stereo::prior::{MIN_PRIOR_SHAPES, ShapePrior};
use facecap_stereo::session::{PairSession, Placed};
use nalgebra::{Vector2, Vector3};

use crate::folder::AnnotationFolder;

/// A face template: per landmark a 3D point (mm, the left rectified camera's frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    /// The points.
    pub points: Vec<Vector3<f64>>,
    /// How many saved pairs it was made from.
    pub shapes: usize,
}

/// The 3D points of a saved pair's placements (mm), where matched and in front.
pub fn placed_points(
    ann: &StereoAnnotator,
    placed: &[Option<Placed>],
) -> Vec<Option<Vector3<f64>>> {
    placed
        .iter()
        .map(|p| {
            let m = p.as_ref()?.matched;
            ann.rectification
                .reproject(m.left.x, m.left.y, m.disparity)
                .filter(|q| q.z > 0.0 && m.disparity.is_finite())
        })
        .collect()
}

impl Template {
    /// The template of a folder's saved pairs (their `.matches.json`), `None` when no
    /// saved pair has every landmark.
    pub fn from_folder(
        folder: &AnnotationFolder,
        ann: &StereoAnnotator,
        landmarks: usize,
    ) -> Option<Template> {
        let mut shapes = Vec::new();
        for i in 0..folder.pairs.len() {
            let Ok(text) = std::fs::read_to_string(folder.file(i, "matches.json")) else {
                continue;
            };
            let Ok(placed) = PairSession::read_matches(&text, landmarks) else {
                continue;
            };
            let pts = placed_points(ann, &placed);
            if pts.iter().all(Option::is_some) {
                shapes.push(pts);
            }
        }
        Self::from_shapes(&shapes)
    }

    /// The template of complete 3D shapes.
    pub fn from_shapes(shapes: &[Vec<Option<Vector3<f64>>>]) -> Option<Template> {
        let first: Vec<Vector3<f64>> = shapes.first()?.iter().copied().collect::<Option<_>>()?;
        if shapes.len() >= MIN_PRIOR_SHAPES
            && let Ok(p) = ShapePrior::from_shapes(shapes, None)
        {
            return Some(Template {
                points: p.mean().to_vec(),
                shapes: shapes.len(),
            });
        }
        Some(Template {
            points: first,
            shapes: 1,
        })
    }

    /// Positions (original left pixels) for the landmarks not in `placed`, by the
    /// least-squares 2D similarity from the template's front view (x, y) to the placed
    /// landmarks' left points; `None` with fewer than two placed landmarks or when they
    /// coincide.
    pub fn predict(&self, placed: &[(usize, Vector2<f64>)]) -> Option<Vec<(usize, Vector2<f64>)>> {
        let pairs: Vec<(Vector2<f64>, Vector2<f64>)> = placed
            .iter()
            .filter(|(i, _)| *i < self.points.len())
            .map(|&(i, p)| (self.points[i].xy(), p))
            .collect();
        let (a, t) = similarity_2d(&pairs)?;
        let done: std::collections::HashSet<usize> = placed.iter().map(|p| p.0).collect();
        Some(
            (0..self.points.len())
                .filter(|i| !done.contains(i))
                .map(|i| {
                    let s = self.points[i].xy();
                    (
                        i,
                        Vector2::new(a.x * s.x - a.y * s.y, a.y * s.x + a.x * s.y) + t,
                    )
                })
                .collect(),
        )
    }
}

/// The least-squares similarity `q = A p + t` (A a scaled rotation `[a.x -a.y; a.y a.x]`)
/// of point pairs `(p, q)`, closed form (Umeyama 1991 in 2D); `None` for fewer than two
/// pairs or no spread.
pub fn similarity_2d(
    pairs: &[(Vector2<f64>, Vector2<f64>)],
) -> Option<(Vector2<f64>, Vector2<f64>)> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let cp = pairs.iter().map(|p| p.0).sum::<Vector2<f64>>() / n;
    let cq = pairs.iter().map(|p| p.1).sum::<Vector2<f64>>() / n;
    let (mut re, mut im, mut ss) = (0.0, 0.0, 0.0);
    for (p, q) in pairs {
        let (u, v) = (p - cp, q - cq);
        re += u.x * v.x + u.y * v.y;
        im += u.x * v.y - u.y * v.x;
        ss += u.norm_squared();
    }
    if ss.is_nan() || ss <= 1e-12 {
        return None;
    }
    let a = Vector2::new(re / ss, im / ss);
    let t = cq - Vector2::new(a.x * cp.x - a.y * cp.y, a.y * cp.x + a.x * cp.y);
    a.iter()
        .chain(t.iter())
        .all(|c| c.is_finite())
        .then_some((a, t))
}

/// An AAM's fit of the left image from its face detector: the landmarks (original left
/// pixels) and whether the model's loss test calls the fit found.
pub fn aam_start(
    model: &AamModel,
    left_image: &Path,
    landmarks: usize,
) -> Result<(Vec<Vector2<f64>>, bool)> {
    if model.shape.n_points != landmarks {
        bail!(
            "the model has {} landmarks, the scheme {landmarks}",
            model.shape.n_points
        );
    }
    let channels = model.settings.channels.frame_channels();
    let img = FrameImage::load(left_image, channels)?;
    let mut tracker = Tracker::new(model, TrackSettings::default())?;
    let tracked = tracker
        .track(&Frame::new(img, 0))
        .with_context(|| format!("fitting the model to {}", left_image.display()))?;
    let pts: Vec<Vector2<f64>> = tracked.fit.shape.points.iter().map(|p| p.xy()).collect();
    if !pts.iter().all(|p| p.iter().all(|c| c.is_finite())) {
        bail!("the model's fit is not finite");
    }
    Ok((pts, tracked.status != FrameStatus::Lost))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_similarity_of_two_or_more_points_is_exact() {
        let (a, t) = (Vector2::new(1.2, -0.5), Vector2::new(30.0, -7.0));
        let map = |p: Vector2<f64>| Vector2::new(a.x * p.x - a.y * p.y, a.y * p.x + a.x * p.y) + t;
        let ps = [
            Vector2::new(0.0, 0.0),
            Vector2::new(10.0, 1.0),
            Vector2::new(3.0, 8.0),
        ];
        for k in 2..=3 {
            let pairs: Vec<_> = ps[..k].iter().map(|&p| (p, map(p))).collect();
            let (a2, t2) = similarity_2d(&pairs).unwrap();
            assert!((a2 - a).norm() < 1e-12 && (t2 - t).norm() < 1e-10);
        }
        assert!(similarity_2d(&[(ps[0], ps[1])]).is_none());
        assert!(similarity_2d(&[(ps[0], ps[1]), (ps[0], ps[2])]).is_none());
        // A template placed by two of its points predicts the others.
        let template = Template {
            points: ps.iter().map(|p| Vector3::new(p.x, p.y, 500.0)).collect(),
            shapes: 1,
        };
        let got = template
            .predict(&[(0, map(ps[0])), (1, map(ps[1]))])
            .unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, 2);
        assert!((got[0].1 - map(ps[2])).norm() < 1e-9);
    }
}
