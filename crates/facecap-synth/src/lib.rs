//! facecap-synth: a synthetic stereo face database with exact ground truth, rendered on
//! the CPU.
//!
//! The thesis trains its sparse 2D-to-3D AAM on a small stereo face database (three
//! people, six universal expressions plus neutral, a Videre stereo head). No such data with
//! calibration is available, so this crate makes it, with ground truth for every stage of
//! the pipeline (`stereo-calibrate`, `stereo-annotate`, `aam-build`, `aam-track`,
//! `puppet-render`):
//!
//! * heads: the project's own [`procedural`] head (edge loops around eyes and mouth,
//!   separate lips, eyeballs, teeth) and the [`ict`] ICT-FaceKit head with its blendshapes;
//! * [`expression`]s as FACS action-unit recipes, [`head::Subject`]s (identities),
//!   [`albedo`] (procedural skin, brows, lips, eyes), Lambertian light;
//! * the deterministic z-buffer [`raster`]izer with supersampling, virtual cameras
//!   ([`rig`]), [`scene`]s with landmark ground truth and visibility;
//! * [`chessboard`] scenes ray traced through the lens model for calibration tests;
//! * the [`database`] generator that writes PNGs, `.asf`, `.asf3d`, ground-truth JSON,
//!   calibration files and a manifest ([`output`]).
//!
//! Conventions: millimetres; the left camera's frame is the reference (x right, y down,
//! z forward); pixel centres at integer coordinates with the top-left pixel's centre at
//! (0, 0); the camera model is facecap-stereo's (OpenCV's Brown-Conrady distortion).
//! Everything random comes from seeded streams ([`rng`]), so a seed gives byte-identical
//! files.
//!
//! # Ground truth and files
//! The landmarks are mesh vertices; their 2D truth is the same projection call the
//! rasterizer makes ([`scene`]), so reprojecting the written 3D points through the written
//! calibration gives the written pixels to rounding (about 1e-13 px in the tests). Per
//! face pair the [`database`] writes `NAME.left.png`, `NAME.right.png`, `NAME.asf` (left
//! landmarks, AAM-API relative coordinates), `NAME.asf3d` (the true training shape, see
//! [`output::training_shape`]: the thesis's aspect-ratio step exactly as `stereo-annotate`
//! applies it) and `NAME.gt.json` ([`database::FaceTruthFile`]: 3D landmarks in mm in the
//! left camera frame, pixels and visibility per view, weights, pose, light); per database
//! `rig.ini` (SVS), `rig.yml` (OpenCV), the scheme `.toml` and `manifest.json`
//! ([`database::Manifest`]: every parameter, the seed, the subjects, every file).
//!
//! ```
//! use facecap_synth::expression::Expression;
//! use facecap_synth::head::{Head, ProceduralFace, Subject};
//! use facecap_synth::raster::RenderOptions;
//! use facecap_synth::rig::videre_rectified;
//! use facecap_synth::scene::{HeadPose, Look, render_shot, stereo_views};
//!
//! let face = ProceduralFace::new(&Subject::generate(1, 0));
//! let names = vec!["left_eye_outer".to_string(), "mouth_right_corner".to_string()];
//! let ids: Vec<u32> = names.iter().map(|n| face.landmark(n).unwrap()).collect();
//! let rig = videre_rectified();
//! let look = Look {
//!     light: Default::default(),
//!     background: Default::default(),
//!     options: RenderOptions { supersampling: 1, band_rows: 16 },
//! };
//! let shot = render_shot(&face, &names, &ids, &Expression::Happiness.weights(1.0),
//!     &HeadPose::facing(44.5, 15.0, 450.0), &stereo_views(&rig), &look);
//! // The left eye (subject's left) is on the image's right of the mouth's right corner.
//! assert!(shot.truth.pixels[0][0][0] > shot.truth.pixels[0][1][0]);
//! assert!(shot.truth.visible[0].iter().all(|&v| v));
//! ```

use std::path::PathBuf;

pub mod albedo;
pub mod analytic_board;
pub mod camera;
pub mod chessboard;
pub mod clutter;
pub mod database;
pub mod expression;
pub mod head;
pub mod ict;
pub mod output;
pub mod procedural;
pub mod raster;
pub mod rig;
pub mod rng;
pub mod scene;

/// Errors of the generator; each names the file or the value at fault.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: missing: {what}", path.display())]
    MissingData { path: PathBuf, what: String },
    #[error("{}: cannot encode image: {message}", path.display())]
    Image { path: PathBuf, message: String },
    #[error("{0}")]
    Format(String),
    #[error("invalid parameter: {0}")]
    Invalid(String),
    #[error("cannot set up the worker threads: {0}")]
    Threads(String),
}

/// Sets the number of worker threads of the global pool (call before any rendering).
pub fn set_threads(n: usize) -> Result<(), SynthError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global()
        .map_err(|e| SynthError::Threads(e.to_string()))
}
