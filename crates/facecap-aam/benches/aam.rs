//! Benchmarks of facecap-aam: one fit on a 640x480 frame with a model of about 10,000
//! texture pixels, grey, RGB and edge features (from a perturbed start, and in tracking: level 0 only,
//! from a nearby previous answer), and building the IMM model from 100 images.
//!
//! Real data come from `../shared/data` (or `FACECAP_SHARED`); without it the fits run
//! on a synthetic 640x480 set and the IMM build is skipped with a message.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_aam::eval::{Start, perturbed_state};
use facecap_aam::settings::BuildSettings;
use facecap_aam::synthetic::{SyntheticSpec, make_training_set};
use facecap_aam::training::expand_inputs;
use facecap_aam::{
    AamModel, FitSettings, Fitter, FrameImage, ImagePyramid, TextureChannels, TrainingSet,
};
use facecap_core::scheme::Scheme;

fn shared() -> PathBuf {
    facecap_core::shared::data_dir()
}

/// A 640x480 training set and a model of about 10,000 texture pixels.
fn frame_model(channels: TextureChannels) -> (TrainingSet, AamModel, &'static str) {
    let cootes = shared().join("icaam-cootes");
    if cootes.is_dir() {
        let files = expand_inputs(&[cootes.to_string_lossy().into_owned()]).unwrap();
        let scheme = Scheme::builtin("cootes-58").unwrap();
        let set = TrainingSet::load(&files, 3, channels, Some(&scheme)).unwrap();
        let s = BuildSettings {
            channels,
            reference_width: 100,
            // Three levels, as the figures in BENCHMARKS.md were measured (the defaults build four).
            levels: 3,
            triangulation: Some(cootes.join("triangulation.txt")),
            ..BuildSettings::default()
        };
        let m = AamModel::build(&set, &s, &mut |_, _, _| {}).unwrap();
        (set, m, "icaam-cootes 640x480")
    } else {
        eprintln!(
            "bench: {} missing; using a synthetic 640x480 set",
            cootes.display()
        );
        let spec = SyntheticSpec {
            width: 640,
            height: 480,
            face_width: 220.0,
            images: 16,
            levels: 3,
            ..SyntheticSpec::default()
        };
        let mut set = make_training_set(&spec).unwrap();
        for e in &mut set.examples {
            if let ImagePyramid::Grey(p) = &e.pyramid {
                let img = FrameImage::Grey(p.levels()[0].clone());
                e.pyramid = ImagePyramid::with_channels(&img, channels, 3).unwrap();
            }
        }
        let s = BuildSettings {
            channels,
            reference_width: 116,
            levels: 3,
            ..BuildSettings::default()
        };
        let m = AamModel::build(&set, &s, &mut |_, _, _| {}).unwrap();
        (set, m, "synthetic 640x480")
    }
}

fn fits(c: &mut Criterion) {
    fits_in(c, TextureChannels::Grey);
    fits_in(c, TextureChannels::Rgb);
    fits_in(c, TextureChannels::Edge);
}

fn fits_in(c: &mut Criterion, channels: TextureChannels) {
    let (set, model, what) = frame_model(channels);
    let ch = channels.name();
    eprintln!(
        "bench: {what}, {ch}: level 0 has {} texture values ({} pixels), {} combined modes",
        model.levels[0].n_samples(),
        model.levels[0].frame.num_samples(),
        model.levels[0].n_c()
    );
    let ex = &set.examples[set.len() / 2];
    let truth = ex.shape.xy();
    let mut fitter = Fitter::new(&model, FitSettings::default());
    let start = perturbed_state(&fitter, &truth, &Start::aam_api_set()[0], true).unwrap();
    c.bench_function(
        &format!("fit {ch}: perturbed start (x +10%), all levels, 640x480"),
        |b| b.iter(|| black_box(fitter.fit(&ex.pyramid, &start).unwrap().error)),
    );
    // Tracking: the previous frame's answer, 2 px away, level 0 only.
    let answer = fitter.fit(&ex.pyramid, &start).unwrap();
    let mut prev = answer.state.clone();
    prev.pose.tx += 2.0;
    prev.pose.ty -= 1.0;
    let mut tracking = Fitter::new(
        &model,
        FitSettings {
            start_level: Some(0),
            ..FitSettings::default()
        },
    );
    let once = tracking.fit(&ex.pyramid, &prev).unwrap();
    let all = fitter.fit(&ex.pyramid, &prev).unwrap();
    eprintln!(
        "bench: iterations: perturbed {} (all levels); tracking {} (level 0), {} (all levels); errors {:.4} {:.4} {:.4}",
        answer.iterations, once.iterations, all.iterations, answer.error, once.error, all.error
    );
    c.bench_function(
        &format!("fit {ch}: tracking from the previous answer, level 0, 640x480"),
        |b| b.iter(|| black_box(tracking.fit(&ex.pyramid, &prev).unwrap().error)),
    );
    // Tracking from the previous answer through all levels (the tracker's default).
    c.bench_function(
        &format!("fit {ch}: tracking from the previous answer, all levels, 640x480"),
        |b| b.iter(|| black_box(fitter.fit(&ex.pyramid, &prev).unwrap().error)),
    );
    // The image pyramid of a new frame (3 levels), which aam-track builds per frame.
    let img = match &ex.pyramid {
        ImagePyramid::Grey(p) => FrameImage::Grey(p.levels()[0].clone()),
        ImagePyramid::Rgb(v) => FrameImage::Rgb(v[0].clone()),
        // Edge pyramids keep no image: the frame is the file (or a synthetic stand-in).
        ImagePyramid::Edge(_) => {
            FrameImage::load(&ex.image_path, facecap_core::frame_image::Channels::Grey)
                .unwrap_or_else(|_| {
                    FrameImage::Grey(facecap_core::imageops::ImageF32::from_fn(
                        640,
                        480,
                        |x, y| ((x * 7 + y * 3) % 255) as f32,
                    ))
                })
        }
    };
    c.bench_function(&format!("pyramid {ch}: 3 levels of a 640x480 frame"), |b| {
        b.iter(|| black_box(fitter.pyramid(&img).unwrap().len()))
    });
}

fn build_imm(c: &mut Criterion) {
    let imm = shared().join("imm-frontal");
    if !imm.is_dir() {
        eprintln!(
            "bench: {} missing; skipping the IMM build benchmark",
            imm.display()
        );
        return;
    }
    let files = expand_inputs(&[imm.to_string_lossy().into_owned()]).unwrap();
    let s = BuildSettings::default();
    let set = TrainingSet::load_for(&files, &s, None, &mut |_, _| {}).unwrap();
    let mut g = c.benchmark_group("build");
    g.sample_size(10);
    g.bench_function(
        "IMM model from 100 images (defaults, calibrations included)",
        |b| {
            b.iter(|| {
                black_box(
                    AamModel::build(&set, &s, &mut |_, _, _| {})
                        .unwrap()
                        .levels
                        .len(),
                )
            })
        },
    );
    g.finish();
}

criterion_group!(benches, fits, build_imm);
criterion_main!(benches);
