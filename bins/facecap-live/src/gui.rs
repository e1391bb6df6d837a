//! The live window: the camera image with the fitted mesh on the left, the posed puppet
//! on the right, and a line of figures (source and window frame rates, latency from a
//! frame leaving the source to its puppet drawn, tracking time, found or lost). Keys: R
//! re-initialises the tracker, N makes the next found frame the actor's neutral, S turns
//! smoothing on or off.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use eframe::egui;
use facecap_puppet::live::{LivePuppet, Shown};
use facecap_render::{BackendChoice, Camera, Overlay, RenderOptions, Renderer};

use crate::pipeline::{Figures, Shared, Tracked};

/// The window's state.
pub struct App {
    shared: Arc<Shared>,
    puppet: LivePuppet,
    triangles: Vec<[usize; 3]>,
    camera: Camera,
    renderer: Option<Renderer>,
    renderer_error: Option<String>,
    puppet_size: (u32, u32),
    frame_tex: Option<egui::TextureHandle>,
    puppet_tex: Option<egui::TextureHandle>,
    current: Option<Tracked>,
    shown_how: Option<Shown>,
    error: Option<String>,
    figures: Arc<Mutex<Figures>>,
    first_shown: Option<Instant>,
    recent: VecDeque<Instant>,
    exit_after: Option<u64>,
    cleared: bool,
}

impl std::fmt::Debug for App {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("App").finish_non_exhaustive()
    }
}

impl App {
    /// The window over the tracking thread's `shared` slot, posing `puppet`; the model's
    /// `triangles` are drawn over the frames; `figures` receives the take's figures.
    pub fn new(
        shared: Arc<Shared>,
        puppet: LivePuppet,
        triangles: Vec<[usize; 3]>,
        figures: Arc<Mutex<Figures>>,
        exit_after: Option<u64>,
    ) -> Self {
        let lb = facecap_mesh::Aabb::of_points(&puppet.puppet().l_base);
        let (center, radius) = lb.map_or((nalgebra::Vector3::zeros(), 1.0), |b| {
            (b.center(), 0.75 * b.diagonal())
        });
        App {
            shared,
            puppet,
            triangles,
            camera: Camera::frontal(center, radius),
            renderer: None,
            renderer_error: None,
            puppet_size: (480, 480),
            frame_tex: None,
            puppet_tex: None,
            current: None,
            shown_how: None,
            error: None,
            figures,
            first_shown: None,
            recent: VecDeque::new(),
            exit_after,
            cleared: false,
        }
    }

    /// Frames shown so far.
    pub fn shown(&self) -> u64 {
        self.figures.lock().map(|f| f.shown).unwrap_or(0)
    }

    /// Shows the latest tracked frame, if there is a new one: poses and draws the puppet.
    fn update_frame(&mut self, ctx: &egui::Context) {
        let Some(t) = self.shared.take() else {
            return;
        };
        let (w, h) = (t.size.0 as f64, t.size.1 as f64);
        let posed = match self.puppet.frame(&t.relative, w, h, t.lost) {
            Ok(p) => p,
            Err(e) => {
                self.error = Some(format!("frame {}: {e}", t.name));
                return;
            }
        };
        self.shown_how = Some(posed.1);
        if self.renderer.is_none() && self.renderer_error.is_none() {
            let (pw, ph) = self.puppet_size;
            match Renderer::offscreen(pw, ph, 1, BackendChoice::Auto) {
                Ok(mut r) => {
                    r.set_mesh(&self.puppet.puppet().mesh);
                    self.renderer = Some(r);
                }
                Err(e) => self.renderer_error = Some(e.to_string()),
            }
        }
        if let Some(r) = self.renderer.as_mut() {
            let drawn = r.set_positions(&posed.0).and_then(|()| {
                r.render(&self.camera, &RenderOptions::default(), &Overlay::default())
            });
            match drawn {
                Ok(img) => {
                    let img = egui::ColorImage::from_rgba_unmultiplied(
                        [img.width() as usize, img.height() as usize],
                        img.as_raw(),
                    );
                    match &mut self.puppet_tex {
                        Some(tex) => tex.set(img, egui::TextureOptions::LINEAR),
                        None => {
                            self.puppet_tex =
                                Some(ctx.load_texture("puppet", img, egui::TextureOptions::LINEAR))
                        }
                    }
                }
                Err(e) => self.renderer_error = Some(e.to_string()),
            }
        }
        let img = facecap_gui::color_image(&t.image);
        match &mut self.frame_tex {
            Some(tex) => tex.set(img, egui::TextureOptions::LINEAR),
            None => {
                self.frame_tex = Some(ctx.load_texture("frame", img, egui::TextureOptions::LINEAR))
            }
        }
        let now = Instant::now();
        if let Ok(mut f) = self.figures.lock() {
            f.shown += 1;
            f.latency_ms.push((now - t.arrived).as_secs_f64() * 1e3);
            f.track_ms.push(t.track_ms);
            let first = *self.first_shown.get_or_insert(now);
            f.span_s = (now - first).as_secs_f64();
        }
        self.recent.push_back(now);
        while self.recent.len() > 30 {
            self.recent.pop_front();
        }
        self.current = Some(t);
    }

    fn rate(&self) -> Option<f64> {
        let (a, b) = (self.recent.front()?, self.recent.back()?);
        let n = self.recent.len();
        (n > 1 && b > a).then(|| (n - 1) as f64 / (*b - *a).as_secs_f64())
    }
}

impl facecap_gui::Window for App {
    fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        if ctx.input(|i| i.key_pressed(egui::Key::R)) {
            self.shared.reinit.store(true, Ordering::SeqCst);
        }
        if ctx.input(|i| i.key_pressed(egui::Key::N)) {
            self.puppet.reset_neutral();
        }
        if ctx.input(|i| i.key_pressed(egui::Key::S)) {
            let on = self.shared.smoothing.load(Ordering::SeqCst);
            self.shared.smoothing.store(!on, Ordering::SeqCst);
        }
        self.update_frame(&ctx);
        let frame = facecap_gui::central_frame(ui.style(), self.cleared);
        egui::CentralPanel::default().frame(frame).show(ui, |ui| {
            ui.horizontal(|ui| {
                if ui.button("Re-initialise (R)").clicked() {
                    self.shared.reinit.store(true, Ordering::SeqCst);
                }
                if ui.button("Neutral (N)").clicked() {
                    self.puppet.reset_neutral();
                }
                let on = self.shared.smoothing.load(Ordering::SeqCst);
                if ui.button(if on { "Smoothing on (S)" } else { "Smoothing off (S)" }).clicked() {
                    self.shared.smoothing.store(!on, Ordering::SeqCst);
                }
            });
            let figures = self.figures.lock().map(|f| f.clone()).unwrap_or_default();
            let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
            let status = match &self.current {
                Some(t) if t.lost => format!("{}: lost ({})", t.name, t.why.unwrap_or("?")),
                Some(t) => format!(
                    "{}: found{}",
                    t.name,
                    if self.shown_how == Some(Shown::Easing) { ", easing back" } else { "" }
                ),
                None => "waiting for the first frame".to_string(),
            };
            ui.label(format!(
                "{status} · shown {} ({}) · latency {:.1} ms · tracking {:.1} ms · not shown {} · damaged {}",
                figures.shown,
                self.rate().map_or("-".to_string(), |r| format!("{r:.1} fps")),
                last(&figures.latency_ms),
                last(&figures.track_ms),
                self.shared.replaced.load(Ordering::SeqCst),
                self.shared.damaged.load(Ordering::SeqCst),
            ));
            if let Some(e) = self.shared.ended() {
                ui.colored_label(egui::Color32::from_rgb(230, 120, 60), e);
            }
            for e in [&self.error, &self.renderer_error].into_iter().flatten() {
                ui.colored_label(egui::Color32::from_rgb(230, 80, 60), e);
            }
            let avail = ui.available_size();
            let half = (avail.x - 12.0) / 2.0;
            ui.horizontal(|ui| {
                if let (Some(tex), Some(t)) = (&self.frame_tex, &self.current) {
                    let [w, h] = tex.size();
                    let scale = (half / w as f32).min((avail.y - 10.0) / h as f32).max(0.05);
                    let size = egui::vec2(w as f32 * scale, h as f32 * scale);
                    let rect = ui.add(egui::Image::new((tex.id(), size))).rect;
                    let at = |k: usize| {
                        let p = t.points[k];
                        rect.min + egui::vec2(p[0] * scale, p[1] * scale)
                    };
                    let colour = if t.lost {
                        egui::Color32::from_rgb(230, 80, 60)
                    } else {
                        egui::Color32::from_rgb(60, 220, 90)
                    };
                    let painter = ui.painter();
                    let n = t.points.len();
                    for tri in &self.triangles {
                        if tri.iter().all(|&k| k < n) {
                            for (a, b) in [(0, 1), (1, 2), (2, 0)] {
                                painter.line_segment([at(tri[a]), at(tri[b])], egui::Stroke::new(1.0, colour.gamma_multiply(0.6)));
                            }
                        }
                    }
                    for k in 0..n {
                        painter.circle_filled(at(k), 2.0, colour);
                    }
                }
                if let Some(tex) = &self.puppet_tex {
                    let [w, h] = tex.size();
                    let scale = (half / w as f32).min((avail.y - 10.0) / h as f32).max(0.05);
                    ui.add(egui::Image::new((tex.id(), egui::vec2(w as f32 * scale, h as f32 * scale))));
                }
            });
        });
        let done = self.exit_after.is_some_and(|n| self.shown() >= n)
            || (self.exit_after.is_some()
                && self.shared.ended().is_some()
                && self
                    .shared
                    .latest
                    .lock()
                    .map(|s| s.is_none())
                    .unwrap_or(true));
        if done {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        ctx.request_repaint();
    }

    fn set_cleared_background(&mut self, on: bool) {
        self.cleared = on;
    }

    fn bench_step(&mut self) {}
}
