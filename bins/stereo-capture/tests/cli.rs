//! Runs the real `stereo-capture` binary on OpenCV's stereo chessboard pairs and on
//! generated pairs, and drives its window with egui_kittest.

use std::path::{Path, PathBuf};
use std::process::Command;

use facecap_calib::pipeline::{ImagePair, RigOptions, calibrate_rig};
use facecap_camera::board::BoardSize;
use facecap_capture::{Recording, StereoFiles, StereoFrame};
use facecap_cli::testing::ran;
use facecap_core::frame_image::Channels;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-capture"))
}

fn opencv_dir() -> Option<PathBuf> {
    facecap_core::shared::shared_folder("opencv-stereo", &["left01.jpg", "right01.jpg"])
}

/// The pairs of a stereo recording.
fn pairs(dir: &Path) -> Vec<StereoFrame> {
    Recording::open(dir, Channels::Grey)
        .unwrap()
        .pairs()
        .map(|p| p.unwrap())
        .collect()
}

#[test]
fn chessboard_pairs_taken_without_a_window_calibrate_as_the_originals_do() {
    let Some(data) = opencv_dir() else {
        eprintln!("skipped: ../shared/data/opencv-stereo is missing");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("boards");
    // OpenCV's 13 pairs and a pair of a scene without a board (aloe); sorted by name.
    let mut left: Vec<String> = (1..=14)
        .filter(|i| *i != 10)
        .map(|i| data.join(format!("left{i:02}.jpg")).display().to_string())
        .collect();
    let mut right: Vec<String> = left.iter().map(|l| l.replace("/left", "/right")).collect();
    left.push(data.join("aloeL.jpg").display().to_string());
    right.push(data.join("aloeR.jpg").display().to_string());
    let r = ran(bin()
        .args(["--chessboard", "9x6", "--no-window", "--grey", "--out"])
        .arg(&out)
        .arg("--left-files")
        .args(&left)
        .arg("--right-files")
        .args(&right))
    .ok();
    assert!(r.stdout.contains("13 of 14 pairs taken"), "{}", r.stdout);
    assert!(
        r.stdout
            .contains("pair 0 (aloeL): no whole board in the left and right views"),
        "{}",
        r.stdout
    );
    let taken = pairs(&out);
    assert_eq!(taken.len(), 13);
    assert_eq!(taken[0].left.name, "0000");
    // stereo-calibrate's inputs, named as it and stereo-annotate read them.
    let files = StereoFiles::sorted(
        &[out.join("*.left.png").display().to_string()],
        &[out.join("*.right.png").display().to_string()],
    )
    .unwrap();
    assert_eq!(files.len(), 13);
    // The taken pairs are OpenCV's pixels exactly (8-bit grey PNGs of the decoded JPEGs),
    // so their calibration is OpenCV's sample's: baseline 3.3449 squares.
    let loaded: Vec<ImagePair> = files
        .map(|p| {
            let p = p.unwrap();
            ImagePair {
                left_name: p.left.name.clone(),
                right_name: p.right.name.clone(),
                left: p.left.image.into_grey(),
                right: p.right.image.into_grey(),
            }
        })
        .collect();
    let original = image::open(data.join("left01.jpg")).unwrap().to_luma8();
    assert_eq!(loaded[0].left.to_gray().as_raw(), original.as_raw());
    let cal = calibrate_rig(&loaded, &RigOptions::new(BoardSize::new(9, 6), 25.0)).unwrap();
    assert_eq!(cal.used.len(), 13);
    let b = cal.stereo.rig.baseline() / 25.0;
    assert!((b / 3.3449 - 1.0).abs() < 0.005, "baseline {b} squares");
    // A recording is a source too: taking again from it with a count keeps the first two.
    let again = tmp.path().join("again");
    let r = ran(bin()
        .args(["--from"])
        .arg(&out)
        .args(["--no-window", "--count", "2", "--grey", "--out"])
        .arg(&again))
    .ok();
    assert!(r.stdout.contains("2 of 2 pairs taken"), "{}", r.stdout);
    let two = pairs(&again);
    assert_eq!(two[1].right.image, taken[1].right.image);
}

#[test]
fn bad_sources_and_options_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let o = out.to_str().unwrap();
    ran(bin().args(["--out", o, "--no-window"]))
        .fails_with(2, "no source: give --left DEV --right DEV");
    ran(bin().args([
        "--out",
        o,
        "--no-window",
        "--left",
        "/dev/video-none",
        "--right",
        "/dev/video-none2",
    ]))
    .fails_with(2, "no camera /dev/video-none (");
    ran(bin().args([
        "--out",
        o,
        "--no-window",
        "--side-by-side",
        "/dev/video-none",
    ]))
    .fails_with(2, "no camera /dev/video-none (");
    let img = tmp.path().join("a.png");
    image::GrayImage::new(8, 6).save(&img).unwrap();
    let a = img.to_str().unwrap();
    ran(bin().args([
        "--out",
        o,
        "--no-window",
        "--size",
        "640x480",
        "--left-files",
        a,
        "--right-files",
        a,
    ]))
    .fails_with(2, "are for cameras");
    ran(bin().args([
        "--out",
        o,
        "--no-window",
        "--chessboard",
        "2x9",
        "--left-files",
        a,
        "--right-files",
        a,
    ]))
    .fails_with(2, "at least 3x3");
    ran(bin().args([
        "--out",
        o,
        "--no-window",
        "--interval",
        "1",
        "--left-files",
        a,
        "--right-files",
        a,
    ]))
    .fails_with(2, "--interval needs timed frames");
    // A mono recording is not a stereo source.
    let mono = tmp.path().join("mono");
    let mut rec = facecap_capture::Recorder::mono(&mono).unwrap();
    rec.add(&facecap_capture::Frame::new(
        facecap_core::frame_image::FrameImage::Grey(facecap_core::imageops::ImageF32::new(4, 4)),
        0,
    ))
    .unwrap();
    ran(bin().args(["--out", o, "--no-window", "--from", mono.to_str().unwrap()]))
        .fails_with(2, "a recording of single frames");
    // None of the failed runs left a folder behind.
    assert!(!out.exists());
    // An output folder with a recording in it already.
    let r = ran(bin().args([
        "--out",
        o,
        "--no-window",
        "--left-files",
        a,
        "--right-files",
        a,
    ]))
    .ok();
    assert!(r.stdout.contains("1 of 1 pairs taken"), "{}", r.stdout);
    ran(bin().args([
        "--out",
        o,
        "--no-window",
        "--left-files",
        a,
        "--right-files",
        a,
    ]))
    .fails_with(2, "already holds a recording");
    if !Path::new("/dev/video0").exists() {
        let r = ran(bin().arg("--list-cameras")).ok();
        assert!(r.stdout.starts_with("no cameras"), "{}", r.stdout);
    }
}

mod window {
    use super::*;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;
    use facecap_gui::Window as _;
    use stereo_capture::gui::App;
    use stereo_capture::session::{Session, TakeSettings};
    use stereo_capture::source::PairSource;

    fn app(out: &Path, files: StereoFiles, chessboard: Option<BoardSize>) -> App {
        let settings = TakeSettings {
            automatic: false,
            chessboard,
            ..TakeSettings::default()
        };
        App::new(
            PairSource::Recorded(Box::new(files)),
            Session::new(out, settings).unwrap(),
            None,
        )
    }

    #[test]
    fn space_takes_the_pair_shown_and_chessboard_mode_needs_the_board() {
        let Some(data) = opencv_dir() else { return };
        let tmp = tempfile::tempdir().unwrap();
        let files = StereoFiles::sorted(
            &[
                data.join("left0[1-3].jpg").display().to_string(),
                data.join("aloeL.jpg").display().to_string(),
            ],
            &[
                data.join("right0[1-3].jpg").display().to_string(),
                data.join("aloeR.jpg").display().to_string(),
            ],
        )
        .unwrap()
        .with_channels(Channels::Grey);
        let out = tmp.path().join("cap");
        let mut harness = Harness::builder()
            .with_size(egui::vec2(1400.0, 640.0))
            .build_ui_state(
                |ui, app: &mut App| app.show(ui),
                app(&out, files, Some(BoardSize::new(9, 6))).paused(),
            );
        // Sorted by name: the aloe pair (no board) first, then left01..03. Paused on it,
        // Space is refused.
        harness.run_steps(1);
        assert_eq!(harness.state().current().map(|(p, _)| p.index), Some(0));
        harness.key_press(egui::Key::Space);
        harness.run_steps(2);
        assert_eq!(harness.state().session().taken(), 0);
        assert_eq!(
            harness.state().status(),
            "not taken: the whole board is not in the left and right views"
        );
        // On left01/right01 the button takes it, and Space takes the same board again (a
        // key is the user asking for it).
        harness.state_mut().set_paused(false);
        harness.run_steps(1);
        harness.state_mut().set_paused(true);
        assert_eq!(harness.state().current().map(|(p, _)| p.index), Some(1));
        harness.get_by_label("Take pair (Space)").click();
        harness.run_steps(2);
        assert_eq!(
            harness.state().session().taken(),
            1,
            "{}",
            harness.state().status()
        );
        assert!(
            harness
                .state()
                .status()
                .starts_with("took pair 0000; image covered")
        );
        harness.key_press(egui::Key::Space);
        harness.run_steps(2);
        assert_eq!(harness.state().session().taken(), 2);
        // The corners found are drawn from the pair's boards: both views whole.
        let whole = harness.state().current().and_then(|(_, b)| b.clone());
        assert!(whole.is_some_and(|b| b.left.is_some() && b.right.is_some()));
        harness.state_mut().set_paused(false);
        harness.run_steps(6);
        assert_eq!(harness.state().ended(), Some("the source ended"));
        let taken = pairs(&out);
        assert_eq!(taken.len(), 2);
        let original = image::open(data.join("right01.jpg")).unwrap().to_luma8();
        let FrameImage::Grey(g) = &taken[1].right.image else {
            panic!("grey")
        };
        assert_eq!(g.to_gray().as_raw(), original.as_raw());
    }

    use eframe::egui;
    use facecap_core::frame_image::FrameImage;
}
