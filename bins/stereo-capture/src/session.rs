//! Taking pairs: which pairs of a stereo source are kept, and where they go. No window:
//! the preview ([`crate::gui`]) and `--no-window` both drive a [`Session`].
//!
//! A pair is offered; it is taken when it is due (asked for by a key, or by the
//! interval of source time since the last one taken, or every pair offered when neither
//! applies) and, in chessboard mode, when both views see the whole board and the board has
//! moved since the last pair taken (the same view twice adds nothing to a calibration).
//! Pairs taken go to a stereo recording ([`facecap_capture::Recorder::stereo`]):
//! `NNNN.left.png`, `NNNN.right.png` and `manifest.csv`, which `stereo-calibrate` (`--left
//! 'DIR/*.left.png' --right 'DIR/*.right.png'`) and `stereo-annotate` (its `.left:.right`
//! naming rule) read as they are.
//!
//! Chessboard coverage: the left image is cut into a grid of cells; a cell is covered
//! when a taken board's corner falls in it. A calibration wants boards all over the image
//! (its corners most of all, where the lens distorts most).

use std::path::Path;
use std::time::Duration;

use facecap_calib::chessboard::{Chessboard, DetectorOptions, find_chessboard};
use facecap_camera::board::BoardSize;
use facecap_capture::{Recorder, StereoFrame};

use facecap_core::imageops::ImageF32;

/// How pairs are taken.
#[derive(Debug, Clone, PartialEq)]
pub struct TakeSettings {
    /// Stop after this many pairs.
    pub count: Option<usize>,
    /// Take a pair every this much source time (the first at once).
    pub interval: Option<Duration>,
    /// Take every pair offered that passes the other tests, without a key (the
    /// `--no-window` mode, and the window with `--interval`).
    pub automatic: bool,
    /// Chessboard mode: the board's inner corners.
    pub chessboard: Option<BoardSize>,
    /// Chessboard mode: the mean corner movement since the last pair taken, as a fraction
    /// of the image diagonal, below which the board has not moved.
    pub min_move: f64,
    /// Coverage grid (columns, rows).
    pub grid: (usize, usize),
}

impl Default for TakeSettings {
    fn default() -> Self {
        TakeSettings {
            count: None,
            interval: None,
            automatic: true,
            chessboard: None,
            min_move: 0.02,
            grid: (4, 3),
        }
    }
}

/// What happened to a pair offered.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Taken, under this name.
    Taken(String),
    /// Not asked for (no key, or before the interval is up).
    NotDue,
    /// Chessboard mode: the board is not whole in these views.
    NoBoard {
        /// The left view lacks it.
        left: bool,
        /// The right view lacks it.
        right: bool,
    },
    /// Chessboard mode: the board is where it was in the last pair taken.
    Still,
    /// The count is reached.
    Done,
}

/// The boards found in a pair (chessboard mode).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Boards {
    /// The left view's, if whole.
    pub left: Option<Chessboard>,
    /// The right view's, if whole.
    pub right: Option<Chessboard>,
}

/// Finds the board in both views of a pair.
pub fn detect(pair: &StereoFrame, size: BoardSize, opts: &DetectorOptions) -> Boards {
    let find = |img: &facecap_core::frame_image::FrameImage| -> Option<Chessboard> {
        let g: ImageF32 = img.to_grey();
        find_chessboard(&g, size, opts).ok()
    };
    Boards {
        left: find(&pair.left.image),
        right: find(&pair.right.image),
    }
}

/// The pairs taken so far and the recording they go to.
#[derive(Debug)]
pub struct Session {
    settings: TakeSettings,
    detector: DetectorOptions,
    out: std::path::PathBuf,
    /// Made when the first pair is taken: a run that takes none leaves no folder.
    recorder: Option<Recorder>,
    last_time: Option<Duration>,
    last_board: Option<Chessboard>,
    covered: Vec<bool>,
    size: Option<(usize, usize)>,
}

impl Session {
    /// A session writing a new stereo recording in `out`.
    pub fn new(out: &Path, settings: TakeSettings) -> anyhow::Result<Self> {
        if settings.count == Some(0) {
            anyhow::bail!("--count must be at least 1");
        }
        if !(settings.min_move.is_finite() && settings.min_move >= 0.0) {
            anyhow::bail!("the board's minimum movement must be a finite fraction of 0 or more");
        }
        let (gc, gr) = settings.grid;
        if facecap_capture::is_recording(out) {
            anyhow::bail!(
                "{}: the folder already holds a recording: choose another folder",
                out.join(facecap_capture::record::MANIFEST).display()
            );
        }
        Ok(Session {
            covered: vec![false; gc.max(1) * gr.max(1)],
            settings,
            detector: DetectorOptions::default(),
            out: out.to_path_buf(),
            recorder: None,
            last_time: None,
            last_board: None,
            size: None,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &TakeSettings {
        &self.settings
    }

    /// Pairs taken.
    pub fn taken(&self) -> usize {
        self.recorder.as_ref().map_or(0, |r| r.frames() as usize)
    }

    /// Whether the count is reached.
    pub fn done(&self) -> bool {
        self.settings.count.is_some_and(|n| self.taken() >= n)
    }

    /// The folder written.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Chessboard mode: the fraction of the left image's grid cells a taken board's
    /// corner fell in.
    pub fn coverage(&self) -> f64 {
        self.covered.iter().filter(|&&c| c).count() as f64 / self.covered.len() as f64
    }

    /// The coverage grid's cells, row by row (`true`: covered).
    pub fn covered_cells(&self) -> &[bool] {
        &self.covered
    }

    /// Finds the board in a pair with the session's detector (chessboard mode only).
    pub fn boards(&self, pair: &StereoFrame) -> Option<Boards> {
        Some(detect(pair, self.settings.chessboard?, &self.detector))
    }

    /// Offers a pair; `key`: the user asked for this one. `boards`: the pair's boards
    /// when already found (the preview finds them to draw them), else found here.
    pub fn offer(
        &mut self,
        pair: &StereoFrame,
        key: bool,
        boards: Option<&Boards>,
    ) -> anyhow::Result<Verdict> {
        if self.done() {
            return Ok(Verdict::Done);
        }
        let due = key
            || (self.settings.automatic
                && match (self.settings.interval, pair.timestamp(), self.last_time) {
                    (None, _, _) => true,
                    (Some(_), None, _) => {
                        anyhow::bail!(
                            "--interval needs timed frames (give files a rate with --fps)"
                        )
                    }
                    (Some(_), Some(_), None) => true,
                    (Some(i), Some(t), Some(last)) => t >= last + i,
                });
        if !due {
            return Ok(Verdict::NotDue);
        }
        let mut board = None;
        if self.settings.chessboard.is_some() {
            let found;
            let b = match boards {
                Some(b) => b,
                None => {
                    found = self.boards(pair).unwrap_or_default();
                    &found
                }
            };
            let (Some(l), Some(_)) = (&b.left, &b.right) else {
                return Ok(Verdict::NoBoard {
                    left: b.left.is_none(),
                    right: b.right.is_none(),
                });
            };
            let (w, h) = pair.left.image.size();
            if let Some(last) = &self.last_board {
                let moved = l
                    .corners
                    .iter()
                    .zip(&last.corners)
                    .map(|(a, b)| (a - b).norm())
                    .sum::<f64>()
                    / l.corners.len().max(1) as f64;
                let diagonal = (w as f64).hypot(h as f64);
                if !key && moved < self.settings.min_move * diagonal {
                    return Ok(Verdict::Still);
                }
            }
            board = Some(l.clone());
        }
        let name = format!("{:04}", self.taken());
        let named = |f: &facecap_capture::Frame| facecap_capture::Frame {
            name: name.clone(),
            ..f.clone()
        };
        let taken = StereoFrame {
            index: self.taken() as u64,
            left: named(&pair.left),
            right: named(&pair.right),
        };
        let recorder = match &mut self.recorder {
            Some(r) => r,
            None => self.recorder.insert(Recorder::stereo(&self.out)?),
        };
        recorder.add_pair(&taken)?;
        self.last_time = pair.timestamp().or(self.last_time);
        if let Some(b) = board {
            let (w, h) = pair.left.image.size();
            self.size = Some((w, h));
            let (gc, gr) = (self.settings.grid.0.max(1), self.settings.grid.1.max(1));
            for p in &b.corners {
                let cx = ((p.x / w as f64 * gc as f64).floor() as isize).clamp(0, gc as isize - 1);
                let cy = ((p.y / h as f64 * gr as f64).floor() as isize).clamp(0, gr as isize - 1);
                self.covered[cy as usize * gc + cx as usize] = true;
            }
            self.last_board = Some(b);
        }
        Ok(Verdict::Taken(name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use facecap_capture::Frame;
    use facecap_core::frame_image::FrameImage;

    /// A pair of flat frames at `ms` whose value is `v`.
    fn pair(index: u64, ms: u64, v: f32) -> StereoFrame {
        let f = |v: f32| {
            let mut f = Frame::new(
                FrameImage::Grey(ImageF32::from_vec(8, 6, vec![v; 48]).unwrap()),
                index,
            );
            f.timestamp = Some(Duration::from_millis(ms));
            f
        };
        StereoFrame {
            index,
            left: f(v),
            right: f(v + 1.0),
        }
    }

    #[test]
    fn pairs_are_taken_by_key_by_interval_and_up_to_the_count() {
        let d = tempfile::tempdir().unwrap();
        let settings = TakeSettings {
            count: Some(3),
            interval: Some(Duration::from_millis(500)),
            ..TakeSettings::default()
        };
        let mut s = Session::new(&d.path().join("cap"), settings).unwrap();
        let verdicts: Vec<Verdict> = (0..40)
            .map(|i| s.offer(&pair(i, i * 33, i as f32), false, None).unwrap())
            .collect();
        let taken: Vec<usize> = verdicts
            .iter()
            .enumerate()
            .filter(|(_, v)| matches!(v, Verdict::Taken(_)))
            .map(|(i, _)| i)
            .collect();
        // At 0 ms, then the first frames at or after 500 and 1000 ms after the last taken.
        assert_eq!(taken, [0, 16, 32]);
        assert_eq!(verdicts[33], Verdict::Done);
        assert!(s.done());
        let rec = facecap_capture::Recording::open(
            &d.path().join("cap"),
            facecap_core::frame_image::Channels::Grey,
        )
        .unwrap();
        let pairs: Vec<StereoFrame> = rec.pairs().map(|p| p.unwrap()).collect();
        assert_eq!(pairs.len(), 3);
        assert_eq!(pairs[1].left.name, "0001");
        assert_eq!(
            pairs[1].left.timestamp,
            Some(Duration::from_millis(16 * 33))
        );
        let FrameImage::Grey(g) = &pairs[1].right.image else {
            panic!()
        };
        assert_eq!(g.data()[0], 17.0);
        // Without automatic taking, only a key takes a pair.
        let manual = TakeSettings {
            automatic: false,
            ..TakeSettings::default()
        };
        let mut s = Session::new(&d.path().join("manual"), manual).unwrap();
        assert_eq!(
            s.offer(&pair(0, 0, 0.0), false, None).unwrap(),
            Verdict::NotDue
        );
        assert_eq!(
            s.offer(&pair(1, 33, 0.0), true, None).unwrap(),
            Verdict::Taken("0000".into())
        );
        assert!(Session::new(&d.path().join("manual"), TakeSettings::default()).is_err());
    }

    #[test]
    fn chessboard_mode_wants_the_whole_board_in_both_views_and_a_move() {
        let d = tempfile::tempdir().unwrap();
        let settings = TakeSettings {
            chessboard: Some(BoardSize::new(9, 6)),
            ..TakeSettings::default()
        };
        let mut s = Session::new(d.path(), settings).unwrap();
        // Flat frames hold no board.
        assert_eq!(
            s.offer(&pair(0, 0, 100.0), false, None).unwrap(),
            Verdict::NoBoard {
                left: true,
                right: true
            }
        );
        // Boards given (as the preview finds them): a board, then the same board again.
        let board = |dx: f64| Chessboard {
            size: BoardSize::new(9, 6),
            corners: (0..54)
                .map(|i| {
                    nalgebra::Vector2::new(
                        0.5 + dx + (i % 9) as f64 * 0.3,
                        0.5 + (i / 9) as f64 * 0.3,
                    )
                })
                .collect(),
        };
        let b = |dx: f64| Boards {
            left: Some(board(dx)),
            right: Some(board(dx)),
        };
        let half = Boards {
            left: Some(board(0.0)),
            right: None,
        };
        assert_eq!(
            s.offer(&pair(1, 33, 0.0), false, Some(&half)).unwrap(),
            Verdict::NoBoard {
                left: false,
                right: true
            }
        );
        assert_eq!(
            s.offer(&pair(2, 66, 0.0), false, Some(&b(0.0))).unwrap(),
            Verdict::Taken("0000".into())
        );
        // 0.1 px moved on an 8x6 image (diagonal 10 px): under 2% of it, still.
        assert_eq!(
            s.offer(&pair(3, 99, 0.0), false, Some(&b(0.1))).unwrap(),
            Verdict::Still
        );
        // A key takes it anyway; a real move is taken.
        assert_eq!(
            s.offer(&pair(4, 133, 0.0), true, Some(&b(0.3))).unwrap(),
            Verdict::Taken("0001".into())
        );
        assert_eq!(
            s.offer(&pair(5, 166, 0.0), false, Some(&b(1.5))).unwrap(),
            Verdict::Taken("0002".into())
        );
        // Corners at x 0.5..4.2 (+1.5) and y 0.5..2.0 of an 8x6 image: the grid's left
        // three columns (x < 6) of its top row (y < 2) and the second row's first ones.
        let covered: Vec<usize> = s
            .covered_cells()
            .iter()
            .enumerate()
            .filter(|(_, c)| **c)
            .map(|(i, _)| i)
            .collect();
        assert_eq!(covered, [0, 1, 2, 4, 5, 6]);
        assert!((s.coverage() - 0.5).abs() < 1e-12);
    }
}
