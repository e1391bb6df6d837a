//! Strings, weights, mouth split, animation and PC2 against known answers.

mod common;

use common::*;
use facecap_core::procrustes::Similarity;
use facecap_core::scheme::Scheme;
use facecap_core::shape::{Coordinates, Shape3};
use facecap_mesh::{Ray, TriMesh};
use facecap_puppet::strings::{click_ray_pixels, pick_vertex};
use facecap_puppet::{
    Animator, DeformKind, IdwOptions, LipSide, Puppet, PuppetError, RbfMetric, RbfOptions, Strings,
    pc2,
};
use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};

fn kinds() -> Vec<(&'static str, DeformKind)> {
    vec![
        ("idw", DeformKind::Idw(IdwOptions::default())),
        (
            "idw-p3",
            DeformKind::Idw(IdwOptions {
                neighbours: 4,
                power: 3.0,
            }),
        ),
        ("rbf", DeformKind::Rbf(RbfOptions::default())),
        (
            "rbf-euclid",
            DeformKind::Rbf(RbfOptions {
                metric: RbfMetric::Euclidean,
                ..Default::default()
            }),
        ),
        (
            "rbf-k8",
            DeformKind::Rbf(RbfOptions {
                max_landmarks: Some(8),
                ..Default::default()
            }),
        ),
        (
            "rbf-exact",
            DeformKind::Rbf(RbfOptions {
                prune: 0.0,
                static_radius: None,
                ..Default::default()
            }),
        ),
    ]
}

fn grid_strings() -> Strings {
    // 12 x 12 grid: a spread of 9 landmarks.
    Strings::from_vertices("grid", vec![0, 5, 11, 60, 65, 71, 132, 137, 143])
}

#[test]
fn string_at_a_landmark_moves_with_it() {
    for (name, kind) in kinds() {
        let p = Puppet::bind(grid(12), grid_strings(), None, kind).unwrap();
        let t: Vec<Vector3<f64>> = (0..9)
            .map(|i| {
                Vector3::new(
                    0.01 * i as f64,
                    -0.02 * (i % 3) as f64,
                    0.05 * ((i * 7) % 5) as f64,
                )
            })
            .collect();
        let posed = p.pose(&t).unwrap();
        for (i, &v) in p.strings.vertices.iter().enumerate() {
            let moved = posed[v as usize] - p.mesh.positions[v as usize];
            assert!(
                (moved - t[i]).norm() < 1e-6,
                "{name}: landmark {i} moved {moved} not {}",
                t[i]
            );
        }
        // Other vertices move too, by less than the largest translation (IDW is a convex
        // combination), and at least one moves.
        let maxt = t.iter().map(|x| x.norm()).fold(0.0, f64::max);
        let moved: Vec<f64> = posed
            .iter()
            .zip(&p.mesh.positions)
            .map(|(a, b)| (a - b).norm())
            .collect();
        assert!(moved.iter().filter(|&&m| m > 1e-4).count() > 100, "{name}");
        if name.starts_with("idw") {
            assert!(moved.iter().all(|&m| m <= maxt + 1e-6), "{name}");
        }
    }
}

#[test]
fn affine_motion_is_reproduced_by_rbf_and_translation_by_all() {
    let a = Matrix3::new(1.1, 0.05, 0.0, -0.03, 0.95, 0.02, 0.0, 0.01, 1.02);
    let b = Vector3::new(0.2, -0.1, 0.3);
    for (name, kind) in kinds() {
        let p = Puppet::bind(grid(12), grid_strings(), None, kind).unwrap();
        let l = &p.l_base;
        // Pure translation: every vertex moves by it.
        let posed = p.pose(&vec![b; 9]).unwrap();
        for (q, r) in posed.iter().zip(&p.mesh.positions) {
            assert!(
                (q - r - b).norm() < 1e-5,
                "{name}: translation not reproduced"
            );
        }
        // Unpruned RBF without static centres, and the affine-corrected truncation,
        // reproduce any affine motion of the landmarks.
        if name == "rbf-exact" || name == "rbf-k8" {
            let t: Vec<Vector3<f64>> = l.iter().map(|x| a * x + b - x).collect();
            let posed = p.pose(&t).unwrap();
            for (q, r) in posed.iter().zip(&p.mesh.positions) {
                assert!(
                    (q - (a * r + b)).norm() < 1e-4,
                    "{name}: affine motion not reproduced"
                );
            }
        }
    }
}

fn shape(points: Vec<Vector3<f64>>) -> Shape3 {
    Shape3::from_points(points, Coordinates::Pixels)
}

#[test]
fn rigid_motion_of_control_shapes_leaves_the_puppet_unchanged() {
    let p = Puppet::bind(grid(12), grid_strings(), None, DeformKind::default()).unwrap();
    // The actor: a differently proportioned face (x stretched), in another frame.
    let actor = |x: &Vector3<f64>| Vector3::new(1.3 * x.x, 0.9 * x.y, 1.1 * x.z) * 40.0;
    let base: Vec<Vector3<f64>> = p.l_base.iter().map(actor).collect();
    let expr: Vec<Vector3<f64>> = p
        .l_base
        .iter()
        .enumerate()
        .map(|(i, x)| {
            actor(x)
                + Vector3::new(
                    0.0,
                    if i == 4 { 3.0 } else { 0.0 },
                    if i == 8 { -2.0 } else { 0.0 },
                )
        })
        .collect();
    let anim = Animator::new(&p.l_base, &shape(base.clone())).unwrap();
    // The actor is wide and flat: the puppet's x ratio is the smallest, y the largest.
    let r = anim.ratios;
    assert!(
        r.x < r.z && r.z < r.y,
        "ratios {r} do not undo the actor's proportions"
    );
    // A uniformly scaled, rotated actor has the puppet's proportions: ratios 1.
    let rot = Rotation3::from_euler_angles(0.1, 0.2, 0.3);
    let same: Vec<Vector3<f64>> = p.l_base.iter().map(|x| rot * x * 25.0).collect();
    let a1 = Animator::new(&p.l_base, &shape(same)).unwrap();
    assert!(
        (a1.ratios - Vector3::repeat(1.0)).norm() < 1e-9,
        "{}",
        a1.ratios
    );
    let still = anim.translations(&shape(expr.clone())).unwrap();
    let pose_still = p.pose(&still).unwrap();
    // The expression moves the puppet.
    assert!(
        pose_still
            .iter()
            .zip(&p.mesh.positions)
            .any(|(a, b)| (a - b).norm() > 0.01)
    );
    for k in 0..4 {
        let rot = Rotation3::from_euler_angles(0.3 * k as f64, -0.2 + 0.1 * k as f64, 0.7);
        let sim = Similarity::<3>::new(
            0.5 + 0.4 * k as f64,
            *rot.matrix(),
            Vector3::new(100.0 * k as f64, -20.0, 7.0),
        );
        let moved: Vec<Vector3<f64>> = expr.iter().map(|x| sim.apply_point(x)).collect();
        let t = anim.translations(&shape(moved)).unwrap();
        let posed = p.pose(&t).unwrap();
        let err = posed
            .iter()
            .zip(&pose_still)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(err < 1e-5, "similarity {k} changed the puppet by {err}");
        // A rigid motion of the neutral shape itself gives the neutral puppet.
        let t0 = anim
            .translations(&shape(base.iter().map(|x| sim.apply_point(x)).collect()))
            .unwrap();
        assert!(t0.iter().all(|x| x.norm() < 1e-9));
    }
}

#[test]
fn ray_picking_picks_the_corner_nearest_the_ray() {
    let m = grid(12);
    // Straight down onto the grid near vertex (3, 4) = 4 * 12 + 3 = 51, slightly off.
    let target = m.positions[51] + Vector3::new(0.01, -0.015, 0.0);
    let ray = Ray {
        origin: Vector3::new(target.x, target.y, 5.0),
        direction: Vector3::new(0.0, 0.0, -1.0),
    };
    assert_eq!(pick_vertex(&m, &ray), Some(51));
    let miss = Ray {
        origin: Vector3::new(3.0, 3.0, 5.0),
        direction: Vector3::new(0.0, 0.0, -1.0),
    };
    assert_eq!(pick_vertex(&m, &miss), None);
    // Through a camera: orthographic looking down -z over [0, 1]^2, a click at the pixel of
    // vertex 51 in a 200 x 200 viewport.
    let proj = Matrix4::new(
        2.0, 0.0, 0.0, -1.0, 0.0, 2.0, 0.0, -1.0, 0.0, 0.0, -0.1, 0.5, 0.0, 0.0, 0.0, 1.0,
    );
    let inv = proj.try_inverse().unwrap();
    let px = m.positions[51].x * 200.0;
    let py = (1.0 - m.positions[51].y) * 200.0;
    let r = click_ray_pixels(&inv, px + 0.5, py - 0.5, 200.0, 200.0).unwrap();
    assert_eq!(pick_vertex(&m, &r), Some(51));
    // From 3D points: nearest vertices.
    let s = Strings::from_points(
        "grid",
        &m,
        &[
            m.positions[7] + Vector3::new(0.001, 0.0, 0.0),
            m.positions[100],
        ],
    )
    .unwrap();
    assert_eq!(s.vertices, vec![7, 100]);
}

#[test]
fn strings_file_round_trip_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = Strings::from_vertices("facecap-sparse", vec![10, 3, 7]);
    s.base[1] = Some(Vector3::new(0.5, -1.25, 3.0));
    s.mesh_vertices = Some(144);
    let p = dir.path().join("x.strings");
    s.write(&p).unwrap();
    assert_eq!(Strings::read(&p).unwrap(), s);
    let l = s.l_base(&grid(12)).unwrap();
    assert_eq!(l[1], Vector3::new(0.5, -1.25, 3.0));
    assert_eq!(l[0], grid(12).positions[10]);

    let bad = |text: &str, want: &str| {
        let e = Strings::parse(text, "bad.strings").unwrap_err().to_string();
        assert!(
            e.contains("bad.strings") && e.contains(want),
            "'{e}' lacks '{want}'"
        );
    };
    bad("scheme x\n", "facecap-strings");
    bad("facecap-strings 2\n", "unsupported version");
    bad(
        "facecap-strings 1\nscheme x\nlandmarks 2\n0 5\n",
        "1 landmark(s) have no string: 1",
    );
    bad(
        "facecap-strings 1\nscheme x\nlandmarks 2\n0 5\n0 6\n",
        "landmark 0 is given twice",
    );
    bad(
        "facecap-strings 1\nscheme x\nlandmarks 2\n0 5\n2 6\n",
        "landmark 2 is out of range",
    );
    bad(
        "facecap-strings 1\nscheme x\nlandmarks 2\n0 5\n1 5\n",
        "both tied to vertex 5",
    );
    bad(
        "facecap-strings 1\nscheme x\nlandmarks 2\n0 5\n1 x\n",
        "vertex index",
    );
    bad(
        "facecap-strings 1\nscheme x\nlandmarks 2\n0 5 1 2\n",
        "fields",
    );
    // A count the file cannot hold is refused, not allocated (it aborted asking for 48 TB).
    bad(
        "facecap-strings 1\nscheme x\nlandmarks 1000000000000\n0 5\n",
        "landmarks: 1000000000000 declared, but the file has only 4 lines",
    );
    // Strings naming vertices the mesh lacks.
    let s = Strings::from_vertices("grid", vec![0, 5, 500]);
    let e = Puppet::bind(grid(12), s, None, DeformKind::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("landmark 2 is tied to vertex 500 but the mesh has only 144 vertices"),
        "{e}"
    );
    let mut s = Strings::from_vertices("grid", vec![0, 5, 50, 80]);
    s.mesh_vertices = Some(26719);
    let e = Puppet::bind(grid(12), s, None, DeformKind::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("26719") && e.contains("144"), "{e}");
}

#[test]
fn control_shapes_with_a_different_landmark_count_are_refused() {
    let p = Puppet::bind(grid(12), grid_strings(), None, DeformKind::default()).unwrap();
    let anim = Animator::new(&p.l_base, &shape(p.l_base.clone())).unwrap();
    let e = anim
        .translations(&shape(p.l_base[..8].to_vec()))
        .unwrap_err();
    assert!(
        matches!(
            e,
            PuppetError::LandmarkCount {
                found: 8,
                expected: 9,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("8 landmarks") && e.to_string().contains("have 9"));
    assert!(Animator::new(&p.l_base, &shape(p.l_base[..5].to_vec())).is_err());
    assert!(p.pose(&[Vector3::zeros(); 3]).is_err());
}

#[test]
fn pc2_round_trip_and_header() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("take.pc2");
    let frames = vec![
        vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]],
        vec![[0.0, -1.0, 0.25], [9.0, 8.0, 7.0]],
    ];
    pc2::write_pc2(&path, 2, 1.0, 1.0, &frames).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..12], b"POINTCACHE2\0");
    assert_eq!(i32::from_le_bytes(bytes[12..16].try_into().unwrap()), 1);
    assert_eq!(i32::from_le_bytes(bytes[16..20].try_into().unwrap()), 2);
    assert_eq!(f32::from_le_bytes(bytes[20..24].try_into().unwrap()), 1.0);
    assert_eq!(i32::from_le_bytes(bytes[28..32].try_into().unwrap()), 2);
    assert_eq!(bytes.len(), 32 + 2 * 2 * 12);
    assert_eq!(
        f32::from_le_bytes(bytes[32 + 12 + 8..32 + 12 + 12].try_into().unwrap()),
        6.5
    );
    let r = pc2::read_pc2(&path).unwrap();
    assert_eq!(r.frames, frames);
    assert!(pc2::write_pc2(&path, 3, 0.0, 1.0, &frames).is_err());
}

/// Lower-lip translations must not move upper-lip vertices (and vice versa) under IDW with
/// the mouth split, while without the split they do.
fn check_split(mesh: TriMesh, strings: Strings, scheme: &Scheme, label: &str) {
    let p = Puppet::bind(
        mesh.clone(),
        strings.clone(),
        Some(scheme),
        DeformKind::Idw(IdwOptions::default()),
    )
    .unwrap();
    let split = p.lip_split.as_ref().unwrap();
    let upper: Vec<usize> = (0..split.side.len())
        .filter(|&v| split.side[v] == LipSide::Upper)
        .collect();
    let lower: Vec<usize> = (0..split.side.len())
        .filter(|&v| split.side[v] == LipSide::Lower)
        .collect();
    eprintln!(
        "{label}: {} upper-lip and {} lower-lip vertices",
        upper.len(),
        lower.len()
    );
    assert!(upper.len() >= 20 && lower.len() >= 20, "{label}");
    for (side, vertices, own, other) in [
        (LipSide::Upper, &upper, &split.upper_only, &split.lower_only),
        (LipSide::Lower, &lower, &split.lower_only, &split.upper_only),
    ] {
        for &l in own {
            assert_eq!(
                split.side[strings.vertices[l] as usize], side,
                "{label}: landmark {l}"
            );
        }
        // No vertex of one lip takes weight from a landmark of the other lip.
        for &v in vertices {
            for &l in other {
                assert_eq!(
                    p.deformer.coefficient(v, l),
                    0.0,
                    "{label}: {side:?} vertex {v} weighs landmark {l} of the other lip"
                );
            }
        }
    }
    // Opening the mouth: lower-lip landmarks down by a tenth of the mouth width.
    let [rc, lc] = scheme.mouth_corners().unwrap();
    let w = (p.l_base[rc] - p.l_base[lc]).norm();
    let mut t = vec![Vector3::zeros(); strings.len()];
    for &l in &split.lower_only {
        t[l] = Vector3::new(0.0, -0.1 * w, 0.0);
    }
    let leak = |p: &Puppet| {
        let posed = p.pose(&t).unwrap();
        upper
            .iter()
            .map(|&v| (posed[v] - p.mesh.positions[v]).norm())
            .fold(0.0, f64::max)
    };
    assert!(leak(&p) < 1e-9, "{label}: upper lip moved {}", leak(&p));
    let no_split = Puppet::bind(
        mesh.clone(),
        strings.clone(),
        None,
        DeformKind::Idw(IdwOptions::default()),
    )
    .unwrap();
    let ns = leak(&no_split);
    assert!(
        ns > 0.02 * w,
        "{label}: without the split the upper lip moves only {ns}"
    );
    let rbf = Puppet::bind(mesh, strings, Some(scheme), DeformKind::default()).unwrap();
    eprintln!(
        "{label}: upper-lip leak of a lower-lip pull of {:.3}: IDW+split {:.2e}, IDW {:.3}, RBF(surface) {:.3}",
        0.1 * w,
        leak(&p),
        ns,
        leak(&rbf)
    );
}

#[test]
fn mouth_split_on_ict() {
    let Some((mesh, strings)) = ict_neutral() else {
        return;
    };
    check_split(mesh, strings, &Scheme::builtin("ibug-68").unwrap(), "ICT");
}

#[test]
fn mouth_split_on_mediapipe_after_opening_the_mouth() {
    let Some(obj) = need("mediapipe-face/canonical_face_model.obj") else {
        return;
    };
    let mut mesh = TriMesh::load_obj(obj).unwrap();
    let inner: std::collections::HashSet<u32> = MP_INNER.iter().copied().collect();
    let removed = facecap_puppet::open_mouth(&mut mesh, &MP_INNER);
    assert_eq!(removed, 18);
    assert_eq!(mesh.triangle_count(), 898 - 18);
    // The inner lip loop is now the border of the mouth hole.
    let border = mesh.boundary_edges();
    assert!(
        MP_INNER
            .iter()
            .zip(MP_INNER.iter().cycle().skip(1))
            .all(|(&a, &b)| {
                let e = (a.min(b), a.max(b));
                border.contains(&e)
            })
    );
    assert!(
        border
            .iter()
            .filter(|(a, b)| inner.contains(a) && inner.contains(b))
            .count()
            == 20
    );
    let mut v: Vec<u32> = MP_OUTER.to_vec();
    v.extend(MP_INNER);
    let scheme = Scheme::from_toml_str(MP_LIP_SCHEME, "mediapipe-lips").unwrap();
    check_split(
        mesh,
        Strings::from_vertices("mediapipe-lips", v),
        &scheme,
        "MediaPipe",
    );
}

/// The sample puppet (data/puppet) is face-synth's procedural head closed at the back
/// (`export_sample_puppet`), and its two strings files are that head's landmarks.
#[test]
fn sample_puppet_is_the_closed_procedural_head_with_its_landmarks() {
    let root = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet"));
    let mesh = TriMesh::load_obj(root.join("head.obj")).unwrap();
    let head = facecap_synth::procedural::ProceduralHead::closed(
        facecap_synth::head::Subject::generate(1, 0).shape,
    );
    let rest = head.positions(&Default::default());
    assert_eq!(
        mesh.vertex_count(),
        rest.len(),
        "re-run export_sample_puppet"
    );
    let worst = mesh
        .positions
        .iter()
        .zip(&rest)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-3,
        "head.obj is {worst} mm from the head: re-run export_sample_puppet"
    );
    assert_eq!(mesh.triangle_count(), head.triangles.len());
    for (file, scheme) in [
        ("head.strings", "facecap-sparse"),
        ("head-expressive.strings", "facecap-expressive"),
    ] {
        let strings = Strings::read(root.join(file)).unwrap();
        let scheme = Scheme::builtin(scheme).unwrap();
        assert_eq!(strings.scheme, scheme.name());
        strings.check_mesh(&mesh).unwrap();
        for (i, n) in scheme.names().unwrap().iter().enumerate() {
            assert_eq!(strings.vertices[i], head.landmarks[n], "{file}: {n}");
        }
    }
}

/// The sample puppet's imm-73 strings (for models of the IMM faces): they fit the mesh,
/// one vertex a landmark, and the landmarks facecap-sparse shares by name are tied where
/// head.strings ties them.
#[test]
fn sample_puppet_imm_strings_agree_with_its_sparse_strings() {
    let root = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet"));
    let mesh = TriMesh::load_obj(root.join("head.obj")).unwrap();
    let imm = Strings::read(root.join("head-imm73.strings")).unwrap();
    let sparse = Strings::read(root.join("head.strings")).unwrap();
    assert_imm_strings_carry_sparse(&imm, &sparse);
    imm.check_mesh(&mesh).unwrap();
}

/// The project's sample puppet (data/puppet): a lip pull stays local and bounded.
#[test]
fn sample_puppet_lip_pull_is_local() {
    let root = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet"));
    let mesh = TriMesh::load_obj(root.join("head.obj")).unwrap();
    let strings = Strings::read(root.join("head.strings")).unwrap();
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    let mut all = kinds();
    all.push((
        "rbf-nostatic",
        DeformKind::Rbf(RbfOptions {
            static_radius: None,
            ..Default::default()
        }),
    ));
    all.push((
        "rbf-nosplit",
        DeformKind::Rbf(RbfOptions {
            lip_split: false,
            ..Default::default()
        }),
    ));
    all.push((
        "rbf-noprune",
        DeformKind::Rbf(RbfOptions {
            prune: 0.0,
            ..Default::default()
        }),
    ));
    for (name, kind) in all {
        let p = Puppet::bind(mesh.clone(), strings.clone(), Some(&scheme), kind).unwrap();
        let bb = facecap_mesh::Aabb::of_points(&p.l_base).unwrap();
        let drop = 0.08 * bb.size().y;
        let mut t = vec![Vector3::zeros(); strings.len()];
        for &l in scheme.lower_lip().unwrap() {
            if !scheme.mouth_corners().unwrap().contains(&l) {
                t[l] = Vector3::new(0.0, -drop, 0.0);
            }
        }
        let posed = p.pose(&t).unwrap();
        let d: Vec<f64> = posed
            .iter()
            .zip(&p.mesh.positions)
            .map(|(a, b)| (a - b).norm())
            .collect();
        let max = d.iter().copied().fold(0.0, f64::max);
        let far = d
            .iter()
            .zip(&p.mesh.positions)
            .filter(|(_, q)| (q.y - bb.max.y) > 0.0)
            .map(|(x, _)| *x)
            .fold(0.0, f64::max);
        eprintln!("{name}: drop {drop:.2}, max displacement {max:.2}, above the brows {far:.3}");
        // The affine-corrected truncation (rbf-k8, opt-in) is not robust to this, and without
        // the mouth split the closed mouth's coincident inner-lip landmarks make one spline
        // nearly singular: both overshoot.
        if name == "rbf-k8" || name == "rbf-nosplit" {
            assert!(
                max > 1.5 * drop,
                "{name}: expected the overshoot the split avoids"
            );
        } else if name == "rbf-exact" || name == "rbf-nostatic" {
            // Without static centres the spline's affine part carries the whole head
            // (the skull, far from every string, follows the lips' mean motion): what the
            // static centres are for.
            assert!(far > 0.5 * drop, "{name}: the skull moved only {far}");
        } else {
            assert!(
                max < 1.5 * drop,
                "{name}: max displacement {max} for a drop of {drop}"
            );
        }
        if name == "rbf" || name.starts_with("idw") {
            assert!(far < 0.01 * drop, "{name}: the skull moved {far}");
        }
    }
}
