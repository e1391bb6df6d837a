//! Prints the IDW vs RBF table of the ICT blendshape comparison (issue 7):
//! `cargo run --release -p facecap-puppet --example ict_blendshape_table [DATA_DIR]`.

mod common;

use facecap_core::scheme::Scheme;
use facecap_puppet::{DeformKind, IdwOptions, Puppet, RbfKernel, RbfMetric, RbfOptions, ict};
use std::time::Instant;

/// A variant of the default RBF deformer: its label and what it changes.
type RbfVariant = (&'static str, fn(&mut RbfOptions));

/// The pruning thresholds around the default (`PRUNE=1`; also the end of `FULL=1`).
const PRUNE_VARIANTS: [RbfVariant; 3] = [
    ("RBF default, prune 2e-2", |o| {
        o.prune = 2e-2;
    }),
    ("RBF default, prune 1e-2", |o| {
        o.prune = 1e-2;
    }),
    ("RBF default, prune 3e-2", |o| {
        o.prune = 3e-2;
    }),
];

/// Every other variant compared (`FULL=1`), before [`PRUNE_VARIANTS`].
const FULL_VARIANTS: [RbfVariant; 13] = [
    ("RBF Euclid, no static, no split", |o| {
        o.static_radius = None;
        o.lip_split = false;
    }),
    ("RBF Euclid, no static, split", |o| {
        o.static_radius = None;
    }),
    ("RBF Euclid, static 0.3, no split", |o| {
        o.lip_split = false;
    }),
    ("RBF Euclid, static 0.4", |o| {
        o.static_radius = Some(0.4);
    }),
    ("RBF Euclid, static 0.5", |o| {
        o.static_radius = Some(0.5);
    }),
    ("RBF Euclid, static 0.4, 128 centres", |o| {
        o.static_centres = 128;
    }),
    ("RBF surface, static 0.4, split", |o| {
        o.metric = RbfMetric::Surface;
    }),
    ("RBF surface, no static, no split", |o| {
        o.metric = RbfMetric::Surface;
        o.static_radius = None;
        o.lip_split = false;
    }),
    ("RBF r^3 Euclid, static 0.4", |o| {
        o.kernel = RbfKernel::Cubic;
    }),
    ("RBF thin plate Euclid, static 0.4", |o| {
        o.kernel = RbfKernel::ThinPlate;
    }),
    ("RBF default, 16 per vertex", |o| {
        o.max_landmarks = Some(16);
    }),
    ("RBF default, dense (no pruning)", |o| {
        o.prune = 0.0;
    }),
    ("RBF default, prune 1e-3", |o| {
        o.prune = 1e-3;
    }),
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = common::ict_dir();
    let (mesh, strings) = ict::read_neutral(&dir)?;
    let scheme = Scheme::builtin("ibug-68")?;
    let t = Instant::now();
    let shapes = ict::read_blendshapes(dir.join("blendshapes.tar.gz"))?;
    eprintln!("{} blendshapes read in {:.2?}", shapes.len(), t.elapsed());
    let rbf = |variants: &[RbfVariant]| {
        variants
            .iter()
            .map(|&(label, change)| {
                let mut o = RbfOptions::default();
                change(&mut o);
                (label.to_string(), DeformKind::Rbf(o), true)
            })
            .collect::<Vec<_>>()
    };
    let mut kinds: Vec<(String, DeformKind, bool)> = vec![
        (
            "IDW (thesis, k=4, p=2, mouth split)".into(),
            DeformKind::Idw(IdwOptions::default()),
            true,
        ),
        (
            "IDW (no mouth split)".into(),
            DeformKind::Idw(IdwOptions::default()),
            false,
        ),
        (
            "RBF default".into(),
            DeformKind::Rbf(RbfOptions::default()),
            true,
        ),
    ];
    if std::env::var_os("PRUNE").is_some() {
        kinds.extend(rbf(&PRUNE_VARIANTS));
    }
    if std::env::var_os("FULL").is_some() {
        kinds.extend(rbf(&FULL_VARIANTS));
        kinds.extend(rbf(&PRUNE_VARIANTS));
    }

    for (label, range) in [
        ("full face area (vertices 0..9409)", ict::FULL_FACE_VERTICES),
        ("narrow face area (0..6706)", ict::NARROW_FACE_VERTICES),
    ] {
        println!(
            "\n{label}, {} blendshapes, errors in mesh units (cm):",
            shapes.len()
        );
        println!("| deformer | mean | p95 | max |");
        println!("|---|---|---|---|");
        let mut neutral = None;
        for (name, kind, split) in &kinds {
            let tb = Instant::now();
            let p = Puppet::bind(
                mesh.clone(),
                strings.clone(),
                split.then_some(&scheme),
                *kind,
            )?;
            let bind = tb.elapsed();
            let stored = match &p.deformer {
                facecap_puppet::Deformer::Rbf(r) => r.stored_coefficients(),
                facecap_puppet::Deformer::Idw(w) => w.weights.len(),
            };
            let (_, mut pooled, mut pn) = ict::evaluate_blendshapes(&p, &shapes, range.clone())?;
            let mean = pooled.iter().sum::<f64>() / pooled.len() as f64;
            let max = pooled.iter().copied().fold(0.0, f64::max);
            println!(
                "| {name} | {mean:.4} | {:.4} | {max:.3} |  (bind {bind:.2?}, {stored} coefficients)",
                ict::quantile(&mut pooled, 0.95)
            );
            if neutral.is_none() {
                let m0 = pn.iter().sum::<f64>() / pn.len() as f64;
                let mx = pn.iter().copied().fold(0.0, f64::max);
                neutral = Some(format!(
                    "| no deformation (neutral mesh) | {m0:.4} | {:.4} | {mx:.3} |",
                    ict::quantile(&mut pn, 0.95)
                ));
            }
        }
        println!("{}", neutral.unwrap_or_default());
    }
    Ok(())
}
