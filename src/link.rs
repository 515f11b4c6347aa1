//! The link: one request, one reply, over any [`Transport`]. Owns sequence numbers,
//! timeouts, retries with the same sequence number, rejection of late or duplicated
//! replies, and resynchronisation after garbage (the frame decoder's). It knows the
//! message catalogue only to match a reply to its request; what a reply means is the
//! device layer's business.

use std::time::Duration;

use gyrocompass_protocol::{encode_message, Decoder, Message, MsgType, MAX_WIRE};

use crate::transport::Transport;

/// Timeout and retries of one request type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Policy {
    /// How long to wait for the reply, per attempt.
    pub timeout: Duration,
    /// Attempts after the first.
    pub retries: u32,
}

/// The policy of `docs/protocol.md` §4 for a request type.
pub fn policy_for(t: MsgType) -> Policy {
    let ms = Duration::from_millis;
    match t {
        MsgType::ReadSamples => Policy { timeout: ms(60), retries: 20 },
        MsgType::SelfTest => Policy { timeout: ms(1000), retries: 1 },
        _ => Policy { timeout: ms(50), retries: 3 },
    }
}

/// What the link saw while waiting for replies that never came right.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LineSeen {
    /// Bytes received.
    pub bytes: u64,
    /// Candidate frames rejected by the decoder (CRC, COBS, length, version).
    pub bad_frames: u64,
    /// Verified frames that were not the awaited reply (late, duplicated, other seq).
    pub stale: u64,
}

impl std::fmt::Display for LineSeen {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.bytes == 0 {
            write!(f, "nothing at all (no unit, wrong port, wrong baud rate, or the unit is off)")
        } else {
            write!(
                f,
                "{} bytes, {} rejected frames (CRC/COBS/version), {} frames that were not the reply",
                self.bytes, self.bad_frames, self.stale
            )
        }
    }
}

/// Counters over the link's life.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    /// Requests sent (first attempts).
    pub requests: u64,
    /// Retries sent.
    pub retries: u64,
    /// Rejected candidate frames.
    pub bad_frames: u64,
    /// Stale or unexpected verified frames.
    pub stale: u64,
}

/// Why a request got no usable reply.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// No matching reply after every attempt.
    #[error("{command}: no valid reply after {attempts} attempts ({timeout_ms} ms each); the line showed {seen}")]
    NoReply {
        /// Request name.
        command: &'static str,
        /// Attempts made.
        attempts: u32,
        /// Timeout per attempt, ms.
        timeout_ms: u64,
        /// What was seen.
        seen: LineSeen,
    },
    /// A replayed capture does not match what the host did.
    #[error("{0}")]
    Replay(String),
    /// The transport failed.
    #[error("{command}: the port failed: {source}")]
    Io {
        /// Request name.
        command: &'static str,
        /// The error.
        source: std::io::Error,
    },
}

fn io_err(command: &'static str, source: std::io::Error) -> LinkError {
    if source.kind() == std::io::ErrorKind::InvalidData {
        LinkError::Replay(source.to_string())
    } else {
        LinkError::Io { command, source }
    }
}

/// Request/response over a transport.
pub struct Link {
    t: Box<dyn Transport>,
    address: u8,
    seq: u8,
    decoder: Decoder,
    /// Counters.
    pub stats: LinkStats,
}

impl Link {
    /// A link to the unit at `address`.
    pub fn new(t: Box<dyn Transport>, address: u8) -> Link {
        Link { t, address, seq: 0, decoder: Decoder::new(), stats: LinkStats::default() }
    }

    /// The transport.
    pub fn transport(&mut self) -> &mut dyn Transport {
        self.t.as_mut()
    }

    /// Let device time pass with the line quiet.
    pub fn idle(&mut self, d: Duration) {
        self.t.idle(d)
    }

    /// Send `msg` and return the unit's reply (its reply type or a NAK).
    pub fn request(&mut self, msg: &Message) -> Result<Message, LinkError> {
        let t = msg.msg_type();
        let pol = policy_for(t);
        self.seq = self.seq.wrapping_add(1);
        let seq = self.seq;
        let mut frame = [0u8; MAX_WIRE];
        let n = encode_message(self.address, seq, msg, &mut frame).expect("requests fit a frame");
        let want = t as u8 | 0x80;
        let mut seen = LineSeen::default();
        self.stats.requests += 1;
        let command = t.name();
        tracing::trace!(command, seq, "request");
        for attempt in 0..=pol.retries {
            if attempt > 0 {
                self.stats.retries += 1;
                tracing::debug!(command, attempt, "retry");
            }
            self.t.turnaround();
            self.t.send(&frame[..n]).map_err(|source| io_err(command, source))?;
            let mut buf = [0u8; 512];
            // The deadline is on the transport's own clock (wall time on a real
            // line, device time on the virtual one), so a stream of garbage cannot
            // hold the link forever.
            let deadline = self.t.clock() + pol.timeout;
            loop {
                let now = self.t.clock();
                if now >= deadline {
                    break;
                }
                let slice = (deadline - now).min(Duration::from_millis(10));
                let got = self.t.recv(&mut buf, slice).map_err(|source| io_err(command, source))?;
                if got == 0 {
                    continue;
                }
                seen.bytes += got as u64;
                for &b in &buf[..got] {
                    match self.decoder.push(b) {
                        None => {}
                        Some(Err(e)) => {
                            seen.bad_frames += 1;
                            self.stats.bad_frames += 1;
                            tracing::trace!(command, error = %e, "rejected frame");
                        }
                        Some(Ok(f)) => {
                            let h = f.header;
                            let matches = h.seq == seq
                                && h.address == self.address
                                && (h.msg_type == want || h.msg_type == MsgType::Nak as u8);
                            let decoded = if matches { Message::from_frame(&f).ok() } else { None };
                            match decoded {
                                Some(m @ Message::Nak { request_type, .. })
                                    if request_type == t as u8 =>
                                {
                                    return Ok(m)
                                }
                                Some(Message::Nak { .. }) | None => {
                                    seen.stale += 1;
                                    self.stats.stale += 1;
                                }
                                Some(m) => return Ok(m),
                            }
                        }
                    }
                }
            }
        }
        Err(LinkError::NoReply {
            command,
            attempts: pol.retries + 1,
            timeout_ms: pol.timeout.as_millis() as u64,
            seen,
        })
    }
}
