//! `puppet-render --window`: without a display it fails clearly; under Xvfb (when
//! installed) it plays the sample puppet and exits 0 after `--exit-after-frames N`.

use facecap_core::shape::{Coordinates, Shape3};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_puppet-render"))
}

fn sample() -> (PathBuf, PathBuf) {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet"));
    (root.join("head.obj"), root.join("head.strings"))
}

/// A take of `n` frames of the sample puppet opening its jaw (written into `dir`, or
/// `$SAMPLE_TAKE_DIR` to keep it).
fn write_take(dir: &Path, n: usize) -> Vec<PathBuf> {
    let dir = std::env::var_os("SAMPLE_TAKE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| dir.to_path_buf());
    std::fs::create_dir_all(&dir).unwrap();
    let (obj, strings) = sample();
    let mesh = facecap_mesh::TriMesh::load_obj(&obj).unwrap();
    let s = facecap_puppet::Strings::read(&strings).unwrap();
    let scheme = facecap_core::scheme::Scheme::builtin("facecap-sparse").unwrap();
    let l = s.l_base(&mesh).unwrap();
    let bb = facecap_mesh::Aabb::of_points(&l).unwrap();
    let lower = scheme.lower_lip().unwrap().to_vec();
    let corners = scheme.mouth_corners().unwrap();
    (0..n)
        .map(|k| {
            let open = 0.08 * bb.size().y * k as f64 / (n.max(2) - 1) as f64;
            let pts: Vec<Vector3<f64>> = l
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let drop = if lower.contains(&i) && !corners.contains(&i) {
                        open
                    } else {
                        0.0
                    };
                    Vector3::new(
                        (320.0 + 4.0 * p.x) / 640.0,
                        (240.0 - 4.0 * (p.y - drop)) / 480.0,
                        -4.0 * p.z,
                    )
                })
                .collect();
            let f = dir.join(format!("take{k:02}.asf3d"));
            facecap_core::formats::write_shape(
                &f,
                &Shape3::from_points(pts, Coordinates::Relative),
            )
            .unwrap();
            f
        })
        .collect()
}

/// Waits for a child at most `limit`, killing it when it runs over.
fn wait_with_timeout(mut child: Child, limit: Duration) -> std::process::Output {
    let start = Instant::now();
    loop {
        match child.try_wait().unwrap() {
            Some(_) => return child.wait_with_output().unwrap(),
            None if start.elapsed() > limit => {
                let _ = child.kill();
                let out = child.wait_with_output().unwrap();
                panic!(
                    "puppet-render --window still running after {limit:?}; stderr:\n{}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            None => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

fn find_on_path(name: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// A private Xvfb server, killed on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_xvfb(exe: &Path) -> Option<Xvfb> {
    // A display number no one else uses (the lock file and socket are free).
    let base = 100 + (std::process::id() % 500);
    for n in base..base + 50 {
        if Path::new(&format!("/tmp/.X{n}-lock")).exists()
            || Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
        {
            continue;
        }
        let mut child = Command::new(exe)
            .args([
                &format!(":{n}"),
                "-screen",
                "0",
                "800x600x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .ok()?;
        let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if socket.exists() {
                return Some(Xvfb {
                    child,
                    display: format!(":{n}"),
                });
            }
            if let Ok(Some(_)) = child.try_wait() {
                break; // lost a race for this display number: try the next
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = child.kill();
        let _ = child.wait();
    }
    None
}

#[test]
fn without_a_display_the_window_fails_clearly() {
    let d = tempfile::tempdir().unwrap();
    let (obj, strings) = sample();
    let frames = write_take(d.path(), 2);
    let out = bin()
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .args([
            "--puppet",
            obj.to_str().unwrap(),
            "--strings",
            strings.to_str().unwrap(),
            "--window",
            "--exit-after-frames",
            "3",
        ])
        .args(&frames)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = wait_with_timeout(out, Duration::from_secs(60));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "no display, yet it succeeded: {err}");
    assert!(
        err.contains("cannot open a window") && err.contains("DISPLAY"),
        "unclear error: {err}"
    );
    // --exit-after-frames without --window is refused.
    let out = bin()
        .args([
            "--puppet",
            obj.to_str().unwrap(),
            "--strings",
            strings.to_str().unwrap(),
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

#[test]
fn the_window_plays_under_xvfb_and_exits_after_n_frames() {
    let Some(xvfb_exe) = find_on_path("Xvfb") else {
        eprintln!("skipping: Xvfb not found on PATH (apt-get install xvfb)");
        return;
    };
    let Some(x) = start_xvfb(&xvfb_exe) else {
        eprintln!("skipping: {} did not start a display", xvfb_exe.display());
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let (obj, strings) = sample();
    let frames = write_take(d.path(), 4);
    let runtime = d.path().join("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    let n = 6; // more than the take: it must loop
    let child = bin()
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .env("XDG_RUNTIME_DIR", &runtime)
        .args([
            "--puppet",
            obj.to_str().unwrap(),
            "--strings",
            strings.to_str().unwrap(),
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
        .args(&frames)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = wait_with_timeout(child, Duration::from_secs(120));
    let err = String::from_utf8_lossy(&out.stderr);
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

/// The take as an `aam-track --stdout` stream: its header lines, then one line per frame.
fn stream_of(frames: &[PathBuf]) -> (Vec<u8>, Vec<Vec<u8>>) {
    use facecap_core::formats::stream::{StreamFrame, StreamWriter};
    let mut all = Vec::new();
    let mut w = StreamWriter::new(&mut all, 36, Some("facecap-sparse")).unwrap();
    for (k, f) in frames.iter().enumerate() {
        let frame = StreamFrame {
            name: format!("take{k:02}"),
            status: "converged".into(),
            reason: None,
            error: 0.01,
            shape: facecap_core::formats::read_shape(f).unwrap(),
            size: None,
        };
        w.frame(&frame, 640, 480).unwrap();
    }
    let text = String::from_utf8(all).unwrap();
    let (mut header, mut lines) = (Vec::new(), Vec::new());
    for l in text.lines() {
        if l.starts_with('#') {
            header.extend_from_slice(format!("{l}\n").as_bytes());
        } else {
            lines.push(format!("{l}\n").into_bytes());
        }
    }
    assert_eq!(lines.len(), frames.len());
    (header, lines)
}

fn private_runtime(dir: &Path) -> PathBuf {
    let runtime = dir.join("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    runtime
}

/// `--stdin --out`: each frame's PNG is written as its line arrives, while the stream is
/// still open (no display needed).
#[test]
fn a_stream_is_rendered_frame_by_frame_as_it_arrives() {
    use std::io::Write;
    let d = tempfile::tempdir().unwrap();
    let (obj, strings) = sample();
    let (header, lines) = stream_of(&write_take(d.path(), 3));
    let out_dir = d.path().join("png");
    let mut child = bin()
        .env("XDG_RUNTIME_DIR", private_runtime(d.path()))
        .args(["--puppet", obj.to_str().unwrap()])
        .args(["--strings", strings.to_str().unwrap()])
        .args([
            "--stdin",
            "--renderer",
            "cpu",
            "--out",
            out_dir.to_str().unwrap(),
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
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
    let out = wait_with_timeout(child, Duration::from_secs(60));
    let err = String::from_utf8_lossy(&out.stderr);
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
    let Some(xvfb_exe) = find_on_path("Xvfb") else {
        eprintln!("skipping: Xvfb not found on PATH (apt-get install xvfb)");
        return;
    };
    let Some(x) = start_xvfb(&xvfb_exe) else {
        eprintln!("skipping: {} did not start a display", xvfb_exe.display());
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let (obj, strings) = sample();
    let (header, lines) = stream_of(&write_take(d.path(), 40));
    let runtime = private_runtime(d.path());
    let run = |n: u32, close_after: Option<usize>| {
        let mut child = bin()
            .env("DISPLAY", &x.display)
            .env_remove("WAYLAND_DISPLAY")
            .env("XDG_RUNTIME_DIR", &runtime)
            .args(["--puppet", obj.to_str().unwrap()])
            .args(["--strings", strings.to_str().unwrap()])
            .args(["--stdin", "--window", "--size", "320x240", "--samples", "1"])
            .args(["--exit-after-frames", &n.to_string()])
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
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
