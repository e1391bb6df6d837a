//! `--window`: interactive playback of the posed frames in a winit window.
//!
//! All the state (frame, pause, camera) lives in [`facecap_render::playback::Playback`];
//! this module only turns winit events into its actions, paces redraws to the frame rate
//! and draws with the renderer's surface path ([`Renderer::new_for_surface`]).

use anyhow::{Context, Result, anyhow};
use facecap_mesh::TriMesh;
use facecap_render::playback::{Action, Key, Playback};
use facecap_render::{Overlay, RenderOptions, Renderer};
use nalgebra::Vector3;
use std::sync::Arc;
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::dpi::{PhysicalPosition, PhysicalSize};
use winit::event::{ElementState, MouseButton, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key as WKey, NamedKey};
use winit::window::{Window, WindowId};

/// What the window plays.
pub struct Take<'a> {
    /// The puppet mesh (topology and colours).
    pub mesh: &'a TriMesh,
    /// Posed vertex positions of every frame.
    pub frames: &'a [Vec<[f32; 3]>],
    /// Frame names (for the title).
    pub names: &'a [String],
    /// The overlay of a frame.
    pub overlay: &'a dyn Fn(usize) -> Overlay,
    /// Point the cameras look at.
    pub center: Vector3<f64>,
    /// Radius the cameras fit in view.
    pub radius: f64,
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

/// Plays `take` with `playback` until the user quits (or `exit_after_frames`); returns
/// the number of frames drawn.
pub fn play(take: &Take<'_>, playback: Playback, opts: &WindowOptions) -> Result<u64> {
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
    Ok(app.drawn)
}

struct App<'a> {
    take: &'a Take<'a>,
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
        eprintln!(
            "puppet-render: playing {} frames at {} fps on {} (Space pause, arrows step/orbit, 1/2/3 cameras, R restart, Esc quit)",
            self.playback.frames(),
            self.playback.fps(),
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
        let frame = self
            .take
            .frames
            .get(i)
            .with_context(|| format!("frame {i} out of range"))?;
        if self.uploaded != Some(i) {
            r.set_positions(frame)?;
            self.uploaded = Some(i);
        }
        let camera = self.playback.camera(self.take.center, self.take.radius);
        let overlay = (self.take.overlay)(i);
        if r.present(&camera, &self.opts.render, &overlay)? {
            self.drawn += 1;
        }
        let name = self.take.names.get(i).map(String::as_str).unwrap_or("");
        let title = format!(
            "puppet-render: {name} ({}/{}){}",
            i + 1,
            self.playback.frames(),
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
        let moved = self.playback.advance(dt);
        if moved > 0
            && let Some(w) = &self.window
        {
            w.request_redraw();
        }
        match self.playback.time_to_next_frame() {
            Some(t) => event_loop.set_control_flow(ControlFlow::WaitUntil(
                now + Duration::from_secs_f64(t.clamp(0.0, 1.0)),
            )),
            None => event_loop.set_control_flow(ControlFlow::Wait),
        }
    }
}
