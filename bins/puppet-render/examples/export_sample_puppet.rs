//! Writes the project's own sample puppet: face-synth's procedural head (subject seed 1)
//! as an `.obj`, with its facecap-sparse strings (the head's landmark vertices).
//!
//! `cargo run -p puppet-render --example export_sample_puppet -- data/puppet`

use anyhow::{Context, Result};
use facecap_core::scheme::Scheme;
use facecap_puppet::Strings;
use facecap_synth::head::Subject;
use facecap_synth::procedural::ProceduralHead;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn main() -> Result<()> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .context("usage: export_sample_puppet OUT_DIR")?,
    );
    std::fs::create_dir_all(&out)?;
    let head = ProceduralHead::new(Subject::generate(1, 0).shape);
    let mut mesh = head.to_trimesh(&BTreeMap::new())?;
    // Keep the sample small: positions to 1e-4 (mm), no texture coordinates, normals
    // computed at load.
    for p in &mut mesh.positions {
        *p = p.map(|c| (c * 1e4).round() / 1e4);
    }
    mesh.texcoords.clear();
    mesh.triangle_texcoords = None;
    mesh.normals = None;
    let scheme = Scheme::builtin("facecap-sparse")?;
    let names = scheme
        .names()
        .context("facecap-sparse has no point names")?;
    let vertices = names
        .iter()
        .map(|n| {
            head.landmarks
                .get(n)
                .copied()
                .with_context(|| format!("the procedural head has no landmark '{n}'"))
        })
        .collect::<Result<Vec<u32>>>()?;
    let mut strings = Strings::from_vertices("facecap-sparse", vertices);
    strings.mesh_vertices = Some(mesh.vertex_count());
    strings.mesh = Some("head.obj".into());
    strings.check_mesh(&mesh)?;
    mesh.write_obj(out.join("head.obj"))?;
    strings.write(out.join("head.strings"))?;
    eprintln!(
        "{}: {} vertices, {} triangles; {} strings",
        out.display(),
        mesh.vertex_count(),
        mesh.triangle_count(),
        strings.len()
    );
    Ok(())
}
