//! `--window`: interactive playback of the posed frames in a winit window, either a
//! finished take or, with `--stdin`, a live stream whose frames arrive over a channel
//! from the thread that reads and poses them (each shown as soon as it arrives).
//!
//! All the state (frame, pause, camera) lives in [`facecap_render::playback::Playback`];
//! this module only turns winit events into its actions, paces redraws to the frame rate
//! and draws with the renderer's surface path ([`Renderer::new_for_surface`]).

use anyhow::{Context, Result, anyhow};
use facecap_mesh::TriMesh;
use facecap_render::playback::{Action, Key, Playback};
use facecap_render::{Overlay, RenderOptions, Renderer};
use nalgebra::Vector3;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::dpi::{PhysicalPosition, PhysicalSize};
use winit::event::{ElementState, MouseButton, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key as WKey, NamedKey};
use winit::window::{Window, WindowId};

/// One posed frame of a live stream.
pub struct LiveFrame {
    pub name: String,
    pub positions: Vec<[f32; 3]>,
}

/// How often the window looks for new frames of a live stream.
const LIVE_POLL: Duration = Duration::from_millis(5);

/// What the window plays.
pub struct Take<'a> {
    /// The puppet mesh (topology and colours).
    pub mesh: &'a TriMesh,
    /// Posed vertex positions of every frame (so far, when live).
    pub frames: Vec<Vec<[f32; 3]>>,
    /// Frame names (for the title).
    pub names: Vec<String>,
    /// The overlay of a frame's positions.
    pub overlay: &'a (dyn Fn(&[[f32; 3]]) -> Overlay + Sync),
    /// Point the cameras look at.
    pub center: Vector3<f64>,
    /// Radius the cameras fit in view.
    pub radius: f64,
    /// The live stream's frames, until it ends.
    pub live: Option<Receiver<LiveFrame>>,
    /// The live stream's frame rate, once its header is read (`--fps` not given): the
    /// take loops at it after the stream ends.
    pub stream_fps: Option<Arc<OnceLock<f64>>>,
}

/// What happened in the window.
pub struct Played {
    /// Frames drawn.
    pub drawn: u64,
    /// Frames of the take when the window closed (received so far, when live).
    pub frames: usize,
}

/// How the window plays it.
pub struct WindowOptions {
    /// Initial inner size in pixels.
    pub size: (u32, u32),
    /// Multisampling (1 or 4).
    pub samples: u32,
    /// Drawing options.
    pub render: RenderOptions,
    /// Quit after drawing this many frames (tests and demos).
    pub exit_after_frames: Option<u64>,
}

/// Plays `take` with `playback` until the user quits (or `exit_after_frames`).
pub fn play(take: Take<'_>, playback: Playback, opts: &WindowOptions) -> Result<Played> {
    let event_loop = EventLoop::new().map_err(|e| {
        anyhow!(
            "cannot open a window: {e} (--window needs an X11 display: set DISPLAY, or run under Xvfb)"
        )
    })?;
    let mut app = App {
        take,
        opts,
        playback,
        window: None,
        renderer: None,
        uploaded: None,
        drawn: 0,
        last_tick: Instant::now(),
        dragging: false,
        cursor: None,
        error: None,
        title: String::new(),
    };
    event_loop
        .run_app(&mut app)
        .context("window event loop failed")?;
    if let Some(e) = app.error {
        return Err(e);
    }
    Ok(Played {
        drawn: app.drawn,
        frames: app.take.frames.len(),
    })
}

struct App<'a> {
    take: Take<'a>,
    opts: &'a WindowOptions,
    playback: Playback,
    window: Option<Arc<Window>>,
    renderer: Option<Renderer>,
    /// The frame whose positions the renderer holds.
    uploaded: Option<usize>,
    drawn: u64,
    last_tick: Instant,
    dragging: bool,
    cursor: Option<PhysicalPosition<f64>>,
    error: Option<anyhow::Error>,
    title: String,
}

impl App<'_> {
    fn fail(&mut self, event_loop: &ActiveEventLoop, e: anyhow::Error) {
        if self.error.is_none() {
            self.error = Some(e);
        }
        event_loop.exit();
    }

    fn open(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        let (w, h) = self.opts.size;
        let attrs = Window::default_attributes()
            .with_title("puppet-render")
            .with_inner_size(PhysicalSize::new(w, h));
        let window = Arc::new(
            event_loop
                .create_window(attrs)
                .context("cannot create the window")?,
        );
        let size = window.inner_size();
        let (w, h) = (size.width.max(1), size.height.max(1));
        let instance = facecap_render::vulkan_instance();
        let surface = instance
            .create_surface(window.clone())
            .context("cannot create a drawing surface for the window")?;
        let mut r = Renderer::new_for_surface(&instance, surface, w, h, self.opts.samples)
            .context("cannot draw into the window")?;
        r.set_mesh(self.take.mesh);
        let what = if self.playback.is_live() {
            "the stream live".to_string()
        } else {
            format!(
                "{} frames at {} fps",
                self.playback.frames(),
                self.playback.fps()
            )
        };
        eprintln!(
            "puppet-render: playing {what} on {} (Space pause, arrows step/orbit, 1/2/3 cameras, R restart, Esc quit)",
            r.adapter_info()
        );
        self.renderer = Some(r);
        window.request_redraw();
        self.window = Some(window);
        self.last_tick = Instant::now();
        Ok(())
    }

    fn draw(&mut self) -> Result<()> {
        let Some(r) = self.renderer.as_mut() else {
            return Ok(());
        };
        let i = self.playback.frame();
        // A live take with no frame yet shows the puppet at rest.
        let overlay = match self.take.frames.get(i) {
            Some(frame) => {
                if self.uploaded != Some(i) {
                    r.set_positions(frame)?;
                    self.uploaded = Some(i);
                }
                (self.take.overlay)(frame)
            }
            None if self.take.frames.is_empty() => Overlay::default(),
            None => anyhow::bail!("frame {i} out of range"),
        };
        let camera = self.playback.camera(self.take.center, self.take.radius);
        if r.present(&camera, &self.opts.render, &overlay)? {
            self.drawn += 1;
        }
        let name = self
            .take
            .names
            .get(i)
            .map(String::as_str)
            .unwrap_or("waiting");
        let title = format!(
            "puppet-render: {name} ({}/{}){}{}",
            (i + 1).min(self.playback.frames()),
            self.playback.frames(),
            if self.playback.is_live() { " live" } else { "" },
            if self.playback.is_playing() {
                ""
            } else {
                " paused"
            }
        );
        if title != self.title
            && let Some(w) = &self.window
        {
            w.set_title(&title);
            self.title = title;
        }
        Ok(())
    }

    fn act(&mut self, action: Action) {
        self.playback.apply(action);
        if let Some(w) = &self.window {
            w.request_redraw();
        }
    }
}

fn key_of(key: &WKey) -> Option<Key> {
    match key {
        WKey::Named(NamedKey::Space) => Some(Key::Space),
        WKey::Named(NamedKey::ArrowLeft) => Some(Key::Left),
        WKey::Named(NamedKey::ArrowRight) => Some(Key::Right),
        WKey::Named(NamedKey::ArrowUp) => Some(Key::Up),
        WKey::Named(NamedKey::ArrowDown) => Some(Key::Down),
        WKey::Named(NamedKey::Escape) => Some(Key::Escape),
        WKey::Character(s) => {
            let mut c = s.chars();
            match (c.next(), c.next()) {
                (Some(ch), None) => Some(Key::Char(ch)),
                _ => None,
            }
        }
        _ => None,
    }
}

impl ApplicationHandler for App<'_> {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_none()
            && let Err(e) = self.open(event_loop)
        {
            self.fail(event_loop, e);
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                if size.width > 0
                    && size.height > 0
                    && let Some(r) = self.renderer.as_mut()
                {
                    if let Err(e) = r.resize(size.width, size.height) {
                        self.fail(event_loop, e.into());
                        return;
                    }
                    if let Some(w) = &self.window {
                        w.request_redraw();
                    }
                }
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                if let Some(action) = key_of(&event.logical_key).and_then(Action::for_key) {
                    // Held keys repeat for orbiting and stepping; pause/quit/presets only
                    // on the first press.
                    let repeatable = matches!(
                        action,
                        Action::Orbit { .. } | Action::StepForward | Action::StepBack
                    );
                    if !event.repeat || repeatable {
                        self.act(action);
                    }
                }
                if self.playback.should_quit() {
                    event_loop.exit();
                }
            }
            WindowEvent::MouseInput {
                state,
                button: MouseButton::Left,
                ..
            } => {
                self.dragging = state == ElementState::Pressed;
            }
            WindowEvent::CursorMoved { position, .. } => {
                if let (true, Some(prev)) = (self.dragging, self.cursor) {
                    let (dx, dy) = (position.x - prev.x, position.y - prev.y);
                    // Screen y grows downwards; dragging up raises the camera.
                    self.act(Action::for_drag(dx, -dy));
                }
                self.cursor = Some(position);
            }
            WindowEvent::CursorLeft { .. } => self.cursor = None,
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.draw() {
                    self.fail(event_loop, e);
                    return;
                }
                if let Some(n) = self.opts.exit_after_frames
                    && self.drawn >= n
                {
                    event_loop.exit();
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let now = Instant::now();
        let dt = now.duration_since(self.last_tick).as_secs_f64();
        self.last_tick = now;
        let mut moved = self.playback.advance(dt) > 0;
        if let Some(rx) = &self.take.live {
            loop {
                match rx.try_recv() {
                    Ok(f) => {
                        self.take.frames.push(f.positions);
                        self.take.names.push(f.name);
                        moved = true;
                    }
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        self.take.live = None;
                        if let Some(f) = self.take.stream_fps.as_ref().and_then(|f| f.get()) {
                            self.playback.set_fps(*f);
                        }
                        self.playback.end_live();
                        eprintln!(
                            "puppet-render: the stream ended after {} frames; playing them at {} fps",
                            self.take.frames.len(),
                            self.playback.fps()
                        );
                        moved = true;
                        break;
                    }
                }
            }
            self.playback.set_frames(self.take.frames.len());
        }
        if moved && let Some(w) = &self.window {
            w.request_redraw();
        }
        let next = self
            .playback
            .time_to_next_frame()
            .map(|t| now + Duration::from_secs_f64(t.clamp(0.0, 1.0)));
        let next = match (next, self.take.live.is_some()) {
            (Some(t), true) => Some(t.min(now + LIVE_POLL)),
            (None, true) => Some(now + LIVE_POLL),
            (t, false) => t,
        };
        match next {
            Some(t) => event_loop.set_control_flow(ControlFlow::WaitUntil(t)),
            None => event_loop.set_control_flow(ControlFlow::Wait),
        }
    }
}
