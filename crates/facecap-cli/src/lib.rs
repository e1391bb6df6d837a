//! What every facecap binary shares, so that the seven tools behave alike: the `main`
//! wrapper with one exit-code convention ([`main`]), a quiet end when the reader of
//! standard output goes away (`aam-track --stdout | head`), output to standard output
//! that reports a closed pipe as an error instead of panicking ([`Stdout`]), and one
//! progress-bar style ([`progress`]).
//!
//! # Exit codes
//!
//! | code | meaning |
//! |---|---|
//! | 0 | done (also when standard output was closed by its reader: `tool | head`) |
//! | 1 | done, but some inputs failed and were reported (e.g. `stereo-annotate batch` pairs without a depth) |
//! | 2 | an error: bad arguments (clap's own exit code), a missing or malformed input file, a failed write |
//! | 130 | stopped by Ctrl-C before the input ended, outputs complete for the frames done ([`interrupt`]) |
//!
//! Errors are printed as one line, `TOOL: error: CONTEXT: CAUSE ...` ([`error_line`]).

pub mod interrupt;
pub mod testing;

use std::io::{self, Write};
use std::process::ExitCode;

pub use indicatif::ProgressBar;
use indicatif::ProgressStyle;

/// How a run ended, when it ended without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything was done (exit code 0).
    Done,
    /// Done, but some inputs failed and were reported (exit code 1).
    Partial,
    /// Stopped by Ctrl-C before the input ended, outputs complete for what was done
    /// (exit code 130).
    Interrupted,
}

impl From<()> for Outcome {
    fn from(_: ()) -> Self {
        Outcome::Done
    }
}

/// Exit code of [`Outcome::Partial`].
pub const EXIT_PARTIAL: u8 = 1;
/// Exit code of an error (clap uses the same for bad arguments).
pub const EXIT_ERROR: u8 = 2;

/// Runs a tool's body and turns its result into the exit code of the convention above,
/// printing an error as one line prefixed with the tool's `name`.
pub fn main<R: Into<Outcome>>(name: &str, run: impl FnOnce() -> anyhow::Result<R>) -> ExitCode {
    match run() {
        Ok(r) => match r.into() {
            Outcome::Done => ExitCode::SUCCESS,
            Outcome::Partial => ExitCode::from(EXIT_PARTIAL),
            Outcome::Interrupted => ExitCode::from(interrupt::EXIT_INTERRUPTED),
        },
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}", error_line(name, &e));
            ExitCode::from(EXIT_ERROR)
        }
    }
}

/// The one-line message of an error: each context, then its cause, separated by `: `;
/// a cause whose text its error already ends with (library errors that print their
/// source, e.g. `model.amf: No such file or directory`) is not repeated.
pub fn error_line(name: &str, e: &anyhow::Error) -> String {
    let mut line = format!("{name}: error: ");
    let mut last = String::new();
    for (i, c) in e.chain().enumerate() {
        let text = c.to_string();
        if i > 0 && (last == text || last.ends_with(&format!(": {text}"))) {
            continue;
        }
        if i > 0 {
            line.push_str(": ");
        }
        line.push_str(&text);
        last = text;
    }
    line
}

/// Whether an error comes from writing to a pipe whose reader has gone (anywhere in its
/// chain of causes).
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<io::Error>()
            .is_some_and(|io| io.kind() == io::ErrorKind::BrokenPipe)
    })
}

/// Standard output, locked, for text a tool prints for its user or for a pipeline.
/// Unlike `println!`, a write to a closed pipe comes back as an error (which [`main`]
/// ends quietly on) instead of a panic.
pub struct Stdout(io::StdoutLock<'static>);

impl Stdout {
    /// Locks standard output.
    pub fn lock() -> Self {
        Stdout(io::stdout().lock())
    }

    /// Writes `text` as it is and flushes.
    pub fn print(&mut self, text: &str) -> io::Result<()> {
        self.0.write_all(text.as_bytes())?;
        self.0.flush()
    }

    /// Writes `text` and a line break, and flushes.
    pub fn line(&mut self, text: &str) -> io::Result<()> {
        self.0.write_all(text.as_bytes())?;
        self.0.write_all(b"\n")?;
        self.0.flush()
    }
}

impl Write for Stdout {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.0.flush()
    }
}

/// A size `WxH` (or `WXH`, spaces allowed around the numbers), both sides positive; errors
/// name the argument `what` (e.g. `--size`).
pub fn parse_size(s: &str, what: &str) -> anyhow::Result<(u32, u32)> {
    use anyhow::Context;
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("{what}: '{s}' is not WxH, e.g. 640x480"))?;
    let w: u32 = w
        .trim()
        .parse()
        .with_context(|| format!("{what}: bad width '{w}'"))?;
    let h: u32 = h
        .trim()
        .parse()
        .with_context(|| format!("{what}: bad height '{h}'"))?;
    if w == 0 || h == 0 {
        anyhow::bail!("{what}: {s} has a zero side");
    }
    Ok((w, h))
}

/// A range `LO:HI` of finite numbers with `lo < hi` (spaces allowed around the numbers);
/// errors name the argument `what` (e.g. `--depth-range`) and its unit (e.g. `mm`).
pub fn parse_range(s: &str, what: &str, unit: &str) -> anyhow::Result<(f64, f64)> {
    use anyhow::Context;
    let (lo, hi) = s
        .split_once(':')
        .and_then(|(a, b)| Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?)))
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .with_context(|| format!("{what} '{s}' must be LO:HI in {unit}, e.g. 300:900"))?;
    if lo >= hi {
        anyhow::bail!("{what} needs LO < HI, got {s}");
    }
    Ok((lo, hi))
}

/// A finite number (a clap `value_parser`).
pub fn finite(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(format!("{v} is not a finite number")),
        Err(e) => Err(format!("{s:?}: {e}")),
    }
}

/// A finite positive number (a clap `value_parser`).
pub fn positive(s: &str) -> Result<f64, String> {
    match finite(s)? {
        v if v > 0.0 => Ok(v),
        v => Err(format!("{v} must be a finite positive number")),
    }
}

/// A finite number of at least 0 (a clap `value_parser`).
pub fn non_negative(s: &str) -> Result<f64, String> {
    match finite(s)? {
        v if v >= 0.0 => Ok(v),
        v => Err(format!("{v} must be a finite number of at least 0")),
    }
}

/// A number from 0 to 1 (a clap `value_parser`).
pub fn fraction(s: &str) -> Result<f64, String> {
    match finite(s)? {
        v if (0.0..=1.0).contains(&v) => Ok(v),
        v => Err(format!("{v} must be between 0 and 1")),
    }
}

/// The progress bar every tool shows on standard error: elapsed time, bar, position of
/// `len` and a message; hidden when `quiet`. A length of 0 can be set later.
pub fn progress(len: u64, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(len);
    if let Ok(s) = ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}") {
        b.set_style(s.progress_chars("=> "));
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[test]
    fn broken_pipes_are_found_in_the_chain_and_nothing_else_is() {
        let pipe = io::Error::new(io::ErrorKind::BrokenPipe, "gone");
        let e = anyhow::Error::new(pipe).context("frame 3");
        assert!(is_broken_pipe(&e));
        let r: anyhow::Result<()> = Err(io::Error::new(io::ErrorKind::NotFound, "x").into());
        let e = r.context("model.amf").unwrap_err();
        assert!(!is_broken_pipe(&e));
        assert!(!is_broken_pipe(&anyhow::anyhow!("Broken pipe")));
    }

    #[test]
    fn outcomes_map_to_the_documented_exit_codes() {
        let code = |c: ExitCode| format!("{c:?}");
        assert_eq!(code(main("t", || Ok(()))), code(ExitCode::SUCCESS));
        assert_eq!(
            code(main("t", || Ok(Outcome::Partial))),
            code(ExitCode::from(1))
        );
        assert_eq!(
            code(main("t", || -> anyhow::Result<()> { anyhow::bail!("bad") })),
            code(ExitCode::from(2))
        );
        let pipe = || -> anyhow::Result<()> {
            Err(io::Error::new(io::ErrorKind::BrokenPipe, "gone")).context("writing the stream")
        };
        assert_eq!(code(main("t", pipe)), code(ExitCode::SUCCESS));
    }

    #[test]
    fn ranges_and_numbers_parse_and_bad_ones_say_why() {
        assert_eq!(
            parse_range("320:700", "--depth-range", "mm").unwrap(),
            (320.0, 700.0)
        );
        assert_eq!(parse_range(" -2.5 : 4 ", "--x", "px").unwrap(), (-2.5, 4.0));
        for (bad, want) in [
            ("700", "must be LO:HI in mm"),
            ("a:3", "must be LO:HI in mm"),
            ("1:inf", "must be LO:HI in mm"),
            ("5:5", "needs LO < HI"),
            ("9:2", "needs LO < HI"),
        ] {
            let e = parse_range(bad, "--depth-range", "mm").unwrap_err();
            let t = e.to_string();
            assert!(
                t.contains("--depth-range") && t.contains(want),
                "{bad}: {t}"
            );
        }
        assert_eq!(finite(" -1.5"), Ok(-1.5));
        assert!(finite("NaN").is_err() && finite("x").is_err());
        assert_eq!(positive("2"), Ok(2.0));
        for bad in ["0", "-1", "inf", "nan", ""] {
            assert!(positive(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn sizes_parse_and_bad_ones_name_the_argument() {
        assert_eq!(parse_size("640x480", "--size").unwrap(), (640, 480));
        assert_eq!(parse_size(" 32 X 24", "--cell").unwrap(), (32, 24));
        for bad in ["640", "x480", "640x", "-1x2", "0x480", "axb"] {
            let e = parse_size(bad, "--size").unwrap_err();
            assert!(format!("{e:#}").starts_with("--size: "), "{bad}: {e:#}");
        }
    }

    #[test]
    fn errors_are_one_line_with_their_causes() {
        let r: anyhow::Result<()> = Err(anyhow::anyhow!("no such file")).context("model.amf");
        let line = error_line("aam-track", &r.unwrap_err());
        assert_eq!(line, "aam-track: error: model.amf: no such file");
        // A library error that prints its source is not followed by the source again.
        #[derive(Debug)]
        struct Wrapping(io::Error);
        impl std::fmt::Display for Wrapping {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "m.amf: {}", self.0)
            }
        }
        impl std::error::Error for Wrapping {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let e = anyhow::Error::new(Wrapping(io::Error::other("gone"))).context("frame 2");
        assert_eq!(error_line("t", &e), "t: error: frame 2: m.amf: gone");
    }
}
