//! Camera and stereo calibration from chessboard images.
pub mod calibrate;
pub mod chessboard;
pub mod gray;
pub mod lm;
pub mod model;
pub mod pipeline;
pub mod stereo;
pub mod subpix;
pub mod synthetic;
pub mod zhang;
