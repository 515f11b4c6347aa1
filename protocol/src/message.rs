//! The message catalogue of `docs/protocol.md` §5: typed requests and replies.
//!
//! All multi-byte fields are little-endian. Every raw field carries its unit in its
//! name (`_us`, `_mv`, `_cdeg` = 0.01 °C, `_narcsec` = 1e-9 arcsec, `_ng` = 1e-9 g);
//! conversion to physical units is the host's job, with the scale factors that
//! [`Message::IdentifyReply`] reports.

use core::fmt;

use crate::frame::{encode_frame, EncodeError, Header, RawFrame, MAX_PAYLOAD, PROTOCOL_VERSION};

/// Message type codes. Requests have bit 7 clear; a reply's code is its request's
/// with bit 7 set; [`MsgType::Nak`] answers any request that was not carried out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
#[allow(missing_docs)]
pub enum MsgType {
    Identify = 0x01,
    Status = 0x02,
    Rotate = 0x03,
    StartRun = 0x04,
    StopRun = 0x05,
    ReadSamples = 0x06,
    Reset = 0x07,
    SelfTest = 0x08,
    IdentifyReply = 0x81,
    StatusReply = 0x82,
    RotateAck = 0x83,
    StartRunAck = 0x84,
    StopRunAck = 0x85,
    Samples = 0x86,
    ResetAck = 0x87,
    SelfTestReply = 0x88,
    Nak = 0xFF,
}

impl MsgType {
    /// Every message type, in catalogue order.
    pub const ALL: [MsgType; 17] = [
        MsgType::Identify,
        MsgType::Status,
        MsgType::Rotate,
        MsgType::StartRun,
        MsgType::StopRun,
        MsgType::ReadSamples,
        MsgType::Reset,
        MsgType::SelfTest,
        MsgType::IdentifyReply,
        MsgType::StatusReply,
        MsgType::RotateAck,
        MsgType::StartRunAck,
        MsgType::StopRunAck,
        MsgType::Samples,
        MsgType::ResetAck,
        MsgType::SelfTestReply,
        MsgType::Nak,
    ];

    /// The type for a code, if the catalogue has one.
    pub fn from_code(code: u8) -> Option<MsgType> {
        MsgType::ALL.iter().copied().find(|t| *t as u8 == code)
    }

    /// True for host → unit messages.
    pub fn is_request(self) -> bool {
        (self as u8) & 0x80 == 0
    }

    /// The catalogue name, as in `docs/protocol.md`.
    pub fn name(self) -> &'static str {
        match self {
            MsgType::Identify => "IDENTIFY",
            MsgType::Status => "STATUS",
            MsgType::Rotate => "ROTATE",
            MsgType::StartRun => "START_RUN",
            MsgType::StopRun => "STOP_RUN",
            MsgType::ReadSamples => "READ_SAMPLES",
            MsgType::Reset => "RESET",
            MsgType::SelfTest => "SELF_TEST",
            MsgType::IdentifyReply => "IDENTIFY_REPLY",
            MsgType::StatusReply => "STATUS_REPLY",
            MsgType::RotateAck => "ROTATE_ACK",
            MsgType::StartRunAck => "START_RUN_ACK",
            MsgType::StopRunAck => "STOP_RUN_ACK",
            MsgType::Samples => "SAMPLES",
            MsgType::ResetAck => "RESET_ACK",
            MsgType::SelfTestReply => "SELF_TEST_REPLY",
            MsgType::Nak => "NAK",
        }
    }
}

/// The unit's state machine (STATUS_REPLY `state`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
pub enum DeviceState {
    /// After power-up or reset: homing the platform to position 0, gyro starting.
    Booting = 0,
    /// Platform locked at a position, no run active.
    Idle = 1,
    /// Platform turning (clutch released) toward `target`.
    Rotating = 2,
    /// A run is active: samples are being stored in the ring buffer.
    Accumulating = 3,
    /// A fault stops motion and runs; see `faults`. Cleared by RESET.
    Fault = 4,
    /// SELF_TEST is executing.
    SelfTest = 5,
}

impl DeviceState {
    fn from_code(code: u8) -> Option<DeviceState> {
        Some(match code {
            0 => DeviceState::Booting,
            1 => DeviceState::Idle,
            2 => DeviceState::Rotating,
            3 => DeviceState::Accumulating,
            4 => DeviceState::Fault,
            5 => DeviceState::SelfTest,
            _ => return None,
        })
    }
}

/// Why a request was refused (NAK `reason`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
pub enum NakReason {
    /// The message type is not a request this firmware knows.
    UnknownType = 1,
    /// The payload length does not match the request's layout.
    BadLength = 2,
    /// A field is out of its valid range (`detail` = the offending value).
    OutOfRange = 3,
    /// The request is not allowed in the present state (`detail` = state code).
    WrongState = 4,
    /// READ_SAMPLES asked for samples already overwritten (`detail` = oldest index held).
    Overwritten = 5,
    /// A fault prevents the request (`detail` = fault bits).
    Faulted = 6,
    /// STOP_RUN or RESET named a run or boot that is not the present one (`detail` = present one).
    Mismatch = 7,
}

impl NakReason {
    fn from_code(code: u8) -> Option<NakReason> {
        Some(match code {
            1 => NakReason::UnknownType,
            2 => NakReason::BadLength,
            3 => NakReason::OutOfRange,
            4 => NakReason::WrongState,
            5 => NakReason::Overwritten,
            6 => NakReason::Faulted,
            7 => NakReason::Mismatch,
            _ => return None,
        })
    }

    /// The catalogue name.
    pub fn name(self) -> &'static str {
        match self {
            NakReason::UnknownType => "UNKNOWN_TYPE",
            NakReason::BadLength => "BAD_LENGTH",
            NakReason::OutOfRange => "OUT_OF_RANGE",
            NakReason::WrongState => "WRONG_STATE",
            NakReason::Overwritten => "OVERWRITTEN",
            NakReason::Faulted => "FAULTED",
            NakReason::Mismatch => "MISMATCH",
        }
    }
}

/// Fault bits (STATUS_REPLY `faults`, SELF_TEST_REPLY `failed`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Faults(pub u16);

impl Faults {
    /// The gyro is not lasing (no beat signal).
    pub const GYRO: u16 = 1 << 0;
    /// The clutch did not lock at the target position.
    pub const CLUTCH: u16 = 1 << 1;
    /// The encoder disagrees with the commanded position by more than 0.5°.
    pub const ENCODER: u16 = 1 << 2;
    /// Accelerometer A (along the SA) out of range or silent.
    pub const ACCEL_A: u16 = 1 << 3;
    /// Accelerometer B (across the SA) out of range or silent.
    pub const ACCEL_B: u16 = 1 << 4;
    /// Supply voltage outside 10.5–15 V (gyro) / 22–30 V (unit).
    pub const SUPPLY: u16 = 1 << 5;
    /// A temperature outside −55…+60 °C.
    pub const TEMPERATURE: u16 = 1 << 6;
    /// The ring buffer overwrote samples of the active run before they were read.
    pub const OVERRUN: u16 = 1 << 7;
    /// The unit restarted without a RESET request (power dip, watchdog).
    pub const UNEXPECTED_RESET: u16 = 1 << 8;
    /// Names of the bits, in bit order.
    pub const NAMES: [(u16, &'static str); 9] = [
        (Self::GYRO, "gyro"),
        (Self::CLUTCH, "clutch"),
        (Self::ENCODER, "encoder"),
        (Self::ACCEL_A, "accel_a"),
        (Self::ACCEL_B, "accel_b"),
        (Self::SUPPLY, "supply"),
        (Self::TEMPERATURE, "temperature"),
        (Self::OVERRUN, "overrun"),
        (Self::UNEXPECTED_RESET, "unexpected_reset"),
    ];

    /// True if no bit is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// True if `bit` is set.
    pub fn has(self, bit: u16) -> bool {
        self.0 & bit != 0
    }

    /// The names of the set bits (unknown bits are shown as `bitN`).
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        const UNKNOWN: [&str; 16] = [
            "bit0", "bit1", "bit2", "bit3", "bit4", "bit5", "bit6", "bit7", "bit8", "bit9",
            "bit10", "bit11", "bit12", "bit13", "bit14", "bit15",
        ];
        (0..16u16).filter(move |i| self.0 & (1 << i) != 0).map(|i| {
            Faults::NAMES
                .iter()
                .find(|(b, _)| *b == 1 << i)
                .map(|(_, n)| *n)
                .unwrap_or(UNKNOWN[i as usize])
        })
    }
}

/// One record of the unit's ring buffer (30 bytes on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Sample {
    /// Sample index since boot; consecutive samples differ by one.
    pub index: u32,
    /// Device time at the end of the sample period, µs since boot.
    pub time_us: u64,
    /// Cumulative gyro pulse count since boot (one pulse = `pulse_weight_narcsec`);
    /// signed, positive for rotation about the SA in the right-hand sense.
    pub gyro_pulses: i64,
    /// Accelerometer A (along the SA), mean over the sample period, LSB = `accel_lsb_ng`.
    pub accel_a: i32,
    /// Accelerometer B (across the SA in the platform plane), same scale.
    pub accel_b: i32,
    /// Gyro temperature, 0.01 °C.
    pub temp_cdeg: i16,
}

/// Bytes of one [`Sample`] record.
pub const SAMPLE_RECORD_LEN: usize = 30;
/// Most samples one SAMPLES reply carries: 1 + 8 × 30 = 241 ≤ 244 bytes.
pub const MAX_SAMPLES_PER_REPLY: usize = 8;

/// Up to [`MAX_SAMPLES_PER_REPLY`] samples, without an allocator.
#[derive(Clone, Copy, Default)]
pub struct SampleBatch {
    len: u8,
    items: [Sample; MAX_SAMPLES_PER_REPLY],
}

impl SampleBatch {
    /// A batch of the given samples; `None` if more than [`MAX_SAMPLES_PER_REPLY`].
    pub fn from_slice(samples: &[Sample]) -> Option<SampleBatch> {
        if samples.len() > MAX_SAMPLES_PER_REPLY {
            return None;
        }
        let mut b = SampleBatch::default();
        b.items[..samples.len()].copy_from_slice(samples);
        b.len = samples.len() as u8;
        Some(b)
    }

    /// The samples.
    pub fn as_slice(&self) -> &[Sample] {
        &self.items[..self.len as usize]
    }
}

impl PartialEq for SampleBatch {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}
impl Eq for SampleBatch {}

impl fmt::Debug for SampleBatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

/// Every message of the catalogue, with its fields.
///
/// `Samples` makes the enum ~250 bytes: boxing it would need an allocator, which
/// this `no_std` crate does without; a message is built, sent and dropped.
#[derive(Debug, Clone, PartialEq, Eq)]
#[allow(missing_docs, clippy::large_enum_variant)]
pub enum Message {
    /// Ask who the unit is. Allowed in every state.
    Identify,
    /// Ask for the unit's state. Allowed in every state.
    Status,
    /// Turn the platform to an absolute position 0–15. Completion shows in STATUS.
    Rotate {
        position: u8,
    },
    /// Start storing samples under run id `run_id` (1–65535).
    StartRun {
        run_id: u16,
    },
    /// Stop the active run `run_id`.
    StopRun {
        run_id: u16,
    },
    /// Read up to `max_count` (1–8) samples starting at index `from_index`.
    ReadSamples {
        from_index: u32,
        max_count: u8,
    },
    /// Restart the unit, if `boot_id` names its present boot.
    Reset {
        boot_id: u16,
    },
    /// Run the built-in test (about 0.5 s of device time).
    SelfTest,
    IdentifyReply {
        protocol_version: u8,
        /// ASCII, NUL-padded.
        model: [u8; 12],
        serial: u32,
        /// major, minor, patch.
        firmware: [u8; 3],
        /// Angle of one gyro pulse, 1e-9 arcsec.
        pulse_weight_narcsec: u32,
        /// Accelerometer LSB, 1e-9 g (g = local gravity as calibrated).
        accel_lsb_ng: u32,
        /// Encoder counts per platform revolution.
        encoder_counts_per_rev: u32,
        /// Sample period, µs.
        sample_period_us: u32,
        /// Ring buffer capacity, samples.
        ring_capacity: u32,
        /// Platform working positions (16).
        positions: u8,
    },
    StatusReply {
        state: DeviceState,
        /// Locked position 0–15, or 0xFF while turning or unknown.
        position: u8,
        /// Target of the last ROTATE (0–15).
        target: u8,
        /// Active run id, or 0 if none.
        run_id: u16,
        /// Encoder reading, counts from the platform zero, 0 … counts_per_rev−1.
        encoder_counts: u32,
        gyro_temp_cdeg: i16,
        board_temp_cdeg: i16,
        supply_mv: u16,
        faults: Faults,
        /// Changes at every boot; a host that sees it change knows the unit restarted.
        boot_id: u16,
        /// Oldest sample index still in the ring buffer.
        oldest_index: u32,
        /// Index the next sample will get.
        next_index: u32,
        uptime_us: u64,
    },
    RotateAck {
        target: u8,
        /// Expected time to lock, ms of device time from the request's execution.
        eta_ms: u16,
        /// Device uptime at which the platform will be locked, µs (the same in a
        /// cached reply: the host can place its dwells on the unit's own timeline).
        lock_at_us: u64,
    },
    StartRunAck {
        run_id: u16,
        first_index: u32,
    },
    StopRunAck {
        run_id: u16,
        first_index: u32,
        end_index: u32,
    },
    Samples(SampleBatch),
    ResetAck {
        boot_id: u16,
    },
    SelfTestReply {
        failed: Faults,
        duration_ms: u16,
    },
    Nak {
        request_type: u8,
        reason: NakReason,
        detail: u32,
    },
}

/// Why a verified frame's payload is not a valid message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum MessageError {
    /// The type code is not in the catalogue.
    UnknownType(u8),
    /// The payload length does not match the type's layout.
    Length {
        /// Message type code.
        msg_type: u8,
        /// Payload length received.
        got: usize,
    },
    /// A field holds a value outside its defined codes or range.
    Field {
        /// Message type code.
        msg_type: u8,
        /// Field name, as in the catalogue.
        field: &'static str,
    },
}

impl fmt::Display for MessageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MessageError::UnknownType(t) => write!(f, "unknown message type {t:#04x}"),
            MessageError::Length { msg_type, got } => {
                write!(f, "message type {msg_type:#04x} with a payload of {got} bytes does not match its layout")
            }
            MessageError::Field { msg_type, field } => {
                write!(f, "message type {msg_type:#04x}: field `{field}` holds an undefined value")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for MessageError {}

/// Little-endian reader over a payload whose length was already checked.
struct Rd<'a>(&'a [u8]);

impl Rd<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        // Lengths are checked before any read; an empty remainder yields zeros, never a panic.
        let n = N.min(self.0.len());
        a[..n].copy_from_slice(&self.0[..n]);
        self.0 = &self.0[n..];
        a
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn i16(&mut self) -> i16 {
        i16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn i64(&mut self) -> i64 {
        i64::from_le_bytes(self.take())
    }
}

/// Little-endian writer into a fixed payload buffer.
struct Wr<'a> {
    buf: &'a mut [u8; MAX_PAYLOAD],
    len: usize,
}

impl Wr<'_> {
    fn put(&mut self, bytes: &[u8]) {
        self.buf[self.len..self.len + bytes.len()].copy_from_slice(bytes);
        self.len += bytes.len();
    }
}

const IDENTIFY_REPLY_LEN: usize = 41;
const STATUS_REPLY_LEN: usize = 35;

impl Message {
    /// The message's type code.
    pub fn msg_type(&self) -> MsgType {
        match self {
            Message::Identify => MsgType::Identify,
            Message::Status => MsgType::Status,
            Message::Rotate { .. } => MsgType::Rotate,
            Message::StartRun { .. } => MsgType::StartRun,
            Message::StopRun { .. } => MsgType::StopRun,
            Message::ReadSamples { .. } => MsgType::ReadSamples,
            Message::Reset { .. } => MsgType::Reset,
            Message::SelfTest => MsgType::SelfTest,
            Message::IdentifyReply { .. } => MsgType::IdentifyReply,
            Message::StatusReply { .. } => MsgType::StatusReply,
            Message::RotateAck { .. } => MsgType::RotateAck,
            Message::StartRunAck { .. } => MsgType::StartRunAck,
            Message::StopRunAck { .. } => MsgType::StopRunAck,
            Message::Samples(_) => MsgType::Samples,
            Message::ResetAck { .. } => MsgType::ResetAck,
            Message::SelfTestReply { .. } => MsgType::SelfTestReply,
            Message::Nak { .. } => MsgType::Nak,
        }
    }

    /// Write the payload into `buf`; returns its length (always ≤ [`MAX_PAYLOAD`]).
    pub fn encode_payload(&self, buf: &mut [u8; MAX_PAYLOAD]) -> usize {
        let mut w = Wr { buf, len: 0 };
        match self {
            Message::Identify | Message::Status | Message::SelfTest => {}
            Message::Rotate { position } => w.put(&[*position]),
            Message::StartRun { run_id } | Message::StopRun { run_id } => {
                w.put(&run_id.to_le_bytes())
            }
            Message::ReadSamples { from_index, max_count } => {
                w.put(&from_index.to_le_bytes());
                w.put(&[*max_count]);
            }
            Message::Reset { boot_id } | Message::ResetAck { boot_id } => {
                w.put(&boot_id.to_le_bytes())
            }
            Message::IdentifyReply {
                protocol_version,
                model,
                serial,
                firmware,
                pulse_weight_narcsec,
                accel_lsb_ng,
                encoder_counts_per_rev,
                sample_period_us,
                ring_capacity,
                positions,
            } => {
                w.put(&[*protocol_version]);
                w.put(model);
                w.put(&serial.to_le_bytes());
                w.put(firmware);
                w.put(&pulse_weight_narcsec.to_le_bytes());
                w.put(&accel_lsb_ng.to_le_bytes());
                w.put(&encoder_counts_per_rev.to_le_bytes());
                w.put(&sample_period_us.to_le_bytes());
                w.put(&ring_capacity.to_le_bytes());
                w.put(&[*positions]);
            }
            Message::StatusReply {
                state,
                position,
                target,
                run_id,
                encoder_counts,
                gyro_temp_cdeg,
                board_temp_cdeg,
                supply_mv,
                faults,
                boot_id,
                oldest_index,
                next_index,
                uptime_us,
            } => {
                w.put(&[*state as u8, *position, *target]);
                w.put(&run_id.to_le_bytes());
                w.put(&encoder_counts.to_le_bytes());
                w.put(&gyro_temp_cdeg.to_le_bytes());
                w.put(&board_temp_cdeg.to_le_bytes());
                w.put(&supply_mv.to_le_bytes());
                w.put(&faults.0.to_le_bytes());
                w.put(&boot_id.to_le_bytes());
                w.put(&oldest_index.to_le_bytes());
                w.put(&next_index.to_le_bytes());
                w.put(&uptime_us.to_le_bytes());
            }
            Message::RotateAck { target, eta_ms, lock_at_us } => {
                w.put(&[*target]);
                w.put(&eta_ms.to_le_bytes());
                w.put(&lock_at_us.to_le_bytes());
            }
            Message::StartRunAck { run_id, first_index } => {
                w.put(&run_id.to_le_bytes());
                w.put(&first_index.to_le_bytes());
            }
            Message::StopRunAck { run_id, first_index, end_index } => {
                w.put(&run_id.to_le_bytes());
                w.put(&first_index.to_le_bytes());
                w.put(&end_index.to_le_bytes());
            }
            Message::Samples(batch) => {
                w.put(&[batch.len]);
                for s in batch.as_slice() {
                    w.put(&s.index.to_le_bytes());
                    w.put(&s.time_us.to_le_bytes());
                    w.put(&s.gyro_pulses.to_le_bytes());
                    w.put(&s.accel_a.to_le_bytes());
                    w.put(&s.accel_b.to_le_bytes());
                    w.put(&s.temp_cdeg.to_le_bytes());
                }
            }
            Message::SelfTestReply { failed, duration_ms } => {
                w.put(&failed.0.to_le_bytes());
                w.put(&duration_ms.to_le_bytes());
            }
            Message::Nak { request_type, reason, detail } => {
                w.put(&[*request_type, *reason as u8]);
                w.put(&detail.to_le_bytes());
            }
        }
        w.len
    }

    /// Decode a payload of the given type code.
    pub fn decode(msg_type: u8, payload: &[u8]) -> Result<Message, MessageError> {
        let t = MsgType::from_code(msg_type).ok_or(MessageError::UnknownType(msg_type))?;
        let want = match t {
            MsgType::Identify | MsgType::Status | MsgType::SelfTest => 0,
            MsgType::Rotate => 1,
            MsgType::StartRun | MsgType::StopRun | MsgType::Reset | MsgType::ResetAck => 2,
            MsgType::ReadSamples => 5,
            MsgType::IdentifyReply => IDENTIFY_REPLY_LEN,
            MsgType::StatusReply => STATUS_REPLY_LEN,
            MsgType::RotateAck => 11,
            MsgType::StartRunAck => 6,
            MsgType::StopRunAck => 10,
            MsgType::Samples => {
                let n = payload.first().copied().unwrap_or(0) as usize;
                1 + n * SAMPLE_RECORD_LEN
            }
            MsgType::SelfTestReply => 4,
            MsgType::Nak => 6,
        };
        if payload.len() != want {
            return Err(MessageError::Length { msg_type, got: payload.len() });
        }
        let field = |field| MessageError::Field { msg_type, field };
        let mut r = Rd(payload);
        Ok(match t {
            MsgType::Identify => Message::Identify,
            MsgType::Status => Message::Status,
            MsgType::SelfTest => Message::SelfTest,
            MsgType::Rotate => Message::Rotate { position: r.u8() },
            MsgType::StartRun => Message::StartRun { run_id: r.u16() },
            MsgType::StopRun => Message::StopRun { run_id: r.u16() },
            MsgType::Reset => Message::Reset { boot_id: r.u16() },
            MsgType::ResetAck => Message::ResetAck { boot_id: r.u16() },
            MsgType::ReadSamples => Message::ReadSamples { from_index: r.u32(), max_count: r.u8() },
            MsgType::IdentifyReply => Message::IdentifyReply {
                protocol_version: r.u8(),
                model: r.take(),
                serial: r.u32(),
                firmware: r.take(),
                pulse_weight_narcsec: r.u32(),
                accel_lsb_ng: r.u32(),
                encoder_counts_per_rev: r.u32(),
                sample_period_us: r.u32(),
                ring_capacity: r.u32(),
                positions: r.u8(),
            },
            MsgType::StatusReply => Message::StatusReply {
                state: DeviceState::from_code(r.u8()).ok_or(field("state"))?,
                position: r.u8(),
                target: r.u8(),
                run_id: r.u16(),
                encoder_counts: r.u32(),
                gyro_temp_cdeg: r.i16(),
                board_temp_cdeg: r.i16(),
                supply_mv: r.u16(),
                faults: Faults(r.u16()),
                boot_id: r.u16(),
                oldest_index: r.u32(),
                next_index: r.u32(),
                uptime_us: r.u64(),
            },
            MsgType::RotateAck => {
                Message::RotateAck { target: r.u8(), eta_ms: r.u16(), lock_at_us: r.u64() }
            }
            MsgType::StartRunAck => Message::StartRunAck { run_id: r.u16(), first_index: r.u32() },
            MsgType::StopRunAck => {
                Message::StopRunAck { run_id: r.u16(), first_index: r.u32(), end_index: r.u32() }
            }
            MsgType::Samples => {
                let n = r.u8() as usize;
                if n > MAX_SAMPLES_PER_REPLY {
                    return Err(field("count"));
                }
                let mut batch = SampleBatch { len: n as u8, ..SampleBatch::default() };
                for s in batch.items.iter_mut().take(n) {
                    *s = Sample {
                        index: r.u32(),
                        time_us: r.u64(),
                        gyro_pulses: r.i64(),
                        accel_a: r.i32(),
                        accel_b: r.i32(),
                        temp_cdeg: r.i16(),
                    };
                }
                Message::Samples(batch)
            }
            MsgType::SelfTestReply => {
                Message::SelfTestReply { failed: Faults(r.u16()), duration_ms: r.u16() }
            }
            MsgType::Nak => Message::Nak {
                request_type: r.u8(),
                reason: NakReason::from_code(r.u8()).ok_or(field("reason"))?,
                detail: r.u32(),
            },
        })
    }

    /// Decode a verified frame's payload.
    pub fn from_frame(frame: &RawFrame) -> Result<Message, MessageError> {
        Message::decode(frame.header.msg_type, frame.payload())
    }
}

/// Encode `msg` as a complete frame (delimiters included) into `out`.
pub fn encode_message(
    address: u8,
    seq: u8,
    msg: &Message,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let mut payload = [0u8; MAX_PAYLOAD];
    let n = msg.encode_payload(&mut payload);
    let header = Header { version: PROTOCOL_VERSION, address, msg_type: msg.msg_type() as u8, seq };
    encode_frame(header, &payload[..n], out)
}

/// The model string of an IDENTIFY_REPLY: ASCII up to the first NUL.
pub fn model_str(model: &[u8; 12]) -> &str {
    let end = model.iter().position(|&b| b == 0).unwrap_or(model.len());
    core::str::from_utf8(&model[..end]).unwrap_or("?")
}
