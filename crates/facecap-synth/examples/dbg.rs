use facecap_synth::chessboard::*;
use facecap_synth::camera::*;
use facecap_synth::scene::stereo_views;
use nalgebra::{Vector2, Vector3};
fn main() {
    let mut nodist = facecap_synth::rig::videre_unrectified();
    nodist.left.distortion = Distortion::NONE;
    for (name, rig) in [("unrect-nodist", nodist), ("unrect", facecap_synth::rig::videre_unrectified())] {
        for (tilt, rv) in [("frontal", Vector3::new(0.0, 0.0, 0.0)), ("tilted", Vector3::new(0.5, 0.4, 0.2))] {
            let r = rodrigues(rv);
            let t = Vector3::new(0.0, 0.0, 500.0) - r * Vector3::new(100.0, 62.5, 0.0);
            let scene = planar_scene("x", 25.0, &Pose { rotation: r, translation: t }, rv);
            let view = stereo_views(&rig)[0];
            let f = render_board(&scene, &view, std::env::var("SS").map(|s| s.parse().unwrap()).unwrap_or(4));
            let grey: Vec<f32> = f.rgb.iter().map(|c| c[0]).collect();
            let truth = corner_pixels(&scene, &view);
            let mut s = Vector2::zeros(); let mut worst: f64 = 0.0;
            for t in &truth {
                let hw: i64 = std::env::var("HW").map(|s| s.parse().unwrap()).unwrap_or(5); let q = if std::env::var("SYM").is_ok() { refine_corner_symmetric(&grey, 640, 480, Vector2::new(t[0] + 0.45, t[1] - 0.35), hw, 100).unwrap() } else { refine_corner(&grey, 640, 480, Vector2::new(t[0] + 0.45, t[1] - 0.35), hw, 100).unwrap() };
                let e = q - Vector2::new(t[0], t[1]);
                s += e; worst = worst.max(e.norm());
            }
            println!("{name} {tilt}: signed mean {:.4} {:.4} worst {worst:.4}; first corner truth {:?}", s.x / 54.0, s.y / 54.0, truth[0]);
        }
    }
}
