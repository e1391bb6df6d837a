//! `stereo-capture`: argument parsing and wiring; the work is in the library
//! ([`stereo_capture::session`], [`stereo_capture::source`], [`stereo_capture::gui`]).
//!
//! ```text
//! stereo-capture --left /dev/video0 --right /dev/video2 --out faces [--count 40 --interval 1]
//! stereo-capture --side-by-side /dev/video0 --chessboard 9x6 --out boards
//! stereo-capture --left-files 'l/*.png' --right-files 'r/*.png' --chessboard 9x6 --no-window --out boards
//! ```

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use facecap_camera::board::BoardSize;
use facecap_capture::{CameraRequest, ControlSpec, PixelFormat, StereoFiles};
use facecap_cli::Outcome;
use facecap_core::frame_image::Channels;
use stereo_capture::session::{Session, TakeSettings, Verdict};
use stereo_capture::source::PairSource;

/// Records stereo pairs (a face database, or chessboard pairs for stereo-calibrate) from
/// a stereo camera, a recording or image files, as NNNN.left.png / NNNN.right.png plus
/// manifest.csv.
#[derive(Debug, Parser)]
#[command(name = "stereo-capture", version, about)]
struct Cli {
    /// Output folder (new, or without a recording in it).
    #[arg(long, value_name = "DIR", required_unless_present = "list_cameras")]
    out: Option<PathBuf>,
    /// The left camera of a pair of cameras (V4L2 device, e.g. /dev/video0).
    #[arg(long, value_name = "DEVICE", requires = "right")]
    left: Option<String>,
    /// The right camera of a pair of cameras.
    #[arg(long, value_name = "DEVICE", requires = "left")]
    right: Option<String>,
    /// One camera that sends both views side by side in each frame (e.g. 2560x720 for two
    /// 1280x720 views).
    #[arg(long, value_name = "DEVICE", conflicts_with_all = ["left", "from", "left_files"])]
    side_by_side: Option<String>,
    /// --side-by-side: the left view is the frame's right half.
    #[arg(long)]
    swap: bool,
    /// A stereo recording (a folder with manifest.csv, from stereo-capture) as the source.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["left", "left_files"])]
    from: Option<PathBuf>,
    /// Left images (folders, files or globs, paired with --right-files in sorted order).
    #[arg(long, value_name = "FILES", num_args = 1.., requires = "right_files", conflicts_with = "left")]
    left_files: Vec<String>,
    /// Right images.
    #[arg(long, value_name = "FILES", num_args = 1.., requires = "left_files")]
    right_files: Vec<String>,
    /// Image files: their frame rate (frame i at i / FPS), for --interval. Cameras: the
    /// rate to ask for (default 30).
    #[arg(long, value_parser = facecap_cli::positive)]
    fps: Option<f64>,
    /// Cameras: the frame size to ask for, WxH (default 640x480; a side-by-side camera:
    /// both views together, e.g. 2560x720).
    #[arg(long, value_name = "WxH", value_parser = |s: &str| facecap_cli::parse_size(s, "--size").map_err(|e| e.to_string()))]
    size: Option<(u32, u32)>,
    /// Cameras: the pixel format (YUYV, MJPG, GREY).
    #[arg(long, value_name = "CODE", value_parser = parse_fourcc)]
    fourcc: Option<PixelFormat>,
    /// Cameras: a control, NAME=VALUE or NAME=auto (exposure, gain, white-balance, or any
    /// --list-cameras lists); repeatable; set on both cameras.
    #[arg(long = "camera-control", value_name = "NAME=VALUE")]
    camera_controls: Vec<ControlSpec>,
    /// Two cameras: the largest time between a left and a right frame of one pair, in
    /// milliseconds (pairs further apart are dropped).
    #[arg(long, value_name = "MS", default_value_t = 11.0, value_parser = facecap_cli::positive)]
    max_skew: f64,
    /// Stop after N pairs.
    #[arg(long, value_name = "N")]
    count: Option<usize>,
    /// Take a pair every SECONDS of source time (without it: the window takes a pair on
    /// Space; --no-window takes every pair).
    #[arg(long, value_name = "SECONDS", value_parser = facecap_cli::positive)]
    interval: Option<f64>,
    /// Chessboard mode for calibration pairs: the board's inner corners, CxR (e.g. 9x6);
    /// a pair is taken only when both views see the whole board, and it has moved since the
    /// last pair taken.
    #[arg(long, value_name = "CxR", value_parser = |s: &str| s.parse::<BoardSize>().map_err(|e| e.to_string()))]
    chessboard: Option<BoardSize>,
    /// Chessboard mode: the least mean movement of the board's corners since the last pair
    /// taken, as a fraction of the image diagonal.
    #[arg(long, value_name = "F", default_value_t = 0.02, value_parser = facecap_cli::non_negative)]
    min_move: f64,
    /// Keep grey images (default: colour).
    #[arg(long)]
    grey: bool,
    /// No window: take pairs by --interval, --chessboard and --count, printing each.
    #[arg(long)]
    no_window: bool,
    /// The window: a calibration of the rig (.ini/.yml from stereo-calibrate), to show the
    /// views rectified with their epipolar rows.
    #[arg(long, value_name = "FILE")]
    calib: Option<PathBuf>,
    /// The window's size, WxH.
    #[arg(long, value_name = "WxH", default_value = "1400x640", value_parser = |s: &str| facecap_cli::parse_size(s, "--window").map_err(|e| e.to_string()))]
    window: (u32, u32),
    /// What draws the window: wgpu on a GPU, OpenGL (Mesa's llvmpipe) without one
    /// (auto), or as chosen.
    #[arg(long, default_value = "auto", value_name = "auto|wgpu|gl")]
    renderer: facecap_gui::WindowRenderer,
    /// List the cameras with their formats, sizes, rates and controls, and exit.
    #[arg(long)]
    list_cameras: bool,
    /// No progress lines.
    #[arg(long, short)]
    quiet: bool,
}

fn parse_fourcc(s: &str) -> Result<PixelFormat, String> {
    PixelFormat::from_fourcc(s)
        .ok_or_else(|| format!("'{s}' is not a pixel format facecap reads: YUYV, MJPG or GREY"))
}

fn main() -> ExitCode {
    facecap_cli::main("stereo-capture", || run(&Cli::parse()))
}

fn open_source(cli: &Cli, channels: Channels) -> Result<PairSource> {
    let req = CameraRequest::asked(
        cli.size,
        cli.fps,
        cli.fourcc,
        channels,
        cli.camera_controls.clone(),
    );
    let camera = |dev: &str| -> Result<facecap_capture::SystemCamera> {
        Ok(facecap_capture::open_camera_reported(
            dev,
            &req,
            "stereo-capture",
            cli.quiet,
        )?)
    };
    let camera_options =
        cli.size.is_some() || cli.fourcc.is_some() || !cli.camera_controls.is_empty();
    if let (Some(l), Some(r)) = (&cli.left, &cli.right) {
        let skew = Duration::from_secs_f64(cli.max_skew / 1e3);
        return Ok(PairSource::cameras(camera(l)?, camera(r)?, skew));
    }
    if let Some(dev) = &cli.side_by_side {
        let s = facecap_capture::SideBySide::new(camera(dev)?).swapped(cli.swap);
        return Ok(PairSource::SideBySide(Box::new(s)));
    }
    if camera_options {
        anyhow::bail!(
            "--size, --fourcc and --camera-control are for cameras (--left/--right or --side-by-side)"
        );
    }
    if let Some(dir) = &cli.from {
        let rec = facecap_capture::Recording::open(dir, channels)?;
        if !rec.is_stereo() {
            anyhow::bail!(
                "{}: a recording of single frames, not of stereo pairs",
                dir.display()
            );
        }
        if cli.fps.is_some() {
            anyhow::bail!("--fps is for image files: a recording is timed by its manifest");
        }
        return Ok(PairSource::Recorded(Box::new(rec.pairs())));
    }
    if !cli.left_files.is_empty() {
        let mut files =
            StereoFiles::sorted(&cli.left_files, &cli.right_files)?.with_channels(channels);
        if let Some(f) = cli.fps {
            files = files.with_fps(f).context("--fps")?;
        }
        return Ok(PairSource::Recorded(Box::new(files)));
    }
    anyhow::bail!(
        "no source: give --left DEV --right DEV, --side-by-side DEV, --from DIR or --left-files/--right-files"
    )
}

fn run(cli: &Cli) -> Result<Outcome> {
    if cli.list_cameras {
        print!("{}", facecap_capture::list_cameras()?);
        return Ok(Outcome::Done);
    }
    let out = cli.out.as_ref().context("no --out DIR given")?;
    if !cli.no_window {
        facecap_gui::check_display("stereo-capture")?;
    }
    let preview = match &cli.calib {
        Some(p) => {
            let c =
                facecap_camera::read_calibration(p).with_context(|| format!("{}", p.display()))?;
            let rectification = match c.rectification {
                Some(r) => r,
                None => {
                    facecap_camera::rectify::Rectification::compute(&c.rig, &Default::default())
                        .with_context(|| format!("{}: rectifying", p.display()))?
                }
            };
            Some(stereo_capture::gui::Preview {
                rig: c.rig,
                rectification,
            })
        }
        None => None,
    };
    let channels = if cli.grey {
        Channels::Grey
    } else {
        Channels::Rgb
    };
    let source = open_source(cli, channels)?;
    let settings = TakeSettings {
        count: cli.count,
        interval: cli.interval.map(Duration::from_secs_f64),
        automatic: cli.no_window || cli.interval.is_some(),
        chessboard: cli.chessboard,
        min_move: cli.min_move,
        ..TakeSettings::default()
    };
    let session = Session::new(out, settings)?;
    if cli.no_window {
        return capture_without_window(cli, source, session);
    }
    let mut parts = Some((source, session, preview));
    facecap_gui::run(
        facecap_gui::Spec {
            name: "stereo-capture",
            title: format!("stereo-capture: {}", out.display()),
            size: cli.window,
            renderer: cli.renderer,
            bench_frames: None,
        },
        || {
            let (s, sess, p) = parts.take().context("the window can open once")?;
            Ok(stereo_capture::gui::App::new(s, sess, p))
        },
    )?;
    Ok(Outcome::Done)
}

fn capture_without_window(
    cli: &Cli,
    mut source: PairSource,
    mut session: Session,
) -> Result<Outcome> {
    facecap_cli::interrupt::catch();
    let mut offered = 0usize;
    let mut interrupted = false;
    while !session.done() {
        if facecap_cli::interrupt::requested() {
            interrupted = true;
            break;
        }
        let pair = match source.next() {
            None => break,
            Some(Err(e)) if e.is_dropped_frame() => {
                if !cli.quiet {
                    eprintln!("stereo-capture: {e}");
                }
                continue;
            }
            Some(Err(e)) => return Err(e.into()),
            Some(Ok(p)) => p,
        };
        offered += 1;
        let verdict = session.offer(&pair, false, None)?;
        if !cli.quiet {
            let what = match &verdict {
                Verdict::Taken(n) => format!("took {n}"),
                Verdict::NoBoard { left, right } => format!(
                    "no whole board in the {}",
                    match (left, right) {
                        (true, true) => "left and right views",
                        (true, false) => "left view",
                        _ => "right view",
                    }
                ),
                Verdict::Still => "the board has not moved".to_string(),
                Verdict::NotDue | Verdict::Done => continue,
            };
            println!("pair {} ({}): {what}", pair.index, pair.left.name);
        }
    }
    let coverage = if cli.chessboard.is_some() {
        format!(
            "; image covered by the boards {:.0}%",
            session.coverage() * 100.0
        )
    } else {
        String::new()
    };
    println!(
        "{} of {offered} pairs taken into {}{coverage}",
        session.taken(),
        session.out().display()
    );
    if let Some(r) = source.report() {
        println!("{r}");
    }
    let live = source.is_live();
    Ok(if interrupted && !live {
        Outcome::Interrupted
    } else {
        Outcome::Done
    })
}
