//! The interactive annotation's state (`facecap_stereo::session`) on face-synth pairs:
//! placing the left landmarks one by one gives the `.asf3d` that `stereo-annotate batch`
//! writes from the same points, byte for byte; moving a right point changes only that
//! point's depth, as triangulation predicts; undo brings back byte-identical files; an
//! autosave restores the points and the history.

use facecap_camera::read_calibration;
use facecap_capture::NamingRule;
use facecap_core::formats::read_shape2;
use facecap_core::fsutil::files_with_extension;
use facecap_core::imageops::load_gray;
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_stereo::batch::run_pair;
use facecap_stereo::session::PairSession;
use facecap_synth::database::{DatabaseConfig, generate};
use facecap_synth::expression::Expression;
use facecap_synth::rig::RigKind;
use nalgebra::Vector2;

#[test]
fn placing_points_gives_the_batch_tools_file_and_corrections_undo_exactly() {
    let dir = tempfile::tempdir().unwrap();
    for rig in [RigKind::Rectified, RigKind::Unrectified] {
        let db = dir.path().join(format!("{rig:?}"));
        let config = DatabaseConfig {
            subjects: 1,
            expressions: vec![Expression::Neutral, Expression::Happiness],
            rig,
            supersampling: 1,
            ..DatabaseConfig::default()
        };
        generate(&config, &db, &|_, _, _| {}).unwrap();
        let calib = read_calibration(&db.join("rig.ini")).unwrap();
        let mut opts = AnnotateOptions::for_depths(300.0, 900.0);
        opts.use_low_confidence = true;
        let ann = StereoAnnotator::new(calib.rig, None, opts).unwrap();
        let faces = db.join("faces");
        let (batch_out, gui_out) = (db.join("batch"), db.join("gui"));
        std::fs::create_dir_all(&batch_out).unwrap();
        std::fs::create_dir_all(&gui_out).unwrap();
        let mut compared = 0;
        for asf in files_with_extension(&faces, "asf").unwrap() {
            let report = run_pair(&ann, &asf, &NamingRule::defaults(), Some(&batch_out), true);
            let Some(batch_file) = report.output.clone() else {
                continue;
            };
            let (left_path, right_path) = (
                report.left_image.clone().unwrap(),
                report.right_image.clone().unwrap(),
            );
            let left = load_gray(&left_path).unwrap();
            let right = load_gray(&right_path).unwrap();
            let annotation = read_shape2(&asf).unwrap();
            let pts = annotation.to_pixels(640, 480).unwrap().points;
            let mut s = PairSession::new(&ann, left.clone(), right.clone(), pts.len()).unwrap();
            // The scheme's outline, as the annotation file has it.
            s.set_outline(&annotation).unwrap();
            for (i, p) in pts.iter().enumerate() {
                s.place(i, *p).unwrap();
            }
            let stem = asf.file_stem().unwrap().to_string_lossy().into_owned();
            s.save(&gui_out, &stem, &left_path).unwrap();
            let gui_file = gui_out.join(format!("{stem}.asf3d"));
            let bytes = std::fs::read(&gui_file).unwrap();
            assert_eq!(
                bytes,
                std::fs::read(&batch_file).unwrap(),
                "{rig:?} {stem}: the session's .asf3d differs from the batch tool's"
            );
            // The left landmarks saved read back as placed.
            let back = read_shape2(&gui_out.join(format!("{stem}.asf")))
                .unwrap()
                .to_pixels(640, 480)
                .unwrap();
            for (a, b) in back.points.iter().zip(&pts) {
                assert!((a - b).norm() < 1e-6);
            }

            // Drag one right point 2 px along x: only its depth changes, by the
            // disparity's change (Z = f B / d in the rectified frame).
            let i = 12;
            let before: Vec<_> = (0..pts.len()).map(|k| s.point_mm(k)).collect();
            let d0 = s.points()[i].unwrap().matched.disparity;
            let r = s.right_pixel(i).unwrap();
            s.move_right(i, r + Vector2::new(2.0, 0.0)).unwrap();
            let d1 = s.points()[i].unwrap().matched.disparity;
            assert!(s.points()[i].unwrap().manual);
            assert!(
                (d0 - d1 - 2.0).abs() < 0.2,
                "{rig:?}: disparity {d0} -> {d1}"
            );
            let (z0, z1) = (before[i].unwrap().z, s.point_mm(i).unwrap().z);
            assert!(
                (z1 / z0 - d0 / d1).abs() < 1e-9,
                "{rig:?}: depth {z0} -> {z1}, disparity {d0} -> {d1}"
            );
            // The moved right point stays on its epipolar row.
            let m = s.points()[i].unwrap().matched;
            assert_eq!(m.right().y, m.left.y);
            for k in (0..pts.len()).filter(|&k| k != i) {
                assert_eq!(s.point_mm(k), before[k], "landmark {k} moved");
            }
            // Saved: a different file; undone and saved again: the first file's bytes.
            s.save(&gui_out, &stem, &left_path).unwrap();
            assert_ne!(std::fs::read(&gui_file).unwrap(), bytes);
            assert!(s.undo());
            s.save(&gui_out, &stem, &left_path).unwrap();
            assert_eq!(std::fs::read(&gui_file).unwrap(), bytes);
            // The autosave restores the points and the history (redo brings the drag back).
            let json = s.autosave_json();
            let mut t = PairSession::restore(&ann, left, right, &json).unwrap();
            assert_eq!(t.points(), s.points());
            t.set_outline(&annotation).unwrap();
            t.save(&gui_out, &stem, &left_path).unwrap();
            assert_eq!(
                std::fs::read(&gui_file).unwrap(),
                bytes,
                "restored, saved: same bytes"
            );
            assert!(t.redo());
            assert!(t.points()[i].unwrap().manual);
            compared += 1;
        }
        assert!(compared >= 1, "{rig:?}: no pair the batch tool could write");
    }
}

#[test]
fn bad_edits_and_damaged_autosaves_are_refused() {
    let rig = facecap_camera::synthetic::rectified_rig();
    let scene = facecap_camera::synthetic::Scene::plane(600.0);
    let (l, r) = scene.render_pair(&rig);
    let ann = StereoAnnotator::new(rig, None, AnnotateOptions::for_depths(500.0, 800.0)).unwrap();
    let mut s = PairSession::new(&ann, l.clone(), r.clone(), 3).unwrap();
    assert!(s.place(3, Vector2::new(300.0, 250.0)).is_err());
    assert!(s.place(0, Vector2::new(f64::NAN, 250.0)).is_err());
    assert!(
        s.move_right(1, Vector2::new(10.0, 10.0)).is_err(),
        "not placed"
    );
    let p = s.place(0, Vector2::new(300.0, 250.0)).unwrap();
    assert!((s.point_mm(0).unwrap().z - 600.0).abs() < 5.0, "{p:?}");
    // Not every landmark placed: no shape, no files.
    let dir = tempfile::tempdir().unwrap();
    let err = s
        .save(dir.path(), "x", &dir.path().join("l.png"))
        .unwrap_err();
    assert!(
        err.to_string().contains("landmark 1 is not placed"),
        "{err}"
    );
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none());
    // A wrong size is refused.
    let small = facecap_core::imageops::ImageF32::new(10, 10);
    assert!(PairSession::new(&ann, small, r.clone(), 3).is_err());
    // Damaged autosaves.
    for bad in [
        "",
        "{}",
        r#"{"format":"other","points":[],"undo":[],"redo":[]}"#,
        r#"{"format":"facecap-annotation-session 1","points":[null],"undo":[[[5,null,null]]],"redo":[]}"#,
    ] {
        assert!(
            PairSession::restore(&ann, l.clone(), r.clone(), bad).is_err(),
            "{bad}"
        );
    }
    // Undo to nothing, redo to the end.
    s.delete(0).unwrap();
    assert!(s.points()[0].is_none());
    assert!(s.undo() && s.undo() && !s.undo());
    assert!(s.redo() && s.redo() && !s.redo());
}
