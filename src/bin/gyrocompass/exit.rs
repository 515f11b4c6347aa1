//! The one mapping from an error to the documented exit code (`docs/output.md`).

/// Success.
pub const EXIT_OK: u8 = 0;
/// Internal error (a bug: please report it).
pub const EXIT_INTERNAL: u8 = 1;
/// Usage error: bad flags, values out of range, bad scenario or plan.
pub const EXIT_USAGE: u8 = 2;
/// The port, the link or the unit failed (no reply, garbage, NAK, fault, restart).
pub const EXIT_DEVICE: u8 = 3;
/// The measurement ran but failed its quality checks (motion, no valid solution).
pub const EXIT_QUALITY: u8 = 4;
/// A capture does not match (replay) or cannot be read.
pub const EXIT_CAPTURE: u8 = 5;
/// A result was computed and printed on stdout, but a file it was to go to (or
/// stdout itself, or the log) could not be written.
pub const EXIT_OUTPUT: u8 = 6;
/// Interrupted by Ctrl-C, SIGTERM or SIGHUP (128 + SIGINT).
pub const EXIT_INTERRUPTED: u8 = 130;

/// A usage error (exit 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);
/// A device or link failure (exit 3).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DeviceFailure(pub String);
/// A quality failure (exit 4).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct QualityFailure(pub String);
/// A capture failure (exit 5).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct CaptureFailure(pub String);

/// An output failure after the result existed (exit 6).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct OutputFailure(pub String);
/// Interrupted by a signal (exit 130).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// Wrap a message as a usage error.
pub fn usage(s: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(UsageError(s.to_string()))
}

/// Wrap a device error.
pub fn device_err(e: gyrocompass::device::DeviceError) -> anyhow::Error {
    use gyrocompass::device::DeviceError;
    use gyrocompass::link::LinkError;
    match e {
        DeviceError::Link(LinkError::Replay(m)) => anyhow::Error::new(CaptureFailure(m)),
        e => anyhow::Error::new(DeviceFailure(e.to_string())),
    }
}

/// A capture that cannot be read: exit 5, or 130 when a stop ended the wait for it.
pub fn capture_err(e: gyrocompass::capture::CaptureError) -> anyhow::Error {
    match e {
        e @ gyrocompass::capture::CaptureError::Interrupted { .. } => {
            anyhow::Error::new(Interrupted(e.to_string()))
        }
        e => anyhow::Error::new(CaptureFailure(e.to_string())),
    }
}

/// The exit code of an error.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.downcast_ref::<UsageError>().is_some() {
        EXIT_USAGE
    } else if e.downcast_ref::<DeviceFailure>().is_some() {
        EXIT_DEVICE
    } else if e.downcast_ref::<QualityFailure>().is_some() {
        EXIT_QUALITY
    } else if e.downcast_ref::<CaptureFailure>().is_some() {
        EXIT_CAPTURE
    } else if e.downcast_ref::<OutputFailure>().is_some() {
        EXIT_OUTPUT
    } else if e.downcast_ref::<Interrupted>().is_some() {
        EXIT_INTERRUPTED
    } else if e.downcast_ref::<gyrocompass::solve::SolveError>().is_some() {
        EXIT_USAGE
    } else if e.downcast_ref::<std::io::Error>().is_some() {
        EXIT_DEVICE
    } else {
        EXIT_INTERNAL
    }
}
