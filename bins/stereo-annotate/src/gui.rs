//! `stereo-annotate gui`: the annotation window (egui). The annotation state and every
//! edit live in `facecap_stereo::session::PairSession`; the folder's pairs and their
//! progress in [`crate::folder`]; the assisted starts in [`crate::assist`]. This module
//! draws and turns input into those calls.
//!
//! - The left and right images are shown side by side, rectified (rows are epipolar
//!   lines), with one zoom and pan for both: wheel zooms about the cursor (to 40 screen
//!   points a pixel), right or middle drag pans, `F` fits.
//! - Left click in the left image places the current landmark (shown with its group and
//!   in the scheme diagram) and matches it at once; the right point is drawn in its
//!   confidence's colour with the epipolar row; flagged points (low confidence, no match)
//!   are listed for review.
//! - Drag any point: in the left image it is placed again (and re-matched); in the right
//!   image it moves along its row only (its depth changes); Shift+drag in the left image
//!   moves the point's whole group. Arrow keys nudge the selected point by 0.1 pixel
//!   (Shift: 1 pixel); `R` re-matches it, Shift+`R` every point; Delete removes it.
//! - Ctrl+Z / Ctrl+Y undo and redo; Ctrl+S saves; PageDown / PageUp go to the next or
//!   previous pair; Enter accepts the selected point's match as it is (a flagged point
//!   reviewed and found right counts as set by hand).
//! - Every edit is kept in `<stem>.autosave.json` until saved, and offered back when the
//!   pair is opened again.

use eframe::egui;
use facecap_aam::AamModel;
use facecap_core::imageops::{ImageF32, load_gray};
use facecap_core::scheme::Scheme;
use facecap_stereo::annotate::StereoAnnotator;
use facecap_stereo::matching::MatchStatus;
use facecap_stereo::prior::RELIABLE_CONFIDENCE;
use facecap_stereo::session::{PairSession, Placed};
use nalgebra::{Vector2, Vector3};

use crate::assist::{Template, aam_start};
use crate::folder::{AnnotationFolder, Progress};

/// Which image a point is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

/// A point being dragged.
#[derive(Debug, Clone, Copy)]
struct Drag {
    landmark: usize,
    side: Side,
    /// Shift held: the whole group moves.
    group: bool,
    /// Where the point was and where it is now (rectified pixels).
    from: Vector2<f64>,
    /// Where the press was relative to the point.
    grab: Vector2<f64>,
    to: Vector2<f64>,
}

/// The open pair.
pub struct OpenPair {
    /// Its index in the folder.
    pub index: usize,
    /// Its annotation.
    pub session: PairSession<'static>,
    /// The rectified images shown.
    shown: (ImageF32, ImageF32),
    textures: Option<(egui::TextureHandle, egui::TextureHandle)>,
}

/// The window's state.
pub struct App {
    /// The folder's pairs.
    pub folder: AnnotationFolder,
    annotator: StereoAnnotator,
    /// The landmark scheme.
    pub scheme: Scheme,
    model: Option<AamModel>,
    /// The open pair (`None` when it could not be opened: see the message).
    pub open: Option<OpenPair>,
    /// The selected pair of the list.
    pub selected: usize,
    /// The current landmark.
    pub current: usize,
    /// The image of the selected point (for nudges).
    pub side: Side,
    /// Screen points per image pixel, and the image pixel at the views' top-left corner.
    pub zoom: f32,
    pub offset: egui::Vec2,
    fit_pending: bool,
    /// The image views (screen points), for tests and picking.
    pub left_rect: Option<egui::Rect>,
    pub right_rect: Option<egui::Rect>,
    drag: Option<Drag>,
    /// The last message (what an edit did, why a pair or a save failed).
    pub message: String,
    /// An autosave of the open pair offered back (its text).
    pub recover: Option<String>,
    /// Edits since the pair was opened, at the last autosave, at the last save.
    edits: u64,
    autosaved: u64,
    saved: u64,
    /// The 3D view's orbit (degrees) and zoom.
    pub yaw: f32,
    pub pitch: f32,
    zoom3d: f32,
    template: Option<Option<Template>>,
    /// The left points (original pixels) of the last pair closed with points.
    previous: Option<Vec<Option<Vector2<f64>>>>,
    /// The panels are not filled: the window's clear colour is their background (set
    /// by the binary, which clears with `visuals.panel_fill`).
    pub cleared_background: bool,
    /// Each pair's progress, as last looked at.
    progress: Vec<Progress>,
}

/// A landmark's colour: set by hand (blue), reliable (green), accepted but weak (yellow),
/// low confidence (orange), no match (red).
fn colour(p: &Placed) -> egui::Color32 {
    if p.manual {
        egui::Color32::from_rgb(60, 170, 255)
    } else if p.matched.is_accepted() && p.matched.confidence >= RELIABLE_CONFIDENCE {
        egui::Color32::from_rgb(60, 220, 80)
    } else if p.matched.is_accepted() {
        egui::Color32::from_rgb(240, 220, 40)
    } else if p.matched.status == MatchStatus::LowConfidence {
        egui::Color32::from_rgb(255, 140, 20)
    } else {
        egui::Color32::from_rgb(240, 40, 40)
    }
}

/// The first landmark not placed (the first when all are).
fn first_unplaced(s: &PairSession) -> usize {
    s.points().iter().position(Option::is_none).unwrap_or(0)
}

/// Whether a landmark wants review: not set by hand and not a reliable match.
pub fn flagged(p: &Placed) -> bool {
    let reliable = p.matched.is_accepted() && p.matched.confidence >= RELIABLE_CONFIDENCE;
    !(p.manual || reliable)
}

impl App {
    /// A window on `folder`, annotating with `annotator` in `scheme`'s order; `model`
    /// enables the AAM start. Opens the first pair.
    pub fn new(
        folder: AnnotationFolder,
        annotator: StereoAnnotator,
        scheme: Scheme,
        model: Option<AamModel>,
    ) -> App {
        let mut app = App {
            folder,
            annotator,
            scheme,
            model,
            open: None,
            selected: 0,
            current: 0,
            side: Side::Left,
            zoom: 1.0,
            offset: egui::Vec2::ZERO,
            fit_pending: true,
            left_rect: None,
            right_rect: None,
            drag: None,
            message: String::new(),
            recover: None,
            edits: 0,
            autosaved: 0,
            saved: 0,
            yaw: 25.0,
            pitch: 0.0,
            zoom3d: 1.0,
            template: None,
            previous: None,
            cleared_background: false,
            progress: Vec::new(),
        };
        app.refresh_progress(None);
        app.open_pair(0);
        app
    }

    fn landmarks(&self) -> usize {
        self.scheme.points()
    }

    /// Landmark `i`'s name.
    pub fn name(&self, i: usize) -> String {
        self.scheme
            .point_name(i)
            .map_or_else(|| format!("point {i}"), str::to_string)
    }

    /// The group landmark `i` belongs to, and its members.
    pub fn group_of(&self, i: usize) -> Option<(String, Vec<usize>)> {
        self.scheme
            .groups()
            .find(|(_, m)| m.contains(&i))
            .map(|(n, m)| (n.to_string(), m.to_vec()))
    }

    /// Whether the open pair has edits that are not saved.
    pub fn is_dirty(&self) -> bool {
        self.edits != self.saved
    }

    /// Opens pair `i` (its images, its saved points or its left landmarks, and an
    /// autosave offered back).
    pub fn open_pair(&mut self, i: usize) {
        if i >= self.folder.pairs.len() {
            return;
        }
        let kept = self.close_pair();
        self.refresh_progress(Some(i));
        self.selected = i;
        self.fit_pending = true;
        self.recover = None;
        self.edits = 0;
        self.autosaved = 0;
        self.saved = 0;
        match self.load_pair(i) {
            Ok((open, note)) => {
                self.current = first_unplaced(&open.session);
                self.open = Some(open);
                self.message = match kept {
                    Some(k) => format!("{k}; {note}"),
                    None => note,
                };
                let auto = self.folder.file(i, "autosave.json");
                if let Ok(text) = std::fs::read_to_string(&auto) {
                    self.recover = Some(text);
                }
            }
            Err(e) => {
                self.open = None;
                let err = format!("{}: {e:#}", self.folder.pairs[i].stem);
                self.message = match kept {
                    Some(k) => format!("{k}; {err}"),
                    None => err,
                };
            }
        }
    }

    fn load_pair(&self, i: usize) -> anyhow::Result<(OpenPair, String)> {
        use anyhow::Context;
        let p = &self.folder.pairs[i];
        let right = p.right.as_ref().with_context(|| {
            format!("the right image {} is missing", p.expected_right.display())
        })?;
        let left_img = load_gray(&p.left)?;
        let right_img = load_gray(right)?;
        let n = self.landmarks();
        let mut session = PairSession::new(
            self.annotator.clone(),
            left_img.clone(),
            right_img.clone(),
            n,
        )
        .map_err(|e| anyhow::anyhow!("{e} (is the calibration for this camera?)"))?;
        let mut note = format!("opened {}", p.stem);
        // The per-point outline of an existing annotation (or its left points).
        let existing = self.folder.existing_left_landmarks(i);
        let mut left_points = None;
        if let Some(f) = &existing {
            match facecap_core::formats::read_shape2(f) {
                Ok(s) if s.points.len() == n => {
                    let _ = session.set_outline(&s);
                    let size = self.annotator.rig.image_size;
                    if let Ok(px) = s.to_pixels(size.width, size.height) {
                        left_points = Some(px.points);
                    }
                }
                Ok(s) => {
                    note = format!(
                        "{}: {} points, the scheme {} has {n}: not used",
                        f.display(),
                        s.points.len(),
                        self.scheme.name()
                    )
                }
                Err(e) => note = format!("{e} (not used)"),
            }
        }
        let matches = self.folder.file(i, "matches.json");
        if let Ok(text) = std::fs::read_to_string(&matches) {
            match PairSession::read_matches(&text, n) {
                Ok(points) => {
                    session = session.with_points(points)?;
                    note = format!("opened {} (saved)", p.stem);
                }
                Err(e) => note = format!("{}: {e} (not used)", matches.display()),
            }
        } else if let Some(points) = left_points {
            let all: Vec<(usize, Vector2<f64>)> = points.into_iter().enumerate().collect();
            session.place_many(&all)?;
            let placed = session.points().to_vec();
            session = session.with_points(placed)?;
            if let Some(f) = &existing {
                note = format!("opened {}: left points from {}", p.stem, f.display());
            }
        }
        let (rig, rect) = (&self.annotator.rig, &self.annotator.rectification);
        let shown = (
            rect.rectify_left_image(rig, &left_img, 0.0),
            rect.rectify_right_image(rig, &right_img, 0.0),
        );
        Ok((
            OpenPair {
                index: i,
                session,
                shown,
                textures: None,
            },
            note,
        ))
    }

    /// Remembers the open pair's points for the next pair's start; says where its unsaved
    /// changes are kept, if it has any.
    fn close_pair(&mut self) -> Option<String> {
        let mut kept = None;
        if let Some(o) = &self.open {
            let pts: Vec<Option<Vector2<f64>>> = o
                .session
                .points()
                .iter()
                .map(|p| p.map(|p| p.left_pixel))
                .collect();
            if pts.iter().any(Option::is_some) {
                self.previous = Some(pts);
            }
            if self.is_dirty() {
                kept = Some(format!(
                    "{}: unsaved changes kept in {}",
                    self.folder.pairs[o.index].stem,
                    self.folder.file(o.index, "autosave.json").display()
                ));
            }
        }
        self.open = None;
        self.drag = None;
        kept
    }

    /// Takes the autosave offered back.
    pub fn accept_recovery(&mut self) {
        let Some(text) = self.recover.take() else {
            return;
        };
        let Some(o) = self.open.as_mut() else { return };
        let (l, r) = o.session.images();
        match PairSession::restore(self.annotator.clone(), l.clone(), r.clone(), &text) {
            Ok(mut s) => {
                if let Some(f) = self.folder.existing_left_landmarks(o.index)
                    && let Ok(outline) = facecap_core::formats::read_shape2(&f)
                {
                    let _ = s.set_outline(&outline);
                }
                o.session = s;
                self.current = first_unplaced(&o.session);
                self.edits += 1;
                self.autosaved = self.edits;
                self.message = "unsaved changes recovered".into();
            }
            Err(e) => self.message = format!("the autosave cannot be used: {e}"),
        }
    }

    /// Drops the autosave offered back (and its file).
    pub fn discard_recovery(&mut self) {
        if self.recover.take().is_some()
            && let Some(o) = &self.open
        {
            let f = self.folder.file(o.index, "autosave.json");
            self.message = match std::fs::remove_file(&f) {
                Ok(()) => "unsaved changes discarded".into(),
                Err(e) => format!("{}: {e}", f.display()),
            };
            let i = o.index;
            self.refresh_progress(Some(i));
        }
    }

    fn edited(&mut self, what: Result<String, String>) {
        match what {
            Ok(m) => {
                self.edits += 1;
                self.message = m;
                self.autosave();
            }
            Err(e) => self.message = e,
        }
    }

    /// Writes the autosave file when the state changed since the last one.
    fn autosave(&mut self) {
        if self.autosaved == self.edits {
            return;
        }
        let Some(o) = &self.open else { return };
        let f = self.folder.file(o.index, "autosave.json");
        let res = if self.edits == self.saved {
            match std::fs::remove_file(&f) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
                _ => Ok(()),
            }
        } else {
            std::fs::create_dir_all(&self.folder.out).and_then(|()| {
                facecap_core::fsutil::write_atomic_unsynced(
                    &f,
                    o.session.autosave_json().as_bytes(),
                )
            })
        };
        let index = o.index;
        match res {
            Ok(()) => {
                self.autosaved = self.edits;
                self.refresh_progress(Some(index));
            }
            Err(e) => {
                self.message = format!(
                    "{} (autosave failed: {}: {e}; the changes are kept while the window is open)",
                    self.message,
                    f.display()
                )
            }
        }
    }

    /// The original left pixel nearest `p` that the `.asf` written holds exactly: the
    /// point read back from the file is the one placed, so the saved files and
    /// `stereo-annotate batch` on the saved `.asf` agree byte for byte.
    fn as_filed(&self, p: Vector2<f64>) -> Vector2<f64> {
        let s = self.annotator.rig.image_size;
        let (w, h) = (s.width as f64, s.height as f64);
        let mut q = p;
        for _ in 0..8 {
            let next = Vector2::new((q.x / w) * w, (q.y / h) * h);
            if next == q {
                break;
            }
            q = next;
        }
        q
    }

    /// Places landmark `i` at a point of the rectified left image.
    pub fn place_rectified(&mut self, i: usize, r: Vector2<f64>) {
        let (rig, rect) = (&self.annotator.rig, &self.annotator.rectification);
        let p = self.as_filed(rect.unrectify_left_point(rig, r));
        let name = self.name(i);
        let Some(o) = self.open.as_mut() else { return };
        let res = o
            .session
            .place(i, p)
            .map(|pl| {
                format!(
                    "{name}: placed, disparity {:.2}, confidence {:.2}{}",
                    pl.matched.disparity,
                    pl.matched.confidence,
                    if flagged(&pl) {
                        " (flagged for review)"
                    } else {
                        ""
                    }
                )
            })
            .map_err(|e| e.to_string());
        self.edited(res);
    }

    /// Places the current landmark at a point of the original left image (the click
    /// there), then goes to the next landmark not placed.
    pub fn click_left(&mut self, pos: egui::Pos2) {
        let Some(r) = self.screen_to_image(pos) else {
            return;
        };
        let i = self.current;
        self.place_rectified(i, r);
        self.side = Side::Left;
        if let Some(o) = &self.open {
            let pts = o.session.points();
            let n = pts.len();
            if let Some(k) = (1..=n).map(|k| (i + k) % n).find(|&k| pts[k].is_none()) {
                self.current = k;
            }
        }
    }

    /// Moves landmark `i`'s right point to rectified column `x` (its row stays).
    pub fn move_right_to(&mut self, i: usize, x: f64) {
        let name = self.name(i);
        let Some(o) = self.open.as_mut() else { return };
        let Some(p) = o.session.points()[i] else {
            return;
        };
        let (rig, rect) = (&self.annotator.rig, &self.annotator.rectification);
        let orig = rect.unrectify_right_point(rig, Vector2::new(x, p.matched.left.y));
        let res = o
            .session
            .move_right(i, orig)
            .map(|pl| {
                format!(
                    "{name}: right point set, disparity {:.2}",
                    pl.matched.disparity
                )
            })
            .map_err(|e| e.to_string());
        self.edited(res);
    }

    /// Moves landmark `i`'s group by `delta` (rectified pixels), as one edit.
    pub fn move_group(&mut self, i: usize, delta: Vector2<f64>) {
        let members = self.group_of(i).map_or(vec![i], |g| g.1);
        let (rig, rect) = (&self.annotator.rig, &self.annotator.rectification);
        let Some(o) = &self.open else { return };
        let moves: Vec<(usize, Vector2<f64>)> = members
            .iter()
            .filter_map(|&k| {
                let p = o.session.points()[k]?;
                Some((
                    k,
                    self.as_filed(rect.unrectify_left_point(rig, p.matched.left + delta)),
                ))
            })
            .collect();
        let group = self.group_of(i).map_or_else(|| self.name(i), |g| g.0);
        let Some(o) = self.open.as_mut() else { return };
        let n = moves.len();
        let res = o
            .session
            .place_many(&moves)
            .map(|()| format!("{group}: {n} points moved"))
            .map_err(|e| e.to_string());
        self.edited(res);
    }

    /// Nudges the selected point by `delta` rectified pixels.
    pub fn nudge(&mut self, delta: Vector2<f64>) {
        let i = self.current;
        let Some(p) = self.open.as_ref().and_then(|o| o.session.points()[i]) else {
            return;
        };
        match self.side {
            Side::Left => self.place_rectified(i, p.matched.left + delta),
            Side::Right => self.move_right_to(i, p.matched.right().x + delta.x),
        }
    }

    /// Matches landmark `i` again, or every landmark.
    pub fn rematch(&mut self, i: Option<usize>) {
        let Some(o) = self.open.as_mut() else { return };
        let res = match i {
            Some(i) => o
                .session
                .rematch(i)
                .map(|p| format!("re-matched, confidence {:.2}", p.matched.confidence))
                .map_err(|e| e.to_string()),
            None => {
                o.session.rematch_all();
                Ok("every point re-matched".into())
            }
        };
        self.edited(res);
    }

    /// Removes landmark `i`.
    pub fn delete(&mut self, i: usize) {
        let name = self.name(i);
        let Some(o) = self.open.as_mut() else { return };
        let res = o
            .session
            .delete(i)
            .map(|()| format!("{name}: removed"))
            .map_err(|e| e.to_string());
        self.edited(res);
    }

    /// Accepts landmark `i`'s match as it is: its right point counts as set by hand.
    pub fn accept(&mut self, i: usize) {
        let Some(p) = self.open.as_ref().and_then(|o| o.session.points()[i]) else {
            return;
        };
        if p.matched.disparity.is_finite() {
            self.move_right_to(i, p.matched.right().x);
        } else {
            self.message = format!("{}: no match to accept: drag its right point", self.name(i));
        }
    }

    /// Undoes (`true`) or redoes the last edit.
    pub fn undo_redo(&mut self, undo: bool) {
        let Some(o) = self.open.as_mut() else { return };
        let done = if undo {
            o.session.undo()
        } else {
            o.session.redo()
        };
        self.edited(match (done, undo) {
            (true, true) => Ok("undone".into()),
            (true, false) => Ok("redone".into()),
            (false, true) => Err("nothing to undo".into()),
            (false, false) => Err("nothing to redo".into()),
        });
    }

    /// Saves the open pair's `.asf`, `.asf3d` and `.matches.json`.
    pub fn save(&mut self) {
        let Some(o) = &self.open else {
            self.message = "no pair open".into();
            return;
        };
        let p = &self.folder.pairs[o.index];
        if let Err(e) = std::fs::create_dir_all(&self.folder.out) {
            self.message = format!("not saved: {}: {e}", self.folder.out.display());
            return;
        }
        match o.session.save(&self.folder.out, &p.stem, &p.left) {
            Ok(()) => {
                self.message = format!("saved {}", self.folder.file(o.index, "asf3d").display());
                self.saved = self.edits;
                let f = self.folder.file(o.index, "autosave.json");
                let _ = std::fs::remove_file(f);
                self.autosaved = self.edits;
                self.template = None;
                let i = o.index;
                self.refresh_progress(Some(i));
            }
            Err(e) => self.message = format!("not saved: {e}"),
        }
    }

    /// Starts the open pair from the previous pair's left points (one edit).
    pub fn start_from_previous(&mut self) {
        let Some(prev) = self.previous.clone() else {
            self.message = "no previous pair with points".into();
            return;
        };
        let pts: Vec<(usize, Vector2<f64>)> = prev
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.map(|p| (i, p)))
            .collect();
        self.place_all(&pts, "from the previous pair");
    }

    fn place_all(&mut self, pts: &[(usize, Vector2<f64>)], what: &str) {
        let pts: Vec<(usize, Vector2<f64>)> =
            pts.iter().map(|&(i, p)| (i, self.as_filed(p))).collect();
        let Some(o) = self.open.as_mut() else { return };
        let res = o
            .session
            .place_many(&pts)
            .map(|()| {
                let flagged = o
                    .session
                    .points()
                    .iter()
                    .flatten()
                    .filter(|p| flagged(p))
                    .count();
                format!("{} points placed {what}, {flagged} flagged", pts.len())
            })
            .map_err(|e| e.to_string());
        self.edited(res);
    }

    /// The folder's face template (made again after a save).
    pub fn template(&mut self) -> Option<&Template> {
        if self.template.is_none() {
            self.template = Some(Template::from_folder(
                &self.folder,
                &self.annotator,
                self.landmarks(),
            ));
        }
        self.template.as_ref().and_then(Option::as_ref)
    }

    /// Places the landmarks not yet placed from the folder's template, aligned to the
    /// placed ones (at least two).
    pub fn complete_from_template(&mut self) {
        let placed: Vec<(usize, Vector2<f64>)> = self.open.as_ref().map_or(Vec::new(), |o| {
            o.session
                .points()
                .iter()
                .enumerate()
                .filter_map(|(i, p)| p.map(|p| (i, p.left_pixel)))
                .collect()
        });
        let Some(t) = self.template() else {
            self.message = "no template yet: save one pair with every point first".into();
            return;
        };
        let shapes = t.shapes;
        match t.predict(&placed) {
            Some(pts) if !pts.is_empty() => {
                self.place_all(&pts, &format!("from the template of {shapes} saved pairs"))
            }
            Some(_) => self.message = "every point is placed".into(),
            None => self.message = "place at least two points first".into(),
        }
    }

    /// Places every landmark from the AAM's fit of the left image.
    pub fn start_from_model(&mut self) {
        let (Some(model), Some(o)) = (&self.model, &self.open) else {
            self.message = "no model (start with --model model.amf)".into();
            return;
        };
        let left = self.folder.pairs[o.index].left.clone();
        match aam_start(model, &left, self.landmarks()) {
            Ok((pts, found)) => {
                let pts: Vec<(usize, Vector2<f64>)> = pts.into_iter().enumerate().collect();
                let what = if found {
                    "from the model"
                } else {
                    "from the model (its loss test calls the fit lost: check every point)"
                };
                self.place_all(&pts, what);
            }
            Err(e) => self.message = format!("the model: {e:#}"),
        }
    }

    /// The image pixel at `side`'s view's top-left corner: the right view is shifted by
    /// the median disparity of the placed points, so that both views show the same part
    /// of the face (rows stay aligned).
    pub fn view_offset(&self, side: Side) -> egui::Vec2 {
        match side {
            Side::Left => self.offset,
            Side::Right => self.offset - egui::vec2(self.follow_disparity() as f32, 0.0),
        }
    }

    /// The median disparity of the placed points (the middle of the searched range
    /// before any).
    pub fn follow_disparity(&self) -> f64 {
        let mut d: Vec<f64> = self.open.as_ref().map_or(Vec::new(), |o| {
            o.session
                .points()
                .iter()
                .flatten()
                .map(|p| p.matched.disparity)
                .filter(|d| d.is_finite())
                .collect()
        });
        if d.is_empty() {
            let m = &self.annotator.options.matching;
            return 0.5 * (m.min_disparity + m.max_disparity) as f64;
        }
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    }

    /// Where a point of the rectified image is on the screen, in the view of `side`.
    pub fn image_to_screen(&self, side: Side, r: Vector2<f64>) -> Option<egui::Pos2> {
        let rect = match side {
            Side::Left => self.left_rect?,
            Side::Right => self.right_rect?,
        };
        Some(rect.min + (egui::vec2(r.x as f32, r.y as f32) - self.view_offset(side)) * self.zoom)
    }

    /// Where an original left-image pixel is on the screen.
    pub fn left_pixel_to_screen(&self, p: Vector2<f64>) -> Option<egui::Pos2> {
        let r = self
            .annotator
            .rectification
            .rectify_left_point(&self.annotator.rig, p);
        self.image_to_screen(Side::Left, r)
    }

    /// The rectified image point under a screen point of either view.
    pub fn screen_to_image(&self, pos: egui::Pos2) -> Option<Vector2<f64>> {
        let side = if self.left_rect?.contains(pos) {
            Side::Left
        } else if self.right_rect?.contains(pos) {
            Side::Right
        } else {
            return None;
        };
        self.screen_to_image_in(side, pos)
    }

    /// The rectified image point under a screen point, in `side`'s view's coordinates
    /// (also outside the view, for drags).
    fn screen_to_image_in(&self, side: Side, pos: egui::Pos2) -> Option<Vector2<f64>> {
        let rect = match side {
            Side::Left => self.left_rect?,
            Side::Right => self.right_rect?,
        };
        let q = (pos - rect.min) / self.zoom + self.view_offset(side);
        Some(Vector2::new(q.x as f64, q.y as f64))
    }

    /// The landmark drawn nearest a screen point in `side`'s view (within 8 points).
    fn point_at(&self, side: Side, pos: egui::Pos2) -> Option<usize> {
        let o = self.open.as_ref()?;
        let mut best: Option<(f32, usize)> = None;
        for (i, p) in o.session.points().iter().enumerate() {
            let Some(p) = p else { continue };
            let r = match side {
                Side::Left => p.matched.left,
                Side::Right if p.matched.disparity.is_finite() => p.matched.right(),
                Side::Right => continue,
            };
            let Some(s) = self.image_to_screen(side, r) else {
                continue;
            };
            let d = s.distance(pos);
            if d < 8.0 && best.is_none_or(|b| d < b.0) {
                best = Some((d, i));
            }
        }
        best.map(|b| b.1)
    }

    /// Fits the views to the placed points (with a margin), or to the whole image
    /// before three are placed.
    pub fn fit_view(&mut self) {
        let (Some(o), Some(rect)) = (&self.open, self.left_rect) else {
            return;
        };
        let (w, h) = (o.shown.0.width() as f32, o.shown.0.height() as f32);
        let pts: Vec<Vector2<f64>> = o
            .session
            .points()
            .iter()
            .flatten()
            .map(|p| p.matched.left)
            .collect();
        let (lo, hi) = if pts.len() >= 3 {
            let (lo, hi) = pts.iter().fold(
                (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN)),
                |(lo, hi), p| (lo.inf(p), hi.sup(p)),
            );
            let m = 0.35 * (hi - lo).max().max(20.0);
            (
                egui::vec2((lo.x - m) as f32, (lo.y - m) as f32),
                egui::vec2((hi.x + m) as f32, (hi.y + m) as f32),
            )
        } else {
            (egui::Vec2::ZERO, egui::vec2(w, h))
        };
        let size = hi - lo;
        self.zoom = (rect.width() / size.x)
            .min(rect.height() / size.y)
            .clamp(0.05, 40.0);
        let shown = egui::vec2(rect.width(), rect.height()) / self.zoom;
        self.offset = (lo + hi - shown) * 0.5;
        self.fit_pending = false;
    }

    fn zoom_about(&mut self, pos: egui::Pos2, factor: f32) {
        let Some(r) = self.screen_to_image(pos) else {
            return;
        };
        let new = (self.zoom * factor).clamp(0.05, 40.0);
        let (rect, side) = if self.left_rect.is_some_and(|l| l.contains(pos)) {
            (self.left_rect, Side::Left)
        } else {
            (self.right_rect, Side::Right)
        };
        let Some(rect) = rect else { return };
        let shift = self.view_offset(side) - self.offset;
        self.offset = egui::vec2(r.x as f32, r.y as f32) - (pos - rect.min) / new - shift;
        self.zoom = new;
    }

    fn keys(&mut self, ctx: &egui::Context) {
        let k = ctx.input(|i| {
            let cmd = i.modifiers.command;
            let step = if i.modifiers.shift { 1.0 } else { 0.1 };
            let mut nudge = Vector2::zeros();
            for (key, d) in [
                (egui::Key::ArrowLeft, Vector2::new(-step, 0.0)),
                (egui::Key::ArrowRight, Vector2::new(step, 0.0)),
                (egui::Key::ArrowUp, Vector2::new(0.0, -step)),
                (egui::Key::ArrowDown, Vector2::new(0.0, step)),
            ] {
                if i.key_pressed(key) {
                    nudge += d;
                }
            }
            (
                cmd && !i.modifiers.shift && i.key_pressed(egui::Key::Z),
                cmd && (i.key_pressed(egui::Key::Y)
                    || (i.modifiers.shift && i.key_pressed(egui::Key::Z))),
                cmd && i.key_pressed(egui::Key::S),
                i.key_pressed(egui::Key::Delete),
                !cmd && i.key_pressed(egui::Key::R),
                i.modifiers.shift,
                i.key_pressed(egui::Key::PageDown),
                i.key_pressed(egui::Key::PageUp),
                !cmd && i.key_pressed(egui::Key::Enter),
                !cmd && i.key_pressed(egui::Key::F),
                nudge,
            )
        });
        let (undo, redo, save, delete, rematch, shift, next, prev, accept, fit, nudge) = k;
        if undo {
            self.undo_redo(true);
        }
        if redo {
            self.undo_redo(false);
        }
        if save {
            self.save();
        }
        if delete {
            self.delete(self.current);
        }
        if rematch {
            self.rematch(if shift { None } else { Some(self.current) });
        }
        if next {
            self.open_pair((self.selected + 1).min(self.folder.pairs.len() - 1));
        }
        if prev {
            self.open_pair(self.selected.saturating_sub(1));
        }
        if accept {
            self.accept(self.current);
        }
        if fit {
            self.fit_view();
        }
        if nudge != Vector2::zeros() {
            self.nudge(nudge);
        }
    }

    /// Pair `i`'s progress as last looked at (the files are looked at again when the
    /// pair is opened, saved or autosaved, not every frame: 500 pairs are 2500 file
    /// lookups).
    pub fn progress(&self, i: usize) -> Progress {
        self.progress
            .get(i)
            .copied()
            .unwrap_or(Progress::NotStarted)
    }

    fn refresh_progress(&mut self, i: Option<usize>) {
        match i {
            Some(i) if i < self.progress.len() => self.progress[i] = self.folder.progress(i),
            _ => {
                self.progress = (0..self.folder.pairs.len())
                    .map(|k| self.folder.progress(k))
                    .collect()
            }
        }
    }

    fn pair_list(&mut self, ui: &mut egui::Ui) {
        let mut counts = [0; 4];
        for p in &self.progress {
            counts[p.index()] += 1;
        }
        let [a, p, n, b] = counts;
        ui.heading("Pairs");
        ui.label(format!(
            "{} pairs: {a} annotated, {p} partly, {n} not started{}",
            self.folder.pairs.len(),
            if b > 0 {
                format!(", {b} without a right image")
            } else {
                String::new()
            }
        ));
        ui.separator();
        let mut open = None;
        egui::ScrollArea::vertical().show_rows(
            ui,
            ui.text_style_height(&egui::TextStyle::Body) + 4.0,
            self.folder.pairs.len(),
            |ui, rows| {
                for i in rows {
                    let text = format!("{} {}", self.progress(i).mark(), self.folder.pairs[i].stem);
                    if ui.selectable_label(i == self.selected, text).clicked() {
                        open = Some(i);
                    }
                }
            },
        );
        if let Some(i) = open {
            self.open_pair(i);
        }
    }

    fn tools(&mut self, ui: &mut egui::Ui) {
        let n = self.landmarks();
        let i = self.current;
        let group = self
            .group_of(i)
            .map_or_else(String::new, |g| format!(" ({})", g.0));
        ui.heading(format!("{} {}/{n}", self.name(i), i + 1));
        ui.label(format!("group{group}"));
        let placed = self
            .open
            .as_ref()
            .map_or(0, |o| o.session.points().iter().flatten().count());
        ui.label(format!(
            "{placed} of {n} placed{}",
            if self.is_dirty() { " (unsaved)" } else { "" }
        ));
        self.diagram(ui);
        ui.horizontal_wrapped(|ui| {
            if ui.button("Save").clicked() {
                self.save();
            }
            if ui.button("Undo").clicked() {
                self.undo_redo(true);
            }
            if ui.button("Redo").clicked() {
                self.undo_redo(false);
            }
            if ui.button("Re-match").clicked() {
                self.rematch(Some(i));
            }
            if ui.button("Re-match all").clicked() {
                self.rematch(None);
            }
            if ui.button("Delete").clicked() {
                self.delete(i);
            }
            if ui.button("Accept").clicked() {
                self.accept(i);
            }
        });
        ui.horizontal_wrapped(|ui| {
            if ui.button("Previous pair's points").clicked() {
                self.start_from_previous();
            }
            if ui.button("Complete from template").clicked() {
                self.complete_from_template();
            }
            if self.model.is_some() && ui.button("Fit the model").clicked() {
                self.start_from_model();
            }
        });
        ui.horizontal(|ui| {
            if ui.button("< Previous").clicked() {
                self.open_pair(self.selected.saturating_sub(1));
            }
            if ui.button("Next >").clicked() {
                self.open_pair((self.selected + 1).min(self.folder.pairs.len() - 1));
            }
        });
        ui.separator();
        self.view3d(ui);
        ui.separator();
        let Some(o) = &self.open else { return };
        let flags: Vec<usize> = o
            .session
            .points()
            .iter()
            .enumerate()
            .filter(|(_, p)| p.is_some_and(|p| flagged(&p)))
            .map(|(i, _)| i)
            .collect();
        ui.label(if flags.is_empty() {
            "no point flagged".to_string()
        } else {
            format!(
                "flagged for review: {}",
                flags
                    .iter()
                    .map(|&k| self.name(k))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        });
        let mut select = None;
        egui::ScrollArea::vertical()
            .max_height(220.0)
            .show(ui, |ui| {
                for (k, p) in o.session.points().iter().enumerate() {
                    let (mark, c) = match p {
                        Some(p) => (
                            format!(
                                "{:.2}{}",
                                p.matched.confidence,
                                if p.manual { " hand" } else { "" }
                            ),
                            colour(p),
                        ),
                        None => ("-".into(), ui.visuals().weak_text_color()),
                    };
                    let text =
                        egui::RichText::new(format!("{k:>2} {} {mark}", self.name(k))).color(c);
                    if ui.selectable_label(k == i, text).clicked() {
                        select = Some(k);
                    }
                }
            });
        if let Some(k) = select {
            self.current = k;
        }
    }

    /// The scheme's points in the template's front view (or the open pair's), the current
    /// one marked.
    fn diagram(&mut self, ui: &mut egui::Ui) {
        let pts: Vec<Option<Vector2<f64>>> = match self.template() {
            Some(t) => t.points.iter().map(|p| Some(p.xy())).collect(),
            None => self.open.as_ref().map_or(Vec::new(), |o| {
                o.session
                    .points()
                    .iter()
                    .map(|p| p.map(|p| p.matched.left))
                    .collect()
            }),
        };
        let (rect, _) = ui.allocate_exact_size(egui::vec2(180.0, 150.0), egui::Sense::hover());
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 4.0, egui::Color32::from_gray(25));
        let known: Vec<Vector2<f64>> = pts.iter().flatten().copied().collect();
        if known.len() < 2 {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "(the scheme's diagram:\nsave a pair first)",
                egui::FontId::proportional(11.0),
                egui::Color32::GRAY,
            );
            return;
        }
        let (lo, hi) = known.iter().fold(
            (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN)),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let span = (hi - lo).max().max(1e-9);
        let s = (rect.width().min(rect.height()) - 20.0) as f64 / span;
        let c = (lo + hi) * 0.5;
        let to = |p: Vector2<f64>| {
            rect.center() + egui::vec2(((p.x - c.x) * s) as f32, ((p.y - c.y) * s) as f32)
        };
        let group: Vec<usize> = self.group_of(self.current).map_or(Vec::new(), |g| g.1);
        for (k, p) in pts.iter().enumerate() {
            let Some(p) = p else { continue };
            let (r, col) = if k == self.current {
                (4.0, egui::Color32::YELLOW)
            } else if group.contains(&k) {
                (2.5, egui::Color32::from_rgb(240, 160, 60))
            } else {
                (2.0, egui::Color32::LIGHT_GRAY)
            };
            painter.circle_filled(to(*p), r, col);
        }
    }

    /// The triangulated shape and the aspect-ratio step's result, orbiting.
    fn view3d(&mut self, ui: &mut egui::Ui) {
        let Some(o) = &self.open else { return };
        let n = o.session.points().len();
        let raw: Vec<Option<Vector3<f64>>> = (0..n).map(|i| o.session.point_mm(i)).collect();
        let (step, why) = match o.session.training_shape() {
            // x, y are relative to the image, z in pixels: drawn in pixels.
            Ok(s) => {
                let size = self.annotator.rig.image_size;
                let (w, h) = (size.width as f64, size.height as f64);
                let pts = s
                    .points
                    .iter()
                    .map(|p| Some(Vector3::new(p.x * w, p.y * h, p.z)))
                    .collect::<Vec<_>>();
                (Some(pts), String::new())
            }
            Err(e) => (None, e.to_string()),
        };
        let edges: Vec<(usize, usize)> = self
            .scheme
            .groups()
            .flat_map(|(_, m)| m.windows(2).map(|w| (w[0], w[1])).collect::<Vec<_>>())
            .collect();
        let w = ui.available_width();
        let (rect, resp) =
            ui.allocate_exact_size(egui::vec2(w, (w * 0.6).max(120.0)), egui::Sense::drag());
        if resp.dragged() {
            let d = resp.drag_delta();
            self.yaw += 0.5 * d.x;
            self.pitch = (self.pitch + 0.5 * d.y).clamp(-85.0, 85.0);
        }
        if resp.hovered() {
            let s = ui.input(|i| i.smooth_scroll_delta.y);
            if s != 0.0 {
                self.zoom3d = (self.zoom3d * (s / 300.0).exp()).clamp(0.2, 10.0);
            }
        }
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 4.0, egui::Color32::from_gray(20));
        let halves = [
            (
                egui::Rect::from_min_max(rect.min, egui::pos2(rect.center().x, rect.max.y)),
                "triangulated (mm)",
                Some(raw),
            ),
            (
                egui::Rect::from_min_max(egui::pos2(rect.center().x, rect.min.y), rect.max),
                "aspect-ratio step (px)",
                step,
            ),
        ];
        let (yaw, pitch) = (self.yaw.to_radians() as f64, self.pitch.to_radians() as f64);
        for (r, title, pts) in halves {
            painter.text(
                r.min + egui::vec2(6.0, 4.0),
                egui::Align2::LEFT_TOP,
                title,
                egui::FontId::proportional(11.0),
                egui::Color32::GRAY,
            );
            let Some(pts) = pts else {
                let text =
                    format!("not yet: {why} (accept a flagged point with Enter, or drag it)");
                let galley = painter.layout(
                    text,
                    egui::FontId::proportional(11.0),
                    egui::Color32::GRAY,
                    r.width() - 12.0,
                );
                painter.galley(r.min + egui::vec2(6.0, 22.0), galley, egui::Color32::GRAY);
                continue;
            };
            let known: Vec<Vector3<f64>> = pts.iter().flatten().copied().collect();
            if known.is_empty() {
                continue;
            }
            // Centre and size from the median, so that one wild match (a flagged point
            // far in depth) does not shrink the rest to a dot: it is drawn off-centre.
            let median = |mut v: Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            let c = Vector3::new(
                median(known.iter().map(|p| p.x).collect()),
                median(known.iter().map(|p| p.y).collect()),
                median(known.iter().map(|p| p.z).collect()),
            );
            let rad = 1.6 * median(known.iter().map(|p| (p - c).norm()).collect()) + 1e-9;
            let s = self.zoom3d as f64 * 0.45 * r.width().min(r.height()) as f64 / rad;
            let (cy, sy, cp, sp) = (yaw.cos(), yaw.sin(), pitch.cos(), pitch.sin());
            let proj = |p: Vector3<f64>| {
                let q = p - c;
                let x = cy * q.x + sy * q.z;
                let z = -sy * q.x + cy * q.z;
                let y = cp * q.y - sp * z;
                r.center() + egui::vec2((x * s) as f32, (y * s) as f32)
            };
            for &(a, b) in &edges {
                if let (Some(Some(p)), Some(Some(q))) = (pts.get(a), pts.get(b)) {
                    painter.line_segment(
                        [proj(*p), proj(*q)],
                        egui::Stroke::new(1.0, egui::Color32::from_gray(110)),
                    );
                }
            }
            for (k, p) in pts.iter().enumerate() {
                let Some(p) = p else { continue };
                let col = if k == self.current {
                    egui::Color32::YELLOW
                } else {
                    o.session.points()[k].map_or(egui::Color32::WHITE, |pl| colour(&pl))
                };
                painter.circle_filled(proj(*p), if k == self.current { 3.5 } else { 2.2 }, col);
            }
        }
    }

    fn ensure_textures(&mut self, ctx: &egui::Context) {
        let Some(o) = self.open.as_mut() else { return };
        if o.textures.is_some() {
            return;
        }
        let to_tex = |name: &str, img: &ImageF32| {
            let bytes: Vec<u8> = img
                .data()
                .iter()
                .map(|v| v.round().clamp(0.0, 255.0) as u8)
                .collect();
            ctx.load_texture(
                name,
                egui::ColorImage::from_gray([img.width(), img.height()], &bytes),
                egui::TextureOptions::NEAREST,
            )
        };
        o.textures = Some((to_tex("left", &o.shown.0), to_tex("right", &o.shown.1)));
    }

    /// One image view: the image, the points, the epipolar row; input on it.
    fn image_view(&mut self, ui: &mut egui::Ui, side: Side, rect: egui::Rect) {
        let id = ui.scope_id().with(("view", side == Side::Left));
        let resp = ui.interact(rect, id, egui::Sense::click_and_drag());
        let ctx = ui.ctx().clone();
        // Pan and zoom.
        if resp.dragged_by(egui::PointerButton::Secondary)
            || resp.dragged_by(egui::PointerButton::Middle)
        {
            self.offset -= resp.drag_delta() / self.zoom;
        }
        if let Some(h) = resp.hover_pos() {
            let s = ctx.input(|i| i.smooth_scroll_delta.y);
            if s != 0.0 {
                self.zoom_about(h, (s / 200.0).exp());
            }
        }
        // Drags of points: from a press on a point, committed when the button is
        // released (one edit), dropped when a click or anything else ends it.
        let (down, released, origin, pointer) = ctx.input(|i| {
            (
                i.pointer.primary_down(),
                i.pointer.primary_released(),
                i.pointer.press_origin(),
                i.pointer.interact_pos(),
            )
        });
        if self.drag.is_none()
            && down
            && resp.dragged_by(egui::PointerButton::Primary)
            && let Some(start) = origin
            && rect.contains(start)
            && let Some(i) = self.point_at(side, start)
            && let Some(p) = self.open.as_ref().and_then(|o| o.session.points()[i])
        {
            let from = match side {
                Side::Left => p.matched.left,
                Side::Right => p.matched.right(),
            };
            self.drag = Some(Drag {
                landmark: i,
                side,
                group: ctx.input(|i| i.modifiers.shift) && side == Side::Left,
                from,
                grab: self.screen_to_image(start).unwrap_or(from) - from,
                to: from,
            });
            self.current = i;
            self.side = side;
        }
        let under = pointer.and_then(|p| self.screen_to_image_in(side, p));
        if let Some(d) = self.drag.as_mut()
            && d.side == side
            && let Some(q) = under
        {
            d.to = q - d.grab;
            if side == Side::Right {
                d.to.y = d.from.y;
            }
        }
        if let Some(d) = self.drag
            && d.side == side
            && !down
        {
            self.drag = None;
            if released && !resp.clicked() && d.to != d.from {
                match (d.side, d.group) {
                    (Side::Left, true) => self.move_group(d.landmark, d.to - d.from),
                    (Side::Left, false) => self.place_rectified(d.landmark, d.to),
                    (Side::Right, _) => self.move_right_to(d.landmark, d.to.x),
                }
            }
        }
        if resp.clicked()
            && let Some(pos) = resp.interact_pointer_pos()
        {
            let unplaced = self
                .open
                .as_ref()
                .is_some_and(|o| o.session.points()[self.current].is_none());
            match (side, self.point_at(side, pos)) {
                (Side::Left, _) if unplaced => self.click_left(pos),
                (_, Some(i)) => {
                    self.current = i;
                    self.side = side;
                    self.message = format!("{} selected", self.name(i));
                }
                (Side::Left, None) => {
                    self.message = format!(
                        "{} is placed: drag it to move it, or pick a landmark in the list",
                        self.name(self.current)
                    )
                }
                (Side::Right, None) => {
                    self.message =
                        "click in the left image to place a point; drag a right point to move it"
                            .into()
                }
            }
        }
        // Drawing.
        let painter = ui.painter_at(rect);
        let Some(o) = &self.open else {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                &self.message,
                egui::FontId::proportional(14.0),
                egui::Color32::LIGHT_RED,
            );
            return;
        };
        if let Some((l, r)) = &o.textures {
            let t = if side == Side::Left { l } else { r };
            let (w, h) = (o.shown.0.width() as f64, o.shown.0.height() as f64);
            let (Some(a), Some(b)) = (
                self.image_to_screen(side, Vector2::zeros()),
                self.image_to_screen(side, Vector2::new(w, h)),
            ) else {
                return;
            };
            painter.image(
                t.id(),
                egui::Rect::from_min_max(a, b),
                egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                egui::Color32::WHITE,
            );
        }
        // The epipolar row of the current point (or of the cursor in the left image).
        let row = o.session.points()[self.current]
            .map(|p| p.matched.left.y)
            .or_else(|| {
                ctx.pointer_hover_pos()
                    .filter(|p| self.left_rect.is_some_and(|l| l.contains(*p)))
                    .and_then(|p| self.screen_to_image(p))
                    .map(|q| q.y)
            });
        if let Some(y) = row
            && let Some(s) = self.image_to_screen(side, Vector2::new(0.0, y))
        {
            painter.hline(
                rect.x_range(),
                s.y,
                egui::Stroke::new(1.0, egui::Color32::from_rgba_unmultiplied(255, 255, 0, 90)),
            );
        }
        let group: Vec<usize> = self
            .drag
            .filter(|d| d.group)
            .and_then(|d| self.group_of(d.landmark))
            .map_or(Vec::new(), |g| g.1);
        for (i, p) in o.session.points().iter().enumerate() {
            let Some(p) = p else { continue };
            let mut r = match side {
                Side::Left => p.matched.left,
                Side::Right if p.matched.disparity.is_finite() => p.matched.right(),
                Side::Right => continue,
            };
            if let Some(d) = self.drag {
                if d.landmark == i && d.side == side {
                    r = d.to;
                } else if side == Side::Left && group.contains(&i) {
                    r += d.to - d.from;
                }
            }
            let Some(s) = self.image_to_screen(side, r) else {
                continue;
            };
            let c = colour(p);
            let current = i == self.current;
            painter.circle_stroke(
                s,
                if current { 6.0 } else { 4.0 },
                egui::Stroke::new(1.5, c),
            );
            painter.circle_filled(s, 1.2, c);
            if current || (flagged(p) && self.zoom > 1.5) {
                painter.text(
                    s + egui::vec2(7.0, -7.0),
                    egui::Align2::LEFT_BOTTOM,
                    self.name(i),
                    egui::FontId::proportional(12.0),
                    c,
                );
            }
        }
    }

    /// The whole window.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.keys(&ctx);
        self.ensure_textures(&ctx);
        // With `cleared_background` the panels' fill is the window's clear colour (a
        // software renderer pays for every filled pixel; the clear is nearly free).
        let side = |ui: &egui::Ui, cleared: bool| {
            let f = egui::Frame::side_top_panel(ui.style());
            if cleared {
                f.fill(egui::Color32::TRANSPARENT)
            } else {
                f
            }
        };
        let cleared = self.cleared_background;
        egui::Panel::left("pairs")
            .default_size(200.0)
            .frame(side(ui, cleared))
            .show(ui, |ui| self.pair_list(ui));
        egui::Panel::right("tools")
            .default_size(300.0)
            .frame(side(ui, cleared))
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.tools(ui));
            });
        egui::Panel::bottom("message")
            .frame(side(ui, cleared))
            .show(ui, |ui| {
                ui.label(&self.message);
            });
        if self.recover.is_some() {
            egui::Panel::top("recover").show(ui, |ui| {
                ui.horizontal(|ui| {
                    ui.label("Unsaved changes of this pair were kept from an earlier session.");
                    if ui.button("Recover").clicked() {
                        self.accept_recovery();
                    }
                    if ui.button("Discard").clicked() {
                        self.discard_recovery();
                    }
                });
            });
        }
        // The views' dark background is the panel's fill (drawn once, not per view).
        let central = egui::Frame::central_panel(ui.style()).fill(if cleared {
            egui::Color32::TRANSPARENT
        } else {
            egui::Color32::from_gray(12)
        });
        egui::CentralPanel::default().frame(central).show(ui, |ui| {
            let full = ui.available_rect_before_wrap();
            let gap = 6.0;
            let w = (full.width() - gap) * 0.5;
            let l = egui::Rect::from_min_size(full.min, egui::vec2(w, full.height()));
            let r = egui::Rect::from_min_size(
                egui::pos2(full.min.x + w + gap, full.min.y),
                egui::vec2(w, full.height()),
            );
            if self.left_rect != Some(l) {
                let refit = self.left_rect.is_none();
                self.left_rect = Some(l);
                self.right_rect = Some(r);
                if refit {
                    self.fit_pending = true;
                }
            }
            if self.fit_pending {
                self.fit_view();
            }
            self.image_view(ui, Side::Left, l);
            self.image_view(ui, Side::Right, r);
            ui.allocate_rect(full, egui::Sense::hover());
        });
    }
}
