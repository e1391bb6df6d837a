//! Frames and the sources that yield them.
//!
//! A [`Frame`] is one picture of a sequence: its pixels (a core [`FrameImage`], grey or
//! RGB on the 8-bit scale), a name for output files, its index in the source, its time
//! since the source's first frame when the source knows it, and where it came from. A
//! [`FrameSource`] yields frames in order; [`ImageFiles`] is the source of image files
//! named by folders, files and glob patterns ([`crate::inputs`]). Cameras and video
//! files are sources of the same trait (issue #15).
//!
//! Time: a camera stamps each frame with its driver's clock; image files have no time of
//! their own, so [`ImageFiles::with_fps`] gives frame `i` the time `i / fps`, and without
//! a rate their frames carry none.

use std::path::{Path, PathBuf};
use std::time::Duration;

use facecap_core::frame_image::{Channels, FrameImage};

use crate::error::CaptureError;
use crate::inputs::{FileKind, expand};

/// Where a frame came from.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum FrameOrigin {
    /// An image file.
    File(PathBuf),
    /// A camera (its device name, e.g. `/dev/video0`).
    Camera(String),
    /// A video file ([`crate::video`]).
    Video(PathBuf),
    /// Made in memory (tests, synthetic sources).
    Memory,
}

/// One frame of a sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The pixels (8-bit scale), grey or RGB as the source was asked for.
    pub image: FrameImage,
    /// The frame's name, for output file names: a file's stem, else the index as six
    /// digits.
    pub name: String,
    /// The position in its source, from 0.
    pub index: u64,
    /// Time since the source's first frame, when known.
    pub timestamp: Option<Duration>,
    /// Where it came from.
    pub origin: FrameOrigin,
}

impl Frame {
    /// A frame made in memory, named by its index, without a timestamp.
    pub fn new(image: FrameImage, index: u64) -> Self {
        Frame {
            image,
            name: format!("{index:06}"),
            index,
            timestamp: None,
            origin: FrameOrigin::Memory,
        }
    }

    /// The file it was read from, if any.
    pub fn path(&self) -> Option<&Path> {
        match &self.origin {
            FrameOrigin::File(p) => Some(p),
            _ => None,
        }
    }

    /// The timestamp in seconds, when known.
    pub fn seconds(&self) -> Option<f64> {
        self.timestamp.map(|t| t.as_secs_f64())
    }
}

/// A source of frames, in order. Each item is a frame or the error that stopped one
/// (a file that cannot be decoded names the file); a source may go on after an error.
pub trait FrameSource: Iterator<Item = Result<Frame, CaptureError>> {
    /// The number of frames still to come, when known (files: yes; cameras: no).
    fn len_hint(&self) -> Option<usize> {
        None
    }

    /// The nominal frame rate, when known.
    fn fps(&self) -> Option<f64> {
        None
    }
}

/// Frames (or errors) held in memory, yielded in order: generated sequences, and the
/// scripted streams of tests.
#[derive(Debug, Default)]
pub struct FrameList {
    items: std::collections::VecDeque<Result<Frame, CaptureError>>,
    fps: Option<f64>,
}

impl FrameList {
    /// The frames, in order.
    pub fn new(items: impl IntoIterator<Item = Result<Frame, CaptureError>>) -> Self {
        FrameList {
            items: items.into_iter().collect(),
            fps: None,
        }
    }

    /// With a nominal rate.
    pub fn with_fps(mut self, fps: f64) -> Result<Self, CaptureError> {
        self.fps = Some(check_fps(fps)?);
        Ok(self)
    }
}

impl Iterator for FrameList {
    type Item = Result<Frame, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.items.pop_front()
    }
}

impl FrameSource for FrameList {
    fn len_hint(&self) -> Option<usize> {
        Some(self.items.len())
    }
    fn fps(&self) -> Option<f64> {
        self.fps
    }
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn len_hint(&self) -> Option<usize> {
        (**self).len_hint()
    }
    fn fps(&self) -> Option<f64> {
        (**self).fps()
    }
}

/// The checked frame rate: finite and positive.
pub(crate) fn check_fps(fps: f64) -> Result<f64, CaptureError> {
    if fps.is_finite() && fps > 0.0 {
        Ok(fps)
    } else {
        Err(CaptureError::BadFps(fps))
    }
}

/// The frame of a file: named by its stem, at `index`, timed by `fps` when given.
fn file_frame(
    path: &Path,
    index: u64,
    channels: Channels,
    fps: Option<f64>,
) -> Result<Frame, CaptureError> {
    let image = FrameImage::load(path, channels)?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| format!("{index:06}"));
    Ok(Frame {
        image,
        name,
        index,
        // A time beyond what a Duration holds (an absurdly slow rate) is left unknown.
        timestamp: fps.and_then(|f| Duration::try_from_secs_f64(index as f64 / f).ok()),
        origin: FrameOrigin::File(path.to_path_buf()),
    })
}

/// Image files from folders, globs or file names, in the inputs' order (each folder or
/// glob sorted; [`crate::inputs`]).
#[derive(Debug, Clone)]
pub struct ImageFiles {
    files: Vec<PathBuf>,
    next: usize,
    channels: Channels,
    fps: Option<f64>,
}

impl ImageFiles {
    /// Expands the inputs ([`crate::inputs::expand`] with [`FileKind::IMAGES`]); no
    /// input at all is an error.
    pub fn new(inputs: &[String]) -> Result<Self, CaptureError> {
        let files = expand(inputs, &FileKind::IMAGES)?;
        Self::from_files(files)
    }

    /// These files, in this order; an empty list is an error.
    pub fn from_files(files: Vec<PathBuf>) -> Result<Self, CaptureError> {
        if files.is_empty() {
            return Err(CaptureError::NoFrames);
        }
        Ok(ImageFiles {
            files,
            next: 0,
            channels: Channels::Grey,
            fps: None,
        })
    }

    /// Decodes frames in `channels` (default grey).
    pub fn with_channels(mut self, channels: Channels) -> Self {
        self.channels = channels;
        self
    }

    /// Gives frame `i` the timestamp `i / fps` seconds; the rate must be finite and
    /// positive.
    pub fn with_fps(mut self, fps: f64) -> Result<Self, CaptureError> {
        self.fps = Some(check_fps(fps)?);
        Ok(self)
    }

    /// The files, in order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// The channels frames are decoded into.
    pub fn channels(&self) -> Channels {
        self.channels
    }

    /// Frame `i` (decoded now; the iterator's position does not move), for callers that
    /// load files in parallel.
    pub fn load(&self, i: usize) -> Option<Result<Frame, CaptureError>> {
        let p = self.files.get(i)?;
        Some(file_frame(p, i as u64, self.channels, self.fps))
    }
}

impl Iterator for ImageFiles {
    type Item = Result<Frame, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        let f = self.load(self.next)?;
        self.next += 1;
        Some(f)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.files.len() - self.next.min(self.files.len());
        (n, Some(n))
    }
}

impl FrameSource for ImageFiles {
    fn len_hint(&self) -> Option<usize> {
        Some(self.files.len() - self.next.min(self.files.len()))
    }

    fn fps(&self) -> Option<f64> {
        self.fps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_png(dir: &Path, name: &str, v: u8) -> PathBuf {
        let p = dir.join(name);
        image::GrayImage::from_pixel(4, 3, image::Luma([v]))
            .save(&p)
            .unwrap();
        p
    }

    #[test]
    fn image_files_yield_named_indexed_timed_frames() {
        let tmp = tempfile::tempdir().unwrap();
        for (i, n) in ["b.png", "a.png", "c.jpg"].iter().enumerate() {
            write_png(tmp.path(), n, 10 * i as u8 + 5);
        }
        std::fs::write(tmp.path().join("notes.txt"), "x").unwrap();
        let dir = tmp.path().display().to_string();
        let src = ImageFiles::new(std::slice::from_ref(&dir))
            .unwrap()
            .with_fps(25.0)
            .unwrap();
        assert_eq!(src.len_hint(), Some(3));
        assert_eq!(src.fps(), Some(25.0));
        let frames: Vec<Frame> = src.collect::<Result<_, _>>().unwrap();
        let names: Vec<&str> = frames.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["a", "b", "c"]);
        assert_eq!(frames[2].index, 2);
        assert_eq!(frames[2].seconds(), Some(0.08));
        assert_eq!(frames[0].path(), Some(tmp.path().join("a.png").as_path()));
        // a.png was written second: grey value 15, exactly.
        let FrameImage::Grey(g) = &frames[0].image else {
            panic!("grey frames by default")
        };
        assert_eq!((g.width(), g.height(), g.data()[0]), (4, 3, 15.0));
        // RGB on request; no rate, no time.
        let mut rgb = ImageFiles::new(&[dir])
            .unwrap()
            .with_channels(Channels::Rgb);
        let f = rgb.next().unwrap().unwrap();
        assert_eq!(f.image.channels(), Channels::Rgb);
        assert_eq!(f.timestamp, None);
    }

    #[test]
    fn bad_rates_files_and_empty_inputs_are_errors() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("broken.png");
        std::fs::write(&p, b"not a png").unwrap();
        let ok = write_png(tmp.path(), "ok.png", 1);
        let src = ImageFiles::from_files(vec![p.clone(), ok]).unwrap();
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = src.clone().with_fps(bad).unwrap_err();
            assert!(e.to_string().contains("frame rate"), "{e}");
        }
        // An absurdly slow rate gives no time rather than a panic.
        let mut slow = src.clone().with_fps(1e-300).unwrap();
        slow.next();
        assert_eq!(slow.next().unwrap().unwrap().timestamp, None);
        let mut it = src;
        let e = it.next().unwrap().unwrap_err();
        assert!(e.to_string().contains("broken.png"), "{e}");
        // The source goes on after a bad file.
        assert_eq!(it.next().unwrap().unwrap().name, "ok");
        assert!(it.next().is_none());
        assert!(matches!(
            ImageFiles::from_files(Vec::new()),
            Err(CaptureError::NoFrames)
        ));
        let e =
            ImageFiles::new(&[tmp.path().join("nothing*.png").display().to_string()]).unwrap_err();
        assert!(e.to_string().contains("matches no image"), "{e}");
    }
}
