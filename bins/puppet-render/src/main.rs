//! `puppet-render`: digital puppetry of a 3D face mesh (thesis chapter 11).
//!
//! ```text
//! puppet-render --puppet head.obj --strings head.strings --out DIR FRAMES...
//! puppet-render --puppet head.obj --strings head.strings --stdin --out DIR < stream
//! ```
//!
//! Reads the puppet (`.obj`) and its strings file (format: `facecap_puppet::strings`),
//! binds a deformer (`--deform rbf`, the default chosen by the ICT blendshape comparison,
//! or `--deform idw`, the thesis's Shepard weights with the mouth split), takes the first
//! frame (or `--base FILE`) as the neutral control shape, and for every control shape
//! (`.asf3d` files, or with `--stdin` the `aam-track --stdout` stream) writes the posed
//! puppet rendered offscreen as `DIR/<frame name>.png` (headless: `--renderer auto`, the
//! default, draws on the graphics adapter when one exists, a GPU or Mesa's lavapipe, and
//! otherwise on the CPU rasterizer, saying so in one line; `gpu` and `cpu` choose). `--pc2 take.pc2` also writes the animated vertices as a Blender PC2 point
//! cache for the same `.obj`. `--window` plays the posed frames in a window at `--fps`
//! (X11; under Xvfb on a headless machine): Space pauses and resumes, Right/Left (or
//! `.`/`,`) step one frame while paused, Up/Down and left-button drags orbit the camera,
//! `1`/`2`/`3` choose the frontal, near-profile and orbit cameras, `R` restarts and
//! Esc/`Q` quits; playback loops. `--exit-after-frames N` closes the window after N drawn
//! frames (for tests and demos).
//!
//! Control shapes have x and y relative to their image (a v3 stream says each frame's
//! size; `.asf3d` files and older streams are taken as `--image-size`, default 640x480)
//! and z in pixels growing away from the camera (`.asf3d`); they are brought into the
//! puppet's axes (x right, y up, z towards the viewer) before alignment.

use anyhow::{Context, Result, bail};
use clap::{Parser, ValueEnum};
use facecap_core::formats::stream::StreamReader;
use facecap_core::scheme::Scheme;
use facecap_core::shape::Shape3;
use facecap_mesh::TriMesh;
use facecap_puppet::{
    Animator, DeformKind, IdwOptions, Puppet, RbfOptions, Strings, open_mouth, pc2, to_puppet_axes,
};
use facecap_render::playback::{CameraPreset, Playback};
use facecap_render::{BackendChoice, Camera, Overlay, RenderOptions, Renderer};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

mod window;

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Deform {
    /// Radial basis functions (default).
    Rbf,
    /// Shepard inverse-distance weights over the 4 nearest landmarks (the thesis).
    Idw,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum View {
    /// From the front (thesis Figure 12.5).
    Frontal,
    /// 60 degrees to the side (thesis Figure 12.6).
    NearProfile,
    /// Free orbit: --yaw and --pitch.
    Orbit,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum RendererArg {
    /// The graphics adapter when one exists, else the CPU.
    Auto,
    /// wgpu on a graphics adapter (fails without one).
    Gpu,
    /// The CPU rasterizer (no graphics driver needed).
    Cpu,
}

/// Drive a 3D face mesh with captured control shapes and render it.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// The puppet mesh (.obj).
    #[arg(long)]
    puppet: PathBuf,
    /// The strings file tying landmarks to puppet vertices.
    #[arg(long)]
    strings: PathBuf,
    /// Landmark scheme (built-in name or .toml); default: the one the strings name.
    #[arg(long)]
    scheme: Option<String>,
    /// Deformer.
    #[arg(long, value_enum, default_value_t = Deform::Rbf)]
    deform: Deform,
    /// Power of the inverse distance for --deform idw.
    #[arg(long, default_value_t = 2.0)]
    idw_power: f64,
    /// Neutral base control shape (default: the first frame).
    #[arg(long)]
    base: Option<PathBuf>,
    /// Landmarks to compute the Procrustes alignments on, comma-separated indices (default:
    /// all). Landmarks that expressions hardly move (eye corners, nose) work best.
    #[arg(long, value_delimiter = ',')]
    align_on: Option<Vec<usize>>,
    /// Remove the triangles that close the mouth (all corners on the scheme's inner lips).
    #[arg(long)]
    open_mouth: bool,
    /// Output folder for the PNG frames.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Read the aam-track stream from standard input instead of FRAMES.
    #[arg(long)]
    stdin: bool,
    /// Play the frames in a window (keys: Space pause, Right/Left step, Up/Down or mouse
    /// drag orbit, 1/2/3 cameras, R restart, Esc/Q quit).
    #[arg(long)]
    window: bool,
    /// With --window: close after drawing N frames (for tests and demos).
    #[arg(long, value_name = "N")]
    exit_after_frames: Option<u64>,
    /// Frame rate of the input (PC2 sampling, window playback).
    #[arg(long, default_value_t = 25.0)]
    fps: f64,
    /// Write the animated vertices as a Blender PC2 point cache.
    #[arg(long)]
    pc2: Option<PathBuf>,
    /// Image size the control shapes' relative coordinates refer to, WxH: for `.asf3d`
    /// frames, `--base` and streams older than v3 (a v3 stream says each frame's size).
    #[arg(long, default_value = "640x480")]
    image_size: String,
    /// Rendered frame size, WxH.
    #[arg(long, default_value = "640x480")]
    size: String,
    /// Camera.
    #[arg(long, value_enum, default_value_t = View::Frontal)]
    camera: View,
    /// Orbit yaw in degrees (--camera orbit).
    #[arg(long, default_value_t = 30.0)]
    yaw: f64,
    /// Orbit pitch in degrees (--camera orbit).
    #[arg(long, default_value_t = 0.0)]
    pitch: f64,
    /// Multisampling of the rendered frames (1 or 4; 1 is several times faster on lavapipe).
    #[arg(long, default_value_t = 4)]
    samples: u32,
    /// Renderer for the PNG frames: the graphics adapter (wgpu: a GPU, or Mesa's
    /// lavapipe), the CPU rasterizer, or auto (the adapter when one exists, else the CPU).
    #[arg(long, value_enum, default_value_t = RendererArg::Auto)]
    renderer: RendererArg,
    /// Draw the mesh edges.
    #[arg(long)]
    wireframe: bool,
    /// Draw landmark markers and the eyebrow lines.
    #[arg(long)]
    markers: bool,
    /// Control shapes (.asf3d), in playback order.
    frames: Vec<PathBuf>,
}

fn read_frame(path: &Path) -> Result<Shape3> {
    facecap_core::formats::read_shape(path)
        .with_context(|| format!("cannot read control shape {}", path.display()))
}

fn main() -> std::process::ExitCode {
    facecap_cli::main("puppet-render", || run(Cli::parse()))
}

fn run(cli: Cli) -> Result<()> {
    if !cli.window && cli.out.is_none() && cli.pc2.is_none() {
        bail!("nothing to do: give --out DIR, --pc2 FILE and/or --window");
    }
    if cli.window && matches!(cli.renderer, RendererArg::Cpu) {
        bail!("--window draws with the graphics adapter: use --renderer auto or gpu");
    }
    if cli.exit_after_frames.is_some() && !cli.window {
        bail!("--exit-after-frames only applies to --window");
    }
    if !cli.stdin && cli.frames.is_empty() {
        bail!("no control shapes: give FRAMES... or --stdin");
    }
    if !(cli.fps.is_finite() && cli.fps > 0.0) {
        bail!("--fps must be positive");
    }
    let (iw, ih) = facecap_cli::parse_size(&cli.image_size, "--image-size")?;
    let (rw, rh) = facecap_cli::parse_size(&cli.size, "--size")?;
    let mut mesh = TriMesh::load_obj(&cli.puppet)
        .with_context(|| format!("cannot load puppet {}", cli.puppet.display()))?;
    let strings = Strings::read(&cli.strings)
        .with_context(|| format!("cannot read strings {}", cli.strings.display()))?;
    strings.check_mesh(&mesh).with_context(|| {
        format!(
            "{} does not fit {}",
            cli.strings.display(),
            cli.puppet.display()
        )
    })?;
    let scheme_name = cli.scheme.clone().unwrap_or_else(|| strings.scheme.clone());
    let scheme = Scheme::builtin_or_file(&scheme_name).ok();
    if let Some(s) = &scheme
        && s.points() != strings.len()
    {
        bail!(
            "scheme '{}' has {} points but {} has {}",
            s.name(),
            s.points(),
            cli.strings.display(),
            strings.len()
        );
    }
    if cli.open_mouth {
        let s = scheme
            .as_ref()
            .with_context(|| format!("--open-mouth needs the scheme '{scheme_name}'"))?;
        let inner = s
            .group("inner_lips")
            .with_context(|| format!("scheme '{}' has no inner_lips group", s.name()))?;
        let verts: Vec<u32> = inner.iter().map(|&i| strings.vertices[i]).collect();
        let n = open_mouth(&mut mesh, &verts);
        eprintln!("puppet-render: removed {n} mouth triangles");
    }
    let kind = match cli.deform {
        Deform::Rbf => DeformKind::Rbf(RbfOptions::default()),
        Deform::Idw => DeformKind::Idw(IdwOptions {
            power: cli.idw_power,
            ..Default::default()
        }),
    };
    let puppet =
        Puppet::bind(mesh, strings, scheme.as_ref(), kind).context("cannot bind the puppet")?;

    // Frames: (name, shape, the image size its relative coordinates refer to), in order.
    let default_size = (iw as f64, ih as f64);
    let mut frames: Vec<(String, Shape3, (f64, f64))> = Vec::new();
    if cli.stdin {
        let stdin = std::io::stdin().lock();
        for f in StreamReader::new(stdin) {
            let f = f.context("standard input")?;
            let size = f.size.map_or(default_size, |(w, h)| (w as f64, h as f64));
            frames.push((f.name, f.shape, size));
        }
    } else {
        for p in &cli.frames {
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| format!("frame{}", frames.len()));
            frames.push((name, read_frame(p)?, default_size));
        }
    }
    if frames.is_empty() {
        bail!("no frames");
    }
    let (base, (w, h)) = match &cli.base {
        Some(p) => (read_frame(p)?, default_size),
        None => (frames[0].1.clone(), frames[0].2),
    };
    let base_what = cli
        .base
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| format!("the first frame ({})", frames[0].0));
    let animator = Animator::new(&puppet.l_base, &to_puppet_axes(&base, w, h))
        .with_context(|| format!("base control shape {base_what}"))?;

    let mut renderer = match &cli.out {
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let choice = match cli.renderer {
                RendererArg::Auto => BackendChoice::Auto,
                RendererArg::Gpu => BackendChoice::Gpu,
                RendererArg::Cpu => BackendChoice::Cpu,
            };
            let mut r = Renderer::offscreen(rw, rh, cli.samples, choice)?;
            r.set_mesh(&puppet.mesh);
            match r.fallback_reason() {
                Some(_) => eprintln!(
                    "puppet-render: no graphics adapter, rendering on the CPU ({}; for wgpu install a GPU driver or Mesa's lavapipe: mesa-vulkan-drivers libvulkan1)",
                    r.adapter_info()
                ),
                None => eprintln!("puppet-render: rendering on {}", r.adapter_info()),
            }
            Some(r)
        }
        None => None,
    };
    let lb = facecap_mesh::Aabb::of_points(&puppet.l_base).context("no landmarks")?;
    let radius = 0.75 * lb.diagonal();
    let center = lb.center() + Vector3::new(0.0, 0.0, 0.0);
    let camera = match cli.camera {
        View::Frontal => Camera::frontal(center, radius),
        View::NearProfile => Camera::near_profile(center, radius),
        View::Orbit => Camera::orbit(center, radius, cli.yaw, cli.pitch),
    };
    let brows: Vec<Vec<usize>> = scheme
        .as_ref()
        .map(|s| {
            ["right_eyebrow", "left_eyebrow"]
                .iter()
                .filter_map(|g| s.group(g).map(|x| x.to_vec()))
                .collect()
        })
        .unwrap_or_default();
    let overlay_of = |p32: &[[f32; 3]]| -> Overlay {
        let mut overlay = Overlay::default();
        if cli.markers {
            let lm: Vec<Vector3<f64>> = puppet
                .strings
                .vertices
                .iter()
                .filter_map(|&v| p32.get(v as usize))
                .map(|p| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64))
                .collect();
            overlay.polylines = brows
                .iter()
                .map(|g| g.iter().filter_map(|&k| lm.get(k).copied()).collect())
                .collect();
            overlay.markers = lm;
            overlay.marker_colour = [1.0, 0.2, 0.1];
            overlay.line_colour = [0.1, 0.9, 0.2];
        }
        overlay
    };
    let opts = RenderOptions {
        wireframe: cli.wireframe,
        ..Default::default()
    };
    let keep = cli.pc2.is_some() || cli.window;
    let mut cache: Vec<Vec<[f32; 3]>> = Vec::new();
    let mut posed = Vec::new();
    for (i, (name, shape, (w, h))) in frames.iter().enumerate() {
        let (w, h) = (*w, *h);
        let t = animator
            .translations(&to_puppet_axes(shape, w, h))
            .with_context(|| format!("frame {i} ({name})"))?;
        puppet.pose_into(&t, &mut posed)?;
        let p32: Vec<[f32; 3]> = posed.iter().map(|p| [p.x, p.y, p.z]).collect();
        if let (Some(r), Some(dir)) = (renderer.as_mut(), &cli.out) {
            r.set_positions(&p32)?;
            let img = r.render(&camera, &opts, &overlay_of(&p32))?;
            let out = dir.join(format!("{name}.png"));
            let mut bytes = Vec::new();
            img.write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )?;
            facecap_core::fsutil::write_atomic(&out, &bytes)
                .with_context(|| format!("cannot write {}", out.display()))?;
        }
        if keep {
            cache.push(p32);
        }
    }
    if let Some(p) = &cli.pc2 {
        pc2::write_pc2(p, puppet.mesh.vertex_count(), 0.0, 1.0, &cache)?;
    }
    if cli.window {
        drop(renderer);
        let names: Vec<String> = frames.iter().map(|(n, _, _)| n.clone()).collect();
        let overlay = |i: usize| cache.get(i).map(|p| overlay_of(p)).unwrap_or_default();
        let take = window::Take {
            mesh: &puppet.mesh,
            frames: &cache,
            names: &names,
            overlay: &overlay,
            center,
            radius,
        };
        let preset = match cli.camera {
            View::Frontal => CameraPreset::Frontal,
            View::NearProfile => CameraPreset::NearProfile,
            View::Orbit => CameraPreset::Orbit,
        };
        let playback = Playback::new(cache.len(), cli.fps)?.with_camera(preset, cli.yaw, cli.pitch);
        let wopts = window::WindowOptions {
            size: (rw, rh),
            samples: cli.samples,
            render: opts,
            exit_after_frames: cli.exit_after_frames,
        };
        let drawn = window::play(&take, playback, &wopts)?;
        eprintln!("puppet-render: window closed after {drawn} drawn frames");
    }
    eprintln!("puppet-render: {} frames", frames.len());
    Ok(())
}
