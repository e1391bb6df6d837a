//! A folder of stereo pairs being annotated: which images pair up, where each pair's
//! files go, and how far each pair is (no GUI here; the window shows this).
//!
//! A left image is an image whose name holds the left token of a naming rule
//! ([`NamingRule`], the batch tool's `-L`/`-R`, `.left`/`.right`, ...); its pair's stem
//! is its name without the extension and without that token (`s00_anger.left.png` ->
//! `s00_anger`). For each stem the output folder holds, once saved, `<stem>.asf` (the
//! left landmarks), `<stem>.asf3d` (the training shape) and `<stem>.matches.json` (the
//! matches and confidences), and while edits are unsaved `<stem>.autosave.json`.
//! Opening a folder reads only names and file metadata, never an image (500 pairs: a few
//! milliseconds, BENCHMARKS.md).

use std::path::{Path, PathBuf};

use facecap_capture::NamingRule;

/// One pair of a folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PairEntry {
    /// The stem the pair's files are named by.
    pub stem: String,
    /// The left image.
    pub left: PathBuf,
    /// The right image, `None` when it is missing (the path that was expected is in
    /// [`PairEntry::expected_right`]).
    pub right: Option<PathBuf>,
    /// The right image's expected path.
    pub expected_right: PathBuf,
}

/// How far a pair is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Its `.asf3d` is written.
    Annotated,
    /// Some points exist (an autosave, or left landmarks without a training shape).
    Partly,
    /// Nothing yet.
    NotStarted,
    /// It cannot be annotated (its right image is missing).
    Broken,
}

impl Progress {
    /// Its place in [`AnnotationFolder::summary`]'s counts.
    pub fn index(self) -> usize {
        match self {
            Progress::Annotated => 0,
            Progress::Partly => 1,
            Progress::NotStarted => 2,
            Progress::Broken => 3,
        }
    }

    /// The mark the pair list shows.
    pub fn mark(self) -> &'static str {
        match self {
            Progress::Annotated => "[x]",
            Progress::Partly => "[~]",
            Progress::NotStarted => "[ ]",
            Progress::Broken => "[!]",
        }
    }
}

/// A folder's pairs and where their files go.
#[derive(Debug, Clone)]
pub struct AnnotationFolder {
    /// The folder of images.
    pub dir: PathBuf,
    /// Where the annotation files go (the folder itself by default).
    pub out: PathBuf,
    /// The pairs, sorted by stem.
    pub pairs: Vec<PairEntry>,
}

/// Errors opening a folder.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    #[error("{}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "{}: no stereo pairs (left images are named with a left token, e.g. face-L.png and face-R.png, NAME.left.png and NAME.right.png)",
        .0.display()
    )]
    Empty(PathBuf),
}

impl AnnotationFolder {
    /// The pairs of `dir` by the naming rules (the first rule whose left token is in a
    /// name and whose right image exists; else the first whose token is in it, with the
    /// right image missing).
    pub fn open(dir: &Path, out: &Path, rules: &[NamingRule]) -> Result<Self, FolderError> {
        let read = |source| FolderError::Read {
            path: dir.to_path_buf(),
            source,
        };
        let mut images = Vec::new();
        for e in std::fs::read_dir(dir).map_err(read)? {
            let p = e.map_err(read)?.path();
            if facecap_capture::FileKind::IMAGES.accepts(&p) && p.is_file() {
                images.push(p);
            }
        }
        images.sort();
        let set: std::collections::HashSet<&PathBuf> = images.iter().collect();
        // Images that are some other image's right view.
        let mut rights = std::collections::HashSet::new();
        for p in &images {
            for r in rules {
                if let Some(q) = r.right_of(p)
                    && q != *p
                    && set.contains(&q)
                {
                    rights.insert(q);
                    break;
                }
            }
        }
        let mut pairs = Vec::new();
        for p in images.iter().filter(|p| !rights.contains(*p)) {
            let name = p.file_stem().map(|s| s.to_string_lossy().into_owned());
            let Some(name) = name else { continue };
            let mut found = None;
            for r in rules.iter().filter(|r| name.contains(&r.left)) {
                let Some(q) = r.right_of(p) else { continue };
                let exists = set.contains(&q);
                if exists || found.is_none() {
                    found = Some((r, q, exists));
                }
                if exists {
                    break;
                }
            }
            let Some((rule, q, exists)) = found else {
                continue;
            };
            let stem = match name.rfind(&rule.left) {
                Some(i) => {
                    let s = format!("{}{}", &name[..i], &name[i + rule.left.len()..]);
                    let s = s
                        .trim_matches(|c| c == '.' || c == '_' || c == '-')
                        .to_string();
                    if s.is_empty() { name.clone() } else { s }
                }
                None => name.clone(),
            };
            pairs.push(PairEntry {
                stem,
                left: p.clone(),
                right: exists.then(|| q.clone()),
                expected_right: q,
            });
        }
        if pairs.is_empty() {
            return Err(FolderError::Empty(dir.to_path_buf()));
        }
        pairs.sort_by(|a, b| a.stem.cmp(&b.stem));
        Ok(AnnotationFolder {
            dir: dir.to_path_buf(),
            out: out.to_path_buf(),
            pairs,
        })
    }

    /// Pair `i`'s file with extension `ext` (`asf`, `asf3d`, `matches.json`,
    /// `autosave.json`) in the output folder.
    pub fn file(&self, i: usize, ext: &str) -> PathBuf {
        self.out.join(format!("{}.{ext}", self.pairs[i].stem))
    }

    /// Left landmarks that already exist for pair `i`: `<stem>.asf` in the output folder,
    /// else an `.asf` or `.pts` beside the left image with its stem or the pair's.
    pub fn existing_left_landmarks(&self, i: usize) -> Option<PathBuf> {
        let p = &self.pairs[i];
        let mut c = vec![self.file(i, "asf")];
        if let Some(d) = p.left.parent() {
            for ext in ["asf", "pts"] {
                c.push(d.join(format!("{}.{ext}", p.stem)));
                c.push(p.left.with_extension(ext));
            }
        }
        c.into_iter().find(|f| f.is_file())
    }

    /// How far pair `i` is.
    pub fn progress(&self, i: usize) -> Progress {
        if self.pairs[i].right.is_none() {
            Progress::Broken
        } else if self.file(i, "autosave.json").is_file() {
            Progress::Partly
        } else if self.file(i, "asf3d").is_file() {
            Progress::Annotated
        } else if self.existing_left_landmarks(i).is_some() {
            Progress::Partly
        } else {
            Progress::NotStarted
        }
    }

    /// Counts of annotated, partly annotated, not started and broken pairs.
    pub fn summary(&self) -> [usize; 4] {
        let mut n = [0; 4];
        for i in 0..self.pairs.len() {
            n[self.progress(i).index()] += 1;
        }
        n
    }
}

/// The calibration for a folder: `--calib` when given, else the first of `rig`,
/// `calib`, `calibration`, `stereo` with `.ini`, `.yml` or `.yaml` in the folder or the
/// folder above it.
pub fn find_calibration(dir: &Path) -> Option<PathBuf> {
    let mut places = vec![dir.to_path_buf()];
    if let Some(p) = dir.parent() {
        places.push(p.to_path_buf());
    }
    for d in places {
        for name in ["rig", "calib", "calibration", "stereo"] {
            for ext in ["ini", "yml", "yaml"] {
                let f = d.join(format!("{name}.{ext}"));
                if f.is_file() {
                    return Some(f);
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_are_found_by_name_and_missing_right_images_are_kept_broken() {
        let d = tempfile::tempdir().unwrap();
        for n in [
            "a.left.png",
            "a.right.png",
            "b-L.jpg",
            "b-R.jpg",
            "c_L.png",
            "notes.png",
        ] {
            std::fs::write(d.path().join(n), b"x").unwrap();
        }
        let f = AnnotationFolder::open(d.path(), d.path(), &NamingRule::defaults()).unwrap();
        let stems: Vec<&str> = f.pairs.iter().map(|p| p.stem.as_str()).collect();
        assert_eq!(stems, ["a", "b", "c"]);
        assert_eq!(f.pairs[0].right, Some(d.path().join("a.right.png")));
        assert_eq!(f.pairs[1].right, Some(d.path().join("b-R.jpg")));
        assert_eq!(f.pairs[2].right, None);
        assert_eq!(f.pairs[2].expected_right, d.path().join("c_R.png"));
        assert_eq!(f.progress(2), Progress::Broken);
        assert_eq!(f.progress(0), Progress::NotStarted);
        std::fs::write(f.file(0, "asf3d"), b"x").unwrap();
        assert_eq!(f.progress(0), Progress::Annotated);
        std::fs::write(f.file(0, "autosave.json"), b"x").unwrap();
        assert_eq!(f.progress(0), Progress::Partly);
        assert_eq!(f.summary(), [0, 1, 1, 1]);
        let empty = tempfile::tempdir().unwrap();
        let e = AnnotationFolder::open(empty.path(), empty.path(), &NamingRule::defaults());
        assert!(matches!(e, Err(FolderError::Empty(_))));
    }
}
