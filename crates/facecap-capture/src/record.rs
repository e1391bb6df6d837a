//! Recordings: any frame source kept in a folder, one PNG a frame plus a manifest of
//! names and times, and replayed exactly ([`Recording`]).
//!
//! ```text
//! DIR/manifest.csv    index,name,timestamp_us,file
//! DIR/000000.png      (8-bit grey or RGB, as the frames were)
//! ```
//!
//! A stereo recording keeps `NAME.left.png` and `NAME.right.png` side by side (face-synth's
//! layout, which `stereo-annotate` pairs by its `.left:.right` naming rule and
//! `stereo-calibrate` reads as `--left 'DIR/*.left.png' --right 'DIR/*.right.png'`) with
//! `index,name,left_timestamp_us,right_timestamp_us,left_file,right_file`.
//!
//! Times are whole microseconds, so a replay gives the recorded times exactly; camera
//! frames are 8-bit, so their pixels replay exactly too. Each PNG is written (to a
//! temporary name, then renamed) before its manifest row, and each row is written whole,
//! so a recording that is interrupted holds exactly the frames of its rows.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use facecap_core::formats::csv_field;
use facecap_core::frame_image::{Channels, FrameImage};

use crate::error::CaptureError;
use crate::frame::{Frame, FrameOrigin, FrameSource};
use crate::stereo::StereoFrame;

/// The manifest's file name.
pub const MANIFEST: &str = "manifest.csv";
const MONO_HEADER: &str = "index,name,timestamp_us,file";
const STEREO_HEADER: &str = "index,name,left_timestamp_us,right_timestamp_us,left_file,right_file";

/// Writes frames to a recording folder.
#[derive(Debug)]
pub struct Recorder {
    dir: PathBuf,
    manifest: std::fs::File,
    stereo: bool,
    frames: u64,
}

fn io_err(path: &Path, e: std::io::Error) -> CaptureError {
    CaptureError::Manifest {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn png_bytes(image: &FrameImage) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let mut out = Vec::new();
    let enc = PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive);
    let (w, h) = image.size();
    let r = match image {
        FrameImage::Grey(g) => enc.write_image(
            g.to_gray().as_raw(),
            w as u32,
            h as u32,
            image::ExtendedColorType::L8,
        ),
        FrameImage::Rgb(_) => enc.write_image(
            image.to_rgb8().as_raw(),
            w as u32,
            h as u32,
            image::ExtendedColorType::Rgb8,
        ),
    };
    r.map_err(|e| e.to_string())?;
    Ok(out)
}

fn micros(t: Option<Duration>) -> String {
    t.map_or(String::new(), |t| t.as_micros().to_string())
}

impl Recorder {
    fn create(dir: &Path, stereo: bool) -> Result<Self, CaptureError> {
        let manifest_path = dir.join(MANIFEST);
        if manifest_path.exists() {
            return Err(CaptureError::Manifest {
                path: manifest_path,
                message: "the folder already holds a recording: choose another folder".into(),
            });
        }
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
        let mut manifest = std::fs::OpenOptions::new()
            .create_new(true)
            .append(true)
            .open(&manifest_path)
            .map_err(|e| io_err(&manifest_path, e))?;
        let header = if stereo { STEREO_HEADER } else { MONO_HEADER };
        manifest
            .write_all(format!("{header}\n").as_bytes())
            .map_err(|e| io_err(&manifest_path, e))?;
        Ok(Recorder {
            dir: dir.to_path_buf(),
            manifest,
            stereo,
            frames: 0,
        })
    }

    /// A new recording of single frames in `dir` (created; refused if it holds one).
    pub fn mono(dir: &Path) -> Result<Self, CaptureError> {
        Self::create(dir, false)
    }

    /// A new recording of stereo pairs in `dir` (`NAME.left.png`, `NAME.right.png`).
    pub fn stereo(dir: &Path) -> Result<Self, CaptureError> {
        Self::create(dir, true)
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Frames (or pairs) written.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    fn write_png(&self, rel: &str, image: &FrameImage) -> Result<(), CaptureError> {
        let path = self.dir.join(rel);
        let bytes = png_bytes(image).map_err(|message| CaptureError::Manifest {
            path: path.clone(),
            message,
        })?;
        facecap_core::fsutil::write_atomic_unsynced(&path, &bytes).map_err(|e| io_err(&path, e))
    }

    fn row(&mut self, row: String) -> Result<(), CaptureError> {
        let path = self.dir.join(MANIFEST);
        self.manifest
            .write_all(row.as_bytes())
            .map_err(|e| io_err(&path, e))?;
        self.frames += 1;
        Ok(())
    }

    fn file_name(name: &str, ext: &str) -> Result<String, CaptureError> {
        if name.is_empty() || name.contains(['/', '\\', '\n', '\r']) || name.starts_with('.') {
            return Err(CaptureError::Video {
                path: PathBuf::from(name),
                message: "a frame name that cannot be a file name".into(),
            });
        }
        Ok(format!("{name}.{ext}"))
    }

    /// Adds a frame.
    pub fn add(&mut self, frame: &Frame) -> Result<(), CaptureError> {
        if self.stereo {
            return Err(CaptureError::NoFrames);
        }
        let file = Self::file_name(&frame.name, "png")?;
        self.write_png(&file, &frame.image)?;
        self.row(format!(
            "{},{},{},{}\n",
            frame.index,
            csv_field(&frame.name),
            micros(frame.timestamp),
            csv_field(&file)
        ))
    }

    /// Adds a stereo pair (named by its left frame).
    pub fn add_pair(&mut self, pair: &StereoFrame) -> Result<(), CaptureError> {
        if !self.stereo {
            return Err(CaptureError::NoFrames);
        }
        let l = Self::file_name(&pair.left.name, "left.png")?;
        let r = Self::file_name(&pair.left.name, "right.png")?;
        self.write_png(&l, &pair.left.image)?;
        self.write_png(&r, &pair.right.image)?;
        self.row(format!(
            "{},{},{},{},{},{}\n",
            pair.index,
            csv_field(&pair.left.name),
            micros(pair.left.timestamp),
            micros(pair.right.timestamp),
            csv_field(&l),
            csv_field(&r)
        ))
    }
}

/// Splits one CSV line (fields in double quotes may hold commas and doubled quotes).
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut field)),
            (c, _) => field.push(c),
        }
    }
    out.push(field);
    out
}

#[derive(Debug, Clone)]
struct Row {
    index: u64,
    name: String,
    times: [Option<Duration>; 2],
    files: [PathBuf; 2],
}

/// A recording folder as a frame source (its frames at their recorded times), or, for a
/// stereo recording, as pairs ([`Recording::pairs`]).
#[derive(Debug, Clone)]
pub struct Recording {
    dir: PathBuf,
    rows: std::collections::VecDeque<Row>,
    stereo: bool,
    channels: Channels,
}

/// Whether `dir` is a recording (holds a manifest).
pub fn is_recording(dir: &Path) -> bool {
    dir.join(MANIFEST).is_file()
}

impl Recording {
    /// Reads `dir`'s manifest. Errors name the manifest's line.
    pub fn open(dir: &Path, channels: Channels) -> Result<Self, CaptureError> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| io_err(&path, e))?;
        let bad = |line: usize, message: String| CaptureError::Manifest {
            path: path.clone(),
            message: format!("line {line}: {message}"),
        };
        let mut lines = text.lines();
        let header = lines.next().unwrap_or_default();
        let stereo = match header {
            MONO_HEADER => false,
            STEREO_HEADER => true,
            _ => {
                return Err(bad(
                    1,
                    format!("header must be '{MONO_HEADER}' or '{STEREO_HEADER}'"),
                ));
            }
        };
        let mut rows = std::collections::VecDeque::new();
        for (i, line) in lines.enumerate() {
            let n = i + 2;
            if line.is_empty() {
                continue;
            }
            let f = split_csv(line);
            let want = if stereo { 6 } else { 4 };
            if f.len() != want {
                return Err(bad(n, format!("{} fields, the header has {want}", f.len())));
            }
            let index = f[0]
                .parse::<u64>()
                .map_err(|_| bad(n, format!("index '{}' is not a whole number", f[0])))?;
            let time = |s: &str| -> Result<Option<Duration>, CaptureError> {
                if s.is_empty() {
                    return Ok(None);
                }
                s.parse::<u64>()
                    .map(|us| Some(Duration::from_micros(us)))
                    .map_err(|_| {
                        bad(
                            n,
                            format!("time '{s}' is not a whole number of microseconds"),
                        )
                    })
            };
            let file = |s: &str| -> Result<PathBuf, CaptureError> {
                let p = Path::new(s);
                if s.is_empty() || p.is_absolute() || s.split('/').any(|c| c == "..") {
                    return Err(bad(
                        n,
                        format!("file '{s}' must be a path inside the recording"),
                    ));
                }
                Ok(dir.join(p))
            };
            let row = if stereo {
                Row {
                    index,
                    name: f[1].clone(),
                    times: [time(&f[2])?, time(&f[3])?],
                    files: [file(&f[4])?, file(&f[5])?],
                }
            } else {
                let t = time(&f[2])?;
                let p = file(&f[3])?;
                Row {
                    index,
                    name: f[1].clone(),
                    times: [t, t],
                    files: [p.clone(), p],
                }
            };
            rows.push_back(row);
        }
        Ok(Recording {
            dir: dir.to_path_buf(),
            rows,
            stereo,
            channels,
        })
    }

    /// Whether it holds stereo pairs.
    pub fn is_stereo(&self) -> bool {
        self.stereo
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn load(&self, row: &Row, side: usize) -> Result<Frame, CaptureError> {
        let path = &row.files[side];
        Ok(Frame {
            image: FrameImage::load(path, self.channels)?,
            name: row.name.clone(),
            index: row.index,
            timestamp: row.times[side],
            origin: FrameOrigin::File(path.clone()),
        })
    }

    /// The pairs of a stereo recording (a mono recording: each frame as both sides).
    pub fn pairs(self) -> RecordedPairs {
        RecordedPairs { rec: self }
    }
}

impl Iterator for Recording {
    type Item = Result<Frame, CaptureError>;
    /// The frames (a stereo recording: its left frames).
    fn next(&mut self) -> Option<Self::Item> {
        let row = self.rows.pop_front()?;
        Some(self.load(&row, 0))
    }
}

impl FrameSource for Recording {
    fn len_hint(&self) -> Option<usize> {
        Some(self.rows.len())
    }
    fn fps(&self) -> Option<f64> {
        // The recorded frames' mean rate.
        let first = self.rows.front()?.times[0]?;
        let last = self.rows.back()?.times[0]?;
        let n = self.rows.len();
        (n > 1 && last > first).then(|| (n - 1) as f64 / (last - first).as_secs_f64())
    }
}

/// A stereo recording's pairs.
#[derive(Debug, Clone)]
pub struct RecordedPairs {
    rec: Recording,
}

impl Iterator for RecordedPairs {
    type Item = Result<StereoFrame, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        let row = self.rec.rows.pop_front()?;
        Some(StereoFrame::of(
            row.index,
            self.rec.load(&row, 0),
            self.rec.load(&row, 1),
        ))
    }
}

impl crate::stereo::StereoSource for RecordedPairs {
    fn len_hint(&self) -> Option<usize> {
        Some(self.rec.rows.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use facecap_core::imageops::ImageF32;

    fn frame(i: u64, us: u64) -> Frame {
        let data: Vec<f32> = (0..12).map(|k| ((k * 20 + i * 7) % 256) as f32).collect();
        let mut f = Frame::new(FrameImage::Grey(ImageF32::from_vec(4, 3, data).unwrap()), i);
        f.timestamp = Some(Duration::from_micros(us));
        f
    }

    #[test]
    fn a_recording_replays_its_frames_and_times_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let rec_dir = dir.path().join("take");
        let mut r = Recorder::mono(&rec_dir).unwrap();
        let frames: Vec<Frame> = (0..5).map(|i| frame(i, 1_000_000 + i * 33_367)).collect();
        for f in &frames {
            r.add(f).unwrap();
        }
        assert_eq!(r.frames(), 5);
        // A second recording into the same folder is refused.
        let e = Recorder::mono(&rec_dir)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("already holds a recording"), "{e}");
        assert!(is_recording(&rec_dir));
        let replay = Recording::open(&rec_dir, Channels::Grey).unwrap();
        assert!((replay.fps().unwrap() - 1e6 / 33_367.0).abs() < 1e-9);
        let back: Vec<Frame> = replay.map(|f| f.unwrap()).collect();
        assert_eq!(back.len(), 5);
        for (a, b) in frames.iter().zip(&back) {
            assert_eq!(
                (a.image.clone(), &a.name, a.index, a.timestamp),
                (b.image.clone(), &b.name, b.index, b.timestamp)
            );
        }
    }

    #[test]
    fn a_stereo_recording_keeps_left_and_right_images_and_both_times() {
        let dir = tempfile::tempdir().unwrap();
        let mut r = Recorder::stereo(dir.path()).unwrap();
        let pair = StereoFrame {
            index: 0,
            left: frame(0, 10),
            right: frame(9, 4_010),
        };
        r.add_pair(&pair).unwrap();
        assert!(r.add(&pair.left).is_err());
        // Named as face-synth names its pairs (stereo-annotate's `.left:.right` rule).
        let left = dir.path().join("000000.left.png");
        assert!(left.is_file());
        assert_eq!(
            crate::stereo::find_right_file(&left, &crate::stereo::NamingRule::defaults()).ok(),
            Some(dir.path().join("000000.right.png"))
        );
        let rec = Recording::open(dir.path(), Channels::Grey).unwrap();
        assert!(rec.is_stereo());
        let back: Vec<StereoFrame> = rec.pairs().map(|p| p.unwrap()).collect();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].left.image, pair.left.image);
        assert_eq!(back[0].right.image, pair.right.image);
        assert_eq!(back[0].skew(), Some(Duration::from_micros(4_000)));
    }

    #[test]
    fn an_interrupted_recording_replays_its_complete_rows_and_bad_manifests_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let mut r = Recorder::mono(dir.path()).unwrap();
        r.add(&frame(0, 0)).unwrap();
        r.add(&frame(1, 33_000)).unwrap();
        drop(r);
        // A PNG written after the last row (the process killed before its row) is not
        // replayed.
        std::fs::copy(dir.path().join("000001.png"), dir.path().join("000002.png")).unwrap();
        assert_eq!(
            Recording::open(dir.path(), Channels::Grey).unwrap().count(),
            2
        );
        let m = dir.path().join(MANIFEST);
        let cases = [
            ("index,name\n", "line 1: header must be"),
            (
                "index,name,timestamp_us,file\n0,a,12\n",
                "line 2: 3 fields, the header has 4",
            ),
            (
                "index,name,timestamp_us,file\nx,a,12,a.png\n",
                "line 2: index 'x' is not a whole number",
            ),
            (
                "index,name,timestamp_us,file\n0,a,1.5,a.png\n",
                "line 2: time '1.5' is not a whole number of microseconds",
            ),
            (
                "index,name,timestamp_us,file\n0,a,1,../a.png\n",
                "line 2: file '../a.png' must be a path inside the recording",
            ),
        ];
        for (text, want) in cases {
            std::fs::write(&m, text).unwrap();
            let e = Recording::open(dir.path(), Channels::Grey)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(
                e.contains(want) && e.contains("manifest.csv"),
                "{text:?}: {e}"
            );
        }
        // A row whose file is missing: that frame's error names the file.
        std::fs::write(&m, "index,name,timestamp_us,file\n0,\"a,b\",1,gone.png\n").unwrap();
        let mut rec = Recording::open(dir.path(), Channels::Grey).unwrap();
        let e = rec
            .next()
            .and_then(|r| r.err())
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("gone.png"), "{e}");
    }

    #[test]
    fn csv_fields_with_quotes_split_back() {
        assert_eq!(
            split_csv(r#"1,"a,b","say ""hi""",x"#),
            ["1", "a,b", r#"say "hi""#, "x"]
        );
    }
}
