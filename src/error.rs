//! The library's error for bad input: a flag, a scenario, a plan, a profile
//! override, a duration, a unit name. One type, so a caller can tell bad input
//! from a failure of the unit or the link; its message says what is wrong and what
//! is allowed.

/// Input that does not parse or is out of its range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

impl From<String> for InputError {
    fn from(s: String) -> InputError {
        InputError(s)
    }
}

impl From<&str> for InputError {
    fn from(s: &str) -> InputError {
        InputError(s.to_string())
    }
}

impl From<InputError> for String {
    fn from(e: InputError) -> String {
        e.0
    }
}

impl InputError {
    /// Its class: always bad input.
    pub fn class(&self) -> Class {
        Class::Usage
    }

    /// The message.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// The class of a failure: what went wrong, in the terms a caller acts on. Each
/// library error says its class (a `class()` method), and the command line maps a
/// class to its documented exit code in one place.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Class {
    /// Bad input: a flag, a value out of range, a plan, a file of the wrong kind
    /// (exit 2).
    Usage,
    /// The port, the link or the unit failed (exit 3).
    Unit,
    /// The measurement ran but failed a self-check (exit 4).
    SelfCheck,
    /// A capture does not match its replay or cannot be read (exit 5).
    Capture,
    /// A result exists, but a file it was to go to could not be written (exit 6).
    Output,
    /// Stopped by a signal (exit 130).
    Interrupted,
}

impl Class {
    /// The documented exit code (`docs/output.md`).
    pub const fn exit_code(self) -> u8 {
        match self {
            Class::Usage => 2,
            Class::Unit => 3,
            Class::SelfCheck => 4,
            Class::Capture => 5,
            Class::Output => 6,
            Class::Interrupted => 130,
        }
    }
}

/// What would let a failed operation go on, in the library's own terms. A library
/// error that knows one says it (a `remedy()` method); the command line names each
/// as its flag, a script as its own setting, so no library message names a flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Remedy {
    /// Give the unit's port.
    Port,
    /// Give the site's latitude.
    Latitude,
    /// Give the station's longitude (for the World Magnetic Model).
    Longitude,
    /// Give a station's position: its coordinates, or a GNSS receiver.
    Position,
    /// Let the measurement repeat what the housing moved in (`retry_on_motion`).
    RetryOnMotion,
    /// A scheme of more positions (the latitude from the gyro needs both
    /// horizontal Earth-rate components).
    MorePositions,
    /// Allow an existing file to be replaced.
    Replace,
    /// Resume with the positions and the visit length the record was made with.
    SameRecordPlan,
}
