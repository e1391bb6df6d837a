//! Shared test helpers: how close a calibrated rig is to the rig the images were made with.

use facecap_camera::StereoRig;
use nalgebra::Rotation3;

/// Both cameras' focal lengths and the baseline within 0.2 % of the truth, both principal
/// points within a pixel, and the rotation between the cameras within `max_rot_deg`.
/// `stereo_rms` is only reported.
pub fn assert_rig_recovered(rig: &StereoRig, truth: &StereoRig, stereo_rms: f64, max_rot_deg: f64) {
    for (name, est, tru) in [
        ("left", &rig.left, &truth.left),
        ("right", &rig.right, &truth.right),
    ] {
        let (e, t) = (&est.intrinsics, &tru.intrinsics);
        let (dfx, dfy) = ((e.fx / t.fx - 1.0).abs(), (e.fy / t.fy - 1.0).abs());
        let dc = ((e.cx - t.cx).powi(2) + (e.cy - t.cy).powi(2)).sqrt();
        eprintln!(
            "{name}: fx {:.4}% fy {:.4}% principal point {dc:.3} px",
            100.0 * dfx,
            100.0 * dfy
        );
        assert!(dfx < 0.002 && dfy < 0.002, "{name} focal: {e:?} vs {t:?}");
        assert!(dc < 1.0, "{name} principal point off by {dc} px");
    }
    let db = (rig.baseline() / truth.baseline() - 1.0).abs();
    let dr = Rotation3::from_matrix(&(rig.rotation * truth.rotation.transpose()))
        .angle()
        .to_degrees();
    eprintln!(
        "baseline {:.4}%  rotation {dr:.4} deg  stereo rms {stereo_rms:.4} px",
        100.0 * db
    );
    assert!(
        db < 0.002,
        "baseline {} vs {}",
        rig.baseline(),
        truth.baseline()
    );
    assert!(dr < max_rot_deg, "rotation off by {dr} degrees");
}
