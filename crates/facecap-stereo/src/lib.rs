//! Stereo annotation for facecap: gradient-domain landmark matching along rectified rows,
//! the annotation of a stereo pair (match, triangulate, the thesis's aspect-ratio step
//! into an `.asf3d` training shape), the batch over files and its shape prior (thesis
//! chapter 9). Cameras, rigs, calibration files, rectification and triangulation are
//! `facecap-camera`'s; images are `facecap-core`'s.
//!
//! # API summary
//!
//! **Matching** ([`matching`]): [`matching::Matcher`]`::new(&left_view, &right_view,
//! MatchParams)` over any [`matching::View`] (a rectified `facecap_core` `ImageF32`, or
//! [`matching::RectifiedView`] which samples the original image through the
//! rectification, so only the pixels the windows need are ever rectified);
//! `match_point(p) -> PointMatch { left, disparity, cost, second_cost, confidence,
//! normalised_cost, status }`, `match_points`, `cost_curve`. [`matching::MatchParams`]
//! `{ window: 21, min_disparity: 0, max_disparity: 64, min_confidence: 0.1, cost:
//! GradientSsd | GreySsd | GradientZncc, weight_sigma: 3.0, shifted_windows: false }`,
//! `with_depth_range(&rect, near, far, margin)`. [`matching::MatchStatus`]: `Accepted`,
//! `LowConfidence`, `AtRangeLimit`, `OutOfImage`, `NoTexture`.
//!
//! **Pipeline** ([`annotate`], [`batch`]): [`annotate::StereoAnnotator`]`::new(rig,
//! Option<Rectification>, AnnotateOptions)`, `annotate(&left, &right, &landmarks_px) ->
//! PairResult`, `training_shape(&left, &right, &Shape2) -> (Shape3, PairResult)`;
//! [`batch::run_pair`], [`facecap_capture::NamingRule`] (`-L:-R`, `.left:.right`, ...),
//! [`batch::PairReport`] (what `stereo-annotate batch --json` writes),
//! [`batch::complete_from_prior`] (`--fill-from-prior`: missing and outlying depths from
//! the batch's robust mean face, [`prior::ShapePrior`]).
//!
//! **Images** are `facecap_core`'s grey `ImageF32` (the one grey rule, Rec. 601 luma;
//! sampled with [`facecap_core::imageops::Border::Nothing`]: no value outside the image,
//! so nothing is matched against invented pixels). Test rigs and scenes are
//! `facecap_camera::synthetic`'s.

pub mod annotate;
pub mod batch;
pub mod matching;
pub mod prior;
pub mod session;
