//! The link: one request, one reply, over any [`Transport`]. Owns sequence numbers,
//! timeouts, retries with the same sequence number, rejection of late or duplicated
//! replies, and resynchronisation after garbage (the frame decoder's). It knows the
//! message catalogue only to match a reply to its request; what a reply means is the
//! device layer's business.

use std::time::Duration;

use gyrocompass_protocol::{encode_message, Decoder, Message, MsgType, MAX_WIRE};

use crate::transport::Transport;

/// Timeout and retries of one request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Policy {
    /// How long to wait for the reply, per attempt.
    pub timeout: Duration,
    /// Attempts after the first while the line stays silent (no unit, wrong port).
    pub retries: u32,
    /// Attempts after the first in all while the line shows damaged frames (a
    /// noisy line, where the unit is plainly there and answering).
    pub noisy_retries: u32,
}

/// Wire bytes of the longest reply to `msg` (frame overhead, COBS and delimiters
/// included): what a timeout must allow for.
fn longest_reply_wire(msg: &Message) -> usize {
    use gyrocompass_protocol::{LONGEST_FIXED_REPLY, SAMPLE_RECORD_LEN};
    let payload = match msg {
        Message::ReadSamples { max_count, .. } => 1 + SAMPLE_RECORD_LEN * *max_count as usize,
        _ => LONGEST_FIXED_REPLY,
    };
    gyrocompass_protocol::frame::frame_wire_len(payload)
}

/// The policy of `docs/protocol.md` §4.5 for `msg` (its frame `request_wire` bytes
/// long) on a line of `baud`, for a unit whose clock runs at `rate` × wall time: the
/// unit's processing allowance (5 ms of its clock) is stretched for a unit slower
/// than wall time, and the wire time of both frames is added at the line's rate.
pub fn policy_for(msg: &Message, request_wire: usize, baud: u32, rate: f64) -> Policy {
    let slow = if rate.is_finite() && rate > 0.0 && rate < 1.0 { 1.0 / rate } else { 1.0 };
    // A unit's allowance on its own clock, in the host's (unchanged at the usual
    // rate, without a round trip through f64).
    let unit_ms = |n: u64| {
        let d = Duration::from_millis(n);
        if slow == 1.0 {
            d
        } else {
            d.mul_f64(slow)
        }
    };
    let ms = Duration::from_millis;
    // Whole µs, rounded up.
    let wire = |bytes: usize| {
        Duration::from_micros((bytes as u64 * 10 * 1_000_000).div_ceil(baud.max(1) as u64))
    };
    let req = request_wire;
    match msg {
        // 5 ms processing + both frames on the wire + 10 ms margin: a lost reply costs
        // little, so a noisy line is retried quickly.
        Message::ReadSamples { .. } => Policy {
            timeout: unit_ms(5) + wire(req + longest_reply_wire(msg)) + ms(10),
            retries: 20,
            noisy_retries: 40,
        },
        // 500 ms of the unit's clock for the test itself.
        Message::SelfTest => Policy {
            timeout: unit_ms(1000) + wire(req + longest_reply_wire(msg)),
            retries: 1,
            noisy_retries: 5,
        },
        _ => Policy {
            timeout: unit_ms(50).max(ms(15) + wire(req + longest_reply_wire(msg))),
            retries: 5,
            noisy_retries: 20,
        },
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

/// Whether `m` answers a request of type `t`: its reply type, or a NAK of it.
fn answers(m: &Message, t: MsgType) -> bool {
    match m {
        Message::Nak { request_type, .. } => *request_type == t as u8,
        m => m.msg_type() as u8 == t as u8 | 0x80,
    }
}

/// Quiet time after a damaged frame before the request is sent again: the rest of
/// a reply broken in two by a corrupted byte has arrived by then, so a retry never
/// talks over the unit on the half-duplex bus.
const QUIET_AFTER_DAMAGE: Duration = Duration::from_millis(2);

/// Requests after the last damaged frame during which the line still counts as
/// noisy.
const NOISY_MEMORY: u64 = 200;

/// Request/response over a transport.
pub struct Link {
    t: Box<dyn Transport>,
    address: u8,
    seq: u8,
    decoder: Decoder,
    /// What the transport gave at one read (kept, not cleared for every request).
    rx: [u8; 512],
    baud: u32,
    rate: f64,
    /// Requests since the last damaged frame was seen (`u64::MAX`: never).
    since_damage: u64,
    /// The transport takes messages whole ([`Transport::carries_messages`]).
    messages: bool,
    /// Counters.
    pub stats: LinkStats,
}

impl Link {
    /// A link to the unit at `address`.
    pub fn new(t: Box<dyn Transport>, address: u8) -> Link {
        let baud = t.baud();
        let messages = t.carries_messages();
        Link {
            t,
            address,
            seq: 0,
            decoder: Decoder::new(),
            rx: [0; 512],
            baud,
            rate: 1.0,
            since_damage: u64::MAX,
            messages,
            stats: LinkStats::default(),
        }
    }

    /// The unit's clock runs at `rate` × the transport's clock (measured by the
    /// device layer from the uptimes in replies): timeouts allow for a slow unit,
    /// and quiet waits on a real line are timed by it.
    pub fn set_unit_rate(&mut self, rate: f64) {
        if rate.is_finite() && rate > 0.0 {
            self.rate = rate;
            self.t.set_unit_rate(rate);
        }
    }

    /// The transport.
    pub fn transport(&mut self) -> &mut dyn Transport {
        self.t.as_mut()
    }

    /// The transport's clock (wall time on a real line, device time on the
    /// virtual one).
    pub fn clock(&self) -> Duration {
        self.t.clock()
    }

    /// Let device time pass with the line quiet.
    pub fn idle(&mut self, d: Duration) {
        self.t.idle(d)
    }

    /// Send `msg` and return the unit's reply (its reply type or a NAK).
    pub fn request(&mut self, msg: &Message) -> Result<Message, LinkError> {
        self.request_limited(msg, None)
    }

    /// [`Link::request`], giving up after `noisy_retries` retries on a noisy line
    /// (fewer than the policy's), so the caller can ask for less: a shorter reply is
    /// likelier to cross a noisy line whole.
    pub fn request_limited(
        &mut self,
        msg: &Message,
        noisy_retries: Option<u32>,
    ) -> Result<Message, LinkError> {
        let t = msg.msg_type();
        self.seq = self.seq.wrapping_add(1);
        let seq = self.seq;
        let mut frame = [0u8; MAX_WIRE];
        let n = encode_message(self.address, seq, msg, &mut frame).expect("requests fit a frame");
        let mut pol = policy_for(msg, n, self.baud, self.rate);
        if let Some(k) = noisy_retries {
            pol.noisy_retries = pol.noisy_retries.min(k);
        }
        let mut seen = LineSeen::default();
        self.stats.requests += 1;
        self.since_damage = self.since_damage.saturating_add(1);
        let command = t.name();
        tracing::trace!(command, seq, "request");
        let mut attempt = 0u32;
        loop {
            if attempt > 0 {
                self.stats.retries += 1;
                tracing::debug!(command, attempt, "retry");
            }
            self.t.turnaround();
            if self.messages {
                // The same request, reply and device time, without the bytes.
                // (The exchange's line is clean: never noisy, so `retries` is the limit.)
                match self.t.exchange(self.address, msg, n, pol.timeout) {
                    Ok(Some(m)) if answers(&m, t) => return Ok(m),
                    Ok(Some(_)) => {
                        seen.stale += 1;
                        self.stats.stale += 1;
                    }
                    Ok(None) => {}
                    Err(source) => return Err(io_err(command, source)),
                }
                attempt += 1;
                if attempt > pol.retries {
                    break;
                }
                continue;
            }
            if let Some(m) = self.attempt(&frame[..n], seq, t, pol.timeout, &mut seen)? {
                return Ok(m);
            }
            attempt += 1;
            // A line that damaged frames lately is noisy: a silent attempt there is
            // a request the unit never understood, not a missing unit.
            let noisy = seen.bad_frames > 0 || self.since_damage < NOISY_MEMORY;
            let limit = if noisy { pol.noisy_retries } else { pol.retries };
            if attempt > limit {
                break;
            }
        }
        Err(LinkError::NoReply {
            command,
            attempts: attempt,
            timeout_ms: pol.timeout.as_millis() as u64,
            seen,
        })
    }

    /// One attempt on the bytes: send the frame, read until its reply, the
    /// deadline, or a quiet line after a damaged frame. `Ok(None)`: no reply.
    fn attempt(
        &mut self,
        frame: &[u8],
        seq: u8,
        t: MsgType,
        timeout: Duration,
        seen: &mut LineSeen,
    ) -> Result<Option<Message>, LinkError> {
        let command = t.name();
        let want = t as u8 | 0x80;
        self.t.send(frame).map_err(|source| io_err(command, source))?;
        // The deadline is on the transport's own clock (wall time on a real
        // line, device time on the virtual one), so a stream of garbage cannot
        // hold the link forever.
        let deadline = self.t.clock() + timeout;
        // A damaged frame in this attempt: the reply is spoilt, so once the line
        // is quiet the request goes again at once rather than at the timeout.
        let mut damaged = false;
        loop {
            let now = self.t.clock();
            if now >= deadline {
                break;
            }
            let wait = if damaged { QUIET_AFTER_DAMAGE } else { Duration::from_millis(10) };
            let slice = (deadline - now).min(wait);
            let got = self.t.recv(&mut self.rx, slice).map_err(|source| io_err(command, source))?;
            if got == 0 {
                if damaged {
                    break;
                }
                continue;
            }
            seen.bytes += got as u64;
            let mut rest = &self.rx[..got];
            while !rest.is_empty() {
                let (used, frame) = self.decoder.push_slice(rest);
                rest = &rest[used..];
                match frame {
                    None => {}
                    Some(Err(e)) => {
                        seen.bad_frames += 1;
                        damaged = true;
                        self.since_damage = 0;
                        self.stats.bad_frames += 1;
                        tracing::trace!(command, error = %e, "rejected frame");
                    }
                    Some(Ok(f)) => {
                        let h = f.header;
                        let matches = h.seq == seq
                            && h.address == self.address
                            && (h.msg_type == want || h.msg_type == MsgType::Nak as u8);
                        // Returned as decoded, not moved through an Option: a
                        // batch of samples is 264 bytes.
                        if matches {
                            match Message::from_frame(&f) {
                                Ok(m) if answers(&m, t) => return Ok(Some(m)),
                                _ => {}
                            }
                        }
                        seen.stale += 1;
                        self.stats.stale += 1;
                    }
                }
            }
        }
        Ok(None)
    }
}
