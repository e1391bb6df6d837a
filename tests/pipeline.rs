//! End-to-end regression test of the whole pipeline (thesis Figure 6.1) on a reduced
//! synthetic sample, run with the real binaries in a fresh temporary folder:
//!
//! 1. `face-synth`: 3 subjects x 7 expressions and an 8-frame webcam sequence, procedural
//!    head, default seed, no supersampling.
//! 2. `stereo-annotate batch --fill-from-prior`: the 3D error of the stereo training
//!    shapes against face-synth's true `.asf3d` (pixel units: x_rel * 640, y_rel * 480, z).
//! 3. `aam-build` on subjects s00-s01, `aam-track` on the unseen sequence and on the unseen
//!    subject s02: 2D landmark error (px) against the true `.asf`, and the 3D error (mm)
//!    against the `.gt.json` points after a similarity alignment.
//! 4. `puppet-render --pc2` on the tracked sequence: each string vertex's displacement in
//!    the point cache equals the [`Animator`]'s translation of its landmark, and follows
//!    the tracked landmark motion.
//! 5. Golden shapes under `tests/golden/`: a few stereo and tracked shapes must not move
//!    by more than a small tolerance. After an intended change, rewrite them with
//!
//!    ```text
//!    FACECAP_BLESS=1 cargo test -p facecap-e2e
//!    ```
//!
//!    and commit the new files with the change.
//!
//! `FACECAP_E2E_KEEP=1` keeps the temporary folder of a run (its path is printed).
//!
//! The binaries come from the same target folder as this test: run `cargo test --workspace`
//! (which builds them), or `cargo build --workspace --bins` before `cargo test -p facecap-e2e`.

use facecap_core::procrustes::{FitKind, align_points};
use facecap_e2e::{
    EXPRESSIONS, Stats, binary, compare_golden, correlation, pixel_points, read_shape, run_tool,
    truth_points_mm,
};
use facecap_mesh::TriMesh;
use facecap_puppet::animate::{Animator, to_puppet_axes};
use facecap_puppet::strings::Strings;
use nalgebra::{Vector2, Vector3};
use std::path::{Path, PathBuf};
use std::time::Instant;

const SUBJECTS: usize = 3;
const FRAMES: usize = 8;

// Bounds, a little above what the reduced run measures (seed 1; measured values in the
// comments). The pipeline is deterministic, so these only move when a stage changes.

/// Stereo shapes: x and y are the left landmarks themselves (measured 0).
const STEREO_XY_MAX_PX: f64 = 1e-6;
/// Stereo shapes vs the true `.asf3d`: mean and median point distance (measured 2.19, 1.57;
/// before the shape prior, with low-confidence matches used instead: 6.67, 3.11, and 14
/// points over 50 px, the inner eye corners).
const STEREO_MEAN_PX: f64 = 2.6;
const STEREO_MEDIAN_PX: f64 = 1.9;
/// Points more than 20 px off (measured none; the worst is 18.6 px).
const STEREO_GROSS_PX: f64 = 20.0;
const STEREO_GROSS_MAX: usize = 1;
/// Tracking of the webcam sequence (subject s00, trained on): 2D mean / max (measured
/// 0.67 / 2.64 px), similarity-aligned RMS in 3D, mean / max (2.07 / 2.30 mm) and of x, y
/// alone, max (1.45 mm). (With grey textures at full size, the defaults before edge
/// features: 1.24 / 4.75 px, 2.49 / 2.99 mm; before the shape prior: 2.52 / 9.55 px,
/// 18.5 / 29.9 mm, from the wrong depths of the inner eye corners.) The first frame is
/// found by the face detector; the last frame jumps back to the first pose: the fit from
/// frame 6 fails the loss test and the tracker searches the same frame again.
const SEQ_2D_MEAN_PX: f64 = 0.9;
const SEQ_2D_MAX_PX: f64 = 3.5;
const SEQ_3D_MEAN_MM: f64 = 2.5;
const SEQ_3D_MAX_MM: f64 = 2.8;
const SEQ_XY_MAX_MM: f64 = 1.8;
/// Tracking of the unseen subject s02's seven expressions as one sequence (each a jump
/// from the one before; a fit that fails the loss test, or scores well above the track's
/// level, is searched again around the detected face): the median of the per-expression
/// 2D means (measured 2.51 px; all seven at 1.5-3.6 px, mean 2.65; with grey textures at
/// full size 4.70, 3.2-5.5, 4.46; with the grid-search initialiser before the face
/// detector 5.27, 3.1-6.0, 4.88), how many must stay under `S02_GOOD_PX` (measured 7),
/// 3D RMS mean / max (3.28 / 4.03 mm; grey 4.53 / 5.73), x, y RMS max (2.69 mm; grey
/// 3.98).
const S02_2D_MEDIAN_PX: f64 = 3.2;
const S02_GOOD_PX: f64 = 4.5;
const S02_GOOD_MIN: usize = 7;
const S02_3D_MEAN_MM: f64 = 4.0;
const S02_3D_MAX_MM: f64 = 5.0;
const S02_XY_MAX_MM: f64 = 3.5;
/// Puppet: string-vertex displacement vs the animator's translation (f32 cache; measured
/// 5.2e-6), and the pooled correlation of the string-vertex motion with the tracked motion
/// (measured 0.949; per frame 0.24-0.98, the frames with little motion lowest).
const PUPPET_EXACT: f64 = 1e-4;
const PUPPET_MIN_CORRELATION: f64 = 0.9;
/// Golden-file tolerances (pixel units).
const GOLDEN_STEREO_PX: f64 = 0.05;
const GOLDEN_TRACK_PX: f64 = 0.5;

fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

fn shape_files(dir: &Path, prefix: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(prefix) && n.ends_with(ext))
        })
        .collect();
    v.sort();
    v
}

/// Per-point 2D distances (px) between a tracked shape and the true `.asf`.
fn errors_2d(tracked: &Path, truth: &Path) -> Vec<f64> {
    let a = pixel_points(&read_shape(tracked));
    let b = pixel_points(&read_shape(truth));
    assert_eq!(
        a.len(),
        b.len(),
        "{} vs {}",
        tracked.display(),
        truth.display()
    );
    a.iter()
        .zip(&b)
        .map(|(p, q)| (p.xy() - q.xy()).norm())
        .collect()
}

/// RMS (mm) of the tracked shape, similarity-aligned to the true points in mm: in 3D,
/// and of x and y alone (the image-plane part of the shape).
fn rms_3d(tracked: &Path, truth_json: &Path) -> (f64, f64) {
    let a = pixel_points(&read_shape(tracked));
    let b = truth_points_mm(truth_json);
    let fail = |e: facecap_core::procrustes::ProcrustesError| -> String {
        format!("cannot align {} to its truth: {e}", tracked.display())
    };
    let full = align_points(&a, &b, FitKind::Similarity)
        .map_err(fail)
        .unwrap_or_else(|e| panic!("{e}"));
    let a2: Vec<Vector2<f64>> = a.iter().map(|p| p.xy()).collect();
    let b2: Vec<Vector2<f64>> = b.iter().map(|p| p.xy()).collect();
    let flat = align_points(&a2, &b2, FitKind::Similarity)
        .map_err(fail)
        .unwrap_or_else(|e| panic!("{e}"));
    (full.rms, flat.rms)
}

#[test]
fn pipeline_end_to_end() {
    let start = Instant::now();
    let tmp = tempfile::tempdir().expect("temporary folder");
    // FACECAP_E2E_KEEP=1 keeps the folder for inspection (its path is printed).
    let tmp = if std::env::var("FACECAP_E2E_KEEP").is_ok_and(|v| v == "1") {
        let kept = tmp.keep();
        eprintln!("keeping {}", kept.display());
        Err(kept)
    } else {
        Ok(tmp)
    };
    let root: &Path = match &tmp {
        Ok(t) => t.path(),
        Err(p) => p,
    };
    let db = root.join("db");
    let faces = db.join("faces");
    let sequence = db.join("sequence");
    let mut failures: Vec<String> = Vec::new();

    // 1. The synthetic database.
    let subjects = SUBJECTS.to_string();
    let frames = FRAMES.to_string();
    run_tool(
        &binary("face-synth"),
        &[
            "--out",
            s(&db),
            "--subjects",
            &subjects,
            "--sequence",
            &frames,
            "--supersampling",
            "1",
            "-q",
        ],
    );

    // 2. Stereo annotation.
    let shapes = root.join("shapes");
    std::fs::create_dir_all(&shapes).expect("shapes folder");
    let left = format!("{}/*.asf", s(&faces));
    run_tool(
        &binary("stereo-annotate"),
        &[
            "batch",
            "--calib",
            s(&db.join("rig.ini")),
            "--left-landmarks",
            &left,
            "--fill-from-prior",
            "--out",
            s(&shapes),
            "--json",
            s(&shapes.join("report.json")),
            "-q",
        ],
    );
    let mut stereo_err = Vec::new();
    let mut stereo_xy = 0.0f64;
    let mut stereo_count = 0;
    for subject in 0..SUBJECTS {
        for e in EXPRESSIONS {
            let name = format!("s{subject:02}_{e}.asf3d");
            let got = shapes.join(&name);
            assert!(got.is_file(), "stereo-annotate wrote no {}", got.display());
            let a = pixel_points(&read_shape(&got));
            let b = pixel_points(&read_shape(&faces.join(&name)));
            assert_eq!(a.len(), b.len(), "{name}: point count");
            for (p, q) in a.iter().zip(&b) {
                stereo_err.push((p - q).norm());
                stereo_xy = stereo_xy.max((p.xy() - q.xy()).norm());
            }
            stereo_count += 1;
        }
    }
    let st = Stats::of(&stereo_err);
    let median = median(&stereo_err);
    let gross = stereo_err.iter().filter(|&&d| d > STEREO_GROSS_PX).count();
    eprintln!(
        "stereo: {stereo_count} shapes, {} points: x, y max {stereo_xy:.2e} px; 3D error mean \
         {:.3} px, median {median:.3} px, max {:.3} px, {gross} points over {STEREO_GROSS_PX} px",
        st.count, st.mean, st.max
    );
    if !within(stereo_xy, STEREO_XY_MAX_PX) {
        failures.push(format!(
            "stereo: x, y moved from the left landmarks by {stereo_xy:.2e} px (bound {STEREO_XY_MAX_PX})"
        ));
    }
    if !(st.mean <= STEREO_MEAN_PX && median <= STEREO_MEDIAN_PX && gross <= STEREO_GROSS_MAX) {
        failures.push(format!(
            "stereo 3D error: mean {:.3} px, median {median:.3} px, {gross} gross points exceed \
             {STEREO_MEAN_PX}, {STEREO_MEDIAN_PX}, {STEREO_GROSS_MAX}",
            st.mean
        ));
    }

    // 3. Model of s00-s01, tracking of the sequence and of s02.
    let model = root.join("model.amf");
    let mut build_args: Vec<String> = Vec::new();
    for subject in 0..SUBJECTS - 1 {
        build_args.extend(
            shape_files(&shapes, &format!("s{subject:02}_"), ".asf3d")
                .iter()
                .map(|p| s(p).to_string()),
        );
    }
    assert_eq!(build_args.len(), (SUBJECTS - 1) * EXPRESSIONS.len());
    build_args.extend(
        ["--scheme", "facecap-sparse", "-o", s(&model), "-q"]
            .iter()
            .map(|a| a.to_string()),
    );
    let build_refs: Vec<&str> = build_args.iter().map(String::as_str).collect();
    run_tool(&binary("aam-build"), &build_refs);

    let track = root.join("track");
    let seq_glob = format!("{}/*.png", s(&sequence));
    run_tool(
        &binary("aam-track"),
        &[s(&model), "--out", s(&track), &seq_glob, "-q"],
    );
    let mut seq_2d = Vec::new();
    let mut seq_3d = Vec::new();
    let mut seq_xy = Vec::new();
    let mut tracked_frames = Vec::new();
    for f in 0..FRAMES {
        let name = format!("frame_{f:04}");
        let got = track.join(format!("{name}.asf3d"));
        assert!(got.is_file(), "aam-track wrote no {}", got.display());
        seq_2d.extend(errors_2d(&got, &sequence.join(format!("{name}.asf"))));
        let (r3, rxy) = rms_3d(&got, &sequence.join(format!("{name}.gt.json")));
        seq_3d.push(r3);
        seq_xy.push(rxy);
        tracked_frames.push(got);
    }
    let s2 = Stats::of(&seq_2d);
    let s3 = Stats::of(&seq_3d);
    let sxy = Stats::of(&seq_xy);
    eprintln!(
        "sequence: 2D error mean {:.3} px, max {:.3} px; similarity-aligned rms 3D mean {:.3} mm, \
         max {:.3} mm; x, y max {:.3} mm",
        s2.mean, s2.max, s3.mean, s3.max, sxy.max
    );
    if !(s2.mean <= SEQ_2D_MEAN_PX
        && s2.max <= SEQ_2D_MAX_PX
        && s3.mean <= SEQ_3D_MEAN_MM
        && s3.max <= SEQ_3D_MAX_MM
        && sxy.max <= SEQ_XY_MAX_MM)
    {
        failures.push(format!(
            "sequence tracking: 2D mean {:.3} / max {:.3} px, 3D rms mean {:.3} / max {:.3} mm, \
             x, y rms max {:.3} mm exceed {SEQ_2D_MEAN_PX} / {SEQ_2D_MAX_PX} px, \
             {SEQ_3D_MEAN_MM} / {SEQ_3D_MAX_MM} mm, {SEQ_XY_MAX_MM} mm",
            s2.mean, s2.max, s3.mean, s3.max, sxy.max
        ));
    }

    let track_s02 = root.join("track-s02");
    let s02_glob = format!("{}/s02_*.left.png", s(&faces));
    run_tool(
        &binary("aam-track"),
        &[s(&model), "--out", s(&track_s02), &s02_glob, "-q"],
    );
    let mut x_good = 0;
    let mut x_2d = Vec::new();
    let mut x_3d = Vec::new();
    let mut x_xy = Vec::new();
    let mut x_per_expression = Vec::new();
    let mut x_means = Vec::new();
    for e in EXPRESSIONS {
        let got = track_s02.join(format!("s02_{e}.left.asf3d"));
        assert!(got.is_file(), "aam-track wrote no {}", got.display());
        let e2 = errors_2d(&got, &faces.join(format!("s02_{e}.asf")));
        x_per_expression.push(format!("{e} {:.2}", Stats::of(&e2).mean));
        x_means.push(Stats::of(&e2).mean);
        if Stats::of(&e2).mean <= S02_GOOD_PX {
            x_good += 1;
        }
        x_2d.extend(e2);
        let (r3, rxy) = rms_3d(&got, &faces.join(format!("s02_{e}.gt.json")));
        x_3d.push(r3);
        x_xy.push(rxy);
    }
    let x2 = Stats::of(&x_2d);
    let x2_median = self::median(&x_means);
    let x3 = Stats::of(&x_3d);
    let xxy = Stats::of(&x_xy);
    eprintln!(
        "unseen s02: 2D error mean {:.3} px, median of the expressions {x2_median:.3} px (per \
         expression, px: {}); similarity-aligned rms 3D mean {:.3} mm, max {:.3} mm; x, y max \
         {:.3} mm",
        x2.mean,
        x_per_expression.join(", "),
        x3.mean,
        x3.max,
        xxy.max
    );
    if !(x2_median <= S02_2D_MEDIAN_PX
        && x_good >= S02_GOOD_MIN
        && x3.mean <= S02_3D_MEAN_MM
        && x3.max <= S02_3D_MAX_MM
        && xxy.max <= S02_XY_MAX_MM)
    {
        failures.push(format!(
            "s02 tracking: 2D median {x2_median:.3} px, {x_good} expressions under {S02_GOOD_PX} \
             px, 3D rms mean {:.3} / max {:.3} mm, x, y rms max {:.3} mm; bounds \
             {S02_2D_MEDIAN_PX} px, at least {S02_GOOD_MIN}, {S02_3D_MEAN_MM} / {S02_3D_MAX_MM} \
             mm, {S02_XY_MAX_MM} mm",
            x3.mean, x3.max, xxy.max
        ));
    }

    // 4. The puppet driven by the tracked sequence.
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let obj = repo.join("data/puppet/head.obj");
    let strings_file = repo.join("data/puppet/head.strings");
    let pc2 = root.join("puppet.pc2");
    let mut puppet_args: Vec<&str> = vec![
        "--puppet",
        s(&obj),
        "--strings",
        s(&strings_file),
        "--pc2",
        s(&pc2),
    ];
    puppet_args.extend(tracked_frames.iter().map(|p| s(p)));
    run_tool(&binary("puppet-render"), &puppet_args);
    failures.extend(check_puppet(&obj, &strings_file, &pc2, &tracked_frames));

    // 4c. The live path: the sequence played as a camera delivers it (`aam-track
    // --realtime`), its stream piped into puppet-render as it is tracked.
    failures.extend(check_live(
        &model,
        &seq_glob,
        &obj,
        &strings_file,
        &pc2,
        root,
    ));

    // 4b. The head's rotation solved with the ARKit weights (blendshape-solve) from the
    // tracked sequence, against face-synth's true pose, both relative to the first frame.
    failures.extend(check_head_pose(root, &sequence, &tracked_frames));

    // 5. Golden shapes.
    for name in ["s00_neutral", "s01_happiness", "s02_surprise"] {
        let file = format!("{name}.asf3d");
        failures.extend(compare_golden(
            &shapes.join(&file),
            &format!("stereo/{file}"),
            GOLDEN_STEREO_PX,
        ));
    }
    for f in [0, 3, 7] {
        let file = format!("frame_{f:04}.asf3d");
        failures.extend(compare_golden(
            &track.join(&file),
            &format!("track/{file}"),
            GOLDEN_TRACK_PX,
        ));
    }

    eprintln!("pipeline: {:.1} s", start.elapsed().as_secs_f64());
    assert!(
        failures.is_empty(),
        "{} regression(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Step 4: the point cache's string vertices against the animator's translations.
/// Largest error of the solved head roll (degrees) over the tracked sequence; measured
/// 0.19° (the sequence turns the head in the image plane by up to 15°; yaw and pitch stay 0).
const HEAD_ROLL_MAX_DEG: f64 = 1.0;
/// Largest solved yaw or pitch where the truth has none (measured 2.45°).
const HEAD_STILL_MAX_DEG: f64 = 4.0;

/// `blendshape-solve` on the tracked sequence: its head yaw, pitch and roll (relative to
/// the first frame) against face-synth's (skipped without the ICT-FaceKit head, the
/// weights' basis).
fn check_head_pose(root: &Path, sequence: &Path, frames: &[PathBuf]) -> Vec<String> {
    let ict = facecap_core::shared::data_dir().join("ict-facekit");
    if !ict.join("blendshapes.tar.gz").is_file() {
        eprintln!("head pose skipped: {} is missing", ict.display());
        return Vec::new();
    }
    let csv = root.join("take.csv");
    let mut args = vec!["--ict-dir", s(&ict), "--csv", s(&csv), "-q"];
    args.extend(frames.iter().map(|p| s(p)));
    run_tool(&binary("blendshape-solve"), &args);
    let text = std::fs::read_to_string(&csv).expect("take.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).expect("column");
    let (cy, cp, cr) = (col("headYaw"), col("headPitch"), col("headRoll"));
    let pose = |name: &str| -> [f64; 3] {
        let gt: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(sequence.join(format!("{name}.gt.json"))).expect("gt.json"),
        )
        .expect("gt.json parses");
        let p = &gt["item"]["pose"];
        ["yaw_deg", "pitch_deg", "roll_deg"].map(|k| p[k].as_f64().expect("pose angle"))
    };
    let mut first: Option<[f64; 3]> = None;
    let (mut roll_err, mut still) = (0.0f64, 0.0f64);
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let truth = pose(f[0]);
        let t0 = *first.get_or_insert(truth);
        let got = [cy, cp, cr].map(|c| f[c].parse::<f64>().expect("angle"));
        roll_err = roll_err.max((got[2] - (truth[2] - t0[2])).abs());
        if truth[0] == t0[0] && truth[1] == t0[1] {
            still = still.max(got[0].abs()).max(got[1].abs());
        }
    }
    eprintln!(
        "head pose from the tracked sequence: roll within {roll_err:.2}°, yaw and pitch at most {still:.2}°"
    );
    let mut out = Vec::new();
    if roll_err > HEAD_ROLL_MAX_DEG || still > HEAD_STILL_MAX_DEG {
        out.push(format!(
            "head pose: roll off by {roll_err:.2}° (bound {HEAD_ROLL_MAX_DEG}), still yaw/pitch {still:.2}° (bound {HEAD_STILL_MAX_DEG})"
        ));
    }
    out
}

/// `aam-track --realtime --stdout | puppet-render --stdin`: every frame comes through
/// the pipe as it is tracked, in real time (10 frames a second: at least 0.7 s for the 8),
/// and, where none was skipped, the live take poses the puppet as the batch take from the
/// files does (the stream's coordinates are rounded to its decimals: within 0.01 mm).
fn check_live(
    model: &Path,
    seq_glob: &str,
    obj: &Path,
    strings_file: &Path,
    batch_pc2: &Path,
    root: &Path,
) -> Vec<String> {
    use std::process::Stdio;
    let mut failures = Vec::new();
    let live_pc2 = root.join("live.pc2");
    let live_track = root.join("live-track");
    let start = std::time::Instant::now();
    let mut tracker = std::process::Command::new(binary("aam-track"))
        .args([s(model), "--out", s(&live_track), seq_glob])
        .args(["--realtime", "--fps", "10", "--stdout", "-q"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("aam-track starts");
    let stream = tracker.stdout.take().expect("a pipe");
    let puppet = std::process::Command::new(binary("puppet-render"))
        .args(["--puppet", s(obj), "--strings", s(strings_file), "--stdin"])
        .args(["--pc2", s(&live_pc2)])
        .stdin(Stdio::from(stream))
        .output()
        .expect("puppet-render runs");
    let tracked = tracker.wait_with_output().expect("aam-track ends");
    let elapsed = start.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&tracked.stderr);
    assert!(tracked.status.success(), "aam-track --realtime: {err}");
    assert!(
        puppet.status.success(),
        "puppet-render --stdin: {}",
        String::from_utf8_lossy(&puppet.stderr)
    );
    eprintln!("live: {FRAMES} frames through the pipe in {elapsed:.2} s");
    if elapsed < 0.69 {
        failures.push(format!(
            "live: {FRAMES} frames at 10 a second took only {elapsed:.2} s"
        ));
    }
    let live = facecap_puppet::pc2::read_pc2(&live_pc2)
        .unwrap_or_else(|e| panic!("{}: {e}", live_pc2.display()));
    let batch = facecap_puppet::pc2::read_pc2(batch_pc2)
        .unwrap_or_else(|e| panic!("{}: {e}", batch_pc2.display()));
    if live.frames.len() == batch.frames.len() {
        let worst = live
            .frames
            .iter()
            .zip(&batch.frames)
            .flat_map(|(a, b)| a.iter().zip(b))
            .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0f32, f32::max))
            .fold(0.0f32, f32::max);
        eprintln!("live: posed as the batch take within {worst:.5} mm");
        if worst > 0.01 {
            failures.push(format!("live take off the batch take by {worst} mm"));
        }
    } else {
        // Frames were skipped (a loaded machine): each one said so.
        eprintln!(
            "live: {} of {FRAMES} frames (the rest skipped: {err})",
            live.frames.len()
        );
        if !err.contains("skipped in real time") {
            failures.push(format!("live: frames missing without a word: {err}"));
        }
    }
    failures.extend(check_live_window(model, seq_glob, obj, strings_file, root));
    failures
}

/// `facecap-live`: the sequence through the one-process pipeline (frames in real time,
/// tracked on a thread, the puppet posed and drawn in the window) under Xvfb, closing
/// after the take: every frame tracked is shown or counted as not shown, with its latency.
fn check_live_window(
    model: &Path,
    seq_glob: &str,
    obj: &Path,
    strings_file: &Path,
    root: &Path,
) -> Vec<String> {
    let on_path = |name: &str| {
        std::env::var_os("PATH").and_then(|p| {
            std::env::split_paths(&p)
                .map(|d| d.join(name))
                .find(|f| f.is_file())
        })
    };
    let Some(xvfb_run) = on_path("xvfb-run") else {
        eprintln!("live window: skipped (no xvfb-run: apt-get install xvfb)");
        return Vec::new();
    };
    let runtime = root.join("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    let mut child = std::process::Command::new(xvfb_run)
        .args(["-a", "-s", "-screen 0 1400x800x24"])
        .arg(binary("facecap-live"))
        .args([
            s(model),
            "--puppet",
            s(obj),
            "--strings",
            s(strings_file),
            seq_glob,
        ])
        .args(["--fps", "10", "--exit-after-frames", &FRAMES.to_string()])
        .env("XDG_RUNTIME_DIR", &runtime)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("xvfb-run starts");
    let start = std::time::Instant::now();
    while child.try_wait().ok().flatten().is_none() {
        if start.elapsed().as_secs() > 180 {
            let _ = child.kill();
            return vec!["live window: still open after 180 s".to_string()];
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let out = child.wait_with_output().expect("facecap-live ends");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    if stderr.contains("cannot open the window") {
        eprintln!("live window: skipped ({stderr})");
        return Vec::new();
    }
    eprintln!("live window: {}", stdout.trim());
    if !out.status.success() {
        return vec![format!("facecap-live failed: {stderr}")];
    }
    let number_before = |text: &str, what: &str| -> Option<f64> {
        let i = text.find(what)?;
        text[..i].split_whitespace().last()?.parse().ok()
    };
    let shown = number_before(&stdout, " frames shown").unwrap_or(-1.0);
    let not_shown = number_before(&stdout, " tracked frames not shown").unwrap_or(-1.0);
    let latency = stdout
        .split("mean ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or(f64::NAN);
    let mut failures = Vec::new();
    if shown < 1.0 || shown + not_shown != FRAMES as f64 {
        failures.push(format!(
            "live window: {shown} shown + {not_shown} not shown of {FRAMES}: {stdout}"
        ));
    }
    if !(latency.is_finite() && latency > 0.0) {
        failures.push(format!("live window: no latency in {stdout}"));
    }
    failures
}

fn check_puppet(obj: &Path, strings_file: &Path, pc2: &Path, frames: &[PathBuf]) -> Vec<String> {
    let mut failures = Vec::new();
    let mesh = TriMesh::load_obj(obj).unwrap_or_else(|e| panic!("{}: {e}", obj.display()));
    let strings =
        Strings::read(strings_file).unwrap_or_else(|e| panic!("{}: {e}", strings_file.display()));
    let l_base = strings
        .l_base(&mesh)
        .unwrap_or_else(|e| panic!("{}: {e}", strings_file.display()));
    let cache =
        facecap_puppet::pc2::read_pc2(pc2).unwrap_or_else(|e| panic!("{}: {e}", pc2.display()));
    assert_eq!(
        cache.frames.len(),
        frames.len(),
        "{}: frame count",
        pc2.display()
    );
    assert_eq!(
        cache.vertex_count,
        mesh.vertex_count(),
        "{}: vertex count",
        pc2.display()
    );

    let (w, h) = (facecap_e2e::IMAGE_WIDTH, facecap_e2e::IMAGE_HEIGHT);
    let shapes: Vec<_> = frames
        .iter()
        .map(|p| to_puppet_axes(&read_shape(p), w, h))
        .collect();
    let animator = Animator::new(&l_base, &shapes[0]).expect("animator on the first frame");
    let size = l_base
        .iter()
        .map(|p| (p - l_base[0]).norm())
        .fold(0.0, f64::max);
    let mut worst = 0.0f64;
    let mut largest = 0.0f64;
    let mut correlations = Vec::new();
    let mut pooled_pup = Vec::new();
    let mut pooled_trk = Vec::new();
    for (f, shape) in shapes.iter().enumerate() {
        let t = animator.translations(shape).expect("translations");
        // Independent view of the motion: the tracked frame similarity-aligned to the
        // tracked base frame (not to the puppet), its displacement from the base.
        let a = align_points(&shape.points, &shapes[0].points, FitKind::Similarity)
            .expect("frame-to-base alignment");
        let mut pup = Vec::new();
        let mut trk = Vec::new();
        for (l, &v) in strings.vertices.iter().enumerate() {
            let p = cache.frames[f][v as usize];
            let q = cache.frames[0][v as usize];
            let d = Vector3::new(
                f64::from(p[0] - q[0]),
                f64::from(p[1] - q[1]),
                f64::from(p[2] - q[2]),
            );
            let err = (d - t[l]).norm();
            worst = worst.max(err);
            largest = largest.max(d.norm());
            let m = a.transform.apply_point(&shape.points[l]) - shapes[0].points[l];
            pup.extend([d.x, d.y]);
            trk.extend([m.x, m.y]);
        }
        if f > 0 {
            pooled_pup.extend(&pup);
            pooled_trk.extend(&trk);
            correlations.push(correlation(&pup, &trk));
        }
    }
    let pooled = correlation(&pooled_pup, &pooled_trk);
    let per_frame: Vec<String> = correlations.iter().map(|c| format!("{c:.2}")).collect();
    eprintln!(
        "puppet: string vertices vs animator translations max {worst:.2e}; largest displacement \
         {largest:.3} (landmark span {size:.1}); correlation with the tracked motion {pooled:.3} \
         (frames 1..: {})",
        per_frame.join(" ")
    );
    if !within(worst, PUPPET_EXACT) {
        failures.push(format!(
            "puppet: a string vertex is {worst:.2e} away from its animator translation (bound \
             {PUPPET_EXACT})"
        ));
    }
    if !within(1e-2 * size, largest) {
        failures.push(format!(
            "puppet: the string vertices hardly move (largest displacement {largest:.2e})"
        ));
    }
    if !within(PUPPET_MIN_CORRELATION, pooled) {
        failures.push(format!(
            "puppet: string-vertex motion correlates only {pooled:.3} with the tracked motion \
             (bound {PUPPET_MIN_CORRELATION})"
        ));
    }
    failures
}

/// `value <= bound`, false when either is NaN (a NaN measurement fails its bound).
fn within(value: f64, bound: f64) -> bool {
    value <= bound
}

/// The median of a list (NaN for an empty one).
fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}
