//! glTF avatars (`facecap_puppet::avatar`): facecap's own `.glb` reads back as the mesh
//! and targets written (sparse accessors, primitives sharing vertices); a hand-made file
//! with a node transform, dense targets, an unindexed primitive and Live Link's
//! PascalCase names is read and driven by name; damaged files are refused with the file
//! named, never a crash.

use facecap_puppet::arkit::ARKIT_NAMES;
use facecap_puppet::avatar::Avatar;
use facecap_puppet::gltf::{MeshPart, MorphMesh, write_glb};
use nalgebra::Vector3;
use serde_json::json;

/// A 4x3 grid, two materials, two ARKit targets and a non-ARKit one.
fn grid() -> MorphMesh {
    let positions: Vec<Vector3<f64>> = (0..12)
        .map(|i| Vector3::new((i % 4) as f64 * 10.0, (i / 4) as f64 * 10.0, 0.5 * i as f64))
        .collect();
    let mut triangles = Vec::new();
    for y in 0..2u32 {
        for x in 0..3u32 {
            let a = y * 4 + x;
            triangles.push([a, a + 1, a + 5]);
            triangles.push([a, a + 5, a + 4]);
        }
    }
    MorphMesh {
        normals: vec![Vector3::new(0.0, 0.0, 1.0); 12],
        positions,
        parts: vec![
            MeshPart {
                name: "skin".into(),
                colour: [0.8, 0.6, 0.5],
                triangles: triangles[..6].to_vec(),
            },
            MeshPart {
                name: "lips".into(),
                colour: [0.7, 0.2, 0.2],
                triangles: triangles[6..].to_vec(),
            },
        ],
        targets: vec![
            (
                "jawOpen".into(),
                vec![(1, [0.0, -2.0, 0.5]), (5, [0.0, -4.0, 1.0])],
            ),
            ("mouthSmileLeft".into(), vec![(3, [1.0, 0.0, 0.0])]),
            ("wink".into(), vec![(7, [0.0, 1.0, 0.0])]),
        ],
        metres_per_unit: 0.01,
        unobserved: vec![],
    }
}

fn arkit(name: &str) -> usize {
    ARKIT_NAMES.iter().position(|n| *n == name).unwrap()
}

#[test]
fn facecaps_own_glb_reads_back_and_drives_by_name() {
    let m = grid();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("head.glb");
    std::fs::write(&path, write_glb(&m, None).unwrap()).unwrap();
    let a = Avatar::read(&path).unwrap();
    // One set of vertices for the two primitives, in metres.
    assert_eq!(a.mesh.positions.len(), 12);
    for (p, q) in a.mesh.positions.iter().zip(&m.positions) {
        assert!((p - q * 0.01).norm() < 1e-6, "{p} {q}");
    }
    assert_eq!(a.mesh.triangles.len(), 12);
    assert_eq!(a.mesh.parts.len(), 2);
    let colour = a.mesh.materials[a.mesh.parts[1].material.unwrap()].diffuse;
    assert!((colour[0] - 0.7).abs() < 1e-6 && (colour[1] - 0.2).abs() < 1e-6);
    let names: Vec<&str> = a.targets.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["jawOpen", "mouthSmileLeft", "wink"]);
    let jaw = &a.targets[0].1;
    assert_eq!(jaw.len(), 2);
    assert_eq!(jaw[1].0, 5);
    assert!((jaw[1].1[1] + 0.04).abs() < 1e-7);
    let r = a.retarget();
    assert_eq!(
        r.driven,
        [(0, arkit("jawOpen")), (1, arkit("mouthSmileLeft"))]
    );
    assert_eq!(r.undriven, ["wink"]);
    assert_eq!(r.missing.len(), 50);
    let mut w = vec![0.0; 52];
    w[arkit("jawOpen")] = 0.5;
    w[arkit("mouthSmileLeft")] = 1.0;
    let p = a.drive(&r, &w);
    let rest = a.rest();
    assert!((p[5][1] - (rest[5][1] - 0.02)).abs() < 1e-6);
    assert!((p[3][0] - (rest[3][0] + 0.01)).abs() < 1e-6);
    assert_eq!(p[7], rest[7], "an undriven target stays still");
    assert_eq!(p[0], rest[0]);
}

/// The bytes of a `.glb` with `json` and binary chunk `bin`.
fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    facecap_puppet::gltf::glb_container(json, bin.to_vec()).unwrap()
}

/// One unindexed triangle, a dense target named `JawOpen`, under a node that moves it by
/// (1, 2, 3) and scales it by 2 inside a parent that turns it 90° about z.
fn hand_made(position_count: usize) -> (serde_json::Value, Vec<u8>) {
    let pos: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let disp: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, -0.25, 0.0]];
    let mut bin = Vec::new();
    for v in pos.iter().chain(&disp) {
        for c in v {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let (s, c) = (
        std::f32::consts::FRAC_1_SQRT_2,
        std::f32::consts::FRAC_1_SQRT_2,
    );
    let json = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"rotation": [0.0, 0.0, s, c], "children": [1]},
            {"mesh": 0, "translation": [1.0, 2.0, 3.0], "scale": [2.0, 2.0, 2.0]}
        ],
        "meshes": [{
            "primitives": [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}]}],
            "extras": {"targetNames": ["JawOpen"]}
        }],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": bin.len()}],
        "accessors": [
            {"bufferView": 0, "byteOffset": 0, "componentType": 5126, "count": position_count, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 0, "byteOffset": 36, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0.0, -0.25, 0.0], "max": [0.0, 0.0, 0.5]}
        ]
    });
    (json, bin)
}

#[test]
fn node_transforms_dense_targets_and_pascal_case_names() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hand.glb");
    let (json, bin) = hand_made(3);
    std::fs::write(&path, glb(&json, &bin)).unwrap();
    let a = Avatar::read(&path).unwrap();
    // World = R_z(90°) (T(1,2,3) S(2)): p -> R (2p + (1,2,3)); R (x, y, z) = (-y, x, z).
    let world = |p: [f64; 3]| Vector3::new(-(2.0 * p[1] + 2.0), 2.0 * p[0] + 1.0, 2.0 * p[2] + 3.0);
    for (got, p) in a
        .mesh
        .positions
        .iter()
        .zip([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    {
        assert!((got - world(p)).norm() < 1e-6, "{got} {:?}", world(p));
    }
    assert_eq!(a.mesh.triangles, [[0, 1, 2]]);
    // Displacements turn and scale with the node, not translate; zero moves are dropped.
    assert_eq!(a.targets.len(), 1);
    let (name, d) = &a.targets[0];
    assert_eq!(name, "JawOpen");
    assert_eq!(d.len(), 2);
    assert_eq!(d[0].0, 1);
    assert!((Vector3::from(d[0].1).cast::<f64>() - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-6);
    assert!((Vector3::from(d[1].1).cast::<f64>() - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-6);
    let r = a.retarget();
    assert_eq!(r.driven, [(0, arkit("jawOpen"))]);
    let mut w = vec![0.0; 52];
    w[arkit("jawOpen")] = 1.0;
    let p = a.drive(&r, &w);
    assert!((p[2][0] - (a.rest()[2][0] + 0.5)).abs() < 1e-6);
}

#[test]
fn damaged_and_empty_files_are_refused_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let err = |p: &std::path::Path| Avatar::read(p).unwrap_err().to_string();
    // An accessor that claims more vertices than its buffer holds.
    let (json, bin) = hand_made(1000);
    let p = write("long.glb", &glb(&json, &bin));
    let e = err(&p);
    assert!(e.contains("long.glb") && e.contains("runs past"), "{e}");
    // Truncated, not glTF, missing.
    let good = {
        let (json, bin) = hand_made(3);
        glb(&json, &bin)
    };
    for (name, bytes) in [
        ("cut.glb", &good[..good.len() - 20]),
        ("text.glb", &b"hello"[..]),
        ("empty.glb", &b""[..]),
    ] {
        let p = write(name, bytes);
        let e = err(&p);
        assert!(e.contains(name), "{e}");
    }
    let e = err(&dir.path().join("absent.glb"));
    assert!(e.contains("absent.glb"), "{e}");
    // A scene without meshes.
    let json = json!({"asset": {"version": "2.0"}, "nodes": [{}], "scenes": [{"nodes": [0]}]});
    let p = write("nomesh.glb", &glb(&json, &[]));
    assert!(err(&p).contains("no triangle meshes"), "{}", err(&p));
    // Every byte of the good file flipped in turn, and every truncation: an error or a
    // mesh, never a crash.
    for i in 0..good.len() {
        let mut b = good.clone();
        b[i] ^= 0xa5;
        let p = write("flip.glb", &b);
        let _ = Avatar::read(&p);
        let p = write("cut.glb", &good[..i]);
        assert!(Avatar::read(&p).is_err());
    }
}
