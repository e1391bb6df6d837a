//! The demo's held-out subject (`make -C data demo` and `demo-ict`): the same commands
//! as `data/demo.mk` (4 subjects, seed 1, subjects s00-s02 trained on, s03 held out and
//! its seven expressions tracked as unrelated photos), and the demo's promise: every
//! expression fitted within 5 px (mean landmark distance to face-synth's truth) and none
//! reported lost. The ICT-FaceKit head runs when `../shared/data/ict-facekit` is there
//! (skipped with a message otherwise).

use facecap_e2e::{
    EXPRESSIONS, WeightRecovery, binary, pixel_points, read_shape, run_tool, track_independent,
    weight_recovery,
};
use std::path::{Path, PathBuf};

/// The demo's bound (measured: procedural head 1.7-3.0 px, ICT head 0.8-1.7 px).
const FITTED_PX: f64 = 5.0;

/// Bounds on the held-out subject's ARKit weights ([`weights`]): mean absolute error
/// from the true shapes, from the tracked shapes, and the share of the recipes' strong
/// weights (over 0.3) solved above 0.15 in both.
struct WeightBounds {
    truth_mae: f64,
    tracked_mae: f64,
    recovered: f64,
}

/// Measured: true shapes MAE 0.101, 26 of 35 recovered; tracked 0.108, 22 of 35. The
/// procedural head's expressions are not made from the ICT basis: the honest case.
const PROCEDURAL_WEIGHTS: WeightBounds = WeightBounds {
    truth_mae: 0.12,
    tracked_mae: 0.13,
    recovered: 0.6,
};
/// Measured: true shapes MAE 0.061, 28 of 35 recovered; tracked 0.098, 30 of 35 (from
/// face-synth's true 3D points instead of the `.asf3d` training shapes: 0.032; see
/// BENCHMARKS.md "ARKit weights").
const ICT_WEIGHTS: WeightBounds = WeightBounds {
    truth_mae: 0.075,
    tracked_mae: 0.115,
    recovered: 0.75,
};

fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

/// Runs the demo's face-synth, stereo-annotate, aam-build and aam-track on one head and
/// returns (expression, error px, status) for the held-out subject.
fn held_out(
    root: &Path,
    synth_args: &[&str],
    depth_range: &str,
    aam_args: &[&str],
    head: &str,
    bounds: &WeightBounds,
) -> Vec<(String, f64, String)> {
    let db = root.join("db");
    let mut args = vec!["--out", s(&db), "--seed", "1", "--subjects", "4", "-q"];
    args.extend_from_slice(synth_args);
    run_tool(&binary("face-synth"), &args);
    let shapes = root.join("shapes");
    let left = format!("{}/*.asf", s(&db.join("faces")));
    let out = std::process::Command::new(binary("stereo-annotate"))
        .args([
            "batch",
            "--calib",
            s(&db.join("rig.ini")),
            "--left-landmarks",
            &left,
            "--depth-range",
            depth_range,
            "--fill-from-prior",
            "--out",
            s(&shapes),
            "-q",
        ])
        .output()
        .expect("stereo-annotate runs");
    // The ICT head's demo allows failed pairs (ALLOW_FAILED_PAIRS): train on the others.
    assert!(
        out.status.success() || shapes.join("s00_neutral.asf3d").is_file(),
        "stereo-annotate: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut train: Vec<String> = std::fs::read_dir(&shapes)
        .expect("shapes folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            n.ends_with(".asf3d") && ["s00_", "s01_", "s02_"].iter().any(|k| n.starts_with(k))
        })
        .map(|p| s(&p).to_string())
        .collect();
    train.sort();
    let model = root.join("model.amf");
    let mut build: Vec<&str> = train.iter().map(String::as_str).collect();
    build.extend_from_slice(&["--scheme", "facecap-sparse", "-o", s(&model), "-q"]);
    build.extend_from_slice(aam_args);
    run_tool(&binary("aam-build"), &build);
    let track = root.join("track");
    let frames = format!("{}/s03_*.left.png", s(&db.join("faces")));
    track_independent(&model, &frames, &track);
    // ARKit weights of the held-out subject against the recipes (needs the ICT head as
    // the basis), and on the ICT head the puppet's vertex error by driver.
    weights(&db, &track, head, bounds);
    if head == "ICT head" {
        puppet_drivers(root, &db, &track);
    }
    let summary = std::fs::read_to_string(track.join("summary.csv")).expect("summary.csv");
    EXPRESSIONS
        .iter()
        .map(|e| {
            let name = format!("s03_{e}.left");
            let a = pixel_points(&read_shape(&track.join(format!("{name}.asf3d"))));
            let b = pixel_points(&read_shape(&db.join("faces").join(format!("s03_{e}.asf"))));
            let err = a
                .iter()
                .zip(&b)
                .map(|(p, q)| (p.xy() - q.xy()).norm())
                .sum::<f64>()
                / a.len() as f64;
            let status = summary
                .lines()
                .find(|l| l.starts_with(&format!("{name},")))
                .and_then(|l| l.split(',').nth(3))
                .unwrap_or("missing")
                .to_string();
            (e.to_string(), err, status)
        })
        .collect()
}

/// The held-out subject's ARKit weights from face-synth's true training shapes and from
/// the tracked shapes (each against its own neutral), printed and held to bounds a little
/// above what was measured; skipped without the ICT-FaceKit head.
fn weights(db: &Path, track: &Path, head: &str, bounds: &WeightBounds) {
    let ict = facecap_core::shared::data_dir().join("ict-facekit");
    if !ict.join("blendshapes.tar.gz").is_file() {
        eprintln!("weights skipped: {} is missing", ict.display());
        return;
    }
    let files = |dir: &Path, suffix: &str| -> Vec<PathBuf> {
        EXPRESSIONS
            .iter()
            .map(|e| dir.join(format!("s03_{e}{suffix}")))
            .collect()
    };
    let faces = db.join("faces");
    let truth = weight_recovery(
        db,
        &faces.join("s03_neutral.asf3d"),
        &files(&faces, ".asf3d"),
        &[],
    );
    let tracked = weight_recovery(
        db,
        &track.join("s03_neutral.left.asf3d"),
        &files(track, ".left.asf3d"),
        &[],
    );
    eprintln!(
        "{head}, ARKit weights of held-out s03: from the true shapes {truth}; tracked {tracked}"
    );
    let bound = |r: &WeightRecovery, mae: f64, what: &str| {
        assert!(r.mae < mae, "{head}, {what}: {r}");
        assert!(
            r.recovered as f64 >= bounds.recovered * r.strong as f64,
            "{head}, {what}: {r}"
        );
    };
    bound(&truth, bounds.truth_mae, "from the true shapes");
    bound(&tracked, bounds.tracked_mae, "from the tracked shapes");
}

/// The ICT puppet driven by the held-out subject's tracked expressions (strings with the
/// RBF and IDW deformers, and blendshapes), against the true expression mesh (the ICT
/// head at the recipe's weights): mean vertex distance over the face area (the kit's
/// first 9,409 vertices), after a similarity alignment, in mm. The blendshape driver
/// must at least halve the RBF's (the bar).
fn puppet_drivers(root: &Path, db: &Path, track: &Path) {
    use facecap_core::procrustes::{FitKind, align_points};
    use nalgebra::Vector3;
    let ict = facecap_core::shared::data_dir().join("ict-facekit");
    let head = facecap_puppet::arkit::IctHead::load(&ict).expect("ICT head");
    let obj = ict.join("generic_neutral_mesh.obj");
    let strings = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/puppet/ict-facekit.strings");
    let frames: Vec<PathBuf> = EXPRESSIONS
        .iter()
        .map(|e| track.join(format!("s03_{e}.left.asf3d")))
        .collect();
    let face = 0..9409;
    let truth: Vec<Vec<Vector3<f64>>> = EXPRESSIONS
        .iter()
        .map(|e| {
            let gt: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(db.join("faces").join(format!("s03_{e}.gt.json")))
                    .expect("gt.json"),
            )
            .expect("gt.json parses");
            let recipe = gt["item"]["weights"]
                .as_object()
                .expect("recipe")
                .iter()
                .map(|(k, v)| (k.clone(), v.as_f64().expect("weight")))
                .collect();
            let w = facecap_puppet::arkit::arkit_from_ict_weights(&recipe);
            head.positions(&w)[face.clone()]
                .iter()
                .map(|p| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64))
                .collect()
        })
        .collect();
    let error_mm = |posed: &[Vector3<f64>], truth: &[Vector3<f64>]| {
        let t = align_points(posed, truth, FitKind::Similarity)
            .expect("alignment")
            .transform;
        posed
            .iter()
            .zip(truth)
            .map(|(p, q)| (t.apply_point(p) - q).norm())
            .sum::<f64>()
            / posed.len() as f64
            * 10.0
    };
    // Reference: the neutral head for every expression.
    let rest: Vec<Vector3<f64>> = head.mesh.positions[face.clone()].to_vec();
    let rest_mm = truth[1..].iter().map(|t| error_mm(&rest, t)).sum::<f64>() / 6.0;
    let mut line = vec![format!("the neutral head {rest_mm:.2} mm")];
    let mut mean_of = std::collections::BTreeMap::new();
    for (label, args) in [
        (
            "strings, RBF",
            vec!["--drive", "strings", "--deform", "rbf"],
        ),
        (
            "strings, IDW",
            vec!["--drive", "strings", "--deform", "idw"],
        ),
        ("blendshapes", vec!["--drive", "blendshapes"]),
    ] {
        let pc2 = root.join(format!("{}.pc2", label.replace([',', ' '], "")));
        let base = frames[0].to_str().expect("UTF-8").to_string();
        let mut a = vec![
            "--puppet",
            obj.to_str().expect("UTF-8"),
            "--strings",
            strings.to_str().expect("UTF-8"),
            "--base",
            &base,
            "--pc2",
            pc2.to_str().expect("UTF-8"),
        ];
        a.extend_from_slice(&args);
        let names: Vec<String> = frames
            .iter()
            .map(|f| f.to_str().expect("UTF-8").to_string())
            .collect();
        a.extend(names.iter().map(String::as_str));
        run_tool(&binary("puppet-render"), &a);
        let cache = facecap_puppet::pc2::read_pc2(&pc2).expect("PC2");
        let errors: Vec<f64> = cache
            .frames
            .iter()
            .zip(&truth)
            .map(|(f, t)| {
                let posed: Vec<Vector3<f64>> = f[face.clone()]
                    .iter()
                    .map(|p| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64))
                    .collect();
                error_mm(&posed, t)
            })
            .collect();
        // The six expressions (the neutral is the base).
        let mean = errors[1..].iter().sum::<f64>() / (errors.len() - 1) as f64;
        line.push(format!("{label} {mean:.2} mm"));
        mean_of.insert(label, mean);
    }
    eprintln!(
        "ICT puppet, held-out s03 tracked, face-area vertex error: {}",
        line.join(", ")
    );
    assert!(
        mean_of["blendshapes"] <= 0.5 * mean_of["strings, RBF"],
        "the blendshape driver does not halve the RBF's error: {}",
        line.join(", ")
    );
}

fn check(head: &str, results: &[(String, f64, String)]) {
    let line: Vec<String> = results
        .iter()
        .map(|(e, err, st)| format!("{e} {err:.2} px {st}"))
        .collect();
    eprintln!("{head}, held-out s03: {}", line.join(", "));
    let bad: Vec<&String> = results
        .iter()
        .zip(&line)
        .filter(|((_, err, st), _)| !(*err < FITTED_PX && st != "lost"))
        .map(|(_, l)| l)
        .collect();
    assert!(
        bad.is_empty(),
        "{head}: held-out expressions not fitted within {FITTED_PX} px or lost: {bad:?}"
    );
}

#[test]
fn demo_held_out_expressions_are_all_fitted_procedural_head() {
    let tmp = tempfile::tempdir().expect("temporary folder");
    // data/demo.mk: AAM_ARGS ?= --channels grey for the procedural head.
    let r = held_out(
        tmp.path(),
        &[],
        "320:700",
        &["--channels", "grey"],
        "procedural head",
        &PROCEDURAL_WEIGHTS,
    );
    check("procedural head", &r);
}

#[test]
fn demo_held_out_expressions_are_all_fitted_ict_head() {
    let ict = facecap_core::shared::data_dir().join("ict-facekit");
    if !ict.join("generic_neutral_mesh.obj").is_file() {
        eprintln!(
            "skipped: {} is missing (the ICT-FaceKit head)",
            ict.display()
        );
        return;
    }
    let tmp = tempfile::tempdir().expect("temporary folder");
    let r = held_out(
        tmp.path(),
        &["--head", "ict", "--ict-dir", s(&ict)],
        "300:900",
        &[],
        "ICT head",
        &ICT_WEIGHTS,
    );
    check("ICT head", &r);
}
