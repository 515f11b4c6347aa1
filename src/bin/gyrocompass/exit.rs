//! The one mapping from an error to the documented exit code (`docs/output.md`).

/// Success.
pub const EXIT_OK: u8 = 0;
/// Internal error (a bug: please report it).
pub const EXIT_INTERNAL: u8 = 1;
/// Usage error: bad flags, values out of range, bad scenario or plan.
pub const EXIT_USAGE: u8 = Class::Usage.exit_code();
/// A result was computed and printed on stdout, but a file it was to go to (or
/// stdout itself, or the log) could not be written.
pub const EXIT_OUTPUT: u8 = Class::Output.exit_code();
/// Interrupted by Ctrl-C, SIGTERM or SIGHUP (128 + SIGINT).
pub const EXIT_INTERRUPTED: u8 = Class::Interrupted.exit_code();
// The other classes' codes (3 unit, 4 self-check, 5 capture) are
// `gyrocompass::error::Class::exit_code`'s, documented in docs/output.md.

pub use gyrocompass::error::Class;

/// A failure the command line names itself, with its class (a library error
/// carries its own, and `class_of` reads it).
#[derive(Debug, thiserror::Error)]
#[error("{msg}")]
pub struct Failure {
    pub class: Class,
    pub msg: String,
}

/// A failure of `class`.
pub fn fail(class: Class, msg: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(Failure { class, msg: msg.to_string() })
}

/// Wrap a message as a usage error.
pub fn usage(s: impl std::fmt::Display) -> anyhow::Error {
    fail(Class::Usage, s)
}

/// Wrap a device error, in its class.
pub fn device_err(e: gyrocompass::device::DeviceError) -> anyhow::Error {
    fail(e.class(), e)
}

/// A capture that cannot be read: exit 5, or 130 when a stop ended the wait for it.
pub fn capture_err(e: gyrocompass::capture::CaptureError) -> anyhow::Error {
    fail(e.class(), e)
}

/// The exit code of an error: its class's, or 1 (a bug) for an error of none.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    class_of(e).map_or(EXIT_INTERNAL, Class::exit_code)
}

/// The class of an error: the first in its chain that says one.
pub fn class_of(e: &anyhow::Error) -> Option<Class> {
    use gyrocompass as g;
    e.chain().find_map(|c| {
        if let Some(f) = c.downcast_ref::<Failure>() {
            Some(f.class)
        } else if let Some(x) = c.downcast_ref::<g::sequencer::MeasureError>() {
            Some(x.class())
        } else if let Some(x) = c.downcast_ref::<g::device::DeviceError>() {
            Some(x.class())
        } else if let Some(x) = c.downcast_ref::<g::capture::CaptureError>() {
            Some(x.class())
        } else if let Some(x) = c.downcast_ref::<g::survey::run::RunError>() {
            Some(x.class())
        } else if let Some(x) = c.downcast_ref::<g::job::JobError>() {
            Some(x.class())
        } else if let Some(x) = c.downcast_ref::<g::solve::SolveError>() {
            Some(x.class())
        } else if let Some(x) = c.downcast_ref::<g::site::SiteError>() {
            Some(x.class())
        } else if let Some(x) = c.downcast_ref::<g::error::InputError>() {
            Some(x.class())
        } else {
            c.downcast_ref::<std::io::Error>().map(|_| Class::Unit)
        }
    })
}
