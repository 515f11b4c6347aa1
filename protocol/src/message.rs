//! The message catalogue of `docs/protocol.md` §5: typed requests and replies.
//!
//! All multi-byte fields are little-endian. Every raw field carries its unit in its
//! name (`_us`, `_mv`, `_cdeg` = 0.01 °C, `_narcsec` = 1e-9 arcsec, `_ng` = 1e-9 g);
//! conversion to physical units is the host's job, with the scale factors that
//! [`Message::IdentifyReply`] reports.

use core::fmt;

use crate::catalogue::{Custom, Field, Rd, Wr};
use crate::frame::{encode_frame, EncodeError, Header, RawFrame, MAX_PAYLOAD, PROTOCOL_VERSION};

// The catalogue: every message, its type code, its name, its fields and their
// layout (in order, little-endian), declared once; `catalogue!` generates
// `MsgType`, `Message`, lengths, encoding and decoding from it. Requests have
// bit 7 clear; a reply's code is its request's with bit 7 set; NAK answers any
// request that was not carried out. A new message is one entry with its fields.
catalogue! {
    /// Ask who the unit is. Allowed in every state.
    Identify = 0x01, "IDENTIFY";
    /// Ask for the unit's state. Allowed in every state.
    Status = 0x02, "STATUS";
    /// Turn the platform to an absolute position 0–15. Completion shows in STATUS.
    Rotate = 0x03, "ROTATE" { position: u8 };
    /// Start storing samples under run id `run_id` (1–65535).
    StartRun = 0x04, "START_RUN" { run_id: u16 };
    /// Stop the active run `run_id`.
    StopRun = 0x05, "STOP_RUN" { run_id: u16 };
    /// Read up to `max_count` (1–8) samples starting at index `from_index`.
    ReadSamples = 0x06, "READ_SAMPLES" { from_index: u32, max_count: u8 };
    /// Restart the unit, if `boot_id` names its present boot.
    Reset = 0x07, "RESET" { boot_id: u16 };
    /// Run the built-in test (about 0.5 s of device time).
    SelfTest = 0x08, "SELF_TEST";
    /// Echo `token` with the unit's uptime: a link check that touches nothing, and
    /// the unit's clock against the host's. Allowed in every state.
    Ping = 0x09, "PING" { token: u32 };
    /// Who the unit is, and the scale factors of its raw fields.
    IdentifyReply = 0x81, "IDENTIFY_REPLY" {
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
    };
    /// The unit's state.
    StatusReply = 0x82, "STATUS_REPLY" {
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
    };
    /// The turn was accepted.
    RotateAck = 0x83, "ROTATE_ACK" {
        target: u8,
        /// Expected time to lock, ms of device time from the request's execution.
        eta_ms: u16,
        /// Device uptime at which the platform will be locked, µs (the same in a
        /// cached reply: the host can place its dwells on the unit's own timeline).
        lock_at_us: u64,
    };
    /// The run started.
    StartRunAck = 0x84, "START_RUN_ACK" { run_id: u16, first_index: u32 };
    /// The run stopped.
    StopRunAck = 0x85, "STOP_RUN_ACK" { run_id: u16, first_index: u32, end_index: u32 };
    /// Samples from the ring buffer.
    Samples = 0x86, "SAMPLES" (SampleBatch);
    /// The reset will happen.
    ResetAck = 0x87, "RESET_ACK" { boot_id: u16 };
    /// The built-in test's result.
    SelfTestReply = 0x88, "SELF_TEST_REPLY" { failed: Faults, duration_ms: u16 };
    /// PING's answer: its token, and the device uptime when it was executed.
    Pong = 0x89, "PONG" { token: u32, uptime_us: u64 };
    /// A request that was not carried out, and why.
    Nak = 0xFF, "NAK" { request_type: u8, reason: NakReason, detail: u32 };
}

impl MsgType {
    /// The type for a code, if the catalogue has one.
    pub fn from_code(code: u8) -> Option<MsgType> {
        MsgType::ALL.iter().copied().find(|t| *t as u8 == code)
    }

    /// True for host → unit messages.
    pub fn is_request(self) -> bool {
        (self as u8) & 0x80 == 0
    }

    /// True for the replies a minor revision of version 1 may extend at the end
    /// (`docs/protocol.md` §9, rule V2): every fixed-layout reply. A receiver takes
    /// a longer payload and ignores the bytes after the layout it knows. Requests
    /// and SAMPLES (records of a fixed 30 bytes) are never extended.
    pub fn extensible(self) -> bool {
        !self.is_request() && self != MsgType::Samples
    }
}

impl Field for DeviceState {
    const LEN: usize = 1;
    fn put(&self, w: &mut Wr<'_>) {
        w.put(&[*self as u8])
    }
    fn get(r: &mut Rd<'_>) -> Option<Self> {
        DeviceState::from_code(u8::get(r)?)
    }
}

impl Field for NakReason {
    const LEN: usize = 1;
    fn put(&self, w: &mut Wr<'_>) {
        w.put(&[*self as u8])
    }
    fn get(r: &mut Rd<'_>) -> Option<Self> {
        NakReason::from_code(u8::get(r)?)
    }
}

impl Field for Faults {
    const LEN: usize = 2;
    fn put(&self, w: &mut Wr<'_>) {
        self.0.put(w)
    }
    fn get(r: &mut Rd<'_>) -> Option<Self> {
        Some(Faults(u16::get(r)?))
    }
}

impl Custom for SampleBatch {
    fn len(payload: &[u8]) -> usize {
        1 + payload.first().copied().unwrap_or(0) as usize * SAMPLE_RECORD_LEN
    }
    fn encoded_len(&self) -> usize {
        1 + self.as_slice().len() * SAMPLE_RECORD_LEN
    }
    fn put(&self, w: &mut Wr<'_>) {
        w.put(&[self.len]);
        for s in self.as_slice() {
            // A record at a time, in wire order: one store of 30 bytes.
            let mut b = [0u8; SAMPLE_RECORD_LEN];
            b[0..4].copy_from_slice(&s.index.to_le_bytes());
            b[4..12].copy_from_slice(&s.time_us.to_le_bytes());
            b[12..20].copy_from_slice(&s.gyro_pulses.to_le_bytes());
            b[20..24].copy_from_slice(&s.accel_a.to_le_bytes());
            b[24..28].copy_from_slice(&s.accel_b.to_le_bytes());
            b[28..30].copy_from_slice(&s.temp_cdeg.to_le_bytes());
            w.put_array(b);
        }
    }
    fn get(r: &mut Rd<'_>) -> Result<Self, &'static str> {
        let n = u8::get(r).unwrap_or(0) as usize;
        if n > MAX_SAMPLES_PER_REPLY {
            return Err("count");
        }
        let mut batch = SampleBatch { len: n as u8, ..SampleBatch::default() };
        for s in batch.items.iter_mut().take(n) {
            // A record at a time: one length check, then loads at fixed offsets.
            let b: [u8; SAMPLE_RECORD_LEN] = r.take();
            let at = |i: usize| -> [u8; 8] { b[i..i + 8].try_into().expect("8 bytes") };
            *s = Sample {
                index: u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                time_us: u64::from_le_bytes(at(4)),
                gyro_pulses: i64::from_le_bytes(at(12)),
                accel_a: i32::from_le_bytes([b[20], b[21], b[22], b[23]]),
                accel_b: i32::from_le_bytes([b[24], b[25], b[26], b[27]]),
                temp_cdeg: i16::from_le_bytes([b[28], b[29]]),
            };
        }
        Ok(batch)
    }
}

/// A wire enum from one table: each variant with its code and its name, so the
/// code, the decoding and the name cannot disagree (as `catalogue!` does for the
/// messages).
macro_rules! code_enum {
    (
        $(#[$m:meta])*
        pub enum $name:ident {
            $($(#[$vm:meta])* $var:ident = $code:literal, $text:literal;)*
        }
    ) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        #[repr(u8)]
        pub enum $name {
            $($(#[$vm])* #[cfg_attr(feature = "serde", serde(rename = $text))] $var = $code,)*
        }

        impl $name {
            fn from_code(code: u8) -> Option<$name> {
                match code {
                    $($code => Some($name::$var),)*
                    _ => None,
                }
            }

            /// Its name, as `docs/protocol.md` writes it.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$var => $text,)*
                }
            }
        }
    };
}

code_enum! {
    /// The unit's state machine (STATUS_REPLY `state`).
    pub enum DeviceState {
        /// After power-up or reset: homing the platform to position 0, gyro starting.
        Booting = 0, "booting";
        /// Platform locked at a position, no run active.
        Idle = 1, "idle";
        /// Platform turning (clutch released) toward `target`.
        Rotating = 2, "rotating";
        /// A run is active: samples are being stored in the ring buffer.
        Accumulating = 3, "accumulating";
        /// A fault stops motion and runs; see `faults`. Cleared by RESET.
        Fault = 4, "fault";
        /// SELF_TEST is executing.
        SelfTest = 5, "self_test";
    }
}

code_enum! {
    /// Why a request was refused (NAK `reason`).
    pub enum NakReason {
        /// The message type is not a request this firmware knows.
        UnknownType = 1, "UNKNOWN_TYPE";
        /// The payload length does not match the request's layout.
        BadLength = 2, "BAD_LENGTH";
        /// A field is out of its valid range (`detail` = the offending value).
        OutOfRange = 3, "OUT_OF_RANGE";
        /// The request is not allowed in the present state (`detail` = state code).
        WrongState = 4, "WRONG_STATE";
        /// READ_SAMPLES asked for samples already overwritten (`detail` = oldest index held).
        Overwritten = 5, "OVERWRITTEN";
        /// A fault prevents the request (`detail` = fault bits).
        Faulted = 6, "FAULTED";
        /// STOP_RUN or RESET named a run or boot that is not the present one (`detail` = present one).
        Mismatch = 7, "MISMATCH";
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

/// The longest fixed-layout reply payload of this revision (IDENTIFY_REPLY's), bytes:
/// what a host's timeout allows for a reply it cannot size in advance (a test
/// checks it against every reply's layout).
pub const LONGEST_FIXED_REPLY: usize = 41;
/// Most samples one SAMPLES reply carries: 1 + 8 × 30 = 241 ≤ 244 bytes.
pub const MAX_SAMPLES_PER_REPLY: usize = 8;

/// Up to [`MAX_SAMPLES_PER_REPLY`] samples, without an allocator.
#[derive(Clone, Copy, Default)]
pub struct SampleBatch {
    len: u8,
    items: [Sample; MAX_SAMPLES_PER_REPLY],
}

/// A batch serialises as the array of its samples.
#[cfg(feature = "serde")]
impl serde::Serialize for SampleBatch {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.as_slice())
    }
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

impl Message {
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

impl Message {
    /// Bytes of this message's frame on the wire, delimiters included: what
    /// [`encode_message`] writes, without writing it.
    pub fn wire_len(&self) -> usize {
        crate::frame::frame_wire_len(self.payload_len())
    }
}

/// The model string of an IDENTIFY_REPLY: ASCII up to the first NUL.
pub fn model_str(model: &[u8; 12]) -> &str {
    let end = model.iter().position(|&b| b == 0).unwrap_or(model.len());
    core::str::from_utf8(&model[..end]).unwrap_or("?")
}
