//! A puppet posed frame by frame as tracked shapes arrive (the one-process live
//! pipeline): the first found frame, or the first after [`LivePuppet::reset_neutral`], is
//! the actor's neutral; a lost frame shows what the last found one did (the rest pose
//! before any), and the found frames after a loss blend back from it
//! ([`crate::take::EaseBack`]) instead of jumping.

use facecap_core::procrustes::FitKind;
use facecap_core::shape::Shape3;
use nalgebra::Vector3;

use crate::take::EaseBack;
use crate::{Animator, Puppet, PuppetError, to_puppet_axes};

/// What a frame showed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shown {
    /// Posed by its own shape.
    Posed,
    /// Posed, blended back from a lost run.
    Easing,
    /// Lost: the last found pose (or the rest pose).
    Held,
}

/// A puppet driven live.
#[derive(Debug, Clone)]
pub struct LivePuppet {
    puppet: Puppet,
    align_on: Option<Vec<usize>>,
    animator: Option<Animator>,
    last: Option<Vec<[f32; 3]>>,
    ease: EaseBack,
    posed: Vec<Vector3<f32>>,
}

impl LivePuppet {
    /// Drives `puppet`, aligning frames on the landmarks `align_on` (all: `None`), easing
    /// back over `ease_frames` found frames after a loss.
    pub fn new(puppet: Puppet, align_on: Option<Vec<usize>>, ease_frames: usize) -> Self {
        LivePuppet {
            puppet,
            align_on,
            animator: None,
            last: None,
            ease: EaseBack::new(ease_frames),
            posed: Vec::new(),
        }
    }

    /// The puppet.
    pub fn puppet(&self) -> &Puppet {
        &self.puppet
    }

    /// The next found frame becomes the actor's neutral.
    pub fn reset_neutral(&mut self) {
        self.animator = None;
    }

    /// The rest pose.
    pub fn rest(&self) -> Vec<[f32; 3]> {
        self.puppet
            .mesh
            .positions
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect()
    }

    /// The puppet's vertices for one tracked frame: `shape` in coordinates relative to a
    /// `width × height` frame (as `aam-track` writes them), `lost` as the tracker said.
    pub fn frame(
        &mut self,
        shape: &Shape3,
        width: f64,
        height: f64,
        lost: bool,
    ) -> Result<(Vec<[f32; 3]>, Shown), PuppetError> {
        if lost {
            let shown = self.last.clone().unwrap_or_else(|| self.rest());
            self.ease.lost(&flat(&shown));
            return Ok((shown, Shown::Held));
        }
        let control = to_puppet_axes(shape, width, height);
        let animator = match &mut self.animator {
            Some(a) => &*a,
            slot @ None => slot.insert(Animator::with_alignment(
                &self.puppet.l_base,
                &control,
                FitKind::Similarity,
                self.align_on.clone(),
            )?),
        };
        let t = animator.translations(&control)?;
        self.puppet.pose_into(&t, &mut self.posed)?;
        if let Some(v) = self
            .posed
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(PuppetError::Invalid(format!(
                "the deformer moved vertex {v} to a non-finite position"
            )));
        }
        let mut p: Vec<[f32; 3]> = self.posed.iter().map(|p| [p.x, p.y, p.z]).collect();
        let mut shown = Shown::Posed;
        if self.ease.is_active() {
            let mut v = flat(&p);
            self.ease.found(&mut v);
            // Still active after it: this frame was blended (the one that ends the
            // blend shows its own pose).
            if self.ease.is_active() {
                shown = Shown::Easing;
                for (q, c) in p.iter_mut().zip(v.chunks_exact(3)) {
                    *q = [c[0] as f32, c[1] as f32, c[2] as f32];
                }
            }
        }
        self.last = Some(p.clone());
        Ok((p, shown))
    }
}

fn flat(p: &[[f32; 3]]) -> Vec<f64> {
    p.iter().flatten().map(|&v| f64::from(v)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DeformKind, Strings};
    use facecap_mesh::TriMesh;

    fn sample() -> Option<LivePuppet> {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/puppet");
        let mesh = TriMesh::load_obj(root.join("head.obj")).ok()?;
        let strings = Strings::read(root.join("head.strings")).ok()?;
        let puppet = Puppet::bind(mesh, strings, None, DeformKind::default()).ok()?;
        Some(LivePuppet::new(puppet, None, 2))
    }

    /// The puppet's neutral landmarks as a control shape relative to a 640x480 frame,
    /// moved by `dy` (relative units) at landmark `k`.
    fn control(p: &LivePuppet, k: usize, dy: f64) -> Shape3 {
        let l = &p.puppet().l_base;
        let (lo, hi) = l.iter().fold(
            (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN)),
            |(a, b), q| (a.inf(q), b.sup(q)),
        );
        let s = 0.5 / (hi - lo).x.max((hi - lo).y);
        let pts: Vec<Vector3<f64>> = l
            .iter()
            .enumerate()
            .map(|(i, q)| {
                // Image axes: y down.
                let mut v = Vector3::new(
                    0.25 + (q.x - lo.x) * s,
                    0.75 - (q.y - lo.y) * s,
                    (q.z - lo.z) * s * 640.0,
                );
                if i == k {
                    v.y += dy;
                }
                v
            })
            .collect();
        Shape3::from_points(pts, facecap_core::shape::Coordinates::Relative)
    }

    #[test]
    fn a_lost_frame_holds_the_last_pose_and_the_next_found_ones_ease_back() {
        let Some(mut p) = sample() else { return };
        let rest = p.rest();
        // The first found frame is the neutral: the rest pose again (within rounding).
        let (first, _) = p.frame(&control(&p, 0, 0.0), 640.0, 480.0, false).unwrap();
        let off = |a: &[[f32; 3]], b: &[[f32; 3]]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (0..3).map(|k| (x[k] - y[k]).abs()).fold(0.0f32, f32::max))
                .fold(0.0f32, f32::max)
        };
        assert!(off(&first, &rest) < 1e-3, "{}", off(&first, &rest));
        // A moved landmark moves the mesh; a lost frame then holds that pose.
        let moved = control(&p, 0, 0.02);
        let (m, how) = p.frame(&moved, 640.0, 480.0, false).unwrap();
        assert_eq!(how, Shown::Posed);
        assert!(off(&m, &rest) > 0.1);
        let (h, how) = p.frame(&control(&p, 0, 0.0), 640.0, 480.0, true).unwrap();
        assert_eq!((off(&h, &m), how), (0.0, Shown::Held));
        // Back at neutral: two easing frames (1/3, 2/3 of the way), then its own pose.
        let (e1, how) = p.frame(&control(&p, 0, 0.0), 640.0, 480.0, false).unwrap();
        assert_eq!(how, Shown::Easing);
        let expect = |a: f32| -> Vec<[f32; 3]> {
            m.iter()
                .zip(&first)
                .map(|(x, y)| {
                    [
                        x[0] + a * (y[0] - x[0]),
                        x[1] + a * (y[1] - x[1]),
                        x[2] + a * (y[2] - x[2]),
                    ]
                })
                .collect()
        };
        assert!(off(&e1, &expect(1.0 / 3.0)) < 1e-3);
        let (_, how) = p.frame(&control(&p, 0, 0.0), 640.0, 480.0, false).unwrap();
        assert_eq!(how, Shown::Easing);
        let (own, how) = p.frame(&control(&p, 0, 0.0), 640.0, 480.0, false).unwrap();
        assert_eq!(how, Shown::Posed);
        assert!(off(&own, &first) < 1e-3);
        // A new neutral: the moved shape now shows the rest pose.
        p.reset_neutral();
        let (n, _) = p.frame(&moved, 640.0, 480.0, false).unwrap();
        assert!(off(&n, &rest) < 1e-3);
        // Lost before anything was found: the rest pose, and the first found frames
        // ease in from it.
        let Some(mut q) = sample() else { return };
        let (held, how) = q.frame(&moved, 640.0, 480.0, true).unwrap();
        assert_eq!((held == rest, how), (true, Shown::Held));
        assert_eq!(
            q.frame(&moved, 640.0, 480.0, false).unwrap().1,
            Shown::Easing
        );
    }
}
