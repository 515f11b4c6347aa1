//! The simulated unit's firmware: frames in, the protocol's rules, replies out.

use super::*;
use crate::sim::line::Frames;

impl SimUnit {
    /// Feed bytes received from the line at the present device time; returns the
    /// reply frames to send, in order.
    pub fn receive(&mut self, bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Frames::default();
        self.receive_into(bytes, &mut out);
        out.take().collect()
    }

    /// [`SimUnit::receive`], the reply frames appended to `out` (whose buffers are
    /// used again from request to request).
    pub fn receive_into(&mut self, bytes: &[u8], out: &mut Frames) {
        if self.is_off() {
            return;
        }
        let mut rest = bytes;
        while !rest.is_empty() {
            let (used, frame) = self.decoder.push_slice(rest);
            rest = &rest[used..];
            match frame {
                None => {}
                Some(Err(_)) => {
                    self.stats.rejected += 1;
                    if self.broken("C4") {
                        let nak = Self::nak(MsgType::Status, NakReason::UnknownType, 0);
                        let mut buf = [0u8; MAX_WIRE];
                        let n = encode_message(self.sc.address, 0, &nak, &mut buf).expect("fits");
                        out.push(&buf[..n]);
                    }
                }
                Some(Ok(frame)) => {
                    if frame.header.address != self.sc.address && !self.broken("C3") {
                        self.stats.other_address += 1;
                        continue;
                    }
                    let (msg_type, seq) = (frame.header.msg_type, frame.header.seq);
                    if let Some(c) = self.cache.as_ref().filter(|_| !self.broken("C9")) {
                        if (c.msg_type, c.seq, c.request.as_slice())
                            == (msg_type, seq, frame.payload())
                        {
                            self.stats.cached += 1;
                            out.push(&c.reply);
                            continue;
                        }
                    }
                    self.stats.executed += 1;
                    self.reply_delay_us = 0;
                    let reply = self.execute(frame.header.msg_type, frame.payload());
                    let mut buf = [0u8; MAX_WIRE];
                    let seq_out = if self.broken("C2") { seq.wrapping_add(1) } else { seq };
                    let n = encode_message(self.sc.address, seq_out, &reply, &mut buf)
                        .expect("replies fit a frame");
                    // The cache's buffers are reused: no allocation per request.
                    let c = self.cache.get_or_insert_with(|| ReplyCache {
                        msg_type,
                        seq,
                        request: vec![],
                        reply: vec![],
                    });
                    (c.msg_type, c.seq) = (msg_type, seq);
                    c.request.clear();
                    c.request.extend_from_slice(frame.payload());
                    c.reply.clear();
                    c.reply.extend_from_slice(&buf[..n]);
                    out.push(&buf[..n]);
                    self.after_reply();
                }
            }
        }
    }

    /// One request handed over whole as a message, with no bytes on a line (the
    /// in-process exchange of [`crate::transport::sim::SimTransport`]): the rules of
    /// [`SimUnit::receive`] for a frame that arrived intact. `None`: the unit does
    /// not answer (it is off, or the request is for another address).
    pub fn receive_message(&mut self, address: u8, msg: &Message) -> Option<Message> {
        if self.is_off() {
            return None;
        }
        if address != self.sc.address {
            self.stats.other_address += 1;
            return None;
        }
        self.stats.executed += 1;
        self.reply_delay_us = 0;
        // Over the exchange a request goes again only after silence, when the unit
        // executed nothing: there is no reply to repeat.
        self.cache = None;
        let t = msg.msg_type();
        let reply = if t.is_request() {
            self.respond(t, msg.clone())
        } else {
            Message::Nak { request_type: t as u8, reason: NakReason::UnknownType, detail: 0 }
        };
        self.after_reply();
        Some(reply)
    }

    /// After a reply is on its way: a RESET takes effect (off for 100 ms, then boot).
    fn after_reply(&mut self) {
        if self.pending_reset {
            self.pending_reset = false;
            let t = self.t_us + 100_000;
            self.off_until_us = t;
            self.boot(t, 0);
        }
    }

    /// Device time the last executed request takes before its reply starts, beyond
    /// the usual processing time (SELF_TEST's test), µs; the transports add it.
    pub fn take_reply_delay_us(&mut self) -> u64 {
        std::mem::take(&mut self.reply_delay_us)
    }

    fn nak(req: MsgType, reason: NakReason, detail: u32) -> Message {
        Message::Nak { request_type: req as u8, reason, detail }
    }

    fn execute(&mut self, msg_type: u8, payload: &[u8]) -> Message {
        let t = match MsgType::from_code(msg_type) {
            Some(t) if t.is_request() => t,
            _ => {
                let reason =
                    if self.broken("C5") { NakReason::BadLength } else { NakReason::UnknownType };
                return Message::Nak { request_type: msg_type, reason, detail: 0 };
            }
        };
        match Message::decode(msg_type, payload) {
            Ok(m) => self.respond(t, m),
            Err(_) if self.broken("C6") => Self::nak(t, NakReason::BadLength, 0),
            Err(_) => Self::nak(t, NakReason::BadLength, payload.len() as u32),
        }
    }

    /// The reply to a request of type `t`, decoded.
    fn respond(&mut self, t: MsgType, msg: Message) -> Message {
        let wrong = |s: DeviceState| Self::nak(t, NakReason::WrongState, s as u32);
        match msg {
            Message::Identify => {
                let mut model = [0u8; 12];
                model[..9].copy_from_slice(b"9A184-SIM");
                Message::IdentifyReply {
                    protocol_version: gyrocompass_protocol::PROTOCOL_VERSION
                        + self.broken("C1") as u8,
                    model,
                    serial: self.k.serial,
                    firmware: [1, 0, 0],
                    pulse_weight_narcsec: PULSE_WEIGHT_NARCSEC,
                    accel_lsb_ng: ACCEL_LSB_NG,
                    encoder_counts_per_rev: ENCODER_COUNTS,
                    sample_period_us: SAMPLE_PERIOD_US as u32,
                    ring_capacity: RING_CAPACITY as u32,
                    positions: POSITIONS,
                }
            }
            Message::Status => Message::StatusReply {
                state: self.state,
                position: self.position.unwrap_or(0xFF),
                target: self.target,
                run_id: self.run.map(|r| r.0).unwrap_or(0),
                encoder_counts: self.encoder_counts(),
                gyro_temp_cdeg: 2150,
                board_temp_cdeg: 3020,
                supply_mv: 27_000,
                faults: Faults(self.faults),
                boot_id: self.boot_id,
                oldest_index: self.ring.front().map(|s| s.index).unwrap_or(self.next_index),
                next_index: self.next_index,
                uptime_us: self.t_us - self.boot_start_us.min(self.t_us),
            },
            Message::Rotate { position } => self.rotate(t, position),
            Message::StartRun { run_id } => self.start_run(t, run_id),
            Message::StopRun { run_id } => match self.run {
                Some((id, first)) if id == run_id => {
                    self.run = None;
                    self.last_run = Some((id, first, self.next_index));
                    if self.state == DeviceState::Accumulating {
                        self.state = DeviceState::Idle;
                    }
                    if self.broken("F1") {
                        self.faults &= !Faults::OVERRUN;
                    }
                    Message::StopRunAck { run_id, first_index: first, end_index: self.next_index }
                }
                Some((id, _)) => Self::nak(t, NakReason::Mismatch, id as u32),
                None => match self.last_run {
                    Some((id, first, end)) if id == run_id => {
                        Message::StopRunAck { run_id, first_index: first, end_index: end }
                    }
                    Some((id, ..)) if self.broken("C15") => {
                        Self::nak(t, NakReason::Mismatch, id as u32)
                    }
                    _ => Self::nak(t, NakReason::Mismatch, 0),
                },
            },
            Message::ReadSamples { from_index, max_count } => {
                self.read_samples(t, from_index, max_count)
            }
            Message::Reset { boot_id } => {
                if boot_id != self.boot_id {
                    return Self::nak(t, NakReason::Mismatch, self.boot_id as u32);
                }
                self.pending_reset = true;
                Message::ResetAck { boot_id }
            }
            // The test takes SELF_TEST_US of device time, and the reply comes when
            // it is done. In Fault too: that is when a crew needs it most. The
            // latched faults stay until RESET; the reply names what fails now.
            Message::SelfTest => match self.state {
                DeviceState::Idle | DeviceState::Fault => {
                    self.reply_delay_us = if self.broken("C17") { 0 } else { SELF_TEST_US };
                    let latched = Faults::CLUTCH | Faults::ENCODER | Faults::GYRO;
                    Message::SelfTestReply {
                        failed: Faults(self.faults & latched),
                        duration_ms: (SELF_TEST_US / 1000) as u16,
                    }
                }
                s => wrong(s),
            },
            Message::Ping { token } => {
                let now = self.t_us - self.boot_start_us.min(self.t_us);
                let uptime_us = if self.broken("C10") { now.saturating_sub(20_000) } else { now };
                Message::Pong { token, uptime_us }
            }
            _ => Self::nak(t, NakReason::UnknownType, 0),
        }
    }
    /// ROTATE: refused where the state does not allow it; a turn by the shorter way
    /// (a reversal clockwise), locked after its steps.
    fn rotate(&mut self, t: MsgType, position: u8) -> Message {
        let wrong = |s: DeviceState| Self::nak(t, NakReason::WrongState, s as u32);

        if self.broken("C7") && self.state == DeviceState::Accumulating {
            return wrong(self.state);
        }
        if position >= POSITIONS {
            let detail = if self.broken("C8") { 0 } else { position as u32 };
            return Self::nak(t, NakReason::OutOfRange, detail);
        }
        match self.state {
            DeviceState::Fault => return Self::nak(t, NakReason::Faulted, self.faults as u32),
            DeviceState::Rotating if self.target == position => {
                let lock = self.motion.as_ref().map(|m| m.lock_end_us).unwrap_or(self.t_us);
                return Message::RotateAck {
                    target: position,
                    eta_ms: ((lock - self.t_us) / 1000) as u16,
                    lock_at_us: lock - self.boot_start_us,
                };
            }
            DeviceState::Idle => {}
            s => return wrong(s),
        }
        if self.position == Some(position) {
            return Message::RotateAck {
                target: position,
                eta_ms: self.broken("C11") as u16,
                lock_at_us: self.t_us - self.boot_start_us,
            };
        }
        let from = self.position.unwrap_or(0);
        let steps = steps_between(from, position) as u64;
        let to_rad =
            (position as f64 * STEP_DEG).to_radians() + self.k.index_err_rad[position as usize];
        // The shorter way; a reversal (8 steps) turns clockwise.
        let fwd = (position as i16 - from as i16).rem_euclid(POSITIONS as i16) as u8;
        let mut to_unwrapped = to_rad;
        let tau = std::f64::consts::TAU;
        while to_unwrapped < self.platform_rad - 1e-9 && fwd <= POSITIONS / 2 {
            to_unwrapped += tau;
        }
        while to_unwrapped > self.platform_rad + 1e-9 && fwd > POSITIONS / 2 {
            to_unwrapped -= tau;
        }
        let start = self.t_us;
        // (Broken: the clutch locks 50 ms after the time the ACK gives.)
        let late = if self.broken("C12") { 50_000 } else { 0 };
        let move_end = start + steps * STEP_US + late;
        self.motion = Some(Motion {
            from_rad: self.platform_rad,
            to_rad: to_unwrapped,
            start_us: start,
            move_end_us: move_end,
            lock_end_us: move_end + LOCK_US,
            target: position,
        });
        self.state = DeviceState::Rotating;
        self.position = None;
        self.target = position;
        Message::RotateAck {
            target: position,
            eta_ms: ((move_end - late + LOCK_US - start) / 1000) as u16,
            lock_at_us: move_end - late + LOCK_US - self.boot_start_us,
        }
    }

    /// START_RUN: a new run from Idle; the same run again is acknowledged as it was.
    fn start_run(&mut self, t: MsgType, run_id: u16) -> Message {
        let wrong = |s: DeviceState| Self::nak(t, NakReason::WrongState, s as u32);

        if run_id == 0 {
            return Self::nak(t, NakReason::OutOfRange, 0);
        }
        if let Some((id, first)) = self.run {
            if id == run_id && !self.broken("C14") {
                return Message::StartRunAck { run_id, first_index: first };
            }
            return wrong(self.state);
        }
        match self.state {
            DeviceState::Idle => {}
            DeviceState::Fault => return Self::nak(t, NakReason::Faulted, self.faults as u32),
            s => return wrong(s),
        }
        self.run = Some((run_id, self.next_index));
        self.state = DeviceState::Accumulating;
        // `overrun` is about the run it happened in: a new run clears it.
        self.faults &= !Faults::OVERRUN;
        Message::StartRunAck { run_id, first_index: self.next_index }
    }

    /// READ_SAMPLES: up to `max_count` from `from_index`, if the ring still holds it.
    fn read_samples(&mut self, t: MsgType, from_index: u32, max_count: u8) -> Message {
        if max_count == 0 || max_count as usize > MAX_SAMPLES_PER_REPLY {
            return Self::nak(t, NakReason::OutOfRange, max_count as u32);
        }
        let oldest = self.ring.front().map(|s| s.index).unwrap_or(self.next_index);
        if from_index < oldest {
            return Self::nak(t, NakReason::Overwritten, oldest);
        }
        let start = (from_index - oldest) as usize;
        let mut v = [Sample::default(); MAX_SAMPLES_PER_REPLY];
        let mut n = 0;
        let most = if self.broken("C16") { MAX_SAMPLES_PER_REPLY } else { max_count as usize };
        for s in self.ring.range(start.min(self.ring.len())..).take(most) {
            v[n] = *s;
            n += 1;
        }
        if let Some(last) = v[..n].last() {
            self.served_to = self.served_to.max(last.index + 1);
        }
        Message::Samples(SampleBatch::from_slice(&v[..n]).expect("at most 8"))
    }
}
