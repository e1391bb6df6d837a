//! Runs the real `aam-build` binary in a fresh folder on synthetic data.

use std::process::Command;

use facecap_aam::synthetic::{SyntheticSpec, write_training_folder};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aam-build"))
}

#[test]
fn build_describe_eval_and_errors() {
    let d = tempfile::tempdir().unwrap();
    let data = d.path().join("train");
    let spec = SyntheticSpec {
        images: 8,
        ..SyntheticSpec::default()
    };
    write_training_folder(&spec, &data, false).unwrap();
    let model = d.path().join("m.amf");
    let out = bin()
        .args([
            data.to_str().unwrap(),
            "-o",
            model.to_str().unwrap(),
            "--levels",
            "2",
            "--reference-width",
            "48",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(model.is_file());
    // A glob works too, and the config is printed as TOML.
    let out = bin()
        .args([
            &format!("{}/*.asf3d", data.display()),
            "-o",
            d.path().join("g.amf").to_str().unwrap(),
            "--levels",
            "1",
            "--reference-width",
            "40",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = bin()
        .args(["--print-config", "--levels", "2"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("levels = 2") && text.contains("[displacements]"),
        "{text}"
    );
    // describe
    let out = bin()
        .args(["describe", model.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        text.contains("landmarks: 17") && text.contains("level 1:") && text.contains("8 images"),
        "{text}"
    );
    // eval (leave one out) writes the table, CSV and CED plot.
    let ev = d.path().join("eval");
    let out = bin()
        .args([
            "eval",
            data.to_str().unwrap(),
            "--out",
            ev.to_str().unwrap(),
            "--levels",
            "1",
            "--reference-width",
            "40",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["table.md", "fits.csv", "ced.svg"] {
        assert!(ev.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(ev.join("fits.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 8 * 8);
    // Errors: a missing input, a damaged model.
    let out = bin()
        .args(["nope/", "-o", "x.amf"])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope/: no such file or folder"));
    let bytes = std::fs::read(&model).unwrap();
    std::fs::write(d.path().join("cut.amf"), &bytes[..bytes.len() - 10]).unwrap();
    let out = bin()
        .args(["describe", d.path().join("cut.amf").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cut.amf") && err.contains("truncated"),
        "{err}"
    );
    assert!(!d.path().join("x.amf").exists());
    // A reader that goes away (`aam-build describe m.amf | head -c 0`): a quiet end,
    // exit 0, nothing on stderr. The pipe is closed before the model is even read.
    let out =
        facecap_cli::output_with_closed_stdout(bin().args(["describe", model.to_str().unwrap()]))
            .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && err.is_empty(),
        "{:?} {err}",
        out.status
    );
}

#[test]
fn rgb_textures_from_the_command_line() {
    let d = tempfile::tempdir().unwrap();
    let data = d.path().join("train");
    let spec = SyntheticSpec {
        images: 6,
        ..SyntheticSpec::default()
    };
    write_training_folder(&spec, &data, false).unwrap();
    let model = d.path().join("rgb.amf");
    let out = bin()
        .args([
            data.to_str().unwrap(),
            "-o",
            model.to_str().unwrap(),
            "--levels",
            "1",
            "--reference-width",
            "40",
            "--channels",
            "rgb",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = bin()
        .args(["describe", model.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("channels = \"rgb\""), "{text}");
    // Three values per frame pixel.
    let line = text
        .lines()
        .find(|l| l.starts_with("level 0:"))
        .unwrap_or_else(|| panic!("{text}"));
    let nums: Vec<usize> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|t| t.parse().ok())
        .collect();
    // "level 0: frame WxH, S texture samples (P pixels, rgb)"
    assert_eq!(nums.len(), 5, "{line}");
    assert_eq!(nums[3], 3 * nums[4], "{line}");
    assert!(line.ends_with("rgb)"), "{line}");
}
