//! This machine's cameras: V4L2 devices when facecap is built with the `v4l2` feature;
//! otherwise a one-line error that says how to build it with them.

use std::time::Duration;

#[cfg(not(all(feature = "v4l2", target_os = "linux")))]
use crate::camera::video_device_paths;
use crate::camera::{CameraRequest, DeviceInfo, Negotiated};
use crate::error::CaptureError;
use crate::frame::{Frame, FrameSource};

/// A camera of this machine, started.
#[derive(Debug)]
pub struct SystemCamera {
    #[cfg(all(feature = "v4l2", target_os = "linux"))]
    inner: crate::camera::Camera<crate::v4l2::V4l2Device>,
    #[cfg(not(all(feature = "v4l2", target_os = "linux")))]
    never: std::convert::Infallible,
}

/// Whether this build can open cameras.
pub const CAMERA_SUPPORT: bool = cfg!(all(feature = "v4l2", target_os = "linux"));

/// Opens and starts the camera at `path` (e.g. `/dev/video0`). A missing device is
/// refused naming those there are, before a build without camera support says so.
pub fn open_camera(path: &str, req: &CameraRequest) -> Result<SystemCamera, CaptureError> {
    #[cfg(all(feature = "v4l2", target_os = "linux"))]
    {
        Ok(SystemCamera {
            inner: crate::camera::open_with(&crate::v4l2::V4l2, path, req)?,
        })
    }
    #[cfg(not(all(feature = "v4l2", target_os = "linux")))]
    {
        let _ = req;
        if !std::path::Path::new(path).exists() {
            return Err(CaptureError::NoCamera {
                device: path.to_string(),
                found: video_device_paths(std::path::Path::new("/dev")),
            });
        }
        Err(CaptureError::NoCameraSupport)
    }
}

/// [`open_camera`], then (unless `quiet`) what the driver gave instead of what was asked
/// on standard error, each line prefixed by `tool` (the binary's name).
pub fn open_camera_reported(
    path: &str,
    req: &CameraRequest,
    tool: &str,
    quiet: bool,
) -> Result<SystemCamera, CaptureError> {
    let cam = open_camera(path, req)?;
    if !quiet {
        for line in cam.negotiated().report(path) {
            eprintln!("{tool}: {line}");
        }
    }
    Ok(cam)
}

/// The listing of `--list-cameras`: each device with its formats, sizes, rates and
/// controls ([`crate::camera::describe`]).
pub fn list_cameras() -> Result<String, CaptureError> {
    #[cfg(all(feature = "v4l2", target_os = "linux"))]
    {
        Ok(crate::camera::describe(&crate::v4l2::V4l2))
    }
    #[cfg(not(all(feature = "v4l2", target_os = "linux")))]
    {
        let paths = video_device_paths(std::path::Path::new("/dev"));
        if paths.is_empty() {
            Ok(format!("{}\n", crate::camera::no_cameras_message()))
        } else {
            Err(CaptureError::NoCameraSupport)
        }
    }
}

#[cfg(all(feature = "v4l2", target_os = "linux"))]
impl SystemCamera {
    /// What was asked and what the driver set.
    pub fn negotiated(&self) -> &Negotiated {
        self.inner.negotiated()
    }
    /// The device.
    pub fn info(&self) -> &DeviceInfo {
        self.inner.info()
    }
    /// Frames the driver skipped.
    pub fn skipped(&self) -> u64 {
        self.inner.skipped()
    }
    /// Frames dropped as damaged.
    pub fn damaged(&self) -> u64 {
        self.inner.damaged()
    }
    /// Times frames from `epoch` on the device's clock.
    pub fn set_epoch(&mut self, epoch: Duration) {
        self.inner.set_epoch(epoch)
    }
    /// The device clock's time now.
    pub fn clock_now(&self) -> Duration {
        self.inner.clock_now()
    }
}

#[cfg(not(all(feature = "v4l2", target_os = "linux")))]
impl SystemCamera {
    /// What was asked and what the driver set.
    pub fn negotiated(&self) -> &Negotiated {
        match self.never {}
    }
    /// The device.
    pub fn info(&self) -> &DeviceInfo {
        match self.never {}
    }
    /// Frames the driver skipped.
    pub fn skipped(&self) -> u64 {
        match self.never {}
    }
    /// Frames dropped as damaged.
    pub fn damaged(&self) -> u64 {
        match self.never {}
    }
    /// Times frames from `epoch` on the device's clock.
    pub fn set_epoch(&mut self, _epoch: Duration) {
        match self.never {}
    }
    /// The device clock's time now.
    pub fn clock_now(&self) -> Duration {
        match self.never {}
    }
}

impl Iterator for SystemCamera {
    type Item = Result<Frame, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        #[cfg(all(feature = "v4l2", target_os = "linux"))]
        {
            self.inner.next()
        }
        #[cfg(not(all(feature = "v4l2", target_os = "linux")))]
        {
            match self.never {}
        }
    }
}

impl FrameSource for SystemCamera {
    fn fps(&self) -> Option<f64> {
        self.negotiated().actual.fps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_device_names_the_devices_there_are() {
        let e = open_camera("/nonexistent/video9", &CameraRequest::default())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("no camera /nonexistent/video9 ("), "{e}");
    }

    #[cfg(not(all(feature = "v4l2", target_os = "linux")))]
    #[test]
    fn a_build_without_camera_support_says_how_to_get_it() {
        // A path that exists but is no camera: the build is what stops it.
        let e = open_camera("/dev/null", &CameraRequest::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("install libclang-dev") && e.contains("--features v4l2"),
            "{e}"
        );
    }
}
