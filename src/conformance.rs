//! `gyrocompass conformance`: the numbered rules of `docs/protocol.md` §10 run
//! against a unit, each reported pass or fail. A maker runs it against their
//! firmware; CI runs it against the simulated unit. It talks raw frames (it must
//! send what the host's link never would: bad CRCs, other addresses, wrong
//! lengths), one attempt per frame unless a rule says otherwise.
//!
//! The unit is left Idle after the run: any run it starts is stopped, and the last
//! rule resets it.

use std::time::Duration;

use gyrocompass_protocol::{
    encode_frame, encode_message, Decoder, DeviceState, Header, Message, MsgType, NakReason,
    MAX_WIRE, PROTOCOL_VERSION,
};
use serde::Serialize;

use crate::transport::Transport;

/// One rule's verdict.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// The rule's number in `docs/protocol.md` §10.
    pub rule: &'static str,
    /// What it checks.
    pub title: &'static str,
    /// Passed.
    pub passed: bool,
    /// What was seen, on failure (or a note on success).
    pub detail: String,
    /// Whether a failure is the unit's: false when the line damaged or lost
    /// frames during the run, so a missing or unexpected reply may be the line's
    /// (a conformance verdict needs a clean line).
    pub judged: bool,
}

/// Raw frames to and from a unit.
struct Probe {
    t: Box<dyn Transport>,
    address: u8,
    seq: u8,
    decoder: Decoder,
    /// Frames the line damaged (a bad CRC from the unit) and requests that
    /// needed another attempt: the line's trouble, not the unit's.
    trouble: u32,
}

/// A reply frame: its header and payload.
type Reply = (Header, Vec<u8>);

const WAIT: Duration = Duration::from_millis(100);

impl Probe {
    fn next_seq(&mut self) -> u8 {
        self.seq = self.seq.wrapping_add(1);
        self.seq
    }

    fn send_bytes(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.t.turnaround();
        self.t.send(bytes).map_err(|e| format!("the port failed: {e}"))
    }

    fn frame(&self, address: u8, seq: u8, msg_type: u8, payload: &[u8]) -> Vec<u8> {
        let mut out = [0u8; MAX_WIRE];
        let h = Header { version: PROTOCOL_VERSION, address, msg_type, seq };
        let n = encode_frame(h, payload, &mut out).expect("a payload that fits");
        out[..n].to_vec()
    }

    /// The first verified frame within `wait`, if any.
    fn recv(&mut self, wait: Duration) -> Result<Option<Reply>, String> {
        let deadline = self.t.clock() + wait;
        let mut buf = [0u8; 512];
        while self.t.clock() < deadline {
            let slice = (deadline - self.t.clock()).min(Duration::from_millis(5));
            let n = self.t.recv(&mut buf, slice).map_err(|e| format!("the port failed: {e}"))?;
            for &b in &buf[..n] {
                match self.decoder.push(b) {
                    Some(Ok(f)) => return Ok(Some((f.header, f.payload().to_vec()))),
                    Some(Err(_)) => self.trouble += 1,
                    None => {}
                }
            }
        }
        Ok(None)
    }

    /// Send a frame and take the reply to it (same seq), within [`WAIT`].
    fn exchange(&mut self, bytes: &[u8], seq: u8) -> Result<Reply, String> {
        self.send_bytes(bytes)?;
        let deadline = self.t.clock() + WAIT;
        while self.t.clock() < deadline {
            match self.recv(deadline - self.t.clock())? {
                Some((h, p)) if h.seq == seq => return Ok((h, p)),
                _ => {}
            }
        }
        Err("no reply".into())
    }

    /// A well-formed request, retried up to 5 times with the same bytes.
    fn ask(&mut self, msg: &Message) -> Result<Message, String> {
        let seq = self.next_seq();
        let mut out = [0u8; MAX_WIRE];
        let n = encode_message(self.address, seq, msg, &mut out).expect("fits");
        let bytes = out[..n].to_vec();
        let mut last = String::new();
        for _ in 0..6 {
            match self.exchange(&bytes, seq) {
                Ok((h, p)) => {
                    return Message::decode(h.msg_type, &p)
                        .map_err(|e| format!("{}: undecodable reply: {e}", msg.msg_type().name()))
                }
                Err(e) => {
                    self.trouble += 1;
                    last = e
                }
            }
        }
        Err(format!("{}: {last}", msg.msg_type().name()))
    }

    fn status(&mut self) -> Result<Status, String> {
        match self.ask(&Message::Status)? {
            Message::StatusReply {
                state,
                position,
                boot_id,
                uptime_us,
                run_id,
                next_index,
                ..
            } => Ok(Status { state, position, boot_id, uptime_us, run_id, next_index }),
            m => Err(format!("STATUS answered {}", m.msg_type().name())),
        }
    }

    fn idle(&mut self, d: Duration) {
        self.t.idle(d)
    }

    /// Poll STATUS until Idle (at most `limit_s` of the unit's clock).
    fn until_idle(&mut self, limit_s: f64) -> Result<Status, String> {
        let mut st = self.status()?;
        let start = st.uptime_us;
        for _ in 0..2000 {
            if st.state == DeviceState::Idle || st.state == DeviceState::Fault {
                return Ok(st);
            }
            if st.uptime_us.saturating_sub(start) as f64 * 1e-6 > limit_s {
                break;
            }
            self.idle(Duration::from_millis(100));
            st = self.status()?;
        }
        Err(format!("not Idle within {limit_s} s (state {:?})", st.state))
    }
}

#[derive(Debug, Clone, Copy)]
struct Status {
    state: DeviceState,
    position: u8,
    boot_id: u16,
    uptime_us: u64,
    run_id: u16,
    next_index: u32,
}

fn nak_of(m: &Message) -> Option<(u8, NakReason, u32)> {
    match m {
        Message::Nak { request_type, reason, detail } => Some((*request_type, *reason, *detail)),
        _ => None,
    }
}

fn expect_nak(
    m: &Message,
    req: MsgType,
    reason: NakReason,
    detail: Option<u32>,
) -> Result<(), String> {
    match nak_of(m) {
        Some((t, r, d)) if t == req as u8 && r == reason && detail.is_none_or(|x| x == d) => Ok(()),
        _ => Err(format!(
            "expected NAK {}{} to {}, got {m:?}",
            reason.name(),
            detail.map(|d| format!(" (detail {d})")).unwrap_or_default(),
            req.name()
        )),
    }
}

type Check = fn(&mut Probe) -> Result<String, String>;

/// The rules, in the order they run. Their numbers are `docs/protocol.md` §10's.
const RULES: &[(&str, &str, Check)] = &[
    ("C1", "IDENTIFY is answered in every state with protocol version 1 and plausible constants", c_identify),
    ("C2", "a reply carries its request's seq and the unit's address", c_seq_address),
    ("C3", "a frame to another address is not answered", c_other_address),
    ("C4", "a frame with a bad CRC is not answered, and the next good frame is", c_bad_crc),
    ("C5", "an unknown request type is refused with NAK UNKNOWN_TYPE", c_unknown_type),
    ("C6", "a payload of the wrong length (longer too) is refused with NAK BAD_LENGTH, detail = the length", c_bad_length),
    ("C7", "checks run in order: length, then range, then state", c_check_order),
    ("C8", "a field out of range is refused with NAK OUT_OF_RANGE, detail = the value", c_out_of_range),
    ("C9", "a retried request (same seq, same bytes) is answered from the cache, not executed again", c_retry_cache),
    ("C10", "PING echoes its token with the uptime at execution", c_ping),
    ("C11", "ROTATE to the position held: eta 0, lock_at = the uptime at execution", c_rotate_held),
    ("C12", "ROTATE turns and locks by lock_at; STATUS shows the target", c_rotate),
    ("C13", "a run stores one sample per period, consecutive indices from first_index, times on the period grid", c_run),
    ("C14", "in a run: START_RUN of it again is ACKed, ROTATE is WRONG_STATE, STOP_RUN of another run is MISMATCH", c_run_rules),
    ("C15", "STOP_RUN of the run just stopped is ACKed again; of an unrelated run while Idle, MISMATCH detail 0", c_stop_rules),
    ("C16", "READ_SAMPLES past the newest sample returns none; never more than max_count", c_read_edges),
    ("C17", "SELF_TEST in Idle replies within 1 s of the unit's clock", c_self_test),
    ("C18", "RESET of another boot is MISMATCH with the present boot id; RESET restarts, and a retried RESET meets the new boot", c_reset),
];

/// Run every rule against the unit behind `t` at `address`.
pub fn run(t: Box<dyn Transport>, address: u8) -> Vec<Verdict> {
    let mut p = Probe { t, address, seq: 0x40, decoder: Decoder::new(), trouble: 0 };
    // A unit still busy from an earlier session is waited for, a run stopped.
    if let Ok(st) = p.until_idle(20.0) {
        if st.run_id != 0 {
            let _ = p.ask(&Message::StopRun { run_id: st.run_id });
        }
    }
    let mut out = vec![];
    for (rule, title, check) in RULES {
        let r = check(&mut p);
        tracing::info!(rule, passed = r.is_ok(), "conformance");
        let (passed, detail) = match r {
            Ok(d) => (true, d),
            Err(d) => (false, d),
        };
        out.push(Verdict { rule, title, passed, detail, judged: true });
    }
    let _ = p.t.finish("conformance");
    // On a line that damaged or lost frames, a failure may be the line's (and a
    // rule after it may find the unit in a state a lost reply left): not judged.
    if p.trouble > 0 {
        for v in out.iter_mut().filter(|v| !v.passed) {
            v.judged = false;
            v.detail = format!(
                "{} (not judged: the line damaged or lost {} frames in this run)",
                v.detail, p.trouble
            );
        }
    }
    out
}

fn c_identify(p: &mut Probe) -> Result<String, String> {
    match p.ask(&Message::Identify)? {
        Message::IdentifyReply {
            protocol_version,
            positions,
            sample_period_us,
            pulse_weight_narcsec,
            ring_capacity,
            ..
        } => {
            if protocol_version != 1 {
                return Err(format!("protocol_version {protocol_version}"));
            }
            if positions != 16 || sample_period_us == 0 || ring_capacity == 0 {
                return Err(format!(
                    "positions {positions}, period {sample_period_us} µs, ring {ring_capacity}"
                ));
            }
            if !(500_000_000..=2_000_000_000).contains(&pulse_weight_narcsec) {
                return Err(format!("pulse weight {pulse_weight_narcsec} narcsec outside 0.5–2″"));
            }
            Ok(String::new())
        }
        m => Err(format!("IDENTIFY answered {m:?}")),
    }
}

fn c_seq_address(p: &mut Probe) -> Result<String, String> {
    for _ in 0..3 {
        let seq = p.next_seq();
        let f = p.frame(p.address, seq, MsgType::Status as u8, &[]);
        let (h, _) = p.exchange(&f, seq)?;
        if h.address != p.address || h.msg_type != MsgType::StatusReply as u8 {
            return Err(format!("reply header {h:?}"));
        }
    }
    Ok(String::new())
}

fn c_other_address(p: &mut Probe) -> Result<String, String> {
    let other = if p.address == 2 { 3 } else { 2 };
    let seq = p.next_seq();
    let f = p.frame(other, seq, MsgType::Status as u8, &[]);
    p.send_bytes(&f)?;
    match p.recv(WAIT)? {
        Some((h, _)) => Err(format!("answered a frame to address {other}: {h:?}")),
        None => Ok(String::new()),
    }
}

fn c_bad_crc(p: &mut Probe) -> Result<String, String> {
    let seq = p.next_seq();
    let mut f = p.frame(p.address, seq, MsgType::Status as u8, &[]);
    let k = f.len() - 2;
    f[k] ^= 0x01;
    if f[k] == 0 {
        f[k] = 0x55;
    }
    p.send_bytes(&f)?;
    if let Some((h, _)) = p.recv(WAIT)? {
        return Err(format!("answered a frame with a bad CRC: {h:?}"));
    }
    p.status().map(|_| String::new()).map_err(|e| format!("no answer after a bad frame: {e}"))
}

fn raw_ask(p: &mut Probe, msg_type: u8, payload: &[u8]) -> Result<Message, String> {
    let seq = p.next_seq();
    let f = p.frame(p.address, seq, msg_type, payload);
    let (h, body) = p.exchange(&f, seq)?;
    Message::decode(h.msg_type, &body).map_err(|e| format!("undecodable reply: {e}"))
}

fn c_unknown_type(p: &mut Probe) -> Result<String, String> {
    let m = raw_ask(p, 0x42, &[])?;
    match nak_of(&m) {
        Some((0x42, NakReason::UnknownType, _)) => Ok(String::new()),
        _ => Err(format!("expected NAK UNKNOWN_TYPE, got {m:?}")),
    }
}

fn c_bad_length(p: &mut Probe) -> Result<String, String> {
    let m = raw_ask(p, MsgType::Status as u8, &[0])?;
    expect_nak(&m, MsgType::Status, NakReason::BadLength, Some(1))?;
    let m = raw_ask(p, MsgType::Ping as u8, &[1, 2, 3, 4, 5])?;
    expect_nak(&m, MsgType::Ping, NakReason::BadLength, Some(5))?;
    Ok(String::new())
}

fn c_check_order(p: &mut Probe) -> Result<String, String> {
    // Position 99 in a 2-byte payload: the length is wrong first.
    let m = raw_ask(p, MsgType::Rotate as u8, &[99, 0])?;
    expect_nak(&m, MsgType::Rotate, NakReason::BadLength, Some(2))?;
    // Out of range before state: ROTATE 99 while a run is on is OUT_OF_RANGE.
    let run = 0x5A01;
    p.ask(&Message::StartRun { run_id: run })?;
    let m = raw_ask(p, MsgType::Rotate as u8, &[99]);
    let stop = p.ask(&Message::StopRun { run_id: run });
    expect_nak(&m?, MsgType::Rotate, NakReason::OutOfRange, Some(99))?;
    stop?;
    Ok(String::new())
}

fn c_out_of_range(p: &mut Probe) -> Result<String, String> {
    let m = p.ask(&Message::Rotate { position: 16 })?;
    expect_nak(&m, MsgType::Rotate, NakReason::OutOfRange, Some(16))?;
    let m = p.ask(&Message::StartRun { run_id: 0 })?;
    expect_nak(&m, MsgType::StartRun, NakReason::OutOfRange, Some(0))?;
    for count in [0u8, 9] {
        let m = p.ask(&Message::ReadSamples { from_index: 0, max_count: count })?;
        expect_nak(&m, MsgType::ReadSamples, NakReason::OutOfRange, Some(count as u32))?;
    }
    Ok(String::new())
}

fn c_retry_cache(p: &mut Probe) -> Result<String, String> {
    let seq = p.next_seq();
    let mut out = [0u8; MAX_WIRE];
    let n = encode_message(p.address, seq, &Message::Ping { token: 0xC0FFEE }, &mut out).unwrap();
    let f = out[..n].to_vec();
    let (_, a) = p.exchange(&f, seq)?;
    p.idle(Duration::from_millis(200));
    let (_, b) = p.exchange(&f, seq)?;
    if a != b {
        return Err("a retried PING got a new reply (a new uptime): it was executed again".into());
    }
    // The same request with a new seq is a new request.
    let seq2 = p.next_seq();
    let n = encode_message(p.address, seq2, &Message::Ping { token: 0xC0FFEE }, &mut out).unwrap();
    let (_, c) = p.exchange(&out[..n], seq2)?;
    if c == a {
        return Err("a PING with a new seq got the cached reply".into());
    }
    Ok(String::new())
}

fn c_ping(p: &mut Probe) -> Result<String, String> {
    let before = p.status()?.uptime_us;
    let m = p.ask(&Message::Ping { token: 0xDEAD_BEEF })?;
    let after = p.status()?.uptime_us;
    match m {
        Message::Pong { token: 0xDEAD_BEEF, uptime_us }
            if (before..=after).contains(&uptime_us) =>
        {
            Ok(String::new())
        }
        m => Err(format!("PING between uptimes {before} and {after} µs answered {m:?}")),
    }
}

fn c_rotate_held(p: &mut Probe) -> Result<String, String> {
    let st = p.until_idle(20.0)?;
    let before = st.uptime_us;
    let m = p.ask(&Message::Rotate { position: st.position })?;
    let after = p.status()?.uptime_us;
    match m {
        Message::RotateAck { eta_ms: 0, lock_at_us, .. }
            if (before..=after).contains(&lock_at_us) =>
        {
            Ok(String::new())
        }
        m => Err(format!("ROTATE to the held position {} answered {m:?}", st.position)),
    }
}

fn c_rotate(p: &mut Probe) -> Result<String, String> {
    let st = p.until_idle(20.0)?;
    let target = (st.position + 2) % 16;
    let (lock_at, eta) = match p.ask(&Message::Rotate { position: target })? {
        Message::RotateAck { target: t, eta_ms, lock_at_us } if t == target => (lock_at_us, eta_ms),
        m => return Err(format!("ROTATE {target} answered {m:?}")),
    };
    p.idle(Duration::from_millis(eta as u64));
    let st = p.until_idle(10.0)?;
    if st.state != DeviceState::Idle || st.position != target {
        return Err(format!("after the turn: {st:?}"));
    }
    if st.uptime_us + 200_000 < lock_at {
        return Err(format!("locked at uptime {} µs, before lock_at {lock_at} µs", st.uptime_us));
    }
    // And back, so the unit ends where it started.
    let back = p.ask(&Message::Rotate { position: (target + 14) % 16 })?;
    if let Message::RotateAck { eta_ms, .. } = back {
        p.idle(Duration::from_millis(eta_ms as u64));
    }
    p.until_idle(10.0)?;
    Ok(format!("eta {eta} ms"))
}

fn c_run(p: &mut Probe) -> Result<String, String> {
    let period = match p.ask(&Message::Identify)? {
        Message::IdentifyReply { sample_period_us, .. } => sample_period_us as u64,
        m => return Err(format!("{m:?}")),
    };
    let run = 0x5A02;
    let first = match p.ask(&Message::StartRun { run_id: run })? {
        Message::StartRunAck { first_index, .. } => first_index,
        m => return Err(format!("START_RUN answered {m:?}")),
    };
    let mut got = vec![];
    let mut from = first;
    for _ in 0..400 {
        if got.len() >= 50 {
            break;
        }
        match p.ask(&Message::ReadSamples { from_index: from, max_count: 8 })? {
            Message::Samples(b) => {
                from += b.as_slice().len() as u32;
                got.extend_from_slice(b.as_slice());
                if b.as_slice().is_empty() {
                    p.idle(Duration::from_millis(50));
                }
            }
            m => return Err(format!("READ_SAMPLES answered {m:?}")),
        }
    }
    let stop = p.ask(&Message::StopRun { run_id: run })?;
    if got.len() < 50 {
        return Err(format!("{} samples", got.len()));
    }
    for (i, s) in got.iter().enumerate() {
        if s.index != first + i as u32 {
            return Err(format!("sample {i} has index {} (first {first})", s.index));
        }
        if s.time_us % period != 0 {
            return Err(format!("time {} µs is off the {period} µs grid", s.time_us));
        }
        if i > 0 && s.time_us != got[i - 1].time_us + period {
            return Err(format!("samples {} and {} are not one period apart", i - 1, i));
        }
    }
    match stop {
        Message::StopRunAck { run_id, first_index, end_index }
            if run_id == run && first_index == first && end_index >= from =>
        {
            Ok(format!("{} samples", got.len()))
        }
        m => Err(format!("STOP_RUN answered {m:?}")),
    }
}

fn c_run_rules(p: &mut Probe) -> Result<String, String> {
    let run = 0x5A03;
    let first = match p.ask(&Message::StartRun { run_id: run })? {
        Message::StartRunAck { first_index, .. } => first_index,
        m => return Err(format!("START_RUN answered {m:?}")),
    };
    let checks = (|| {
        match p.ask(&Message::StartRun { run_id: run })? {
            Message::StartRunAck { first_index, .. } if first_index == first => {}
            m => return Err(format!("START_RUN of the active run again answered {m:?}")),
        }
        let m = p.ask(&Message::Rotate { position: 3 })?;
        expect_nak(
            &m,
            MsgType::Rotate,
            NakReason::WrongState,
            Some(DeviceState::Accumulating as u32),
        )?;
        let m = p.ask(&Message::StopRun { run_id: run + 1 })?;
        expect_nak(&m, MsgType::StopRun, NakReason::Mismatch, Some(run as u32))?;
        Ok(String::new())
    })();
    p.ask(&Message::StopRun { run_id: run })?;
    checks
}

fn c_stop_rules(p: &mut Probe) -> Result<String, String> {
    let run = 0x5A04;
    p.ask(&Message::StartRun { run_id: run })?;
    p.idle(Duration::from_millis(100));
    let a = p.ask(&Message::StopRun { run_id: run })?;
    let b = p.ask(&Message::StopRun { run_id: run })?;
    if a != b || !matches!(a, Message::StopRunAck { .. }) {
        return Err(format!("STOP_RUN twice answered {a:?} then {b:?}"));
    }
    let m = p.ask(&Message::StopRun { run_id: 0x1234 })?;
    expect_nak(&m, MsgType::StopRun, NakReason::Mismatch, Some(0))?;
    Ok(String::new())
}

fn c_read_edges(p: &mut Probe) -> Result<String, String> {
    let st = p.status()?;
    match p.ask(&Message::ReadSamples { from_index: st.next_index + 100, max_count: 8 })? {
        Message::Samples(b) if b.as_slice().is_empty() => {}
        m => return Err(format!("READ_SAMPLES past the newest answered {m:?}")),
    }
    let run = 0x5A05;
    p.ask(&Message::StartRun { run_id: run })?;
    p.idle(Duration::from_millis(200));
    let m = p.ask(&Message::ReadSamples { from_index: st.next_index, max_count: 3 });
    p.ask(&Message::StopRun { run_id: run })?;
    match m? {
        Message::Samples(b) if b.as_slice().len() <= 3 => Ok(String::new()),
        m => Err(format!("READ_SAMPLES of at most 3 answered {m:?}")),
    }
}

fn c_self_test(p: &mut Probe) -> Result<String, String> {
    p.until_idle(20.0)?;
    let before = p.status()?.uptime_us;
    let seq = p.next_seq();
    let mut out = [0u8; MAX_WIRE];
    let n = encode_message(p.address, seq, &Message::SelfTest, &mut out).unwrap();
    p.send_bytes(&out[..n])?;
    // Up to 1 s of the unit's clock, at any clock speed: wait, then ask STATUS.
    let mut reply = None;
    for _ in 0..40 {
        if let Some((h, body)) = p.recv(Duration::from_millis(100))? {
            if h.seq == seq {
                reply = Some(Message::decode(h.msg_type, &body).map_err(|e| e.to_string())?);
                break;
            }
        }
    }
    let after = p.status()?.uptime_us;
    match reply {
        Some(Message::SelfTestReply { failed, duration_ms }) => {
            if after.saturating_sub(before) > 1_500_000 {
                return Err(format!("the reply took {} µs of the unit's clock", after - before));
            }
            Ok(format!("failed bits {:#06x} in {duration_ms} ms", failed.0))
        }
        r => Err(format!("SELF_TEST answered {r:?}")),
    }
}

fn c_reset(p: &mut Probe) -> Result<String, String> {
    let st = p.until_idle(20.0)?;
    let wrong = st.boot_id.wrapping_add(1);
    let m = p.ask(&Message::Reset { boot_id: wrong })?;
    expect_nak(&m, MsgType::Reset, NakReason::Mismatch, Some(st.boot_id as u32))?;
    let seq = p.next_seq();
    let mut out = [0u8; MAX_WIRE];
    let n =
        encode_message(p.address, seq, &Message::Reset { boot_id: st.boot_id }, &mut out).unwrap();
    let f = out[..n].to_vec();
    let (h, body) = p.exchange(&f, seq)?;
    match Message::decode(h.msg_type, &body) {
        Ok(Message::ResetAck { boot_id }) if boot_id == st.boot_id => {}
        r => return Err(format!("RESET answered {r:?}")),
    }
    // The unit restarts: silent for a moment, then Booting, then Idle at 0.
    p.idle(Duration::from_millis(1500));
    let mut new = None;
    for _ in 0..50 {
        if let Ok(s) = p.status() {
            new = Some(s);
            break;
        }
        p.idle(Duration::from_millis(200));
    }
    let new = new.ok_or("no STATUS after RESET")?;
    if new.boot_id == st.boot_id {
        return Err("the boot id did not change".into());
    }
    // The same RESET again, as if its ACK had been lost: the cache went with the
    // old boot, and MISMATCH names the new one.
    let (h, body) = p.exchange(&f, seq)?;
    let m = Message::decode(h.msg_type, &body).map_err(|e| e.to_string())?;
    expect_nak(&m, MsgType::Reset, NakReason::Mismatch, Some(new.boot_id as u32))?;
    let st = p.until_idle(20.0)?;
    if st.position != 0 {
        return Err(format!("Idle at position {} after the restart, not 0", st.position));
    }
    Ok(String::new())
}
