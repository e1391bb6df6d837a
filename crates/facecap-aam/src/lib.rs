//! Sparse 2D-to-3D Active Appearance Models: building, the `.amf` file, parameter
//! prediction, fitting, tracking and evaluation.
//!
//! The shape model is 3D (x, y from the image, z from stereo, as `stereo-annotate`
//! writes `.asf3d`); the texture model is the 2D image region under the shape's
//! projection; the fitter is the classic linear parameter-prediction search (Cootes,
//! Edwards and Taylor; Stegmann's AAM-API; the facecap thesis chapters 4 and 10). With
//! 2D `.asf` input (z = 0) the same code is an ordinary 2D AAM.
//!
//! | module | owns |
//! |---|---|
//! | [`training`] | training sets: folders/globs of shape files, host images, checks |
//! | [`settings`] | every build option with its default (TOML) |
//! | [`pyramid`] | grey, RGB and edge-feature images and pyramids the models sample |
//! | [`texture`] | photometric normalisation |
//! | [`model`] | shape, texture and combined models per pyramid level; `.amf` sections |
//! | `build` (private: [`AamModel::build`]) | making a model: alignment, PCA, mirrored copies, levels, calibrations |
//! | [`sections`] | the model's `.amf` sections: writing and reading them |
//! | [`calibration`] | the stored detector-box and loss-test calibrations (plain data) |
//! | [`predict`] | displacement experiments, regression / Jacobian prediction matrices |
//! | [`fit`] | the search (section 10.4), coarse to fine; which fitter runs ([`FitterKind`]) |
//! | [`project_out`] | the project-out Gauss-Newton search over shape and pose |
//! | [`init`] | initialisation: from a shape or box, a face detection, or the grid search |
//! | [`detection`] | face detector boxes against the model's pose: calibration, starts, agreement |
//! | [`quality`] | the fit score and the lost/found test, cross-validated at build time |
//! | [`view`] | views of a frame scaled to the model's face size |
//! | [`track`] | the tracker over `facecap-capture`'s frames: tracking state (lost / re-initialise), overlays |
//! | [`measures`] | error measures, statistics, cumulative error distribution |
//! | [`starts`] | evaluation starts: perturbed, deliberately wrong, on the background |
//! | [`eval`] | cross-validation and its report (re-exports `measures` and `starts`) |
//! | [`amf`] | the `.amf` container (magic, version, sections, CRC-32) |
//! | [`synthetic`] | synthetic training sets with known modes (tests and benchmarks) |
//!
//! Architecture invariant: this crate depends only on `facecap-core`, `facecap-detect`
//! (face boxes) and `facecap-capture` (input expansion); it knows nothing of stereo,
//! rendering or command lines; its module graph has no cycles (`tests/modules.rs`).
//!
//! ```
//! use facecap_aam::{AamModel, BuildSettings, FitSettings, Fitter};
//! use facecap_aam::synthetic::{SyntheticSpec, make_training_set};
//!
//! // A small synthetic training set with two known shape modes.
//! let spec = SyntheticSpec { images: 8, ..SyntheticSpec::default() };
//! let set = make_training_set(&spec).unwrap();
//! // The synthetic images are grey, at their own scale.
//! let settings = BuildSettings {
//!     levels: 1,
//!     reference_width: 40,
//!     channels: facecap_aam::TextureChannels::Grey,
//!     face_width: 0.0,
//!     ..BuildSettings::default()
//! };
//! let model = AamModel::build(&set, &settings, &mut |_, _, _| {}).unwrap();
//! assert!(model.shape.n_modes() >= 1);
//!
//! // Fit a training image from its truth, shifted by 2 pixels.
//! let ex = &set.examples[0];
//! let mut fitter = Fitter::new(&model, FitSettings::default());
//! let xy: Vec<_> = ex.shape.points.iter().map(|p| nalgebra::Vector2::new(p.x + 2.0, p.y)).collect();
//! let start = fitter.state_from_xy(&xy).unwrap();
//! let fit = fitter.fit(&ex.pyramid, &start).unwrap();
//! let err = facecap_aam::eval::point_to_point(&fit.shape.xy(), &ex.shape.xy()).unwrap();
//! assert!(err < 1.0, "{err}");
//! ```

pub mod amf;
mod build;
pub mod calibration;
pub mod detection;
pub mod error;
pub mod eval;
pub mod fit;
pub mod init;
mod linalg;
pub mod measures;
pub mod model;
pub mod predict;
pub mod project_out;
pub mod pyramid;
pub mod quality;
pub mod sections;
pub mod settings;
pub mod starts;
pub mod synthetic;
pub mod texture;
pub mod track;
pub mod training;
pub mod view;

pub use error::{AamError, Result};
pub use facecap_core::frame_image::FrameImage;
pub use fit::{FitResult, FitSettings, FitState, Fitter, FitterKind};
pub use model::{AamModel, Pose};
pub use pyramid::{ImagePyramid, TextureChannels};
pub use settings::BuildSettings;
pub use training::TrainingSet;
