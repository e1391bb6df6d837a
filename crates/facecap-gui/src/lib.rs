//! What facecap's windows (`puppet-strings`, `stereo-annotate gui`) share, so that each
//! binary only builds its `App`:
//!
//! - [`run`]: opens the window with the renderer chosen for the machine
//!   ([`facecap_render::WindowRenderer`]: egui's wgpu renderer on a hardware adapter, its
//!   OpenGL one without, since egui's wgpu pipeline is about ten times slower on Mesa's
//!   lavapipe than its OpenGL one on llvmpipe; BENCHMARKS.md "The annotation window"),
//!   falls back to wgpu when OpenGL does not start, and turns a failure into one line that
//!   names what to install;
//! - the panels are left unfilled over the window's clear colour ([`Window::set_cleared_background`]:
//!   a software renderer pays for every filled pixel, the clear is nearly free) and
//!   dithering is off (no gradients to band);
//! - [`check_display`]: the one-line error before anything is loaded when there is no
//!   display;
//! - `bench_frames`: redraws as fast as it can for N frames while the window changes
//!   ([`Window::bench_step`]), prints the time a frame took and closes.

use eframe::egui;
pub use facecap_render::WindowRenderer;

/// A window's state as [`run`] drives it.
pub trait Window {
    /// Draws the whole window and handles its input.
    fn show(&mut self, ui: &mut egui::Ui);
    /// Leaves the panels unfilled (the clear colour is their background).
    fn set_cleared_background(&mut self, on: bool);
    /// Changes something that must be drawn anew (for `bench_frames`).
    fn bench_step(&mut self);
}

/// The central panel's frame: egui's, left unfilled over the clear colour when `cleared`
/// ([`Window::set_cleared_background`]).
pub fn central_frame(style: &egui::Style, cleared: bool) -> egui::Frame {
    let frame = egui::Frame::central_panel(style);
    if cleared {
        frame.fill(egui::Color32::TRANSPARENT)
    } else {
        frame
    }
}

/// A frame image as an egui image (8-bit grey or RGB), for a texture.
pub fn color_image(img: &facecap_core::frame_image::FrameImage) -> egui::ColorImage {
    use facecap_core::frame_image::FrameImage;
    let (w, h) = img.size();
    match img {
        FrameImage::Grey(g) => egui::ColorImage::from_gray([w, h], g.to_gray().as_raw()),
        FrameImage::Rgb(_) => egui::ColorImage::from_rgb([w, h], img.to_rgb8().as_raw()),
    }
}

/// How to open a window.
#[derive(Debug, Clone)]
pub struct Spec {
    /// The program's name (eframe's app id).
    pub name: &'static str,
    /// The title bar.
    pub title: String,
    /// Inner size in points.
    pub size: (u32, u32),
    /// Which renderer (`--renderer`).
    pub renderer: WindowRenderer,
    /// Redraw this many frames, print the time a frame took and close.
    pub bench_frames: Option<u32>,
}

/// The one-line error when there is no display to open a window on.
pub fn check_display(program: &str) -> anyhow::Result<()> {
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        anyhow::bail!(
            "no display: {program} opens a window (on a headless machine run it under Xvfb: xvfb-run {program} ...)"
        );
    }
    Ok(())
}

/// Opens the window and runs it until it is closed. `make` builds the state; it is
/// called again for the wgpu fallback when OpenGL does not start.
pub fn run<W: Window + 'static>(
    spec: Spec,
    mut make: impl FnMut() -> anyhow::Result<W>,
) -> anyhow::Result<()> {
    let chosen = spec.renderer.resolve();
    let result = match open(&spec, chosen, make()?) {
        // Without OpenGL (auto chose it): wgpu, slow on lavapipe, but it draws.
        Err(e) if spec.renderer == WindowRenderer::Auto && chosen == WindowRenderer::Gl => {
            eprintln!("OpenGL did not start ({e}); drawing with wgpu");
            open(&spec, WindowRenderer::Wgpu, make()?)
        }
        r => r,
    };
    result.map_err(|e| {
        anyhow::anyhow!(
            "cannot open the window: {e} (a graphics driver is needed: on Linux without a GPU, Mesa's llvmpipe and lavapipe: apt-get install libgl1-mesa-dri libegl1 mesa-vulkan-drivers libvulkan1)"
        )
    })
}

fn open<W: Window + 'static>(
    spec: &Spec,
    renderer: WindowRenderer,
    mut state: W,
) -> Result<(), eframe::Error> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([spec.size.0 as f32, spec.size.1 as f32])
            .with_title(spec.title.clone()),
        renderer: match renderer {
            WindowRenderer::Gl => eframe::Renderer::Glow,
            _ => eframe::Renderer::Wgpu,
        },
        // No gradients to band: dithering only costs a software renderer.
        dithering: false,
        ..Default::default()
    };
    state.set_cleared_background(true);
    let bench = spec.bench_frames.map(|n| Bench {
        frames: n,
        done: 0,
        start: None,
    });
    eframe::run_native(
        spec.name,
        options,
        Box::new(move |_cc| Ok(Box::new(Host { state, bench }))),
    )
}

/// `bench_frames`: frames wanted, frames drawn, when the timing started.
struct Bench {
    frames: u32,
    done: u32,
    start: Option<std::time::Instant>,
}

/// A [`Window`] as an eframe app.
struct Host<W> {
    state: W,
    bench: Option<Bench>,
}

/// Frames drawn before the timing starts (fonts, textures, the renderer's first frame).
const BENCH_WARM_UP: u32 = 10;

impl<W: Window> eframe::App for Host<W> {
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.state.show(ui);
        if let Some(b) = &mut self.bench {
            if b.done == BENCH_WARM_UP {
                b.start = Some(std::time::Instant::now());
            }
            b.done += 1;
            self.state.bench_step();
            if let Some(t) = b.start
                && b.done == b.frames + BENCH_WARM_UP
            {
                let ms = t.elapsed().as_secs_f64() * 1e3 / b.frames.max(1) as f64;
                println!(
                    "{} frames: {ms:.2} ms a frame ({:.0} frames a second)",
                    b.frames,
                    1e3 / ms
                );
                ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            }
            ui.ctx().request_repaint();
        }
    }
}
