//! Stereo from cameras: two cameras paired by their frames' times ([`TimePaired`]), and
//! one camera that sends both views side by side in each frame ([`SideBySide`]).
//!
//! Two cameras do not take their frames at the same instants, and either may skip a
//! frame. [`TimePaired`] keeps the next frame of each; when their times are within the
//! skew limit they are a pair, otherwise the earlier one can have no partner any more
//! (every later frame of the other camera is later still) and is dropped. Both cameras'
//! times must be on one clock from one epoch: two V4L2 cameras' timestamps are both on
//! the kernel's monotonic clock, and [`crate::Camera::set_epoch`] gives them one epoch.

use std::time::Duration;

use facecap_core::frame_image::FrameImage;
use facecap_core::imageops::ImageF32;

use crate::error::CaptureError;
use crate::frame::{Frame, FrameSource};
use crate::stereo::{StereoFrame, StereoSource};

/// What pairing did so far.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairingStats {
    /// Pairs made.
    pub pairs: u64,
    /// Left frames dropped without a partner within the limit.
    pub dropped_left: u64,
    /// Right frames dropped without a partner within the limit.
    pub dropped_right: u64,
    /// Frames either camera dropped as damaged.
    pub damaged: u64,
    /// The largest skew of a pair made.
    pub max_skew: Duration,
    /// The sum of the pairs' skews (for the mean).
    pub total_skew: Duration,
}

impl PairingStats {
    /// The mean skew of the pairs made.
    pub fn mean_skew(&self) -> Duration {
        if self.pairs == 0 {
            Duration::ZERO
        } else {
            self.total_skew / self.pairs.min(u64::from(u32::MAX)) as u32
        }
    }
}

/// Two frame sources paired by their frames' timestamps, pairs further apart than the
/// limit dropped. A frame without a timestamp is an error (these cannot be paired by
/// time; pair recorded folders in order with [`crate::Paired`]). A damaged frame of
/// either side is counted and skipped; any other error of a side is passed on and ends
/// the pairing, as does either side's end.
#[derive(Debug)]
pub struct TimePaired<L, R> {
    left: L,
    right: R,
    max_skew: Duration,
    next_left: Option<Frame>,
    next_right: Option<Frame>,
    stats: PairingStats,
    done: bool,
}

/// The default skew limit: a third of a frame at 30 frames a second.
pub const DEFAULT_MAX_SKEW: Duration = Duration::from_millis(11);

impl<L: FrameSource, R: FrameSource> TimePaired<L, R> {
    /// Pairs `left` and `right` within `max_skew`.
    pub fn new(left: L, right: R, max_skew: Duration) -> Self {
        TimePaired {
            left,
            right,
            max_skew,
            next_left: None,
            next_right: None,
            stats: PairingStats::default(),
            done: false,
        }
    }

    /// What pairing did so far.
    pub fn stats(&self) -> PairingStats {
        self.stats
    }

    /// The two sources.
    pub fn sources(&self) -> (&L, &R) {
        (&self.left, &self.right)
    }
}

/// The next usable frame of one side: `Ok(None)` at its end.
fn pull<S: FrameSource>(
    src: &mut S,
    side: &'static str,
    damaged: &mut u64,
) -> Result<Option<Frame>, CaptureError> {
    loop {
        match src.next() {
            None => return Ok(None),
            Some(Err(e)) if e.is_dropped_frame() => *damaged += 1,
            Some(Err(e)) => return Err(e),
            Some(Ok(f)) if f.timestamp.is_none() => {
                return Err(CaptureError::Camera {
                    device: format!("{side} source"),
                    message: format!(
                        "frame {} has no timestamp: frames are paired by time",
                        f.name
                    ),
                });
            }
            Some(Ok(f)) => return Ok(Some(f)),
        }
    }
}

impl<L: FrameSource, R: FrameSource> Iterator for TimePaired<L, R> {
    type Item = Result<StereoFrame, CaptureError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        loop {
            if self.next_left.is_none() {
                match pull(&mut self.left, "left", &mut self.stats.damaged) {
                    Ok(f) => self.next_left = f,
                    Err(e) => {
                        self.done = true;
                        return Some(Err(e));
                    }
                }
            }
            if self.next_right.is_none() {
                match pull(&mut self.right, "right", &mut self.stats.damaged) {
                    Ok(f) => self.next_right = f,
                    Err(e) => {
                        self.done = true;
                        return Some(Err(e));
                    }
                }
            }
            let (Some(l), Some(r)) = (&self.next_left, &self.next_right) else {
                self.done = true;
                return None;
            };
            // Both are timed (pull refuses frames without a time).
            let (tl, tr) = (
                l.timestamp.unwrap_or_default(),
                r.timestamp.unwrap_or_default(),
            );
            let skew = tl.abs_diff(tr);
            if skew <= self.max_skew {
                let (Some(left), Some(right)) = (self.next_left.take(), self.next_right.take())
                else {
                    continue;
                };
                let index = self.stats.pairs;
                self.stats.pairs += 1;
                self.stats.max_skew = self.stats.max_skew.max(skew);
                self.stats.total_skew += skew;
                return Some(Ok(StereoFrame { index, left, right }));
            }
            // The earlier frame has no partner left: drop it.
            if tl < tr {
                self.next_left = None;
                self.stats.dropped_left += 1;
            } else {
                self.next_right = None;
                self.stats.dropped_right += 1;
            }
        }
    }
}

impl<L: FrameSource, R: FrameSource> StereoSource for TimePaired<L, R> {
    fn fps(&self) -> Option<f64> {
        match (self.left.fps(), self.right.fps()) {
            (Some(a), Some(b)) => Some(a.min(b)),
            _ => None,
        }
    }
    fn pairing_stats(&self) -> Option<PairingStats> {
        Some(self.stats())
    }
}

/// One camera whose frames hold the left view in their left half and the right view in
/// their right half (UVC stereo cameras, e.g. 2560x720 for two 1280x720 views), as
/// stereo pairs. Both views get the frame's name, index and time.
#[derive(Debug)]
pub struct SideBySide<S> {
    source: S,
    swap: bool,
}

impl<S: FrameSource> SideBySide<S> {
    /// Splits `source`'s frames.
    pub fn new(source: S) -> Self {
        SideBySide {
            source,
            swap: false,
        }
    }

    /// The left view is the frame's right half (cameras that send the right view first).
    pub fn swapped(mut self, swap: bool) -> Self {
        self.swap = swap;
        self
    }

    /// The source.
    pub fn source(&self) -> &S {
        &self.source
    }
}

/// The columns `x0..x0 + w` of an image.
fn columns(image: &FrameImage, x0: usize, w: usize) -> FrameImage {
    let (_, h) = image.size();
    match image {
        FrameImage::Grey(g) => {
            let width = g.width();
            let mut data = Vec::with_capacity(w * h);
            for row in g.data().chunks_exact(width) {
                data.extend_from_slice(&row[x0..x0 + w]);
            }
            FrameImage::Grey(ImageF32::from_vec(w, h, data).unwrap_or_else(|_| ImageF32::new(w, h)))
        }
        FrameImage::Rgb(c) => {
            let width = c.width() as usize;
            let mut data = Vec::with_capacity(w * h * 3);
            for row in c.as_raw().chunks_exact(width * 3) {
                data.extend_from_slice(&row[x0 * 3..(x0 + w) * 3]);
            }
            let (wu, hu) = (w as u32, h as u32);
            FrameImage::Rgb(
                facecap_core::frame_image::RgbF32::from_raw(wu, hu, data)
                    .unwrap_or_else(|| facecap_core::frame_image::RgbF32::new(wu, hu)),
            )
        }
    }
}

/// A side-by-side frame's two views, left then right (`swap`: the other way round).
pub fn split_side_by_side(frame: Frame, swap: bool) -> Result<StereoFrame, CaptureError> {
    let (w, _) = frame.image.size();
    if w % 2 == 1 || w == 0 {
        return Err(CaptureError::OddSideBySide {
            index: frame.index,
            width: w,
        });
    }
    let half = w / 2;
    let a = columns(&frame.image, 0, half);
    let b = columns(&frame.image, half, half);
    let (l, r) = if swap { (b, a) } else { (a, b) };
    let index = frame.index;
    let left = Frame {
        image: l,
        ..frame.clone()
    };
    let right = Frame { image: r, ..frame };
    Ok(StereoFrame { index, left, right })
}

impl<S: FrameSource> Iterator for SideBySide<S> {
    type Item = Result<StereoFrame, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        Some(
            self.source
                .next()?
                .and_then(|f| split_side_by_side(f, self.swap)),
        )
    }
}

impl<S: FrameSource> StereoSource for SideBySide<S> {
    fn len_hint(&self) -> Option<usize> {
        self.source.len_hint()
    }
    fn fps(&self) -> Option<f64> {
        self.source.fps()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::FrameList;

    /// A 1x1 frame whose value is `id`, at `ms`.
    fn at(id: u64, ms: f64) -> Result<Frame, CaptureError> {
        let mut f = Frame::new(
            FrameImage::Grey(ImageF32::from_vec(1, 1, vec![id as f32]).unwrap()),
            id,
        );
        f.timestamp = Some(Duration::from_secs_f64(ms / 1000.0));
        Ok(f)
    }

    fn id(f: &Frame) -> u64 {
        match &f.image {
            FrameImage::Grey(g) => g.data()[0] as u64,
            FrameImage::Rgb(_) => unreachable!(),
        }
    }

    fn pairs<L: FrameSource, R: FrameSource>(p: &mut TimePaired<L, R>) -> Vec<(u64, u64)> {
        p.by_ref()
            .map(|s| {
                let s = s.unwrap_or_else(|e| panic!("{e}"));
                (id(&s.left), id(&s.right))
            })
            .collect()
    }

    /// A deterministic jitter in -2..2 ms.
    fn jitter(i: u64, seed: u64) -> f64 {
        let h = (i.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ seed).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        (h >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
    }

    #[test]
    fn jittered_cameras_pair_frame_by_frame_and_drops_lose_only_their_pairs() {
        let period = 1000.0 / 30.0;
        let left = FrameList::new((0..60).map(|i| at(i, i as f64 * period + jitter(i, 1))));
        // The right camera runs 5 ms late and skips frames 10, 11 and 40.
        let right = FrameList::new(
            (0..60)
                .filter(|i| ![10, 11, 40].contains(i))
                .map(|i| at(i, i as f64 * period + 5.0 + jitter(i, 2))),
        );
        let mut p = TimePaired::new(left, right, DEFAULT_MAX_SKEW);
        let got = pairs(&mut p);
        let want: Vec<(u64, u64)> = (0..60)
            .filter(|i| ![10, 11, 40].contains(i))
            .map(|i| (i, i))
            .collect();
        assert_eq!(got, want);
        let s = p.stats();
        assert_eq!((s.pairs, s.dropped_left, s.dropped_right), (57, 3, 0));
        assert!(s.max_skew <= Duration::from_millis(9), "{:?}", s.max_skew);
        assert!(
            s.mean_skew() >= Duration::from_millis(3),
            "{:?}",
            s.mean_skew()
        );
    }

    #[test]
    fn a_camera_at_half_the_rate_pairs_with_every_other_frame() {
        let period = 1000.0 / 30.0;
        let left = FrameList::new((0..30).map(|i| at(i, i as f64 * period + 1.0)));
        let right = FrameList::new((0..15).map(|i| at(100 + i, i as f64 * 2.0 * period)));
        let mut p = TimePaired::new(left, right, DEFAULT_MAX_SKEW);
        let got = pairs(&mut p);
        let want: Vec<(u64, u64)> = (0..15).map(|i| (2 * i, 100 + i)).collect();
        assert_eq!(got, want);
        // Left frame 29 waits for a right frame that never comes: not counted as dropped.
        assert_eq!((p.stats().dropped_left, p.stats().dropped_right), (14, 0));
        // The same figures through a boxed stereo source (how a binary holds one).
        let boxed: Box<dyn StereoSource> = Box::new(p);
        assert_eq!(boxed.pairing_stats().map(|s| s.dropped_left), Some(14));
    }

    #[test]
    fn pairs_beyond_the_limit_are_dropped_and_damaged_frames_skipped() {
        // Right is 20 ms off from left everywhere: nothing pairs within 11 ms.
        let left = FrameList::new((0..5).map(|i| at(i, i as f64 * 40.0)));
        let right = FrameList::new((0..5).map(|i| at(i, i as f64 * 40.0 + 20.0)));
        let mut p = TimePaired::new(left, right, DEFAULT_MAX_SKEW);
        assert!(pairs(&mut p).is_empty());
        assert_eq!(p.stats().dropped_left + p.stats().dropped_right, 9);
        // Within 25 ms they pair.
        let left = FrameList::new((0..5).map(|i| at(i, i as f64 * 40.0)));
        let damaged = Err(CaptureError::DroppedFrame {
            device: "/dev/video1".into(),
            index: 2,
            reason: "damaged".into(),
        });
        let right = FrameList::new((0..5).map(|i| {
            if i == 2 {
                damaged_clone(&damaged)
            } else {
                at(i, i as f64 * 40.0 + 20.0)
            }
        }));
        let mut p = TimePaired::new(left, right, Duration::from_millis(25));
        assert_eq!(pairs(&mut p), [(0, 0), (1, 1), (3, 3), (4, 4)]);
        assert_eq!((p.stats().damaged, p.stats().dropped_left), (1, 1));
    }

    fn damaged_clone(e: &Result<Frame, CaptureError>) -> Result<Frame, CaptureError> {
        match e {
            Err(CaptureError::DroppedFrame {
                device,
                index,
                reason,
            }) => Err(CaptureError::DroppedFrame {
                device: device.clone(),
                index: *index,
                reason: reason.clone(),
            }),
            _ => unreachable!(),
        }
    }

    #[test]
    fn a_stopped_side_or_an_untimed_frame_ends_the_pairing_with_its_error() {
        let left = FrameList::new([at(0, 0.0), at(1, 33.0)]);
        let right = FrameList::new([
            at(0, 1.0),
            Err(CaptureError::CameraStopped {
                device: "/dev/video2".into(),
                reason: "is gone (unplugged?)".into(),
            }),
        ]);
        let mut p = TimePaired::new(left, right, DEFAULT_MAX_SKEW);
        assert!(p.next().is_some_and(|r| r.is_ok()));
        let e = p.next().and_then(|r| r.err()).map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("camera /dev/video2 stopped: is gone (unplugged?)")
        );
        assert!(p.next().is_none());
        let untimed = Ok(Frame::new(FrameImage::Grey(ImageF32::new(1, 1)), 0));
        let mut p = TimePaired::new(
            FrameList::new([untimed]),
            FrameList::new([at(0, 0.0)]),
            DEFAULT_MAX_SKEW,
        );
        let e = p
            .next()
            .and_then(|r| r.err())
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("has no timestamp"), "{e}");
    }

    #[test]
    fn side_by_side_frames_split_into_their_halves() {
        // 4x2 grey: columns 0,1 | 2,3.
        let data = vec![0.0, 1.0, 2.0, 3.0, 10.0, 11.0, 12.0, 13.0];
        let mut f = Frame::new(FrameImage::Grey(ImageF32::from_vec(4, 2, data).unwrap()), 7);
        f.timestamp = Some(Duration::from_millis(70));
        let mut s = SideBySide::new(FrameList::new([Ok(f.clone())]));
        let p = s.next().and_then(|r| r.ok()).expect("a pair");
        let grey = |f: &Frame| match &f.image {
            FrameImage::Grey(g) => (g.width(), g.data().to_vec()),
            FrameImage::Rgb(_) => unreachable!(),
        };
        assert_eq!(grey(&p.left), (2, vec![0.0, 1.0, 10.0, 11.0]));
        assert_eq!(grey(&p.right), (2, vec![2.0, 3.0, 12.0, 13.0]));
        assert_eq!(
            (p.index, p.left.timestamp, p.skew()),
            (7, Some(Duration::from_millis(70)), Some(Duration::ZERO))
        );
        let swapped = split_side_by_side(f.clone(), true).unwrap();
        assert_eq!(grey(&swapped.left).1, [2.0, 3.0, 12.0, 13.0]);
        // RGB: the same columns of each channel.
        let rgb = facecap_core::frame_image::RgbF32::from_fn(4, 1, |x, _| {
            image::Rgb([x as f32, 10.0 + x as f32, 20.0 + x as f32])
        });
        let p = split_side_by_side(Frame::new(FrameImage::Rgb(rgb), 0), false).unwrap();
        let FrameImage::Rgb(r) = &p.right.image else {
            unreachable!()
        };
        assert_eq!(r.as_raw(), &[2.0, 12.0, 22.0, 3.0, 13.0, 23.0]);
        // An odd width cannot be split.
        let odd = Frame::new(FrameImage::Grey(ImageF32::new(5, 2)), 3);
        let e = split_side_by_side(odd, false).err().map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("frame 3 is 5 pixels wide: a side-by-side stereo frame needs an even width")
        );
    }
}
