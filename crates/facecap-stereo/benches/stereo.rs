//! Benchmarks of issue 4: matching 34 landmarks with 21x21 windows over a 64-pixel
//! disparity range, and one whole pair (rectification of the needed pixels, matching,
//! reprojection, aspect-ratio step) on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_camera::synthetic::{Scene, unrectified_rig};
use facecap_camera::{Rectification, RectifyOptions};
use facecap_core::shape::{Coordinates, Shape2};
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_stereo::matching::{MatchParams, Matcher, RectifiedView};
use nalgebra::Vector2;
use std::hint::black_box;

fn landmarks() -> Vec<Vector2<f64>> {
    (0..34)
        .map(|k| {
            let t = k as f64 * 0.9;
            Vector2::new(320.0 + 60.0 * t.sin(), 240.0 + 70.0 * (1.7 * t).cos())
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let rig = unrectified_rig();
    let scene = Scene::sphere_on_wall(550.0);
    let (l, r) = scene.render_pair(&rig);
    let rect = Rectification::compute(&rig, &RectifyOptions::default()).unwrap();
    let pts = landmarks();

    // Matching alone, on pre-rectified images (64-pixel range around the true disparities).
    let rl = rect.rectify_left_image(&rig, &l, 0.0);
    let rr = rect.rectify_right_image(&rig, &r, 0.0);
    let rpts: Vec<Vector2<f64>> = pts
        .iter()
        .map(|&p| rect.rectify_left_point(&rig, p))
        .collect();
    let params = MatchParams {
        window: 21,
        min_disparity: 70,
        max_disparity: 134,
        ..Default::default()
    };
    let m = Matcher::new(&rl, &rr, params);
    c.bench_function(
        "match 34 landmarks, 21x21, 64 px range (rectified images)",
        |b| b.iter(|| black_box(m.match_points(black_box(&rpts)))),
    );

    // Matching through the rectification (sampling the original images lazily).
    let lv = RectifiedView::left(&rig, &rect, &l);
    let rv = RectifiedView::right(&rig, &rect, &r);
    let m2 = Matcher::new(&lv, &rv, params);
    c.bench_function(
        "match 34 landmarks, 21x21, 64 px range (through rectification)",
        |b| b.iter(|| black_box(m2.match_points(black_box(&rpts)))),
    );

    // The whole pair as the batch runs it (images already decoded).
    let opts = AnnotateOptions {
        matching: params,
        ..Default::default()
    };
    let ann = StereoAnnotator::new(rig, Some(rect), opts).unwrap();
    let shape = Shape2::from_points(pts.clone(), Coordinates::Pixels);
    c.bench_function(
        "whole pair: 34 landmarks, rectify needed pixels, match, reproject, .asf3d shape",
        |b| b.iter(|| black_box(ann.training_shape(&l, &r, &shape).unwrap())),
    );

    c.bench_function(
        "full-image rectification of both images (for comparison)",
        |b| {
            b.iter(|| {
                black_box(rect.rectify_left_image(&rig, &l, 0.0));
                black_box(rect.rectify_right_image(&rig, &r, 0.0));
            })
        },
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
