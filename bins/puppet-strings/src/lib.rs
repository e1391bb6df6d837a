//! `puppet-strings`: the string editor's window (egui). The state and every edit live in
//! `facecap_puppet::editor::StringEditor`; this crate draws the mesh (the puppet
//! renderer's offscreen image, GPU or CPU), the strings as named markers and the landmark
//! list, and turns input into editor calls:
//!
//! - left click on the mesh: tie the current landmark's string to the vertex under the
//!   cursor (the nearest corner of the first triangle hit; eyeballs, teeth and lashes are
//!   clicked through); a click on a landmark in the list makes it current (re-pick it);
//! - left drag: orbit; right or middle drag: pan; wheel: zoom; `F` frames the strings;
//! - `M` (or the button): mirror the current landmark from its left/right partner;
//!   Delete: remove its string; Ctrl+Z / Ctrl+Y (Ctrl+Shift+Z): undo / redo; Ctrl+S: save;
//! - with preview frames (`--preview FRAMES`), the slider poses the puppet by the current
//!   strings (RBF, the first frame as the neutral), once every landmark has a string.

use std::path::PathBuf;

use anyhow::{Context, Result};
use eframe::egui;
use facecap_core::shape::Shape3;
use facecap_puppet::editor::StringEditor;
use facecap_puppet::strings::click_ray_pixels;
use facecap_puppet::{Animator, DeformKind, Puppet, RbfOptions, to_puppet_axes};
use facecap_render::{BackendChoice, Camera, Overlay, RenderOptions, Renderer};
use nalgebra::Vector3;

/// Frames to preview: name, control shape, the image size its coordinates refer to.
pub type PreviewFrame = (String, Shape3, (f64, f64));

/// Preview frames of synthetic expressions: face-synth's procedural head (its first
/// subject) at rest, then making each expression at full strength, at the scheme's
/// landmarks, in the `.asf3d` conventions of a 640x480 view (x, y relative with y down,
/// z away from the viewer); the first frame is the neutral the others are posed from.
pub fn synthetic_frames(
    scheme: &facecap_core::scheme::Scheme,
    expressions: &[facecap_synth::expression::Expression],
) -> Result<Vec<PreviewFrame>> {
    use facecap_synth::expression::Expression;
    let subject = facecap_synth::head::Subject::generate(0, 0);
    let head = facecap_synth::procedural::ProceduralHead::new(subject.shape);
    let names = scheme.names().with_context(|| {
        format!(
            "the scheme {} has no point names for the synthetic head",
            scheme.name()
        )
    })?;
    let vertices: Vec<u32> = names
        .iter()
        .map(|n| {
            head.landmarks.get(n).copied().with_context(|| {
                format!("the synthetic head has no landmark '{n}' (use facecap-sparse or facecap-expressive)")
            })
        })
        .collect::<Result<_>>()?;
    let (w, h) = (640.0, 480.0);
    let mut frames = Vec::new();
    for e in std::iter::once(Expression::Neutral).chain(expressions.iter().copied()) {
        let pos = head.positions(&e.weights(1.0));
        let pts = vertices
            .iter()
            .map(|&v| {
                let p = pos[v as usize];
                Vector3::new(p.x / w, -p.y / h, -p.z)
            })
            .collect();
        frames.push((
            e.name().to_string(),
            Shape3::from_points(pts, facecap_core::shape::Coordinates::Relative),
            (w, h),
        ));
    }
    Ok(frames)
}

/// The editor window's state.
pub struct App {
    /// The strings being edited.
    pub editor: StringEditor,
    /// Where Save writes.
    pub out: PathBuf,
    /// The mesh's file name, written into the strings file.
    pub mesh_name: Option<String>,
    renderer: Option<Renderer>,
    /// Why there is no renderer (shown instead of the mesh).
    renderer_error: Option<String>,
    texture: Option<egui::TextureHandle>,
    /// The size the last image was rendered at, and whether it must be redrawn.
    rendered: Option<(u32, u32)>,
    stale: bool,
    /// Orbit camera: yaw and pitch (degrees), zoom (1 = the strings fill the view), pan.
    pub yaw: f64,
    pub pitch: f64,
    pub zoom: f64,
    pan: Vector3<f64>,
    centre: Vector3<f64>,
    radius: f64,
    /// The rect the mesh was drawn in (screen points), for tests and picking.
    pub view_rect: Option<egui::Rect>,
    /// The last message (what a click did, why a save failed).
    pub message: String,
    preview: Vec<PreviewFrame>,
    /// The previewed frame (`None`: the rest mesh).
    pub preview_index: Option<usize>,
    posed: Option<(usize, Vec<[f32; 3]>)>,
    /// The puppet bound to the current strings and the alignment to the first preview
    /// frame, and the strings it was bound with: made once per set of strings, not per
    /// frame shown.
    bound: Option<(Vec<Option<u32>>, Puppet, Animator)>,
    /// The panels are not filled: the window's clear colour is their background (set by
    /// the binary, which clears with `visuals.panel_fill`; a software renderer pays for
    /// every filled pixel, the clear is nearly free).
    pub cleared_background: bool,
}

impl App {
    /// The window for `editor`, saving to `out`.
    pub fn new(
        editor: StringEditor,
        out: PathBuf,
        mesh_name: Option<String>,
        preview: Vec<PreviewFrame>,
    ) -> App {
        let mut app = App {
            editor,
            out,
            mesh_name,
            renderer: None,
            renderer_error: None,
            texture: None,
            rendered: None,
            stale: true,
            yaw: 0.0,
            pitch: 0.0,
            zoom: 1.0,
            pan: Vector3::zeros(),
            centre: Vector3::zeros(),
            radius: 1.0,
            view_rect: None,
            message: String::new(),
            preview,
            preview_index: None,
            posed: None,
            bound: None,
            cleared_background: false,
        };
        app.frame_view();
        app
    }

    /// Frames the camera on the tied strings (on the whole mesh before any).
    pub fn frame_view(&mut self) {
        let mesh = self.editor.mesh();
        let pts: Vec<Vector3<f64>> = {
            let m = self.editor.markers();
            if m.len() >= 3 {
                m.into_iter().map(|(_, p)| p).collect()
            } else {
                mesh.positions.clone()
            }
        };
        if let Some(b) = facecap_mesh::Aabb::of_points(&pts) {
            self.centre = b.center();
            self.radius = (0.75 * b.diagonal()).max(1e-9);
        }
        self.pan = Vector3::zeros();
        self.zoom = 1.0;
        self.stale = true;
    }

    /// Turns the orbit camera by `yaw` and `pitch` degrees (pitch kept within 85).
    pub fn orbit(&mut self, yaw: f64, pitch: f64) {
        self.yaw -= yaw;
        self.pitch = (self.pitch + pitch).clamp(-85.0, 85.0);
        self.stale = true;
    }

    /// The camera now.
    pub fn camera(&self) -> Camera {
        let mut c = Camera::orbit(self.centre, self.radius * self.zoom, self.yaw, self.pitch);
        c.eye += self.pan;
        c.target += self.pan;
        c
    }

    /// The ray through a point of the view (screen points).
    fn ray_at(&self, pos: egui::Pos2) -> Option<facecap_mesh::Ray> {
        let rect = self.view_rect?;
        let (w, h) = (rect.width() as f64, rect.height() as f64);
        let inv = self.camera().view_projection(w / h).try_inverse()?;
        click_ray_pixels(
            &inv,
            (pos.x - rect.min.x) as f64,
            (pos.y - rect.min.y) as f64,
            w,
            h,
        )
    }

    /// A click at `pos` (screen points): ties the current landmark to the vertex there:
    /// of the corners of the first triangles hit by the click's ray and eight around it
    /// 2 points away, the one shown nearest the click (so that a click on a vertex at the
    /// edge of a hole, an eyelid's margin, takes it rather than what the ray finds
    /// through the hole; the thesis's rule, the nearest corner of the triangle hit, with
    /// a little snapping).
    pub fn click(&mut self, pos: egui::Pos2) {
        let mut best: Option<(f32, u32)> = None;
        for k in 0..9 {
            let at = if k == 0 {
                pos
            } else {
                let a = std::f32::consts::TAU * (k - 1) as f32 / 8.0;
                pos + 2.0 * egui::vec2(a.cos(), a.sin())
            };
            let Some(ray) = self.ray_at(at) else { continue };
            for v in self.editor.corners_hit(&ray) {
                let p = self.editor.mesh().positions[v as usize];
                let Some(s) = self.project(&p) else { continue };
                let d = s.distance(pos);
                if best.is_none_or(|b| d < b.0) {
                    best = Some((d, v));
                }
            }
        }
        let name = self.editor.current_name();
        let current = self.editor.current();
        self.message = match best {
            Some((_, v)) => match self.editor.tie(current, v) {
                Ok(()) => format!("{name}: vertex {v}"),
                Err(e) => e.to_string(),
            },
            None => "no mesh there".to_string(),
        };
        self.edited();
    }

    /// Mirrors the current landmark from its partner.
    pub fn mirror(&mut self) {
        let i = self.editor.current();
        let name = self.editor.name(i);
        self.message = match self.editor.mirror(i) {
            Ok(v) => format!("{name}: vertex {v} (mirrored)"),
            Err(e) => e.to_string(),
        };
        self.edited();
    }

    /// Writes the strings file.
    pub fn save(&mut self) {
        let out = self.out.clone();
        self.message = match self.editor.save(&out, self.mesh_name.as_deref()) {
            Ok(()) => format!("saved {}", out.display()),
            Err(e) => format!("not saved: {e}"),
        };
    }

    /// Shows preview frame `i` (`None`: the rest mesh).
    pub fn set_preview(&mut self, i: Option<usize>) {
        self.preview_index = i.filter(|&i| i < self.preview.len());
        self.stale = true;
    }

    /// The posed positions of the previewed frame, once drawn.
    pub fn posed(&self) -> Option<&[[f32; 3]]> {
        match (&self.posed, self.preview_index) {
            (Some((k, p)), Some(i)) if *k == i => Some(p),
            _ => None,
        }
    }

    /// After an edit of the strings: the mesh image is made again only when it shows a
    /// pose the strings make (the markers are painted over it every frame).
    fn edited(&mut self) {
        if self.preview_index.is_some() {
            self.stale = true;
        }
        self.posed = None;
    }

    /// The positions shown: the rest mesh, or the previewed frame posed by the strings.
    fn shown_positions(&mut self) -> Result<Option<Vec<[f32; 3]>>> {
        let Some(i) = self.preview_index else {
            return Ok(None);
        };
        let same_strings = self
            .bound
            .as_ref()
            .is_some_and(|(tied, _, _)| tied[..] == *self.editor.tied());
        if let Some((k, p)) = &self.posed
            && *k == i
            && same_strings
        {
            return Ok(Some(p.clone()));
        }
        if !same_strings {
            let strings = self.editor.strings()?;
            let puppet = Puppet::bind(
                self.editor.mesh().clone(),
                strings,
                Some(self.editor.scheme()),
                DeformKind::Rbf(RbfOptions::default()),
            )?;
            let (_, base, (bw, bh)) = &self.preview[0];
            let animator = Animator::with_alignment(
                &puppet.l_base,
                &to_puppet_axes(base, *bw, *bh),
                facecap_core::procrustes::FitKind::Similarity,
                None,
            )
            .context("the first preview frame")?;
            self.bound = Some((self.editor.tied().to_vec(), puppet, animator));
        }
        let Some((_, puppet, animator)) = &self.bound else {
            return Ok(None);
        };
        let (name, shape, (w, h)) = &self.preview[i];
        let t = animator
            .translations(&to_puppet_axes(shape, *w, *h))
            .with_context(|| format!("preview frame {name}"))?;
        let posed: Vec<[f32; 3]> = puppet
            .pose(&t)?
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect();
        self.posed = Some((i, posed.clone()));
        Ok(Some(posed))
    }

    /// Renders the mesh into the texture when the view or the strings changed.
    fn redraw(&mut self, ctx: &egui::Context, w: u32, h: u32) {
        if !self.stale && self.rendered == Some((w, h)) {
            return;
        }
        if self.renderer.is_none() && self.renderer_error.is_none() {
            match Renderer::offscreen(w, h, 1, BackendChoice::Auto) {
                Ok(mut r) => {
                    r.set_mesh(self.editor.mesh());
                    self.renderer = Some(r);
                }
                Err(e) => self.renderer_error = Some(e.to_string()),
            }
        }
        let shown = match self.shown_positions() {
            Ok(p) => p,
            Err(e) => {
                self.message = format!("no preview: {e:#}");
                self.preview_index = None;
                None
            }
        };
        let camera = self.camera();
        let Some(r) = self.renderer.as_mut() else {
            return;
        };
        let result = (|| -> Result<egui::ColorImage> {
            if self.rendered.is_some_and(|s| s != (w, h)) {
                r.resize(w, h)?;
            }
            match &shown {
                Some(p) => r.set_positions(p)?,
                None => {
                    let rest: Vec<[f32; 3]> = self
                        .editor
                        .mesh()
                        .positions
                        .iter()
                        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
                        .collect();
                    r.set_positions(&rest)?;
                }
            }
            let img = r.render(&camera, &RenderOptions::default(), &Overlay::default())?;
            Ok(egui::ColorImage::from_rgba_unmultiplied(
                [img.width() as usize, img.height() as usize],
                img.as_raw(),
            ))
        })();
        match result {
            Ok(img) => {
                match &mut self.texture {
                    Some(t) => t.set(img, egui::TextureOptions::LINEAR),
                    None => {
                        self.texture =
                            Some(ctx.load_texture("mesh", img, egui::TextureOptions::LINEAR))
                    }
                }
                self.rendered = Some((w, h));
                self.stale = false;
            }
            Err(e) => self.renderer_error = Some(format!("{e:#}")),
        }
    }

    /// Where a mesh point appears in the view (screen points), if in front of the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<egui::Pos2> {
        let rect = self.view_rect?;
        let vp = self
            .camera()
            .view_projection(rect.width() as f64 / rect.height() as f64);
        let q = vp * p.push(1.0);
        if q.w <= 0.0 {
            return None;
        }
        let (x, y) = (q.x / q.w, q.y / q.w);
        Some(egui::pos2(
            rect.min.x + ((x + 1.0) * 0.5) as f32 * rect.width(),
            rect.min.y + ((1.0 - y) * 0.5) as f32 * rect.height(),
        ))
    }

    /// Whether a mesh point is seen (the first surface along its ray is at it).
    fn visible(&self, p: &Vector3<f64>) -> bool {
        let eye = self.camera().eye;
        let ray = facecap_mesh::Ray {
            origin: eye,
            direction: p - eye,
        };
        match self.editor.first_hit(&ray) {
            Some(hit) => hit.t >= 1.0 - 1e-3,
            None => true,
        }
    }

    fn keys(&mut self, ctx: &egui::Context) {
        let (undo, redo, save, mirror, delete, frame) = ctx.input(|i| {
            let cmd = i.modifiers.command;
            (
                cmd && !i.modifiers.shift && i.key_pressed(egui::Key::Z),
                cmd && (i.key_pressed(egui::Key::Y)
                    || (i.modifiers.shift && i.key_pressed(egui::Key::Z))),
                cmd && i.key_pressed(egui::Key::S),
                !cmd && i.key_pressed(egui::Key::M),
                i.key_pressed(egui::Key::Delete),
                !cmd && i.key_pressed(egui::Key::F),
            )
        });
        if undo {
            self.message = if self.editor.undo() {
                "undone"
            } else {
                "nothing to undo"
            }
            .into();
            self.edited();
        }
        if redo {
            self.message = if self.editor.redo() {
                "redone"
            } else {
                "nothing to redo"
            }
            .into();
            self.edited();
        }
        if save {
            self.save();
        }
        if mirror {
            self.mirror();
        }
        if delete {
            let i = self.editor.current();
            if self.editor.clear(i).is_ok() {
                self.message = format!("{}: string removed", self.editor.name(i));
            }
            self.edited();
        }
        if frame {
            self.frame_view();
        }
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        let e = &self.editor;
        ui.heading("Strings");
        ui.label(format!(
            "{}: {} of {} landmarks{}",
            e.scheme().name(),
            e.done(),
            e.tied().len(),
            if e.is_dirty() { " (unsaved)" } else { "" }
        ));
        ui.label(match e.tied()[e.current()] {
            Some(_) => format!("Click on the mesh to move: {}", e.current_name()),
            None => format!("Click on the mesh to place: {}", e.current_name()),
        });
        ui.horizontal(|ui| {
            if ui.button("Save").clicked() {
                self.save();
            }
            if ui.button("Undo").clicked() {
                self.editor.undo();
                self.edited();
            }
            if ui.button("Redo").clicked() {
                self.editor.redo();
                self.edited();
            }
        });
        ui.horizontal(|ui| {
            if ui.button("Mirror").clicked() {
                self.mirror();
            }
            if ui.button("Remove").clicked() {
                let i = self.editor.current();
                let _ = self.editor.clear(i);
                self.edited();
            }
            if ui.button("Frame").clicked() {
                self.frame_view();
            }
        });
        if !self.preview.is_empty() {
            let mut on = self.preview_index.is_some();
            if ui.checkbox(&mut on, "Preview frames").changed() {
                self.preview_index = on.then_some(0);
                self.stale = true;
            }
            if let Some(i) = &mut self.preview_index {
                let n = self.preview.len();
                let name = self.preview[*i].0.clone();
                if ui.add(egui::Slider::new(i, 0..=n - 1).text(name)).changed() {
                    self.stale = true;
                }
            }
        }
        ui.label(&self.message);
        ui.separator();
        egui::ScrollArea::vertical().show(ui, |ui| {
            let mut select = None;
            for (i, t) in self.editor.tied().iter().enumerate() {
                let text = format!(
                    "{:>2} {} {}",
                    i,
                    self.editor.name(i),
                    t.map_or("-".to_string(), |v| format!("v{v}"))
                );
                if ui
                    .selectable_label(i == self.editor.current(), text)
                    .clicked()
                {
                    select = Some(i);
                }
            }
            if let Some(i) = select {
                let _ = self.editor.select(i);
            }
        });
    }

    /// The whole window.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.keys(&ctx);
        let mut side = egui::Frame::side_top_panel(ui.style());
        let mut central = egui::Frame::central_panel(ui.style());
        if self.cleared_background {
            side = side.fill(egui::Color32::TRANSPARENT);
            central = central.fill(egui::Color32::TRANSPARENT);
        }
        egui::Panel::left("strings")
            .default_size(260.0)
            .frame(side)
            .show(ui, |ui| self.side_panel(ui));
        egui::CentralPanel::default().frame(central).show(ui, |ui| {
            let size = ui.available_size();
            let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
            self.view_rect = Some(rect);
            let ppp = ctx.pixels_per_point();
            let (w, h) = (
                ((rect.width() * ppp).round() as u32).max(16),
                ((rect.height() * ppp).round() as u32).max(16),
            );
            // Input on the view.
            if response.clicked()
                && let Some(pos) = response.interact_pointer_pos()
            {
                self.click(pos);
            }
            if response.dragged_by(egui::PointerButton::Primary) {
                let d = response.drag_delta();
                self.orbit(0.4 * d.x as f64, 0.4 * d.y as f64);
            }
            if response.dragged_by(egui::PointerButton::Secondary)
                || response.dragged_by(egui::PointerButton::Middle)
            {
                let d = response.drag_delta();
                let c = self.camera();
                let fwd = (c.target - c.eye).normalize();
                let right = fwd.cross(&c.up).normalize();
                let up = right.cross(&fwd);
                let k = 2.0 * (c.target - c.eye).norm() / rect.height().max(1.0) as f64
                    * (0.5 * c.fov_y_deg.to_radians()).tan();
                self.pan += (-right * d.x as f64 + up * d.y as f64) * k;
                self.stale = true;
            }
            if response.hovered() {
                let scroll = ctx.input(|i| i.smooth_scroll_delta.y);
                if scroll != 0.0 {
                    self.zoom = (self.zoom * (-scroll as f64 / 400.0).exp()).clamp(0.05, 20.0);
                    self.stale = true;
                }
            }
            self.redraw(&ctx, w, h);
            let painter = ui.painter_at(rect);
            match (&self.texture, &self.renderer_error) {
                (_, Some(e)) => {
                    painter.text(
                        rect.center(),
                        egui::Align2::CENTER_CENTER,
                        format!("cannot draw the mesh: {e}"),
                        egui::FontId::proportional(14.0),
                        egui::Color32::LIGHT_RED,
                    );
                }
                (Some(t), None) => {
                    painter.image(
                        t.id(),
                        rect,
                        egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                        egui::Color32::WHITE,
                    );
                }
                (None, None) => {}
            }
            // The strings: a dot each (the current one highlighted and named, hidden
            // ones faint), and the name of the one under the cursor.
            let current = self.editor.current();
            let hover = response.hover_pos();
            let mut nearest: Option<(f32, egui::Pos2, usize)> = None;
            let positions: Vec<[f32; 3]> = match &self.posed {
                Some((_, p)) if self.preview_index.is_some() => p.clone(),
                _ => Vec::new(),
            };
            for (i, p) in self.editor.markers() {
                let v = self.editor.tied()[i].unwrap_or(0) as usize;
                let p = positions
                    .get(v)
                    .map_or(p, |q| Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64));
                let Some(s) = self.project(&p) else { continue };
                let seen = self.visible(&p);
                let colour = match (i == current, seen) {
                    (true, _) => egui::Color32::from_rgb(255, 220, 0),
                    (false, true) => egui::Color32::from_rgb(230, 60, 40),
                    (false, false) => egui::Color32::from_rgba_unmultiplied(230, 60, 40, 70),
                };
                painter.circle_filled(s, if i == current { 4.5 } else { 3.0 }, colour);
                if i == current {
                    painter.text(
                        s + egui::vec2(6.0, 0.0),
                        egui::Align2::LEFT_CENTER,
                        self.editor.name(i),
                        egui::FontId::proportional(12.0),
                        colour,
                    );
                }
                if let Some(h) = hover {
                    let d = h.distance(s);
                    if d < 12.0 && nearest.is_none_or(|n| d < n.0) {
                        nearest = Some((d, s, i));
                    }
                }
            }
            if let Some((_, s, i)) = nearest
                && i != current
            {
                painter.text(
                    s + egui::vec2(6.0, 0.0),
                    egui::Align2::LEFT_CENTER,
                    self.editor.name(i),
                    egui::FontId::proportional(12.0),
                    egui::Color32::WHITE,
                );
            }
        });
    }
}
