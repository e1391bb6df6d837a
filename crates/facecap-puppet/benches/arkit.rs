//! ARKit weights per frame (`facecap_puppet::arkit::Solver::solve`, one core): the ICT
//! head's 52 shapes at the facecap-sparse scheme's 36 landmarks, facecap-expressive's 44 and the 68 iBUG points
//! (target: under 0.2 ms a frame). Skips (prints a note) when ../shared/data is absent.

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_puppet::arkit::{ARKIT_NAMES, ExpressionBasis, Solver, SolverSettings, ict_strings};
use nalgebra::{Rotation3, Vector3};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let Some(dir) = facecap_core::shared::shared_folder(
        "ict-facekit",
        &[
            "generic_neutral_mesh.obj",
            "blendshapes.tar.gz",
            "vertex_indices.json",
        ],
    ) else {
        return;
    };
    for scheme in ["facecap-sparse", "facecap-expressive", "ibug-68"] {
        let strings = ict_strings(&dir, scheme).expect("strings");
        let basis = ExpressionBasis::from_ict(&dir, &strings).expect("basis");
        let mut w = vec![0.0; ARKIT_NAMES.len()];
        for (n, v) in [
            ("jawOpen", 0.4),
            ("mouthSmileLeft", 0.7),
            ("browInnerUp", 0.5),
        ] {
            w[ARKIT_NAMES.iter().position(|a| *a == n).expect("name")] = v;
        }
        let r = Rotation3::from_euler_angles(0.05, 0.1, 0.0);
        let frame: Vec<Vector3<f64>> = basis.landmarks(&w).iter().map(|p| r * p).collect();
        let mut solver =
            Solver::new(basis.clone(), &basis.neutral, SolverSettings::default()).expect("solver");
        c.bench_function(&format!("arkit_solve_{scheme}"), |b| {
            b.iter(|| {
                solver.reset();
                black_box(solver.solve(black_box(&frame)).expect("solve"))
            })
        });
        // A tracked take: each frame starts from the previous one's weights.
        c.bench_function(&format!("arkit_solve_{scheme}_tracked"), |b| {
            b.iter(|| black_box(solver.solve(black_box(&frame)).expect("solve")))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
