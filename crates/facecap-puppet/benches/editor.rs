//! The string editor's click (`facecap_puppet::editor`), one core: a pick by one ray and
//! the nine rays `puppet-strings` snaps a click over, on the sample puppet (8k vertices)
//! and the ICT head (26.7k vertices, skipped without ../shared/data). Target (issue 16):
//! a click to the updated state under 5 ms.

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_core::scheme::Scheme;
use facecap_mesh::{Ray, TriMesh};
use facecap_puppet::editor::StringEditor;
use nalgebra::Vector3;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut meshes = vec![(
        "sample",
        TriMesh::load_obj(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../data/puppet/head.obj"
        ))
        .expect("sample puppet"),
    )];
    if let Some(obj) = facecap_core::shared::shared_path("ict-facekit/generic_neutral_mesh.obj") {
        let mut m = TriMesh::load_obj(obj).expect("ICT head");
        facecap_puppet::arkit::hide_ict_shells(&mut m);
        meshes.push(("ict", m));
    }
    for (name, mesh) in meshes {
        let (lo, hi) = mesh.positions.iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let centre = 0.5 * (lo + hi);
        let eye = centre + Vector3::new(0.0, 0.0, 3.0 * (hi - lo).norm());
        // Rays from the front through the face's middle, a little apart.
        let rays: Vec<Ray> = (0..9)
            .map(|k| {
                let d = Vector3::new((k % 3) as f64 - 1.0, (k / 3) as f64 - 1.0, 0.0)
                    * 0.002
                    * (hi - lo).norm();
                Ray {
                    origin: eye,
                    direction: centre + d - eye,
                }
            })
            .collect();
        let mut editor = StringEditor::new(mesh, Scheme::builtin("facecap-sparse").unwrap());
        editor.skip_eyes_and_teeth();
        c.bench_function(&format!("editor_pick_{name}"), |b| {
            b.iter(|| {
                editor.select(0).unwrap();
                let v = editor.pick(black_box(&rays[4])).unwrap();
                editor.undo();
                black_box(v)
            })
        });
        c.bench_function(&format!("editor_click_9_rays_{name}"), |b| {
            b.iter(|| {
                let n: usize = rays
                    .iter()
                    .map(|r| editor.corners_hit(black_box(r)).len())
                    .sum();
                black_box(n)
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
