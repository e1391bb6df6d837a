//! Times detection and calibration on a folder of `leftNN.jpg` / `rightNN.jpg` pairs.
use facecap_calib::chessboard::*;
use facecap_calib::pipeline::*;
use facecap_core::imageops::ImageF32;
fn main() {
    let dir = std::env::args().nth(1).expect("folder");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("left") && n.ends_with(".jpg") && n.len() > 8)
        .collect();
    names.sort();
    let pairs: Vec<ImagePair> = names
        .iter()
        .map(|l| {
            let r = l.replacen("left", "right", 1);
            let load =
                |n: &str| ImageF32::from_dynamic(&image::open(format!("{dir}/{n}")).unwrap());
            ImagePair {
                left: load(l),
                right: load(&r),
                left_name: l.clone(),
                right_name: r,
            }
        })
        .collect();
    let mut opts = RigOptions::new(BoardSize::new(9, 6), 1.0);
    if std::env::var_os("DIRECT").is_some() {
        opts.detector.subpix.method = facecap_calib::subpix::SubPixMethod::Direct;
    }
    for _ in 0..3 {
        let t = std::time::Instant::now();
        let det = detect_pairs(&pairs, opts.board, &opts.detector, &|| {});
        let td = t.elapsed();
        let c = calibrate_detections(det, check_sizes(&pairs).unwrap(), &opts).unwrap();
        println!(
            "detection {:?} calibration {:?} total {:?} (rms {:.4} {:.4} stereo {:.4} baseline {:.4})",
            td,
            t.elapsed() - td,
            t.elapsed(),
            c.left.rms,
            c.right.rms,
            c.stereo.rms,
            c.rig().baseline()
        );
    }
}
