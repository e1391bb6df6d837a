//! Video files as a frame source, decoded by the `ffmpeg` command-line tool.
//!
//! [`VideoFile::open`] asks `ffprobe` for the first video stream's size, frame rate and
//! frame count, then runs `ffmpeg -i FILE -f rawvideo -pix_fmt gray|rgb24 -` and reads
//! one frame of `width × height × channels` bytes at a time from its output: whatever
//! container and codec the installed ffmpeg reads (MP4/H.264, AVI/MJPEG, MKV, ...), with
//! nothing linked into facecap. Frame `i` is named by its index in five digits (`00000`,
//! as `ffmpeg -i FILE %05d.png` would name its pictures) and timed `i / fps` from the
//! stream's average rate.
//!
//! Where ffmpeg or ffprobe is not installed, opening says so in one line (with the
//! package to install); a file ffmpeg cannot read is an error with ffmpeg's own first
//! line of complaint; a stream that ends inside a frame is an error naming the frame.
//! Dropping the source stops ffmpeg.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::Duration;

use facecap_core::frame_image::{Channels, FrameImage};

use crate::error::CaptureError;
use crate::frame::{Frame, FrameOrigin, FrameSource};

/// File name extensions taken for video files (lower case).
pub const VIDEO_EXTENSIONS: [&str; 8] = ["mp4", "m4v", "mov", "avi", "mkv", "webm", "mpg", "mpeg"];

/// Whether a path names a video file by its extension.
pub fn is_video(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| VIDEO_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// What `ffprobe` says of a file's first video stream.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoInfo {
    /// Frame width in pixels.
    pub width: usize,
    /// Frame height in pixels.
    pub height: usize,
    /// The average frame rate, when the file gives one.
    pub fps: Option<f64>,
    /// The number of frames, when the container records it.
    pub frames: Option<usize>,
}

/// The install hint for a missing tool.
fn missing(tool: &'static str) -> CaptureError {
    CaptureError::MissingTool {
        tool,
        hint: "the video source decodes through it; install ffmpeg (e.g. apt-get install ffmpeg)",
    }
}

/// Asks `ffprobe` about `path`'s first video stream.
pub fn probe(path: &Path) -> Result<VideoInfo, CaptureError> {
    if !path.is_file() {
        return Err(video_error(path, "no such file"));
    }
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=width,height,avg_frame_rate,nb_frames",
            "-of",
            "default=noprint_wrappers=1",
        ])
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => missing("ffprobe"),
            _ => video_error(path, &format!("cannot run ffprobe: {e}")),
        })?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(video_error(
            path,
            &first_line(&out.stderr, "ffprobe failed"),
        ));
    }
    let mut info = VideoInfo {
        width: 0,
        height: 0,
        fps: None,
        frames: None,
    };
    for line in text.lines() {
        let Some((k, v)) = line.split_once('=') else {
            continue;
        };
        match k.trim() {
            "width" => info.width = v.trim().parse().unwrap_or(0),
            "height" => info.height = v.trim().parse().unwrap_or(0),
            "avg_frame_rate" => info.fps = parse_rate(v.trim()),
            "nb_frames" => info.frames = v.trim().parse().ok(),
            _ => {}
        }
    }
    if info.width == 0 || info.height == 0 {
        return Err(video_error(
            path,
            "no video stream (ffprobe found no frame size)",
        ));
    }
    Ok(info)
}

/// A rate as ffprobe writes it (`25/1`, `30000/1001`, `0/0` for none).
fn parse_rate(s: &str) -> Option<f64> {
    let (n, d) = s.split_once('/').unwrap_or((s, "1"));
    let r = n.parse::<f64>().ok()? / d.parse::<f64>().ok()?;
    (r.is_finite() && r > 0.0).then_some(r)
}

fn first_line(bytes: &[u8], otherwise: &str) -> String {
    String::from_utf8_lossy(bytes)
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .unwrap_or(otherwise)
        .to_string()
}

fn video_error(path: &Path, message: &str) -> CaptureError {
    CaptureError::Video {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Writes `frames` (grey, `width × height` bytes each, one after the other) as a
/// lossless video (FFV1) at `fps` frames a second through `ffmpeg`: recorded takes and
/// test fixtures that [`VideoFile`] reads back exactly. The raw pictures are handed over
/// through a temporary file beside `path`, and ffmpeg writes a temporary video there
/// that replaces `path` only once it is complete (both removed on failure).
pub fn write_grey_video(
    path: &Path,
    width: usize,
    height: usize,
    fps: f64,
    frames: &[u8],
) -> Result<(), CaptureError> {
    if width == 0
        || height == 0
        || frames.is_empty()
        || !frames.len().is_multiple_of(width * height)
    {
        return Err(video_error(
            path,
            &format!(
                "{} bytes are not whole {width}x{height} grey frames",
                frames.len()
            ),
        ));
    }
    let fps = crate::frame::check_fps(fps)?;
    let raw = path.with_extension("raw.tmp");
    std::fs::write(&raw, frames).map_err(|e| video_error(&raw, &format!("cannot write: {e}")))?;
    // The temporary video keeps the extension: ffmpeg picks the container by it.
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let partial = path.with_file_name(format!(".part{}.{name}", std::process::id()));
    let out = Command::new("ffmpeg")
        .args([
            "-nostdin", "-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "gray",
        ])
        .args([
            "-s",
            &format!("{width}x{height}"),
            "-r",
            &fps.to_string(),
            "-i",
        ])
        .arg(&raw)
        .args(["-c:v", "ffv1"])
        .arg(&partial)
        .stdin(Stdio::null())
        .output();
    let _ = std::fs::remove_file(&raw);
    let ok = out.as_ref().is_ok_and(|o| o.status.success());
    if !ok {
        let _ = std::fs::remove_file(&partial);
    }
    let out = out.map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => missing("ffmpeg"),
        _ => video_error(path, &format!("cannot run ffmpeg: {e}")),
    })?;
    if !ok {
        return Err(video_error(path, &first_line(&out.stderr, "ffmpeg failed")));
    }
    std::fs::rename(&partial, path).map_err(|e| {
        let _ = std::fs::remove_file(&partial);
        video_error(path, &format!("cannot write: {e}"))
    })
}

/// The frames of a video file, in order (see the module documentation).
#[derive(Debug)]
pub struct VideoFile {
    path: PathBuf,
    info: VideoInfo,
    channels: Channels,
    limit: Option<usize>,
    child: Child,
    stdout: ChildStdout,
    /// ffmpeg's standard error, gathered on a thread (so that it can never fill its pipe
    /// and stall the decoder).
    stderr: Option<std::thread::JoinHandle<String>>,
    index: u64,
    done: bool,
}

impl VideoFile {
    /// Opens `path`, decoding to `channels` (grey or RGB), at most `limit` frames.
    pub fn open(
        path: &Path,
        channels: Channels,
        limit: Option<usize>,
    ) -> Result<Self, CaptureError> {
        let info = probe(path)?;
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-nostdin", "-v", "error", "-i"])
            .arg(path)
            .args(["-map", "0:v:0"]);
        if let Some(n) = limit {
            cmd.args(["-frames:v", &n.to_string()]);
        }
        cmd.args([
            "-f",
            "rawvideo",
            "-pix_fmt",
            match channels {
                Channels::Grey => "gray",
                Channels::Rgb => "rgb24",
            },
            "-",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
        let mut child = cmd.spawn().map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => missing("ffmpeg"),
            _ => video_error(path, &format!("cannot run ffmpeg: {e}")),
        })?;
        let stdout = child
            .stdout
            .take()
            .ok_or_else(|| video_error(path, "ffmpeg gave no output pipe"))?;
        let stderr = child.stderr.take().map(|mut e| {
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = e.read_to_string(&mut s);
                s
            })
        });
        Ok(VideoFile {
            path: path.to_path_buf(),
            info,
            channels,
            limit,
            child,
            stdout,
            stderr,
            index: 0,
            done: false,
        })
    }

    /// What ffprobe said of the stream.
    pub fn info(&self) -> &VideoInfo {
        &self.info
    }

    /// The end of the stream: ffmpeg's verdict (an error with its message when it
    /// failed).
    fn finish(&mut self) -> Option<Result<Frame, CaptureError>> {
        self.done = true;
        let status = self.child.wait();
        let log = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        match status {
            Ok(s) if s.success() => None,
            Ok(_) => Some(Err(video_error(
                &self.path,
                &format!(
                    "ffmpeg stopped at frame {}: {}",
                    self.index,
                    first_line(log.as_bytes(), "ffmpeg failed")
                ),
            ))),
            Err(e) => Some(Err(video_error(&self.path, &format!("ffmpeg: {e}")))),
        }
    }
}

impl Iterator for VideoFile {
    type Item = Result<Frame, CaptureError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let (w, h) = (self.info.width, self.info.height);
        let ch = match self.channels {
            Channels::Grey => 1,
            Channels::Rgb => 3,
        };
        let mut buf = vec![0u8; w * h * ch];
        let mut got = 0;
        while got < buf.len() {
            match self.stdout.read(&mut buf[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.done = true;
                    return Some(Err(video_error(
                        &self.path,
                        &format!("reading ffmpeg: {e}"),
                    )));
                }
            }
        }
        if got == 0 {
            return self.finish();
        }
        if got < buf.len() {
            let _ = self.child.kill();
            let _ = self.finish();
            return Some(Err(video_error(
                &self.path,
                &format!(
                    "frame {} ends after {got} of its {} bytes",
                    self.index,
                    buf.len()
                ),
            )));
        }
        let image = match self.channels {
            Channels::Grey => image::GrayImage::from_raw(w as u32, h as u32, buf)
                .map(image::DynamicImage::ImageLuma8),
            Channels::Rgb => image::RgbImage::from_raw(w as u32, h as u32, buf)
                .map(image::DynamicImage::ImageRgb8),
        };
        let Some(image) = image else {
            self.done = true;
            return Some(Err(video_error(&self.path, "frame buffer size")));
        };
        let index = self.index;
        self.index += 1;
        Some(Ok(Frame {
            image: FrameImage::from_dynamic(&image, self.channels),
            name: format!("{index:05}"),
            index,
            timestamp: self
                .info
                .fps
                .map(|f| Duration::from_secs_f64(index as f64 / f)),
            origin: FrameOrigin::Video(self.path.clone()),
        }))
    }
}

impl FrameSource for VideoFile {
    fn len_hint(&self) -> Option<usize> {
        let total = match (self.info.frames, self.limit) {
            (Some(n), Some(l)) => n.min(l),
            (Some(n), None) => n,
            (None, l) => l?,
        };
        Some(total.saturating_sub(self.index as usize))
    }

    fn fps(&self) -> Option<f64> {
        self.info.fps
    }
}

impl Drop for VideoFile {
    fn drop(&mut self) {
        if !self.done {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_extensions() {
        assert_eq!(parse_rate("25/1"), Some(25.0));
        assert!((parse_rate("30000/1001").unwrap() - 29.97).abs() < 0.01);
        assert_eq!(parse_rate("0/0"), None);
        assert_eq!(parse_rate("x"), None);
        assert!(is_video(Path::new("a/franck.MP4")) && is_video(Path::new("b.mkv")));
        assert!(!is_video(Path::new("frame.png")) && !is_video(Path::new("mp4")));
    }
}
