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
    encode_frame, encode_message, Decoder, DeviceState, Faults, Header, Message, MsgType,
    NakReason, MAX_WIRE, PROTOCOL_VERSION,
};

/// The revision of `docs/protocol.md` whose §10 these rules are.
pub const DOCUMENT_REVISION: &str = "1.1";

/// How late a unit may lock after the `lock_at_us` it gave (C12), µs.
pub const LOCK_TOLERANCE_US: u64 = 10_000;
/// SELF_TEST's test takes at least this much device time (C17), µs …
pub const SELF_TEST_MIN_US: u64 = 500_000;
/// … and its reply comes within this much of the request (C17), µs.
pub const SELF_TEST_MAX_US: u64 = 1_000_000;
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
    /// A stop was requested and the unit is being left idle: requests go out
    /// again, the rules' do not.
    stopping: bool,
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
        // A stop request ends the rule under way at its next request.
        if !self.stopping && crate::interrupt::requested() {
            return Err("interrupted".into());
        }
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
                faults,
                ..
            } => Ok(Status { state, position, boot_id, uptime_us, run_id, next_index, faults }),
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
    faults: Faults,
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
/// How many rules a whole run checks.
pub const RULE_COUNT: usize = RULES.len();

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
    ("C17", "SELF_TEST in Idle replies after its test, 500 ms to 1 s of the unit's clock", c_self_test),
    // F1 before C18: its RESET is the first of the run, so it sees whether a unit
    // that started with `unexpected_reset` clears it.
    ("F1", "overrun is set when the ring overwrites an unread sample, stays after STOP_RUN and clears at the next START_RUN; unexpected_reset clears at RESET", c_faults),
    ("C18", "RESET of another boot is MISMATCH with the present boot id; RESET restarts, and a retried RESET meets the new boot", c_reset),
];

/// A conformance run: each rule's verdict, in order, and, when a stop request
/// (Ctrl-C, SIGTERM, SIGHUP) ended it early, what was done to leave the unit idle
/// (the rule under way and those after it are not reported).
#[derive(Debug, Clone)]
pub struct Run {
    /// The verdicts of the rules run.
    pub verdicts: Vec<Verdict>,
    /// `Some` when a stop request ended the run: how the unit was left.
    pub interrupted: Option<String>,
}

/// Run every rule against the unit behind `t` at `address`.
pub fn run(t: Box<dyn Transport>, address: u8) -> Run {
    let mut p =
        Probe { t, address, seq: 0x40, decoder: Decoder::new(), trouble: 0, stopping: false };
    // A unit still busy from an earlier session is waited for, a run stopped.
    let _ = stop_any_run(&mut p);
    let mut out = vec![];
    let mut interrupted = None;
    for (rule, title, check) in RULES {
        if crate::interrupt::requested() {
            interrupted = Some(leave_idle(&mut p));
            break;
        }
        let r = check(&mut p);
        if crate::interrupt::requested() {
            // Cut short: no verdict.
            interrupted = Some(leave_idle(&mut p));
            break;
        }
        tracing::info!(rule, passed = r.is_ok(), "conformance");
        let (passed, detail) = match r {
            Ok(d) => (true, d),
            Err(d) => (false, d),
        };
        out.push(Verdict { rule, title, passed, detail, judged: true });
    }
    let _ = p.t.finish(if interrupted.is_some() { "interrupted" } else { "conformance" });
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
    Run { verdicts: out, interrupted }
}

/// Stop the run the unit has, if any, and wait for it to be Idle (or Faulted): its
/// status then, with the run it had. A unit in a run is never Idle by itself, so a
/// run under way is stopped first (one left by an earlier session or by a rule cut
/// short); a turn or a boot is waited for.
fn stop_any_run(p: &mut Probe) -> Result<Status, String> {
    let first = p.status()?;
    if first.state == DeviceState::Accumulating && first.run_id != 0 {
        p.ask(&Message::StopRun { run_id: first.run_id })?;
    }
    let st = p.until_idle(20.0)?;
    if st.run_id != 0 {
        p.ask(&Message::StopRun { run_id: st.run_id })?;
    }
    let run_id = if first.state == DeviceState::Accumulating { first.run_id } else { st.run_id };
    Ok(Status { run_id, ..st })
}

/// After a stop request: the unit's run stopped and its platform at position 0,
/// as far as it answers; what was done, in words.
fn leave_idle(p: &mut Probe) -> String {
    p.stopping = true;
    let mut done = vec![];
    let r = (|| -> Result<(), String> {
        let st = stop_any_run(p)?;
        if st.run_id != 0 {
            done.push(format!("run {} stopped", st.run_id));
        }
        if st.position != 0 {
            p.ask(&Message::Rotate { position: 0 })?;
            p.until_idle(20.0)?;
            done.push("platform returned to position 0".to_string());
        }
        Ok(())
    })();
    match r {
        Ok(()) if done.is_empty() => "the unit is idle at position 0".into(),
        Ok(()) => format!("{}; the unit is idle", done.join("; ")),
        Err(e) => format!("the unit could not be left idle: {e}"),
    }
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
    match p.ask(&Message::StartRun { run_id: run })? {
        Message::StartRunAck { .. } => {}
        m => return Err(format!("START_RUN answered {m:?}")),
    }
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
    // Wait most of the turn, then look until the unit's clock is past lock_at and
    // the tolerance: from there on it must be Idle at the target.
    p.idle(Duration::from_millis(eta.saturating_sub(100) as u64));
    let mut st = p.status()?;
    for _ in 0..2000 {
        if st.uptime_us >= lock_at + LOCK_TOLERANCE_US {
            break;
        }
        p.idle(Duration::from_millis(2));
        st = p.status()?;
    }
    if st.uptime_us < lock_at + LOCK_TOLERANCE_US {
        return Err(format!("the unit's clock did not pass lock_at {lock_at} µs"));
    }
    if st.state != DeviceState::Idle || st.position != target {
        return Err(format!(
            "at uptime {} µs, {} µs after lock_at, the unit is {:?} at position {} (target {target}): it locks later than it said",
            st.uptime_us,
            st.uptime_us - lock_at,
            st.state,
            st.position
        ));
    }
    // And back, so the unit ends where it started.
    let back = p.ask(&Message::Rotate { position: (target + 14) % 16 })?;
    if let Message::RotateAck { eta_ms, .. } = back {
        p.idle(Duration::from_millis(eta_ms as u64));
    }
    p.until_idle(10.0)?;
    Ok(format!("eta {eta} ms, locked within {} ms of lock_at", LOCK_TOLERANCE_US / 1000))
}

/// One run of at least `n` samples: (first_index, the samples, STOP_RUN's reply,
/// the uptime PING gave just before START_RUN).
fn one_run(
    p: &mut Probe,
    run: u16,
    n: usize,
) -> Result<(u32, Vec<gyrocompass_protocol::Sample>, Message, u64), String> {
    let before = match p.ask(&Message::Ping { token: run as u32 })? {
        Message::Pong { uptime_us, .. } => uptime_us,
        m => return Err(format!("PING answered {m:?}")),
    };
    let first = match p.ask(&Message::StartRun { run_id: run })? {
        Message::StartRunAck { first_index, .. } => first_index,
        m => return Err(format!("START_RUN answered {m:?}")),
    };
    let mut got = vec![];
    let mut from = first;
    for _ in 0..400 {
        if got.len() >= n {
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
            m => {
                let _ = p.ask(&Message::StopRun { run_id: run });
                return Err(format!("READ_SAMPLES from {from} answered {m:?}"));
            }
        }
    }
    let stop = p.ask(&Message::StopRun { run_id: run })?;
    Ok((first, got, stop, before))
}

fn c_run(p: &mut Probe) -> Result<String, String> {
    let period = match p.ask(&Message::Identify)? {
        Message::IdentifyReply { sample_period_us, .. } => sample_period_us as u64,
        m => return Err(format!("{m:?}")),
    };
    // Five runs with Idle time between them: the indices count stored samples, so
    // each run's first index is the last run's end, whatever time passed. The idle
    // times differ by 2 ms, so the runs start at five phases of the period: a unit
    // that stamps a period's start is seen in a run where START_RUN comes less than
    // a period, less the PING's round trip, before a period's end.
    let mut last_end = None;
    let mut total = 0;
    for k in 0..5u16 {
        let run = 0x5A02 + 0x10 * k;
        let (first, got, stop, before) = one_run(p, run, 50)?;
        if got.len() < 50 {
            return Err(format!("{} samples", got.len()));
        }
        if let Some(end) = last_end.filter(|e| *e != first) {
            return Err(format!(
                "run {k}'s first index is {first}, the last run ended at {end}: indices must count stored samples, not periods"
            ));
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
        // The first sample's period begins at or after START_RUN, which came after
        // the PING: its end, `time_us`, is at least a period after the PING.
        if got[0].time_us < before + period {
            return Err(format!(
                "the run's first sample is stamped {} µs, less than a period after a PING answered at {before} µs just before START_RUN: time_us must be the end of the period",
                got[0].time_us
            ));
        }
        match stop {
            Message::StopRunAck { run_id, first_index, end_index }
                if run_id == run
                    && first_index == first
                    && end_index >= first + got.len() as u32 =>
            {
                last_end = Some(end_index);
            }
            m => return Err(format!("STOP_RUN answered {m:?}")),
        }
        total += got.len();
        p.idle(Duration::from_millis(300 + 2 * k as u64));
    }
    Ok(format!("{total} samples in 5 runs"))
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
    // A request's round trip on the unit's clock (on a fast clock a round trip at the
    // line's rate is a long time to the unit): the reply's bound allows for three.
    let pong = |m: Message| match m {
        Message::Pong { uptime_us, .. } => Ok(uptime_us),
        m => Err(format!("PING answered {m:?}")),
    };
    let a = pong(p.ask(&Message::Ping { token: 1 })?)?;
    let rtt = pong(p.ask(&Message::Ping { token: 2 })?)?.saturating_sub(a);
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
            // The reply follows the test: not before its 500 ms, and (with a STATUS
            // round trip after it) within about 1 s.
            let took = after.saturating_sub(before);
            if took < SELF_TEST_MIN_US {
                return Err(format!(
                    "the reply and a STATUS after it came {} ms of the unit's clock after the request: SELF_TEST replies after its {} ms test",
                    took / 1000,
                    SELF_TEST_MIN_US / 1000
                ));
            }
            if took > SELF_TEST_MAX_US + 3 * rtt {
                return Err(format!(
                    "the reply and a STATUS after it took {} ms of the unit's clock (a round trip is {} ms): more than the {} ms SELF_TEST may take",
                    took / 1000,
                    rtt / 1000,
                    SELF_TEST_MAX_US / 1000
                ));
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
    // The unit restarts: silent for a moment, then Booting. The same RESET again,
    // before any other request (as if its ACK had been lost): the cache went with
    // the old boot, so it is executed, and MISMATCH names the new boot.
    p.idle(Duration::from_millis(500));
    let mut again = None;
    for _ in 0..20 {
        if let Ok((h, body)) = p.exchange(&f, seq) {
            again = Some(Message::decode(h.msg_type, &body).map_err(|e| e.to_string())?);
            break;
        }
        p.idle(Duration::from_millis(200));
    }
    let again = again.ok_or("no answer to the retried RESET after the restart")?;
    let new = p.status()?;
    if new.boot_id == st.boot_id {
        return Err("the boot id did not change".into());
    }
    if matches!(again, Message::ResetAck { .. }) {
        return Err("the retried RESET after the restart got the old boot's cached ACK: the retry cache must not survive a restart".into());
    }
    expect_nak(&again, MsgType::Reset, NakReason::Mismatch, Some(new.boot_id as u32))?;
    let st = p.until_idle(20.0)?;
    if st.position != 0 {
        return Err(format!("Idle at position {} after the restart, not 0", st.position));
    }
    Ok(String::new())
}

fn c_faults(p: &mut Probe) -> Result<String, String> {
    let (period, ring) = match p.ask(&Message::Identify)? {
        Message::IdentifyReply { sample_period_us, ring_capacity, .. } => {
            (sample_period_us as u64, ring_capacity as u64)
        }
        m => return Err(format!("{m:?}")),
    };
    let st = p.until_idle(20.0)?;
    let had_reset_bit = st.faults.0 & Faults::UNEXPECTED_RESET != 0;
    // A run left unread for longer than the ring holds.
    let run = 0x5A0F;
    p.ask(&Message::StartRun { run_id: run })?;
    p.idle(Duration::from_micros((ring + ring / 4 + 10) * period));
    let during = p.status()?;
    p.ask(&Message::StopRun { run_id: run })?;
    let after_stop = p.status()?;
    let run2 = 0x5A10;
    p.ask(&Message::StartRun { run_id: run2 })?;
    let next = p.status()?;
    p.ask(&Message::StopRun { run_id: run2 })?;
    let bit = |s: &Status| s.faults.0 & Faults::OVERRUN != 0;
    if !bit(&during) {
        return Err("the ring overwrote unread samples of the run, and overrun is not set".into());
    }
    if !bit(&after_stop) {
        return Err("overrun was cleared by STOP_RUN: it stays until the next START_RUN".into());
    }
    if bit(&next) {
        return Err("overrun is still set after the next START_RUN".into());
    }
    // `unexpected_reset`: only a unit that starts the run with it set (powered off
    // and on, or dipped, before) shows whether RESET clears it.
    let st = p.until_idle(20.0)?;
    if !had_reset_bit {
        return Ok("overrun; unexpected_reset not seen (the unit did not start with it set)".into());
    }
    match p.ask(&Message::Reset { boot_id: st.boot_id })? {
        Message::ResetAck { .. } => {}
        m => return Err(format!("RESET answered {m:?}")),
    }
    p.idle(Duration::from_millis(500));
    let mut after = None;
    for _ in 0..50 {
        if let Ok(s) = p.status() {
            after = Some(s);
            break;
        }
        p.idle(Duration::from_millis(200));
    }
    let after = after.ok_or("no STATUS after RESET")?;
    p.until_idle(20.0)?;
    if after.faults.0 & Faults::UNEXPECTED_RESET != 0 {
        return Err("unexpected_reset is still set after RESET".into());
    }
    Ok("overrun; unexpected_reset cleared by RESET".into())
}

#[cfg(all(test, feature = "sim"))]
mod tests {
    use super::*;
    use crate::sim::scenario::{Scenario, MUTATIONS};
    use crate::transport::sim::SimTransport;

    /// `conformance` against the unit of `spec`, after its first 5 s (a power dip
    /// in them has happened, and the unit is Idle again).
    fn verdicts(spec: &str) -> Vec<Verdict> {
        let sc = Scenario::parse(spec).unwrap();
        let mut t = SimTransport::new(&sc, 55.7);
        t.idle(Duration::from_secs(5));
        run(Box::new(t), 1).verdicts
    }

    /// Every rule of §10 has a unit that breaks it, and `conformance` fails that unit
    /// with that rule; the unit that breaks none passes every rule, with a power dip
    /// before the run too (the one way `unexpected_reset` can be seen).
    #[test]
    fn conformance_catches_a_unit_that_breaks_any_one_rule() {
        for spec in ["seed=1", "seed=2,power_cycle_at=0.5"] {
            let v = verdicts(spec);
            let failed: Vec<String> = v
                .iter()
                .filter(|v| !v.passed)
                .map(|v| format!("{}: {}", v.rule, v.detail))
                .collect();
            assert!(failed.is_empty(), "{spec}: {failed:?}");
        }
        let rules: Vec<&str> = RULES.iter().map(|r| r.0).collect();
        for r in &rules {
            assert!(MUTATIONS.iter().any(|m| m.1 == *r), "no mutation breaks {r}");
        }
        let mut missed = vec![];
        for (id, rule, how) in MUTATIONS {
            let spec = format!("seed=3,power_cycle_at=0.5,break={id}");
            let v = verdicts(&spec);
            let mine = v.iter().find(|v| v.rule == *rule).expect("the rule ran");
            if mine.passed {
                missed.push(format!("{id} ({how}): {rule} passed"));
            }
        }
        assert!(missed.is_empty(), "conformance missed: {missed:#?}");
    }

    /// A unit left in a run (by an earlier session, or by a rule cut short by Ctrl-C)
    /// is never Idle by itself: the run is stopped, not waited for. It was waited for
    /// 20 s, and every later `conformance` said "the unit could not be left idle".
    #[test]
    fn a_unit_left_in_a_run_is_stopped_and_left_idle() {
        let sc = Scenario::parse("seed=4").unwrap();
        let mut t = SimTransport::new(&sc, 55.7);
        t.idle(Duration::from_secs(5));
        let mut p = Probe {
            t: Box::new(t),
            address: 1,
            seq: 0x40,
            decoder: Decoder::new(),
            trouble: 0,
            stopping: false,
        };
        p.ask(&Message::Rotate { position: 3 }).unwrap();
        p.until_idle(20.0).unwrap();
        assert!(matches!(
            p.ask(&Message::StartRun { run_id: 77 }).unwrap(),
            Message::StartRunAck { .. }
        ));
        assert_eq!(p.status().unwrap().state, DeviceState::Accumulating);
        let said = leave_idle(&mut p);
        assert_eq!(said, "run 77 stopped; platform returned to position 0; the unit is idle");
        let st = p.status().unwrap();
        assert_eq!((st.state, st.position), (DeviceState::Idle, 0), "{said}");
    }
}
