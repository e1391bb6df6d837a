//! Offscreen frames per second at 640x480 on both back ends: upload new vertex positions,
//! render, read back. Uses the ICT FaceKit neutral mesh when ../shared/data is there,
//! beside a 6k-triangle sphere. The wgpu back end is skipped where no adapter exists.

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_mesh::TriMesh;
use facecap_render::{BackendChoice, Camera, Overlay, RenderOptions, Renderer};
use nalgebra::Vector3;
use std::hint::black_box;

fn sphere(n: u32) -> TriMesh {
    let mut pos = Vec::new();
    for i in 0..=n {
        for j in 0..=2 * n {
            let (t, p) = (
                std::f64::consts::PI * i as f64 / n as f64,
                std::f64::consts::PI * j as f64 / n as f64,
            );
            pos.push(Vector3::new(t.sin() * p.cos(), t.cos(), t.sin() * p.sin()));
        }
    }
    let w = 2 * n + 1;
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..2 * n {
            let v = i * w + j;
            tris.push([v, v + w, v + 1]);
            tris.push([v + 1, v + w, v + w + 1]);
        }
    }
    TriMesh::from_triangles(pos, tris).expect("sphere")
}

fn bench(c: &mut Criterion) {
    let ict = facecap_core::shared::data_dir().join("ict-facekit/generic_neutral_mesh.obj");
    let mut meshes = vec![("sphere_6k", sphere(39))];
    if let Ok(m) = TriMesh::load_obj(&ict) {
        meshes.push(("ict_53k", m));
    }
    for (backend, samples) in [
        (BackendChoice::Gpu, 1u32),
        (BackendChoice::Gpu, 4),
        (BackendChoice::Cpu, 1),
        (BackendChoice::Cpu, 4),
    ] {
        let mut r = match Renderer::offscreen(640, 480, samples, backend) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("skipping the {backend:?} back end: {e}");
                continue;
            }
        };
        let tag = format!("{backend:?}").to_lowercase();
        eprintln!("adapter: {}", r.adapter_info());
        for (name, m) in &meshes {
            let name = format!("{tag}_{name}_msaa{samples}");
            r.set_mesh(m);
            let bb = m.bounding_box().expect("bbox");
            let cam = Camera::frontal(bb.center(), 0.5 * bb.diagonal());
            let pos = m.positions_f32();
            eprintln!("{name}: {} triangles", m.triangle_count());
            c.bench_function(&format!("offscreen_640x480_{name}"), |b| {
                b.iter(|| {
                    r.set_positions(&pos).expect("positions");
                    black_box(
                        r.render(&cam, &RenderOptions::default(), &Overlay::default())
                            .expect("render"),
                    );
                })
            });
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
