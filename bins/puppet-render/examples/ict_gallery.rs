//! Renders the ICT FaceKit puppet driven through the runtime pipeline (Procrustes
//! alignment, ratios, deformer) by the landmarks of its own expression blendshapes:
//! neutral and six expressions, frontal and near-profile, deformed (RBF and IDW) next to
//! the true blendshape mesh.
//!
//! `cargo run --release -p puppet-render --example ict_gallery -- OUT_DIR [ICT_DIR]`
//! (nothing of the FaceKit is written into the repository; OUT_DIR should be outside it).

use anyhow::{Context, Result};
use facecap_core::scheme::Scheme;
use facecap_core::shape::{Coordinates, Shape3};
use facecap_puppet::{Animator, DeformKind, IdwOptions, Puppet, RbfOptions, ict};
use facecap_render::{Camera, Overlay, RenderOptions, Renderer};
use nalgebra::Vector3;
use std::path::PathBuf;

fn main() -> Result<()> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .context("usage: ict_gallery OUT_DIR [ICT_DIR]")?,
    );
    let dir = std::env::args()
        .nth(2)
        .map(PathBuf::from)
        .unwrap_or_else(|| facecap_core::shared::data_dir().join("ict-facekit"));
    std::fs::create_dir_all(&out)?;
    let (mesh, strings) = ict::read_neutral(&dir)?;
    let scheme = Scheme::builtin("ibug-68")?;
    let shapes = ict::read_blendshapes(dir.join("blendshapes.tar.gz"))?;
    let get = |n: &str| {
        shapes
            .iter()
            .find(|s| s.0 == n)
            .map(|s| &s.1)
            .with_context(|| format!("no blendshape {n}"))
    };
    let neutral = mesh.positions.clone();
    // Expressions as sums of blendshape offsets.
    let exprs: Vec<(&str, Vec<&str>)> = vec![
        ("neutral", vec![]),
        ("jaw_open", vec!["jawOpen"]),
        ("smile", vec!["mouthSmile_L", "mouthSmile_R"]),
        (
            "brows_up",
            vec![
                "browInnerUp_L",
                "browInnerUp_R",
                "browOuterUp_L",
                "browOuterUp_R",
            ],
        ),
        ("blink", vec!["eyeBlink_L", "eyeBlink_R"]),
        ("pucker", vec!["mouthPucker"]),
        (
            "frown",
            vec!["mouthFrown_L", "mouthFrown_R", "browDown_L", "browDown_R"],
        ),
    ];
    let bind = |kind| Puppet::bind(mesh.clone(), strings.clone(), Some(&scheme), kind);
    let rbf = bind(DeformKind::Rbf(RbfOptions::default()))?;
    let idw = bind(DeformKind::Idw(IdwOptions::default()))?;
    let lm = |pos: &[Vector3<f64>]| -> Shape3 {
        Shape3::from_points(
            strings.vertices.iter().map(|&v| pos[v as usize]).collect(),
            Coordinates::Pixels,
        )
    };
    // The "captured" control shapes live in another frame: rotated, scaled, moved.
    let rot = nalgebra::Rotation3::from_euler_angles(0.1, -0.3, 0.05);
    let capture = |s: &Shape3| -> Shape3 {
        Shape3::from_points(
            s.points
                .iter()
                .map(|p| rot * p * 12.0 + Vector3::new(300.0, 200.0, 50.0))
                .collect(),
            Coordinates::Pixels,
        )
    };
    // Align on the landmarks ICT marks as rigid (jaw ends, eye corners, nose).
    let rigid = vec![0, 36, 39, 42, 45, 16, 28, 31, 35];
    let animator = Animator::with_alignment(
        &rbf.l_base,
        &capture(&lm(&neutral)),
        facecap_core::procrustes::FitKind::Similarity,
        Some(rigid),
    )?;
    let mut r = Renderer::new_offscreen(640, 480)?;
    eprintln!("adapter: {}", r.adapter_info());
    r.set_mesh(&mesh);
    let lb = facecap_mesh::Aabb::of_points(&rbf.l_base).context("landmarks")?;
    let (c, rad) = (lb.center(), 0.75 * lb.diagonal());
    let views = [
        ("frontal", Camera::frontal(c, rad)),
        ("near_profile", Camera::near_profile(c, rad)),
    ];
    for (name, parts) in &exprs {
        let mut target = neutral.clone();
        for p in parts {
            let b = get(p)?;
            for (t, (bv, nv)) in target.iter_mut().zip(b.iter().zip(&neutral)) {
                *t += bv - nv;
            }
        }
        let t = animator.translations(&capture(&lm(&target)))?;
        let variants: Vec<(&str, Vec<Vector3<f64>>)> = vec![
            ("rbf", rbf.pose(&t)?),
            ("idw", idw.pose(&t)?),
            ("true", target.clone()),
        ];
        for (label, pos) in &variants {
            let p32: Vec<[f32; 3]> = pos
                .iter()
                .map(|p| [p.x as f32, p.y as f32, p.z as f32])
                .collect();
            r.set_positions(&p32)?;
            let lmk: Vec<Vector3<f64>> =
                strings.vertices.iter().map(|&v| pos[v as usize]).collect();
            let overlay = Overlay {
                polylines: ["right_eyebrow", "left_eyebrow"]
                    .iter()
                    .filter_map(|g| scheme.group(g))
                    .map(|g| g.iter().map(|&k| lmk[k]).collect())
                    .collect(),
                markers: lmk,
                marker_colour: [1.0, 0.15, 0.1],
                line_colour: [0.1, 0.9, 0.2],
                marker_size: 0.15,
            };
            for (vname, cam) in &views {
                let img = r.render(cam, &RenderOptions::default(), &overlay)?;
                img.save(out.join(format!("{name}_{label}_{vname}.png")))?;
            }
        }
        eprintln!("{name}: done");
    }
    Ok(())
}
