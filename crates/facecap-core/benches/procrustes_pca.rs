//! Benchmarks of Procrustes alignment, generalised Procrustes analysis and PCA.
//!
//! Targets: GPA of 240 shapes of 73 points (2D) under 5 ms; PCA of 100 samples of
//! 30 000 dimensions under 1 s.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_core::pca::{Pca, PcaOptions};
use facecap_core::procrustes::{
    FitKind, GpaOptions, Similarity, align_with, generalized_procrustes,
};
use facecap_core::rng::Rng;
use facecap_core::shape::{Coordinates, Shape};
use nalgebra::{DMatrix, Quaternion, SVector, UnitQuaternion, Vector2, Vector3};

/// `count` noisy, randomly placed copies of one random shape of `n` points.
fn shape_set<const D: usize>(
    rng: &mut Rng,
    n: usize,
    count: usize,
    transform: impl Fn(&mut Rng) -> Similarity<D>,
) -> Vec<Shape<D>> {
    let base: Vec<SVector<f64, D>> = (0..n)
        .map(|_| SVector::from_fn(|_, _| rng.normal() * 50.0))
        .collect();
    (0..count)
        .map(|_| {
            let pts = base
                .iter()
                .map(|p| p + SVector::<f64, D>::from_fn(|_, _| rng.normal() * 2.0))
                .collect();
            transform(rng).apply(&Shape::from_points(pts, Coordinates::Pixels))
        })
        .collect()
}

fn sim2(rng: &mut Rng) -> Similarity<2> {
    Similarity::from_angle(
        0.5 + 1.5 * rng.uniform(),
        rng.normal(),
        Vector2::new(rng.normal(), rng.normal()) * 100.0,
    )
}

fn sim3(rng: &mut Rng) -> Similarity<3> {
    let q = Quaternion::new(rng.normal(), rng.normal(), rng.normal(), rng.normal());
    Similarity::new(
        0.5 + 1.5 * rng.uniform(),
        *UnitQuaternion::from_quaternion(q)
            .to_rotation_matrix()
            .matrix(),
        Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 100.0,
    )
}

/// Times the similarity alignment of the first shape onto the second.
fn bench_align<const D: usize>(c: &mut Criterion, name: &str, shapes: &[Shape<D>]) {
    c.bench_function(name, |b| {
        b.iter(|| {
            align_with(
                black_box(&shapes[0]),
                black_box(&shapes[1]),
                FitKind::Similarity,
            )
        })
    });
}

fn procrustes(c: &mut Criterion) {
    let mut rng = Rng::new(1);
    let shapes2 = shape_set(&mut rng, 73, 240, sim2);
    let shapes3 = shape_set(&mut rng, 73, 240, sim3);
    let opts = GpaOptions::default();
    bench_align(c, "align_2d_73", &shapes2);
    bench_align(c, "align_3d_73", &shapes3);
    c.bench_function("gpa_2d_240x73", |b| {
        b.iter(|| generalized_procrustes(black_box(&shapes2), &opts))
    });
    let tangent = GpaOptions {
        tangent_projection: true,
        ..opts
    };
    c.bench_function("gpa_2d_240x73_tangent", |b| {
        b.iter(|| generalized_procrustes(black_box(&shapes2), &tangent))
    });
    c.bench_function("gpa_3d_240x73", |b| {
        b.iter(|| generalized_procrustes(black_box(&shapes3), &opts))
    });
}

fn pca(c: &mut Criterion) {
    let mut rng = Rng::new(2);
    let (d, n, rank) = (30_000, 100, 20);
    // Low-rank structure plus noise, like texture vectors.
    let basis = DMatrix::from_fn(d, rank, |_, _| rng.normal());
    let coeffs = DMatrix::from_fn(rank, n, |i, _| rng.normal() * (rank - i) as f64);
    let noise = DMatrix::from_fn(d, n, |_, _| rng.normal() * 0.1);
    let x = basis * coeffs + noise;
    let opts = PcaOptions::default();
    let mut group = c.benchmark_group("pca");
    group.sample_size(10);
    group.bench_function("pca_100x30000_gram", |b| {
        b.iter(|| Pca::from_columns_with(black_box(&x), &opts))
    });
    group.finish();
}

criterion_group!(benches, procrustes, pca);
criterion_main!(benches);
