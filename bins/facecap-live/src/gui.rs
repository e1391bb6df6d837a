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
use facecap_puppet::live::Shown;

use crate::pipeline::{Figures, Posed, Shared};

/// The window's state.
pub struct App {
    shared: Arc<Shared>,
    triangles: Vec<[usize; 3]>,
    frame_tex: Option<egui::TextureHandle>,
    puppet_tex: Option<egui::TextureHandle>,
    current: Option<Posed>,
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
    /// The window over the worker threads' `shared` slots; the model's `triangles` are
    /// drawn over the frames; `figures` receives the take's figures.
    pub fn new(
        shared: Arc<Shared>,
        triangles: Vec<[usize; 3]>,
        figures: Arc<Mutex<Figures>>,
        exit_after: Option<u64>,
    ) -> Self {
        App {
            shared,
            triangles,
            frame_tex: None,
            puppet_tex: None,
            current: None,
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

    /// Shows the latest posed frame, if there is a new one: hands its two pictures to
    /// the window.
    fn update_frame(&mut self, ctx: &egui::Context) {
        let Some(mut p) = self.shared.take() else {
            return;
        };
        let upload =
            |tex: &mut Option<egui::TextureHandle>, name: &str, img: egui::ColorImage| match tex {
                Some(t) => t.set(img, egui::TextureOptions::LINEAR),
                None => *tex = Some(ctx.load_texture(name, img, egui::TextureOptions::LINEAR)),
            };
        if let Some(img) = p.puppet.take() {
            let img = egui::ColorImage::from_rgba_unmultiplied(
                [img.width() as usize, img.height() as usize],
                img.as_raw(),
            );
            upload(&mut self.puppet_tex, "puppet", img);
        }
        upload(
            &mut self.frame_tex,
            "frame",
            facecap_gui::color_image(&p.tracked.image),
        );
        let now = Instant::now();
        if let Ok(mut f) = self.figures.lock() {
            f.record(&p, now);
            let first = *self.first_shown.get_or_insert(now);
            f.span_s = (now - first).as_secs_f64();
        }
        self.recent.push_back(now);
        while self.recent.len() > 30 {
            self.recent.pop_front();
        }
        self.current = Some(p);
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
        if self.shared.wake.get().is_none() {
            let c = ctx.clone();
            let _ = self.shared.wake.set(Box::new(move || c.request_repaint()));
        }
        if ctx.input(|i| i.key_pressed(egui::Key::R)) {
            self.shared.reinit.store(true, Ordering::SeqCst);
        }
        if ctx.input(|i| i.key_pressed(egui::Key::N)) {
            self.shared.reset_neutral.store(true, Ordering::SeqCst);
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
                    self.shared.reset_neutral.store(true, Ordering::SeqCst);
                }
                let on = self.shared.smoothing.load(Ordering::SeqCst);
                if ui.button(if on { "Smoothing on (S)" } else { "Smoothing off (S)" }).clicked() {
                    self.shared.smoothing.store(!on, Ordering::SeqCst);
                }
            });
            let figures = self.figures.lock().map(|f| f.clone()).unwrap_or_default();
            let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
            let status = match self.current.as_ref() {
                Some(p) if p.tracked.lost => {
                    format!("{}: lost ({})", p.tracked.name, p.tracked.why.unwrap_or("?"))
                }
                Some(p) => format!(
                    "{}: found{}",
                    p.tracked.name,
                    if p.how == Shown::Easing { ", easing back" } else { "" }
                ),
                None => "waiting for the first frame".to_string(),
            };
            ui.label(format!(
                "{status} · shown {} ({}) · latency {:.1} ms to the puppet, {:.1} ms to the window · tracking {:.1} ms · puppet {:.1} ms · not shown {} · damaged {}",
                figures.shown,
                self.rate().map_or("-".to_string(), |r| format!("{r:.1} fps")),
                last(&figures.latency_ms),
                last(&figures.shown_ms),
                last(&figures.track_ms),
                last(&figures.puppet_ms),
                self.shared.not_shown(),
                self.shared.damaged.load(Ordering::SeqCst),
            ));
            if let Some(e) = self.shared.ended() {
                ui.colored_label(egui::Color32::from_rgb(230, 120, 60), e);
            }
            if let Some(e) = self.shared.puppet_error() {
                ui.colored_label(egui::Color32::from_rgb(230, 80, 60), e);
            }
            let avail = ui.available_size();
            let half = (avail.x - 12.0) / 2.0;
            ui.horizontal(|ui| {
                if let (Some(tex), Some(t)) = (&self.frame_tex, self.current.as_ref().map(|p| &p.tracked)) {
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
            || (self.exit_after.is_some() && self.shared.finished());
        if done {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        // Drawn again when the puppet thread has a new frame (it wakes the window), and
        // a few times a second for the figures: not as fast as it can, which would take
        // the CPU the tracker and the puppet need.
        ctx.request_repaint_after(std::time::Duration::from_millis(250));
    }

    fn set_cleared_background(&mut self, on: bool) {
        self.cleared = on;
    }

    fn bench_step(&mut self) {}
}
