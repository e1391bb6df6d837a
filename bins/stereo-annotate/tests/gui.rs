//! The annotation window driven by simulated input (`egui_kittest`) on face-synth pairs:
//! clicking the ground-truth left points in the scheme's order and pressing Save writes
//! the `.asf3d` that `stereo-annotate batch` writes from the saved points, byte for
//! byte; dragging a right point changes only that point's depth, as triangulation
//! predicts; undo and save give back the first file's bytes; an autosave left by a
//! window that died is offered and recovered; a pair starts from the previous pair's
//! points and from the folder's template; bad folders are shown as messages.

use std::path::{Path, PathBuf};

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use facecap_camera::read_calibration;
use facecap_capture::NamingRule;
use facecap_core::formats::read_shape2;
use facecap_core::scheme::Scheme;
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_stereo::batch::run_pair;
use facecap_synth::database::{DatabaseConfig, generate};
use facecap_synth::expression::Expression;
use facecap_synth::rig::RigKind;
use nalgebra::Vector2;
use stereo_annotate::folder::AnnotationFolder;
use stereo_annotate::gui::App;

/// A face-synth database of one subject's neutral and happy faces; returns the database
/// folder and a folder with only its images and calibration (nothing annotated).
fn database(dir: &Path, rig: RigKind) -> (PathBuf, PathBuf) {
    let db = dir.join(format!("{rig:?}"));
    let config = DatabaseConfig {
        subjects: 1,
        expressions: vec![Expression::Neutral, Expression::Happiness],
        rig,
        supersampling: 1,
        ..DatabaseConfig::default()
    };
    generate(&config, &db, &|_, _, _| {}).unwrap();
    let pairs = dir.join(format!("{rig:?}-pairs"));
    std::fs::create_dir_all(&pairs).unwrap();
    for e in std::fs::read_dir(db.join("faces")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|e| e == "png") {
            std::fs::copy(&p, pairs.join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::copy(db.join("rig.ini"), pairs.join("rig.ini")).unwrap();
    (db, pairs)
}

fn annotator(calib: &Path) -> StereoAnnotator {
    let calib = read_calibration(calib).unwrap();
    let mut opts = AnnotateOptions::for_depths(300.0, 900.0);
    opts.use_low_confidence = true;
    StereoAnnotator::new(calib.rig, calib.rectification, opts).unwrap()
}

fn harness(pairs: &Path, out: &Path) -> Harness<'static, App> {
    let folder = AnnotationFolder::open(pairs, out, &NamingRule::defaults()).unwrap();
    let app = App::new(
        folder,
        annotator(&pairs.join("rig.ini")),
        Scheme::builtin("facecap-sparse").unwrap(),
        None,
    );
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 800.0))
        .build_ui_state(|ui, app: &mut App| app.show(ui), app);
    h.run();
    h
}

fn button(h: &mut Harness<'_, App>, label: &str) {
    h.get_by_label(label).click();
    h.run();
}

fn press(h: &mut Harness<'_, App>, pos: egui::Pos2, pressed: bool) {
    h.event(egui::Event::PointerButton {
        pos,
        button: egui::PointerButton::Primary,
        pressed,
        modifiers: egui::Modifiers::NONE,
    });
}

/// A left click at `pos`.
fn click(h: &mut Harness<'_, App>, pos: egui::Pos2) {
    h.hover_at(pos);
    h.run();
    press(h, pos, true);
    h.run();
    press(h, pos, false);
    h.run();
}

/// A left drag from `a` to `b` in a few moves.
fn drag(h: &mut Harness<'_, App>, a: egui::Pos2, b: egui::Pos2) {
    h.hover_at(a);
    h.run();
    press(h, a, true);
    h.run();
    for k in 1..=4 {
        h.hover_at(a + (b - a) * (k as f32 / 4.0));
        h.run();
    }
    press(h, b, false);
    h.run();
}

/// Centres the views on an original left pixel at `zoom` screen points per pixel.
fn look_at(h: &mut Harness<'_, App>, p: Vector2<f64>, zoom: f32) {
    let app = h.state_mut();
    app.zoom = zoom;
    let rect = app.left_rect.unwrap();
    app.offset = egui::Vec2::ZERO;
    let s = app.left_pixel_to_screen(p).unwrap();
    // s = rect.min + r * zoom with offset 0: r = (s - rect.min) / zoom.
    let r = (s - rect.min) / zoom;
    app.offset = r - rect.size() / (2.0 * zoom);
    h.run();
}

/// The ground-truth left landmarks (pixels) of a pair.
fn truth(db: &Path, stem: &str) -> Vec<Vector2<f64>> {
    read_shape2(&db.join("faces").join(format!("{stem}.asf")))
        .unwrap()
        .to_pixels(640, 480)
        .unwrap()
        .points
}

#[test]
fn clicking_the_true_points_and_saving_gives_the_batch_tools_file_and_corrections_undo() {
    let dir = tempfile::tempdir().unwrap();
    for rig in [RigKind::Rectified, RigKind::Unrectified] {
        let (db, pairs) = database(dir.path(), rig);
        let out = dir.path().join(format!("{rig:?}-out"));
        let mut h = harness(&pairs, &out);
        let stem = h.state().folder.pairs[0].stem.clone();
        assert_eq!(h.state().selected, 0);
        assert!(h.state().open.is_some(), "{}", h.state().message);
        let gt = truth(&db, &stem);
        for (i, p) in gt.iter().enumerate() {
            assert_eq!(h.state().current, i, "{}", h.state().message);
            look_at(&mut h, *p, 4.0);
            let pos = h.state().left_pixel_to_screen(*p).unwrap();
            click(&mut h, pos);
            let placed = h.state().open.as_ref().unwrap().session.points()[i]
                .unwrap_or_else(|| panic!("{rig:?} landmark {i}: {}", h.state().message));
            assert!(
                (placed.left_pixel - p).norm() < 0.02,
                "{rig:?} landmark {i}: placed at {:?}, clicked {p:?}",
                placed.left_pixel
            );
        }
        button(&mut h, "Save");
        assert!(
            h.state().message.starts_with("saved"),
            "{}",
            h.state().message
        );
        assert!(!h.state().is_dirty());
        let gui_file = out.join(format!("{stem}.asf3d"));
        let bytes = std::fs::read(&gui_file).unwrap();
        // The batch tool on the saved left points writes the same bytes.
        let batch_out = dir.path().join(format!("{rig:?}-batch"));
        std::fs::create_dir_all(&batch_out).unwrap();
        let ann = annotator(&pairs.join("rig.ini"));
        let report = run_pair(
            &ann,
            &out.join(format!("{stem}.asf")),
            &NamingRule::defaults(),
            Some(&batch_out),
            true,
        );
        assert_eq!(
            std::fs::read(report.output.expect("batch wrote the pair")).unwrap(),
            bytes,
            "{rig:?}: the window's .asf3d differs from the batch tool's"
        );

        // Drag landmark 12's right point 6 screen points (1.5 pixels at zoom 4) to the
        // right: only its disparity, so its depth, changes.
        let i = 12;
        let session = |h: &Harness<'_, App>| h.state().open.as_ref().unwrap().session.clone();
        let before = session(&h);
        let m0 = before.points()[i].unwrap().matched;
        look_at(&mut h, gt[i], 4.0);
        let a = h
            .state()
            .image_to_screen(stereo_annotate::gui::Side::Right, m0.right())
            .unwrap();
        drag(&mut h, a, a + egui::vec2(6.0, 3.0));
        let after = session(&h);
        let m1 = after.points()[i].unwrap().matched;
        assert!(after.points()[i].unwrap().manual, "{}", h.state().message);
        assert!(
            (m0.disparity - m1.disparity - 1.5).abs() < 0.05,
            "{rig:?}: disparity {} -> {}",
            m0.disparity,
            m1.disparity
        );
        assert_eq!(m1.right().y, m0.left.y, "off the epipolar row");
        let (z0, z1) = (before.point_mm(i).unwrap().z, after.point_mm(i).unwrap().z);
        assert!((z1 / z0 - m0.disparity / m1.disparity).abs() < 1e-9);
        for k in (0..gt.len()).filter(|&k| k != i) {
            assert_eq!(after.point_mm(k), before.point_mm(k), "landmark {k} moved");
        }
        assert!(h.state().is_dirty());
        button(&mut h, "Save");
        assert_ne!(std::fs::read(&gui_file).unwrap(), bytes);
        // Ctrl+Z, save: the first file's bytes.
        h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
        h.run();
        assert_eq!(h.state().message, "undone");
        h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
        h.run();
        assert_eq!(std::fs::read(&gui_file).unwrap(), bytes, "{rig:?}: undone");

        // A nudge of the selected right point: 0.1 pixel of disparity.
        h.state_mut().current = i;
        h.state_mut().side = stereo_annotate::gui::Side::Right;
        h.key_press(egui::Key::ArrowLeft);
        h.run();
        let m2 = session(&h).points()[i].unwrap().matched;
        assert!(
            (m2.disparity - m0.disparity - 0.1).abs() < 1e-6,
            "{}",
            m2.disparity
        );
        // The saved pair reads back as saved when opened again.
        button(&mut h, "Save");
        let saved = session(&h).points().to_vec();
        h.state_mut().open_pair(1);
        h.run();
        h.state_mut().open_pair(0);
        h.run();
        assert_eq!(session(&h).points(), &saved[..]);
        assert!(h.state().recover.is_none());
    }
}

#[test]
fn an_autosave_is_offered_and_recovered_and_pairs_start_from_earlier_ones() {
    let dir = tempfile::tempdir().unwrap();
    let (db, pairs) = database(dir.path(), RigKind::Rectified);
    let out = dir.path().join("out");
    let stems: Vec<String> = {
        let h = harness(&pairs, &out);
        h.state()
            .folder
            .pairs
            .iter()
            .map(|p| p.stem.clone())
            .collect()
    };
    assert_eq!(stems.len(), 2);
    let gt0 = truth(&db, &stems[0]);
    // A window places five points and dies without saving.
    let placed = {
        let mut h = harness(&pairs, &out);
        for p in &gt0[..5] {
            look_at(&mut h, *p, 3.0);
            let pos = h.state().left_pixel_to_screen(*p).unwrap();
            click(&mut h, pos);
        }
        assert!(h.state().is_dirty());
        h.state().open.as_ref().unwrap().session.points().to_vec()
    };
    assert!(out.join(format!("{}.autosave.json", stems[0])).is_file());
    // The next window offers it back.
    let mut h = harness(&pairs, &out);
    assert!(h.state().recover.is_some());
    assert_eq!(
        h.state().folder.progress(0),
        stereo_annotate::folder::Progress::Partly
    );
    assert_eq!(
        h.state().progress(0),
        stereo_annotate::folder::Progress::Partly
    );
    button(&mut h, "Recover");
    let session = |h: &Harness<'_, App>| h.state().open.as_ref().unwrap().session.clone();
    assert_eq!(session(&h).points(), &placed[..]);
    // Undo works across the crash: the fifth point goes.
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run();
    assert!(session(&h).points()[4].is_none());
    assert!(session(&h).points()[3].is_some());
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Y);
    h.run();
    // Finish the pair and save: the autosave goes.
    for p in &gt0[5..] {
        look_at(&mut h, *p, 3.0);
        let pos = h.state().left_pixel_to_screen(*p).unwrap();
        click(&mut h, pos);
    }
    button(&mut h, "Save");
    assert!(
        h.state().message.starts_with("saved"),
        "{}",
        h.state().message
    );
    assert!(!out.join(format!("{}.autosave.json", stems[0])).exists());
    assert_eq!(h.state().folder.summary(), [1, 0, 1, 0]);
    // The pair list's marks follow (looked at on save, autosave and open, not per frame).
    assert_eq!(
        h.state().progress(0),
        stereo_annotate::folder::Progress::Annotated
    );
    assert_eq!(
        h.state().progress(1),
        stereo_annotate::folder::Progress::NotStarted
    );

    // The second pair (another expression): two clicks on the outer eye corners and the
    // folder's template places the rest near the truth.
    button(&mut h, "Next >");
    assert_eq!(h.state().selected, 1);
    let gt1 = truth(&db, &stems[1]);
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    let [a, b] = scheme.eye_corners_outer().unwrap();
    for k in [a, b] {
        h.state_mut().current = k;
        look_at(&mut h, gt1[k], 3.0);
        let pos = h.state().left_pixel_to_screen(gt1[k]).unwrap();
        click(&mut h, pos);
    }
    button(&mut h, "Complete from template");
    let s = session(&h);
    assert!(
        s.points().iter().all(Option::is_some),
        "{}",
        h.state().message
    );
    let err: Vec<f64> = s
        .points()
        .iter()
        .zip(&gt1)
        .map(|(p, t)| (p.unwrap().left_pixel - t).norm())
        .collect();
    let mean = err.iter().sum::<f64>() / err.len() as f64;
    let eyes = (gt1[a] - gt1[b]).norm();
    assert!(
        mean < 0.1 * eyes,
        "template start: mean {mean:.2} px (eye corners {eyes:.1} px apart)"
    );
    // Undone as one edit; the previous pair's points place every landmark at once.
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run();
    assert_eq!(session(&h).points().iter().flatten().count(), 2);
    button(&mut h, "Previous pair's points");
    let s = session(&h);
    for (p, q) in s.points().iter().zip(&gt0) {
        assert!((p.unwrap().left_pixel - q).norm() < 0.02);
    }
    // A whole group dragged with Shift moves together.
    let g = scheme.groups().next().map(|(_, m)| m.to_vec()).unwrap();
    let before: Vec<_> = g
        .iter()
        .map(|&k| s.points()[k].unwrap().matched.left)
        .collect();
    look_at(&mut h, gt0[g[0]], 3.0);
    let p0 = h
        .state()
        .image_to_screen(stereo_annotate::gui::Side::Left, before[0])
        .unwrap();
    h.hover_at(p0);
    h.run();
    let shift = egui::Modifiers::SHIFT;
    h.event(egui::Event::ModifiersChanged(shift));
    h.event(egui::Event::PointerButton {
        pos: p0,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: shift,
    });
    h.run();
    for k in 1..=4 {
        h.hover_at(p0 + egui::vec2(3.0 * k as f32, 0.0));
        h.run();
    }
    h.event(egui::Event::PointerButton {
        pos: p0 + egui::vec2(12.0, 0.0),
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: shift,
    });
    h.event(egui::Event::ModifiersChanged(egui::Modifiers::NONE));
    h.run();
    let s = session(&h);
    for (k, b) in g.iter().zip(&before) {
        let d = s.points()[*k].unwrap().matched.left - b;
        assert!(
            (d - Vector2::new(4.0, 0.0)).norm() < 0.05,
            "group point {k} moved by {d:?}: {}",
            h.state().message
        );
    }
}

#[test]
fn bad_folders_are_messages_in_the_window_and_nothing_is_lost() {
    let dir = tempfile::tempdir().unwrap();
    let (db, pairs) = database(dir.path(), RigKind::Rectified);
    let mut names: Vec<String> = std::fs::read_dir(&pairs)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let right: Vec<&String> = names.iter().filter(|n| n.ends_with(".right.png")).collect();
    let left: Vec<&String> = names.iter().filter(|n| n.ends_with(".left.png")).collect();
    // A missing right image: the pair is listed as broken and says what is missing.
    let p1 = dir.path().join("missing");
    std::fs::create_dir_all(&p1).unwrap();
    std::fs::copy(pairs.join(left[0]), p1.join(left[0])).unwrap();
    std::fs::copy(pairs.join("rig.ini"), p1.join("rig.ini")).unwrap();
    let h = harness(&p1, &p1);
    assert!(h.state().open.is_none());
    assert!(
        h.state().message.contains("missing"),
        "{}",
        h.state().message
    );
    assert!(h.state().message.contains(right[0].as_str()) || h.state().message.contains("right"));
    assert_eq!(h.state().folder.summary(), [0, 0, 0, 1]);
    // An unreadable image: named in the message.
    let p2 = dir.path().join("unreadable");
    std::fs::create_dir_all(&p2).unwrap();
    std::fs::write(p2.join(left[0]), b"not a png").unwrap();
    std::fs::copy(pairs.join(right[0]), p2.join(right[0])).unwrap();
    std::fs::copy(pairs.join("rig.ini"), p2.join("rig.ini")).unwrap();
    let h = harness(&p2, &p2);
    assert!(h.state().open.is_none());
    assert!(
        h.state().message.contains(left[0].as_str()),
        "{}",
        h.state().message
    );
    // A calibration for another image size.
    let p3 = dir.path().join("size");
    std::fs::create_dir_all(&p3).unwrap();
    let img = image::open(pairs.join(left[0])).unwrap();
    img.resize_exact(320, 240, image::imageops::FilterType::Triangle)
        .save(p3.join(left[0]))
        .unwrap();
    img.resize_exact(320, 240, image::imageops::FilterType::Triangle)
        .save(p3.join(right[0]))
        .unwrap();
    std::fs::copy(pairs.join("rig.ini"), p3.join("rig.ini")).unwrap();
    let h = harness(&p3, &p3);
    assert!(h.state().open.is_none());
    assert!(
        h.state().message.contains("calibration"),
        "{}",
        h.state().message
    );
    // An output folder that cannot be written (a file stands where it should be): the
    // save and the autosave say so, and the points stay in the window.
    let blocked = dir.path().join("blocked");
    std::fs::write(&blocked, b"a file").unwrap();
    let mut h = harness(&pairs, &blocked.join("out"));
    let stem = h.state().folder.pairs[0].stem.clone();
    for (k, p) in truth(&db, &stem).into_iter().enumerate() {
        look_at(&mut h, p, 3.0);
        let pos = h.state().left_pixel_to_screen(p).unwrap();
        click(&mut h, pos);
        if k == 0 {
            assert!(
                h.state().message.contains("autosave failed"),
                "{}",
                h.state().message
            );
        }
    }
    button(&mut h, "Save");
    assert!(
        h.state().message.starts_with("not saved"),
        "{}",
        h.state().message
    );
    assert!(
        h.state().message.contains("blocked"),
        "{}",
        h.state().message
    );
    assert_eq!(
        h.state()
            .open
            .as_ref()
            .unwrap()
            .session
            .points()
            .iter()
            .flatten()
            .count(),
        36
    );
    assert!(h.state().is_dirty());
}

/// Whether wgpu finds a graphics adapter (Mesa's lavapipe without a GPU): the snapshot
/// tests need one; `.ci/run` installs lavapipe, a bare machine skips them with a note.
fn have_adapter() -> bool {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let d = std::env::temp_dir().join(format!("facecap-xdg-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&d);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700));
        }
        // SAFETY: set before this test starts any thread that reads the environment.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", d) };
    }
    let ok =
        facecap_render::Renderer::offscreen(16, 16, 1, facecap_render::BackendChoice::Gpu).is_ok();
    if !ok {
        eprintln!(
            "snapshots skipped: no graphics adapter (apt-get install mesa-vulkan-drivers libvulkan1)"
        );
    }
    ok
}

/// The window's views rendered (wgpu, lavapipe) and compared with the checked-in
/// snapshots (`tests/snapshots/*.png`; `UPDATE_SNAPSHOTS=1` writes them anew): the
/// opened folder, a zoomed annotation with a flagged point and its epipolar row, the 3D
/// view with the aspect-ratio step.
#[test]
fn the_views_match_their_snapshots() {
    if !have_adapter() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (db, pairs) = database(dir.path(), RigKind::Rectified);
    // The database's left landmarks beside the images: the pairs open with every point.
    for e in std::fs::read_dir(db.join("faces")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|e| e == "asf") {
            std::fs::copy(&p, pairs.join(p.file_name().unwrap())).unwrap();
        }
    }
    let out = dir.path().join("out");
    let folder = AnnotationFolder::open(&pairs, &out, &NamingRule::defaults()).unwrap();
    let app = App::new(
        folder,
        annotator(&pairs.join("rig.ini")),
        Scheme::builtin("facecap-sparse").unwrap(),
        None,
    );
    let options = egui_kittest::SnapshotOptions::new().max_failed_pixels(100);
    let mut h = Harness::builder()
        .with_size(egui::vec2(980.0, 640.0))
        .wgpu()
        .build_ui_state(|ui, app: &mut App| app.show(ui), app);
    h.run();
    h.state_mut().message = "opened s00_happiness".into();
    h.run();
    h.snapshot_options("stereo-annotate-pairs", &options);

    // Zoomed to pixel level at the left eye's inner corner, selected.
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    let k = scheme.index_of("left_eye_inner").unwrap();
    let p = h.state().open.as_ref().unwrap().session.points()[k]
        .unwrap()
        .left_pixel;
    h.state_mut().current = k;
    look_at(&mut h, p, 12.0);
    h.state_mut().message = "left_eye_inner selected".into();
    h.run();
    h.snapshot_options("stereo-annotate-zoomed", &options);

    // Every flagged point accepted: the aspect-ratio step is drawn beside the raw
    // triangulation, turned 50 degrees.
    let n = scheme.points();
    for i in 0..n {
        let flagged = h.state().open.as_ref().unwrap().session.points()[i]
            .is_some_and(|p| stereo_annotate::gui::flagged(&p));
        if flagged {
            h.state_mut().accept(i);
        }
    }
    h.state_mut().fit_view();
    h.state_mut().yaw = 50.0;
    h.state_mut().message = "3D view".into();
    h.run();
    assert!(
        h.state()
            .open
            .as_ref()
            .unwrap()
            .session
            .training_shape()
            .is_ok(),
        "{}",
        h.state().message
    );
    h.snapshot_options("stereo-annotate-3d", &options);
}

/// An AAM (`--model`) fitted to the left image starts the pair: every landmark placed
/// near the truth by one button, undone as one edit.
#[test]
fn the_model_start_places_every_landmark_near_the_truth() {
    use facecap_aam::settings::BuildSettings;
    use facecap_aam::training::{TrainingSet, expand_inputs};
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db");
    let config = DatabaseConfig {
        subjects: 2,
        expressions: vec![
            Expression::Neutral,
            Expression::Happiness,
            Expression::Surprise,
            Expression::Sadness,
        ],
        rig: RigKind::Rectified,
        supersampling: 1,
        ..DatabaseConfig::default()
    };
    generate(&config, &db, &|_, _, _| {}).unwrap();
    let files = expand_inputs(&[format!("{}/faces/*.asf3d", db.display())]).unwrap();
    let build = BuildSettings::default();
    let set = TrainingSet::load_for(&files, &build, None, &mut |_, _| {}).unwrap();
    let train: Vec<_> = set.examples.iter().collect();
    let model = facecap_aam::AamModel::build_from(&train, &build, &mut |_, _, _| {}).unwrap();
    // The images only: nothing annotated.
    let pairs = dir.path().join("pairs");
    std::fs::create_dir_all(&pairs).unwrap();
    for e in std::fs::read_dir(db.join("faces")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("s01_happiness") && name.ends_with(".png") {
            std::fs::copy(&p, pairs.join(&name)).unwrap();
        }
    }
    std::fs::copy(db.join("rig.ini"), pairs.join("rig.ini")).unwrap();
    let folder =
        AnnotationFolder::open(&pairs, &dir.path().join("out"), &NamingRule::defaults()).unwrap();
    let app = App::new(
        folder,
        annotator(&pairs.join("rig.ini")),
        Scheme::builtin("facecap-sparse").unwrap(),
        Some(model),
    );
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 800.0))
        .build_ui_state(|ui, app: &mut App| app.show(ui), app);
    h.run();
    button(&mut h, "Fit the model");
    let s = h.state().open.as_ref().unwrap().session.clone();
    assert!(
        s.points().iter().all(Option::is_some),
        "{}",
        h.state().message
    );
    let gt = truth(&db, "s01_happiness");
    let [a, b] = Scheme::builtin("facecap-sparse")
        .unwrap()
        .eye_corners_outer()
        .unwrap();
    let eyes = (gt[a] - gt[b]).norm();
    let mean = s
        .points()
        .iter()
        .zip(&gt)
        .map(|(p, t)| (p.unwrap().left_pixel - t).norm())
        .sum::<f64>()
        / gt.len() as f64;
    eprintln!("model start: mean {mean:.2} px, eye corners {eyes:.1} px apart");
    assert!(
        mean < 0.05 * eyes,
        "model start: mean {mean:.2} px ({})",
        h.state().message
    );
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run();
    let s = h.state().open.as_ref().unwrap().session.clone();
    assert!(s.points().iter().all(Option::is_none));
}
