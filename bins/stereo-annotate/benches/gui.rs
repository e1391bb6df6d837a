//! The annotation window's responsiveness (issue 16's targets), one core, on a face-synth
//! 640x480 pair:
//! - `click`: a click in the left image to the updated match and state (the gradient
//!   matcher along the row, the edit recorded, the autosave file written, with a pair's
//!   worth of history): target 5 ms; `match-and-edit`: the same without the autosave;
//! - `open-500`: opening a folder of 500 pairs (names and file states; images are read
//!   only for the pair shown) and the first pair (decoded, rectified for display):
//!   target 1 s;
//! - `frame-cpu`: one frame of the whole window at 1400x800 with every point placed
//!   (egui's layout and tessellation); `redraw`: the same drawn by wgpu and read back
//!   (lavapipe without a GPU; skipped without an adapter): target 16 ms. The window
//!   itself under Xvfb: `stereo-annotate gui FOLDER --bench-frames 200`.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use eframe::egui;
use facecap_camera::read_calibration;
use facecap_capture::NamingRule;
use facecap_core::scheme::Scheme;
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_synth::database::{DatabaseConfig, generate};
use facecap_synth::expression::Expression;
use stereo_annotate::folder::AnnotationFolder;
use stereo_annotate::gui::App;

fn app(pairs: &Path, out: &Path) -> App {
    let calib = read_calibration(&pairs.join("rig.ini")).expect("rig.ini");
    let ann = StereoAnnotator::new(
        calib.rig,
        calib.rectification,
        AnnotateOptions::for_depths(300.0, 900.0),
    )
    .expect("annotator");
    let folder = AnnotationFolder::open(pairs, out, &NamingRule::defaults()).expect("folder");
    App::new(
        folder,
        ann,
        Scheme::builtin("facecap-sparse").expect("scheme"),
        None,
    )
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("db");
    let config = DatabaseConfig {
        subjects: 1,
        expressions: vec![Expression::Neutral],
        supersampling: 1,
        ..DatabaseConfig::default()
    };
    generate(&config, &db, &|_, _, _| {}).expect("face-synth");
    let faces = db.join("faces");
    // One pair with its left landmarks (for the redraw), and 500 pairs (links to it).
    let one = dir.path().join("one");
    let many = dir.path().join("many");
    std::fs::create_dir_all(&one).expect("mkdir");
    std::fs::create_dir_all(&many).expect("mkdir");
    std::fs::copy(db.join("rig.ini"), one.join("rig.ini")).expect("copy");
    std::fs::copy(db.join("rig.ini"), many.join("rig.ini")).expect("copy");
    for ext in ["left.png", "right.png", "asf"] {
        let src = faces.join(format!("s00_neutral.{ext}"));
        std::fs::copy(&src, one.join(format!("s00_neutral.{ext}"))).expect("copy");
        if ext != "asf" {
            for k in 0..500 {
                let dst = many.join(format!("pair{k:03}.{ext}"));
                if std::fs::hard_link(&src, &dst).is_err() {
                    std::fs::copy(&src, &dst).expect("copy");
                }
            }
        }
    }
    let mut g = c.benchmark_group("annotate-window");
    g.sample_size(20);
    g.bench_function("open-500", |b| {
        b.iter(|| {
            let a = app(&many, &dir.path().join("out-many"));
            assert_eq!(a.folder.pairs.len(), 500);
            assert!(a.open.is_some());
            a.folder.summary()
        })
    });
    // Clicks on the pair's true points, in turn (the window's path from a click in
    // rectified pixels on).
    let mut a = app(&many, &dir.path().join("out-click"));
    let truth = facecap_core::formats::read_shape2(&faces.join("s00_neutral.asf"))
        .expect("asf")
        .to_pixels(640, 480)
        .expect("pixels")
        .points;
    // A pair is opened afresh every two passes over its landmarks (outside the timing),
    // so that the undo history and the autosave stay the size of a pair's annotation.
    let mut k = 0;
    g.bench_function("click", |b| {
        b.iter_custom(|iters| {
            let mut total = std::time::Duration::ZERO;
            for _ in 0..iters {
                if k % (2 * truth.len()) == 0 {
                    a.open_pair(0);
                }
                let i = k % truth.len();
                k += 1;
                let t = std::time::Instant::now();
                a.place_rectified(i, truth[i]);
                total += t.elapsed();
            }
            total
        })
    });
    // The same without the autosave file (the match and the edit alone).
    let calib = read_calibration(&many.join("rig.ini")).expect("rig.ini");
    let ann = StereoAnnotator::new(
        calib.rig,
        calib.rectification,
        AnnotateOptions::for_depths(300.0, 900.0),
    )
    .expect("annotator");
    let l = facecap_core::imageops::load_gray(&many.join("pair000.left.png")).expect("left");
    let r = facecap_core::imageops::load_gray(&many.join("pair000.right.png")).expect("right");
    let mut s = facecap_stereo::session::PairSession::new(&ann, l, r, truth.len()).expect("s");
    g.bench_function("match-and-edit", |b| {
        b.iter(|| {
            let i = k % truth.len();
            k += 1;
            s.place(i, truth[i]).expect("place")
        })
    });
    let gpu =
        facecap_render::Renderer::offscreen(16, 16, 1, facecap_render::BackendChoice::Gpu).is_ok();
    if gpu {
        let a = app(&one, &dir.path().join("out-one"));
        let mut h = egui_kittest::Harness::builder()
            .with_size(egui::vec2(1400.0, 800.0))
            .wgpu()
            .build_ui_state(|ui, app: &mut App| app.show(ui), a);
        h.run();
        let mut yaw = 0.0;
        g.bench_function("frame-cpu", |b| {
            b.iter(|| {
                yaw += 1.0;
                h.state_mut().yaw = yaw;
                h.step();
            })
        });
        g.bench_function("redraw", |b| {
            b.iter(|| {
                // Something changes every frame (the 3D view turns), as while dragging.
                yaw += 1.0;
                h.state_mut().yaw = yaw;
                h.step();
                h.render().expect("render")
            })
        });
    } else {
        eprintln!(
            "redraw skipped: no graphics adapter (apt-get install mesa-vulkan-drivers libvulkan1)"
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
