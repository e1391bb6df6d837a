//! Rendering one 640x480 stereo pair on one core: the ICT-FaceKit head (when
//! ../shared/data/ict-facekit is present; target under 100 ms) and the procedural head.
//! The 100-pair database is timed by `cargo run --release --example synth_timing`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_synth::expression::Expression;
use facecap_synth::head::{Head, ProceduralFace, Subject};
use facecap_synth::raster::{Background, RenderOptions};
use facecap_synth::rig::videre_rectified;
use facecap_synth::scene::{HeadPose, Look, render_shot, stereo_views};

fn pair(c: &mut Criterion, name: &str, face: &dyn Head, ss: u32) {
    let scheme = facecap_core::scheme::Scheme::builtin("facecap-sparse").unwrap();
    let names: Vec<String> = scheme.names().unwrap().to_vec();
    let ids: Vec<u32> = names.iter().map(|n| face.landmark(n).unwrap()).collect();
    let views = stereo_views(&videre_rectified());
    let look = Look {
        light: Default::default(),
        background: Background::Textured {
            distance: 1000.0,
            rgb: [0.4; 3],
            contrast: 0.2,
            scale_mm: 60.0,
            seed: 1,
            offset_mm: [0.0, 0.0],
        },
        options: RenderOptions {
            supersampling: ss,
            band_rows: 8,
        },
    };
    let w = Expression::Happiness.weights(1.0);
    let pose = HeadPose::facing(44.5, 15.0, 450.0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    c.bench_function(
        &format!("{name} stereo pair 640x480 ss{ss} 1 thread"),
        |b| {
            b.iter(|| {
                pool.install(|| {
                    black_box(render_shot(face, &names, &ids, &w, &pose, &views, &look))
                })
            })
        },
    );
}

fn bench(c: &mut Criterion) {
    let procedural = ProceduralFace::new(&Subject::generate(1, 0));
    pair(c, "procedural", &procedural, 1);
    pair(c, "procedural", &procedural, 2);
    let dir = facecap_core::shared::data_dir().join("ict-facekit");
    match facecap_synth::ict::IctModel::load(&dir) {
        Ok(m) => {
            let face =
                facecap_synth::ict::IctFace::new(std::sync::Arc::new(m), &Subject::generate(1, 0));
            pair(c, "ict", &face, 1);
            pair(c, "ict", &face, 2);
        }
        Err(e) => eprintln!("skipping the ICT benchmark: {e}"),
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
