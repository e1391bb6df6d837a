//! Writes the project's own sample puppet: face-synth's procedural head (subject seed 1,
//! closed at the back: `ProceduralHead::closed`)
//! as an `.obj`, with its strings (the head's landmark vertices) of the facecap-sparse
//! scheme (`head.strings`) and of facecap-expressive (`head-expressive.strings`).
//!
//! `cargo run -p puppet-render --example export_sample_puppet -- data/puppet`

use anyhow::{Context, Result};
use facecap_core::scheme::Scheme;
use facecap_mesh::{Material, Part, TriMesh};
use facecap_puppet::Strings;
use facecap_synth::head::Subject;
use facecap_synth::procedural::{MAT_EYE, MAT_MOUTH, ProceduralHead};
use std::collections::BTreeMap;
use std::path::PathBuf;

fn main() -> Result<()> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .context("usage: export_sample_puppet OUT_DIR")?,
    );
    std::fs::create_dir_all(&out)?;
    let head = ProceduralHead::closed(Subject::generate(1, 0).shape);
    let mut mesh = head.to_trimesh(&BTreeMap::new())?;
    // Keep the sample small: positions to 1e-4 (mm), no texture coordinates, normals
    // computed at load.
    for p in &mut mesh.positions {
        *p = p.map(|c| (c * 1e4).round() / 1e4);
    }
    mesh.texcoords.clear();
    mesh.triangle_texcoords = None;
    mesh.normals = None;
    colour_parts(&head, &mut mesh);
    mesh.write_obj(out.join("head.obj"))?;
    for (scheme, file) in [
        ("facecap-sparse", "head.strings"),
        ("facecap-expressive", "head-expressive.strings"),
    ] {
        let scheme = Scheme::builtin(scheme)?;
        let names = scheme
            .names()
            .with_context(|| format!("{} has no point names", scheme.name()))?;
        let vertices = names
            .iter()
            .map(|n| {
                head.landmarks
                    .get(n)
                    .copied()
                    .with_context(|| format!("the procedural head has no landmark '{n}'"))
            })
            .collect::<Result<Vec<u32>>>()?;
        let mut strings = Strings::from_vertices(scheme.name(), vertices);
        strings.mesh_vertices = Some(mesh.vertex_count());
        strings.mesh = Some("head.obj".into());
        strings.check_mesh(&mesh)?;
        strings.write(out.join(file))?;
    }
    eprintln!(
        "{}: {} vertices, {} triangles; strings of facecap-sparse and facecap-expressive",
        out.display(),
        mesh.vertex_count(),
        mesh.triangle_count(),
    );
    Ok(())
}

/// Materials for the puppet's parts (`head.mtl`), so that it reads as a face without
/// textures: the skin the renderer's grey, the mouth's inside dark, the eye sockets
/// behind the lids a shadowed skin, and each eyeball a
/// white with an iris and a pupil (the caps of the ball round its forward axis, 32° and
/// 13° across). The triangles are grouped by part; the vertices keep their numbers.
fn colour_parts(head: &ProceduralHead, mesh: &mut TriMesh) {
    let p = &mesh.positions;
    // Each eyeball's centre: the mean of its vertices (a sphere's).
    let mut sum = [nalgebra::Vector3::zeros(); 2];
    let mut n = [0usize; 2];
    for (t, &m) in mesh.triangles.iter().zip(&head.tri_material) {
        if m == MAT_EYE {
            for &v in t {
                let side = usize::from(p[v as usize].x > 0.0);
                sum[side] += p[v as usize];
                n[side] += 1;
            }
        }
    }
    let centre = [sum[0] / n[0].max(1) as f64, sum[1] / n[1].max(1) as f64];
    // Parts in the order their colour wins at shared vertices: pupil, iris, white,
    // socket, mouth, skin.
    let names = ["pupil", "iris", "sclera", "socket", "mouth", "skin"];
    let colours = [
        [0.04, 0.04, 0.05],
        [0.22, 0.27, 0.33],
        [0.9, 0.88, 0.84],
        [0.3, 0.28, 0.28],
        [0.35, 0.16, 0.16],
        [0.7, 0.7, 0.7],
    ];
    let part_of = |t: &[u32; 3], m: u16| -> usize {
        match m {
            MAT_EYE => {
                let c = (p[t[0] as usize] + p[t[1] as usize] + p[t[2] as usize]) / 3.0;
                let side = usize::from(c.x > 0.0);
                let forward = (c - centre[side]).normalize().z;
                if forward > 13f64.to_radians().cos() {
                    0
                } else if forward > 32f64.to_radians().cos() {
                    1
                } else {
                    2
                }
            }
            // The cavity grids behind the eyes are the sockets.
            MAT_MOUTH => {
                let c = (p[t[0] as usize] + p[t[1] as usize] + p[t[2] as usize]) / 3.0;
                let near_eye = centre.iter().any(|e| (c - e).norm() < 25.0);
                if near_eye { 3 } else { 4 }
            }
            _ => 5,
        }
    };
    let mut grouped: Vec<Vec<[u32; 3]>> = vec![Vec::new(); names.len()];
    for (t, &m) in mesh.triangles.iter().zip(&head.tri_material) {
        grouped[part_of(t, m)].push(*t);
    }
    mesh.triangles.clear();
    mesh.parts.clear();
    mesh.materials.clear();
    for (k, tris) in grouped.into_iter().enumerate() {
        let start = mesh.triangles.len();
        mesh.triangles.extend(tris);
        mesh.materials.push(Material {
            name: names[k].to_string(),
            diffuse: colours[k],
            diffuse_texture: None,
        });
        mesh.parts.push(Part {
            name: names[k].to_string(),
            triangles: start..mesh.triangles.len(),
            material: Some(k),
        });
    }
}
