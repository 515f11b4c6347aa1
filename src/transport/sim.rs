//! The simulated unit in process, behind the same [`Transport`] trait as a serial
//! port: request bytes go through the line-fault model into the unit's firmware,
//! reply bytes come back after the line time, processing time and any injected
//! delay. On the virtual clock, device time advances only as the host sends, waits
//! for a reply or idles, so a whole measurement takes milliseconds of wall time.

use std::io;
use std::time::{Duration, Instant};

use super::Transport;
use crate::sim::line::{line_time_us, LineFaults};
use crate::sim::line::{Frames, ReplyQueue};
use crate::sim::{Scenario, SimUnit};

enum Clock {
    Virtual,
    Scaled { start: Instant, speed: f64 },
}

/// The in-process simulated unit.
pub struct SimTransport {
    unit: SimUnit,
    line: LineFaults,
    clock: Clock,
    now_us: u64,
    queue: ReplyQueue,
    /// The reply being delivered, and how much of it has been.
    pending: Vec<u8>,
    delivered: usize,
    frames: Frames,
    baud: u32,
    spec: String,
    /// Requests are handed over as messages ([`SimTransport::carrying_messages`]).
    messages: bool,
}

impl SimTransport {
    /// A unit for `sc`; `host_lat_deg` is its latitude unless the scenario names one.
    pub fn new(sc: &Scenario, host_lat_deg: f64) -> SimTransport {
        let clock = if sc.speed > 0.0 {
            Clock::Scaled { start: Instant::now(), speed: sc.speed }
        } else {
            Clock::Virtual
        };
        let unit = SimUnit::new(sc, host_lat_deg);
        let spec = crate::sim::describe(sc, unit.lat_deg());
        SimTransport {
            unit,
            line: LineFaults::new(sc),
            clock,
            now_us: 0,
            queue: ReplyQueue::default(),
            pending: Vec::new(),
            delivered: 0,
            frames: Frames::default(),
            baud: sc.baud,
            spec,
            messages: false,
        }
    }

    /// Requests and replies pass as messages, not bytes, where that gives the same
    /// device time and the same replies: on the virtual clock, with no line fault
    /// in the scenario. The unit is the same; only the frames, COBS and CRC-32C
    /// are left out (the Monte Carlo benchmark's many runs). Elsewhere it carries
    /// bytes as before.
    pub fn carrying_messages(mut self) -> SimTransport {
        self.messages = matches!(self.clock, Clock::Virtual) && self.line.is_none();
        self
    }

    /// The unit (for tests: its truth and counters).
    pub fn unit(&self) -> &SimUnit {
        &self.unit
    }

    fn now(&self) -> u64 {
        match self.clock {
            Clock::Virtual => self.now_us,
            Clock::Scaled { start, speed } => (start.elapsed().as_secs_f64() * speed * 1e6) as u64,
        }
    }

    fn deliver_due(&mut self, now: u64, buf: &mut [u8]) -> usize {
        while let Some(b) = self.queue.pop_due(now) {
            if self.delivered == self.pending.len() {
                // The usual case: nothing left of the last reply, so this one's
                // buffer becomes the pending bytes as it is.
                let spent = std::mem::replace(&mut self.pending, b);
                self.frames.recycle(spent);
                self.delivered = 0;
            } else {
                self.pending.drain(..self.delivered);
                self.delivered = 0;
                self.pending.extend_from_slice(&b);
                self.frames.recycle(b);
            }
        }
        let rest = &self.pending[self.delivered..];
        let n = buf.len().min(rest.len());
        buf[..n].copy_from_slice(&rest[..n]);
        self.delivered += n;
        n
    }

    /// Bytes of a reply still to be delivered.
    fn undelivered(&self) -> bool {
        self.delivered < self.pending.len()
    }
}

impl Transport for SimTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        if let Clock::Virtual = self.clock {
            self.now_us += line_time_us(bytes.len(), self.baud);
        }
        let now = self.now();
        self.unit.advance_to(now);
        let damaged = self.line.damage(bytes);
        self.unit.receive_into(&damaged, &mut self.frames);
        let busy = self.unit.take_reply_delay_us();
        self.queue.schedule(now, self.frames.take(), busy, &mut self.line, self.baud);
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        if self.undelivered() {
            return Ok(self.deliver_due(self.now(), buf));
        }
        match self.clock {
            Clock::Virtual => {
                // Rounded up: a wait of less than a µs still moves the clock.
                let deadline = self.now_us + (timeout.as_nanos().div_ceil(1000) as u64).max(1);
                match self.queue.next_due() {
                    Some(t) if t <= deadline => {
                        self.now_us = self.now_us.max(t);
                    }
                    _ => self.now_us = deadline,
                }
                self.unit.advance_to(self.now_us);
                Ok(self.deliver_due(self.now_us, buf))
            }
            Clock::Scaled { .. } => {
                let wall_deadline = Instant::now() + timeout;
                loop {
                    let now = self.now();
                    self.unit.advance_to(now);
                    let n = self.deliver_due(now, buf);
                    if n > 0 || Instant::now() >= wall_deadline {
                        return Ok(n);
                    }
                    std::thread::sleep(Duration::from_micros(500));
                }
            }
        }
    }

    fn idle(&mut self, d: Duration) {
        match self.clock {
            Clock::Virtual => {
                self.now_us += d.as_micros() as u64;
                self.unit.advance_to(self.now_us);
            }
            Clock::Scaled { speed, .. } => std::thread::sleep(d.div_f64(speed)),
        }
    }

    fn clock(&self) -> Duration {
        Duration::from_micros(self.now())
    }

    fn baud(&self) -> u32 {
        self.baud
    }

    fn carries_messages(&self) -> bool {
        self.messages
    }

    fn exchange(
        &mut self,
        address: u8,
        msg: &gyrocompass_protocol::Message,
        request_wire: usize,
        timeout: Duration,
    ) -> io::Result<Option<gyrocompass_protocol::Message>> {
        if !self.messages || self.undelivered() || self.queue.next_due().is_some() {
            return Err(io::Error::other("the in-process exchange has bytes in flight"));
        }
        // As `send`: the request's frame on the line, then the unit handles it.
        self.now_us += line_time_us(request_wire, self.baud);
        self.unit.advance_to(self.now_us);
        // As the link's reads: a reply due by the deadline moves the clock to when
        // it is due; none moves it to the deadline (whole µs, rounded up).
        let deadline = self.now_us + timeout.as_nanos().div_ceil(1000) as u64;
        let Some(reply) = self.unit.receive_message(address, msg) else {
            self.now_us = deadline;
            self.unit.advance_to(deadline);
            return Ok(None);
        };
        let at = self.now_us
            + self.unit.take_reply_delay_us()
            + crate::sim::unit::PROCESSING_US
            + line_time_us(reply.wire_len(), self.baud);
        if at > deadline {
            // Bytes would time out and ask again, and the unit would answer from its
            // retry cache; no scenario without line faults comes near this.
            return Err(io::Error::other(
                "the in-process exchange's reply would come after its timeout",
            ));
        }
        self.now_us = at;
        self.unit.advance_to(at);
        Ok(Some(reply))
    }

    fn describe(&self) -> String {
        format!("simulated unit in process ({})", self.spec)
    }

    fn simulated(&self) -> Option<String> {
        Some(self.spec.clone())
    }
}
