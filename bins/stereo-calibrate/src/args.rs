//! Command-line arguments of `stereo-calibrate`.

use std::path::PathBuf;

use clap::Parser;
use facecap_calib::chessboard::BoardSize;

/// Calibrate a stereo rig from pairs of chessboard images.
///
/// Left and right images are paired in sorted order. Views where the full board is not
/// found are reported by name and skipped. Writes the calibration (`.ini`: Videre SVS,
/// `.yml`/`.yaml`: OpenCV FileStorage) that `stereo-annotate` reads.
#[derive(Debug, Parser)]
#[command(name = "stereo-calibrate", version, about, long_about = None)]
pub struct Args {
    /// Inner corners of the chessboard, COLSxROWS (e.g. 9x6 for a board of 10x7 squares).
    #[arg(long, value_parser = parse_board)]
    pub board: BoardSize,

    /// Side of a square in millimetres (a trailing `mm` is accepted).
    #[arg(long, value_parser = parse_square)]
    pub square: f64,

    /// Left images: a folder, a glob pattern (quote it), or several files.
    #[arg(long, required = true, num_args = 1..)]
    pub left: Vec<String>,

    /// Right images: a folder, a glob pattern (quote it), or several files.
    #[arg(long, required = true, num_args = 1..)]
    pub right: Vec<String>,

    /// The calibration file to write (format by extension: .ini or .yml/.yaml).
    #[arg(long)]
    pub out: PathBuf,

    /// Also write the calibration as OpenCV YAML here.
    #[arg(long)]
    pub yaml: Option<PathBuf>,

    /// Write the JSON report here.
    #[arg(long)]
    pub json: Option<PathBuf>,

    /// Write rectified pairs (side by side, with horizontal lines) into this folder.
    #[arg(long)]
    pub rectify_dir: Option<PathBuf>,

    /// Refine the intrinsics in the stereo step too (default: fixed, as OpenCV's
    /// CALIB_FIX_INTRINSIC).
    #[arg(long)]
    pub refine_intrinsics: bool,

    /// Fit the skew K[0][1] (default: zero skew, as OpenCV).
    #[arg(long)]
    pub skew: bool,

    /// Do not fit k3 (the sixth-order radial term).
    #[arg(long)]
    pub no_k3: bool,

    /// Do not fit the tangential distortion p1 p2.
    #[arg(long)]
    pub no_tangential: bool,

    /// Subpixel corner refinement: `opencv` (cornerSubPix exactly: resampled window; the
    /// RMS figures are comparable with OpenCV's) or `direct` (the window's own pixels: no
    /// resampling bias, about 3x more exact on sharp synthetic boards).
    #[arg(long, value_enum, default_value_t = SubPix::Opencv)]
    pub subpix: SubPix,

    /// Half size of the subpixel refinement window (OpenCV's winSize).
    #[arg(long, default_value_t = 11)]
    pub subpix_window: usize,

    /// Print no progress bars.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The subpixel refinement methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SubPix {
    Opencv,
    Direct,
}

fn parse_board(s: &str) -> Result<BoardSize, String> {
    s.parse()
        .map_err(|e: facecap_calib::chessboard::BoardSizeError| e.to_string())
}

fn parse_square(s: &str) -> Result<f64, String> {
    let t = s.trim().trim_end_matches("mm").trim();
    let v: f64 = t
        .parse()
        .map_err(|_| format!("square size `{s}` is not a number (millimetres)"))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err(format!("square size must be positive (got `{s}`)"));
    }
    Ok(v)
}
