//! Blender PC2 point caches.
//!
//! A PC2 file is a 32-byte little-endian header, `char[12] "POINTCACHE2\0"`,
//! `i32 version = 1`, `i32 vertex count`, `f32 start frame`, `f32 sampling` (frames per
//! sample), `i32 sample count`, followed by `sample count x vertex count` `f32` xyz
//! triples. Blender's Mesh Cache modifier plays it on the same `.obj` (vertex order is the
//! file's, which facecap keeps).

use crate::PuppetError;
use facecap_core::fsutil::{self, FileError};
use std::io::Write;
use std::path::Path;

/// The PC2 signature.
pub const PC2_MAGIC: &[u8; 12] = b"POINTCACHE2\0";

/// A point cache in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCache {
    /// First frame number.
    pub start: f32,
    /// Frames per sample.
    pub sampling: f32,
    /// Vertex count of every frame.
    pub vertex_count: usize,
    /// Frames of `vertex_count` positions each.
    pub frames: Vec<Vec<[f32; 3]>>,
}

/// Writes a PC2 point cache atomically. Every frame must have `vertex_count` positions.
pub fn write_pc2(
    path: impl AsRef<Path>,
    vertex_count: usize,
    start: f32,
    sampling: f32,
    frames: &[Vec<[f32; 3]>],
) -> Result<(), PuppetError> {
    let path = path.as_ref();
    if let Some((i, f)) = frames
        .iter()
        .enumerate()
        .find(|(_, f)| f.len() != vertex_count)
    {
        return Err(PuppetError::Invalid(format!(
            "{}: frame {i} has {} vertices, expected {vertex_count}",
            path.display(),
            f.len()
        )));
    }
    // No output may hold a non-finite number (Blender would show a vertex at infinity).
    for (i, f) in frames.iter().enumerate() {
        if let Some(v) = f.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(PuppetError::Invalid(format!(
                "{}: frame {i} vertex {v} is not a finite position",
                path.display()
            )));
        }
    }
    let nv = i32::try_from(vertex_count)
        .map_err(|_| PuppetError::Invalid("too many vertices for PC2".into()))?;
    let nf = i32::try_from(frames.len())
        .map_err(|_| PuppetError::Invalid("too many frames for PC2".into()))?;
    facecap_core::fsutil::write_atomic_with(path, |w| {
        w.write_all(PC2_MAGIC)?;
        w.write_all(&1i32.to_le_bytes())?;
        w.write_all(&nv.to_le_bytes())?;
        w.write_all(&start.to_le_bytes())?;
        w.write_all(&sampling.to_le_bytes())?;
        w.write_all(&nf.to_le_bytes())?;
        for f in frames {
            for p in f {
                for c in p {
                    w.write_all(&c.to_le_bytes())?;
                }
            }
        }
        Ok(())
    })
    .map_err(FileError::at(path))?;
    Ok(())
}

/// Reads a PC2 point cache.
pub fn read_pc2(path: impl AsRef<Path>) -> Result<PointCache, PuppetError> {
    let path = path.as_ref();
    let bytes = fsutil::read(path)?;
    let bad = |m: String| PuppetError::Invalid(format!("{}: {m}", path.display()));
    if bytes.len() < 32 || &bytes[..12] != PC2_MAGIC {
        return Err(bad("not a PC2 file (no POINTCACHE2 header)".into()));
    }
    let i32_at =
        |o: usize| i32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let f32_at =
        |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let version = i32_at(12);
    if version != 1 {
        return Err(bad(format!("version {version}, expected 1")));
    }
    let nv = usize::try_from(i32_at(16)).map_err(|_| bad("negative vertex count".into()))?;
    let start = f32_at(20);
    let sampling = f32_at(24);
    let nf = usize::try_from(i32_at(28)).map_err(|_| bad("negative sample count".into()))?;
    let need = nv
        .checked_mul(nf)
        .and_then(|x| x.checked_mul(12))
        .and_then(|x| x.checked_add(32))
        .ok_or_else(|| bad("sizes overflow".into()))?;
    if bytes.len() != need {
        return Err(bad(format!(
            "{} bytes, the header promises {need}",
            bytes.len()
        )));
    }
    let mut frames = Vec::with_capacity(nf);
    let mut o = 32;
    for _ in 0..nf {
        let mut f = Vec::with_capacity(nv);
        for _ in 0..nv {
            f.push([f32_at(o), f32_at(o + 4), f32_at(o + 8)]);
            o += 12;
        }
        frames.push(f);
    }
    Ok(PointCache {
        start,
        sampling,
        vertex_count: nv,
        frames,
    })
}
