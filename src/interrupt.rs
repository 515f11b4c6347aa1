//! Ctrl-C, SIGTERM and SIGHUP as a request to stop: the first sets a flag that the
//! sequencer polls, so it can stop the unit's run, return the platform and close
//! the capture; a second one ends the process at once (exit 130).
//!
//! Owns the process-wide flag and the signal registration (through `signal-hook`).
//! It must not do any cleanup itself: a signal handler may only set a flag.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

fn flag() -> &'static Arc<AtomicBool> {
    FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)))
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    flag().load(Ordering::Relaxed)
}

/// Request a stop (as a signal would; for tests and the replayer).
pub fn request() {
    flag().store(true, Ordering::Relaxed);
}

/// Install the handlers: the first SIGINT, SIGTERM or SIGHUP sets the flag, a
/// second one exits with 130 at once. SIGXFSZ is ignored, so a write past a
/// file-size limit (`ulimit -f`) fails as a full disk does, after the result was
/// printed, instead of killing the process.
pub fn install() -> std::io::Result<()> {
    // SAFETY: setting a signal's disposition to SIG_IGN installs no handler code.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        // Order matters: the shutdown condition is checked before the flag is set.
        signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(flag()))?;
        signal_hook::flag::register(sig, Arc::clone(flag()))?;
    }
    Ok(())
}
