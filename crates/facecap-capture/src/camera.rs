//! Cameras as frame sources.
//!
//! Everything about a camera that is not an `ioctl` lives here and is tested against
//! scripted devices: choosing a mode (pixel format, size and rate) from what the device
//! offers ([`choose_mode`]), reporting what the driver chose instead, setting controls by
//! the names users know ([`ControlSpec`]), turning buffers into [`Frame`]s (cut to the
//! bytes the driver filled, decoded, timed by the driver's clock), counting the frames the
//! driver skipped, and the errors of a device that is missing, busy, offers no usable
//! format, stops delivering or delivers damaged frames.
//!
//! The [`Device`] trait is the thin layer below: a V4L2 device in [`crate::v4l2`] (cargo
//! feature `v4l2`), a scripted one in tests. [`Camera`] drives any of them.
//!
//! Time: V4L2 stamps a buffer with the kernel's monotonic clock when its first byte
//! arrived. A [`Camera`]'s frames carry that stamp minus an epoch: the first frame's stamp
//! by default, so the first frame is at 0; two cameras of a stereo rig share one epoch
//! ([`Camera::set_epoch`]) so that their times can be compared.

use std::fmt::Write as _;
use std::io;
use std::path::PathBuf;
use std::time::Duration;

use facecap_core::frame_image::Channels;

use crate::decode::{PixelFormat, decode};
use crate::error::CaptureError;
use crate::frame::{Frame, FrameOrigin, FrameSource};

/// What a device says about itself.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct DeviceInfo {
    /// The device's path, e.g. `/dev/video0`.
    pub path: String,
    /// The camera's name (V4L2's `card`).
    pub card: String,
    /// The kernel driver, e.g. `uvcvideo`.
    pub driver: String,
    /// Where it is attached (V4L2's `bus_info`).
    pub bus: String,
    /// Whether it captures video (a UVC camera also has a metadata node that does not).
    pub captures: bool,
}

/// The frame rates a device offers at one size.
#[derive(Debug, Clone, PartialEq)]
pub enum Rates {
    /// These rates, frames a second.
    Listed(Vec<f64>),
    /// Any rate in this range.
    Range {
        /// Lowest rate.
        min: f64,
        /// Highest rate.
        max: f64,
    },
    /// The device does not say.
    Unknown,
}

impl Rates {
    /// The offered rate nearest `fps` (`fps` itself inside a range; `None` when unknown).
    pub fn nearest(&self, fps: f64) -> Option<f64> {
        match self {
            Rates::Listed(r) => r
                .iter()
                .copied()
                .min_by(|a, b| (a - fps).abs().total_cmp(&(b - fps).abs())),
            Rates::Range { min, max } => Some(fps.clamp(*min, *max)),
            Rates::Unknown => None,
        }
    }
}

/// One frame size a device offers, with its rates.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeInfo {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The rates at this size.
    pub rates: Rates,
}

/// The frame sizes a device offers for one pixel format.
#[derive(Debug, Clone, PartialEq)]
pub enum Sizes {
    /// These sizes.
    Listed(Vec<SizeInfo>),
    /// Any size in a range, in steps (`[width, height]` each).
    Range {
        /// Smallest size.
        min: [u32; 2],
        /// Largest size.
        max: [u32; 2],
        /// Steps.
        step: [u32; 2],
        /// The rates (taken to be the same at every size).
        rates: Rates,
    },
}

/// One pixel format a device offers.
#[derive(Debug, Clone, PartialEq)]
pub struct FormatInfo {
    /// The four-character code as the device gives it (`YUYV`, `MJPG`, `H264`, ...).
    pub fourcc: String,
    /// The driver's description.
    pub description: String,
    /// The sizes it offers.
    pub sizes: Sizes,
}

impl FormatInfo {
    /// The format, when facecap decodes it.
    pub fn pixel_format(&self) -> Option<PixelFormat> {
        PixelFormat::from_fourcc(&self.fourcc)
    }
}

/// A control's kind.
#[derive(Debug, Clone, PartialEq)]
pub enum ControlKind {
    /// An integer in `min..=max` by `step`.
    Integer,
    /// On (1) or off (0).
    Boolean,
    /// One of these values, each with its name.
    Menu(Vec<(i64, String)>),
}

/// One control a device offers.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlInfo {
    /// V4L2's control id.
    pub id: u32,
    /// The driver's name, e.g. `Exposure Time, Absolute`.
    pub name: String,
    /// Its kind.
    pub kind: ControlKind,
    /// Lowest value.
    pub min: i64,
    /// Highest value.
    pub max: i64,
    /// The driver's default.
    pub default: i64,
}

impl ControlInfo {
    /// The name as an option value: lower case, words joined by `-` (`exposure-time-absolute`).
    pub fn key(&self) -> String {
        key_of(&self.name)
    }
}

fn key_of(name: &str) -> String {
    let mut out = String::new();
    for word in name
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty())
    {
        if !out.is_empty() {
            out.push('-');
        }
        out.push_str(&word.to_ascii_lowercase());
    }
    out
}

/// The V4L2 control ids facecap sets by name ([`ControlSpec`]).
pub mod cid {
    /// `V4L2_CID_AUTO_WHITE_BALANCE` (boolean).
    pub const AUTO_WHITE_BALANCE: u32 = 0x0098_090c;
    /// `V4L2_CID_AUTOGAIN` (boolean).
    pub const AUTOGAIN: u32 = 0x0098_0912;
    /// `V4L2_CID_GAIN`.
    pub const GAIN: u32 = 0x0098_0913;
    /// `V4L2_CID_WHITE_BALANCE_TEMPERATURE` (kelvin).
    pub const WHITE_BALANCE_TEMPERATURE: u32 = 0x0098_091a;
    /// `V4L2_CID_EXPOSURE_AUTO` (menu: 0 auto, 1 manual, 2 shutter priority, 3 aperture
    /// priority).
    pub const EXPOSURE_AUTO: u32 = 0x009a_0901;
    /// `V4L2_CID_EXPOSURE_ABSOLUTE` (units of 100 µs).
    pub const EXPOSURE_ABSOLUTE: u32 = 0x009a_0902;
}

/// A filled buffer's facts (its bytes go to the caller's vector).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dequeued {
    /// The driver's timestamp (monotonic clock).
    pub timestamp: Duration,
    /// The driver's frame counter.
    pub sequence: u32,
    /// The driver flagged the buffer as damaged (`V4L2_BUF_FLAG_ERROR`).
    pub damaged: bool,
}

/// The format the driver set: what it chose, which may differ from what was asked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SetFormat {
    /// The four-character code.
    pub fourcc: String,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Bytes a row (raw formats may pad rows).
    pub stride: u32,
}

/// A capture device, the thin layer over the operating system's interface. Errors are
/// the device's own (`io::Error`); [`Camera`] names the device and says what they mean.
pub trait Device {
    /// What the device says about itself.
    fn info(&self) -> &DeviceInfo;
    /// The formats, sizes and rates it offers.
    fn formats(&mut self) -> io::Result<Vec<FormatInfo>>;
    /// Asks for a format; returns the driver's choice.
    fn set_format(&mut self, fourcc: &str, width: u32, height: u32) -> io::Result<SetFormat>;
    /// Asks for a frame rate; returns the driver's choice when it says.
    fn set_fps(&mut self, fps: f64) -> io::Result<Option<f64>>;
    /// The controls it offers, with their current values.
    fn controls(&mut self) -> io::Result<Vec<(ControlInfo, i64)>>;
    /// Sets a control.
    fn set_control(&mut self, id: u32, value: i64) -> io::Result<()>;
    /// Starts streaming into `buffers` memory-mapped buffers.
    fn start(&mut self, buffers: u32) -> io::Result<()>;
    /// The next filled buffer, its used bytes copied into `into` (replacing its content),
    /// or `None` when none came within `timeout`.
    fn dequeue(&mut self, timeout: Duration, into: &mut Vec<u8>) -> io::Result<Option<Dequeued>>;
    /// The current time of the clock the timestamps are on.
    fn clock_now(&self) -> Duration;
}

/// Opens devices by path and lists them: the operating system's, or a scripted set.
pub trait Backend {
    /// Its device type.
    type Dev: Device;
    /// The capture device paths there are (`/dev/video*`), sorted.
    fn paths(&self) -> Vec<String>;
    /// Opens one.
    fn open(&self, path: &str) -> io::Result<Self::Dev>;
}

/// One control setting asked for: `exposure=auto`, `gain=12`, `white-balance=4600`, or any
/// control by its key ([`ControlInfo::key`]), e.g. `brightness=140`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControlSpec {
    /// The name as given.
    pub name: String,
    /// `None` for `auto`.
    pub value: Option<i64>,
}

impl std::str::FromStr for ControlSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (name, value) = s
            .split_once('=')
            .ok_or_else(|| format!("camera control '{s}' must be NAME=VALUE or NAME=auto"))?;
        let name = key_of(name);
        if name.is_empty() {
            return Err(format!("camera control '{s}' has no name"));
        }
        let value = match value.trim() {
            "auto" => None,
            v => Some(v.parse::<i64>().map_err(|_| {
                format!("camera control '{s}': the value must be a whole number or 'auto'")
            })?),
        };
        Ok(ControlSpec { name, value })
    }
}

/// What to ask a camera for. The defaults: the format that gives the asked size and rate
/// (YUYV before MJPG where both do), 640x480, 30 frames a second, 4 buffers, frames in
/// grey, a device that sends nothing for 3 s has stopped.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraRequest {
    /// Frame size.
    pub size: Option<(u32, u32)>,
    /// Frame rate.
    pub fps: Option<f64>,
    /// Pixel format.
    pub format: Option<PixelFormat>,
    /// Memory-mapped buffers (2 to 32).
    pub buffers: u32,
    /// Grey or RGB frames.
    pub channels: Channels,
    /// How long without a frame means the device has stopped.
    pub timeout: Duration,
    /// Controls to set, in order.
    pub controls: Vec<ControlSpec>,
}

impl Default for CameraRequest {
    fn default() -> Self {
        CameraRequest {
            size: None,
            fps: None,
            format: None,
            buffers: 4,
            channels: Channels::Grey,
            timeout: Duration::from_secs(3),
            controls: Vec::new(),
        }
    }
}

impl CameraRequest {
    /// What a user asks for on the command line (`--size`, `--fps`, `--fourcc`,
    /// `--camera-control`; `None`: the camera's choice), in these channels; buffers and
    /// timeout at their defaults.
    pub fn asked(
        size: Option<(u32, u32)>,
        fps: Option<f64>,
        format: Option<PixelFormat>,
        channels: Channels,
        controls: Vec<ControlSpec>,
    ) -> Self {
        CameraRequest {
            size,
            fps,
            format,
            channels,
            controls,
            ..Default::default()
        }
    }
}

/// The size asked for when none is: the AAM tracker's design point.
pub const DEFAULT_SIZE: (u32, u32) = (640, 480);
/// The rate asked for when none is.
pub const DEFAULT_FPS: f64 = 30.0;

/// A mode: format, size, rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Pixel format.
    pub format: PixelFormat,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Rate, when known.
    pub fps: Option<f64>,
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}x{}", self.format.fourcc(), self.width, self.height)?;
        match self.fps {
            Some(r) => write!(f, " at {} fps", fmt_rate(r)),
            None => write!(f, " at the driver's rate"),
        }
    }
}

fn fmt_rate(r: f64) -> String {
    if (r - r.round()).abs() < 1e-6 {
        format!("{}", r.round())
    } else {
        format!("{r:.2}")
    }
}

/// Chooses the mode nearest `req` among what a device offers: the asked format only
/// (else the decodable ones, YUYV, MJPG, GREY), the nearest size (exact when offered),
/// then the nearest rate, then the cheaper format to decode. Errors when the asked format
/// is not offered or none is decodable; a size or rate that is not offered is not an
/// error (the nearest is taken, and [`Negotiated::differences`] says so).
pub fn choose_mode(
    device: &str,
    formats: &[FormatInfo],
    req: &CameraRequest,
) -> Result<Mode, CaptureError> {
    let (tw, th) = req.size.unwrap_or(DEFAULT_SIZE);
    let fps = req.fps.unwrap_or(DEFAULT_FPS);
    let offered = || {
        formats
            .iter()
            .map(|f| f.fourcc.clone())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let usable: Vec<(PixelFormat, &FormatInfo)> = formats
        .iter()
        .filter_map(|f| Some((f.pixel_format()?, f)))
        .filter(|(p, _)| req.format.is_none_or(|want| want == *p))
        .collect();
    if usable.is_empty() {
        let message = match req.format {
            Some(want) => format!(
                "does not offer {} (it offers {}; leave out --fourcc to choose)",
                want.fourcc(),
                offered()
            ),
            None => format!(
                "offers none of the formats facecap reads, YUYV, MJPG, GREY (it offers {})",
                if formats.is_empty() {
                    "none".to_string()
                } else {
                    offered()
                }
            ),
        };
        return Err(CaptureError::Camera {
            device: device.to_string(),
            message,
        });
    }
    let rank = |p: PixelFormat| match p {
        PixelFormat::Yuyv => 0,
        PixelFormat::Mjpeg => 1,
        PixelFormat::Grey => 2,
    };
    let mut best: Option<((u64, u64, u8), Mode)> = None;
    for (p, f) in usable {
        let candidates: Vec<(u32, u32, &Rates)> = match &f.sizes {
            Sizes::Listed(s) => s.iter().map(|s| (s.width, s.height, &s.rates)).collect(),
            Sizes::Range {
                min,
                max,
                step,
                rates,
            } => {
                let fit = |t: u32, lo: u32, hi: u32, st: u32| {
                    let st = st.max(1);
                    let t = t.clamp(lo, hi.max(lo));
                    lo + (t - lo) / st * st
                };
                vec![(
                    fit(tw, min[0], max[0], step[0]),
                    fit(th, min[1], max[1], step[1]),
                    rates,
                )]
            }
        };
        for (w, h, rates) in candidates {
            let rate = rates.nearest(fps);
            let size_off = u64::from(w.abs_diff(tw)) + u64::from(h.abs_diff(th));
            // Rates compared to a thousandth of a frame a second.
            let rate_off = rate.map_or(0, |r| ((r - fps).abs() * 1000.0).round() as u64);
            let key = (size_off, rate_off, rank(p));
            if best.as_ref().is_none_or(|(k, _)| key < *k) {
                best = Some((
                    key,
                    Mode {
                        format: p,
                        width: w,
                        height: h,
                        fps: rate,
                    },
                ));
            }
        }
    }
    // `usable` is not empty and every format has at least its range's one candidate; a
    // format listing no sizes at all gives none.
    best.map(|(_, m)| m).ok_or_else(|| CaptureError::Camera {
        device: device.to_string(),
        message: "lists no frame sizes for its formats".to_string(),
    })
}

/// What was asked and what the driver set.
#[derive(Debug, Clone, PartialEq)]
pub struct Negotiated {
    /// The request's size, rate and format (defaults filled in).
    pub asked: (u32, u32, f64, Option<PixelFormat>),
    /// The mode chosen from what the device offers.
    pub chosen: Mode,
    /// The mode the driver set.
    pub actual: Mode,
    /// Bytes a row of a raw format.
    pub stride: u32,
}

impl Negotiated {
    /// The lines a program prints when it opens the camera `device`: the mode, then each
    /// difference from the request.
    pub fn report(&self, device: &str) -> Vec<String> {
        std::iter::once(format!("{device}: {}", self.actual))
            .chain(
                self.differences()
                    .into_iter()
                    .map(|d| format!("{device}: {d}")),
            )
            .collect()
    }

    /// A sentence for each way the mode differs from the request, empty when it does not.
    pub fn differences(&self) -> Vec<String> {
        let (w, h, fps, format) = self.asked;
        let a = &self.actual;
        let mut out = Vec::new();
        if (a.width, a.height) != (w, h) {
            out.push(format!(
                "asked for {w}x{h}, the camera gives {}x{}",
                a.width, a.height
            ));
        }
        match a.fps {
            Some(r) if (r - fps).abs() > 0.01 => out.push(format!(
                "asked for {} fps, the camera gives {} fps",
                fmt_rate(fps),
                fmt_rate(r)
            )),
            None => out.push(format!(
                "asked for {} fps, the camera does not say its rate",
                fmt_rate(fps)
            )),
            _ => {}
        }
        if let Some(f) = format
            && f != a.format
        {
            out.push(format!(
                "asked for {}, the camera gives {}",
                f.fourcc(),
                a.format.fourcc()
            ));
        }
        out
    }
}

/// A camera: a [`Device`] negotiated, its controls set, streaming, as a [`FrameSource`].
///
/// Items: a frame; a dropped frame ([`CaptureError::DroppedFrame`]: damaged or
/// undecodable, the camera goes on); or the end ([`CaptureError::CameraStopped`]: an
/// error of the device, or no frame within the request's timeout), after which it yields
/// nothing.
pub struct Camera<D: Device> {
    dev: D,
    negotiated: Negotiated,
    channels: Channels,
    timeout: Duration,
    epoch: Option<Duration>,
    index: u64,
    buf: Vec<u8>,
    packed: Vec<u8>,
    last_sequence: Option<u32>,
    skipped: u64,
    damaged: u64,
    done: bool,
}

impl<D: Device> std::fmt::Debug for Camera<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Camera")
            .field("device", &self.dev.info().path)
            .field("negotiated", &self.negotiated)
            .finish_non_exhaustive()
    }
}

/// The message of a device's error, with what it usually means.
fn explain(e: &io::Error) -> String {
    match e.raw_os_error() {
        Some(16) => "is busy: another program is using it (close it and try again)".to_string(),
        Some(19) => "is gone (unplugged?)".to_string(),
        Some(13) => format!(
            "cannot be opened: {e} (add yourself to the 'video' group: sudo usermod -aG video $USER, then log in again)"
        ),
        Some(25) => "is not a V4L2 capture device".to_string(),
        _ => format!("failed: {e}"),
    }
}

impl<D: Device> Camera<D> {
    /// Negotiates `req` with `dev`, sets its controls and starts streaming.
    pub fn start(mut dev: D, req: &CameraRequest) -> Result<Self, CaptureError> {
        let path = dev.info().path.clone();
        let err = |message: String| CaptureError::Camera {
            device: path.clone(),
            message,
        };
        if !dev.info().captures {
            return Err(err(
                "does not capture video (a camera's metadata node? try the other /dev/video*)"
                    .to_string(),
            ));
        }
        if !(2..=32).contains(&req.buffers) {
            return Err(err(format!(
                "{} buffers asked for: 2 to 32 make sense",
                req.buffers
            )));
        }
        if let Some(f) = req.fps
            && !(f.is_finite() && f > 0.0 && f <= 1000.0)
        {
            return Err(CaptureError::BadFps(f));
        }
        if let Some((w, h)) = req.size
            && (w == 0 || h == 0 || w > 16384 || h > 16384)
        {
            return Err(err(format!(
                "frame size {w}x{h} asked for: 1 to 16384 a side"
            )));
        }
        let formats = dev
            .formats()
            .map_err(|e| err(format!("listing formats {}", explain(&e))))?;
        let chosen = choose_mode(&path, &formats, req)?;
        let set = dev
            .set_format(chosen.format.fourcc(), chosen.width, chosen.height)
            .map_err(|e| err(format!("setting the format {}", explain(&e))))?;
        let format = PixelFormat::from_fourcc(&set.fourcc).ok_or_else(|| {
            err(format!(
                "the driver set {} instead of {}, which facecap does not read",
                set.fourcc,
                chosen.format.fourcc()
            ))
        })?;
        let fps = match chosen.fps {
            Some(r) => dev
                .set_fps(r)
                .map_err(|e| err(format!("setting the frame rate {}", explain(&e))))?,
            None => None,
        };
        let actual = Mode {
            format,
            width: set.width,
            height: set.height,
            fps,
        };
        let min_stride = match format {
            PixelFormat::Yuyv => set.width * 2,
            PixelFormat::Grey => set.width,
            PixelFormat::Mjpeg => 0,
        };
        let stride = if set.stride < min_stride {
            min_stride
        } else {
            set.stride
        };
        let (w, h) = req.size.unwrap_or(DEFAULT_SIZE);
        let negotiated = Negotiated {
            asked: (w, h, req.fps.unwrap_or(DEFAULT_FPS), req.format),
            chosen,
            actual,
            stride,
        };
        if !req.controls.is_empty() {
            let controls = dev
                .controls()
                .map_err(|e| err(format!("listing controls {}", explain(&e))))?;
            for spec in &req.controls {
                for (id, value) in resolve_control(&controls, spec).map_err(&err)? {
                    dev.set_control(id, value).map_err(|e| {
                        err(format!("setting control {}: {}", spec.name, explain(&e)))
                    })?;
                }
            }
        }
        dev.start(req.buffers)
            .map_err(|e| err(format!("starting the stream {}", explain(&e))))?;
        Ok(Camera {
            dev,
            negotiated,
            channels: req.channels,
            timeout: req.timeout,
            epoch: None,
            index: 0,
            buf: Vec::new(),
            packed: Vec::new(),
            last_sequence: None,
            skipped: 0,
            damaged: 0,
            done: false,
        })
    }

    /// What was asked and what the driver set.
    pub fn negotiated(&self) -> &Negotiated {
        &self.negotiated
    }

    /// The device.
    pub fn info(&self) -> &DeviceInfo {
        self.dev.info()
    }

    /// Frames the driver skipped (gaps in its frame counter: the program was too slow to
    /// take them, or the bus dropped them).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Frames dropped as damaged or undecodable.
    pub fn damaged(&self) -> u64 {
        self.damaged
    }

    /// Times frames from `epoch` on the device's clock (two cameras of a rig: the same
    /// epoch, e.g. one camera's [`Camera::clock_now`]).
    pub fn set_epoch(&mut self, epoch: Duration) {
        self.epoch = Some(epoch);
    }

    /// The current time on the device's clock.
    pub fn clock_now(&self) -> Duration {
        self.dev.clock_now()
    }

    fn stopped(&mut self, reason: String) -> Option<Result<Frame, CaptureError>> {
        self.done = true;
        Some(Err(CaptureError::CameraStopped {
            device: self.dev.info().path.clone(),
            reason,
        }))
    }
}

/// The (id, value) settings that make `spec` so, in order.
fn resolve_control(
    controls: &[(ControlInfo, i64)],
    spec: &ControlSpec,
) -> Result<Vec<(u32, i64)>, String> {
    let find = |id: u32| controls.iter().find(|(c, _)| c.id == id).map(|(c, _)| c);
    let in_range = |c: &ControlInfo, v: i64| {
        if (c.min..=c.max).contains(&v) {
            Ok((c.id, v))
        } else {
            Err(format!(
                "control {} ({}) takes {} to {}, got {v}",
                spec.name, c.name, c.min, c.max
            ))
        }
    };
    let missing = || {
        let names: Vec<String> = controls.iter().map(|(c, _)| c.key()).collect();
        format!(
            "has no control '{}' (it has: {}; and exposure, gain, white-balance where it offers them)",
            spec.name,
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            }
        )
    };
    // The three that matter for tracking, each an automatic switch and a value.
    let pair = |auto: u32, manual_value: i64, auto_value: i64, value: u32| {
        let switch = find(auto);
        let target = find(value);
        match spec.value {
            None => switch
                .map(|_| vec![(auto, auto_value)])
                .ok_or_else(|| format!("cannot set {} to auto: {}", spec.name, missing())),
            Some(v) => {
                let t = target.ok_or_else(missing)?;
                let mut out = Vec::new();
                if switch.is_some() {
                    out.push((auto, manual_value));
                }
                out.push(in_range(t, v)?);
                Ok(out)
            }
        }
    };
    match spec.name.as_str() {
        "exposure" => {
            // Auto: aperture priority (3), what UVC cameras call auto; full auto (0) where
            // the menu has no 3.
            let auto_value = match find(cid::EXPOSURE_AUTO).map(|c| &c.kind) {
                Some(ControlKind::Menu(items)) if !items.iter().any(|(v, _)| *v == 3) => 0,
                _ => 3,
            };
            pair(cid::EXPOSURE_AUTO, 1, auto_value, cid::EXPOSURE_ABSOLUTE)
        }
        "gain" => pair(cid::AUTOGAIN, 0, 1, cid::GAIN),
        "white-balance" => pair(
            cid::AUTO_WHITE_BALANCE,
            0,
            1,
            cid::WHITE_BALANCE_TEMPERATURE,
        ),
        name => {
            let c = controls
                .iter()
                .find(|(c, _)| c.key() == name)
                .map(|(c, _)| c)
                .ok_or_else(missing)?;
            let v = spec.value.ok_or_else(|| {
                format!(
                    "control {name} has no 'auto': give a number from {} to {}",
                    c.min, c.max
                )
            })?;
            Ok(vec![in_range(c, v)?])
        }
    }
}

impl<D: Device> Iterator for Camera<D> {
    type Item = Result<Frame, CaptureError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let d = match self.dev.dequeue(self.timeout, &mut self.buf) {
            Err(e) => {
                let reason = explain(&e);
                return self.stopped(reason);
            }
            Ok(None) => {
                let reason = format!(
                    "no frame for {:.1} s (unplugged, or covered by another program?)",
                    self.timeout.as_secs_f64()
                );
                return self.stopped(reason);
            }
            Ok(Some(d)) => d,
        };
        if let Some(last) = self.last_sequence {
            self.skipped += u64::from(d.sequence.wrapping_sub(last).saturating_sub(1));
        }
        self.last_sequence = Some(d.sequence);
        let index = self.index;
        self.index += 1;
        let device = self.dev.info().path.clone();
        let dropped = |reason: String| CaptureError::DroppedFrame {
            device: device.clone(),
            index,
            reason,
        };
        if d.damaged {
            self.damaged += 1;
            return Some(Err(dropped(
                "the driver marked the buffer as damaged".to_string(),
            )));
        }
        let m = self.negotiated.actual;
        let bytes: &[u8] = match m.format {
            PixelFormat::Mjpeg => &self.buf,
            raw => {
                // Rows padded to the stride are packed to the width.
                let row = m.width as usize * if raw == PixelFormat::Yuyv { 2 } else { 1 };
                let stride = self.negotiated.stride as usize;
                let need = stride * (m.height as usize - 1) + row;
                if stride == row || self.buf.len() < need {
                    &self.buf
                } else {
                    self.packed.clear();
                    for y in 0..m.height as usize {
                        self.packed
                            .extend_from_slice(&self.buf[y * stride..y * stride + row]);
                    }
                    &self.packed
                }
            }
        };
        let image = match decode(m.format, m.width, m.height, bytes, self.channels) {
            Ok(i) => i,
            Err(e) => {
                self.damaged += 1;
                return Some(Err(dropped(e.to_string())));
            }
        };
        let epoch = *self.epoch.get_or_insert(d.timestamp);
        Some(Ok(Frame {
            image,
            name: format!("{index:06}"),
            index,
            timestamp: Some(d.timestamp.saturating_sub(epoch)),
            origin: FrameOrigin::Camera(device),
        }))
    }
}

impl<D: Device> FrameSource for Camera<D> {
    fn fps(&self) -> Option<f64> {
        self.negotiated.actual.fps
    }
}

/// Opens the camera at `path` through `backend` and starts it. A path that is not one of
/// the backend's devices is refused naming those there are.
pub fn open_with<B: Backend>(
    backend: &B,
    path: &str,
    req: &CameraRequest,
) -> Result<Camera<B::Dev>, CaptureError> {
    let paths = backend.paths();
    if !std::path::Path::new(path).exists() && !paths.iter().any(|p| p == path) {
        return Err(CaptureError::NoCamera {
            device: path.to_string(),
            found: paths,
        });
    }
    let dev = backend.open(path).map_err(|e| CaptureError::Camera {
        device: path.to_string(),
        message: explain(&e),
    })?;
    Camera::start(dev, req)
}

/// A device's listing for `--list-cameras`: its name, formats with sizes and rates, and
/// controls. A device that cannot be opened or queried is listed with why.
pub fn describe<B: Backend>(backend: &B) -> String {
    let paths = backend.paths();
    if paths.is_empty() {
        return format!("{}\n", no_cameras_message());
    }
    let mut out = String::new();
    for p in paths {
        let mut dev = match backend.open(&p) {
            Ok(d) => d,
            Err(e) => {
                let _ = writeln!(out, "{p}: {}", explain(&e));
                continue;
            }
        };
        let i = dev.info().clone();
        if !i.captures {
            let _ = writeln!(out, "{p}: {} ({}): not a capture node", i.card, i.driver);
            continue;
        }
        let _ = writeln!(out, "{p}: {} ({}, {})", i.card, i.driver, i.bus);
        match dev.formats() {
            Ok(formats) => {
                for f in formats {
                    let note = if f.pixel_format().is_some() {
                        ""
                    } else {
                        " (not read by facecap)"
                    };
                    let _ = writeln!(out, "  {} {}{note}", f.fourcc, f.description);
                    match &f.sizes {
                        Sizes::Listed(s) => {
                            for s in s {
                                let _ = writeln!(
                                    out,
                                    "    {}x{} {}",
                                    s.width,
                                    s.height,
                                    rates(&s.rates)
                                );
                            }
                        }
                        Sizes::Range {
                            min,
                            max,
                            step,
                            rates: r,
                        } => {
                            let _ = writeln!(
                                out,
                                "    {}x{} to {}x{} in steps of {}x{} {}",
                                min[0],
                                min[1],
                                max[0],
                                max[1],
                                step[0],
                                step[1],
                                rates(r)
                            );
                        }
                    }
                }
            }
            Err(e) => {
                let _ = writeln!(out, "  formats: {}", explain(&e));
            }
        }
        if let Ok(controls) = dev.controls()
            && !controls.is_empty()
        {
            let _ = writeln!(out, "  controls (--camera-control NAME=VALUE):");
            for (c, v) in controls {
                let kind = match &c.kind {
                    ControlKind::Boolean => "on/off".to_string(),
                    ControlKind::Integer => format!("{} to {}", c.min, c.max),
                    ControlKind::Menu(items) => items
                        .iter()
                        .map(|(v, n)| format!("{v} {n}"))
                        .collect::<Vec<_>>()
                        .join(", "),
                };
                let _ = writeln!(out, "    {} = {v} ({kind}; default {})", c.key(), c.default);
            }
        }
    }
    out
}

fn rates(r: &Rates) -> String {
    match r {
        Rates::Listed(r) => format!(
            "at {} fps",
            r.iter()
                .map(|&r| fmt_rate(r))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Rates::Range { min, max } => format!("at {} to {} fps", fmt_rate(*min), fmt_rate(*max)),
        Rates::Unknown => "(rates not listed)".to_string(),
    }
}

/// The line for a machine without cameras.
pub fn no_cameras_message() -> &'static str {
    "no cameras: no /dev/video* devices (is the camera plugged in and its driver, e.g. uvcvideo, loaded?)"
}

/// The paths a folder holds that name V4L2 devices (`video0`, `video1`, ...), sorted by
/// number.
pub fn video_device_paths(dev_dir: &std::path::Path) -> Vec<String> {
    let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir(dev_dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name();
            let n = name.to_str()?.strip_prefix("video")?.parse::<u32>().ok()?;
            Some((n, e.path()))
        })
        .collect();
    found.sort();
    found
        .into_iter()
        .map(|(_, p)| p.display().to_string())
        .collect()
}

#[cfg(test)]
pub(crate) mod scripted {
    //! A device that replies as scripted: formats, the driver's choices, controls and a
    //! queue of buffers.

    use super::*;
    use std::collections::VecDeque;

    /// One scripted reply of `dequeue`.
    #[derive(Debug, Clone)]
    pub enum Reply {
        Frame {
            bytes: Vec<u8>,
            timestamp: Duration,
            sequence: u32,
            damaged: bool,
        },
        Error(i32),
    }

    #[derive(Debug, Clone, Default)]
    pub struct Scripted {
        pub info: DeviceInfo,
        pub formats: Vec<FormatInfo>,
        /// The driver's choice of format; `None`: what was asked.
        pub sets: Option<SetFormat>,
        /// The driver's choice of rate; `None`: what was asked.
        pub rate: Option<Option<f64>>,
        pub controls: Vec<(ControlInfo, i64)>,
        pub set_controls: Vec<(u32, i64)>,
        pub replies: VecDeque<Reply>,
        pub started: Option<u32>,
        pub fail_start: Option<i32>,
        pub now: Duration,
        pub asked: Vec<String>,
    }

    impl Scripted {
        pub fn webcam(path: &str) -> Self {
            Scripted {
                info: DeviceInfo {
                    path: path.to_string(),
                    card: "Scripted Webcam".to_string(),
                    driver: "uvcvideo".to_string(),
                    bus: "usb-0000:00:14.0-1".to_string(),
                    captures: true,
                },
                formats: vec![
                    FormatInfo {
                        fourcc: "YUYV".to_string(),
                        description: "YUYV 4:2:2".to_string(),
                        sizes: Sizes::Listed(vec![
                            SizeInfo {
                                width: 640,
                                height: 480,
                                rates: Rates::Listed(vec![30.0, 15.0]),
                            },
                            SizeInfo {
                                width: 1280,
                                height: 720,
                                rates: Rates::Listed(vec![10.0]),
                            },
                        ]),
                    },
                    FormatInfo {
                        fourcc: "MJPG".to_string(),
                        description: "Motion-JPEG".to_string(),
                        sizes: Sizes::Listed(vec![
                            SizeInfo {
                                width: 640,
                                height: 480,
                                rates: Rates::Listed(vec![30.0]),
                            },
                            SizeInfo {
                                width: 1280,
                                height: 720,
                                rates: Rates::Listed(vec![30.0, 60.0]),
                            },
                        ]),
                    },
                ],
                ..Default::default()
            }
        }
    }

    impl Device for Scripted {
        fn info(&self) -> &DeviceInfo {
            &self.info
        }
        fn formats(&mut self) -> io::Result<Vec<FormatInfo>> {
            Ok(self.formats.clone())
        }
        fn set_format(&mut self, fourcc: &str, width: u32, height: u32) -> io::Result<SetFormat> {
            self.asked.push(format!("{fourcc} {width}x{height}"));
            Ok(self.sets.clone().unwrap_or(SetFormat {
                fourcc: fourcc.to_string(),
                width,
                height,
                stride: if fourcc == "YUYV" { width * 2 } else { 0 },
            }))
        }
        fn set_fps(&mut self, fps: f64) -> io::Result<Option<f64>> {
            self.asked.push(format!("{fps} fps"));
            Ok(self.rate.unwrap_or(Some(fps)))
        }
        fn controls(&mut self) -> io::Result<Vec<(ControlInfo, i64)>> {
            Ok(self.controls.clone())
        }
        fn set_control(&mut self, id: u32, value: i64) -> io::Result<()> {
            self.set_controls.push((id, value));
            Ok(())
        }
        fn start(&mut self, buffers: u32) -> io::Result<()> {
            if let Some(code) = self.fail_start {
                return Err(io::Error::from_raw_os_error(code));
            }
            self.started = Some(buffers);
            Ok(())
        }
        fn dequeue(
            &mut self,
            _timeout: Duration,
            into: &mut Vec<u8>,
        ) -> io::Result<Option<Dequeued>> {
            match self.replies.pop_front() {
                None => Ok(None),
                Some(Reply::Error(code)) => Err(io::Error::from_raw_os_error(code)),
                Some(Reply::Frame {
                    bytes,
                    timestamp,
                    sequence,
                    damaged,
                }) => {
                    into.clear();
                    into.extend_from_slice(&bytes);
                    self.now = timestamp;
                    Ok(Some(Dequeued {
                        timestamp,
                        sequence,
                        damaged,
                    }))
                }
            }
        }
        fn clock_now(&self) -> Duration {
            self.now
        }
    }

    /// Devices by path.
    #[derive(Debug, Clone, Default)]
    pub struct ScriptedBackend {
        pub devices: Vec<Scripted>,
        /// Paths that exist but fail to open, with the error code.
        pub failing: Vec<(String, i32)>,
    }

    impl Backend for ScriptedBackend {
        type Dev = Scripted;
        fn paths(&self) -> Vec<String> {
            let mut p: Vec<String> = self.devices.iter().map(|d| d.info.path.clone()).collect();
            p.extend(self.failing.iter().map(|(p, _)| p.clone()));
            p.sort();
            p
        }
        fn open(&self, path: &str) -> io::Result<Scripted> {
            if let Some((_, code)) = self.failing.iter().find(|(p, _)| p == path) {
                return Err(io::Error::from_raw_os_error(*code));
            }
            self.devices
                .iter()
                .find(|d| d.info.path == path)
                .cloned()
                .ok_or_else(|| io::Error::from_raw_os_error(2))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::scripted::*;
    use super::*;
    use facecap_core::frame_image::FrameImage;

    fn yuyv(w: u32, h: u32, y: u8) -> Vec<u8> {
        (0..w * h / 2).flat_map(|_| [y, 128, y, 128]).collect()
    }

    fn frame(bytes: Vec<u8>, ms: u64, sequence: u32) -> Reply {
        Reply::Frame {
            bytes,
            timestamp: Duration::from_millis(ms),
            sequence,
            damaged: false,
        }
    }

    /// The error of an item that must be one (without printing a frame's pixels).
    fn err(item: Option<Result<Frame, CaptureError>>) -> CaptureError {
        match item {
            Some(Err(e)) => e,
            Some(Ok(f)) => panic!("frame {} where an error was expected", f.index),
            None => panic!("the end where an error was expected"),
        }
    }

    fn start_err(d: Scripted, req: &CameraRequest) -> CaptureError {
        match Camera::start(d, req) {
            Err(e) => e,
            Ok(_) => panic!("the camera started"),
        }
    }

    fn grey_value(f: &Frame) -> f32 {
        match &f.image {
            FrameImage::Grey(g) => g.data()[0],
            FrameImage::Rgb(_) => panic!("grey asked"),
        }
    }

    #[test]
    fn defaults_choose_yuyv_640x480_at_30() {
        let d = Scripted::webcam("/dev/video0");
        let m = choose_mode("/dev/video0", &d.formats, &CameraRequest::default()).unwrap();
        assert_eq!(
            m,
            Mode {
                format: PixelFormat::Yuyv,
                width: 640,
                height: 480,
                fps: Some(30.0)
            }
        );
    }

    #[test]
    fn a_large_size_at_30_fps_takes_mjpeg_where_yuyv_gives_10() {
        let d = Scripted::webcam("/dev/video0");
        let req = CameraRequest {
            size: Some((1280, 720)),
            ..Default::default()
        };
        let m = choose_mode("/dev/video0", &d.formats, &req).unwrap();
        assert_eq!((m.format, m.fps), (PixelFormat::Mjpeg, Some(30.0)));
        // Asking for YUYV gets YUYV at its only rate there.
        let req = CameraRequest {
            format: Some(PixelFormat::Yuyv),
            ..req
        };
        let m = choose_mode("/dev/video0", &d.formats, &req).unwrap();
        assert_eq!((m.format, m.fps), (PixelFormat::Yuyv, Some(10.0)));
    }

    #[test]
    fn an_unoffered_size_takes_the_nearest_and_ranges_are_stepped() {
        let d = Scripted::webcam("/dev/video0");
        let req = CameraRequest {
            size: Some((800, 600)),
            fps: Some(25.0),
            ..Default::default()
        };
        let m = choose_mode("/dev/video0", &d.formats, &req).unwrap();
        assert_eq!((m.width, m.height, m.fps), (640, 480, Some(30.0)));
        let ranged = [FormatInfo {
            fourcc: "GREY".to_string(),
            description: "Grey".to_string(),
            sizes: Sizes::Range {
                min: [16, 16],
                max: [1920, 1080],
                step: [16, 8],
                rates: Rates::Range {
                    min: 1.0,
                    max: 60.0,
                },
            },
        }];
        let req = CameraRequest {
            size: Some((650, 3000)),
            fps: Some(90.0),
            ..Default::default()
        };
        let m = choose_mode("/dev/video0", &ranged, &req).unwrap();
        assert_eq!((m.width, m.height, m.fps), (640, 1080, Some(60.0)));
    }

    #[test]
    fn unoffered_or_unreadable_formats_are_refused_naming_what_is_offered() {
        let d = Scripted::webcam("/dev/video0");
        let req = CameraRequest {
            format: Some(PixelFormat::Grey),
            ..Default::default()
        };
        let e = choose_mode("/dev/video0", &d.formats, &req)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "camera /dev/video0 does not offer GREY (it offers YUYV, MJPG; leave out --fourcc to choose)"
        );
        let h264 = [FormatInfo {
            fourcc: "H264".to_string(),
            description: "H.264".to_string(),
            sizes: Sizes::Listed(vec![]),
        }];
        let e = choose_mode("/dev/video2", &h264, &CameraRequest::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("offers none of the formats facecap reads") && e.contains("H264"),
            "{e}"
        );
    }

    #[test]
    fn the_drivers_choice_is_reported_and_frames_are_decoded_and_timed() {
        let mut d = Scripted::webcam("/dev/video0");
        // The driver gives 640x480 at 15 fps whatever is asked.
        d.sets = Some(SetFormat {
            fourcc: "YUYV".to_string(),
            width: 640,
            height: 480,
            stride: 1280,
        });
        d.rate = Some(Some(15.0));
        d.replies = [
            frame(yuyv(640, 480, 16), 5000, 7),
            frame(yuyv(640, 480, 235), 5066, 8),
        ]
        .into();
        let req = CameraRequest {
            size: Some((1280, 720)),
            format: Some(PixelFormat::Yuyv),
            ..Default::default()
        };
        let mut cam = Camera::start(d, &req).unwrap();
        assert_eq!(
            cam.negotiated().differences(),
            [
                "asked for 1280x720, the camera gives 640x480",
                "asked for 30 fps, the camera gives 15 fps"
            ]
        );
        assert_eq!(cam.fps(), Some(15.0));
        assert_eq!(
            cam.negotiated().report("/dev/video0")[..2],
            [
                "/dev/video0: YUYV 640x480 at 15 fps",
                "/dev/video0: asked for 1280x720, the camera gives 640x480"
            ]
        );
        let a = cam.next().unwrap().unwrap();
        let b = cam.next().unwrap().unwrap();
        assert_eq!(
            (a.name.as_str(), a.index, a.image.size()),
            ("000000", 0, (640, 480))
        );
        assert_eq!(a.timestamp, Some(Duration::ZERO));
        assert_eq!(b.timestamp, Some(Duration::from_millis(66)));
        assert_eq!(a.origin, FrameOrigin::Camera("/dev/video0".to_string()));
        // Studio-range Y: 16 is black, 235 white.
        assert_eq!((grey_value(&a), grey_value(&b)), (0.0, 255.0));
        assert_eq!(cam.skipped(), 0);
        // The script is out of frames: the device has stopped, then the source ends.
        let e = err(cam.next()).to_string();
        assert_eq!(
            e,
            "camera /dev/video0 stopped: no frame for 3.0 s (unplugged, or covered by another program?)"
        );
        assert!(cam.next().is_none());
    }

    #[test]
    fn buffers_are_cut_to_their_rows_and_sequence_gaps_counted() {
        let mut d = Scripted::webcam("/dev/video0");
        // Rows padded from 8 to 12 bytes (4x2 YUYV).
        d.formats = vec![FormatInfo {
            fourcc: "YUYV".to_string(),
            description: String::new(),
            sizes: Sizes::Listed(vec![SizeInfo {
                width: 4,
                height: 2,
                rates: Rates::Unknown,
            }]),
        }];
        d.sets = Some(SetFormat {
            fourcc: "YUYV".to_string(),
            width: 4,
            height: 2,
            stride: 12,
        });
        let row = |y: u8| {
            let mut r = vec![y, 128, y, 128, y, 128, y, 128];
            r.extend([0xEE; 4]);
            r
        };
        let mut padded = row(16);
        padded.extend(row(235));
        d.replies = [frame(padded.clone(), 0, 10), frame(padded, 33, 13)].into();
        let mut cam = Camera::start(d, &CameraRequest::default()).unwrap();
        assert_eq!(cam.negotiated().actual.fps, None);
        let f = cam.next().unwrap().unwrap();
        let FrameImage::Grey(g) = &f.image else {
            panic!()
        };
        assert_eq!(g.data(), &[0.0, 0.0, 0.0, 0.0, 255.0, 255.0, 255.0, 255.0]);
        cam.next().unwrap().unwrap();
        assert_eq!(cam.skipped(), 2);
    }

    #[test]
    fn damaged_and_truncated_frames_are_dropped_and_the_camera_goes_on() {
        let mut d = Scripted::webcam("/dev/video0");
        let jpeg = {
            let img = image::GrayImage::from_pixel(640, 480, image::Luma([200]));
            let mut out = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
                .encode_image(&img)
                .unwrap();
            out
        };
        let cut = jpeg[..jpeg.len() / 3].to_vec();
        d.replies = [
            frame(jpeg.clone(), 0, 0),
            frame(cut, 33, 1),
            Reply::Frame {
                bytes: jpeg.clone(),
                timestamp: Duration::from_millis(66),
                sequence: 2,
                damaged: true,
            },
            frame(jpeg, 100, 3),
            Reply::Error(19),
        ]
        .into();
        let req = CameraRequest {
            format: Some(PixelFormat::Mjpeg),
            ..Default::default()
        };
        let mut cam = Camera::start(d, &req).unwrap();
        assert!(cam.next().unwrap().is_ok());
        let e = err(cam.next());
        assert!(e.is_dropped_frame(), "{e}");
        assert!(
            e.to_string()
                .starts_with("camera /dev/video0: frame 1 dropped: MJPG frame"),
            "{e}"
        );
        let e = err(cam.next());
        assert_eq!(
            e.to_string(),
            "camera /dev/video0: frame 2 dropped: the driver marked the buffer as damaged"
        );
        let f = cam.next().unwrap().unwrap();
        assert_eq!(
            (f.index, f.timestamp),
            (3, Some(Duration::from_millis(100)))
        );
        assert!((grey_value(&f) - 200.0).abs() < 3.0);
        assert_eq!(cam.damaged(), 2);
        let e = err(cam.next());
        assert!(!e.is_dropped_frame());
        assert_eq!(
            e.to_string(),
            "camera /dev/video0 stopped: is gone (unplugged?)"
        );
        assert!(cam.next().is_none());
    }

    fn control(id: u32, name: &str, kind: ControlKind, min: i64, max: i64) -> (ControlInfo, i64) {
        (
            ControlInfo {
                id,
                name: name.to_string(),
                kind,
                min,
                max,
                default: min,
            },
            min,
        )
    }

    fn uvc_controls() -> Vec<(ControlInfo, i64)> {
        vec![
            control(0x0098_0900, "Brightness", ControlKind::Integer, 0, 255),
            control(
                cid::AUTO_WHITE_BALANCE,
                "White Balance, Automatic",
                ControlKind::Boolean,
                0,
                1,
            ),
            control(
                cid::WHITE_BALANCE_TEMPERATURE,
                "White Balance Temperature",
                ControlKind::Integer,
                2800,
                6500,
            ),
            control(
                cid::EXPOSURE_AUTO,
                "Auto Exposure",
                ControlKind::Menu(vec![
                    (1, "Manual Mode".into()),
                    (3, "Aperture Priority Mode".into()),
                ]),
                0,
                3,
            ),
            control(
                cid::EXPOSURE_ABSOLUTE,
                "Exposure Time, Absolute",
                ControlKind::Integer,
                3,
                2047,
            ),
            control(cid::GAIN, "Gain", ControlKind::Integer, 0, 255),
        ]
    }

    #[test]
    fn controls_are_set_by_the_names_users_know() {
        let mut d = Scripted::webcam("/dev/video0");
        d.controls = uvc_controls();
        let req = CameraRequest {
            controls: [
                "exposure=250",
                "white-balance=auto",
                "gain=30",
                "Brightness=140",
                "exposure=auto",
            ]
            .iter()
            .map(|s| s.parse().unwrap())
            .collect(),
            ..Default::default()
        };
        let cam = Camera::start(d, &req).unwrap();
        assert_eq!(
            cam.dev.set_controls,
            [
                (cid::EXPOSURE_AUTO, 1),
                (cid::EXPOSURE_ABSOLUTE, 250),
                (cid::AUTO_WHITE_BALANCE, 1),
                (cid::GAIN, 30),
                (0x0098_0900, 140),
                (cid::EXPOSURE_AUTO, 3),
            ]
        );
        assert_eq!(cam.dev.started, Some(4));
    }

    #[test]
    fn bad_controls_and_requests_are_one_line_errors() {
        let start = |controls: &[&str]| {
            let mut d = Scripted::webcam("/dev/video0");
            d.controls = uvc_controls();
            let req = CameraRequest {
                controls: controls.iter().map(|s| s.parse().unwrap()).collect(),
                ..Default::default()
            };
            start_err(d, &req).to_string()
        };
        assert_eq!(
            start(&["gain=999"]),
            "camera /dev/video0 control gain (Gain) takes 0 to 255, got 999"
        );
        let e = start(&["focus=3"]);
        assert!(e.starts_with("camera /dev/video0 has no control 'focus' (it has: brightness, white-balance-automatic,"), "{e}");
        assert!(start(&["brightness=auto"]).contains("has no 'auto'"));
        assert!("exposure".parse::<ControlSpec>().is_err());
        assert!("exposure=fast".parse::<ControlSpec>().is_err());
        let mut d = Scripted::webcam("/dev/video0");
        d.fail_start = Some(16);
        let e = start_err(d, &CameraRequest::default()).to_string();
        assert_eq!(
            e,
            "camera /dev/video0 starting the stream is busy: another program is using it (close it and try again)"
        );
        let d = Scripted::webcam("/dev/video0");
        let req = CameraRequest {
            buffers: 1,
            ..Default::default()
        };
        assert!(start_err(d, &req).to_string().contains("2 to 32"));
        let mut d = Scripted::webcam("/dev/video1");
        d.info.captures = false;
        assert!(
            start_err(d, &CameraRequest::default())
                .to_string()
                .contains("metadata node")
        );
        // The driver switching to a format facecap does not read.
        let mut d = Scripted::webcam("/dev/video0");
        d.sets = Some(SetFormat {
            fourcc: "H264".to_string(),
            width: 640,
            height: 480,
            stride: 0,
        });
        let e = start_err(d, &CameraRequest::default()).to_string();
        assert!(e.contains("the driver set H264 instead of YUYV"), "{e}");
    }

    #[test]
    fn missing_devices_name_the_ones_there_are_and_listing_describes_each() {
        let backend = ScriptedBackend {
            devices: vec![Scripted::webcam("/dev/video0"), {
                let mut m = Scripted::webcam("/dev/video1");
                m.info.captures = false;
                m
            }],
            failing: vec![("/dev/video2".to_string(), 16)],
        };
        let e = open_with(&backend, "/dev/video7", &CameraRequest::default())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "no camera /dev/video7 (cameras here: /dev/video0, /dev/video1, /dev/video2)"
        );
        let e = open_with(&backend, "/dev/video2", &CameraRequest::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("busy"), "{e}");
        assert!(open_with(&backend, "/dev/video0", &CameraRequest::default()).is_ok());
        let none = ScriptedBackend::default();
        let e = open_with(&none, "/dev/video0", &CameraRequest::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("no camera /dev/video0 (no /dev/video* devices"),
            "{e}"
        );
        let mut with_controls = backend.clone();
        with_controls.devices[0].controls = uvc_controls();
        let listing = describe(&with_controls);
        let expected_start = "/dev/video0: Scripted Webcam (uvcvideo, usb-0000:00:14.0-1)\n  YUYV YUYV 4:2:2\n    640x480 at 30, 15 fps\n    1280x720 at 10 fps\n  MJPG Motion-JPEG\n";
        assert!(listing.starts_with(expected_start), "{listing}");
        assert!(
            listing.contains("    exposure-time-absolute = 3 (3 to 2047; default 3)\n"),
            "{listing}"
        );
        assert!(listing.contains("/dev/video1: Scripted Webcam (uvcvideo): not a capture node\n"));
        assert!(listing.contains("/dev/video2: is busy"));
        assert_eq!(describe(&none).trim(), no_cameras_message());
    }

    #[test]
    fn video_device_paths_are_sorted_by_number() {
        let dir = tempfile::tempdir().unwrap();
        for n in ["video10", "video2", "video0", "videoX", "vbi0"] {
            std::fs::write(dir.path().join(n), b"").unwrap();
        }
        let p = video_device_paths(dir.path());
        let names: Vec<&str> = p.iter().map(|p| p.rsplit('/').next().unwrap()).collect();
        assert_eq!(names, ["video0", "video2", "video10"]);
    }
}
