//! Progress: the phases a caller is told of, and the callbacks.

/// Phases of the method, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// IDENTIFY and STATUS checks.
    Identify,
    /// Rough dwells at positions 0 and 4.
    Preliminary,
    /// A platform turn.
    Turn,
    /// A fine dwell.
    Dwell,
    /// Computing.
    Solve,
    /// Turning back to position 0.
    Return,
}

/// Progress callbacks; the CLI draws a bar from them, the library draws nothing.
pub trait Progress {
    /// A phase starts. `total_s` is the dwell of a dwell phase, 0 otherwise.
    fn phase(&mut self, _phase: Phase, _label: &str, _position: u8, _total_s: f64) {}
    /// Device time done in the present dwell, and device time left in the whole measurement.
    fn dwell(&mut self, _done_s: f64, _left_total_s: f64) {}
    /// A provisional azimuth after a dwell.
    fn estimate(&mut self, _azimuth_deg: f64, _sigma_deg: f64) {}
}

/// No progress output.
pub struct NoProgress;

impl Progress for NoProgress {}
