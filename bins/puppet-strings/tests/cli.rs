//! The command line: a missing mesh, a strings file that does not fit it, and no display
//! each end in one line naming what is wrong, before any window is opened.

use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_puppet-strings"));
    c.env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY");
    c
}

fn one_error(c: &mut Command, what: &str) {
    let out = c.output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("error:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].contains(what), "{err}");
}

#[test]
fn bad_input_and_no_display_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let puppet = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet");
    let mesh = format!("{puppet}/head.obj");
    one_error(
        bin().args(["--mesh", &dir.path().join("none.obj").to_string_lossy()]),
        "none.obj",
    );
    // The ICT head's strings on the sample puppet: they name vertices it has not.
    one_error(
        bin().args([
            "--mesh",
            &mesh,
            "--strings",
            &format!("{puppet}/ict-facekit.strings"),
        ]),
        "does not fit",
    );
    one_error(bin().args(["--mesh", &mesh, "--scheme", "nope"]), "nope");
    one_error(bin().args(["--mesh", &mesh]), "no display");
}

/// `--carry` and `--template` without a window: an IMM (imm-73) puppet from the sample
/// puppet's facecap-sparse strings and one IMM annotation as the frontal template.
#[test]
fn strings_for_another_scheme_from_carried_names_and_a_template() {
    let puppet = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet");
    let template = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/imm-frontal/01_01.asf");
    if !template.exists() {
        eprintln!(
            "skipped: {} is missing (../shared/data)",
            template.display()
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("imm.strings");
    let mesh_path = format!("{puppet}/head.obj");
    let sparse_path = format!("{puppet}/head.strings");
    let run = bin()
        .args([
            "--mesh",
            &mesh_path,
            "--scheme",
            "imm-73",
            "--carry",
            &sparse_path,
        ])
        .arg("--template")
        .arg(&template)
        .arg("-o")
        .arg(&out)
        .arg("--no-window")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("carried over by name"), "{err}");
    let mesh = facecap_mesh::TriMesh::load_obj(&mesh_path).unwrap();
    let imm = facecap_puppet::Strings::read(&out).unwrap();
    let sparse = facecap_puppet::Strings::read(&sparse_path).unwrap();
    assert_eq!((imm.scheme.as_str(), imm.len()), ("imm-73", 73));
    imm.check_mesh(&mesh).unwrap();
    let (si, ss) = (
        facecap_core::scheme::Scheme::builtin("imm-73").unwrap(),
        facecap_core::scheme::Scheme::builtin("facecap-sparse").unwrap(),
    );
    let at = |s: &facecap_puppet::Strings, sc: &facecap_core::scheme::Scheme, name: &str| {
        mesh.positions[s.vertices[sc.index_of(name).unwrap()] as usize]
    };
    for name in ["right_eye_outer", "left_eye_inner", "mouth_left_corner"] {
        assert_eq!(
            at(&imm, &si, name),
            at(&sparse, &ss, name),
            "{name} carried"
        );
    }
    // Placed ones where a face has them: each pupil between its eye's corners, the chin
    // below the mouth, the nose tip between the eyes and the mouth, all on the front.
    let (ro, ri) = (
        at(&imm, &si, "right_eye_outer"),
        at(&imm, &si, "right_eye_inner"),
    );
    let pupil = at(&imm, &si, "right_pupil");
    assert!(
        pupil.x > ro.x.min(ri.x) && pupil.x < ro.x.max(ri.x),
        "{pupil:?}"
    );
    let mouth = at(&imm, &si, "mouth_left_corner");
    let nose = at(&imm, &si, "nose_tip");
    assert!(nose.y < ro.y && nose.y > mouth.y, "nose {nose:?}");
    let chin = at(&imm, &si, "chin");
    assert!(chin.y < mouth.y, "chin {chin:?}");
    let mut v = imm.vertices.clone();
    v.sort_unstable();
    v.dedup();
    assert_eq!(v.len(), 73, "one string a vertex");
    // The same template for the wrong scheme, and no landmarks to align on.
    one_error(
        bin()
            .args(["--mesh", &mesh_path, "--scheme", "facecap-sparse"])
            .arg("--template")
            .arg(&template)
            .arg("--no-window"),
        "the template has 73 points",
    );
    one_error(
        bin()
            .args(["--mesh", &mesh_path, "--scheme", "imm-73"])
            .arg("--template")
            .arg(&template)
            .arg("-o")
            .arg(dir.path().join("x.strings"))
            .arg("--no-window"),
        "needs at least 3",
    );
    assert!(!dir.path().join("x.strings").exists());
}
