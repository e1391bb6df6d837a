//! The crate graph stays as ARCHITECTURE.md draws it: `cargo metadata` gives every
//! workspace package's facecap dependencies, and each library crate may depend only on
//! the crates its "Architecture invariant" names (the table below mirrors them). A new
//! library crate fails this test until it is added here and to ARCHITECTURE.md.
//! Binaries (`bins/*`) and this test package may use any crate; only they may use
//! `facecap-cli` and `facecap-gui`. Dev-dependencies (test data from face-synth) are not checked.

use std::collections::{BTreeMap, BTreeSet};

/// Each library crate and the facecap crates it may depend on.
const ALLOWED: [(&str, &[&str]); 14] = [
    ("facecap-core", &[]),
    ("facecap-raster", &[]),
    ("facecap-capture", &["facecap-core"]),
    ("facecap-cli", &[]),
    ("facecap-gui", &["facecap-core", "facecap-render"]),
    ("facecap-mesh", &["facecap-core"]),
    ("facecap-camera", &["facecap-core"]),
    (
        "facecap-stereo",
        &["facecap-core", "facecap-camera", "facecap-capture"],
    ),
    ("facecap-calib", &["facecap-core", "facecap-camera"]),
    ("facecap-puppet", &["facecap-core", "facecap-mesh"]),
    (
        "facecap-render",
        &["facecap-core", "facecap-mesh", "facecap-raster"],
    ),
    (
        "facecap-synth",
        &[
            "facecap-core",
            "facecap-mesh",
            "facecap-raster",
            "facecap-camera",
        ],
    ),
    ("facecap-detect", &["facecap-core"]),
    (
        "facecap-aam",
        &["facecap-core", "facecap-detect", "facecap-capture"],
    ),
];

/// Runs `cargo ARGS` offline in the workspace root and returns its standard output,
/// failing the test with cargo's message when it fails.
fn cargo(args: &[&str]) -> String {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = std::process::Command::new(cargo)
        .args(args)
        .arg("--offline")
        .current_dir(&root)
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// (package, is a binary crate under bins/) -> its normal facecap dependencies.
fn graph() -> BTreeMap<(String, bool), BTreeSet<String>> {
    graph_of(false)
}

/// Like [`graph`], with the dev-dependencies too when `dev`.
fn graph_of(dev: bool) -> BTreeMap<(String, bool), BTreeSet<String>> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = cargo(&["metadata", "--format-version", "1", "--no-deps"]);
    let m: serde_json::Value = serde_json::from_str(&out).expect("metadata is JSON");
    let bins = root.join("bins").canonicalize().expect("bins folder");
    let mut g = BTreeMap::new();
    for p in m["packages"].as_array().expect("packages") {
        let name = p["name"].as_str().expect("name").to_string();
        let manifest = std::path::Path::new(p["manifest_path"].as_str().expect("manifest"));
        let is_bin = manifest.canonicalize().is_ok_and(|m| m.starts_with(&bins));
        let deps = p["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["kind"].is_null() || (dev && d["kind"] == "dev"))
            .filter_map(|d| d["name"].as_str())
            .filter(|n| n.starts_with("facecap-"))
            .map(str::to_string)
            .collect();
        g.insert((name, is_bin), deps);
    }
    g
}

#[test]
fn library_crates_depend_only_on_what_architecture_md_allows() {
    let allowed: BTreeMap<&str, BTreeSet<&str>> = ALLOWED
        .iter()
        .map(|(k, v)| (*k, v.iter().copied().collect()))
        .collect();
    let g = graph();
    assert!(g.len() >= 18, "packages: {:?}", g.keys());
    let mut problems = Vec::new();
    for ((name, is_bin), deps) in &g {
        if *is_bin || name == "facecap-e2e" {
            continue;
        }
        let Some(ok) = allowed.get(name.as_str()) else {
            problems.push(format!(
                "{name}: a library crate that ARCHITECTURE.md and this test do not know"
            ));
            continue;
        };
        for d in deps {
            if !ok.contains(d.as_str()) {
                problems.push(format!(
                    "{name} depends on {d}, which its invariant forbids"
                ));
            }
        }
    }
    for ((name, is_bin), deps) in &g {
        for only_bins in ["facecap-cli", "facecap-gui"] {
            if deps.contains(only_bins) && !is_bin {
                problems.push(format!("{name} depends on {only_bins} (binaries only)"));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    // Every crate ARCHITECTURE.md lists is in the workspace, and the document names it.
    let doc = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../ARCHITECTURE.md"),
    )
    .expect("ARCHITECTURE.md");
    for (name, _) in ALLOWED {
        assert!(
            g.keys().any(|(n, _)| n == name),
            "{name} is in the table but not in the workspace"
        );
        assert!(
            doc.contains(&format!("### `crates/{name}`")),
            "ARCHITECTURE.md has no section for {name}"
        );
    }
}

/// No cycle even through dev-dependencies: face-synth, whose ground truth the stereo,
/// calibration, detector and AAM tests use, stands on the camera crate below them, so no
/// test build compiles a library twice (the old stereo <-> synth cycle).
#[test]
fn no_crate_cycle_even_through_dev_dependencies() {
    let g: BTreeMap<String, BTreeSet<String>> = graph_of(true)
        .into_iter()
        .map(|((n, _), d)| (n, d))
        .collect();
    // Depth-first search with the path on a stack; a dependency on the path is a cycle.
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == n) {
            let mut cycle = path[i..].to_vec();
            cycle.push(n.to_string());
            return Some(cycle);
        }
        if !done.insert(n.to_string()) {
            return None;
        }
        path.push(n.to_string());
        for d in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(d, g, path, done) {
                return Some(c);
            }
        }
        path.pop();
        None
    }
    let mut done = BTreeSet::new();
    for n in g.keys() {
        if let Some(c) = visit(n, &g, &mut Vec::new(), &mut done) {
            panic!("dependency cycle: {}", c.join(" -> "));
        }
    }
}

/// The CPU-only crates (the synthetic data, the rasterizer, and what the stereo,
/// calibration and AAM crates are built from) have no GPU or window library anywhere in
/// their normal dependency trees, so their builds and outputs do not depend on a driver.
#[test]
fn cpu_crates_pull_in_no_gpu_library() {
    for krate in [
        "facecap-raster",
        "facecap-synth",
        "facecap-stereo",
        "facecap-calib",
        "facecap-aam",
    ] {
        let tree = cargo(&["tree", "-e", "normal", "--prefix", "none", "-p", krate]);
        assert!(tree.contains(krate), "{krate}: {tree}");
        for gpu in ["wgpu ", "winit ", "facecap-render "] {
            assert!(
                !tree.lines().any(|l| l.starts_with(gpu)),
                "{krate} depends on {gpu}through: {tree}"
            );
        }
    }
}
