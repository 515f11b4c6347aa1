//! Replay of captures (capture issue).
use std::io;
use std::path::Path;
use std::time::Duration;

/// Why a capture cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Not implemented yet.
    #[error("replay is not built yet")]
    NotBuilt,
}

/// A capture replayed strictly.
pub struct ReplayTransport;

impl ReplayTransport {
    /// Open a capture.
    pub fn open(_path: &Path) -> Result<ReplayTransport, ReplayError> {
        Err(ReplayError::NotBuilt)
    }
}

impl super::Transport for ReplayTransport {
    fn send(&mut self, _bytes: &[u8]) -> io::Result<()> {
        Ok(())
    }
    fn recv(&mut self, _buf: &mut [u8], _timeout: Duration) -> io::Result<usize> {
        Ok(0)
    }
    fn idle(&mut self, _d: Duration) {}
    fn clock(&self) -> Duration {
        Duration::ZERO
    }
    fn describe(&self) -> String {
        "replay".into()
    }
}
