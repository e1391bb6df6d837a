//! Where facecap's frames and files come from.
//!
//! | module | what |
//! |---|---|
//! | [`inputs`] | the one expansion of the folders, files and glob patterns a user names, used by every tool |
//! | [`frame`] | [`Frame`] (image, name, index, timestamp, origin), the [`FrameSource`] trait, [`ImageFiles`] |
//! | [`decode`] | camera pixel formats (YUYV, MJPG with or without Huffman tables, GREY) to frame images |
//! | [`camera`] | cameras as frame sources: mode negotiation, controls, buffers to frames, errors, over the [`camera::Device`] trait |
//! | [`system`] | this machine's cameras ([`open_camera`], [`open_camera_reported`], [`list_cameras`]): V4L2 with the `v4l2` feature |
//! | [`pace`] | a finished source played as a camera delivers ([`Paced`]: frames at their times, missed ones skipped) |
//! | [`pairing`] | two cameras paired by their timestamps ([`TimePaired`]), one side-by-side camera split ([`SideBySide`]) |
//! | [`record`] | recordings: a source kept as PNGs plus a manifest of times ([`Recorder`]), replayed exactly ([`Recording`]) |
//! | [`stereo`] | [`StereoFrame`], the [`StereoSource`] trait, [`StereoFiles`] (sorted lists or [`NamingRule`]s), [`Paired`] |
//!
//! Cameras and video files (issue #15) are frame sources of the same traits.
//!
//! Architecture invariant: `facecap-core` only (its frame images); knows no model,
//! landmark scheme, stereo geometry or GPU.

pub mod camera;
pub mod decode;
pub mod error;
pub mod frame;
pub mod inputs;
pub mod pace;
pub mod pairing;
pub mod record;
pub mod stereo;
pub mod system;
#[cfg(all(feature = "v4l2", target_os = "linux"))]
pub mod v4l2;
pub mod video;

pub use camera::{Camera, CameraRequest, ControlSpec};
pub use decode::{DecodeError, PixelFormat, decode};
pub use error::CaptureError;
pub use frame::{Frame, FrameList, FrameOrigin, FrameSource, ImageFiles};
pub use inputs::{FileKind, InputError, expand, expand_one};
pub use pace::Paced;
pub use pairing::{PairingStats, SideBySide, TimePaired};
pub use record::{Recorder, Recording, is_recording};
pub use stereo::{
    LeftView, NamingRule, Paired, StereoFiles, StereoFrame, StereoSource, find_right_file,
};
pub use system::{CAMERA_SUPPORT, SystemCamera, list_cameras, open_camera, open_camera_reported};
pub use video::{VideoFile, VideoInfo, is_video, write_grey_video};
