//! Tracking: frame sources, the tracker state and the line-oriented stream format.
//!
//! A [`FrameSource`] yields named frames; [`ImageFolderSource`] reads image files from
//! folders, globs or lists (video files and cameras come with the capture work through the
//! same trait). The [`Tracker`] fits each frame from the previous frame's result; when
//! the fit error passes a threshold (a multiple of the model's mean training error) the
//! same frame is fitted again from the initialiser (`--init` or automatic; see
//! [`TrackSettings::reinit_on_loss`]) and the better fit kept; a frame whose fit still
//! passes the threshold is marked lost and the next one starts from the initialiser.
//!
//! # Stream format (`aam-track --stdout`)
//! One line per frame, tab-separated, UTF-8, flushed after each frame:
//!
//! ```text
//! frame <TAB> <name> <TAB> <status> <TAB> <error> <TAB> <n> <TAB> x0 y0 z0 x1 y1 z1 …
//! ```
//!
//! `status` is `converged`, `not-converged` or `lost`; `error` the fit error; `n` the
//! number of points; then `3n` space-separated numbers: x and y relative to the frame
//! (as in `.asf3d`), z in the same pixel scale. Lines starting with `#` are comments.
//! [`parse_stream_line`] reads a line back (for `puppet-render --stdin`).

use std::path::{Path, PathBuf};

use facecap_core::shape::{Coordinates, PointInfo, Shape3};
use nalgebra::Vector3;

use crate::error::{AamError, Result};
use crate::fit::{FitResult, FitSettings, FitState, Fitter};
use crate::init::{AutoInitSettings, auto_init};
use crate::model::AamModel;
use crate::pyramid::{FrameImage, ImagePyramid, TextureChannels};
use crate::training::{expand_glob, is_glob, list_folder};

/// One frame: a name (file stem or index) and its image.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The frame's name (used for output file names).
    pub name: String,
    /// Where it came from, when it is a file.
    pub path: Option<PathBuf>,
    /// The image (8-bit scale), grey or RGB; the tracker converts it to the model's
    /// channels.
    pub image: FrameImage,
}

/// A source of frames, in order.
pub trait FrameSource: Iterator<Item = Result<Frame>> {
    /// The number of frames, when known.
    fn len_hint(&self) -> Option<usize> {
        None
    }
}

const IMAGE_EXTS: [&str; 7] = ["png", "jpg", "jpeg", "bmp", "pgm", "ppm", "tif"];

/// Whether a path has an image extension.
pub fn is_image_file(p: &Path) -> bool {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .is_some_and(|e| IMAGE_EXTS.contains(&e.as_str()))
}

/// Image files from folders, globs or file names, in sorted order.
#[derive(Debug, Clone)]
pub struct ImageFolderSource {
    files: Vec<PathBuf>,
    next: usize,
    channels: TextureChannels,
}

impl ImageFolderSource {
    /// Expands the inputs (folders: their image files; glob patterns; files).
    pub fn new(inputs: &[String]) -> Result<Self> {
        let mut files = Vec::new();
        for input in inputs {
            let p = Path::new(input);
            if p.is_dir() {
                files.extend(list_folder(p, is_image_file)?);
            } else if p.is_file() {
                files.push(p.to_path_buf());
            } else if is_glob(input) {
                files.extend(expand_glob(input, is_image_file)?);
            } else {
                return Err(AamError::Fit(format!("{input}: no such file or folder")));
            }
        }
        if files.is_empty() {
            return Err(AamError::Fit(
                "no frames: the inputs hold no image file".into(),
            ));
        }
        Ok(ImageFolderSource {
            files,
            next: 0,
            channels: TextureChannels::Grey,
        })
    }

    /// Decodes frames in `channels` (default grey). Give the model's channels: an RGB
    /// model fed grey frames sees the grey value in all three channels, without colour.
    pub fn with_channels(mut self, channels: TextureChannels) -> Self {
        self.channels = channels;
        self
    }

    /// The files, in order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

impl Iterator for ImageFolderSource {
    type Item = Result<Frame>;
    fn next(&mut self) -> Option<Self::Item> {
        let p = self.files.get(self.next)?.clone();
        self.next += 1;
        let name = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("{:06}", self.next - 1));
        Some(FrameImage::load(&p, self.channels).map(|image| Frame {
            name,
            path: Some(p),
            image,
        }))
    }
}

impl FrameSource for ImageFolderSource {
    fn len_hint(&self) -> Option<usize> {
        Some(self.files.len() - self.next.min(self.files.len()))
    }
}

/// The outcome of tracking one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameStatus {
    /// The search stopped because nothing improved.
    Converged,
    /// The search stopped at the iteration limit.
    NotConverged,
    /// The fit error passed the lost threshold.
    Lost,
}

impl FrameStatus {
    /// The word used in CSV and stream output.
    pub fn as_str(self) -> &'static str {
        match self {
            FrameStatus::Converged => "converged",
            FrameStatus::NotConverged => "not-converged",
            FrameStatus::Lost => "lost",
        }
    }
}

/// Settings of the tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackSettings {
    /// Search settings for every frame.
    pub fit: FitSettings,
    /// The coarsest level used when starting from the previous frame (`None` = the
    /// model's coarsest).
    pub track_start_level: Option<usize>,
    /// A frame is lost when its error exceeds this multiple of the model's mean
    /// training error at level 0. Default 4.
    pub lost_factor: f64,
    /// Automatic initialiser settings.
    pub auto: AutoInitSettings,
    /// When the fit from the previous frame is lost, fit the same frame again from the
    /// initialiser at once (rather than only the next frame) and keep the better fit.
    /// Default true: a face that jumps (a cut, a fast move) is found again in the frame
    /// where it jumped.
    pub reinit_on_loss: bool,
}

impl Default for TrackSettings {
    fn default() -> Self {
        TrackSettings {
            fit: FitSettings::default(),
            track_start_level: None,
            lost_factor: 4.0,
            auto: AutoInitSettings::default(),
            reinit_on_loss: true,
        }
    }
}

/// Fits frame after frame, each from the previous result.
#[derive(Debug)]
pub struct Tracker<'m> {
    fitter: Fitter<'m>,
    settings: TrackSettings,
    previous: Option<FitState>,
    /// The state to (re-)initialise from; `None` = automatic.
    pub init: Option<FitState>,
}

impl<'m> Tracker<'m> {
    /// A tracker for a model.
    pub fn new(model: &'m AamModel, settings: TrackSettings) -> Self {
        Tracker {
            fitter: Fitter::new(model, settings.fit.clone()),
            settings,
            previous: None,
            init: None,
        }
    }

    /// The fitter (for reading `--init` files).
    pub fn fitter(&self) -> &Fitter<'m> {
        &self.fitter
    }

    /// The error above which a frame is lost.
    pub fn lost_threshold(&self) -> f64 {
        let m = self.fitter.model();
        self.settings.lost_factor * m.levels[0].training_error.max(1e-6)
    }

    /// A fit from the initialiser: `init`, or the automatic search.
    fn initialise(&mut self, pyramid: &ImagePyramid) -> Result<FitResult> {
        self.fitter.settings.start_level = None;
        match &self.init {
            Some(init) => {
                let init = init.clone();
                self.fitter.fit(pyramid, &init)
            }
            None => auto_init(&mut self.fitter, pyramid, &self.settings.auto),
        }
    }

    /// Forgets the previous frame: the next frame starts from `init` or the automatic
    /// initialiser, as the first one does.
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// Tracks one frame.
    pub fn track(&mut self, frame: &Frame) -> Result<(FitResult, FrameStatus)> {
        // Only the levels the fit will use: tracking from the previous frame at a fine
        // start level needs no coarse levels (the pyramid is a large part of the cost of
        // a frame).
        let n_levels = self.fitter.model().levels.len();
        let levels = match (&self.previous, self.settings.track_start_level) {
            (Some(_), Some(l)) => (l + 1).min(n_levels),
            _ => n_levels,
        };
        let channels = self.fitter.model().settings.channels;
        let tracking = self.previous.is_some();
        let pyramid = ImagePyramid::with_channels(&frame.image, channels, levels)?;
        // Judged by the error the search minimised (Huber's with a robust search).
        let lost = |r: &FitResult, t: f64| r.search_error.is_nan() || r.search_error > t;
        let mut result = match &self.previous {
            Some(prev) => {
                self.fitter.settings.start_level = self.settings.track_start_level;
                let prev = prev.clone();
                self.fitter.fit(&pyramid, &prev)?
            }
            None => self.initialise(&pyramid)?,
        };
        if tracking && self.settings.reinit_on_loss && lost(&result, self.lost_threshold()) {
            let full;
            let pyr = if pyramid.len() < n_levels {
                full = ImagePyramid::with_channels(&frame.image, channels, n_levels)?;
                &full
            } else {
                &pyramid
            };
            // A failed re-initialisation keeps the tracked (lost) result.
            if let Ok(again) = self.initialise(pyr)
                && (again.search_error < result.search_error || result.search_error.is_nan())
            {
                result = again;
            }
        }
        let status = if lost(&result, self.lost_threshold()) {
            FrameStatus::Lost
        } else if result.converged {
            FrameStatus::Converged
        } else {
            FrameStatus::NotConverged
        };
        self.previous = (status != FrameStatus::Lost).then(|| result.state.clone());
        Ok((result, status))
    }
}

/// One frame of the stream format.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamFrame {
    /// Frame name.
    pub name: String,
    /// Status word.
    pub status: String,
    /// Fit error.
    pub error: f64,
    /// The shape (relative x, y; z in pixel scale), one closed path.
    pub shape: Shape3,
}

/// Formats a frame as a stream line (no newline). `shape` must be relative.
pub fn stream_line(name: &str, status: FrameStatus, error: f64, shape: &Shape3) -> Result<String> {
    if shape.coordinates != Coordinates::Relative {
        return Err(AamError::Fit(
            "stream lines hold relative coordinates".into(),
        ));
    }
    let clean: String = name
        .chars()
        .map(|c| if c.is_whitespace() { '_' } else { c })
        .collect();
    let mut s = format!(
        "frame\t{clean}\t{}\t{error}\t{}\t",
        status.as_str(),
        shape.len()
    );
    let nums: Vec<String> = shape
        .points
        .iter()
        .flat_map(|p| [p.x, p.y, p.z])
        .map(|v| format!("{v}"))
        .collect();
    s.push_str(&nums.join(" "));
    Ok(s)
}

/// Parses a stream line; `Ok(None)` for comments and blank lines. `line_no` names the
/// line in errors.
pub fn parse_stream_line(line: &str, line_no: usize) -> Result<Option<StreamFrame>> {
    let t = line.trim_end_matches(['\r', '\n']);
    if t.trim().is_empty() || t.starts_with('#') {
        return Ok(None);
    }
    let err = |what: &str| AamError::Fit(format!("stream line {line_no}: {what}"));
    let f: Vec<&str> = t.split('\t').collect();
    if f.len() != 6 || f[0] != "frame" {
        return Err(err(
            "expected 'frame', name, status, error, point count and coordinates, tab-separated",
        ));
    }
    let error: f64 = f[3].parse().map_err(|_| err("error is not a number"))?;
    let n: usize = f[4]
        .parse()
        .map_err(|_| err("point count is not an integer"))?;
    let v: Vec<f64> = f[5]
        .split_whitespace()
        .map(|x| x.parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| err("a coordinate is not a number"))?;
    if v.len() != 3 * n {
        return Err(err(&format!(
            "{} coordinates for {n} points (expected {})",
            v.len(),
            3 * n
        )));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(err("a coordinate is not finite"));
    }
    let points: Vec<Vector3<f64>> = v
        .chunks_exact(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect();
    let mut shape = Shape3::from_points(points, Coordinates::Relative);
    shape.info = (0..n)
        .map(|i| PointInfo {
            connects_from: (i + n - 1) % n.max(1),
            connects_to: (i + 1) % n.max(1),
            ..PointInfo::default()
        })
        .collect();
    Ok(Some(StreamFrame {
        name: f[1].to_string(),
        status: f[2].to_string(),
        error,
        shape,
    }))
}

/// The frame with the fitted mesh (triangles, green) and landmarks (red) drawn on it.
pub fn draw_overlay(
    image: &FrameImage,
    shape: &Shape3,
    triangulation: &facecap_core::triangulation::Triangulation,
) -> image::RgbImage {
    let mut out = image.to_rgb8();
    let (w, h) = (out.width(), out.height());
    let put = |x: i64, y: i64, c: [u8; 3], out: &mut image::RgbImage| {
        if x >= 0 && y >= 0 && (x as u32) < w && (y as u32) < h {
            out.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    };
    let pts: Vec<(f64, f64)> = shape.points.iter().map(|p| (p.x, p.y)).collect();
    for t in &triangulation.triangles {
        for k in 0..3 {
            let (Some(a), Some(b)) = (pts.get(t[k]), pts.get(t[(k + 1) % 3])) else {
                continue;
            };
            let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).clamp(1, 10_000);
            for i in 0..=n {
                let f = i as f64 / n as f64;
                let x = (a.0 + f * (b.0 - a.0)).round() as i64;
                let y = (a.1 + f * (b.1 - a.1)).round() as i64;
                put(x, y, [40, 200, 40], &mut out);
            }
        }
    }
    for p in &pts {
        if !(p.0.is_finite() && p.1.is_finite()) {
            continue;
        }
        let (x, y) = (p.0.round() as i64, p.1.round() as i64);
        for dy in -1..=1 {
            for dx in -1..=1 {
                put(x + dx, y + dy, [230, 30, 30], &mut out);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_round_trip() {
        let s = Shape3::from_points(
            vec![
                Vector3::new(0.25, 0.5, 3.0),
                Vector3::new(0.75, 0.125, -1.5),
            ],
            Coordinates::Relative,
        );
        let line = stream_line("frame 01", FrameStatus::Converged, 0.0125, &s).unwrap();
        let f = parse_stream_line(&line, 1).unwrap().unwrap();
        assert_eq!(f.name, "frame_01");
        assert_eq!(f.status, "converged");
        assert_eq!(f.error, 0.0125);
        assert_eq!(f.shape.points, s.points);
        assert!(parse_stream_line("# comment", 2).unwrap().is_none());
        let e = parse_stream_line("frame\ta\tlost\t0.1\t2\t1 2 3", 7).unwrap_err();
        assert!(e.to_string().contains("line 7"), "{e}");
    }
}
