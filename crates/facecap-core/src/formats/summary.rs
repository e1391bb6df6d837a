//! `summary.csv`: the table `aam-track` writes beside its shape files, one row a frame
//! (frame name, iterations, error, status, milliseconds, score, score limit, where the
//! fit started, why a frame is lost). Programs that read a tracked folder (`puppet-render`)
//! take each frame's status from it, so that a frame the tracker lost does not drive a
//! puppet.
//!
//! Names are written with [`crate::formats::csv_field`] (quoted when they hold a comma,
//! a quote or a line break); the reader undoes it.

use std::collections::BTreeMap;

use super::{FormatError, FormatErrorKind};

/// The header line (without its line break).
pub const HEADER: &str = "frame,iterations,error,status,milliseconds,score,limit,source,why";

/// The status word of a lost frame.
pub const LOST: &str = "lost";

/// One frame's row, as far as readers need it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameStatus {
    /// The status word (`converged`, `max-iterations`, `lost`, ...).
    pub status: String,
    /// Why it is lost (`-` for a found frame).
    pub why: String,
}

impl FrameStatus {
    /// Whether the tracker reported the frame lost.
    pub fn is_lost(&self) -> bool {
        self.status == LOST
    }
}

/// Splits one CSV line into fields (RFC 4180 quoting; the line has no line break).
fn fields(line: &str) -> Result<Vec<String>, FormatErrorKind> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    let mut at_start = true;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (false, '"') if at_start => {
                quoted = true;
                at_start = false;
            }
            (true, '"') => {
                if chars.peek() == Some(&'"') {
                    chars.next();
                    cur.push('"');
                } else {
                    quoted = false;
                }
            }
            (false, ',') => {
                out.push(std::mem::take(&mut cur));
                at_start = true;
            }
            (_, c) => {
                cur.push(c);
                at_start = false;
            }
        }
    }
    if quoted {
        return Err(FormatErrorKind::Expected {
            expected: "a closing quote".into(),
            found: line.into(),
        });
    }
    out.push(cur);
    Ok(out)
}

/// Reads a summary's rows: frame name to its status. Fails, naming the line, on a file
/// that does not start with [`HEADER`], a row of the wrong column count, or a frame
/// named twice.
pub fn read(text: &str) -> Result<BTreeMap<String, FrameStatus>, FormatError> {
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim_end() == HEADER => {}
        Some((_, h)) => {
            return Err(FormatError::at_line(
                1,
                FormatErrorKind::Expected {
                    expected: HEADER.into(),
                    found: h.into(),
                },
            ));
        }
        None => {
            return Err(FormatError::new(FormatErrorKind::UnexpectedEof(
                "no header line".into(),
            )));
        }
    }
    let columns = HEADER.split(',').count();
    let mut out = BTreeMap::new();
    for (i, line) in lines {
        let line = line.trim_end_matches('\r');
        if line.is_empty() {
            continue;
        }
        let f = fields(line).map_err(|k| FormatError::at_line(i + 1, k))?;
        if f.len() != columns {
            return Err(FormatError::at_line(
                i + 1,
                FormatErrorKind::ColumnCount {
                    expected: columns.to_string(),
                    found: f.len(),
                },
            ));
        }
        let mut f = f.into_iter();
        let name = f.next().unwrap_or_default();
        let mut rest: Vec<String> = f.collect();
        let why = rest.pop().unwrap_or_default();
        let status = rest.get(2).cloned().unwrap_or_default();
        if out
            .insert(name.clone(), FrameStatus { status, why })
            .is_some()
        {
            return Err(FormatError::at_line(
                i + 1,
                FormatErrorKind::Expected {
                    expected: "each frame once".into(),
                    found: format!("frame '{name}' again"),
                },
            ));
        }
    }
    Ok(out)
}

/// Why [`Verdicts::is_lost`] failed.
#[derive(Debug, thiserror::Error)]
pub enum VerdictError {
    /// The summary exists but cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The summary.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The summary is malformed (the error names it and the line).
    #[error(transparent)]
    Format(#[from] FormatError),
}

/// The tracker's verdicts on shape files: the `summary.csv` beside them, read once per
/// folder. A folder without one has no lost frames.
#[derive(Debug, Default)]
pub struct Verdicts {
    folders: std::collections::HashMap<std::path::PathBuf, BTreeMap<String, bool>>,
}

impl Verdicts {
    /// No folder read yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether the frame `name` of the shape file `path` was reported lost.
    pub fn is_lost(&mut self, path: &std::path::Path, name: &str) -> Result<bool, VerdictError> {
        let dir = path
            .parent()
            .map(std::path::Path::to_path_buf)
            .unwrap_or_default();
        if !self.folders.contains_key(&dir) {
            let summary = dir.join("summary.csv");
            let map = match std::fs::read_to_string(&summary) {
                Ok(text) => read(&text)
                    .map_err(|e| e.in_file(&summary))?
                    .into_iter()
                    .map(|(k, v)| (k, v.is_lost()))
                    .collect(),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => BTreeMap::new(),
                Err(source) => {
                    return Err(VerdictError::Read {
                        path: summary,
                        source,
                    });
                }
            };
            self.folders.insert(dir.clone(), map);
        }
        Ok(self
            .folders
            .get(&dir)
            .and_then(|m| m.get(name))
            .copied()
            .unwrap_or(false))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::csv_field;

    #[test]
    fn reads_what_aam_track_writes() {
        let names = ["000", "a,b", "say \"hi\""];
        let mut text = format!("{HEADER}\n");
        for (k, n) in names.iter().enumerate() {
            let (status, why) = if k == 1 {
                ("lost", "no-face")
            } else {
                ("converged", "-")
            };
            text.push_str(&format!(
                "{},12,0.1,{status},2.500,0.1000,1.9000,tracked,{why}\n",
                csv_field(n)
            ));
        }
        let s = read(&text).unwrap();
        assert_eq!(s.len(), 3);
        assert!(s["a,b"].is_lost() && s["a,b"].why == "no-face");
        assert!(!s["000"].is_lost() && !s["say \"hi\""].is_lost());
    }

    #[test]
    fn malformed_summaries_name_the_line() {
        for (text, says) in [
            ("frame,status\n", "line 1: expected"),
            ("", "no header"),
            (
                &format!("{HEADER}\na,1,2\n") as &str,
                "line 2: expected 9 columns",
            ),
            (
                &format!("{HEADER}\na,1,0.1,lost,1,1,1,grid,-\na,1,0.1,lost,1,1,1,grid,-\n"),
                "line 3: expected 'each frame once'",
            ),
            (
                &format!("{HEADER}\n\"a,1,0.1,lost,1,1,1,grid,-\n"),
                "line 2: expected 'a closing quote'",
            ),
        ] {
            let e = read(text).unwrap_err().to_string();
            assert!(e.contains(says), "{text:?}: {e}");
        }
    }
}
