//! Calibration on face-synth's chessboard pairs (`facecap_synth::chessboard`: planar
//! 9x6 boards of 25 mm squares ray traced through the unrectified Videre rig with lens
//! distortion), against the rig they were rendered with.

mod common;

use common::assert_rig_recovered;
use facecap_calib::chessboard::{BoardSize, Chessboard, DetectorOptions, find_chessboard};
use facecap_calib::pipeline::{ImagePair, RigOptions, calibrate_rig};
use facecap_calib::subpix::SubPixMethod;
use facecap_core::imageops::ImageF32;
use facecap_core::rng::Rng;
use facecap_synth::chessboard::{corner_pixels, random_planar_scene, render_board};
use facecap_synth::rig::videre_unrectified;
use facecap_synth::scene::stereo_views;
use nalgebra::Vector2;

const NVIEWS: usize = 16;

fn gray(f: &facecap_synth::raster::Frame) -> ImageF32 {
    let data = f.to_gray8().into_iter().map(f32::from).collect();
    ImageF32::from_vec(f.width as usize, f.height as usize, data).unwrap()
}

#[test]
fn face_synth_pairs_recover_the_rig() {
    let truth = videre_unrectified();
    let views = stereo_views(&truth);
    let mut rng = Rng::new(5);
    let mut pairs = Vec::new();
    let mut worst: f64 = 0.0;
    for i in 0..NVIEWS {
        let scene = random_planar_scene(&mut rng, &format!("board_{i:02}"));
        let s = 1; // face-synth's supersampling: 2x2 samples, 8x8 where an edge passes
        let l = gray(&render_board(&scene, &views[0], s));
        let r = gray(&render_board(&scene, &views[1], s));
        if i < 3 {
            // detection against the rendered truth
            let found = find_chessboard(&l, BoardSize::new(9, 6), &DetectorOptions::default())
                .expect("found");
            let t: Vec<Vector2<f64>> = corner_pixels(&scene, &views[0])
                .iter()
                .map(|p| Vector2::new(p[0], p[1]))
                .collect();
            let t = Chessboard {
                size: found.size,
                corners: t,
            };
            let found = found.aligned_to(&t);
            for (p, q) in found.corners.iter().zip(&t.corners) {
                worst = worst.max((p - q).norm());
            }
        }
        pairs.push(ImagePair {
            left_name: format!("{i}.left"),
            right_name: format!("{i}.right"),
            left: l,
            right: r,
        });
    }
    eprintln!("face-synth corner error: max {worst:.4} px");
    // face-synth's tent filter leaves edges a little phase-dependent at this sampling
    assert!(worst < 0.15, "corner error {worst} px");
    for (fix_intrinsics, method) in [
        (true, SubPixMethod::OpenCv),
        (false, SubPixMethod::OpenCv),
        (true, SubPixMethod::Direct),
    ] {
        eprintln!(
            "intrinsics {}, {method:?} subpixel corners:",
            if fix_intrinsics {
                "fixed in the stereo step"
            } else {
                "refined jointly"
            }
        );
        let mut opts = RigOptions::new(BoardSize::new(9, 6), 25.0);
        opts.stereo.fix_intrinsics = fix_intrinsics;
        opts.detector.subpix.method = method;
        // Refined jointly, the rig meets the bounds (rotation within 0.05°). With
        // the intrinsics fixed, each camera's own principal-point error (about 0.3 px
        // here, from the renderer's phase-dependent edges) turns the relative rotation by
        // about 0.05°, so that mode is held to 0.1°.
        let max_rot = if fix_intrinsics && method == SubPixMethod::OpenCv {
            0.1
        } else {
            0.05
        };
        check(
            &calibrate_rig(&pairs, &opts).expect("calibrated"),
            &truth,
            max_rot,
        );
    }
}

fn check(
    cal: &facecap_calib::pipeline::RigCalibration,
    truth: &facecap_camera::StereoRig,
    max_rot: f64,
) {
    assert_eq!(cal.used.len(), NVIEWS);
    let rig = cal.rig();
    assert_rig_recovered(rig, truth, cal.stereo.rms, max_rot);
}
