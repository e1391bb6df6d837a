//! Cameras and stereo rigs for facecap: the camera model and its lens distortion, stereo
//! rigs, the calibration files (Videre SVS `.ini`, OpenCV FileStorage YAML),
//! rectification and triangulation (thesis chapter 3). Below stereo matching,
//! calibration and the synthetic generator, which all see the same camera.
//!
//! Architecture invariant: only `facecap-core` below it (its grey images, for
//! rectifying and undistorting images); knows no matching, no landmarks, no AAM.
//!
//! # API summary
//!
//! **Camera model** ([`camera`]); conventions: camera frame x right, y down, z forward;
//! pixel centres at integers, (0, 0) the centre of the top-left pixel (as OpenCV).
//! * [`Intrinsics`] `{ fx, fy, cx, cy, skew }`: `matrix()` (K), `from_matrix(&K)`,
//!   `to_pixel(normalised)`, `to_normalised(pixel)`.
//! * [`Distortion`] `{ k1, k2, p1, p2, k3 }` (OpenCV order; SVS kappa1-3 = k1-3, tau1-2 =
//!   p1-p2): `NONE`, `from_array([f64; 5])`, `to_array()`, `distort(n)`, `undistort(n)`
//!   (Newton, to machine precision).
//! * [`Camera`] `{ intrinsics, distortion }`: `new`, `pinhole(fx, fy, cx, cy)`, `k()`,
//!   `project(&X_cam) -> Option<pixel>`, `project_normalised(n)`,
//!   `project_from(&Pose, &X)`, `undistort_point(pixel) -> normalised`,
//!   `undistort_pixel(pixel) -> pixel`, `ray(pixel) -> unit Vector3`,
//!   `undistort_image(&ImageF32, new_k, fill)`.
//! * [`Pose`] `{ rotation, translation }` (`X_cam = R X_ref + t`): `identity`,
//!   `from_rodrigues`, `transform`, `inverse`, `compose`; [`rodrigues`],
//!   [`rodrigues_inverse`].
//!
//! **Rig** ([`rig`]): [`StereoRig`] `{ left: Camera, right: Camera, rotation: Matrix3,
//! translation: Vector3 (mm), image_size: ImageSize { width, height } }` with OpenCV's
//! `X_right = R X_left + T` (so `T.x` is about minus the baseline). Methods:
//! `right_pose()`, `baseline()`, `right_centre()`, `left_projection()` (`K1 [I|0]`),
//! `right_projection()` (`K2 [R|T]`), `essential()`, `fundamental()`,
//! `project(&X_left) -> (Option<px>, Option<px>)`, `validate()`.
//!
//! **Files** ([`files`]): [`read_calibration`]`(path) -> CalibrationFile { rig,
//! rectification: Option<Rectification> }`, [`write_calibration`]`(path, &CalibrationFile)`,
//! [`read_rig`], [`write_rig`] (atomic; format by extension: `.ini` Videre SVS,
//! `.yml`/`.yaml` OpenCV FileStorage); [`files::to_string`]`(&CalibrationFile, CalibFormat)`;
//! lower level [`files::svs::parse`], [`files::svs::to_string`],
//! [`files::opencv::OpenCvCalibration`] (`M1 D1 M2 D2` required, `R T R1 R2 P1 P2 Q
//! image_size` optional; `parse`, `to_rig`, `to_calibration`, `from_rig`, `Display` writes)
//! and [`files::opencv::YamlDoc`] (generic `!!opencv-matrix` reader). Errors:
//! [`CalibFileError`], naming the key (and SVS section) at fault.
//!
//! **Rectification** ([`rectify`]): [`Rectification`] `{ r1, r2, p1, p2, q, image_size }`
//! from [`Rectification::compute`]`(&rig, &RectifyOptions)` (Bouguet, as OpenCV's
//! `stereoRectify`) or `from_matrices`; point and image (or row-strip) rectification.
//!
//! **Calibration targets** ([`board`]): [`BoardSize`] `{ cols, rows }` (inner
//! corners; `FromStr` of `9x6`, [`BoardSizeError`]), `object_points(square)` in detection
//! order.
//!
//! **Triangulation** ([`triangulate`]): `reproject(&Q, x, y, d)`, `triangulate_dlt(&P1,
//! &P2, x1, x2)`, `reprojection_error`.
//!
//! **Test data** ([`synthetic`]): example rigs (rectified and unrectified, with
//! distortion) and ray-cast textured scenes with exact ground truth.
//!
//! # Example
//! ```
//! use facecap_camera::{Rectification, RectifyOptions, StereoRig, synthetic};
//! use nalgebra::Vector3;
//!
//! let rig: StereoRig = synthetic::unrectified_rig();
//! let rect = Rectification::compute(&rig, &RectifyOptions::default()).unwrap();
//! let x = Vector3::new(10.0, -20.0, 600.0); // mm, left camera frame
//! let (l, r) = rig.project(&x);
//! let (ql, qr) = (rect.rectify_left_point(&rig, l.unwrap()), rect.rectify_right_point(&rig, r.unwrap()));
//! assert!((ql.y - qr.y).abs() < 1e-6); // same row after rectification
//! let back = rect.reproject(ql.x, ql.y, ql.x - qr.x).unwrap(); // rectified left frame
//! assert!((rect.r1.transpose() * back - x).norm() < 1e-6);
//! ```

pub mod board;
pub mod camera;
pub mod files;
pub mod rectify;
pub mod rig;
pub mod synthetic;
pub mod triangulate;

pub use board::{BoardSize, BoardSizeError};
pub use camera::{Camera, Distortion, Intrinsics, Pose, rodrigues, rodrigues_inverse};
pub use files::{
    CalibFileError, CalibFormat, CalibrationFile, read_calibration, read_rig, write_calibration,
    write_rig,
};
pub use rectify::{Rectification, RectifyError, RectifyOptions};
pub use rig::{ImageSize, RigInvalid, StereoRig};
