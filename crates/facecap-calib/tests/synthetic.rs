//! Detection and calibration on synthetic chessboard pairs with known truth.

mod common;

use common::assert_rig_recovered;
use facecap_calib::chessboard::{BoardSize, Chessboard, DetectorOptions, find_chessboard};
use facecap_calib::pipeline::{ImagePair, RigError, RigOptions, calibrate_rig};
use facecap_camera::StereoRig;
use facecap_synth::analytic_board::{
    BoardModel, RayMap, add_noise, render, test_poses, test_rig, true_corners,
};
use nalgebra::Rotation3;

/// Lens blur of the synthetic camera (pixels).
const PSF: f64 = 0.8;

fn board() -> BoardModel {
    BoardModel::new(BoardSize::new(9, 6), 25.0)
}

/// Renders `count` stereo pairs of the test board seen by `rig`.
fn pairs(rig: &StereoRig, count: usize, noise: f32) -> Vec<ImagePair> {
    let b = board();
    let lr = RayMap::new(&rig.left, rig.image_size);
    let rr = RayMap::new(&rig.right, rig.image_size);
    test_poses(&b, count)
        .iter()
        .enumerate()
        .map(|(i, pose)| {
            let mut left = render(&lr, pose, &b, PSF);
            let mut right = render(&rr, &rig.right_pose().compose(pose), &b, PSF);
            if noise > 0.0 {
                add_noise(&mut left, noise, 2 * i as u64);
                add_noise(&mut right, noise, 2 * i as u64 + 1);
            }
            ImagePair {
                left_name: format!("left{i:02}"),
                right_name: format!("right{i:02}"),
                left,
                right,
            }
        })
        .collect()
}

#[test]
fn detection_is_subpixel_exact() {
    let rig = test_rig();
    let b = board();
    let rays = RayMap::new(&rig.left, rig.image_size);
    let mut worst: f64 = 0.0;
    let mut sum = 0.0;
    let mut n = 0;
    for pose in test_poses(&b, 6) {
        let img = render(&rays, &pose, &b, PSF);
        let found =
            find_chessboard(&img, b.size, &DetectorOptions::default()).expect("board found");
        let truth = Chessboard {
            size: b.size,
            corners: true_corners(&rig.left, &pose, &b),
        };
        // same labelling as the truth (the detector picks its own 180° orientation)
        let found = found.aligned_to(&truth);
        for (p, q) in found.corners.iter().zip(&truth.corners) {
            let e = (p - q).norm();
            worst = worst.max(e);
            sum += e;
            n += 1;
        }
    }
    let mean = sum / n as f64;
    eprintln!("synthetic corner error: mean {mean:.4} px, max {worst:.4} px");
    assert!(worst < 0.1, "max corner error {worst} px");
    assert!(mean < 0.05, "mean corner error {mean} px");
}

#[test]
fn calibration_recovers_the_truth() {
    let truth = test_rig();
    let imgs = pairs(&truth, 12, 1.0);
    let opts = RigOptions::new(board().size, 25.0);
    let cal = calibrate_rig(&imgs, &opts).expect("calibrated");
    assert_eq!(cal.used.len(), 12, "every synthetic pair detected");
    let rig = cal.rig();
    eprintln!("{}", cal.text_report());
    assert_rig_recovered(rig, &truth, cal.stereo.rms, 0.05);
    assert!(cal.stereo.rms < 0.1);
}

#[test]
fn images_of_different_sizes_are_an_error() {
    let rig = test_rig();
    let mut imgs = pairs(&rig, 3, 0.0);
    let small = facecap_core::imageops::ImageF32::new(320, 240);
    imgs[1].right = small;
    let err = calibrate_rig(&imgs, &RigOptions::new(board().size, 25.0)).unwrap_err();
    assert!(matches!(err, RigError::ImageSize { .. }), "{err}");
    assert!(
        err.to_string().contains("right01") && err.to_string().contains("320x240"),
        "{err}"
    );
}

#[test]
fn a_wrong_board_size_is_an_error() {
    let rig = test_rig();
    let imgs = pairs(&rig, 3, 0.0);
    for wrong in [
        BoardSize::new(8, 6),
        BoardSize::new(10, 6),
        BoardSize::new(9, 5),
    ] {
        let err = calibrate_rig(&imgs, &RigOptions::new(wrong, 25.0)).unwrap_err();
        assert!(
            matches!(err, RigError::TooFewPairs { found: 0, .. }),
            "{wrong}: {err}"
        );
        assert!(err.to_string().contains("--board"), "{wrong}: {err}");
    }
    // the right size on the same images works
    let img = &imgs[0].left;
    assert!(find_chessboard(img, BoardSize::new(9, 6), &DetectorOptions::default()).is_ok());
    let e = find_chessboard(img, BoardSize::new(8, 6), &DetectorOptions::default()).unwrap_err();
    assert!(e.to_string().contains("more inner corners"), "{e}");
}

#[test]
fn fewer_than_three_views_is_an_error() {
    let rig = test_rig();
    let mut imgs = pairs(&rig, 3, 0.0);
    // a pair without a board
    imgs[2].left = facecap_core::imageops::ImageF32::filled(640, 480, 128.0);
    let err = calibrate_rig(&imgs, &RigOptions::new(board().size, 25.0)).unwrap_err();
    assert!(
        matches!(err, RigError::TooFewPairs { found: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("at least 3"), "{err}");
}

/// The board under hard conditions: strong blur, uneven light, steep perspective, noise.
#[test]
fn detection_is_robust() {
    use facecap_camera::Pose;
    let rig = test_rig();
    let b = board();
    let rays = RayMap::new(&rig.left, rig.image_size);
    let centre = nalgebra::Vector3::new(100.0, 62.5, 0.0);
    let pose_at = |ax: f64, ay: f64, z: f64| {
        let rot = Rotation3::from_euler_angles(ax, ay, 0.2).into_inner();
        Pose {
            rotation: rot,
            translation: nalgebra::Vector3::new(20.0, 0.0, z) - rot * centre,
        }
    };
    let cases: Vec<(&str, Pose, f64, bool)> = vec![
        ("blur 2 px", pose_at(0.3, -0.2, 520.0), 2.0, false),
        ("uneven light", pose_at(-0.2, 0.3, 520.0), 0.8, true),
        ("60 degrees", pose_at(0.0, 1.05, 420.0), 0.8, false),
        ("small and far", pose_at(0.2, 0.2, 1100.0), 0.8, false),
    ];
    for (name, pose, psf, uneven) in cases {
        let mut img = render(&rays, &pose, &b, psf);
        if uneven {
            // light falling from 100% at the left to 25% at the right, plus a vignette
            let (w, h) = (img.width(), img.height());
            for y in 0..h {
                for x in 0..w {
                    let (u, v) = (x as f32 / w as f32, y as f32 / h as f32);
                    let g =
                        (1.0 - 0.75 * u) * (1.0 - 0.3 * ((u - 0.5).powi(2) + (v - 0.5).powi(2)));
                    img.data_mut()[y * w + x] *= g;
                }
            }
        }
        add_noise(&mut img, 2.0, 7);
        let found = find_chessboard(&img, b.size, &DetectorOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let truth = Chessboard {
            size: b.size,
            corners: true_corners(&rig.left, &pose, &b),
        };
        let found = found.aligned_to(&truth);
        let worst = found
            .corners
            .iter()
            .zip(&truth.corners)
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max);
        eprintln!("{name}: worst corner error {worst:.3} px");
        assert!(worst < 0.3, "{name}: worst corner error {worst} px");
    }
}
