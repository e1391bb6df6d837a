//! `aam-track`: argument parsing and wiring; the algorithms are in `facecap-aam`.
//!
//! ```text
//! aam-track <model.amf> [--init SHAPE|x,y,w,h] --out DIR <FRAMES>...
//! ```
//!
//! Writes `DIR/<frame>.asf3d` per frame (x, y relative to the frame, z in pixel scale),
//! `DIR/summary.csv` (frame, iterations, error, status, milliseconds, score, limit,
//! source, why), optional overlay PNGs, and with `--stdout` the landmark stream
//! (`facecap_core::formats::stream`). When the reader of the stream goes away
//! (`aam-track --stdout ... | head`), tracking stops there, `summary.csv` lists the
//! frames done, and the exit code is 0. `summary.csv` grows a row as each frame is done:
//! a run that stops early (killed, or on a frame it cannot read) leaves the rows of the
//! frames it did, and a previous run's summary is replaced when the run starts.
//!
//! Sources: image files, a video file (through `ffmpeg`), a recording folder (its
//! manifest's times; a stereo recording: its left views), a live camera (`--camera
//! /dev/video0`, with the `v4l2` build feature), or the left view of a stereo camera
//! (`--stereo-camera /dev/video0` side by side, or `--stereo-camera LEFT,RIGHT`; with
//! `--record`, the pairs are kept). Ctrl-C ends the run after the frame in hand, its outputs complete: exit code
//! 0 for a camera (Ctrl-C is how a live run ends), 130 for a finite source stopped early.

use facecap_cli::{finite, positive};
use std::path::PathBuf;
use std::process::ExitCode;

use facecap_core::formats::stream::{StreamFrame, StreamWriter};

use anyhow::{Context, Result};
use clap::Parser;
use facecap_aam::detection::DetectorSettings;
use facecap_aam::init::read_init;
use facecap_aam::track::{FrameStatus, TrackSettings, Tracker, draw_overlay};
use facecap_aam::{AamModel, FitSettings};
use facecap_capture::{FrameSource, ImageFiles, VideoFile};
use facecap_core::formats::format_shape;
use facecap_core::fsutil::{write_atomic, write_atomic_unsynced};

/// aam-track <model.amf> [--init SHAPE] --out DIR <FRAMES>...
#[derive(Debug, Parser)]
#[command(name = "aam-track", version, about)]
struct Cli {
    /// The model (.amf from aam-build).
    #[arg(required_unless_present = "list_cameras")]
    model: Option<PathBuf>,
    /// Frames: image folders, files or globs, fitted in the order given (each folder or
    /// glob in sorted order); one video file (.mp4, .mov, .avi, .mkv, .webm, ...); or one
    /// recording folder (with a manifest.csv, from --record), replayed at its times.
    #[arg(required_unless_present_any = ["video", "camera", "stereo_camera", "list_cameras"])]
    frames: Vec<String>,
    /// Track live from a camera (a V4L2 device, e.g. /dev/video0; --list-cameras shows
    /// them). Needs a build with the v4l2 feature (libclang-dev at build time).
    #[arg(long, value_name = "DEVICE", conflicts_with_all = ["frames", "video"])]
    camera: Option<String>,
    /// Track the left view of a stereo camera live: one device that sends both views
    /// side by side in each frame (e.g. 2560x720), or LEFT,RIGHT: two devices whose frames
    /// are paired by their times. With --record, the pairs are kept (NNNN.left.png /
    /// NNNN.right.png, for stereo-annotate). The camera options apply to each device.
    #[arg(long, value_name = "DEVICE[,DEVICE]", conflicts_with_all = ["frames", "video", "camera"])]
    stereo_camera: Option<String>,
    /// --stereo-camera with one device: the left view is the frame's right half.
    #[arg(long, requires = "stereo_camera")]
    swap: bool,
    /// --stereo-camera with two devices: the largest time between a pair's frames, ms;
    /// frames without a partner that near are dropped.
    #[arg(long, value_name = "MS", default_value_t = 20.0, value_parser = facecap_cli::positive, requires = "stereo_camera")]
    max_skew: f64,
    /// --camera: the frame size to ask for, WxH (default 640x480; the nearest the camera
    /// offers is taken, and a difference is reported).
    #[arg(long, value_name = "WxH", value_parser = |s: &str| facecap_cli::parse_size(s, "--size").map_err(|e| e.to_string()))]
    size: Option<(u32, u32)>,
    /// --camera: the pixel format, YUYV, MJPG or GREY (default: the one that gives the
    /// size and rate asked for, YUYV where both do).
    #[arg(long, value_name = "CODE", value_parser = parse_fourcc)]
    fourcc: Option<facecap_capture::PixelFormat>,
    /// --camera: set a control, NAME=VALUE or NAME=auto: exposure (100 us units), gain,
    /// white-balance (kelvin), or any control --list-cameras lists; repeatable, in order.
    #[arg(long = "camera-control", value_name = "NAME=VALUE")]
    camera_controls: Vec<facecap_capture::ControlSpec>,
    /// List the cameras with their formats, sizes, rates and controls, and exit.
    #[arg(long)]
    list_cameras: bool,
    /// Play the frames as a camera delivers them: each at its time in real time (a
    /// video's or recording's times, or --fps), frames missed while tracking was busy
    /// skipped; the live path for a recorded or generated sequence.
    #[arg(long, conflicts_with = "camera")]
    realtime: bool,
    /// Also keep every frame tracked as a recording in this folder (PNGs plus
    /// manifest.csv with their times), which aam-track replays exactly as its input.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// A video file to track, decoded by the `ffmpeg` program (which must be
    /// installed); frames are named by their index and timed by the file's frame rate.
    #[arg(long, value_name = "FILE", conflicts_with = "frames")]
    video: Option<PathBuf>,
    /// Track at most the first N frames.
    #[arg(long, value_name = "N")]
    max_frames: Option<usize>,
    /// Smooth the landmarks over time with the One Euro filter (Casiez et al. 2012), on
    /// coordinates in units of the face's size, as MediaPipe does; off by default for
    /// files (each frame's fit as it is), on for --camera (live). Frame times come from
    /// the source (a camera's driver, a video's rate, --fps), else 30 a second.
    #[arg(long, conflicts_with = "no_smooth")]
    smooth: bool,
    /// No smoothing, also for --camera.
    #[arg(long)]
    no_smooth: bool,
    /// --smooth: the cutoff at rest, Hz (lower: smoother when still).
    #[arg(long, value_name = "HZ", default_value_t = 0.05, value_parser = positive)]
    smooth_min_cutoff: f64,
    /// --smooth: how fast the cutoff rises with the speed (higher: less lag when moving).
    #[arg(long, value_name = "BETA", default_value_t = 80.0, value_parser = facecap_cli::non_negative)]
    smooth_beta: f64,
    /// --smooth: the cutoff of the speed estimate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 1.0, value_parser = positive)]
    smooth_d_cutoff: f64,
    /// Output folder for one .asf3d per frame and summary.csv.
    #[arg(long, value_name = "DIR", required_unless_present = "list_cameras")]
    out: Option<PathBuf>,
    /// Start of the first frame: a shape file (.asf/.asf3d/.pts) or a box x,y,w,h in
    /// pixels; without it, the automatic initialiser finds the face.
    #[arg(long, value_name = "SHAPE|BOX")]
    init: Option<String>,
    /// Also write overlay PNGs (mesh and landmarks on the frame) into this folder.
    #[arg(long, value_name = "DIR")]
    overlay: Option<PathBuf>,
    /// Write the landmark stream to standard output (facecap_core::formats::stream: a
    /// header with the point count, scheme and frame size, then one line per frame).
    #[arg(long)]
    stdout: bool,
    /// Frame rate of the input frames: frame i's time is i / FPS, and the stream gets
    /// the rate in its header (`#% fps`) and each frame's time (for players such as
    /// `puppet-render --stdin --window`). With --camera: the rate to ask for (default 30).
    #[arg(long, value_parser = positive)]
    fps: Option<f64>,
    /// Maximum search iterations per level.
    #[arg(long, default_value_t = 30)]
    max_iterations: usize,
    /// Stop a level when an accepted step improves the error by less than this fraction.
    #[arg(long, default_value_t = 1e-3, value_parser = facecap_cli::non_negative)]
    tolerance: f64,
    /// Robust search: Huber error with threshold K times the model's training residual
    /// RMS, residuals clipped for the prediction (1.5 is a good value; default off).
    #[arg(long, value_name = "K", value_parser = positive)]
    robust: Option<f64>,
    /// The search algorithm: combined (the learnt predictor, default), project-out
    /// (Gauss-Newton over shape and pose with the texture modes projected out, the
    /// Jacobian measured at every iteration) or combined+project-out (the first, then the
    /// second from its result at every level). BENCHMARKS.md compares them.
    #[arg(long, value_name = "NAME", default_value = "combined", value_parser = facecap_aam::FitterKind::parse)]
    fitter: facecap_aam::FitterKind,
    /// Weight of the project-out search's shape prior (1 = the MAP weight with the
    /// training residual as independent pixel noise).
    #[arg(long, value_name = "W", default_value_t = 100.0, value_parser = facecap_cli::non_negative)]
    shape_prior: f64,
    /// Coarsest pyramid level when starting from the previous frame (the model's
    /// coarsest if it has fewer).
    #[arg(long, value_name = "L", default_value_t = 1)]
    track_start_level: usize,
    /// Score threshold of the loss test instead of the model's cross-validated one
    /// (`aam-build describe` prints it; lower is stricter).
    #[arg(long, value_name = "SCORE", value_parser = finite)]
    threshold: Option<f64>,
    /// Replaced by the calibrated loss test (see --threshold).
    #[arg(long, hide = true, value_parser = positive)]
    lost_factor: Option<f64>,
    /// No face detector: frames without a previous fit start from --init or the grid
    /// search alone.
    #[arg(long)]
    no_detector: bool,
    /// Smallest face the detector looks for, pixels (at least 20).
    #[arg(long, value_name = "PX", default_value_t = 40.0, value_parser = finite)]
    min_face: f64,
    /// Fit a face on a view of the frame scaled to the model's face size when its size
    /// differs from that by more than this factor (a large value: never).
    #[arg(long, value_name = "F", default_value_t = 1.6, value_parser = positive)]
    rescale_beyond: f64,
    /// While searching, when no face of --min-face or more is found, look again with a
    /// finer pyramid for faces of every size down to this one (slower: the frame is
    /// enlarged; at least 20; --min-face or more: never).
    #[arg(long, value_name = "PX", default_value_t = 24.0, value_parser = finite)]
    search_min_face: f64,
    /// While tracking, check the fit against a face detection around it every N frames
    /// (0: never).
    #[arg(long, value_name = "N", default_value_t = 25)]
    check_every: usize,
    /// While searching and the detector finds nothing, run the grid search every N
    /// frames (0: never).
    #[arg(long, value_name = "N", default_value_t = 10)]
    grid_every: usize,
    /// When the fit from the previous frame is lost, do not fit the same frame again from
    /// the initialiser (only the next frame starts afresh).
    #[arg(long)]
    no_reinit_on_loss: bool,
    /// Fit every frame on its own (from --init or the automatic initialiser), not from
    /// the previous frame's result: for folders of unrelated photos rather than video.
    #[arg(long)]
    independent: bool,
    /// Write .asf instead of .asf3d.
    #[arg(long)]
    flat: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

/// The frame rate `--smooth` assumes where the frames have no times.
const DEFAULT_SMOOTHING_FPS: f64 = 30.0;

fn main() -> ExitCode {
    facecap_cli::main("aam-track", || run(&Cli::parse()))
}

fn parse_fourcc(s: &str) -> Result<facecap_capture::PixelFormat, String> {
    facecap_capture::PixelFormat::from_fourcc(s)
        .ok_or_else(|| format!("'{s}' is not a pixel format facecap reads: YUYV, MJPG or GREY"))
}

/// The left views of a stereo source (a stereo camera, or a stereo recording).
type LeftViews = facecap_capture::LeftView<Box<dyn facecap_capture::StereoSource>>;

/// Where the frames come from.
enum Source {
    Camera(Box<facecap_capture::SystemCamera>),
    /// A stereo camera (live) or a stereo recording: its left views.
    Stereo(Box<LeftViews>, bool),
    Paced(Box<facecap_capture::Paced<Box<dyn FrameSource>>>),
    Finite(Box<dyn FrameSource>),
}

impl Source {
    fn frames(&mut self) -> &mut dyn FrameSource {
        match self {
            Source::Camera(c) => c.as_mut(),
            Source::Stereo(s, _) => s.as_mut(),
            Source::Paced(p) => p.as_mut(),
            Source::Finite(s) => s.as_mut(),
        }
    }
}

fn open_source(cli: &Cli, channels: facecap_core::frame_image::Channels) -> Result<Source> {
    let req = facecap_capture::CameraRequest::asked(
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
            "aam-track",
            cli.quiet,
        )?)
    };
    // A stereo source is tracked by its left views; --record keeps the whole pairs.
    let left_views = |pairs: Box<dyn facecap_capture::StereoSource>| -> Result<_> {
        let view = facecap_capture::LeftView::new(pairs);
        Ok(match &cli.record {
            Some(dir) => view.recording_to(facecap_capture::Recorder::stereo(dir)?),
            None => view,
        })
    };
    if let Some(dev) = &cli.camera {
        return Ok(Source::Camera(Box::new(camera(dev)?)));
    }
    if let Some(devs) = &cli.stereo_camera {
        let pairs: Box<dyn facecap_capture::StereoSource> = match devs.split_once(',') {
            Some((l, r)) => {
                let (mut left, mut right) = (camera(l)?, camera(r)?);
                // Both timed from one epoch, so that their frames pair by time.
                let epoch = left.clock_now();
                left.set_epoch(epoch);
                right.set_epoch(epoch);
                Box::new(facecap_capture::TimePaired::new(
                    left,
                    right,
                    std::time::Duration::from_secs_f64(cli.max_skew / 1e3),
                ))
            }
            None => Box::new(facecap_capture::SideBySide::new(camera(devs)?).swapped(cli.swap)),
        };
        return Ok(Source::Stereo(Box::new(left_views(pairs)?), true));
    }
    let video = cli.video.clone().or_else(|| match cli.frames.as_slice() {
        [one] if facecap_capture::is_video(std::path::Path::new(one)) => Some(PathBuf::from(one)),
        _ => None,
    });
    if let Some(v) = &video {
        if cli.fps.is_some() {
            anyhow::bail!("--fps is for image files: a video is timed by its own frame rate");
        }
        return Ok(Source::Finite(Box::new(VideoFile::open(
            v,
            channels,
            cli.max_frames,
        )?)));
    }
    if let [one] = cli.frames.as_slice()
        && facecap_capture::is_recording(std::path::Path::new(one))
    {
        if cli.fps.is_some() {
            anyhow::bail!("--fps is for image files: a recording is timed by its manifest");
        }
        let rec = facecap_capture::Recording::open(std::path::Path::new(one), channels)?;
        if rec.is_stereo() {
            return Ok(Source::Stereo(
                Box::new(left_views(Box::new(rec.pairs()))?),
                false,
            ));
        }
        return Ok(Source::Finite(Box::new(rec)));
    }
    let mut s = ImageFiles::new(&cli.frames)?.with_channels(channels);
    if let Some(f) = cli.fps {
        s = s.with_fps(f).context("--fps")?;
    }
    Ok(Source::Finite(Box::new(s)))
}

fn run(cli: &Cli) -> Result<facecap_cli::Outcome> {
    if cli.lost_factor.is_some() {
        anyhow::bail!(
            "--lost-factor was replaced by the model's cross-validated loss test; use --threshold SCORE to override it (aam-build describe prints the model's)"
        );
    }
    if cli.camera.is_none()
        && cli.stereo_camera.is_none()
        && (cli.size.is_some() || cli.fourcc.is_some() || !cli.camera_controls.is_empty())
    {
        anyhow::bail!("--size, --fourcc and --camera-control are for --camera and --stereo-camera");
    }
    if cli.list_cameras {
        print!("{}", facecap_capture::list_cameras()?);
        return Ok(facecap_cli::Outcome::Done);
    }
    let model_path = cli
        .model
        .as_ref()
        .context("no model given (aam-track MODEL.amf ...)")?;
    let out = cli.out.as_ref().context("no --out DIR given")?;
    let model = AamModel::load(model_path)?;
    let channels = model.settings.channels.frame_channels();
    let mut opened = open_source(cli, channels)?;
    // A stereo source records its pairs itself (facecap_capture::LeftView).
    let stereo = matches!(opened, Source::Stereo(..));
    if cli.realtime {
        let s: Box<dyn FrameSource> = match opened {
            Source::Finite(s) => s,
            Source::Stereo(s, false) => s,
            _ => anyhow::bail!("--realtime is for files, videos and recordings"),
        };
        if s.fps().is_none() {
            anyhow::bail!("--realtime needs timed frames: give image files a rate with --fps");
        }
        opened = Source::Paced(Box::new(facecap_capture::Paced::new(s)));
    }
    let live = matches!(opened, Source::Camera(_) | Source::Stereo(_, true));
    let source = opened.frames();
    let mut recorder = cli
        .record
        .as_deref()
        .filter(|_| !stereo)
        .map(facecap_capture::Recorder::mono)
        .transpose()?;
    facecap_cli::interrupt::catch();
    // The stream's rate: --fps for image files, the file's own for a video, the
    // camera's for a camera.
    let fps = if live {
        source.fps()
    } else {
        cli.fps.or_else(|| source.fps())
    };
    let limit = cli.max_frames.unwrap_or(usize::MAX);
    std::fs::create_dir_all(out).with_context(|| format!("{}", out.display()))?;
    if let Some(o) = &cli.overlay {
        std::fs::create_dir_all(o).with_context(|| format!("{}", o.display()))?;
    }
    let settings = TrackSettings {
        fit: FitSettings {
            max_iterations: cli.max_iterations,
            tolerance: cli.tolerance,
            robust: cli.robust,
            fitter: cli.fitter,
            shape_prior: cli.shape_prior,
            ..FitSettings::default()
        },
        track_start_level: Some(cli.track_start_level),
        threshold: cli.threshold,
        detector: (!cli.no_detector).then(|| DetectorSettings {
            min_face: cli.min_face,
            ..DetectorSettings::default()
        }),
        check_every: cli.check_every,
        rescale_beyond: cli.rescale_beyond,
        search_min_face: cli.search_min_face,
        grid_every: cli.grid_every,
        reinit_on_loss: !cli.no_reinit_on_loss,
        ..TrackSettings::default()
    };
    let mut tracker = Tracker::new(&model, settings)?;
    let bar = facecap_cli::progress(source.len_hint().unwrap_or(0).min(limit) as u64, cli.quiet);
    // summary.csv grows a row per frame as the frame is done (a row is one write), so
    // that a run that stops early, killed or on a bad frame, leaves a summary of exactly
    // the frames it did, never the previous run's.
    let summary_path = out.join("summary.csv");
    write_atomic(
        &summary_path,
        format!("{}\n", facecap_core::formats::summary::HEADER).as_bytes(),
    )
    .with_context(|| format!("{}", summary_path.display()))?;
    let mut summary = std::fs::OpenOptions::new()
        .append(true)
        .open(&summary_path)
        .with_context(|| format!("{}", summary_path.display()))?;
    // The stream, if asked for; `gone` once its reader has gone (`| head`): tracking
    // stops there, with summary.csv for the frames done.
    let mut gone = false;
    let mut stream = if cli.stdout {
        match StreamWriter::new(
            facecap_cli::Stdout::lock(),
            model.shape.n_points,
            model.settings.scheme.as_deref(),
        )
        .and_then(|mut w| {
            if let Some(f) = fps {
                w.fps(f)?;
            }
            Ok(w)
        }) {
            Ok(w) => Some(w),
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                gone = true;
                None
            }
            Err(e) => return Err(e).context("writing the stream header"),
        }
    } else {
        None
    };
    let smooth = if live { !cli.no_smooth } else { cli.smooth };
    let mut smoother = smooth.then(|| {
        facecap_core::smooth::LandmarkSmoother::new(facecap_core::smooth::OneEuroSettings {
            min_cutoff: cli.smooth_min_cutoff,
            beta: cli.smooth_beta,
            d_cutoff: cli.smooth_d_cutoff,
        })
    });
    let mut last_time: Option<f64> = None;
    let mut first = true;
    let mut interrupted = false;
    let mut dropped = 0u64;
    for frame in (&mut *source).take(limit) {
        if gone {
            break;
        }
        if facecap_cli::interrupt::requested() {
            interrupted = true;
            break;
        }
        let frame = match frame {
            Ok(f) => f,
            // A live camera's damaged frame: reported, and tracking goes on.
            Err(e) if e.is_dropped_frame() => {
                dropped += 1;
                if !cli.quiet {
                    bar.println(format!("aam-track: {e}"));
                }
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        if let Some(r) = recorder.as_mut() {
            r.add(&frame)?;
        }
        let (w, h) = frame.image.size();
        if first {
            if let Some(arg) = &cli.init {
                tracker.init = Some(read_init(arg, tracker.fitter(), w, h)?);
            }
            first = false;
        }
        if cli.independent {
            tracker.reset();
        }
        let tracked = tracker
            .track(&frame)
            .with_context(|| format!("frame {}", frame.name))?;
        let (result, status) = (&tracked.fit, tracked.status);
        // The shape written: smoothed over time with --smooth (a lost frame is written as
        // fitted and restarts the filter).
        let mut shape = result.shape.clone();
        if let Some(sm) = smoother.as_mut() {
            if status == FrameStatus::Lost {
                sm.reset();
            } else {
                let t = frame.seconds();
                let dt = match (t, last_time) {
                    (Some(t), Some(l)) if t > l => t - l,
                    _ => 1.0 / fps.unwrap_or(DEFAULT_SMOOTHING_FPS),
                };
                last_time = t;
                sm.smooth(&mut shape.points, dt);
            }
        }
        let mut rel = shape
            .to_relative(w as u32, h as u32)
            .map_err(|e| anyhow::anyhow!("frame {}: {e}", frame.name))?;
        rel.host_image = frame.path().map(std::path::Path::to_path_buf);
        let ext = if cli.flat { "asf" } else { "asf3d" };
        // One file per frame: atomic, without a disk sync each (see write_atomic_unsynced).
        let p = out.join(format!("{}.{ext}", frame.name));
        write_atomic_unsynced(&p, format_shape(&p, &rel)?.as_bytes())
            .with_context(|| format!("{}", p.display()))?;
        if let Some(o) = &cli.overlay {
            let img = draw_overlay(&frame.image, &shape, &model.shape.triangulation);
            let p = o.join(format!("{}.png", frame.name));
            facecap_core::imageops::save_dynamic(&img.into(), &p)?;
        }
        let row = format!(
            "{},{},{},{},{:.3},{:.4},{:.4},{},{}\n",
            facecap_core::formats::csv_field(&frame.name),
            result.iterations,
            result.error,
            status.as_str(),
            tracked.seconds * 1000.0,
            tracked.score,
            tracked.limit,
            tracked.source.as_str(),
            tracked.reason.map_or("-", |r| r.as_str())
        );
        std::io::Write::write_all(&mut summary, row.as_bytes())
            .with_context(|| format!("{}", summary_path.display()))?;
        if let Some(st) = stream.as_mut() {
            let line = StreamFrame {
                name: frame.name.clone(),
                status: status.as_str().to_string(),
                reason: tracked.reason.map(|r| r.as_str().to_string()),
                error: result.error,
                shape: rel.clone(),
                size: None,
                time: frame.seconds(),
            };
            match st.frame(&line, w as u32, h as u32) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => gone = true,
                Err(e) => {
                    return Err(e)
                        .with_context(|| format!("frame {}: writing the stream", frame.name));
                }
            }
        }
        bar.inc(1);
        bar.set_message(format!("{} {}", frame.name, status.as_str()));
    }
    bar.finish_and_clear();
    // Said also with --quiet when frames were lost to it.
    if let Source::Paced(p) = &opened
        && (!cli.quiet || p.skipped() > 0)
    {
        eprintln!(
            "aam-track: {} frames skipped in real time (tracking slower than the frames came)",
            p.skipped()
        );
    }
    if let Source::Camera(cam) = &opened
        && !cli.quiet
    {
        eprintln!(
            "aam-track: {}: {} frames skipped by the driver (tracking slower than the camera), {} damaged",
            cam.info().path,
            cam.skipped(),
            cam.damaged().max(dropped)
        );
    }
    if let Source::Stereo(v, true) = &opened
        && !cli.quiet
    {
        use facecap_capture::StereoSource as _;
        let paired = v.source().pairing_stats().map_or(String::new(), |p| {
            format!(
                " (frames without a partner within --max-skew dropped: {} left, {} right; \
                 skew mean {:.1} ms, largest {:.1} ms)",
                p.dropped_left,
                p.dropped_right,
                p.mean_skew().as_secs_f64() * 1e3,
                p.max_skew.as_secs_f64() * 1e3
            )
        });
        eprintln!(
            "aam-track: {} stereo pairs, their left views tracked{paired}{}",
            v.pairs(),
            v.recorder().map_or(String::new(), |r| format!(
                "; recorded in {}",
                r.dir().display()
            ))
        );
    }
    Ok(if interrupted && !live {
        facecap_cli::Outcome::Interrupted
    } else {
        facecap_cli::Outcome::Done
    })
}
