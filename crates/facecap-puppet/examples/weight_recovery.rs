//! ARKit weight recovery on face-synth databases (BENCHMARKS.md "ARKit weights"): every
//! subject's expressions solved against that subject's neutral, from the true 3D points
//! (`.gt.json`) and from the `.asf3d` training shapes, against the recipes' true weights.
//!
//! `cargo run --release -p facecap-puppet --example weight_recovery -- DB[,TRACK] ...`
//!
//! With `DB,TRACK` the second source is the tracked shapes `TRACK/<face>.left.asf3d` (the
//! demo's `expr-track`) instead of the `.asf3d` training shapes, for the faces tracked.
//!
//! Each database's scheme (from its point count: facecap-sparse 36, facecap-expressive 44,
//! ibug-68 68) picks the ICT head's strings. Printed per database and source: the mean
//! absolute weight error over the observed shapes, the same over the shapes observed by
//! every scheme compared (so that schemes compare on equal terms), how many recipe
//! weights over 0.3 come back over 0.15, and the error of the nose, cheek and jaw shapes
//! that the sparse scheme sees worst.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use facecap_core::shape::Coordinates;
use facecap_puppet::arkit::{
    ARKIT_NAMES, ExpressionBasis, IctHead, Solver, SolverSettings, arkit_from_ict_weights, ict_dir,
    ict_strings,
};
use nalgebra::Vector3;

/// The shapes the sparse scheme sees worst, reported on their own.
const WATCHED: [&str; 9] = [
    "noseSneerLeft",
    "noseSneerRight",
    "cheekSquintLeft",
    "cheekSquintRight",
    "cheekPuff",
    "jawOpen",
    "jawForward",
    "jawLeft",
    "jawRight",
];

/// One face: its name, recipe weights (ARKit order), true 3D points and `.asf3d` points.
struct Face {
    subject: String,
    expression: String,
    truth: Vec<f64>,
    points: [Vec<Vector3<f64>>; 2],
}

fn read_faces(db: &Path, track: Option<&Path>) -> Result<Vec<Face>> {
    let faces = db.join("faces");
    let mut out = Vec::new();
    let mut names: Vec<PathBuf> = std::fs::read_dir(&faces)
        .with_context(|| format!("{}", faces.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".gt.json"))
        .collect();
    names.sort();
    for gt_path in names {
        let gt: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&gt_path)?)
            .with_context(|| format!("{}", gt_path.display()))?;
        let item = &gt["item"];
        let recipe: BTreeMap<String, f64> = item["weights"]
            .as_object()
            .context("item.weights")?
            .iter()
            .filter_map(|(k, v)| v.as_f64().map(|v| (k.clone(), v)))
            .collect();
        // Camera frame (x right, y down, z forward) to puppet axes (y up, z to the viewer).
        let truth_pts: Vec<Vector3<f64>> = gt["landmarks"]["points_mm"]
            .as_array()
            .context("landmarks.points_mm")?
            .iter()
            .map(|p| {
                let c: Vec<f64> = p
                    .as_array()
                    .map(|a| a.iter().filter_map(|v| v.as_f64()).collect())
                    .unwrap_or_default();
                Vector3::new(c[0], -c[1], -c[2])
            })
            .collect();
        let stem = match track {
            None => gt_path.to_string_lossy().replace(".gt.json", ".asf3d"),
            Some(t) => {
                let name = gt_path
                    .file_name()
                    .map(|n| n.to_string_lossy().replace(".gt.json", ".left.asf3d"))
                    .unwrap_or_default();
                let p = t.join(name);
                if !p.is_file() {
                    continue;
                }
                p.to_string_lossy().into_owned()
            }
        };
        let shape =
            facecap_core::formats::read_shape(Path::new(&stem)).with_context(|| stem.clone())?;
        let (sx, sy) = match shape.coordinates {
            Coordinates::Relative => (640.0, 480.0),
            Coordinates::Pixels => (1.0, 1.0),
        };
        let asf: Vec<Vector3<f64>> = shape
            .points
            .iter()
            .map(|p| Vector3::new(p.x * sx, -p.y * sy, -p.z))
            .collect();
        out.push(Face {
            subject: item["subject"].to_string(),
            expression: item["expression"].as_str().unwrap_or("").to_string(),
            truth: arkit_from_ict_weights(&recipe),
            points: [truth_pts, asf],
        });
    }
    if out.is_empty() {
        bail!("{}: no .gt.json faces", faces.display());
    }
    Ok(out)
}

fn main() -> Result<()> {
    let dbs: Vec<(PathBuf, Option<PathBuf>)> = std::env::args()
        .skip(1)
        .map(|a| match a.split_once(',') {
            Some((d, t)) => (PathBuf::from(d), Some(PathBuf::from(t))),
            None => (PathBuf::from(a), None),
        })
        .collect();
    if dbs.is_empty() {
        bail!("usage: weight_recovery DB[,TRACK] ... (face-synth output folders)");
    }
    let dir = ict_dir(None);
    let head = IctHead::load(&dir)?;
    let mut loaded = Vec::new();
    for (db, track) in &dbs {
        let faces = read_faces(db, track.as_deref())?;
        let scheme = match faces[0].points[0].len() {
            36 => "facecap-sparse",
            44 => "facecap-expressive",
            68 => "ibug-68",
            n => bail!("{}: {n} points: no built-in ICT strings", db.display()),
        };
        let strings = ict_strings(&dir, scheme)?;
        let basis = ExpressionBasis::from_ict_head(&head, &strings)?;
        loaded.push((db, scheme, faces, basis, track.is_some()));
    }
    // Shapes observed by every database's scheme.
    let common: Vec<bool> = (0..ARKIT_NAMES.len())
        .map(|k| loaded.iter().all(|(_, _, _, b, _)| b.observed[k]))
        .collect();
    let settings = SolverSettings {
        temporal: 0.0,
        ..Default::default()
    };
    println!(
        "| database | scheme | landmarks | MAE (observed) | MAE (observed by all) | recovered | {} |",
        WATCHED.join(" | ")
    );
    println!("|---|---|---|---|---|---|{}", "---|".repeat(WATCHED.len()));
    for (db, scheme, faces, basis, tracked) in &loaded {
        eprintln!(
            "{}: {scheme}, unobserved: {}",
            db.display(),
            basis.unobserved().join(", ")
        );
        let second = if *tracked { "tracked" } else { ".asf3d" };
        for (src, label) in [(0, "true 3D"), (1, second)] {
            let (mut err, mut n, mut err_c, mut n_c, mut strong, mut found) =
                (0.0, 0usize, 0.0, 0usize, 0usize, 0usize);
            let mut watched = [(0.0, 0usize); WATCHED.len()];
            let mut per_shape = vec![0.0; ARKIT_NAMES.len()];
            let neutrals: BTreeMap<&str, &Face> = faces
                .iter()
                .filter(|f| f.expression == "neutral")
                .map(|f| (f.subject.as_str(), f))
                .collect();
            for f in faces.iter().filter(|f| f.expression != "neutral") {
                let Some(neutral) = neutrals.get(f.subject.as_str()) else {
                    continue;
                };
                let mut solver =
                    Solver::new(basis.clone(), &neutral.points[src], settings.clone())?;
                let got = solver.solve(&f.points[src])?.weights;
                for k in 0..ARKIT_NAMES.len() {
                    let e = (got[k] - f.truth[k]).abs();
                    per_shape[k] += e;
                    if basis.observed[k] {
                        err += e;
                        n += 1;
                        if f.truth[k] > 0.3 {
                            strong += 1;
                            found += usize::from(got[k] > 0.15);
                        }
                    }
                    if common[k] {
                        err_c += e;
                        n_c += 1;
                    }
                    if let Some(w) = WATCHED.iter().position(|w| *w == ARKIT_NAMES[k]) {
                        watched[w].0 += e;
                        watched[w].1 += 1;
                    }
                }
            }
            if std::env::var_os("PER_SHAPE").is_some() {
                let mut order: Vec<usize> = (0..ARKIT_NAMES.len()).collect();
                order.sort_by(|&a, &b| per_shape[b].total_cmp(&per_shape[a]));
                let worst: Vec<String> = order[..12]
                    .iter()
                    .map(|&k| {
                        format!(
                            "{} {:.3}",
                            ARKIT_NAMES[k],
                            per_shape[k] / faces.len() as f64
                        )
                    })
                    .collect();
                eprintln!("  {label} worst: {}", worst.join(", "));
            }
            let watched: Vec<String> = watched
                .iter()
                .map(|(e, n)| format!("{:.3}", e / (*n).max(1) as f64))
                .collect();
            println!(
                "| {} | {scheme} | {label} | {:.3} | {:.3} | {found} of {strong} | {} |",
                db.display(),
                err / n.max(1) as f64,
                err_c / n_c.max(1) as f64,
                watched.join(" | ")
            );
        }
    }
    Ok(())
}
