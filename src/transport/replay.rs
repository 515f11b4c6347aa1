//! The strict replayer: a capture played back as a transport. Every byte the host
//! sends must match the recording; a reply is given only where the recording has
//! one; a mismatch, a missing reply or anything left over is an error naming the
//! capture line.

use std::io;
use std::path::Path;
use std::time::Duration;

use super::Transport;
use crate::capture::{hex, Capture, CaptureError, Dir, Record};

/// Why a capture cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The capture could not be read or parsed.
    #[error(transparent)]
    Capture(#[from] CaptureError),
}

/// A capture replayed strictly.
pub struct ReplayTransport {
    cap: Capture,
    next: usize,
    /// The recorded reply being delivered: (record, bytes of it delivered so far).
    pending: Option<(usize, usize)>,
    now: Duration,
    path: String,
    /// The recorded link errors already given back (their capture lines).
    errors_given: Vec<usize>,
}

/// The message of a replay mismatch (an `io::Error` of kind `InvalidData`).
fn mismatch(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

impl ReplayTransport {
    /// Open a capture file.
    pub fn open(path: &Path) -> Result<ReplayTransport, ReplayError> {
        Ok(ReplayTransport::from_capture(Capture::read(path)?, &path.display().to_string()))
    }

    /// Replay a parsed capture.
    pub fn from_capture(cap: Capture, path: &str) -> ReplayTransport {
        ReplayTransport {
            cap,
            next: 0,
            pending: None,
            now: Duration::ZERO,
            path: path.to_string(),
            errors_given: vec![],
        }
    }

    /// The link error the recording has for `op` ("send" or "recv") at this
    /// point (after the last record used, before the next), given back once, so a
    /// replay fails as the recorded command did, with the same error.
    fn recorded_error(&mut self, op: &str) -> Option<io::Error> {
        let after = self.next.checked_sub(1).map(|k| self.cap.records[k].line).unwrap_or(0);
        let before = self.peek().map(|r| r.line).unwrap_or(usize::MAX);
        let prefix = format!("link-error: {op} ");
        let (line, rest) = self.cap.marks.iter().find_map(|(l, t)| {
            (*l > after && *l < before && !self.errors_given.contains(l))
                .then(|| t.strip_prefix(&prefix))
                .flatten()
                .map(|r| (*l, r.to_string()))
        })?;
        self.errors_given.push(line);
        let (kind, msg) = rest.split_once(' ').unwrap_or((rest.as_str(), ""));
        use io::ErrorKind as K;
        let kind = [
            K::UnexpectedEof,
            K::BrokenPipe,
            K::ConnectionReset,
            K::ConnectionAborted,
            K::NotConnected,
            K::TimedOut,
            K::PermissionDenied,
            K::NotFound,
        ]
        .into_iter()
        .find(|k| format!("{k:?}") == kind)
        .unwrap_or(K::Other);
        Some(io::Error::new(kind, format!("{msg} (as recorded at line {line})")))
    }

    fn peek(&self) -> Option<&Record> {
        self.cap.records.get(self.next)
    }
}

impl Transport for ReplayTransport {
    fn interrupt_due(&self) -> bool {
        // The recorded command saw its interrupt after every chunk before the mark.
        let next_line = self.peek().map(|r| r.line).unwrap_or(usize::MAX);
        self.cap.marks.iter().any(|(l, m)| m == "interrupted" && *l < next_line)
    }

    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        if self.pending.is_some() {
            let line = self.cap.records.get(self.next.wrapping_sub(1)).map(|r| r.line).unwrap_or(0);
            return Err(mismatch(format!(
                "{}: the host sent before reading all of the reply recorded at line {line}",
                self.path
            )));
        }
        match self.peek() {
            Some(r) if r.dir == Dir::ToUnit && self.cap.bytes(r) == bytes => {
                self.now = Duration::from_secs_f64(r.t_s.max(0.0)).max(self.now);
                self.next += 1;
                // The recorded send failed after its bytes were recorded.
                match self.recorded_error("send") {
                    Some(e) => Err(e),
                    None => Ok(()),
                }
            }
            Some(r) if r.dir == Dir::ToUnit => {
                let torn = self.next + 1 == self.cap.records.len() && self.cap.end.is_none();
                Err(mismatch(format!(
                    "{} line {}: the host sent `{}`, the recording has `{}`{}",
                    self.path,
                    r.line,
                    hex(bytes),
                    hex(self.cap.bytes(r)),
                    if torn {
                        " (the last line, and no `# end:`: the capture was cut short)"
                    } else {
                        ""
                    }
                )))
            }
            Some(r) => Err(mismatch(format!(
                "{} line {}: the host sent `{}` where the recording has the unit's reply",
                self.path,
                r.line,
                hex(bytes)
            ))),
            None => Err(mismatch(format!(
                "{}: the recording ends at line {}, but the host sent `{}`{}",
                self.path,
                self.cap.lines,
                hex(bytes),
                if self.cap.end.is_none() { " (the capture was cut short)" } else { "" }
            ))),
        }
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        if self.pending.is_none() {
            if let Some(r) = self.peek().filter(|r| r.dir == Dir::ToHost) {
                self.now = Duration::from_secs_f64(r.t_s.max(0.0)).max(self.now);
                self.pending = Some((self.next, 0));
                self.next += 1;
            }
        }
        let Some((k, off)) = self.pending else {
            if let Some(e) = self.recorded_error("recv") {
                return Err(e);
            }
            // The recording has no reply here: the original waited out its timeout.
            self.now += timeout;
            return Ok(0);
        };
        let bytes = &self.cap.bytes(&self.cap.records[k])[off..];
        let n = buf.len().min(bytes.len());
        buf[..n].copy_from_slice(&bytes[..n]);
        self.pending = (n < bytes.len()).then_some((k, off + n));
        Ok(n)
    }

    fn idle(&mut self, d: Duration) {
        self.now += d;
    }

    fn clock(&self) -> Duration {
        self.now
    }

    fn baud(&self) -> u32 {
        // The recorded line's rate, so the replayed timeouts are the recorded ones.
        self.cap.get("baud").and_then(|b| b.trim().parse().ok()).unwrap_or(115_200)
    }

    fn describe(&self) -> String {
        format!("replay of {}", self.path)
    }

    fn simulated(&self) -> Option<String> {
        self.cap.get("scenario").map(String::from)
    }

    fn finish(&mut self, _outcome: &str) -> io::Result<()> {
        // A reply the host never read is left over too.
        match self.peek() {
            None if self.pending.is_none() => Ok(()),
            Some(r) => Err(mismatch(format!(
                "{} line {}: the host stopped, but the recording goes on ({} more chunks)",
                self.path,
                r.line,
                self.cap.records.len() - self.next
            ))),
            None => Err(mismatch(format!("{}: the host did not read the last reply", self.path))),
        }
    }
}
