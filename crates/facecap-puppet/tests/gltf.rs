//! The `.glb` writer (`facecap_puppet::gltf`): what it writes reads back exactly through
//! an independent decoding of the glTF accessors (positions, normals, triangles, sparse
//! morph targets, the animation's keys), with the unused vertices left out; bad input is
//! refused; and when the Khronos validator is installed (`npm install gltf-validator` in
//! the folder `$FACECAP_GLTF_VALIDATOR` names), the ICT head's export has no error and no
//! warning.

use facecap_puppet::gltf::{MeshPart, MorphAnimation, MorphMesh, read_glb, write_glb};
use nalgebra::{UnitQuaternion, Vector3};
use serde_json::Value;

/// A 4x3 grid of vertices (one unused, index 12) with two targets.
fn grid() -> MorphMesh {
    let mut positions: Vec<Vector3<f64>> = (0..12)
        .map(|i| Vector3::new((i % 4) as f64 * 10.0, (i / 4) as f64 * 10.0, 0.5 * i as f64))
        .collect();
    positions.push(Vector3::new(99.0, 99.0, 99.0));
    let mut triangles = Vec::new();
    for y in 0..2u32 {
        for x in 0..3u32 {
            let a = y * 4 + x;
            triangles.push([a, a + 1, a + 5]);
            triangles.push([a, a + 5, a + 4]);
        }
    }
    MorphMesh {
        normals: vec![Vector3::new(0.0, 0.0, 2.0); 13],
        positions,
        // Two materials: the first row of squares and the second.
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
            // The unused vertex and a zero move are dropped.
            (
                "mouthSmileLeft".into(),
                vec![(3, [1.0, 0.0, 0.0]), (9, [0.0; 3]), (12, [5.0, 5.0, 5.0])],
            ),
        ],
        metres_per_unit: 0.01,
        unobserved: vec!["tongueOut".into()],
    }
}

fn anim() -> MorphAnimation {
    MorphAnimation {
        times: vec![0.0, 0.04, 0.08],
        weights: vec![vec![0.0, 0.0], vec![0.5, 0.25], vec![1.0, 1.0]],
        rotations: Some(vec![
            UnitQuaternion::identity(),
            UnitQuaternion::from_euler_angles(0.0, 0.1, 0.0),
            UnitQuaternion::from_euler_angles(0.05, 0.2, 0.0),
        ]),
    }
}

/// An accessor's floats or integers (dense part from its view, then its sparse entries),
/// decoded from the glTF JSON as a reader would.
fn accessor(json: &Value, bin: &[u8], index: usize) -> Vec<f64> {
    let a = &json["accessors"][index];
    let per = match a["type"].as_str().unwrap() {
        "SCALAR" => 1,
        "VEC3" => 3,
        "VEC4" => 4,
        t => panic!("type {t}"),
    };
    let count = a["count"].as_u64().unwrap() as usize;
    let read = |view: &Value, offset: usize, n: usize, comp: u64| -> Vec<f64> {
        let v = &json["bufferViews"][view.as_u64().unwrap() as usize];
        let start = v["byteOffset"].as_u64().unwrap_or(0) as usize + offset;
        assert!(start + 4 * n <= start + v["byteLength"].as_u64().unwrap() as usize);
        (0..n)
            .map(|i| {
                let b: [u8; 4] = bin[start + 4 * i..start + 4 * i + 4].try_into().unwrap();
                match comp {
                    5126 => f32::from_le_bytes(b) as f64,
                    5125 => u32::from_le_bytes(b) as f64,
                    c => panic!("component type {c}"),
                }
            })
            .collect()
    };
    let comp = a["componentType"].as_u64().unwrap();
    let mut out = match a.get("bufferView") {
        Some(v) => read(
            v,
            a["byteOffset"].as_u64().unwrap_or(0) as usize,
            count * per,
            comp,
        ),
        None => vec![0.0; count * per],
    };
    if let Some(s) = a.get("sparse") {
        let n = s["count"].as_u64().unwrap() as usize;
        let idx = read(
            &s["indices"]["bufferView"],
            0,
            n,
            s["indices"]["componentType"].as_u64().unwrap(),
        );
        let val = read(&s["values"]["bufferView"], 0, n * per, comp);
        for (k, i) in idx.iter().enumerate() {
            for c in 0..per {
                out[*i as usize * per + c] = val[k * per + c];
            }
        }
    }
    out
}

#[test]
fn a_written_glb_reads_back_exactly() {
    let (m, a) = (grid(), anim());
    let bytes = write_glb(&m, Some(&a)).expect("glb");
    assert_eq!(bytes.len() % 4, 0);
    let (json, bin) = read_glb(&bytes).expect("reads");
    let prim = &json["meshes"][0]["primitives"][0];
    assert_eq!(
        json["meshes"][0]["extras"]["targetNames"],
        serde_json::json!(["jawOpen", "mouthSmileLeft"])
    );
    assert_eq!(
        json["meshes"][0]["extras"]["unobserved"],
        serde_json::json!(["tongueOut"])
    );
    // Positions in metres; the unused vertex 12 is gone.
    let pos = accessor(
        &json,
        &bin,
        prim["attributes"]["POSITION"].as_u64().unwrap() as usize,
    );
    assert_eq!(pos.len(), 12 * 3);
    for (i, p) in pos.chunks(3).enumerate() {
        let want = m.positions[i] * 0.01;
        for k in 0..3 {
            assert!(
                (p[k] - want[k]).abs() < 1e-7,
                "vertex {i}: {p:?} against {want:?}"
            );
        }
    }
    let pacc = &json["accessors"][prim["attributes"]["POSITION"].as_u64().unwrap() as usize];
    assert_eq!(pacc["min"][0].as_f64(), Some(0.0));
    assert!((pacc["max"][2].as_f64().unwrap() - 0.055).abs() < 1e-7);
    // Normals are unit length.
    let nrm = accessor(
        &json,
        &bin,
        prim["attributes"]["NORMAL"].as_u64().unwrap() as usize,
    );
    assert!(nrm.chunks(3).all(|n| n == [0.0, 0.0, 1.0]));
    // One primitive a part, sharing the vertices and the targets, with its material.
    let prims = json["meshes"][0]["primitives"].as_array().unwrap();
    assert_eq!(prims.len(), 2);
    for (p, part) in prims.iter().zip(&m.parts) {
        let idx = accessor(&json, &bin, p["indices"].as_u64().unwrap() as usize);
        let want: Vec<f64> = part.triangles.iter().flatten().map(|&v| v as f64).collect();
        assert_eq!(idx, want);
        assert_eq!(p["attributes"], prim["attributes"]);
        assert_eq!(p["targets"], prim["targets"]);
        let mat = &json["materials"][p["material"].as_u64().unwrap() as usize];
        assert_eq!(mat["name"], part.name.as_str());
        assert_eq!(
            mat["pbrMetallicRoughness"]["baseColorFactor"][0]
                .as_f64()
                .unwrap() as f32,
            part.colour[0]
        );
    }
    // Targets: dense after decoding, zero where nothing moves.
    let t0 = accessor(
        &json,
        &bin,
        prim["targets"][0]["POSITION"].as_u64().unwrap() as usize,
    );
    assert_eq!(t0.len(), 36);
    assert_eq!(&t0[3..6], &[0.0, -0.02f32 as f64, 0.005f32 as f64]);
    assert_eq!(&t0[15..18], &[0.0, -0.04f32 as f64, 0.01f32 as f64]);
    assert_eq!(t0.iter().filter(|v| **v != 0.0).count(), 4);
    // The target's bounds cover its values and the zeros of the vertices it leaves.
    let t0_acc = &json["accessors"][prim["targets"][0]["POSITION"].as_u64().unwrap() as usize];
    let (lo, hi): (Vec<f64>, Vec<f64>) = (0..3)
        .map(|c| {
            let v = t0.iter().skip(c).step_by(3);
            (
                v.clone().copied().fold(f64::INFINITY, f64::min),
                v.copied().fold(f64::NEG_INFINITY, f64::max),
            )
        })
        .unzip();
    let bound = |k: &str| -> Vec<f64> {
        t0_acc[k]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    assert_eq!(bound("min"), lo);
    assert_eq!(bound("max"), hi);
    let t1_acc = prim["targets"][1]["POSITION"].as_u64().unwrap() as usize;
    assert_eq!(json["accessors"][t1_acc]["sparse"]["count"], 1);
    // The animation: times, 2 weights a key, rotations.
    let an = &json["animations"][0];
    let sampler = |path: &str| {
        let ch = an["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["target"]["path"] == path)
            .unwrap();
        assert_eq!(ch["target"]["node"], 0);
        &an["samplers"][ch["sampler"].as_u64().unwrap() as usize]
    };
    let times = accessor(
        &json,
        &bin,
        sampler("weights")["input"].as_u64().unwrap() as usize,
    );
    assert_eq!(times, [0.0, 0.04f32 as f64, 0.08f32 as f64]);
    let w = accessor(
        &json,
        &bin,
        sampler("weights")["output"].as_u64().unwrap() as usize,
    );
    assert_eq!(w, [0.0, 0.0, 0.5, 0.25, 1.0, 1.0]);
    let q = accessor(
        &json,
        &bin,
        sampler("rotation")["output"].as_u64().unwrap() as usize,
    );
    let want = a.rotations.as_ref().unwrap()[2].coords;
    for k in 0..4 {
        assert!((q[8 + k] - want[k]).abs() < 1e-7);
    }
    // Without a take: no animation.
    let (json, _) = read_glb(&write_glb(&m, None).expect("glb")).expect("reads");
    assert!(json.get("animations").is_none());
}

#[test]
fn bad_meshes_and_takes_are_refused() {
    let err = |m: &MorphMesh, a: Option<&MorphAnimation>| {
        write_glb(m, a).expect_err("refused").to_string()
    };
    let mut m = grid();
    m.parts[1].triangles.push([0, 1, 40]);
    assert!(err(&m, None).contains("40"));
    let mut m = grid();
    m.positions[2].x = f64::NAN;
    assert!(err(&m, None).contains("not finite"));
    let mut m = grid();
    m.targets[0].1.push((1, [0.0, 1.0, 0.0]));
    assert!(err(&m, None).contains("moves twice"));
    let mut a = anim();
    a.times[2] = 0.04;
    assert!(err(&grid(), Some(&a)).contains("increase"));
    let mut a = anim();
    a.weights[1].pop();
    assert!(err(&grid(), Some(&a)).contains("frame 1"));
    // Damaged containers.
    let bytes = write_glb(&grid(), None).expect("glb");
    assert!(read_glb(&bytes[..bytes.len() - 4]).is_err());
    let mut b = bytes.clone();
    b[0] = b'X';
    assert!(read_glb(&b).is_err());
}

/// The ICT head with its 52 ARKit targets and a short take, checked by the Khronos
/// validator (`$FACECAP_GLTF_VALIDATOR`: a folder with `node_modules/gltf-validator`).
#[test]
fn the_ict_head_export_passes_the_khronos_validator() {
    let Some(dir) = facecap_core::shared::shared_folder(
        "ict-facekit",
        &["generic_neutral_mesh.obj", "blendshapes.tar.gz"],
    ) else {
        return;
    };
    let head = facecap_puppet::arkit::IctHead::load(&dir).expect("ICT head");
    let mesh = head.morph_mesh(&["tongueOut"]);
    assert_eq!(mesh.targets.len(), 52);
    let mut w = vec![vec![0.0; 52]; 3];
    w[1][17] = 0.5;
    w[2][17] = 1.0;
    let take = MorphAnimation {
        times: vec![0.0, 0.5, 1.0],
        weights: w,
        rotations: None,
    };
    let bytes = write_glb(&mesh, Some(&take)).expect("glb");
    let Some(validator) = std::env::var_os("FACECAP_GLTF_VALIDATOR") else {
        eprintln!(
            "validator skipped: set FACECAP_GLTF_VALIDATOR to a folder where `npm install gltf-validator` ran"
        );
        return;
    };
    let tmp = tempfile::tempdir().expect("tmp");
    let glb = tmp.path().join("ict.glb");
    std::fs::write(&glb, &bytes).expect("write");
    let script = "const v=require('gltf-validator');const b=new Uint8Array(require('fs').readFileSync(process.argv[1]));v.validateBytes(b).then(r=>{console.log(JSON.stringify(r.issues));}).catch(e=>{console.error(String(e));process.exit(2);});";
    let out = std::process::Command::new("node")
        .arg("-e")
        .arg(script)
        .arg(&glb)
        .env(
            "NODE_PATH",
            std::path::Path::new(&validator).join("node_modules"),
        )
        .output()
        .expect("node runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let issues: Value = serde_json::from_slice(&out.stdout).expect("validator report");
    eprintln!("validator: {issues}");
    assert_eq!(issues["numErrors"], 0, "{issues}");
    assert_eq!(issues["numWarnings"], 0, "{issues}");
}

/// Blender's own glTF importer (`bpy.ops.import_scene.gltf`, background mode) reads the
/// ICT head's export as one mesh with a shape key a target, by ARKit name, and the take
/// as an action keying them. Runs where `blender` is on the PATH (Debian: `apt-get
/// install blender python3-numpy`), else says it is skipped.
#[test]
fn the_ict_head_export_imports_into_blender_with_arkit_shape_keys() {
    let Some(dir) = facecap_core::shared::shared_folder(
        "ict-facekit",
        &["generic_neutral_mesh.obj", "blendshapes.tar.gz"],
    ) else {
        return;
    };
    let found = std::process::Command::new("blender")
        .arg("--version")
        .output();
    if !found.is_ok_and(|o| o.status.success()) {
        eprintln!("Blender import skipped: no `blender` on the PATH");
        return;
    }
    let head = facecap_puppet::arkit::IctHead::load(&dir).expect("ICT head");
    let mesh = head.morph_mesh(&[]);
    let jaw = facecap_puppet::arkit::ARKIT_NAMES
        .iter()
        .position(|n| *n == "jawOpen")
        .unwrap();
    let weights: Vec<Vec<f64>> = (0..5)
        .map(|k| {
            let mut w = vec![0.0; 52];
            w[jaw] = k as f64 / 4.0;
            w
        })
        .collect();
    let take = MorphAnimation {
        times: (0..5).map(|k| k as f64 / 24.0).collect(),
        weights,
        rotations: None,
    };
    let tmp = tempfile::tempdir().expect("tmp");
    let glb = tmp.path().join("ict.glb");
    std::fs::write(&glb, write_glb(&mesh, Some(&take)).expect("glb")).expect("write");
    // Debian bookworm's Blender 3.4 importer still uses numpy.bool, gone in numpy 1.24.
    let script = r#"
import json, sys, numpy
if not hasattr(numpy, "bool"):
    numpy.bool = bool
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[sys.argv.index("--") + 1])
ob = [o for o in bpy.data.objects if o.type == "MESH"][0]
keys = ob.data.shape_keys
act = keys.animation_data.action
jaw = [f for f in act.fcurves if f.data_path == 'key_blocks["jawOpen"].value'][0]
print("RESULT " + json.dumps({
    "vertices": len(ob.data.vertices),
    "keys": [k.name for k in keys.key_blocks],
    "fcurves": len(act.fcurves),
    "jaw": [[k.co[0], k.co[1]] for k in jaw.keyframe_points],
}))
"#;
    let out = std::process::Command::new("blender")
        .args(["-b", "--factory-startup", "--python-expr", script, "--"])
        .arg(&glb)
        .output()
        .expect("blender runs");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap_or_else(|| {
            panic!(
                "no result from Blender:\n{text}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    let r: Value = serde_json::from_str(line).expect("result");
    eprintln!(
        "Blender: {} vertices, {} shape keys, {} curves",
        r["vertices"],
        r["keys"].as_array().unwrap().len(),
        r["fcurves"]
    );
    let keys: Vec<&str> = r["keys"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k.as_str().unwrap())
        .collect();
    assert_eq!(keys[0], "Basis");
    assert_eq!(keys[1..], facecap_puppet::arkit::ARKIT_NAMES);
    assert_eq!(r["fcurves"], 52);
    // jawOpen keyed 0, 0.25, ... 1 at frames 0..4 (24 fps).
    let jaw = r["jaw"].as_array().unwrap();
    assert_eq!(jaw.len(), 5);
    for (k, p) in jaw.iter().enumerate() {
        assert!((p[0].as_f64().unwrap() - k as f64).abs() < 1e-3, "{p}");
        assert!(
            (p[1].as_f64().unwrap() - k as f64 / 4.0).abs() < 1e-6,
            "{p}"
        );
    }
}
