//! The committed ICT strings file (`data/puppet/ict-facekit.strings`, made from
//! face-synth's landmark map) binds to the real ICT-FaceKit head, and its strings move
//! with their landmarks. Skips when ../shared/data/ict-facekit is absent.

mod common;

use common::need;
use facecap_core::scheme::Scheme;
use facecap_mesh::TriMesh;
use facecap_puppet::strings::Strings;
use facecap_puppet::{DeformKind, IdwOptions, Puppet, RbfOptions};
use nalgebra::Vector3;

const STRINGS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/puppet/ict-facekit.strings"
);

#[test]
fn ict_strings_from_face_synth_map_drive_the_ict_head() {
    let strings = Strings::read(STRINGS).unwrap();
    assert_eq!(strings.scheme, "facecap-sparse");
    let scheme = Scheme::builtin("facecap-sparse").unwrap();
    assert_eq!(strings.len(), scheme.points());
    let Some(obj) = need("ict-facekit/generic_neutral_mesh.obj") else {
        return;
    };
    let mesh = TriMesh::load_obj(obj).unwrap();
    strings.check_mesh(&mesh).unwrap();
    // The outer eye corners are further apart than the mouth corners, and the brows are
    // above the eyes (ICT is y up): the map ties the landmarks to the right places.
    let l = strings.l_base(&mesh).unwrap();
    let [re, le] = scheme.eye_corners_outer().unwrap();
    let [rm, lm] = scheme.mouth_corners().unwrap();
    assert!((l[re] - l[le]).norm() > (l[rm] - l[lm]).norm());
    let brow_y = scheme
        .require("right_eyebrow")
        .unwrap()
        .iter()
        .map(|&i| l[i].y)
        .sum::<f64>()
        / 5.0;
    assert!(brow_y > l[re].y && l[re].y > l[rm].y);
    for kind in [
        DeformKind::Idw(IdwOptions::default()),
        DeformKind::Rbf(RbfOptions::default()),
    ] {
        let puppet = Puppet::bind(mesh.clone(), strings.clone(), Some(&scheme), kind).unwrap();
        let mut t = vec![Vector3::zeros(); strings.len()];
        t[rm] = Vector3::new(0.3, -0.2, 0.1);
        let posed = puppet.pose(&t).unwrap();
        let v = strings.vertices[rm] as usize;
        assert!((posed[v] - mesh.positions[v] - t[rm]).norm() < 1e-4);
        // Strings of other landmarks stay where they are.
        let v0 = strings.vertices[re] as usize;
        assert!((posed[v0] - mesh.positions[v0]).norm() < 1e-4);
    }
}

/// Both committed ICT strings files are face-synth's landmark map, name for name, and
/// the expressive one is the sparse one plus the eight added points.
#[test]
fn ict_strings_files_are_face_synths_landmark_map() {
    let map: serde_json::Value =
        serde_json::from_str(facecap_synth::ict::ICT_LANDMARKS_JSON).expect("landmark map");
    let vertex = |name: &str| -> u32 {
        ["facecap_sparse", "extra"]
            .iter()
            .find_map(|k| map[k][name].as_u64())
            .unwrap_or_else(|| panic!("no {name} in the landmark map")) as u32
    };
    let dir = std::path::Path::new("unused: both are built in");
    for name in ["facecap-sparse", "facecap-expressive"] {
        let strings = facecap_puppet::arkit::ict_strings(dir, name).unwrap();
        let scheme = Scheme::builtin(name).unwrap();
        assert_eq!(strings.scheme, name);
        assert_eq!(strings.len(), scheme.points());
        for (i, n) in scheme.names().unwrap().iter().enumerate() {
            assert_eq!(strings.vertices[i], vertex(n), "{name}: {n}");
        }
    }
    let sparse = facecap_puppet::arkit::ict_strings(dir, "facecap-sparse").unwrap();
    let expressive = facecap_puppet::arkit::ict_strings(dir, "facecap-expressive").unwrap();
    assert_eq!(expressive.vertices[..36], sparse.vertices[..]);
}

/// The ICT head's imm-73 strings (for models of the IMM faces) fit the head, one vertex
/// a landmark, and agree with the facecap-sparse strings on the 30 landmarks the two
/// schemes share by name; the jaw points lie below the mouth corners.
#[test]
fn ict_imm_strings_agree_with_its_sparse_strings() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet");
    let imm = Strings::read(format!("{dir}/ict-facekit-imm73.strings")).unwrap();
    let sparse = Strings::read(STRINGS).unwrap();
    common::assert_imm_strings_carry_sparse(&imm, &sparse);
    let si = Scheme::builtin("imm-73").unwrap();
    let Some(obj) = need("ict-facekit/generic_neutral_mesh.obj") else {
        return;
    };
    let mesh = TriMesh::load_obj(obj).unwrap();
    imm.check_mesh(&mesh).unwrap();
    let l = imm.l_base(&mesh).unwrap();
    let mouth = l[si.index_of("mouth_right_corner").unwrap()].y;
    for n in [
        "jaw_right_2",
        "jaw_right_1",
        "chin",
        "jaw_left_1",
        "jaw_left_2",
    ] {
        assert!(l[si.index_of(n).unwrap()].y < mouth, "{n}");
    }
}
