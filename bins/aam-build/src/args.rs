//! Command-line arguments of `aam-build`.

use facecap_cli::positive;
use std::path::PathBuf;

use clap::{Args, Parser, ValueEnum};

/// Build options shared by `aam-build` and `aam-build eval`. Every option overrides the
/// `--config` file, which overrides the defaults (see `--print-config`).
#[derive(Debug, Clone, Args)]
pub struct BuildOpts {
    /// TOML file with build settings (the role of AAM-API's .acf; see --print-config).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Pyramid levels, one model each [default 4].
    #[arg(long)]
    pub levels: Option<usize>,
    /// Level-0 reference frame width in pixels [default 90].
    #[arg(long, value_name = "PX")]
    pub reference_width: Option<usize>,
    /// Fraction of shape variance kept [default 0.95].
    #[arg(long, value_name = "F")]
    pub shape_variance: Option<f64>,
    /// Fraction of texture variance kept [default 0.95].
    #[arg(long, value_name = "F")]
    pub texture_variance: Option<f64>,
    /// Fraction of combined variance kept [default 0.95].
    #[arg(long, value_name = "F")]
    pub combined_variance: Option<f64>,
    /// Parameter prediction [default jacobian].
    #[arg(long, value_enum)]
    pub prediction: Option<Prediction>,
    /// Texture region [default shape].
    #[arg(long, value_enum)]
    pub region: Option<Region>,
    /// Photometric normalisation [default standardise].
    #[arg(long, value_enum)]
    pub normalisation: Option<Normalisation>,
    /// Texture channels [default edge].
    #[arg(long, value_enum)]
    pub channels: Option<Channels>,
    /// Triangulation file (0-based triangles, one per line) instead of Delaunay.
    #[arg(long, value_name = "FILE")]
    pub triangulation: Option<PathBuf>,
    /// Landmark scheme (imm-73, cootes-58, facecap-sparse, ibug-68 or a TOML file).
    #[arg(long)]
    pub scheme: Option<String>,
    /// Use at most this many images for the displacement experiments (0 = all).
    #[arg(long, value_name = "N")]
    pub max_experiment_images: Option<usize>,
    /// Also train on every image mirrored left to right, and fail if the landmarks do not
    /// pair up [default: mirror when they pair up, as every built-in scheme does].
    #[arg(long, conflicts_with = "no_mirror")]
    pub mirror: bool,
    /// Do not train on mirrored images.
    #[arg(long)]
    pub no_mirror: bool,
    /// Rescale every training image so its face (the landmarks' bounding-box width) is
    /// this many pixels wide, cropped around the face (0: as they are) [default 90].
    #[arg(long, value_name = "PX")]
    pub face_width: Option<f64>,
    /// Folds of the loss test's cross-validation by person (0: no calibration; the
    /// test then uses values measured on IMM) [default 5].
    #[arg(long, value_name = "N")]
    pub loss_folds: Option<usize>,
    /// A training image's person is its file name up to this string, for the loss
    /// test's folds ('' = every image its own person) [default _].
    #[arg(long, value_name = "STR")]
    pub person_separator: Option<String>,
    /// Do not measure where the face detector's boxes sit on the training faces.
    #[arg(long)]
    pub no_detector_calibration: bool,
}

/// `--prediction`.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Prediction {
    /// Mean Jacobian, R = (GᵀG)⁻¹Gᵀ.
    Jacobian,
    /// Least-squares regression of displacements on texture differences.
    Regression,
}

/// `--region`.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Region {
    /// Delaunay triangles minus holes.
    Shape,
    /// The convex hull.
    ConvexHull,
}

/// `--channels`.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Channels {
    /// One grey (luma) value per pixel.
    Grey,
    /// Red, green and blue per pixel (three times the samples).
    Rgb,
    /// Edge features: the grey gradient, normalised (two values per pixel)
    Edge,
}

/// `--normalisation`.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Normalisation {
    /// Zero mean, unit variance.
    Standardise,
    /// Aligned to the mean texture (AAM-API).
    AlignToMean,
}

/// aam-build [OPTIONS] <TRAINING>... -o model.amf
///
/// Also: `aam-build describe model.amf` and `aam-build eval ...` (see their --help).
#[derive(Debug, Parser)]
#[command(name = "aam-build", version, about)]
pub struct BuildCli {
    /// Training shapes: folders, .asf/.asf3d/.pts files or globs; each names its host image.
    #[arg(required_unless_present = "print_config")]
    pub training: Vec<String>,
    /// The model file to write.
    #[arg(
        short,
        long,
        value_name = "MODEL.amf",
        required_unless_present = "print_config"
    )]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub build: BuildOpts,
    /// Print the effective settings as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// aam-build describe model.amf: a readable summary of a model.
#[derive(Debug, Parser)]
#[command(name = "aam-build describe")]
pub struct DescribeCli {
    /// The model.
    pub model: PathBuf,
}

/// aam-build eval: cross-validation of model building and fitting on annotated images.
#[derive(Debug, Parser)]
#[command(name = "aam-build eval")]
pub struct EvalCli {
    /// Annotated images (folders, files or globs of shape files).
    #[arg(required = true)]
    pub training: Vec<String>,
    /// Output folder: table.md, fits.csv, ced.svg, ced-normalised.svg.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Leave groups out: group = file stem before this separator (IMM: "_" gives persons).
    #[arg(long, value_name = "SEP", conflicts_with = "leave_one_out")]
    pub groups_before: Option<String>,
    /// Leave one image out (the default when no --groups-before is given).
    #[arg(long)]
    pub leave_one_out: bool,
    /// Also fit from the automatic initialiser.
    #[arg(long)]
    pub auto: bool,
    /// Do not fit from the perturbed starts (use with --auto).
    #[arg(long)]
    pub no_perturbed: bool,
    /// Evaluate the loss test: every fold model cross-validates its own, the held-out
    /// images are also fitted from deliberately wrong starts (half a face off, wrong
    /// scale, on the background), and loss.md tabulates the verdicts.
    #[arg(long)]
    pub loss_test: bool,
    /// Maximum search iterations per level.
    #[arg(long, default_value_t = 30)]
    pub max_iterations: usize,
    /// Stop a level when an accepted step improves the error by less than this fraction.
    #[arg(long, default_value_t = 1e-3, value_parser = facecap_cli::non_negative)]
    pub tolerance: f64,
    /// Robust search: Huber error with threshold K times the model's training residual
    /// RMS, residuals clipped for the prediction (1.5 is a good value; default off).
    #[arg(long, value_name = "K", value_parser = positive)]
    pub robust: Option<f64>,
    /// The search algorithm: combined (the learnt predictor, default), project-out
    /// (Gauss-Newton over shape and pose with the texture modes projected out, the
    /// Jacobian measured at every iteration) or combined+project-out (the first, then the
    /// second from its result at every level). BENCHMARKS.md compares them.
    #[arg(long, value_name = "NAME", default_value = "combined", value_parser = facecap_aam::FitterKind::parse)]
    pub fitter: facecap_aam::FitterKind,
    /// Weight of the project-out search's shape prior (1 = the MAP weight with the
    /// training residual as independent pixel noise).
    #[arg(long, value_name = "W", default_value_t = 100.0, value_parser = facecap_cli::non_negative)]
    pub shape_prior: f64,
    /// Table title.
    #[arg(long, default_value = "evaluation")]
    pub title: String,
    #[command(flatten)]
    pub build: BuildOpts,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}
