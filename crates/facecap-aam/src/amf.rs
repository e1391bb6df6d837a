//! The `.amf` container: a small, documented binary file of named sections.
//!
//! An `.amf` ("appearance model file") holds everything the fitter needs. The container
//! knows nothing of AAMs: it stores named byte sections with a checksum each, and
//! refuses files that are truncated, corrupted, of another format version or of another
//! kind with a message that says which. [`crate::model`] decides what goes into the
//! sections (see its documentation for the section list of an AAM).
//!
//! # Layout (format version 1)
//! All integers are little-endian; the byte-order field lets a reader tell a file
//! written the other way round (it is refused, not guessed).
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `\x89AMF\r\n\x1a\n` (like PNG's: catches text-mode and 7-bit transfers) |
//! | 8 | 4 | byte-order mark, the u32 `0x01020304` |
//! | 12 | 4 | format version (u32, currently 1) |
//! | 16 | 8 | kind, ASCII padded with NUL (`AAM` for an appearance model) |
//! | 24 | 4 | section count `n` (u32) |
//! | 28 | 4 | reserved, 0 |
//! | 32 | 32·n | section table: per section an 8-byte ASCII tag (NUL-padded), the u64 offset of its data from the start of the file, its u64 length in bytes, its CRC-32, and 4 reserved bytes |
//! | 32+32n | 4 | CRC-32 of bytes `0 .. 32+32n` (the header and table) |
//! | … | | section data, each starting on the first 8-byte boundary after the one before (zero bytes between), in table order; the file ends with the last section |
//!
//! The checksum is CRC-32 (IEEE 802.3, reflected polynomial `0xEDB88320`, initial value
//! and final XOR `0xFFFFFFFF`, as in zlib and PNG): [`crc32`].
//!
//! Inside sections, values are written with [`ByteWriter`] and read back with
//! [`ByteReader`]: little-endian integers and IEEE floats, arrays as a u64 length followed
//! by the elements, strings as UTF-8 arrays.

use std::path::{Path, PathBuf};

/// The 8 magic bytes every `.amf` starts with.
pub const MAGIC: [u8; 8] = *b"\x89AMF\r\n\x1a\n";
/// The byte-order mark as written by a little-endian writer.
pub const BYTE_ORDER_MARK: u32 = 0x0102_0304;
/// The format version this code writes and reads.
pub const FORMAT_VERSION: u32 = 1;
const HEADER_SIZE: usize = 32;
const ENTRY_SIZE: usize = 32;
/// Refuse section tables larger than this (a corrupted count would otherwise ask for
/// absurd allocations).
const MAX_SECTIONS: usize = 4096;

/// Why a container could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum AmfError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The system error.
        source: std::io::Error,
    },
    /// The file is not an `.amf` at all.
    #[error("{path}: not an .amf file (bad magic bytes)")]
    NotAmf {
        /// The file.
        path: PathBuf,
    },
    /// The file ends before the header, table or a section does.
    #[error("{path}: file is truncated: {what}")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// What is missing.
        what: String,
    },
    /// A checksum does not match.
    #[error("{path}: file is corrupted: checksum mismatch in {what}")]
    Corrupted {
        /// The file.
        path: PathBuf,
        /// Which part ("header", "section 'TEXTURE'").
        what: String,
    },
    /// The byte-order mark is not the little-endian one.
    #[error(
        "{path}: byte-order mark {found:#010x} is not 0x01020304 (file written big-endian or damaged)"
    )]
    ByteOrder {
        /// The file.
        path: PathBuf,
        /// The mark found.
        found: u32,
    },
    /// Another format version.
    #[error(
        "{path}: .amf format version {found} is not supported (this build reads version {supported}); rebuild the model with this aam-build"
    )]
    Version {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u32,
        /// The version this build reads.
        supported: u32,
    },
    /// Another kind of file in the same container.
    #[error("{path}: this .amf holds a '{found}', not a '{expected}'")]
    WrongKind {
        /// The file.
        path: PathBuf,
        /// The kind expected.
        expected: String,
        /// The kind in the file.
        found: String,
    },
    /// A section the reader needs is not there.
    #[error("{path}: section '{tag}' is missing")]
    MissingSection {
        /// The file.
        path: PathBuf,
        /// The tag.
        tag: String,
    },
    /// The header or a section is structurally wrong.
    #[error("{path}: {what}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A tag or kind that cannot be written (too long, not ASCII, repeated).
    #[error("invalid container content: {0}")]
    Invalid(String),
}

/// The CRC-32 (IEEE) of `bytes`: the checksum of zlib, PNG and gzip.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32_update(0xFFFF_FFFF, bytes) ^ 0xFFFF_FFFF
}

fn crc32_table() -> &'static [u32; 256] {
    static TABLE: std::sync::OnceLock<[u32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [0u32; 256];
        for (i, e) in t.iter_mut().enumerate() {
            let mut c = i as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
            *e = c;
        }
        t
    })
}

fn crc32_update(mut crc: u32, bytes: &[u8]) -> u32 {
    let t = crc32_table();
    for &b in bytes {
        crc = t[((crc ^ b as u32) & 0xFF) as usize] ^ (crc >> 8);
    }
    crc
}

fn tag_bytes(tag: &str) -> Result<[u8; 8], AmfError> {
    if tag.is_empty() || tag.len() > 8 || !tag.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(AmfError::Invalid(format!(
            "tag '{tag}' must be 1 to 8 printable ASCII characters"
        )));
    }
    let mut out = [0u8; 8];
    out[..tag.len()].copy_from_slice(tag.as_bytes());
    Ok(out)
}

fn tag_string(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// A container in memory: its kind and its named sections, in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Container {
    /// The kind (at most 8 ASCII characters), e.g. `AAM`.
    pub kind: String,
    /// The sections, as (tag, bytes), in file order.
    pub sections: Vec<(String, Vec<u8>)>,
}

impl Container {
    /// An empty container of the given kind.
    pub fn new(kind: &str) -> Self {
        Container {
            kind: kind.to_string(),
            sections: Vec::new(),
        }
    }

    /// Appends a section.
    pub fn push(&mut self, tag: &str, bytes: Vec<u8>) {
        self.sections.push((tag.to_string(), bytes));
    }

    /// The section tags, in file order.
    pub fn tags(&self) -> impl Iterator<Item = &str> {
        self.sections.iter().map(|(t, _)| t.as_str())
    }

    /// The bytes of the first section with this tag.
    pub fn section(&self, tag: &str) -> Option<&[u8]> {
        self.sections
            .iter()
            .find(|(t, _)| t == tag)
            .map(|(_, b)| b.as_slice())
    }

    /// The bytes of a section the caller needs, or [`AmfError::MissingSection`].
    pub fn require(&self, tag: &str, path: &Path) -> Result<&[u8], AmfError> {
        self.section(tag).ok_or_else(|| AmfError::MissingSection {
            path: path.to_path_buf(),
            tag: tag.to_string(),
        })
    }

    /// The whole file as bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, AmfError> {
        let kind = tag_bytes(&self.kind)?;
        let n = self.sections.len();
        if n > MAX_SECTIONS {
            return Err(AmfError::Invalid(format!(
                "{n} sections (at most {MAX_SECTIONS})"
            )));
        }
        for (i, (t, _)) in self.sections.iter().enumerate() {
            tag_bytes(t)?;
            if self.sections[..i].iter().any(|(u, _)| u == t) {
                return Err(AmfError::Invalid(format!("section tag '{t}' repeated")));
            }
        }
        let table_end = HEADER_SIZE + ENTRY_SIZE * n;
        let mut offset = align8(table_end + 4);
        let mut out =
            Vec::with_capacity(offset + self.sections.iter().map(|s| s.1.len() + 8).sum::<usize>());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&BYTE_ORDER_MARK.to_le_bytes());
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&kind);
        out.extend_from_slice(&(n as u32).to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        let mut offsets = Vec::with_capacity(n);
        for (t, b) in &self.sections {
            out.extend_from_slice(&tag_bytes(t)?);
            out.extend_from_slice(&(offset as u64).to_le_bytes());
            out.extend_from_slice(&(b.len() as u64).to_le_bytes());
            out.extend_from_slice(&crc32(b).to_le_bytes());
            out.extend_from_slice(&0u32.to_le_bytes());
            offsets.push(offset);
            offset = align8(offset + b.len());
        }
        let header_crc = crc32(&out);
        out.extend_from_slice(&header_crc.to_le_bytes());
        for ((_, b), off) in self.sections.iter().zip(offsets) {
            out.resize(off, 0);
            out.extend_from_slice(b);
        }
        Ok(out)
    }

    /// Writes the container atomically.
    pub fn write(&self, path: &Path) -> Result<(), AmfError> {
        let bytes = self.to_bytes()?;
        facecap_core::fsutil::write_atomic(path, &bytes).map_err(|source| AmfError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a container file, checking magic, byte order, version, kind and checksums.
    pub fn read(path: &Path, expected_kind: &str) -> Result<Self, AmfError> {
        let bytes = std::fs::read(path).map_err(|source| AmfError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes, expected_kind, path)
    }

    /// Parses a container from bytes; `path` only names the source in errors.
    pub fn from_bytes(bytes: &[u8], expected_kind: &str, path: &Path) -> Result<Self, AmfError> {
        let p = || path.to_path_buf();
        if bytes.len() < 8 || bytes[..8] != MAGIC {
            if bytes.len() < 8 && MAGIC.starts_with(bytes) && !bytes.is_empty() {
                return Err(AmfError::Truncated {
                    path: p(),
                    what: format!("{} bytes, the header needs {HEADER_SIZE}", bytes.len()),
                });
            }
            return Err(AmfError::NotAmf { path: p() });
        }
        if bytes.len() < HEADER_SIZE {
            return Err(AmfError::Truncated {
                path: p(),
                what: format!("{} bytes, the header needs {HEADER_SIZE}", bytes.len()),
            });
        }
        let u32_at =
            |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        let u64_at = |o: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&bytes[o..o + 8]);
            u64::from_le_bytes(a)
        };
        let bom = u32_at(8);
        if bom != BYTE_ORDER_MARK {
            return Err(AmfError::ByteOrder {
                path: p(),
                found: bom,
            });
        }
        let version = u32_at(12);
        let n = u32_at(24) as usize;
        if n > MAX_SECTIONS {
            return Err(AmfError::Malformed {
                path: p(),
                what: format!("section count {n} is implausible (header damaged?)"),
            });
        }
        let table_end = HEADER_SIZE + ENTRY_SIZE * n;
        if bytes.len() < table_end + 4 {
            return Err(AmfError::Truncated {
                path: p(),
                what: format!(
                    "{} bytes, the header and section table need {}",
                    bytes.len(),
                    table_end + 4
                ),
            });
        }
        if crc32(&bytes[..table_end]) != u32_at(table_end) {
            return Err(AmfError::Corrupted {
                path: p(),
                what: "header".into(),
            });
        }
        // Version and kind are checked after the header checksum, so a damaged header
        // is reported as damage rather than as a strange version.
        if version != FORMAT_VERSION {
            return Err(AmfError::Version {
                path: p(),
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let kind = tag_string(&bytes[16..24]);
        if kind != expected_kind {
            return Err(AmfError::WrongKind {
                path: p(),
                expected: expected_kind.to_string(),
                found: kind,
            });
        }
        let mut sections: Vec<(String, Vec<u8>)> = Vec::with_capacity(n);
        // Where the writer puts each section: every byte of the file is in the header, the
        // table, a section or zero padding before a section, so that no byte escapes the
        // checksums (appended bytes, a changed padding byte).
        let mut expected = table_end + 4;
        for i in 0..n {
            let e = HEADER_SIZE + ENTRY_SIZE * i;
            let tag = tag_string(&bytes[e..e + 8]);
            if sections.iter().any(|(t, _)| *t == tag) {
                return Err(AmfError::Malformed {
                    path: p(),
                    what: format!("section '{tag}' appears twice"),
                });
            }
            let off = u64_at(e + 8);
            let len = u64_at(e + 16);
            let crc = u32_at(e + 24);
            let end = off
                .checked_add(len)
                .filter(|&end| end <= bytes.len() as u64);
            let Some(end) = end else {
                return Err(AmfError::Truncated {
                    path: p(),
                    what: format!(
                        "section '{tag}' needs bytes {off}..{} but the file has {}",
                        off.saturating_add(len),
                        bytes.len()
                    ),
                });
            };
            let start = align8(expected);
            if off != start as u64 || bytes[expected..start].iter().any(|&b| b != 0) {
                return Err(AmfError::Malformed {
                    path: p(),
                    what: format!(
                        "section '{tag}' starts at byte {off}, not at {start} where the layout puts it (or its padding is not zero)"
                    ),
                });
            }
            expected = end as usize;
            let data = &bytes[off as usize..end as usize];
            if crc32(data) != crc {
                return Err(AmfError::Corrupted {
                    path: p(),
                    what: format!("section '{tag}'"),
                });
            }
            sections.push((tag, data.to_vec()));
        }
        if bytes.len() != expected {
            return Err(AmfError::Malformed {
                path: p(),
                what: format!(
                    "{} bytes after the last section (appended to the file?)",
                    bytes.len().saturating_sub(expected)
                ),
            });
        }
        Ok(Container { kind, sections })
    }
}

fn align8(v: usize) -> usize {
    v.div_ceil(8) * 8
}

/// Writes little-endian values into a section.
#[derive(Debug, Default)]
pub struct ByteWriter {
    buf: Vec<u8>,
}

impl ByteWriter {
    /// An empty writer.
    pub fn new() -> Self {
        Self::default()
    }
    /// The bytes written.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    /// A u32.
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A u64.
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A usize, as u64.
    pub fn usize(&mut self, v: usize) {
        self.u64(v as u64);
    }
    /// An f64.
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An array of f64 (length, then values).
    pub fn f64s(&mut self, v: &[f64]) {
        self.usize(v.len());
        for x in v {
            self.f64(*x);
        }
    }
    /// An array of f32 (length, then values).
    pub fn f32s(&mut self, v: &[f32]) {
        self.usize(v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    /// An array of u32 (length, then values).
    pub fn u32s(&mut self, v: &[u32]) {
        self.usize(v.len());
        for x in v {
            self.u32(*x);
        }
    }
    /// A UTF-8 string (length, then bytes).
    pub fn str(&mut self, s: &str) {
        self.usize(s.len());
        self.buf.extend_from_slice(s.as_bytes());
    }
}

/// Reads values written by [`ByteWriter`], with errors naming the section.
#[derive(Debug)]
pub struct ByteReader<'a> {
    bytes: &'a [u8],
    pos: usize,
    section: String,
    path: PathBuf,
}

impl<'a> ByteReader<'a> {
    /// A reader over one section's bytes.
    pub fn new(bytes: &'a [u8], section: &str, path: &Path) -> Self {
        ByteReader {
            bytes,
            pos: 0,
            section: section.to_string(),
            path: path.to_path_buf(),
        }
    }

    /// An error about this section.
    pub fn error(&self, what: impl std::fmt::Display) -> AmfError {
        AmfError::Malformed {
            path: self.path.clone(),
            what: format!("section '{}' at byte {}: {what}", self.section, self.pos),
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], AmfError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| self.error(format!("needs {n} more bytes, section ends")))?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    /// A u32.
    pub fn u32(&mut self) -> Result<u32, AmfError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// A u64.
    pub fn u64(&mut self) -> Result<u64, AmfError> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    /// A usize written as u64.
    pub fn usize(&mut self) -> Result<usize, AmfError> {
        let v = self.u64()?;
        usize::try_from(v).map_err(|_| self.error(format!("count {v} too large")))
    }
    /// An array length, checked against the bytes left (each element `elem` bytes).
    fn len(&mut self, elem: usize) -> Result<usize, AmfError> {
        let n = self.usize()?;
        if n.checked_mul(elem)
            .is_none_or(|b| b > self.bytes.len() - self.pos)
        {
            return Err(self.error(format!("array of {n} elements runs past the section end")));
        }
        Ok(n)
    }
    /// A finite f64.
    pub fn f64(&mut self) -> Result<f64, AmfError> {
        let v = f64::from_bits(self.u64()?);
        if !v.is_finite() {
            return Err(self.error("non-finite number"));
        }
        Ok(v)
    }
    /// An array of finite f64.
    pub fn f64s(&mut self) -> Result<Vec<f64>, AmfError> {
        let n = self.len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    /// An array of finite f64 of a known length.
    pub fn f64s_len(&mut self, expected: usize, what: &str) -> Result<Vec<f64>, AmfError> {
        let v = self.f64s()?;
        self.of_len(v, expected, what)
    }
    /// An array of finite f32.
    pub fn f32s(&mut self) -> Result<Vec<f32>, AmfError> {
        let n = self.len(4)?;
        let b = self.take(n * 4)?;
        let v: Vec<f32> = b
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if v.iter().any(|x| !x.is_finite()) {
            return Err(self.error("non-finite number"));
        }
        Ok(v)
    }
    /// An array of f32 of a known length.
    pub fn f32s_len(&mut self, expected: usize, what: &str) -> Result<Vec<f32>, AmfError> {
        let v = self.f32s()?;
        self.of_len(v, expected, what)
    }
    /// `v` if it has `expected` values, else an error naming it `what`.
    fn of_len<T>(&self, v: Vec<T>, expected: usize, what: &str) -> Result<Vec<T>, AmfError> {
        if v.len() != expected {
            return Err(self.error(format!(
                "{what} has {} values, expected {expected}",
                v.len()
            )));
        }
        Ok(v)
    }
    /// A count, then that many items read by `item` (the list grows as they are read, so a
    /// corrupt count runs out of bytes instead of allocating).
    pub fn list<T>(
        &mut self,
        mut item: impl FnMut(&mut Self) -> Result<T, AmfError>,
    ) -> Result<Vec<T>, AmfError> {
        let n = self.usize()?;
        let mut out = Vec::new();
        for _ in 0..n {
            out.push(item(self)?);
        }
        Ok(out)
    }
    /// An array of u32.
    pub fn u32s(&mut self) -> Result<Vec<u32>, AmfError> {
        let n = self.len(4)?;
        (0..n).map(|_| self.u32()).collect()
    }
    /// A UTF-8 string.
    pub fn str(&mut self) -> Result<String, AmfError> {
        let n = self.len(1)?;
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.error("string is not UTF-8"))
    }
    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<(), AmfError> {
        if self.pos != self.bytes.len() {
            return Err(self.error(format!(
                "{} unexpected trailing bytes",
                self.bytes.len() - self.pos
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Container {
        let mut c = Container::new("AAM");
        c.push("ONE", b"hello".to_vec());
        let mut w = ByteWriter::new();
        w.f64s(&[1.5, -2.0]);
        w.str("héllo");
        w.f32s(&[0.25]);
        c.push("TWO", w.into_bytes());
        c
    }

    #[test]
    fn crc32_known_values() {
        // The standard check value of CRC-32/ISO-HDLC.
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(
            crc32(b"The quick brown fox jumps over the lazy dog"),
            0x414F_A339
        );
    }

    #[test]
    fn round_trip() {
        let c = sample();
        let bytes = c.to_bytes().unwrap();
        assert_eq!(&bytes[..8], &MAGIC);
        let back = Container::from_bytes(&bytes, "AAM", Path::new("m.amf")).unwrap();
        assert_eq!(back, c);
        let two = back.section("TWO").unwrap();
        let mut r = ByteReader::new(two, "TWO", Path::new("m.amf"));
        assert_eq!(r.f64s().unwrap(), vec![1.5, -2.0]);
        assert_eq!(r.str().unwrap(), "héllo");
        assert_eq!(r.f32s().unwrap(), vec![0.25]);
        r.finish().unwrap();
        assert!(r.u32().is_err());
    }

    #[test]
    fn refuses_damage() {
        let bytes = sample().to_bytes().unwrap();
        let p = Path::new("m.amf");
        // Every truncation is refused as truncation (or not-an-amf for a cut magic).
        for cut in [0, 4, 8, 20, 40, bytes.len() - 1] {
            let e = Container::from_bytes(&bytes[..cut], "AAM", p).unwrap_err();
            assert!(
                matches!(e, AmfError::Truncated { .. } | AmfError::NotAmf { .. }),
                "cut {cut}: {e}"
            );
        }
        let e = Container::from_bytes(&bytes[..bytes.len() - 1], "AAM", p).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        // A flipped byte in a section is a checksum error naming the section.
        let mut bad = bytes.clone();
        let last = bad.len() - 2;
        bad[last] ^= 0x40;
        let e = Container::from_bytes(&bad, "AAM", p).unwrap_err();
        assert!(e.to_string().contains("section 'TWO'"), "{e}");
        // A flipped byte in the table is a header checksum error.
        let mut bad = bytes.clone();
        bad[HEADER_SIZE + 3] ^= 1;
        assert!(matches!(
            Container::from_bytes(&bad, "AAM", p),
            Err(AmfError::Corrupted { .. })
        ));
        // Wrong kind, wrong version, wrong byte order, not an amf.
        let e = Container::from_bytes(&bytes, "PUPPET", p).unwrap_err();
        assert!(matches!(e, AmfError::WrongKind { .. }), "{e}");
        let mut v2 = Container::new("AAM").to_bytes().unwrap();
        v2[12] = 2;
        let n = HEADER_SIZE;
        let crc = crc32(&v2[..n]);
        v2[n..n + 4].copy_from_slice(&crc.to_le_bytes());
        let e = Container::from_bytes(&v2, "AAM", p).unwrap_err();
        assert!(e.to_string().contains("version 2"), "{e}");
        let mut be = bytes.clone();
        be[8..12].copy_from_slice(&BYTE_ORDER_MARK.to_be_bytes());
        assert!(matches!(
            Container::from_bytes(&be, "AAM", p),
            Err(AmfError::ByteOrder { .. })
        ));
        assert!(matches!(
            Container::from_bytes(b"P6\n12 12\n255\n..............................", "AAM", p),
            Err(AmfError::NotAmf { .. })
        ));
    }

    /// Bytes no checksum covered: appended bytes and padding; and a tag given twice
    /// (with the checksums made to match, as an editing tool would).
    #[test]
    fn every_byte_is_covered_and_tags_are_unique() {
        let p = Path::new("m.amf");
        let bytes = sample().to_bytes().unwrap();
        let mut long = bytes.clone();
        long.extend_from_slice(b"extra");
        let e = Container::from_bytes(&long, "AAM", p).unwrap_err();
        assert!(
            e.to_string().contains("5 bytes after the last section"),
            "{e}"
        );
        // "hello" (5 bytes) is padded to 8 before TWO: a changed padding byte.
        let table_end = HEADER_SIZE + 2 * ENTRY_SIZE;
        let one = align8(table_end + 4);
        let mut pad = bytes.clone();
        pad[one + 6] = 7;
        let e = Container::from_bytes(&pad, "AAM", p).unwrap_err();
        assert!(e.to_string().contains("padding is not zero"), "{e}");
        let mut twice = Container::new("AAM");
        twice.push("ONE", b"a".to_vec());
        twice.push("TWO", b"b".to_vec());
        let mut b = twice.to_bytes().unwrap();
        b[HEADER_SIZE + ENTRY_SIZE..HEADER_SIZE + ENTRY_SIZE + 8].copy_from_slice(b"ONE\0\0\0\0\0");
        let crc = crc32(&b[..table_end]);
        b[table_end..table_end + 4].copy_from_slice(&crc.to_le_bytes());
        let e = Container::from_bytes(&b, "AAM", p).unwrap_err();
        assert!(e.to_string().contains("section 'ONE' appears twice"), "{e}");
    }

    #[test]
    fn reader_refuses_overlong_arrays() {
        let mut w = ByteWriter::new();
        w.u64(1 << 40);
        let b = w.into_bytes();
        let mut r = ByteReader::new(&b, "X", Path::new("m"));
        assert!(
            r.f64s()
                .unwrap_err()
                .to_string()
                .contains("past the section end")
        );
    }
}
