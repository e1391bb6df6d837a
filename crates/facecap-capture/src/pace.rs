//! A finished source played as a camera delivers: each frame released at its time in
//! real time after the first, and frames whose time has passed while the consumer was
//! busy skipped, as a camera's driver skips the frames nobody took. A recording or a
//! generated sequence then goes through the live path (`aam-track --realtime`) exactly as
//! a camera's frames would, and a test can measure whether tracking keeps up.

use std::time::{Duration, Instant};

use crate::error::CaptureError;
use crate::frame::{Frame, FrameSource};

/// `source` played in real time by its frames' timestamps.
#[derive(Debug)]
pub struct Paced<S> {
    source: S,
    start: Option<(Instant, Duration)>,
    pending: Option<Result<Frame, CaptureError>>,
    skipped: u64,
}

impl<S: FrameSource> Paced<S> {
    /// Plays `source` (frames without a timestamp are passed on at once).
    pub fn new(source: S) -> Self {
        Paced {
            source,
            start: None,
            pending: None,
            skipped: 0,
        }
    }

    /// Frames skipped because the next one was already due when they were.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    fn due(&self, f: &Frame) -> Option<Instant> {
        let (wall, t0) = self.start?;
        Some(wall + f.timestamp?.saturating_sub(t0))
    }
}

impl<S: FrameSource> Iterator for Paced<S> {
    type Item = Result<Frame, CaptureError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let item = match self.pending.take() {
                Some(i) => i,
                None => self.source.next()?,
            };
            let frame = match item {
                Ok(f) => f,
                Err(e) => return Some(Err(e)),
            };
            let Some(t) = frame.timestamp else {
                return Some(Ok(frame));
            };
            let Some(due) = self.due(&frame) else {
                self.start = Some((Instant::now(), t));
                return Some(Ok(frame));
            };
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
                return Some(Ok(frame));
            }
            // Late: if the next frame is due as well, this one is gone.
            self.pending = self.source.next();
            let next_due = match &self.pending {
                Some(Ok(n)) => self.due(n),
                _ => None,
            };
            if next_due.is_some_and(|d| d <= now) {
                self.skipped += 1;
                continue;
            }
            return Some(Ok(frame));
        }
    }
}

impl<S: FrameSource> FrameSource for Paced<S> {
    fn fps(&self) -> Option<f64> {
        self.source.fps()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::FrameList;
    use facecap_core::frame_image::FrameImage;
    use facecap_core::imageops::ImageF32;

    fn at(i: u64, ms: u64) -> Result<Frame, CaptureError> {
        let mut f = Frame::new(FrameImage::Grey(ImageF32::new(1, 1)), i);
        f.timestamp = Some(Duration::from_millis(ms));
        Ok(f)
    }

    #[test]
    fn frames_come_at_their_times_and_a_slow_consumer_loses_the_ones_it_missed() {
        let frames = FrameList::new((0..10).map(|i| at(i, i * 20)));
        let mut p = Paced::new(frames);
        let t0 = Instant::now();
        let first: Vec<u64> = p.by_ref().take(3).map(|f| f.unwrap().index).collect();
        assert_eq!(first, [0, 1, 2]);
        let e = t0.elapsed();
        assert!(e >= Duration::from_millis(40), "{e:?}");
        // Busy for 70 ms (frames 3..5 come due meanwhile; 3 and 4 are missed).
        std::thread::sleep(Duration::from_millis(70));
        let next = p.next().unwrap().unwrap().index;
        assert!(next >= 5, "{next}");
        assert_eq!(p.skipped(), next - 3);
        let rest: Vec<u64> = p.by_ref().map(|f| f.unwrap().index).collect();
        assert_eq!(*rest.last().unwrap(), 9);
        assert!(t0.elapsed() >= Duration::from_millis(180));
    }
}
