//! The playback state machine of the interactive puppet viewer: which frame is shown,
//! whether time runs, and where the camera is. It is pure (no window, no GPU, no clock):
//! the window binary turns key presses into [`Action`]s ([`Action::for_key`]), feeds
//! elapsed wall time to [`Playback::advance`], and asks [`Playback::camera`] for the view.
//!
//! Keys: Space pauses and resumes; Right/Left (or `.`/`,`) step one frame while paused;
//! Up/Down orbit the camera in pitch (mouse drags orbit in yaw and pitch); `1`/`2`/`3`
//! choose the frontal, near-profile (thesis Figures 12.5 and 12.6) and free orbit
//! cameras; `R` restarts; Esc/`Q` quits. Playback loops at the end of the take.
//!
//! ```
//! use facecap_render::playback::{Action, Key, Playback};
//!
//! let mut p = Playback::new(3, 25.0).unwrap();
//! assert_eq!(p.advance(0.05), 1); // 1.25 frame times at 25 fps: one frame, a quarter carried
//! p.apply(Action::for_key(Key::Space).unwrap()); // pause
//! p.apply(Action::StepForward);
//! assert_eq!(p.frame(), 2);
//! p.apply(Action::StepForward); // loops
//! assert_eq!(p.frame(), 0);
//! ```

use crate::{Camera, RenderError};
use nalgebra::Vector3;

/// The camera presets (keys `1`, `2`, `3`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraPreset {
    /// From the front ([`Camera::frontal`]).
    Frontal,
    /// 60 degrees to the side ([`Camera::near_profile`]).
    NearProfile,
    /// Free orbit at the playback's yaw and pitch ([`Camera::orbit`]).
    Orbit,
}

/// A key of the viewer, independent of the windowing library.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// The space bar.
    Space,
    /// Arrow left.
    Left,
    /// Arrow right.
    Right,
    /// Arrow up.
    Up,
    /// Arrow down.
    Down,
    /// Escape.
    Escape,
    /// A character key (letters in either case).
    Char(char),
}

/// What the user asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Pause if playing, resume if paused.
    TogglePause,
    /// One frame forward (only while paused; wraps to the first frame).
    StepForward,
    /// One frame back (only while paused; wraps to the last frame).
    StepBack,
    /// Orbit the camera by these angles in degrees (switches to the orbit camera, starting
    /// from the current view).
    Orbit {
        /// Change of yaw (about the vertical axis), degrees.
        yaw_deg: f64,
        /// Change of pitch (up), degrees.
        pitch_deg: f64,
    },
    /// Switch camera.
    Preset(CameraPreset),
    /// Back to the first frame (keeps the pause state and the camera).
    Restart,
    /// Close the viewer.
    Quit,
}

impl Action {
    /// Pitch change of one Up/Down key press, degrees.
    pub const KEY_ORBIT_STEP_DEG: f64 = 5.0;
    /// Orbit per pixel of mouse drag, degrees.
    pub const DRAG_DEG_PER_PIXEL: f64 = 0.4;

    /// The action bound to a key, if any.
    pub fn for_key(key: Key) -> Option<Action> {
        let step = Self::KEY_ORBIT_STEP_DEG;
        Some(match key {
            Key::Space => Action::TogglePause,
            Key::Right => Action::StepForward,
            Key::Left => Action::StepBack,
            Key::Up => Action::Orbit {
                yaw_deg: 0.0,
                pitch_deg: step,
            },
            Key::Down => Action::Orbit {
                yaw_deg: 0.0,
                pitch_deg: -step,
            },
            Key::Escape => Action::Quit,
            Key::Char(c) => match c.to_ascii_lowercase() {
                ' ' => Action::TogglePause,
                '.' => Action::StepForward,
                ',' => Action::StepBack,
                '1' => Action::Preset(CameraPreset::Frontal),
                '2' => Action::Preset(CameraPreset::NearProfile),
                '3' => Action::Preset(CameraPreset::Orbit),
                'r' => Action::Restart,
                'q' => Action::Quit,
                _ => return None,
            },
        })
    }

    /// The orbit for a mouse drag of `dx` pixels to the right and `dy` pixels up (screen
    /// y flipped). The puppet turns with the mouse: dragging right moves the camera to the
    /// subject's right (negative yaw), dragging up raises it.
    pub fn for_drag(dx: f64, dy: f64) -> Action {
        Action::Orbit {
            yaw_deg: -dx * Self::DRAG_DEG_PER_PIXEL,
            pitch_deg: dy * Self::DRAG_DEG_PER_PIXEL,
        }
    }
}

/// The state of playback: frame index, playing or paused, camera, and the time carried
/// over towards the next frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Playback {
    frames: usize,
    fps: f64,
    frame: usize,
    playing: bool,
    preset: CameraPreset,
    yaw: f64,
    pitch: f64,
    /// Fraction of a frame time already elapsed towards the next frame.
    carry: f64,
    quit: bool,
    /// Frames come from a live stream: while playing, show the newest.
    live: bool,
}

impl Playback {
    /// Largest pitch of the orbit camera, degrees (the view up vector is y; at +-90 the
    /// view would be undefined).
    pub const MAX_PITCH_DEG: f64 = 85.0;

    /// Playback of `frames` frames at `fps`, playing from frame 0, frontal camera,
    /// orbit angles 0.
    pub fn new(frames: usize, fps: f64) -> Result<Playback, RenderError> {
        if frames == 0 {
            return Err(RenderError::Invalid("playback of zero frames".into()));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(RenderError::Invalid(format!(
                "playback frame rate {fps}: must be positive"
            )));
        }
        Ok(Playback {
            frames,
            fps,
            frame: 0,
            playing: true,
            preset: CameraPreset::Frontal,
            yaw: 0.0,
            pitch: 0.0,
            carry: 0.0,
            quit: false,
            live: false,
        })
    }

    /// Playback of a live stream at `fps` (the stream's nominal rate): no frames yet;
    /// [`Playback::set_frames`] announces each new one and, while playing, shows it at
    /// once. Pausing stops following the stream (stepping moves over the frames received
    /// so far); resuming jumps back to the newest. [`Playback::end_live`] turns it into
    /// ordinary looping playback of everything received.
    pub fn live(fps: f64) -> Result<Playback, RenderError> {
        let mut p = Playback::new(1, fps)?;
        p.frames = 0;
        p.live = true;
        Ok(p)
    }

    /// Whether frames still come from a live stream.
    pub fn is_live(&self) -> bool {
        self.live
    }

    /// A live stream now has `frames` frames (never fewer than before).
    pub fn set_frames(&mut self, frames: usize) {
        self.frames = self.frames.max(frames);
        if self.live && self.playing && self.frames > 0 {
            self.frame = self.frames - 1;
        }
    }

    /// Changes the frame rate (ignored unless positive and finite), e.g. to the rate a
    /// live stream's header gave.
    pub fn set_fps(&mut self, fps: f64) {
        if fps.is_finite() && fps > 0.0 {
            self.fps = fps;
        }
    }

    /// The live stream ended: play what was received, looping, from the frame shown.
    pub fn end_live(&mut self) {
        self.live = false;
        self.carry = 0.0;
    }

    /// Starts with this camera preset and orbit angles (degrees; the pitch is clamped to
    /// +-[`Self::MAX_PITCH_DEG`], non-finite angles count as 0).
    pub fn with_camera(mut self, preset: CameraPreset, yaw_deg: f64, pitch_deg: f64) -> Playback {
        self.preset = preset;
        self.set_orbit(yaw_deg, pitch_deg);
        self
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Frame rate, frames per second.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The frame to show.
    pub fn frame(&self) -> usize {
        self.frame
    }

    /// Whether time runs.
    pub fn is_playing(&self) -> bool {
        self.playing
    }

    /// Whether the user asked to quit.
    pub fn should_quit(&self) -> bool {
        self.quit
    }

    /// The current camera preset.
    pub fn preset(&self) -> CameraPreset {
        self.preset
    }

    /// The orbit camera's yaw and pitch in degrees (those of the view shown when the preset
    /// is [`CameraPreset::Orbit`]).
    pub fn orbit_angles(&self) -> (f64, f64) {
        (self.yaw, self.pitch)
    }

    /// Yaw and pitch of the view shown now, degrees.
    pub fn view_angles(&self) -> (f64, f64) {
        match self.preset {
            CameraPreset::Frontal => (0.0, 0.0),
            CameraPreset::NearProfile => (Camera::NEAR_PROFILE_YAW, Camera::NEAR_PROFILE_PITCH),
            CameraPreset::Orbit => (self.yaw, self.pitch),
        }
    }

    /// The camera looking at `center`, fitting a sphere of `radius`.
    pub fn camera(&self, center: Vector3<f64>, radius: f64) -> Camera {
        match self.preset {
            CameraPreset::Frontal => Camera::frontal(center, radius),
            CameraPreset::NearProfile => Camera::near_profile(center, radius),
            CameraPreset::Orbit => Camera::orbit(center, radius, self.yaw, self.pitch),
        }
    }

    /// Seconds of play left until the next frame is due (`None` while paused).
    pub fn time_to_next_frame(&self) -> Option<f64> {
        (self.playing && !self.live && self.frames > 0)
            .then(|| ((1.0 - self.carry) / self.fps).max(0.0))
    }

    fn set_orbit(&mut self, yaw: f64, pitch: f64) {
        let yaw = if yaw.is_finite() { yaw } else { 0.0 };
        let pitch = if pitch.is_finite() { pitch } else { 0.0 };
        // Yaw wrapped into (-180, 180].
        let mut y = yaw % 360.0;
        if y > 180.0 {
            y -= 360.0;
        } else if y <= -180.0 {
            y += 360.0;
        }
        self.yaw = y;
        self.pitch = pitch.clamp(-Self::MAX_PITCH_DEG, Self::MAX_PITCH_DEG);
    }

    /// Applies a user action.
    pub fn apply(&mut self, action: Action) {
        if self.frames == 0 && matches!(action, Action::StepForward | Action::StepBack) {
            return;
        }
        match action {
            Action::TogglePause => {
                self.playing = !self.playing;
                self.carry = 0.0;
                if self.live && self.playing && self.frames > 0 {
                    self.frame = self.frames - 1;
                }
            }
            Action::StepForward if !self.playing => {
                self.frame = (self.frame + 1) % self.frames;
            }
            Action::StepBack if !self.playing => {
                self.frame = (self.frame + self.frames - 1) % self.frames;
            }
            Action::StepForward | Action::StepBack => {}
            Action::Orbit { yaw_deg, pitch_deg } => {
                let (y, p) = self.view_angles();
                self.preset = CameraPreset::Orbit;
                self.set_orbit(y + yaw_deg, p + pitch_deg);
            }
            Action::Preset(p) => self.preset = p,
            Action::Restart => {
                self.frame = 0;
                self.carry = 0.0;
            }
            Action::Quit => self.quit = true,
        }
    }

    /// Lets `seconds` of wall time pass: while playing, moves on by the whole frames due
    /// (looping at the end) and carries the remainder; returns how many frames it moved.
    /// Negative or non-finite times count as none.
    pub fn advance(&mut self, seconds: f64) -> usize {
        if !(self.playing && seconds.is_finite() && seconds > 0.0) || self.live || self.frames == 0
        {
            return 0;
        }
        let t = self.carry + seconds * self.fps;
        // A little slack so that exactly one frame time (in floating point) is one frame.
        let whole = (t + 1e-9).floor();
        self.carry = (t - whole).clamp(0.0, 1.0);
        let n = whole as usize;
        self.frame = (self.frame + n % self.frames) % self.frames;
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paused(frames: usize) -> Playback {
        let mut p = Playback::new(frames, 25.0).unwrap();
        p.apply(Action::TogglePause);
        assert!(!p.is_playing());
        p
    }

    #[test]
    fn live_playback_follows_the_newest_frame_until_paused() {
        let mut p = Playback::live(25.0).unwrap();
        assert!(p.is_live() && p.frames() == 0);
        // Nothing received: time and steps do nothing (and do not divide by zero).
        assert_eq!(p.advance(1.0), 0);
        p.apply(Action::TogglePause);
        p.apply(Action::StepForward);
        p.apply(Action::StepBack);
        p.apply(Action::TogglePause);
        assert_eq!(p.time_to_next_frame(), None);
        p.set_frames(1);
        assert_eq!(p.frame(), 0);
        p.set_frames(5);
        assert_eq!(p.frame(), 4);
        // Time does not move a live take; the stream does.
        assert_eq!(p.advance(1.0), 0);
        assert_eq!(p.frame(), 4);
        // Paused: new frames arrive but the view stays; stepping moves over them.
        p.apply(Action::TogglePause);
        p.set_frames(8);
        assert_eq!(p.frame(), 4);
        p.apply(Action::StepBack);
        assert_eq!(p.frame(), 3);
        // Resumed: back to the newest.
        p.apply(Action::TogglePause);
        assert_eq!(p.frame(), 7);
        // The stream ends: ordinary looping playback from there (at the stream's rate).
        p.set_fps(f64::NAN);
        p.set_fps(-1.0);
        assert_eq!(p.fps(), 25.0);
        p.set_fps(50.0);
        assert_eq!(p.fps(), 50.0);
        p.end_live();
        assert!(!p.is_live());
        assert_eq!(p.advance(1.0 / 50.0), 1);
        assert_eq!(p.frame(), 0);
    }

    #[test]
    fn rejects_empty_takes_and_bad_rates() {
        assert!(Playback::new(0, 25.0).is_err());
        assert!(Playback::new(3, 0.0).is_err());
        assert!(Playback::new(3, f64::NAN).is_err());
        assert!(Playback::new(3, -5.0).is_err());
    }

    #[test]
    fn plays_at_the_frame_rate_and_loops() {
        let mut p = Playback::new(4, 10.0).unwrap();
        assert!(p.is_playing());
        assert_eq!(p.frame(), 0);
        assert_eq!(p.advance(0.05), 0);
        assert_eq!(p.frame(), 0);
        assert_eq!(p.advance(0.05), 1);
        assert_eq!(p.frame(), 1);
        // 0.25 s at 10 fps: 2 whole frames and half a frame carried.
        assert_eq!(p.advance(0.25), 2);
        assert_eq!(p.frame(), 3);
        assert!((p.time_to_next_frame().unwrap() - 0.05).abs() < 1e-9);
        // Loops at the end.
        assert_eq!(p.advance(0.05), 1);
        assert_eq!(p.frame(), 0);
        // A long stall: 2.1 s is 21 frames, 21 mod 4 = 1 -> frame 1 (plus the carry).
        assert_eq!(p.advance(2.1), 21);
        assert_eq!(p.frame(), 1);
        // Nonsense time does nothing.
        assert_eq!(p.advance(f64::NAN), 0);
        assert_eq!(p.advance(-1.0), 0);
        assert_eq!(p.frame(), 1);
    }

    #[test]
    fn pause_stops_time_and_resume_restarts_it() {
        let mut p = Playback::new(5, 25.0).unwrap();
        p.advance(0.04);
        assert_eq!(p.frame(), 1);
        p.apply(Action::for_key(Key::Space).unwrap());
        assert!(!p.is_playing());
        assert_eq!(p.time_to_next_frame(), None);
        assert_eq!(p.advance(10.0), 0);
        assert_eq!(p.frame(), 1);
        p.apply(Action::for_key(Key::Char(' ')).unwrap());
        assert!(p.is_playing());
        assert_eq!(p.time_to_next_frame(), Some(0.04));
        assert_eq!(p.advance(0.04), 1);
        assert_eq!(p.frame(), 2);
    }

    #[test]
    fn steps_only_while_paused_and_wraps() {
        let mut p = Playback::new(3, 25.0).unwrap();
        p.apply(Action::StepForward);
        p.apply(Action::StepBack);
        assert_eq!(p.frame(), 0, "stepping while playing is ignored");
        let mut p = paused(3);
        p.apply(Action::for_key(Key::Right).unwrap());
        assert_eq!(p.frame(), 1);
        p.apply(Action::for_key(Key::Char('.')).unwrap());
        assert_eq!(p.frame(), 2);
        p.apply(Action::StepForward);
        assert_eq!(p.frame(), 0, "wraps forward");
        p.apply(Action::for_key(Key::Left).unwrap());
        assert_eq!(p.frame(), 2, "wraps back");
        p.apply(Action::for_key(Key::Char(',')).unwrap());
        assert_eq!(p.frame(), 1);
        assert!(!p.is_playing(), "stepping keeps it paused");
    }

    #[test]
    fn restart_and_quit() {
        let mut p = Playback::new(10, 25.0).unwrap();
        p.advance(0.2);
        assert_eq!(p.frame(), 5);
        p.apply(Action::for_key(Key::Char('R')).unwrap());
        assert_eq!(p.frame(), 0);
        assert!(p.is_playing());
        assert!(!p.should_quit());
        p.apply(Action::for_key(Key::Escape).unwrap());
        assert!(p.should_quit());
        let mut q = Playback::new(1, 25.0).unwrap();
        q.apply(Action::for_key(Key::Char('q')).unwrap());
        assert!(q.should_quit());
        assert_eq!(Action::for_key(Key::Char('x')), None);
    }

    #[test]
    fn presets_switch_the_camera() {
        let c = Vector3::new(1.0, 2.0, 3.0);
        let r = 2.0;
        let mut p = Playback::new(2, 25.0)
            .unwrap()
            .with_camera(CameraPreset::Orbit, 30.0, 10.0);
        assert_eq!(p.camera(c, r), Camera::orbit(c, r, 30.0, 10.0));
        p.apply(Action::for_key(Key::Char('1')).unwrap());
        assert_eq!(p.preset(), CameraPreset::Frontal);
        assert_eq!(p.camera(c, r), Camera::frontal(c, r));
        p.apply(Action::for_key(Key::Char('2')).unwrap());
        assert_eq!(p.preset(), CameraPreset::NearProfile);
        assert_eq!(p.camera(c, r), Camera::near_profile(c, r));
        // Back to the orbit: its angles were kept.
        p.apply(Action::for_key(Key::Char('3')).unwrap());
        assert_eq!(p.camera(c, r), Camera::orbit(c, r, 30.0, 10.0));
    }

    #[test]
    fn orbiting_starts_from_the_view_shown() {
        let mut p = Playback::new(2, 25.0).unwrap();
        p.apply(Action::Preset(CameraPreset::NearProfile));
        p.apply(Action::for_key(Key::Up).unwrap());
        assert_eq!(p.preset(), CameraPreset::Orbit);
        let (y, pitch) = p.orbit_angles();
        assert_eq!(y, Camera::NEAR_PROFILE_YAW);
        assert_eq!(
            pitch,
            Camera::NEAR_PROFILE_PITCH + Action::KEY_ORBIT_STEP_DEG
        );
        // A drag 100 px right and 50 px up.
        p.apply(Action::for_drag(100.0, 50.0));
        let (y2, p2) = p.orbit_angles();
        assert!((y2 - (y - 40.0)).abs() < 1e-9);
        assert!((p2 - (pitch + 20.0)).abs() < 1e-9);
    }

    #[test]
    fn orbit_pitch_is_clamped_and_yaw_wraps() {
        let mut p = Playback::new(2, 25.0).unwrap();
        for _ in 0..40 {
            p.apply(Action::for_key(Key::Up).unwrap());
        }
        assert_eq!(p.orbit_angles().1, Playback::MAX_PITCH_DEG);
        for _ in 0..80 {
            p.apply(Action::for_key(Key::Down).unwrap());
        }
        assert_eq!(p.orbit_angles().1, -Playback::MAX_PITCH_DEG);
        p.apply(Action::Orbit {
            yaw_deg: 200.0,
            pitch_deg: 0.0,
        });
        assert!((p.orbit_angles().0 - (-160.0)).abs() < 1e-9);
        p.apply(Action::Orbit {
            yaw_deg: -400.0,
            pitch_deg: 0.0,
        });
        assert!((p.orbit_angles().0 - 160.0).abs() < 1e-9);
        // Nonsense from outside is not kept.
        let q = Playback::new(2, 25.0)
            .unwrap()
            .with_camera(CameraPreset::Orbit, f64::NAN, 1e9);
        assert_eq!(q.orbit_angles(), (0.0, Playback::MAX_PITCH_DEG));
        // The camera stays finite at the clamp.
        let cam = p.camera(Vector3::zeros(), 1.0);
        assert!(cam.view().iter().all(|v| v.is_finite()));
    }
}
