//! What a take does with the frames the tracker lost, shared by the puppet and the
//! ARKit weights: hold the last found frame, go to rest, or use the frame anyway
//! ([`LostPolicy`]), and afterwards blend back instead of jumping ([`EaseBack`]).

/// What a frame the tracker reported lost shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LostPolicy {
    /// What the last found frame showed (the rest pose before the first one).
    #[default]
    Hold,
    /// The rest pose.
    Rest,
    /// The lost frame itself, as if it were found.
    Pose,
}

/// Blends back from what a run of lost frames showed: the `k`-th found frame after it
/// (`k` = 1 ..= `frames`) shows `shown + k / (frames + 1) · (own - shown)`; from frame
/// `frames + 1` on, its own values. `frames = 0` returns at once.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EaseBack {
    frames: usize,
    from: Option<(Vec<f64>, usize)>,
}

impl EaseBack {
    /// Blending back over `frames` found frames.
    pub fn new(frames: usize) -> Self {
        EaseBack { frames, from: None }
    }

    /// Whether the next found frame would be blended (a lost run was seen and not yet
    /// eased out), so that a caller can skip preparing its values otherwise.
    pub fn is_active(&self) -> bool {
        self.from.is_some()
    }

    /// A lost frame showed `shown` (the next found frames blend from it).
    pub fn lost(&mut self, shown: &[f64]) {
        self.from = Some((shown.to_vec(), 0));
    }

    /// A found frame's own `values`, blended in place when it follows a lost run.
    pub fn found(&mut self, values: &mut [f64]) {
        let Some((from, k)) = self.from.as_mut() else {
            return;
        };
        *k += 1;
        if *k > self.frames || from.len() != values.len() {
            self.from = None;
            return;
        }
        let a = *k as f64 / (self.frames + 1) as f64;
        for (v, f) in values.iter_mut().zip(from.iter()) {
            *v = f + a * (*v - f);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn found_frames_after_a_lost_run_blend_back_then_follow() {
        let mut e = EaseBack::new(3);
        let mut v = [4.0];
        e.found(&mut v);
        assert_eq!(v, [4.0], "no lost run: unchanged");
        e.lost(&[0.0]);
        let got: Vec<f64> = (0..5)
            .map(|_| {
                let mut v = [4.0];
                e.found(&mut v);
                v[0]
            })
            .collect();
        assert_eq!(got, [1.0, 2.0, 3.0, 4.0, 4.0]);
        let mut none = EaseBack::new(0);
        none.lost(&[0.0]);
        let mut v = [4.0];
        none.found(&mut v);
        assert_eq!(v, [4.0]);
    }
}
