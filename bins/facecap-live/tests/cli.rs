//! The real `facecap-live` binary's one-line errors (no window is opened). The whole
//! live pipeline runs under Xvfb in the end-to-end test (`tests/pipeline.rs`, which has a
//! face model and a sequence to play).

use std::process::Command;

use facecap_cli::testing::ran;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_facecap-live"));
    // Checked for before anything is loaded; nothing here opens a window.
    c.env("DISPLAY", ":424242");
    c
}

fn sample() -> (String, String) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/puppet");
    (
        root.join("head.obj").display().to_string(),
        root.join("head.strings").display().to_string(),
    )
}

#[test]
fn bad_inputs_are_one_line_errors_before_a_window() {
    let d = tempfile::tempdir().unwrap();
    let (obj, strings) = sample();
    // A model of another scheme than the strings': a synthetic 2D model.
    let spec = facecap_aam::synthetic::SyntheticSpec {
        images: 12,
        levels: 1,
        ..Default::default()
    };
    let set = facecap_aam::synthetic::make_training_set(&spec).unwrap();
    let model = facecap_aam::AamModel::build(
        &set,
        &facecap_aam::settings::BuildSettings {
            levels: 1,
            reference_width: 40,
            channels: facecap_aam::TextureChannels::Grey,
            face_width: 0.0,
            ..Default::default()
        },
        &mut |_, _, _| {},
    )
    .unwrap();
    let mp = d.path().join("m.amf");
    model.save(&mp).unwrap();
    let m = mp.to_str().unwrap();
    let base = |extra: &[&str]| {
        let mut c = bin();
        c.args([m, "--puppet", &obj, "--strings", &strings])
            .args(extra);
        c
    };
    ran(&mut base(&["x.png", "--fps", "10"])).fails_with(2, "landmarks but the model has");
    ran(base(&["x.png"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY"))
    .fails_with(2, "no display: facecap-live opens a window");
    ran(bin().args([
        "missing.amf",
        "--puppet",
        &obj,
        "--strings",
        &strings,
        "x.png",
    ]))
    .fails_with(2, "missing.amf");
    ran(bin().args([m, "--puppet", &obj, "--strings", "nope.strings", "x.png"]))
        .fails_with(2, "nope.strings");
    if !std::path::Path::new("/dev/video0").exists() {
        let r = ran(bin().arg("--list-cameras")).ok();
        assert!(r.stdout.starts_with("no cameras"), "{}", r.stdout);
    }
}
