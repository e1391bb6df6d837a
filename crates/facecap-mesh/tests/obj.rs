//! OBJ reading/writing, normals, adjacency and ray casting against known answers.

use facecap_mesh::{Adjacency, MeshError, Ray, TriMesh, UNREACHED};
use nalgebra::Vector3;
use std::path::PathBuf;

fn shared() -> PathBuf {
    facecap_core::shared::data_dir()
}

const CUBE: &str = "\
mtllib cube.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
o bottom
usemtl red
f 1/1 4/4 3/3 2/2
o rest
usemtl blue
f 5/1 6/2 7/3 8/4
f 1 2 6 5
f 2 3 7 6
usemtl red
f 3 4 8 7
f 4 1 5 -1
";

/// [`CUBE`] and its material library written to a new folder, and the cube read back.
fn load_cube() -> (tempfile::TempDir, TriMesh) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("cube.obj"), CUBE).unwrap();
    std::fs::write(
        dir.path().join("cube.mtl"),
        "newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\n",
    )
    .unwrap();
    let m = TriMesh::load_obj(dir.path().join("cube.obj")).unwrap();
    (dir, m)
}

#[test]
fn cube_parts_materials_and_normals() {
    let (_dir, m) = load_cube();
    assert_eq!(m.vertex_count(), 8);
    assert_eq!(m.triangle_count(), 12);
    let names: Vec<_> = m
        .parts
        .iter()
        .map(|p| (p.name.as_str(), p.triangles.clone()))
        .collect();
    assert_eq!(
        names,
        vec![("bottom", 0..2), ("rest", 2..8), ("rest", 8..12)]
    );
    assert_eq!(m.materials.len(), 2);
    assert_eq!(m.part_colour(&m.parts[0]), [1.0, 0.0, 0.0]);
    assert_eq!(m.part_colour(&m.parts[1]), [0.0, 0.0, 1.0]);
    assert_eq!(m.part_colour(&m.parts[2]), [1.0, 0.0, 0.0]);
    // Not every face has texture coordinates: none are kept per triangle.
    assert!(m.triangle_texcoords.is_none());
    // Closed cube, outward faces: each corner normal points away from the centre in all
    // three axes. Corner 0 lies in both triangles of the bottom (-z) and front (-y) faces
    // but in one of the two triangles of the -x face: area weighting gives (-1, -2, -2)/3.
    let n = m.normals.as_ref().unwrap();
    let c = Vector3::new(0.5, 0.5, 0.5);
    for (p, nv) in m.positions.iter().zip(n) {
        assert!((nv.norm() - 1.0).abs() < 1e-12);
        for k in 0..3 {
            assert!(
                nv[k] * (p[k] - c[k]) > 0.1,
                "normal {nv} at {p} not outward"
            );
        }
    }
    let n0 = n[0];
    assert!(
        (n0 - Vector3::new(-1.0, -2.0, -2.0) / 3.0).norm() < 1e-12,
        "{n0}"
    );
    assert!(m.boundary_edges().is_empty());
    assert_eq!(m.edges().len(), 18);
    let bb = m.bounding_box().unwrap();
    assert_eq!(bb.size(), Vector3::new(1.0, 1.0, 1.0));
    assert_eq!(bb.center(), c);
}

#[test]
fn write_read_round_trip() {
    let (dir, m) = load_cube();
    let out = dir.path().join("again.obj");
    m.write_obj(&out).unwrap();
    assert!(dir.path().join("again.mtl").exists());
    let r = TriMesh::load_obj(&out).unwrap();
    assert_eq!(r.positions, m.positions);
    assert_eq!(r.triangles, m.triangles);
    assert_eq!(r.materials, m.materials);
    assert_eq!(
        r.parts
            .iter()
            .map(|p| p.triangles.clone())
            .collect::<Vec<_>>(),
        m.parts
            .iter()
            .map(|p| p.triangles.clone())
            .collect::<Vec<_>>()
    );
    let (a, b) = (r.normals.unwrap(), m.normals.unwrap());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).norm() < 1e-12);
    }
}

#[test]
fn bad_files_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("points.obj");
    std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    let e = TriMesh::load_obj(&p).unwrap_err();
    assert!(matches!(e, MeshError::NoFaces { vertices: 3, .. }), "{e}");
    assert!(e.to_string().contains("points.obj") && e.to_string().contains("no faces"));

    let e = TriMesh::parse_obj("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "x.obj", None).unwrap_err();
    let s = e.to_string();
    assert!(
        s.starts_with("x.obj:3:") && s.contains("out of range"),
        "{s}"
    );

    let e = TriMesh::parse_obj("v 0 zero 0\n", "y.obj", None).unwrap_err();
    assert!(e.to_string().starts_with("y.obj:1:"), "{e}");

    let e = TriMesh::parse_obj("v 0 0 0\nv 1 0 0\nf 1 2\n", "z.obj", None).unwrap_err();
    assert!(e.to_string().contains("at least 3"), "{e}");

    let e = TriMesh::load_obj(dir.path().join("missing.obj")).unwrap_err();
    assert!(matches!(e, MeshError::Io(_)) && e.to_string().contains("missing.obj"));

    assert!(TriMesh::from_triangles(vec![Vector3::zeros()], vec![[0, 0, 1]]).is_err());
}

#[test]
fn adjacency_bfs_and_paths_on_a_strip() {
    // A strip of 4 squares: vertices 0..5 bottom, 5..10 top.
    let mut pos = Vec::new();
    for y in 0..2 {
        for x in 0..5 {
            pos.push(Vector3::new(x as f64, y as f64, 0.0));
        }
    }
    let mut tris = Vec::new();
    for x in 0..4u32 {
        tris.push([x, x + 1, x + 6]);
        tris.push([x, x + 6, x + 5]);
    }
    let mut m = TriMesh::from_triangles(pos, tris).unwrap();
    let adj = Adjacency::from_mesh(&m);
    assert_eq!(adj.neighbours(0), &[1, 5, 6]);
    assert_eq!(adj.degree(6), 4);
    assert_eq!(adj.neighbours(6), &[0, 1, 5, 7]);
    assert_eq!(adj.bfs_hops(&[0]), vec![0, 1, 2, 3, 4, 1, 1, 2, 3, 4]);
    let d = adj.edge_path_distances(&m.positions, &[0], None);
    assert!((d[9] - (3.0 + 2f64.sqrt())).abs() < 1e-12);
    let d = adj.edge_path_distances(&m.positions, &[0], Some(1.5));
    assert!(d[2].is_infinite() && d[6] == 2f64.sqrt());
    assert_eq!(m.boundary_edges().len(), 10);
    // Cut the strip in two: the halves are no longer connected.
    let removed = m.retain_triangles(|t, _| t != 2 && t != 3);
    assert_eq!(removed, 2);
    let adj = Adjacency::from_mesh(&m);
    let h = adj.bfs_hops(&[0]);
    assert_eq!(h[6], 1);
    assert_eq!(h[2], UNREACHED);
    assert_eq!(h[9], UNREACHED);
    assert_eq!(
        Adjacency::from_mesh(&m).components()[7],
        Adjacency::from_mesh(&m).components()[3]
    );
    assert_eq!(m.parts[0].triangles, 0..6);
}

#[test]
fn raycast_hits_nearest_triangle() {
    // Two parallel squares at z = 0 and z = 1.
    let pos = vec![
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(1.0, 1.0, 0.0),
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(1.0, 0.0, 1.0),
        Vector3::new(1.0, 1.0, 1.0),
        Vector3::new(0.0, 1.0, 1.0),
    ];
    let m = TriMesh::from_triangles(pos, vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]).unwrap();
    let ray = Ray {
        origin: Vector3::new(0.8, 0.2, 5.0),
        direction: Vector3::new(0.0, 0.0, -2.0),
    };
    let h = m.raycast(&ray).unwrap();
    assert_eq!(h.triangle, 2);
    assert!((h.t - 2.0).abs() < 1e-12);
    assert!((h.point - Vector3::new(0.8, 0.2, 1.0)).norm() < 1e-12);
    let b = h.barycentric;
    assert!((b[0] - 0.2).abs() < 1e-12 && (b[1] - 0.6).abs() < 1e-12 && (b[2] - 0.2).abs() < 1e-12);
    let miss = Ray {
        origin: Vector3::new(2.0, 0.2, 5.0),
        direction: Vector3::new(0.0, 0.0, -1.0),
    };
    assert!(m.raycast(&miss).is_none());
    assert!((ray.distance_to_point(&Vector3::new(1.8, 0.2, 0.0)) - 1.0).abs() < 1e-12);
}

#[test]
fn ict_and_mediapipe_load_with_file_numbering() {
    let ict = shared().join("ict-facekit/generic_neutral_mesh.obj");
    let mp = shared().join("mediapipe-face/canonical_face_model.obj");
    if !ict.exists() || !mp.exists() {
        eprintln!("skipping: {} or {} is missing", ict.display(), mp.display());
        return;
    }
    let m = TriMesh::load_obj(&ict).unwrap();
    assert_eq!(m.vertex_count(), 26719);
    // The ICT README: 26384 polygons (quads and triangles).
    assert!(m.triangle_count() > 26384);
    assert_eq!(m.materials.len(), 12);
    assert!(m.materials.iter().any(|x| x.name == "M_Face"));
    assert!(m.triangle_texcoords.is_some());
    // First v line of the file is vertex 0.
    let first = std::fs::read_to_string(&ict).unwrap();
    let l = first.lines().find(|l| l.starts_with("v ")).unwrap();
    let xs: Vec<f64> = l
        .split_whitespace()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(m.positions[0], Vector3::new(xs[0], xs[1], xs[2]));
    let p = TriMesh::load_obj(&mp).unwrap();
    assert_eq!(p.vertex_count(), 468);
    assert_eq!(p.triangle_count(), 898);
}
