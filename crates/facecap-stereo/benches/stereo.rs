//! Benchmarks of issue 4: matching 34 landmarks with 21x21 windows over a 64-pixel
//! disparity range, and one whole pair (rectification of the needed pixels, matching,
//! reprojection, aspect-ratio step) on one core.

mod common;

use common::Workload;
use criterion::{Criterion, criterion_group, criterion_main};
use facecap_stereo::matching::Matcher;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let w = Workload::new();

    // Matching alone, on pre-rectified images (64-pixel range around the true disparities).
    let m = Matcher::new(&w.rectified_left, &w.rectified_right, w.params);
    c.bench_function(
        "match 34 landmarks, 21x21, 64 px range (rectified images)",
        |b| b.iter(|| black_box(m.match_points(black_box(&w.rectified_landmarks)))),
    );

    // Matching through the rectification (sampling the original images lazily).
    let (lv, rv) = w.views();
    let m2 = Matcher::new(&lv, &rv, w.params);
    c.bench_function(
        "match 34 landmarks, 21x21, 64 px range (through rectification)",
        |b| b.iter(|| black_box(m2.match_points(black_box(&w.rectified_landmarks)))),
    );

    // The whole pair as the batch runs it (images already decoded).
    let ann = w.annotator();
    let shape = w.shape();
    c.bench_function(
        "whole pair: 34 landmarks, rectify needed pixels, match, reproject, .asf3d shape",
        |b| b.iter(|| black_box(ann.training_shape(&w.left, &w.right, &shape).unwrap())),
    );

    c.bench_function(
        "full-image rectification of both images (for comparison)",
        |b| b.iter(|| black_box(w.rectify_both())),
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
