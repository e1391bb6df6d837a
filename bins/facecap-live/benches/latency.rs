//! The live pipeline without its window: a face-synth sequence (640x480, 150 frames of
//! subject 0, one of the three people the demo's model was built from, in frames it was
//! not built from) played at 30 fps through the camera path (`Paced`), tracked on one thread, the puppet posed and drawn off screen
//! on another, and each posed frame taken as soon as it is ready. Prints, per puppet and
//! picture size: latency from a frame leaving the source to its puppet picture ready
//! (mean, 95th percentile), tracking and puppet time, frames not posed, and the sustained
//! rate. The window's own cost (and the CPU it takes from the two stages on a machine
//! without a GPU) is measured by `facecap-live --exit-after-frames` (BENCHMARKS.md).
//!
//! ```text
//! make -C data demo            # the model (data/demo/model.amf)
//! cargo bench -p facecap-live --bench latency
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

struct Row {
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
    let pattern = seq.join("frame_*.png").display().to_string();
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
            let now = Instant::now();
            f.shown += 1;
            f.latency_ms
                .push((p.ready - p.tracked.arrived).as_secs_f64() * 1e3);
            f.shown_ms
                .push((now - p.tracked.arrived).as_secs_f64() * 1e3);
            f.track_ms.push(p.tracked.track_ms);
            f.puppet_ms.push(p.puppet_ms);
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
    let model_path = std::env::var_os("FACECAP_LIVE_MODEL")
        .map_or_else(|| root().join("data/demo/model.amf"), PathBuf::from);
    let Ok(model) = AamModel::load(&model_path) else {
        eprintln!(
            "no model at {}: run `make -C data demo` first (or set FACECAP_LIVE_MODEL)",
            model_path.display()
        );
        return;
    };
    let model: &'static AamModel = Box::leak(Box::new(model));
    let seq = sequence();
    let puppet_dir = root().join("data/puppet");
    let ict = root().join("../shared/data/ict-facekit/generic_neutral_mesh.obj");
    let mut cases: Vec<(&'static str, PathBuf, PathBuf, (u32, u32))> = vec![
        (
            "head.obj",
            puppet_dir.join("head.obj"),
            puppet_dir.join("head.strings"),
            (480, 480),
        ),
        (
            "head.obj",
            puppet_dir.join("head.obj"),
            puppet_dir.join("head.strings"),
            (320, 320),
        ),
    ];
    if ict.exists() {
        for size in [(480, 480), (320, 320)] {
            cases.push((
                "ICT head",
                ict.clone(),
                puppet_dir.join("ict-facekit.strings"),
                size,
            ));
        }
    } else {
        eprintln!("the ICT head: skipped ({} is missing)", ict.display());
    }
    let mut rows = Vec::new();
    for (name, obj, strings, size) in cases {
        let (figures, not_posed, tracked, wall_s, backend) = run(model, &seq, &obj, &strings, size);
        rows.push(Row {
            puppet: name,
            size,
            figures,
            not_posed,
            tracked,
            wall_s,
            backend,
        });
    }
    println!(
        "\n{FRAMES} frames of 640x480 at {FPS} fps, model {}, {} cores\n",
        model_path.display(),
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    println!(
        "| puppet | picture | drawn by | latency to the puppet ready, mean / p95 | tracking, mean | puppet, mean | not posed | sustained rate |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for r in &rows {
        let (lat, lat95) = Figures::mean_p95(&r.figures.latency_ms);
        let (trk, _) = Figures::mean_p95(&r.figures.track_ms);
        let (pup, _) = Figures::mean_p95(&r.figures.puppet_ms);
        println!(
            "| {} | {}x{} | {} | {lat:.1} / {lat95:.1} ms | {trk:.1} ms | {pup:.1} ms | {} of {} | {:.1} fps |",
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
