//! Camera and stereo calibration from chessboard images, for `stereo-calibrate`.
//!
//! The thesis calibrated with the Videre camera's own software; this crate calibrates any
//! pair of cameras from views of a printed chessboard, with OpenCV's model and OpenCV's
//! figures of merit (on OpenCV's own sample pairs it reproduces OpenCV 4.14's RMS errors
//! to the third decimal).
//!
//! # Pipeline
//! 1. [`chessboard::find_chessboard`]: the inner-corner grid of a board of known size,
//!    in a canonical order, refined by [`subpix::corner_subpix`] (OpenCV's
//!    `cornerSubPix`).
//! 2. [`calibrate::calibrate_camera`]: Zhang's closed-form initialisation
//!    ([`zhang`]), then Levenberg-Marquardt ([`lm`]) over `fx fy cx cy` (skew optional),
//!    `k1 k2 p1 p2 k3` and every view's pose (OpenCV's `calibrateCamera`).
//! 3. [`stereo::stereo_calibrate`]: the right camera's `R`, `T`, refined jointly over all
//!    views with the intrinsics fixed or refined (OpenCV's `stereoCalibrate`).
//! 4. [`pipeline::calibrate_rig`]: all of it for a list of image pairs (detection in
//!    parallel), with the rectification of `facecap-camera` and a
//!    [`pipeline::Report`] (JSON) and text report.
//!
//! The camera model, rig, board size, files and rectification are `facecap-camera`'s
//! ([`facecap_camera::Camera`], [`facecap_camera::StereoRig`], [`BoardSize`],
//! [`facecap_camera::write_calibration`], [`facecap_camera::Rectification`]);
//! [`model`] lays the camera out as a parameter vector for the solvers. The test images
//! (chessboards with known truth) are face-synth's (`facecap_synth::analytic_board`).
//!
//! # Example
//! ```
//! use facecap_calib::chessboard::BoardSize;
//! use facecap_calib::pipeline::{ImagePair, RigOptions, calibrate_rig};
//! use facecap_synth::analytic_board::{BoardModel, RayMap, render, test_poses, test_rig};
//!
//! // Four synthetic pairs of a 9x6 board with 25 mm squares, seen by a known rig.
//! let truth = test_rig();
//! let board = BoardModel::new(BoardSize::new(9, 6), 25.0);
//! let (l, r) = (RayMap::new(&truth.left, truth.image_size), RayMap::new(&truth.right, truth.image_size));
//! let pairs: Vec<ImagePair> = test_poses(&board, 4)
//!     .iter()
//!     .enumerate()
//!     .map(|(i, pose)| ImagePair {
//!         left_name: format!("left{i}.png"),
//!         right_name: format!("right{i}.png"),
//!         left: render(&l, pose, &board, 0.8),
//!         right: render(&r, &truth.right_pose().compose(pose), &board, 0.8),
//!     })
//!     .collect();
//!
//! let cal = calibrate_rig(&pairs, &RigOptions::new(board.size, 25.0)).unwrap();
//! assert_eq!(cal.used.len(), 4);
//! assert!(cal.stereo.rms < 0.1); // pixels
//! assert!((cal.rig().baseline() - truth.baseline()).abs() < 0.5); // millimetres
//! println!("{}", cal.text_report());
//! ```

pub mod calibrate;
pub mod chessboard;
pub mod lm;
pub mod model;
pub mod pipeline;
pub mod stereo;
pub mod subpix;
pub mod zhang;

pub use calibrate::{CalibError, CalibrationOptions, MonoCalibration, calibrate_camera};
pub use chessboard::{
    BoardSize, BoardSizeError, Chessboard, DetectError, DetectorOptions, find_chessboard,
};
pub use pipeline::{ImagePair, Report, RigCalibration, RigError, RigOptions, calibrate_rig};
pub use stereo::{StereoCalibration, StereoOptions, stereo_calibrate};
