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
    /// The message.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}
