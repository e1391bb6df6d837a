//! Per-frame deformation cost on the ICT FaceKit neutral mesh (26,719 vertices), one core.
//! Skips (prints a note) when ../shared/data is absent.

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_puppet::{DeformKind, IdwOptions, Puppet, RbfOptions, ict};
use nalgebra::Vector3;
use std::hint::black_box;
use std::path::PathBuf;

fn shared() -> PathBuf {
    facecap_core::shared::data_dir()
}

fn bench(c: &mut Criterion) {
    let dir = shared().join("ict-facekit");
    let (obj, json) = (
        dir.join("generic_neutral_mesh.obj"),
        dir.join("vertex_indices.json"),
    );
    if !obj.exists() || !json.exists() {
        eprintln!("skipping deform benchmark: {} is missing", dir.display());
        return;
    }
    let (mesh, strings) = ict::read_neutral(&dir).expect("ICT mesh and strings");
    let scheme = facecap_core::scheme::Scheme::builtin("ibug-68").expect("scheme");
    let t: Vec<Vector3<f64>> = (0..68)
        .map(|i| Vector3::new((i as f64 * 0.37).sin(), (i as f64 * 0.11).cos(), 0.1) * 0.3)
        .collect();
    let kinds = [
        ("idw", DeformKind::Idw(IdwOptions::default())),
        ("rbf", DeformKind::Rbf(RbfOptions::default())),
        (
            "rbf_dense",
            DeformKind::Rbf(RbfOptions {
                prune: 0.0,
                ..Default::default()
            }),
        ),
    ];
    for (name, kind) in kinds {
        let p = Puppet::bind(mesh.clone(), strings.clone(), Some(&scheme), kind).expect("bind");
        let mut out = Vec::new();
        c.bench_function(&format!("ict_pose_{name}"), |b| {
            b.iter(|| {
                p.pose_into(black_box(&t), &mut out).expect("pose");
                black_box(&out);
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
