//! The preview window: the left and right views side by side as they arrive (rectified,
//! with epipolar rows drawn, when a calibration is given), the chessboard's corners as
//! they are found, and the pairs taken so far. Space (or the button) takes the pair shown;
//! with `--interval` pairs are taken by time; in chessboard mode only a pair whose views
//! both see the whole board is taken, and the coverage of the image is drawn.

use eframe::egui;
use facecap_camera::rectify::Rectification;
use facecap_camera::rig::StereoRig;
use facecap_capture::StereoFrame;
use facecap_core::frame_image::FrameImage;

use crate::session::{Boards, Session, Verdict};
use crate::source::PairSource;

/// A calibration for the preview: views rectified, rows epipolar.
#[derive(Debug, Clone)]
pub struct Preview {
    /// The rig.
    pub rig: StereoRig,
    /// Its rectification.
    pub rectification: Rectification,
}

/// The window's state.
pub struct App {
    source: PairSource,
    session: Session,
    preview: Option<Preview>,
    current: Option<(StereoFrame, Option<Boards>)>,
    textures: Option<[egui::TextureHandle; 2]>,
    fresh: bool,
    last: String,
    ended: Option<String>,
    take: bool,
    cleared: bool,
    paused: bool,
    pulled_in_frame: Option<u64>,
}

impl std::fmt::Debug for App {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("App")
            .field("taken", &self.session.taken())
            .field("last", &self.last)
            .finish_non_exhaustive()
    }
}

impl App {
    /// A window over `source`, taking pairs into `session`.
    pub fn new(source: PairSource, session: Session, preview: Option<Preview>) -> Self {
        App {
            source,
            session,
            preview,
            current: None,
            textures: None,
            fresh: false,
            last: "press Space to take the pair shown".to_string(),
            ended: None,
            take: false,
            cleared: false,
            paused: false,
            pulled_in_frame: None,
        }
    }

    /// Starts paused: the first pair is shown and held.
    pub fn paused(mut self) -> Self {
        self.paused = true;
        self
    }

    /// The session (pairs taken, coverage).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The last thing that happened, as shown in the status line.
    pub fn status(&self) -> &str {
        &self.last
    }

    /// Why the source ended, once it has.
    pub fn ended(&self) -> Option<&str> {
        self.ended.as_deref()
    }

    /// The pair shown with its boards.
    pub fn current(&self) -> Option<&(StereoFrame, Option<Boards>)> {
        self.current.as_ref()
    }

    /// Pauses or resumes the source (as P does).
    pub fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
    }

    /// Asks for the pair shown to be taken (as Space does).
    pub fn request_take(&mut self) {
        self.take = true;
    }

    /// Pulls the next pair and offers it (automatic taking), or takes the one shown when
    /// asked for.
    pub fn step(&mut self) {
        if self.take {
            self.take = false;
            if let Some((pair, boards)) = &self.current {
                let r = self.session.offer(pair, true, boards.as_ref());
                self.last = describe(r, &self.session);
            }
        }
        let hold = self.paused && self.current.is_some();
        if self.ended.is_some() || hold || self.session.done() {
            return;
        }
        loop {
            match self.source.next() {
                None => {
                    self.ended = Some("the source ended".to_string());
                    return;
                }
                Some(Err(e)) if e.is_dropped_frame() => {
                    self.last = e.to_string();
                    continue;
                }
                Some(Err(e)) => {
                    self.ended = Some(e.to_string());
                    return;
                }
                Some(Ok(pair)) => {
                    let boards = self.session.boards(&pair);
                    if self.session.settings().automatic {
                        let r = self.session.offer(&pair, false, boards.as_ref());
                        if !matches!(r, Ok(Verdict::NotDue)) {
                            self.last = describe(r, &self.session);
                        }
                    }
                    self.current = Some((pair, boards));
                    self.fresh = true;
                    return;
                }
            }
        }
    }

    fn upload(&mut self, ctx: &egui::Context) {
        if !self.fresh {
            return;
        }
        self.fresh = false;
        let Some((pair, _)) = &self.current else {
            return;
        };
        let view = |img: &FrameImage, left: bool| -> egui::ColorImage {
            match &self.preview {
                Some(p) => {
                    let g = img.to_grey();
                    let r = if left {
                        p.rectification.rectify_left_image(&p.rig, &g, 0.0)
                    } else {
                        p.rectification.rectify_right_image(&p.rig, &g, 0.0)
                    };
                    facecap_gui::color_image(&FrameImage::Grey(r))
                }
                None => facecap_gui::color_image(img),
            }
        };
        let (l, r) = (view(&pair.left.image, true), view(&pair.right.image, false));
        match &mut self.textures {
            Some([a, b]) => {
                a.set(l, egui::TextureOptions::LINEAR);
                b.set(r, egui::TextureOptions::LINEAR);
            }
            None => {
                self.textures = Some([
                    ctx.load_texture("left", l, egui::TextureOptions::LINEAR),
                    ctx.load_texture("right", r, egui::TextureOptions::LINEAR),
                ])
            }
        }
    }

    /// Where an original image point is shown (rectified when previewing rectified).
    fn shown_point(&self, left: bool, p: nalgebra::Vector2<f64>) -> nalgebra::Vector2<f64> {
        match &self.preview {
            Some(pr) if left => pr.rectification.rectify_left_point(&pr.rig, p),
            Some(pr) => pr.rectification.rectify_right_point(&pr.rig, p),
            None => p,
        }
    }
}

fn describe(r: anyhow::Result<Verdict>, s: &Session) -> String {
    match r {
        Ok(Verdict::Taken(name)) => match s.settings().chessboard {
            Some(_) => format!(
                "took pair {name}; image covered {:.0}%",
                s.coverage() * 100.0
            ),
            None => format!("took pair {name}"),
        },
        Ok(Verdict::NotDue) => "waiting".to_string(),
        Ok(Verdict::NoBoard { left, right }) => format!(
            "not taken: the whole board is not in the {} view{}",
            match (left, right) {
                (true, true) => "left and right",
                (true, false) => "left",
                _ => "right",
            },
            if left && right { "s" } else { "" }
        ),
        Ok(Verdict::Still) => "not taken: the board has not moved since the last pair".to_string(),
        Ok(Verdict::Done) => "done: the count is reached".to_string(),
        Err(e) => format!("could not save the pair: {e:#}"),
    }
}

impl facecap_gui::Window for App {
    fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        if ctx.input(|i| i.key_pressed(egui::Key::Space)) {
            self.take = true;
        }
        if ctx.input(|i| i.key_pressed(egui::Key::P)) {
            self.paused = !self.paused;
        }
        // One pair a frame (egui may draw a frame in more than one pass).
        let frame_nr = ctx.cumulative_frame_nr();
        if self.pulled_in_frame != Some(frame_nr) {
            self.pulled_in_frame = Some(frame_nr);
            self.step();
        }
        self.upload(&ctx);
        let frame = facecap_gui::central_frame(ui.style(), self.cleared);
        egui::CentralPanel::default().frame(frame).show(ui, |ui| {
            ui.horizontal(|ui| {
                if ui.button("Take pair (Space)").clicked() {
                    self.take = true;
                }
                let pause = if self.paused {
                    "Resume (P)"
                } else {
                    "Pause (P)"
                };
                if ui.button(pause).clicked() {
                    self.paused = !self.paused;
                }
                let count = match self.session.settings().count {
                    Some(n) => format!("{} of {n} pairs", self.session.taken()),
                    None => format!("{} pairs", self.session.taken()),
                };
                ui.label(format!("{count} in {}", self.session.out().display()));
            });
            ui.label(&self.last);
            if let Some(e) = &self.ended {
                ui.colored_label(egui::Color32::from_rgb(230, 120, 60), e);
            }
            if let Some(s) = self.source.pairing() {
                ui.label(format!(
                    "pairing: skew mean {:.1} ms, max {:.1} ms; {} + {} frames without a partner",
                    s.mean_skew().as_secs_f64() * 1e3,
                    s.max_skew.as_secs_f64() * 1e3,
                    s.dropped_left,
                    s.dropped_right
                ));
            }
            let Some([lt, rt]) = self.textures.clone() else {
                ui.label("waiting for the first pair");
                return;
            };
            let [w, h] = lt.size();
            let avail = ui.available_size();
            let scale = ((avail.x - 8.0) / (2.0 * w as f32))
                .min((avail.y - 70.0) / h as f32)
                .max(0.05);
            let size = egui::vec2(w as f32 * scale, h as f32 * scale);
            let mut rects = [egui::Rect::NOTHING; 2];
            ui.horizontal(|ui| {
                for (k, t) in [&lt, &rt].into_iter().enumerate() {
                    let r = ui.add(egui::Image::new((t.id(), size))).rect;
                    rects[k] = r;
                }
            });
            let painter = ui.painter();
            let to_screen = |k: usize, p: nalgebra::Vector2<f64>| {
                rects[k].min + egui::vec2(p.x as f32 * scale, p.y as f32 * scale)
            };
            if self.preview.is_some() {
                // Epipolar rows: one every 40 image rows, across both views.
                let mut y = 20.0;
                while y < h as f32 {
                    let sy = rects[0].min.y + y * scale;
                    painter.line_segment(
                        [
                            egui::pos2(rects[0].min.x, sy),
                            egui::pos2(rects[1].max.x, sy),
                        ],
                        egui::Stroke::new(
                            1.0,
                            egui::Color32::from_rgba_unmultiplied(80, 200, 255, 90),
                        ),
                    );
                    y += 40.0;
                }
            }
            if let Some((_, Some(b))) = &self.current {
                for (k, board) in [&b.left, &b.right].into_iter().enumerate() {
                    let Some(board) = board else { continue };
                    for (i, &c) in board.corners.iter().enumerate() {
                        let colour = if i == 0 {
                            egui::Color32::RED
                        } else {
                            egui::Color32::from_rgb(60, 220, 90)
                        };
                        painter.circle_filled(
                            to_screen(k, self.shown_point(k == 0, c)),
                            2.5,
                            colour,
                        );
                    }
                }
                // The coverage grid over the left view.
                let (gc, gr) = self.session.settings().grid;
                for (i, &c) in self.session.covered_cells().iter().enumerate() {
                    let (cx, cy) = ((i % gc) as f32, (i / gc) as f32);
                    let cell = egui::Rect::from_min_size(
                        rects[0].min + egui::vec2(cx * size.x / gc as f32, cy * size.y / gr as f32),
                        egui::vec2(size.x / gc as f32, size.y / gr as f32),
                    );
                    if c {
                        painter.rect_filled(
                            cell,
                            0.0,
                            egui::Color32::from_rgba_unmultiplied(60, 220, 90, 40),
                        );
                    }
                }
                ui.label(format!(
                    "image covered by taken boards: {:.0}%",
                    self.session.coverage() * 100.0
                ));
            }
        });
        if self.source.is_live() || !self.paused {
            ctx.request_repaint();
        }
    }

    fn set_cleared_background(&mut self, on: bool) {
        self.cleared = on;
    }

    fn bench_step(&mut self) {}
}
