//! Shared helpers of facecap's end-to-end regression tests (`tests/pipeline.rs`).
//!
//! This package owns no pipeline code: it runs the real binaries (face-synth,
//! stereo-annotate, aam-build, aam-track, puppet-render) on a reduced synthetic sample and
//! measures their outputs against face-synth's ground truth. The helpers here locate the
//! binaries, run them, read shapes and ground-truth files in comparable units, summarise
//! errors, and compare or re-bless golden shape files.
//!
//! ```no_run
//! let face_synth = facecap_e2e::binary("face-synth");
//! let dir = std::env::temp_dir().join("facecap-e2e-example");
//! facecap_e2e::run_tool(&face_synth, &["--out", dir.to_str().unwrap(), "--subjects", "1", "-q"]);
//! ```

use facecap_core::Coordinates;
use facecap_core::shape::Shape3;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Width of face-synth's images (relative coordinates are multiplied by it).
pub const IMAGE_WIDTH: f64 = 640.0;
/// Height of face-synth's images.
pub const IMAGE_HEIGHT: f64 = 480.0;

/// face-synth's seven expressions, in its order (the sample database's file names).
pub const EXPRESSIONS: [&str; 7] = [
    "neutral",
    "happiness",
    "sadness",
    "fear",
    "anger",
    "surprise",
    "disgust",
];

/// The folders a workspace binary may be in: the profile folder the running test lives in
/// (`target/debug/deps/pipeline-xxxx` gives `target/debug`), then `$CARGO_TARGET_DIR/debug`.
pub fn bin_dirs() -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Ok(exe) = std::env::current_exe() {
        let mut d = exe.parent().map(Path::to_path_buf);
        if d.as_ref().is_some_and(|p| p.ends_with("deps")) {
            d = d.and_then(|p| p.parent().map(Path::to_path_buf));
        }
        dirs.extend(d);
    }
    if let Some(t) = std::env::var_os("CARGO_TARGET_DIR") {
        dirs.push(PathBuf::from(t).join("debug"));
    }
    dirs
}

/// The path of the workspace binary `name`; panics with the command to build it when it
/// is in none of [`bin_dirs`].
pub fn binary(name: &str) -> PathBuf {
    let file = format!("{name}{}", std::env::consts::EXE_SUFFIX);
    let dirs = bin_dirs();
    for d in &dirs {
        let p = d.join(&file);
        if p.is_file() {
            return p;
        }
    }
    panic!(
        "binary '{name}' not found in {:?}: run `cargo test --workspace` (or \
         `cargo build --workspace --bins` before `cargo test -p facecap-e2e`)",
        dirs
    );
}

/// Runs `aam-track MODEL --out OUT --independent FRAMES -q`: every frame of `frames` (a
/// folder or a glob) searched on its own, as unrelated photos.
pub fn track_independent(model: &Path, frames: &str, out: &Path) -> String {
    let text = |p: &Path| p.to_str().expect("test paths are UTF-8").to_string();
    run_tool(
        &binary("aam-track"),
        &[
            &text(model),
            "--out",
            &text(out),
            "--independent",
            frames,
            "-q",
        ],
    )
}

/// Runs `exe` with `args`; panics with the command line, the exit status and its output
/// when it fails. Returns standard error (progress and warnings) and prints the time taken.
pub fn run_tool(exe: &Path, args: &[&str]) -> String {
    let start = Instant::now();
    let out = Command::new(exe)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", exe.display()));
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    if !out.status.success() {
        panic!(
            "{} {} failed ({}):\nstdout:\n{}\nstderr:\n{}",
            exe.display(),
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stdout),
            stderr
        );
    }
    eprintln!(
        "  {:<16} {:6.2} s",
        exe.file_name()
            .map(|n| n.to_string_lossy())
            .unwrap_or_default(),
        start.elapsed().as_secs_f64()
    );
    stderr
}

/// Reads a shape file (`.asf`, `.asf3d`, `.pts`); panics naming the file on failure.
pub fn read_shape(path: &Path) -> Shape3 {
    facecap_core::formats::read_shape(path)
        .unwrap_or_else(|e| panic!("cannot read shape {}: {e}", path.display()))
}

/// A shape's points in face-synth's pixel units: `(x_rel * 640, y_rel * 480, z)` for
/// relative shapes, unchanged for shapes in pixels.
pub fn pixel_points(shape: &Shape3) -> Vec<Vector3<f64>> {
    let (sx, sy) = match shape.coordinates {
        Coordinates::Relative => (IMAGE_WIDTH, IMAGE_HEIGHT),
        Coordinates::Pixels => (1.0, 1.0),
    };
    shape
        .points
        .iter()
        .map(|p| Vector3::new(p.x * sx, p.y * sy, p.z))
        .collect()
}

/// The 3D landmark points in mm (`landmarks.points_mm`) of a face-synth `.gt.json`.
pub fn truth_points_mm(path: &Path) -> Vec<Vector3<f64>> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let json: serde_json::Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: not JSON: {e}", path.display()));
    let pts = json["landmarks"]["points_mm"]
        .as_array()
        .unwrap_or_else(|| panic!("{}: no landmarks.points_mm array", path.display()));
    pts.iter()
        .enumerate()
        .map(|(i, p)| {
            let c: Vec<f64> = p
                .as_array()
                .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
                .unwrap_or_default();
            assert_eq!(
                c.len(),
                3,
                "{}: landmarks.points_mm[{i}] is not 3 numbers",
                path.display()
            );
            Vector3::new(c[0], c[1], c[2])
        })
        .collect()
}

/// Mean and maximum of a list of non-negative errors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Arithmetic mean.
    pub mean: f64,
    /// Largest value.
    pub max: f64,
    /// Number of values.
    pub count: usize,
}

impl Stats {
    /// Summarises `values` (an empty list gives NaN mean and max, so bounds fail).
    pub fn of(values: &[f64]) -> Stats {
        if values.is_empty() {
            return Stats {
                mean: f64::NAN,
                max: f64::NAN,
                count: 0,
            };
        }
        Stats {
            mean: values.iter().sum::<f64>() / values.len() as f64,
            max: values.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            count: values.len(),
        }
    }
}

/// Pearson correlation of two equally long sequences (NaN when either has no spread).
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(
        a.len(),
        b.len(),
        "correlation of sequences of unequal length"
    );
    let n = a.len() as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

/// Whether `FACECAP_BLESS=1` asks to rewrite the golden files.
pub fn blessing() -> bool {
    std::env::var("FACECAP_BLESS").is_ok_and(|v| v == "1")
}

/// The folder of the golden files (`tests/golden`).
pub fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("golden")
}

/// Compares the shape file `actual` with the golden file `golden/<rel>`: every point's
/// distance in pixel units ([`pixel_points`]) must be at most `tolerance`. With
/// [`blessing`] the golden file is replaced by `actual` instead. Returns a description of
/// every difference (empty when the files agree), naming the file, the point and the size
/// of the change; a missing golden file is a difference too.
pub fn compare_golden(actual: &Path, rel: &str, tolerance: f64) -> Vec<String> {
    let golden = golden_dir().join(rel);
    if blessing() {
        if let Some(d) = golden.parent() {
            std::fs::create_dir_all(d)
                .unwrap_or_else(|e| panic!("cannot create {}: {e}", d.display()));
        }
        std::fs::copy(actual, &golden).unwrap_or_else(|e| {
            panic!(
                "cannot bless {} from {}: {e}",
                golden.display(),
                actual.display()
            )
        });
        eprintln!("  blessed {}", golden.display());
        return Vec::new();
    }
    if !golden.is_file() {
        return vec![format!(
            "{}: golden file missing (run with FACECAP_BLESS=1 to create it)",
            golden.display()
        )];
    }
    let a = pixel_points(&read_shape(actual));
    let g = pixel_points(&read_shape(&golden));
    if a.len() != g.len() {
        return vec![format!(
            "{}: {} points, golden file has {}",
            actual.display(),
            a.len(),
            g.len()
        )];
    }
    let largest = a
        .iter()
        .zip(&g)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max);
    eprintln!("  golden {rel}: largest change {largest:.2e} px (tolerance {tolerance})");
    a.iter()
        .zip(&g)
        .enumerate()
        .filter_map(|(i, (p, q))| {
            let d = (p - q).norm();
            (d.is_nan() || d > tolerance).then(|| {
                format!(
                    "tests/golden/{rel}: point {i} moved by {d:.4} px (tolerance {tolerance}): now \
                     ({:.3}, {:.3}, {:.3}), golden ({:.3}, {:.3}, {:.3})",
                    p.x, p.y, p.z, q.x, q.y, q.z
                )
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_and_correlation_known_answers() {
        let s = Stats::of(&[1.0, 2.0, 6.0]);
        assert_eq!((s.mean, s.max, s.count), (3.0, 6.0, 3));
        assert!(Stats::of(&[]).mean.is_nan());
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((correlation(&a, &[2.0, 4.0, 6.0, 8.0]) - 1.0).abs() < 1e-12);
        assert!((correlation(&a, &[8.0, 6.0, 4.0, 2.0]) + 1.0).abs() < 1e-12);
        assert!(correlation(&a, &[1.0; 4]).is_nan());
    }

    #[test]
    fn pixel_points_scale_relative_shapes() {
        let s = Shape3::from_points(
            vec![Vector3::new(0.5, 0.25, 7.0), Vector3::new(0.0, 1.0, -1.0)],
            Coordinates::Relative,
        );
        let p = pixel_points(&s);
        assert_eq!(p[0], Vector3::new(320.0, 120.0, 7.0));
        assert_eq!(p[1], Vector3::new(0.0, 480.0, -1.0));
    }

    #[test]
    #[should_panic(expected = "cargo test --workspace")]
    fn missing_binary_says_how_to_build_it() {
        binary("no-such-facecap-tool");
    }
}

/// How well solved ARKit weights match face-synth's recipes: the mean absolute error over
/// the observed shapes, and of the weights a recipe sets above 0.3, how many were solved
/// above 0.15 (the issue's recovery measure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightRecovery {
    /// Mean absolute weight error over frames × observed shapes.
    pub mae: f64,
    /// Recipe weights above 0.3 solved above 0.15.
    pub recovered: usize,
    /// Recipe weights above 0.3.
    pub strong: usize,
}

impl std::fmt::Display for WeightRecovery {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "MAE {:.3}, {} of {} strong weights recovered",
            self.mae, self.recovered, self.strong
        )
    }
}

/// Runs `blendshape-solve --json` on `frames` with `base` as the neutral (no temporal
/// prior: the frames are separate photos) and compares each frame's weights with the
/// recipe in face-synth's `faces/<item>.gt.json` (`item` the frame name up to its first
/// `.`). `extra` goes on the command line.
pub fn weight_recovery(
    db: &Path,
    base: &Path,
    frames: &[PathBuf],
    extra: &[&str],
) -> WeightRecovery {
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let json = std::env::temp_dir().join(format!(
        "facecap-weights-{}-{}.json",
        std::process::id(),
        CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    let text = |p: &Path| p.to_str().expect("test paths are UTF-8").to_string();
    let mut args = vec![
        "--base".to_string(),
        text(base),
        "--json".into(),
        text(&json),
        "--temporal".into(),
        "0".into(),
        "-q".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    args.extend(frames.iter().map(|p| text(p)));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    run_tool(&binary("blendshape-solve"), &args);
    let out: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("weights JSON"))
            .expect("weights JSON parses");
    let _ = std::fs::remove_file(&json);
    let names: Vec<&str> = out["shapes"]
        .as_array()
        .expect("shapes")
        .iter()
        .map(|v| v.as_str().expect("name"))
        .collect();
    let unobserved: Vec<&str> = out["unobserved"]
        .as_array()
        .expect("unobserved")
        .iter()
        .map(|v| v.as_str().expect("name"))
        .collect();
    let (mut err, mut n, mut recovered, mut strong) = (0.0, 0usize, 0, 0);
    for f in out["frames"].as_array().expect("frames") {
        let frame = f["frame"].as_str().expect("frame name");
        let item = frame.split('.').next().unwrap_or(frame);
        let gt: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(db.join("faces").join(format!("{item}.gt.json")))
                .expect("gt.json"),
        )
        .expect("gt.json parses");
        let recipe: std::collections::BTreeMap<String, f64> = gt["item"]["weights"]
            .as_object()
            .expect("recipe weights")
            .iter()
            .map(|(k, v)| (k.clone(), v.as_f64().expect("weight")))
            .collect();
        let truth = facecap_puppet::arkit::arkit_from_ict_weights(&recipe);
        let got = f["weights"].as_array().expect("weights");
        for (k, name) in names.iter().enumerate() {
            if unobserved.contains(name) {
                continue;
            }
            let w = got[k].as_f64().expect("weight");
            err += (w - truth[k]).abs();
            n += 1;
            if truth[k] > 0.3 {
                strong += 1;
                recovered += usize::from(w > 0.15);
            }
        }
    }
    WeightRecovery {
        mae: err / n.max(1) as f64,
        recovered,
        strong,
    }
}
