//! The errors of frame sources.

use std::path::PathBuf;

/// What goes wrong getting frames. Messages name the file, input or device.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// The inputs could not be expanded ([`crate::inputs`]).
    #[error(transparent)]
    Input(#[from] crate::inputs::InputError),
    /// A frame could not be read or decoded (the message names the file).
    #[error(transparent)]
    Image(#[from] facecap_core::imageops::ImageOpsError),
    /// One side's inputs of a stereo pairing could not be expanded.
    #[error("{side} images: {source}")]
    SideInput {
        /// `left` or `right`.
        side: &'static str,
        /// Why.
        source: crate::inputs::InputError,
    },
    /// No frames: no input given.
    #[error("no frames: no input given")]
    NoFrames,
    /// A frame rate that is not a finite positive number.
    #[error("frame rate must be a finite positive number of frames a second, got {0}")]
    BadFps(f64),
    /// Two lists of a stereo pairing have different lengths.
    #[error("{left} left images but {right} right images: they are paired in sorted order")]
    PairCount {
        /// Left images.
        left: usize,
        /// Right images.
        right: usize,
    },
    /// One side of a stereo source ended before the other.
    #[error("one side of the stereo pair ended at frame {index}, the other did not")]
    PairEnded {
        /// The first pair with a missing frame.
        index: u64,
    },
    /// A naming rule that is not `LEFT:RIGHT`.
    #[error("naming rule '{0}' must be LEFT:RIGHT with two different non-empty tokens, e.g. -L:-R")]
    NamingRule(String),
    /// A left file name with none of the rules' left tokens.
    #[error("{}: the file name has none of the left tokens {tokens:?} (set the naming rule)", left.display())]
    NoLeftToken {
        /// The left file.
        left: PathBuf,
        /// The tokens looked for.
        tokens: Vec<String>,
    },
    /// A tool a source runs is not installed.
    #[error("{tool} is not installed: {hint}")]
    MissingTool {
        /// The program.
        tool: &'static str,
        /// What it is for and how to install it.
        hint: &'static str,
    },
    /// A video file that cannot be read (the message says why).
    #[error("{}: {message}", path.display())]
    Video {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// No right file exists under any rule.
    #[error("no right image: tried {}", tried.join(", "))]
    NoRightImage {
        /// The names tried.
        tried: Vec<String>,
    },
    /// A camera that cannot be used as asked (the message says why).
    #[error("camera {device} {message}")]
    Camera {
        /// The device.
        device: String,
        /// What is wrong.
        message: String,
    },
    /// No device at the path.
    #[error("no camera {device} ({})", cameras_here(found))]
    NoCamera {
        /// The path asked for.
        device: String,
        /// The devices there are.
        found: Vec<String>,
    },
    /// A camera stopped delivering frames (the source ends).
    #[error("camera {device} stopped: {reason}")]
    CameraStopped {
        /// The device.
        device: String,
        /// Why.
        reason: String,
    },
    /// One frame was dropped (damaged or undecodable); the source goes on.
    #[error("camera {device}: frame {index} dropped: {reason}")]
    DroppedFrame {
        /// The device.
        device: String,
        /// The frame's index.
        index: u64,
        /// Why.
        reason: String,
    },
    /// The program was built without a camera library.
    #[error(
        "this program was built without camera support: install libclang-dev and build with the v4l2 feature (cargo install --path bins/aam-track --features v4l2)"
    )]
    NoCameraSupport,
    /// A frame of a side-by-side stereo camera that cannot be split.
    #[error(
        "frame {index} is {width} pixels wide: a side-by-side stereo frame needs an even width"
    )]
    OddSideBySide {
        /// The frame.
        index: u64,
        /// Its width.
        width: usize,
    },
    /// A recording's manifest that cannot be read (the message names the line).
    #[error("{}: {message}", path.display())]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl CaptureError {
    /// Whether this error is one dropped frame of a source that goes on (a live camera's
    /// damaged frame), rather than the end of the source.
    pub fn is_dropped_frame(&self) -> bool {
        matches!(self, CaptureError::DroppedFrame { .. })
    }
}

fn cameras_here(found: &[String]) -> String {
    if found.is_empty() {
        crate::camera::no_cameras_message()
            .trim_start_matches("no cameras: ")
            .to_string()
    } else {
        format!("cameras here: {}", found.join(", "))
    }
}
