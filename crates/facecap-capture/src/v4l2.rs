//! The V4L2 layer: [`V4l2Device`], a [`Device`] over the `v4l` crate (cargo feature
//! `v4l2`; `v4l` generates its kernel bindings with bindgen, which needs libclang at build
//! time).
//!
//! Only `ioctl`s are here. What they mean (negotiation, buffers, decoding, errors) is in
//! [`crate::camera`], tested against scripted devices, since no camera can be attached to
//! the machines that build and test facecap.

use std::io;
use std::time::Duration;

use v4l::buffer::{Flags as BufFlags, Type};
use v4l::capability::Flags as CapFlags;
use v4l::control::{Control, MenuItem, Type as CtrlType, Value};
use v4l::frameinterval::FrameIntervalEnum;
use v4l::framesize::FrameSizeEnum;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Format, FourCC, Fraction};

use crate::camera::{
    Backend, ControlInfo, ControlKind, Dequeued, Device, DeviceInfo, FormatInfo, Rates, SetFormat,
    SizeInfo, Sizes, video_device_paths,
};

/// The machine's V4L2 devices (`/dev/video*`).
#[derive(Debug, Clone, Copy, Default)]
pub struct V4l2;

impl Backend for V4l2 {
    type Dev = V4l2Device;
    fn paths(&self) -> Vec<String> {
        video_device_paths(std::path::Path::new("/dev"))
    }
    fn open(&self, path: &str) -> io::Result<V4l2Device> {
        V4l2Device::open(path)
    }
}

/// One V4L2 device, opened; streaming once started.
pub struct V4l2Device {
    dev: v4l::Device,
    info: DeviceInfo,
    stream: Option<Stream<'static>>,
}

impl std::fmt::Debug for V4l2Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("V4l2Device")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

fn rate_of(interval: Fraction) -> Option<f64> {
    (interval.numerator > 0)
        .then(|| f64::from(interval.denominator) / f64::from(interval.numerator))
}

impl V4l2Device {
    /// Opens the device at `path` and asks what it is.
    pub fn open(path: &str) -> io::Result<Self> {
        let dev = v4l::Device::with_path(path)?;
        let caps = dev.query_caps()?;
        let info = DeviceInfo {
            path: path.to_string(),
            card: caps.card.clone(),
            driver: caps.driver.clone(),
            bus: caps.bus.clone(),
            captures: caps.capabilities.contains(CapFlags::VIDEO_CAPTURE)
                && caps.capabilities.contains(CapFlags::STREAMING),
        };
        Ok(V4l2Device {
            dev,
            info,
            stream: None,
        })
    }

    fn rates(&self, fourcc: FourCC, w: u32, h: u32) -> Rates {
        let Ok(list) = self.dev.enum_frameintervals(fourcc, w, h) else {
            return Rates::Unknown;
        };
        let mut listed = Vec::new();
        for i in list {
            match i.interval {
                FrameIntervalEnum::Discrete(f) => listed.extend(rate_of(f)),
                FrameIntervalEnum::Stepwise(s) => {
                    // The shortest interval is the highest rate.
                    if let (Some(max), Some(min)) = (rate_of(s.min), rate_of(s.max)) {
                        return Rates::Range { min, max };
                    }
                }
            }
        }
        if listed.is_empty() {
            Rates::Unknown
        } else {
            Rates::Listed(listed)
        }
    }
}

/// A V4L2 call the crate would panic on (an unknown control type, a name that is not
/// UTF-8) as an error instead.
fn guarded<T>(what: &str, f: impl FnOnce() -> io::Result<T>) -> io::Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(io::Error::other(format!(
            "the driver's reply to {what} could not be read"
        )))
    })
}

impl Device for V4l2Device {
    fn info(&self) -> &DeviceInfo {
        &self.info
    }

    fn formats(&mut self) -> io::Result<Vec<FormatInfo>> {
        let mut out = Vec::new();
        for d in self.dev.enum_formats()? {
            let fourcc = d.fourcc.str().unwrap_or("????").to_string();
            let mut listed = Vec::new();
            let mut range = None;
            for s in self.dev.enum_framesizes(d.fourcc).unwrap_or_default() {
                match s.size {
                    FrameSizeEnum::Discrete(x) => listed.push(SizeInfo {
                        width: x.width,
                        height: x.height,
                        rates: self.rates(d.fourcc, x.width, x.height),
                    }),
                    FrameSizeEnum::Stepwise(x) => {
                        range = Some(Sizes::Range {
                            min: [x.min_width, x.min_height],
                            max: [x.max_width, x.max_height],
                            step: [x.step_width, x.step_height],
                            rates: self.rates(d.fourcc, x.max_width, x.max_height),
                        })
                    }
                }
            }
            out.push(FormatInfo {
                fourcc,
                description: d.description.clone(),
                sizes: range.unwrap_or(Sizes::Listed(listed)),
            });
        }
        Ok(out)
    }

    fn set_format(&mut self, fourcc: &str, width: u32, height: u32) -> io::Result<SetFormat> {
        let mut code = [b' '; 4];
        for (c, b) in code.iter_mut().zip(fourcc.bytes()) {
            *c = b;
        }
        let f = self
            .dev
            .set_format(&Format::new(width, height, FourCC::new(&code)))?;
        Ok(SetFormat {
            fourcc: f.fourcc.str().unwrap_or("????").to_string(),
            width: f.width,
            height: f.height,
            stride: f.stride,
        })
    }

    fn set_fps(&mut self, fps: f64) -> io::Result<Option<f64>> {
        // The interval as a fraction of a thousandth of a second's precision.
        let interval = Fraction::new(1000, (fps * 1000.0).round().max(1.0) as u32);
        let p = self
            .dev
            .set_params(&v4l::video::capture::Parameters::new(interval))?;
        Ok(rate_of(p.interval))
    }

    fn controls(&mut self) -> io::Result<Vec<(ControlInfo, i64)>> {
        let descriptions = guarded("the control query", || self.dev.query_controls())?;
        let mut out = Vec::new();
        for d in descriptions {
            let kind = match d.typ {
                CtrlType::Integer | CtrlType::Integer64 => ControlKind::Integer,
                CtrlType::Boolean => ControlKind::Boolean,
                CtrlType::Menu | CtrlType::IntegerMenu => ControlKind::Menu(
                    d.items
                        .iter()
                        .flatten()
                        .map(|(v, item)| {
                            let name = match item {
                                MenuItem::Name(n) => n.clone(),
                                MenuItem::Value(v) => v.to_string(),
                            };
                            (i64::from(*v), name)
                        })
                        .collect(),
                ),
                _ => continue,
            };
            let value = match guarded("a control read", || self.dev.control(d.id)) {
                Ok(Control {
                    value: Value::Integer(v),
                    ..
                }) => v,
                Ok(Control {
                    value: Value::Boolean(b),
                    ..
                }) => i64::from(b),
                _ => d.default,
            };
            out.push((
                ControlInfo {
                    id: d.id,
                    name: d.name.clone(),
                    kind,
                    min: d.minimum,
                    max: d.maximum,
                    default: d.default,
                },
                value,
            ));
        }
        Ok(out)
    }

    fn set_control(&mut self, id: u32, value: i64) -> io::Result<()> {
        self.dev.set_control(Control {
            id,
            value: Value::Integer(value),
        })
    }

    fn start(&mut self, buffers: u32) -> io::Result<()> {
        self.stream = Some(Stream::with_buffers(
            &self.dev,
            Type::VideoCapture,
            buffers,
        )?);
        Ok(())
    }

    fn dequeue(&mut self, timeout: Duration, into: &mut Vec<u8>) -> io::Result<Option<Dequeued>> {
        let stream = self
            .stream
            .as_mut()
            .ok_or_else(|| io::Error::other("the stream was not started"))?;
        stream.set_timeout(timeout);
        match stream.next() {
            Ok((data, meta)) => {
                // A dequeued buffer is the whole mapped area: only `bytesused` of it is
                // the frame.
                let used = (meta.bytesused as usize).min(data.len());
                into.clear();
                into.extend_from_slice(&data[..used]);
                let ts = meta.timestamp;
                let timestamp = Duration::from_secs(ts.sec.max(0) as u64)
                    + Duration::from_micros(ts.usec.clamp(0, 999_999) as u64);
                Ok(Some(Dequeued {
                    timestamp,
                    sequence: meta.sequence,
                    damaged: meta.flags.contains(BufFlags::ERROR),
                }))
            }
            Err(e) if e.kind() == io::ErrorKind::TimedOut => Ok(None),
            Err(e) => Err(e),
        }
    }

    fn clock_now(&self) -> Duration {
        // V4L2's buffer timestamps are on CLOCK_MONOTONIC.
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes the timespec it is given and nothing else.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        Duration::new(
            ts.tv_sec.max(0) as u64,
            ts.tv_nsec.clamp(0, 999_999_999) as u32,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraRequest, open_with};

    #[test]
    fn a_file_that_is_no_video_device_is_refused_by_the_kernel_in_one_line() {
        // /dev/null exists everywhere and answers VIDIOC_QUERYCAP with ENOTTY.
        let e = open_with(&V4l2, "/dev/null", &CameraRequest::default())
            .err()
            .map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("camera /dev/null is not a V4L2 capture device")
        );
        assert_eq!(
            V4l2.paths(),
            video_device_paths(std::path::Path::new("/dev"))
        );
    }
}
