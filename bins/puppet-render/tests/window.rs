//! `puppet-render --window`: without a display it fails clearly; under Xvfb (when
//! installed) it plays the sample puppet and exits 0 after `--exit-after-frames N`.

mod common;

use common::*;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

#[test]
fn without_a_display_the_window_fails_clearly() {
    let d = tempfile::tempdir().unwrap();
    let frames = write_take(d.path(), 2);
    let mut cmd = on_sample();
    cmd.env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .args(["--window", "--exit-after-frames", "3"])
        .args(&frames);
    let (out, err) = finish(spawn_quiet(&mut cmd), 60);
    assert!(!out.status.success(), "no display, yet it succeeded: {err}");
    assert!(
        err.contains("cannot open a window") && err.contains("DISPLAY"),
        "unclear error: {err}"
    );
    // --exit-after-frames without --window is refused.
    let out = on_sample()
        .args([
            "--pc2",
            d.path().join("x.pc2").to_str().unwrap(),
            "--exit-after-frames",
            "3",
        ])
        .args(&frames)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("only applies to --window"));
}

/// Starts `cmd` with its standard output dropped and its standard error captured.
fn spawn_quiet(cmd: &mut Command) -> Child {
    cmd.stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits at most `seconds` for `child` to end: its output and its standard error as text.
fn finish(child: Child, seconds: u64) -> (Output, String) {
    let out = wait_with_timeout(child, Duration::from_secs(seconds));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    (out, err)
}

/// A private Xvfb display, or `None` (with a message) where Xvfb is missing or fails.
fn xvfb() -> Option<Xvfb> {
    let Some(exe) = find_on_path("Xvfb") else {
        eprintln!("skipping: Xvfb not found on PATH (apt-get install xvfb)");
        return None;
    };
    let x = start_xvfb(&exe);
    if x.is_none() {
        eprintln!("skipping: {} did not start a display", exe.display());
    }
    x
}

/// The tool on the sample puppet in display `x`, with a private runtime folder.
fn on_display(x: &Xvfb, runtime: &std::path::Path) -> Command {
    let mut c = on_sample();
    c.env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .env("XDG_RUNTIME_DIR", runtime);
    c
}

/// The tool on the sample puppet.
fn on_sample() -> Command {
    let (obj, strings) = sample();
    let mut c = bin();
    c.args(["--puppet", obj.to_str().unwrap()])
        .args(["--strings", strings.to_str().unwrap()]);
    c
}

#[test]
fn the_window_plays_under_xvfb_and_exits_after_n_frames() {
    let Some(x) = xvfb() else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let frames = write_take(d.path(), 4);
    let runtime = private_runtime(d.path());
    let n = 6; // more than the take: it must loop
    let mut cmd = on_display(&x, &runtime);
    cmd.args([
        "--window",
        "--size",
        "320x240",
        "--samples",
        "1",
        "--fps",
        "50",
        "--markers",
        "--exit-after-frames",
        &n.to_string(),
    ])
    .args(&frames);
    let (out, err) = finish(spawn_quiet(&mut cmd), 120);
    if !out.status.success() && err.contains("no graphics adapter") {
        eprintln!("skipping: {err}");
        return;
    }
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains(&format!("window closed after {n} drawn frames")),
        "{err}"
    );
}

/// `--stdin --out`: each frame's PNG is written as its line arrives, while the stream is
/// still open (no display needed).
#[test]
fn a_stream_is_rendered_frame_by_frame_as_it_arrives() {
    use std::io::Write;
    let d = tempfile::tempdir().unwrap();
    let (header, lines) = stream_of(&write_take(d.path(), 3));
    let out_dir = d.path().join("png");
    let mut cmd = on_sample();
    cmd.env("XDG_RUNTIME_DIR", private_runtime(d.path()))
        .args([
            "--stdin",
            "--renderer",
            "cpu",
            "--out",
            out_dir.to_str().unwrap(),
        ])
        .stdin(Stdio::piped());
    let mut child = spawn_quiet(&mut cmd);
    let mut stdin = child.stdin.take().unwrap();
    stdin.write_all(&header).unwrap();
    for (k, line) in lines.iter().enumerate() {
        stdin.write_all(line).unwrap();
        stdin.flush().unwrap();
        // The frame's picture appears before the next line is even written.
        let png = out_dir.join(format!("take{k:02}.png"));
        let start = Instant::now();
        while !png.exists() {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "{} not written while the stream is open",
                png.display()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let next = out_dir.join(format!("take{:02}.png", k + 1));
        assert!(!next.exists());
    }
    drop(stdin);
    let (out, err) = finish(child, 60);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("3 frames"), "{err}");
}

/// `aam-track --stdout | puppet-render --stdin --window`: the window plays the stream
/// live, drawing frames while the stream is still open; closing the window (here after N
/// drawn frames) before the stream ends stops with exit code 1 and says what it did.
/// When the stream ends first, the window goes on playing the whole take, looping at the
/// rate the stream's header gives.
#[test]
fn the_window_plays_a_stream_live() {
    use std::io::Write;
    let Some(x) = xvfb() else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let (header, lines) = stream_of(&write_take(d.path(), 40));
    let runtime = private_runtime(d.path());
    let run = |n: u32, close_after: Option<usize>| {
        let mut cmd = on_display(&x, &runtime);
        cmd.args(["--stdin", "--window", "--size", "320x240", "--samples", "1"])
            .args(["--exit-after-frames", &n.to_string()])
            .stdin(Stdio::piped());
        let mut child = spawn_quiet(&mut cmd);
        let mut stdin = child.stdin.take().unwrap();
        let (header, lines) = (header.clone(), lines.clone());
        // Frames every 30 ms; with `close_after`, the stream ends after that many, else
        // it stays open (the writer stops when the reader is gone).
        let writer = std::thread::spawn(move || {
            if stdin.write_all(&header).is_err() || stdin.write_all(b"#% fps 40\n").is_err() {
                return;
            }
            for (k, line) in lines.iter().cycle().enumerate() {
                if close_after == Some(k) || k > 2000 {
                    return;
                }
                if stdin.write_all(line).and_then(|_| stdin.flush()).is_err() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(30));
            }
        });
        let out = wait_with_timeout(child, Duration::from_secs(120));
        let _ = writer.join();
        out
    };
    let out = run(5, None);
    let err = String::from_utf8_lossy(&out.stderr);
    if err.contains("no graphics adapter") {
        eprintln!("skipping: {err}");
        return;
    }
    assert!(err.contains("playing the stream live"), "{err}");
    assert!(err.contains("window closed after 5 drawn frames"), "{err}");
    assert!(
        err.contains("closed before the stream ended: stopping after"),
        "{err}"
    );
    assert_eq!(out.status.code(), Some(1), "{err}");
    // A stream of 3 frames that ends: the window then loops over them until N frames.
    let out = run(12, Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("window closed after 12 drawn frames"), "{err}");
    assert!(err.contains("puppet-render: 3 frames"), "{err}");
    // It then loops at the stream's own rate.
    assert!(
        err.contains("the stream ended after 3 frames; playing them at 40 fps"),
        "{err}"
    );
}
