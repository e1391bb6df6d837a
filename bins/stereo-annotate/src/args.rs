//! Command-line arguments.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// Stereo annotation: landmarks clicked in the left images of calibrated stereo pairs
/// become 3D training shapes (.asf3d), thesis chapter 9.
#[derive(Debug, Parser)]
#[command(name = "stereo-annotate", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Match, triangulate and write one .asf3d per stereo pair.
    Batch(BatchArgs),
    /// The annotation window: click the landmarks in the left images of a folder of
    /// stereo pairs, correct the matches, save .asf/.asf3d (needs a display; under Xvfb
    /// on a headless machine).
    Gui(GuiArgs),
    /// The thesis's test of the aspect-ratio assumption (section 12.4, Table 12.6):
    /// Mahalanobis distance of each 2D shape's height/width ratio to the 3D shapes'.
    AspectTest(PairsArgs),
}

#[derive(Debug, Args)]
pub struct PairsArgs {
    /// Calibration file: Videre SVS .ini or OpenCV FileStorage .yml/.yaml.
    #[arg(long)]
    pub calib: PathBuf,

    /// Left-image landmark files (.asf or .pts), globs (quote them) or folders.
    #[arg(long = "left-landmarks", required = true, num_args = 1..)]
    pub left_landmarks: Vec<String>,

    /// How right image names follow from left ones, LEFT:RIGHT (repeatable; default
    /// tries -L:-R, _L:_R, -l:-r, _l:_r, .left:.right, left:right, Left:Right, LEFT:RIGHT).
    #[arg(long = "naming")]
    pub naming: Vec<String>,

    /// Matching window side in pixels (odd, 3 to 101).
    #[arg(long, default_value_t = 21)]
    pub window: usize,

    /// Depth range searched, NEAR:FAR in mm (sets the disparity range; the default when
    /// neither --min-disparity nor --max-disparity is given: 300:900, faces at arm's length).
    #[arg(long, value_name = "NEAR:FAR", conflicts_with_all = ["min_disparity", "max_disparity"])]
    pub depth_range: Option<String>,

    /// Smallest disparity searched (pixels; with --max-disparity instead of a depth range;
    /// default 0).
    #[arg(long, allow_hyphen_values = true)]
    pub min_disparity: Option<i32>,

    /// Largest disparity searched (pixels; default 64).
    #[arg(long, allow_hyphen_values = true)]
    pub max_disparity: Option<i32>,

    /// Points below this confidence (0..1) are rejected and fail their pair.
    #[arg(long, default_value_t = 0.1, value_parser = facecap_cli::fraction)]
    pub min_confidence: f64,

    /// Use landmarks below --min-confidence anyway (each is reported as a warning)
    /// instead of failing their pair.
    #[arg(long)]
    pub use_low_confidence: bool,

    /// Window comparison.
    #[arg(long, value_enum, default_value_t = Cost::Gradient)]
    pub cost: Cost,

    /// Ignore the calibration file's rectification and compute Bouguet's.
    #[arg(long)]
    pub recompute_rectification: bool,
}

#[derive(Debug, Args)]
pub struct GuiArgs {
    /// Folder of stereo pairs (left and right images named by a --naming rule).
    #[arg(default_value = ".")]
    pub folder: PathBuf,

    /// Calibration file: Videre SVS .ini or OpenCV FileStorage .yml/.yaml [default:
    /// rig/calib/calibration/stereo .ini/.yml in the folder or the one above].
    #[arg(long)]
    pub calib: Option<PathBuf>,

    /// Landmark scheme: a built-in name or a .toml file.
    #[arg(long, default_value = "facecap-sparse")]
    pub scheme: String,

    /// Where the .asf, .asf3d, .matches.json and autosave files go [default: the folder].
    #[arg(long)]
    pub out: Option<PathBuf>,

    /// An AAM (.amf) with the scheme's landmarks, to start each pair from its fit of the
    /// left image.
    #[arg(long)]
    pub model: Option<PathBuf>,

    /// How right image names follow from left ones, LEFT:RIGHT (repeatable; default as
    /// for batch).
    #[arg(long = "naming")]
    pub naming: Vec<String>,

    /// Depth range searched, NEAR:FAR in mm.
    #[arg(long, value_name = "NEAR:FAR", default_value = "300:900")]
    pub depth_range: String,

    /// Matching window side in pixels (odd, 3 to 101).
    #[arg(long, default_value_t = 21)]
    pub window: usize,

    /// Window size, WxH.
    #[arg(long, default_value = "1400x800")]
    pub size: String,

    /// What draws the window: wgpu on a GPU, OpenGL (Mesa's llvmpipe) without one
    /// (auto), or as chosen.
    #[arg(long, default_value = "auto", value_name = "auto|wgpu|gl")]
    pub renderer: facecap_render::WindowRenderer,

    /// Benchmark: redraw this many frames as fast as possible (the 3D view turning),
    /// print the time a frame took and close (BENCHMARKS.md).
    #[arg(long, value_name = "N", hide = true)]
    pub bench_frames: Option<u32>,
}

#[derive(Debug, Args)]
pub struct BatchArgs {
    #[command(flatten)]
    pub pairs: PairsArgs,

    /// Output folder (default: beside each landmark file).
    #[arg(long)]
    pub out: Option<PathBuf>,

    /// Write the per-pair, per-point results as JSON to this file instead of printing them.
    #[arg(long)]
    pub json: Option<PathBuf>,

    /// Print only the summary, failures and the number of landmark warnings.
    #[arg(long, short)]
    pub quiet: bool,

    /// Complete the pairs from a shape prior: the completely matched pairs make a robust
    /// mean 3D face, and every landmark that did not match (or matched far from it) gets
    /// its depth from it, with a warning, instead of failing its pair.
    #[arg(long, conflicts_with = "use_low_confidence")]
    pub fill_from_prior: bool,

    /// With --fill-from-prior: an accepted landmark farther than this from the aligned
    /// prior (mm) is replaced too.
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 25.0,
        requires = "fill_from_prior",
        value_parser = facecap_cli::positive
    )]
    pub prior_outlier_mm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Cost {
    /// SSD of x and y gradients (the thesis's choice).
    Gradient,
    /// SSD of grey values.
    Grey,
    /// 1 - ZNCC of the gradients (tolerates a gain difference between the cameras).
    Zncc,
}
