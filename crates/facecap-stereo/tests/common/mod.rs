//! What the synth-database test and the `eval_synth` example share: a face of a
//! facecap-synth database, and how the annotated landmarks of its pair compare with the
//! ground truth.

use facecap_camera::Rectification;
use facecap_core::formats::read_shape2;
use facecap_core::imageops::{ImageF32, load_gray};
use facecap_core::shape::Shape2;
use facecap_stereo::annotate::PairResult;
use facecap_synth::database::{DatabaseConfig, FaceTruthFile, generate};
use facecap_synth::expression::Expression;
use facecap_synth::rig::RigKind;
use nalgebra::Vector3;
use std::path::Path;

/// Generates the database of the face figures into `dir`: two subjects, every expression,
/// seen by a `rig` rig, supersampled twice.
pub fn generate_faces(dir: &Path, rig: RigKind) {
    let config = DatabaseConfig {
        subjects: 2,
        expressions: Expression::ALL.to_vec(),
        rig,
        supersampling: 2,
        ..DatabaseConfig::default()
    };
    generate(&config, dir, &|_, _, _| {}).unwrap();
}

/// A face of the database: its ground truth, its left landmarks in pixels and its pair.
pub struct Face {
    pub truth: FaceTruthFile,
    pub shape: Shape2,
    pub left: ImageF32,
    pub right: ImageF32,
}

/// The face whose left landmarks are `asf` in the database's `faces` folder.
pub fn load_face(faces: &Path, asf: &Path) -> Face {
    let truth: FaceTruthFile =
        serde_json::from_str(&std::fs::read_to_string(asf.with_extension("gt.json")).unwrap())
            .unwrap();
    let shape = read_shape2(asf).unwrap().to_pixels(640, 480).unwrap();
    let left = load_gray(&faces.join(&truth.images[0])).unwrap();
    let right = load_gray(&faces.join(&truth.images[1])).unwrap();
    Face {
        truth,
        shape,
        left,
        right,
    }
}

/// For each landmark that both cameras see (by its index): `None` when its match is not
/// usable, else its error against the truth: disparity (pixels) and 3D point (mm).
pub fn landmark_errors(
    rect: &Rectification,
    truth: &FaceTruthFile,
    res: &PairResult,
) -> Vec<(usize, Option<(f64, f64)>)> {
    let lm = &truth.landmarks;
    let mut out = Vec::new();
    for (i, p) in res.points.iter().enumerate() {
        if !(lm.visible[0][i] && lm.visible[1][i]) {
            continue;
        }
        let x = Vector3::from(lm.points_mm[i]);
        let (_, d_true) = rect.project(&(rect.r1 * x)).unwrap();
        let errors = p.is_usable().then(|| {
            let e3 = (rect.r1.transpose() * p.point_mm.unwrap() - x).norm();
            ((p.matched.disparity - d_true).abs(), e3)
        });
        out.push((i, errors));
    }
    out
}
