//! The deformer comparison of issue 7: drive the ICT FaceKit neutral mesh with the landmarks
//! (its 68 iBUG landmark vertices) of each of its own expression blendshapes and compare
//! the deformed mesh with the true blendshape over the full face area (vertices 0..9409).
//! Skips when ../shared/data/ict-facekit is absent.

mod common;

use common::{ict_neutral, need};
use facecap_core::scheme::Scheme;
use facecap_puppet::{DeformKind, IdwOptions, Puppet, RbfOptions, ict};

#[test]
fn rbf_beats_idw_on_the_ict_blendshapes() {
    let (Some((mesh, strings)), Some(tgz)) =
        (ict_neutral(), need("ict-facekit/blendshapes.tar.gz"))
    else {
        return;
    };
    let scheme = Scheme::builtin("ibug-68").unwrap();
    let shapes = ict::read_blendshapes(tgz).unwrap();
    assert!(shapes.len() >= 53, "{} blendshapes", shapes.len());
    assert!(shapes.iter().all(|(_, p)| p.len() == mesh.vertex_count()));
    let mut summary = Vec::new();
    for (name, kind) in [
        ("idw", DeformKind::Idw(IdwOptions::default())),
        ("rbf", DeformKind::Rbf(RbfOptions::default())),
    ] {
        let p = Puppet::bind(mesh.clone(), strings.clone(), Some(&scheme), kind).unwrap();
        let (rows, mut pooled, mut neutral) =
            ict::evaluate_blendshapes(&p, &shapes, ict::FULL_FACE_VERTICES).unwrap();
        let mean = pooled.iter().sum::<f64>() / pooled.len() as f64;
        let p95 = ict::quantile(&mut pooled, 0.95);
        let n_mean = neutral.iter().sum::<f64>() / neutral.len() as f64;
        let n_p95 = ict::quantile(&mut neutral, 0.95);
        eprintln!(
            "{name}: mean {mean:.4} p95 {p95:.4} (neutral mesh: mean {n_mean:.4} p95 {n_p95:.4})"
        );
        let jaw = rows.iter().find(|r| r.name == "jawOpen").unwrap();
        eprintln!(
            "{name} jawOpen: mean {:.4} p95 {:.4} (neutral {:.4} {:.4})",
            jaw.mean, jaw.p95, jaw.neutral_mean, jaw.neutral_p95
        );
        // Both deformers explain most of the expressions' motion.
        assert!(
            mean < 0.75 * n_mean && p95 < 0.6 * n_p95,
            "{name}: {mean} {p95} vs {n_mean} {n_p95}"
        );
        assert!(
            jaw.mean < 0.6 * jaw.neutral_mean,
            "{name}: jawOpen {} vs {}",
            jaw.mean,
            jaw.neutral_mean
        );
        summary.push((mean, p95));
    }
    let (idw, rbf) = (summary[0], summary[1]);
    // Measured (cm): IDW 0.0402 / 0.2132, RBF 0.0255 / 0.1344.
    assert!(
        (0.030..0.050).contains(&idw.0) && (0.17..0.26).contains(&idw.1),
        "IDW {idw:?}"
    );
    assert!(
        rbf.0 < 0.8 * idw.0 && rbf.1 < 0.8 * idw.1,
        "RBF {rbf:?} is not better than IDW {idw:?}"
    );
    assert!(rbf.0 < 0.032 && rbf.1 < 0.16, "RBF {rbf:?}");
}
