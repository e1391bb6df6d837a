//! The "must show" figures on facecap-synth's database, with its ground truth:
//! mean 3D landmark error and the fraction of landmarks matched within 0.5 px of the true
//! disparity, for the rectified and the unrectified rig; and the thesis's precision test
//! (section 12.2) on the chessboard corner target.

mod common;

use common::{generate_faces, landmark_errors, load_face};
use facecap_camera::read_calibration;
use facecap_core::fsutil::files_with_extension;
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_synth::database::{DatabaseConfig, FaceTruthFile, generate};
use facecap_synth::expression::Expression;
use facecap_synth::rig::RigKind;
use nalgebra::{Vector2, Vector3};

struct Figures {
    points: usize,
    matched: usize,
    within_half_px: f64,
    mean_disparity_error: f64,
    mean_3d_error_mm: f64,
    median_3d_error_mm: f64,
}

fn face_figures(rig_kind: RigKind) -> Figures {
    let dir = tempfile::tempdir().unwrap();
    generate_faces(dir.path(), rig_kind);
    let calib = read_calibration(&dir.path().join("rig.ini")).unwrap();
    let ann =
        StereoAnnotator::new(calib.rig, None, AnnotateOptions::for_depths(300.0, 900.0)).unwrap();
    let rect = ann.rectification;
    let faces = dir.path().join("faces");
    let names = files_with_extension(&faces, "asf").unwrap();
    assert!(!names.is_empty());
    // Every landmark both cameras see, and the errors of those matched.
    let seen: Vec<Option<(f64, f64)>> = names
        .iter()
        .flat_map(|asf| {
            let face = load_face(&faces, asf);
            let res = ann.annotate(&face.left, &face.right, &face.shape.points);
            landmark_errors(&rect, &face.truth, &res)
        })
        .map(|(_, errors)| errors)
        .collect();
    let (derr, mut errs): (Vec<f64>, Vec<f64>) = seen.iter().flatten().copied().unzip();
    let points = seen.len();
    let within = derr.iter().filter(|&&e| e < 0.5).count();
    errs.sort_by(f64::total_cmp);
    Figures {
        points,
        matched: derr.len(),
        within_half_px: within as f64 / points as f64,
        mean_disparity_error: derr.iter().sum::<f64>() / derr.len() as f64,
        mean_3d_error_mm: errs.iter().sum::<f64>() / errs.len() as f64,
        median_3d_error_mm: errs[errs.len() / 2],
    }
}

#[test]
fn faces_rectified_and_unrectified_rig() {
    for kind in [RigKind::Rectified, RigKind::Unrectified] {
        let f = face_figures(kind);
        eprintln!(
            "{kind:?} rig: {} visible landmarks, {} matched (accepted), {:.3} within 0.5 px of the true disparity, \
             mean |d error| {:.3} px, 3D error mean {:.3} mm, median {:.3} mm",
            f.points,
            f.matched,
            f.within_half_px,
            f.mean_disparity_error,
            f.mean_3d_error_mm,
            f.median_3d_error_mm
        );
        assert!(f.points > 400);
        // Bounds a little beyond the figures measured when this test was written
        // (rectified: 0.746 within 0.5 px, 3D mean 2.69 mm, median 0.65 mm; unrectified:
        // 0.724, 2.50 mm, 0.74 mm; 2 subjects x 7 expressions, 36 landmarks).
        let (within, mean, median) = match kind {
            RigKind::Rectified => (0.70, 3.0, 0.8),
            RigKind::Unrectified => (0.68, 2.9, 0.9),
        };
        assert!(
            f.within_half_px > within,
            "{kind:?}: {} within 0.5 px",
            f.within_half_px
        );
        assert!(
            f.mean_3d_error_mm < mean,
            "{kind:?}: mean 3D error {} mm",
            f.mean_3d_error_mm
        );
        assert!(
            f.median_3d_error_mm < median,
            "{kind:?}: median 3D error {} mm",
            f.median_3d_error_mm
        );
        assert!(
            f.matched as f64 > 0.95 * f.points as f64,
            "{kind:?}: {} of {} accepted",
            f.matched,
            f.points
        );
    }
}

/// Saddle points (X-junctions) of a grey image: the most negative determinants of the
/// Hessian of the Gaussian-smoothed image (sigma 1.5 px), non-maximum suppressed over 9 px,
/// stronger than a third of the strongest; integer positions.
fn saddle_points(img: &[f32], w: usize, h: usize) -> Vec<Vector2<f64>> {
    let k: Vec<f32> = (-4i32..=4)
        .map(|i| (-(i * i) as f32 / (2.0 * 1.5 * 1.5)).exp())
        .collect();
    let ks: f32 = k.iter().sum();
    let blur = |src: &[f32], horizontal: bool| -> Vec<f32> {
        let mut out = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (t, &kv) in k.iter().enumerate() {
                    let o = t as i64 - 4;
                    let (xx, yy) = if horizontal {
                        ((x as i64 + o).clamp(0, w as i64 - 1), y as i64)
                    } else {
                        (x as i64, (y as i64 + o).clamp(0, h as i64 - 1))
                    };
                    acc += kv * src[yy as usize * w + xx as usize];
                }
                out[y * w + x] = acc / ks;
            }
        }
        out
    };
    let g = blur(&blur(img, true), false);
    let at = |x: usize, y: usize| g[y * w + x];
    let mut det = vec![0f32; w * h];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let ixx = at(x + 1, y) - 2.0 * at(x, y) + at(x - 1, y);
            let iyy = at(x, y + 1) - 2.0 * at(x, y) + at(x, y - 1);
            let ixy =
                0.25 * (at(x + 1, y + 1) - at(x - 1, y + 1) - at(x + 1, y - 1) + at(x - 1, y - 1));
            det[y * w + x] = ixx * iyy - ixy * ixy;
        }
    }
    let min = det.iter().copied().fold(0f32, f32::min);
    let r = 4i64;
    let mut out = Vec::new();
    for y in 8..h - 8 {
        for x in 8..w - 8 {
            let v = det[y * w + x];
            if v > min / 3.0 {
                continue;
            }
            let mut is_min = true;
            'n: for dy in -r..=r {
                for dx in -r..=r {
                    let u = det[(y as i64 + dy) as usize * w + (x as i64 + dx) as usize];
                    if u < v || (u == v && (dy, dx) < (0, 0)) {
                        is_min = false;
                        break 'n;
                    }
                }
            }
            if is_min {
                out.push(Vector2::new(x as f64, y as f64));
            }
        }
    }
    out
}

/// Thesis section 12.2: the 48 inner corners of the corner target, located automatically in
/// the left image (saddle detector + point-symmetry refinement), matched along the rectified
/// rows, reprojected through Q, aligned to the true corner model by a rigid Procrustes fit:
/// the mean error per corner (mm). The thesis reported 1.22 mm with manual clicking.
fn corner_target_error(rig_kind: RigKind) -> (f64, f64, f64) {
    use facecap_core::procrustes::{FitKind, align_points};
    use facecap_synth::chessboard::{
        corner_pixels, corner_target_scene, refine_corner_symmetric, render_board,
    };
    use facecap_synth::scene::stereo_views;
    let rig = rig_kind.rig();
    let scene = corner_target_scene("corner");
    let views = stereo_views(&rig);
    let frames: Vec<_> = views.iter().map(|v| render_board(&scene, v, 2)).collect();
    let (w, h) = (640usize, 480usize);
    let grey: Vec<Vec<f32>> = frames
        .iter()
        .map(|f| f.to_gray8().into_iter().map(f32::from).collect())
        .collect();
    // Automatic location in the left image.
    let cands = saddle_points(&grey[0], w, h);
    let truth_px = corner_pixels(&scene, &views[0]);
    let mut left = Vec::new();
    let mut loc_err = 0.0;
    for t in &truth_px {
        let t = Vector2::new(t[0], t[1]);
        // Identification only: the candidate nearest each true corner.
        let c = cands
            .iter()
            .min_by(|a, b| (*a - t).norm().total_cmp(&(*b - t).norm()))
            .copied()
            .expect("candidates");
        assert!(
            (c - t).norm() < 3.0,
            "corner at {t} not detected (nearest candidate {c})"
        );
        let q = refine_corner_symmetric(&grey[0], w, h, c, 5, 50).expect("refined");
        loc_err += (q - t).norm();
        left.push(q);
    }
    assert_eq!(left.len(), 48);
    let to_img =
        |g: &Vec<f32>| facecap_core::imageops::ImageF32::from_vec(w, h, g.clone()).unwrap();
    let (l, r) = (to_img(&grey[0]), to_img(&grey[1]));
    let ann = StereoAnnotator::new(rig, None, AnnotateOptions::for_depths(300.0, 600.0)).unwrap();
    let res = ann.annotate(&l, &r, &left);
    let mut pts = Vec::new();
    let mut derr = 0.0;
    for (p, x) in res.points.iter().zip(&scene.corners_mm) {
        assert!(p.is_usable(), "corner not matched: {:?}", p.matched);
        let rect = &ann.rectification;
        let (_, d) = rect.project(&(rect.r1 * Vector3::from(*x))).unwrap();
        derr += (p.matched.disparity - d).abs();
        pts.push(p.point_mm.unwrap());
    }
    let model: Vec<Vector3<f64>> = scene.corners_mm.iter().map(|c| Vector3::from(*c)).collect();
    let a = align_points(&pts, &model, FitKind::Rigid).unwrap();
    let mean = pts
        .iter()
        .zip(&model)
        .map(|(p, m)| (a.transform.apply_point(p) - m).norm())
        .sum::<f64>()
        / 48.0;
    (mean, loc_err / 48.0, derr / 48.0)
}

#[test]
fn thesis_precision_test_on_the_corner_target() {
    for kind in [RigKind::Rectified, RigKind::Unrectified] {
        let (mean, loc, d) = corner_target_error(kind);
        eprintln!(
            "corner target, {kind:?} rig: mean error per corner {mean:.3} mm after rigid alignment \
             (left location error {loc:.3} px, disparity error {d:.3} px); the thesis had 1.22 mm"
        );
        // The issue asks for under 0.5 mm; measured 0.114 (rectified) and 0.126 mm.
        assert!(mean < 0.2, "{kind:?}: {mean} mm");
    }
}

/// 3D errors (mm) of every landmark of a batch's reports against the truth, and the
/// number of pairs that succeeded.
fn batch_errors(
    reports: &[facecap_stereo::batch::PairReport],
    rect: &facecap_camera::Rectification,
) -> (Vec<f64>, usize) {
    let mut errs = Vec::new();
    for r in reports.iter().filter(|r| r.ok()) {
        let truth: FaceTruthFile = serde_json::from_str(
            &std::fs::read_to_string(r.landmarks.with_extension("gt.json")).unwrap(),
        )
        .unwrap();
        for (i, p) in r.points.iter().enumerate() {
            let x = Vector3::from(truth.landmarks.points_mm[i]);
            let got = Vector3::from(p.xyz_mm.expect("a written pair has every point"));
            errs.push((rect.r1.transpose() * got - x).norm());
        }
    }
    let ok = reports.iter().filter(|r| r.ok()).count();
    (errs, ok)
}

#[test]
fn shape_prior_mends_failed_and_wrong_landmarks() {
    use facecap_capture::NamingRule;
    use facecap_stereo::batch::{complete_from_prior, run_pair};
    let dir = tempfile::tempdir().unwrap();
    let config = DatabaseConfig {
        subjects: 3,
        expressions: Expression::ALL.to_vec(),
        supersampling: 2,
        ..DatabaseConfig::default()
    };
    generate(&config, dir.path(), &|_, _, _| {}).unwrap();
    let calib = read_calibration(&dir.path().join("rig.ini")).unwrap();
    let faces = dir.path().join("faces");
    let names = files_with_extension(&faces, "asf").unwrap();
    let rules = NamingRule::defaults();
    let run = |opts: AnnotateOptions| {
        let ann = StereoAnnotator::new(calib.rig, None, opts).unwrap();
        let reports: Vec<_> = names
            .iter()
            .map(|f| run_pair(&ann, f, &rules, None, false))
            .collect();
        (ann, reports)
    };
    // Without the prior, low-confidence landmarks used (as the demo did before).
    let mut low = AnnotateOptions::for_depths(300.0, 900.0);
    low.use_low_confidence = true;
    let (ann, low_reports) = run(low);
    let (low_errs, low_ok) = batch_errors(&low_reports, &ann.rectification);
    // Strict matching, then the prior.
    let (ann, mut reports) = run(AnnotateOptions::for_depths(300.0, 900.0));
    let strict_ok = reports.iter().filter(|r| r.ok()).count();
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    let summary = complete_from_prior(&ann, &mut reports, Some(&out), true, 25.0).unwrap();
    let (errs, ok) = batch_errors(&reports, &ann.rectification);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "{} pairs: strict {strict_ok} written; low confidence used: {low_ok} written, 3D mean {:.2} max {:.1} mm; \
         shape prior ({} complete pairs, {} filled, {} dropped): {ok} written, 3D mean {:.2} max {:.1} mm",
        names.len(),
        mean(&low_errs),
        max(&low_errs),
        summary.prior_shapes,
        summary.filled,
        summary.dropped,
        mean(&errs),
        max(&errs)
    );
    // Measured (3 subjects x 7 expressions, 36 landmarks): strictly, 6 of 21 pairs
    // written; low-confidence matches used, 21 written, 3D mean 3.48 mm, worst 424 mm; with
    // the prior, 21 written, 3D mean 1.56 mm, worst 12.8 mm.
    assert_eq!(ok, names.len(), "every pair is completed");
    assert_eq!(summary.completed, names.len());
    assert!(
        mean(&errs) < mean(&low_errs),
        "the prior lowers the mean 3D error"
    );
    assert!(
        max(&errs) < 0.5 * max(&low_errs),
        "and removes the gross errors"
    );
    // What was written is what the reports say: a flagged point per warning.
    for r in &reports {
        let flagged = r.points.iter().filter(|p| p.from_prior).count();
        assert_eq!(flagged, r.warnings.len(), "{}", r.landmarks.display());
        assert!(r.output.as_ref().is_some_and(|o| o.is_file()));
    }
}
