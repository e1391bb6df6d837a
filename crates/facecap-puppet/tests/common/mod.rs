//! Shared test helpers: the shared data folder and synthetic meshes.
#![allow(dead_code)]

use facecap_mesh::TriMesh;
use facecap_puppet::{Strings, ict};
use nalgebra::Vector3;
use std::path::PathBuf;

/// `../shared/data` (or `$FACECAP_SHARED`).
pub fn shared() -> PathBuf {
    facecap_core::shared::data_dir()
}

/// The path if it exists, else `None` after saying so.
pub fn need(rel: &str) -> Option<PathBuf> {
    facecap_core::shared::shared_path(rel)
}

/// The ICT FaceKit neutral mesh and its iBUG-68 strings, if the kit's mesh and landmark
/// file are there (else `None` after saying which is missing).
pub fn ict_neutral() -> Option<(TriMesh, Strings)> {
    let (Some(obj), Some(_json)) = (
        need("ict-facekit/generic_neutral_mesh.obj"),
        need("ict-facekit/vertex_indices.json"),
    ) else {
        return None;
    };
    let dir = obj.parent().unwrap();
    Some(ict::read_neutral(dir).unwrap())
}

/// A curved `n x n` grid over [0, 1]^2 (a bump in z), counter-clockwise seen from +z.
pub fn grid(n: u32) -> TriMesh {
    let mut pos = Vec::new();
    for y in 0..n {
        for x in 0..n {
            let (u, v) = (x as f64 / (n - 1) as f64, y as f64 / (n - 1) as f64);
            pos.push(Vector3::new(u, v, 0.3 * (3.0 * u).sin() * (2.0 * v).cos()));
        }
    }
    let mut tris = Vec::new();
    for y in 0..n - 1 {
        for x in 0..n - 1 {
            let v = y * n + x;
            tris.push([v, v + 1, v + n + 1]);
            tris.push([v, v + n + 1, v + n]);
        }
    }
    TriMesh::from_triangles(pos, tris).unwrap()
}

/// MediaPipe face-mesh lip loops: outer (right corner, upper lip, left corner, lower lip)
/// and inner, in order.
pub const MP_OUTER: [u32; 20] = [
    61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291, 375, 321, 405, 314, 17, 84, 181, 91, 146,
];
pub const MP_INNER: [u32; 20] = [
    78, 191, 80, 81, 82, 13, 312, 311, 310, 415, 308, 324, 318, 402, 317, 14, 87, 178, 88, 95,
];

/// A 40-point lip scheme for the MediaPipe loops (outer 0..20, inner 20..40).
pub const MP_LIP_SCHEME: &str = r#"
name = "mediapipe-lips"
points = 40
normalisation = [0, 10]
[groups]
outer_lips = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
inner_lips = [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
upper_lip = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30]
lower_lip = [10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 0, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 20]
mouth_corners = [0, 10]
inner_mouth_corners = [20, 30]
"#;

/// The ICT-FaceKit folder and its ARKit basis at the facecap-sparse landmarks, if the
/// kit's mesh and blendshapes are there (else `None` after saying which is missing).
pub fn ict_sparse_basis() -> Option<(PathBuf, facecap_puppet::arkit::ExpressionBasis)> {
    let (dir, mut b) = ict_bases(&["facecap-sparse"])?;
    Some((dir, b.remove(0)))
}

/// The ICT-FaceKit folder and its ARKit bases at the built-in strings of `schemes`
/// (the head read once), or `None` as [`ict_sparse_basis`].
pub fn ict_bases(
    schemes: &[&str],
) -> Option<(PathBuf, Vec<facecap_puppet::arkit::ExpressionBasis>)> {
    let dir = facecap_core::shared::shared_folder(
        "ict-facekit",
        &["generic_neutral_mesh.obj", "blendshapes.tar.gz"],
    )?;
    let head = facecap_puppet::arkit::IctHead::load(&dir).expect("ICT head");
    let bases = schemes
        .iter()
        .map(|scheme| {
            let strings =
                facecap_puppet::arkit::ict_strings(&dir, scheme).expect("built-in strings");
            facecap_puppet::arkit::ExpressionBasis::from_ict_head(&head, &strings)
                .expect("ICT basis")
        })
        .collect();
    Some((dir, bases))
}

/// Asserts that `imm` holds the imm-73 scheme's points and ties each of the 30 landmarks
/// imm-73 shares by name with facecap-sparse to the vertex `sparse` ties it to.
pub fn assert_imm_strings_carry_sparse(imm: &Strings, sparse: &Strings) {
    use facecap_core::scheme::Scheme;
    let (si, ss) = (
        Scheme::builtin("imm-73").unwrap(),
        Scheme::builtin("facecap-sparse").unwrap(),
    );
    assert_eq!((imm.scheme.as_str(), imm.len()), ("imm-73", si.points()));
    let mut shared = 0;
    for (i, n) in si.names().unwrap().iter().enumerate() {
        if let Some(j) = ss.index_of(n) {
            assert_eq!(imm.vertices[i], sparse.vertices[j], "{n}");
            shared += 1;
        }
    }
    assert_eq!(shared, 30);
}
