//! Detection plus calibration of a whole stereo session: OpenCV's 13 sample pairs where
//! `../shared/data/opencv-stereo` is present (OpenCV 4.14: about 0.45 s), else 12
//! synthetic pairs. `cargo bench -p facecap-calib`.

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_calib::chessboard::{BoardSize, DetectorOptions, find_chessboard};
use facecap_calib::pipeline::{ImagePair, RigOptions, calibrate_rig};
use facecap_core::imageops::ImageF32;
use facecap_synth::analytic_board::{BoardModel, RayMap, render, test_poses, test_rig};

fn opencv_pairs() -> Option<Vec<ImagePair>> {
    let base = facecap_core::shared::data_dir();
    let dir = base.join("opencv-stereo");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .ok()?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("left") && n.ends_with(".jpg") && n.len() > "left.jpg".len())
        .collect();
    names.sort();
    let load = |n: &str| ImageF32::from_dynamic(&image::open(dir.join(n)).unwrap());
    Some(
        names
            .into_iter()
            .map(|l| {
                let r = l.replacen("left", "right", 1);
                ImagePair {
                    left: load(&l),
                    right: load(&r),
                    left_name: l,
                    right_name: r,
                }
            })
            .collect(),
    )
}

fn synthetic_pairs() -> Vec<ImagePair> {
    let rig = test_rig();
    let b = BoardModel::new(BoardSize::new(9, 6), 25.0);
    let (lr, rr) = (
        RayMap::new(&rig.left, rig.image_size),
        RayMap::new(&rig.right, rig.image_size),
    );
    test_poses(&b, 12)
        .iter()
        .enumerate()
        .map(|(i, p)| ImagePair {
            left: render(&lr, p, &b, 0.8),
            right: render(&rr, &rig.right_pose().compose(p), &b, 0.8),
            left_name: format!("left{i:02}"),
            right_name: format!("right{i:02}"),
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let (name, pairs, square) = match opencv_pairs() {
        Some(p) if !p.is_empty() => ("opencv-stereo 13 pairs", p, 1.0),
        _ => ("synthetic 12 pairs", synthetic_pairs(), 25.0),
    };
    let opts = RigOptions::new(BoardSize::new(9, 6), square);
    let mut g = c.benchmark_group("stereo-calibrate");
    g.sample_size(10);
    g.bench_function(format!("detect + calibrate, {name}"), |b| {
        b.iter(|| calibrate_rig(&pairs, &opts).expect("calibrated"))
    });
    g.bench_function("detect one image", |b| {
        b.iter(|| {
            find_chessboard(&pairs[0].left, opts.board, &DetectorOptions::default()).expect("found")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
