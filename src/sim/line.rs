//! Line faults between host and unit: bit errors, dropped and inserted bytes, late
//! and lost replies. Each draws from its own seeded generator, so a scenario's
//! faults are the same run after run.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::borrow::Cow;

use super::Scenario;

/// What becomes of one frame on the line.
pub struct LineFaults {
    rng: ChaCha8Rng,
    ber: f64,
    drop: f64,
    insert: f64,
    late: f64,
    late_us: u64,
    lose: f64,
}

/// The fate of a reply.
pub enum Fate {
    /// Delivered after the extra delay, µs, as these (possibly damaged) bytes.
    Deliver(u64, Vec<u8>),
    /// Lost entirely.
    Lost,
}

impl LineFaults {
    /// The faults of a scenario (the generator is seeded from the scenario's seed).
    pub fn new(sc: &Scenario) -> LineFaults {
        LineFaults {
            rng: ChaCha8Rng::seed_from_u64(sc.seed ^ 0x4C49_4E45),
            ber: sc.ber,
            drop: sc.drop,
            insert: sc.insert,
            late: sc.late,
            late_us: (sc.late_ms * 1000.0) as u64,
            lose: sc.lose,
        }
    }

    /// Damage bytes in transit: bit flips, drops, insertions.
    pub fn damage<'a>(&mut self, bytes: &'a [u8]) -> Cow<'a, [u8]> {
        if self.clean() {
            return Cow::Borrowed(bytes);
        }
        let mut out = Vec::with_capacity(bytes.len() + 4);
        for &b in bytes {
            if self.drop > 0.0 && self.rng.gen_bool(self.drop) {
                continue;
            }
            let mut b = b;
            if self.ber > 0.0 {
                for bit in 0..8 {
                    if self.rng.gen_bool(self.ber) {
                        b ^= 1 << bit;
                    }
                }
            }
            out.push(b);
            if self.insert > 0.0 && self.rng.gen_bool(self.insert) {
                out.push(self.rng.gen());
            }
        }
        Cow::Owned(out)
    }

    /// No fault at all: every frame arrives whole and on time.
    pub fn is_none(&self) -> bool {
        self.clean() && self.late == 0.0 && self.lose == 0.0
    }

    /// No bit flips, drops or insertions: bytes pass as they are.
    fn clean(&self) -> bool {
        self.ber == 0.0 && self.drop == 0.0 && self.insert == 0.0
    }

    /// What happens to a reply frame.
    pub fn reply(&mut self, bytes: Vec<u8>) -> Fate {
        if self.lose > 0.0 && self.rng.gen_bool(self.lose) {
            return Fate::Lost;
        }
        let delay = if self.late > 0.0 && self.rng.gen_bool(self.late) { self.late_us } else { 0 };
        if self.clean() {
            return Fate::Deliver(delay, bytes);
        }
        let damaged = self.damage(&bytes).into_owned();
        Fate::Deliver(delay, damaged)
    }
}

/// Time a number of bytes takes on the line at `baud` (8N1: 10 bits a byte), µs.
pub fn line_time_us(bytes: usize, baud: u32) -> u64 {
    (bytes as u64 * 10 * 1_000_000).div_ceil(baud as u64)
}

/// Reply frames in buffers that are used again: the unit appends its replies
/// ([`Frames::push`]), the line takes them, and a frame's buffer comes back
/// ([`Frames::recycle`]) once its bytes are delivered.
#[derive(Default)]
pub struct Frames {
    ready: Vec<Vec<u8>>,
    spare: Vec<Vec<u8>>,
}

impl Frames {
    /// Append a copy of `frame`.
    pub fn push(&mut self, frame: &[u8]) {
        let mut v = self.spare.pop().unwrap_or_default();
        v.clear();
        v.extend_from_slice(frame);
        self.ready.push(v);
    }

    /// The frames pushed since the last take, in order.
    pub fn take(&mut self) -> std::vec::Drain<'_, Vec<u8>> {
        self.ready.drain(..)
    }

    /// A spent frame's buffer, for a later frame.
    pub fn recycle(&mut self, v: Vec<u8>) {
        if self.spare.len() < 8 {
            self.spare.push(v);
        }
    }
}

/// The unit's replies in flight: each due at the device time it would finish on
/// the wire (request handled, reply serialised, any late delay of the line), in
/// order. The in-process transport and the standalone server both schedule with it.
#[derive(Debug, Default)]
pub struct ReplyQueue {
    q: std::collections::VecDeque<(u64, Vec<u8>)>,
}

impl ReplyQueue {
    /// Hand the unit's `replies` to a request received at `now_us` through the line,
    /// which may lose, damage or delay each.
    /// `busy_us` is the unit's own extra time before it answers (a self-test).
    pub fn schedule(
        &mut self,
        now_us: u64,
        replies: impl IntoIterator<Item = Vec<u8>>,
        busy_us: u64,
        line: &mut LineFaults,
        baud: u32,
    ) {
        for reply in replies {
            if let Fate::Deliver(extra, b) = line.reply(reply) {
                let at = now_us
                    + busy_us
                    + super::unit::PROCESSING_US
                    + line_time_us(b.len(), baud)
                    + extra;
                let pos = self.q.iter().position(|(t, _)| *t > at).unwrap_or(self.q.len());
                self.q.insert(pos, (at, b));
            }
        }
    }

    /// When the next reply is due, device µs.
    pub fn next_due(&self) -> Option<u64> {
        self.q.front().map(|(t, _)| *t)
    }

    /// The next reply if it is due by `now_us`.
    pub fn pop_due(&mut self, now_us: u64) -> Option<Vec<u8>> {
        match self.q.front() {
            Some((t, _)) if *t <= now_us => self.q.pop_front().map(|(_, b)| b),
            _ => None,
        }
    }

    /// The next reply, due or not.
    pub fn pop(&mut self) -> Option<Vec<u8>> {
        self.q.pop_front().map(|(_, b)| b)
    }
}
