//! What the puppet-render tests share: the binary, the sample puppet and takes of it,
//! streams, a private runtime folder, a bounded wait and a private Xvfb display.
#![allow(dead_code)] // each test file uses a part

use facecap_core::shape::{Coordinates, Shape3};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_puppet-render"))
}

pub fn sample() -> (PathBuf, PathBuf) {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/puppet"));
    (root.join("head.obj"), root.join("head.strings"))
}

/// A take of `n` frames of the sample puppet opening its jaw (written into `dir`, or
/// `$SAMPLE_TAKE_DIR` to keep it).
pub fn write_take(dir: &Path, n: usize) -> Vec<PathBuf> {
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
pub fn wait_with_timeout(mut child: Child, limit: Duration) -> std::process::Output {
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

pub fn find_on_path(name: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// A private Xvfb server, killed on drop.
pub struct Xvfb {
    child: Child,
    pub display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn start_xvfb(exe: &Path) -> Option<Xvfb> {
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

/// The take as an `aam-track --stdout` stream: its header lines, then one line per frame.
pub fn stream_of(frames: &[PathBuf]) -> (Vec<u8>, Vec<Vec<u8>>) {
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
            time: None,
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

pub fn private_runtime(dir: &Path) -> PathBuf {
    let runtime = dir.join("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    runtime
}
