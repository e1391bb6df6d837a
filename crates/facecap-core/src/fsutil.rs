//! File-system helpers shared by every facecap tool.
//!
//! Outputs are written atomically: to a temporary file in the destination folder, then
//! renamed over the destination, so a crash or an error never leaves a half-written file.
//! A destination that is a symbolic link is written through (its target is replaced, the
//! link stays); a device, FIFO or socket is written to directly, never replaced. The
//! temporary files a killed run leaves (`.<name>.tmp<pid>`) are removed by the next write
//! into the same folder once their process is gone.
//!
//! The errors of reading a file name it: [`FileError`] (the file could not be read or
//! written) and [`LineError`] (a line of it is malformed), shared by every crate that reads
//! its own file formats.

use std::io::Write;
use std::path::{Path, PathBuf};

/// A file could not be read or written: `{path}: {source}`.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct FileError {
    /// The file.
    pub path: PathBuf,
    /// The underlying error.
    #[source]
    pub source: std::io::Error,
}

impl FileError {
    /// Names `path` in an I/O error: `.map_err(FileError::at(path))`.
    pub fn at(path: &Path) -> impl Fn(std::io::Error) -> FileError + Copy + '_ {
        move |source| FileError {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// A line of a file is malformed: `{path}:{line}: {message}`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}:{line}: {message}", path.display())]
pub struct LineError {
    /// The file.
    pub path: PathBuf,
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// The whole file as text; the error names the file.
pub fn read_to_string(path: &Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(FileError::at(path))
}

/// The whole file; the error names the file.
pub fn read(path: &Path) -> Result<Vec<u8>, FileError> {
    std::fs::read(path).map_err(FileError::at(path))
}

/// The files in `dir` named `*.ext`, sorted (entries that cannot be read are passed over).
pub fn files_with_extension(dir: &Path, ext: &str) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    files.sort();
    Ok(files)
}

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Like [`write_atomic`] but without flushing the file to the disk before the rename:
/// still all-or-nothing for a run that fails or is killed (the rename happens only after
/// the whole content is written), not against a power cut. For outputs written by the
/// thousand, one per video frame, where a sync per file would make the run wait on the
/// disk.
pub fn write_atomic_unsynced(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_inner(path, false, |w| w.write_all(bytes))
}

/// Writes several files as one: every file's content is written (and flushed to the
/// disk) to its temporary file first, and only when all are written are they renamed
/// into place, so that a failure while writing (a full disk, a folder that cannot be
/// written) changes none of them. The renames themselves follow one another; a device,
/// FIFO or socket destination is written through in that second step.
pub fn write_atomic_all(files: &[(&Path, &[u8])]) -> std::io::Result<()> {
    let mut staged: Vec<(PathBuf, Option<PathBuf>, &[u8])> = Vec::new();
    let cleanup = |staged: &[(PathBuf, Option<PathBuf>, &[u8])]| {
        for (_, tmp, _) in staged {
            if let Some(t) = tmp {
                let _ = std::fs::remove_file(t);
            }
        }
    };
    for &(path, bytes) in files {
        let result = (|| match destination(path)? {
            Destination::Special(p) => Ok((p, None)),
            Destination::File(p) => {
                clean_stale_temp_files(p.parent());
                let tmp = temp_path_for(&p);
                let written = (|| {
                    let mut file = std::fs::File::create(&tmp)?;
                    file.write_all(bytes)?;
                    file.sync_all()
                })();
                match written {
                    Ok(()) => Ok((p, Some(tmp))),
                    Err(e) => {
                        let _ = std::fs::remove_file(&tmp);
                        Err(e)
                    }
                }
            }
        })();
        match result {
            Ok((p, tmp)) => staged.push((p, tmp, bytes)),
            Err(e) => {
                cleanup(&staged);
                return Err(std::io::Error::new(
                    e.kind(),
                    format!("{}: {e}", path.display()),
                ));
            }
        }
    }
    for (k, (p, tmp, bytes)) in staged.iter().enumerate() {
        let done = match tmp {
            Some(t) => std::fs::rename(t, p),
            None => std::fs::OpenOptions::new()
                .write(true)
                .open(p)
                .and_then(|mut f| f.write_all(bytes)),
        };
        if let Err(e) = done {
            cleanup(&staged[k..]);
            return Err(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", p.display()),
            ));
        }
    }
    Ok(())
}

/// Writes a file atomically through a writer callback.
///
/// The callback writes the whole content; if it fails, the temporary file is removed and
/// the destination is left untouched.
pub fn write_atomic_with<F>(path: &Path, write: F) -> std::io::Result<()>
where
    F: FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
{
    write_atomic_inner(path, true, write)
}

fn write_atomic_inner<F>(path: &Path, sync: bool, write: F) -> std::io::Result<()>
where
    F: FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
{
    let path = match destination(path)? {
        Destination::Special(p) => {
            // A device, FIFO or socket: written through, never replaced (renaming over
            // `/dev/null` as root would destroy it).
            let file = std::fs::OpenOptions::new().write(true).open(&p)?;
            let mut w = std::io::BufWriter::new(file);
            write(&mut w)?;
            return w.flush();
        }
        Destination::File(p) => p,
    };
    clean_stale_temp_files(path.parent());
    let tmp = temp_path_for(&path);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        if sync {
            file.sync_all()?;
        }
        std::fs::rename(&tmp, &path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Where an output really goes.
enum Destination {
    /// A regular file, existing or not: written atomically.
    File(PathBuf),
    /// A device, FIFO or socket: written through.
    Special(PathBuf),
}

/// Follows `path` through symbolic links (a link is written through: its target is
/// replaced, the link stays) to a regular file, a file yet to be made, or a special file.
/// A folder is an error.
fn destination(path: &Path) -> std::io::Result<Destination> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        let meta = match std::fs::symlink_metadata(&p) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Ok(Destination::File(p));
            }
            Err(e) => return Err(e),
        };
        let kind = meta.file_type();
        if kind.is_symlink() {
            let target = std::fs::read_link(&p)?;
            p = match p.parent() {
                Some(dir) if target.is_relative() => dir.join(target),
                _ => target,
            };
        } else if kind.is_dir() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::IsADirectory,
                "is a folder, not a file",
            ));
        } else if kind.is_file() {
            return Ok(Destination::File(p));
        } else {
            return Ok(Destination::Special(p));
        }
    }
    Err(std::io::Error::other("too many levels of symbolic links"))
}

/// The longest file name most file systems take, in bytes.
const NAME_MAX: usize = 255;

/// The temporary path used while writing `path`: `.<name>.tmp<pid>` in the same folder.
/// A name too long for that (over 240 bytes) is cut, with a hash of the whole name, so that
/// every legal output name has a legal temporary name.
fn temp_path_for(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_string());
    let suffix = format!(".tmp{}", std::process::id());
    let name = if 1 + name.len() + suffix.len() <= NAME_MAX {
        name
    } else {
        let mut h = 0xcbf2_9ce4_8422_2325u64; // FNV-1a
        for b in name.bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
        let mut cut = 200;
        while !name.is_char_boundary(cut) {
            cut -= 1;
        }
        format!("{}~{h:016x}", &name[..cut])
    };
    let tmp_name = format!(".{name}{suffix}");
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(tmp_name),
        _ => PathBuf::from(tmp_name),
    }
}

/// The process id in a temporary file name of this module's making (`.<name>.tmp<pid>`).
fn temp_file_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix('.')?;
    let (_, pid) = rest.rsplit_once(".tmp")?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Removes the temporary files a killed run left in `dir` (once per folder and process):
/// only names of this module's making whose process is gone, so that runs sharing a
/// folder (`make -j`) keep theirs. Where process ids cannot be checked (no `/proc`),
/// nothing is removed.
fn clean_stale_temp_files(dir: Option<&Path>) {
    use std::collections::HashSet;
    use std::sync::{Mutex, OnceLock};
    static DONE: OnceLock<Mutex<HashSet<PathBuf>>> = OnceLock::new();
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return;
    }
    let dir = match dir {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    {
        let Ok(mut done) = DONE.get_or_init(Default::default).lock() else {
            return;
        };
        if !done.insert(dir.clone()) {
            return;
        }
    }
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return;
    };
    let me = std::process::id();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(temp_file_pid) else {
            continue;
        };
        if pid != me
            && !proc.join(pid.to_string()).exists()
            && e.file_type().is_ok_and(|t| t.is_file())
        {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn several_files_are_written_all_or_none() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.txt"), dir.path().join("b.txt"));
        std::fs::write(&a, b"old a").unwrap();
        std::fs::write(&b, b"old b").unwrap();
        // The second destination cannot be written (a folder stands there): neither
        // file changes and no temporary file is left.
        let blocked = dir.path().join("c");
        std::fs::create_dir(&blocked).unwrap();
        let r = write_atomic_all(&[(&a, b"new a"), (&blocked, b"x"), (&b, b"new b")]);
        assert!(r.unwrap_err().to_string().contains("c"));
        assert_eq!(std::fs::read(&a).unwrap(), b"old a");
        assert_eq!(std::fs::read(&b).unwrap(), b"old b");
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 3, "{left:?}");
        write_atomic_all(&[(&a, b"new a"), (&b, b"new b")]).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new a");
        assert_eq!(std::fs::read(&b).unwrap(), b"new b");
    }

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        std::fs::write(&p, b"old").unwrap();
        let r = write_atomic_with(&p, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
    }

    #[test]
    fn a_symlink_is_written_through_and_stays_a_link() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("real.txt");
        std::fs::write(&target, b"old").unwrap();
        let link = dir.path().join("link.txt");
        std::os::unix::fs::symlink("real.txt", &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        // A dangling link makes its target.
        let dangling = dir.path().join("dangling.txt");
        std::os::unix::fs::symlink("made.txt", &dangling).unwrap();
        write_atomic(&dangling, b"made").unwrap();
        assert_eq!(std::fs::read(dir.path().join("made.txt")).unwrap(), b"made");
        assert!(
            std::fs::symlink_metadata(&dangling)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        // A folder is refused, and left as it is.
        let e = write_atomic(dir.path(), b"x").unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::IsADirectory);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 4);
    }

    #[test]
    fn a_fifo_is_written_to_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if !made.is_ok_and(|s| s.success()) {
            eprintln!("skipped: mkfifo is not available");
            return;
        }
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(&fifo).unwrap())
        };
        write_atomic(&fifo, b"through the pipe").unwrap();
        // Checked before waiting for the reader: were the FIFO replaced, the reader would
        // wait for a writer for ever.
        use std::os::unix::fs::FileTypeExt;
        assert!(
            std::fs::symlink_metadata(&fifo)
                .unwrap()
                .file_type()
                .is_fifo()
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert_eq!(reader.join().unwrap(), b"through the pipe");
    }

    #[test]
    fn the_longest_legal_names_can_be_written() {
        let dir = tempfile::tempdir().unwrap();
        for len in [200, 240, 250, 255] {
            let name = format!("{}.png", "é".repeat((len - 4) / 2)); // 2 bytes a char
            let name = format!("{}{name}", "x".repeat(len - name.len()));
            assert_eq!(name.len(), len);
            let p = dir.path().join(&name);
            write_atomic(&p, name.as_bytes()).unwrap();
            assert_eq!(std::fs::read(&p).unwrap(), name.as_bytes());
        }
        // Two long names that share their first 200 bytes get different temporary names.
        let long = |end: &str| dir.path().join(format!("{}{end}", "y".repeat(250)));
        assert_ne!(temp_path_for(&long("a")), temp_path_for(&long("b")));
    }

    #[test]
    fn stale_temporary_files_of_dead_processes_are_removed() {
        if !Path::new("/proc/self").exists() {
            eprintln!("skipped: no /proc to tell live processes");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        // Process ids on Linux stay under 2^22: this one cannot be alive.
        let dead = dir.path().join(".frame.png.tmp99999999");
        let mine = dir
            .path()
            .join(format!(".other.png.tmp{}", std::process::id()));
        let alive = dir.path().join(".x.tmp1"); // init is always alive
        let unrelated = dir.path().join(".notes.tmp99999999x");
        for p in [&dead, &mine, &alive, &unrelated] {
            std::fs::write(p, b"partial").unwrap();
        }
        write_atomic(&dir.path().join("frame.png"), b"done").unwrap();
        assert!(!dead.exists());
        assert!(mine.exists() && alive.exists() && unrelated.exists());
        assert_eq!(temp_file_pid(".a.b.tmp123"), Some(123));
        assert_eq!(temp_file_pid("a.tmp123"), None);
        assert_eq!(temp_file_pid(".a.tmp"), None);
    }
}
