//! Ctrl-C during `tetray render`: the first SIGINT (or SIGTERM) asks the work in progress to stop (the
//! reader between chunks of the file, Prep I between its passes, the render after the tiles in progress),
//! and the command exits with status 130 without writing the frame it was rendering; a second one ends the
//! process at once.

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set by the first interrupt; the render's cancel flag.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Whether an interrupt has arrived.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::Relaxed)
}

/// Exit status of an interrupted command (128 + SIGINT, as shells report it).
pub const EXIT_STATUS: u8 = 130;

/// The error a command returns once interrupted.
#[derive(Debug)]
pub struct Interrupted;

impl fmt::Display for Interrupted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

#[cfg(unix)]
extern "C" fn on_signal(signal: libc::c_int) {
    // Only async-signal-safe work: an atomic swap, and on a second signal the default action.
    if INTERRUPTED.swap(true, Ordering::Relaxed) {
        // SAFETY: signal and raise are async-signal-safe.
        unsafe {
            libc::signal(signal, libc::SIG_DFL);
            libc::raise(signal);
        }
    }
}

/// Installs the handler for SIGINT and SIGTERM (elsewhere than Unix: nothing; interrupts end the process).
#[cfg(unix)]
pub fn install() {
    let handler = on_signal as extern "C" fn(libc::c_int);
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only touches an atomic and calls async-signal-safe functions.
        unsafe {
            libc::signal(signal, handler as libc::sighandler_t);
        }
    }
}

#[cfg(not(unix))]
pub fn install() {}
