//! Shape archives: a `.tar.gz` of `.obj` files on one topology (e.g. the ICT-FaceKit's
//! `blendshapes.tar.gz`, one expression per file), read straight from the archive without
//! unpacking it. Only the vertex positions (`v` lines) are read; the faces are the base
//! mesh's. The one reader of such archives: `facecap-puppet` evaluates its deformers on
//! them and `facecap-synth` animates its ICT head with them.

use crate::MeshError;
use facecap_core::fsutil::{FileError, LineError};
use nalgebra::Vector3;
use std::io::Read;
use std::path::Path;

/// The vertex positions (`v` lines) of an `.obj` text; `name` names it in errors.
pub fn obj_positions(text: &str, name: &Path) -> Result<Vec<Vector3<f64>>, MeshError> {
    let mut out = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let Some(rest) = line.strip_prefix("v ") else {
            continue;
        };
        let mut it = rest.split_ascii_whitespace().map(|s| s.parse::<f64>());
        match (it.next(), it.next(), it.next()) {
            (Some(Ok(x)), Some(Ok(y)), Some(Ok(z))) => out.push(Vector3::new(x, y, z)),
            _ => {
                return Err(MeshError::Parse(LineError {
                    path: name.to_path_buf(),
                    line: ln + 1,
                    message: "malformed vertex".into(),
                }));
            }
        }
    }
    Ok(out)
}

/// One member of a shape archive: its file stem and vertex positions.
pub type NamedPositions = (String, Vec<Vector3<f64>>);

/// Every `.obj` in the `.tar.gz` archive at `path`: (file stem, vertex positions), sorted
/// by name. Errors name the archive (and the member, as `ARCHIVE:MEMBER`).
pub fn read_obj_archive(path: &Path) -> Result<Vec<NamedPositions>, MeshError> {
    let io = FileError::at(path);
    let file = std::fs::File::open(path).map_err(io)?;
    let mut ar = tar::Archive::new(flate2::read::GzDecoder::new(std::io::BufReader::new(file)));
    let mut out = Vec::new();
    for entry in ar.entries().map_err(io)? {
        let mut e = entry.map_err(io)?;
        let member = e.path().map_err(io)?.to_path_buf();
        if member.extension().is_none_or(|x| x != "obj") {
            continue;
        }
        let Some(stem) = member.file_stem().map(|s| s.to_string_lossy().into_owned()) else {
            continue;
        };
        let mut text = String::new();
        e.read_to_string(&mut text).map_err(io)?;
        let name = format!("{}:{}", path.display(), member.display());
        out.push((stem, obj_positions(&text, Path::new(&name))?));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A gzipped tar of `(member name, text)`.
    fn archive(dir: &Path, files: &[(&str, &str)]) -> std::path::PathBuf {
        let p = dir.join("shapes.tar.gz");
        let gz = flate2::write::GzEncoder::new(
            std::fs::File::create(&p).unwrap(),
            flate2::Compression::fast(),
        );
        let mut b = tar::Builder::new(gz);
        for (name, text) in files {
            let mut h = tar::Header::new_gnu();
            h.set_size(text.len() as u64);
            h.set_mode(0o644);
            h.set_cksum();
            b.append_data(&mut h, name, text.as_bytes()).unwrap();
        }
        b.into_inner().unwrap().finish().unwrap();
        p
    }

    #[test]
    fn reads_every_obj_sorted_and_names_bad_members() {
        let d = tempfile::tempdir().unwrap();
        let p = archive(
            d.path(),
            &[
                ("shapes/smile.obj", "v 1 2 3\nvt 0 0\nv 4 5 6\nf 1 2 1\n"),
                ("shapes/README.txt", "not a shape"),
                ("shapes/blink.obj", "# c\nv -1 0 0.5\n"),
            ],
        );
        let s = read_obj_archive(&p).unwrap();
        let names: Vec<&str> = s.iter().map(|x| x.0.as_str()).collect();
        assert_eq!(names, ["blink", "smile"]);
        assert_eq!(
            s[1].1,
            vec![Vector3::new(1.0, 2.0, 3.0), Vector3::new(4.0, 5.0, 6.0)]
        );
        let bad = archive(d.path(), &[("x/bad.obj", "v 1 2\n")]);
        let e = read_obj_archive(&bad).unwrap_err().to_string();
        assert!(
            e.contains("shapes.tar.gz:x/bad.obj:1") && e.contains("malformed vertex"),
            "{e}"
        );
        let e = read_obj_archive(&d.path().join("missing.tar.gz")).unwrap_err();
        assert!(e.to_string().contains("missing.tar.gz"), "{e}");
    }
}
