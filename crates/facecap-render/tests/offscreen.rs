//! Offscreen rendering against known answers: a lit box in front of the camera covers the
//! image centre and leaves the corners background; a per-part colour shows up; moving the
//! vertices moves the picture. Each test runs on both back ends: the CPU one always, the
//! wgpu one where an adapter exists (skipped with a message elsewhere).

use facecap_mesh::{Material, Part, TriMesh};
use facecap_render::{BackendChoice, Camera, Overlay, RenderOptions, Renderer};
use nalgebra::Vector3;

/// A renderer of each back end that exists here (the CPU one always).
fn renderers(w: u32, h: u32) -> Vec<Renderer> {
    let mut out = Vec::new();
    for choice in [BackendChoice::Cpu, BackendChoice::Gpu] {
        match Renderer::offscreen(w, h, facecap_render::SAMPLES, choice) {
            Ok(r) => out.push(r),
            Err(e) => eprintln!("skipping the {choice:?} back end: {e}"),
        }
    }
    assert!(!out.is_empty());
    out
}

/// Two quads facing +z: a red one on the left (x < 0), a green one on the right.
fn two_quads() -> TriMesh {
    let p = |x: f64, y: f64| Vector3::new(x, y, 0.0);
    let pos = vec![
        p(-1.0, -1.0),
        p(0.0, -1.0),
        p(0.0, 1.0),
        p(-1.0, 1.0),
        p(0.0, -1.0),
        p(1.0, -1.0),
        p(1.0, 1.0),
        p(0.0, 1.0),
    ];
    let mut m =
        TriMesh::from_triangles(pos, vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]).unwrap();
    m.materials = vec![
        Material {
            name: "red".into(),
            diffuse: [1.0, 0.0, 0.0],
            diffuse_texture: None,
        },
        Material {
            name: "green".into(),
            diffuse: [0.0, 1.0, 0.0],
            diffuse_texture: None,
        },
    ];
    m.parts = vec![
        Part {
            name: "left".into(),
            triangles: 0..2,
            material: Some(0),
        },
        Part {
            name: "right".into(),
            triangles: 2..4,
            material: Some(1),
        },
    ];
    m.validate().unwrap();
    m
}

#[test]
fn frontal_view_shows_both_parts_in_their_colours() {
    for mut r in renderers(160, 120) {
        eprintln!("adapter: {}", r.adapter_info());
        let m = two_quads();
        r.set_mesh(&m);
        let cam = Camera::frontal(Vector3::zeros(), 1.2);
        let opts = RenderOptions::default();
        let img = r.render(&cam, &opts, &Overlay::default()).unwrap();
        assert_eq!(img.dimensions(), (160, 120));
        let px = |x: u32, y: u32| img.get_pixel(x, y).0;
        let left = px(55, 60);
        let right = px(105, 60);
        assert!(
            left[0] > 150 && left[0] > left[1] + 120 && left[0] > left[2] + 120,
            "left {left:?}"
        );
        assert!(
            right[1] > 150 && right[1] > right[0] + 120 && right[1] > right[2] + 120,
            "right {right:?}"
        );
        let corner = px(2, 2);
        assert!(corner[0] < 60 && corner[1] < 60, "corner {corner:?}");
        // Wireframe darkens some pixels on the surface; markers draw in their colour.
        let wire = r
            .render(
                &cam,
                &RenderOptions {
                    wireframe: true,
                    ..opts
                },
                &Overlay::default(),
            )
            .unwrap();
        let diff = img
            .pixels()
            .zip(wire.pixels())
            .filter(|(a, b)| a != b)
            .count();
        assert!(diff > 100, "wireframe changed {diff} pixels");
        let ov = Overlay {
            markers: vec![Vector3::new(0.5, 0.5, 0.0)],
            marker_colour: [0.0, 0.0, 1.0],
            marker_size: 0.1,
            ..Default::default()
        };
        let with = r.render(&cam, &opts, &ov).unwrap();
        assert!(
            with.pixels().any(|p| p.0[2] > 200 && p.0[0] < 50),
            "no blue marker"
        );
    }
}

#[test]
fn moving_vertices_moves_the_picture_and_profile_differs() {
    for mut r in renderers(160, 120) {
        let m = two_quads();
        r.set_mesh(&m);
        let cam = Camera::frontal(Vector3::zeros(), 1.2);
        let a = r
            .render(&cam, &RenderOptions::default(), &Overlay::default())
            .unwrap();
        // Shift everything up by 0.5: the bottom rows become background.
        let shifted: Vec<[f32; 3]> = m
            .positions_f32()
            .iter()
            .map(|p| [p[0], p[1] + 0.5, p[2]])
            .collect();
        r.set_positions(&shifted).unwrap();
        let b = r
            .render(&cam, &RenderOptions::default(), &Overlay::default())
            .unwrap();
        let low = |img: &image::RgbaImage| {
            (0..160)
                .filter(|&x| img.get_pixel(x, 100).0[0] > 150)
                .count()
        };
        assert!(low(&a) > 10 && low(&b) == 0, "{} {}", low(&a), low(&b));
        assert!(r.set_positions(&shifted[..3]).is_err());
        let p = r
            .render(
                &Camera::near_profile(Vector3::zeros(), 1.2),
                &RenderOptions::default(),
                &Overlay::default(),
            )
            .unwrap();
        let red =
            |img: &image::RgbaImage| img.pixels().filter(|q| q.0[0] > 100 && q.0[1] < 60).count();
        assert!(
            red(&p) < red(&b),
            "the side view should foreshorten the quads"
        );
    }
}

/// Resizing re-creates the attachments: the next frame has the new size and still shows
/// the red half on the left, the green half on the right. `present()` is refused on an
/// offscreen renderer, and a zero size on resize.
#[test]
fn resize_changes_the_frame_size() {
    for mut r in renderers(64, 48) {
        r.set_mesh(&two_quads());
        let cam = Camera::frontal(Vector3::zeros(), 1.5);
        let opts = RenderOptions::default();
        let img = r.render(&cam, &opts, &Overlay::default()).unwrap();
        assert_eq!(img.dimensions(), (64, 48));
        r.resize(100, 40).unwrap();
        assert_eq!(r.size(), (100, 40));
        let img = r.render(&cam, &opts, &Overlay::default()).unwrap();
        assert_eq!(img.dimensions(), (100, 40));
        let left = img.get_pixel(42, 20).0;
        let right = img.get_pixel(58, 20).0;
        // Lit colours pick up some white highlight: compare the dominant channel.
        assert!(left[0] as i32 > left[1] as i32 + 100, "left {left:?}");
        assert!(right[1] as i32 > right[0] as i32 + 100, "right {right:?}");
        assert!(r.resize(0, 10).is_err());
        assert!(r.present(&cam, &opts, &Overlay::default()).is_err());
    }
}
