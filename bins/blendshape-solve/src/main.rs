//! `blendshape-solve`: ARKit blendshape weights from tracked 3D landmarks.
//!
//! ```text
//! blendshape-solve --csv take.csv --glb take.glb TRACK/*.asf3d
//! aam-track MODEL --stdout FRAMES | blendshape-solve --stdin --vmc 127.0.0.1:39539
//! ```
//!
//! Reads control shapes (`.asf3d` files, with the tracker's `summary.csv` beside them,
//! or with `--stdin` the `aam-track --stdout` stream), takes `--base FILE` or the first
//! frame the tracker found as the actor's neutral, and solves every frame's 52 ARKit
//! weights and head rotation against the ICT-FaceKit head's expression shapes
//! (`facecap_puppet::arkit`; the kit is read from `--ict-dir`, by default
//! `../shared/data/ict-facekit`). Shapes the scheme's landmarks cannot see are 0 and
//! listed on standard error and in the JSON. `--csv` writes one row a frame (the
//! shapes in ARKit's order, then head yaw, pitch, roll in degrees and the fit's residual),
//! `--json` the same with the metadata, `--glb` the ICT head with its 52 ARKit morph
//! targets (`mesh.extras.targetNames`) and the take as an animation of their weights and
//! the head's rotation (keyed at the stream's frame times, else at `--fps`),
//! `--live-link` a Live Link Face CSV (Unreal's iPhone app's recording format), and
//! `--vmc HOST[:PORT]` sends every frame as it is solved to a VMC receiver (VTuber tools;
//! OSC over UDP, port 39539 by default). Frames are solved as they arrive, so a live
//! stream drives the receiver live; the files are written when the input ends. A frame
//! the tracker lost keeps the last found frame's weights (`--lost hold`, the default),
//! goes to rest (`rest`) or is solved anyway (`pose`).

use anyhow::{Context, Result, bail};
use clap::{Parser, ValueEnum};
use facecap_core::formats::stream::StreamReader;
use facecap_core::shape::Shape3;
use facecap_puppet::arkit::{
    ExpressionBasis, IctHead, SolverSettings, TakeFrame, TakeRow, TakeSolver, ict_strings,
    take_csv, take_json, take_live_link_csv,
};
use facecap_puppet::gltf::{MorphAnimation, write_glb};
use facecap_puppet::take::LostPolicy;
use facecap_puppet::vmc::VmcSender;
use facecap_puppet::{Strings, to_puppet_axes};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

/// What a frame the tracker reported lost gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Lost {
    /// The weights and head pose of the last found frame (rest before the first one).
    Hold,
    /// Every weight 0 and the neutral head pose.
    Rest,
    /// Solved from the lost frame's shape anyway.
    Pose,
}

/// ARKit blendshape weights and head pose from tracked 3D landmarks.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Control shapes (.asf3d), in take order.
    frames: Vec<PathBuf>,
    /// Read the aam-track stream from standard input instead of FRAMES.
    #[arg(long)]
    stdin: bool,
    /// The actor's neutral control shape (default: from the first frames the tracker
    /// found, `--neutral-frames`).
    #[arg(long)]
    base: Option<PathBuf>,
    /// Without `--base`: the neutral is the median of the first N frames the tracker
    /// found (the actor holds still at the start of the take); they are solved once it
    /// is known.
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1000))]
    neutral_frames: u64,
    /// Image size the control shapes' relative coordinates refer to, WxH (`.asf3d`
    /// files, `--base`, streams older than v3).
    #[arg(long, default_value = "640x480")]
    image_size: String,
    /// Frames the tracker reported lost (the stream's status, or `summary.csv` beside
    /// the shape files).
    #[arg(long, value_enum, default_value_t = Lost::Hold)]
    lost: Lost,
    /// After frames the tracker lost, blend back from what they showed over this many
    /// found frames (0: at once).
    #[arg(long, default_value_t = 3)]
    ease_frames: usize,
    /// The ICT-FaceKit folder (generic_neutral_mesh.obj, blendshapes.tar.gz) [default:
    /// ict-facekit in the shared data folder, ../shared/data or $FACECAP_SHARED].
    #[arg(long)]
    ict_dir: Option<PathBuf>,
    /// Landmark scheme of the control shapes [default: facecap-sparse for 36 points,
    /// facecap-expressive for 44, ibug-68 for 68].
    #[arg(long)]
    scheme: Option<String>,
    /// Strings tying the scheme's landmarks to ICT head vertices [default: built in for
    /// facecap-sparse, facecap-expressive and ibug-68].
    #[arg(long)]
    strings: Option<PathBuf>,
    /// Write the weights as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write the weights and the metadata as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the ICT head with its 52 ARKit morph targets and the take as a glTF binary
    /// (.glb: Blender, Unity, Unreal, three.js).
    #[arg(long)]
    glb: Option<PathBuf>,
    /// Write the weights and head rotation as a Live Link Face CSV (Unreal).
    #[arg(long)]
    live_link: Option<PathBuf>,
    /// Send every frame to a VMC receiver, HOST[:PORT] (port 39539 by default).
    #[arg(long, value_name = "HOST[:PORT]")]
    vmc: Option<String>,
    /// Frame rate of the take when the frames carry no times (shape files, streams
    /// without a clock): the .glb's keys and the Live Link timecodes.
    #[arg(long, default_value_t = 30.0, value_parser = facecap_cli::positive)]
    fps: f64,
    /// A shape's gain, NAME=FACTOR (repeatable; weights are clamped to 1 after it).
    #[arg(long, value_name = "NAME=FACTOR")]
    gain: Vec<String>,
    /// L1 prior on the weights (fraction of the basis's mean squared norm).
    #[arg(long, default_value_t = SolverSettings::default().sparsity, value_parser = facecap_cli::non_negative)]
    sparsity: f64,
    /// Prior towards the previous frame's weights (same units).
    #[arg(long, default_value_t = SolverSettings::default().temporal, value_parser = facecap_cli::non_negative)]
    temporal: f64,
    /// Ridge on the weights (same units).
    #[arg(long, default_value_t = SolverSettings::default().ridge, value_parser = facecap_cli::non_negative)]
    ridge: f64,
    /// No notes on standard error.
    #[arg(short, long)]
    quiet: bool,
}

fn main() -> std::process::ExitCode {
    facecap_cli::main("blendshape-solve", || run(Cli::parse()))
}

/// A frame as it comes: name, shape, the image size its relative coordinates refer to,
/// whether the tracker lost it, its time (seconds) if the source has a clock.
type Frame = (String, Shape3, (f64, f64), bool, Option<f64>);

fn run(cli: Cli) -> Result<()> {
    if cli.csv.is_none()
        && cli.json.is_none()
        && cli.glb.is_none()
        && cli.live_link.is_none()
        && cli.vmc.is_none()
    {
        bail!("nothing to do: give --csv, --json, --glb, --live-link FILE and/or --vmc HOST");
    }
    if cli.stdin != cli.frames.is_empty() {
        bail!("give either control shapes (FRAMES...) or --stdin");
    }
    let (iw, ih) = facecap_cli::parse_size(&cli.image_size, "--image-size")?;
    let default_size = (iw as f64, ih as f64);
    let mut frames = frame_source(&cli, default_size);
    let first = match frames.next() {
        Some(f) => f?,
        None => bail!("the stream holds no frames"),
    };
    let n_points = first.1.points.len();
    let dir = facecap_puppet::arkit::ict_dir(cli.ict_dir.as_deref());
    let strings = match &cli.strings {
        Some(p) => Strings::read(p).context("--strings")?,
        None => {
            let scheme = match (&cli.scheme, n_points) {
                (Some(s), _) => s.clone(),
                (None, 36) => "facecap-sparse".into(),
                (None, 44) => "facecap-expressive".into(),
                (None, 68) => "ibug-68".into(),
                (None, n) => bail!(
                    "control shapes of {n} points: give --scheme, or --strings for the ICT head"
                ),
            };
            ict_strings(&dir, &scheme).with_context(|| format!("--scheme {scheme}"))?
        }
    };
    if strings.len() != n_points {
        bail!(
            "the control shapes have {n_points} points, the strings for the ICT head {}",
            strings.len()
        );
    }
    // The weights are solved against the kit's expression shapes.
    let head = IctHead::load(&dir).with_context(|| {
        format!(
            "point --ict-dir at the ICT-FaceKit folder, or {} at a shared data folder that holds ict-facekit/",
            facecap_core::shared::SHARED_ENV
        )
    })?;
    let basis = ExpressionBasis::from_ict_head(&head, &strings).context("the ICT-FaceKit head")?;
    let names = basis.names.clone();
    let unobserved: Vec<String> = basis.unobserved().iter().map(|s| s.to_string()).collect();
    if !cli.quiet && !unobserved.is_empty() {
        eprintln!(
            "blendshape-solve: the landmarks cannot see {} (reported as 0)",
            unobserved.join(", ")
        );
    }
    let settings = SolverSettings {
        sparsity: cli.sparsity,
        temporal: cli.temporal,
        ridge: cli.ridge,
        ..Default::default()
    };
    let mut gains = vec![1.0; names.len()];
    for g in &cli.gain {
        let (name, v) = g
            .split_once('=')
            .with_context(|| format!("--gain {g}: expected NAME=FACTOR"))?;
        let v = facecap_cli::non_negative(v).map_err(|e| anyhow::anyhow!("--gain {g}: {e}"))?;
        let k = names
            .iter()
            .position(|n| n == name)
            .with_context(|| format!("--gain {g}: no shape named '{name}' (ARKit's names)"))?;
        gains[k] = v;
    }
    let base = match &cli.base {
        Some(p) => Some(puppet_points(&read_frame(p)?, default_size)),
        None => None,
    };
    let policy = match cli.lost {
        Lost::Hold => LostPolicy::Hold,
        Lost::Rest => LostPolicy::Rest,
        Lost::Pose => LostPolicy::Pose,
    };
    // The neutral: --base, else the median of the first --neutral-frames frames the
    // tracker found (the frames until then wait, then are solved against it).
    let mut take = TakeSolver::new(
        basis,
        settings,
        gains,
        policy,
        cli.ease_frames,
        cli.neutral_frames as usize,
        base.as_deref(),
    )
    .with_context(|| match &cli.base {
        Some(p) => format!("the neutral shape --base {}", p.display()),
        None => "the neutral shape".into(),
    })?;
    let vmc = match &cli.vmc {
        Some(a) => Some(VmcSender::connect(a).context("--vmc")?),
        None => None,
    };
    let mut rows: Vec<TakeRow> = Vec::new();
    let mut times: Vec<Option<f64>> = Vec::new();
    let mut keep = |ready: Vec<(TakeRow, Option<f64>)>| -> Result<()> {
        for (row, time) in ready {
            if let Some(v) = &vmc {
                v.send(&names, &row.weights, &row.head_rotation())
                    .with_context(|| format!("frame {}", row.name))?;
            }
            rows.push(row);
            times.push(time);
        }
        Ok(())
    };
    for frame in std::iter::once(Ok(first)).chain(frames) {
        let (name, shape, size, lost, time) = frame?;
        if shape.points.len() != n_points {
            bail!(
                "frame {name}: {} points, the take's first frame {n_points}",
                shape.points.len()
            );
        }
        let points = puppet_points(&shape, size);
        keep(take.push(TakeFrame {
            name,
            points,
            lost,
            time,
        })?)?;
    }
    keep(take.finish().context("give the neutral as --base FILE")?)?;
    // The take's clock: the frames' own times, else --fps.
    let times: Vec<f64> = match times.iter().copied().collect::<Option<Vec<f64>>>() {
        Some(t) => t,
        None => (0..rows.len()).map(|i| i as f64 / cli.fps).collect(),
    };
    // Every output is made before any is written: a failure leaves none of them.
    let mut outputs: Vec<(&Path, Vec<u8>)> = Vec::new();
    if let Some(p) = &cli.csv {
        outputs.push((p, take_csv(&names, &rows).into_bytes()));
    }
    if let Some(p) = &cli.json {
        outputs.push((
            p,
            serde_json::to_string_pretty(&take_json(take.basis(), &rows))?.into_bytes(),
        ));
    }
    if let Some(p) = &cli.live_link {
        outputs.push((
            p,
            take_live_link_csv(&names, &rows, &times, cli.fps).into_bytes(),
        ));
    }
    if let Some(p) = &cli.glb {
        // A stream may repeat a time (its clock never goes back); glTF keys must
        // increase: a repeated time moves on by a millisecond.
        let mut keys = times.clone();
        for k in 1..keys.len() {
            if keys[k] as f32 <= keys[k - 1] as f32 {
                keys[k] = keys[k - 1] + 1e-3;
            }
        }
        let animation = MorphAnimation {
            times: keys,
            weights: rows.iter().map(|r| r.weights.clone()).collect(),
            rotations: Some(rows.iter().map(TakeRow::head_rotation).collect()),
        };
        let unobserved: Vec<&str> = unobserved.iter().map(String::as_str).collect();
        let bytes = write_glb(&head.morph_mesh(&unobserved), Some(&animation))
            .with_context(|| format!("--glb {}", p.display()))?;
        outputs.push((p, bytes));
    }
    for (p, bytes) in outputs {
        facecap_core::fsutil::write_atomic(p, &bytes)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if !cli.quiet {
        let lost = rows.iter().filter(|r| r.lost).count();
        eprintln!(
            "blendshape-solve: {} frames ({lost} lost), {} shapes solved",
            rows.len(),
            names.len() - unobserved.len()
        );
    }
    Ok(())
}

fn read_frame(path: &Path) -> Result<Shape3> {
    facecap_core::formats::read_shape(path)
        .with_context(|| format!("control shape {}", path.display()))
}

fn puppet_points(shape: &Shape3, (w, h): (f64, f64)) -> Vec<Vector3<f64>> {
    to_puppet_axes(shape, w, h).points
}

/// The take's frames as they come, with the tracker's verdicts (a stream is read line by
/// line, so each frame is solved as it arrives).
fn frame_source(cli: &Cli, default_size: (f64, f64)) -> Box<dyn Iterator<Item = Result<Frame>>> {
    if cli.stdin {
        Box::new(StreamReader::new(std::io::stdin().lock()).map(move |f| {
            let f = f.context("standard input")?;
            let size = f.size.map_or(default_size, |(w, h)| (w as f64, h as f64));
            let lost = f.status == facecap_core::formats::summary::LOST;
            Ok((f.name, f.shape, size, lost, f.time))
        }))
    } else {
        let mut verdicts = facecap_core::formats::summary::Verdicts::new();
        let files = cli.frames.clone();
        Box::new(files.into_iter().enumerate().map(move |(i, p)| {
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| format!("frame{i}"));
            // Read under every policy: a lost frame never becomes the neutral, and the
            // output says which frames were lost.
            let lost = verdicts
                .is_lost(&p, &name)
                .context("the tracker's summary.csv beside the shapes")?;
            Ok((name, read_frame(&p)?, default_size, lost, None))
        }))
    }
}
