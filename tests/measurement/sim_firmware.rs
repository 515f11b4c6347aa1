//! The simulated unit's firmware: every rule of docs/protocol.md §4–6 and every
//! fault kind, shown by what the unit does.

use crate::common::Host;
use gyrocompass::sim::{Scenario, SimUnit};
use gyrocompass_protocol::*;

fn unit(spec: &str) -> (SimUnit, Host) {
    let mut u = SimUnit::new(&Scenario::parse(spec).unwrap(), 55.7);
    u.advance_to(2_100_000);
    (u, Host { seq: 0 })
}

fn status(u: &mut SimUnit, h: &mut Host) -> (DeviceState, u8, Faults, u16) {
    match h.req(u, &Message::Status) {
        Message::StatusReply { state, position, faults, boot_id, .. } => {
            (state, position, faults, boot_id)
        }
        m => panic!("{m:?}"),
    }
}

#[test]
fn booting_then_idle_at_position_zero() {
    let mut u = SimUnit::new(&Scenario::default(), 55.7);
    let mut h = Host { seq: 0 };
    assert_eq!(status(&mut u, &mut h).0, DeviceState::Booting);
    assert!(matches!(
        h.req(&mut u, &Message::Rotate { position: 3 }),
        Message::Nak { reason: NakReason::WrongState, .. }
    ));
    u.advance_to(2_100_000);
    let (s, p, f, _) = status(&mut u, &mut h);
    assert_eq!((s, p, f), (DeviceState::Idle, 0, Faults(0)));
}

#[test]
fn naks_for_range_state_length_and_type() {
    let (mut u, mut h) = unit("");
    let nak = |m: Message| match m {
        Message::Nak { reason, detail, .. } => (reason, detail),
        m => panic!("{m:?}"),
    };
    assert_eq!(nak(h.req(&mut u, &Message::Rotate { position: 16 })), (NakReason::OutOfRange, 16));
    assert_eq!(nak(h.req(&mut u, &Message::StartRun { run_id: 0 })).0, NakReason::OutOfRange);
    assert_eq!(
        nak(h.req(&mut u, &Message::ReadSamples { from_index: 0, max_count: 9 })).0,
        NakReason::OutOfRange
    );
    assert!(matches!(h.req(&mut u, &Message::StartRun { run_id: 4 }), Message::StartRunAck { .. }));
    assert_eq!(nak(h.req(&mut u, &Message::Rotate { position: 3 })), (NakReason::WrongState, 3));
    assert_eq!(nak(h.req(&mut u, &Message::StopRun { run_id: 5 })), (NakReason::Mismatch, 4));
    // A reply type sent as a request; a request with a bad length.
    let mut out = [0u8; MAX_WIRE];
    let n =
        encode_frame(Header { version: 1, address: 1, msg_type: 0x82, seq: 200 }, &[], &mut out)
            .unwrap();
    let r = Host::decode(&u.receive(&out[..n])[0]);
    assert!(matches!(r[0], Message::Nak { reason: NakReason::UnknownType, .. }));
    let n = encode_frame(
        Header { version: 1, address: 1, msg_type: 0x03, seq: 201 },
        &[1, 2],
        &mut out,
    )
    .unwrap();
    let r = Host::decode(&u.receive(&out[..n])[0]);
    assert!(matches!(r[0], Message::Nak { reason: NakReason::BadLength, detail: 2, .. }));
    // Frames for another address are ignored, silently.
    let n = encode_message(9, 202, &Message::Status, &mut out).unwrap();
    assert!(u.receive(&out[..n]).is_empty());
    assert_eq!(u.stats.other_address, 1);
}

#[test]
fn a_retried_request_is_answered_from_cache_and_not_executed_twice() {
    let (mut u, mut h) = unit("");
    let f = h.frame(&Message::Rotate { position: 8 });
    let first = u.receive(&f);
    u.advance_to(u.now_us() + 3_000_000);
    let again = u.receive(&f); // the same bytes, same seq: a retry
    assert_eq!(first, again, "the cached reply, byte for byte");
    assert_eq!((u.stats.executed, u.stats.cached), (1, 1));
    // A new request with a new seq for the same target while turning: ACKed, no new turn.
    assert!(matches!(
        h.req(&mut u, &Message::Rotate { position: 8 }),
        Message::RotateAck { target: 8, .. }
    ));
    u.advance_to(u.now_us() + 10_000_000);
    assert_eq!(status(&mut u, &mut h).1, 8);
    // START_RUN of the active run and STOP_RUN of the stopped run are idempotent.
    let Message::StartRunAck { first_index: a, .. } =
        h.req(&mut u, &Message::StartRun { run_id: 9 })
    else {
        panic!()
    };
    u.advance_to(u.now_us() + 1_000_000);
    let Message::StartRunAck { first_index: b, .. } =
        h.req(&mut u, &Message::StartRun { run_id: 9 })
    else {
        panic!()
    };
    assert_eq!(a, b);
    let s1 = h.req(&mut u, &Message::StopRun { run_id: 9 });
    u.advance_to(u.now_us() + 1_000_000);
    let s2 = h.req(&mut u, &Message::StopRun { run_id: 9 });
    assert_eq!(s1, s2);
}

#[test]
fn ring_buffer_overwrites_and_says_so() {
    let (mut u, mut h) = unit("");
    let Message::StartRunAck { first_index, .. } = h.req(&mut u, &Message::StartRun { run_id: 1 })
    else {
        panic!()
    };
    u.advance_to(u.now_us() + 100_000_000); // 100 s: 10 000 samples > 8192
    match h.req(&mut u, &Message::ReadSamples { from_index: first_index, max_count: 8 }) {
        Message::Nak { reason: NakReason::Overwritten, detail, .. } => {
            assert!(detail > first_index + 1000)
        }
        m => panic!("{m:?}"),
    }
    assert!(status(&mut u, &mut h).2.has(Faults::OVERRUN));
    // Not yet stored: an empty SAMPLES.
    match h.req(&mut u, &Message::ReadSamples { from_index: 1_000_000, max_count: 8 }) {
        Message::Samples(b) => assert!(b.as_slice().is_empty()),
        m => panic!("{m:?}"),
    }
    // docs/protocol.md §5 (fault bits): `overrun` stays until the run ends, and the
    // next START_RUN clears it.
    assert!(matches!(h.req(&mut u, &Message::StopRun { run_id: 1 }), Message::StopRunAck { .. }));
    assert!(status(&mut u, &mut h).2.has(Faults::OVERRUN), "latched after STOP_RUN");
    assert!(matches!(h.req(&mut u, &Message::StartRun { run_id: 2 }), Message::StartRunAck { .. }));
    assert!(!status(&mut u, &mut h).2.has(Faults::OVERRUN), "cleared by the next run");
}

#[test]
fn clutch_fault_stops_the_unit_until_reset() {
    let (mut u, mut h) = unit("clutch_fail=4");
    assert!(matches!(h.req(&mut u, &Message::Rotate { position: 4 }), Message::RotateAck { .. }));
    u.advance_to(u.now_us() + 10_000_000);
    let (s, p, f, boot) = status(&mut u, &mut h);
    assert_eq!((s, p), (DeviceState::Fault, 0xFF));
    assert!(f.has(Faults::CLUTCH));
    assert!(matches!(
        h.req(&mut u, &Message::StartRun { run_id: 1 }),
        Message::Nak { reason: NakReason::Faulted, .. }
    ));
    // SELF_TEST runs in Fault (docs/protocol.md §5) and names what fails; its reply
    // comes after the test's 500 ms of device time, which the unit says it needs.
    assert_eq!(u.take_reply_delay_us(), 0);
    match h.req(&mut u, &Message::SelfTest) {
        Message::SelfTestReply { failed, duration_ms } => {
            assert!(failed.has(Faults::CLUTCH));
            assert_eq!(duration_ms, 500);
        }
        m => panic!("{m:?}"),
    }
    assert_eq!(u.take_reply_delay_us(), 500_000);
    // RESET of a wrong boot is refused with the present one; of the right one, restarts.
    match h.req(&mut u, &Message::Reset { boot_id: boot.wrapping_add(1) }) {
        Message::Nak { reason: NakReason::Mismatch, detail, .. } => assert_eq!(detail, boot as u32),
        m => panic!("{m:?}"),
    }
    assert!(matches!(h.req(&mut u, &Message::Reset { boot_id: boot }), Message::ResetAck { .. }));
    u.advance_to(u.now_us() + 3_000_000);
    let (s, p, f, boot2) = status(&mut u, &mut h);
    assert_eq!((s, p, f), (DeviceState::Idle, 0, Faults(0)));
    assert_ne!(boot, boot2);
}

#[test]
fn power_cycle_goes_silent_then_restarts_with_a_new_boot() {
    let (mut u, mut h) = unit("power_cycle_at=5");
    let (_, _, _, boot) = status(&mut u, &mut h);
    let _ = h.req(&mut u, &Message::StartRun { run_id: 1 });
    u.advance_to(5_500_000);
    assert!(u.receive(&h.frame(&Message::Status)).is_empty(), "silent while off");
    u.advance_to(9_000_000);
    let (s, _, f, boot2) = status(&mut u, &mut h);
    assert_eq!(s, DeviceState::Idle);
    assert!(f.has(Faults::UNEXPECTED_RESET));
    assert_ne!(boot, boot2);
    match h.req(&mut u, &Message::Status) {
        Message::StatusReply { run_id, next_index, .. } => assert_eq!((run_id, next_index), (0, 0)),
        m => panic!("{m:?}"),
    }
}

#[test]
fn bump_steps_the_attitude_and_shows_in_the_data() {
    let (mut u, mut h) = unit("bump_at=8,bump_az=0.5,bump_tilt=0.2");
    let before = u.truth();
    let Message::StartRunAck { first_index, .. } = h.req(&mut u, &Message::StartRun { run_id: 1 })
    else {
        panic!()
    };
    u.advance_to(14_000_000);
    let after = u.truth();
    assert!(((after.heading_rad - before.heading_rad).to_degrees() - 0.5).abs() < 1e-12);
    let mut samples = vec![];
    let mut from = first_index;
    loop {
        let Message::Samples(b) =
            h.req(&mut u, &Message::ReadSamples { from_index: from, max_count: 8 })
        else {
            panic!()
        };
        if b.as_slice().is_empty() {
            break;
        }
        from += b.as_slice().len() as u32;
        samples.extend_from_slice(b.as_slice());
    }
    let early = samples[100].accel_a as f64 * 1e-7;
    let late = samples[samples.len() - 100].accel_a as f64 * 1e-7;
    assert!((late - early).abs() > 1e-3, "a 0.2° tilt step is 3.5e-3 g");
}

#[test]
fn line_faults_damage_drop_insert_and_are_seeded() {
    use gyrocompass::sim::line::{Fate, LineFaults};
    let sc = Scenario::parse("ber=0.01,drop=0.01,insert=0.01,lose=0.2,late=0.2,seed=4").unwrap();
    let bytes: Vec<u8> = (0..=255u8).cycle().take(20_000).collect();
    let mut a = LineFaults::new(&sc);
    let mut b = LineFaults::new(&sc);
    let da = a.damage(&bytes);
    assert_eq!(da, b.damage(&bytes), "same seed, same faults");
    assert_ne!(*da, *bytes);
    let flipped = da.iter().zip(&bytes).filter(|(x, y)| x != y).count();
    assert!(flipped > 100);
    let (mut lost, mut late) = (0, 0);
    for _ in 0..1000 {
        match a.reply(bytes[..20].to_vec()) {
            Fate::Lost => lost += 1,
            Fate::Deliver(d, _) if d > 0 => late += 1,
            _ => {}
        }
    }
    assert!((150..250).contains(&lost), "lost {lost}");
    assert!((120..220).contains(&late), "late {late}");
}

#[test]
fn ping_echoes_its_token_with_the_uptime_in_every_state() {
    let (mut u, mut h) = unit("clutch_fail=3");
    let pong = |u: &mut SimUnit, h: &mut Host, token| match h.req(u, &Message::Ping { token }) {
        Message::Pong { token: t, uptime_us } => {
            assert_eq!(t, token);
            uptime_us
        }
        m => panic!("{m:?}"),
    };
    let t0 = pong(&mut u, &mut h, 7);
    u.advance_to(3_100_000);
    let t1 = pong(&mut u, &mut h, 8);
    assert_eq!(t1 - t0, 1_000_000, "the unit's own clock");
    // Rotating, then faulted (the clutch fails at 3): PING still answers.
    h.req(&mut u, &Message::Rotate { position: 3 });
    pong(&mut u, &mut h, 9);
    u.advance_to(20_000_000);
    assert_eq!(status(&mut u, &mut h).0, DeviceState::Fault);
    pong(&mut u, &mut h, u32::MAX);
}

/// The in-process unit with every RESET_ACK lost on its way to the host.
struct LoseResetAck(
    gyrocompass::transport::sim::SimTransport,
    std::sync::Arc<std::sync::atomic::AtomicUsize>,
);

impl gyrocompass::transport::Transport for LoseResetAck {
    fn send(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.0.send(bytes)
    }
    fn recv(&mut self, buf: &mut [u8], timeout: std::time::Duration) -> std::io::Result<usize> {
        let n = self.0.recv(buf, timeout)?;
        // Drop a frame carrying RESET_ACK (type 0x87 in its COBS-encoded header).
        let frame: Vec<u8> = buf[..n].to_vec();
        let mut d = Decoder::new();
        let is_ack = frame
            .iter()
            .filter_map(|&b| d.push(b))
            .filter_map(|r| r.ok())
            .any(|f| f.header.msg_type == MsgType::ResetAck as u8);
        if is_ack {
            self.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return Ok(0);
        }
        Ok(n)
    }
    fn idle(&mut self, d: std::time::Duration) {
        self.0.idle(d)
    }
    fn clock(&self) -> std::time::Duration {
        self.0.clock()
    }
    fn describe(&self) -> String {
        "sim, RESET_ACK lost".into()
    }
}

#[test]
fn a_lost_reset_ack_ends_in_success_with_the_unit_ready() {
    use gyrocompass::device::Device;
    use gyrocompass::link::Link;
    let sc = Scenario::parse("seed=2").unwrap();
    let lost = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let t = LoseResetAck(gyrocompass::transport::sim::SimTransport::new(&sc, 55.7), lost.clone());
    let mut dev = Device::new(Link::new(Box::new(t), 1));
    dev.identify().unwrap();
    let st = dev.wait_ready().unwrap();
    let new = dev.reset(st.boot_id).expect("the reset happened; only its ACK was lost");
    assert_ne!(new, st.boot_id);
    let after = dev.status().unwrap();
    assert_eq!((after.state.as_str(), after.boot_id), ("idle", new));
    assert!(lost.load(std::sync::atomic::Ordering::Relaxed) >= 1, "a RESET_ACK was lost");
}
