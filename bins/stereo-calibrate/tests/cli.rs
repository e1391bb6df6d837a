//! Runs the real `stereo-calibrate` binary in a fresh temporary folder.

use std::path::{Path, PathBuf};
use std::process::Command;

use facecap_cli::testing::{Ran, ran};

use facecap_calib::chessboard::BoardSize;
use facecap_synth::analytic_board::{BoardModel, RayMap, render, test_poses, test_rig};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-calibrate"))
}

fn opencv_dir() -> Option<PathBuf> {
    facecap_core::shared::shared_folder("opencv-stereo", &["left01.jpg"])
}

#[test]
fn calibrates_the_opencv_pairs() {
    let Some(data) = opencv_dir() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = ran(bin()
        .current_dir(tmp.path())
        .args(["--board", "9x6", "--square", "25", "-q"])
        .arg("--left")
        .arg(data.join("left[0-9]*.jpg"))
        .arg("--right")
        .arg(data.join("right[0-9]*.jpg"))
        .args([
            "--out",
            "rig.ini",
            "--yaml",
            "rig.yml",
            "--json",
            "report.json",
            "--rectify-dir",
            "rect",
        ]))
    .ok()
    .stdout;
    assert!(out.contains("pairs used 13 of 13"), "{out}");
    for f in ["rig.ini", "rig.yml"] {
        let cal = facecap_camera::read_calibration(&tmp.path().join(f))
            .unwrap_or_else(|e| panic!("{f}: {e}"));
        let b = cal.rig.baseline() / 25.0;
        assert!((b / 3.3449 - 1.0).abs() < 0.01, "{f}: baseline {b} squares");
        assert!(cal.rectification.is_some(), "{f} has the rectification");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("report.json")).unwrap())
            .unwrap();
    let rms = json["stereo_rms"].as_f64().expect("stereo_rms");
    assert!(rms > 0.3 && rms <= 0.46, "stereo_rms {rms}");
    assert!(json["left"]["rms"].as_f64().is_some() && json["right"]["rms"].as_f64().is_some());
    assert_eq!(json["views"].as_array().unwrap().len(), 13);
    assert!(json["views"][0]["left_rms"].as_f64().is_some());
    let pngs = std::fs::read_dir(tmp.path().join("rect")).unwrap().count();
    assert_eq!(pngs, 13);
}

/// Writes synthetic pairs as PNG files `left00.png`.. `right00.png`.. into `dir`.
fn write_synthetic(dir: &Path, count: usize) {
    let rig = test_rig();
    let b = BoardModel::new(BoardSize::new(9, 6), 25.0);
    let (lr, rr) = (
        RayMap::new(&rig.left, rig.image_size),
        RayMap::new(&rig.right, rig.image_size),
    );
    for (i, pose) in test_poses(&b, count).iter().enumerate() {
        render(&lr, pose, &b, 0.8)
            .to_gray()
            .save(dir.join(format!("left{i:02}.png")))
            .unwrap();
        render(&rr, &rig.right_pose().compose(pose), &b, 0.8)
            .to_gray()
            .save(dir.join(format!("right{i:02}.png")))
            .unwrap();
    }
}

fn run_in(dir: &Path, board: &str) -> Ran {
    ran(bin()
        .current_dir(dir)
        .args([
            "--board",
            board,
            "--square",
            "25mm",
            "-q",
            "--left",
            "left*.png",
            "--right",
            "right*.png",
        ])
        .args(["--out", "rig.ini", "--json", "report.json"]))
}

#[test]
fn synthetic_pairs_and_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    write_synthetic(tmp.path(), 4);
    // works
    run_in(tmp.path(), "9x6").ok();
    assert!(tmp.path().join("rig.ini").is_file());

    // the direct subpixel method
    ran(bin()
        .current_dir(tmp.path())
        .args([
            "--board", "9x6", "--square", "25", "-q", "--subpix", "direct",
        ])
        .args([
            "--left",
            "left*.png",
            "--right",
            "right*.png",
            "--out",
            "rig.yml",
        ]))
    .ok();
    assert!(facecap_camera::read_calibration(&tmp.path().join("rig.yml")).is_ok());

    // board size that does not match
    for wrong in ["8x6", "10x7"] {
        let r = run_in(tmp.path(), wrong)
            .fails_with(2, "--board")
            .says("rejected left00.png");
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
    // malformed board size
    run_in(tmp.path(), "9by6").fails_with(2, "COLSxROWS");

    // fewer than three usable views
    std::fs::remove_file(tmp.path().join("left03.png")).unwrap();
    std::fs::remove_file(tmp.path().join("right03.png")).unwrap();
    image::GrayImage::from_pixel(640, 480, image::Luma([128]))
        .save(tmp.path().join("left02.png"))
        .unwrap();
    run_in(tmp.path(), "9x6")
        .fails_with(2, "at least 3")
        .says("rejected left02.png");

    // images of different sizes
    image::GrayImage::from_pixel(320, 240, image::Luma([128]))
        .save(tmp.path().join("right02.png"))
        .unwrap();
    run_in(tmp.path(), "9x6")
        .fails_with(2, "right02.png")
        .says("320x240")
        .says("same size");

    // unequal numbers of left and right images
    std::fs::remove_file(tmp.path().join("right02.png")).unwrap();
    run_in(tmp.path(), "9x6").fails_with(2, "3 left images but 2 right images");

    // no images at all
    ran(bin().current_dir(tmp.path()).args([
        "--board",
        "9x6",
        "--square",
        "25",
        "--left",
        "nothing*.png",
        "--right",
        "r*.png",
        "--out",
        "x.ini",
    ]))
    .fails_with(
        2,
        "left images: nothing*.png: pattern matches no image file",
    );
}

/// Folders are inputs too (the shared expansion): the left and right images in two
/// folders, paired in sorted order.
#[test]
fn left_and_right_folders() {
    let tmp = tempfile::tempdir().unwrap();
    write_synthetic(tmp.path(), 4);
    for side in ["l", "r"] {
        std::fs::create_dir(tmp.path().join(side)).unwrap();
    }
    for i in 0..4 {
        for (side, dir) in [("left", "l"), ("right", "r")] {
            let name = format!("{side}{i:02}.png");
            std::fs::rename(tmp.path().join(&name), tmp.path().join(dir).join(&name)).unwrap();
        }
    }
    ran(bin()
        .current_dir(tmp.path())
        .args(["--board", "9x6", "--square", "25", "-q"])
        .args(["--left", "l", "--right", "r", "--out", "rig.ini"]))
    .ok();
    assert!(facecap_camera::read_calibration(&tmp.path().join("rig.ini")).is_ok());
}
