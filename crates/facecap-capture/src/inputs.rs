//! Folders, files and glob patterns to a list of files, the same way in every tool.
//!
//! Each input is, in this order:
//! 1. an existing **file**: taken as it is, whatever its name (a literal file name that
//!    contains `[` or `*` is that file, not a pattern), whatever its extension (the
//!    reader says what is wrong with it);
//! 2. an existing **folder**: its files of the wanted kind ([`FileKind`], by extension,
//!    case-insensitive), sorted; a folder with none is an error;
//! 3. a **glob pattern** (`*`, `?` or `[`; `**` for any depth): its files of the wanted
//!    kind, sorted; a pattern that matches none is an error, and so is an entry that
//!    cannot be read (never a silent drop);
//! 4. anything else: an error ("no such file or folder").
//!
//! The result keeps the inputs' order, with repeats dropped (the first kept).

use std::path::{Path, PathBuf};

/// What kind of file a tool wants from folders and patterns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FileKind {
    /// Its name in messages ("image", "shape", ...).
    pub what: &'static str,
    /// Accepted extensions, lower case, without the dot.
    pub extensions: &'static [&'static str],
}

impl FileKind {
    /// Images facecap decodes: PNG and JPEG (the `image` crate is built with those two).
    pub const IMAGES: FileKind = FileKind {
        what: "image",
        extensions: &["png", "jpg", "jpeg"],
    };
    /// Landmark shapes: AAM-API `.asf`, facecap's `.asf3d`, iBUG `.pts`.
    pub const SHAPES: FileKind = FileKind {
        what: "shape",
        extensions: &["asf", "asf3d", "pts"],
    };
    /// 2D landmark files of one image (`.asf`, `.pts`), as `stereo-annotate` reads.
    pub const LANDMARKS_2D: FileKind = FileKind {
        what: "landmark",
        extensions: &["asf", "pts"],
    };

    /// Whether a path has one of the kind's extensions.
    pub fn accepts(&self, p: &Path) -> bool {
        p.extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .is_some_and(|e| self.extensions.contains(&e.as_str()))
    }

    fn list(&self) -> String {
        self.extensions
            .iter()
            .map(|e| format!(".{e}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Why inputs could not be expanded. Every message starts with the input as given.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// Not a file, not a folder, not a pattern.
    #[error("{input}: no such file or folder")]
    Missing {
        /// The input.
        input: String,
    },
    /// A folder without files of the kind.
    #[error("{input}: folder holds no {what} file ({exts})")]
    EmptyFolder {
        /// The input.
        input: String,
        /// The kind's name.
        what: &'static str,
        /// The kind's extensions.
        exts: String,
    },
    /// A pattern that matches no file of the kind.
    #[error("{input}: pattern matches no {what} file ({exts})")]
    NoMatch {
        /// The input.
        input: String,
        /// The kind's name.
        what: &'static str,
        /// The kind's extensions.
        exts: String,
    },
    /// A malformed glob pattern.
    #[error("{input}: bad pattern: {message}")]
    BadPattern {
        /// The input.
        input: String,
        /// What the glob parser said.
        message: String,
    },
    /// A folder or a matched entry that cannot be read.
    #[error("{input}: cannot read {path}: {source}")]
    Unreadable {
        /// The input.
        input: String,
        /// The folder or entry.
        path: PathBuf,
        /// The system error.
        source: std::io::Error,
    },
}

/// How an input was read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// An existing file.
    File,
    /// A folder's files.
    Folder,
    /// A glob pattern's matches.
    Pattern,
}

/// Whether a command-line input is a glob pattern (when it is not an existing path).
pub fn is_pattern(input: &str) -> bool {
    input.contains(['*', '?', '['])
}

/// One input's files (see the module documentation) and how it was read.
pub fn expand_one(input: &str, kind: &FileKind) -> Result<(Vec<PathBuf>, Origin), InputError> {
    let p = Path::new(input);
    if p.is_file() {
        return Ok((vec![p.to_path_buf()], Origin::File));
    }
    if p.is_dir() {
        let unreadable = |path: &Path, source| InputError::Unreadable {
            input: input.to_string(),
            path: path.to_path_buf(),
            source,
        };
        let entries = std::fs::read_dir(p).map_err(|e| unreadable(p, e))?;
        let found = entries.map(|e| e.map(|e| e.path()).map_err(|e| unreadable(p, e)));
        return found_files(input, kind, Origin::Folder, found);
    }
    if is_pattern(input) {
        let paths = glob::glob(input).map_err(|e| InputError::BadPattern {
            input: input.to_string(),
            message: e.to_string(),
        })?;
        let found = paths.map(|entry| {
            entry.map_err(|e| InputError::Unreadable {
                input: input.to_string(),
                path: e.path().to_path_buf(),
                source: std::io::Error::from(e),
            })
        });
        return found_files(input, kind, Origin::Pattern, found);
    }
    Err(InputError::Missing {
        input: input.to_string(),
    })
}

/// The files of the kind among those a folder or a pattern `input` found, sorted; the first
/// error met, or none of the kind found, is an error.
fn found_files(
    input: &str,
    kind: &FileKind,
    origin: Origin,
    found: impl Iterator<Item = Result<PathBuf, InputError>>,
) -> Result<(Vec<PathBuf>, Origin), InputError> {
    let mut out = Vec::new();
    for f in found {
        let f = f?;
        if f.is_file() && kind.accepts(&f) {
            out.push(f);
        }
    }
    if out.is_empty() {
        let (input, what, exts) = (input.to_string(), kind.what, kind.list());
        return Err(match origin {
            Origin::Folder => InputError::EmptyFolder { input, what, exts },
            Origin::File | Origin::Pattern => InputError::NoMatch { input, what, exts },
        });
    }
    out.sort();
    Ok((out, origin))
}

/// All inputs' files, in the inputs' order, repeats dropped.
pub fn expand(inputs: &[String], kind: &FileKind) -> Result<Vec<PathBuf>, InputError> {
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for input in inputs {
        for f in expand_one(input, kind)?.0 {
            if seen.insert(f.clone()) {
                out.push(f);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(p: &Path) {
        std::fs::write(p, b"x").unwrap();
    }

    #[test]
    fn folders_files_and_patterns() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path();
        for n in [
            "b.png",
            "a.PNG",
            "c.txt",
            "s00_x.asf",
            "s01_x.asf3d",
            "s03_x.asf",
        ] {
            touch(&root.join(n));
        }
        std::fs::create_dir(root.join("sub")).unwrap();
        touch(&root.join("sub/z.png"));
        let s = |p: &Path| p.to_string_lossy().into_owned();
        // A folder: its images, sorted, case-insensitive extensions, not recursive.
        let (v, o) = expand_one(&s(root), &FileKind::IMAGES).unwrap();
        assert_eq!(o, Origin::Folder);
        assert_eq!(v, vec![root.join("a.PNG"), root.join("b.png")]);
        // A pattern with a class; `**` for any depth.
        let pat = format!("{}/s0[0-2]_*", s(root));
        let (v, o) = expand_one(&pat, &FileKind::SHAPES).unwrap();
        assert_eq!(o, Origin::Pattern);
        assert_eq!(v, vec![root.join("s00_x.asf"), root.join("s01_x.asf3d")]);
        // (A pattern's letters match case-sensitively: `*.png` is not `a.PNG`.)
        let deep = format!("{}/**/*.png", s(root));
        let (v, _) = expand_one(&deep, &FileKind::IMAGES).unwrap();
        assert_eq!(v, vec![root.join("b.png"), root.join("sub/z.png")]);
        // A file is taken whatever its extension; order kept, repeats dropped.
        let txt = s(&root.join("c.txt"));
        let b = s(&root.join("b.png"));
        let v = expand(&[b.clone(), txt, b], &FileKind::IMAGES).unwrap();
        assert_eq!(v, vec![root.join("b.png"), root.join("c.txt")]);
    }

    #[test]
    fn a_literal_name_with_pattern_characters_is_that_file() {
        let d = tempfile::tempdir().unwrap();
        let odd = d.path().join("take[1]*.png");
        touch(&odd);
        let v = expand(&[odd.to_string_lossy().into_owned()], &FileKind::IMAGES).unwrap();
        assert_eq!(v, vec![odd]);
    }

    #[test]
    fn every_failure_names_the_input() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path().to_string_lossy().into_owned();
        let e = expand_one("nope/", &FileKind::SHAPES).unwrap_err();
        assert_eq!(e.to_string(), "nope/: no such file or folder");
        let e = expand_one(&root, &FileKind::IMAGES).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("folder holds no image file (.png, .jpg, .jpeg)"),
            "{e}"
        );
        let pat = format!("{root}/*.asf");
        let e = expand_one(&pat, &FileKind::SHAPES).unwrap_err();
        assert!(
            e.to_string().contains("pattern matches no shape file"),
            "{e}"
        );
        let e = expand_one(&format!("{root}/[a"), &FileKind::SHAPES).unwrap_err();
        assert!(e.to_string().contains("bad pattern"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn an_unreadable_folder_under_a_pattern_is_an_error_not_a_silent_drop() {
        use std::os::unix::fs::PermissionsExt;
        let d = tempfile::tempdir().unwrap();
        let locked = d.path().join("locked");
        std::fs::create_dir(&locked).unwrap();
        touch(&locked.join("a.png"));
        std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o000)).unwrap();
        // Root reads any folder: nothing to test there.
        if std::fs::read_dir(&locked).is_ok() {
            std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o755)).unwrap();
            return;
        }
        let pat = format!("{}/**/*.png", d.path().display());
        let r = expand_one(&pat, &FileKind::IMAGES);
        std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o755)).unwrap();
        let e = r.unwrap_err();
        assert!(e.to_string().contains("cannot read"), "{e}");
    }
}
