//! The live pipeline without its window: a face-synth sequence (640x480, 150 frames of
//! subject 0, one of the three people the demo's model was built from, in frames it was
//! not built from) played at 30 fps through the camera path (`Paced`), tracked on one thread, the puppet posed and drawn off screen
//! on another, and each posed frame taken as soon as it is ready. Prints, per puppet and
//! picture size: latency from a frame leaving the source to its puppet picture ready
//! (mean, 95th percentile), tracking and puppet time, frames not posed, and the sustained
//! rate. The window's own cost (and the CPU it takes from the two stages on a machine
//! without a GPU) is measured by `facecap-live --exit-after-frames` (BENCHMARKS.md).
//!
//! With `FACECAP_LIVE_IMM_MODEL` naming a model of the IMM faces (73 points), the same
//! for it on a real face: the first 150 frames of `../shared/data/franck/frames`, scaled
//! to 600x480 and centred in 640x480 frames, with the puppets' imm-73 strings.
//!
//! ```text
//! make -C data demo            # the model (data/demo/model.amf)
//! target/release/aam-build ../shared/data/imm-frontal -o imm.amf
//! FACECAP_LIVE_IMM_MODEL=imm.amf cargo bench -p facecap-live --bench latency
//! ```

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use facecap_aam::AamModel;
use facecap_aam::track::{TrackSettings, Tracker};
use facecap_capture::{ImageFiles, Paced};
use facecap_core::smooth::OneEuroSettings;
use facecap_live::pipeline::{Figures, PuppetStage, Shared};
use facecap_mesh::TriMesh;
use facecap_puppet::live::LivePuppet;
use facecap_puppet::{DeformKind, Puppet, Strings};
use facecap_render::BackendChoice;

const FRAMES: usize = 150;
const FPS: f64 = 30.0;

fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// The sequence, rendered once into the target folder.
fn sequence() -> PathBuf {
    let dir = root().join("target/facecap-live-bench");
    let seq = dir.join("sequence");
    if !seq.join(format!("frame_{:04}.png", FRAMES - 1)).exists() {
        eprintln!(
            "rendering the {FRAMES}-frame sequence into {} ...",
            dir.display()
        );
        let config = facecap_synth::database::DatabaseConfig {
            subjects: 4,
            sequence_frames: FRAMES,
            no_faces: true,
            ..Default::default()
        };
        facecap_synth::database::generate(&config, &dir, &|_, _, _| {}).expect("face-synth");
    }
    seq
}

/// franck's first frames in 640x480 frames, written once into the target folder.
fn franck_640() -> Option<PathBuf> {
    let src = root().join("../shared/data/franck/frames");
    let dir = root().join("target/facecap-live-bench/franck640");
    if dir.join(format!("{:05}.png", FRAMES - 1)).exists() {
        return Some(dir);
    }
    std::fs::create_dir_all(&dir).ok()?;
    for k in 0..FRAMES {
        let img = image::open(src.join(format!("{k:05}.jpg")))
            .ok()?
            .to_luma8();
        let small = image::imageops::resize(&img, 600, 480, image::imageops::FilterType::Triangle);
        let mut frame = image::GrayImage::from_pixel(640, 480, image::Luma([128]));
        image::imageops::overlay(&mut frame, &small, 20, 0);
        frame.save(dir.join(format!("{k:05}.png"))).ok()?;
    }
    Some(dir)
}

struct Row {
    model: &'static str,
    puppet: &'static str,
    size: (u32, u32),
    figures: Figures,
    not_posed: u64,
    tracked: u64,
    wall_s: f64,
    backend: String,
}

fn run(
    model: &'static AamModel,
    seq: &Path,
    obj: &Path,
    strings: &Path,
    size: (u32, u32),
) -> (Figures, u64, u64, f64, String) {
    let mesh = TriMesh::load_obj(obj).expect("puppet mesh");
    let strings = Strings::read(strings).expect("strings");
    let scheme = facecap_core::scheme::Scheme::builtin_or_file(&strings.scheme).ok();
    let puppet = Puppet::bind(mesh, strings, scheme.as_ref(), DeformKind::default()).expect("bind");
    let stage = PuppetStage::new(LivePuppet::new(puppet, None, 5), size, BackendChoice::Auto);
    let backend = match facecap_render::Renderer::offscreen(8, 8, 1, BackendChoice::Auto) {
        Ok(r) => match r.fallback_reason() {
            Some(_) => format!("the CPU rasterizer ({})", r.adapter_info()),
            None => r.adapter_info(),
        },
        Err(e) => format!("none: {e}"),
    };
    let pattern = seq.join("*.png").display().to_string();
    let source = Paced::new(
        ImageFiles::new(&[pattern])
            .expect("frames")
            .with_channels(model.settings.channels.frame_channels())
            .with_fps(FPS)
            .expect("fps"),
    );
    let shared = Arc::new(Shared::default());
    shared.smoothing.store(true, Ordering::SeqCst);
    let tracker_thread = {
        let shared = shared.clone();
        std::thread::spawn(move || {
            let tracker = Tracker::new(model, TrackSettings::default()).expect("tracker");
            facecap_live::pipeline::run(source, tracker, OneEuroSettings::default(), &shared)
        })
    };
    let poser = {
        let shared = shared.clone();
        std::thread::spawn(move || facecap_live::pipeline::pose(stage, &shared))
    };
    let mut f = Figures::default();
    let start = Instant::now();
    loop {
        if let Some(p) = shared.take() {
            f.record(&p, Instant::now());
        } else if shared.finished() {
            break;
        } else {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let _ = tracker_thread.join();
    let _ = poser.join();
    if let Some(e) = shared.puppet_error() {
        eprintln!("the puppet: {e}");
    }
    (
        f,
        shared.not_shown(),
        shared.tracked.load(Ordering::SeqCst),
        wall,
        backend,
    )
}

fn main() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // The Vulkan loader complains on every adapter query without one.
        let dir = root().join("target/facecap-live-bench/xdg");
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            // SAFETY: set before any other thread starts.
            unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
        }
    }
    let demo_path = std::env::var_os("FACECAP_LIVE_MODEL")
        .map_or_else(|| root().join("data/demo/model.amf"), PathBuf::from);
    let puppet_dir = root().join("data/puppet");
    let ict = root().join("../shared/data/ict-facekit/generic_neutral_mesh.obj");
    if !ict.exists() {
        eprintln!("the ICT head: skipped ({} is missing)", ict.display());
    }
    let mut rows = Vec::new();
    let mut models: Vec<(&'static str, PathBuf, &'static str)> =
        vec![("demo (facecap-sparse)", demo_path, "")];
    if let Some(p) = std::env::var_os("FACECAP_LIVE_IMM_MODEL") {
        models.push(("IMM (imm-73)", PathBuf::from(p), "-imm73"));
    }
    for (label, path, suffix) in models {
        let Ok(model) = AamModel::load(&path) else {
            eprintln!(
                "no model at {}: run `make -C data demo` first (or set FACECAP_LIVE_MODEL)",
                path.display()
            );
            continue;
        };
        let model: &'static AamModel = Box::leak(Box::new(model));
        let frames = if suffix.is_empty() {
            sequence()
        } else {
            match franck_640() {
                Some(d) => d,
                None => {
                    eprintln!("{label}: skipped (../shared/data/franck/frames is missing)");
                    continue;
                }
            }
        };
        let mut cases: Vec<(&'static str, PathBuf, PathBuf, (u32, u32))> = Vec::new();
        for size in [(480, 480), (320, 320)] {
            cases.push((
                "head.obj",
                puppet_dir.join("head.obj"),
                puppet_dir.join(format!("head{suffix}.strings")),
                size,
            ));
        }
        if ict.exists() {
            for size in [(480, 480), (320, 320)] {
                cases.push((
                    "ICT head",
                    ict.clone(),
                    puppet_dir.join(format!("ict-facekit{suffix}.strings")),
                    size,
                ));
            }
        }
        for (name, obj, strings, size) in cases {
            let (figures, not_posed, tracked, wall_s, backend) =
                run(model, &frames, &obj, &strings, size);
            rows.push(Row {
                model: label,
                puppet: name,
                size,
                figures,
                not_posed,
                tracked,
                wall_s,
                backend,
            });
        }
    }
    println!(
        "\n{FRAMES} frames of 640x480 at {FPS} fps, {} cores\n",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    println!(
        "| model | puppet | picture | drawn by | latency to the puppet ready, mean / p95 | tracking, mean | puppet, mean | not posed | sustained rate |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        let (lat, lat95) = Figures::mean_p95(&r.figures.latency_ms);
        let (trk, _) = Figures::mean_p95(&r.figures.track_ms);
        let (pup, _) = Figures::mean_p95(&r.figures.puppet_ms);
        println!(
            "| {} | {} | {}x{} | {} | {lat:.1} / {lat95:.1} ms | {trk:.1} ms | {pup:.1} ms | {} of {} | {:.1} fps |",
            r.model,
            r.puppet,
            r.size.0,
            r.size.1,
            r.backend,
            r.not_posed,
            r.tracked,
            r.figures.shown as f64 / r.wall_s,
        );
    }
}
