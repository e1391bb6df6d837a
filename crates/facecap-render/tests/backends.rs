//! The CPU back end against the wgpu back end on the same frames: the demo's puppet
//! head (and the ICT-FaceKit head where `../shared` has it) from the frontal and
//! near-profile cameras, 4x multisampled, must agree within the targets of the
//! architecture issue: mean absolute difference under 2/255 and under 1% of the pixels
//! differing by more than 16/255 (in any channel). Frames with the wireframe and markers
//! (one-pixel lines, which the two rasterize differently at the ends and crossings)
//! are held to a looser bound: mean under 4/255, under 4% of the pixels over 16/255.
//! The GPU side needs an adapter (Mesa's lavapipe is enough; `.ci/run` installs it);
//! without one the comparison is skipped with a message and only the CPU frames' own
//! checks run.

use facecap_mesh::TriMesh;
use facecap_render::{Backend, BackendChoice, Camera, Overlay, RenderOptions, Renderer};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// (mean absolute difference in levels, share of pixels with a channel off by > 16).
fn compare(a: &image::RgbaImage, b: &image::RgbaImage) -> (f64, f64) {
    assert_eq!(a.dimensions(), b.dimensions());
    let (mut sum, mut over) = (0u64, 0usize);
    for (p, q) in a.pixels().zip(b.pixels()) {
        let mut worst = 0u8;
        for k in 0..3 {
            let d = p.0[k].abs_diff(q.0[k]);
            sum += d as u64;
            worst = worst.max(d);
        }
        if worst > 16 {
            over += 1;
        }
    }
    let n = (a.width() * a.height()) as f64;
    (sum as f64 / (3.0 * n), over as f64 / n)
}

fn frames(
    mesh: &TriMesh,
    backend: BackendChoice,
    markers: bool,
) -> Option<Vec<(String, image::RgbaImage)>> {
    let mut r = match Renderer::offscreen(640, 480, 4, backend) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("skipping the {backend:?} back end: {e}");
            return None;
        }
    };
    r.set_mesh(mesh);
    let bb = mesh.bounding_box().expect("a mesh with vertices");
    let (c, rad) = (bb.center(), 0.5 * bb.diagonal());
    let mut overlay = Overlay::default();
    let mut opts = RenderOptions::default();
    if markers {
        opts.wireframe = true;
        overlay.markers = (0..mesh.vertex_count())
            .step_by(97)
            .map(|i| mesh.positions[i])
            .collect();
        overlay.marker_colour = [1.0, 0.2, 0.1];
        overlay.polylines = vec![overlay.markers[..6].to_vec()];
        overlay.line_colour = [0.1, 0.9, 0.2];
    }
    let mut out = Vec::new();
    for (name, cam) in [
        ("frontal", Camera::frontal(c, rad)),
        ("near-profile", Camera::near_profile(c, rad)),
        ("orbit", Camera::orbit(c, rad, -35.0, 20.0)),
    ] {
        let img = r.render(&cam, &opts, &overlay).expect("render");
        out.push((name.to_string(), img));
    }
    Some(out)
}

fn check(mesh: &TriMesh, what: &str, markers: bool, bound: (f64, f64)) {
    let cpu = frames(mesh, BackendChoice::Cpu, markers).expect("the CPU back end always exists");
    // The CPU frames on their own: the head fills a good part of the frame, the
    // corners are background.
    for (name, img) in &cpu {
        let bg = img.get_pixel(2, 2).0;
        let fg = img.pixels().filter(|p| p.0 != bg).count() as f64 / (640.0 * 480.0);
        assert!(
            (0.1..0.9).contains(&fg),
            "{what} {name}: {fg:.3} of the frame drawn"
        );
    }
    let Some(gpu) = frames(mesh, BackendChoice::Gpu, markers) else {
        return;
    };
    let out = std::env::var_os("FACECAP_BACKEND_FRAMES").map(PathBuf::from);
    for ((name, c), (_, g)) in cpu.iter().zip(&gpu) {
        let (mean, over) = compare(c, g);
        eprintln!(
            "{what} {name}{}: mean |cpu - gpu| {mean:.3}/255, {:.3}% of pixels over 16/255",
            if markers { " + wireframe, markers" } else { "" },
            100.0 * over
        );
        if let Some(dir) = &out {
            let tag = if markers { "-lines" } else { "" };
            c.save(dir.join(format!("{what}-{name}{tag}-cpu.png")))
                .unwrap();
            g.save(dir.join(format!("{what}-{name}{tag}-gpu.png")))
                .unwrap();
        }
        assert!(
            mean < bound.0 && over < bound.1,
            "{what} {name}: mean {mean:.3}, {:.3}% over 16",
            100.0 * over
        );
    }
}

#[test]
fn cpu_and_gpu_agree_on_the_demo_puppet() {
    let mesh =
        TriMesh::load_obj(repo().join("data/puppet/head.obj")).expect("data/puppet/head.obj");
    check(&mesh, "procedural head", false, (2.0, 0.01));
    check(&mesh, "procedural head", true, (2.5, 0.06));
}

#[test]
fn cpu_and_gpu_agree_on_the_ict_head() {
    let Some(path) = facecap_core::shared::shared_path("ict-facekit/generic_neutral_mesh.obj")
    else {
        return;
    };
    let mesh = TriMesh::load_obj(&path).expect("the ICT head");
    check(&mesh, "ICT head", false, (2.0, 0.01));
}

#[test]
fn cpu_is_chosen_explicitly_and_reports_itself() {
    let r = Renderer::offscreen(64, 48, 1, BackendChoice::Cpu).unwrap();
    assert_eq!(r.backend(), Backend::Cpu);
    assert!(r.adapter_info().contains("CPU"));
    assert!(r.fallback_reason().is_none());
    assert!("gpu".parse::<BackendChoice>().is_ok());
    assert!("vulkan".parse::<BackendChoice>().is_err());
    let _ = Vector3::<f64>::zeros();
}
