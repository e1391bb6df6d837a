//! Wavefront `.obj` reading and writing.
//!
//! Read: `v` (extra colour columns ignored), `vt`, `vn`, `f` with any of the `v`, `v/vt`,
//! `v//vn`, `v/vt/vn` corner forms and negative (relative) indices, polygons triangulated
//! as fans around their first corner, `o`/`g` names and `usemtl` runs kept as [`Part`]s,
//! `mtllib` material libraries read with `tobj` (relative to the `.obj`'s folder; a missing
//! library leaves the materials grey). `l`, `p`, `s` and unknown statements are ignored.
//! Vertex numbering is exactly the file's `v` order.

use crate::{Material, MeshError, Part, TriMesh};
use facecap_core::fsutil::{self, FileError, LineError};
use nalgebra::{Vector2, Vector3};
use std::io::Write;
use std::path::{Path, PathBuf};

impl TriMesh {
    /// Reads a mesh from an `.obj` file (see the module docs of the format subset).
    ///
    /// Errors name the file and line: unreadable files, malformed numbers, face indices
    /// out of range, faces with fewer than three corners, and files without faces.
    pub fn load_obj(path: impl AsRef<Path>) -> Result<TriMesh, MeshError> {
        let path = path.as_ref();
        let text = fsutil::read_to_string(path)?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        parse_obj(&text, path, Some(&dir))
    }

    /// Parses `.obj` text. `name` is used in error messages; material libraries are looked
    /// up in `mtl_dir` (none are read when it is `None`; materials then stay grey).
    pub fn parse_obj(
        text: &str,
        name: impl AsRef<Path>,
        mtl_dir: Option<&Path>,
    ) -> Result<TriMesh, MeshError> {
        parse_obj(text, name.as_ref(), mtl_dir)
    }

    /// Writes the mesh as an `.obj` file, atomically: vertices, texture coordinates (if
    /// any), per-vertex normals (if any), then each part as `o name` / `usemtl material`
    /// and its faces. If the mesh has materials a sibling `.mtl` with the same stem is
    /// written too (also atomically) and referenced by `mtllib`.
    pub fn write_obj(&self, path: impl AsRef<Path>) -> Result<(), MeshError> {
        let path = path.as_ref();
        self.validate()?;
        let mtl_name = if self.materials.is_empty() {
            None
        } else {
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "mesh".into());
            let name = format!("{stem}.mtl");
            let mtl_path = path.with_file_name(&name);
            let mut mtl = String::new();
            for m in &self.materials {
                mtl.push_str(&format!(
                    "newmtl {}\nKd {} {} {}\n",
                    m.name, m.diffuse[0], m.diffuse[1], m.diffuse[2]
                ));
                if let Some(t) = &m.diffuse_texture {
                    mtl.push_str(&format!("map_Kd {t}\n"));
                }
            }
            fsutil::write_atomic(&mtl_path, mtl.as_bytes()).map_err(FileError::at(&mtl_path))?;
            Some(name)
        };
        fsutil::write_atomic_with(path, |w| {
            writeln!(w, "# written by facecap-mesh")?;
            if let Some(n) = &mtl_name {
                writeln!(w, "mtllib {n}")?;
            }
            for p in &self.positions {
                writeln!(w, "v {} {} {}", p.x, p.y, p.z)?;
            }
            for t in &self.texcoords {
                writeln!(w, "vt {} {}", t.x, t.y)?;
            }
            if let Some(ns) = &self.normals {
                for n in ns {
                    writeln!(w, "vn {} {} {}", n.x, n.y, n.z)?;
                }
            }
            let has_n = self.normals.is_some();
            for part in &self.parts {
                writeln!(w, "o {}", part.name)?;
                if let Some(m) = part.material.and_then(|m| self.materials.get(m)) {
                    writeln!(w, "usemtl {}", m.name)?;
                }
                for t in part.triangles.clone() {
                    let tri = self.triangles[t];
                    let tt = self.triangle_texcoords.as_ref().map(|tt| tt[t]);
                    write!(w, "f")?;
                    for k in 0..3 {
                        let v = tri[k] + 1;
                        match (tt, has_n) {
                            (Some(tt), true) => write!(w, " {v}/{}/{v}", tt[k] + 1)?,
                            (Some(tt), false) => write!(w, " {v}/{}", tt[k] + 1)?,
                            (None, true) => write!(w, " {v}//{v}")?,
                            (None, false) => write!(w, " {v}")?,
                        }
                    }
                    writeln!(w)?;
                }
            }
            Ok(())
        })
        .map_err(FileError::at(path))?;
        Ok(())
    }
}

struct PartBuilder {
    parts: Vec<Part>,
    group: Option<String>,
    material: Option<usize>,
}

impl PartBuilder {
    /// Starts a new part at triangle `at` if the current one already has triangles,
    /// else relabels the current (empty) one.
    fn switch(&mut self, at: usize, materials: &[Material]) {
        let name = self
            .group
            .clone()
            .or_else(|| self.material.map(|m| materials[m].name.clone()))
            .unwrap_or_else(|| "default".into());
        match self.parts.last_mut() {
            Some(last) if last.triangles.is_empty() => {
                last.name = name;
                last.material = self.material;
            }
            _ => self.parts.push(Part {
                name,
                triangles: at..at,
                material: self.material,
            }),
        }
    }
}

fn parse_obj(text: &str, path: &Path, mtl_dir: Option<&Path>) -> Result<TriMesh, MeshError> {
    let perr = |line: usize, message: String| {
        MeshError::Parse(LineError {
            path: path.to_path_buf(),
            line,
            message,
        })
    };
    let mut positions: Vec<Vector3<f64>> = Vec::new();
    let mut texcoords: Vec<Vector2<f64>> = Vec::new();
    let mut file_normals: Vec<Vector3<f64>> = Vec::new();
    // Corners: (v, vt, vn) with usize::MAX meaning absent.
    let mut corners: Vec<[(usize, usize, usize); 3]> = Vec::new();
    let mut materials: Vec<Material> = Vec::new();
    let mut libs: Vec<(usize, String)> = Vec::new();
    let mut pb = PartBuilder {
        parts: vec![Part {
            name: "default".into(),
            triangles: 0..0,
            material: None,
        }],
        group: None,
        material: None,
    };
    let mut poly: Vec<(usize, usize, usize)> = Vec::new();

    let parse_f = |s: Option<&str>, line: usize, what: &str| -> Result<f64, MeshError> {
        let s = s.ok_or_else(|| perr(line, format!("{what}: missing coordinate")))?;
        let v: f64 = s
            .parse()
            .map_err(|_| perr(line, format!("{what}: '{s}' is not a number")))?;
        if !v.is_finite() {
            return Err(perr(line, format!("{what}: '{s}' is not finite")));
        }
        Ok(v)
    };
    let parse_vector3 = |it: &mut std::str::SplitWhitespace,
                         line: usize,
                         what: &str|
     -> Result<Vector3<f64>, MeshError> {
        let x = parse_f(it.next(), line, what)?;
        let y = parse_f(it.next(), line, what)?;
        let z = parse_f(it.next(), line, what)?;
        Ok(Vector3::new(x, y, z))
    };

    for (ln0, raw) in text.lines().enumerate() {
        let ln = ln0 + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut it = line.split_whitespace();
        let Some(key) = it.next() else { continue };
        match key {
            "v" => positions.push(parse_vector3(&mut it, ln, "vertex")?),
            "vt" => {
                let u = parse_f(it.next(), ln, "texture coordinate")?;
                let v = match it.next() {
                    Some(s) => parse_f(Some(s), ln, "texture coordinate")?,
                    None => 0.0,
                };
                texcoords.push(Vector2::new(u, v));
            }
            "vn" => file_normals.push(parse_vector3(&mut it, ln, "normal")?),
            "f" => {
                poly.clear();
                for c in it {
                    let mut fields = c.split('/');
                    let resolve =
                        |s: Option<&str>, count: usize, what: &str| -> Result<usize, MeshError> {
                            let s = match s {
                                None | Some("") => return Ok(usize::MAX),
                                Some(s) => s,
                            };
                            let i: i64 = s.parse().map_err(|_| {
                                perr(ln, format!("face: '{c}' is not a valid corner"))
                            })?;
                            let idx = if i > 0 {
                                (i - 1) as usize
                            } else if i < 0 && (-i) as usize <= count {
                                count - (-i) as usize
                            } else {
                                return Err(perr(
                                    ln,
                                    format!("face: {what} index {i} is out of range (1..={count})"),
                                ));
                            };
                            if idx >= count {
                                return Err(perr(
                                    ln,
                                    format!("face: {what} index {i} is out of range (1..={count})"),
                                ));
                            }
                            Ok(idx)
                        };
                    let v = resolve(fields.next(), positions.len(), "vertex")?;
                    if v == usize::MAX {
                        return Err(perr(ln, format!("face: corner '{c}' has no vertex index")));
                    }
                    let vt = resolve(fields.next(), texcoords.len(), "texture coordinate")?;
                    let vn = resolve(fields.next(), file_normals.len(), "normal")?;
                    poly.push((v, vt, vn));
                }
                if poly.len() < 3 {
                    return Err(perr(
                        ln,
                        format!("face with {} corners (at least 3 needed)", poly.len()),
                    ));
                }
                for k in 1..poly.len() - 1 {
                    corners.push([poly[0], poly[k], poly[k + 1]]);
                }
                if let Some(last) = pb.parts.last_mut() {
                    last.triangles.end = corners.len();
                }
            }
            "o" | "g" => {
                let name = it.collect::<Vec<_>>().join(" ");
                pb.group = if name.is_empty() { None } else { Some(name) };
                pb.switch(corners.len(), &materials);
            }
            "usemtl" => {
                let name = it.collect::<Vec<_>>().join(" ");
                let idx = match materials.iter().position(|m| m.name == name) {
                    Some(i) => i,
                    None => {
                        materials.push(Material::named(name));
                        materials.len() - 1
                    }
                };
                pb.material = Some(idx);
                pb.switch(corners.len(), &materials);
            }
            "mtllib" => {
                for l in it {
                    libs.push((ln, l.to_string()));
                }
            }
            _ => {}
        }
    }
    if corners.is_empty() {
        return Err(MeshError::NoFaces {
            path: path.to_path_buf(),
            vertices: positions.len(),
        });
    }
    // Drop a trailing empty part (e.g. a `usemtl` after the last face).
    pb.parts.retain(|p| !p.triangles.is_empty());

    // Material colours from the libraries.
    if let Some(dir) = mtl_dir {
        for (_, lib) in &libs {
            let lp: PathBuf = dir.join(lib);
            let Ok(file) = std::fs::File::open(&lp) else {
                continue; // a missing library leaves the colours grey
            };
            let mut r = std::io::BufReader::new(file);
            let (mats, _) = tobj::load_mtl_buf(&mut r).map_err(|e| MeshError::Material {
                path: lp.clone(),
                message: e.to_string(),
            })?;
            for tm in mats {
                if let Some(m) = materials.iter_mut().find(|m| m.name == tm.name) {
                    if let Some(d) = tm.diffuse {
                        m.diffuse = [d[0] as f32, d[1] as f32, d[2] as f32];
                    }
                    m.diffuse_texture = tm.diffuse_texture.clone();
                }
            }
        }
    }

    let triangles: Vec<[u32; 3]> = corners
        .iter()
        .map(|c| [c[0].0 as u32, c[1].0 as u32, c[2].0 as u32])
        .collect();
    let all_vt = corners.iter().flatten().all(|c| c.1 != usize::MAX);
    let triangle_texcoords = if all_vt && !texcoords.is_empty() {
        Some(
            corners
                .iter()
                .map(|c| [c[0].1 as u32, c[1].1 as u32, c[2].1 as u32])
                .collect(),
        )
    } else {
        None
    };
    // Normals: file normals averaged per vertex where every corner has one, else computed.
    let all_vn = corners.iter().flatten().all(|c| c.2 != usize::MAX);
    let normals = if all_vn && !file_normals.is_empty() {
        let mut acc = vec![Vector3::zeros(); positions.len()];
        for c in corners.iter().flatten() {
            acc[c.0] += file_normals[c.2];
        }
        let computed = crate::compute_vertex_normals(&positions, &triangles);
        acc.iter()
            .zip(computed)
            .map(|(n, fallback)| {
                let l = n.norm();
                if l > 0.0 { n / l } else { fallback }
            })
            .collect()
    } else {
        crate::compute_vertex_normals(&positions, &triangles)
    };
    if positions.len() > u32::MAX as usize {
        return Err(MeshError::Invalid(format!(
            "{}: too many vertices for u32 indices",
            path.display()
        )));
    }
    let mesh = TriMesh {
        positions,
        triangles,
        normals: Some(normals),
        texcoords,
        triangle_texcoords,
        parts: pb.parts,
        materials,
    };
    mesh.validate()?;
    Ok(mesh)
}
