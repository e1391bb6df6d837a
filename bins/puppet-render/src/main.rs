//! `puppet-render`: digital puppetry of a 3D face mesh (thesis chapter 11).
//!
//! ```text
//! puppet-render --puppet head.obj --strings head.strings --out DIR FRAMES...
//! puppet-render --puppet head.obj --strings head.strings --stdin --out DIR < stream
//! ```
//!
//! Reads the puppet (`.obj`) and its strings file (format: `facecap_puppet::strings`).
//! The ICT-FaceKit head with its blendshapes beside it (or `--ict-dir`) is driven by ARKit
//! blendshape weights solved from the landmarks (`--drive blendshapes`, its default: half
//! the strings' vertex error, BENCHMARKS.md), and so is a glTF avatar (`.glb`/`.gltf`)
//! whose morph targets carry ARKit names (`facecap_puppet::avatar`; the weights are solved
//! against the ICT head's shapes at the scheme's landmarks, so the kit is needed, and the
//! avatar needs no strings); any other mesh by its strings: it binds a
//! deformer (`--deform rbf`, the default chosen by the ICT blendshape comparison,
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
//! The stream is read line by line: with `--stdin` every frame is posed and its PNG
//! written as its line arrives, and `--stdin --window` plays live
//! (`aam-track --stdout ... | puppet-render --stdin --window`): the window shows each
//! frame as it arrives (pause to look back over the frames received, resume to follow
//! again); when the stream ends it goes on playing the whole take, looping. Closing the
//! window while the stream is still open stops at once with exit code 1 (no PC2 cache is
//! written then).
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
use facecap_puppet::arkit::{ExpressionBasis, IctHead, Solver, SolverSettings};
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

/// What moves the puppet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Drive {
    /// Blendshapes when the puppet is the ICT-FaceKit head with its blendshapes beside it
    /// (or `--ict-dir` names the kit) or a glTF avatar with ARKit-named targets, else
    /// the strings.
    Auto,
    /// The strings: the landmarks' translations through the deformer (`--deform`).
    Strings,
    /// ARKit blendshape weights solved from the landmarks, on the ICT-FaceKit head's own
    /// morph targets (the puppet must be that head).
    Blendshapes,
}

/// What a frame the tracker reported lost does to the puppet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Lost {
    /// Keep the pose of the last found frame (the rest pose before the first one).
    Hold,
    /// Show the rest pose.
    Rest,
    /// Pose it from the lost frame's shape anyway.
    Pose,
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
    /// The puppet mesh: an .obj, or a glTF avatar (.glb/.gltf) whose morph targets carry
    /// ARKit names.
    #[arg(long)]
    puppet: PathBuf,
    /// The strings file tying landmarks to puppet vertices (a glTF avatar driven by its
    /// blendshapes needs none).
    #[arg(long)]
    strings: Option<PathBuf>,
    /// Landmark scheme (built-in name or .toml); default: the one the strings name (for a
    /// glTF avatar without strings: facecap-sparse).
    #[arg(long)]
    scheme: Option<String>,
    /// Deformer.
    #[arg(long, value_enum, default_value_t = Deform::Rbf)]
    deform: Deform,
    /// What moves the puppet: the strings (any mesh), or blendshape weights on the
    /// ICT-FaceKit head's morph targets (`--puppet` the kit's neutral mesh, `--strings`
    /// its landmark vertices; the kit's folder is `--ict-dir`) or on a glTF avatar's
    /// ARKit-named targets.
    #[arg(long, value_enum, default_value_t = Drive::Auto)]
    drive: Drive,
    /// The ICT-FaceKit folder for `--drive blendshapes` [default: ict-facekit in the
    /// shared data folder, ../shared/data or $FACECAP_SHARED].
    #[arg(long)]
    ict_dir: Option<PathBuf>,
    /// Frames the tracker reported lost (the stream's status, or `summary.csv` beside
    /// tracked shape files): keep the last found pose, show the rest pose, or pose them
    /// anyway. Without a `--base`, the first found frame is the neutral.
    #[arg(long, value_enum, default_value_t = Lost::Hold)]
    lost: Lost,
    /// After frames the tracker lost (held or at rest), blend back to the posed puppet
    /// over this many found frames (0: at once).
    #[arg(long, default_value_t = 3)]
    ease_frames: usize,
    /// Power of the inverse distance for --deform idw (over 0, at most 16: beyond about 8
    /// it is the nearest string alone).
    #[arg(long, default_value_t = 2.0, value_parser = idw_power)]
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
    /// Frame rate of the input for window playback [default: 25; after a live stream
    /// ends, its `#% fps` (`aam-track --fps`) when it has one, else the rate of its
    /// frame times].
    #[arg(long, value_parser = facecap_cli::positive)]
    fps: Option<f64>,
    /// Write the animated vertices as a Blender PC2 point cache.
    #[arg(long)]
    pc2: Option<PathBuf>,
    /// Write the puppet and the take as a glTF binary (.glb): one morph target per frame,
    /// keyed at --fps (Blender, three.js, Unity; up to 2000 frames, longer takes: --pc2).
    #[arg(long)]
    glb: Option<PathBuf>,
    /// Metres per unit of the puppet's coordinates, for --glb [default: 0.001, the
    /// sample puppet's millimetres].
    #[arg(long, default_value_t = 0.001, value_parser = facecap_cli::positive)]
    metres_per_unit: f64,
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
    #[arg(long, default_value_t = 30.0, value_parser = facecap_cli::finite)]
    yaw: f64,
    /// Orbit pitch in degrees (--camera orbit).
    #[arg(long, default_value_t = 0.0, value_parser = facecap_cli::finite)]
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
    facecap_core::formats::read_shape(path).context("control shape")
}

/// `--idw-power`: in (0, 16].
fn idw_power(s: &str) -> Result<f64, String> {
    match facecap_cli::positive(s)? {
        v if v <= 16.0 => Ok(v),
        v => Err(format!(
            "{v} is over 16 (beyond about 8 only the nearest string counts)"
        )),
    }
}

fn main() -> std::process::ExitCode {
    facecap_cli::main("puppet-render", || run(Cli::parse()))
}

fn run(cli: Cli) -> Result<()> {
    if !cli.window && cli.out.is_none() && cli.pc2.is_none() && cli.glb.is_none() {
        bail!("nothing to do: give --out DIR, --pc2 FILE, --glb FILE and/or --window");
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
    if cli.fps.is_some_and(|f| !(f.is_finite() && f > 0.0)) {
        bail!("--fps must be positive");
    }
    let (iw, ih) = facecap_cli::parse_size(&cli.image_size, "--image-size")?;
    let (rw, rh) = facecap_cli::parse_size(&cli.size, "--size")?;
    let is_gltf = cli
        .puppet
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"));
    let avatar = if is_gltf {
        Some(facecap_puppet::avatar::Avatar::read(&cli.puppet).context("--puppet")?)
    } else {
        None
    };
    let mut mesh = match &avatar {
        Some(a) => a.mesh.clone(),
        None => TriMesh::load_obj(&cli.puppet).context("--puppet")?,
    };
    let strings = match &cli.strings {
        Some(path) => {
            let strings = Strings::read(path).context("--strings")?;
            strings.check_mesh(&mesh).with_context(|| {
                format!("{} does not fit {}", path.display(), cli.puppet.display())
            })?;
            Some(strings)
        }
        None if avatar.is_some() && cli.drive != Drive::Strings => None,
        None => bail!(
            "--strings is needed: it ties the landmarks to {}'s vertices (only a glTF avatar driven by its ARKit blendshapes goes without)",
            cli.puppet.display()
        ),
    };
    let strings_path = cli.strings.clone().unwrap_or_default();
    // The scheme: --scheme's, which must load; else the one the strings name, which must
    // load where it is built in or a file, and is done without (no --open-mouth, no brow
    // markers) where it is only a name; an avatar without strings: facecap-sparse.
    let scheme_name = cli.scheme.clone().unwrap_or_else(|| {
        strings
            .as_ref()
            .map_or_else(|| "facecap-sparse".to_string(), |s| s.scheme.clone())
    });
    let scheme = if cli.scheme.is_some()
        || Scheme::builtin_text(&scheme_name).is_some()
        || std::path::Path::new(&scheme_name).exists()
    {
        Some(
            Scheme::builtin_or_file(&scheme_name).with_context(|| match &cli.scheme {
                Some(_) => format!("--scheme {scheme_name}"),
                None => format!("{}: its scheme '{scheme_name}'", strings_path.display()),
            })?,
        )
    } else {
        eprintln!(
            "puppet-render: {} names the scheme '{scheme_name}', which is neither built in nor a file: going on without one (no --open-mouth, no brow markers)",
            strings_path.display()
        );
        None
    };
    if let (Some(s), Some(strings)) = (&scheme, &strings)
        && s.points() != strings.len()
    {
        bail!(
            "scheme '{}' has {} points but {} has {}",
            s.name(),
            s.points(),
            strings_path.display(),
            strings.len()
        );
    }
    if cli.markers && strings.is_none() {
        bail!("--markers draws the strings' landmarks: give --strings");
    }
    if cli.open_mouth {
        let s = scheme
            .as_ref()
            .with_context(|| format!("--open-mouth needs the scheme '{scheme_name}'"))?;
        let inner = s
            .group("inner_lips")
            .with_context(|| format!("scheme '{}' has no inner_lips group", s.name()))?;
        let strings = strings
            .as_ref()
            .context("--open-mouth needs --strings (the inner lips' vertices)")?;
        let verts: Vec<u32> = inner.iter().map(|&i| strings.vertices[i]).collect();
        let n = open_mouth(&mut mesh, &verts);
        eprintln!("puppet-render: removed {n} mouth triangles");
    }
    // Blendshapes halve the strings' vertex error on the ICT head (BENCHMARKS.md): the
    // default wherever the head's blendshapes are at hand.
    let kit_beside = cli
        .puppet
        .file_name()
        .is_some_and(|n| n == "generic_neutral_mesh.obj")
        && cli
            .puppet
            .parent()
            .is_some_and(|d| d.join("blendshapes.tar.gz").is_file());
    // The ICT head's eye shells are meant to be see-through; without them its eyeballs
    // show.
    facecap_puppet::arkit::hide_ict_shells(&mut mesh);
    let avatar_drivable = avatar
        .as_ref()
        .is_some_and(|a| !a.retarget().driven.is_empty());
    let blend = match (&avatar, cli.drive) {
        (_, Drive::Strings) => None,
        (Some(a), Drive::Blendshapes) => Some(avatar_driver(
            a,
            &scheme_name,
            cli.ict_dir.clone(),
            &cli.puppet,
        )?),
        (Some(a), Drive::Auto) if avatar_drivable || strings.is_none() => Some(avatar_driver(
            a,
            &scheme_name,
            cli.ict_dir.clone(),
            &cli.puppet,
        )?),
        (Some(_), Drive::Auto) => None,
        (None, Drive::Blendshapes) => Some(blend_driver(
            &mesh,
            strings
                .as_ref()
                .context("--drive blendshapes on an .obj needs --strings")?,
            cli.ict_dir.clone(),
        )?),
        (None, Drive::Auto) if cli.ict_dir.is_some() || kit_beside => {
            let mut c = cli.ict_dir.clone();
            if c.is_none() {
                c = cli.puppet.parent().map(Path::to_path_buf);
            }
            let b = blend_driver(&mesh, strings.as_ref().context("--strings")?, c)?;
            eprintln!(
                "puppet-render: driving the ICT-FaceKit head by its blendshapes (--drive strings for the strings)"
            );
            Some(b)
        }
        (None, Drive::Auto) => None,
    };
    let kind = match cli.deform {
        Deform::Rbf => DeformKind::Rbf(RbfOptions::default()),
        Deform::Idw => DeformKind::Idw(IdwOptions {
            power: cli.idw_power,
            ..Default::default()
        }),
    };
    // The strings' deformer, when there are strings (also what frames the camera and
    // where the markers go).
    let puppet = match strings {
        Some(strings) => Some(
            Puppet::bind(mesh.clone(), strings, scheme.as_ref(), kind)
                .context("cannot bind the puppet")?,
        ),
        None => None,
    };

    let default_size = (iw as f64, ih as f64);
    // Frames as they come: (name, shape, the image size its relative coordinates refer
    // to). A stream is read line by line, so each frame is posed and drawn as it arrives.
    let files = cli.frames.clone();
    let stdin = cli.stdin;
    // `--lost pose` poses every frame: no summary is read.
    let read_statuses = cli.lost != Lost::Pose;
    // The stream's frame rate, once its header is read.
    let stream_fps = std::sync::Arc::new(std::sync::OnceLock::<f64>::new());
    let seen_fps = stream_fps.clone();
    // Made where it is read (standard input's lock stays on one thread).
    let source = move || -> Source {
        if stdin {
            let mut reader = StreamReader::new(std::io::stdin().lock());
            Box::new(std::iter::from_fn(move || {
                let f = reader.next();
                if let Some(r) = reader.fps() {
                    let _ = seen_fps.set(r);
                }
                // A stream without a rate in its header but with frame times plays at
                // the rate of its times.
                let f = f.or_else(|| {
                    if let Some(r) = reader.timed_rate() {
                        let _ = seen_fps.set(r);
                    }
                    None
                })?;
                Some(f.context("standard input").map(|f| {
                    let size = f.size.map_or(default_size, |(w, h)| (w as f64, h as f64));
                    let lost = f.status == facecap_core::formats::summary::LOST;
                    (f.name, f.shape, size, lost)
                }))
            }))
        } else {
            let mut statuses = Statuses::new(read_statuses);
            Box::new(files.into_iter().enumerate().map(move |(i, p)| {
                let name = p
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| format!("frame{i}"));
                let lost = statuses.is_lost(&p, &name)?;
                Ok((name, read_frame(&p)?, default_size, lost))
            }))
        }
    };
    let base = match &cli.base {
        Some(p) => Some((read_frame(p)?, default_size, p.display().to_string())),
        None => None,
    };

    let renderer = match &cli.out {
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let choice = match cli.renderer {
                RendererArg::Auto => BackendChoice::Auto,
                RendererArg::Gpu => BackendChoice::Gpu,
                RendererArg::Cpu => BackendChoice::Cpu,
            };
            let mut r = Renderer::offscreen(rw, rh, cli.samples, choice)?;
            r.set_mesh(&mesh);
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
    // Framed on the landmarks, or for an avatar without strings on what its ARKit
    // targets move (the face, also on a full-body model).
    let framed: Vec<Vector3<f64>> = match (&puppet, &blend) {
        (Some(p), _) => p.l_base.clone(),
        (None, Some(b)) => b.face_vertices(&mesh),
        (None, None) => mesh.positions.clone(),
    };
    let lb = facecap_mesh::Aabb::of_points(&framed).context("no landmarks")?;
    let radius = 0.75 * lb.diagonal();
    let center = lb.center();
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
    let markers = cli.markers;
    let overlay_of = |p32: &[[f32; 3]]| -> Overlay {
        let mut overlay = Overlay::default();
        if markers {
            let lm: Vec<Vector3<f64>> = puppet
                .iter()
                .flat_map(|p| p.strings.vertices.iter())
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
    let mut take = Take {
        mesh: &mesh,
        puppet: puppet.as_ref(),
        base,
        align_on: cli.align_on.clone(),
        animator: None,
        blend,
        renderer,
        out: cli.out.clone(),
        camera,
        opts,
        overlay_of: &overlay_of,
        keep: cli.pc2.is_some() || cli.glb.is_some() || cli.window,
        posed: Vec::new(),
        frames: Vec::new(),
        names: Vec::new(),
        lost: cli.lost,
        last_found: None,
        held: 0,
        ease: facecap_puppet::take::EaseBack::new(cli.ease_frames),
    };
    let preset = match cli.camera {
        View::Frontal => CameraPreset::Frontal,
        View::NearProfile => CameraPreset::NearProfile,
        View::Orbit => CameraPreset::Orbit,
    };
    let wopts = window::WindowOptions {
        size: (rw, rh),
        samples: cli.samples,
        render: opts,
        exit_after_frames: cli.exit_after_frames,
    };
    let live = cli.window && cli.stdin;
    if live {
        // The stream is read, posed (and written as PNG frames) on a thread of its own;
        // the window shows each frame as it arrives.
        let (tx, rx) = std::sync::mpsc::channel::<window::LiveFrame>();
        // Live frames are shown as they come; the rate (--fps, else the stream's, else
        // the default) only paces the looping after the stream ends.
        let fps = cli.fps.unwrap_or(DEFAULT_FPS);
        let playback = Playback::live(fps)?.with_camera(preset, cli.yaw, cli.pitch);
        // Set when a frame found the window gone: the take was cut short, even when the
        // reader has finished by the time the window's end is looked at.
        let cut_short = std::sync::atomic::AtomicBool::new(false);
        std::thread::scope(|scope| -> Result<()> {
            let cut = &cut_short;
            let producer = scope.spawn(move || {
                let r = take.run(source(), |name, p| {
                    // A closed window ends the take; the stream is not read further.
                    let sent = tx
                        .send(window::LiveFrame {
                            name: name.to_string(),
                            positions: p.to_vec(),
                        })
                        .is_ok();
                    if !sent {
                        cut.store(true, std::sync::atomic::Ordering::SeqCst);
                    }
                    sent
                });
                drop(tx);
                r.map(|n| (n, take.frames, take.names))
            });
            let wtake = window::Take {
                mesh: &mesh,
                frames: Vec::new(),
                names: Vec::new(),
                overlay: &overlay_of,
                center,
                radius,
                live: Some(rx),
                stream_fps: cli.fps.is_none().then(|| stream_fps.clone()),
            };
            let played = window::play(wtake, playback, &wopts)?;
            eprintln!(
                "puppet-render: window closed after {} drawn frames",
                played.drawn
            );
            if !producer.is_finished() || cut_short.load(std::sync::atomic::Ordering::SeqCst) {
                // The stream is still open (its reader may be waiting for input, so it
                // cannot be joined), or a frame that came after the window closed ended
                // it: stop here, saying what was and was not done.
                eprintln!(
                    "puppet-render: the window closed before the stream ended: stopping after {} frames{}",
                    played.frames,
                    if cli.pc2.is_some() {
                        "; no PC2 cache written"
                    } else {
                        ""
                    }
                );
                std::process::exit(facecap_cli::EXIT_PARTIAL.into());
            }
            let (n, frames, names) = producer
                .join()
                .map_err(|_| anyhow::anyhow!("the stream reader failed"))??;
            finish(&cli, &mesh, &frames, &names, n)
        })
    } else {
        let n = take.run(source(), |_, _| true)?;
        if cli.window {
            let wtake = window::Take {
                mesh: &mesh,
                frames: take.frames.clone(),
                names: take.names.clone(),
                overlay: &overlay_of,
                center,
                radius,
                live: None,
                stream_fps: None,
            };
            let fps = cli.fps.unwrap_or(DEFAULT_FPS);
            let playback = Playback::new(n, fps)?.with_camera(preset, cli.yaw, cli.pitch);
            let played = window::play(wtake, playback, &wopts)?;
            eprintln!(
                "puppet-render: window closed after {} drawn frames",
                played.drawn
            );
        }
        finish(&cli, &mesh, &take.frames, &take.names, n)
    }
}

/// Writes the PC2 cache (when asked for) and says how many frames there were.
fn finish(
    cli: &Cli,
    mesh: &TriMesh,
    frames: &[Vec<[f32; 3]>],
    names: &[String],
    n: usize,
) -> Result<()> {
    // The .glb is made first: a take it cannot hold leaves no output at all.
    let glb = match &cli.glb {
        Some(p) => {
            let fps = cli.fps.unwrap_or(DEFAULT_FPS);
            let (m, a) =
                facecap_puppet::gltf::keyframe_take(mesh, frames, names, fps, cli.metres_per_unit)
                    .with_context(|| format!("--glb {}", p.display()))?;
            let bytes = facecap_puppet::gltf::write_glb(&m, Some(&a))
                .with_context(|| format!("--glb {}", p.display()))?;
            Some((p, bytes))
        }
        None => None,
    };
    if let Some(p) = &cli.pc2 {
        let nv = frames.first().map_or(0, Vec::len);
        pc2::write_pc2(p, nv, 0.0, 1.0, frames)?;
    }
    if let Some((p, bytes)) = glb {
        facecap_core::fsutil::write_atomic(p, &bytes)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    eprintln!("puppet-render: {n} frames");
    Ok(())
}

/// Playback rate when neither `--fps` nor the stream gives one.
const DEFAULT_FPS: f64 = 25.0;

/// A frame of input: name, control shape, the image size its coordinates refer to, and
/// whether the tracker reported it lost.
type Input = (String, Shape3, (f64, f64), bool);

/// The input frames in order.
type Source<'a> = Box<dyn Iterator<Item = Result<Input>> + 'a>;

/// Poses the puppet for each input frame as it comes and writes what is asked for.
struct Take<'a> {
    mesh: &'a TriMesh,
    /// The strings' deformer (none for an avatar driven without strings).
    puppet: Option<&'a Puppet>,
    /// `--base`: shape, image size, what to call it.
    base: Option<(Shape3, (f64, f64), String)>,
    /// `--align-on`: the landmarks the alignments are computed on.
    align_on: Option<Vec<usize>>,
    animator: Option<Animator>,
    /// `--drive blendshapes`: the head's shapes and the solver (made at the base).
    blend: Option<Blend>,
    renderer: Option<Renderer>,
    out: Option<PathBuf>,
    camera: Camera,
    opts: RenderOptions,
    overlay_of: &'a (dyn Fn(&[[f32; 3]]) -> Overlay + Sync),
    /// Keep every posed frame (for the PC2 cache and the window).
    keep: bool,
    posed: Vec<Vector3<f32>>,
    frames: Vec<Vec<[f32; 3]>>,
    names: Vec<String>,
    /// What a lost frame shows.
    lost: Lost,
    /// The last found frame's positions (what `--lost hold` shows).
    last_found: Option<Vec<[f32; 3]>>,
    /// Frames shown held or at rest because the tracker lost them.
    held: usize,
    /// Found frames after a lost run blend back from what it showed (`--ease-frames`).
    ease: facecap_puppet::take::EaseBack,
}

impl Take<'_> {
    /// Runs the take over `source`, calling `each(name, positions)` after every frame
    /// (it returns false to stop early). Returns the number of frames.
    fn run(
        &mut self,
        source: Source,
        mut each: impl FnMut(&str, &[[f32; 3]]) -> bool,
    ) -> Result<usize> {
        let mut n = 0;
        for (i, input) in source.enumerate() {
            let (name, shape, (w, h), lost) = input?;
            let p32 = if lost && self.lost != Lost::Pose {
                self.held += 1;
                // The weights' temporal prior starts afresh after the loss.
                if let Some(s) = self.blend.as_mut().and_then(|b| b.solver.as_mut()) {
                    s.reset();
                }
                let shown = match (&self.last_found, self.lost) {
                    (Some(p), Lost::Hold) => p.clone(),
                    _ => self
                        .mesh
                        .positions
                        .iter()
                        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
                        .collect(),
                };
                self.ease.lost(&flat(&shown));
                shown
            } else {
                let mut p = self.pose(i, &name, &shape, (w, h))?;
                // Back from a lost run: blend from what it showed over --ease-frames
                // found frames, so the puppet does not jump.
                if self.ease.is_active() {
                    let mut v = flat(&p);
                    self.ease.found(&mut v);
                    for (q, c) in p.iter_mut().zip(v.chunks_exact(3)) {
                        *q = [c[0] as f32, c[1] as f32, c[2] as f32];
                    }
                }
                self.last_found = Some(p.clone());
                p
            };
            if let (Some(r), Some(dir)) = (self.renderer.as_mut(), &self.out) {
                r.set_positions(&p32)?;
                let img = r.render(&self.camera, &self.opts, &(self.overlay_of)(&p32))?;
                let out = dir.join(format!("{name}.png"));
                let mut bytes = Vec::new();
                img.write_to(
                    &mut std::io::Cursor::new(&mut bytes),
                    image::ImageFormat::Png,
                )?;
                facecap_core::fsutil::write_atomic(&out, &bytes)
                    .with_context(|| format!("cannot write {}", out.display()))?;
            }
            n += 1;
            let go_on = each(&name, &p32);
            if self.keep {
                self.frames.push(p32);
                self.names.push(name);
            }
            if !go_on {
                break;
            }
        }
        if n == 0 {
            bail!("no frames");
        }
        if self.held > 0 {
            eprintln!(
                "puppet-render: {} of {n} frames were lost by the tracker: {}",
                self.held,
                match (self.lost, self.last_found.is_some()) {
                    (Lost::Hold, true) => "each shows the last found pose",
                    (Lost::Hold, false) | (Lost::Rest, _) => "shown at the rest pose",
                    (Lost::Pose, _) => "posed anyway",
                }
            );
        }
        Ok(n)
    }

    /// The puppet's positions for frame `i`'s control shape.
    fn pose(
        &mut self,
        i: usize,
        name: &str,
        shape: &Shape3,
        (w, h): (f64, f64),
    ) -> Result<Vec<[f32; 3]>> {
        if let Some(blend) = &mut self.blend {
            let points = to_puppet_axes(shape, w, h).points;
            let solver = match &mut blend.solver {
                Some(s) => s,
                slot @ None => {
                    let (base, what) = match &self.base {
                        Some((s, (bw, bh), what)) => {
                            (to_puppet_axes(s, *bw, *bh).points, what.clone())
                        }
                        None => (points.clone(), format!("the first frame ({name})")),
                    };
                    let s = Solver::new(blend.basis.clone(), &base, SolverSettings::default())
                        .with_context(|| format!("base control shape {what}"))?;
                    slot.insert(s)
                }
            };
            let solution = solver
                .solve(&points)
                .with_context(|| format!("frame {i} ({name})"))?;
            return Ok(blend.positions(&solution.weights));
        }
        {
            let puppet = self
                .puppet
                .context("the strings drive this puppet, but it has none")?;
            // The base is the first found frame unless --base gave one.
            let animator = match &mut self.animator {
                Some(a) => &*a,
                slot @ None => {
                    let (base, (bw, bh), what) = match &self.base {
                        Some((s, size, what)) => (s, *size, what.clone()),
                        None => (shape, (w, h), format!("the first frame ({name})")),
                    };
                    let a = Animator::with_alignment(
                        &puppet.l_base,
                        &to_puppet_axes(base, bw, bh),
                        facecap_core::procrustes::FitKind::Similarity,
                        self.align_on.clone(),
                    )
                    .with_context(|| format!("base control shape {what}"))?;
                    slot.insert(a)
                }
            };
            let t = animator
                .translations(&to_puppet_axes(shape, w, h))
                .with_context(|| format!("frame {i} ({name})"))?;
            puppet.pose_into(&t, &mut self.posed)?;
        }
        if let Some(v) = self
            .posed
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            anyhow::bail!(
                "frame {i} ({name}): the deformer moved vertex {v} to a non-finite position"
            );
        }
        Ok(self.posed.iter().map(|p| [p.x, p.y, p.z]).collect())
    }
}

/// Positions as one flat vector (for [`facecap_puppet::take::EaseBack`]).
fn flat(p: &[[f32; 3]]) -> Vec<f64> {
    p.iter().flatten().map(|&v| f64::from(v)).collect()
}

/// What the solved weights move: the ICT-FaceKit head's shapes, or a glTF avatar's
/// ARKit-named targets.
enum Morphs {
    Ict(IctHead),
    Avatar(
        facecap_puppet::avatar::Avatar,
        facecap_puppet::avatar::Retarget,
    ),
}

/// `--drive blendshapes`: what the weights move, the ICT basis at the scheme's
/// landmarks, and the solver once the base is known.
struct Blend {
    morphs: Morphs,
    basis: ExpressionBasis,
    solver: Option<Solver>,
}

impl Blend {
    /// The puppet's vertices at ARKit weights `w`.
    fn positions(&self, w: &[f64]) -> Vec<[f32; 3]> {
        match &self.morphs {
            Morphs::Ict(head) => head.positions(w),
            Morphs::Avatar(a, r) => a.drive(r, w),
        }
    }

    /// The vertices the shapes move by half their largest move or more (the
    /// face: what the camera frames without strings).
    fn face_vertices(&self, mesh: &TriMesh) -> Vec<Vector3<f64>> {
        let mut moved = vec![false; mesh.positions.len()];
        let mut mark = |d: &mut dyn Iterator<Item = (usize, [f32; 3])>| {
            let d: Vec<(usize, f32)> = d
                .map(|(v, q)| (v, (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt()))
                .collect();
            let peak = d.iter().map(|x| x.1).fold(0.0, f32::max);
            for (v, m) in d {
                if m > 0.5 * peak
                    && let Some(slot) = moved.get_mut(v)
                {
                    *slot = true;
                }
            }
        };
        match &self.morphs {
            Morphs::Ict(head) => {
                for d in head.shapes.iter().filter_map(|(_, d)| d.as_ref()) {
                    mark(&mut d.iter().copied().enumerate());
                }
            }
            Morphs::Avatar(a, r) => {
                for &(t, _) in &r.driven {
                    mark(&mut a.targets[t].1.iter().map(|&(v, q)| (v as usize, q)));
                }
            }
        }
        let p: Vec<Vector3<f64>> = mesh
            .positions
            .iter()
            .zip(&moved)
            .filter(|(_, m)| **m)
            .map(|(p, _)| *p)
            .collect();
        if p.is_empty() {
            mesh.positions.clone()
        } else {
            p
        }
    }
}

/// The ICT-FaceKit head in `dir` (default: the shared data folder's) as the puppet's
/// blendshapes; the puppet must be its neutral mesh.
fn blend_driver(mesh: &TriMesh, strings: &Strings, dir: Option<PathBuf>) -> Result<Blend> {
    let dir = facecap_puppet::arkit::ict_dir(dir.as_deref());
    let head = IctHead::load(&dir)
        .context("--drive blendshapes: point --ict-dir at the ICT-FaceKit folder")?;
    if head.mesh.positions.len() != mesh.positions.len() {
        bail!(
            "--drive blendshapes: the puppet has {} vertices, the ICT-FaceKit head {}: the puppet must be the kit's generic_neutral_mesh.obj",
            mesh.positions.len(),
            head.mesh.positions.len()
        );
    }
    let basis =
        ExpressionBasis::from_ict_head(&head, strings).context("--strings on the ICT head")?;
    Ok(Blend {
        morphs: Morphs::Ict(head),
        basis,
        solver: None,
    })
}

/// A glTF avatar's ARKit-named targets as the puppet's blendshapes; the weights are
/// solved against the ICT-FaceKit head's shapes at the scheme's built-in landmarks.
fn avatar_driver(
    avatar: &facecap_puppet::avatar::Avatar,
    scheme: &str,
    dir: Option<PathBuf>,
    path: &Path,
) -> Result<Blend> {
    let retarget = avatar.retarget();
    if retarget.driven.is_empty() {
        bail!(
            "{}: none of its {} morph targets has an ARKit name (eyeBlinkLeft, jawOpen, ...): nothing to drive; give --strings and --drive strings to move it by its vertices",
            path.display(),
            avatar.targets.len()
        );
    }
    eprintln!(
        "puppet-render: {} ARKit targets of {} drive the avatar{}{}",
        retarget.driven.len(),
        avatar.targets.len(),
        if retarget.undriven.is_empty() {
            String::new()
        } else {
            format!("; not driven: {}", retarget.undriven.join(", "))
        },
        if retarget.missing.is_empty() {
            String::new()
        } else {
            format!("; it has no {}", retarget.missing.join(", "))
        }
    );
    let dir = facecap_puppet::arkit::ict_dir(dir.as_deref());
    let head = IctHead::load(&dir).context(
        "the weights are solved against the ICT-FaceKit head's shapes: point --ict-dir at the kit",
    )?;
    let strings = facecap_puppet::arkit::ict_strings(&dir, scheme)
        .with_context(|| format!("the landmarks of scheme '{scheme}' on the ICT head"))?;
    let basis = ExpressionBasis::from_ict_head(&head, &strings)
        .with_context(|| format!("scheme '{scheme}' on the ICT head"))?;
    Ok(Blend {
        morphs: Morphs::Avatar(avatar.clone(), retarget),
        basis,
        solver: None,
    })
}

/// The tracker's verdicts on shape files (`summary.csv` beside them, written by
/// `aam-track`), unless `--lost pose` needs none.
struct Statuses {
    read: bool,
    verdicts: facecap_core::formats::summary::Verdicts,
}

impl Statuses {
    fn new(read: bool) -> Self {
        Statuses {
            read,
            verdicts: Default::default(),
        }
    }

    /// Whether the frame `name` of shape file `path` was lost (false without a summary).
    fn is_lost(&mut self, path: &Path, name: &str) -> Result<bool> {
        if !self.read {
            return Ok(false);
        }
        self.verdicts.is_lost(path, name).with_context(|| {
            "puppet-render reads the tracker's summary.csv beside the shapes for the frames it lost (--lost pose ignores it)"
        })
    }
}
