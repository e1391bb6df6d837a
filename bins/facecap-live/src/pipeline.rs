//! The tracking thread: takes frames from a source as they come, tracks and smooths
//! them, and leaves the latest in a slot for the window. The window takes what is there
//! when it draws: when it is slower than the camera, the frames it did not take are
//! replaced, never queued, so the latency does not grow (they are counted as not shown).

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use facecap_aam::track::{FrameStatus, Tracker};
use facecap_capture::FrameSource;
use facecap_core::frame_image::FrameImage;
use facecap_core::shape::Shape3;
use facecap_core::smooth::{LandmarkSmoother, OneEuroSettings};

/// One tracked frame, ready to show.
#[derive(Debug, Clone)]
pub struct Tracked {
    /// Frames tracked before it (its position in the take).
    pub seq: u64,
    /// The frame's name.
    pub name: String,
    /// Its image.
    pub image: FrameImage,
    /// The fitted landmarks in pixels (smoothed when smoothing is on).
    pub points: Vec<[f32; 2]>,
    /// The same, relative to the frame (x, y) with z in pixels, as `aam-track` writes.
    pub relative: Shape3,
    /// The frame's size.
    pub size: (u32, u32),
    /// Whether the tracker lost the face.
    pub lost: bool,
    /// Why it was lost (`no-face`, `poor-fit`).
    pub why: Option<&'static str>,
    /// When the frame came out of the source.
    pub arrived: Instant,
    /// Time the tracker took, milliseconds.
    pub track_ms: f64,
}

/// What the two threads share.
#[derive(Debug, Default)]
pub struct Shared {
    /// The latest tracked frame not yet taken by the window.
    pub latest: Mutex<Option<Tracked>>,
    /// The window asks for the tracker to start afresh (key R).
    pub reinit: AtomicBool,
    /// Smoothing on (key S toggles it).
    pub smoothing: AtomicBool,
    /// The window has closed: the thread stops.
    pub stop: AtomicBool,
    /// Why the source ended, once it has.
    pub ended: Mutex<Option<String>>,
    /// Frames tracked.
    pub tracked: AtomicU64,
    /// Tracked frames replaced in the slot before the window took them.
    pub replaced: AtomicU64,
    /// Damaged frames the source dropped.
    pub damaged: AtomicU64,
}

impl Shared {
    /// Takes the latest tracked frame, if there is a new one.
    pub fn take(&self) -> Option<Tracked> {
        self.latest.lock().ok()?.take()
    }

    /// Why the source ended, if it has.
    pub fn ended(&self) -> Option<String> {
        self.ended.lock().ok()?.clone()
    }
}

/// The frame rate smoothing assumes where frames have no times.
const DEFAULT_FPS: f64 = 30.0;

/// Tracks `source` until it ends or the window closes.
pub fn run(
    mut source: impl FrameSource,
    mut tracker: Tracker<'_>,
    smooth: OneEuroSettings,
    shared: &Shared,
) {
    let mut smoother = LandmarkSmoother::new(smooth);
    let mut last_time: Option<f64> = None;
    let fps = source.fps().unwrap_or(DEFAULT_FPS);
    let end = |why: String| {
        if let Ok(mut e) = shared.ended.lock() {
            *e = Some(why);
        }
    };
    loop {
        if shared.stop.load(Ordering::SeqCst) {
            return;
        }
        let frame = match source.next() {
            None => return end("the source ended".to_string()),
            Some(Err(e)) if e.is_dropped_frame() => {
                shared.damaged.fetch_add(1, Ordering::SeqCst);
                continue;
            }
            Some(Err(e)) => return end(e.to_string()),
            Some(Ok(f)) => f,
        };
        let arrived = Instant::now();
        if shared.reinit.swap(false, Ordering::SeqCst) {
            tracker.reset();
            smoother.reset();
        }
        let tracked = match tracker.track(&frame) {
            Ok(t) => t,
            Err(e) => return end(format!("frame {}: {e}", frame.name)),
        };
        let (w, h) = frame.image.size();
        let lost = tracked.status == FrameStatus::Lost;
        let mut shape = tracked.fit.shape.clone();
        if lost || !shared.smoothing.load(Ordering::SeqCst) {
            smoother.reset();
            last_time = None;
        } else {
            let t = frame.seconds();
            let dt = match (t, last_time) {
                (Some(t), Some(l)) if t > l => t - l,
                _ => 1.0 / fps,
            };
            last_time = t;
            smoother.smooth(&mut shape.points, dt);
        }
        let relative = match shape.to_relative(w as u32, h as u32) {
            Ok(r) => r,
            Err(e) => return end(format!("frame {}: {e}", frame.name)),
        };
        let seq = shared.tracked.fetch_add(1, Ordering::SeqCst);
        let out = Tracked {
            seq,
            name: frame.name,
            image: frame.image,
            points: shape
                .points
                .iter()
                .map(|p| [p.x as f32, p.y as f32])
                .collect(),
            relative,
            size: (w as u32, h as u32),
            lost,
            why: tracked.reason.map(|r| r.as_str()),
            arrived,
            track_ms: tracked.seconds * 1e3,
        };
        if let Ok(mut slot) = shared.latest.lock()
            && slot.replace(out).is_some()
        {
            shared.replaced.fetch_add(1, Ordering::SeqCst);
        }
    }
}

/// The take's figures at the end.
#[derive(Debug, Clone, Default)]
pub struct Figures {
    /// Frames shown (a posed puppet drawn).
    pub shown: u64,
    /// Latency of each frame shown, from leaving the source to its puppet drawn, ms.
    pub latency_ms: Vec<f64>,
    /// Tracking time of each frame shown, ms.
    pub track_ms: Vec<f64>,
    /// Wall time from the first frame shown to the last, seconds.
    pub span_s: f64,
}

impl Figures {
    /// The mean and the 95th percentile of a list.
    pub fn mean_p95(v: &[f64]) -> (f64, f64) {
        if v.is_empty() {
            return (f64::NAN, f64::NAN);
        }
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let p95 = s[((s.len() as f64 * 0.95).ceil() as usize).clamp(1, s.len()) - 1];
        (v.iter().sum::<f64>() / v.len() as f64, p95)
    }
}
