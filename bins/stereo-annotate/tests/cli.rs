//! Runs the real binary in a fresh temporary folder on synthetic stereo pairs.

use std::path::Path;
use std::process::Command;

use facecap_cli::testing::{Ran, ran};

use facecap_camera::synthetic::{Scene, unrectified_rig};
use facecap_core::formats::{read_shape, write_shape};
use facecap_core::shape::{Coordinates, Shape2};
use nalgebra::Vector2;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-annotate"))
}

/// Runs the tool in `dir` with `args`.
fn run(dir: &Path, args: &[&str]) -> Ran {
    ran(bin().current_dir(dir).args(args))
}

/// `batch` on `rig.ini` with the test scenes' depth range, then the landmark files and
/// further options.
fn batch(dir: &Path, rest: &[&str]) -> Ran {
    let mut a = vec![
        "batch",
        "--calib",
        "rig.ini",
        "--depth-range",
        "450:900",
        "--left-landmarks",
    ];
    a.extend_from_slice(rest);
    run(dir, &a)
}

/// Writes `name-L.png`, `name-R.png` and `name-L.asf` (relative coordinates, host image).
fn make_pair(dir: &Path, name: &str, z: f64, with_right: bool) -> Vec<Vector2<f64>> {
    let rig = unrectified_rig();
    let (l, r) = Scene::sphere_on_wall(z).render_pair(&rig);
    l.to_gray().save(dir.join(format!("{name}-L.png"))).unwrap();
    if with_right {
        r.to_gray().save(dir.join(format!("{name}-R.png"))).unwrap();
    }
    let pts: Vec<Vector2<f64>> = (0..12)
        .map(|k| {
            let t = k as f64 * 0.52;
            Vector2::new(320.0 + 55.0 * t.cos(), 240.0 + 65.0 * t.sin())
        })
        .collect();
    let mut s = Shape2::from_points(pts.clone(), Coordinates::Pixels)
        .to_relative(640, 480)
        .unwrap();
    s.host_image = Some(format!("{name}-L.png").into());
    write_shape(&dir.join(format!("{name}-L.asf")), &s.lift(None).unwrap()).unwrap();
    pts
}

#[test]
fn batch_writes_one_asf3d_per_pair_and_fails_naming_the_bad_pair() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    facecap_camera::write_rig(&d.join("rig.ini"), &unrectified_rig()).unwrap();
    let pts = make_pair(d, "a", 550.0, true);
    make_pair(d, "b", 600.0, true);

    let r = batch(d, &["*-L.asf", "--out", "out"]).ok();
    assert!(r.stdout.contains("2 of 2 pairs written"), "{}", r.stdout);
    let s = read_shape(&d.join("out/a-L.asf3d")).unwrap();
    assert_eq!(s.len(), 12);
    assert_eq!(s.coordinates, Coordinates::Relative);
    for (p, q) in s.points.iter().zip(&pts) {
        assert!((p.x * 640.0 - q.x).abs() < 1e-9 && (p.y * 480.0 - q.y).abs() < 1e-9);
    }
    assert!(d.join("out/b-L.asf3d").is_file());

    // JSON output.
    batch(d, &["a-L.asf", "--out", "out2", "--json", "r.json"]).ok();
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap();
    let p0 = &j[0]["points"][0];
    assert!(p0["disparity"].as_f64().unwrap() > 50.0);
    assert!(p0["xyz_mm"][2].as_f64().unwrap() > 500.0);

    // A pair without its right image fails, is named, and writes nothing.
    make_pair(d, "c", 600.0, false);
    let r = batch(d, &["*-L.asf", "--out", "out3", "-q"]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(
        r.stderr.contains("c-L.asf") && r.stderr.contains("c-R.png"),
        "{}",
        r.stderr
    );
    assert!(d.join("out3/a-L.asf3d").is_file());
    assert!(!d.join("out3/c-L.asf3d").exists());
    assert_eq!(
        std::fs::read_dir(d.join("out3")).unwrap().count(),
        2,
        "no temporary files left"
    );

    // The aspect test prints its table.
    let r = run(
        d,
        &[
            "aspect-test",
            "--calib",
            "rig.ini",
            "--depth-range",
            "450:900",
            "--left-landmarks",
            "a-L.asf",
            "b-L.asf",
        ],
    )
    .ok();
    assert!(
        r.stdout.contains("Mahalanobis") && r.stdout.contains("a-L"),
        "{}",
        r.stdout
    );
}

#[test]
fn user_mistakes_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("bad.ini"), "# SVS Engine v 4.0\n[external]\nTx 1\n").unwrap();
    make_pair(d, "a", 600.0, true);
    let r = run(
        d,
        &["batch", "--calib", "bad.ini", "--left-landmarks", "a-L.asf"],
    )
    .fails_with(2, "bad.ini");
    assert!(r.stderr.contains("'Ty'"), "{}", r.stderr);
    run(
        d,
        &[
            "batch",
            "--calib",
            "bad.ini",
            "--left-landmarks",
            "nothing*.asf",
        ],
    )
    .fails_with(2, "pattern matches no landmark file");
}

#[test]
fn fill_from_prior_completes_a_pair_with_an_unmatched_landmark() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    facecap_camera::write_rig(&d.join("rig.ini"), &unrectified_rig()).unwrap();
    for (name, z) in [("a", 550.0), ("b", 580.0), ("c", 610.0), ("e", 600.0)] {
        make_pair(d, name, z, true);
    }
    // Pair e's landmark 0 sits at the image border: its window leaves the image.
    let asf = d.join("e-L.asf");
    let mut s = read_shape(&asf).unwrap();
    s.points[0].x = 4.0 / 640.0;
    write_shape(&asf, &s).unwrap();
    // Strict: pair e fails.
    batch(d, &["*-L.asf", "--out", "strict", "-q"]).fails_with(1, "e-L.asf");
    assert!(!d.join("strict/e-L.asf3d").exists());
    // With the prior every pair is written; the filled landmark is warned about and
    // flagged in the JSON.
    let r = batch(
        d,
        &[
            "*-L.asf",
            "--out",
            "prior",
            "--fill-from-prior",
            "--json",
            "r.json",
        ],
    )
    .ok();
    assert!(r.stdout.contains("4 of 4 pairs written"), "{}", r.stdout);
    assert!(
        r.stdout
            .contains("shape prior from 3 completely matched pairs: 1 landmarks filled"),
        "{}",
        r.stdout
    );
    assert!(
        r.stderr.contains("e-L.asf") && r.stderr.contains("landmark #0"),
        "{}",
        r.stderr
    );
    let e3 = read_shape(&d.join("prior/e-L.asf3d")).unwrap();
    assert_eq!(e3.len(), 12);
    assert!(
        (e3.points[0].x - 4.0 / 640.0).abs() < 1e-12,
        "x stays annotated"
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap();
    let e = j
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["landmarks"].as_str().unwrap().ends_with("e-L.asf"))
        .unwrap();
    assert_eq!(e["points"][0]["from_prior"], true);
    assert_eq!(e["points"][1]["from_prior"], false);
    // Too few complete pairs for a prior is an error that says so.
    batch(
        d,
        &["a-L.asf", "e-L.asf", "--out", "few", "--fill-from-prior"],
    )
    .fails_with(2, "at least 3");
    assert!(!d.join("few/a-L.asf3d").exists(), "nothing written");
    // A window too large to be a local match (999999 took 7.9 GB) is refused.
    batch(d, &["a-L.asf", "--out", "big", "--window", "999999"]).fails_with(2, "from 3 to 101");
    batch(d, &["a-L.asf", "--out", "big", "--min-confidence", "nan"])
        .fails_with(2, "not a finite number");
    // It does not combine with --use-low-confidence.
    let r = batch(
        d,
        &[
            "*-L.asf",
            "--out",
            "x",
            "--fill-from-prior",
            "--use-low-confidence",
        ],
    );
    assert!(!r.success());
}

/// `gui` says in one line what is missing before it opens a window: the calibration, the
/// pairs, the display (on a machine without one: use xvfb-run).
#[test]
fn gui_says_what_is_missing_before_opening_a_window() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("pairs");
    std::fs::create_dir_all(&dir).unwrap();
    let mut cmd = bin();
    cmd.current_dir(d.path())
        .args(["gui", "pairs"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY");
    let r = ran(&mut cmd);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("no calibration") && r.stderr.contains("--calib"),
        "{}",
        r.stderr
    );
    facecap_camera::write_rig(&dir.join("rig.ini"), &unrectified_rig()).unwrap();
    let r = ran(&mut cmd);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("no stereo pairs"), "{}", r.stderr);
    make_pair(&dir, "face", 600.0, true);
    let r = ran(&mut cmd);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("no display") && r.stderr.contains("xvfb-run"),
        "{}",
        r.stderr
    );
    assert_eq!(r.stderr.lines().count(), 1, "{}", r.stderr);
    let r = ran(bin()
        .current_dir(d.path())
        .args(["gui", "pairs", "--scheme", "nope"]));
    assert_eq!(r.code, Some(2));
    assert!(r.stderr.contains("nope"), "{}", r.stderr);
}
