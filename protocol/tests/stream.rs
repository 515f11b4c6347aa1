//! The decoder against hostile streams: garbage, chunking, bit flips, truncation.

mod common;

use common::*;
use gyrocompass_protocol::*;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn frame_of(seq: u8, msg: &Message) -> Vec<u8> {
    let mut out = [0u8; MAX_WIRE];
    let n = encode_message(1, seq, msg, &mut out).unwrap();
    out[..n].to_vec()
}

fn decode_all(stream: &[u8], chunks: &mut dyn FnMut() -> usize) -> (Vec<(u8, Message)>, usize) {
    let mut d = Decoder::new();
    let mut ok = Vec::new();
    let mut errors = 0;
    let mut i = 0;
    while i < stream.len() {
        let n = chunks().max(1).min(stream.len() - i);
        for &b in &stream[i..i + n] {
            match d.push(b) {
                Some(Ok(f)) => match Message::from_frame(&f) {
                    Ok(m) => ok.push((f.header.seq, m)),
                    Err(_) => errors += 1,
                },
                Some(Err(_)) => errors += 1,
                None => {}
            }
        }
        i += n;
    }
    (ok, errors)
}

/// A long stream of valid frames with garbage between them is decoded whole, byte
/// by byte and in random chunk sizes, every valid frame recovered exactly once.
#[test]
fn garbage_stream_recovers_every_frame_exactly_once() {
    let mut rng = ChaCha8Rng::seed_from_u64(20261213);
    let ex = examples();
    let mut stream = Vec::new();
    let mut sent = Vec::new();
    for i in 0..3000u32 {
        let (_, _, msg) = &ex[rng.gen_range(0..ex.len())];
        let seq = (i % 256) as u8;
        stream.extend(frame_of(seq, msg));
        sent.push((seq, msg.clone()));
        // Garbage of every kind: random bytes, runs with and without zeros, an
        // overlong run, and a frame cut in half.
        match rng.gen_range(0..6) {
            0 => {}
            1 => stream.extend((0..rng.gen_range(1..40)).map(|_| rng.gen::<u8>())),
            2 => stream.extend((0..rng.gen_range(1..20)).map(|_| rng.gen_range(1..=255u8))),
            3 => stream.extend(std::iter::repeat_n(0x55u8, 300)),
            4 => {
                let f = frame_of(7, &ex[0].2);
                stream.extend(&f[..f.len() / 2]);
            }
            _ => stream.extend([0, 0, 0]),
        }
    }
    let (whole, _) = decode_all(&stream, &mut || usize::MAX);
    let (bytewise, _) = decode_all(&stream, &mut || 1);
    let mut r2 = ChaCha8Rng::seed_from_u64(5);
    let (chunked, _) = decode_all(&stream, &mut || r2.gen_range(1..300));
    for got in [whole, bytewise, chunked] {
        assert_eq!(got, sent);
    }
}

/// Every single-bit and every double-bit flip of a frame is detected (never
/// delivered as a valid frame).
#[test]
fn every_single_and_double_bit_flip_is_detected() {
    for (name, seq, msg) in examples() {
        let f = frame_of(seq, &msg);
        let bits = f.len() * 8;
        let check = |g: &[u8]| {
            let (ok, _) = decode_all(g, &mut || usize::MAX);
            // A flip may split the frame at a new zero; nothing may verify.
            assert!(ok.is_empty(), "{name}: corrupted frame delivered: {}", hex(g));
        };
        for i in 0..bits {
            let mut g = f.clone();
            g[i / 8] ^= 1 << (i % 8);
            check(&g);
        }
        // Every pair of bits, over every example frame (the longest is 74 bytes:
        // 175 000 pairs).
        for i in 0..bits {
            for j in (i + 1)..bits {
                let mut g = f.clone();
                g[i / 8] ^= 1 << (i % 8);
                g[j / 8] ^= 1 << (j % 8);
                check(&g);
            }
        }
    }
}

/// A frame cut at any byte offset and followed by the next frame's delimiter is
/// rejected, and the next frame still arrives.
#[test]
fn truncation_at_every_offset_is_rejected() {
    for (name, seq, msg) in examples() {
        let f = frame_of(seq, &msg);
        let next = frame_of(99, &Message::Status);
        for cut in 1..f.len() - 1 {
            let mut s = f[..cut].to_vec();
            s.extend(&next);
            let (ok, _) = decode_all(&s, &mut || usize::MAX);
            assert_eq!(ok, vec![(99, Message::Status)], "{name} cut at {cut}");
        }
    }
}

#[test]
fn wrong_version_and_bad_layouts_are_typed_errors() {
    let mut out = [0u8; MAX_WIRE];
    let h = Header { version: 2, address: 1, msg_type: 1, seq: 0 };
    let n = encode_frame(h, &[], &mut out).unwrap();
    let mut d = Decoder::new();
    let r: Vec<_> = out[..n].iter().filter_map(|&b| d.push(b)).collect();
    assert_eq!(r, vec![Err(DecodeError::Version(2))]);
    assert_eq!(Message::decode(0x42, &[]), Err(MessageError::UnknownType(0x42)));
    assert_eq!(Message::decode(0x03, &[1, 2]), Err(MessageError::Length { msg_type: 3, got: 2 }));
    let mut samples = vec![9u8];
    samples.extend([0u8; 270]);
    assert!(matches!(Message::decode(0x86, &samples), Err(MessageError::Field { .. })));
    assert!(matches!(Message::decode(0xFF, &[3, 99, 0, 0, 0, 0]), Err(MessageError::Field { .. })));
}

#[test]
fn a_minor_revision_may_extend_replies_but_never_requests_or_samples() {
    // docs/protocol.md §9, rules V2 and V3.
    let mut buf = [0u8; MAX_PAYLOAD];
    let pong = Message::Pong { token: 7, uptime_us: 1_000_000 };
    let n = pong.encode_payload(&mut buf);
    let mut longer = buf[..n].to_vec();
    longer.extend([0xAB, 0xCD]);
    assert_eq!(
        Message::decode(0x89, &longer),
        Ok(pong),
        "extra bytes after a reply's layout are ignored"
    );
    assert!(Message::decode(0x89, &buf[..n - 1]).is_err(), "a short reply is still refused");
    // NAK is a fixed-layout reply too (revision 1.1 settles it): it may grow.
    let nak = Message::Nak {
        request_type: 3,
        reason: gyrocompass_protocol::NakReason::WrongState,
        detail: 3,
    };
    let n = nak.encode_payload(&mut buf);
    let mut longer = buf[..n].to_vec();
    longer.push(0x01);
    assert_eq!(
        Message::decode(gyrocompass_protocol::MsgType::Nak as u8, &longer),
        Ok(nak),
        "a NAK longer than its layout is read as the NAK it begins with"
    );
    // A longer request is refused: the unit answers it NAK BAD_LENGTH.
    assert_eq!(
        Message::decode(0x09, &[1, 2, 3, 4, 5]),
        Err(MessageError::Length { msg_type: 9, got: 5 })
    );
    // SAMPLES records stay 30 bytes: one more byte is a length error.
    let mut samples = vec![0u8];
    samples.push(0);
    assert!(Message::decode(0x86, &samples).is_err());
}

#[test]
fn fuzz_finds_stay_fixed() {
    // Named regression inputs for the decoder (see protocol/fuzz/README.md); each
    // once looked risky: COBS codes pointing past the end, 0xFF runs, lone codes.
    let cases: [&[u8]; 5] = [
        &[0x00, 0x05, 0x01, 0x00],
        &[0xFF; 600],
        &[0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x00],
        &[0x00, 0xFF, 0x00],
        &[0x09, 0x01, 0x01, 0x86, 0x00, 0x09, 0x00],
    ];
    for c in cases {
        let (ok, _) = decode_all(c, &mut || 1);
        assert!(ok.is_empty());
    }
}

fn arb_sample() -> impl Strategy<Value = Sample> {
    (any::<u32>(), any::<u64>(), any::<i64>(), any::<i32>(), any::<i32>(), any::<i16>()).prop_map(
        |(index, time_us, gyro_pulses, accel_a, accel_b, temp_cdeg)| Sample {
            index,
            time_us,
            gyro_pulses,
            accel_a,
            accel_b,
            temp_cdeg,
        },
    )
}

fn arb_message() -> impl Strategy<Value = Message> {
    let states = prop_oneof![
        Just(DeviceState::Booting),
        Just(DeviceState::Idle),
        Just(DeviceState::Rotating),
        Just(DeviceState::Accumulating),
        Just(DeviceState::Fault),
        Just(DeviceState::SelfTest),
    ];
    let reasons = prop_oneof![
        Just(NakReason::UnknownType),
        Just(NakReason::BadLength),
        Just(NakReason::OutOfRange),
        Just(NakReason::WrongState),
        Just(NakReason::Overwritten),
        Just(NakReason::Faulted),
        Just(NakReason::Mismatch),
    ];
    prop_oneof![
        Just(Message::Identify),
        Just(Message::Status),
        Just(Message::SelfTest),
        any::<u8>().prop_map(|position| Message::Rotate { position }),
        any::<u16>().prop_map(|run_id| Message::StartRun { run_id }),
        any::<u16>().prop_map(|run_id| Message::StopRun { run_id }),
        (any::<u32>(), any::<u8>())
            .prop_map(|(from_index, max_count)| Message::ReadSamples { from_index, max_count }),
        any::<u16>().prop_map(|boot_id| Message::Reset { boot_id }),
        any::<u16>().prop_map(|boot_id| Message::ResetAck { boot_id }),
        (
            any::<u8>(),
            any::<[u8; 12]>(),
            any::<u32>(),
            any::<[u8; 3]>(),
            (any::<u32>(), any::<u32>(), any::<u32>(), any::<u32>(), any::<u32>()),
            any::<u8>()
        )
            .prop_map(|(pv, model, serial, firmware, (pw, al, enc, sp, rc), positions)| {
                Message::IdentifyReply {
                    protocol_version: pv,
                    model,
                    serial,
                    firmware,
                    pulse_weight_narcsec: pw,
                    accel_lsb_ng: al,
                    encoder_counts_per_rev: enc,
                    sample_period_us: sp,
                    ring_capacity: rc,
                    positions,
                }
            }),
        (
            states,
            any::<[u8; 2]>(),
            any::<u16>(),
            any::<u32>(),
            any::<[i16; 2]>(),
            any::<[u16; 3]>(),
            any::<[u32; 2]>(),
            any::<u64>()
        )
            .prop_map(|(state, pt, run_id, enc, temps, sfb, idx, up)| {
                Message::StatusReply {
                    state,
                    position: pt[0],
                    target: pt[1],
                    run_id,
                    encoder_counts: enc,
                    gyro_temp_cdeg: temps[0],
                    board_temp_cdeg: temps[1],
                    supply_mv: sfb[0],
                    faults: Faults(sfb[1]),
                    boot_id: sfb[2],
                    oldest_index: idx[0],
                    next_index: idx[1],
                    uptime_us: up,
                }
            }),
        (any::<u8>(), any::<u16>(), any::<u64>()).prop_map(|(target, eta_ms, lock_at_us)| {
            Message::RotateAck { target, eta_ms, lock_at_us }
        }),
        (any::<u16>(), any::<u32>())
            .prop_map(|(run_id, first_index)| Message::StartRunAck { run_id, first_index }),
        (any::<u16>(), any::<u32>(), any::<u32>()).prop_map(|(run_id, first_index, end_index)| {
            Message::StopRunAck { run_id, first_index, end_index }
        }),
        proptest::collection::vec(arb_sample(), 0..=MAX_SAMPLES_PER_REPLY)
            .prop_map(|v| Message::Samples(SampleBatch::from_slice(&v).unwrap())),
        (any::<u16>(), any::<u16>())
            .prop_map(|(f, duration_ms)| Message::SelfTestReply { failed: Faults(f), duration_ms }),
        (any::<u8>(), reasons, any::<u32>()).prop_map(|(request_type, reason, detail)| {
            Message::Nak { request_type, reason, detail }
        }),
    ]
}

#[test]
fn cobs_by_runs_at_the_254_byte_group_edges() {
    // Runs of non-zero bytes around a full group (254), with and without zeros.
    for len in [0, 1, 253, 254, 255, 256, 507, 508, 509, 510, 700] {
        for tail in [vec![], vec![0u8], vec![0, 0], vec![0, 5]] {
            let raw: Vec<u8> = (0..len).map(|i| (i % 255 + 1) as u8).chain(tail.clone()).collect();
            let mut ours = vec![0u8; raw.len() + raw.len() / 254 + 2];
            let mut theirs = ours.clone();
            let n = cobs_encode(&raw, &mut ours);
            let m = cobs::encode(&raw, &mut theirs);
            assert_eq!(&ours[..n], &theirs[..m], "len {len} tail {tail:?}");
            let mut back = vec![0u8; raw.len() + 2];
            assert_eq!(cobs_decode(&ours[..n], &mut back), Some(raw.len()), "len {len}");
            assert_eq!(&back[..raw.len()], &raw[..]);
            let mut inplace = ours[..n].to_vec();
            assert_eq!(cobs_decode_in_place(&mut inplace), Some(raw.len()), "len {len}");
            assert_eq!(&inplace[..raw.len()], &raw[..]);
        }
    }
}

proptest! {
    #[test]
    fn every_message_round_trips(msg in arb_message(), seq in any::<u8>(), addr in 1u8..=247) {
        let mut out = [0u8; MAX_WIRE];
        let n = encode_message(addr, seq, &msg, &mut out).unwrap();
        prop_assert!(n <= MAX_WIRE);
        // Its length is known without encoding it (the in-process exchange's line time).
        prop_assert_eq!(msg.wire_len(), n);
        let mut d = Decoder::new();
        let frames: Vec<_> = out[..n].iter().filter_map(|&b| d.push(b)).collect();
        prop_assert_eq!(frames.len(), 1);
        let f = frames[0].clone().unwrap();
        prop_assert_eq!(f.header.seq, seq);
        prop_assert_eq!(f.header.address, addr);
        prop_assert_eq!(Message::from_frame(&f).unwrap(), msg);
    }

    #[test]
    fn cobs_by_runs_is_the_cobs_crate_byte_by_byte(
        raw in proptest::collection::vec(prop_oneof![1 => Just(0u8), 4 => 1u8..=255], 0..=700),
        junk in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        // Encoding: the same bytes as the crate's encoder.
        let mut ours = vec![0u8; raw.len() + raw.len() / 254 + 2];
        let mut theirs = ours.clone();
        let n = cobs_encode(&raw, &mut ours);
        let m = cobs::encode(&raw, &mut theirs);
        prop_assert_eq!(&ours[..n], &theirs[..m]);
        // Decoding: the same frame, or a refusal where the crate refuses, on the
        // encoding and on any bytes without a zero.
        for src in [ours[..n].to_vec(), junk.iter().map(|&b| b.max(1)).collect()] {
            let mut a = [0u8; 1024];
            let mut b = [0u8; 1024];
            let ra = cobs_decode(&src, &mut a);
            let rb = cobs::decode(&src, &mut b).ok().map(|r| r.frame_size());
            prop_assert_eq!(ra, rb);
            if let Some(k) = ra {
                prop_assert_eq!(&a[..k], &b[..k]);
            }
            let mut inplace = src.clone();
            let rc = cobs_decode_in_place(&mut inplace);
            prop_assert_eq!(rc, rb);
            if let Some(k) = rc {
                prop_assert_eq!(&inplace[..k], &b[..k]);
            }
        }
    }

    #[test]
    fn pushing_slices_is_pushing_bytes(
        frames in proptest::collection::vec((arb_message(), any::<u8>()), 0..6),
        junk in proptest::collection::vec(any::<u8>(), 0..600),
        cuts in proptest::collection::vec(1usize..300, 1..20),
    ) {
        // Frames, garbage and overlong runs, cut into arbitrary chunks.
        let mut stream = vec![];
        for (i, (m, seq)) in frames.iter().enumerate() {
            stream.extend(frame_of(*seq, m));
            stream.extend(&junk[..(junk.len() * i / 6).min(junk.len())]);
        }
        stream.extend(std::iter::repeat_n(7u8, 300));
        stream.push(0);
        let mut d = Decoder::new();
        let by_byte: Vec<_> = stream.iter().filter_map(|&b| d.push(b)).collect();
        let mut d = Decoder::new();
        let mut by_slice = vec![];
        let mut at = 0;
        let mut k = 0;
        while at < stream.len() {
            let end = (at + cuts[k % cuts.len()]).min(stream.len());
            k += 1;
            let mut rest = &stream[at..end];
            while !rest.is_empty() {
                let (n, r) = d.push_slice(rest);
                prop_assert!(n >= 1 && n <= rest.len());
                by_slice.extend(r);
                rest = &rest[n..];
            }
            at = end;
        }
        prop_assert_eq!(by_byte, by_slice);
    }

    #[test]
    fn decoder_never_panics_on_any_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let mut d = Decoder::new();
        for b in bytes {
            if let Some(Ok(f)) = d.push(b) {
                let _ = Message::from_frame(&f);
            }
            prop_assert!(d.pending() <= MAX_ENCODED);
        }
    }
}
