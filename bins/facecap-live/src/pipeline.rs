//! The two worker threads. The tracking thread takes frames from a source as they come,
//! tracks and smooths them and hands the latest to the puppet thread, which poses the
//! puppet and draws it off screen as soon as a frame is there, and leaves the result in
//! a slot for the window. Each stage takes the newest frame when it is free: a frame a
//! slower stage had no time for is replaced, never queued, so the latency does not grow
//! (such frames are counted as not shown). The window only uploads the two pictures.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

use facecap_puppet::live::{LivePuppet, Shown};
use facecap_render::{BackendChoice, Camera, Overlay, RenderOptions, Renderer};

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

/// A tracked frame with its puppet posed and drawn.
#[derive(Debug, Clone)]
pub struct Posed {
    /// The tracked frame.
    pub tracked: Tracked,
    /// The puppet drawn (none where it could not be: [`Shared::puppet_error`] says why).
    pub puppet: Option<image::RgbaImage>,
    /// How the puppet was posed.
    pub how: Shown,
    /// When the puppet picture was ready.
    pub ready: Instant,
    /// Time posing and drawing took, milliseconds.
    pub puppet_ms: f64,
}

/// What the threads share.
#[derive(Default)]
pub struct Shared {
    /// The latest tracked frame not yet taken by the puppet thread.
    pub tracked_slot: Mutex<Option<Tracked>>,
    /// Signalled when a tracked frame is put in the slot or the tracking thread ends.
    pub tracked_signal: Condvar,
    /// The latest posed frame not yet taken by the window.
    pub latest: Mutex<Option<Posed>>,
    /// The window asks for the tracker to start afresh (key R).
    pub reinit: AtomicBool,
    /// The window asks for the next found frame to be the actor's neutral (key N).
    pub reset_neutral: AtomicBool,
    /// Smoothing on (key S toggles it).
    pub smoothing: AtomicBool,
    /// The window has closed: the thread stops.
    pub stop: AtomicBool,
    /// Why the source ended, once it has.
    pub ended: Mutex<Option<String>>,
    /// The puppet thread has finished (after the tracking thread, or on an error).
    pub puppet_done: AtomicBool,
    /// Why the puppet could not be posed or drawn, if so.
    pub puppet_error: Mutex<Option<String>>,
    /// Frames tracked.
    pub tracked: AtomicU64,
    /// Wakes the window when a posed frame is ready (set by the window when it opens).
    pub wake: std::sync::OnceLock<Box<dyn Fn() + Send + Sync>>,
    /// Tracked frames replaced before the puppet thread took them.
    pub not_posed: AtomicU64,
    /// Posed frames replaced before the window took them.
    pub replaced: AtomicU64,
    /// Damaged frames the source dropped.
    pub damaged: AtomicU64,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("tracked", &self.tracked)
            .field("not_posed", &self.not_posed)
            .field("replaced", &self.replaced)
            .field("damaged", &self.damaged)
            .finish_non_exhaustive()
    }
}

impl Shared {
    /// Takes the latest posed frame, if there is a new one.
    pub fn take(&self) -> Option<Posed> {
        self.latest.lock().ok()?.take()
    }

    /// Why the source ended, if it has.
    pub fn ended(&self) -> Option<String> {
        self.ended.lock().ok()?.clone()
    }

    /// Why the puppet cannot be shown, if so.
    pub fn puppet_error(&self) -> Option<String> {
        self.puppet_error.lock().ok()?.clone()
    }

    /// Tracked frames that were never shown: replaced before the puppet thread or the
    /// window took them.
    pub fn not_shown(&self) -> u64 {
        self.not_posed.load(Ordering::SeqCst) + self.replaced.load(Ordering::SeqCst)
    }

    /// Whether every tracked frame has been shown or replaced and nothing more comes.
    pub fn finished(&self) -> bool {
        self.puppet_done.load(Ordering::SeqCst)
            && self.latest.lock().map(|s| s.is_none()).unwrap_or(true)
    }

    fn set_ended(&self, why: String) {
        if let Ok(mut e) = self.ended.lock() {
            *e = Some(why);
        }
        self.tracked_signal.notify_all();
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
    let end = |why: String| shared.set_ended(why);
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
        if let Ok(mut slot) = shared.tracked_slot.lock()
            && slot.replace(out).is_some()
        {
            shared.not_posed.fetch_add(1, Ordering::SeqCst);
        }
        shared.tracked_signal.notify_all();
    }
}

/// The puppet's side of the pipeline: the live puppet and its off-screen renderer.
pub struct PuppetStage {
    puppet: LivePuppet,
    camera: Camera,
    size: (u32, u32),
    backend: BackendChoice,
    renderer: Option<Renderer>,
    failed: Option<String>,
}

impl std::fmt::Debug for PuppetStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PuppetStage")
            .field("size", &self.size)
            .finish_non_exhaustive()
    }
}

impl PuppetStage {
    /// Poses `puppet` and draws it in `size` pictures (on `backend`), seen from the
    /// front; the renderer is made on the thread that draws, at the first frame.
    pub fn new(puppet: LivePuppet, size: (u32, u32), backend: BackendChoice) -> Self {
        let lb = facecap_mesh::Aabb::of_points(&puppet.puppet().l_base);
        let (center, radius) = lb.map_or((nalgebra::Vector3::zeros(), 1.0), |b| {
            (b.center(), 0.75 * b.diagonal())
        });
        PuppetStage {
            puppet,
            camera: Camera::frontal(center, radius),
            size,
            backend,
            renderer: None,
            failed: None,
        }
    }

    /// Poses the puppet for one tracked frame and draws it.
    pub fn draw(&mut self, t: &Tracked) -> Result<(image::RgbaImage, Shown), String> {
        let (w, h) = (t.size.0 as f64, t.size.1 as f64);
        let (posed, how) = self
            .puppet
            .frame(&t.relative, w, h, t.lost)
            .map_err(|e| format!("frame {}: {e}", t.name))?;
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        if self.renderer.is_none() {
            let mut r = Renderer::offscreen(self.size.0, self.size.1, 1, self.backend)
                .map_err(|e| format!("cannot draw the puppet: {e}"))
                .inspect_err(|e| self.failed = Some(e.clone()))?;
            r.set_mesh(&self.puppet.puppet().mesh);
            self.renderer = Some(r);
        }
        let r = self
            .renderer
            .as_mut()
            .ok_or_else(|| "no renderer".to_string())?;
        r.set_positions(&posed)
            .and_then(|()| r.render(&self.camera, &RenderOptions::default(), &Overlay::default()))
            .map(|img| (img, how))
            .map_err(|e| e.to_string())
    }
}

/// Poses and draws the puppet for each tracked frame as it comes, until the tracking
/// thread has ended and its last frame is drawn, or the window closes.
pub fn pose(mut stage: PuppetStage, shared: &Shared) {
    let finish = || {
        shared.puppet_done.store(true, Ordering::SeqCst);
        if let Some(wake) = shared.wake.get() {
            wake();
        }
    };
    loop {
        let next = {
            let Ok(mut slot) = shared.tracked_slot.lock() else {
                return finish();
            };
            loop {
                if shared.stop.load(Ordering::SeqCst) {
                    return finish();
                }
                if let Some(t) = slot.take() {
                    break t;
                }
                if shared.ended().is_some() {
                    return finish();
                }
                slot = match shared
                    .tracked_signal
                    .wait_timeout(slot, Duration::from_millis(100))
                {
                    Ok((s, _)) => s,
                    Err(_) => return finish(),
                };
            }
        };
        if shared.reset_neutral.swap(false, Ordering::SeqCst) {
            stage.puppet.reset_neutral();
        }
        let start = Instant::now();
        let (puppet, how) = match stage.draw(&next) {
            Ok((img, how)) => (Some(img), how),
            Err(e) => {
                if let Ok(mut slot) = shared.puppet_error.lock() {
                    *slot = Some(e);
                }
                (None, Shown::Held)
            }
        };
        let ready = Instant::now();
        let out = Posed {
            tracked: next,
            puppet,
            how,
            ready,
            puppet_ms: (ready - start).as_secs_f64() * 1e3,
        };
        if let Ok(mut slot) = shared.latest.lock()
            && slot.replace(out).is_some()
        {
            shared.replaced.fetch_add(1, Ordering::SeqCst);
        }
        if let Some(wake) = shared.wake.get() {
            wake();
        }
    }
}

/// The take's figures at the end.
#[derive(Debug, Clone, Default)]
pub struct Figures {
    /// Frames shown (a posed puppet drawn).
    pub shown: u64,
    /// Latency of each frame shown, from leaving the source to its puppet picture ready,
    /// ms.
    pub latency_ms: Vec<f64>,
    /// The same, to both pictures handed to the window (its next frame draws them), ms.
    pub shown_ms: Vec<f64>,
    /// Tracking time of each frame shown, ms.
    pub track_ms: Vec<f64>,
    /// Time posing and drawing the puppet took for each frame shown, ms.
    pub puppet_ms: Vec<f64>,
    /// Wall time from the first frame shown to the last, seconds.
    pub span_s: f64,
}

impl Figures {
    /// Counts a posed frame handed to the window (or taken by a benchmark) at `now`.
    pub fn record(&mut self, p: &Posed, now: Instant) {
        self.shown += 1;
        self.latency_ms
            .push((p.ready - p.tracked.arrived).as_secs_f64() * 1e3);
        self.shown_ms
            .push((now - p.tracked.arrived).as_secs_f64() * 1e3);
        self.track_ms.push(p.tracked.track_ms);
        self.puppet_ms.push(p.puppet_ms);
    }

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
