//! 3D accuracy on a face-synth database: train on subjects 0-2, test on subject 3 (an
//! unseen person) and on the unseen webcam sequence. The fitted 3D shape (x, y in
//! pixels, z in the same scale) is aligned to the true landmarks in mm by a 3D
//! similarity; the mean 3D error and the z error alone are in mm.
//!
//! The database is generated in a temporary folder (4 subjects x 3 mixtures, an 8-frame
//! sequence, no supersampling; as `face-synth --subjects 4 --mixtures 3 --sequence 8
//! --supersampling 1`, in colour for the RGB test), or, for the grey test, read from
//! `FACECAP_SYNTH_DB` when that is set:
//! `FACECAP_SYNTH_DB=DB cargo test --release -p facecap-aam --test synth3d -- --nocapture`

use std::path::{Path, PathBuf};

use facecap_aam::eval::{Start, perturbed_state};
use facecap_aam::settings::BuildSettings;
use facecap_aam::training::{TrainingExample, TrainingSet, expand_inputs};
use facecap_aam::{AamModel, FitSettings, Fitter};
use facecap_core::formats::read_shape2;
use facecap_core::procrustes::{FitKind, align_points};
use facecap_synth::database::{DatabaseConfig, generate};
use nalgebra::Vector3;

fn truth_mm(json: &Path) -> Vec<Vector3<f64>> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    v["landmarks"]["points_mm"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let a = p.as_array().unwrap();
            Vector3::new(
                a[0].as_f64().unwrap(),
                a[1].as_f64().unwrap(),
                a[2].as_f64().unwrap(),
            )
        })
        .collect()
}

/// Mean 3D error and mean |z| error (mm) after aligning `fit` to `truth` by a similarity.
fn errors_mm(fit: &[Vector3<f64>], truth: &[Vector3<f64>]) -> (f64, f64) {
    let al = align_points(fit, truth, FitKind::Similarity).unwrap();
    let n = fit.len() as f64;
    let mut e3 = 0.0;
    let mut ez = 0.0;
    for (p, q) in fit.iter().zip(truth) {
        let d = al.transform.apply_point(p) - q;
        e3 += d.norm();
        ez += d.z.abs();
    }
    (e3 / n, ez / n)
}

/// The database: `FACECAP_SYNTH_DB` (grey tests only), or a new one in `tmp`.
fn database(tmp: &Path, colour: bool) -> PathBuf {
    if let Some(db) = std::env::var_os("FACECAP_SYNTH_DB")
        .filter(|_| !colour)
        .map(PathBuf::from)
    {
        assert!(
            db.join("faces").is_dir(),
            "FACECAP_SYNTH_DB={} has no faces/ folder",
            db.display()
        );
        return db;
    }
    let config = DatabaseConfig {
        subjects: 4,
        mixtures: 3,
        sequence_frames: 8,
        supersampling: 1,
        colour,
        ..DatabaseConfig::default()
    };
    generate(&config, tmp, &|_, _, _| {}).unwrap();
    tmp.to_path_buf()
}

#[test]
fn three_d_error_on_face_synth_database() {
    let tmp = tempfile::tempdir().unwrap();
    let db = database(tmp.path(), false);
    three_d_errors(&db, BuildSettings::default());
}

#[test]
fn three_d_error_with_rgb_textures() {
    let tmp = tempfile::tempdir().unwrap();
    let db = database(tmp.path(), true);
    three_d_errors(
        &db,
        BuildSettings {
            channels: facecap_aam::TextureChannels::Rgb,
            ..BuildSettings::default()
        },
    );
}

fn three_d_errors(db: &Path, build: BuildSettings) {
    let files = expand_inputs(&[format!("{}/faces/*.asf3d", db.display())]).unwrap();
    let set = TrainingSet::load_for(&files, &build, None, &mut |_, _| {}).unwrap();
    let subject = |e: &TrainingExample| e.stem()[..3].to_string();
    let (test, train): (Vec<&TrainingExample>, Vec<&TrainingExample>) =
        set.examples.iter().partition(|e| subject(e) == "s03");
    assert!(!test.is_empty() && train.len() > 10);
    let model = AamModel::build_from(&train, &build, &mut |_, _, _| {}).unwrap();
    assert!(model.shape.has_depth);
    let mut fitter = Fitter::new(&model, FitSettings::default());
    // Subject 3 (unseen person), perturbed starts.
    let (mut e3, mut ez, mut e3_truth, mut n) = (0.0, 0.0, 0.0, 0.0);
    for ex in &test {
        let gt = truth_mm(&ex.shape_path.with_extension("gt.json"));
        let truth2 = ex.shape.xy();
        let (t3, _) = errors_mm(&ex.shape.points, &gt);
        for start in Start::aam_api_set() {
            let st = perturbed_state(&fitter, &truth2, &start, true).unwrap();
            let r = fitter.fit(&ex.pyramid, &st).unwrap();
            let (a, b) = errors_mm(&r.shape.points, &gt);
            e3 += a;
            ez += b;
            e3_truth += t3;
            n += 1.0;
        }
    }
    let (e3, ez, e3_truth) = (e3 / n, ez / n, e3_truth / n);
    println!(
        "subject 3 (unseen): mean 3D error {e3:.2} mm, z error {ez:.2} mm; the .asf3d training shapes themselves: {e3_truth:.2} mm ({} fits)",
        n
    );
    // The unseen webcam sequence: 2D truth for the start, 3D truth for the error.
    let seq = expand_inputs(&[format!("{}/sequence/*.asf", db.display())]).unwrap_or_default();
    let (mut s3, mut sz, mut m) = (0.0, 0.0, 0.0);
    for f in &seq {
        let shape = read_shape2(f).unwrap();
        let img = facecap_aam::FrameImage::load(
            &f.with_extension("png"),
            build.channels.frame_channels(),
        )
        .unwrap();
        let (w, h) = img.size();
        let px = shape.to_pixels(w as u32, h as u32).unwrap();
        let pyramid = fitter.pyramid(&img).unwrap();
        let gt = truth_mm(&f.with_extension("gt.json"));
        let st = perturbed_state(&fitter, &px, &Start::aam_api_set()[0], true).unwrap();
        let r = fitter.fit(&pyramid, &st).unwrap();
        let (a, b) = errors_mm(&r.shape.points, &gt);
        s3 += a;
        sz += b;
        m += 1.0;
    }
    assert!(m > 0.0, "{}: no sequence/*.asf frames", db.display());
    {
        println!(
            "sequence: mean 3D error {:.2} mm, z error {:.2} mm ({m} frames)",
            s3 / m,
            sz / m
        );
        // Measured at the defaults 1.42 mm (RGB: 1.77; grey, 3 levels, full size: 1.80).
        assert!(s3 / m < 2.0, "sequence 3D error {:.2} mm", s3 / m);
    }
    // Measured at the defaults 2.40 / 1.09 mm (RGB: 2.69 / 1.20; grey, 3 levels at full
    // size, the defaults before edge features: 3.17 / 1.33).
    assert!(e3 < 3.2, "3D error {e3:.2} mm");
    assert!(ez < 1.5, "z error {ez:.2} mm");
}
