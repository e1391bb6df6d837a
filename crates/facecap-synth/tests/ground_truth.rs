//! The ground truth agrees with the written files: reprojecting the true 3D landmarks
//! through the written calibration (read back by facecap-stereo) gives the written 2D
//! landmarks, and the `.asf` holds the same points.

use std::path::Path;

use facecap_synth::database::{BackgroundChoice, DatabaseConfig, FaceTruthFile, generate};
use facecap_synth::expression::Expression;
use facecap_synth::rig::RigKind;
use nalgebra::Vector3;

fn small(rig: RigKind) -> DatabaseConfig {
    DatabaseConfig {
        seed: 7,
        subjects: 2,
        expressions: vec![Expression::Neutral, Expression::Surprise],
        mixtures: 1,
        rig,
        supersampling: 1,
        background: BackgroundChoice::Textured,
        sequence_frames: 2,
        ..Default::default()
    }
}

fn check(dir: &Path) -> (f64, f64, usize) {
    let mut worst_reproj: f64 = 0.0;
    let mut worst_asf: f64 = 0.0;
    let mut n = 0;
    for calib in ["rig.ini", "rig.yml"] {
        let rig = facecap_camera::files::read_rig(&dir.join(calib)).unwrap();
        for e in std::fs::read_dir(dir.join("faces")).unwrap() {
            let p = e.unwrap().path();
            if !p.to_string_lossy().ends_with(".gt.json") {
                continue;
            }
            let gt: FaceTruthFile =
                serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
            let lm = &gt.landmarks;
            assert_eq!(lm.names.len(), 36);
            for (i, x) in lm.points_mm.iter().enumerate() {
                let (l, r) = rig.project(&Vector3::from(*x));
                let (l, r) = (l.unwrap(), r.unwrap());
                worst_reproj = worst_reproj
                    .max((l.x - lm.pixels[0][i][0]).hypot(l.y - lm.pixels[0][i][1]))
                    .max((r.x - lm.pixels[1][i][0]).hypot(r.y - lm.pixels[1][i][1]));
                n += 1;
            }
            // The .asf holds the left-image landmarks.
            let stem = p.to_string_lossy().trim_end_matches(".gt.json").to_string();
            let asf = facecap_core::formats::read_shape2(Path::new(&format!("{stem}.asf")))
                .unwrap()
                .to_pixels(640, 480)
                .unwrap();
            for (a, b) in asf.points.iter().zip(&lm.pixels[0]) {
                worst_asf = worst_asf.max((a.x - b[0]).hypot(a.y - b[1]));
            }
            // The .asf3d has the same x, y and a depth in pixels of plausible size.
            let a3 = facecap_core::formats::read_shape(Path::new(&format!("{stem}.asf3d")))
                .unwrap()
                .to_pixels(640, 480)
                .unwrap();
            let z = a3.z();
            let range = z.iter().cloned().fold(f64::MIN, f64::max)
                - z.iter().cloned().fold(f64::MAX, f64::min);
            assert!(range > 10.0 && range < 120.0, "{stem}: z range {range} px");
            for (a, b) in a3.points.iter().zip(&asf.points) {
                assert!((a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9);
            }
            // Neutral faces: every landmark is visible in both views.
            if stem.ends_with("neutral") {
                assert!(
                    lm.visible.iter().all(|v| v.iter().all(|&b| b)),
                    "{stem}: {:?}",
                    lm.visible
                );
            }
        }
    }
    (worst_reproj, worst_asf, n)
}

#[test]
fn reprojection_through_written_calibration_is_exact() {
    for rig in [RigKind::Rectified, RigKind::Unrectified] {
        let dir = tempfile::tempdir().unwrap();
        generate(&small(rig), dir.path(), &|_, _, _| {}).unwrap();
        let (reproj, asf, n) = check(dir.path());
        eprintln!(
            "{rig:?}: {n} landmark reprojections, worst {reproj:e} px; worst .asf difference {asf:e} px"
        );
        assert!(n >= 2 * 2 * 3 * 36);
        assert!(reproj < 1e-6, "{rig:?}: reprojection error {reproj} px");
        assert!(asf < 1e-6, "{rig:?}: .asf differs by {asf} px");
    }
}

#[test]
fn landmarks_sit_on_the_drawn_face() {
    // Where the landmarks say the eye is, the image shows the dark iris; where they say the
    // open mouth is, the dark mouth cavity: both much darker than the cheek below the eye.
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = small(RigKind::Unrectified);
    cfg.subjects = 1;
    cfg.mixtures = 0;
    cfg.sequence_frames = 0;
    cfg.background = BackgroundChoice::Plain;
    cfg.supersampling = 2;
    generate(&cfg, dir.path(), &|_, _, _| {}).unwrap();
    for view in 0..2 {
        let gt: FaceTruthFile = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("faces/s00_surprise.gt.json")).unwrap(),
        )
        .unwrap();
        let img = image::open(dir.path().join("faces").join(&gt.images[view]))
            .unwrap()
            .to_luma8();
        let at = |name: &str| -> [f64; 2] {
            let i = gt.landmarks.names.iter().position(|n| n == name).unwrap();
            gt.landmarks.pixels[view][i]
        };
        let grey = |p: [f64; 2]| img.get_pixel(p[0].round() as u32, p[1].round() as u32)[0] as f32;
        let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) * 0.5, (a[1] + b[1]) * 0.5];
        for side in ["left", "right"] {
            let (o, i) = (
                at(&format!("{side}_eye_outer")),
                at(&format!("{side}_eye_inner")),
            );
            let eye = grey(mid(o, i));
            let below = at(&format!("{side}_eye_lower_outer"));
            let cheek = grey([below[0], below[1] + 16.0]);
            assert!(
                eye + 40.0 < cheek,
                "view {view} {side} eye: iris {eye}, cheek {cheek}"
            );
            let (u, l) = (at("upper_lip_inner_centre"), at("lower_lip_inner_centre"));
            assert!(l[1] > u[1] + 5.0, "the mouth is open");
            let mouth = grey(mid(u, l));
            assert!(
                mouth + 40.0 < cheek,
                "view {view}: mouth {mouth}, cheek {cheek}"
            );
        }
    }
}
