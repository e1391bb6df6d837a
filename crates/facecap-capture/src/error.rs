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
}
