//! The real binary in a fresh folder.

use std::process::Command;

use facecap_cli::testing::ran;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_face-synth"))
}

#[test]
fn help_documents_every_option() {
    let text = ran(bin().arg("--help")).ok().stdout;
    for opt in [
        "--out",
        "--seed",
        "--head",
        "--ict-dir",
        "--subjects",
        "--expressions",
        "--strength",
        "--mixtures",
        "--rig",
        "--supersampling",
        "--colour",
        "--background",
        "--sequence",
        "--chessboards",
        "--corner-target",
        "--board-supersampling",
        "--no-faces",
        "--export-obj",
        "--clutter-sizes",
        "--clutter-empty",
        "--quiet",
        "--threads",
    ] {
        assert!(text.contains(opt), "--help lacks {opt}");
    }
}

#[test]
fn bad_options_and_missing_ict_kit_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let synth = |args: &[&str]| ran(bin().arg("--out").arg(dir.path()).args(args));
    synth(&["--expressions", "joy"]).fails_with(2, "unknown expression 'joy'");
    synth(&["--supersampling", "0"]).fails_with(2, "--supersampling");
    synth(&["--head", "ict", "--ict-dir", "/nonexistent/kit"])
        .fails_with(2, "/nonexistent/kit/generic_neutral_mesh.obj not found");
    // Without --ict-dir the kit is looked for in the shared data folder the variable names.
    ran(bin()
        .env(facecap_core::shared::SHARED_ENV, "/nonexistent/shared")
        .arg("--out")
        .arg(dir.path())
        .args(["--head", "ict"]))
    .fails_with(
        2,
        "/nonexistent/shared/ict-facekit/generic_neutral_mesh.obj not found",
    );
}

#[test]
fn small_database_and_obj_export() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("head.obj");
    ran(bin()
        .args(["--out"])
        .arg(dir.path())
        .args([
            "--subjects",
            "1",
            "--expressions",
            "neutral,anger",
            "--supersampling",
            "1",
            "--sequence",
            "2",
            "-q",
            "--export-obj",
        ])
        .arg(&obj))
    .ok();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(m["config"]["seed"], 1);
    let files = m["files"].as_array().unwrap();
    for f in files {
        assert!(
            dir.path().join(f.as_str().unwrap()).is_file(),
            "{f} listed but missing"
        );
    }
    assert!(files.iter().any(|f| f == "faces/s00_anger.asf3d"));
    assert!(files.iter().any(|f| f == "sequence/frame_0001.png"));
    let mesh = facecap_mesh_check(&obj);
    assert!(mesh > 3000, "{mesh} faces in the exported .obj");
    // No temporary files are left behind.
    assert!(
        std::fs::read_dir(dir.path().join("faces"))
            .unwrap()
            .all(|e| !e.unwrap().file_name().to_string_lossy().starts_with('.'))
    );
}

fn facecap_mesh_check(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("f "))
        .count()
}
