//! Shared test helpers: the catalogue's example messages and an independent CRC.
#![allow(dead_code)]

use gyrocompass_protocol::{DeviceState, Faults, Message, NakReason, Sample, SampleBatch};

/// Bitwise CRC-32C (reflected poly 0x82F63B78), written from the definition and
/// sharing no code with the `crc` crate the codec uses.
pub fn crc32c_bitwise(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0x82F6_3B78 } else { crc >> 1 };
        }
    }
    !crc
}

/// COBS decode written from the definition, for checking frames independently.
pub fn cobs_decode_reference(enc: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < enc.len() {
        let code = enc[i] as usize;
        if code == 0 || i + code > enc.len() {
            return None;
        }
        out.extend_from_slice(&enc[i + 1..i + code]);
        i += code;
        if code != 0xFF && i < enc.len() {
            out.push(0);
        }
    }
    Some(out)
}

pub fn model(s: &str) -> [u8; 12] {
    let mut m = [0u8; 12];
    m[..s.len()].copy_from_slice(s.as_bytes());
    m
}

/// One example of every message type, named as in docs/protocol.md, with the
/// sequence number used for it there. The unit address is 1 throughout.
pub fn examples() -> Vec<(&'static str, u8, Message)> {
    let s0 = Sample {
        index: 1000,
        time_us: 10_010_000,
        gyro_pulses: 123_456,
        accel_a: 261_769,
        accel_b: -122_164,
        temp_cdeg: 2150,
    };
    let s1 = Sample { index: 1001, time_us: 10_020_000, gyro_pulses: 123_457, ..s0 };
    vec![
        ("IDENTIFY", 1, Message::Identify),
        ("STATUS", 2, Message::Status),
        ("ROTATE", 3, Message::Rotate { position: 4 }),
        ("START_RUN", 4, Message::StartRun { run_id: 17 }),
        ("STOP_RUN", 5, Message::StopRun { run_id: 17 }),
        ("READ_SAMPLES", 6, Message::ReadSamples { from_index: 1000, max_count: 8 }),
        ("RESET", 7, Message::Reset { boot_id: 0x2A01 }),
        ("SELF_TEST", 8, Message::SelfTest),
        ("PING", 9, Message::Ping { token: 0xC0FFEE }),
        (
            "IDENTIFY_REPLY",
            1,
            Message::IdentifyReply {
                protocol_version: 1,
                model: model("9A184-SIM"),
                serial: 184_007,
                firmware: [1, 0, 0],
                pulse_weight_narcsec: 820_000_000,
                accel_lsb_ng: 100,
                encoder_counts_per_rev: 1 << 21,
                sample_period_us: 10_000,
                ring_capacity: 8192,
                positions: 16,
            },
        ),
        (
            "STATUS_REPLY",
            2,
            Message::StatusReply {
                state: DeviceState::Idle,
                position: 4,
                target: 4,
                run_id: 0,
                encoder_counts: 524_288,
                gyro_temp_cdeg: 2150,
                board_temp_cdeg: 3020,
                supply_mv: 27_000,
                faults: Faults(0),
                boot_id: 0x2A01,
                oldest_index: 0,
                next_index: 1000,
                uptime_us: 12_500_000,
            },
        ),
        ("ROTATE_ACK", 3, Message::RotateAck { target: 4, eta_ms: 4500, lock_at_us: 17_000_000 }),
        ("START_RUN_ACK", 4, Message::StartRunAck { run_id: 17, first_index: 1000 }),
        (
            "STOP_RUN_ACK",
            5,
            Message::StopRunAck { run_id: 17, first_index: 1000, end_index: 24_000 },
        ),
        ("SAMPLES", 6, Message::Samples(SampleBatch::from_slice(&[s0, s1]).unwrap())),
        ("RESET_ACK", 7, Message::ResetAck { boot_id: 0x2A01 }),
        ("SELF_TEST_REPLY", 8, Message::SelfTestReply { failed: Faults(0), duration_ms: 500 }),
        ("PONG", 9, Message::Pong { token: 0xC0FFEE, uptime_us: 12_500_000 }),
        ("NAK", 3, Message::Nak { request_type: 0x03, reason: NakReason::WrongState, detail: 3 }),
    ]
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" ")
}

pub fn unhex(s: &str) -> Vec<u8> {
    s.split_whitespace().map(|t| u8::from_str_radix(t, 16).expect("hex byte")).collect()
}
