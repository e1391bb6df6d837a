//! The ICT-FaceKit head (skipped when ../shared/data/ict-facekit is absent).

use std::path::PathBuf;

use facecap_synth::expression::Expression;
use facecap_synth::head::{Head, Subject};
use facecap_synth::ict::{IctFace, IctModel};
use facecap_synth::raster::RenderOptions;
use facecap_synth::rig::videre_rectified;
use facecap_synth::scene::{HeadPose, Look, render_shot, stereo_views};

fn kit() -> Option<PathBuf> {
    let files = ["generic_neutral_mesh.obj", "blendshapes.tar.gz"];
    facecap_core::shared::shared_folder("ict-facekit", &files)
}

#[test]
fn ict_head_loads_poses_and_renders_with_ground_truth() {
    let Some(dir) = kit() else { return };
    let model = std::sync::Arc::new(IctModel::load(&dir).unwrap());
    assert_eq!(model.neutral.len(), 26719);
    assert!(
        model.blendshapes.len() >= 53,
        "{} blendshapes",
        model.blendshapes.len()
    );
    let face = IctFace::new(model.clone(), &Subject::generate(1, 0));
    let scheme = facecap_core::scheme::Scheme::builtin("facecap-sparse").unwrap();
    let names: Vec<String> = scheme.names().unwrap().to_vec();
    let ids: Vec<u32> = names.iter().map(|n| face.landmark(n).unwrap()).collect();
    // Millimetres and the head frame: outer eye corners ~90 mm apart, subject's left at +x.
    let p = face.positions(&Default::default());
    let (l, r) = (
        p[face.landmark("left_eye_outer").unwrap() as usize],
        p[face.landmark("right_eye_outer").unwrap() as usize],
    );
    assert!(l.x > 0.0 && r.x < 0.0);
    assert!(
        (l - r).norm() > 80.0 && (l - r).norm() < 110.0,
        "{}",
        (l - r).norm()
    );
    // Happiness raises the mouth corners (blendshape recipe through the kit's offsets).
    let h = face.positions(&Expression::Happiness.weights(1.0));
    let c = face.landmark("mouth_left_corner").unwrap() as usize;
    assert!(h[c].y > p[c].y + 2.0, "corner rises {} mm", h[c].y - p[c].y);
    let rig = videre_rectified();
    let look = Look {
        light: Default::default(),
        background: Default::default(),
        options: RenderOptions {
            supersampling: 1,
            band_rows: 16,
        },
    };
    let shot = render_shot(
        &face,
        &names,
        &ids,
        &Default::default(),
        &HeadPose::facing(44.5, 15.0, 450.0),
        &stereo_views(&rig),
        &look,
    );
    assert!(
        shot.truth.visible.iter().all(|v| v.iter().all(|&b| b)),
        "{:?}",
        shot.truth.visible
    );
    // Projection of the truth through the rig equals the written pixels.
    for (i, x) in shot.truth.points_mm.iter().enumerate() {
        let (a, b) = rig.project(&nalgebra::Vector3::from(*x));
        assert!((a.unwrap().x - shot.truth.pixels[0][i][0]).abs() < 1e-9);
        assert!((b.unwrap().y - shot.truth.pixels[1][i][1]).abs() < 1e-9);
    }
}

#[test]
fn missing_kit_is_a_clear_error() {
    let e = IctModel::load(std::path::Path::new("/nonexistent/ict"))
        .err()
        .unwrap();
    let msg = e.to_string();
    assert!(
        msg.contains("/nonexistent/ict/generic_neutral_mesh.obj") && msg.contains("missing"),
        "{msg}"
    );
}
