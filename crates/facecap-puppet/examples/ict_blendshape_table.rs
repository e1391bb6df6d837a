//! Prints the IDW vs RBF table of the ICT blendshape comparison (issue 7):
//! `cargo run --release -p facecap-puppet --example ict_blendshape_table [DATA_DIR]`.

use facecap_core::scheme::Scheme;
use facecap_mesh::TriMesh;
use facecap_puppet::{DeformKind, IdwOptions, Puppet, RbfKernel, RbfMetric, RbfOptions, ict};
use std::path::PathBuf;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| facecap_core::shared::data_dir().join("ict-facekit"));
    let mesh = TriMesh::load_obj(dir.join("generic_neutral_mesh.obj"))?;
    let strings = ict::ibug68_strings(dir.join("vertex_indices.json"))?;
    let scheme = Scheme::builtin("ibug-68")?;
    let t = Instant::now();
    let shapes = ict::read_blendshapes(dir.join("blendshapes.tar.gz"))?;
    eprintln!("{} blendshapes read in {:.2?}", shapes.len(), t.elapsed());
    let rbf = |f: &dyn Fn(&mut RbfOptions)| {
        let mut o = RbfOptions::default();
        f(&mut o);
        DeformKind::Rbf(o)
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
        kinds.extend([
            (
                "RBF default, prune 2e-2".to_string(),
                rbf(&|o| {
                    o.prune = 2e-2;
                }),
                true,
            ),
            (
                "RBF default, prune 1e-2".to_string(),
                rbf(&|o| {
                    o.prune = 1e-2;
                }),
                true,
            ),
            (
                "RBF default, prune 3e-2".to_string(),
                rbf(&|o| {
                    o.prune = 3e-2;
                }),
                true,
            ),
        ]);
    }
    if std::env::var_os("FULL").is_some() {
        kinds.extend([
            (
                "RBF Euclid, no static, no split".to_string(),
                rbf(&|o| {
                    o.static_radius = None;
                    o.lip_split = false;
                }),
                true,
            ),
            (
                "RBF Euclid, no static, split".to_string(),
                rbf(&|o| {
                    o.static_radius = None;
                }),
                true,
            ),
            (
                "RBF Euclid, static 0.3, no split".to_string(),
                rbf(&|o| {
                    o.lip_split = false;
                }),
                true,
            ),
            (
                "RBF Euclid, static 0.4".to_string(),
                rbf(&|o| {
                    o.static_radius = Some(0.4);
                }),
                true,
            ),
            (
                "RBF Euclid, static 0.5".to_string(),
                rbf(&|o| {
                    o.static_radius = Some(0.5);
                }),
                true,
            ),
            (
                "RBF Euclid, static 0.4, 128 centres".to_string(),
                rbf(&|o| {
                    o.static_centres = 128;
                }),
                true,
            ),
            (
                "RBF surface, static 0.4, split".to_string(),
                rbf(&|o| {
                    o.metric = RbfMetric::Surface;
                }),
                true,
            ),
            (
                "RBF surface, no static, no split".to_string(),
                rbf(&|o| {
                    o.metric = RbfMetric::Surface;
                    o.static_radius = None;
                    o.lip_split = false;
                }),
                true,
            ),
            (
                "RBF r^3 Euclid, static 0.4".to_string(),
                rbf(&|o| {
                    o.kernel = RbfKernel::Cubic;
                }),
                true,
            ),
            (
                "RBF thin plate Euclid, static 0.4".to_string(),
                rbf(&|o| {
                    o.kernel = RbfKernel::ThinPlate;
                }),
                true,
            ),
            (
                "RBF default, 16 per vertex".to_string(),
                rbf(&|o| {
                    o.max_landmarks = Some(16);
                }),
                true,
            ),
            (
                "RBF default, dense (no pruning)".to_string(),
                rbf(&|o| {
                    o.prune = 0.0;
                }),
                true,
            ),
            (
                "RBF default, prune 1e-3".to_string(),
                rbf(&|o| {
                    o.prune = 1e-3;
                }),
                true,
            ),
            (
                "RBF default, prune 2e-2".to_string(),
                rbf(&|o| {
                    o.prune = 2e-2;
                }),
                true,
            ),
            (
                "RBF default, prune 1e-2".to_string(),
                rbf(&|o| {
                    o.prune = 1e-2;
                }),
                true,
            ),
            (
                "RBF default, prune 3e-2".to_string(),
                rbf(&|o| {
                    o.prune = 3e-2;
                }),
                true,
            ),
        ]);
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
