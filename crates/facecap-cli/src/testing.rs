//! The test harness of the binaries: run a tool, get its exit code and its output as
//! text, and assert on them with messages that show both streams.
//!
//! ```no_run
//! use facecap_cli::testing::ran;
//! use std::process::Command;
//!
//! let r = ran(Command::new("aam-build").arg("--version")).ok();
//! assert!(r.stdout.contains("aam-build"));
//! ran(Command::new("aam-build").arg("describe").arg("missing.amf"))
//!     .fails_with(2, "missing.amf");
//! ```

use std::io::{self, Write};
use std::process::{Command, Stdio};

/// What a run of a binary gave.
#[derive(Debug, Clone)]
pub struct Ran {
    /// Exit code (`None`: killed by a signal).
    pub code: Option<i32>,
    /// Standard output, as text (lossy).
    pub stdout: String,
    /// Standard error, as text (lossy).
    pub stderr: String,
}

impl Ran {
    fn of(out: std::process::Output) -> Ran {
        Ran {
            code: out.status.code(),
            stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        }
    }

    /// Whether it exited with code 0.
    pub fn success(&self) -> bool {
        self.code == Some(0)
    }

    fn report(&self) -> String {
        format!(
            "exit code {:?}\n--- stdout:\n{}\n--- stderr:\n{}",
            self.code, self.stdout, self.stderr
        )
    }

    /// Asserts that it exited with code 0.
    #[track_caller]
    pub fn ok(self) -> Ran {
        assert!(self.success(), "the tool failed: {}", self.report());
        self
    }

    /// Asserts that it exited with `code` and that its standard error contains `needle`.
    #[track_caller]
    pub fn fails_with(self, code: i32, needle: &str) -> Ran {
        assert_eq!(self.code, Some(code), "{}", self.report());
        self.says(needle)
    }

    /// Asserts that it exited with code 0 and wrote nothing on standard error.
    #[track_caller]
    pub fn quiet(self) -> Ran {
        assert!(
            self.success() && self.stderr.is_empty(),
            "not a quiet success: {}",
            self.report()
        );
        self
    }

    /// Asserts that standard error contains `needle`.
    #[track_caller]
    pub fn says(self, needle: &str) -> Ran {
        assert!(
            self.stderr.contains(needle),
            "standard error lacks {needle:?}: {}",
            self.report()
        );
        self
    }
}

/// Runs `cmd` to the end (standard input empty) and returns what it gave.
#[track_caller]
pub fn ran(cmd: &mut Command) -> Ran {
    match cmd.stdin(Stdio::null()).output() {
        Ok(out) => Ran::of(out),
        Err(e) => panic!("cannot run {cmd:?}: {e}"),
    }
}

/// Runs `cmd` with its standard output a pipe that is closed
/// before the tool writes anything (as `tool | head -c 0` does), and returns its output.
pub fn output_with_closed_stdout(cmd: &mut Command) -> io::Result<std::process::Output> {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn()?;
    drop(child.stdout.take());
    child.wait_with_output()
}

/// [`output_with_closed_stdout`] as a [`Ran`].
#[track_caller]
pub fn ran_with_closed_stdout(cmd: &mut Command) -> Ran {
    match output_with_closed_stdout(cmd) {
        Ok(out) => Ran::of(out),
        Err(e) => panic!("cannot run {cmd:?}: {e}"),
    }
}

/// Runs `cmd` with `input` on its standard input, and returns
/// its output.
pub fn output_with_stdin(cmd: &mut Command, input: &[u8]) -> io::Result<std::process::Output> {
    let mut child = cmd
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    if let Some(mut stdin) = child.stdin.take() {
        // A tool that stops reading early closes the pipe: not an error here.
        let _ = stdin.write_all(input);
    }
    child.wait_with_output()
}

/// [`output_with_stdin`] as a [`Ran`].
#[track_caller]
pub fn ran_with_stdin(cmd: &mut Command, input: &[u8]) -> Ran {
    match output_with_stdin(cmd, input) {
        Ok(out) => Ran::of(out),
        Err(e) => panic!("cannot run {cmd:?}: {e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_codes_and_streams() {
        let r = ran(Command::new("sh").args(["-c", "echo out; echo err >&2; exit 3"]));
        assert_eq!(
            (r.code, r.stdout.as_str(), r.stderr.as_str()),
            (Some(3), "out\n", "err\n")
        );
        r.fails_with(3, "err");
        ran(Command::new("sh").args(["-c", "cat"])).ok();
        let r = ran_with_stdin(Command::new("sh").args(["-c", "cat"]), b"abc").ok();
        assert_eq!(r.stdout, "abc");
        let r = std::panic::catch_unwind(|| ran(Command::new("sh").args(["-c", "exit 1"])).ok());
        assert!(r.is_err(), "a failed run must not pass ok()");
    }
}
