//! The string editor's state (`facecap_puppet::editor`): clicking where the sample
//! puppet's and the ICT head's strings project picks those vertices (a closed mouth's
//! coincident lip vertices resolved by lip), a click over a vertex at the back of the
//! head picks the front surface, mirroring the left strings gives the right ones, and
//! undo, redo, save and bad edits behave.

mod common;

use facecap_core::scheme::Scheme;
use facecap_mesh::TriMesh;
use facecap_puppet::editor::StringEditor;
use facecap_puppet::strings::{Strings, click_ray_pixels};
use nalgebra::{Matrix4, Point3, Vector3};
use std::path::PathBuf;

const W: f64 = 800.0;
const H: f64 = 800.0;

fn puppet_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet"))
}

/// A frontal camera (+z towards it, y up) framing `points`: its view-projection.
fn frontal(points: &[Vector3<f64>]) -> Matrix4<f64> {
    let (lo, hi) = points.iter().fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let c = 0.5 * (lo + hi);
    let r = 0.6 * (hi - lo).norm();
    let eye = c + Vector3::new(0.0, 0.0, 4.0 * r);
    let view = Matrix4::look_at_rh(&Point3::from(eye), &Point3::from(c), &Vector3::y());
    let proj = nalgebra::Perspective3::new(W / H, 0.5, 0.1 * r, 20.0 * r).to_homogeneous();
    proj * view
}

/// The pixel where `p` projects.
fn pixel(vp: &Matrix4<f64>, p: &Vector3<f64>) -> (f64, f64) {
    let q = vp * p.push(1.0);
    let (x, y) = (q.x / q.w, q.y / q.w);
    ((x + 1.0) * 0.5 * W, (1.0 - y) * 0.5 * H)
}

/// Clicks each landmark at its expected vertex's pixel, in the scheme's order, and
/// returns the landmarks whose picked vertex differs (with both vertices).
fn click_all(editor: &mut StringEditor, want: &[u32], vp: &Matrix4<f64>) -> Vec<(usize, u32, u32)> {
    let inv = vp.try_inverse().unwrap();
    let mut differ = Vec::new();
    for (i, &v) in want.iter().enumerate() {
        assert_eq!(
            editor.current(),
            i,
            "the editor moves on to the next landmark"
        );
        let (x, y) = pixel(vp, &editor.mesh().positions[v as usize]);
        let ray = click_ray_pixels(&inv, x, y, W, H).unwrap();
        let got = editor.pick(&ray).unwrap().expect("the click hits the mesh");
        if got != v {
            differ.push((i, v, got));
        }
    }
    differ
}

#[test]
fn clicking_the_sample_puppets_strings_picks_their_vertices() {
    let mesh = TriMesh::load_obj(puppet_dir().join("head.obj")).unwrap();
    for (file, scheme) in [
        ("head.strings", "facecap-sparse"),
        ("head-expressive.strings", "facecap-expressive"),
    ] {
        let want = Strings::read(puppet_dir().join(file)).unwrap();
        let scheme = Scheme::builtin(scheme).unwrap();
        let pts: Vec<Vector3<f64>> = want
            .vertices
            .iter()
            .map(|&v| mesh.positions[v as usize])
            .collect();
        let vp = frontal(&pts);
        let mut e = StringEditor::new(mesh.clone(), scheme);
        assert!(
            e.skip_eyes_and_teeth() > 0,
            "the sample puppet has eyeballs"
        );
        let differ = click_all(&mut e, &want.vertices, &vp);
        assert!(differ.is_empty(), "{file}: {differ:?}");
        assert_eq!(e.strings().unwrap().vertices, want.vertices);
    }
}

#[test]
fn mirroring_the_left_strings_gives_the_right_ones() {
    let mesh = TriMesh::load_obj(puppet_dir().join("head.obj")).unwrap();
    let want = Strings::read(puppet_dir().join("head.strings")).unwrap();
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    let mut e = StringEditor::new(mesh, scheme.clone());
    let right: Vec<usize> = (0..scheme.points())
        .filter(|&i| scheme.point_name(i).unwrap().contains("right"))
        .collect();
    assert_eq!(right.len(), 16);
    for i in 0..scheme.points() {
        if !right.contains(&i) {
            e.tie(i, want.vertices[i]).unwrap();
        }
    }
    for &i in &right {
        let v = e.mirror(i).unwrap();
        assert_eq!(v, want.vertices[i], "{}", scheme.point_name(i).unwrap());
    }
    assert!(e.symmetry_x().abs() < 1e-6);
    // A midline point has no partner; a partner without a string cannot be mirrored.
    let centre = scheme.index_of("upper_lip_outer_centre").unwrap();
    assert!(
        e.mirror(centre)
            .unwrap_err()
            .to_string()
            .contains("midline")
    );
    let mut fresh = StringEditor::new(e.mesh().clone(), scheme.clone());
    let err = fresh.mirror(right[0]).unwrap_err().to_string();
    assert!(err.contains("no string yet"), "{err}");
}

#[test]
fn undo_redo_save_and_bad_edits() {
    let mesh = TriMesh::load_obj(puppet_dir().join("head.obj")).unwrap();
    let want = Strings::read(puppet_dir().join("head.strings")).unwrap();
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    let mut e = StringEditor::new(mesh.clone(), scheme.clone());
    assert!(!e.undo() && !e.redo());
    e.tie(0, want.vertices[0]).unwrap();
    e.tie(1, want.vertices[1]).unwrap();
    assert_eq!((e.done(), e.current()), (2, 2));
    // A vertex takes one string; out-of-range edits are refused.
    let err = e.tie(2, want.vertices[0]).unwrap_err().to_string();
    assert!(err.contains("right_brow_outer"), "{err}");
    assert!(e.tie(99, 0).is_err() && e.tie(2, 10_000_000).is_err() && e.select(36).is_err());
    // Saving before every landmark has a string names the first without.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("head.strings");
    let err = e.save(&path, Some("head.obj")).unwrap_err().to_string();
    assert!(
        err.contains("2 of 36") && err.contains("right_brow_mid"),
        "{err}"
    );
    assert!(!path.exists());
    // Undo twice, redo once: landmark 0 back, landmark 1 not.
    assert!(e.undo() && e.undo());
    assert_eq!(e.done(), 0);
    assert_eq!(e.current(), 0);
    assert!(e.redo());
    assert_eq!(e.tied()[0], Some(want.vertices[0]));
    assert_eq!(e.tied()[1], None);
    assert_eq!(e.current(), 1);
    // A new edit drops the redo history.
    e.tie(1, want.vertices[1]).unwrap();
    assert!(!e.redo());
    // Clear makes the landmark current; re-tying moves the string.
    e.clear(1).unwrap();
    assert_eq!((e.current(), e.tied()[1]), (1, None));
    for i in 1..36 {
        e.tie(i, want.vertices[i]).unwrap();
    }
    assert!(e.is_dirty());
    e.save(&path, Some("head.obj")).unwrap();
    assert!(!e.is_dirty());
    let back = Strings::read(&path).unwrap();
    assert_eq!(back.vertices, want.vertices);
    assert_eq!(back.scheme, "facecap-sparse");
    // Started from a file: clean, every landmark tied.
    let again = StringEditor::with_strings(mesh.clone(), scheme.clone(), &back).unwrap();
    assert!(!again.is_dirty() && again.done() == 36);
    let wrong = Scheme::builtin("ibug-68").unwrap();
    assert!(StringEditor::with_strings(mesh, wrong, &back).is_err());
}

/// The ICT head (from ../shared), as puppet-render draws it (no eye shells or lashes):
/// clicking where ict-facekit.strings' vertices project picks them (coincident lip
/// vertices by lip), and a click over a vertex of the back of the head picks the face in
/// front of it.
#[test]
fn clicking_the_ict_heads_strings_picks_their_vertices_and_never_the_back() {
    let Some((mut mesh, _)) = common::ict_neutral() else {
        return;
    };
    // As drawn: without the see-through eye shells and lashes (vertex numbers kept).
    assert!(facecap_puppet::arkit::hide_ict_shells(&mut mesh) > 0);
    let want = Strings::read(puppet_dir().join("ict-facekit.strings")).unwrap();
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    let pts: Vec<Vector3<f64>> = want
        .vertices
        .iter()
        .map(|&v| mesh.positions[v as usize])
        .collect();
    let vp = frontal(&pts);
    let mut e = StringEditor::new(mesh.clone(), scheme.clone());
    // The eyeballs stand in front of the lids' corners and the teeth behind the lips:
    // clicks go through them to the skin.
    assert!(e.skip_eyes_and_teeth() > 0);
    let differ = click_all(&mut e, &want.vertices, &vp);
    for (i, v, got) in &differ {
        // Only a vertex at the same point may differ.
        let d = (mesh.positions[*v as usize] - mesh.positions[*got as usize]).norm();
        assert!(
            d < 1e-9,
            "{}: {v} wanted, {got} picked, {d} apart",
            e.name(*i)
        );
    }
    eprintln!(
        "ICT head: {} of 36 picked as in the strings file",
        36 - differ.len()
    );
    assert!(differ.is_empty(), "{differ:?}");
    // The back of the head: the vertex furthest from the camera near the face's
    // middle projects among the face's pixels; the click there picks the front.
    let (zmin, zmax) = mesh
        .positions
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.z), b.max(p.z))
        });
    let centre = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let back = mesh
        .positions
        .iter()
        .enumerate()
        .filter(|(_, p)| p.z < zmin + 0.1 * (zmax - zmin))
        .min_by(|a, b| {
            let d = |p: &Vector3<f64>| (p.x - centre.x).powi(2) + (p.y - centre.y).powi(2);
            d(a.1).total_cmp(&d(b.1))
        })
        .map(|(i, _)| i)
        .unwrap();
    let inv = vp.try_inverse().unwrap();
    let (x, y) = pixel(&vp, &mesh.positions[back]);
    let mut e = StringEditor::new(mesh.clone(), scheme);
    e.skip_eyes_and_teeth();
    let got = e
        .pick(&click_ray_pixels(&inv, x, y, W, H).unwrap())
        .unwrap()
        .unwrap() as usize;
    assert_ne!(got, back);
    assert!(
        mesh.positions[got].z > centre.z - 0.5 * (zmax - zmin) * 0.2,
        "picked {got} at z {} (back vertex {back} at z {})",
        mesh.positions[got].z,
        mesh.positions[back].z
    );
}

/// The sample puppet's strings, their frontal picture (x right, y down, scaled, turned
/// and moved as a camera would see them) and the editor.
fn sample_template() -> (StringEditor, Strings, Vec<nalgebra::Vector2<f64>>) {
    let mesh = TriMesh::load_obj(puppet_dir().join("head.obj")).unwrap();
    let strings = Strings::read(puppet_dir().join("head.strings")).unwrap();
    let scheme = Scheme::builtin(&strings.scheme).unwrap();
    let (a, s) = (0.2_f64, 37.0);
    let template = strings
        .vertices
        .iter()
        .map(|&v| {
            let p = mesh.positions[v as usize];
            let (x, y) = (p.x, -p.y);
            nalgebra::Vector2::new(
                s * (a.cos() * x - a.sin() * y) + 320.0,
                s * (a.sin() * x + a.cos() * y) + 240.0,
            )
        })
        .collect();
    let mut e = StringEditor::new(mesh, scheme);
    e.skip_eyes_and_teeth();
    (e, strings, template)
}

#[test]
fn a_template_aligned_on_four_tied_landmarks_places_the_rest_where_they_project() {
    let (mut e, strings, template) = sample_template();
    let scheme = e.scheme().clone();
    let corners = [
        "right_eye_outer",
        "left_eye_outer",
        "mouth_right_corner",
        "mouth_left_corner",
    ];
    for name in corners {
        let i = scheme.index_of(name).unwrap();
        e.tie(i, strings.vertices[i]).unwrap();
    }
    let placed = e.place_from_template(&template).unwrap();
    assert_eq!(placed, strings.len() - corners.len());
    let got = e.strings().unwrap();
    let eyes = (e.mesh().positions
        [strings.vertices[scheme.index_of("right_eye_outer").unwrap()] as usize]
        - e.mesh().positions
            [strings.vertices[scheme.index_of("left_eye_outer").unwrap()] as usize])
        .norm();
    let mut same = 0;
    for (i, (&g, &w)) in got.vertices.iter().zip(&strings.vertices).enumerate() {
        let d = (e.mesh().positions[g as usize] - e.mesh().positions[w as usize]).norm();
        assert!(
            d < 0.03 * eyes,
            "{}: vertex {g} is {:.3} of the eye-corner distance from {w}",
            e.name(i),
            d / eyes
        );
        same += usize::from(g == w);
    }
    assert!(
        same * 10 >= strings.len() * 8,
        "only {same} of {} strings on the very vertex",
        strings.len()
    );
    // One edit per placed landmark: undo takes the placement back.
    for _ in 0..placed {
        assert!(e.undo());
    }
    assert_eq!(e.done(), corners.len());
}

#[test]
fn strings_of_another_scheme_carry_over_by_landmark_name() {
    let (mut e, strings, _) = sample_template();
    let sparse = e.scheme().clone();
    let mesh = e.mesh().clone();
    let mut imm = StringEditor::new(mesh, Scheme::builtin("imm-73").unwrap());
    let n = imm.tie_by_name(&strings, &sparse).unwrap();
    let shared: Vec<usize> = (0..73)
        .filter(|&i| {
            imm.scheme()
                .point_name(i)
                .is_some_and(|name| sparse.index_of(name).is_some())
        })
        .collect();
    assert!(n >= 8, "only {n} names shared");
    assert_eq!(n, shared.len());
    for i in shared {
        let name = imm.scheme().point_name(i).unwrap().to_string();
        assert_eq!(
            imm.tied()[i],
            Some(strings.vertices[sparse.index_of(&name).unwrap()]),
            "{name}"
        );
    }
    // The same strings again add nothing; the wrong scheme for them is refused.
    assert_eq!(imm.tie_by_name(&strings, &sparse).unwrap(), 0);
    assert!(
        e.tie_by_name(&strings, &Scheme::builtin("imm-73").unwrap())
            .is_err()
    );
}

#[test]
fn a_template_that_does_not_fit_is_refused_with_the_reason() {
    let (mut e, strings, template) = sample_template();
    let err = e
        .place_from_template(&template[1..])
        .unwrap_err()
        .to_string();
    assert!(err.contains("the template has 35 points"), "{err}");
    let err = e.place_from_template(&template).unwrap_err().to_string();
    assert!(err.contains("0 landmarks have a string"), "{err}");
    for i in [10, 19, 22, 26] {
        e.tie(i, strings.vertices[i]).unwrap();
    }
    // A mirrored picture: the tied points cannot be matched by a turn and a scale.
    let mirrored: Vec<_> = template
        .iter()
        .map(|p| nalgebra::Vector2::new(-p.x, p.y))
        .collect();
    let err = e.place_from_template(&mirrored).unwrap_err().to_string();
    assert!(err.contains("does not match the 4 tied landmarks"), "{err}");
    let mut nan = template.clone();
    nan[3].x = f64::NAN;
    let err = e.place_from_template(&nan).unwrap_err().to_string();
    assert!(
        err.contains("template point 3 is not a finite number"),
        "{err}"
    );
    assert_eq!(e.done(), 4, "nothing placed by a refused template");
}
