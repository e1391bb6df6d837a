//! Where facecap's inputs come from. Today: [`inputs`], the one expansion of the folders,
//! files and glob patterns a user names on a command line, used by every tool
//! (`aam-build`, `aam-track`, `stereo-annotate`, `stereo-calibrate`). Frames, frame
//! sources, cameras and stereo pairs move here next (issue #12, item 3).
//!
//! Architecture invariant: no facecap crate; knows no model, landmark scheme or
//! image format, only paths.

pub mod inputs;

pub use inputs::{FileKind, InputError, expand, expand_one};
