//! Runs the real `aam-build` binary in a fresh folder on synthetic data.

use std::path::Path;
use std::process::Command;

use facecap_aam::synthetic::{SyntheticSpec, write_training_folder};
use facecap_cli::testing::{Ran, ran};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aam-build"))
}

fn run(args: &[&str]) -> Ran {
    ran(bin().args(args))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A synthetic training folder of `images` faces in `dir/train`.
fn training(dir: &Path, images: usize) -> std::path::PathBuf {
    let data = dir.join("train");
    let spec = SyntheticSpec {
        images,
        ..SyntheticSpec::default()
    };
    write_training_folder(&spec, &data, false).unwrap();
    data
}

#[test]
fn build_describe_eval_and_errors() {
    let d = tempfile::tempdir().unwrap();
    let data = training(d.path(), 8);
    let model = d.path().join("m.amf");
    let small = ["--reference-width", "40", "--levels", "1", "-q"];
    run(&[
        s(&data),
        "-o",
        s(&model),
        "--levels",
        "2",
        "--reference-width",
        "48",
        "-q",
    ])
    .ok();
    assert!(model.is_file());
    // A glob works too, and the config is printed as TOML.
    let glob = format!("{}/*.asf3d", data.display());
    run(&[
        &[glob.as_str(), "-o", s(&d.path().join("g.amf"))],
        &small[..],
    ]
    .concat())
    .ok();
    // A symbolic link as the output is written through: the link stays, its target is
    // the model (the link used to be replaced by a file).
    let real = d.path().join("real.amf");
    let link = d.path().join("link.amf");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    run(&[&[glob.as_str(), "-o", s(&link)], &small[..]].concat()).ok();
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    run(&["describe", s(&real)]).ok();
    let r = run(&["--print-config", "--levels", "2"]).ok();
    assert!(
        r.stdout.contains("levels = 2") && r.stdout.contains("[displacements]"),
        "{}",
        r.stdout
    );
    // describe
    let r = run(&["describe", s(&model)]).ok();
    assert!(
        r.stdout.contains("landmarks: 17")
            && r.stdout.contains("level 1:")
            && r.stdout.contains("8 images"),
        "{}",
        r.stdout
    );
    // eval (leave one out) writes the table, CSV and CED plot.
    let ev = d.path().join("eval");
    run(&[&["eval", s(&data), "--out", s(&ev)], &small[..]].concat()).ok();
    for f in ["table.md", "fits.csv", "ced.svg"] {
        assert!(ev.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(ev.join("fits.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 8 * 8);
    // Another fitter, named in the table's title; an unknown one lists the names.
    let po = d.path().join("eval-po");
    let args = ["eval", s(&data), "--out", s(&po), "--fitter", "project-out"];
    run(&[&args[..], &["--title", "project-out fits"], &small[..]].concat()).ok();
    let table = std::fs::read_to_string(po.join("table.md")).unwrap();
    assert!(table.contains("project-out fits"), "{table}");
    let po_csv = std::fs::read_to_string(po.join("fits.csv")).unwrap();
    assert_eq!(po_csv.lines().count(), 1 + 8 * 8);
    // Same starts (initial error, column 4), other fits (pt-pt, column 5).
    let column = |text: &str, k: usize| -> Vec<String> {
        text.lines()
            .skip(1)
            .map(|l| l.split(',').nth(k).unwrap().to_string())
            .collect()
    };
    assert_eq!(column(&po_csv, 4), column(&csv, 4));
    assert_ne!(
        column(&po_csv, 5),
        column(&csv, 5),
        "the fitter made no difference"
    );
    run(&[
        &["eval", s(&data), "--out", s(&po), "--fitter", "aic"],
        &small[..],
    ]
    .concat())
    .fails_with(2, "unknown fitter `aic`: one of combined, project-out");
    // Errors: a missing input, a damaged model.
    ran(bin().args(["nope/", "-o", "x.amf"]).current_dir(d.path()))
        .fails_with(2, "nope/: no such file or folder");
    // A missing scheme file: named once, with its cause once.
    let r = ran(bin()
        .args([s(&data), "--scheme", "nosuch.toml", "-o", "x.amf"])
        .current_dir(d.path()))
    .fails_with(2, "cannot read scheme file nosuch.toml: ");
    assert_eq!(r.stderr.matches("nosuch.toml").count(), 1, "{}", r.stderr);
    let bytes = std::fs::read(&model).unwrap();
    let cut = d.path().join("cut.amf");
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    run(&["describe", s(&cut)])
        .fails_with(2, "cut.amf")
        .says("truncated");
    assert!(!d.path().join("x.amf").exists());
    // A reader that goes away (`aam-build describe m.amf | head -c 0`): a quiet end,
    // exit 0, nothing on stderr. The pipe is closed before the model is even read.
    facecap_cli::testing::ran_with_closed_stdout(bin().args(["describe", s(&model)])).quiet();
}

#[test]
fn rgb_textures_from_the_command_line() {
    let d = tempfile::tempdir().unwrap();
    let data = training(d.path(), 6);
    let model = d.path().join("rgb.amf");
    run(&[
        s(&data),
        "-o",
        s(&model),
        "--levels",
        "1",
        "--reference-width",
        "40",
        "--channels",
        "rgb",
        "-q",
    ])
    .ok();
    let text = run(&["describe", s(&model)]).ok().stdout;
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

/// The same training file given three times says so (it ended in "samples have
/// dimension 0").
#[test]
fn the_same_file_three_times_says_it_counts_once() {
    let d = tempfile::tempdir().unwrap();
    let data = training(d.path(), 2);
    let one = std::fs::read_dir(&data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "asf3d"))
        .unwrap();
    let o = d.path().join("m.amf");
    run(&[s(&one), s(&one), s(&one), "-o", s(&o)])
        .fails_with(2, "the 3 inputs name 1 distinct training file(s)");
}

/// A file name that is not UTF-8 is an error in one line with exit code 2 (it panicked,
/// 101, reading the arguments), in the build and in `describe`.
#[test]
fn a_file_name_that_is_not_utf8_is_a_clean_error() {
    use std::os::unix::ffi::OsStrExt;
    let name = std::ffi::OsStr::from_bytes(b"/nonexistent/\xff\xfe.amf");
    ran(bin().arg(name).args(["-o", "/nonexistent/m.amf"])).fails_with(2, "invalid UTF-8");
    ran(bin().arg("describe").arg(name)).fails_with(2, "No such file");
}
