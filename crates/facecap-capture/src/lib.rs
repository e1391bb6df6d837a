//! Where facecap's frames and files come from.
//!
//! | module | what |
//! |---|---|
//! | [`inputs`] | the one expansion of the folders, files and glob patterns a user names, used by every tool |
//! | [`frame`] | [`Frame`] (image, name, index, timestamp, origin), the [`FrameSource`] trait, [`ImageFiles`] |
//! | [`decode`] | camera pixel formats (YUYV, MJPG with or without Huffman tables, GREY) to frame images |
//! | [`stereo`] | [`StereoFrame`], the [`StereoSource`] trait, [`StereoFiles`] (sorted lists or [`NamingRule`]s), [`Paired`] |
//!
//! Cameras and video files (issue #15) are frame sources of the same traits.
//!
//! Architecture invariant: `facecap-core` only (its frame images); knows no model,
//! landmark scheme, stereo geometry or GPU.

pub mod decode;
pub mod error;
pub mod frame;
pub mod inputs;
pub mod stereo;
pub mod video;

pub use decode::{DecodeError, PixelFormat, decode};
pub use error::CaptureError;
pub use frame::{Frame, FrameOrigin, FrameSource, ImageFiles};
pub use inputs::{FileKind, InputError, expand, expand_one};
pub use stereo::{NamingRule, Paired, StereoFiles, StereoFrame, StereoSource, find_right_file};
pub use video::{VideoFile, VideoInfo, is_video, write_grey_video};
