//! The solvers on exact synthetic correspondences: with no noise they must recover the
//! camera and the rig to numerical precision.

use facecap_calib::calibrate::{CalibError, CalibrationOptions, calibrate_camera};
use facecap_calib::chessboard::{BoardSize, Chessboard};
use facecap_calib::stereo::{StereoOptions, stereo_calibrate};
use facecap_synth::analytic_board::{BoardModel, test_poses, test_rig};
use nalgebra::{Rotation3, Vector2, Vector3};

fn views(
    cam: &facecap_camera::Camera,
    poses: &[facecap_camera::Pose],
    object: &[Vector3<f64>],
) -> Vec<Vec<Vector2<f64>>> {
    poses
        .iter()
        .map(|p| {
            object
                .iter()
                .map(|x| cam.project_from(p, x).unwrap())
                .collect()
        })
        .collect()
}

#[test]
fn exact_points_give_the_exact_rig() {
    let rig = test_rig();
    let board = BoardModel::new(BoardSize::new(9, 6), 25.0);
    let object = board.size.object_points(25.0);
    let poses = test_poses(&board, 8);
    let right_poses: Vec<_> = poses.iter().map(|p| rig.right_pose().compose(p)).collect();
    let lv = views(&rig.left, &poses, &object);
    let rv = views(&rig.right, &right_poses, &object);
    let opts = CalibrationOptions::default();
    let l = calibrate_camera(&object, &lv, rig.image_size, &opts).unwrap();
    let r = calibrate_camera(&object, &rv, rig.image_size, &opts).unwrap();
    assert!(l.rms < 1e-6 && r.rms < 1e-6, "{} {}", l.rms, r.rms);
    for (est, tru) in [(&l.camera, &rig.left), (&r.camera, &rig.right)] {
        let (e, t) = (&est.intrinsics, &tru.intrinsics);
        assert!(
            (e.fx - t.fx).abs() < 1e-4 && (e.fy - t.fy).abs() < 1e-4,
            "{e:?} {t:?}"
        );
        assert!(
            (e.cx - t.cx).abs() < 1e-4 && (e.cy - t.cy).abs() < 1e-4,
            "{e:?} {t:?}"
        );
        let (de, dt) = (est.distortion.to_array(), tru.distortion.to_array());
        for k in 0..5 {
            assert!((de[k] - dt[k]).abs() < 1e-5, "distortion {de:?} vs {dt:?}");
        }
    }
    for (p, q) in l.poses.iter().zip(&poses) {
        assert!((p.translation - q.translation).norm() < 1e-5);
    }
    for fix in [true, false] {
        let s = stereo_calibrate(
            &object,
            &lv,
            &rv,
            &l,
            &r,
            rig.image_size,
            &StereoOptions {
                fix_intrinsics: fix,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(s.rms < 1e-6, "stereo rms {}", s.rms);
        assert!(
            (s.rig.translation - rig.translation).norm() < 1e-5,
            "{:?}",
            s.rig.translation
        );
        let dr = Rotation3::from_matrix(&(s.rig.rotation * rig.rotation.transpose())).angle();
        assert!(dr < 1e-8, "rotation off by {dr} rad");
        assert_eq!(s.per_view_rms.len(), 8);
    }
}

#[test]
fn skew_can_be_fitted() {
    let mut rig = test_rig();
    rig.left.intrinsics.skew = 1.5;
    let board = BoardModel::new(BoardSize::new(9, 6), 25.0);
    let object = board.size.object_points(25.0);
    let lv = views(&rig.left, &test_poses(&board, 8), &object);
    let with = calibrate_camera(
        &object,
        &lv,
        rig.image_size,
        &CalibrationOptions {
            fit_skew: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        (with.camera.intrinsics.skew - 1.5).abs() < 1e-4,
        "{:?}",
        with.camera.intrinsics
    );
    let without =
        calibrate_camera(&object, &lv, rig.image_size, &CalibrationOptions::default()).unwrap();
    assert_eq!(without.camera.intrinsics.skew, 0.0);
    assert!(without.rms > with.rms);
}

#[test]
fn too_few_or_malformed_views_are_errors() {
    let rig = test_rig();
    let board = BoardModel::new(BoardSize::new(9, 6), 25.0);
    let object = board.size.object_points(25.0);
    let mut lv = views(&rig.left, &test_poses(&board, 3), &object);
    let e = calibrate_camera(
        &object,
        &lv[..2],
        rig.image_size,
        &CalibrationOptions::default(),
    )
    .unwrap_err();
    assert_eq!(e, CalibError::TooFewViews { found: 2 });
    assert!(e.to_string().contains("at least 3"));
    lv[1].pop();
    let e =
        calibrate_camera(&object, &lv, rig.image_size, &CalibrationOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            CalibError::PointCount {
                view: 1,
                found: 53,
                expected: 54
            }
        ),
        "{e}"
    );
}

#[test]
fn board_sizes_parse() {
    assert_eq!("9x6".parse::<BoardSize>().unwrap(), BoardSize::new(9, 6));
    assert_eq!(" 7X5 ".parse::<BoardSize>().unwrap(), BoardSize::new(7, 5));
    for bad in ["9", "9x", "ax6", "2x6", "9-6"] {
        assert!(bad.parse::<BoardSize>().is_err(), "{bad}");
    }
    assert_eq!(BoardSize::new(9, 6).to_string(), "9x6");
    let obj = BoardSize::new(9, 6).object_points(25.0);
    assert_eq!(obj[10], Vector3::new(25.0, 25.0, 0.0));
}

#[test]
fn orientations_and_alignment() {
    let size = BoardSize::new(4, 3);
    let corners: Vec<Vector2<f64>> = (0..3)
        .flat_map(|r| (0..4).map(move |c| Vector2::new(10.0 * c as f64, 10.0 * r as f64)))
        .collect();
    let b = Chessboard { size, corners };
    let o = b.orientations();
    assert_eq!(o.len(), 2);
    assert_eq!(o[1].corner(0, 0), b.corner(2, 3));
    // a shifted copy, labelled the other way round, is re-labelled as `b`
    let shifted = Chessboard {
        size,
        corners: o[1]
            .corners
            .iter()
            .map(|p| p + Vector2::new(-40.0, 2.0))
            .collect(),
    };
    let a = shifted.aligned_to(&b);
    assert_eq!(a.corner(0, 0), b.corner(0, 0) + Vector2::new(-40.0, 2.0));
    let square = Chessboard {
        size: BoardSize::new(3, 3),
        corners: b.corners[..9].to_vec(),
    };
    assert_eq!(square.orientations().len(), 4);
}
