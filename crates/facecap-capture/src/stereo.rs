//! Stereo pairs of frames: a left and a right frame taken together.
//!
//! A [`StereoSource`] yields [`StereoFrame`]s in order. [`StereoFiles`] pairs image
//! files, either two lists in sorted order (`stereo-calibrate --left … --right …`) or
//! each left file with the right file its name gives under a [`NamingRule`]
//! (`face-L.png` -> `face-R.png`; `stereo-annotate`). [`Paired`] makes a stereo source
//! of any two frame sources (two cameras), frame by frame; a stereo camera that delivers
//! both images in one buffer is a source of its own (issue #15).
//!
//! Each side keeps its own timestamp: [`StereoFrame::skew`] is how far apart the two
//! were taken (0 for files timed by one rate; a pair of free-running webcams shows it).

use std::path::{Path, PathBuf};
use std::time::Duration;

use facecap_core::frame_image::Channels;

use crate::error::CaptureError;
use crate::frame::{Frame, FrameSource, ImageFiles};
use crate::inputs::{FileKind, expand};

/// A left and a right frame taken together.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoFrame {
    /// The pair's position in its source, from 0.
    pub index: u64,
    /// The left camera's frame.
    pub left: Frame,
    /// The right camera's frame.
    pub right: Frame,
}

impl StereoFrame {
    /// The pair at `index` of two frames, or the first side's error.
    pub fn of(
        index: u64,
        left: Result<Frame, CaptureError>,
        right: Result<Frame, CaptureError>,
    ) -> Result<Self, CaptureError> {
        Ok(StereoFrame {
            index,
            left: left?,
            right: right?,
        })
    }

    /// The pair's time: the left frame's.
    pub fn timestamp(&self) -> Option<std::time::Duration> {
        self.left.timestamp
    }

    /// How far apart in time the two frames were taken, when both are timed.
    pub fn skew(&self) -> Option<Duration> {
        Some(self.left.timestamp?.abs_diff(self.right.timestamp?))
    }
}

/// A source of stereo pairs, in order.
pub trait StereoSource: Iterator<Item = Result<StereoFrame, CaptureError>> {
    /// The number of pairs still to come, when known.
    fn len_hint(&self) -> Option<usize> {
        None
    }

    /// The nominal frame rate, when known.
    fn fps(&self) -> Option<f64> {
        None
    }

    /// What pairing by time did so far, for sources that pair two cameras
    /// ([`crate::TimePaired`]); `None` for the others.
    fn pairing_stats(&self) -> Option<crate::PairingStats> {
        None
    }
}

impl<S: StereoSource + ?Sized> StereoSource for Box<S> {
    fn len_hint(&self) -> Option<usize> {
        (**self).len_hint()
    }
    fn fps(&self) -> Option<f64> {
        (**self).fps()
    }
    fn pairing_stats(&self) -> Option<crate::PairingStats> {
        (**self).pairing_stats()
    }
}

/// A left/right file-name token pair.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NamingRule {
    /// The token in left file names.
    pub left: String,
    /// The token that replaces it in right file names.
    pub right: String,
}

impl NamingRule {
    /// Parses `LEFT:RIGHT` (e.g. `-L:-R`, `left:right`).
    pub fn parse(s: &str) -> Result<Self, CaptureError> {
        match s.split_once(':') {
            Some((l, r)) if !l.is_empty() && !r.is_empty() && l != r => Ok(NamingRule {
                left: l.to_string(),
                right: r.to_string(),
            }),
            _ => Err(CaptureError::NamingRule(s.to_string())),
        }
    }

    /// The rules tried by default: `-L:-R`, `_L:_R`, `-l:-r`, `_l:_r`, `.left:.right`
    /// (face-synth's `NAME.left.png`), `left:right`, `Left:Right`, `LEFT:RIGHT`.
    pub fn defaults() -> Vec<NamingRule> {
        [
            ("-L", "-R"),
            ("_L", "_R"),
            ("-l", "-r"),
            ("_l", "_r"),
            (".left", ".right"),
            ("left", "right"),
            ("Left", "Right"),
            ("LEFT", "RIGHT"),
        ]
        .iter()
        .map(|(l, r)| NamingRule {
            left: l.to_string(),
            right: r.to_string(),
        })
        .collect()
    }

    /// The right file's path for a left one: the last occurrence of the left token in
    /// the file name (never in the folders) replaced; `None` without the token.
    pub fn right_of(&self, left: &Path) -> Option<PathBuf> {
        let name = left.file_name()?.to_str()?;
        let i = name.rfind(&self.left)?;
        let new = format!(
            "{}{}{}",
            &name[..i],
            self.right,
            &name[i + self.left.len()..]
        );
        Some(left.with_file_name(new))
    }
}

/// The right file of a left one by the first rule whose left token is in the name and
/// whose right file exists.
pub fn find_right_file(left: &Path, rules: &[NamingRule]) -> Result<PathBuf, CaptureError> {
    let mut tried = Vec::new();
    for r in rules {
        if let Some(p) = r.right_of(left) {
            if p.is_file() {
                return Ok(p);
            }
            tried.push(p.display().to_string());
        }
    }
    if tried.is_empty() {
        Err(CaptureError::NoLeftToken {
            left: left.to_path_buf(),
            tokens: rules.iter().map(|r| r.left.clone()).collect(),
        })
    } else {
        Err(CaptureError::NoRightImage { tried })
    }
}

/// Stereo pairs of image files: the left files and the right files as two
/// [`ImageFiles`] sources, [`Paired`] frame by frame.
#[derive(Debug, Clone)]
pub struct StereoFiles {
    pairs: Paired<ImageFiles, ImageFiles>,
}

impl StereoFiles {
    /// Left and right inputs ([`crate::inputs`]), each list sorted, paired in that
    /// order; the two lists must be as long.
    pub fn sorted(left: &[String], right: &[String]) -> Result<Self, CaptureError> {
        let side = |side, inputs: &[String]| {
            expand(inputs, &FileKind::IMAGES)
                .map_err(|source| CaptureError::SideInput { side, source })
        };
        let mut l = side("left", left)?;
        let mut r = side("right", right)?;
        if l.len() != r.len() {
            return Err(CaptureError::PairCount {
                left: l.len(),
                right: r.len(),
            });
        }
        l.sort();
        r.sort();
        Self::from_pairs(l.into_iter().zip(r).collect())
    }

    /// Left inputs, each with the right file its name gives ([`find_right_file`]).
    pub fn by_name(left: &[String], rules: &[NamingRule]) -> Result<Self, CaptureError> {
        let l = expand(left, &FileKind::IMAGES).map_err(|source| CaptureError::SideInput {
            side: "left",
            source,
        })?;
        let pairs = l
            .into_iter()
            .map(|p| find_right_file(&p, rules).map(|r| (p, r)))
            .collect::<Result<_, _>>()?;
        Self::from_pairs(pairs)
    }

    /// These pairs of files, in this order; none is an error.
    pub fn from_pairs(pairs: Vec<(PathBuf, PathBuf)>) -> Result<Self, CaptureError> {
        let (l, r): (Vec<PathBuf>, Vec<PathBuf>) = pairs.into_iter().unzip();
        Ok(StereoFiles {
            pairs: Paired::new(ImageFiles::from_files(l)?, ImageFiles::from_files(r)?),
        })
    }

    /// Decodes frames in `channels` (default grey).
    pub fn with_channels(self, channels: Channels) -> Self {
        let Paired { left, right, .. } = self.pairs;
        StereoFiles {
            pairs: Paired::new(left.with_channels(channels), right.with_channels(channels)),
        }
    }

    /// Gives pair `i` (both of its frames) the timestamp `i / fps` seconds.
    pub fn with_fps(self, fps: f64) -> Result<Self, CaptureError> {
        let Paired { left, right, .. } = self.pairs;
        Ok(StereoFiles {
            pairs: Paired::new(left.with_fps(fps)?, right.with_fps(fps)?),
        })
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.pairs.left.files().len()
    }

    /// Whether there are no pairs (never: an empty list is refused).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Pair `i`'s files.
    pub fn pair(&self, i: usize) -> Option<(&Path, &Path)> {
        let l = self.pairs.left.files().get(i)?;
        let r = self.pairs.right.files().get(i)?;
        Some((l, r))
    }

    /// Pair `i`, decoded now (the iterator's position does not move), for callers that
    /// load pairs in parallel.
    pub fn load(&self, i: usize) -> Option<Result<StereoFrame, CaptureError>> {
        let (l, r) = (self.pairs.left.load(i)?, self.pairs.right.load(i)?);
        Some(StereoFrame::of(i as u64, l, r))
    }
}

impl Iterator for StereoFiles {
    type Item = Result<StereoFrame, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.pairs.next()
    }
}

impl StereoSource for StereoFiles {
    fn len_hint(&self) -> Option<usize> {
        self.pairs.len_hint()
    }

    fn fps(&self) -> Option<f64> {
        self.pairs.fps()
    }
}

/// Two frame sources as one stereo source, frame by frame (two cameras, or two
/// recordings). It ends when both end; when only one does, the next item is an error
/// ([`CaptureError::PairEnded`]) and then it ends.
#[derive(Debug, Clone)]
pub struct Paired<L, R> {
    left: L,
    right: R,
    index: u64,
    done: bool,
}

impl<L: FrameSource, R: FrameSource> Paired<L, R> {
    /// The pairs of `left`'s and `right`'s frames.
    pub fn new(left: L, right: R) -> Self {
        Paired {
            left,
            right,
            index: 0,
            done: false,
        }
    }
}

impl<L: FrameSource, R: FrameSource> Iterator for Paired<L, R> {
    type Item = Result<StereoFrame, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let index = self.index;
        self.index += 1;
        match (self.left.next(), self.right.next()) {
            (None, None) => {
                self.done = true;
                None
            }
            (Some(_), None) | (None, Some(_)) => {
                self.done = true;
                Some(Err(CaptureError::PairEnded { index }))
            }
            (Some(l), Some(r)) => Some(StereoFrame::of(index, l, r)),
        }
    }
}

impl<L: FrameSource, R: FrameSource> StereoSource for Paired<L, R> {
    fn len_hint(&self) -> Option<usize> {
        Some(self.left.len_hint()?.min(self.right.len_hint()?))
    }

    fn fps(&self) -> Option<f64> {
        self.left.fps()
    }
}

/// The left views of a stereo source as a frame source, for a tracker that follows one
/// view of a stereo camera: each pair can be kept whole in a stereo recording on the way
/// ([`LeftView::recording_to`]), so a live take can be annotated in stereo later. A pair
/// the source drops (a damaged frame) is passed on as its error; a recording that fails
/// ends the source with that error.
pub struct LeftView<S> {
    source: S,
    recorder: Option<crate::record::Recorder>,
    pairs: u64,
    failed: bool,
}

impl<S> std::fmt::Debug for LeftView<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LeftView")
            .field("pairs", &self.pairs)
            .field(
                "recording",
                &self.recorder.as_ref().map(|r| r.dir().to_path_buf()),
            )
            .finish_non_exhaustive()
    }
}

impl<S: StereoSource> LeftView<S> {
    /// The left views of `source`.
    pub fn new(source: S) -> Self {
        LeftView {
            source,
            recorder: None,
            pairs: 0,
            failed: false,
        }
    }

    /// Also writes every pair to `recorder` (made with [`crate::Recorder::stereo`]).
    pub fn recording_to(mut self, recorder: crate::record::Recorder) -> Self {
        self.recorder = Some(recorder);
        self
    }

    /// The stereo source.
    pub fn source(&self) -> &S {
        &self.source
    }

    /// Pairs passed on so far.
    pub fn pairs(&self) -> u64 {
        self.pairs
    }

    /// The recording, when there is one.
    pub fn recorder(&self) -> Option<&crate::record::Recorder> {
        self.recorder.as_ref()
    }
}

impl<S: StereoSource> Iterator for LeftView<S> {
    type Item = Result<Frame, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let pair = match self.source.next()? {
            Ok(p) => p,
            Err(e) => return Some(Err(e)),
        };
        if let Some(r) = self.recorder.as_mut()
            && let Err(e) = r.add_pair(&pair)
        {
            self.failed = true;
            return Some(Err(e));
        }
        self.pairs += 1;
        Some(Ok(pair.left))
    }
}

impl<S: StereoSource> FrameSource for LeftView<S> {
    fn len_hint(&self) -> Option<usize> {
        self.source.len_hint()
    }
    fn fps(&self) -> Option<f64> {
        self.source.fps()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use facecap_core::frame_image::FrameImage;

    fn png(dir: &Path, name: &str, v: u8) {
        image::GrayImage::from_pixel(3, 2, image::Luma([v]))
            .save(dir.join(name))
            .unwrap();
    }

    fn value(f: &Frame) -> f32 {
        match &f.image {
            FrameImage::Grey(g) => g.data()[0],
            FrameImage::Rgb(c) => c.as_raw()[0],
        }
    }

    /// Timed grey frames of value `v + i`.
    fn timed(v: f32, n: u64) -> crate::frame::FrameList {
        crate::frame::FrameList::new((0..n).map(|i| {
            let img =
                facecap_core::imageops::ImageF32::from_vec(4, 3, vec![v + i as f32; 12]).unwrap();
            let mut f = Frame::new(FrameImage::Grey(img), i);
            f.timestamp = Some(Duration::from_micros(1_000 + 33_333 * i));
            Ok(f)
        }))
    }

    #[test]
    fn the_left_view_yields_left_frames_and_records_whole_pairs() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("take");
        let rec = crate::record::Recorder::stereo(&dir).unwrap();
        let view = LeftView::new(Paired::new(timed(10.0, 4), timed(100.0, 4))).recording_to(rec);
        let lefts: Vec<f32> = view.map(|f| value(&f.unwrap())).collect();
        assert_eq!(lefts, vec![10.0, 11.0, 12.0, 13.0]);
        let replay = crate::record::Recording::open(&dir, Channels::Grey).unwrap();
        assert!(replay.is_stereo());
        let pairs: Vec<(f32, f32)> = replay
            .pairs()
            .map(|p| {
                let p = p.unwrap();
                (value(&p.left), value(&p.right))
            })
            .collect();
        assert_eq!(
            pairs,
            vec![(10.0, 100.0), (11.0, 101.0), (12.0, 102.0), (13.0, 103.0)]
        );
        // A side's error is passed on as the pair's; the view goes on after it.
        let mut right: Vec<Result<Frame, CaptureError>> = timed(100.0, 3).collect();
        right[1] = Err(CaptureError::DroppedFrame {
            device: "/dev/video2".into(),
            index: 1,
            reason: "truncated MJPEG".into(),
        });
        let mut view = LeftView::new(Paired::new(
            timed(10.0, 3),
            crate::frame::FrameList::new(right),
        ));
        assert_eq!(value(&view.next().unwrap().unwrap()), 10.0);
        assert!(view.next().unwrap().unwrap_err().is_dropped_frame());
        assert_eq!(value(&view.next().unwrap().unwrap()), 12.0);
        assert!(view.next().is_none());
        assert_eq!(view.pairs(), 2);
    }

    #[test]
    fn sorted_lists_pair_in_order_and_must_be_as_long() {
        let tmp = tempfile::tempdir().unwrap();
        let (l, r) = (tmp.path().join("l"), tmp.path().join("r"));
        std::fs::create_dir_all(&l).unwrap();
        std::fs::create_dir_all(&r).unwrap();
        for i in 0..3u8 {
            png(&l, &format!("left{i:02}.png"), i);
            png(&r, &format!("right{i:02}.png"), 100 + i);
        }
        let arg = |p: &Path| vec![p.display().to_string()];
        let src = StereoFiles::sorted(&arg(&l), &arg(&r))
            .unwrap()
            .with_fps(10.0)
            .unwrap();
        assert_eq!(src.len_hint(), Some(3));
        let pairs: Vec<StereoFrame> = src.collect::<Result<_, _>>().unwrap();
        assert_eq!(pairs.len(), 3);
        for (i, p) in pairs.iter().enumerate() {
            assert_eq!(p.index, i as u64);
            assert_eq!(p.left.name, format!("left{i:02}"));
            assert_eq!(p.right.name, format!("right{i:02}"));
            assert_eq!(
                (value(&p.left), value(&p.right)),
                (i as f32, 100.0 + i as f32)
            );
            assert_eq!(p.skew(), Some(Duration::ZERO));
        }
        assert_eq!(pairs[2].timestamp(), Some(Duration::from_millis(200)));
        png(&r, "right03.png", 9);
        let e = StereoFiles::sorted(&arg(&l), &arg(&r)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "3 left images but 4 right images: they are paired in sorted order"
        );
    }

    #[test]
    fn naming_rules_find_the_right_file() {
        let tmp = tempfile::tempdir().unwrap();
        png(tmp.path(), "face-L.png", 1);
        png(tmp.path(), "face-R.png", 2);
        png(tmp.path(), "s00.left.png", 3);
        png(tmp.path(), "s00.right.png", 4);
        let rules = NamingRule::defaults();
        let right = find_right_file(&tmp.path().join("s00.left.png"), &rules).unwrap();
        assert_eq!(right, tmp.path().join("s00.right.png"));
        // The last occurrence in the name is replaced, never a folder's.
        let rule = NamingRule::parse("L:R").unwrap();
        assert_eq!(
            rule.right_of(Path::new("/data/L/Lx-L.png")).unwrap(),
            Path::new("/data/L/Lx-R.png")
        );
        for bad in ["L", ":R", "L:", "x:x"] {
            assert!(NamingRule::parse(bad).is_err(), "{bad}");
        }
        let e = find_right_file(&tmp.path().join("other.png"), &rules).unwrap_err();
        assert!(e.to_string().contains("none of the left tokens"), "{e}");
        let lonely = tmp.path().join("solo-L.png");
        let e = find_right_file(&lonely, &rules).unwrap_err();
        assert!(e.to_string().contains("solo-R.png"), "{e}");
        // by_name over a pattern of left files.
        let pat = tmp.path().join("face-L*.png").display().to_string();
        let pairs: Vec<StereoFrame> = StereoFiles::by_name(&[pat], &rules)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(pairs.len(), 1);
        assert_eq!((value(&pairs[0].left), value(&pairs[0].right)), (1.0, 2.0));
        assert_eq!(pairs[0].skew(), None);
    }

    #[test]
    fn paired_sources_report_a_side_that_ends_first() {
        let tmp = tempfile::tempdir().unwrap();
        for n in ["a.png", "b.png", "c.png"] {
            png(tmp.path(), n, 7);
        }
        let files = |names: &[&str]| {
            ImageFiles::from_files(names.iter().map(|n| tmp.path().join(n)).collect()).unwrap()
        };
        let mut p = Paired::new(files(&["a.png", "b.png"]), files(&["c.png"]));
        assert_eq!(p.len_hint(), Some(1));
        let first = p.next().unwrap().unwrap();
        assert_eq!(
            (first.left.name.as_str(), first.right.name.as_str()),
            ("a", "c")
        );
        let e = p.next().unwrap().unwrap_err();
        assert!(matches!(e, CaptureError::PairEnded { index: 1 }), "{e}");
        assert!(p.next().is_none());
        let mut even = Paired::new(files(&["a.png"]), files(&["b.png"]));
        assert!(even.next().unwrap().is_ok());
        assert!(even.next().is_none());
    }
}
