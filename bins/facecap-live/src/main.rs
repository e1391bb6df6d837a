//! `facecap-live`: argument parsing and wiring; the work is in the library
//! ([`facecap_live::pipeline`], [`facecap_live::gui`]).
//!
//! ```text
//! facecap-live model.amf --puppet head.obj --strings head.strings --camera /dev/video0
//! facecap-live model.amf --puppet head.obj --strings head.strings recording/   (played in real time)
//! ```

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result};
use clap::Parser;
use facecap_aam::track::{TrackSettings, Tracker};
use facecap_aam::{AamModel, FitSettings};
use facecap_capture::{
    CameraRequest, ControlSpec, FrameSource, ImageFiles, Paced, PixelFormat, VideoFile,
};
use facecap_core::smooth::OneEuroSettings;
use facecap_live::pipeline::{Figures, PuppetStage, Shared};
use facecap_mesh::TriMesh;
use facecap_puppet::live::LivePuppet;
use facecap_puppet::{DeformKind, Puppet, Strings};
use facecap_render::BackendChoice;

/// Camera -> tracker -> smoothing -> puppet in one process: the camera image with the
/// fitted mesh beside the posed puppet, with the frame rate and latency.
#[derive(Debug, Parser)]
#[command(name = "facecap-live", version, about)]
struct Cli {
    /// The model (.amf from aam-build).
    #[arg(required_unless_present = "list_cameras")]
    model: Option<PathBuf>,
    /// Frames instead of a camera: image folders, files or globs (timed by --fps), or one
    /// recording folder (from aam-track --record), played in real time as a camera would
    /// deliver them.
    frames: Vec<String>,
    /// The puppet mesh (.obj).
    #[arg(long, value_name = "OBJ", required_unless_present = "list_cameras")]
    puppet: Option<PathBuf>,
    /// Its strings (which vertex each landmark pulls).
    #[arg(long, value_name = "FILE", required_unless_present = "list_cameras")]
    strings: Option<PathBuf>,
    /// A camera (V4L2 device, e.g. /dev/video0; needs the v4l2 build feature).
    #[arg(long, value_name = "DEVICE", conflicts_with_all = ["frames", "video"])]
    camera: Option<String>,
    /// A video file (through the ffmpeg program), played in real time.
    #[arg(long, value_name = "FILE", conflicts_with = "frames")]
    video: Option<PathBuf>,
    /// Image files: their frame rate. A camera: the rate to ask for (default 30).
    #[arg(long, value_parser = facecap_cli::positive)]
    fps: Option<f64>,
    /// --camera: the frame size to ask for, WxH (default 640x480).
    #[arg(long, value_name = "WxH", value_parser = |s: &str| facecap_cli::parse_size(s, "--size").map_err(|e| e.to_string()))]
    size: Option<(u32, u32)>,
    /// --camera: the pixel format (YUYV, MJPG, GREY).
    #[arg(long, value_name = "CODE", value_parser = |s: &str| PixelFormat::from_fourcc(s).ok_or_else(|| format!("'{s}' is not a pixel format facecap reads: YUYV, MJPG or GREY")))]
    fourcc: Option<PixelFormat>,
    /// --camera: a control, NAME=VALUE or NAME=auto; repeatable.
    #[arg(long = "camera-control", value_name = "NAME=VALUE")]
    camera_controls: Vec<ControlSpec>,
    /// Start without smoothing (S toggles it).
    #[arg(long)]
    no_smooth: bool,
    /// Smoothing: the One Euro filter's cutoff at rest, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 0.05, value_parser = facecap_cli::positive)]
    smooth_min_cutoff: f64,
    /// Smoothing: how fast the cutoff rises with the speed.
    #[arg(long, value_name = "BETA", default_value_t = 80.0, value_parser = facecap_cli::non_negative)]
    smooth_beta: f64,
    /// After a lost run, blend the puppet back over this many found frames.
    #[arg(long, value_name = "N", default_value_t = 5)]
    ease_frames: usize,
    /// The window's size, WxH.
    #[arg(long, value_name = "WxH", default_value = "1300x560", value_parser = |s: &str| facecap_cli::parse_size(s, "--window").map_err(|e| e.to_string()))]
    window: (u32, u32),
    /// The size the puppet is drawn at, WxH (smaller draws faster without a GPU).
    #[arg(long, value_name = "WxH", default_value = "480x480", value_parser = |s: &str| facecap_cli::parse_size(s, "--puppet-size").map_err(|e| e.to_string()))]
    puppet_size: (u32, u32),
    /// What draws the puppet: auto (a graphics adapter, Vulkan's lavapipe on the CPU
    /// included, else facecap's CPU rasterizer), gpu or cpu.
    #[arg(long, default_value = "auto", value_name = "auto|gpu|cpu")]
    puppet_renderer: BackendChoice,
    /// What draws the window: wgpu on a GPU, OpenGL (Mesa's llvmpipe) without one.
    #[arg(long, default_value = "auto", value_name = "auto|wgpu|gl")]
    renderer: facecap_gui::WindowRenderer,
    /// Close after showing N frames and print the figures (tests, benchmarks).
    #[arg(long, value_name = "N")]
    exit_after_frames: Option<u64>,
    /// List the cameras and exit.
    #[arg(long)]
    list_cameras: bool,
}

fn main() -> ExitCode {
    facecap_cli::main("facecap-live", || run(&Cli::parse()))
}

/// The frame source, played as it comes (a camera) or in real time (anything else).
fn open_source(
    cli: &Cli,
    channels: facecap_core::frame_image::Channels,
) -> Result<Box<dyn FrameSource + Send>> {
    if let Some(dev) = &cli.camera {
        let req = CameraRequest::asked(
            cli.size,
            cli.fps,
            cli.fourcc,
            channels,
            cli.camera_controls.clone(),
        );
        let cam = facecap_capture::open_camera_reported(dev, &req, "facecap-live", false)?;
        return Ok(Box::new(cam));
    }
    if cli.size.is_some() || cli.fourcc.is_some() || !cli.camera_controls.is_empty() {
        anyhow::bail!("--size, --fourcc and --camera-control are for --camera");
    }
    let source: Box<dyn FrameSource + Send> = if let Some(v) = &cli.video {
        if cli.fps.is_some() {
            anyhow::bail!("--fps is for image files: a video is timed by its own frame rate");
        }
        Box::new(VideoFile::open(v, channels, None)?)
    } else if let [one] = cli.frames.as_slice()
        && facecap_capture::is_recording(std::path::Path::new(one))
    {
        Box::new(facecap_capture::Recording::open(
            std::path::Path::new(one),
            channels,
        )?)
    } else if cli.frames.is_empty() {
        anyhow::bail!("no frames: give --camera DEVICE, --video FILE or image files with --fps");
    } else {
        let fps = cli
            .fps
            .context("image files are played in real time: give their rate with --fps")?;
        Box::new(
            ImageFiles::new(&cli.frames)?
                .with_channels(channels)
                .with_fps(fps)?,
        )
    };
    Ok(Box::new(Paced::new(source)))
}

fn run(cli: &Cli) -> Result<()> {
    if cli.list_cameras {
        print!("{}", facecap_capture::list_cameras()?);
        return Ok(());
    }
    let (Some(model_path), Some(obj), Some(strings_path)) = (&cli.model, &cli.puppet, &cli.strings)
    else {
        anyhow::bail!("give the model, --puppet and --strings");
    };
    facecap_gui::check_display("facecap-live")?;
    let model = AamModel::load(model_path)?;
    let mesh = TriMesh::load_obj(obj).context("--puppet")?;
    let strings = Strings::read(strings_path).context("--strings")?;
    strings
        .check_mesh(&mesh)
        .with_context(|| format!("{} does not fit {}", strings_path.display(), obj.display()))?;
    if strings.len() != model.shape.n_points {
        anyhow::bail!(
            "{} ties {} landmarks but the model has {}",
            strings_path.display(),
            strings.len(),
            model.shape.n_points
        );
    }
    let scheme = facecap_core::scheme::Scheme::builtin_or_file(&strings.scheme).ok();
    let puppet = Puppet::bind(mesh, strings, scheme.as_ref(), DeformKind::default())
        .context("cannot bind the puppet")?;
    let stage = PuppetStage::new(
        LivePuppet::new(puppet, None, cli.ease_frames),
        cli.puppet_size,
        cli.puppet_renderer,
    );
    let channels = model.settings.channels.frame_channels();
    let source = open_source(cli, channels)?;
    let triangles = model.shape.triangulation.triangles.clone();
    // The model lives as long as the process (the tracking thread borrows it).
    let model: &'static AamModel = Box::leak(Box::new(model));
    let settings = TrackSettings {
        fit: FitSettings::default(),
        ..TrackSettings::default()
    };
    // Made here to fail early; the tracking thread makes its own (the face detector
    // stays on the thread that made it).
    drop(Tracker::new(model, settings.clone())?);
    let shared = Arc::new(Shared::default());
    shared.smoothing.store(!cli.no_smooth, Ordering::SeqCst);
    let smooth = OneEuroSettings {
        min_cutoff: cli.smooth_min_cutoff,
        beta: cli.smooth_beta,
        ..OneEuroSettings::default()
    };
    let worker = {
        let shared = shared.clone();
        std::thread::spawn(move || match Tracker::new(model, settings) {
            Ok(tracker) => facecap_live::pipeline::run(source, tracker, smooth, &shared),
            Err(e) => {
                if let Ok(mut end) = shared.ended.lock() {
                    *end = Some(e.to_string());
                }
            }
        })
    };
    let poser = {
        let shared = shared.clone();
        std::thread::spawn(move || facecap_live::pipeline::pose(stage, &shared))
    };
    let figures = Arc::new(Mutex::new(Figures::default()));
    let mut parts = Some(triangles);
    let result = facecap_gui::run(
        facecap_gui::Spec {
            name: "facecap-live",
            title: "facecap-live".to_string(),
            size: cli.window,
            renderer: cli.renderer,
            bench_frames: None,
        },
        || {
            let t = parts.take().context("the window can open once")?;
            Ok(facecap_live::gui::App::new(
                shared.clone(),
                t,
                figures.clone(),
                cli.exit_after_frames,
            ))
        },
    );
    shared.stop.store(true, Ordering::SeqCst);
    result?;
    let f = figures.lock().map(|f| f.clone()).unwrap_or_default();
    let (lat, lat95) = Figures::mean_p95(&f.latency_ms);
    let (win, win95) = Figures::mean_p95(&f.shown_ms);
    let (trk, trk95) = Figures::mean_p95(&f.track_ms);
    let (pup, pup95) = Figures::mean_p95(&f.puppet_ms);
    println!(
        "{} frames shown in {:.2} s; latency from the source to the puppet ready: mean {lat:.1} ms, 95th percentile {lat95:.1} ms; to the window: mean {win:.1} ms, 95th percentile {win95:.1} ms; tracking mean {trk:.1} ms (95th {trk95:.1} ms); puppet mean {pup:.1} ms (95th {pup95:.1} ms); {} tracked frames not shown, {} damaged",
        f.shown,
        f.span_s,
        shared.not_shown(),
        shared.damaged.load(Ordering::SeqCst)
    );
    if let Some(e) = shared.ended() {
        println!("{e}");
    }
    if let Some(e) = shared.puppet_error() {
        println!("the puppet: {e}");
    }
    if poser.is_finished() {
        let _ = poser.join();
    }
    // A camera may be waiting for its next frame: the thread ends when it comes.
    if worker.is_finished() {
        let _ = worker.join();
    }
    Ok(())
}
