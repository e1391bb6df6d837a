//! The landmark stream: one line per tracked frame, written by `aam-track --stdout` and
//! read by `puppet-render --stdin`, line by line as frames arrive.
//!
//! ```text
//! # facecap stream v5: frame<TAB>name<TAB>status<TAB>error<TAB>n<TAB>x y z ...<TAB>why<TAB>time
//! #% points 73
//! #% scheme imm-73
//! #% size 640x480
//! #% fps 25
//! frame<TAB>00000<TAB>converged<TAB>0.8024<TAB>73<TAB>0.3805 0.4119 2.1 ...<TAB>-<TAB>0
//! frame<TAB>00001<TAB>converged<TAB>0.7931<TAB>73<TAB>0.3807 0.4118 2.1 ...<TAB>-<TAB>0.04
//! ```
//!
//! * Lines starting with `#` are comments, except `#% KEY VALUE` header lines: `points
//!   N` (every frame then has N points), `scheme NAME` (the landmark scheme), `size WxH`
//!   (the frame size the relative coordinates refer to; repeated before a frame whose
//!   size differs from the one before), `fps F` (the frame rate of the input, when the
//!   tracker was told it; optional). Unknown keys are an error, so a reader never
//!   silently misreads a newer stream.
//! * A frame line has tab-separated fields: the word `frame`, the frame name (no
//!   whitespace), the status word, the fit error, the point count `n`, `3n` numbers (x
//!   and y relative to the frame size, z in the same pixel scale as x), and why the
//!   frame is lost (`-` for a found frame), and the frame's time in seconds since the
//!   source's first frame (`-` when the source has no clock: image files without a
//!   rate). Every number must be finite; times are non-negative and never go back.
//! * Versions: v1 lines lack the `why` field; v2 streams have no `#%` lines (the frame
//!   size is then unknown to the reader); v3 has no `fps`; v4 lines lack the time. All
//!   are still read.

use std::io::{BufRead, Write};

use nalgebra::Vector3;

use crate::shape::{Coordinates, PointInfo, Shape3};

/// The first line of a stream.
pub const HEADER: &str = "# facecap stream v5: frame<TAB>name<TAB>status<TAB>error<TAB>n<TAB>x y z ...<TAB>why (- or the reason a frame is lost)<TAB>time (seconds, or -)";

/// What is wrong with a stream line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("stream line {line}: {message}")]
pub struct StreamError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// One frame of a stream.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamFrame {
    /// Frame name.
    pub name: String,
    /// Status word (`converged`, `max-iterations`, `lost`, ...).
    pub status: String,
    /// Why the frame is lost (`None` for found frames and v1 lines).
    pub reason: Option<String>,
    /// Fit error.
    pub error: f64,
    /// The shape (relative x, y; z in pixel scale), one closed path.
    pub shape: Shape3,
    /// The frame size the coordinates refer to (`None` in v1 and v2 streams).
    pub size: Option<(u32, u32)>,
    /// Seconds since the source's first frame, when the source has a clock (`None` in
    /// streams before v5).
    pub time: Option<f64>,
}

/// Writes a stream: the header, then one line a frame (flushed, for live readers).
#[derive(Debug)]
pub struct StreamWriter<W: Write> {
    out: W,
    points: usize,
    size: Option<(u32, u32)>,
    time: Option<f64>,
}

impl<W: Write> StreamWriter<W> {
    /// Writes the header (with the point count and, if known, the scheme).
    pub fn new(mut out: W, points: usize, scheme: Option<&str>) -> std::io::Result<Self> {
        writeln!(out, "{HEADER}")?;
        writeln!(out, "#% points {points}")?;
        if let Some(s) = scheme {
            let clean: String = s.split_whitespace().collect::<Vec<_>>().join("_");
            if !clean.is_empty() {
                writeln!(out, "#% scheme {clean}")?;
            }
        }
        out.flush()?;
        Ok(StreamWriter {
            out,
            points,
            size: None,
            time: None,
        })
    }

    /// Writes the `#% fps` header line: the input's frame rate (positive and finite).
    pub fn fps(&mut self, fps: f64) -> std::io::Result<()> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("frame rate {fps}: must be positive"),
            ));
        }
        writeln!(self.out, "#% fps {fps}")?;
        self.out.flush()
    }

    /// Writes one frame of a `width` x `height` image (a frame that carries a size must
    /// carry this one). The shape must be relative, finite and have the header's point
    /// count; a name's whitespace becomes `_`. Nothing is written for a refused frame.
    pub fn frame(&mut self, frame: &StreamFrame, width: u32, height: u32) -> std::io::Result<()> {
        let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
        if frame.shape.coordinates != Coordinates::Relative {
            return Err(bad("stream lines hold relative coordinates".into()));
        }
        if frame.shape.len() != self.points {
            return Err(bad(format!(
                "frame {}: {} points where the header says {}",
                frame.name,
                frame.shape.len(),
                self.points
            )));
        }
        if frame.size.is_some_and(|s| s != (width, height)) || width == 0 || height == 0 {
            return Err(bad(format!(
                "frame {}: size {width}x{height} (the frame says {:?})",
                frame.name, frame.size
            )));
        }
        if let (Some(t), Some(before)) = (frame.time, self.time)
            && t < before
        {
            return Err(bad(format!(
                "frame {}: time {t} s is before the previous frame's {before} s",
                frame.name
            )));
        }
        let text = line(frame).map_err(bad)?;
        if frame.time.is_some() {
            self.time = frame.time;
        }
        if self.size != Some((width, height)) {
            writeln!(self.out, "#% size {width}x{height}")?;
            self.size = Some((width, height));
        }
        writeln!(self.out, "{text}")?;
        self.out.flush()
    }
}

/// A frame as a line (no newline; no size), or why the writer refuses it.
fn line(frame: &StreamFrame) -> Result<String, String> {
    let clean = |s: &str| -> String {
        s.chars()
            .map(|c| if c.is_whitespace() { '_' } else { c })
            .collect()
    };
    if let Some(r) = frame.reason.as_deref()
        && (r.trim().is_empty() || r.trim() == "-")
    {
        return Err(format!(
            "frame {}: why {r:?} (give None for a found frame)",
            frame.name
        ));
    }
    if let Some(t) = frame.time
        && !(t.is_finite() && t >= 0.0)
    {
        return Err(format!(
            "frame {}: time {t} must be finite and not negative",
            frame.name
        ));
    }
    let mut nums = Vec::with_capacity(3 * frame.shape.len());
    for p in &frame.shape.points {
        for v in [p.x, p.y, p.z] {
            if !v.is_finite() {
                return Err(format!("frame {}: a coordinate is not finite", frame.name));
            }
            nums.push(format!("{v}"));
        }
    }
    Ok(format!(
        "frame\t{}\t{}\t{}\t{}\t{}\t{}\t{}",
        clean(&frame.name),
        clean(&frame.status),
        frame.error,
        frame.shape.len(),
        nums.join(" "),
        frame.reason.as_deref().map_or("-".to_string(), clean),
        frame.time.map_or("-".to_string(), |t| format!("{t}"))
    ))
}

/// Reads a stream line by line: each item a frame or the first error (then it stops).
#[derive(Debug)]
pub struct StreamReader<R: BufRead> {
    input: R,
    line_no: usize,
    points: Option<usize>,
    scheme: Option<String>,
    size: Option<(u32, u32)>,
    fps: Option<f64>,
    /// The first and the last frame time read, and the timed frames between them.
    times: Option<(f64, f64, usize)>,
    done: bool,
    buf: String,
}

impl<R: BufRead> StreamReader<R> {
    /// A reader of `input`.
    pub fn new(input: R) -> Self {
        StreamReader {
            input,
            line_no: 0,
            points: None,
            scheme: None,
            size: None,
            fps: None,
            times: None,
            done: false,
            buf: String::new(),
        }
    }

    /// The scheme the header named, once read.
    pub fn scheme(&self) -> Option<&str> {
        self.scheme.as_deref()
    }

    /// The point count the header named, once read.
    pub fn points(&self) -> Option<usize> {
        self.points
    }

    /// The frame rate the header named, once read.
    pub fn fps(&self) -> Option<f64> {
        self.fps
    }

    /// The mean frame rate of the timed frames read so far (frames after the first over
    /// the time from the first to the last); `None` before two timed frames that are
    /// apart in time.
    pub fn timed_rate(&self) -> Option<f64> {
        let (first, last, n) = self.times?;
        (n > 1 && last > first).then(|| (n - 1) as f64 / (last - first))
    }

    fn header(&mut self, rest: &str) -> Result<(), StreamError> {
        let err = |m: String| StreamError {
            line: self.line_no,
            message: m,
        };
        let (key, value) = rest.trim().split_once(' ').unwrap_or((rest.trim(), ""));
        let value = value.trim();
        match key {
            "points" => {
                let n: usize = value
                    .parse()
                    .map_err(|_| err(format!("points: '{value}' is not a count")))?;
                self.points = Some(n);
            }
            "scheme" if !value.is_empty() => self.scheme = Some(value.to_string()),
            "size" => {
                let (w, h) = value
                    .split_once('x')
                    .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
                    .filter(|&(w, h)| w > 0 && h > 0)
                    .ok_or_else(|| err(format!("size: '{value}' is not WxH")))?;
                self.size = Some((w, h));
            }
            "fps" => {
                let f: f64 = value
                    .parse()
                    .ok()
                    .filter(|f: &f64| f.is_finite() && *f > 0.0)
                    .ok_or_else(|| err(format!("fps: '{value}' is not a positive rate")))?;
                self.fps = Some(f);
            }
            _ => return Err(err(format!("unknown header line '#% {}'", rest.trim()))),
        }
        Ok(())
    }
}

impl<R: BufRead> Iterator for StreamReader<R> {
    type Item = Result<StreamFrame, StreamError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            self.buf.clear();
            self.line_no += 1;
            match self.input.read_line(&mut self.buf) {
                Ok(0) => {
                    self.done = true;
                    return None;
                }
                Ok(_) => {}
                Err(e) => {
                    self.done = true;
                    return Some(Err(StreamError {
                        line: self.line_no,
                        message: format!("cannot read: {e}"),
                    }));
                }
            }
            let text = std::mem::take(&mut self.buf);
            let t = text.trim_end_matches(['\r', '\n']);
            let r = if let Some(rest) = t.strip_prefix("#%") {
                self.header(rest).map(|()| None)
            } else {
                parse_line(t, self.line_no).map(|f| {
                    f.map(|mut f| {
                        f.size = self.size;
                        f
                    })
                })
            };
            self.buf = text;
            match r {
                Ok(None) => continue,
                Ok(Some(f)) => {
                    if let Some(n) = self.points.filter(|&n| n != f.shape.len()) {
                        self.done = true;
                        return Some(Err(StreamError {
                            line: self.line_no,
                            message: format!("{} points where the header says {n}", f.shape.len()),
                        }));
                    }
                    if let Some(t) = f.time {
                        match self.times {
                            Some((_, last, _)) if t < last => {
                                self.done = true;
                                return Some(Err(StreamError {
                                    line: self.line_no,
                                    message: format!(
                                        "time {t} s is before the previous frame's {last} s"
                                    ),
                                }));
                            }
                            Some((first, _, n)) => self.times = Some((first, t, n + 1)),
                            None => self.times = Some((t, t, 1)),
                        }
                    }
                    return Some(Ok(f));
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
        None
    }
}

/// Parses one frame line (no size); `Ok(None)` for comments and blank lines.
pub fn parse_line(line: &str, line_no: usize) -> Result<Option<StreamFrame>, StreamError> {
    let t = line.trim_end_matches(['\r', '\n']);
    if t.trim().is_empty() || t.starts_with('#') {
        return Ok(None);
    }
    let err = |what: &str| StreamError {
        line: line_no,
        message: what.to_string(),
    };
    let f: Vec<&str> = t.split('\t').collect();
    if !(6..=8).contains(&f.len()) || f[0] != "frame" {
        return Err(err(
            "expected 'frame', name, status, error, point count, coordinates, why (version 2) and time (version 5), tab-separated",
        ));
    }
    let time = match f.get(7).map(|w| w.trim()) {
        None | Some("-") => None,
        Some(w) => Some(
            w.parse::<f64>()
                .ok()
                .filter(|t| t.is_finite() && *t >= 0.0)
                .ok_or_else(|| err("time is not a finite non-negative number of seconds"))?,
        ),
    };
    let reason = match f.get(6).map(|w| w.trim()) {
        None | Some("-") => None,
        Some("") => return Err(err("empty 'why' field (use - for a found frame)")),
        Some(w) => Some(w.to_string()),
    };
    // The fit error is informational: any number, inf and NaN included.
    let error: f64 = f[3].parse().map_err(|_| err("error is not a number"))?;
    let n: usize = f[4]
        .parse()
        .map_err(|_| err("point count is not an integer"))?;
    let v: Vec<f64> = f[5]
        .split_whitespace()
        .map(|x| x.parse::<f64>())
        .collect::<Result<_, _>>()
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
        reason,
        error,
        shape,
        size: None,
        time,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(name: &str, status: &str, reason: Option<&str>, error: f64) -> StreamFrame {
        StreamFrame {
            name: name.into(),
            status: status.into(),
            reason: reason.map(str::to_string),
            error,
            shape: Shape3::from_points(
                vec![
                    Vector3::new(0.25, 0.5, 3.0),
                    Vector3::new(0.75, 0.125, -1.5),
                ],
                Coordinates::Relative,
            ),
            size: None,
            time: None,
        }
    }

    #[test]
    fn write_then_read_gives_the_frames_back_with_their_sizes() {
        let mut buf = Vec::new();
        {
            let mut w = StreamWriter::new(&mut buf, 2, Some("facecap-sparse")).unwrap();
            w.fps(29.97).unwrap();
            assert!(w.fps(0.0).is_err() && w.fps(f64::NAN).is_err());
            w.frame(&frame("frame 01", "converged", None, 0.0125), 640, 480)
                .unwrap();
            w.frame(&frame("b", "lost", Some("no-face"), 0.5), 640, 480)
                .unwrap();
            w.frame(&frame("c", "converged", None, 0.25), 320, 240)
                .unwrap();
        }
        let text = String::from_utf8(buf).unwrap();
        // The size is written once, and again where it changes.
        assert_eq!(text.matches("#% size").count(), 2, "{text}");
        let mut r = StreamReader::new(text.as_bytes());
        let f: Vec<StreamFrame> = r.by_ref().collect::<Result<_, _>>().unwrap();
        assert_eq!(r.scheme(), Some("facecap-sparse"));
        assert_eq!(r.points(), Some(2));
        assert_eq!(r.fps(), Some(29.97));
        assert_eq!(f.len(), 3);
        assert_eq!(f[0].name, "frame_01");
        assert_eq!((f[0].status.as_str(), f[0].error), ("converged", 0.0125));
        assert_eq!(f[0].shape.points, frame("x", "", None, 0.0).shape.points);
        assert_eq!(f[1].reason.as_deref(), Some("no-face"));
        assert_eq!(f[1].size, Some((640, 480)));
        assert_eq!(f[2].size, Some((320, 240)));
    }

    #[test]
    fn older_versions_are_read() {
        let v2 = "# facecap aam-track stream v2: ...\nframe\ta\tlost\t0.5\t1\t0.5 0.5 1\tno-face\n";
        let f: Vec<_> = StreamReader::new(v2.as_bytes())
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!((f[0].reason.as_deref(), f[0].size), (Some("no-face"), None));
        let v1 = "frame\ta\tconverged\t0.5\t1\t0.5 0.5 1\n";
        let f = parse_line(v1, 1).unwrap().unwrap();
        assert_eq!((f.status.as_str(), f.reason), ("converged", None));
    }

    #[test]
    fn bad_lines_name_their_line_and_stop_the_reader() {
        let cases = [
            (
                "frame\ta\tlost\t0.1\t2\t1 2 3\n",
                "2: 3 coordinates for 2 points",
            ),
            (
                "frame\ta\tlost\tbig\t1\t1 2 3\n",
                "2: error is not a number",
            ),
            (
                "frame\ta\tlost\t0.1\t1\t1 inf 3\n",
                "2: a coordinate is not finite",
            ),
            (
                "frame\ta\tlost\t0.1\t3\t1 2 3 4 5 6 7 8 9\n",
                "2: 3 points where the header says 1",
            ),
            ("#% size 0x480\n", "2: size: '0x480' is not WxH"),
            ("#% colour red\n", "2: unknown header line"),
            ("#% fps -3\n", "2: fps: '-3' is not a positive rate"),
            ("#% fps inf\n", "2: fps: 'inf' is not a positive rate"),
            ("frame a lost 0.1 1 1 2 3\n", "2: expected 'frame'"),
        ];
        for (bad, want) in cases {
            let text = format!("#% points 1\n{bad}frame\tz\tconverged\t0\t1\t0 0 0\n");
            let mut r = StreamReader::new(text.as_bytes());
            let e = r.next().unwrap().unwrap_err();
            assert!(e.to_string().contains(want), "{bad:?}: {e}");
            assert!(r.next().is_none(), "the reader stops at an error");
        }
        // The writer refuses what the reader would refuse.
        let mut f = frame("a", "converged", None, 0.1);
        f.shape.points[0].x = f64::NAN;
        let mut w = StreamWriter::new(Vec::new(), 2, Some("  ")).unwrap();
        assert!(w.frame(&f, 640, 480).is_err());
        assert!(
            w.frame(&frame("a", "lost", Some(""), 0.1), 640, 480)
                .is_err()
        );
        let mut three = frame("a", "converged", None, 0.1);
        three.shape.points.push(Vector3::new(0.0, 0.0, 0.0));
        assert!(w.frame(&three, 640, 480).is_err());
        let mut sized = frame("a", "converged", None, 0.1);
        sized.size = Some((320, 240));
        assert!(w.frame(&sized, 640, 480).is_err());
        // Nothing was written for the refused frames, not even a size line; a
        // non-finite fit error is fine; an all-blank scheme is left out.
        w.frame(&frame("b", "converged", None, f64::INFINITY), 640, 480)
            .unwrap();
        let text = String::from_utf8(w.out).unwrap();
        assert!(!text.contains("#% scheme"), "{text}");
        assert_eq!(text.matches("#% size").count(), 1, "{text}");
        let f: Vec<_> = StreamReader::new(text.as_bytes())
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!((f.len(), f[0].error), (1, f64::INFINITY));
    }

    #[test]
    fn frame_times_round_trip_and_never_go_back() {
        let mut buf = Vec::new();
        {
            let mut w = StreamWriter::new(&mut buf, 2, None).unwrap();
            for (k, t) in [0.0, 0.04, 0.08, 0.2].iter().enumerate() {
                let mut f = frame(&format!("f{k}"), "converged", None, 0.1);
                f.time = Some(*t);
                w.frame(&f, 640, 480).unwrap();
            }
            let mut back = frame("late", "converged", None, 0.1);
            back.time = Some(0.1);
            let e = w.frame(&back, 640, 480).unwrap_err();
            assert!(e.to_string().contains("before the previous"), "{e}");
            for bad in [-0.5, f64::NAN, f64::INFINITY] {
                back.time = Some(bad);
                assert!(w.frame(&back, 640, 480).is_err(), "{bad}");
            }
            // An untimed frame is written with '-'.
            w.frame(&frame("untimed", "lost", Some("no-face"), 0.1), 640, 480)
                .unwrap();
        }
        let text = String::from_utf8(buf).unwrap();
        assert!(text.starts_with("# facecap stream v5"), "{text}");
        let mut r = StreamReader::new(text.as_bytes());
        let f: Vec<StreamFrame> = r.by_ref().collect::<Result<_, _>>().unwrap();
        let times: Vec<Option<f64>> = f.iter().map(|f| f.time).collect();
        assert_eq!(
            times,
            [Some(0.0), Some(0.04), Some(0.08), Some(0.2), None],
            "{text}"
        );
        assert_eq!(f[4].reason.as_deref(), Some("no-face"));
        // Three frame intervals in 0.2 s.
        assert!((r.timed_rate().unwrap() - 15.0).abs() < 1e-9);
        assert_eq!(r.fps(), None);
        // A v4 line (no time) is still read; a time that goes back or is not a number
        // stops the reader at its line.
        let v4 = "frame\ta\tconverged\t0.5\t1\t0.5 0.5 1\t-\n";
        assert_eq!(parse_line(v4, 1).unwrap().unwrap().time, None);
        for (bad, want) in [
            (
                "0.5\nframe\tb\tconverged\t0\t1\t0 0 0\t-\t0.25",
                "3: time 0.25 s is before",
            ),
            ("-1", "2: time is not a finite"),
            ("soon", "2: time is not a finite"),
        ] {
            let text = format!("#% points 1\nframe\ta\tconverged\t0\t1\t0 0 0\t-\t{bad}\n");
            let e = StreamReader::new(text.as_bytes())
                .find_map(Result::err)
                .unwrap();
            assert!(e.to_string().contains(want), "{bad:?}: {e}");
        }
    }
}
