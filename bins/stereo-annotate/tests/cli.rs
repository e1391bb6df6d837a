//! Runs the real binary in a fresh temporary folder on synthetic stereo pairs.

use std::path::Path;
use std::process::Command;

use facecap_core::formats::{read_shape, write_shape};
use facecap_core::shape::{Coordinates, Shape2};
use facecap_stereo::image::to_gray_u8;
use facecap_stereo::synthetic::{Scene, unrectified_rig};
use nalgebra::Vector2;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-annotate"))
}

/// Writes `name-L.png`, `name-R.png` and `name-L.asf` (relative coordinates, host image).
fn make_pair(dir: &Path, name: &str, z: f64, with_right: bool) -> Vec<Vector2<f64>> {
    let rig = unrectified_rig();
    let (l, r) = Scene::sphere_on_wall(z).render_pair(&rig);
    to_gray_u8(&l)
        .save(dir.join(format!("{name}-L.png")))
        .unwrap();
    if with_right {
        to_gray_u8(&r)
            .save(dir.join(format!("{name}-R.png")))
            .unwrap();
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
    facecap_stereo::write_rig(&d.join("rig.ini"), &unrectified_rig()).unwrap();
    let pts = make_pair(d, "a", 550.0, true);
    make_pair(d, "b", 600.0, true);

    let out = bin()
        .current_dir(d)
        .args([
            "batch",
            "--calib",
            "rig.ini",
            "--depth-range",
            "450:900",
            "--left-landmarks",
            "*-L.asf",
            "--out",
            "out",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(stdout.contains("2 of 2 pairs written"), "{stdout}");
    let s = read_shape(&d.join("out/a-L.asf3d")).unwrap();
    assert_eq!(s.len(), 12);
    assert_eq!(s.coordinates, Coordinates::Relative);
    for (p, q) in s.points.iter().zip(&pts) {
        assert!((p.x * 640.0 - q.x).abs() < 1e-9 && (p.y * 480.0 - q.y).abs() < 1e-9);
    }
    assert!(d.join("out/b-L.asf3d").is_file());

    // JSON output.
    let out = bin()
        .current_dir(d)
        .args([
            "batch",
            "--calib",
            "rig.ini",
            "--depth-range",
            "450:900",
            "--left-landmarks",
            "a-L.asf",
            "--out",
            "out2",
            "--json",
            "r.json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap();
    let p0 = &j[0]["points"][0];
    assert!(p0["disparity"].as_f64().unwrap() > 50.0);
    assert!(p0["xyz_mm"][2].as_f64().unwrap() > 500.0);

    // A pair without its right image fails, is named, and writes nothing.
    make_pair(d, "c", 600.0, false);
    let out = bin()
        .current_dir(d)
        .args([
            "batch",
            "--calib",
            "rig.ini",
            "--depth-range",
            "450:900",
            "--left-landmarks",
            "*-L.asf",
            "--out",
            "out3",
            "-q",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("c-L.asf") && stderr.contains("c-R.png"),
        "{stderr}"
    );
    assert!(d.join("out3/a-L.asf3d").is_file());
    assert!(!d.join("out3/c-L.asf3d").exists());
    assert_eq!(
        std::fs::read_dir(d.join("out3")).unwrap().count(),
        2,
        "no temporary files left"
    );

    // The aspect test prints its table.
    let out = bin()
        .current_dir(d)
        .args([
            "aspect-test",
            "--calib",
            "rig.ini",
            "--depth-range",
            "450:900",
            "--left-landmarks",
            "a-L.asf",
            "b-L.asf",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("Mahalanobis") && stdout.contains("a-L"),
        "{stdout}"
    );
}

#[test]
fn user_mistakes_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("bad.ini"), "# SVS Engine v 4.0\n[external]\nTx 1\n").unwrap();
    make_pair(d, "a", 600.0, true);
    let out = bin()
        .current_dir(d)
        .args(["batch", "--calib", "bad.ini", "--left-landmarks", "a-L.asf"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr.contains("bad.ini") && stderr.contains("'Ty'"),
        "{stderr}"
    );
    let out = bin()
        .current_dir(d)
        .args([
            "batch",
            "--calib",
            "bad.ini",
            "--left-landmarks",
            "nothing*.asf",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("pattern matches no landmark file"));
}

#[test]
fn fill_from_prior_completes_a_pair_with_an_unmatched_landmark() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    facecap_stereo::write_rig(&d.join("rig.ini"), &unrectified_rig()).unwrap();
    for (name, z) in [("a", 550.0), ("b", 580.0), ("c", 610.0), ("e", 600.0)] {
        make_pair(d, name, z, true);
    }
    // Pair e's landmark 0 sits at the image border: its window leaves the image.
    let asf = d.join("e-L.asf");
    let mut s = read_shape(&asf).unwrap();
    s.points[0].x = 4.0 / 640.0;
    write_shape(&asf, &s).unwrap();
    let args = |extra: &[&str], out: &str| {
        let mut a = vec![
            "batch",
            "--calib",
            "rig.ini",
            "--depth-range",
            "450:900",
            "--left-landmarks",
            "*-L.asf",
            "--out",
        ];
        a.push(out);
        a.extend_from_slice(extra);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    // Strict: pair e fails.
    let out = bin()
        .current_dir(d)
        .args(args(&["-q"], "strict"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("e-L.asf"));
    assert!(!d.join("strict/e-L.asf3d").exists());
    // With the prior every pair is written; the filled landmark is warned about and
    // flagged in the JSON.
    let out = bin()
        .current_dir(d)
        .args(args(&["--fill-from-prior", "--json", "r.json"], "prior"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("4 of 4 pairs written"), "{stdout}");
    assert!(
        stdout.contains("shape prior from 3 completely matched pairs: 1 landmarks filled"),
        "{stdout}"
    );
    assert!(
        stderr.contains("e-L.asf") && stderr.contains("landmark #0"),
        "{stderr}"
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
    let out = bin()
        .current_dir(d)
        .args([
            "batch",
            "--calib",
            "rig.ini",
            "--depth-range",
            "450:900",
            "--left-landmarks",
            "a-L.asf",
            "e-L.asf",
            "--out",
            "few",
            "--fill-from-prior",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("at least 3"), "{stderr}");
    assert!(!d.join("few/a-L.asf3d").exists(), "nothing written");
    // It does not combine with --use-low-confidence.
    let out = bin()
        .current_dir(d)
        .args(args(&["--fill-from-prior", "--use-low-confidence"], "x"))
        .output()
        .unwrap();
    assert!(!out.status.success());
}
