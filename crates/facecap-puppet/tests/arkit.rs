//! ARKit weights from 3D landmarks (`facecap_puppet::arkit`): exact recovery on a
//! synthetic basis, the box bounds, the head rotation, bad input, and on the ICT-FaceKit
//! head (skipped when `../shared/data/ict-facekit` is absent) the name mapping, what the
//! facecap-sparse landmarks cannot see, and recovery of face-synth's expression recipes.

mod common;

use facecap_core::rng::Rng;
use facecap_puppet::arkit::{
    ARKIT_NAMES, ExpressionBasis, Solver, SolverSettings, arkit_from_ict_weights, ict_sources,
    yaw_pitch_roll,
};
use nalgebra::{Rotation3, Vector3};

/// A random basis: `l` neutral points on a face-sized blob and `k` smooth random
/// displacement fields, each moving the points by up to a few units.
fn synthetic_basis(l: usize, k: usize, seed: u64) -> ExpressionBasis {
    let mut rng = Rng::new(seed);
    let neutral: Vec<Vector3<f64>> = (0..l)
        .map(|_| {
            Vector3::new(
                rng.normal() * 40.0,
                rng.normal() * 50.0,
                rng.normal() * 15.0,
            )
        })
        .collect();
    let shapes = (0..k)
        .map(|j| {
            let pts: Vec<Vector3<f64>> = neutral
                .iter()
                .map(|p| p + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 3.0)
                .collect();
            // The largest motion is at the landmarks: every shape is observed.
            let peak = pts
                .iter()
                .zip(&neutral)
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            (format!("shape{j}"), Some((pts, peak)))
        })
        .collect();
    ExpressionBasis::new(neutral, shapes).expect("basis")
}

fn exact() -> SolverSettings {
    SolverSettings {
        ridge: 1e-9,
        temporal: 0.0,
        sparsity: 0.0,
        ..Default::default()
    }
}

/// `T(U + D w)` for a similarity `T` with rotation `r`.
fn observed(b: &ExpressionBasis, w: &[f64], r: &Rotation3<f64>, scale: f64) -> Vec<Vector3<f64>> {
    b.landmarks(w)
        .iter()
        .map(|p| r * p * scale + Vector3::new(12.0, -7.0, 300.0))
        .collect()
}

#[test]
fn weights_and_head_rotation_are_recovered_exactly_from_a_posed_expression() {
    let b = synthetic_basis(36, 12, 1);
    let mut rng = Rng::new(2);
    // The actor's neutral in other units and pose than the basis.
    let r0 = Rotation3::from_euler_angles(0.05, -0.1, 0.02);
    let neutral = observed(&b, &[0.0; 12], &r0, 2.5);
    let mut solver = Solver::new(b.clone(), &neutral, exact()).expect("solver");
    for trial in 0..20 {
        let w: Vec<f64> = (0..12)
            .map(|_| {
                if rng.uniform() < 0.4 {
                    0.1 + 0.9 * rng.uniform()
                } else {
                    0.0
                }
            })
            .collect();
        // The head turned by up to ~17° from the neutral's pose.
        let head = Rotation3::from_euler_angles(
            0.3 * (rng.uniform() - 0.5),
            0.6 * (rng.uniform() - 0.5),
            0.3 * (rng.uniform() - 0.5),
        );
        let x = observed(&b, &w, &(head * r0), 2.5);
        solver.reset();
        let s = solver.solve(&x).expect("solve");
        for (k, (got, want)) in s.weights.iter().zip(&w).enumerate() {
            assert!(
                (got - want).abs() < 1e-6,
                "trial {trial}, shape {k}: {got} against {want}"
            );
        }
        assert!(s.rms < 1e-6, "trial {trial}: rms {}", s.rms);
        // The rotation from the neutral's pose, in the control shapes' axes.
        let d = (s.head_rotation - head.matrix()).abs().max();
        assert!(d < 1e-6, "trial {trial}: head rotation off by {d}");
    }
}

#[test]
fn weights_stay_in_the_unit_box_and_the_priors_pull_towards_zero_and_the_last_frame() {
    let b = synthetic_basis(36, 6, 3);
    let r = Rotation3::identity();
    let neutral = observed(&b, &[0.0; 6], &r, 1.0);
    // Beyond the box: 1.6 and -0.8 are clamped, the others still found.
    let w = [1.6, -0.8, 0.5, 0.0, 0.3, 0.0];
    let mut s = Solver::new(b.clone(), &neutral, exact()).expect("solver");
    let got = s.solve(&observed(&b, &w, &r, 1.0)).expect("solve").weights;
    assert!(
        (got[0] - 1.0).abs() < 1e-9 && got[1].abs() < 1e-9,
        "{got:?}"
    );
    assert!(got.iter().all(|v| (0.0..=1.0).contains(v)), "{got:?}");
    // Sparsity shrinks every weight; a temporal prior holds the previous frame's.
    let inside = [0.6, 0.0, 0.5, 0.0, 0.3, 0.0];
    let x = observed(&b, &inside, &r, 1.0);
    let sparse = SolverSettings {
        sparsity: 0.05,
        ..exact()
    };
    let got = Solver::new(b.clone(), &neutral, sparse)
        .expect("solver")
        .solve(&x)
        .expect("solve")
        .weights;
    assert!(
        got[0] < 0.6 - 1e-3 && got[0] > 0.3,
        "sparsity did not shrink: {got:?}"
    );
    let sticky = SolverSettings {
        temporal: 1.0,
        ..exact()
    };
    let mut s = Solver::new(b.clone(), &neutral, sticky).expect("solver");
    s.solve(&neutral).expect("neutral frame");
    let got = s.solve(&x).expect("solve").weights;
    assert!(
        got[0] < 0.45 && got[0] > 0.1,
        "the temporal prior did not hold back: {got:?}"
    );
    s.reset();
}

#[test]
fn gains_scale_the_output_and_clamp_at_one() {
    let b = synthetic_basis(30, 4, 4);
    let r = Rotation3::identity();
    let neutral = observed(&b, &[0.0; 4], &r, 1.0);
    let mut s = Solver::new(b.clone(), &neutral, exact()).expect("solver");
    s.gains = vec![2.0, 0.5, 1.0, 3.0];
    let got = s
        .solve(&observed(&b, &[0.3, 0.8, 0.4, 0.5], &r, 1.0))
        .expect("solve")
        .weights;
    for (g, want) in got.iter().zip([0.6, 0.4, 0.4, 1.0]) {
        assert!((g - want).abs() < 1e-6, "{got:?}");
    }
}

#[test]
fn bad_frames_and_bases_are_refused_with_the_landmark_named() {
    let b = synthetic_basis(20, 3, 5);
    let r = Rotation3::identity();
    let neutral = observed(&b, &[0.0; 3], &r, 1.0);
    let mut s = Solver::new(b.clone(), &neutral, exact()).expect("solver");
    let e = s
        .solve(&neutral[..19])
        .expect_err("short frame")
        .to_string();
    assert!(e.contains("19") && e.contains("20"), "{e}");
    let mut nan = neutral.clone();
    nan[7].y = f64::NAN;
    let e = s.solve(&nan).expect_err("NaN").to_string();
    assert!(e.contains("landmark 7"), "{e}");
    let e = Solver::new(b.clone(), &nan, exact())
        .expect_err("NaN neutral")
        .to_string();
    assert!(e.contains("neutral") && e.contains("landmark 7"), "{e}");
    let flat = vec![Vector3::zeros(); 20];
    assert!(Solver::new(b, &flat, exact()).is_err());
}

#[test]
fn yaw_pitch_roll_inverts_its_composition() {
    for (y, p, r) in [
        (10.0f64, 0.0f64, 0.0f64),
        (0.0, -15.0, 0.0),
        (5.0, 12.0, -20.0),
    ] {
        let m = Rotation3::from_axis_angle(&Vector3::y_axis(), y.to_radians())
            * Rotation3::from_axis_angle(&Vector3::x_axis(), p.to_radians())
            * Rotation3::from_axis_angle(&Vector3::z_axis(), r.to_radians());
        let got = yaw_pitch_roll(m.matrix());
        for (g, w) in got.iter().zip([y, p, r]) {
            assert!((g - w).abs() < 1e-9, "{got:?} against {y} {p} {r}");
        }
    }
    // Positive yaw turns the face (+z) towards +x.
    let m = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.2);
    assert!((m * Vector3::z()).x > 0.0);
}

#[test]
fn ict_names_map_to_arkit_with_the_subjects_left_as_left() {
    assert_eq!(ARKIT_NAMES.len(), 52);
    assert_eq!(ict_sources("eyeBlinkLeft"), ["eyeBlink_L"]);
    assert_eq!(ict_sources("mouthLeft"), ["mouthLeft"]);
    assert_eq!(
        ict_sources("browInnerUp"),
        ["browInnerUp_L", "browInnerUp_R"]
    );
    assert!(ict_sources("tongueOut").is_empty());
    let w = arkit_from_ict_weights(
        &[
            ("browInnerUp_L".to_string(), 0.8),
            ("browInnerUp_R".into(), 0.4),
        ]
        .into_iter()
        .collect(),
    );
    let k = ARKIT_NAMES
        .iter()
        .position(|n| *n == "browInnerUp")
        .unwrap();
    assert!((w[k] - 0.6).abs() < 1e-12);

    let Some((_, b)) = common::ict_sparse_basis() else {
        return;
    };
    assert_eq!(b.names, ARKIT_NAMES);
    // What the 36 points cannot see (the cheeks; no ICT tongue).
    assert_eq!(
        b.unobserved(),
        ["cheekSquintLeft", "cheekSquintRight", "tongueOut"]
    );
    // ARKit's Left is the subject's left: eyeBlinkLeft closes the scheme's left eye.
    let scheme = facecap_core::scheme::Scheme::builtin("facecap-sparse").expect("scheme");
    let moved = |shape: &str, side: &str| -> f64 {
        let k = b.names.iter().position(|n| n == shape).unwrap();
        (0..scheme.points())
            .filter(|&i| {
                scheme
                    .point_name(i)
                    .is_some_and(|n| n.starts_with(side) && n.contains("eye_upper"))
            })
            .map(|i| b.displacements[k][i].norm())
            .sum()
    };
    for shape in ["eyeBlinkLeft", "eyeWideLeft"] {
        assert!(
            moved(shape, "left_") > 5.0 * moved(shape, "right_"),
            "{shape}: left {} right {}",
            moved(shape, "left_"),
            moved(shape, "right_")
        );
    }
    assert!(moved("eyeBlinkRight", "right_") > 5.0 * moved("eyeBlinkRight", "left_"));
}

/// Expressions of the ICT head at its own landmarks, posed and scaled: the weights the
/// recipes set come back. Not exactly: the priors (default settings) shrink them, and
/// mouth shapes the 14 lip points see alike trade weight.
#[test]
fn face_synth_recipes_on_the_ict_head_come_back_from_its_landmarks() {
    let Some((_, b)) = common::ict_sparse_basis() else {
        return;
    };
    let r0 = Rotation3::from_euler_angles(0.1, 0.2, -0.05);
    let neutral = observed(&b, &[0.0; 52], &r0, 10.0);
    let settings = SolverSettings {
        temporal: 0.0,
        ..Default::default()
    };
    let mut solver = Solver::new(b.clone(), &neutral, settings).expect("solver");
    let (mut err, mut n, mut big, mut found) = (0.0, 0, 0, 0);
    for e in facecap_synth::expression::Expression::ALL {
        let truth = arkit_from_ict_weights(&e.weights(1.0));
        let x = observed(
            &b,
            &truth,
            &(Rotation3::from_euler_angles(0.0, 0.15, 0.0) * r0),
            10.0,
        );
        solver.reset();
        let got = solver.solve(&x).expect("solve").weights;
        for k in (0..52).filter(|&k| b.observed[k]) {
            err += (got[k] - truth[k]).abs();
            n += 1;
            if truth[k] > 0.3 {
                big += 1;
                found += usize::from(got[k] > 0.15);
            }
        }
    }
    let mae = err / n as f64;
    eprintln!(
        "ICT recipes from the head's own landmarks: MAE {mae:.4}, recovered {found} of {big}"
    );
    // Measured: MAE 0.032, 31 of 35 (the misses: eyeSquint at 0.3-0.7 and mouthPress at
    // 0.9, which the lips' other shapes explain).
    assert!(mae < 0.04, "MAE {mae}");
    assert!(found as f64 >= 0.85 * big as f64, "{found} of {big}");
}

/// The facecap-expressive scheme's nose, cheek and jaw points make the cheek shapes
/// observable and the nose and cheek shapes recoverable: from the ICT head's own
/// landmarks, the seven expressions' recipes and random mixtures of every shape come
/// back closer than with facecap-sparse.
#[test]
fn expressive_landmarks_observe_and_recover_the_nose_and_cheek_shapes() {
    let Some((_, bases)) = common::ict_bases(&["facecap-sparse", "facecap-expressive"]) else {
        return;
    };
    let (sparse, expressive) = (&bases[0], &bases[1]);
    assert_eq!(expressive.unobserved(), ["tongueOut"]);
    assert_eq!(
        sparse.unobserved(),
        ["cheekSquintLeft", "cheekSquintRight", "tongueOut"]
    );
    let settings = SolverSettings {
        temporal: 0.0,
        ..Default::default()
    };
    let r0 = Rotation3::from_euler_angles(0.05, -0.1, 0.02);
    let mut rng = Rng::new(3);
    // Recipes, then mixtures: a few random shapes at random weights.
    let mut truths: Vec<Vec<f64>> = facecap_synth::expression::Expression::ALL
        .iter()
        .map(|e| arkit_from_ict_weights(&e.weights(1.0)))
        .collect();
    for _ in 0..40 {
        let mut w = vec![0.0; 52];
        for _ in 0..4 {
            let k = (rng.uniform() * 51.0) as usize;
            w[k] = 0.3 + 0.7 * rng.uniform();
        }
        truths.push(w);
    }
    let watched = [
        "noseSneerLeft",
        "noseSneerRight",
        "cheekSquintLeft",
        "cheekSquintRight",
        "cheekPuff",
        "jawForward",
    ];
    let mut mae = Vec::new();
    for b in [sparse, expressive] {
        let neutral = observed(b, &[0.0; 52], &r0, 10.0);
        let mut solver = Solver::new(b.clone(), &neutral, settings.clone()).expect("solver");
        let (mut all, mut n, mut watch, mut nw) = (0.0, 0, 0.0, 0);
        for truth in &truths {
            solver.reset();
            let got = solver
                .solve(&observed(b, truth, &r0, 10.0))
                .expect("solve")
                .weights;
            for k in 0..51 {
                let e = (got[k] - truth[k]).abs();
                all += e;
                n += 1;
                if watched.contains(&ARKIT_NAMES[k]) && truth[k] > 0.0 {
                    watch += e;
                    nw += 1;
                }
            }
        }
        mae.push((all / n as f64, watch / nw as f64));
    }
    eprintln!(
        "MAE, all shapes / the nose, cheek and jaw shapes where set: facecap-sparse {:.4} / {:.3}, facecap-expressive {:.4} / {:.3}",
        mae[0].0, mae[0].1, mae[1].0, mae[1].1
    );
    assert!(mae[1].0 < 0.8 * mae[0].0, "{mae:?}");
    assert!(mae[1].1 < 0.5 * mae[0].1, "{mae:?}");
}

/// The ICT head's eye shells and corneas go, the eyeballs' irises stay; a mesh without
/// those materials is untouched.
#[test]
fn hiding_the_ict_eye_shells_uncovers_the_irises() {
    let mut grid = common::grid(6);
    assert_eq!(facecap_puppet::arkit::hide_ict_shells(&mut grid), 0);
    let Some(dir) =
        facecap_core::shared::shared_folder("ict-facekit", &["generic_neutral_mesh.obj"])
    else {
        return;
    };
    let mut mesh =
        facecap_mesh::TriMesh::load_obj(dir.join("generic_neutral_mesh.obj")).expect("mesh");
    let count = |m: &facecap_mesh::TriMesh, name: &str| -> usize {
        m.parts
            .iter()
            .filter(|p| {
                p.material
                    .and_then(|i| m.materials.get(i))
                    .is_some_and(|x| x.name == name)
            })
            .map(|p| p.triangles.len())
            .sum()
    };
    let (sclera, iris, face) = (
        count(&mesh, "M_ScleraLeft"),
        count(&mesh, "M_IrisLeft"),
        count(&mesh, "M_Face"),
    );
    let removed = facecap_puppet::arkit::hide_ict_shells(&mut mesh);
    assert!(removed > 0);
    for shell in facecap_puppet::arkit::ICT_SHELL_MATERIALS {
        assert_eq!(count(&mesh, shell), 0, "{shell}");
    }
    let left = count(&mesh, "M_ScleraLeft");
    assert!(
        left < sclera && left > sclera / 2,
        "sclera {sclera} -> {left}"
    );
    assert_eq!(count(&mesh, "M_IrisLeft"), iris);
    assert_eq!(count(&mesh, "M_Face"), face);
}

/// The median of several neutral frames (turned and scaled differently, with jitter and
/// one frame's eye shut) is closer to the true neutral than any one frame, and weights
/// solved against it are closer to the truth.
#[test]
fn a_neutral_from_several_frames_resists_jitter_and_a_blink() {
    let b = synthetic_basis(36, 8, 6);
    let mut rng = Rng::new(9);
    let noisy = |rng: &mut Rng, yaw: f64, scale: f64| -> Vec<Vector3<f64>> {
        observed(
            &b,
            &[0.0; 8],
            &Rotation3::from_euler_angles(0.0, yaw, 0.0),
            scale,
        )
        .iter()
        .map(|p| p + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.8 * scale)
        .collect()
    };
    let mut frames: Vec<Vec<Vector3<f64>>> = (0..7)
        .map(|k| noisy(&mut rng, 0.05 * k as f64, 1.0 + 0.02 * k as f64))
        .collect();
    // A blink: frame 3's first six points far off.
    for p in &mut frames[3][..6] {
        p.y -= 8.0;
    }
    let truth = observed(&b, &[0.0; 8], &Rotation3::identity(), 1.0);
    let off = |n: &[Vector3<f64>]| {
        facecap_core::procrustes::align_points(
            n,
            &truth,
            facecap_core::procrustes::FitKind::Similarity,
        )
        .unwrap()
        .rms
    };
    let median = facecap_puppet::arkit::median_neutral(&frames).expect("median");
    let single = off(&frames[0]);
    let m = off(&median);
    eprintln!("neutral rms off the truth: one frame {single:.3}, median of 7 {m:.3}");
    assert!(m < 0.6 * single, "median {m} against one frame {single}");
    // Weights of an expression against each neutral.
    let w = [0.6, 0.0, 0.3, 0.0, 0.0, 0.5, 0.0, 0.0];
    let x = observed(&b, &w, &Rotation3::identity(), 1.0);
    let err = |n: &[Vector3<f64>]| {
        let got = Solver::new(b.clone(), n, exact())
            .unwrap()
            .solve(&x)
            .unwrap()
            .weights;
        got.iter().zip(&w).map(|(g, t)| (g - t).abs()).sum::<f64>() / 8.0
    };
    assert!(
        err(&median) < err(&frames[0]),
        "{} against {}",
        err(&median),
        err(&frames[0])
    );
    // Bad input is named.
    let e = facecap_puppet::arkit::median_neutral(&[truth.clone(), truth[..30].to_vec()])
        .expect_err("short frame")
        .to_string();
    assert!(e.contains("neutral frame 1"), "{e}");
    assert!(facecap_puppet::arkit::median_neutral(&[]).is_err());
}

/// A take: the frames wait until the neutral frames are in, then come out in order; a lost
/// frame holds the last found weights; a take of lost frames only has no neutral.
#[test]
fn a_take_waits_for_its_neutral_frames_and_holds_lost_ones() {
    use facecap_puppet::arkit::{TakeFrame, TakeSolver};
    use facecap_puppet::take::LostPolicy;
    let b = synthetic_basis(36, 4, 8);
    let r = Rotation3::identity();
    let frame = |name: &str, w: [f64; 4], lost: bool| TakeFrame {
        name: name.into(),
        points: observed(&b, &w, &r, 1.0),
        lost,
        time: None,
    };
    let new = |n: usize| {
        TakeSolver::new(
            b.clone(),
            exact(),
            vec![1.0; 4],
            LostPolicy::Hold,
            0,
            n,
            None,
        )
        .unwrap()
    };
    let mut t = new(2);
    assert!(t.push(frame("lost0", [0.5; 4], true)).unwrap().is_empty());
    assert!(t.push(frame("n1", [0.0; 4], false)).unwrap().is_empty());
    let ready = t.push(frame("n2", [0.0; 4], false)).unwrap();
    let names: Vec<&str> = ready.iter().map(|(r, _)| r.name.as_str()).collect();
    assert_eq!(names, ["lost0", "n1", "n2"]);
    assert!(
        ready[0].0.lost && ready[0].0.weights == [0.0; 4],
        "lost before any found: rest"
    );
    let smile = t.push(frame("s", [0.7, 0.0, 0.2, 0.0], false)).unwrap();
    assert!(
        (smile[0].0.weights[0] - 0.7).abs() < 1e-6,
        "{:?}",
        smile[0].0.weights
    );
    let held = t.push(frame("gone", [0.0, 0.9, 0.0, 0.0], true)).unwrap();
    assert_eq!(held[0].0.weights, smile[0].0.weights);
    assert!(t.finish().unwrap().is_empty());
    // Shorter than its neutral frames: the found ones it has make the neutral.
    let mut t = new(5);
    t.push(frame("a", [0.0; 4], false)).unwrap();
    assert_eq!(t.finish().unwrap().len(), 1);
    // Nothing found, no neutral given.
    let mut t = new(1);
    assert!(t.push(frame("x", [0.0; 4], true)).unwrap().is_empty());
    assert!(t.finish().is_err());
}
