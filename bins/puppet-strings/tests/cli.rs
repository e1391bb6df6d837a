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
