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

pub use gyrocompass::error::{Class, Remedy};

/// A failure the command line names itself, with its class (a library error
/// carries its own, and `class_of` reads it).
#[derive(Debug, thiserror::Error)]
#[error("{msg}")]
pub struct Failure {
    pub class: Class,
    pub msg: String,
    /// What the library said would cure it, where the message was built here.
    pub remedy: Option<Remedy>,
}

/// A failure of `class`.
pub fn fail(class: Class, msg: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(Failure { class, msg: msg.to_string(), remedy: None })
}

/// A failure of `class` whose cure the library named.
pub fn fail_with(
    class: Class,
    msg: impl std::fmt::Display,
    remedy: Option<Remedy>,
) -> anyhow::Error {
    anyhow::Error::new(Failure { class, msg: msg.to_string(), remedy })
}

/// A file's failure of `class`, after `prefix` (the flag that named the file),
/// with the library's remedy (replacing a file that exists).
pub fn file_fail(class: Class, prefix: &str, e: gyrocompass::files::FileError) -> anyhow::Error {
    let remedy = e.remedy();
    fail_with(class, format!("{prefix}{e}"), remedy)
}

/// The flags that do what a library error's remedy says in words: the one place
/// the command line's advice is added to the library's messages.
pub fn advice(e: &anyhow::Error) -> Option<&'static str> {
    use gyrocompass as g;
    let remedy = e.chain().find_map(|c| {
        if let Some(f) = c.downcast_ref::<Failure>() {
            f.remedy
        } else if let Some(x) = c.downcast_ref::<g::sequencer::MeasureError>() {
            x.remedy()
        } else if let Some(x) = c.downcast_ref::<g::survey::run::RunError>() {
            x.remedy()
        } else if let Some(x) = c.downcast_ref::<g::solve::SolveError>() {
            x.remedy()
        } else if let Some(x) = c.downcast_ref::<g::files::FileError>() {
            x.remedy()
        } else if let Some(x) = c.downcast_ref::<g::characterise::CharacteriseError>() {
            x.remedy()
        } else {
            c.downcast_ref::<g::characterise::CheckpointError>().and_then(|x| x.remedy())
        }
    })?;
    Some(match remedy {
        Remedy::Port => "give --port, GYROCOMPASS_PORT, or `port` in the config file",
        Remedy::Latitude => "--lat gives it",
        Remedy::Longitude => "give the station's `lon` in the plan, or a --gnss receiver",
        Remedy::Position => "give the station's `lat` and `lon` in the plan, or a --gnss receiver",
        Remedy::RetryOnMotion => "or use --retry-on-motion N",
        Remedy::MorePositions => "use --scheme multi",
        Remedy::Replace => "or --force to replace it",
        Remedy::SameRecordPlan => "give the --positions and --duration it was recorded with",
        _ => return None,
    })
}

/// An error's message for people, with the command line's advice after it (an
/// alternative after a comma: "…measure again, or use --retry-on-motion N").
pub fn message(e: &anyhow::Error) -> String {
    match advice(e) {
        Some(a) if a.starts_with("or ") => format!("{e:#}, {a}"),
        Some(a) => format!("{e:#}; {a}"),
        None => format!("{e:#}"),
    }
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
        } else if let Some(x) = c.downcast_ref::<g::characterise::CharacteriseError>() {
            Some(x.class())
        } else if let Some(x) = c.downcast_ref::<g::characterise::CheckpointError>() {
            Some(x.class())
        } else {
            c.downcast_ref::<std::io::Error>().map(|_| Class::Unit)
        }
    })
}
