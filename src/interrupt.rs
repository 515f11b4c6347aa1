//! Ctrl-C, SIGTERM and SIGHUP as a request to stop: the first sets a flag that the
//! sequencer polls, so it can stop the unit's run, return the platform and close
//! the capture; a second one, [`SAME_REQUEST_MS`] or more after the first, ends the
//! process at once (exit 130). Signals closer together are one request: `timeout
//! -s INT` sends its signal to the command and again to its process group, and a
//! supervisor may send SIGTERM and SIGHUP together; neither means "quit now".
//!
//! Owns the process-wide flag and the signal registration (through `signal-hook`).
//! It must not do any cleanup itself: a signal handler may only set a flag.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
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

/// Signals within this many milliseconds of the first are the same request.
pub const SAME_REQUEST_MS: u64 = 500;

/// The monotonic clock, ns (0 where it cannot be read). Async-signal-safe:
/// `clock_gettime` is on POSIX's list.
fn monotonic_ns() -> u64 {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `ts` is a valid, writable timespec.
        if unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) } == 0 {
            return (ts.tv_sec as u64).wrapping_mul(1_000_000_000).wrapping_add(ts.tv_nsec as u64);
        }
    }
    0
}

/// When the first signal came, ns of the monotonic clock (0: none yet).
static FIRST_NS: AtomicU64 = AtomicU64::new(0);

/// What one signal does: the first sets the flag; a later one, far enough from the
/// first, exits. Only atomics, the clock and `_exit`: safe in a signal handler.
fn on_signal() {
    let now = monotonic_ns().max(1);
    match FIRST_NS.compare_exchange(0, now, Ordering::SeqCst, Ordering::SeqCst) {
        Ok(_) => flag().store(true, Ordering::SeqCst),
        Err(first) if now.saturating_sub(first) >= SAME_REQUEST_MS * 1_000_000 => {
            signal_hook::low_level::exit(130)
        }
        Err(_) => {}
    }
}

/// Install the handlers: the first SIGINT, SIGTERM or SIGHUP sets the flag, a
/// second one (past [`SAME_REQUEST_MS`]) exits with 130 at once. SIGXFSZ is
/// ignored, so a write past a file-size limit (`ulimit -f`) fails as a full disk
/// does, after the result was printed, instead of killing the process.
pub fn install() -> std::io::Result<()> {
    // SAFETY: setting a signal's disposition to SIG_IGN installs no handler code.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    // The flag exists before any handler can run (its `OnceLock` is not touched in
    // the handler for the first time).
    let _ = flag();
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        // SAFETY: `on_signal` only uses atomics, `clock_gettime` and `_exit`, all
        // async-signal-safe.
        unsafe { signal_hook::low_level::register(sig, on_signal) }?;
    }
    Ok(())
}
