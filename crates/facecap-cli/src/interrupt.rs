//! Ctrl-C as a request to stop: the first one asks the running loop to finish the frame
//! in hand and end cleanly (outputs complete, summary written); a second one ends the
//! process at once (exit code 130, the shell's for SIGINT).

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Exit code of a run ended by Ctrl-C before its input ended.
pub const EXIT_INTERRUPTED: u8 = 130;

/// Installs the handler (once; later calls do nothing). Where no handler can be
/// installed, Ctrl-C keeps its default (the process ends at once) and `false` is returned.
pub fn catch() -> bool {
    static INSTALLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *INSTALLED.get_or_init(|| {
        ctrlc::set_handler(|| {
            if REQUESTED.swap(true, Ordering::SeqCst) {
                std::process::exit(i32::from(EXIT_INTERRUPTED));
            }
        })
        .is_ok()
    })
}

/// Whether Ctrl-C was pressed since [`catch`].
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}
