//! Chessboard corners are where the ground truth says: a sub-pixel corner detector
//! (OpenCV's cornerSubPix iteration, and a point-symmetry fit) started half a pixel away
//! converges to the true image positions within 0.1 px, through lens distortion.

use facecap_core::rng::Rng;
use facecap_synth::chessboard::{
    corner_pixels, corner_target_scene, refine_corner, refine_corner_symmetric, render_board,
};
use facecap_synth::rig::{videre_rectified, videre_unrectified};
use facecap_synth::scene::stereo_views;
use nalgebra::Vector2;

fn worst_error(
    scene: &facecap_synth::chessboard::BoardScene,
    rig: &facecap_synth::camera::StereoRig,
    skip_fold: bool,
) -> (f64, f64, usize) {
    let mut worst: f64 = 0.0;
    let mut sum = 0.0;
    let mut n = 0;
    for view in stereo_views(rig) {
        let f = render_board(scene, &view, 4);
        let grey: Vec<f32> = f.rgb.iter().map(|c| c[0]).collect();
        let truth = corner_pixels(scene, &view);
        for (k, t) in truth.iter().enumerate() {
            if skip_fold && (k % scene.inner_corners[0]) == 3 {
                continue; // corners on the corner target's edge
            }
            let start = Vector2::new(t[0] + 0.45, t[1] - 0.35);
            for q in [
                refine_corner(&grey, f.width as usize, f.height as usize, start, 5, 50),
                refine_corner_symmetric(&grey, f.width as usize, f.height as usize, start, 5, 50),
            ] {
                let q = q.unwrap_or_else(|| panic!("corner {k} not refined"));
                let e = (q - Vector2::new(t[0], t[1])).norm();
                worst = worst.max(e);
                sum += e;
                n += 1;
            }
        }
    }
    (worst, sum / n as f64, n)
}

#[test]
fn planar_board_corners_match_truth_through_distortion() {
    let mut rng = Rng::new(5);
    for (name, rig) in [
        ("rectified", videre_rectified()),
        ("unrectified", videre_unrectified()),
    ] {
        let scene = facecap_synth::chessboard::random_planar_scene(&mut rng, "t");
        let (worst, mean, n) = worst_error(&scene, &rig, false);
        eprintln!("{name}: {n} corners, mean error {mean:.4} px, worst {worst:.4} px");
        assert_eq!(n, 2 * 2 * 54);
        assert!(worst < 0.1, "{name}: worst corner error {worst} px");
    }
}

#[test]
fn corner_target_corners_match_truth() {
    let scene = corner_target_scene("corner");
    assert_eq!(scene.corners_mm.len(), 48);
    // The fold corners lie on the edge: 400 mm in front of the rig's middle... all at z
    // 400 mm on the edge line.
    for j in 0..6 {
        let c = scene.corners_mm[j * 8 + 3];
        assert!((c[2] - 400.0).abs() < 1e-9 && (c[0] - 44.5).abs() < 1e-9);
    }
    // Neighbouring corners across a face are 27 mm apart in 3D.
    let d = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    assert!((d(scene.corners_mm[0], scene.corners_mm[1]) - 27.0).abs() < 1e-9);
    assert!((d(scene.corners_mm[3], scene.corners_mm[4]) - 27.0).abs() < 1e-9);
    assert!((d(scene.corners_mm[0], scene.corners_mm[8]) - 27.0).abs() < 1e-9);
    let (worst, mean, n) = worst_error(&scene, &videre_unrectified(), true);
    eprintln!("corner target: {n} corners, mean error {mean:.4} px, worst {worst:.4} px");
    assert!(worst < 0.1, "worst corner error {worst} px");
}
