//! Renders a few preview images of the procedural head into the folder given as argument.
use std::collections::BTreeMap;

use facecap_synth::albedo::{SkinParams, procedural_textures};
use facecap_synth::camera::{Camera, Pose, rotation_ypr_deg};
use facecap_synth::procedural::{HeadShape, ProceduralHead};
use facecap_synth::raster::{Background, Light, RenderOptions, View, render};
use nalgebra::{Matrix3, Vector3};

fn main() {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "/tmp/preview".into());
    std::fs::create_dir_all(&out).unwrap();
    let t0 = std::time::Instant::now();
    let head = ProceduralHead::new(HeadShape::default());
    println!(
        "head: {} verts {} tris in {:?}",
        head.vertex_count(),
        head.triangles.len(),
        t0.elapsed()
    );
    let t0 = std::time::Instant::now();
    let tex = procedural_textures(&head, &SkinParams::default());
    println!("textures in {:?}", t0.elapsed());
    type Case<'a> = (&'a str, Vec<(&'a str, f64)>, f64);
    let cases: Vec<Case> = vec![
        ("neutral", vec![], 0.0),
        ("side", vec![], 35.0),
        ("open", vec![("jawOpen", 0.7)], 10.0),
        (
            "smile",
            vec![
                ("mouthSmile_L", 1.0),
                ("mouthSmile_R", 1.0),
                ("cheekSquint_L", 0.6),
                ("cheekSquint_R", 0.6),
            ],
            0.0,
        ),
        (
            "surprise",
            vec![
                ("browInnerUp_L", 1.0),
                ("browInnerUp_R", 1.0),
                ("browOuterUp_L", 1.0),
                ("browOuterUp_R", 1.0),
                ("eyeWide_L", 0.8),
                ("eyeWide_R", 0.8),
                ("jawOpen", 0.5),
            ],
            0.0,
        ),
        (
            "blink",
            vec![
                ("eyeBlink_L", 1.0),
                ("eyeBlink_R", 1.0),
                ("browDown_L", 1.0),
                ("browDown_R", 1.0),
            ],
            0.0,
        ),
    ];
    let mut tiles: Vec<image::RgbImage> = Vec::new();
    for (name, w, yaw) in cases {
        let weights: BTreeMap<String, f64> = w.iter().map(|(k, v)| (k.to_string(), *v)).collect();
        // head frame (y up, z out of face) to camera frame (y down, z forward)
        let flip = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let pose = Pose {
            rotation: flip * rotation_ypr_deg(yaw, 0.0, 0.0),
            translation: Vector3::new(0.0, 20.0, 450.0),
        };
        let t0 = std::time::Instant::now();
        let mesh = head.render_mesh(&weights, &pose);
        let view = View {
            camera: Camera::pinhole(700.0, 700.0, 319.5, 239.5),
            pose: Pose::identity(),
            width: 640,
            height: 480,
        };
        let f = render(
            &mesh,
            &tex,
            &Light::default(),
            &Background::default(),
            &view,
            &RenderOptions::default(),
        );
        println!("{name}: {:?}", t0.elapsed());
        let img = image::RgbImage::from_raw(640, 480, f.to_rgb8()).unwrap();
        img.save(format!("{out}/{name}.png")).unwrap();
        tiles.push(image::imageops::crop_imm(&img, 160, 40, 320, 440).to_image());
    }
    let mut m = image::RgbImage::new(320 * 3, 440 * 2);
    for (i, t) in tiles.iter().enumerate() {
        image::imageops::replace(&mut m, t, (i % 3) as i64 * 320, (i / 3) as i64 * 440);
    }
    m.save(format!("{out}/montage.png")).unwrap();
}
