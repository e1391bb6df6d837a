//! OpenCV's sample stereo pairs (`../shared/data/opencv-stereo`, 13 pairs of a 9x6
//! board) against what OpenCV 4.14 computes on them (`REFERENCE-opencv-4.14.txt`).
//! Skipped, with a message, where the folder is absent; `FACECAP_SHARED` overrides
//! `../shared/data`.

use std::path::PathBuf;

use facecap_calib::chessboard::BoardSize;
use facecap_calib::pipeline::{ImagePair, RigCalibration, RigOptions, calibrate_rig};
use facecap_core::imageops::ImageF32;

fn data_dir() -> Option<PathBuf> {
    facecap_core::shared::shared_folder("opencv-stereo", &["REFERENCE-opencv-4.14.txt"])
}

/// OpenCV's figures, read from the reference file.
struct Reference {
    left_rms: f64,
    right_rms: f64,
    stereo_rms_fixed: f64,
    stereo_rms_refined: f64,
    m1: [f64; 9],
    m2: [f64; 9],
    baseline: f64,
}

fn numbers(s: &str) -> Vec<f64> {
    s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e' || c == '+'))
        .filter_map(|t| t.parse().ok())
        .collect()
}

fn reference(dir: &std::path::Path) -> Reference {
    let text = std::fs::read_to_string(dir.join("REFERENCE-opencv-4.14.txt")).unwrap();
    let line = |prefix: &str| {
        text.lines()
            .find(|l| l.starts_with(prefix))
            .unwrap_or_else(|| panic!("no `{prefix}` line in the reference"))
    };
    let rms = numbers(line("per-camera RMS"));
    let stereo = numbers(line("stereo RMS"));
    let m1: Vec<f64> = numbers(line("M1"));
    let m2: Vec<f64> = numbers(line("M2"));
    let t = line("T (squares)");
    let baseline = numbers(&t[t.find("baseline").unwrap()..])[0];
    Reference {
        left_rms: rms[0],
        right_rms: rms[1],
        stereo_rms_fixed: stereo[0],
        stereo_rms_refined: stereo[1],
        m1: m1[1..].try_into().unwrap(),
        m2: m2[1..].try_into().unwrap(),
        baseline,
    }
}

fn pairs(dir: &std::path::Path) -> Vec<ImagePair> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("left") && n.ends_with(".jpg") && n.len() > "left.jpg".len())
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|l| {
            let r = l.replacen("left", "right", 1);
            let load = |n: &str| ImageF32::from_dynamic(&image::open(dir.join(n)).unwrap());
            ImagePair {
                left: load(&l),
                right: load(&r),
                left_name: l,
                right_name: r,
            }
        })
        .collect()
}

fn calibrate(dir: &std::path::Path, fix_intrinsics: bool) -> RigCalibration {
    let mut opts = RigOptions::new(BoardSize::new(9, 6), 1.0); // units of squares, as the reference
    opts.stereo.fix_intrinsics = fix_intrinsics;
    calibrate_rig(&pairs(dir), &opts).expect("calibrated")
}

fn within(name: &str, got: f64, want: f64, rel: f64) {
    let d = (got / want - 1.0).abs();
    eprintln!(
        "{name}: {got:.4} (OpenCV {want:.4}, {:+.3}%)",
        100.0 * (got / want - 1.0)
    );
    assert!(
        d <= rel,
        "{name}: {got} vs OpenCV's {want} ({:.3}% off, at most {:.1}% allowed)",
        100.0 * d,
        100.0 * rel
    );
}

#[test]
fn matches_opencv_with_intrinsics_fixed() {
    let Some(dir) = data_dir() else { return };
    let r = reference(&dir);
    let cal = calibrate(&dir, true);
    eprintln!("{}", cal.text_report());
    assert_eq!(cal.detections.len(), 13);
    assert_eq!(cal.used.len(), 13, "every pair detected");
    within("left RMS", cal.left.rms, r.left_rms, 0.05);
    within("right RMS", cal.right.rms, r.right_rms, 0.05);
    eprintln!(
        "stereo RMS: {:.4} (OpenCV {:.4})",
        cal.stereo.rms, r.stereo_rms_fixed
    );
    assert!(cal.stereo.rms <= 0.46, "stereo RMS {}", cal.stereo.rms);
    let rig = cal.rig();
    within("left fx", rig.left.intrinsics.fx, r.m1[0], 0.01);
    within("left fy", rig.left.intrinsics.fy, r.m1[4], 0.01);
    within("right fx", rig.right.intrinsics.fx, r.m2[0], 0.01);
    within("right fy", rig.right.intrinsics.fy, r.m2[4], 0.01);
    within("baseline (squares)", rig.baseline(), r.baseline, 0.01);
    assert!(
        rig.translation.x < 0.0,
        "right camera on the right: T.x < 0"
    );
}

#[test]
fn matches_opencv_with_intrinsics_refined() {
    let Some(dir) = data_dir() else { return };
    let r = reference(&dir);
    let cal = calibrate(&dir, false);
    eprintln!(
        "stereo RMS, all refined: {:.4} (OpenCV {:.4})",
        cal.stereo.rms, r.stereo_rms_refined
    );
    assert!(
        cal.stereo.rms <= r.stereo_rms_refined * 1.02,
        "stereo RMS {}",
        cal.stereo.rms
    );
    within("baseline (squares)", cal.rig().baseline(), r.baseline, 0.01);
}
