//! Faces on any background: a face-synth model (5 subjects, all expressions, heads turned
//! up to ±15°), and face-synth frames of the same people in new scenes (new poses,
//! expressions, light) over procedural clutter, at face widths from 40 to 600 pixels
//! (`face-synth --clutter-sizes`). Each frame is tracked on its own (`aam-track
//! --independent`: the face detector, a small grid around each box, views at the
//! model's face size, the loss test). A frame counts as found and fitted when it is
//! not reported lost and its mean landmark distance to the truth is under 0.05 of the
//! truth's eye-corner distance.
//!
//! The suite runs a reduced set (4 frames a size). `FACECAP_CLUTTER_FRAMES=20` runs
//! the set BENCHMARKS.md reports (and prints the table).

use facecap_core::scheme::Scheme;
use facecap_e2e::{binary, read_shape, run_tool, track_independent};
use std::collections::BTreeMap;
use std::path::Path;

const SIZES: &str = "40,80,160,320,600";
/// Bounds at or a little under what the reduced run measures (seed 1): found and fitted
/// in all (measured 17 of 20), at every size (measured at least 2 of 4: the 320-pixel
/// faces, whose misses are fits 0.051 and 0.056 off), and no frame kept that is more
/// than 0.15 off (measured: the worst kept frame 0.071, at 40 pixels). The issue's
/// target, 99% at every size, is not met (BENCHMARKS.md has the full set).
const ALL_MIN: f64 = 0.8;
const SIZE_MIN: f64 = 0.5;
const KEPT_WORST: f64 = 0.15;

fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

/// The mean landmark distance of the fit `fit` to the truth `truth` (both shape files of a
/// `width` x `height` frame) over the truth's eye-corner distance.
fn normalised_error(truth: &Path, fit: &Path, width: u32, height: u32) -> f64 {
    let scheme = Scheme::builtin("facecap-sparse").expect("built-in scheme");
    let px = |p: &Path| {
        read_shape(p)
            .to_pixels(width, height)
            .expect("relative shape")
            .xy()
    };
    let (truth, fit) = (px(truth), px(fit));
    let iod = scheme.normalisation_distance(&truth).expect("eye corners");
    fit.points
        .iter()
        .zip(&truth.points)
        .map(|(a, b)| (a - b).norm())
        .sum::<f64>()
        / truth.len() as f64
        / iod
}

/// A face-synth database of `subjects` people with `frames` clutter frames a face size
/// (of the same people), and a model built from its faces at the defaults.
fn clutter_set_and_model(
    root: &Path,
    subjects: usize,
    extra: &[&str],
    sizes: &str,
    frames: usize,
) -> (std::path::PathBuf, std::path::PathBuf) {
    let db = root.join("db");
    let (n, f) = (subjects.to_string(), frames.to_string());
    let people = format!("0:{subjects}");
    let mut args = vec!["--out", s(&db), "--subjects", &n, "--supersampling", "1"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&[
        "--clutter-sizes",
        sizes,
        "--clutter-frames",
        &f,
        "--clutter-subjects",
        &people,
        "-q",
    ]);
    run_tool(&binary("face-synth"), &args);
    let model = root.join("model.amf");
    let shapes = format!("{}/*.asf3d", s(&db.join("faces")));
    run_tool(
        &binary("aam-build"),
        &[&shapes, "--scheme", "facecap-sparse", "-o", s(&model), "-q"],
    );
    (db, model)
}

/// Frames without a face (face-synth's `--clutter-empty` backgrounds, and a grey wall
/// with noise and a flat dark rectangle, whose grid fit scores better than the right fits of
/// unseen faces do) are all reported lost, `no-face`: the detector sees this model's
/// faces (it found 34 of its 35 training faces), so a fit that only the grid search found
/// where the detector saw nothing is not taken as a face.
fn no_face_is_kept_in_empty_scenes(empty: &Path, model: &Path, root: &Path) {
    let mut rng = facecap_core::rng::Rng::new(5);
    let wall = image::GrayImage::from_fn(640, 480, |x, y| {
        let v = if (160..=300).contains(&x) && (100..=260).contains(&y) {
            50.0
        } else {
            90.0 + 60.0 * x as f64 / 640.0 + 8.0 * rng.normal()
        };
        image::Luma([v.clamp(0.0, 255.0) as u8])
    });
    wall.save(empty.join("rectangle.png")).expect("wall frame");
    let track = root.join("track-empty");
    track_independent(model, s(empty), &track);
    let summary = std::fs::read_to_string(track.join("summary.csv")).expect("summary.csv");
    let rows: Vec<Vec<&str>> = summary
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    eprintln!("{summary}");
    assert_eq!(rows.len(), 7, "{summary}");
    for r in &rows {
        assert_eq!((r[3], r[8]), ("lost", "no-face"), "{summary}");
    }
    // The rectangle's grid fit passes the score limit such a fit is held to: the score
    // alone would have kept it (measured 1.28 against 1.91 with the models before).
    let rect = rows
        .iter()
        .find(|r| r[0] == "rectangle")
        .expect("rectangle row");
    let (score, limit): (f64, f64) = (
        rect[5].parse().expect("score"),
        rect[6].parse().expect("limit"),
    );
    assert!(score < limit, "{summary}");
}

#[test]
fn faces_over_clutter_are_found_and_fitted_at_every_size() {
    let frames: usize = std::env::var("FACECAP_CLUTTER_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4);
    let tmp = tempfile::tempdir().expect("temporary folder");
    let root = tmp.path();
    let (db, model) = clutter_set_and_model(
        root,
        5,
        &["--pose-spread", "2.5", "--clutter-empty", "6"],
        SIZES,
        frames,
    );
    no_face_is_kept_in_empty_scenes(&db.join("clutter-empty"), &model, root);
    let clutter = db.join("clutter");
    let track = root.join("track");
    track_independent(&model, s(&clutter), &track);
    let summary = std::fs::read_to_string(track.join("summary.csv")).expect("summary.csv");
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(clutter.join("clutter.json")).expect("clutter.json"),
    )
    .expect("clutter.json is JSON");
    // Per face width: (frames, found and fitted, lost, kept but off), and the worst kept.
    let mut by: BTreeMap<u32, [usize; 4]> = BTreeMap::new();
    let mut worst_kept = 0.0f64;
    let mut all = [0usize; 2];
    for f in manifest["frames"].as_array().expect("frames") {
        let name = f["name"].as_str().expect("name");
        let (w, h) = (
            f["width"].as_f64().expect("width"),
            f["height"].as_f64().expect("height"),
        );
        let err = normalised_error(
            &clutter.join(format!("{name}.asf")),
            &track.join(format!("{name}.asf3d")),
            w as u32,
            h as u32,
        );
        let status = summary
            .lines()
            .find(|l| l.starts_with(&format!("{name},")))
            .and_then(|l| l.split(',').nth(3))
            .expect("summary line");
        let lost = status == "lost";
        let good = !lost && err < 0.05;
        let e = by
            .entry(f["face_width"].as_f64().expect("size") as u32)
            .or_default();
        e[0] += 1;
        e[1] += usize::from(good);
        e[2] += usize::from(lost);
        e[3] += usize::from(!lost && !good);
        if !lost {
            worst_kept = worst_kept.max(err);
        }
        all[0] += 1;
        all[1] += usize::from(good);
    }
    eprintln!("| face width (px) | frames | found and fitted | lost | kept but off |");
    eprintln!("|---|---|---|---|---|");
    for (w, [n, g, l, off]) in &by {
        eprintln!(
            "| {w} | {n} | {g} ({:.0}%) | {l} | {off} |",
            100.0 * *g as f64 / *n as f64
        );
    }
    eprintln!(
        "all: {} of {} found and fitted; worst kept frame {worst_kept:.3} of the eye distance",
        all[1], all[0]
    );
    assert!(
        all[1] as f64 >= ALL_MIN * all[0] as f64,
        "{} of {} frames found and fitted (bound {ALL_MIN})",
        all[1],
        all[0]
    );
    for (w, [n, g, _, _]) in &by {
        assert!(
            *g as f64 >= SIZE_MIN * *n as f64,
            "face width {w}: {g} of {n} found and fitted (bound {SIZE_MIN})"
        );
    }
    assert!(
        worst_kept < KEPT_WORST,
        "a kept frame is {worst_kept:.3} of the eye distance off (bound {KEPT_WORST})"
    );
}

/// A face that leaves and comes back elsewhere: the frames without it are lost and say
/// why (`no-face`), and it is found again in the very frame it returns in (a lost track
/// searches every frame with the detector).
#[test]
fn a_face_that_leaves_is_found_again_where_it_returns() {
    let tmp = tempfile::tempdir().expect("temporary folder");
    let root = tmp.path();
    let (db, model) = clutter_set_and_model(root, 3, &[], "160", 2);
    // The sequence: face A twice, three frames of a bare wall, face B (elsewhere) twice.
    let seq = root.join("seq");
    std::fs::create_dir_all(&seq).expect("sequence folder");
    let clutter = db.join("clutter");
    let wall = image::GrayImage::from_fn(640, 480, |x, y| {
        image::Luma([(90 + (x / 40 + y / 30) % 7 * 12) as u8])
    });
    for (i, src) in ["w160_000", "w160_000", "", "", "", "w160_001", "w160_001"]
        .iter()
        .enumerate()
    {
        let dst = seq.join(format!("f{i}.png"));
        if src.is_empty() {
            wall.save(&dst).expect("wall frame");
        } else {
            std::fs::copy(clutter.join(format!("{src}.png")), &dst).expect("copy frame");
        }
    }
    let track = root.join("track");
    run_tool(
        &binary("aam-track"),
        &[s(&model), "--out", s(&track), s(&seq), "-q"],
    );
    let summary = std::fs::read_to_string(track.join("summary.csv")).expect("summary.csv");
    let rows: Vec<Vec<String>> = summary
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let status = |i: usize| rows[i][3].as_str();
    let source = |i: usize| rows[i][7].as_str();
    let why = |i: usize| rows[i][8].as_str();
    for i in [0, 1, 5, 6] {
        assert_ne!(status(i), "lost", "frame {i}: {:?}", rows[i]);
    }
    for i in [2, 3, 4] {
        assert_eq!(
            (status(i), why(i)),
            ("lost", "no-face"),
            "frame {i}: {:?}",
            rows[i]
        );
    }
    assert_eq!(
        source(5),
        "detected",
        "the return frame is found by the detector: {:?}",
        rows[5]
    );
    assert_eq!(source(6), "tracked", "{:?}", rows[6]);
    // And in the right place: within 0.05 of the eye distance of face B's truth.
    for i in [5, 6] {
        let err = normalised_error(
            &clutter.join("w160_001.asf"),
            &track.join(format!("f{i}.asf3d")),
            640,
            480,
        );
        assert!(err < 0.05, "frame {i}: {err:.3} of the eye distance off");
    }
}

/// A 600-pixel face (a squinting disgust face of the clutter set, frame `w600_010`) that
/// the detector's usual pass misses at full size: the second pass while searching, with
/// its finer pyramid over every face size, finds it, and it is fitted (before, the grid
/// search failed on it and the frame was lost as `no-face`).
#[test]
fn a_large_face_the_first_detection_pass_misses_is_found_by_the_second() {
    let tmp = tempfile::tempdir().expect("temporary folder");
    let root = tmp.path();
    let (db, model) = clutter_set_and_model(root, 5, &["--pose-spread", "2.5"], "600", 11);
    let one = root.join("one");
    std::fs::create_dir_all(&one).expect("frame folder");
    let clutter = db.join("clutter");
    std::fs::copy(clutter.join("w600_010.png"), one.join("w600_010.png")).expect("copy frame");
    let track = root.join("track");
    track_independent(&model, s(&one), &track);
    let summary = std::fs::read_to_string(track.join("summary.csv")).expect("summary.csv");
    let row: Vec<&str> = summary
        .lines()
        .nth(1)
        .expect("one frame")
        .split(',')
        .collect();
    assert_eq!((row[3], row[7]), ("converged", "detected"), "{row:?}");
    let err = normalised_error(
        &clutter.join("w600_010.asf"),
        &track.join("w600_010.asf3d"),
        1280,
        960,
    );
    assert!(err < 0.05, "{err:.3} of the eye distance off");
}
