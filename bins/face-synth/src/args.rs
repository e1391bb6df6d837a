//! Command-line arguments of `face-synth`.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};

/// Generate facecap's synthetic stereo face database with exact ground truth.
///
/// Without options, renders the default database: the procedural head, 3 subjects, the
/// seven expressions (neutral and the six universal ones), a rectified Videre-like rig,
/// 640x480 grey stereo pairs. Every file written is listed in DIR/manifest.json with every
/// parameter and the seed; the same seed and options give byte-identical files.
#[derive(Debug, Parser)]
#[command(name = "face-synth", version, about, long_about)]
pub struct Args {
    /// Output folder (created if missing; existing files of the same names are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Master seed of every random choice.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// Head model: the project's own procedural head, or the ICT-FaceKit head.
    #[arg(long, value_enum, default_value_t = HeadArg::Procedural)]
    pub head: HeadArg,

    /// Folder of the ICT-FaceKit (generic_neutral_mesh.obj, blendshapes.tar.gz,
    /// vertex_indices.json), for --head ict [default: ict-facekit in the shared data
    /// folder: $FACECAP_SHARED, else ../shared/data beside the source tree].
    #[arg(long, value_name = "DIR")]
    pub ict_dir: Option<PathBuf>,

    /// Number of subjects (synthetic identities; subject 0 is the default head).
    #[arg(long, default_value_t = 3)]
    pub subjects: usize,

    /// Expressions to render for every subject (comma-separated: neutral, happiness,
    /// sadness, fear, anger, surprise, disgust; or "all").
    #[arg(long, default_value = "all", value_delimiter = ',')]
    pub expressions: Vec<String>,

    /// Strength of the expressions (1 = the FACS prototype; 0.5 = half).
    #[arg(long, default_value_t = 1.0)]
    pub strength: f64,

    /// Random expression mixtures per subject (training variety).
    #[arg(long, default_value_t = 0)]
    pub mixtures: usize,

    /// Stereo rig: already rectified, or a realistic unrectified rig with distortion.
    #[arg(long, value_enum, default_value_t = RigArg::Rectified)]
    pub rig: RigArg,

    /// Samples per pixel along each axis (anti-aliasing), 1-8.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub supersampling: u32,

    /// Write RGB images instead of grey.
    #[arg(long)]
    pub colour: bool,

    /// Background behind the head.
    #[arg(long, value_enum, default_value_t = BackgroundArg::Textured)]
    pub background: BackgroundArg,

    /// Frames of a webcam tracking sequence of subject 0 (0 = none).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub sequence: usize,

    /// Planar 9x6 chessboard stereo pairs (0 = none).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub chessboards: usize,

    /// Also render the 7x9 (27 mm) chessboard wrapped around a right-angle corner.
    #[arg(long)]
    pub corner_target: bool,

    /// Samples per pixel and axis of the chessboard ray tracer, 1-8 (pixels on an edge get
    /// 4x more per axis).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub board_supersampling: u32,

    /// Render no face pairs (only the sequence and chessboards asked for).
    #[arg(long)]
    pub no_faces: bool,

    /// Landmark scheme of the written shapes: facecap-sparse (both heads), ibug-68 (the
    /// ICT head only, from the kit's vertex_indices.json), or a scheme .toml file.
    #[arg(long, default_value = "facecap-sparse")]
    pub scheme: String,

    /// Write the procedural head of subject 0 (neutral) as a Wavefront .obj to this file.
    #[arg(long, value_name = "FILE")]
    pub export_obj: Option<PathBuf>,

    /// Scale of the face pairs' random head rotations (1: yaw ±6°, pitch ±5°, roll ±4°;
    /// 2.5 covers the clutter sets' ±15°, ±10°, ±10°).
    #[arg(long, default_value_t = 1.0, value_name = "K", value_parser = facecap_cli::non_negative)]
    pub pose_spread: f64,

    /// Also render a clutter set into OUT/clutter: faces of unseen subjects at these face
    /// widths (pixels, about cheek to cheek: 2.25 times the outer-eye-corner distance)
    /// over cluttered backgrounds, with the landmark truth. With --subjects 0, only that.
    #[arg(long, value_name = "PX,...", value_delimiter = ',')]
    pub clutter_sizes: Vec<f64>,

    /// Clutter set: frames per face width.
    #[arg(long, value_name = "N", default_value_t = 20)]
    pub clutter_frames: usize,

    /// Clutter set: also this many frames of its backgrounds with no face in them, in
    /// OUT/clutter-empty (640x480; a tracker should find no face there).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub clutter_empty: usize,

    /// Clutter set: the subjects drawn from, FIRST:COUNT (subject indices of --seed; pick
    /// ones the models under test were not built from).
    #[arg(long, value_name = "FIRST:COUNT", default_value = "10:8")]
    pub clutter_subjects: String,

    /// Clutter set: a folder of background photographs (PNG, JPEG; pictures without
    /// faces) instead of procedural clutter.
    #[arg(long, value_name = "DIR")]
    pub backgrounds: Option<PathBuf>,

    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,

    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum HeadArg {
    Procedural,
    Ict,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RigArg {
    Rectified,
    Unrectified,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackgroundArg {
    Plain,
    Textured,
}
