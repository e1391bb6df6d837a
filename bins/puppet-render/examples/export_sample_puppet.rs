//! Writes the project's own sample puppet: face-synth's procedural head (subject seed 1,
//! closed at the back: `ProceduralHead::closed`)
//! as an `.obj`, with its strings (the head's landmark vertices) of the facecap-sparse
//! scheme (`head.strings`) and of facecap-expressive (`head-expressive.strings`).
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
